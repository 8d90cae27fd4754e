"""Fleets of unequal flyers: separation-preserving flapping per mass, its existence bound, passive ensembles."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import passive
from flapping_formations.analysis.fleet_flapping import gamma_bound
from flapping_formations.beyond import fleets
from flapping_formations.model.equations import Model
from flapping_formations.symbolic import fleets as sym


@pytest.fixture(scope="module")
def unequal():
    L = ff.solve_leader([1.0, 1.3, 1.1])
    return L, ff.separation_flapping(L, 0.4, 1.0, 3)


def test_closed_loop_keeps_every_gap(unequal):
    L, F = unequal
    assert isinstance(F, fleets.FleetFlapping) and F.one_signed.tolist() == [False, True, True]
    run = ff.simulate(L, F, 3, 4.0, rtol=1e-12, atol=1e-14)
    t = np.linspace(0, 4.0, 801)
    assert run.outcome == "completed"
    assert np.max(np.abs(run.gaps(t) - 0.4)) <= 1e-9
    # the speeds are the leader's: every flyer moves exactly like it
    assert np.max(np.abs(run.U(t)[1:] - L.U(t)[None])) <= 1e-9


def test_explicit_sum_equals_recursion_and_derivative(unequal):
    L, F = unequal
    t = np.linspace(-0.3, 1.7, 23)
    assert np.max(np.abs(F.V(t) - F.V_recursive(t))) < 1e-13
    h = 1e-5
    fd = (F.V(t + h) - F.V(t - h)) / (2 * h)
    assert np.max(np.abs(fd - F.derivative(t))) < 1e-7


def test_equal_gamma_reduces_to_the_paper(unequal):
    L1 = ff.solve_leader(1.0)
    Lm = ff.solve_leader(Model(gamma=[1.0] * 5))
    t = np.linspace(0, 1, 17)
    for signs in ("in-phase", "out-of-phase"):
        S = ff.separation_flapping(L1, 0.35, 1.0, 5, signs)
        F = fleets.FleetFlapping(Lm, 0.35, 1.0, S.signs)      # the fleet route, forced on equal flyers
        assert not F.one_signed.any()
        assert np.max(np.abs(F.V(t) - S.V(t))) < 1e-14
        assert np.max(np.abs(F.derivative(t) - S.derivative(t))) < 1e-13


def test_mean_thrust_is_the_leaders_for_every_mass(unequal):
    L, F = unequal
    t = np.arange(4096) / 4096
    leader_thrust = np.mean(L.model.thrust(L.flapping(t)))
    assert np.max(np.abs(F.mean_thrust() - leader_thrust)) < 1e-10
    # and the follower's equation holds with the leader's acceleration
    B = F.relative(t)
    for n in (1, 2):
        acc = F.gammas[n] * (L.model.thrust(B[n]) - L.model.drag(L.U(t)))
        assert np.max(np.abs(acc - L.dU(t))) < 1e-10


def test_symbolic_identities():
    f = sym.follower()
    assert f["telescopes"] and f["mean_thrust_is_mass_free"]
    assert (f["B2"].subs(sym.gn, sym.g1) - sym.V ** 2).expand() == 0      # equal masses: B^2 = V_1^2
    assert (f["gamma_min"].subs(sym.V, 0) - sym.g1) == 0                 # where V_1 = 0 the bound is gamma_1


def test_existence_boundary():
    L = ff.solve_leader(1.0)
    assert gamma_bound(L) == 1.0
    t = np.linspace(0, 1, 200001)                                         # brute force, independent of the zeros
    assert abs(np.max(1 - L.model.thrust(L.flapping(t)) / L.model.drag(L.U(t))) - 1.0) < 1e-8
    with pytest.raises(ValueError, match=r"heavier than the leader"):
        ff.separation_flapping(ff.solve_leader([1.0, 1.0 - 1e-9]), 0.3, 1.0, 2)
    F = ff.separation_flapping(ff.solve_leader([1.0, 1.0 + 1e-6]), 0.3, 1.0, 2)
    assert 0 < F.q_min[1] < 1e-6
    # heavier than its upstream neighbour is allowed as long as it is not heavier than the leader
    F = ff.separation_flapping(ff.solve_leader([1.0, 2.0, 1.2]), 0.3, 1.0, 3)
    assert np.all(F.q_min[1:] > 0)


def test_ensemble_reproducible_and_exact_at_zero_spread():
    kw = dict(n_flyers=4, t_end=3.0, steps=60)
    a = fleets.fleet_ensemble([0.0, 0.3], 3, 5, **kw)
    b = fleets.fleet_ensemble([0.0, 0.3], 3, 5, **kw)
    c = fleets.fleet_ensemble([0.0, 0.3], 3, 6, **kw)
    assert np.array_equal(a.values, b.values) and np.array_equal(a.peak, b.peak, equal_nan=True)
    assert not np.array_equal(a.values[1], c.values[1])
    assert np.all(a.values[0] == 1.0)                                       # sigma = 0: equal flyers
    assert np.max(a.peak[0]) < 1e-12                                        # ... stay on their lattice
    assert np.nanmin(a.peak[1]) > 1e-6
    assert a.fraction.shape == (2,) and np.all(a.low <= a.fraction) and np.all(a.fraction <= a.high)


def test_ensembles_in_one_run_equal_the_runs_alone():
    """Stacked ensembles (and chains integrated once for several members) give each chain's own run, bit for bit."""
    kw = dict(n_flyers=4, t_end=3.0, steps=60)
    both = fleets.fleet_ensembles([([0.0, 0.3], "gamma"), ([0.0, 0.2], "amplitude")], 3, 5, **kw)
    L = fleets._lattice(1.315, 1.0, 4, 60)
    for E, vary in zip(both, ("gamma", "amplitude")):
        assert E.parameters["vary"] == vary
        for i in range(E.sigma.size):
            for m in range(3):                     # every member alone, from its drawn factors
                r = fleets.fleet_runs(L, E.values[i, m][None], 3.0, vary=vary)[0]
                assert np.array_equal(E.peak[i, m], r.peak, equal_nan=True)
                assert E.cohesive[i, m] == (r.event is None)
    alone = fleets.fleet_ensemble([0.0, 0.2], 3, 5, vary="amplitude", **kw)
    assert np.array_equal(alone.values, both[1].values) and np.array_equal(alone.peak, both[1].peak, equal_nan=True)


