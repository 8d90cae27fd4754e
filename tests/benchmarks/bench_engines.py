#!/usr/bin/env python
"""Benchmark: each run type of the package, this source tree against another one, side by side.

    python tests/benchmarks/bench_engines.py --vs OLD_SRC [--repeat 5] [--json FILE]

``OLD_SRC`` is the ``src`` folder of another checkout (e.g. ``git worktree add /tmp/old <rev>``).
Every case runs in a fresh interpreter for each tree (``PYTHONPATH`` set to that tree), the two
trees alternating, ``--repeat`` times; the case times only its call (the leader and other
set-up are built before the clock starts) in processor seconds of its own process (BLAS at
one thread: other processes on a shared machine then slow it less than they slow the wall
clock).  Every module of the package (but its symbolic, errata and plotting layers) and of SciPy
that a run may need is imported before the clock starts: ``import flapping_formations`` leaves
them to the first run that needs them, and a timed first call would count their import as the
engine's speed.  Each prints the result's checksum, so the two trees are seen to compute the
same thing.  Printed: the median time of each tree, their ratio new/old and
whether the checksums agree (to 1e-9 relative).  A ratio above 1.10 is flagged.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve()
NEW_SRC = HERE.parents[2] / "src"

# Each case: set-up code, then the timed expression; names that moved between layouts are
# imported through _imp (the old flat layout or the new folders).
PRELUDE = """
import importlib, time, json, numpy as np
import flapping_formations as ff
def _imp(*names):
    for n in names:
        try:
            return importlib.import_module("flapping_formations." + n)
        except ImportError:
            pass
    raise ImportError(names)
import pkgutil
for _m in pkgutil.walk_packages(ff.__path__, "flapping_formations."):   # imported before any clock
    if not any(k in _m.name for k in (".symbolic", ".errata", ".plotting", ".figures", ".plots")):
        importlib.import_module(_m.name)
import scipy.integrate, scipy.interpolate, scipy.linalg, scipy.optimize, scipy.special
def _kw(f, new, old, value):     # a keyword renamed between the trees (issue 24's vocabulary)
    import inspect
    return {new if new in inspect.signature(f).parameters else old: value}
