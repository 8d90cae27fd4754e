"""Batched runs against the serial path (one run at a time, the iterative formulation)."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.solvers.batch import OUTCOMES, simulate_batch
from flapping_formations.model.formation import Outcome



@pytest.fixture(scope="module")
def leader():
    return ff.solve_leader(gamma=1.315)


def _compare(leader, batch, b, flap, N, T, **kw):
    r = ff.simulate(leader, flap, N, T, rtol=batch.rtol, atol=batch.atol, **kw)
    assert r.outcome == batch.outcomes[b], (b, r.outcome, batch.outcomes[b])
    t = batch.t[batch.t <= min(r.t_end, batch.t_end[b])]
    diff = float(np.max(np.abs(r.gaps(t) - batch.gaps[b][:, :t.size])))
    if r.event_time is not None:
        assert batch.event_flyer[b] == r.event_pair[1]
        # a gap error of ~1e-9 moves the collision by it over the closing speed (~0.1 here)
        assert abs(batch.event_time[b] - r.event_time) < 5e-8
    else:
        assert np.isnan(batch.event_time[b]) and batch.t_end[b] == T
        assert np.all(np.isfinite(batch.gaps[b]))
    return diff


def test_members_match_serial_runs(leader):
    # passive chains (cosine flapping) with different gaps, speeds and wake decay: completed runs,
    # a collision with the leader, a collision further down the chain and a break-up
    N, T = 4, 4.0
    flap = ff.Flapping.cosine()
    gaps = np.array([[0.9, 1.1, 1.0], [0.6, 0.6, 0.6], [0.08, 1.0, 1.0], [1.0, 0.25, 1.0], [1.2, 1.3, 1.4]])
    U0 = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [2.0, 1.0, 1.0], [1.0, 1.0, 1.7], [0.2, 1.0, 1.0]]) \
        * leader.U0
    chi = np.array([1.0, 0.7, 1.0, 1.3, 1.0])
    gmax = np.array([3.0, 3.0, 3.0, 3.0, 1.5])
    batch = simulate_batch(leader, flap, N, T, gaps=gaps, U0=U0, chi=chi, d_break=gmax)
    assert batch.outcomes == (Outcome.COMPLETED, Outcome.COLLISION, Outcome.COLLISION, Outcome.COLLISION,
                              Outcome.BREAK_UP)
    assert batch.event_flyer.tolist() == [0, 4, 2, 3, 2]
    worst = max(_compare(leader, batch, b, flap, N, T, gaps=gaps[b], U0=U0[b], chi=chi[b], d_break=gmax[b])
                for b in range(gaps.shape[0]))
    assert worst < 1e-8
    # rows after a member's end are not results
    ended = np.array([o != Outcome.COMPLETED for o in batch.outcomes])
    assert np.all(np.isnan(batch.gaps[ended][..., -1]))


def test_member_alone_equals_member_in_batch(leader):
    flap = ff.Flapping.cosine()
    gaps = np.array([[0.7, 0.8], [1.1, 0.9], [0.95, 1.05]])
    full = simulate_batch(leader, flap, 3, 4.0, gaps=gaps)
    alone = simulate_batch(leader, flap, 3, 4.0, gaps=gaps[1])
    assert alone.n_members == 1
    # each member keeps its own steps: the same steps alone or in company; the values differ only
    # by the summation order of the stage sums over differently sized arrays (far below rtol)
    assert alone.n_steps[0] == full.n_steps[1]
    np.testing.assert_allclose(alone.gaps[0], full.gaps[1], rtol=0, atol=1e-11)


def test_separation_preserving_member_keeps_its_gap(leader):
    # an independent route: a SeparationFlapping keeps every gap at d exactly
    d, chi, N = 0.6, 1.0, 5
    sep = ff.separation_flapping(leader, d=d, chi=chi, n_flyers=N, signs="in-phase")
    res = simulate_batch(leader, sep, N, 3.0, gaps=d, chi=chi, n_members=2)
    assert all(o == Outcome.COMPLETED for o in res.outcomes)
    assert np.max(np.abs(res.gaps - d)) < 1e-8


def test_bad_inputs(leader):
    flap = ff.Flapping.cosine()
    with pytest.raises(ValueError, match="gaps"):
        simulate_batch(leader, flap, 3, 1.0, gaps=np.ones((2, 3)))
    with pytest.raises(ValueError, match=r"gaps must be finite and in \(0, 10000\]"):
        simulate_batch(leader, flap, 3, 1.0, gaps=[-1.0, 1.0])
    with pytest.raises(ValueError, match="n_members"):
        simulate_batch(leader, flap, 3, 1.0, gaps=np.ones((2, 2)), n_members=3)
    with pytest.raises(ValueError, match="flapping"):
        simulate_batch(leader, np.cos, 3, 1.0)
    with pytest.raises(ValueError, match="d_break"):
        simulate_batch(leader, flap, 3, 1.0, gaps=1.0, d_break=0.5)
    with pytest.raises(ValueError, match="rtol"):
        simulate_batch(leader, flap, 3, 1.0, rtol=1.0)
    with pytest.raises(ValueError, match="t_eval"):
        simulate_batch(leader, flap, 3, 1.0, t_eval=[0.0, 2.0])


def test_fast_table_of_several_tables_matches_each_table(leader):
    """One FastTable over tables with different panel counts: bit-identical to one table at a time,
    and equal to PeriodicTable.vector (the scalar-per-point route) to round-off."""
    from flapping_formations.solvers.batch import FastTable
    from flapping_formations.numerics.tables import PeriodicTable
    tabs = [PeriodicTable(lambda t: np.array([np.cos(2 * np.pi * t), np.exp(np.sin(2 * np.pi * t))]), 2, m0=4),
            PeriodicTable(lambda t: np.array([np.sin(6 * np.pi * t) ** 3]), 1, m0=32)]
    assert tabs[0].M != tabs[1].M
    joined = FastTable(tabs)
    t = np.random.default_rng(3).uniform(-2.0, 5.0, 300)
    for r_joined, (tab, r) in enumerate([(0, 0), (0, 1), (1, 0)]):
        rows = np.full(t.size, r_joined)
        one = FastTable(tabs[tab])(np.full(t.size, r), t)
        assert np.array_equal(joined(rows, t), one)
        assert np.max(np.abs(one - tabs[tab].vector(np.full(t.size, r), t))) < 1e-14
    mixed = np.random.default_rng(4).integers(0, 3, t.size)
    ref = np.choose(mixed, [FastTable(tabs[0])(np.zeros(t.size, int), t), FastTable(tabs[0])(np.ones(t.size, int), t),
                            FastTable(tabs[1])(np.zeros(t.size, int), t)])
    assert np.array_equal(joined(mixed, t), ref)


def test_two_flyer_batch_without_samples_ends_where_the_sampled_one_does(leader):
    """The dense output is skipped when nothing reads it: the final state must not depend on t_eval."""
    F = ff.separation_flapping(leader, 0.4, 1.0, 2, "in-phase")
    kw = dict(gaps=np.array([0.38, 0.4, 0.43]), chi=1.0, rtol=1e-9, atol=1e-11)
    few = simulate_batch(leader, F, 2, 3.0, t_eval=np.array([0.0, 3.0]), **kw)
    many = simulate_batch(leader, F, 2, 3.0, t_eval=np.linspace(0.0, 3.0, 61), **kw)
    assert np.array_equal(few.gaps[:, :, -1], many.gaps[:, :, -1])
    assert np.array_equal(few.n_steps, many.n_steps)
    assert np.all(np.isfinite(many.gaps))                     # every sample was filled from a dense output
