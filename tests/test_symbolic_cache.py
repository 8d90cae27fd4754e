"""The verified disk cache of derived artifacts (used by book builds) gives back what was derived,
holds data only, and never uses an entry that does not verify (``flapping_formations.numerics.cache``).

Each case runs in fresh interpreters: one derives with an empty cache folder (and writes
it), a second one reads the folder.  The reference is the first process's own,
freshly derived objects.  The attacks: entries replaced by pickles (or by trees naming other
callables) whose checksums are recomputed, as a forger would; a folder that cannot be written.
"""

import hashlib
import json
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import textwrap
import warnings
from pathlib import Path

import pytest

from _users import as_user, unavailable

# counts the derivations a process computed (the others came from the cache)
COUNT = textwrap.dedent("""
    from flapping_formations.numerics import cache as _C
    _computed, _requested = [], []
    _orig_cached = _C.cached
    def _counting(kind, k, compute, encode, decode):
        _requested.append(k)
        def c():
            _computed.append(kind)
            return compute()
        return _orig_cached(kind, k, c, encode, decode)
    _C.cached = _counting
""")

DUMP = COUNT + textwrap.dedent("""
    import json, sys
    import numpy as np
    import sympy as sp
    from flapping_formations import symbolic
    from flapping_formations.symbolic import solo, separation, stability

    funcs = [solo.expansion, solo.quasi_steady, solo.composite, solo.kinematics, solo.dimensional,
             separation.leading_order, separation.first_order, stability.linearisation, stability.hill,
             stability.emergent, stability.printed, solo.derived, separation.derived, stability.derived]

    def form(obj):
        if isinstance(obj, dict):
            return {str(k): form(v) for k, v in obj.items()}
        if isinstance(obj, (list, tuple)):
            return [form(v) for v in obj]
        if isinstance(obj, symbolic.Derived):
            return {"expr": sp.srepr(obj.expr), "args": [sp.srepr(a) for a in obj.args]}
        return sp.srepr(obj) if isinstance(obj, sp.Basic) else repr(obj)

    out = {"forms": {f"{f.__module__}.{f.__qualname__}": form(f()) for f in funcs}}
    rng = np.random.default_rng(7)
    values = {}
    for name in sorted(symbolic.registry()):
        f = symbolic.numeric(name)
        rec = symbolic.derived(name)
        for _try in range(200):     # a point inside the expression's domain of real values
            x = [int(rng.integers(1, 6)) if a.is_integer else rng.uniform(0.1, 2.0) for a in rec.args]
            if rec.domain is None or bool(rec.domain.subs(dict(zip(rec.args, x)))):
                break
        values[name] = [complex(f(*x)).real, complex(f(*x)).imag, f.__code__.co_filename]
    out["values"] = values
    out["computed"] = _computed
    json.dump(out, sys.stdout)
""")


def _run(cache, code=None, *, user=None, stderr=False):
    env = dict(os.environ, FLAPPING_FORMATIONS_CACHE=str(cache))
    argv = [sys.executable, "-c", DUMP if code is None else code]
    if user:
        argv = as_user(argv, user)
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout) if proc.stdout.strip() else None
    return (out, proc.stderr) if stderr else out


def test_cached_derivations_and_functions_equal_the_fresh_ones(tmp_path):
    cold = _run(tmp_path)                     # derives, lambdifies, writes the cache
    assert list((tmp_path / "refs" / "symbolic").iterdir())
    warm = _run(tmp_path)                     # reads it
    # the same expression trees, node for node (srepr), not merely equal values
    assert warm["forms"] == cold["forms"]
    for name, (re, im, origin) in cold["values"].items():
        wre, wim, worigin = warm["values"][name]
        assert abs(wre - re) <= 1e-13 * max(1, abs(re)) and abs(wim - im) <= 1e-13 * max(1, abs(im)), name
    # the warm process derived nothing: every derivation came from the cache (as data)
    assert "symbolic" in cold["computed"] and "symbolic" not in warm["computed"], warm["computed"]
    # no lambdified code is stored: nothing in the cache is ever compiled
    assert not (tmp_path / "refs" / "numeric").exists()
    for obj in (tmp_path / "objects").iterdir():
        head, payload = obj.read_bytes().split(b"\n", 1)
        json.loads(payload)                   # every entry is JSON
        assert b"lambdifygenerated" not in payload and b"def " not in payload


SMALL = COUNT + textwrap.dedent("""
    import json, sys
    import sympy as sp
    from flapping_formations import symbolic
    from flapping_formations.symbolic import solo
    forms = [sp.srepr(solo.kinematics()["t2"]), sp.srepr(solo.expansion())]
    name = sorted(solo.derived())[0]
    rec = symbolic.derived(name)
    f = symbolic.numeric(name)
    x = [2 if a.is_integer else 0.7 for a in rec.args]
    json.dump({"forms": forms, "value": complex(f(*x)).real, "computed": _computed, "requested": _requested},
              sys.stdout)
""")


