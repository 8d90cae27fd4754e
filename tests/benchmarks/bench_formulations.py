"""Benchmark: the iterative and the delay formulation of ``simulate`` at equal accuracy.

Two problems: (a) the closed loop, N = 20 flyers with separation-preserving in-phase
flapping (gamma = 1, d = 0.3, chi = 1) over 5 periods, error = max |d_n(t) - d|;
(b) two flyers flapping cos 2 pi t (gamma = 1.315, chi = 1) from the small-gamma in-phase
equilibrium spacing over 10 periods, error against the other formulation at rtol 1e-13.
For each target accuracy the cheapest tolerance of each formulation that reaches it is
used; the shortest wall time of two runs and single-flyer right-hand-side evaluations are printed side by side.
Run: ``.venv/bin/python tests/benchmarks/bench_formulations.py``.
"""

import numpy as np
from scipy.optimize import brentq

import flapping_formations as ff
from flapping_formations.solvers import simulation

RTOLS = [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]
TARGETS = [1e-6, 1e-8, 1e-10]


def report(title, study):
    print(title)
    print(f"  reference: {study.reference}")
    print("  target    | iterative: rtol    time [s]  flyer-evals | delay: rtol    time [s]  flyer-evals "
          "| time ratio it/delay")
    for target in TARGETS:
        row = []
        for f in ("iterative", "delay"):
            ok = np.nonzero(study.error[f] <= target)[0]
            if ok.size == 0:
                row.append(None)
                continue
            i = ok[0]                              # rtols are sorted loosest first
            row.append((study.rtols[i], study.wall_time[f][i], int(study.flyer_evaluations[f][i])))
        cells = ["   (not reached)           " if r is None else f"{r[0]:8.0e} {r[1]:9.3f} {r[2]:11d}" for r in row]
        ratio = "" if None in row else f"{row[0][1] / row[1][1]:8.2f}"
        print(f"  {target:8.0e}  | {cells[0]}     | {cells[1]}  | {ratio}")
    for f in ("iterative", "delay"):
        e = study.error[f]
        print(f"  {f:9s} error by rtol: " + " ".join(f"{x:.1e}" for x in e))


def main():
    L1 = ff.solve_leader(1.0)
    S = ff.separation_flapping(L1, 0.3, 1.0, 20, "in-phase")
    report("(a) closed loop, N = 20, 5 periods",
           simulation.formulation_convergence(L1, S, 20, 5.0, gaps=0.3, rtols=RTOLS, target_gap=0.3, repeat=2))
    d_star = brentq(lambda d: np.cos(2 * np.pi * d) - np.exp(-d) / 2, 1.1, 1.3)
    L2 = ff.solve_leader(1.315)
    report("(b) two flyers, cos 2 pi t, gamma = 1.315, 10 periods",
           simulation.formulation_convergence(L2, ff.Flapping.cosine(), 2, 10.0, gaps=d_star, rtols=RTOLS, repeat=2))


if __name__ == "__main__":
    main()
