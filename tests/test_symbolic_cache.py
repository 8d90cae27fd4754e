"""The disk cache of the symbolic derivations (used by book builds) gives back what was derived.

Each case runs in fresh interpreters: one derives with an empty cache folder (and writes
it), a second one reads the folder.  The reference is the first process's own,
freshly derived objects.
"""

import json
import os
import pickle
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
        x = [int(rng.integers(1, 6)) if a.is_integer else rng.uniform(0.1, 2.0) for a in rec.args]
        values[name] = [complex(f(*x)).real, complex(f(*x)).imag, f.__code__.co_filename]
    out["values"] = values
    json.dump(out, sys.stdout)
""")


def _run(cache, code=DUMP):
    env = dict(os.environ, FLAPPING_FORMATIONS_SYMBOLIC_CACHE=str(cache))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout) if proc.stdout.strip() else None


def test_cached_derivations_and_functions_equal_the_fresh_ones(tmp_path):
    cold = _run(tmp_path)                     # derives, lambdifies, writes the cache
    assert any(p.suffix == ".pkl" for p in tmp_path.iterdir())
    assert any(p.name.startswith("numeric.") for p in tmp_path.iterdir())
    warm = _run(tmp_path)                     # reads it
    # the same expression trees, node for node (srepr), not merely equal values
    assert warm["forms"] == cold["forms"]
    for name, (re, im, origin) in cold["values"].items():
        wre, wim, worigin = warm["values"][name]
        assert abs(wre - re) <= 1e-13 * max(1, abs(re)) and abs(wim - im) <= 1e-13 * max(1, abs(im)), name
    # the warm process compiled the cached source instead of lambdifying again
    assert all(v[2].startswith("<flapping_formations.symbolic.numeric") for v in warm["values"].values())
    assert not any(v[2].startswith("<flapping_formations.symbolic.numeric") for v in cold["values"].values())


def test_cache_entries_are_read_from_disk_and_bad_ones_rederived(tmp_path):
    _run(tmp_path, "from flapping_formations.symbolic import solo; solo.kinematics()")
    (entry,) = [p for p in tmp_path.glob("*solo.kinematics-*.pkl")]
    entry.write_bytes(pickle.dumps({"marker": 1}))
    code = "import json; from flapping_formations.symbolic import solo; print(json.dumps(sorted(solo.kinematics())))"
    assert _run(tmp_path, code) == ["marker"]          # read from disk, not derived
    entry.write_bytes(b"not a pickle")
    keys = _run(tmp_path, code)                          # unreadable: derived again
    assert "marker" not in keys and len(keys) > 1
