"""The delay-differential formulation (method of steps) cross-checked against the iterative one."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import flapping_formations as ff
from flapping_formations.solvers import simulation
from flapping_formations.numerics import tables
from flapping_formations.numerics.tables import PeriodicTable
from flapping_formations.solvers.delay import Track


@pytest.fixture(scope="module")
def d_star():
    """In-phase equilibrium of the small-gamma theory: cos(2 pi d) = exp(-d/chi)/2, chi = 1."""
    return brentq(lambda d: np.cos(2 * np.pi * d) - np.exp(-d) / 2, 1.1, 1.3)


def test_track_reproduces_dense_output_and_inverts_it(rng):
    sol = solve_ivp(lambda t, y: [y[1], -0.3 * np.sin(y[0]) + 0.1], (0, 7), [0.0, 1.0], method="DOP853",
                    rtol=1e-10, atol=1e-12, dense_output=True)
    tr = Track(2, capacity=4)               # small capacity: exercises the growth path
    tr.extend_from_solution(sol.sol)
    tr.freeze().scalar_setup(0, 1)
    t = rng.uniform(0, 7, 300)
    assert np.max(np.abs(tr.value_all(t) - sol.sol(t))) < 1e-14
    assert np.max(np.abs(tr.value(t, np.ones(t.size, dtype=int)) - sol.sol(t)[1])) < 1e-14
    x = sol.sol(t)[0]                       # X is increasing (U > 0 here)
    assert np.max(np.abs(tr.invert(x, 0, 1) - t)) < 1e-12
    assert max(abs(tr.scalar_invert(float(a)) - b) for a, b in zip(x, t)) < 1e-12
    assert max(abs(tr.scalar_value(float(b)) - a) for a, b in zip(x, t)) < 1e-14


def test_periodic_table_error_is_measured():
    f = ff.Flapping.two_frequency()
    tab = PeriodicTable(lambda t: np.stack([f(t), f.derivative(t)]), 2)
    t = np.linspace(-3, 3, 997)
    assert tab.error < 4e-15
    assert np.max(np.abs(tab.vector_all(t)[0] - f(t))) < 1e-14
    assert max(abs(tab.scalar(1, s) - f.derivative(np.array([s]))[0]) for s in t[::37]) < 1e-13
    with pytest.raises(RuntimeError, match="not resolved"):
        PeriodicTable(lambda t: np.stack([np.sign(np.sin(2 * np.pi * t))]), 1)


def test_two_flyers_near_equilibrium_agree_over_40_periods(leaders, d_star):
    c = ff.compare_formulations(leaders(1.315), ff.Flapping.cosine(), 2, 40.0, gaps=d_star, rtol=1e-12)
    assert c.iterative.outcome == c.delay.outcome == "completed"
    assert np.max(c.max_difference) < 1e-9
    assert c.growth_rate_difference is None        # stable: nothing grows through the fit band


def test_five_flyers_agree_over_20_periods(leaders, d_star):
    c = ff.compare_formulations(leaders(1.315), ff.Flapping.cosine(), 5, 20.0, gaps=d_star, rtol=1e-12)
    assert c.t[-1] == 20.0 and c.iterative.outcome == "completed"
    assert np.max(c.difference) < 1e-9


def test_twenty_flyers_separation_preserving_agree_over_10_periods(leaders):
    """The closed loop of the book's chains (20 flyers, in phase, d = 0.3): both formulations
    keep the gap and agree.  10 periods, not 20: the difference is flat along the chain (6e-12
    at the first follower, 8e-12 at the last) and grows slowly in time (3.3e-12 over the first
    10 periods, 7.9e-12 over 20), 100x below the bound either way; half the CPU time (9 s)."""
    L = leaders(1.0)
    S = ff.separation_flapping(L, 0.3, 1.0, 20, "in-phase")
    c = ff.compare_formulations(L, S, 20, 10.0, gaps=0.3, target_gap=0.3, rtol=1e-12, n_samples=101)
    assert np.max(c.difference) < 1e-9
    assert np.max(c.deviation) < 1e-9               # and both keep the gap (closed loop, both routes)
    assert np.max(np.abs(c.delay.gaps(c.t) - 0.3)) < 1e-9


def test_unstable_spacing_difference_grows_at_the_instability_rate(leaders):
    """In phase at d = 0.7 the chain is unstable: round-off-level deviations from d = 0.7 grow
    exponentially; the difference between the formulations grows at the same fitted rate."""
    L = leaders(1.0)
    S = ff.separation_flapping(L, 0.7, 1.0, 5, "in-phase")
    c = ff.compare_formulations(L, S, 5, 20.0, gaps=0.7, target_gap=0.7, rtol=1e-12)
    assert c.iterative.outcome == c.delay.outcome == "collision"
    assert c.growth_rate_deviation > 1.0
    assert c.growth_rate_difference == pytest.approx(c.growth_rate_deviation, rel=0.1)
    # before the perturbation is amplified the runs agree to the solver's accuracy
    early = c.t < 2.0
    assert np.max(c.max_difference[early]) < 1e-10


def test_collision_and_breaking_points_agree(leaders):
    L = leaders(1.0)

    def strong(t):
        return 2.0 * np.cos(2 * np.pi * t)
    r = {f: ff.simulate(L, strong, 3, 30.0, gaps=[0.5, 2.0], formulation=f, rtol=1e-12, atol=1e-14)
         for f in ("iterative", "delay")}
    assert r["delay"].outcome == "collision" and r["delay"].event_pair == (1, 2)
    assert r["delay"].event_time == pytest.approx(r["iterative"].event_time, abs=1e-9)
    assert r["delay"].t_end == r["delay"].event_time and abs(r["delay"].gaps(r["delay"].t_end)[0, 0]) < 1e-9
    q = {f: ff.simulate(L, ff.Flapping.cosine(), 4, 2.0, gaps=0.6, U0=0.9 * L.U0, formulation=f, rtol=1e-12,
                        atol=1e-14) for f in ("iterative", "delay")}
    bi, bd = q["iterative"].breaking_points, q["delay"].breaking_points
    assert [len(b) for b in bi] == [len(b) for b in bd] == [0, 1, 2, 3]
    assert max(abs(a - b) for x, y in zip(bi, bd) for a, b in zip(x, y)) < 1e-9
    t = np.linspace(0, 2, 101)
    assert np.max(np.abs(q["iterative"].X(t) - q["delay"].X(t))) < 1e-9


def test_earlier_times_integrated_equal_earlier_times_inverted(leaders):
    """t_n from dt_n/dt = U_n/U_{n-1}(t_n) (delay) against X_{n-1}^{-1}(X_n(t)) (iterative)."""
    L = leaders(1.0)
    r = {f: ff.simulate(L, ff.Flapping.cosine(), 4, 4.0, gaps=[0.3, 0.5, 0.4], U0=1.02 * L.U0, formulation=f,
                        rtol=1e-12, atol=1e-14) for f in ("iterative", "delay")}
    t = np.linspace(0, min(r["iterative"].t_end, r["delay"].t_end), 201)
    assert t[-1] > 1.5
    Ti, Td = r["iterative"].earlier_times(t), r["delay"].earlier_times(t)
    assert np.max(np.abs(Ti - Td)) < 1e-9
    Umax = np.max(r["delay"].U(np.linspace(-1, t[-1], 2001)))
    assert np.all(t[None] - Td >= r["delay"].gaps(t) / (1.001 * Umax) - 1e-12)     # delay >= gap / max U
    X = r["delay"].X(t)
    # where t_n < 0 the upstream flyer is on its history X_1(s) - D_{n-1}
    assert np.any(Td[2] > 0) and np.any(Td[2] < 0)       # both branches of the history are used
    D = np.concatenate([[0.0], np.cumsum([0.3, 0.5, 0.4])])
    for k in range(3):
        up = np.where(Td[k] < 0, L.X(Td[k]) - D[k], r["delay"].X(np.maximum(Td[k], 0))[k])
        assert np.max(np.abs(up - X[k + 1])) < 1e-9


def test_simultaneous_breaking_points_in_a_rigid_formation(leaders):
    """In the closed loop the t_n cross each breaking point at the same instant; each crossing must be tracked."""
    L = leaders(1.0)
    from flapping_formations.solvers.simulation import BREAK_LEVELS
    S = ff.separation_flapping(L, 0.3, 1.0, 12)
    r = {f: ff.simulate(L, S, 12, 3.0, gaps=0.3, formulation=f, rtol=1e-9, atol=1e-11) for f in ("iterative", "delay")}
    bi, bd = r["iterative"].breaking_points, r["delay"].breaking_points
    # flyer n carries n - 1 breaking points, up to the BREAK_LEVELS orders that still matter
    assert [len(b) for b in bd] == [len(b) for b in bi] == [min(n - 1, BREAK_LEVELS) for n in range(1, 13)]
    assert max(abs(a - b) for x, y in zip(bi, bd) for a, b in zip(x, y)) < 1e-8


def test_convergence_study_validates_and_falls_with_tolerance(leaders):
    L = leaders(1.0)
    S = ff.separation_flapping(L, 0.3, 1.0, 3)
    st = simulation.formulation_convergence(L, S, 3, 2.0, gaps=0.3, rtols=[1e-6, 1e-10], target_gap=0.3)
    for f in ("iterative", "delay"):
        assert st.error[f][1] < st.error[f][0] / 100 and st.error[f][1] < 1e-9
        assert st.flyer_evaluations[f][1] > st.flyer_evaluations[f][0]
    with pytest.raises(ValueError, match="rtols must be non-empty values in"):
        simulation.formulation_convergence(L, S, 3, 2.0, gaps=0.3, rtols=[1e-13])


def test_break_up_event_agrees(leaders):
    L = leaders(1.0)

    def weak(t):
        return 0.2 * np.cos(2 * np.pi * t)
    r = {f: ff.simulate(L, weak, 3, 20.0, gaps=0.5, d_break=1.5, formulation=f, rtol=1e-12, atol=1e-14)
         for f in ("iterative", "delay")}
    assert r["iterative"].outcome == r["delay"].outcome == "break-up"
    assert r["iterative"].event_pair == r["delay"].event_pair
    assert r["delay"].event_time == pytest.approx(r["iterative"].event_time, abs=1e-9)
    assert r["delay"].gaps(r["delay"].event_time)[r["delay"].event_pair[0] - 1, 0] == pytest.approx(1.5, abs=1e-9)


def test_work_to_reach_interpolates_in_log_log():
    from flapping_formations.solvers.simulation import ConvergenceStudy
    st = ConvergenceStudy(rtols=np.array([1e-6, 1e-8]), error={"iterative": np.array([1e-6, 1e-10]),
                                                               "delay": np.array([1e-5, 1e-7])},
                          flyer_evaluations={"iterative": np.array([100.0, 10000.0]), "delay": np.array([1.0, 2.0])},
                          nfev={"iterative": np.array([1, 2]), "delay": np.array([1, 2])},
                          wall_time={"iterative": np.array([1.0, 2.0]), "delay": np.array([1.0, 2.0])},
                          reference="synthetic")
    w = st.work_to_reach(1e-8)
    # halfway in log error -> halfway in log work
    assert w["iterative"] == pytest.approx(1000.0) and w["delay"] is None
    assert st.work_to_reach(1e-3)["iterative"] == 100.0
    with pytest.raises(ValueError, match="measure must be"):
        st.work_to_reach(1e-8, "steps")


def test_periodic_table_small_vectors_are_bit_identical_to_the_array_route(rng):
    """vector() evaluates a few points in pure Python: same recurrence, same floating-point result."""
    from flapping_formations.solvers import delay
    f = ff.Flapping.two_frequency()
    tab = PeriodicTable(lambda t: np.stack([f(t), f.derivative(t), 2 * f(t)]), 3)
    for m in (1, 3, tables._SMALL, tables._SMALL + 1, 40):
        rows = rng.integers(0, 3, m)
        t = rng.uniform(-3, 3, m)
        got = tab.vector(rows, t)
        k, x = tab._locate(t)
        ref = tables._clenshaw(tab.coef[rows, k, :], x)      # the array route, always
        assert got.shape == (m,) and np.array_equal(got, ref), m
        assert np.max(np.abs(got - np.stack([f(t), f.derivative(t), 2 * f(t)])[rows, np.arange(m)])) < 1e-11


def _delay_both_ways(monkeypatch, *args, **kw):
    """One delay-formulation run with the plain-Python right-hand side and one with the NumPy one."""
    from flapping_formations.solvers import delay
    runs = {}
    for name, limit in (("python", 10**6), ("numpy", -1)):
        monkeypatch.setattr(delay, "PYTHON_RHS_MAX_FOLLOWERS", limit)
        runs[name] = ff.simulate(*args, formulation="delay", **kw)
    return runs["python"], runs["numpy"]


def test_plain_python_right_hand_side_equals_the_numpy_one(monkeypatch, leaders):
    """The delay formulation's two right-hand sides (plain Python for a few followers, NumPy
    arrays for many) do the same arithmetic: the same steps and the same gaps, in a line, a
    ring of unequal flyers with another drag law and kernel, and up to a collision."""
    import math
    from flapping_formations.model.equations import Model, WakeKernel

    class GaussianWake(WakeKernel):
        __slots__ = ()

        def __call__(self, lag):
            return np.exp(-(np.asarray(lag, dtype=float) / self.chi) ** 2)

        def derivative(self, lag):
            return -2 * np.asarray(lag, dtype=float) / self.chi**2 * self(lag)

        def scalar(self, lag):
            return math.exp(-(lag / self.chi) ** 2)

    L = leaders(1.315)
    L_ring = ff.solve_leader(Model(gamma=[1.0, 0.8, 1.2, 1.0], beta=2.0, wake=GaussianWake))
    L1 = leaders(1.0)
    cases = [
        ((L, ff.Flapping.cosine(), 2, 6.0), dict(gaps=1.2, rtol=1e-11, atol=1e-13)),
        ((L, lambda t: np.cos(2 * np.pi * t) + 0.1 * np.sin(4 * np.pi * t), 3, 3.0), dict(gaps=[1.1, 1.3])),
        ((L_ring, ff.Flapping.cosine(), 4, 3.0), dict(gaps=[1.0, 1.1, 0.9, 1.2], formation="ring")),
        ((L1, ff.separation_flapping(L1, 0.7, 1.0, 5, "in-phase"), 5, 20.0), dict(gaps=0.7)),  # collides
    ]
    for args, kw in cases:
        py, nu = _delay_both_ways(monkeypatch, *args, **kw)
        assert (py.outcome, py.event_pair, py.n_steps, py.nfev) == (nu.outcome, nu.event_pair, nu.n_steps, nu.nfev)
        assert py.t_end == pytest.approx(nu.t_end, rel=1e-13, abs=1e-13)
        t = np.linspace(0.0, min(py.t_end, nu.t_end), 301)
        scale = np.max(np.abs(nu.gaps(t)))
        assert np.max(np.abs(py.gaps(t) - nu.gaps(t))) <= 1e-13 * scale, args[2:]
    assert cases[-1][0][3] > py.t_end and py.outcome is ff.Outcome.COLLISION


def test_collisions_are_declared_at_every_tolerance(leaders):
    """A closing gap below the positions' error is a collision, not a reason for DOP853 to fail.

    The unstable five-flyer chain at the default tolerances used to shrink its steps to 2e-14
    at a gap of 1.3e-10 (below rtol |X| ~ 1.4e-9) and raise; a clean collision is reported at
    the iterative formulation's time (rtol 1e-12) to within the tolerance's accuracy."""
    L = leaders(1.0)
    sep = ff.separation_flapping(L, 0.7, 1.0, 5, "in-phase")
    r = ff.simulate(L, sep, 5, 20.0, gaps=0.7, formulation="delay")
    assert r.outcome == "collision" and r.t_end == r.event_time < 20.0
    k = r.event_pair[1] - 2
    assert abs(r.gaps(r.t_end)[k, 0]) < 1e-7

    def strong(t):
        return 2.0 * np.cos(2 * np.pi * t)
    ref = ff.simulate(L, strong, 3, 30.0, gaps=[0.5, 2.0], formulation="iterative", rtol=1e-12, atol=1e-14)
    for rtol in (1e-6, 1e-8, 1e-10):
        d = ff.simulate(L, strong, 3, 30.0, gaps=[0.5, 2.0], formulation="delay", rtol=rtol, atol=rtol / 100)
        assert d.outcome == "collision" and d.event_pair == ref.event_pair
        assert d.event_time == pytest.approx(ref.event_time, abs=1e3 * rtol)
