"""Feedback flapping (model/feedback.py, the chain engine's control, beyond/feedback.py).

References from independent routes: the passive chain engine (k = 0), the same run at half the
step, the passive lattice's shooting (k = 0 closed-loop lattice)."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import feedback as fb
from flapping_formations.beyond import passive as pv
from flapping_formations.beyond import rings
from flapping_formations.model.feedback import FeedbackFlapping, smooth_step


@pytest.fixture(scope="module")
def leader():
    return ff.solve_leader(1.315)


@pytest.fixture(scope="module")
def lat60(leader):
    return pv.passive_lattice(leader, 1.0, 6, steps_per_period=60)


# -- the law --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kw, match", [
    ({"k_p": 1e3}, "k_p must lie in"), ({"k_d": float("nan")}, "k_d must lie in"),
    ({"k_phi": -200}, "k_phi must lie in"), ({"tau_s": -0.1}, "tau_s must lie in"),
    ({"tau_s": 3.0}, "tau_s must lie in"), ({"u_max": 0.0}, "u_max must lie in"),
    ({"u_max": 1.5}, "u_max must lie in"), ({"k_p": "a"}, "k_p must be a real number"),
])
def test_law_validates(kw, match):
    with pytest.raises(ValueError, match=match):
        FeedbackFlapping(**kw)


def test_law_values():
    law = FeedbackFlapping(k_p=2.0, k_d=1.0, u_max=0.3)
    assert law.amplitude(np.array([0.01, 1.0, -1.0]), 0.0).tolist() == pytest.approx([1.02, 1.3, 0.7])
    assert FeedbackFlapping().passive and not law.passive
    base = (np.cos(0.3), np.sin(0.3))
    assert law.flapping(base, 1.2, 0.5) == pytest.approx(1.2 * np.cos(0.8))
    S, dS, ddS = smooth_step(np.array([0.0, 0.5, 1.0, 2.0]), 1.0)
    assert S.tolist() == [0.0, 0.5, 1.0, 1.0] and dS[[0, 2, 3]].tolist() == [0, 0, 0]
    h = 1e-6                                                 # derivatives against differences
    t = np.array([0.3, 0.7])
    assert (smooth_step(t + h, 1.0)[0] - smooth_step(t - h, 1.0)[0]) / (2 * h) == pytest.approx(smooth_step(t, 1.0)[1])
    assert (smooth_step(t + h, 1.0)[1] - smooth_step(t - h, 1.0)[1]) / (2 * h) == pytest.approx(smooth_step(t, 1.0)[2])


def test_sensing_delay_needs_a_step(lat60):
    with pytest.raises(ValueError, match="tau_s must be 0 or at least one step"):
        fb.feedback_runs([(lat60, 1e-4)], FeedbackFlapping(k_p=1, tau_s=0.001), 1.0)


@pytest.mark.parametrize("kw, match", [({"noise": -0.1}, "noise must lie in"), ({"disturbance": "kick"}, "disturbance"),
                                        ({"t_end": 0.0}, "t_end"), ({"switch_on": 0.0}, "switch_on must lie in")])
def test_runs_validate(lat60, kw, match):
    args = {"t_end": 1.0, **kw}
    t_end = args.pop("t_end")
    with pytest.raises(ValueError, match=match):
        fb.feedback_runs([(lat60, 1e-4)], FeedbackFlapping(k_p=1), t_end, **args)


# -- the engine -----------------------------------------------------------------------------------
def test_zero_gains_are_the_passive_chain(lat60):
    """k_p = k_d = k_phi = 0 through the controlled engine path: the passive run, to round-off."""
    ref = pv.chain_runs([(lat60, 1e-3), (lat60, 0.02)], 10.0)
    got = fb.feedback_runs([(lat60, 1e-3), (lat60, 0.02)], FeedbackFlapping(tau_s=0.1, u_max=0.2), 10.0,
                           disturbance="gap", relative=False)
    for r, g in zip(ref, got):
        assert np.nanmax(np.abs(r.deviation - g.chain.deviation)) <= 1e-13
        assert np.nanmax(np.abs(r.peak - g.peak)) <= 1e-13
        assert g.cost == pytest.approx(np.ones(5), abs=1e-13)
        assert g.amplitude_range == (1.0, 1.0)


def test_step_halving_controlled_run(leader):
    """A controlled run (P, D, delay, phase) at half the step agrees to 1e-8 in every gap over 20 periods."""
    law = FeedbackFlapping(k_p=1.0, k_d=0.2, k_phi=0.3, tau_s=0.1)
    devs = []
    for M in (60, 120):
        L = pv.passive_lattice(leader, 1.0, 5, steps_per_period=M)
        devs.append(fb.feedback_runs([(L, 1e-4)], law, 20.0, samples_per_period=10)[0].chain.deviation)
    assert np.all(np.isfinite(devs[0]))
    assert np.max(np.abs(devs[0] - devs[1])) <= 1e-8
    assert np.max(np.abs(devs[0])) > 1e-6                       # the disturbance did travel


def test_chains_of_several_lengths_in_one_run(lat60):
    """Chains of 3 and 6 flyers stacked in one engine run: the short one equals its own separate run,
    and it is the long one's first flyers (a chain is causal), to round-off."""
    law = FeedbackFlapping(k_p=0.3, k_d=1.5)
    both = fb.feedback_runs([(lat60, 1e-3, 3), (lat60, 1e-3, 6)], law, 4.0)
    alone = fb.feedback_runs([(lat60, 1e-3)], law, 4.0, n_flyers=3)[0]
    assert both[0].chain.deviation.shape[0] == 2 and both[1].chain.deviation.shape[0] == 5
    assert np.max(np.abs(both[0].chain.deviation - alone.chain.deviation)) <= 1e-13
    assert np.max(np.abs(both[1].chain.deviation[:2] - alone.chain.deviation)) <= 1e-13
    assert np.max(np.abs(alone.chain.deviation)) > 1e-5                 # the surge did arrive
    with pytest.raises(ValueError, match="cases must hold"):
        fb.feedback_runs([(lat60, 1e-3, 3, 0)], law, 1.0)


