"""Aerodynamic delay and first-order lag of the thrust, and noise (flapping_formations.beyond.robustness)."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.analysis import floquet
from flapping_formations.beyond import robustness as rb


@pytest.fixture(scope="module")
def leader():
    return ff.solve_leader(1.0)


@pytest.mark.parametrize("d, sigma", [(0.3, -1), (0.7, -1)])
def test_no_delay_is_the_paper_block(leader, d, sigma):
    ref = ff.two_flyer_stability(leader, d, 1.0, sigma)
    r = rb.delayed_stability(leader, d, 1.0, sigma, n_steps=400)
    assert r.size == 2
    assert np.max(np.abs(np.sort_complex(r.multipliers[:2]) - np.sort_complex(ref.multipliers))) < 1e-8 * max(
        1.0, ref.max_abs)


@pytest.mark.parametrize("d, sigma", [(0.3, 1)])
def test_small_delay_and_lag_approach_the_paper(leader, d, sigma):
    ref = ff.two_flyer_stability(leader, d, 1.0, sigma).max_abs
    # the change is first order in the delay (the lag): halving it halves the change
    e_tau = [abs(rb.delayed_stability(leader, d, 1.0, sigma, thrust_delay=t).max_abs - ref) for t in (4e-3, 2e-3)]
    e_lag = [abs(rb.delayed_stability(leader, d, 1.0, sigma, thrust_lag=t).max_abs - ref) for t in (4e-3, 2e-3)]
    for e in (e_tau, e_lag):
        assert 0 < e[1] < e[0] < 0.05
        assert 1.6 < e[0] / e[1] < 2.4


def test_discretisation_converges_at_fourth_order(leader):
    ref = rb.delayed_stability(leader, 0.3, 1.0, 1, thrust_delay=0.05, n_steps=1600).multipliers[0]
    ns = np.array([100, 200, 400])
    err = [abs(rb.delayed_stability(leader, 0.3, 1.0, 1, thrust_delay=0.05, n_steps=int(n)).multipliers[0] - ref) for n in ns]
    slope = np.polyfit(np.log(ns), np.log(err), 1)[0]
    assert -4.5 < slope < -3.5
    assert err[-1] < 1e-9


@pytest.mark.parametrize("d, sigma, delay, lag, eps", [(0.3, 1, 0.25, 0.0, 1e-9), (0.7, -1, 0.1, 0.05, 1e-6)])
def test_nonlinear_growth_matches_leading_multiplier(leader, d, sigma, delay, lag, eps):
    lin = rb.delayed_stability(leader, d, 1.0, sigma, thrust_delay=delay, thrust_lag=lag, n_steps=100)
    runs = rb.delayed_runs(leader, d, 1.0, sigma, [eps], 8, thrust_delay=delay, thrust_lag=lag, n_steps=100)
    assert np.all(np.abs(runs.growth - np.log(lin.max_abs)) < 5e-3)
    assert (runs.growth[0] < 0) == lin.stable


def test_delay_map_at_zero_delay_is_the_floquet_map(leader):
    d, chi = np.array([0.2, 0.45, 0.7, 0.9]), np.array([0.5, 2.0])
    m = rb.delay_map(leader, d, chi, [0.0, 0.1, 0.2], n_steps=200)
    ref = ff.floquet_map(leader, d, chi, n_steps=200)
    assert np.allclose(m.max_abs[:, 0], ref.max_abs, rtol=1e-9, atol=0)
    # the largest delay: where a sign is stable at tau = 0 it is positive, and the sign attaining it
    # is still stable just below it
    stable0 = np.any(ref.max_abs < 1, axis=0)
    assert np.all((m.max_delay > 0) == stable0)
    assert np.all(m.max_delay <= 0.2)


def test_noise_process_statistics():
    n = rb.FlappingNoise(0.3, np.arange(400), 1, 40.0, correlation_time=0.5, spacing=0.125)
    knots = np.arange(1, 300) * 0.125
    x = n(np.broadcast_to(knots, (400, knots.size)), np.arange(400), np.zeros(knots.size, dtype=int))
    assert abs(np.std(x) / 0.3 - 1) < 0.05
    # spline of an AR(1) sequence: the correlation of knot values one knot apart (independent sum)
    rho = np.exp(-0.125 / 0.5)
    w = np.array([1, 4, 1]) / 6
    cov = lambda lag: sum(w[i] * w[k] * rho ** abs(i - k + lag) for i in range(3) for k in range(3))  # noqa: E731
    r1 = np.mean(x[:, 1:] * x[:, :-1]) / np.mean(x * x)
    assert abs(r1 - cov(1) / cov(0)) < 0.03
    assert np.all(n(np.full((3, 1), -1.0), np.arange(3), np.array([0])) == 0)


def test_wilson_interval_closed_forms():
    z = 1.96
    ci = rb.wilson_interval(0, 10)
    lo, hi = ci.low, ci.high
    assert lo == 0 and abs(hi - z * z / (10 + z * z)) < 1e-12
    ci = rb.wilson_interval(10, 10)
    lo, hi = ci.low, ci.high
    assert hi == 1 and abs(lo - 10 / (10 + z * z)) < 1e-12
    ci = rb.wilson_interval(50, 100)
    lo, hi = ci.low, ci.high
    assert ci.estimate == 0.5 and repr(ci) == "WilsonInterval(50/100: [0.4038, 0.5962], z=1.96)"
    assert abs((lo + hi) / 2 - 0.5) < 1e-12


def test_ensembles_are_reproducible(tmp_path):
    kw = dict(n_members=4, t_end=3.0, rtol=1e-6, cache_dir=None)
    a = rb.noise_outcomes("passive", [0.3], seed=3, **kw)
    b = rb.noise_outcomes("passive", [0.3], seed=3, **kw)
    c = rb.noise_outcomes("passive", [0.3], seed=4, **kw)
    assert np.array_equal(a.event_time, b.event_time) and np.array_equal(a.final_error, b.final_error)
    assert not np.allclose(a.final_error, c.final_error, rtol=1e-3, atol=0)
    assert np.all((a.ci_loss[:, 0] <= a.p_loss) & (a.p_loss <= a.ci_loss[:, 1]))
    # the cache returns the same numbers
    d1 = rb.noise_outcomes("passive", [0.3], seed=3, **{**kw, "cache_dir": tmp_path})
    d2 = rb.noise_outcomes("passive", [0.3], seed=3, **{**kw, "cache_dir": tmp_path})
    assert d2.from_cache and not d1.from_cache and np.array_equal(d2.final_error, a.final_error)


def test_zero_noise_is_no_noise(leader):
    from flapping_formations.solvers.batch import simulate_batch
    kw = dict(gaps=[0.2, 0.19], chi=1.0, n_members=2, t_eval=np.linspace(0, 1, 5), rtol=1e-6)
    a = simulate_batch(leader, leader.flapping, 3, 1.0, **kw)
    b = simulate_batch(leader, leader.flapping, 3, 1.0, noise=rb.FlappingNoise(0.0, [1, 2], 2, 1.0), **kw)
    c = simulate_batch(leader, leader.flapping, 3, 1.0, noise=rb.FlappingNoise(0.05, [1, 2], 2, 1.0), **kw)
    assert np.array_equal(a.gaps, b.gaps)
    assert np.all(np.isfinite(c.gaps)) and not np.allclose(a.gaps[:, :, -1], c.gaps[:, :, -1], rtol=0, atol=1e-6)


@pytest.mark.parametrize("call, match", [
    (lambda L: rb.delayed_stability(L, 0.3, 1.0, 1, thrust_delay=-0.1), "thrust_delay must be 0 or lie in"),
    (lambda L: rb.delayed_stability(L, 0.3, 1.0, 1, thrust_delay=1e-5), "thrust_delay must be 0 or lie in"),
    (lambda L: rb.delayed_stability(L, 0.3, 1.0, 1, thrust_lag=50.0), "thrust_lag must be 0 or lie in"),
    (lambda L: rb.delayed_stability(L, 0.3, 1.0, 1, thrust_delay=0.01, n_steps=50), "n_steps must be >= 1/thrust_delay"),
    (lambda L: rb.delayed_stability(L, -0.3, 1.0, 1), r"d must lie in \[1e-06, 10000\]"),
    (lambda L: rb.delayed_stability(L, 0.3, 1.0, 0), "sigma"),
    (lambda L: rb.delay_map(L, [0.3], [1.0], [0.1, 0.2]), "delay_values must be increasing, start at 0"),
    (lambda L: rb.delayed_runs(L, 0.3, 1.0, 1, 0.2, 8), "epsilon must be nonzero"),
    (lambda L: rb.noise_outcomes("sideways", [0.1], d=0.3), "kind must be one of"),
    (lambda L: rb.noise_outcomes("in-phase", [-0.1], d=0.3), "eta_values must be"),
    (lambda L: rb.noise_outcomes("passive", [0.1], d=0.3), "d must be None"),
    (lambda L: rb.FlappingNoise(0.1, [1], 1, 10.0, correlation_time=0.0), "correlation_time must lie in"),
    (lambda L: rb.wilson_interval(3, 2), "successes must lie in"),
    (lambda L: __import__("flapping_formations").simulate_batch(
        L, L.flapping, 2, 1.0, n_members=3, noise=rb.FlappingNoise(0.1, [1, 2], 1, 1.0)), "noise has 2 members"),
])
def test_bad_input(leader, call, match):
    with pytest.raises(ValueError, match=match):
        call(leader)


def test_edited_or_truncated_noise_cache_is_computed_again(tmp_path):
    """Trust issue, item 2: one status set to 1 in the sweep cache made the published P(loss) 1.0; a
    truncated file crashed the chapter.  Both are now recomputed with one warning."""
    from flapping_formations.numerics.cache import CacheWarning
    kw = dict(n_members=4, t_end=3.0, rtol=1e-6, cache_dir=tmp_path, seed=3)
    a = rb.noise_outcomes("passive", [0.1], **kw)
    assert np.all(a.p_loss == 0.0)
    (npz,) = tmp_path.glob("*.npz")
    with np.load(npz) as z:
        arrays = {k: z[k].copy() for k in z.files}
    arrays["field:status"][...] = 1
    with open(npz, "wb") as fh:
        np.savez(fh, **arrays)
    for attack in (lambda: None, lambda: npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])):
        attack()
        with pytest.warns(CacheWarning, match=str(npz)):
            b = rb.noise_outcomes("passive", [0.1], **kw)
        assert not b.from_cache and np.array_equal(b.p_loss, a.p_loss)
        assert np.array_equal(b.final_error, a.final_error)


def test_forged_delay_map_entry_is_computed_again(leader, tmp_path, monkeypatch):
    import hashlib
    import io

    from flapping_formations.numerics.cache import CacheWarning
    monkeypatch.setenv("FLAPPING_FORMATIONS_CACHE", str(tmp_path))
    args = (leader, [0.3, 0.5], [1.0], [0.0, 0.1])
    a = rb.delay_map(*args, n_steps=100)
    marker = tmp_path / "executed"

    class Forged:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    payloads = []
    for bad in (np.zeros((2, 2)), np.full(a.max_abs.shape, np.nan), np.array([Forged()], dtype=object)):
        buf = io.BytesIO()
        np.save(buf, bad, allow_pickle=True)
        payloads.append(buf.getvalue())
    for payload in payloads:
        for ref in (tmp_path / "refs").rglob("*"):
            if ref.is_file():                       # the forger recomputes the checksum
                obj = tmp_path / "objects" / ref.read_text()
                head = obj.read_bytes().split(b"\n", 1)[0]
                data = head + b"\n" + payload
                digest = hashlib.sha256(data).hexdigest()
                (tmp_path / "objects" / digest).write_bytes(data)
                ref.write_text(digest)
        with pytest.warns(CacheWarning, match="cannot be used"):
            b = rb.delay_map(*args, n_steps=100)
        assert not marker.exists() and np.array_equal(b.max_abs, a.max_abs)


# -- issue 27: boundaries by root finding, per-member lags -------------------------------------
def test_per_member_lags_equal_one_lag_at_a_time(leader):
    """The batched monodromy with one lag per point equals the scalar-lag operator of each point."""
    d, chi, s, tau = np.array([0.159, 0.3, 0.7]), np.array([1.166, 1.0, 1.0]), np.array([1, 1, -1]), np.array(
        [0.2, 0.25, 0.31])
    M = rb._monodromy_operators(leader, d, chi, s, tau, 0.0, 100)
    mx = np.max(np.abs(np.linalg.eigvals(M)), axis=-1)
    ref = [rb.delayed_stability(leader, *p, thrust_delay=t, n_steps=100).max_abs for *p, t in zip(d, chi, s, tau)]
    assert np.allclose(mx, ref, rtol=1e-12, atol=0)


def test_tolerable_delay_against_a_dense_scan(leader):
    """Root-found largest lag at the referee's point against the first loss on a 0.005 scan of scalar lags."""
    d, chi = [0.159], [1.166]
    coarse = rb.delay_map(leader, d, chi, [0.0, 0.1, 0.2, 0.3, 0.4], n_steps=100)
    tol = rb.tolerable_delay(leader, coarse, xtol=1e-5)
    scan = np.concatenate([[0.0], np.arange(0.01, 0.4001, 0.005)])
    fine = rb.delay_map(leader, d, chi, scan, n_steps=100)
    lost = np.flatnonzero(np.min(fine.max_abs[:, :, 0, 0], axis=0) >= 1)
    first = scan[lost[0]]
    assert first - 0.005 <= tol.max_delay[0, 0] <= first + 1e-9
    assert tol.max_delay[0, 0] < coarse.max_delay[0, 0] - 0.05          # the coarse grid steps over a window
    assert 0.30 < tol.max_delay[0, 0] < 0.32


