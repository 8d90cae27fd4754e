"""The model layer: laws, fast paths, linearisation, U <= 0, per-flyer gamma, other kernels."""

import math

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.model import equations
from flapping_formations.model.equations import ExponentialWake, Model, WakeKernel, as_model

BETAS = [1.0, 1.5, 2.0, 3.0]


class GaussianWake(WakeKernel):
    """A second kernel, K = exp(-(lag/chi)^2), defined here: one new class is all it takes."""

    __slots__ = ()

    def __call__(self, lag):
        return np.exp(-(np.asarray(lag, dtype=float) / self.chi) ** 2)

    def derivative(self, lag):
        lag = np.asarray(lag, dtype=float)
        return -2 * lag / self.chi**2 * self(lag)

    def scalar(self, lag):
        return math.exp(-(lag / self.chi) ** 2)


@pytest.mark.parametrize("beta", BETAS)
def test_drag_is_odd_power_and_opposes_motion(beta):
    m = Model(gamma=1.0, beta=beta)
    U = np.linspace(-3, 3, 61)
    D = m.drag(U)
    # independent form: sign(U) |U|^beta
    np.testing.assert_allclose(D, np.sign(U) * np.abs(U) ** beta, rtol=1e-14, atol=0)
    assert np.all(np.isfinite(D)) and np.all(np.sign(D) == np.sign(U))
    assert [m.drag_scalar(float(u)) for u in U] == pytest.approx(D.tolist(), rel=1e-14, abs=0)


@pytest.mark.parametrize("beta", BETAS)
def test_slopes_match_finite_differences(beta):
    m = Model(gamma=1.0, beta=beta)
    U = np.array([-2.0, -0.7, 0.3, 1.0, 2.5])
    h = 1e-6
    np.testing.assert_allclose(m.drag_slope(U), (m.drag(U + h) - m.drag(U - h)) / (2 * h), rtol=1e-8)
    assert [m.drag_slope_scalar(float(u)) for u in U] == pytest.approx(m.drag_slope(U).tolist(), rel=1e-14)
    B = np.array([-1.3, 0.2, 0.9])
    np.testing.assert_allclose(m.thrust_slope(B), (m.thrust(B + h) - m.thrust(B - h)) / (2 * h), rtol=1e-8)


def test_backward_flyer_no_nan():
    """U <= 0: every right-hand side stays finite and the drag pushes a backward flyer forward."""
    for beta in BETAS:
        m = Model(gamma=2.0, beta=beta)
        k = m.kernel(1.0)
        U = np.array([-1.0, -1e-12, 0.0, 1e-12])
        a = m.follower_rhs(2.0, U, 0.0, 0.0, 0.5, k)
        assert np.all(np.isfinite(a))
        assert a[0] > 0 and a[2] == 0.0                 # no thrust: drag alone, opposing U < 0
        f = m.scalar_follower(2.0, k)
        assert [f(float(u), 0.0, 0.0, 0.5) for u in U] == pytest.approx(a.tolist(), rel=1e-14, abs=1e-300)


@pytest.mark.parametrize("beta", [1.5, 2.0])
def test_scalar_fast_paths_equal_vectorised(beta, rng):
    m = Model(gamma=3.0, beta=beta)
    k = m.kernel(0.8)
    U, Vn, Vu, lag = rng.uniform(0.1, 2, 20), rng.normal(size=20), rng.normal(size=20), rng.uniform(0.1, 3, 20)
    vec = m.follower_rhs(3.0, U, Vn, Vu, lag, k)
    f = m.scalar_follower(3.0, k)
    sc = np.array([f(*map(float, z)) for z in zip(U, Vn, Vu, lag)])
    np.testing.assert_allclose(sc, vec, rtol=1e-14, atol=1e-14)
    jac = m.scalar_jacobian(3.0)
    B = Vn - Vu * k(lag)
    h = 1e-6
    for b, u in zip(B[:5], U[:5]):
        a, da_db, da_du = jac(float(b), float(u))
        assert a == pytest.approx(float(m.acceleration(3.0, b, u)), rel=1e-14)
        assert da_db == pytest.approx((m.acceleration(3.0, b + h, u) - m.acceleration(3.0, b - h, u)) / (2 * h),
                                      rel=1e-7)
        assert da_du == pytest.approx((m.acceleration(3.0, b, u + h) - m.acceleration(3.0, b, u - h)) / (2 * h),
                                      rel=1e-7)


@pytest.mark.parametrize("kernel_class", [ExponentialWake, GaussianWake])
def test_kernel_derivative(kernel_class):
    k = kernel_class(0.7)
    lag = np.linspace(0.05, 3, 9)
    h = 1e-6
    np.testing.assert_allclose(k.derivative(lag), (k(lag + h) - k(lag - h)) / (2 * h), rtol=1e-7, atol=1e-12)
    assert [k.scalar(float(x)) for x in lag] == pytest.approx(k(lag).tolist(), rel=1e-15)


