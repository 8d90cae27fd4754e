"""The verified disk cache of derived artifacts (used by book builds) gives back what was derived,
and never uses an entry that does not verify (``flapping_formations.numerics.cache``).

Each case runs in fresh interpreters: one derives with an empty cache folder (and writes
it), a second one reads the folder.  The reference is the first process's own,
freshly derived objects.
"""

import json
import os
import subprocess
import sys
import textwrap

DUMP = textwrap.dedent("""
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
    json.dump(out, sys.stdout)
""")


def _run(cache, code=DUMP):
    env = dict(os.environ, FLAPPING_FORMATIONS_CACHE=str(cache))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout) if proc.stdout.strip() else None


def test_cached_derivations_and_functions_equal_the_fresh_ones(tmp_path):
    cold = _run(tmp_path)                     # derives, lambdifies, writes the cache
    assert list((tmp_path / "refs" / "symbolic").iterdir()) and list((tmp_path / "refs" / "numeric").iterdir())
    warm = _run(tmp_path)                     # reads it
    # the same expression trees, node for node (srepr), not merely equal values
    assert warm["forms"] == cold["forms"]
    for name, (re, im, origin) in cold["values"].items():
        wre, wim, worigin = warm["values"][name]
        assert abs(wre - re) <= 1e-13 * max(1, abs(re)) and abs(wim - im) <= 1e-13 * max(1, abs(im)), name
    # the warm process compiled the cached source instead of lambdifying again
    assert all(v[2].startswith("<flapping_formations.symbolic.numeric") for v in warm["values"].values())
    assert not any(v[2].startswith("<flapping_formations.symbolic.numeric") for v in cold["values"].values())


SMALL = textwrap.dedent("""
    import json, sys
    import sympy as sp
    from flapping_formations import symbolic
    from flapping_formations.symbolic import solo
    forms = sp.srepr(solo.kinematics()["t2"])
    name = sorted(solo.derived())[0]
    rec = symbolic.derived(name)
    f = symbolic.numeric(name)
    x = [2 if a.is_integer else 0.7 for a in rec.args]
    json.dump({"forms": forms, "value": complex(f(*x)).real, "origin": f.__code__.co_filename}, sys.stdout)
""")


def test_tampered_entries_are_never_used(tmp_path):
    """Every stored entry edited (code injected into the lambdified source, pickles altered): none is used."""
    cold = _run(tmp_path, SMALL)
    assert _run(tmp_path, SMALL)["origin"].startswith("<flapping_formations.symbolic.numeric")   # read when sound
    marker = tmp_path / "executed"
    n_numeric = 0
    for obj in (tmp_path / "objects").iterdir():
        data = obj.read_bytes()
        head, payload = data.split(b"\n", 1)
        if json.loads(head)["kind"] == "numeric":
            meta = json.loads(payload)
            meta["source"] = f"open({str(marker)!r}, 'w').close()\n" + meta["source"]
            payload = json.dumps(meta).encode()
            n_numeric += 1
        else:
            payload = payload[:-1] + bytes([payload[-1] ^ 1])
        obj.write_bytes(head + b"\n" + payload)
    assert n_numeric >= 1
    warm = _run(tmp_path, SMALL)
    assert not marker.exists(), "an unverified cache file was executed"
    assert warm["forms"] == cold["forms"] and warm["value"] == cold["value"]
    assert not warm["origin"].startswith("<flapping_formations.symbolic.numeric")   # lambdified afresh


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
