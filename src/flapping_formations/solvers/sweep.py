r"""Parameter sweeps and seeded ensembles: local processes or a Dask cluster, labelled results, cached by content.

:func:`sweep` evaluates a *point function* over the Cartesian product of a parameter grid,
optionally times an ensemble of seeded members, and returns a :class:`SweepResult`: one
array per output field with one axis per swept parameter (and ``member``), plus the
field's own axes.

Where the work runs
-------------------
* ``workers=1``: in this process.
* default: a pool of local processes (``concurrent.futures``), ``workers`` of them.
* ``client=`` a ``distributed.Client``, or ``scheduler=`` the address of a Dask scheduler:
  the chunks are Dask tasks with deterministic keys.  Dask re-runs the task of a worker
  that died on another worker; a task that keeps killing workers (Dask's
  ``allowed-failures``) is reported as missing.

The same chunks are computed in every case, in the same way, so the results are
identical wherever they ran (``tests/test_sweep.py`` checks a real ``LocalCluster``
against the local pool bit for bit).

Chunks and batching
-------------------
The points are cut into chunks of ``chunk_size`` consecutive points (C order over the
grid, members fastest).  With ``batched=False`` the point function is called once per
point with scalar parameters; with ``batched=True`` once per chunk with one 1-D array per
swept parameter (the chunk's values), and must return arrays whose first axis runs over
the chunk -- the way to let one call integrate a whole chunk of runs together
(:func:`flapping_formations.solvers.batch.simulate_batch`).

Seeds
-----
With ``ensemble=n`` the point function receives ``seed``, an integer drawn from
``numpy.random.SeedSequence(seed, spawn_key=(member,))``: member m has the same seed at
every grid point (common random numbers across the grid) and its own stream otherwise,
independent of the chunking and of where the chunk ran.

Cache
-----
With ``cache_dir`` the result is stored as ``<key>.npz`` (the fields, coordinates and
missing mask) and ``<key>.json`` (dimensions, coordinates, fixed parameters, function,
source revision, field shapes) where ``key`` is the SHA-256 of everything that determines
the result: the function's name and the source of its module and of this package, the
grid, the ensemble and seed, the fixed parameters, the chunking.  A call with the same
inputs loads it instead of computing.  Each finished chunk is also written at once to
``<key>.parts/``, so that an interrupted or incomplete sweep, called again, computes only
its missing chunks.

The cache holds data only: ``.npz`` files are read with ``allow_pickle=False``, and a file is
used only if its SHA-256 is the one recorded when it was written (in ``<key>.json``; in a
part's name) and it holds exactly the arrays, dtypes and shapes recorded for it and for this
grid.  A damaged, truncated, edited or foreign file is removed and computed again, with one
warning naming it (:class:`~flapping_formations.numerics.cache.CacheWarning`).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import inspect
import io
import itertools
import json
import math
import os
import re
import shutil
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..numerics.jsonable import jsonable
from ..numerics.validate import positive_int

__all__ = ["sweep", "SweepResult", "load_sweep", "source_hash"]

_PACKAGE = Path(__file__).resolve().parents[1]   # the whole package


def source_hash() -> str:
    """SHA-256 of every source file of the package (the sweep cache's notion of the code's version)."""
    h = hashlib.sha256()
    for p in sorted(_PACKAGE.rglob("*.py")):
        h.update(str(p.relative_to(_PACKAGE)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


@dataclass(frozen=True)
class SweepResult:
    r"""Labelled results of a sweep (immutable).

    Attributes
    ----------
    dims : tuple of str
        The swept parameters in order (``"member"`` last for an ensemble).
    coords : dict
        name -> 1-D array of its values (``member``: 0..n-1).
    fields : dict
        output name -> array of shape ``shape + field_shape`` (NaN, or 0 for integer fields,
        where ``missing``).
    missing : ndarray of bool, shape ``shape``
        Points that were not computed (their chunk failed every attempt).
    fixed : dict
        The parameters held fixed.
    function : str
        ``module:qualname`` of the point function.
    revision : str
        Source revision (``git describe``) when the result was computed.
    key : str
        The content hash identifying the inputs (see the module docstring).
    from_cache : bool
        Whether this result was loaded rather than computed.
    """

    dims: tuple
    coords: dict
    fields: dict
    missing: np.ndarray
    fixed: dict
    function: str
    revision: str
    key: str
    from_cache: bool = field(default=False, compare=False)

    @property
    def shape(self) -> tuple:
        return tuple(len(self.coords[d]) for d in self.dims)

    @property
    def complete(self) -> bool:
        return not bool(np.any(self.missing))

    def __getitem__(self, name):
        return self.fields[name]

    def missing_points(self) -> list:
        """The parameter values of every missing point, as dicts."""
        return [{d: self.coords[d][i].item() for d, i in zip(self.dims, idx)}
                for idx in zip(*np.nonzero(self.missing))]

    def sel(self, **values):
        """The fields at the grid point(s) with these coordinate values (exact match), as a dict."""
        index = []
        for d in self.dims:
            if d in values:
                hit = np.flatnonzero(self.coords[d] == values.pop(d))
                if hit.size != 1:
                    raise ValueError(f"{d} = {values} is not one of the coordinates {self.coords[d].tolist()}")
                index.append(int(hit[0]))
            else:
                index.append(slice(None))
        if values:
            raise ValueError(f"unknown dimensions {sorted(values)}; the dimensions are {self.dims}")
        return {k: v[tuple(index)] for k, v in self.fields.items()}

    # -- files ----------------------------------------------------------------------------
    def metadata(self) -> dict:
        return {"key": self.key, "dims": list(self.dims), "coords": jsonable(self.coords),
                "fixed": jsonable(self.fixed), "function": self.function, "revision": self.revision,
                "fields": {k: {"shape": list(v.shape), "dtype": str(v.dtype)} for k, v in self.fields.items()},
                "complete": self.complete}

    def save(self, directory) -> tuple:
        """Write ``<key>.npz`` and ``<key>.json`` (which records the ``.npz``'s SHA-256) into ``directory``."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        npz, js = d / f"{self.key}.npz", d / f"{self.key}.json"
        arrays = {f"field:{k}": v for k, v in self.fields.items()}
        arrays.update({f"coord:{k}": v for k, v in self.coords.items()})
        arrays["missing"] = self.missing
        data = _npz_bytes(arrays)
        _write_atomic(npz, data)
        _write_atomic(js, json.dumps(dict(self.metadata(), npz_sha256=hashlib.sha256(data).hexdigest()),
                                     indent=1).encode())
        return npz, js


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise


_SHA = re.compile(r"[0-9a-f]{64}\Z")
_DATA_KINDS = "biufcU"   # bool, integers, floats, complex, text: no objects (pickles)


def _read_npz(path: Path, sha: str) -> dict:
    """The arrays of ``path`` if its bytes have SHA-256 ``sha`` (read without pickles), else ``ValueError``."""
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != sha:
        raise ValueError("its SHA-256 is not the one recorded when it was written")
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    bad = [k for k, v in arrays.items() if v.dtype.kind not in _DATA_KINDS]
    if bad:
        raise ValueError(f"array {bad[0]!r} is not numeric")
    return arrays


def _check_metadata(meta, key: str) -> None:
    ok = (isinstance(meta, dict) and meta.get("key") == key and isinstance(meta.get("dims"), list)
          and all(isinstance(x, str) for x in meta["dims"]) and isinstance(meta.get("coords"), dict)
          and isinstance(meta.get("fields"), dict) and isinstance(meta.get("function"), str)
          and isinstance(meta.get("revision"), str) and isinstance(meta.get("fixed"), dict)
          and isinstance(meta.get("npz_sha256"), str) and _SHA.match(meta["npz_sha256"])
          and all(isinstance(f, dict) and isinstance(f.get("dtype"), str) and isinstance(f.get("shape"), list)
                  and all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in f["shape"])
                  for f in meta["fields"].values()))
    if not ok:
        raise ValueError("its metadata is malformed (or from an older version)")


