import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flapping_formations as ff
from flapping_formations.analysis import solo
from flapping_formations import Flapping, solve_leader
from flapping_formations.analysis import asymptotics as asy

GAMMAS = [0.01, 0.1, 1.0, 10.0, 100.0, 1000.0]


def _reference(gamma, flapping, U0):
    """Independent route: DOP853 at the tightest tolerance from the orbit's U(0), one period."""
    def rhs(t, y):
        return [y[1], gamma * (2 * flapping(t) ** 2 - y[1] ** 1.5)]
    return solve_ivp(rhs, (0, 1), [0.0, U0], method="DOP853", rtol=2.3e-14, atol=1e-16)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_periodic_orbit_matches_tight_dop853(gamma, leaders):
    L = leaders(gamma)
    ref = _reference(gamma, L.flapping, L.U0)
    # compare at the integrator's own steps (no interpolation error); relative to U
    rel = np.max(np.abs(ref.y[1] - L.U(ref.t)) / ref.y[1])
    assert rel < 1e-12, rel
    assert abs(ref.y[1, -1] - L.U0) / L.U0 < 1e-12      # orbit closes
    assert np.max(np.abs(ref.y[0] - L.X(ref.t))) < 1e-12


def test_two_frequency_leader_matches_dop853():
    f = Flapping.two_frequency()
    L = solve_leader(3.0, f)
    ref = _reference(3.0, f, L.U0)
    assert np.max(np.abs(ref.y[1] - L.U(ref.t)) / ref.y[1]) < 1e-12


def test_callable_and_fourier_flapping_agree(rng):
    f1 = Flapping.two_frequency()
    f2 = Flapping.from_callable(lambda t: (np.cos(2 * np.pi * t) + np.cos(4 * np.pi * t)) / np.sqrt(2))
    a, b = solve_leader(2.0, f1), solve_leader(2.0, f2)
    t = rng.uniform(-2, 2, 300)
    assert np.max(np.abs(a.U(t) - b.U(t))) < 1e-13


@pytest.mark.parametrize("gamma", [0.1, 10.0, 1000.0])
def test_all_real_times_and_inverse(gamma, leaders, rng):
    L = leaders(gamma)
    t = rng.uniform(-7.5, 7.5, 2000)
    assert np.allclose(L.U(t + 1), L.U(t), rtol=0, atol=1e-13)
    assert np.allclose(L.X(t + 1) - L.X(t), L.mean_speed, rtol=0, atol=1e-12)
    assert np.max(np.abs(L.X_inv(L.X(t)) - t)) < 1e-12
    assert np.all(np.diff(L.X(np.sort(t))) > 0)
    # X' = U: compare a centred difference of X (independent of the stored U) with U
    h = 1e-5
    dX = (L.X(t + h) - L.X(t - h)) / (2 * h)
    assert np.max(np.abs(dX - L.U(t))) < 1e-7
    # earlier_time: definition and limits
    d = 0.37
    t2 = L.earlier_time(t, d)
    assert np.max(np.abs(L.X(t2) - (L.X(t) - d))) < 1e-12
    assert np.all(t2 < t)
    assert np.max(np.abs(L.earlier_time(t, 0.0) - t)) < 1e-12


def test_leader_is_immutable(leaders):
    L = leaders(1.0)
    with pytest.raises(AttributeError):
        L.gamma = 2.0


@pytest.mark.parametrize("bad", [0.0, -1.0, 1e5, float("nan")])
def test_gamma_validation(bad):
    with pytest.raises(ValueError, match="gamma"):
        solve_leader(bad)


def test_earlier_time_rejects_negative_gap(leaders):
    with pytest.raises(ValueError, match="d must be"):
        leaders(1.0).earlier_time(0.0, -0.1)


def test_mean_speed_is_one_plus_C_to_fourth_order(leaders):
    """Ubar - (1 + C) is O(gamma^4): fit the slope on gamma <= 0.3."""
    gs = np.geomspace(0.03, 0.3, 7)
    err = [abs(solve_leader(g).mean_speed - 1 - asy.C(g)) for g in gs]
    slope = np.polyfit(np.log(gs), np.log(err), 1)[0]
    assert slope == pytest.approx(4.0, abs=0.1)
    for g in [0.5, 1.0]:  # and it is small up to gamma = 1
        assert abs(leaders(g).mean_speed - 1 - asy.C(g)) < 1e-4 * g**4 * 10


