"""The numerics and engine pieces that the layered package shares, each against an exact route.

Hermite interpolation (exact for cubics), Fourier rows (a direct sum), the adaptive engine
(an exponential, and its failure rule) and the fixed-step engines (constant coefficients against
the matrix exponential; the delayed march against a delay equation with a closed form).
"""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from flapping_formations.numerics.fourier import FourierRows
from flapping_formations.numerics.hermite import hermite
from flapping_formations.solvers.fixed_step import delay_march, monodromy_rk4
from flapping_formations.solvers.ode import IntegrationError, dop853


def test_hermite_reproduces_cubics_exactly(rng):
    a, b, c, e = rng.normal(size=4)
    h = 0.37

    def p(x):
        return ((a * x + b) * x + c) * x + e

    def dp(x):
        return (3 * a * x + 2 * b) * x + c
    s = np.linspace(0.0, 1.0, 11)
    got = hermite(p(0.0), p(h), dp(0.0), dp(h), h, s)
    np.testing.assert_allclose(got, p(s * h), rtol=0, atol=1e-14)


def test_fourier_rows_equal_the_direct_sum(rng):
    c = rng.normal(size=(3, 4)) + 1j * rng.normal(size=(3, 4))
    rows = FourierRows(c)
    t = np.linspace(-1.3, 2.1, 17)
    k = np.arange(4)
    direct = np.real(c[:, :1]) + 2 * np.real(c[:, 1:, None] * np.exp(2j * np.pi * k[1:, None] * t[None])).sum(axis=1)
    for r in range(3):
        np.testing.assert_allclose(rows(np.full(t.shape, r), t), direct[r], atol=1e-13)
        d = 2 * np.real(c[r, 1:, None] * 2j * np.pi * k[1:, None] * np.exp(2j * np.pi * k[1:, None] * t[None])).sum(axis=0)
        np.testing.assert_allclose(rows.derivative(np.full(t.shape, r), t), d, atol=1e-12)


def test_dop853_integrates_an_exponential_and_refuses_to_fail_silently():
    sol = dop853(lambda t, y: y, (0.0, 1.0), [1.0], rtol=1e-12, atol=1e-14, what="growth")
    assert sol.y[0, -1] == pytest.approx(math.e, rel=1e-11)
    with pytest.raises(IntegrationError, match="blow-up failed"):      # y' = y^2 from 1 ends at t = 1
        dop853(lambda t, y: y * y, (0.0, 2.0), [1.0], rtol=1e-10, atol=1e-12, what="blow-up")


def test_rk4_monodromy_of_constant_coefficients_is_the_matrix_exponential():
    gamma, F, c, n = 1.7, -3.0, 0.4, 400
    M = monodromy_rk4(gamma, np.full(2 * n + 1, c), lambda k: F, n, ())
    exact = expm(np.array([[0.0, 1.0], [gamma * F, -gamma * c]]))
    np.testing.assert_allclose(M, exact, rtol=0, atol=1e-10)        # RK4: error ~ h^4 ~ 4e-11
    M2 = monodromy_rk4(gamma, np.full(2 * 2 * n + 1, c), lambda k: F, 2 * n, ())
    ratio = np.max(np.abs(M - exact)) / np.max(np.abs(M2 - exact))
    assert 12 < ratio < 20                                          # fourth order: halving h divides by 16


def test_delay_march_solves_a_delay_equation_with_a_closed_form():
    # y' = a y(t - tau) has the solution e^{lam t} when lam = a e^{-lam tau}; start on it (history e^{lam t})
    lam, tau = -0.7, 0.37
    a = lam * math.exp(lam * tau)

    def error(n):
        h = 1.0 / n
        L = int(math.ceil(tau * n)) + 6
        hist = np.exp(lam * (np.arange(L) - (L - 1)) * h)[:, None]
        end = delay_march(lambda j, y, yd: a * yd, hist, tau, n, 1, [0])
        return abs(end[-1, 0] - math.exp(lam))
    e1, e2 = error(100), error(200)
    assert e1 < 1e-8
    assert 10 < e1 / e2 < 20          # fourth order (RK4 with cubic stencils): halving h divides by ~16


def test_bracketed_secant_against_brentq():
    """Illinois regula falsi, elementwise, against scipy's Brent on the same brackets."""
    from scipy.optimize import brentq
    from flapping_formations.numerics.roots import NotConverged, bracketed_secant
    c = np.array([0.1, 0.5, 1.3, 2.0, 3.0])
    calls = []

    def f(x, i):
        calls.append(i.size)
        return np.log1p(x ** 3) - c[i]

    lo, hi = np.zeros(5), np.full(5, 3.0)
    r = bracketed_secant(f, lo, hi, f(lo, np.arange(5)), f(hi, np.arange(5)), xtol=1e-13)
    ref = [brentq(lambda x, k=k: np.log1p(x ** 3) - c[k], 0.0, 3.0, xtol=1e-14) for k in range(5)]
    assert np.max(np.abs(r - ref)) < 1e-12
    assert calls[-1] < 5 or len(calls) < 40                 # members stop being evaluated once converged
    with pytest.raises(ValueError, match="sign change"):
        bracketed_secant(f, lo, hi, np.ones(5), np.ones(5), xtol=1e-6)
    with pytest.raises(NotConverged):
        bracketed_secant(f, lo, hi, f(lo, np.arange(5)), f(hi, np.arange(5)), xtol=1e-15, max_iter=2)


def test_delay_march_per_member_delays_equal_scalar_delays():
    """One delay per member: each member's run equals the scalar-delay run of the same equation."""
    n, a = 50, -1.3
    taus = np.array([0.1, 0.23, 0.37])
    L = 24
    hist = np.ones((L, 1, taus.size, 1))
    both = delay_march(lambda j, y, yd: a * yd, hist, taus, n, 1, 0)
    for i, tau in enumerate(taus):
        one = delay_march(lambda j, y, yd: a * yd, np.ones((L, 1, 1)), float(tau), n, 1, 0)
        assert np.allclose(both[:, 0, i, 0], one[:, 0, 0], rtol=1e-14, atol=1e-15)