def load_sweep(directory, key: str) -> SweepResult:
    """Load the result ``key`` saved by :meth:`SweepResult.save` in ``directory``.

    Raises ``ValueError`` (naming the file) unless the ``.npz`` is the one its ``.json`` recorded
    and holds exactly the fields, coordinates and mask described there, with their dtypes and shapes.
    """
    d = Path(directory)
    npz, js = d / f"{key}.npz", d / f"{key}.json"
    try:
        meta = json.loads(js.read_text())
        _check_metadata(meta, key)
        arrays = _read_npz(npz, meta["npz_sha256"])
        dims = tuple(meta["dims"])
        want = {f"field:{k}" for k in meta["fields"]} | {f"coord:{k}" for k in dims} | {"missing"}
        if set(arrays) != want or set(meta["coords"]) != set(dims):
            raise ValueError("it does not hold the arrays its metadata lists")
        coords = {k: arrays[f"coord:{k}"] for k in dims}
        shape = tuple(len(c) for c in coords.values())
        if any(c.ndim != 1 or c.tolist() != meta["coords"][k] for k, c in coords.items()):
            raise ValueError("its coordinates differ from its metadata")
        missing = arrays["missing"]
        if missing.dtype != bool or missing.shape != shape:
            raise ValueError(f"its missing mask is {missing.dtype} {missing.shape}, not bool {shape}")
        fields = {k: arrays[f"field:{k}"] for k in meta["fields"]}
        for k, v in fields.items():
            m = meta["fields"][k]
            if str(v.dtype) != m["dtype"] or list(v.shape) != m["shape"] or v.shape[:len(shape)] != shape:
                raise ValueError(f"field {k!r} is {v.dtype} {v.shape}, recorded as {m['dtype']} {tuple(m['shape'])}")
    except ValueError as exc:
        raise ValueError(f"sweep cache {npz}: {exc}") from None
    except Exception as exc:   # unreadable, truncated, not a zip file, not JSON
        raise ValueError(f"sweep cache {npz}: unreadable ({type(exc).__name__}: {exc})") from None
    for a in list(fields.values()) + list(coords.values()) + [missing]:
        a.setflags(write=False)
    return SweepResult(dims=dims, coords=coords, fields=fields, missing=missing,
                       fixed=meta["fixed"], function=meta["function"], revision=meta["revision"],
                       key=key, from_cache=True)


