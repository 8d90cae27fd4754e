"""Benchmark: figure numerical_stability (72 nonlinear runs) and a 200 x 200 Floquet map.

Fast paths (the package):
  * ``perturbed_follower``: all runs of one gamma in one stacked DOP853 system in the variable
    s = X1^{-1}(X2) (no inversion in the right-hand side; t2 from a spline built once), terminal
    events for collision / loss of cohesion;
  * ``floquet_map``: every monodromy of the (sign, d, chi) grid integrated together by RK4 after
    evaluating t2 on the step grid once.
Baselines (straightforward): one ``solve_ivp`` per run / per grid point, the follower in (X2, U2)
with X1^{-1} found by ``scipy.optimize.brentq`` on X1 inside every right-hand-side call (for the
wake position and for t2).  The baselines are timed on a subset and scaled per run / per point;
both paths are checked to agree.  Run: ``.venv/bin/python tests/benchmarks/bench_stability.py``.
"""

import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import flapping_formations as ff
from flapping_formations.analysis import floquet, perturbed


def x_inv(L, x):
    """X1^{-1}(x) by bracketed root finding on X1 (the straightforward way)."""
    lo = x / L.mean_speed - 1.0
    return brentq(lambda t: float(L.X(t)) - x, lo, lo + 2.0, xtol=1e-14)


def baseline_run(L, d, chi, sigma, eps, t_end):
    f = L.flapping

    def rhs(t, y):
        t2 = x_inv(L, float(L.X(t)) - d)
        V2 = sigma * f(t) + f(t2) * np.exp(-(t - t2) / chi)
        s = x_inv(L, y[0])
        B = V2 - f(s) * np.exp(-(t - s) / chi)
        return [y[1], L.gamma * (2 * B * B - y[1] * np.sqrt(abs(y[1])))]

    def hit(t, y):
        return float(L.X(t)) - y[0]
    hit.terminal = True

    def far(t, y):
        return d + 1.0 - (float(L.X(t)) - y[0])
    far.terminal = True
    return solve_ivp(rhs, (0, t_end), [-(d + eps), L.U0], method="DOP853", rtol=1e-10, atol=1e-12,
                     events=[hit, far], dense_output=True)


def baseline_monodromy(L, d, chi, sigma):
    f = L.flapping

    def rhs(t, y):
        s = x_inv(L, float(L.X(t)) - d)
        F = -4 * sigma * f(t) * (f.derivative(s) + f(s) / chi) * np.exp(-(t - s) / chi) / L.U(s)
        c = 1.5 * np.sqrt(L.U(t))
        return [y[1], L.gamma * (F * y[0] - c * y[1]), y[3], L.gamma * (F * y[2] - c * y[3])]

    sol = solve_ivp(rhs, (0, 1), [1.0, 0.0, 0.0, 1.0], method="DOP853", rtol=1e-10, atol=1e-12)
    x, u, x2, u2 = sol.y[:, -1]
    return np.max(np.abs(np.linalg.eigvals([[x, x2], [u, u2]])))


def main():
    d_vals = np.arange(1, 10) / 10
    D = np.repeat(d_vals, 4)
    SG = np.tile([1, 1, -1, -1], 9)
    EP = np.tile([1e-4, -1e-4], 18)
    leaders = {g: ff.solve_leader(g) for g in (1.0, 10.0)}
    # ---- figure numerical_stability ------------------------------------------------------------
    t0 = time.perf_counter()
    runs = {g: perturbed.perturbed_follower(L, D, 1.0, SG, EP, 10.0) for g, L in leaders.items()}
    t_fast = time.perf_counter() - t0
    sub = [0, 3, 10, 17, 22, 30]                      # a subset of gamma = 1 runs for the baseline
    L = leaders[1.0]
    t0 = time.perf_counter()
    errs = []
    for i in sub:
        ref = baseline_run(L, D[i], 1.0, SG[i], EP[i], 10.0)
        r = runs[1.0]
        ok = ~np.isnan(r.gap[i]) & (r.t <= ref.t[-1] - 0.05)
        errs.append(np.max(np.abs(r.gap[i, ok] - (L.X(r.t[ok]) - ref.sol(r.t[ok])[0]))))
    t_base_run = (time.perf_counter() - t0) / len(sub)
    print("figure numerical_stability: 72 runs (9 d x 2 signs x 2 epsilon x 2 gamma), t in [0, 10]")
    print(f"  fast (stacked, s-variable):    {t_fast:8.2f} s for 72 runs  ({t_fast / 72 * 1e3:7.1f} ms per run)")
    print(f"  baseline (brentq in the RHS):  {t_base_run * 72:8.2f} s for 72 runs  ({t_base_run * 1e3:7.1f} ms per run, "
          f"timed on {len(sub)} runs)")
    print(f"  ratio baseline / fast:         {t_base_run * 72 / t_fast:8.1f}")
    print(f"  largest gap difference on the subset: {max(errs):.2e}")
    # ---- Floquet map ---------------------------------------------------------------------------
    for g in (1.0, 10.0):
        L = leaders[g]
        d = np.linspace(0.005, 0.995, 200)
        chi = np.geomspace(0.05, 10.0, 200)
        t0 = time.perf_counter()
        m = floquet.floquet_map(L, d, chi).max_abs
        t_map = time.perf_counter() - t0
        rng = np.random.default_rng(1)
        pts = [(rng.integers(200), rng.integers(200), rng.integers(2)) for _ in range(8)]
        t0 = time.perf_counter()
        diff = max(abs(baseline_monodromy(L, d[i], chi[j], (1, -1)[k]) - m[k, i, j]) for i, j, k in pts)
        t_pt = (time.perf_counter() - t0) / len(pts)
        n = m.size
        print(f"Floquet map gamma = {g:g}: 2 signs x 200 x 200 = {n} monodromies")
        print(f"  fast (bulk RK4):               {t_map:8.2f} s")
        print(f"  baseline (DOP853 per point):   {t_pt * n:8.2f} s  ({t_pt * 1e3:.1f} ms per point, timed on {len(pts)})")
        print(f"  ratio baseline / fast:         {t_pt * n / t_map:8.1f}")
        print(f"  largest |max|mu| difference| at the sampled points: {diff:.2e}")


if __name__ == "__main__":
    main()