def test_step_halving_every_gap(leader):
    """The gaps themselves (not the response to the surge) of a controlled run agree to 1e-8 between
    200 and 400 steps per period over 20 periods: the lattice the run starts on, its switch-on
    and the surge together (each run on its own lattice, the gaps as deviation plus reference gap)."""
    law = FeedbackFlapping(k_p=0.2, k_d=1.5)
    gaps = []
    for M in (200, 400):
        L = pv.passive_lattice(leader, 1.0, 5, steps_per_period=M)
        ch = fb.feedback_runs([(L, 1e-4)], law, 20.0, relative=False)[0].chain
        k = np.rint(ch.t * M).astype(int) % M
        gaps.append(ch.deviation + np.asarray(L.gap)[1:5][:, k])
    assert np.all(np.isfinite(gaps[0]))
    assert np.max(np.abs(gaps[0] - gaps[1])) <= 1e-8
    assert np.ptp(gaps[0][0]) > 1e-3                           # the gaps do move (flapping and surge)


def test_saturation_and_wake_carry_control(lat60):
    """The amplitude stays within the saturation; the wake carries the controller: a gain acting
    on flyer 2 only through flyer 3's reading of its wake changes flyer 3's gap."""
    law = FeedbackFlapping(k_p=5.0, u_max=0.05)
    r = fb.feedback_runs([(lat60, 0.01)], law, 4.0)[0]
    lo, hi = r.amplitude_range
    assert 0.95 - 1e-12 <= lo < 1.0 < hi <= 1.05 + 1e-12
    p = fb.feedback_runs([(lat60, 0.01)], FeedbackFlapping(), 4.0)[0]
    assert np.max(np.abs(r.chain.deviation[1] - p.chain.deviation[1])) > 1e-4


