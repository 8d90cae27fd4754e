"""Stability of separation-preserving flapping: Floquet multipliers, nonlinear runs, small-gamma criterion."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flapping_formations as ff
from flapping_formations.analysis import floquet, perturbed, strategies
from flapping_formations.model.formation import Outcome
from flapping_formations.analysis.separation import intervals_where
from flapping_formations.model.leader import LagSpline
from flapping_formations.symbolic import numeric


@pytest.mark.parametrize("gamma", [1.0, 10.0])
def test_floquet_map_matches_dop853(leaders, gamma):
    """Bulk RK4 monodromies against DOP853 at rtol 1e-12 with t2 from the exact inverse in every call."""
    L = leaders(gamma)
    d, chi = (np.array([0.23, 0.71]), np.array([0.4, 2.0])) if gamma == 1 else (np.array([0.71]), np.array([0.8]))
    m = floquet.floquet_map(L, d, chi).max_abs
    for i, di in enumerate(d):
        for j, cj in enumerate(chi):
            for k, s in enumerate((1, -1)):
                ref = floquet.two_flyer_stability(L, di, cj, s, exact_t2=True)
                assert abs(m[k, i, j] - ref.max_abs) <= 2e-7 * max(1, ref.max_abs)


def test_monodromy_determinant_is_liouville(leaders):
    """det M = exp(-3/2 gamma int sqrt(U1)): an exact identity the integration must reproduce."""
    r = floquet.two_flyer_stability(leaders(1.0), 0.37, 1.3, -1)
    assert r.det_error < 1e-11
    assert abs(abs(r.multipliers[0] * r.multipliers[1]) - np.exp(-1.5 * np.mean(np.sqrt(leaders(1.0).U(
        (np.arange(4096) + 0.5) / 4096))))) < 1e-10


def test_nonlinear_growth_per_period_matches_largest_multiplier(leaders):
    L = leaders(1.0)
    d, s = 0.3, -1
    mu = floquet.two_flyer_stability(L, d, 1.0, s)
    assert mu.verdict == "unstable" and abs(mu.multipliers[0].imag) < 1e-9
    run = perturbed.perturbed_follower(L, d, 1.0, s, 1e-9, 6.0, n_out=20)
    dev = np.abs(run.gap[0] - d)
    k = np.searchsorted(run.t, [3.0, 5.0])
    growth = (dev[k[1]] / dev[k[0]]) ** 0.5
    assert growth == pytest.approx(mu.max_abs, rel=2e-3)


def test_small_gamma_floquet_reproduces_derived_criterion(leaders):
    """At gamma = 0.01 the exact Floquet verdict is the sign of S = sigma[cos 2 pi d + 2 pi chi sin 2 pi d]."""
    L = leaders(0.01)
    d = np.linspace(0.03, 0.97, 24)
    chi = np.array([0.3, 1.0, 3.0])
    m = floquet.floquet_map(L, d, chi).max_abs
    D, C = np.meshgrid(d, chi, indexing="ij")
    for k, s in enumerate((1, -1)):
        S = floquet.stability_criterion(s, D, C)
        far = np.abs(S) > 0.2
        assert np.all((m[k] < 1)[far] == (S > 0)[far])
    # exchange point on chi = 1 between 0.25 and 0.5 against chi_crit(d) = 1
    dd = np.linspace(0.4, 0.55, 151)
    mm = floquet.floquet_map(L, dd, [1.0], signs=(1,)).max_abs[0, :, 0]
    d_switch = dd[np.argmax(mm > 1)]
    d_theory = dd[np.argmin(np.abs(numeric("chi_crit")(dd) - 1.0))]
    assert abs(d_switch - d_theory) < 3e-3


def test_block_coefficient_tends_to_symbolic_small_gamma_form(leaders):
    """The exact F(t) approaches the small-gamma hill_F with an error of order R ~ gamma (fitted slope)."""
    t = np.linspace(0, 1, 97)
    F0 = numeric("hill_F")(t, 1.0, 0.35, 0.8)
    errs = []
    gammas = [0.002, 0.004, 0.008]
    for g in gammas:
        L = ff.solve_leader(g)
        F = floquet.block_coefficient(L, t, 0.35, 0.8, 1, L.flapping, L.flapping.derivative)
        errs.append(np.max(np.abs(F - F0)))
    assert np.polyfit(np.log(gammas), np.log(errs), 1)[0] == pytest.approx(1.0, abs=0.1)


def test_lag_spline_matches_exact_earlier_time(leaders, rng):
    L = leaders(10.0)
    lag = LagSpline(L, [0.3, 0.9])
    t = rng.uniform(-2, 5, 200)
    for i, d in enumerate((0.3, 0.9)):
        assert np.max(np.abs(t - lag(t)[:, i] - L.earlier_time(t, d))) < 1e-11


def _baseline(L, d, chi, sigma, eps, t_end):
    """Reference: (X2, U2) formulation with X1^{-1} by the leader's own inversion in every call."""
    sep = ff.separation_flapping(L, d, chi, 2, [1, sigma])
    f = L.flapping

    def rhs(t, y):
        s = float(L.X_inv(np.array([y[0]]))[0])
        B = sep.V(np.array([t]))[1, 0] - f(s) * np.exp(-(t - s) / chi)
        return [y[1], L.gamma * (2 * B * B - y[1] * np.sqrt(abs(y[1])))]

    def hit(t, y):
        return L.X(t) - y[0]
    hit.terminal = True
    return solve_ivp(rhs, (0, t_end), [-(d + eps), L.U0], method="DOP853", rtol=1e-11, atol=1e-13,
                     events=hit, dense_output=True)


