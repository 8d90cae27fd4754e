"""The sweep API: labelled results, seeds, cache, local processes and a real Dask LocalCluster."""

import os
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from flapping_formations.solvers.sweep import load_sweep, sweep


def point(a, b, seed=None, kill_dir=None, kill_once=(), kill_always=()):
    """A toy point function; it kills its own process for the listed values of ``a``."""
    if kill_dir is not None and a in kill_always:
        os._exit(3)
    if kill_dir is not None and a in kill_once:
        marker = Path(kill_dir) / f"killed-{a}"
        if not marker.exists():
            marker.write_text("x")
            os._exit(3)
    r = np.random.default_rng(seed).normal() if seed is not None else 0.0
    return {"y": a * 10 + b, "v": np.array([a, b, a * b], dtype=float), "r": r}


def batched_point(a, b, scale=1.0):
    """The same as ``point`` but for a whole chunk at once."""
    return {"y": (a * 10 + b) * scale, "n": np.full(a.size, a.size)}


GRID = {"a": [0, 1, 2, 3], "b": [0.5, 1.5, 2.5]}


def _expected_y():
    a, b = np.meshgrid(GRID["a"], GRID["b"], indexing="ij")
    return a * 10 + b


def test_grid_labels_and_local_processes_identical():
    serial = sweep(point, GRID, workers=1)
    assert serial.dims == ("a", "b") and serial.shape == (4, 3)
    np.testing.assert_array_equal(serial["y"], _expected_y())
    assert serial["v"].shape == (4, 3, 3)
    assert serial.sel(a=2, b=1.5)["y"] == 21.5
    pool = sweep(point, GRID, workers=2, chunk_size=2)
    np.testing.assert_array_equal(pool["y"], serial["y"])
    np.testing.assert_array_equal(pool["v"], serial["v"])
    assert pool.complete and serial.complete


def test_ensemble_seeds_do_not_depend_on_chunking():
    e1 = sweep(point, {"a": [1, 2]}, ensemble=5, seed=7, fixed={"b": 0.0}, workers=1, chunk_size=3)
    e2 = sweep(point, {"a": [1, 2]}, ensemble=5, seed=7, fixed={"b": 0.0}, workers=1, chunk_size=1)
    assert e1.dims == ("a", "member") and e1.shape == (2, 5)
    np.testing.assert_array_equal(e1["r"], e2["r"])
    # common random numbers across the grid, distinct streams across members
    np.testing.assert_array_equal(e1["r"][0], e1["r"][1])
    assert np.unique(e1["r"][0]).size == 5
    e3 = sweep(point, {"a": [1, 2]}, ensemble=5, seed=8, fixed={"b": 0.0}, workers=1)
    assert not np.any(e3["r"] == e1["r"])


def test_batched_function_gets_chunks():
    r = sweep(batched_point, GRID, batched=True, chunk_size=5, workers=1, fixed={"scale": 2.0})
    np.testing.assert_array_equal(r["y"], 2 * _expected_y())
    assert sorted(set(r["n"].ravel().tolist())) == [2, 5]        # chunks of 5, 5 and 2 points


def test_cache_reuses_unchanged_inputs(tmp_path):
    r1 = sweep(point, GRID, workers=1, cache_dir=tmp_path)
    assert not r1.from_cache
    assert (tmp_path / f"{r1.key}.npz").exists() and (tmp_path / f"{r1.key}.json").exists()
    r2 = sweep(point, GRID, workers=1, cache_dir=tmp_path)
    assert r2.from_cache and r2.key == r1.key and r2.revision == r1.revision
    np.testing.assert_array_equal(r2["v"], r1["v"])
    loaded = load_sweep(tmp_path, r1.key)
    assert loaded.dims == r1.dims and loaded.fixed == {}
    r3 = sweep(point, GRID, workers=1, cache_dir=tmp_path, fixed={"seed": 3})
    assert r3.key != r1.key and not r3.from_cache


def test_bad_inputs():
    with pytest.raises(ValueError, match="module-level"):
        sweep(lambda a: {"y": a}, {"a": [1]})
    with pytest.raises(ValueError, match="grid"):
        sweep(point, {"a": []})
    with pytest.raises(ValueError, match="both swept and fixed"):
        sweep(point, GRID, fixed={"a": 1})
    with pytest.raises(ValueError, match="ensemble"):
        sweep(point, GRID, ensemble=0)


def test_local_worker_killed_is_retried(tmp_path):
    r = sweep(point, GRID, workers=2, chunk_size=3, fixed={"kill_dir": str(tmp_path), "kill_once": [2]})
    assert r.complete
    np.testing.assert_array_equal(r["y"], _expected_y())
    assert (tmp_path / "killed-2").exists()


def test_points_that_always_kill_their_worker_are_reported(tmp_path):
    with pytest.warns(RuntimeWarning, match=r"3 of 12 points missing \(1 chunk\(s\): its worker died on each of "
                                            r"1 attempt\(s\) \(run alone"):
        r = sweep(point, GRID, workers=2, chunk_size=3, retries=1, cache_dir=tmp_path,
                  fixed={"kill_dir": str(tmp_path), "kill_always": [3]})
    assert not r.complete
    # the broken pool took the chunks running beside the fatal one; retried alone, they come back:
    # only the chunk of a = 3 (its three points) is lost
    assert r.missing_points() == [{"a": 3, "b": b} for b in GRID["b"]]
    ok = ~r.missing
    np.testing.assert_array_equal(r["y"][ok], _expected_y()[ok])
    assert np.all(np.isnan(r["y"][r.missing]))
    # called again, only the missing chunks run (the finished ones were saved as they came)
    with pytest.warns(RuntimeWarning, match="missing"):
        again = sweep(point, GRID, workers=2, chunk_size=3, retries=0, cache_dir=tmp_path,
                      fixed={"kill_dir": str(tmp_path), "kill_always": [3]})
    assert np.all(again.missing[r.missing] | ~r.missing[r.missing])
    np.testing.assert_array_equal(again["y"][ok], r["y"][ok])


