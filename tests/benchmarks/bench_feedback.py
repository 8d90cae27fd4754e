"""The controlled chain on the chain engine: time for 10 to 10,000 flyers over 100 periods, and its gap error by step halving.

N = 10, 100, 1000 and 10000 controlled followers (``--sizes``), every follower under rate
feedback (k_d = 1.5, k_p = 0.2, no sensing delay: string stable), gamma = 1.315, chi = 1, over
``--periods`` (100) periods at ``--steps`` (50) RK4 steps per period, the leader
surging ahead by 1e-4 over the first period (``feedback_runs(..., relative=False)``: one run,
no undisturbed twin).  Prints, for each N, the wall time and the processor time of the run (the
machine is shared: the processor time is what the run itself cost), the cost per flyer-period
in both, and the exponent of the time's growth with N between consecutive sizes (1: linear).
The lattice each chain starts on is built before the clock starts (its processor time is printed
apart).  A size above ``--chain-max`` (1000) runs as N / 1000 chains of 1000 stacked in one engine
run: the engine's work is per flyer and step, the same as for one chain of N, whose lattice would
need N shootings of its own (``--chain-max 10000`` runs the single chain).  The passive chain of
1000 on the same engine and grid is timed too (``chain_run``): the controlled engine's cost
relative to the passive one does not depend on how busy the machine is.

Then the gap error of the ``--error-sizes`` (1000-flyer) run by step halving: the same run at
twice the steps, its gaps (deviation plus the lattice's reference gap, each at its own step)
compared with the coarse run's at every sample over the whole run; the coarse run's error is
that difference to within the 1/16 of fourth order.  For the 10-flyer chain also the surge's
response (the run minus its undisturbed twin), where the first followers' switch-on transient
cancels.

    .venv/bin/python tests/benchmarks/bench_feedback.py [--sizes 10 100 1000 10000] [--periods 100] [--steps 40]
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

import flapping_formations as ff
from flapping_formations.beyond import feedback as fb
from flapping_formations.beyond import passive as pv
from flapping_formations.model.feedback import FeedbackFlapping


def _lattice(leader, N, M):
    t0, c0 = time.perf_counter(), time.process_time()
    lat = pv.passive_lattice(leader, 1.0, N + 1, steps_per_period=M)
    return lat, time.perf_counter() - t0, time.process_time() - c0


def _run(lat, T, law, relative=False, copies=1):
    t0, c0 = time.perf_counter(), time.process_time()
    r = fb.feedback_runs([(lat, 1e-4)] * copies, law, T, relative=relative)
    return r[0], time.perf_counter() - t0, time.process_time() - c0, min(x.n_intact for x in r)


def _gaps(run, lat):
    """Every follower's gap at the run's samples: its deviation plus the lattice's reference gap there."""
    ch = run.chain
    M = lat.steps_per_period
    k = np.rint(ch.t * M).astype(int) % M
    N = ch.deviation.shape[0] + 1
    return ch.deviation + np.asarray(lat.gap)[1:N][:, k]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000, 10000])
    ap.add_argument("--periods", type=float, default=100.0)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--chain-max", type=int, default=1000)
    ap.add_argument("--error-sizes", type=int, nargs="+", default=[1000])
    ap.add_argument("--response-sizes", type=int, nargs="+", default=[10])
    a = ap.parse_args()
    leader = ff.solve_leader(1.315)
    law = FeedbackFlapping(k_p=0.2, k_d=1.5)                # string stable (the chapter's map)
    print(f"law {law}, {a.steps} steps per period, {a.periods:g} periods; "
          f"load average before {', '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    print(f"{'followers':>10} {'wall (s)':>9} {'cpu (s)':>8} {'ms/flyer-period':>16} {'cpu ms/fl-per':>14} "
          f"{'growth':>7} {'intact':>7} {'lattice cpu (s)':>16}")
    coarse, prev = {}, None
    for N in a.sizes:
        copies = 1 if N <= a.chain_max else N // a.chain_max
        if copies * (N // copies) != N:
            raise SystemExit(f"--sizes: {N} above --chain-max must be a multiple of it")
        lat, _, lat_cpu = _lattice(leader, N // copies, a.steps)
        r, wall, cpu, intact = _run(lat, a.periods, law, copies=copies)
        growth = "" if prev is None else f"{math.log(cpu / prev[1]) / math.log(N / prev[0]):.2f}"
        prev = (N, cpu)
        print(f"{N:>10d} {wall:>9.2f} {cpu:>8.2f} {1e3 * wall / (N * a.periods):>16.4f} "
              f"{1e3 * cpu / (N * a.periods):>14.4f} {growth:>7} {intact:>7d} {lat_cpu:>16.1f}"
              + (f"  ({copies} stacked chains of {N // copies})" if copies > 1 else ""), flush=True)
        if N in a.error_sizes:
            coarse[N] = (r, lat, wall, cpu)
        del r
    print("growth: d log(cpu time) / d log N from the size above (1 = linear); intact: flyers of the (first) chain "
          "in formation at the end, leader included")
    lat, _, _ = _lattice(leader, 1000, a.steps)
    t0, c0 = time.perf_counter(), time.process_time()
    pv.chain_run(lat, 1e-4, a.periods)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"passive chain of 1000 (chain_run, same grid): {wall:.2f} s wall, {cpu:.2f} s cpu, "
          f"{1e3 * cpu / (1000 * a.periods):.4f} cpu ms per flyer-period", flush=True)
    for N in a.error_sizes:
        if N in coarse:
            r, lat, wall, cpu = coarse.pop(N)
        else:
            lat, _, _ = _lattice(leader, N, a.steps)
            r, wall, cpu, _ = _run(lat, a.periods, law)
        lat2, _, _ = _lattice(leader, N, 2 * a.steps)
        fine, wall2, cpu2, _ = _run(lat2, a.periods, law)
        err = float(np.nanmax(np.abs(_gaps(r, lat) - _gaps(fine, lat2))))
        dev = float(np.nanmax(np.abs(r.chain.deviation - fine.chain.deviation)))
        lat_err = float(np.max(np.abs(np.asarray(lat.gap)[1:N + 1] - np.asarray(lat2.gap)[1:N + 1, ::2])))
        print(f"step halving, {N} followers over {a.periods:g} periods, every gap at every sample: max difference "
              f"{err:.2e} (M = {a.steps} against {2 * a.steps}; target <= 1e-6: {'met' if err <= 1e-6 else 'NOT met'}); "
              f"of it the starting lattices' own gaps differ by up to {lat_err:.2e} (their shooting, flyer by flyer), "
              f"the deviations from them by {dev:.2e}; the coarse run took {wall:.1f} s wall, {cpu:.1f} s cpu "
              f"(target <= 20 s), the fine run {wall2:.1f} s wall, {cpu2:.1f} s cpu", flush=True)
    for N in a.response_sizes:
        lat, _, _ = _lattice(leader, N, a.steps)
        lat2, _, _ = _lattice(leader, N, 2 * a.steps)
        c = _run(lat, a.periods, law, True)[0]
        f = _run(lat2, a.periods, law, True)[0]
        err = float(np.nanmax(np.abs(c.chain.deviation - f.chain.deviation)))
        print(f"step halving, {N} followers over {a.periods:g} periods, the surge's response (run minus undisturbed "
              f"twin): max difference {err:.2e} (M = {a.steps} against {2 * a.steps})", flush=True)
    print(f"load average after {', '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
