"""The collocation formulation (spectral elements in time) against the delay formulation.

The delay formulation integrates t_n as a state of the delay equations with DOP853; the
collocation formulation inverts the upstream position on Chebyshev windows.  They share no
integrator, no interpolant and no event location, so their agreement is an independent check.
"""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.solvers import simulation
from flapping_formations.solvers.collocation import ChebTrack
from flapping_formations.model.equations import Model
from flapping_formations.solvers.simulation import BREAK_LEVELS

from test_model import GaussianWake      # the test suite's second kernel (one class, nothing else)


def _pair(L, flapping, n, t_end, forms=("collocation", "delay"), **kw):
    kw.setdefault("rtol", 1e-12)
    kw.setdefault("atol", kw["rtol"] * 1e-2)
    return {f: ff.simulate(L, flapping, n, t_end, formulation=f, **kw) for f in forms}


def test_is_the_default_for_a_line_and_refused_for_a_ring(leaders):
    L = leaders(1.0)
    assert ff.simulate(L, ff.Flapping.cosine(), 2, 0.5).formulation == "collocation"
    with pytest.raises(ValueError, match=r"formulation must be one of \('delay',\) for a ring"):
        ff.simulate(L, ff.Flapping.cosine(), 3, 1.0, formation="ring", formulation="collocation")


def test_five_flyers_with_breaking_points_agree_with_the_delay_equations(leaders):
    """U0 != U1(0): breaking points down the chain, located on the windows' polynomials."""
    L = leaders(1.315)
    r = _pair(L, ff.Flapping.cosine(), 5, 6.0, gaps=[0.9, 1.2, 0.7, 1.0], U0=0.95 * L.U0)
    t = np.linspace(0, 6.0, 601)
    assert np.max(np.abs(r["collocation"].gaps(t) - r["delay"].gaps(t))) < 1e-10
    assert np.max(np.abs(r["collocation"].U(t) - r["delay"].U(t))) < 1e-10
    bc, bd = r["collocation"].breaking_points, r["delay"].breaking_points
    assert [len(b) for b in bc] == [len(b) for b in bd] == [0, 1, 2, 3, 4]
    assert max(abs(a - b) for x, y in zip(bc, bd) for a, b in zip(x, y)) < 1e-10
    # earlier times: inverted positions (collocation) = integrated t_n (delay)
    assert np.max(np.abs(r["collocation"].earlier_times(t) - r["delay"].earlier_times(t))) < 1e-10


def test_collision_and_break_up_events_agree(leaders):
    L = leaders(1.0)

    def strong(t):
        return 2.0 * np.cos(2 * np.pi * t)

    def weak(t):
        return 0.2 * np.cos(2 * np.pi * t)
    c = _pair(L, strong, 3, 30.0, gaps=[0.5, 2.0])         # plain callables: not tabulated
    assert c["collocation"].outcome == c["delay"].outcome == "collision"
    assert c["collocation"].event_pair == c["delay"].event_pair == (1, 2)
    assert c["collocation"].event_time == pytest.approx(c["delay"].event_time, abs=1e-9)
    assert abs(c["collocation"].gaps(c["collocation"].event_time)[0, 0]) < 1e-12
    s = _pair(L, weak, 3, 20.0, gaps=0.5, d_break=1.5)
    assert s["collocation"].outcome == s["delay"].outcome == "break-up"
    assert s["collocation"].event_pair == s["delay"].event_pair
    assert s["collocation"].event_time == pytest.approx(s["delay"].event_time, abs=1e-9)
    k = s["collocation"].event_pair[0] - 1
    assert s["collocation"].gaps(s["collocation"].event_time)[k, 0] == pytest.approx(1.5, abs=1e-12)


def test_closed_loop_keeps_every_gap(leaders):
    """Separation-preserving velocities fed back: 12 gaps stay at d = 0.3 within each tolerance.

    (The formation moves rigidly, and every follower's first guess, the flyer ahead's motion, is
    already the solution: the residual is round-off at every tolerance.)"""
    L = leaders(1.0)
    S = ff.separation_flapping(L, 0.3, 1.0, 12)
    t = np.linspace(0, 3.0, 601)
    err = {}
    for rtol in (1e-6, 1e-11):
        r = ff.simulate(L, S, 12, 3.0, rtol=rtol, atol=rtol * 1e-2)
        assert r.formulation == "collocation" and r.outcome == "completed"
        err[rtol] = np.max(np.abs(r.gaps(t) - 0.3))
        assert [len(b) for b in r.breaking_points] == [min(n - 1, BREAK_LEVELS) for n in range(1, 13)]
    assert err[1e-11] < 1e-11 and err[1e-6] < 1e-6


@pytest.mark.parametrize("case", ["per-flyer gamma", "gaussian wake", "beta 2"])
def test_models_other_than_the_papers(case):
    if case == "per-flyer gamma":
        L, kw = ff.solve_leader([1.0, 3.0, 0.5]), dict(gaps=[0.6, 0.9])
    elif case == "gaussian wake":
        L, kw = ff.solve_leader(Model(gamma=1.0, wake=GaussianWake)), dict(gaps=0.7, chi=0.8)
    else:
        L, kw = ff.solve_leader(1.0, beta=2.0), dict(gaps=0.7)
    r = _pair(L, ff.Flapping.cosine(), 3, 2.0, rtol=1e-11, **kw)
    t = np.linspace(0, 2.0, 81)
    assert np.max(np.abs(r["collocation"].gaps(t) - r["delay"].gaps(t))) < 1e-9