def test_collision_time_and_gap_match_baseline_formulation(leaders):
    L = leaders(1.0)
    run = perturbed.perturbed_follower(L, [0.2, 0.2], 1.0, [-1, 1], [-1e-4, 1e-4], 8.0)
    assert run.outcome[0] is Outcome.COLLISION and run.outcome[1] is Outcome.COMPLETED and run.trend[1] == "returns"
    ref = _baseline(L, 0.2, 1.0, -1, -1e-4, 8.0)
    assert ref.t_events[0].size == 1
    assert abs(run.event_time[0] - ref.t_events[0][0]) < 1e-7
    sel = run.t < run.event_time[0] - 0.05
    gap_ref = L.X(run.t[sel]) - ref.sol(run.t[sel])[0]
    assert np.max(np.abs(run.gap[0, sel] - gap_ref)) < 1e-8
    assert np.all(np.isnan(run.gap[0, run.t > run.event_time[0]]))


def test_chain_first_block_is_two_flyer_problem(leaders):
    L = leaders(1.0)
    ch = floquet.chain_stability(L, 0.62, 1.0, 4, [1, -1, 1, -1])
    two = floquet.two_flyer_stability(L, 0.62, 1.0, -1)
    assert ch.max_abs[0] == pytest.approx(two.max_abs, rel=1e-7)
    assert ch.chain_stable == bool(np.all(ch.max_abs < 1))
    assert ch.margin == pytest.approx(1 - np.max(ch.max_abs))
    # block_sweep computes the same blocks by another path
    assert floquet.block_sweep(L, [0.62], 1.0, 4, "out-of-phase").max_abs[0] == pytest.approx(ch.max_abs[2], rel=1e-7)


def test_intervals_with_sample_endpoints():
    x = np.arange(8.0)
    mask = np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)
    assert intervals_where(x, mask, endpoints="samples") == [(1.0, 2.0), (4.0, 4.0), (7.0, 7.0)]
    assert intervals_where(x, mask) == [(0.5, 2.5), (3.5, 4.5), (6.5, 7.0)]


@pytest.mark.parametrize("kwargs, match", [
    (dict(d=-0.1), "d must be"), (dict(chi=0.0), r"chi must lie in \[0.01, 1e\+08\]"), (dict(sigma=2), "sigma must be"),
    (dict(sigma=1.7), "sigma must be"), (dict(epsilon=0.0), "epsilon must satisfy"),
    (dict(epsilon=0.5), "epsilon must satisfy"), (dict(t_end=-1.0), r"t_end must lie in \[1e-06, 10000\]"),
    (dict(d_break=0.2), "d_break must exceed"),
])
def test_perturbed_follower_validation(leaders, kwargs, match):
    args = dict(d=0.3, chi=1.0, sigma=1, epsilon=1e-4, t_end=1.0)
    gm = kwargs.pop("d_break", None)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        perturbed.perturbed_follower(leaders(1.0), args["d"], args["chi"], args["sigma"], args["epsilon"],
                                     args["t_end"], d_break=gm)