def test_lag_boundary_is_where_the_multiplier_crosses_one(leader):
    ta = rb.lag_boundary(leader, 0.3, 1.0, 1, [0.1, 0.2, 0.4], n_steps=100)
    below = rb.delayed_stability(leader, 0.3, 1.0, 1, thrust_lag=ta - 1e-4, n_steps=100).max_abs
    above = rb.delayed_stability(leader, 0.3, 1.0, 1, thrust_lag=ta + 1e-4, n_steps=100).max_abs
    assert below < 1 < above
    # an independent scheme resolution: the root moves by much less than the tolerance of the claim
    assert abs(rb.lag_boundary(leader, 0.3, 1.0, 1, [0.1, 0.2, 0.4], n_steps=200) - ta) < 1e-4
    assert rb.lag_boundary(leader, 0.7, 1.0, -1, [0.1, 0.4], n_steps=100) is None


def test_tolerable_delay_bad_input(leader):
    with pytest.raises(ValueError, match="dmap must be a DelayMap"):
        rb.tolerable_delay(leader, "map")
    dm = rb.delay_map(leader, [0.3], [1.0], [0.0, 0.1], n_steps=100)
    with pytest.raises(ValueError, match="xtol"):
        rb.tolerable_delay(leader, dm, xtol=0.5)
    with pytest.raises(ValueError, match="thrust_lags must be increasing"):
        rb.lag_boundary(leader, 0.3, 1.0, 1, [0.2, 0.1])