def test_stiff_flyers(leaders):
    """gamma = 1000: the drag relaxes in 1e-3 periods; the implicit windows stay accurate."""
    L = leaders(1000.0)
    r = _pair(L, ff.Flapping.cosine(), 2, 2.0, gaps=0.8, U0=1.05 * L.U0, rtol=1e-10)
    t = np.linspace(0, 2.0, 401)
    assert np.max(np.abs(r["collocation"].gaps(t) - r["delay"].gaps(t))) < 1e-8


def test_tolerance_bounds_the_error_and_work_falls_with_it(leaders):
    """Against the delay formulation at rtol 1e-13, the error stays below rtol (x10) and falls."""
    L = leaders(1.315)
    t = np.linspace(0, 10.0, 401)
    ref = ff.simulate(L, ff.Flapping.cosine(), 2, 10.0, gaps=1.2, formulation="delay", rtol=1e-13,
                      atol=1e-15).gaps(t)
    errs, work = [], []
    for rtol in (1e-4, 1e-7, 1e-10):
        r = ff.simulate(L, ff.Flapping.cosine(), 2, 10.0, gaps=1.2, rtol=rtol, atol=rtol * 1e-2)
        errs.append(np.max(np.abs(r.gaps(t) - ref)))
        work.append(r.flyer_evaluations)
        assert errs[-1] < 10 * rtol
    assert errs[2] < errs[0] and work[2] > work[0]


def test_track_evaluates_and_inverts_its_windows(rng):
    """A track of exact polynomial windows: values at the nodes, X' = U, and X(invert(x)) = x."""
    from flapping_formations.numerics.chebyshev import lobatto
    p = 12
    nodes = lobatto(p)[0]
    tr = ChebTrack(p, capacity=2)           # grows past its capacity
    x_a, a = -1.0, 0.0
    for h in (0.3, 0.5, 0.2, 0.4):
        tt = a + h * (nodes + 1) / 2
        tr.append(a, h, 1.0 + 0.2 * np.sin(2 * np.pi * tt), x_a)
        x_a = float(tr.state(np.array([a + h]))[0][0])
        a += h
    tr.freeze()
    t = np.sort(rng.uniform(0, a, 200))
    X, U = tr.state(t)
    # X is the antiderivative of U: compare with the exact integral of the interpolated sine
    exact = -1.0 + t + 0.2 * (1 - np.cos(2 * np.pi * t)) / (2 * np.pi)
    assert np.max(np.abs(X - exact)) < 1e-9
    assert np.max(np.abs(U - (1.0 + 0.2 * np.sin(2 * np.pi * t)))) < 1e-9
    s = tr.invert(X)
    assert np.max(np.abs(s - t)) < 1e-13
    assert tr.state(np.array([0.3]))[1][0] == tr.u0[1]      # a window start returns its own node value


def test_convergence_study_takes_a_subset_of_formulations(leaders):
    L = leaders(1.0)
    S = ff.separation_flapping(L, 0.3, 1.0, 3)
    st = simulation.formulation_convergence(L, S, 3, 2.0, gaps=0.3, rtols=[1e-5, 1e-9], target_gap=0.3,
                                    formulations=("collocation",))
    assert set(st.error) == {"collocation"} and np.all(st.error["collocation"] < 1e-9)
    pair = simulation.formulation_convergence(L, ff.Flapping.cosine(), 2, 2.0, gaps=0.8, rtols=[1e-6],
                                      formulations=["collocation", "iterative"])
    assert pair.error["collocation"][0] < 1e-6 and pair.error["iterative"][0] < 1e-4
    with pytest.raises(ValueError, match="formulations must be a non-empty sequence of"):
        simulation.formulation_convergence(L, S, 3, 2.0, gaps=0.3, rtols=[1e-6], formulations=("rk4",))


def test_convergence_study_keeps_the_runs_it_measured(leaders):
    """keep_runs hands back each measured run: the same integration as a direct simulate call
    with the study's arguments (atol = rtol / 100), and the same errors as a study that drops them."""
    L = leaders(1.0)
    S = ff.separation_flapping(L, 0.3, 1.0, 3)
    kept = simulation.formulation_convergence(L, S, 3, 2.0, gaps=0.3, rtols=[1e-5, 1e-8], target_gap=0.3,
                                      formulations=("iterative", "collocation"), keep_runs=True)
    plain = simulation.formulation_convergence(L, S, 3, 2.0, gaps=0.3, rtols=[1e-5, 1e-8], target_gap=0.3,
                                       formulations=("iterative", "collocation"))
    assert set(kept.runs) == {(f, r) for f in ("iterative", "collocation") for r in (1e-5, 1e-8)}
    assert plain.runs == {}
    t = np.linspace(0.0, 2.0, 57)
    for (f, r), run in kept.runs.items():
        direct = ff.simulate(L, S, 3, 2.0, gaps=0.3, rtol=r, atol=r / 100, formulation=f)
        assert np.array_equal(run.gaps(t), direct.gaps(t))
        i = list(kept.rtols).index(r)
        assert kept.error[f][i] == plain.error[f][i] == np.max(np.abs(run.gaps(np.linspace(0, 2, 201)) - 0.3))
    with pytest.raises(TypeError, match="keep_runs must be True or False"):
        simulation.formulation_convergence(L, S, 3, 2.0, gaps=0.3, rtols=[1e-6], keep_runs="yes")