@pytest.mark.parametrize("beta", [1.5, 2.0])
def test_block_coefficient_is_the_thrust_derivative(leaders, beta):
    """F = dT(B_n)/dX_n about the constant-gap state, against a finite difference of the thrust itself."""
    L = leaders(2.0) if beta == 1.5 else ff.solve_leader(equations.Model(gamma=2.0, beta=beta))
    m, d, chi, sigma = L.model, 0.45, 1.3, -1
    k = m.kernel(chi)
    f = L.flapping
    t = np.linspace(0.0, 1.0, 7)
    t2 = L.earlier_time(t, d)
    Vn = sigma * f(t) + f(t2) * k(t - t2)            # separation-preserving V_2

    def thrust(x):                                   # follower displaced by x ahead of X_1 - d
        s = L.X_inv(L.X(t) - d + x)
        return m.thrust(Vn - f(s) * k(t - s))
    h = 1e-6
    fd = (thrust(h) - thrust(-h)) / (2 * h)
    F = m.block_coefficient(sigma * f(t), f(t2), f.derivative(t2), t - t2, L.U(t2), k)
    np.testing.assert_allclose(F, fd, rtol=1e-6, atol=1e-7)


def test_liouville_is_monodromy_determinant_of_constant_damping():
    m = Model(gamma=2.0, beta=2.0)
    U = np.full(64, 0.81)
    # c = 2 |U| = 1.62 constant: det M = exp(-gamma c)
    assert m.liouville(2.0, U) == pytest.approx(math.exp(-2.0 * 1.62), rel=1e-14)


def test_per_flyer_gamma():
    m = Model(gamma=[1.0, 2.0, 3.0])
    assert m.n_flyers == 3 and not m.uniform and m.leader_gamma == 1.0 and m.gamma_of(3) == 3.0
    np.testing.assert_array_equal(m.gammas(3), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="n_flyers = 4 contradicts"):
        m.gammas(4)
    assert Model(gamma=2.0).gammas(3).tolist() == [2.0, 2.0, 2.0] and Model(gamma=2.0).uniform
    assert repr(m) == "Model(gamma=[1, 2, 3], beta=1.5)"
    assert as_model(2.0) == Model(gamma=2.0) and as_model(m) is m


@pytest.mark.parametrize("kwargs, match", [
    (dict(gamma=0.0), r"gamma must lie in \[0.001, 10000\]"),
    (dict(gamma=[1.0, -1.0]), r"gamma\[1\] must lie in"),
    (dict(gamma=1.0, beta=0.5), r"beta must lie in \[1, 4\]"),
    (dict(gamma=1.0, beta=float("nan")), r"beta must lie in"),
    (dict(gamma=1.0, wake=object), "wake must be a WakeKernel subclass"),
])
def test_model_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Model(**kwargs)


def test_wake_kernel_validation():
    with pytest.raises(ValueError, match=r"chi must be finite and in \[0.01, 1e\+08\]; got -1.0"):
        ExponentialWake(-1.0)


def test_solve_leader_takes_a_model(leaders):
    L = leaders(1.0)
    assert L.model == Model(gamma=1.0) and L.gamma == 1.0
    L3 = ff.solve_leader([1.0, 2.0, 2.0])
    assert L3.gamma == 1.0 and L3.model.n_flyers == 3
    assert abs(L3.mean_speed - L.mean_speed) < 1e-13          # the leader's orbit only sees gamma_1
    with pytest.raises(ValueError, match="contradicts the model's beta"):
        ff.solve_leader(Model(gamma=1.0), beta=2.0)


def test_leader_with_beta_two_against_transient():
    """The beta = 2 periodic orbit is a fixed point of the initial-value problem (independent integrator)."""
    L = ff.solve_leader(1.0, beta=2.0)
    sol = ff.leader_transient(1.0, L.U0, 3.0, beta=2.0, rtol=1e-12, atol=1e-14)
    t = np.linspace(0.0, 3.0, 13)
    np.testing.assert_allclose(sol.U(t), L.U(t), rtol=0, atol=1e-9)
    np.testing.assert_allclose(sol.X(t), L.X(t), rtol=0, atol=1e-9)
    # the leader's acceleration is the model's right-hand side
    np.testing.assert_allclose(L.dU(t), 1.0 * (2 * np.cos(2 * np.pi * t) ** 2 - L.U(t) ** 2), rtol=1e-13, atol=1e-13)