def test_stability_validation(leaders):
    L = leaders(1.0)
    with pytest.raises(ValueError, match="leader must be"):
        floquet.two_flyer_stability("L", 0.3, 1.0, 1)
    with pytest.raises(ValueError, match="sigma must be"):
        floquet.two_flyer_stability(L, 0.3, 1.0, 0)
    with pytest.raises(ValueError, match="n_flyers must lie"):
        floquet.chain_stability(L, 0.3, 1.0, 1, "in-phase")
    with pytest.raises(ValueError, match="d_values must be"):
        floquet.floquet_map(L, [0.0], [1.0])
    with pytest.raises(ValueError, match="chi_values must be"):
        floquet.floquet_map(L, [0.3], [-1.0])


def test_chain_criterion_predicts_blocks_at_small_gamma(leaders):
    """Small-gamma chain criterion (upstream first harmonic) against exact block multipliers."""
    L = leaders(0.05)
    n_ok = n_all = 0
    for signs in ("in-phase", "out-of-phase"):
        for d in (0.07, 0.41, 0.63, 0.88, 1.2):
            S = floquet.chain_criterion(L, d, 1.0, 6, signs).criterion
            c = floquet.chain_stability(L, d, 1.0, 6, signs)
            far = np.abs(S) > 0.1
            n_ok += int(np.sum((S > 0)[far] == c.stable[far]))
            n_all += int(np.sum(far))
    assert n_all > 30 and n_ok == n_all
    # for n = 2 the chain criterion is the pair's S
    assert floquet.chain_criterion(L, 0.41, 1.0, 2, "in-phase").criterion[0] == pytest.approx(
        float(floquet.stability_criterion(1, 0.41, 1.0)), rel=0.05)


def test_select_signs_picks_stable_then_cheaper(leaders):
    L = leaders(1.0)
    sel = strategies.select_signs(L, 0.4, 1.0, 5)
    assert sel.all_stable
    check = floquet.chain_stability(L, 0.4, 1.0, 5, sel.signs)
    assert check.chain_stable and np.allclose(check.max_abs, sel.max_abs, rtol=1e-6)
    # the uniform in-phase chain is not stable at this gap (flyer 3), so the rule must deviate from it
    assert not floquet.chain_stability(L, 0.4, 1.0, 5, "in-phase").chain_stable
    assert np.any(sel.signs[1:] == -1)
    # at d = 0.2 only + is stable for each flyer, and it is chosen
    assert strategies.select_signs(L, 0.2, 1.0, 3).signs.tolist() == [1, 1, 1]
    # at gamma = 10, d = 0.45 both signs are stable for flyer 2: the cheaper one is chosen
    L10 = leaders(10.0)
    mx = floquet.floquet_map(L10, [0.45], [1.0]).max_abs[:, 0, 0]
    assert np.all(mx < 1)
    rms = {s: ff.separation_flapping(L10, 0.45, 1.0, 2, [1, s]).rms()[1] for s in (1, -1)}
    assert strategies.select_signs(L10, 0.45, 1.0, 2).signs[1] == min(rms, key=rms.get)


def test_goldilocks_map_matches_zones(leaders):
    """Map (bulk RK4 over chi) and zones (per-gap blocks built from separation_flapping) agree."""
    L = leaders(0.1)
    d = np.linspace(0.05, 1.0, 40)
    gm = strategies.goldilocks_map(L, d, [0.5, 1.0])
    z = strategies.goldilocks_zones(L, d, 1.0, 2)
    h = d[1] - d[0]
    for s in ("in-phase", "out-of-phase"):
        samples = intervals_where(d, gm[s][:, 1], endpoints="samples")
        assert len(z.zones[s]) == len(samples) >= 1
        for (lo, hi), (a, b) in zip(z.zones[s], samples):
            # each end at the interpolated crossing: beyond the last sample inside, short of the first outside
            assert (lo == a == d[0] or a - h < lo < a) and (hi == b == d[-1] or b < hi < b + h)