def test_delay_summary_counts_the_map(leader):
    """The chapter's numbers of the delay map, against the map's own arrays at a small grid."""
    d, chi = np.array([0.2, 0.45, 0.7]), np.array([0.5, 2.0])
    m = rb.delay_map(leader, d, chi, [0.0, 0.1, 0.2], n_steps=100)
    tol = rb.tolerable_delay(leader, m, xtol=1e-3)
    s = rb.delay_summary(m, tol, 2)
    p, q = m.stable(1, 0), m.stable(-1, 0)
    assert s["one"] == 100 * np.mean(p ^ q) and s["n_points"] == p.size and s["n_stable0"] == int((p | q).sum())
    assert s["tmin"] == np.min(tol.max_delay[p | q]) and s["delay_last"] == 0.2 and s["delay_top"] == 0.2
    assert s["tmed"] <= s["tmed_grid"] + 1e-12 and 0 <= s["switched"] <= 100
    with pytest.raises(ValueError, match="delay_index"):
        rb.delay_summary(m, tol, 3)


def test_operator_checks_agree_with_their_references(leader):
    oc = rb.operator_checks(leader, [(0.3, 1)], 1.0, n_steps=50, rtol_ref=1e-10, conv_delay=0.1, conv_steps=[50, 100],
                            conv_ref=4, thrust_delays=[0.25], thrust_lags=[0.0], t_check=6, n_steps_runs=100)
    assert oc.worst_no_delay < 1e-6 and abs(oc.order - 4) < 0.5 and oc.worst_growth < 5e-3
    assert len(oc.no_delay) == 1 and len(oc.runs) == 1 and oc.n_steps_no_delay == 200
    with pytest.raises(ValueError, match="at least one"):
        rb.operator_checks(leader, [], 1.0, n_steps=50, rtol_ref=1e-10, conv_delay=0.1, conv_steps=[50], conv_ref=4,
                           thrust_delays=[], thrust_lags=[], t_check=6, n_steps_runs=100)


