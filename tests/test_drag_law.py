"""The general drag law: the solo flyer's numerics against independent routes and the derived asymptotics."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import drag_law as dl


def test_quadratic_drag_mean_speed_three_routes():
    """beta = 2, gamma = 1: collocation orbit, Riccati monodromy and a long DOP853 run agree to 1e-10."""
    L = ff.solve_leader(1.0, beta=2.0)
    ric = dl.riccati_mean_speed(1.0)
    sol = ff.leader_transient(1.0, 1.0, 30.0, beta=2.0, rtol=1e-13, atol=1e-15)
    X29, X30 = sol.X([29.0, 30.0])
    assert abs(L.mean_speed - ric) < 1e-10
    assert abs(L.mean_speed - (X30 - X29)) < 1e-10
    # 1 + C is within O(R^4) of it: the residual is the fourth-order term to a few per cent
    R, C, C4 = float(dl.R(1.0, 2.0)), float(dl.C(1.0, 2.0)), float(ff.symbolic.numeric("drag_C4")(1.0, 2.0))
    assert abs(L.mean_speed - 1 - C) < 0.05 * R**4
    assert abs(L.mean_speed - 1 - C - C4) < 0.05 * abs(C4)


@pytest.mark.parametrize("gamma", [0.1, 1.0, 10.0])
def test_linear_drag_mean_speed_is_exactly_the_mean_thrust(gamma):
    L = ff.solve_leader(gamma, beta=1.0)
    assert abs(L.mean_speed - 1.0) < 2e-14
    t = np.linspace(0, 1, 101)
    assert np.max(np.abs(dl.U_first(t, gamma, 1.0) - L.U(t))) < 1e-12     # first order is exact


def test_mean_speed_error_orders():
    """|U_mean - 1 - C| ~ gamma^4 and |U_mean - 1 - C - C4| ~ gamma^6 (fitted, beta = 3/2)."""
    gs = np.geomspace(0.1, 0.8, 5)
    r2, r4 = [], []
    for g in gs:
        L = ff.solve_leader(g, beta=1.5)
        c, c4 = float(dl.C(g, 1.5)), float(ff.symbolic.numeric("drag_C4")(g, 1.5))
        r2.append(abs(L.mean_speed - 1 - c))
        r4.append(abs(L.mean_speed - 1 - c - c4))
    assert np.polyfit(np.log(gs), np.log(r2), 1)[0] == pytest.approx(4.0, abs=0.1)
    assert np.polyfit(np.log(gs), np.log(r4), 1)[0] == pytest.approx(6.0, abs=0.25)


def test_error_orders_fit():
    e = dl.error_orders(2.0, np.geomspace(0.03, 0.3, 5))
    for k, p in {"first order": 2, "first order + C": 3, "second order": 4, "mean speed": 4}.items():
        assert e.slopes[k] == pytest.approx(p, abs=0.1), k
    lin = dl.error_orders(1.0, [0.1, 0.3])
    assert all(v is None for v in lin.slopes.values())


def test_pair_multiplier_modulus_special_cases():
    L1 = ff.solve_leader(0.7, beta=1.0)
    assert dl.pair_multiplier_modulus(L1) == pytest.approx(np.exp(-0.35), rel=1e-14)
    L2 = ff.solve_leader(0.7, beta=2.0)
    assert dl.pair_multiplier_modulus(L2) == pytest.approx(np.exp(-0.7 * L2.mean_speed), rel=1e-13)


def test_validation():
    with pytest.raises(ValueError, match="beta"):
        dl.R(1.0, 0.5)
    with pytest.raises(ValueError, match="gamma"):
        dl.C(-1.0, 2.0)
    with pytest.raises(ValueError, match="gammas"):
        dl.error_orders(2.0, [0.1])


@pytest.mark.parametrize("beta", [1.0, 2.0])
def test_pair_multiplier_modulus_matches_floquet(beta):
    """The stable sign's complex pair (d = 0.3 in phase, d = 0.6 out of phase) has the closed-form modulus."""
    L = ff.solve_leader(1.0, beta=beta)
    closed = dl.pair_multiplier_modulus(L)
    for d, sigma in ((0.3, 1), (0.6, -1)):
        r = ff.two_flyer_stability(L, d, 1.0, sigma)
        assert r.stable and abs(r.multipliers[0].imag) > 1e-6
        assert abs(abs(r.multipliers[0]) - closed) < 1e-9
    assert not ff.two_flyer_stability(L, 0.3, 1.0, -1).stable


def test_fourth_order_mean_term_closes_the_mean_speed():
    """C4 against the periodic orbit (the residual after 1 + C + C4 is far below C4) and its exact zeros."""
    for beta in (1.5, 2.0):
        L = ff.solve_leader(0.1, beta=beta)
        c, c4 = float(dl.C(0.1, beta)), float(dl.C4(0.1, beta))
        assert abs(L.mean_speed - 1 - c - c4) < 1e-3 * abs(c4)
    assert float(dl.C4(0.5, 1.0)) == 0.0                          # linear drag: the equation is linear
    assert abs(float(dl.C4(1e-3, 3.0))) < 1e-6 * abs(float(dl.C4(1e-3, 2.0)))   # beta = 3: no gamma^4 term
    assert dl.C4([0.1, 0.2], 2.0).shape == (2,)
    with pytest.raises(ValueError, match="beta"):
        dl.C4(1.0, 0.5)


def test_quadratic_check_is_the_riccati_route_and_the_fourth_order_term():
    q = dl.quadratic_check(1.0)
    assert q.mean_speed == ff.solve_leader(1.0, beta=2.0).mean_speed and q.riccati == dl.riccati_mean_speed(1.0)
    assert q.difference < 1e-10
    assert q.excess == pytest.approx(q.C4, rel=0.05)              # what 1 + C misses is C_4, to a few per cent
    assert q.in_R4 * q.R**4 == pytest.approx(q.excess, rel=1e-14)
    with pytest.raises(ValueError, match="gamma must lie in"):
        dl.quadratic_check(100.0)


def test_error_orders_against_the_predicted_orders():
    gs = np.geomspace(0.03, 0.3, 5)
    quad, cubic, lin = (dl.error_orders(b, gs) for b in (2.0, 3.0, 1.0))
    assert quad.as_predicted(0.1) and quad.predicted == dl.PREDICTED_ORDERS and not quad.exact
    assert "mean speed" not in cubic.predicted and cubic.as_predicted(0.1)
    assert cubic.slopes["mean speed"] > 5                         # the gamma^4 term vanishes: faster than predicted
    assert not dataclass_replace(quad, slopes=dict(quad.slopes, **{"second order": 3.5})).as_predicted(0.1)
    assert lin.exact and not lin.as_predicted(0.1) and lin.largest_error < 1e-12
    with pytest.raises(ValueError, match="tol must lie in"):
        quad.as_predicted(-1.0)


def dataclass_replace(obj, **changes):
    from dataclasses import replace
    return replace(obj, **changes)