def test_amplitude_factors():
    L = fleets._lattice(1.315, 1.0, 3, 60)
    same, other = fleets.fleet_runs(L, [[1.0, 1.0], [1.02, 1.0]], 2.0, vary="amplitude")
    assert np.max(same.peak) < 1e-12 and other.peak[0] > 1e-5


def test_wilson_interval_textbook_values():
    ci = fleets.wilson_interval([0, 5], [10, 10])
    lo, hi = ci.low, ci.high
    assert ci.trials.tolist() == [10, 10] and repr(ci) == "WilsonInterval(2 proportions, shape (2,), z=1.96)"
    assert np.allclose(lo, [0.0, 0.2366], atol=1e-4) and np.allclose(hi, [0.2775, 0.7634], atol=1e-4)
    for n in (12, 48):                                   # the interval always contains k/n, also at k = 0 and k = n
        k = np.arange(n + 1)
        ci = fleets.wilson_interval(k, n)
        lo, hi = ci.low, ci.high
        assert np.all(lo <= k / n) and np.all(k / n <= hi)


@pytest.mark.parametrize("call, match", [
    (lambda: fleets.wilson_interval(11, 10), r"successes must lie in \[0, trials\]"),
    (lambda: ff.chain_stability(ff.solve_leader([1.0, 1.2, 1.3]), 0.3, 1.0, 3), r"chain_stability linearises .* equal"),
    (lambda: ff.floquet_map(ff.solve_leader([1.0, 1.2]), [0.3], [1.0]), r"floquet_map linearises .* equal flyers"),
    (lambda: fleets.draw("normal", 0.1, 3, np.random.default_rng(0)), r"distribution must be one of"),
    (lambda: fleets.draw("lognormal", -0.1, 3, np.random.default_rng(0)), r"sigma must lie in \[0, 2\]"),
    (lambda: fleets.fleet_ensemble([0.1], 2, 0, n_flyers=2), r"n_flyers must lie in \[3, inf\]"),
    (lambda: fleets.fleet_ensemble([0.1], 2, 0, vary="mass"), r"vary must be one of"),
    (lambda: fleets.fleet_flapping(ff.solve_leader(1.0), 0.3, 1.0), r"n_flyers is required"),
    (lambda: fleets.fleet_flapping("L", 0.3, 1.0, 3), r"leader must be a Leader"),
    (lambda: fleets.fleet_runs(fleets._lattice(1.315, 1.0, 3, 60), [[1.0]], 1.0), r"values must have shape"),
    (lambda: fleets.fleet_runs(fleets._lattice(1.315, 1.0, 3, 60), [[1.0, -1.0]], 1.0), r"values must be finite and in \(0, 1000\]"),
    (lambda: passive.chain_runs([(fleets._lattice(1.315, 1.0, 3, 60), 0.0)], 1.0, gammas=[[1.0, 1e5]]),
     r"gammas\[0\] must lie in \[0.001, 10000\]"),
    (lambda: passive.chain_runs([(fleets._lattice(1.315, 1.0, 3, 60), 0.0)], 1.0, amplitudes=[[1.0, 0.0]]),
     r"amplitudes\[0\] must be non-zero"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# -- issue 27: zero-mean flapping, and the perturbed control ---------------------------------
def test_no_branch_of_a_lighter_follower_has_zero_mean(unequal):
    L, F = unequal
    signs, means = fleets.branch_means(L, 0.4, 1.0, 3)
    assert signs.shape == (4, 3) and np.allclose(means[:, 0], 0, atol=1e-12)
    # independent route: the mean of the recursive form V_n = B_n + V_{n-1}(t_2) K on a grid
    t = np.arange(2048) / 2048
    assert np.allclose(F.V_recursive(t).mean(axis=1), means[0], atol=1e-6)
    # B_n is one-signed with |B_n| >= sqrt(min q_n): the mean of the relative flapping is bounded away from 0
    B = F.relative(t)
    assert np.all(np.abs(B[1:].mean(axis=1)) >= np.sqrt(F.q_min[1:]) - 1e-12)
    assert np.min(np.abs(means[:, 1:])) > 0.1


def test_zero_mean_flapping_has_zero_mean_and_drifts(unequal):
    L, F = unequal
    fl = fleets.zero_mean_flappings(F)
    t = np.arange(1024) / 1024
    assert len(fl) == 2 and all(abs(np.mean(f(t))) < 1e-12 for f in fl)
    assert np.allclose(fl[0](t) - F.V(t)[1], fl[0](t[:1]) - F.V(t[:1])[1])   # V_n shifted by a constant
    run = ff.simulate(L, fl, 3, 1.0, gaps=[0.4, 0.4], rtol=1e-9, atol=1e-11)
    assert np.max(np.abs(run.gaps(np.linspace(0, run.t_end, 51)) - 0.4)) > 1e-2


def test_perturbed_control_is_a_plain_chain_run():
    """With epsilon > 0 a sigma = 0 member is the plain lattice run with its own displacement of the second gap."""
    kw = dict(gamma_mean=1.315, chi=1.0, n_flyers=4, t_end=2.0, steps=60, distribution="lognormal")
    seeds = [11, 12, 13]
    out = fleets._ensembles_chunk([0, 0, 0], seeds, cases=[["gamma", 0.0]], epsilon=1e-3, **kw)
    lat = passive.passive_lattice(ff.solve_leader(1.315), 1.0, 4, steps_per_period=60)
    for i, sd in enumerate(seeds):
        eps = 1e-3 * np.random.default_rng([sd, 1]).standard_normal()
        ref = passive.chain_run(lat, eps, 2.0)
        assert np.allclose(out["peak"][i], ref.peak, rtol=1e-12, atol=1e-15)
    assert np.unique(np.round(out["peak"], 14), axis=0).shape[0] == 3          # three distinct control chains
    e = fleets.fleet_ensemble([0.0], 3, 5, epsilon=1e-3, n_flyers=4, t_end=2.0, steps=60)
    assert e.parameters["epsilon"] == 1e-3 and np.nanmin(e.peak[0]) > 0


def test_mass_bound_refuses_a_heavier_follower_and_admits_a_lighter_one():
    L = ff.solve_leader(1.0)
    b = fleets.mass_bound(L, 0.4, 1.0, rel=1e-9)
    assert b.refused and b.bound == gamma_bound(L) == 1.0 and b.gamma1 == 1.0
    # independent route: q_n = r V_1^2 + (1 - r) D(U_1)/2 with r = 1/(1 + rel) is smallest where V_1 = 0
    t = np.linspace(0, 1, 4001)
    r = 1 / (1 + 1e-9)
    assert b.q_min == pytest.approx(np.min(r * np.cos(2 * np.pi * t) ** 2 + (1 - r) * L.U(t) ** 1.5 / 2), rel=1e-3)
    assert fleets.mass_bound(L, 0.4, 1.0, rel=1e-2).q_min > b.q_min
    with pytest.raises(ValueError, match="one gamma for all flyers"):
        fleets.mass_bound(ff.solve_leader([1.0, 1.3]), 0.4, 1.0)
    with pytest.raises(ValueError, match="rel must lie in"):
        fleets.mass_bound(L, 0.4, 1.0, rel=0.0)


def test_steady_parts_are_the_branch_means(unequal):
    L, F = unequal
    s = fleets.steady_parts(F, n_samples=1024)
    signs, means = fleets.branch_means(L, 0.4, 1.0, 3, n_samples=1024)
    assert np.array_equal(s.signs, signs) and np.array_equal(s.means, means)
    assert s.lighter.tolist() == [1, 2] and s.floor == np.min(np.abs(means[:, 1:]))
    assert np.allclose(s.mean, means[0], atol=1e-15)              # the in-phase flapping is the first branch
    t = np.arange(1024) / 1024
    assert np.allclose(s.share, F.V(t).mean(axis=1) ** 2 / np.mean(F.V(t) ** 2, axis=1)) and np.all(s.share[1:] < 1)
    E = fleets.steady_parts(fleets.fleet_flapping(ff.solve_leader(1.0), 0.4, 1.0, 3), n_samples=256)
    assert E.lighter.size == 0 and np.isnan(E.floor)
    with pytest.raises(ValueError, match="flapping must be a FleetFlapping"):
        fleets.steady_parts("F")


def test_ensemble_counts_distinct_members_and_estimated_spreads():
    e = fleets.fleet_ensemble([0.0, 0.3], 4, 7, n_flyers=4, t_end=2.0, steps=60)
    assert e.distinct(0) == 1                                     # unperturbed control: every member the same chain
    assert e.distinct(1) == 4
    assert e.estimated == [i for i in range(2) if np.isfinite(e.growth[i])] and 0 not in e.estimated