def test_per_flyer_gamma_both_formulations_agree():
    L = ff.solve_leader([1.0, 3.0, 0.5])
    runs = {f: ff.simulate(L, ff.Flapping.cosine(), 3, 2.0, gaps=[0.6, 0.9], formulation=f, rtol=1e-11,
                           atol=1e-13) for f in ("iterative", "delay")}
    t = np.linspace(0, 2.0, 41)
    np.testing.assert_allclose(runs["iterative"].gaps(t), runs["delay"].gaps(t), rtol=0, atol=1e-8)
    # the per-flyer gamma matters: equal gammas give another motion
    same = ff.simulate(ff.solve_leader(1.0), ff.Flapping.cosine(), 3, 2.0, gaps=[0.6, 0.9])
    assert np.max(np.abs(same.gaps(t) - runs["iterative"].gaps(t))) > 1e-3


def test_another_kernel_runs_through_simulate():
    L = ff.solve_leader(Model(gamma=1.0, wake=GaussianWake))
    runs = {f: ff.simulate(L, ff.Flapping.cosine(), 3, 2.0, gaps=0.7, chi=0.8, formulation=f, rtol=1e-11,
                           atol=1e-13) for f in ("iterative", "delay")}
    t = np.linspace(0, 2.0, 41)
    np.testing.assert_allclose(runs["iterative"].gaps(t), runs["delay"].gaps(t), rtol=0, atol=1e-8)
    expo = ff.simulate(ff.solve_leader(1.0), ff.Flapping.cosine(), 3, 2.0, gaps=0.7, chi=0.8)
    assert np.max(np.abs(expo.gaps(t) - runs["iterative"].gaps(t))) > 1e-4


def test_beta_two_end_to_end():
    """beta = 2 through the whole pipeline: leader -> V_n -> closed loop -> Floquet vs a nonlinear run."""
    from flapping_formations.analysis import floquet, perturbed
    L = ff.solve_leader(Model(gamma=1.0, beta=2.0))
    # the leader's speed averages to ~1 (quasi-steady U^2 = 2 V^2) and is not the beta = 3/2 orbit
    assert abs(L.mean_speed - 1) < 0.01 and abs(L.mean_speed - ff.solve_leader(1.0).mean_speed) > 1e-4
    sep = ff.separation_flapping(L, 0.3, 1.0, 4, "in-phase")
    run = ff.simulate(L, sep, t_end=3.0, rtol=1e-11, atol=1e-13)
    t = np.linspace(0.0, 3.0, 121)
    assert run.outcome is ff.Outcome.COMPLETED and run.model.beta == 2.0
    assert np.max(np.abs(run.gaps(t) - 0.3)) <= 1e-9
    # Floquet multiplier of an unstable pair against the growth per period of a nonlinear run
    d, s = 0.3, -1
    mu = floquet.two_flyer_stability(L, d, 1.0, s)
    assert mu.verdict == "unstable" and abs(mu.multipliers[0].imag) < 1e-9 and mu.det_error < 1e-11
    pr = perturbed.perturbed_follower(L, d, 1.0, s, 1e-9, 6.0, n_out=20)
    dev = np.abs(pr.gap[0] - d)
    k = np.searchsorted(pr.t, [3.0, 5.0])
    assert (dev[k[1]] / dev[k[0]]) ** 0.5 == pytest.approx(mu.max_abs, rel=2e-3)
    # the bulk map agrees with the single-point integration, and differs from the beta = 3/2 map
    fm = floquet.floquet_map(L, [d], [1.0])
    assert fm.of(s)[0, 0] == pytest.approx(mu.max_abs, rel=1e-6)
    assert abs(floquet.floquet_map(ff.solve_leader(1.0), [d], [1.0]).of(s)[0, 0] - mu.max_abs) > 1e-3


def test_unchecked_kernel_equals_the_checked_one_and_only_the_checked_one_refuses(rng):
    """``checked=False`` (the engines' kernels, whose lags are t - s >= 0 by construction) skips the
    check, not the arithmetic: the same floats as the checked kernel, each within one rounding of
    ``math.exp`` element by element; only the checked kernel names a bad lag."""
    chi = rng.uniform(0.05, 5.0, 17)
    lag = rng.uniform(0.0, 30.0, 17)
    for c, x in ((chi, lag), (0.8, lag), (chi[:, None], lag[None, :])):
        fast, slow = Model().kernel(c, checked=False), Model().kernel(c)
        assert not fast.checked and slow.checked
        np.testing.assert_array_equal(fast(x), slow(x))
        ref = np.vectorize(lambda a, b: math.exp(-a / b))(x, c)
        np.testing.assert_allclose(fast(x), ref, rtol=4e-16, atol=0)
        K, dK = fast.with_derivative(x)
        np.testing.assert_array_equal(dK, slow.derivative(x))
    for bad in (np.array([0.5, np.nan]), -800.0, "x"):
        with pytest.raises(ValueError, match=r"lag must be real times >= -700 chi"):
            Model().kernel(1.0)(bad)
    with pytest.raises(ValueError, match=r"lag, chi must broadcast against each other; got shapes lag \(4,\), chi \(3,\)"):
        Model().kernel(np.ones(3))(np.ones(4))
    assert GaussianWake(0.7, checked=False).checked is False     # a new kernel class inherits the flag