def test_levels_apart_reads_disjoint_intervals():
    from types import SimpleNamespace as NS
    a = NS(eta=np.array([0.1, 0.2, 0.4]), ci_loss=np.array([[0.0, 0.2], [0.3, 0.6], [0.7, 1.0]]))
    b = NS(eta=a.eta, ci_loss=np.array([[0.3, 0.5], [0.4, 0.7], [0.1, 0.5]]))
    assert rb.NoiseOutcomes.levels_apart(a, b) == ([0.4], [0.1])
    with pytest.raises(ValueError, match="same noise levels"):
        rb.NoiseOutcomes.levels_apart(a, NS(eta=a.eta[:2], ci_loss=b.ci_loss[:2]))


# -- issue 27, item 10: passive against separation-preserving flapping at equal N and matched gaps ----
@pytest.mark.slow
def test_matched_noise_compares_equal_chains_at_the_passive_gap(leader):
    """The chapter's comparison, on a small seeded ensemble: at equal N and the passive chain's own gap,
    the passive chain is not lost more often than separation-preserving flapping.

    References from independent routes: the gap is the mean gap of ``passive_lattice`` and the sign one
    whose chain ``chain_stability`` finds stable; without noise both formations are exact periodic
    states and no member is lost (an exact special case); and every member's outcome and event time
    are the same when the integrator's tolerance is tightened a thousandfold.
    """
    from flapping_formations.analysis.floquet import chain_stability
    N, etas, T = 3, [0.0, 0.2], 4.0
    runs = {}
    for rtol in (1e-8, 1e-11):
        kw = dict(n_members=6, t_end=T, rtol=rtol, cache_dir=None, seed=5)
        pas = rb.noise_outcomes("passive", etas, n_flyers=N, **kw)
        matched = rb.matched_noise(leader, [pas], 1.0, **kw)
        assert list(matched) == [N]
        m_pas, sep = matched[N]
        assert m_pas is pas and sep.n_flyers == N and sep.kind in ("in-phase", "out-of-phase")
        runs[rtol] = (pas, sep)
    pas, sep = runs[1e-8]
    lat = ff.passive_lattice(leader, 1.0, N)
    assert sep.d == pas.d and abs(pas.d - float(np.mean(lat.mean_gap[1:]))) < 1e-12
    assert chain_stability(leader, sep.d, 1.0, N, sep.kind).chain_stable
    for o in (pas, sep):
        assert o.collisions[0] == o.breakups[0] == 0 and np.all(o.event_time[0] == T)   # no noise: nothing lost
        # the separation-preserving state is exact (error at the tolerance); the passive lattice is a shot orbit of
        # an amplifying chain, whose gaps return to 4e-4 after four periods at either tolerance
        assert np.all(o.final_error[0] < (1e-3 if o.kind == "passive" else 1e-6))
    for a, b in zip(runs[1e-8], runs[1e-11]):                                          # a tighter tolerance
        assert np.array_equal(a.collisions, b.collisions) and np.array_equal(a.breakups, b.breakups)
        assert np.allclose(a.event_time, b.event_time, rtol=0, atol=1e-4)
    for p, s in runs.values():                                                         # the comparison itself
        worse, better = p.levels_apart(s)
        assert worse == [] and np.all(p.collisions + p.breakups <= s.collisions + s.breakups)
        assert (p.collisions + p.breakups)[1] < (s.collisions + s.breakups)[1]        # and here strictly fewer