@pytest.mark.parametrize("name,order", [("U_first", 2), ("U_first_C", 3), ("U_second", 4)])
def test_asymptotic_orders(name, order):
    gs = np.geomspace(0.03, 0.3, 7)
    t = np.linspace(0, 0.5, 401)
    f = getattr(asy, name)
    err = [np.max(np.abs(f(t, g) - solve_leader(g).U(t))) for g in gs]
    slope = np.polyfit(np.log(gs), np.log(err), 1)[0]
    assert slope == pytest.approx(order, abs=0.15)


def test_t2_first_order_error_is_order_R_squared():
    gs = np.geomspace(0.05, 0.5, 6)
    t = np.linspace(0, 1, 301)
    err = [np.max(np.abs(asy.t2_first(t, 0.6, g) - solve_leader(g).earlier_time(t, 0.6))) for g in gs]
    slope = np.polyfit(np.log(asy.R(gs)), np.log(err), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.15)


def test_max_speed_approaches_two_to_two_thirds(leaders):
    t = np.linspace(0, 0.5, 40001)
    target = 2 ** (2 / 3)
    gap = {g: target - np.max(leaders(g).U(t)) for g in (100.0, 1000.0)}
    assert 0 < gap[1000.0] < gap[100.0]
    assert gap[1000.0] < 2e-5
    # the O(1/gamma) quasi-steady correction vanishes at the maximum, so the gap is O(gamma^-2)
    slope = np.log(gap[1000.0] / gap[100.0]) / np.log(10)
    assert slope == pytest.approx(-2.0, abs=0.1)


def test_composite_tends_to_quasi_steady(leaders):
    t = np.linspace(0, 1, 101)
    assert np.max(np.abs(asy.U_composite(t, 1e6) - asy.U_quasi_steady(t))) < 1e-4
    assert np.max(np.abs(asy.U_composite(t, 1e-4) - asy.U_first(t, 1e-4))) < 1e-9


def test_transient_free_start_reduces_initial_error(leaders):
    for g in (0.1, 1.0):
        L = leaders(g)
        assert abs(asy.transient_free_U0(g) - L.U0) < 0.1 * abs(1.0 - L.U0)


def test_fourier_of_speed_half_period(leaders):
    L = leaders(1.0)
    c = L.U_fourier(4, period=0.5)
    assert abs(c[0] - L.mean_speed) < 1e-14
    assert 2 * abs(c[1]) == pytest.approx(float(asy.R(1.0)), rel=2e-3)   # first-order amplitude
    with pytest.raises(ValueError, match="odd harmonics"):
        solve_leader(1.0, Flapping.two_frequency()).U_fourier(3, period=0.5)


@pytest.mark.parametrize("gamma", [0.1, 10.0])
def test_scalar_speed_matches_vectorised(gamma, leaders, rng):
    """Leader.U_scalar (pure-Python Clenshaw on the same panels) equals Leader.U, panel edges included."""
    L = leaders(gamma)
    edges = np.asarray(L._rep.edges)
    t = np.concatenate([rng.uniform(-5, 5, 300), edges, edges[1:-1] - 1e-15, [0.0, 1.0, -1.0]])
    got = np.array([L.U_scalar(x) for x in t])
    assert np.max(np.abs(got - L.U(t))) < 1e-14
    assert isinstance(L.U_scalar(0.3), float)


def test_leader_transient_is_a_record_on_the_periodic_orbit():
    """Started on the periodic orbit, the initial-value solution stays on it (another integrator)."""
    import dataclasses
    L = ff.solve_leader(1.0)
    tr = ff.leader_transient(1.0, L.U0, 2.0, t_eval=np.linspace(0.0, 2.0, 9))
    assert isinstance(tr, solo.LeaderTransient)
    assert tr.gamma == 1.0 and tr.beta == 1.5 and tr.U0 == L.U0 and tr.t.shape == tr.speed.shape == (9,)
    assert np.max(np.abs(tr.speed - L.U(tr.t))) < 1e-9 and np.max(np.abs(tr.position - L.X(tr.t))) < 1e-9
    assert abs(tr.U(1.3) - L.U(1.3)) < 1e-9 and tr.X([0.5, 1.5]).shape == (2,)
    assert repr(tr) == f"LeaderTransient(gamma=1, beta=1.5, U0={L.U0:.6g}, t_end=2, 9 outputs)"
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.U0 = 2.0
