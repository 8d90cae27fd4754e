"""simulate(): the iterative formulation, the result object, validation, events."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import flapping_formations as ff


@pytest.fixture(scope="module")
def L1(leaders):
    return leaders(1.0)


@pytest.fixture(scope="module")
def sep20(L1):
    return ff.separation_flapping(L1, 0.3, 1.0, 20, "in-phase")


def _brute_force_pair(leader, V2, g0, U0, t_end, chi=1.0):
    """Flyer 2 behind the leader with pointwise root finding for X_1^{-1} (the paper's plain route)."""
    def rhs(t, y):
        s = float(leader.X_inv(np.array([y[0]]))[0])
        r = V2(t) - leader.flapping(s) * np.exp(-(t - s) / chi)
        return [y[1], leader.gamma * (2 * r * r - y[1] ** 1.5)]
    return solve_ivp(rhs, (0, t_end), [-g0, U0], method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)


def test_closed_loop_separation_flapping_keeps_every_gap(L1, sep20):
    """Separation-preserving velocities fed back: 20 gaps stay at d = 0.3 over 5 periods."""
    t = np.linspace(0, 5, 1001)
    errs = {}
    for rtol in (1e-8, 1e-11):
        r = ff.simulate(L1, sep20, 20, 5.0, gaps=0.3, rtol=rtol, atol=rtol * 1e-2, formulation="iterative")
        assert r.outcome == "completed" and r.t_end == 5.0
        errs[rtol] = np.max(np.abs(r.gaps(t) - 0.3))
        # speeds equal the leader's: the follower motions are rigid translates
        assert np.max(np.abs(r.U(t) - L1.U(t)[None])) < 1e3 * rtol
    assert errs[1e-11] < 1e-9
    assert errs[1e-11] < errs[1e-8] / 30          # the residual is solver error: it falls with rtol


def test_pair_matches_brute_force_root_finding(L1):
    """A follower started off the orbit (U0 != U1(0)) against solve_ivp + Leader.X_inv."""
    V2 = ff.Flapping.cosine()
    U0 = 1.1 * L1.U0
    ref = _brute_force_pair(L1, V2, 0.8, U0, 3.0)
    r = ff.simulate(L1, V2, 2, 3.0, gaps=0.8, U0=U0, rtol=1e-12, atol=1e-14)
    t = np.linspace(0, 3, 301)
    assert np.max(np.abs(r.X(t)[1] - ref.sol(t)[0])) < 1e-10
    assert np.max(np.abs(r.U(t)[1] - ref.sol(t)[1])) < 1e-10
    assert np.max(np.abs(r.X(t)[0] - L1.X(t))) == 0.0      # the leader is the exact periodic orbit


def test_collision_is_located_by_an_event(L1):
    """A follower flapping twice as hard catches up; the event time is where the gap is zero."""
    def strong(t):
        return 2.0 * np.cos(2 * np.pi * t)
    r = ff.simulate(L1, strong, 3, 30.0, gaps=[0.5, 2.0], rtol=1e-12, atol=1e-14)
    assert r.outcome == "collision" and r.collided
    assert r.event_pair == (1, 2)
    assert r.t_end == r.event_time < 30.0
    assert abs(r.gaps(r.event_time)[0, 0]) < 1e-10
    assert np.all(r.gaps(np.linspace(0, r.event_time * (1 - 1e-9), 200))[0] > 0)
    # independent location of the same root from the brute-force route
    ref = _brute_force_pair(L1, strong, 0.5, L1.U0, r.event_time + 0.2)
    t_ref = brentq(lambda s: L1.X(s) - ref.sol(s)[0], 0.5 * r.event_time, r.event_time + 0.2, xtol=1e-14)
    assert r.event_time == pytest.approx(t_ref, abs=1e-9)
    with pytest.raises(ValueError, match="t must be finite and <= t_end"):
        r.X(r.t_end + 1.0)


def test_break_up_event_with_d_break(L1):
    def weak(t):
        return 0.2 * np.cos(2 * np.pi * t)       # too weak to hold on (0.5 rides the wake at d = 0.275)
    r = ff.simulate(L1, weak, 2, 40.0, gaps=0.5, d_break=1.5)
    assert r.outcome == "break-up" and r.event_pair == (1, 2)
    assert r.gaps(r.event_time)[0, 0] == pytest.approx(1.5, abs=1e-9)


def test_breaking_points_where_discontinuity_arrives(L1):
    """U0 != U1(0): flyer 3 restarts when it reaches flyer 2's starting point (t_3 = 0)."""
    r = ff.simulate(L1, ff.Flapping.cosine(), 4, 3.0, gaps=0.6, U0=0.9 * L1.U0, rtol=1e-12, atol=1e-14)
    assert r.breaking_points[0] == () and r.breaking_points[1] == (0.0,)
    b3 = r.breaking_points[2][1]
    assert r.X(b3)[2, 0] == pytest.approx(r.X(0.0)[1, 0], abs=1e-12)
    b4 = r.breaking_points[3]
    assert len(b4) == 3 and b4[1] == pytest.approx(brentq(lambda s: r.X(s)[3, 0] - r.X(0.0)[2, 0], 0.0, r.t_end,
                                                          xtol=1e-14), abs=1e-10)
    assert r.X(b4[2])[3, 0] == pytest.approx(r.X(b3)[2, 0], abs=1e-12)


def test_history_convention_and_flapping_forms(L1, sep20):
    V = ff.Flapping.cosine()
    r = ff.simulate(L1, [V, V], 3, 1.0, gaps=[0.4, 0.7])
    t = np.linspace(-2, 0, 9)
    assert np.allclose(r.X(t), L1.X(t)[None] - np.array([0, 0.4, 1.1])[:, None], atol=1e-15, rtol=0)
    assert np.array_equal(r.U(t), np.tile(L1.U(t), (3, 1)))
    r2 = ff.simulate(L1, V, 3, 1.0, gaps=[0.4, 0.7])            # a single callable for all followers
    s = np.linspace(0, 1, 50)
    assert np.array_equal(r.X(s), r2.X(s))
    assert r.gaps(s).shape == (2, 50) and r.X(0.5).shape == (3, 1)


def test_result_is_immutable(L1):
    r = ff.simulate(L1, ff.Flapping.cosine(), 2, 0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.t_end = 3.0
    with pytest.raises(ValueError):
        r.initial_gaps[0] = 2.0


def test_function_survives_submodule_import():
    import flapping_formations.solvers.simulation as mod
    from flapping_formations.solvers.simulation import SimulationResult, simulate
    assert ff.simulate is simulate is mod.simulate
    assert SimulationResult is ff.SimulationResult


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_flyers=1), "n_flyers must lie in"),
    (dict(t_end=-1.0), r"t_end must lie in \[1e-06, 10000\]"),
    (dict(formulation="dde"), "formulation must be one of"),
    (dict(gaps=[0.3, 0.3]), "gaps must be a scalar or have length n_flyers - 1 = 3"),
    (dict(gaps=-0.1), r"gaps must be finite and in \(0, 10000\]"),
    (dict(U0=0.0), r"U0 must be finite and in \(0, 1000\]"),
    (dict(chi=0.0), r"chi must lie in \[0.01, 1e\+08\]"),
    (dict(rtol=1e-14), "rtol must lie in"),
    (dict(d_break=0.2), "d_break must exceed every initial gap"),
    (dict(flapping=[np.cos]), "one callable per follower, i.e. n_flyers - 1 = 3"),
    (dict(flapping=3.0), "flapping must be a SeparationFlapping"),
])
def test_validation(L1, kwargs, match):
    args = dict(leader=L1, flapping=ff.Flapping.cosine(), n_flyers=4, t_end=1.0, gaps=0.3)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ff.simulate(**args)


def test_validation_of_separation_flapping(L1, leaders):
    short = ff.separation_flapping(L1, 0.3, 1.0, 3)
    with pytest.raises(ValueError, match="needs at least 4"):
        ff.simulate(L1, short, 4, 1.0)
    other = ff.separation_flapping(leaders(10.0), 0.3, 1.0, 4)
    with pytest.raises(ValueError, match="different leader"):
        ff.simulate(L1, other, 4, 1.0)
    with pytest.raises(ValueError, match="leader must be a Leader"):
        ff.simulate("leader", short, 2, 1.0)


def test_growth_rate_fit_on_an_exact_exponential():
    from flapping_formations.solvers.simulation import _growth_rate
    t = np.linspace(0, 20, 401)
    y = 1e-14 * np.exp(1.7 * t)
    rate, window = _growth_rate(t, y, 1e-11, 1e-4)
    assert rate == pytest.approx(1.7, rel=1e-10)
    assert 1e-11 < 1e-14 * np.exp(1.7 * window[0]) and 1e-14 * np.exp(1.7 * window[1]) < 1e-4
    assert _growth_rate(t, np.full(t.size, 1e-13), 1e-11, 1e-4) == (None, None)