def test_closed_loop_lattice_zero_gain_is_passive(leader):
    """Shooting under k = 0 on the chain engine reproduces the passive lattice's own shooting."""
    lat = pv.passive_lattice(leader, 1.0, 3, steps_per_period=40)
    fl = fb.feedback_lattice(lat, FeedbackFlapping())
    assert np.max(np.abs(fl.lattice.P - lat.P)) <= 1e-12
    assert np.max(np.abs(fl.lattice.lag - lat.lag)) <= 1e-12
    assert np.max(fl.lattice.residual) <= 1e-12


# -- linear theory --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def lat_deep(leader):
    return pv.passive_lattice(leader, 1.0, 12, steps_per_period=40)


@pytest.fixture(scope="module")
def parts(lat_deep):
    om = np.concatenate([np.geomspace(1e-3, 0.1, 4), np.linspace(0.2, np.pi, 12)])
    return fb.transfer_parts(lat_deep, 10, om, n_harmonics=4)


def test_zero_gain_transfer_is_the_passive_one(lat_deep, parts):
    """The pair map under k = 0 (through the full companion, a tiny gain) against wave_transfer."""
    wt = pv.wave_transfer(lat_deep, 10, omega=parts.omega, n_harmonics=4)
    assert fb.feedback_transfer(parts, FeedbackFlapping()).rho == pytest.approx(wt.rho, rel=1e-12)
    tiny = fb.feedback_transfer(parts, FeedbackFlapping(k_p=1e-10, k_d=1e-10)).rho
    assert np.max(np.abs(tiny - wt.rho)) <= 1e-8


# -- the closed ring under feedback (rings.feedback_bloch: the chain's transfer closed periodically) ----
@pytest.fixture(scope="module")
def ring_case(leader):
    from flapping_formations.beyond import rings as rg
    lat = pv.passive_lattice(leader, 1.0, 20, steps_per_period=100)
    return lat, rg.passive_ring(leader, 1.0, 8, 8 * float(lat.mean_gap[-1]))


def test_closed_chain_transfer_is_the_passive_ring(ring_case):
    """k = 0: the harmonic-balance closure of the chain's map against the ring's own Bloch monodromy
    (its symmetric state by spectral collocation, the delay equation by RK4 at 240 steps): an
    independent route.  The RK4 error at 60 steps (2-4e-6) sets what 240 steps leave (below 1e-7)."""
    from flapping_formations.beyond import rings as rg
    lat, ring = ring_case
    q = np.array([np.pi / 4, np.pi / 2, 3 * np.pi / 4, np.pi])
    mu = rg.bloch_spectrum(ring, q, keep=1, n_steps=240)[0][:, 0]
    assert np.max(np.abs(mu)) > 1.5                       # the passive ring at the chain's spacing is unstable
    closed = rg.feedback_bloch(lat, 15, FeedbackFlapping(), q, mu * (1 + 1e-3), n_harmonics=8)
    assert closed.residual < 1e-12
    assert np.max(np.abs(closed.multipliers - mu)) <= 2e-7


def test_ring_neutral_mode_is_the_chains_unit_eigenvalue(ring_case):
    """Under k_d = 0.5 the ring's leading mode, continued from the RK4 passive multipliers, turns
    neutral at some q_c (Brent in q); there the open chain's map at the real frequency must have the
    eigenvalue e^{iq_c} (its own eigen-decomposition at real omega, no root finding)."""
    from flapping_formations.beyond import rings as rg
    lat, ring = ring_case
    nb = rg.neutral_bloch(lat, 15, FeedbackFlapping(k_d=0.5), ring, (np.pi / 2, 3 * np.pi / 4))
    assert abs(abs(nb.multiplier) - 1) < 1e-9 and np.pi / 2 < nb.q < 3 * np.pi / 4
    assert nb.mismatch <= 1e-9
    assert nb.chain_rho > 1.0                              # the wave is not the chain's fastest-growing one


