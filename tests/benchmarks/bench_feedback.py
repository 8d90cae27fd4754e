"""The controlled chain on the chain engine: time against chain length, and its error by step halving.

Chains of N = 10, 100, 1000 (and with ``--sizes`` 10000) followers behind the leader, every
follower under rate feedback (k_d = 1.5, k_p = 0.2, no sensing delay: string stable), gamma = 1.315,
chi = 1, over ``--periods`` (100) periods at ``--steps`` (40) RK4 steps per period, the leader
surging ahead by 1e-4 over the first period (``feedback_runs(..., relative=False)``: one run,
no undisturbed twin).  Prints the wall time of each run, the cost per flyer-period (its growth
with N shows whether the engine scales linearly) and, for the smallest and the 1000-flyer chain,
the largest gap difference against the same run at twice the steps (the error of the coarse run,
to within the 1/16 of fourth order), for the gaps themselves and for the surge's response (the
run minus its undisturbed twin: the first followers' switch-on transient, a large periodic
modulation, carries most of the gaps' error and cancels there); over ``--error-periods`` (100).

The passive chain's engine time for the same chain is printed alongside (``chain_run``).

    .venv/bin/python tests/benchmarks/bench_feedback.py [--sizes 10 100 1000] [--periods 100] [--steps 40]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import flapping_formations as ff
from flapping_formations.beyond import feedback as fb
from flapping_formations.beyond import passive as pv
from flapping_formations.model.feedback import FeedbackFlapping


def _run(leader, N, M, T, law, relative=False):
    lat = pv.passive_lattice(leader, 1.0, N + 1, steps_per_period=M)
    t0 = time.perf_counter()
    r = fb.feedback_runs([(lat, 1e-4)], law, T, relative=relative)[0]
    return r, time.perf_counter() - t0, lat


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--periods", type=float, default=100.0)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--error-periods", type=float, default=100.0)
    ap.add_argument("--error-sizes", type=int, nargs="+", default=[10, 1000])
    ap.add_argument("--passive", action="store_true", help="also time the passive chain")
    a = ap.parse_args()
    leader = ff.solve_leader(1.315)
    law = FeedbackFlapping(k_p=0.2, k_d=1.5)                # string stable (the chapter's map)
    print(f"law {law}, {a.steps} steps per period, {a.periods:g} periods")
    print(f"{'followers':>10} {'time (s)':>10} {'ms / flyer-period':>18} {'intact':>8}" + ("  passive (s)" if a.passive else ""))
    for N in a.sizes:
        r, dt, lat = _run(leader, N, a.steps, a.periods, law)
        line = f"{N:>10d} {dt:>10.2f} {1e3 * dt / (N * a.periods):>18.4f} {r.n_intact:>8d}"
        if a.passive:
            t0 = time.perf_counter()
            pv.chain_run(lat, 1e-4, a.periods)
            line += f"  {time.perf_counter() - t0:>10.2f}"
        print(line, flush=True)
    for N in a.error_sizes:
        for relative, what in ((False, "gaps"), (True, "the surge's response (run minus undisturbed twin)")):
            coarse, _, _ = _run(leader, N, a.steps, a.error_periods, law, relative)
            fine, dt2, _ = _run(leader, N, 2 * a.steps, a.error_periods, law, relative)
            err = float(np.max(np.abs(coarse.chain.deviation - fine.chain.deviation)))
            print(f"step halving, {N} followers over {a.error_periods:g} periods, {what}: max difference {err:.2e} "
                  f"(M = {a.steps} against {2 * a.steps}; the fine run took {dt2:.1f} s)", flush=True)


if __name__ == "__main__":
    main()
