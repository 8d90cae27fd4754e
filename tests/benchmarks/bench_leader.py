"""Benchmark: solving the solo flyer's periodic orbit for 50 values of γ in [0.1, 1000].

Prints the time of the project's path (``solve_leader``: Chebyshev collocation closed by
Newton) and of the paper's stated method (``solve_ivp`` DOP853, rtol 5e-14, atol 1e-15,
from the transient-free start, integrated period by period until U(0) repeats to 1e-12),
with the accuracy each reaches against a DOP853 reference at rtol 2.3e-14 started on the
orbit.  Run: ``.venv/bin/python tests/benchmarks/bench_leader.py``.
"""

import time

import numpy as np
from scipy.integrate import solve_ivp

import flapping_formations as ff
from flapping_formations.analysis import asymptotics as asy


def rhs_factory(g):
    return lambda t, y: [y[1], g * (2 * np.cos(2 * np.pi * t) ** 2 - y[1] ** 1.5)]


def baseline(g, tol=1e-12, max_periods=2000):
    u0 = float(asy.transient_free_U0(g))
    rhs = rhs_factory(g)
    for k in range(max_periods):
        sol = solve_ivp(rhs, (0, 1), [0.0, u0], method="DOP853", rtol=5e-14, atol=1e-15)
        u1 = sol.y[1, -1]
        if abs(u1 - u0) < tol * u0:
            return u1, k + 1
        u0 = u1
    return u0, max_periods


def main():
    gammas = np.geomspace(0.1, 1000, 50)
    t0 = time.perf_counter()
    ours = [ff.solve_leader(g) for g in gammas]
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    base = [baseline(g) for g in gammas]
    t_base = time.perf_counter() - t0
    err_ours, err_base = [], []
    for g, L, (u_b, _) in zip(gammas, ours, base):
        ref = solve_ivp(rhs_factory(g), (0, 1), [0.0, L.U0], method="DOP853", rtol=2.3e-14, atol=1e-16)
        err_ours.append(np.max(np.abs(L.U(ref.t) - ref.y[1]) / ref.y[1]))
        err_base.append(abs(u_b - L.U0) / L.U0)
    periods = [k for _, k in base]
    print("solo flyer, 50 values of gamma in [0.1, 1000]")
    print(f"  solve_leader (collocation + Newton):     {t_ours:8.3f} s   max rel. error in U {max(err_ours):.1e}")
    print(f"  DOP853 period-by-period (paper method):  {t_base:8.3f} s   max rel. error in U(0) {max(err_base):.1e}"
          f"   ({min(periods)}-{max(periods)} periods)")
    print(f"  ratio baseline / project: {t_base / t_ours:.1f}")


if __name__ == "__main__":
    main()