def _cache_warning(message: str) -> None:
    from ..numerics.cache import CacheWarning
    warnings.warn(message, CacheWarning, stacklevel=3)


def _load_parts(parts: Path, chunks: list) -> dict:
    """The saved chunks in ``parts`` (``<index>-<sha256>.npz``) that verify; the others are removed."""
    results, ref = {}, None
    for p in sorted(parts.glob("*.npz")):
        m = re.fullmatch(r"(\d+)-([0-9a-f]{64})\.npz", p.name)
        if m is None:
            continue                               # a temporary file, or an older layout: not used
        try:
            i = int(m.group(1))
            res = _read_npz(p, m.group(2))
            if i >= len(chunks) or i in results:
                raise ValueError("not a chunk of this sweep")
            if not res or any(v.ndim == 0 or v.shape[0] != len(chunks[i]) for v in res.values()):
                raise ValueError(f"its arrays do not run over the chunk's {len(chunks[i])} points")
            form = {k: (v.dtype, v.shape[1:]) for k, v in res.items()}
            if ref is not None and form != ref:
                raise ValueError("its arrays differ in name, dtype or shape from the other chunks'")
        except Exception as exc:
            _cache_warning(f"sweep cache {p}: {exc}; removed, the chunk is computed again")
            p.unlink(missing_ok=True)
            continue
        ref = form
        results[i] = res
    return results


# -- running one chunk (also on a worker) ------------------------------------------------
def _run_chunk(function, fixed, names, values, batched):
    """Evaluate one chunk: ``values`` is a list of tuples (one per point) in the order of ``names``."""
    if batched:
        cols = {n: np.array([v[i] for v in values]) for i, n in enumerate(names)}
        out = function(**fixed, **cols)
        res = {k: np.asarray(v) for k, v in out.items()}
        for k, v in res.items():
            if v.ndim == 0 or v.shape[0] != len(values):
                raise ValueError(f"a batched point function must return arrays whose first axis runs over the "
                                 f"chunk ({len(values)} points); field {k!r} has shape {v.shape}")
        return res
    rows = [function(**fixed, **dict(zip(names, v))) for v in values]
    return {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0]}