# -- a real Dask cluster -------------------------------------------------------------------
@pytest.fixture(scope="module")
def cluster():
    cloudpickle = pytest.importorskip("cloudpickle")
    import dask
    from distributed import Client, LocalCluster

    cloudpickle.register_pickle_by_value(sys.modules[__name__])      # the workers cannot import this file
    # a task that killed two workers is given up
    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          }):
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=40) as lc, \
                Client(lc) as client:
            yield client


def test_dask_identical_to_local(cluster):
    local = sweep(point, GRID, ensemble=2, seed=1, workers=2, chunk_size=4)
    dist = sweep(point, GRID, ensemble=2, seed=1, client=cluster, chunk_size=4)
    for k in local.fields:
        np.testing.assert_array_equal(dist[k], local[k])
    assert dist.key == local.key and dist.complete
    by_address = sweep(point, GRID, ensemble=2, seed=1, scheduler=cluster.scheduler.address, chunk_size=4)
    np.testing.assert_array_equal(by_address["r"], local["r"])


def test_dask_reports_the_workers_a_lost_chunk_killed(cluster, tmp_path):
    # the cluster allows one failure: a chunk that kills every worker costs two of them with the other
    # chunks and two more alone, and says so; an innocent chunk that shared a dying worker is not lost
    with pytest.warns(RuntimeWarning, match=r"its worker died on each of 4 attempt\(s\) \(the Dask scheduler"):
        r = sweep(point, GRID, client=cluster, chunk_size=3, fixed={"kill_dir": str(tmp_path), "kill_always": [3]})
    assert r.missing_points() == [{"a": 3, "b": b} for b in GRID["b"]]
    np.testing.assert_array_equal(r["y"][~r.missing], _expected_y()[~r.missing])


def test_dask_worker_killed_mid_sweep(cluster, tmp_path):
    # a worker dies while computing a = 1: Dask reruns that chunk elsewhere, nothing lost or doubled
    r = sweep(point, GRID, client=cluster, chunk_size=3,
              fixed={"kill_dir": str(tmp_path), "kill_once": [1]}, cache_dir=tmp_path / "cache")
    assert (tmp_path / "killed-1").exists()
    assert r.complete
    np.testing.assert_array_equal(r["y"], _expected_y())
    np.testing.assert_array_equal(r["v"][..., 2], _expected_y() * 0 + np.multiply.outer(GRID["a"], GRID["b"]))


# -- the cache holds data only, checked on load (trust issue, item 2) ------------------------
class _Forged:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _rewrite_npz(path, change):
    with np.load(path) as z:
        arrays = {k: z[k].copy() for k in z.files}
    change(arrays)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def test_edited_truncated_or_pickled_cache_files_are_computed_again(tmp_path):
    import hashlib
    import json

    from flapping_formations.numerics.cache import CacheWarning
    r1 = sweep(point, GRID, workers=1, cache_dir=tmp_path)
    npz, js = tmp_path / f"{r1.key}.npz", tmp_path / f"{r1.key}.json"

    def edit(arrays):
        arrays["field:y"][0, 0] = 1.0           # one value edited, the file still a valid .npz

    marker = tmp_path / "executed"

    def pickled():                              # an object array (a pickle) with the .json updated to match
        with open(npz, "wb") as fh:
            np.savez(fh, **{"field:y": np.array([_Forged(str(marker))], dtype=object)})
        meta = json.loads(js.read_text())
        meta["npz_sha256"] = hashlib.sha256(npz.read_bytes()).hexdigest()
        js.write_text(json.dumps(meta))

    for attack in (lambda: _rewrite_npz(npz, edit), lambda: npz.write_bytes(npz.read_bytes()[:200]), pickled,
                   lambda: js.write_text('{"key": 1}')):
        attack()
        with pytest.warns(CacheWarning, match=f"sweep cache {npz}"):
            r2 = sweep(point, GRID, workers=1, cache_dir=tmp_path)
        assert not r2.from_cache and not marker.exists()
        np.testing.assert_array_equal(r2["y"], r1["y"])
        assert sweep(point, GRID, workers=1, cache_dir=tmp_path).from_cache       # rewritten, sound again
    with pytest.raises(ValueError, match="SHA-256"):
        _rewrite_npz(npz, edit)
        load_sweep(tmp_path, r1.key)


def test_forged_parts_are_computed_again(tmp_path):
    import hashlib

    from flapping_formations.numerics.cache import CacheWarning
    r1 = sweep(point, GRID, workers=1, chunk_size=3, cache_dir=tmp_path)
    for suffix in (".npz", ".json"):
        (tmp_path / f"{r1.key}{suffix}").unlink()
    parts = tmp_path / f"{r1.key}.parts"
    parts.mkdir()
    forged = {"y": np.full(3, 99.0), "v": np.zeros((3, 3)), "r": np.zeros(3)}
    import io
    buf = io.BytesIO()
    np.savez(buf, **forged)
    (parts / f"0-{'0' * 64}.npz").write_bytes(buf.getvalue())                      # edited: wrong digest
    good_name = f"1-{hashlib.sha256(buf.getvalue()).hexdigest()}.npz"
    (parts / good_name).write_bytes(buf.getvalue()[:50])                          # truncated
    with pytest.warns(CacheWarning, match="the chunk is computed again"):
        r2 = sweep(point, GRID, workers=1, chunk_size=3, cache_dir=tmp_path)
    np.testing.assert_array_equal(r2["y"], r1["y"])