def test_feedback_bloch_validates(ring_case):
    from flapping_formations.beyond import rings as rg
    lat, ring = ring_case
    with pytest.raises(ValueError, match="guess must hold one"):
        rg.feedback_bloch(lat, 15, FeedbackFlapping(), [1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="law must be a FeedbackFlapping"):
        rg.feedback_bloch(lat, 15, None, [1.0], [1.0])
    with pytest.raises(ValueError, match="bracket must hold a neutral mode"):
        rg.neutral_bloch(lat, 15, FeedbackFlapping(k_d=1.5), ring, (np.pi / 2, 3 * np.pi / 4))


def test_derivative_feedback_stabilises_linearly(parts):
    """Relative-speed feedback without delay removes the passive amplification; a rigid shift stays neutral."""
    r0 = fb.feedback_transfer(parts, FeedbackFlapping())
    r = fb.feedback_transfer(parts, FeedbackFlapping(k_d=1.5))
    assert r0.rho_max > 1.5 and r.string_stable and r.rho_max > 0.999      # rho -> 1 as omega -> 0
    assert fb.feedback_transfer(parts, FeedbackFlapping(k_d=1.5, tau_s=0.4)).rho_max > 1.0


def test_small_gain_formula_against_the_averaged_roots(parts):
    """The SymPy first-order shift against the roots of the averaged quadratic (numpy.roots) at small gain."""
    from flapping_formations.symbolic import numeric
    m = parts.means
    k, c, D = m["k"], m["c"], m["delay"]
    s = 2.5j
    E = np.exp(-s * D)
    H = k * E / (s * s + c * s + k)
    for b0, b1 in ((1e-6, 0.0), (0.0, 1e-6), (3e-7, -5e-7j)):
        roots = np.roots([s * s + c * s + k + b0, -(k * E + b0 + b1 * E), b1 * E])
        lam = roots[np.argmin(np.abs(roots - H))]
        pred = H + numeric("feedback_dlambda_db0")(s, k, c, D) * b0 + numeric("feedback_dlambda_db1")(s, k, c, D) * b1
        assert abs(lam - pred) <= 1e-10


def test_small_gain_slope_exact_and_averaged_agree_for_the_derivative_gain(parts):
    sg = fb.small_gain(parts, FeedbackFlapping(k_d=1.0))
    assert sg.exact < 0 and sg.averaged < 0
    assert sg.averaged == pytest.approx(sg.exact, rel=0.3)


@pytest.mark.parametrize("kw, match", [({"omega": [0.0, 1.0]}, "omega must be"), ({"omega": [4.0]}, "omega must be"),
                                        ({"n": 50}, "n must"), ({"n_harmonics": 40}, "n_harmonics must be")])
def test_transfer_validates(lat_deep, kw, match):
    args = {"n": 5, "omega": None, "n_harmonics": 4, **kw}
    with pytest.raises(ValueError, match=match):
        fb.transfer_parts(lat_deep, args["n"], args["omega"], n_harmonics=args["n_harmonics"])


# -- the cohesive size of noisy, disturbed chains -------------------------------------------------
def test_cohesive_size_is_what_the_runs_show(lat60):
    """A tiny grid: each cell's sizes are the n_intact of a direct feedback_runs call with the same
    members and seed; the mean and interval are the Student-t ones (scipy); the passive cell's
    sizes do not depend on the delay or the noise (no sensor is read)."""
    from scipy import stats

    kw = dict(n_members=3, t_end=4.0, noise=0.01, epsilon=0.05, seed=7)
    cs = fb.cohesive_size(lat60, [0.0, 1.0], [0.0, 0.1], **kw)
    assert cs.n_intact.shape == (2, 2, 3)
    for a, tau in enumerate([0.0, 0.1]):
        for b, kd in enumerate([0.0, 1.0]):
            law = FeedbackFlapping(k_d=kd, tau_s=tau)
            runs = fb.feedback_runs([(lat60, 0.05)] * 3, law, 4.0, noise=0.01, seed=7, relative=False)
            assert list(cs.n_intact[a, b]) == [r.n_intact for r in runs]
            x = np.array([r.n_intact for r in runs], float)
            if np.ptp(x) > 0:
                lo, hi = stats.t.interval(0.95, 2, loc=x.mean(), scale=stats.sem(x))
                assert (cs.low[a, b], cs.high[a, b]) == pytest.approx((lo, hi), rel=1e-12)
            else:
                assert cs.low[a, b] == cs.high[a, b] == x[0]
    quiet = fb.feedback_runs([(lat60, 0.05)] * 3, FeedbackFlapping(), 4.0, relative=False)
    assert list(cs.n_intact[1, 0]) == list(cs.n_intact[0, 0]) == [r.n_intact for r in quiet]
    assert np.all((cs.n_intact >= 2) & (cs.n_intact <= 6))
    assert np.all(cs.n_intact[0, 1] == 6)                             # rate feedback keeps it whole
    assert cs.law(1, 1) == FeedbackFlapping(k_d=1.0, tau_s=0.1)


@pytest.mark.parametrize("kw, match", [
    ({"n_members": 1}, "n_members must"), ({"noise": -1.0}, "noise must lie in"),
    ({"epsilon": 0.5}, "epsilon must lie in"), ({"k_d": [1.0, 0.0]}, "k_d must be strictly increasing"),
    ({"tau_s": [3.0]}, r"tau_s must be finite and in \[0, 2\]"), ({"n_flyers": 7}, "n_flyers must")])
def test_cohesive_size_validates(lat60, kw, match):
    args = dict(k_d=[0.0], tau_s=[0.0], n_members=2, t_end=1.0, noise=0.0, epsilon=1e-3) | kw
    with pytest.raises(ValueError, match=match):
        fb.cohesive_size(lat60, args.pop("k_d"), args.pop("tau_s"), **args)


def test_cohesive_verdict_judges_each_cell_by_its_own_transfer(parts):
    """A made-up grid of sizes (known answers): each cell's rho_max is feedback_transfer of its law,
    computed directly; the whole, mild, worst and widest cells and the rank correlation (scipy) follow."""
    from scipy.stats import spearmanr
    n_int = np.array([[[5, 5], [6, 6], [6, 6]], [[4, 2], [6, 6], [3, 3]]])          # (tau, k_d, member)
    mean = n_int.mean(axis=-1)
    cs = fb.CohesiveSize(k_d=np.array([0.0, 1.5, 3.0]), tau_s=np.array([0.0, 0.4]), k_p=0.0, noise=0.01,
                         epsilon=1e-3, t_end=1.0, n_flyers=6, n_members=2, n_intact=n_int, mean=mean,
                         low=mean - np.ptp(n_int, axis=-1), high=mean + np.ptp(n_int, axis=-1), confidence=0.95,
                         cost=np.ones((2, 3)))
    v = fb.cohesive_verdict(cs, parts)
    for a in range(2):
        for b in range(3):
            assert v.rho_max[a, b] == fb.feedback_transfer(parts, cs.law(a, b)).rho_max
    assert v.cells == ((0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2))
    assert v.whole.tolist() == [[False, True, True], [False, True, False]]
    assert (0, 1) in v.stable and (1, 1) in v.unstable                   # k_d = 1.5: stable without delay only
    assert v.mild == [c for c in v.unstable if c in ((0, 1), (0, 2), (1, 1))]
    assert v.worst == (1, 2) and v.widest == (1, 0)                      # mean 3 (larger k_d of equal ones); spread 2
    ref = spearmanr([v.rho_max[c] for c in v.unstable], [mean[c] for c in v.unstable]).statistic
    assert v.rank == pytest.approx(ref, rel=1e-12)
    with pytest.raises(ValueError, match="sizes must come from cohesive_size"):
        fb.cohesive_verdict(None, parts)
    with pytest.raises(ValueError, match="parts must come from transfer_parts"):
        fb.cohesive_verdict(cs, None)


def test_surge_chains_against_direct_runs_and_its_own_formulas(lat_deep, parts):
    """The passive runs are feedback_runs' own (relative=False); the controlled prediction is
    peak(n0) sqrt(n0/n) up to the reach; the passive one grows by the passive transfer's rho_max
    (numpy, from the pieces); a shorter chain is the longer one's first flyers (causality)."""
    law = FeedbackFlapping(k_d=1.5)
    sc = fb.surge_chains(lat_deep, parts, law, 1e-4, [6, 12], 6.0, anchor=3, fit_from=4)
    direct = fb.feedback_runs([(lat_deep, 1e-4, N) for N in (6, 12)], FeedbackFlapping(), 6.0, relative=False)
    assert sc.breaks == [r.n_intact for r in direct] == [6, 12]
    assert np.array_equal(sc.passive_peak, direct[-1].peak / 1e-4, equal_nan=True)
    pk, n = sc.controlled_peak, np.arange(2, 13)
    assert sc.controlled_whole and 3 <= sc.reach <= 12
    reached = n <= sc.reach
    assert np.allclose(sc.linear_controlled[reached], pk[1] * np.sqrt(3 / n[reached]), rtol=1e-14)
    assert np.all(np.isnan(sc.linear_controlled[~reached]))
    rho = float(np.max(np.abs(np.linalg.eigvals(np.linalg.solve(parts.L, parts.R)))))
    ok = np.isfinite(sc.linear_passive)
    assert ok[1] and np.allclose(sc.linear_passive[ok], sc.passive_peak[1] * rho ** (n[ok] - 3) * np.sqrt(3 / n[ok]))
    assert sc.causal_difference <= 1e-12
    assert np.isfinite(sc.controlled_cost) and sc.passive_rho_max == pytest.approx(rho, rel=1e-12)
    for kw, match in (({"sizes": [12, 6]}, "sizes must be strictly increasing"), ({"epsilon": 0.0}, "epsilon must"),
                      ({"sizes": [6, 20]}, r"sizes must be finite and in \[3, 12\]"), ({"anchor": 13}, "anchor must")):
        args = dict(epsilon=1e-4, sizes=[6], t_end=1.0) | kw
        with pytest.raises(ValueError, match=match):
            fb.surge_chains(lat_deep, parts, law, args.pop("epsilon"), args.pop("sizes"), args.pop("t_end"), **args)


def test_ring_closure_is_the_passive_ring_without_gains(ring_case):
    """The closure's passive multipliers against the ring's RK4 ones (the route of
    test_closed_chain_transfer_is_the_passive_ring), and its neutral mode against the chain's map."""
    lat, ring = ring_case
    rc = rings.ring_closure(lat, 15, FeedbackFlapping(k_d=1.5), FeedbackFlapping(k_d=0.5), n_q=4)
    assert rc.q.tolist() == pytest.approx([np.pi / 4, np.pi / 2, 3 * np.pi / 4, np.pi])
    assert rc.difference <= 2e-7 and rc.ring_max > 1.5
    assert rc.ring.gap == pytest.approx(float(lat.mean_gap[14]), rel=1e-12)
    assert rc.controlled_max < 1.0                                         # the stabilising law holds the ring
    assert rc.neutral.mismatch <= 1e-9
    with pytest.raises(ValueError, match="n must"):
        rings.ring_closure(lat, 30, FeedbackFlapping(), FeedbackFlapping(k_d=0.5))