def _function_name(function) -> str:
    mod = getattr(function, "__module__", None)
    qn = getattr(function, "__qualname__", None)
    if not mod or not qn or "<locals>" in qn or "<lambda>" in qn:
        raise ValueError("function must be a module-level function (it is sent to worker processes and "
                         f"identified by name in the cache key); got {function!r}")
    return f"{mod}:{qn}"


def _function_source(function) -> str:
    try:
        return inspect.getsource(inspect.getmodule(function))
    except (OSError, TypeError):
        return _function_name(function)


# -- executors (generators: yield (chunk index, result) as chunks finish, return {index: exception}) --
def _run_serial(tasks):
    for i, args in tasks.items():
        yield i, _run_chunk(*args)
    return {}


class ChunkLost(RuntimeError):
    """A chunk whose worker process died on every attempt (``attempts``: how many workers died running it)."""

    def __init__(self, attempts: int, how: str):
        self.attempts = attempts
        super().__init__(f"its worker died on each of {attempts} attempt(s) ({how})")


def _run_local(tasks, workers, retries):
    """A process pool.  When a worker dies the pool breaks and every chunk it held fails with it, the
    innocent with the guilty; each such chunk is then retried alone, in a pool of its own, up to
    ``retries`` times, so that a chunk that kills its worker loses nothing but itself."""
    failed = {}
    with cf.ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
        futs = {pool.submit(_run_chunk, *args): i for i, args in tasks.items()}
        for fut in cf.as_completed(futs):
            i = futs[fut]
            try:
                res = fut.result()
            except cf.process.BrokenProcessPool:
                failed[i] = 0                     # attempts alone so far (the shared one may not have run it)
                continue
            yield i, res
    failures = {}
    for i in sorted(failed):
        for attempt in range(1, retries + 1):
            with cf.ProcessPoolExecutor(max_workers=1) as pool:
                try:
                    res = pool.submit(_run_chunk, *tasks[i]).result()
                except cf.process.BrokenProcessPool:
                    continue
            yield i, res
            break
        else:
            failures[i] = ChunkLost(retries, "run alone after the shared pool broke" if retries else
                                    "no retry allowed: retries = 0")
    return failures


def _run_dask(tasks, client, key, retries):
    """Dask tasks with deterministic keys (a rescheduled task is still one result).

    When a worker dies, the scheduler counts the death against every task that worker was
    running, the innocent with the guilty, and gives a task up after ``allowed-failures`` such
    deaths.  Each chunk given up is therefore submitted once more, alone on the cluster (the next
    waits for it), so that a chunk that kills its worker loses nothing but itself; its attempts
    are the deaths counted in both rounds."""
    from distributed import as_completed, wait

    def lost(fut):
        exc = fut.exception()
        n = getattr(exc, "allowed_failures", None)       # distributed.KilledWorker: workers lost
        return (n + 1, None) if n is not None else (0, exc)

    futs = {client.submit(_run_chunk, *args, key=f"sweep-{key[:16]}-{i}", pure=False, retries=retries): i
            for i, args in tasks.items()}
    failures, given_up = {}, {}
    try:
        for fut in as_completed(list(futs)):
            i = futs[fut]
            if fut.status != "finished":
                deaths, exc = lost(fut)
                if exc is not None:
                    failures[i] = exc
                else:
                    given_up[i] = deaths
                continue
            yield i, fut.result()
    finally:
        for fut in futs:
            fut.release()
    for i in sorted(given_up):
        fut = client.submit(_run_chunk, *tasks[i], key=f"sweep-{key[:16]}-{i}-alone", pure=False, retries=retries)
        try:
            wait(fut)
            if fut.status == "finished":
                yield i, fut.result()
                continue
            deaths, exc = lost(fut)
            failures[i] = exc if exc is not None else ChunkLost(
                given_up[i] + deaths, "the Dask scheduler's allowed-failures + 1 with other chunks, then as many alone")
        finally:
            fut.release()
    return failures


