"""Benchmark: ``simulate`` (its three formulations) against jitcdde, side by side, error against time.

The problem of issue 15: every follower flaps ``cos 2 pi t`` behind the leader (gamma = 1.315,
chi = 1), all gaps start at d0 = 1.20 with the leader's periodic orbit as every flyer's
history; 2 flyers over 80 periods and 40 flyers (default 20 periods, ``--t40``).  For each
tolerance rtol (atol = rtol / 100 for every solver) the script prints the wall time of one
run (the fastest of ``--repeat`` runs) and its error against a tight reference (our delay formulation at rtol 1e-13; the
collocation formulation at 1e-13 is printed beside it as the reference's own uncertainty):
the largest deviation of any gap :math:`X_{n-1}-X_n` on a grid of 4 samples per period (gaps,
not positions: a drift of the integrated leader moves every flyer alike).  Solvers are
compared at equal *error*, not equal rtol (an rtol means different things to different
methods): the last column is the time of the fastest of our runs whose error is at most that
jitcdde run's error, divided by jitcdde's time.

jitcdde (a state-dependent-delay DDE solver that compiles the equations to C) is never a
dependency of the package.  It runs in its own virtual environment, in a subprocess of this
script; create that environment once with::

    python3 -m venv /tmp/jitc-venv && /tmp/jitc-venv/bin/pip install jitcdde==1.8.3

and run::

    .venv/bin/python tests/benchmarks/bench_jitcdde.py [--jitc-python /tmp/jitc-venv/bin/python]

In jitcdde the system is the delay formulation with the earlier times as states,

    X_1' = U_1,  U_1' = gamma (2 cos^2 2 pi t - U_1^{3/2}),
    X_n' = U_n,  U_n' = gamma (2 B_n^2 - U_n^{3/2}),  B_n = cos 2 pi t - cos(2 pi t_n) e^{-(t - t_n)/chi},
    t_n' = U_n(t) / U_{n-1}(t_n)            (n = 2..N),

so U_{n-1} is read at the state-dependent time t_n; the leader is integrated too (our
``simulate`` uses the solved periodic orbit).  The history (t <= 0, the rigid translation of
the orbit) is given as cubic Hermite anchors every 0.0005 periods (interpolation error ~1e-13), and jitcdde's
``adjust_diff`` handles the jump of the followers' acceleration at t = 0.  The compile time
is printed separately; the timed run is one ``integrate`` sweep over the output grid.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

GAMMA, CHI, D0 = 1.315, 1.0, 1.20
RTOLS = [1e-10, 1e-12]
COLLOCATION_RTOLS = [1e-6, 1e-8, 1e-10, 1e-12]
REF_RTOL = 1e-13
MAX_DELAY = 2.5          # t - t_n stays below ~1.3 here; the history covers [-MAX_DELAY, 0]
ANCHOR_STEP = 0.0005


# --------------------------------------------------------------------------------------------
# jitcdde side (runs in the jitcdde environment; imports nothing from the package)
# --------------------------------------------------------------------------------------------
def jitc_worker(path: str) -> None:
    import symengine
    from jitcdde import jitcdde, t, y

    z = np.load(path)
    n, t_out = int(z["n_flyers"]), z["t_out"]
    gamma, chi = float(z["gamma"]), float(z["chi"])
    # state: X_1, U_1, then (X_n, U_n, t_n) for n = 2..N
    iX = lambda k: 0 if k == 1 else 2 + 3 * (k - 2)         # noqa: E731
    iU = lambda k: 1 if k == 1 else 3 + 3 * (k - 2)         # noqa: E731
    iT = lambda k: 4 + 3 * (k - 2)                          # noqa: E731
    V = symengine.cos(2 * symengine.pi * t)
    f = [y(iU(1)), gamma * (2 * V ** 2 - y(iU(1)) ** 1.5)]
    for k in range(2, n + 1):
        tn = y(iT(k))
        B = V - symengine.cos(2 * symengine.pi * tn) * symengine.exp(-(t - tn) / chi)
        f += [y(iU(k)), gamma * (2 * B ** 2 - y(iU(k)) ** 1.5), y(iU(k)) / y(iU(k - 1), tn)]
    tc = time.perf_counter()
    dde = jitcdde(f, max_delay=float(z["max_delay"]), verbose=False)
    dde.compile_C(simplify=False, do_cse=False, chunk_size=100, verbose=False)
    compile_s = time.perf_counter() - tc
    out = {"compile_s": compile_s, "runs": {}}
    for rtol in [float(r) for r in z["rtols"]]:
        wall = np.inf
        for _ in range(int(z["repeat"])):          # the fastest of a few runs (the machine is shared)
            dde.purge_past()
            for tk, yk, dk in zip(z["past_t"], z["past_y"], z["past_dy"]):
                dde.add_past_point(float(tk), yk, dk)
            dde.set_integration_parameters(rtol=rtol, atol=rtol * 1e-2, first_step=1e-3, min_step=1e-12,
                                           max_step=0.1)
            dde.adjust_diff()
            t0 = time.perf_counter()
            Y = np.array([dde.integrate(float(tk)) for tk in t_out])
            wall = min(wall, time.perf_counter() - t0)
        X = Y[:, [iX(k) for k in range(1, n + 1)]].T
        np.save(f"{path}.X{rtol:.0e}.npy", X)
        out["runs"][f"{rtol:.0e}"] = wall
    Path(f"{path}.json").write_text(json.dumps(out))


# --------------------------------------------------------------------------------------------
# our side
# --------------------------------------------------------------------------------------------
def history_anchors(L, n, d0):
    """(t, state, derivative) anchors of the rigid-translation history on [-MAX_DELAY, 0]."""
    tt = np.unique(np.concatenate([np.arange(-MAX_DELAY, 0.0, ANCHOR_STEP), [0.0]]))
    U, dU, X = L.U(tt), L.dU(tt), L.X(tt)
    T = L.earlier_time(tt, d0)
    dT = U / L.U(T)
    cols, dcols = [X, U], [U, dU]
    for k in range(2, n + 1):
        cols += [X - (k - 1) * d0, U, T]
        dcols += [U, dU, dT]
    return tt, np.array(cols).T, np.array(dcols).T


def gaps_of(X):
    """Gaps X_{n-1} - X_n, shape (N - 1, len t), from positions of shape (N, len t)."""
    return X[:-1] - X[1:]


def gaps(res, t_out):
    return gaps_of(res.X(np.minimum(t_out, res.t_end)))


def run_case(ff, L, n, t_end, jitc_python, workdir, ours=("iterative", "delay", "collocation"), repeat=3):
    t_out = np.arange(0.0, t_end + 1e-12, 0.25)
    print(f"\n=== {n} flyers, {t_end:g} periods, gamma = {GAMMA}, chi = {CHI}, d0 = {D0} "
          f"(atol = rtol / 100 throughout) ===", flush=True)
    ref = ff.simulate(L, ff.Flapping.cosine(), n, t_end, gaps=D0, chi=CHI, formulation="delay",
                      rtol=REF_RTOL, atol=REF_RTOL * 1e-2)
    ref_c = ff.simulate(L, ff.Flapping.cosine(), n, t_end, gaps=D0, chi=CHI, formulation="collocation",
                        rtol=REF_RTOL, atol=REF_RTOL * 1e-2)
    t_cmp = t_out[t_out <= min(ref.t_end, ref_c.t_end)]
    Gref = gaps(ref, t_cmp)
    print(f"reference: delay at rtol {REF_RTOL:g} ({ref.wall_time:.2f} s, outcome {ref.outcome.value}, "
          f"t_end {ref.t_end:g}); collocation at {REF_RTOL:g} differs by "
          f"{np.max(np.abs(gaps(ref_c, t_cmp) - Gref)):.1e}", flush=True)
    rows = []
    plan = [(r, f) for r in RTOLS for f in ("iterative", "delay") if f in ours]
    plan += [(r, "collocation") for r in COLLOCATION_RTOLS if "collocation" in ours]
    for rtol, form in plan:
        runs = [ff.simulate(L, ff.Flapping.cosine(), n, t_end, gaps=D0, chi=CHI, formulation=form, rtol=rtol,
                            atol=rtol * 1e-2) for _ in range(repeat)]
        r, wall = runs[0], min(q.wall_time for q in runs)
        err = np.max(np.abs(gaps(r, t_cmp) - Gref))
        rows.append((rtol, f"simulate {form}", wall, err))
        print(f"  {form} rtol {rtol:.0e}: {wall:.3f} s (fastest of {repeat}), error {err:.2e}", flush=True)
    jitc = None
    if jitc_python:
        past_t, past_y, past_dy = history_anchors(L, n, D0)
        path = str(Path(workdir) / f"case{n}.npz")
        np.savez(path, n_flyers=n, t_out=t_out, gamma=GAMMA, chi=CHI, rtols=np.array(RTOLS), past_t=past_t,
                 past_y=past_y, past_dy=past_dy, max_delay=MAX_DELAY, repeat=repeat)
        proc = subprocess.run([jitc_python, __file__, "--worker", path], capture_output=True, text=True)
        if proc.returncode != 0:
            print("jitcdde worker failed:\n" + proc.stderr[-3000:])
        else:
            jitc = json.loads(Path(f"{path}.json").read_text())
            for rtol in RTOLS:
                X = np.load(f"{path}.X{rtol:.0e}.npy")[:, :t_cmp.size]
                rows.append((rtol, "jitcdde", jitc["runs"][f"{rtol:.0e}"], float(np.max(np.abs(gaps_of(X) - Gref)))))
    print(f"{'rtol':>7} | {'solver':<22} | {'time [s]':>9} | {'max gap error':>13} | ours at <= this error / jitcdde")
    ours = [(w, e, s) for (_, s, w, e) in rows if s != "jitcdde"]
    for (r, s, w, e) in sorted(rows, key=lambda row: (row[1], -row[0])):
        ratio = ""
        if s == "jitcdde":
            ok = [(w2, s2) for (w2, e2, s2) in ours if e2 <= e]
            if ok:
                w2, s2 = min(ok)
                ratio = f"{w2 / w:6.2f} ({s2.split()[-1]}, {w2:.3f} s)"
            else:
                ratio = "none of ours reaches it"
        print(f"{r:7.0e} | {s:<22} | {w:9.3f} | {e:13.2e} | {ratio}")
    if jitc:
        print(f"(jitcdde compile time, not included above: {jitc['compile_s']:.1f} s)")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--jitc-python", default="/tmp/jitc-venv/bin/python",
                   help="python of the environment with jitcdde ('' to run our solvers only)")
    p.add_argument("--flyers", type=int, nargs="+", default=[2, 40])
    p.add_argument("--t2", type=float, default=80.0, help="periods of the 2-flyer run")
    p.add_argument("--t40", type=float, default=20.0, help="periods of the runs with more flyers")
    p.add_argument("--ours", nargs="+", default=["iterative", "delay", "collocation"],
                   help="our formulations to time (the delay one is always the reference)")
    p.add_argument("--repeat", type=int, default=3, help="timed runs per solver and tolerance (the fastest counts)")
    p.add_argument("--worker", help=argparse.SUPPRESS)
    own = Path(sys.argv[0]).resolve() == Path(__file__).resolve()     # not when run by run_benchmarks.py
    a = p.parse_args(None if own else [])
    if a.worker:
        jitc_worker(a.worker)
        return
    jp = a.jitc_python
    if jp and not Path(jp).exists():
        print(f"{jp} not found: create it with the command in this script's docstring; running our solvers only")
        jp = ""
    import flapping_formations as ff
    L = ff.solve_leader(GAMMA)
    with tempfile.TemporaryDirectory() as wd:
        for n in a.flyers:
            run_case(ff, L, n, a.t2 if n == 2 else a.t40, jp, wd, tuple(a.ours), max(1, a.repeat))


if __name__ == "__main__":
    main()
