"""Passive chains after refereeing (issue 27, items 1-5): lattice branches, like-with-like theories,
separation-preserving chains that decay, the one collision rule, unequal flyers.

Every reference comes from another route: the DOP853 shooting of ``emergent_orbit``, the linear
theory against a nonlinear run, a finer step, an exact special case, scipy's t interval.
"""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import passive as pv
from flapping_formations.model.formation import Outcome
from flapping_formations.numerics.stats import mean_interval


@pytest.fixture(scope="module")
def leader():
    return ff.solve_leader(1.315)


@pytest.fixture(scope="module")
def branches(leader):
    return pv.passive_branches(leader, 1.0, 21, steps_per_period=100)


def test_branches_are_the_emergent_orbits(leader, branches):
    # three stable branches, tightest first; flyer 2 of each against the DOP853 shooting in s = X1^{-1}(X2)
    assert len(branches) == 3
    sp = [x.mean_gap[-1] for x in branches]
    assert abs(sp[0] - 0.178) < 1e-3 and abs(sp[1] - 1.218) < 1e-3 and abs(sp[2] - 2.231) < 1e-3
    for x in branches:
        eo = ff.emergent_orbit(leader, 1.0, "in-phase", d_guess=float(x.mean_gap[1]))
        assert abs(eo.mean_gap - x.mean_gap[1]) < 1e-6
        assert np.all(x.max_abs < 1)
    # the tightest branch is the default lattice, bit for bit
    assert np.array_equal(pv.passive_lattice(leader, 1.0, 21, steps_per_period=100).gap, branches[0].gap)


def test_growth_on_every_branch_against_linear_theory(branches):
    # nonlinear runs (chain engine) against the exact transfer with n^{-1/2} spreading and the averaged
    # inverse transform; measured on L1 over flyers 10-20: exact +0.2 %, averaged (same correction) -3.9 %
    sv = pv.branch_survey(branches[:1], [1e-7], 30.0, window=(10, 20), n_transfer=15)
    g, ex, av = sv.growth()[0], sv.predicted()[0], sv.predicted(averaged=True)[0]
    assert abs(g - 1.8020) < 1e-3
    assert abs(ex / g - 1) < 0.005                      # like with like: both with the spreading
    assert -0.05 < av / g - 1 < -0.03                   # the averaged theory, corrected alike, is ~4 % short
    assert sv.periods_per_flyer()[0] == pytest.approx(1.266, abs=0.01)


def test_paper_lattice_grows_slowly_and_third_branch_decays(branches):
    sv = pv.branch_survey(branches[1:], [1e-7], 45.0, window=(6, 14), n_transfer=15)
    g, inv = sv.growth(), sv.linear_growth()
    assert 1.1 < g[0] < 1.25 and g[1] < 1                # L2 amplifies slowly, L3 lets the wave decay
    assert np.all(np.abs(inv / g - 1) < 0.01)            # the averaged inverse transform, within 1 %
    assert sv.transfers[1].rho_max < 1 + 1e-4            # L3: no frequency amplifies (rho -> 1 at omega -> 0)
    assert np.all(np.isfinite(sv.periods_per_flyer())) and sv.periods_per_flyer()[1] > sv.periods_per_flyer()[0]


def test_separation_chains_decay_where_the_transfer_is_below_one(leader):
    # the linear transfer (harmonic balance) against nonlinear runs: d = 0.3 in phase amplifies,
    # d = 0.9 out of phase decays (rho_max = 0.999)
    scan = pv.separation_scan(leader, [0.3, 0.9], 1.0, 15, steps_per_period=100)
    assert scan.amplifies[0, 0] and scan.decays[1, 1] and not scan.amplifies[1, 1]
    sl = [pv.separation_lattice(leader, d, 1.0, 17, s, steps_per_period=100) for d, s in ((0.3, "in-phase"), (0.9, "out-of-phase"))]
    r = pv.chain_runs([(x, 1e-4) for x in sl], 45.0)       # the wave reaches flyer 16 in ~40 periods
    assert r[0].growth((10, 16)) > 1.05 and r[1].growth((10, 16)) < 0.99
    assert r[1].event is None


def test_collision_is_the_gap_closing_at_the_resolution_floor(leader):
    # the L1 chain widened by 1e-3: at 100 steps per period flyer 13's gap reaches the two-step floor
    # (declared a collision there); at 400 steps its gap is resolved down to ~0.009 and reopens, and
    # flyer 14's gap doubles instead: the chain lengths differ by one flyer
    out = {}
    for M in (100, 400):
        lat = pv.passive_lattice(leader, 1.0, 16, steps_per_period=M)
        r = pv.chain_run(lat, 1e-3, 11.5, samples_per_period=M)
        out[M] = (lat, r)
    lat, r = out[100]
    t_ev, who, kind = r.event
    assert (who, kind) == (13, Outcome.COLLISION)
    gaps = pv.run_gaps(lat, r)
    k = int(np.searchsorted(r.t, t_ev))                  # the gap at the event is at the floor, 2 h U
    assert 0 < np.nanmin(gaps[who - 2]) < 2.2 / 100
    lat4, r4 = out[400]
    assert r4.n_intact == 13 and r4.event[1:] == (14, Outcome.BREAK_UP)
    assert 2 / 400 < np.nanmin(pv.run_gaps(lat4, r4)[11]) < 0.0125       # flyer 13
    assert k > 0


