"""Benchmark: separation-preserving flapping, project path against the paper's stated method.

Two tasks, gamma = 1, chi = 1:

1. V_n(t) for N = 20 flyers on 512 samples of one period (d = 0.6);
2. the first Fourier coefficient of the in-phase limit for 600 gaps d in [0.3, 2] (the d-sweep
   of figure in_phase_out_phase_comparison).

Project path: ``solve_leader`` (periodic orbit by collocation) + ``separation_flapping(...).V``
(vectorised explicit sum), and ``limit_fourier_sweep`` (exact limit in uniformised time).

Baseline (the paper's method, written plainly): the leader by ``solve_ivp`` DOP853 (rtol 5e-14,
atol 1e-15) with dense output, from the transient-free start U(0) = 1 + R cos(phi), integrated
for 24 periods plus the memory the chain needs; every earlier time X1^{-1}(X1(t) - j d) by
``scipy.optimize.brentq`` on the dense output, one root per sample and flyer; the limit
approximated by flyer N with exp(-N d/chi) < 1e-13, its coefficient by an FFT of 64 samples.
The baseline sweep is timed on 12 of the 600 gaps and its cost extrapolated linearly (the cost
per gap is independent of the other gaps); the accuracy is reported on those 12 gaps.

Run: ``.venv/bin/python tests/benchmarks/bench_separation.py``.
"""

import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import flapping_formations as ff
from flapping_formations.symbolic import separation as sym

GAMMA, CHI = 1.0, 1.0
SETTLE = 24          # periods for the second-order transient exp(-3 gamma t / 2) * R^2 to reach round-off


def baseline_leader(g, t_end):
    """DOP853 integration of [X1, U1] from the transient-free start, with dense output."""
    u0 = float(sym.numeric("U_first")(0.0, g))

    def rhs(t, y):
        return [y[1], g * (2 * np.cos(2 * np.pi * t) ** 2 - y[1] ** 1.5)]
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, u0], method="DOP853", rtol=5e-14, atol=1e-15, dense_output=True)
    if not sol.success:
        raise RuntimeError(sol.message)
    return sol.sol


def baseline_V(sol, times, d, n_flyers, chi):
    """V_n(t) = sum_j V1(t_{j+1}) exp(-(t - t_{j+1})/chi) with pointwise root finding for t_{j+1}."""
    X = lambda s: sol(s)[0]  # noqa: E731
    W = np.empty((n_flyers, times.size))
    for i, t in enumerate(times):
        xt = X(t)
        for j in range(n_flyers):
            if j == 0:
                tj = t
            else:
                tj = brentq(lambda s: X(s) - (xt - j * d), t - 2 * j * d - 0.5, t - 0.5 * j * d,
                            xtol=1e-15, rtol=8.9e-16)
            W[j, i] = np.cos(2 * np.pi * tj) * np.exp(-(t - tj) / chi)
    return np.cumsum(W, axis=0)      # in phase: V_n = sum_{j < n} W_j


def main():
    n_flyers, d0, n_t = 20, 0.6, 512
    t = np.arange(n_t) / n_t
    # --- task 1: V_n, N = 20, 512 samples ------------------------------------------------
    t0 = time.perf_counter()
    L = ff.solve_leader(GAMMA)
    t_lead = time.perf_counter() - t0
    V_proj = ff.separation_flapping(L, d0, CHI, n_flyers).V(t)
    t_proj = time.perf_counter() - t0
    t0 = time.perf_counter()
    T_s = SETTLE + int(np.ceil(2 * (n_flyers - 1) * d0 + 1))
    sol = baseline_leader(GAMMA, T_s + 1.0)
    t_base_lead = time.perf_counter() - t0
    V_base = baseline_V(sol, T_s + t, d0, n_flyers, CHI)
    t_base = time.perf_counter() - t0
    err = np.max(np.abs(V_base - V_proj))
    print(f"V_n(t), gamma = {GAMMA:g}, chi = {CHI:g}, d = {d0:g}, N = {n_flyers}, {n_t} samples")
    print(f"  project  (collocation orbit + vectorised sum):  {t_proj:8.3f} s  (leader {t_lead:.3f} s)")
    print(f"  baseline (DOP853 + brentq per sample, flyer):   {t_base:8.3f} s  (leader {t_base_lead:.3f} s)")
    print(f"  max |V_baseline - V_project| = {err:.1e};  ratio baseline / project: {t_base / t_proj:.1f}")

    # --- task 2: 600-gap sweep of the limit's first coefficient ---------------------------
    d = np.linspace(0.3, 2.0, 600)
    t0 = time.perf_counter()
    L2 = ff.solve_leader(GAMMA)
    c_proj = ff.limit_fourier_sweep(L2, d, CHI, "in-phase", 1).harmonic(1)
    t_proj2 = time.perf_counter() - t0
    sub = np.linspace(0, d.size - 1, 12).astype(int)
    n_s = 64
    ts = np.arange(n_s) / n_s
    N_needed = lambda dv: int(np.ceil(30 * CHI / dv)) + 1   # noqa: E731  exp(-N d / chi) < 1e-13
    t0 = time.perf_counter()
    T_s2 = SETTLE + int(np.ceil(2 * N_needed(d.min()) * d.min() + 1))
    sol2 = baseline_leader(GAMMA, T_s2 + 1.0)
    c_base = []
    for i in sub:
        V = baseline_V(sol2, T_s2 + ts, d[i], N_needed(d[i]), CHI)[-1]
        c_base.append(np.fft.rfft(V)[1] / n_s)
    t_sub = time.perf_counter() - t0
    t_base2 = t_sub * d.size / sub.size
    err2 = np.max(np.abs(np.array(c_base) - c_proj[sub]))
    print(f"first Fourier coefficient of V_inf, {d.size} gaps in [{d[0]:g}, {d[-1]:g}], gamma = {GAMMA:g}")
    print(f"  project  (limit_fourier_sweep, exact limit):     {t_proj2:8.3f} s  (leader solve included)")
    print(f"  baseline (flyer N, DOP853 + brentq, FFT):        {t_base2:8.3f} s  (measured {t_sub:.2f} s on "
          f"{sub.size} gaps, extrapolated)")
    print(f"  max |c1_baseline - c1_project| on those gaps = {err2:.1e};  ratio baseline / project: "
          f"{t_base2 / t_proj2:.0f}")


if __name__ == "__main__":
    main()
