"""Benchmark: the inner loops that dominated the book build, against their plain versions.

Each project routine is timed side by side with a straightforward baseline written here
(the formulation the project used before), on the same inputs, and the results compared:

1. ``SpectralLeader.evaluate`` (real part of a non-uniform Fourier sum, +-k modes paired,
   real cos/sin) against the two-sided complex sum ``Re(exp(2 pi i xi k) @ c)``;
   gamma = 10, two-frequency leader, 20 flyers, 512 times.
2. ``emergent_orbit`` (Newton shooting whose one-period integrations use a pure-Python
   scalar right-hand side and reuse the converged run's dense output) against the same
   Newton iteration with a NumPy right-hand side and a final re-integration; gamma = 1.315,
   in phase, d* ~ 1.227.
3. ``PeriodicTable.vector`` for 5 points (one per flyer: the delay formulation's case)
   in pure Python against the vectorised Clenshaw recurrence.
4. The delay formulation (``simulate(..., formulation="delay")``, rtol 1e-12) with its
   plain-Python right-hand side against the same run with the NumPy one (forced through
   ``delay.PYTHON_RHS_MAX_FOLLOWERS``): two flyers flapping cos 2 pi t (gamma = 1.315, 20
   periods) and separation-preserving chains of 5 and 20 flyers (gamma = 1, d = 0.3, 5 periods).

Run: ``.venv/bin/python tests/benchmarks/bench_hot_paths.py``.
"""

import time

import numpy as np
from scipy.integrate import solve_ivp

import flapping_formations as ff
from flapping_formations.analysis import equilibria
from flapping_formations.numerics import tables
from flapping_formations.solvers import delay
from flapping_formations.model.signs import parse_sigma
from flapping_formations.model.laws import SpectralLeader
from flapping_formations.analysis.floquet import floquet_multipliers


def best(f, repeat=5):
    out, t = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        t.append(time.perf_counter() - t0)
    return min(t), out


def baseline_evaluate(spec, t, G):
    xi = spec.leader.X(t) / spec.leader.mean_speed
    coef = spec.h_hat * G
    res = np.real(np.exp(2j * np.pi * np.outer(xi, spec.k)) @ coef)
    return res * np.exp(-(t - xi) / spec.chi)


def baseline_orbit(L, chi, phase, d_guess, tol=1e-11, n_out=200):
    g, f, sg = L.gamma, L.flapping, parse_sigma(phase)

    def rhs(t, y):
        s, u, a, b, c, e = y
        U1s = L.U(s)
        ex = np.exp(-(t - s) / chi)
        B = sg * f(t) - f(s) * ex
        dB = -(f.derivative(s) + f(s) / chi) * ex
        j11, j12 = -u * L.dU(s) / U1s**2, 1 / U1s
        j21, j22 = 4 * g * B * dB, -1.5 * g * np.sqrt(abs(u))
        v = [u / U1s, g * (2 * B * B - u * np.sqrt(abs(u))), j11 * a + j12 * b, j21 * a + j22 * b,
             j11 * c + j12 * e, j21 * c + j22 * e]
        return np.array([float(np.asarray(x).ravel()[0]) if np.ndim(x) else float(x) for x in v])

    def period(s0, U0, t_eval=None):
        return solve_ivp(rhs, (0.0, 1.0), [s0, U0, 1.0, 0.0, 0.0, 1.0], method="DOP853", rtol=1e-12, atol=1e-14,
                         t_eval=t_eval)
    z = np.array([float(L.X_inv(-d_guess)), L.U0])
    for _ in range(40):
        y = period(*z).y[:, -1]
        r = np.array([y[0] - z[0] - 1.0, y[1] - z[1]])
        M = np.array([[y[2], y[4]], [y[3], y[5]]])
        if np.max(np.abs(r)) < tol:
            break
        z = z + np.linalg.solve(M - np.eye(2), -r)
    tt = np.linspace(0.0, 1.0, n_out + 1)
    gap = L.X(tt) - L.X(period(*z, t_eval=tt).y[0])
    return gap, floquet_multipliers(M[None])[0]


def main():
    rows = []
    # 1. non-uniform Fourier sum
    L = ff.solve_leader(10.0, ff.Flapping.two_frequency())
    spec = SpectralLeader.get(L, 1.0)
    G = spec.transfer(0.6, 20, "in-phase")[0]
    t = np.linspace(0, 1, 512)
    tp, vp = best(lambda: spec.evaluate(t, G))
    tb, vb = best(lambda: baseline_evaluate(spec, t, G))
    rows.append(("SpectralLeader.evaluate (M = %d, 512 times)" % spec.M, tp, tb, np.max(np.abs(vp - vb))))
    # 2. emergent periodic orbit
    L = ff.solve_leader(1.315)
    tp, op = best(lambda: equilibria.emergent_orbit(L, 1.0, "in-phase", 1.227), repeat=3)
    tb, (gap_b, mu_b) = best(lambda: baseline_orbit(L, 1.0, "in-phase", 1.227), repeat=3)
    rows.append(("emergent_orbit (gamma = 1.315, in phase)", tp, tb,
                 max(np.max(np.abs(op.gap - gap_b)), np.max(np.abs(op.multipliers - mu_b)))))
    # 3. a few points of a periodic table
    f = ff.Flapping.two_frequency()
    tab = tables.PeriodicTable(lambda s: np.stack([f(s), f.derivative(s)]), 2)
    rng = np.random.default_rng(1)
    rows_i, ts = rng.integers(0, 2, 5), rng.uniform(0, 1, 5)

    def vector_baseline():
        k, x = tab._locate(ts)
        return tables._clenshaw(tab.coef[rows_i, k, :], x)
    n = 2000
    tp, vp = best(lambda: [tab.vector(rows_i, ts) for _ in range(n)][-1])
    tb, vb = best(lambda: [vector_baseline() for _ in range(n)][-1])
    rows.append((f"PeriodicTable.vector, 5 points (x{n})", tp, tb, np.max(np.abs(vp - vb))))

    # 4. the delay formulation's right-hand side, plain Python against NumPy arrays
    L1, L2 = ff.solve_leader(1.0), ff.solve_leader(1.315)
    limit = delay.PYTHON_RHS_MAX_FOLLOWERS
    problems = [("2 flyers", L2, ff.Flapping.cosine(), 2, 20.0, 1.227)]
    problems += [(f"{n} flyers", L1, ff.separation_flapping(L1, 0.3, 1.0, n, "in-phase"), n, 5.0, 0.3) for n in (5, 20)]
    for name, L, flap, n, T, g in problems:
        def run(lim):
            delay.PYTHON_RHS_MAX_FOLLOWERS = lim
            try:
                return ff.simulate(L, flap, n, T, gaps=g, formulation="delay", rtol=1e-12, atol=1e-14)
            finally:
                delay.PYTHON_RHS_MAX_FOLLOWERS = limit
        tp, rp = best(lambda: run(10**6), repeat=3)
        tb, rb = best(lambda: run(-1), repeat=3)
        tt = np.linspace(0.0, T, 401)
        rows.append((f"delay formulation, {name}", tp, tb, np.max(np.abs(rp.gaps(tt) - rb.gaps(tt)))))

    print(f"{'task':48s} {'project (s)':>12s} {'baseline (s)':>13s} {'ratio':>7s} {'max diff':>10s}")
    for name, tp, tb, diff in rows:
        print(f"{name:48s} {tp:12.4f} {tb:13.4f} {tb / tp:7.1f} {diff:10.1e}")


if __name__ == "__main__":
    main()