def test_the_lag_tables_unstable_entry_is_a_steady_drift(leader):
    """Issue 29, item 9: the chapter reads max|mu| = 1.19 at thrust_lag = 0.4 (d = 0.3, in phase) as an
    instability through a real positive multiplier, a drift of the gap rather than an oscillation.
    Reference: a nonlinear run of the lagged model grows at that rate and keeps one sign period after period."""
    r = rb.delayed_stability(leader, 0.3, 1.0, 1, thrust_lag=0.4, n_steps=100)
    mu = r.multipliers[0]
    assert not r.stable and abs(mu.imag) <= 1e-9 * abs(mu) and 1.15 < mu.real < 1.25
    assert np.all(np.abs(rb.delayed_stability(leader, 0.3, 1.0, 1, n_steps=100).multipliers.imag) > 0.1)  # no lag: a pair
    run = rb.delayed_runs(leader, 0.3, 1.0, 1, [1e-9], 12, thrust_lag=0.4, n_steps=100)
    assert abs(run.growth[0] - np.log(mu.real)) < 5e-3
    dev = run.gap[0, ::100] - 0.3                          # once per period
    dev = dev[3:][np.isfinite(dev[3:])]
    assert dev.size >= 6 and (np.all(dev > 0) or np.all(dev < 0))