class _Payload:
    """Unpickling it would create ``marker``: the forger's code."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _forge(root: Path, kind: str, payload_for, *, only=None, changed=False) -> int:
    """Replace every entry of ``kind`` (or the one named ``only``) by ``payload_for(old payload)``, with
    the checksum and name a forger recomputes (so that the entry verifies); returns how many were
    forged (``changed``: counting, and rewriting, only entries whose payload the attack alters)."""
    n = 0
    for ref in (root / "refs" / kind).iterdir():
        if only is not None and ref.name != only:
            continue
        obj = root / "objects" / ref.read_text().strip()
        head, payload = obj.read_bytes().split(b"\n", 1)
        if changed and payload_for(payload) == payload:
            continue
        data = head + b"\n" + payload_for(payload)
        digest = hashlib.sha256(data).hexdigest()
        (root / "objects" / digest).write_bytes(data)
        ref.write_text(digest)
        n += 1
    return n


def test_forged_entries_never_run_code_and_are_derived_again(tmp_path):
    """Item 1 of the trust issue: a forged entry (a pickle whose checksum the forger recomputed, or a
    tree naming a callable that is not a SymPy class) runs nothing; the artifact is derived again."""
    cold = _run(tmp_path, SMALL)
    warm = _run(tmp_path, SMALL)
    assert warm["forms"] == cold["forms"] and not warm["computed"]          # read when sound
    marker = tmp_path / "executed"
    assert _forge(tmp_path, "symbolic", lambda _: pickle.dumps(_Payload(str(marker)))) >= 1
    forged, err = _run(tmp_path, SMALL, stderr=True)
    assert not marker.exists(), "a cache entry was executed"
    assert forged["forms"] == cold["forms"] and forged["value"] == cold["value"]
    assert forged["computed"], "the forged entries were not derived again"
    assert "CacheWarning" in err and "cannot be used" in err, err[-2000:]
    # rewritten by that run as data; now trees that name other callables or smuggle code in names
    attacks = [lambda p: p.replace(b'"Symbol"', b'"eval"', 1),
               lambda p: p.replace(b'["Symbol", "', b'["Symbol", "__import__(\'os\').system(\'touch x\')', 1),
               lambda p: p.replace(b'"Add"', b'"sympify"', 1),
               lambda p: b'{"format": 2, "value": {"sympy": ["Add", "open(\'%s\', \'w\')"]}}' % str(marker).encode()]
    # each attack on an entry of its own (one it changes), all refused in one process; the entries
    # attacked are ones the process asks the cache for (an entry that only fed another one's
    # derivation is never read once that one is stored, so forging it would prove nothing)
    free = sorted(set(warm["requested"]) & {ref.name for ref in (tmp_path / "refs" / "symbolic").iterdir()})
    assert len(free) >= len(attacks), free
    for attack in attacks:
        name = next(n for n in free if _forge(tmp_path, "symbolic", attack, only=n, changed=True))
        free.remove(name)
    again = _run(tmp_path, SMALL)
    assert not marker.exists() and again["forms"] == cold["forms"] and again["value"] == cold["value"]
    assert len(again["computed"]) >= len(attacks), "a forged entry was used instead of being derived again"


def test_data_form_round_trip_and_rejections():
    import sympy as sp

    from flapping_formations import symbolic as S
    t, g = sp.Symbol("t", real=True), sp.Symbol("gamma", positive=True)
    f = sp.Function("X1")
    value = {"a": S.Derived("a", sp.exp(-sp.I * sp.pi * t) / (3 * g + sp.Rational(1, 8)), (t, g), "text"),
             7: (sp.Derivative(f(t), t), [sp.Matrix([[t, 1], [0, g]]), None, True, "s", 12345678901234567890]),
             "d": sp.Dummy("x", positive=True) + sp.cos(t) ** 2}
    data = S._encode(value)
    assert data is not None
    back = S._decode(data)
    assert S._to_data(back) == S._to_data(value) and back["a"].args == (t, g)
    assert S._encode({"x": object()}) is None and S._encode(sp.Float(0.5)) is None   # not data: memory only
    for text in ['{"format": 2, "value": {"sympy": ["Symbol", "x y", {}]}}',          # not an identifier
                 '{"format": 2, "value": {"sympy": ["Symbol", "x", {"real": "yes"}]}}',
                 '{"format": 2, "value": {"sympy": ["Tuple", ["Integer", "1e9"]]}}',
                 '{"format": 2, "value": {"sympy": ["lambdify", ["Integer", "1"]]}}',
                 '{"format": 2, "value": {"sympy": ["S", "Integers", "x"]}}', '{"format": 1, "value": null}',
                 '{"format": 2, "value": {"sympy": ["Apply", "f", "x"]}}', '[]']:
        with pytest.raises(ValueError):
            S._decode(text.encode())


def test_unwritable_cache_costs_only_time(tmp_path, monkeypatch):
    """Item 6: a cache folder that cannot be written (here: its subfolders are files) gives one
    warning and the artifacts computed; nothing fails."""
    from flapping_formations.numerics import cache as _cache
    monkeypatch.setenv("FLAPPING_FORMATIONS_CACHE", str(tmp_path))
    monkeypatch.setattr(_cache, "_warned", set())
    for sub in ("locks", "objects", "refs"):
        (tmp_path / sub).write_text("not a folder")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert _cache.cached("test", "k1", lambda: b"one", bytes, bytes) == b"one"
        assert _cache.cached("test", "k2", lambda: b"two", bytes, bytes) == b"two"
    lines = [str(w.message) for w in caught if issubclass(w.category, _cache.CacheWarning)]
    assert len(lines) == 1 and "cannot be written" in lines[0] and str(tmp_path) in lines[0], lines


@pytest.mark.skipif(bool(unavailable()), reason=unavailable() or "")
def test_read_only_cache_as_another_user():
    """Item 6: a cache another user owns (read-only for this one): the derivations are read from it,
    nothing is written, no PermissionError; one warning line."""
    root = Path(tempfile.mkdtemp(prefix="ff-ro-cache-"))
    try:
        os.chmod(root, 0o755)
        cold = _run(root, SMALL)                          # written by root
        for p in [root, *root.rglob("*")]:
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
        before = sorted(str(p) for p in root.rglob("*"))
        out, err = _run(root, SMALL, user="nobody", stderr=True)
        assert out["forms"] == cold["forms"] and out["value"] == cold["value"]
        assert not out["computed"], "the readable entries were not used"
        assert err.count("CacheWarning") == 1 and "cannot be written" in err and "Traceback" not in err, err
        assert sorted(str(p) for p in root.rglob("*")) == before
    finally:
        shutil.rmtree(root, ignore_errors=True)


def test_errata_checks_are_cached_as_data(tmp_path, monkeypatch):
    """The errata checks' entry (errata.stored) is JSON; a forged pickle there runs nothing."""
    from flapping_formations.errata import stored
    from flapping_formations.errata.registry import Check
    from flapping_formations.numerics import cache as _cache
    monkeypatch.setenv("FLAPPING_FORMATIONS_CACHE", str(tmp_path))
    import numpy as np
    checks = [Check(key="k", where="Eq. 1", claim="$x$", verdict="agrees", evidence="e", chapter="c",
                    numbers={"a": np.float64(1.5), "b": {"c": [1, True, None, float("nan")]}, "n": np.int64(3),
                             "errors": {0.5: (1, 2.0)}})]
    calls = []

    def compute():
        calls.append(1)
        return checks

    get = lambda: _cache.cached("errata", "key", compute, stored.checks_to_json, stored.checks_from_json)  # noqa: E731
    get()
    back = get()
    assert len(calls) == 1 and back[0].numbers["a"] == 1.5 and back[0].numbers["n"] == 3
    assert back[0].key == "k" and back[0].numbers["b"]["c"][:3] == [1, True, None]
    assert repr(back[0].numbers["a"]) == "np.float64(1.5)" and back[0].numbers["errors"] == {0.5: (1, 2.0)}
    marker = tmp_path / "executed"
    _forge(tmp_path, "errata", lambda _: pickle.dumps(_Payload(str(marker))))
    with pytest.warns(_cache.CacheWarning, match="cannot be used"):
        again = get()
    assert not marker.exists() and len(calls) == 2 and again[0].key == "k"