"""

CASES = {
    "simulate collocation (5 flyers, 10 periods)": (
        "L = ff.solve_leader(1.0); S = ff.separation_flapping(L, 0.5, 1.0, 5); g = [0.5 + 1e-3, 0.5, 0.5, 0.5]",
        "r = ff.simulate(L, S, 5, 10.0, gaps=g, formulation='collocation'); out = r.gaps(np.linspace(0, r.t_end, 101))"),
    "simulate iterative (5 flyers, 10 periods)": (
        "L = ff.solve_leader(1.0); S = ff.separation_flapping(L, 0.5, 1.0, 5); g = [0.5 + 1e-3, 0.5, 0.5, 0.5]",
        "r = ff.simulate(L, S, 5, 10.0, gaps=g, formulation='iterative'); out = r.gaps(np.linspace(0, r.t_end, 101))"),
    "simulate delay (5 flyers, 10 periods)": (
        "L = ff.solve_leader(1.0); S = ff.separation_flapping(L, 0.5, 1.0, 5); g = [0.5 + 1e-3, 0.5, 0.5, 0.5]",
        "r = ff.simulate(L, S, 5, 10.0, gaps=g, formulation='delay'); out = r.gaps(np.linspace(0, r.t_end, 101))"),
    "simulate_batch (64 members, 3 flyers, 10 periods)": (
        "L = ff.solve_leader(1.0); S = ff.separation_flapping(L, 0.5, 1.0, 3);"
        " B = _imp('solvers.batch', 'batch'); g = 0.5 + np.linspace(-1e-3, 1e-3, 64)[:, None] * [1.0, 0.0]",
        "r = B.simulate_batch(L, S, 3, 10.0, gaps=g, t_eval=np.linspace(0, 10, 11)); out = r.gaps"),
    "passive chain of 40 (20 periods)": (
        "L = ff.solve_leader(1.315); lat = ff.passive_lattice(L, 1.0, 40)",
        "r = ff.chain_run(lat, 1e-3, 20.0); out = r.peak"),
    "passive lattice shooting (12 flyers)": (
        "L = ff.solve_leader(1.315)",
        "lat = ff.passive_lattice(L, 1.0, 12); out = lat.gap"),
    "ring Floquet (6 flyers, Bloch modes)": (
        "L = ff.solve_leader(1.0); st = ff.passive_ring(L, 1.0, 6, 6 * 0.7)",
        "b = ff.ring_stability(st); out = np.abs(b.multipliers)"),
    "Floquet map (2 signs x 40 gaps x 5 chi)": (
        "L = ff.solve_leader(1.0)",
        "m = ff.floquet_map(L, np.linspace(0.05, 2.0, 40), [0.3, 0.6, 1.0, 2.0, 5.0]); out = m.max_abs"),
    "robustness ensemble (in phase, 2 x 16 members)": (
        "pass",
        "r = ff.noise_outcomes('in-phase', [0.05, 0.2], d=0.3, n_members=16, t_end=10.0); out = r.p_loss"),
    "delayed stability (thrust_delay = 0.1)": (
        "L = ff.solve_leader(1.0)",
        "r = ff.delayed_stability(L, 0.5, 1.0, 1, **_kw(ff.delayed_stability, 'thrust_delay', 'tau', 0.1));"
        " out = np.abs(r.multipliers)"),
}


# results that differ from the older trees' on purpose: the commit that changed them, and why
NAMED = {"passive chain of 40 (20 periods)":
         "9136c40: a collision is the gap closing, not a gap below 4hU; the colliding flyer's peak grows"}


# cases of a tenth of a second: one call is at the mercy of a shared machine's jitter, so each
# process times the call this many times and keeps its fastest (none of them caches its result)
INNER = {"ring Floquet (6 flyers, Bloch modes)": 7, "Floquet map (2 signs x 40 gaps x 5 chi)": 7,
         "delayed stability (thrust_delay = 0.1)": 7}


def _script(setup, timed, inner=1):
    return (PRELUDE + setup + "\n" + "dt = float('inf')\n" + f"for _ in range({inner}):\n"
            + "    t0 = time.process_time()\n" + "".join(f"    {line}\n" for line in timed.splitlines())
            + "    dt = min(dt, time.process_time() - t0)\n"
            + "a = np.asarray(out, dtype=float).ravel(); a = a[np.isfinite(a)]\n"
            + "print(json.dumps({'seconds': dt, 'sum': float(np.sum(np.abs(a))), 'n': int(a.size)}))\n")


def run(src: Path, code: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), FLAPPING_FORMATIONS_CACHE="", MPLBACKEND="Agg",
               OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.pop("FLAPPING_FORMATIONS_CACHE")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=900)
    if out.returncode:
        raise RuntimeError(f"case failed with PYTHONPATH={src}:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _revision(src: Path) -> str:
    """The commit a tree is checked out at (``+changes`` when its tracked files differ), if it is a checkout."""
    def git(*a):
        return subprocess.run(["git", "-C", str(src), *a], capture_output=True, text=True).stdout.strip()
    rev = git("rev-parse", "--short", "HEAD")
    if not rev:
        return "not a git checkout"
    return rev + ("+changes" if git("status", "--porcelain", "--untracked-files=no", "--", ".") else "")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vs", type=Path, required=True, help="the other tree's src folder")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", help="run the cases whose name contains this text")
    ap.add_argument("--json", type=Path, help="write the measurements here")
    args = ap.parse_args(argv)
    rows = []
    print(f"new: {NEW_SRC} ({_revision(NEW_SRC)})\nold: {args.vs} ({_revision(args.vs)})\n")
    print(f"{'case':52} {'old CPU s':>10} {'new CPU s':>10} {'new/old':>8}  same result")
    for name, (setup, timed) in CASES.items():
        if args.only and args.only not in name:
            continue
        code = _script(setup, timed, INNER.get(name, 1))
        old, new = [], []
        for i in range(args.repeat):          # alternate: a drift of the machine hits both alike
            first, second = ((args.vs, old), (NEW_SRC, new)) if i % 2 == 0 else ((NEW_SRC, new), (args.vs, old))
            for src, bucket in (first, second):
                bucket.append(run(src, code))
        to, tn = statistics.median(r["seconds"] for r in old), statistics.median(r["seconds"] for r in new)
        so, sn = old[0]["sum"], new[0]["sum"]
        same = old[0]["n"] == new[0]["n"] and abs(so - sn) <= 1e-9 * max(abs(so), abs(sn), 1e-300)
        flag = "  SLOWER" if tn / to > 1.10 else ""
        verdict = "yes" if same else (f"no, named ({NAMED[name]})" if name in NAMED else "NO")
        print(f"{name:52} {to:10.3f} {tn:10.3f} {tn / to:8.2f}  {verdict}{flag}", flush=True)
        rows.append(dict(case=name, old=[r["seconds"] for r in old], new=[r["seconds"] for r in new],
                         ratio=tn / to, same_result=same))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