# -- the public function ----------------------------------------------------------------
def sweep(function: Callable, grid: dict | None = None, *, ensemble: int | None = None, seed: int = 0,
          fixed: dict | None = None, batched: bool = False, chunk_size: int | None = None,
          workers: int | None = None, client=None, scheduler: str | None = None, cache_dir=None,
          retries: int = 1, label: str = "sweep") -> SweepResult:
    r"""Evaluate ``function`` over a parameter grid and/or a seeded ensemble.

    Parameters
    ----------
    function : callable
        A module-level function ``function(**fixed, **point) -> dict`` of output name ->
        scalar or array (the same shape at every point).  With ``batched=True`` it receives
        one 1-D array per swept parameter and returns arrays with a leading chunk axis.
    grid : dict, optional
        parameter name -> 1-D sequence of values; the sweep covers their Cartesian product.
    ensemble : int, optional
        Number of seeded members: adds the dimension ``member`` and the argument ``seed``.
    seed : int
        Root of the members' seeds (see the module docstring).
    fixed : dict, optional
        Parameters passed unchanged to every call (numbers, strings, lists; hashed).
    batched : bool
        Call the function once per chunk with arrays (see the module docstring).
    chunk_size : int, optional
        Points per task; default about four tasks per worker.
    workers : int, optional
        Local processes (default ``os.cpu_count()``); 1 runs in this process.
    client : distributed.Client, optional
        Run on this Dask cluster.
    scheduler : str, optional
        Address of a Dask scheduler to connect to (instead of ``client``).
    cache_dir : path, optional
        Where results are saved and re-used (see the module docstring).
    retries : int
        Local processes: attempts of a chunk alone in a worker of its own after the shared pool broke
        under it (a pool breaks for all its chunks when one worker dies, so the innocent are retried
        apart from the guilty).  Dask: retries of a chunk that raised; how many dead workers a chunk
        may cost is the scheduler's ``distributed.scheduler.allowed-failures``.  A chunk still lost
        is reported with the number of workers that died running it.
    label : str
        Label of the progress bar (points done / total, in the build log during a book build).

    Returns
    -------
    SweepResult
        With ``missing`` marking the points of chunks that failed every attempt (a warning
        names them); an exception raised by the function itself propagates.
    """
    from ..numerics.progress import progress, revision

    name = _function_name(function)
    grid = dict(grid or {})
    fixed = dict(fixed or {})
    coords = {}
    for k, v in grid.items():
        a = np.asarray(v)
        if a.ndim != 1 or a.size == 0:
            raise ValueError(f"grid[{k!r}] must be a non-empty 1-D sequence; got shape {a.shape}")
        coords[k] = a
    if ensemble is not None:
        ensemble = positive_int("ensemble", ensemble)
        if "member" in coords or "seed" in coords or "seed" in fixed:
            raise ValueError("with ensemble=..., 'member' and 'seed' are reserved names")
        coords["member"] = np.arange(ensemble)
    if not coords:
        raise ValueError("sweep needs a grid or an ensemble")
    clash = set(grid) & set(fixed)
    if clash:
        raise ValueError(f"parameters {sorted(clash)} are both swept and fixed")
    seed = int(seed)
    retries = positive_int("retries", retries, minimum=0)
    dims = tuple(coords)
    shape = tuple(len(coords[d]) for d in dims)
    n_points = math.prod(shape)
    if client is not None and scheduler is not None:
        raise ValueError("give either client or scheduler, not both")
    if workers is None:
        workers = os.cpu_count() or 1
    workers = positive_int("workers", workers)
    n_exec = workers if client is None and scheduler is None else 2
    if chunk_size is None:
        chunk_size = max(1, math.ceil(n_points / (4 * n_exec)))
    chunk_size = positive_int("chunk_size", chunk_size)

    member_seeds = None
    if ensemble is not None:
        member_seeds = [int(np.random.SeedSequence(seed, spawn_key=(m,)).generate_state(1, dtype=np.uint64)[0]
                            >> np.uint64(1)) for m in range(ensemble)]
    names = [d for d in dims if d != "member"] + (["seed"] if ensemble is not None else [])
    points = []
    for idx in itertools.product(*(range(s) for s in shape)):
        vals = [coords[d][i].item() for d, i in zip(dims, idx) if d != "member"]
        if ensemble is not None:
            vals.append(member_seeds[idx[-1]])
        points.append(tuple(vals))
    chunks = [points[i:i + chunk_size] for i in range(0, n_points, chunk_size)]

    key = hashlib.sha256(json.dumps({
        "function": name, "function_source": hashlib.sha256(_function_source(function).encode()).hexdigest(),
        "package": source_hash(), "coords": jsonable(coords), "ensemble": ensemble, "seed": seed,
        "fixed": jsonable(fixed), "batched": bool(batched), "chunk_size": chunk_size,
    }, sort_keys=True).encode()).hexdigest()

    cache = None if cache_dir is None else Path(cache_dir)
    if cache is not None and (cache / f"{key}.npz").exists() and (cache / f"{key}.json").exists():
        try:
            res = load_sweep(cache, key)
            if res.dims != dims or any(not np.array_equal(res.coords[d], coords[d]) for d in dims):
                raise ValueError(f"sweep cache {cache / f'{key}.npz'}: another grid than this sweep's")
        except ValueError as exc:
            _cache_warning(f"{exc}; removed, the sweep is computed again")
            for suffix in (".npz", ".json"):
                (cache / f"{key}{suffix}").unlink(missing_ok=True)
        else:
            if res.complete:
                return res
    parts = None if cache is None else cache / f"{key}.parts"
    results = {}
    if parts is not None and parts.exists():
        results = _load_parts(parts, chunks)

    fixed_call = dict(fixed)
    tasks = {i: (function, fixed_call, names, c, batched) for i, c in enumerate(chunks) if i not in results}
    done_points = sum(len(chunks[i]) for i in results)

    failures = {}

    def save_part(i, res):
        results[i] = res
        if parts is not None:
            parts.mkdir(parents=True, exist_ok=True)
            data = _npz_bytes(res)
            _write_atomic(parts / f"{i}-{hashlib.sha256(data).hexdigest()}.npz", data)

    def ticks(gen):
        # one tick per point: the bar shows points done / total
        yield from range(done_points)
        while True:
            try:
                i, res = next(gen)
            except StopIteration as stop:
                failures.update(stop.value or {})
                return
            save_part(i, res)
            yield from range(len(chunks[i]))

    own = None
    try:
        if not tasks:
            gen = iter(())
        elif client is not None or scheduler is not None:
            cl = client
            if cl is None:
                from distributed import Client
                own = cl = Client(scheduler)
            gen = _run_dask(tasks, cl, key, retries)
        elif workers == 1:
            gen = _run_serial(tasks)
        else:
            gen = _run_local(tasks, workers, retries)
        for _ in progress(ticks(gen), label, total=n_points):
            pass
    finally:
        if own is not None:
            own.close()

    # assemble
    if not results:
        raise RuntimeError(f"sweep {label!r}: no chunk finished ({len(failures)} failed: "
                           f"{next(iter(failures.values()))!r})")
    ref = results[min(results)]
    fields = {}
    for k, v in ref.items():
        fshape = v.shape[1:]
        fill = np.nan if np.issubdtype(v.dtype, np.floating) else 0
        dtype = v.dtype if np.issubdtype(v.dtype, np.number) or v.dtype == bool else v.dtype
        fields[k] = np.full((n_points,) + fshape, fill, dtype=dtype)
    missing = np.ones(n_points, dtype=bool)
    for i, res in results.items():
        sl = slice(i * chunk_size, i * chunk_size + len(chunks[i]))
        for k in fields:
            fields[k][sl] = res[k]
        missing[sl] = False
    fields = {k: v.reshape(shape + v.shape[1:]) for k, v in fields.items()}
    missing = missing.reshape(shape)
    for a in list(fields.values()) + list(coords.values()) + [missing]:
        a.setflags(write=False)
    out = SweepResult(dims=dims, coords=coords, fields=fields, missing=missing, fixed=fixed, function=name,
                      revision=revision(), key=key)
    if not out.complete:
        pts = out.missing_points()
        why = sorted({str(e) for e in failures.values()})
        warnings.warn(f"sweep {label!r}: {len(pts)} of {n_points} points missing ({len(failures)} chunk(s): "
                      f"{'; '.join(why)}): {pts[:10]}{' ...' if len(pts) > 10 else ''}", RuntimeWarning,
                      stacklevel=2)
    if cache is not None:
        out.save(cache)
        if out.complete and parts is not None and parts.exists():
            shutil.rmtree(parts, ignore_errors=True)
    return out
