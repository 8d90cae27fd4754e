"""Geometry as data: open lines and closed rings of the same model."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.model.formation import LINE, RING, Outcome, as_formation


@pytest.fixture(scope="module")
def L1():
    return ff.solve_leader(1.0)


def test_ring_conserves_its_circumference(L1):
    gaps = [0.5, 0.7, 0.6, 0.55]
    r = ff.simulate(L1, ff.Flapping.cosine(), 4, 3.0, gaps=gaps, formation="ring", U0=[1.0, 0.95, 1.05, 1.0])
    assert r.formation is not LINE and r.formation == RING and r.formulation == "delay"
    assert r.outcome is Outcome.COMPLETED and r.circumference == pytest.approx(sum(gaps), rel=1e-15)
    t = np.linspace(0.0, 3.0, 61)
    g = r.gaps(t)
    assert g.shape == (4, 61)
    np.testing.assert_allclose(g[:, 0], gaps, rtol=0, atol=1e-14)
    assert np.max(np.abs(g.sum(axis=0) - sum(gaps))) < 1e-12
    assert np.ptp(g[1]) > 1e-3                      # the ring moves: the gaps are not frozen
    assert r.earlier_times(t).shape == (4, 61)


def test_ring_with_a_far_closing_gap_is_a_line(L1):
    """With flyer 1 30 units behind flyer N, e^{-30} of wake reaches it: flyer 1 flies solo like the leader."""
    gaps = [0.6, 0.9]
    ring = ff.simulate(L1, ff.Flapping.cosine(), 3, 2.0, gaps=gaps + [30.0], formation="ring", rtol=1e-11,
                       atol=1e-13)
    line = ff.simulate(L1, ff.Flapping.cosine(), 3, 2.0, gaps=gaps, rtol=1e-11, atol=1e-13)
    t = np.linspace(0.0, 2.0, 41)
    np.testing.assert_allclose(ring.gaps(t)[:2], line.gaps(t), rtol=0, atol=1e-8)
    np.testing.assert_allclose(ring.U(t)[0], L1.U(t), rtol=0, atol=1e-8)


def test_ring_collision_is_reported_with_the_pair(L1):
    strong = ff.Flapping.from_fourier({1: 0.5}, normalize=False)
    faster = lambda t: 1.6 * strong(t)              # noqa: E731  flyer 1 flaps harder and catches flyer 3
    r = ff.simulate(L1, [faster, strong, strong], 3, 30.0, gaps=[1.0, 1.0, 0.3], formation="ring")
    assert r.outcome is Outcome.COLLISION and r.event_pair == (3, 1)
    assert r.gaps(r.event_time)[2, 0] == pytest.approx(0.0, abs=1e-8)


@pytest.mark.parametrize("kwargs, match", [
    (dict(formation="circle"), "formation must be 'line' or 'ring'"),
    (dict(formation="ring", formulation="iterative"), r"formulation must be one of \('delay',\) for a ring"),
    (dict(formation="ring", gaps=[0.5, 0.5]), r"gaps must be a scalar or have length n_flyers = 3"),
])
def test_ring_validation(L1, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ff.simulate(L1, ff.Flapping.cosine(), 3, 1.0, **kwargs)


def test_ring_rejects_separation_flapping(L1):
    sep = ff.separation_flapping(L1, 0.3, 1.0, 3)
    with pytest.raises(ValueError, match="a ring needs one callable"):
        ff.simulate(L1, sep, 3, 1.0, formation="ring")


def test_formation_indices():
    assert as_formation("line") is not None and LINE.followers(3).tolist() == [1, 2]
    assert RING.followers(3).tolist() == [0, 1, 2] and RING.upstream(3).tolist() == [2, 0, 1]
    assert LINE.n_gaps(4) == 3 and RING.n_gaps(4) == 4 and repr(RING) == "RING"