def test_cache_verification_unit(tmp_path, monkeypatch):
    from flapping_formations.numerics import cache as _cache
    monkeypatch.setenv("FLAPPING_FORMATIONS_CACHE", str(tmp_path))
    src = tmp_path / "source.py"
    src.write_text("x = 1\n")
    k1, k2 = _cache.key("one", [src]), _cache.key("two", [src])
    assert k1 != k2 and src.resolve() in _cache.used_files()
    calls = []
    value = _cache.cached("test", k1, lambda: calls.append(1) or b"payload-1", bytes, bytes)
    assert value == b"payload-1" and _cache.load("test", k1) == b"payload-1"
    assert _cache.cached("test", k1, lambda: calls.append(1) or b"other", bytes, bytes) == b"payload-1"
    assert len(calls) == 1                                       # read, not computed again
    _cache.store("test", k2, b"payload-2")
    ref1, ref2 = tmp_path / "refs" / "test" / k1, tmp_path / "refs" / "test" / k2
    # a reference pointing at another key's (valid) entry: the header does not match
    ref1.write_text(ref2.read_text())
    assert _cache.load("test", k1) is None
    # an entry whose bytes no longer hash to its name
    obj2 = tmp_path / "objects" / ref2.read_text()
    obj2.write_bytes(obj2.read_bytes() + b"x")
    assert _cache.load("test", k2) is None and not obj2.exists()   # discarded
    ref1.write_text("../../../etc/passwd")                          # a malformed reference
    assert _cache.load("test", k1) is None
    # the source changed: another key
    src.write_text("x = 2\n")
    assert _cache.key("one", [src]) != k1
    monkeypatch.delenv("FLAPPING_FORMATIONS_CACHE")
    assert _cache.cached("test", k1, lambda: b"fresh", bytes, bytes) == b"fresh"     # cache off: computed
