"""Batched integration of many chains against one run at a time, side by side.

256 passive chains (every follower flaps like the leader, cos 2 pi t) of N = 20 flyers over
40 periods, gamma = 1.315, chi = 1, each member with its own initial gaps (seeded, uniform in
[0.5, 1.5]), break-up at a gap of 4.  The batched path integrates all members in one call of
``simulate_batch``; the serial path calls ``simulate`` once per member, with each formulation
named in ``--formulations`` (default: collocation, the package's default for a line, and
delay, the serial form of the batched integrator).  All at the same ``--rtol`` (default
1e-12; atol = rtol / 100).

Why 1e-12: a passive chain amplifies integration error downstream (about 1e5 over 40 periods
for the member that survives), so two correct DOP853 runs at rtol 1e-10 differ by far more
than 1e-10.  ``--study`` measures it on that member, every path against collocation at rtol
1e-13: at rtol 1e-10 the batched run is 5.5e-5 off and the serial delay run 1.4e-5; at 1e-12,
2.9e-8 and 8.6e-9 (README, "Many runs: batches, sweeps, clusters").  The agreement asked for (1e-8) is approached by
tightening both, not by comparing a path with itself.

The serial path takes seconds per member; by default it is timed on ``--serial`` members
(3) spread over the ensemble and its total for all members is their mean times the ensemble
size (printed as such); ``--serial 256`` runs every member.  Outcomes, event times and every
sampled gap of the serially run members are compared with their batched counterparts.

    .venv/bin/python tests/benchmarks/bench_batch.py [--members 256] [--serial 3] [--rtol 1e-12]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import flapping_formations as ff
from flapping_formations.solvers.batch import OUTCOMES, simulate_batch
from flapping_formations.solvers.simulation import FORMULATIONS


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=256)
    ap.add_argument("--flyers", type=int, default=20)
    ap.add_argument("--periods", type=float, default=40.0)
    ap.add_argument("--serial", type=int, default=3, help="members run one at a time (spread evenly)")
    ap.add_argument("--rtol", type=float, default=1e-12, help="tolerance of every path (atol = rtol / 100)")
    ap.add_argument("--formulations", nargs="+", default=["collocation", "delay"],
                    choices=list(FORMULATIONS), help="serial formulations to compare with")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--study", action="store_true",
                    help="also: the longest-lived serial member at rtol 1e-10..1e-13, every path against "
                         "collocation at 1e-13")
    args = ap.parse_args()
    B, N, T, rtol = args.members, args.flyers, args.periods, args.rtol
    atol = rtol / 100
    L = ff.solve_leader(gamma=1.315)
    flap = ff.Flapping.cosine()
    rng = np.random.default_rng(args.seed)
    gaps = rng.uniform(0.5, 1.5, size=(B, N - 1))
    t_eval = np.linspace(0.0, T, int(20 * T) + 1)
    max_gap = 4.0

    t0, c0 = time.perf_counter(), time.process_time()
    batch = simulate_batch(L, flap, N, T, gaps=gaps, chi=1.0, d_break=max_gap, t_eval=t_eval, rtol=rtol, atol=atol)
    t_batch, c_batch = time.perf_counter() - t0, time.process_time() - c0
    counts = {str(o): int(np.sum(batch.status == i)) for i, o in enumerate(OUTCOMES)}
    print(f"{B} chains of N = {N} over {T:g} periods (gamma 1.315, chi 1, gaps U(0.5, 1.5), rtol {rtol:g})")
    print(f"outcomes (batched): {counts}")
    print("(wall time, and CPU time of this process: the machine is shared, CPU time is the fairer measure)")
    print(f"batched  : {t_batch:8.2f} s wall, {c_batch:8.2f} s CPU  ({batch.n_iterations} iterations, max steps "
          f"per member {int(batch.n_steps.max())}, {batch.member_evaluations} member-evaluations)", flush=True)

    pick = np.unique(np.linspace(0, B - 1, min(args.serial, B)).round().astype(int))
    summary = []
    for form in args.formulations:
        t_serial, c_serial, worst_gap, worst_event, same = [], [], 0.0, 0.0, 0
        for b in pick:
            t0, c0 = time.perf_counter(), time.process_time()
            r = ff.simulate(L, flap, N, T, gaps=gaps[b], chi=1.0, d_break=max_gap, rtol=rtol, atol=atol,
                            formulation=form)
            t_serial.append(time.perf_counter() - t0)
            c_serial.append(time.process_time() - c0)
            same += int(r.outcome == batch.outcomes[b]
                        and (r.event_pair is None or r.event_pair[1] == batch.event_flyer[b]))
            t_cmp = t_eval[t_eval <= min(r.t_end, batch.t_end[b])]
            dg = np.abs(r.gaps(t_cmp) - batch.gaps[b][:, :t_cmp.size])
            j = np.unravel_index(np.argmax(dg), dg.shape)
            print(f"  {form}, member {b}: {r.outcome} at t = {r.t_end:.4f}, max |gap difference| {dg.max():.2e} "
                  f"(d_{j[0] + 2} at t = {t_cmp[j[1]]:.2f}), {c_serial[-1]:.1f} s CPU", flush=True)
            worst_gap = max(worst_gap, float(dg.max()))
            if r.event_time is not None:
                worst_event = max(worst_event, abs(r.event_time - batch.event_time[b]))
        per_run, per_run_cpu = float(np.mean(t_serial)), float(np.mean(c_serial))
        summary.append((form, per_run, per_run_cpu, same, worst_gap, worst_event))
    for form, per_run, per_run_cpu, same, worst_gap, worst_event in summary:
        serial_total, serial_cpu = per_run * B, per_run_cpu * B
        print(f"serial {form:<11}: {per_run:7.2f} s wall, {per_run_cpu:7.2f} s CPU per run (mean of {len(pick)}) -> "
              f"{serial_cpu:8.1f} s CPU for {B}" + ("" if len(pick) == B else " (extrapolated)")
              + f";  ratio {serial_total / t_batch:6.1f} x wall, {serial_cpu / c_batch:6.1f} x CPU")
        print(f"  agreement with the batched run: same outcome {same}/{len(pick)}, max |gap difference| "
              f"{worst_gap:.2e}, max |event time difference| {worst_event:.2e}")
    if args.study:
        tolerance_study(L, flap, N, T, gaps, pick, batch.t_end, t_eval, max_gap)


def tolerance_study(L, flap, N, T, gaps, pick, t_end, t_eval, max_gap):
    """How far each path is from a tight reference, tolerance by tolerance, on the member that lasts longest."""
    b = int(pick[np.argmax(t_end[pick])])
    kw = dict(gaps=gaps[b], chi=1.0, d_break=max_gap)
    ref = ff.simulate(L, flap, N, T, rtol=1e-13, atol=1e-15, formulation="collocation", **kw)
    print(f"tolerance study, member {b} (against collocation at rtol 1e-13; max |gap difference| over the run):")
    print(f"  {'rtol':>7} {'batched':>10} {'delay':>10} {'collocation':>12}")
    for rtol in (1e-10, 1e-11, 1e-12, 1e-13):
        bt = simulate_batch(L, flap, N, T, gaps=gaps[b:b + 1], chi=1.0, d_break=max_gap, t_eval=t_eval,
                            rtol=rtol, atol=rtol / 100)
        errs = []
        for form in ("batched", "delay", "collocation"):
            if form == "batched":
                tc = t_eval[t_eval <= min(ref.t_end, bt.t_end[0])]
                g = bt.gaps[0][:, :tc.size]
            else:
                r = ff.simulate(L, flap, N, T, rtol=rtol, atol=rtol / 100, formulation=form, **kw)
                tc = t_eval[t_eval <= min(ref.t_end, r.t_end)]
                g = r.gaps(tc)
            errs.append(float(np.max(np.abs(ref.gaps(tc) - g))))
        print(f"  {rtol:7.0e} {errs[0]:10.2e} {errs[1]:10.2e} {errs[2]:12.2e}", flush=True)

if __name__ == "__main__":
    main()