def test_goldilocks_map_reuses_a_floquet_map(leaders):
    """A given floquet_map (signs in the other order) gives the masks of the map computed inside;
    a map of other gaps is refused."""
    L = leaders(1.0)
    d, chi = np.linspace(0.05, 1.0, 24), [0.3, 1.0, 3.0]
    gm = strategies.goldilocks_map(L, d, chi)
    fm = floquet.floquet_map(L, d, chi, signs=(-1, 1))
    reused = strategies.goldilocks_map(L, d, chi, floquet=fm)
    for s in ("in-phase", "out-of-phase"):
        assert np.array_equal(gm[s], reused[s]) and gm[s].any()
    with pytest.raises(ValueError, match="floquet must be the floquet_map"):
        strategies.goldilocks_map(L, d[:-1], chi, floquet=fm)


def test_goldilocks_zone_ends_converge_with_the_grid(leaders):
    """The interpolated ends of a 40-gap grid agree with a 4x finer grid far better than the
    coarse spacing (linear interpolation of the criteria: error O(h^2))."""
    L = leaders(1.0)
    coarse = strategies.goldilocks_zones(L, np.linspace(0.05, 0.95, 31), 1.0, 2).zones
    fine = strategies.goldilocks_zones(L, np.linspace(0.05, 0.95, 121), 1.0, 2).zones
    h = 0.9 / 30
    for s in coarse:
        assert len(coarse[s]) == len(fine[s]) >= 1
        ends = np.array(coarse[s]) - np.array(fine[s])
        assert np.max(np.abs(ends)) < h / 5, (s, coarse[s], fine[s])


def test_block_sweep_is_a_record_and_its_pair_block_is_two_flyer_stability(leaders):
    """At n = 2 the block is the pair's: max_abs against DOP853 (two_flyer_stability), gap by gap."""
    import dataclasses
    L = leaders(1.0)
    gaps = [0.2, 0.47, 0.9, 1.3]
    for signs, sigma in (("in-phase", 1), ("out-of-phase", -1)):
        bs = floquet.block_sweep(L, gaps, 1.0, 2, signs)
        assert isinstance(bs, floquet.BlockSweep)
        assert bs.n == 2 and bs.chi == 1.0 and bs.signs.tolist() == [1, sigma] and bs.n_steps >= 200
        assert bs.d.tolist() == gaps and bs.max_abs.shape == (4,)
        ref = [floquet.two_flyer_stability(L, d, 1.0, sigma, rtol=1e-11) for d in gaps]
        assert np.max(np.abs(bs.max_abs - [r.max_abs for r in ref])) < 1e-7
        assert bs.stable.tolist() == [r.stable for r in ref]
        text = repr(bs)
        assert text.startswith("BlockSweep(n=2, chi=1, signs=+" + ("+" if sigma == 1 else "-")) and "4 d in [0.2, 1.3]" in text
        assert len(text) < 120
    with pytest.raises(dataclasses.FrozenInstanceError):
        bs.n = 3
    with pytest.raises(ValueError):
        bs.max_abs[0] = 0.0                      # read-only arrays
    d_in = np.array([0.3, 0.6])
    floquet.block_sweep(L, d_in, 1.0, 3)
    d_in[0] = 0.4                                # the caller's array is not frozen by the record


def test_chain_criterion_is_a_record_and_its_first_block_is_the_pair_criterion(leaders):
    """Block 2's upstream neighbour is the leader, V_1 = cos(2 pi t): A = 1, theta = 0, and S_2 is the pair's S."""
    L = leaders(0.05)
    cc = floquet.chain_criterion(L, 0.41, 1.0, 5, "out-of-phase")
    assert isinstance(cc, floquet.ChainCriterion)
    assert cc.n_flyers == 5 and cc.signs.tolist() == [1, -1, 1, -1, 1]
    assert cc.criterion.shape == cc.amplitude.shape == cc.phase.shape == (4,)
    assert cc.amplitude[0] == pytest.approx(1.0, abs=1e-12) and cc.phase[0] == pytest.approx(0.0, abs=1e-12)
    assert cc.criterion[0] == pytest.approx(float(floquet.stability_criterion(-1, 0.41, 1.0)), rel=1e-10)
    assert cc.stable.tolist() == (cc.criterion > 0).tolist()
    assert repr(cc) == (f"ChainCriterion(d=0.41, chi=1, signs=+-+-+, predicted stable blocks "
                        f"{int(np.sum(cc.criterion > 0))} of 4)")