def test_unequal_flyers_lattice_is_a_fixed_point_of_the_engine(leader):
    # shooting (plain-float RK4, solvers.fixed_step) against the chain engine (vectorised RK4):
    # unperturbed, a chain of unequal masses and amplitudes stays on its own lattice to round-off
    rng = np.random.default_rng(3)
    g = 1.315 * np.concatenate([[1.0], np.exp(0.1 * rng.standard_normal(5))])
    amp = np.concatenate([[1.0], np.exp(0.1 * rng.standard_normal(5))])
    for kw in ({"gammas": g}, {"amplitudes": amp}):
        lat = pv.passive_lattice(leader, 1.0, 6, steps_per_period=50, **kw)
        assert np.all(lat.residual[1:] < 1e-11) and np.ptp(lat.mean_gap[1:]) > 1e-4     # disordered
        assert np.max(pv.chain_run(lat, 0.0, 3.0).peak) < 1e-11


def test_heterogeneous_growth_reduces_to_the_equal_chain(leader):
    # sigma = 0: every member is the equal chain (the same growth as a direct run, exactly)
    hg = pv.heterogeneous_growth(leader, 1.0, 8, [0.0, 0.2], 3, 5, vary="amplitude", t_end=12.0, window=(3, 7))
    lat = pv.passive_lattice(leader, 1.0, 8, steps_per_period=50)
    direct = pv.chain_run(lat, 1e-7, 12.0).growth((3, 7))
    # stacked or alone: the same run, up to the round-off of the positions (1e-16 |X|) over epsilon = 1e-7
    assert np.allclose(hg.growth[0], direct, rtol=1e-7, atol=0)
    ok = np.isfinite(hg.growth[1])                         # a member without a lattice is counted, not dropped
    assert ok.sum() >= 2 and np.ptp(hg.growth[1][ok]) > 0 and hg.lost[1] == (~ok).sum()
    # member m draws z_n from the generator seeded (seed, m), the same z_n at every spread
    z = np.array([np.random.default_rng([5, m]).standard_normal(7) for m in range(3)])
    assert hg.values.shape == (2, 3, 7) and np.all(hg.values[0] == 1) and np.allclose(hg.values[1], np.exp(0.2 * z))


def test_mean_interval_against_scipy():
    from scipy import stats
    x = np.array([1.61, 1.58, 1.66, 1.60, 1.71, np.nan])
    iv = mean_interval(x)
    lo, hi = stats.t.interval(0.95, 4, loc=np.mean(x[:5]), scale=stats.sem(x[:5]))
    assert abs(iv.low - lo) < 1e-12 and abs(iv.high - hi) < 1e-12 and iv.n == 5
    with pytest.raises(ValueError, match="confidence"):
        mean_interval(x, confidence=1.5)
    with pytest.raises(ValueError, match="at least 2 samples"):
        mean_interval([1.6])                                     # one sample has no spread
    with pytest.raises(ValueError, match="axis"):
        mean_interval(x, axis=3)
    with pytest.raises(ValueError, match="values must be an array of real numbers"):
        mean_interval(["x", "y"])
    assert np.isnan(mean_interval([1.6, np.nan]).low)            # one finite value left: NaN interval (documented)


def test_validation(leader):
    with pytest.raises(ValueError, match="gammas"):
        pv.passive_lattice(leader, 1.0, 3, gammas=[2.0, 1.0, 1.0])         # not the leader's gamma
    with pytest.raises(ValueError, match="amplitudes"):
        pv.passive_lattice(leader, 1.0, 3, amplitudes=[1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="vary"):
        pv.heterogeneous_growth(leader, 1.0, 5, [0.1], 2, 1, vary="frequency")
    with pytest.raises(ValueError, match="seed"):
        pv.heterogeneous_growth(leader, 1.0, 5, [0.1], 2, -1)
    with pytest.raises(ValueError, match="count"):
        pv.passive_branches(leader, 1.0, 3, count=0)


def test_survey_validation(branches):
    with pytest.raises(ValueError, match="t_end"):
        pv.branch_survey(branches[:2], [1e-7], [10.0, 20.0, 30.0])
    with pytest.raises(ValueError, match="window"):
        pv.branch_survey(branches[:1], [1e-7], 10.0, window=(5, 40))
