"""Closed rings: symmetric passive states, Bloch-mode Floquet multipliers, separation-preserving rings."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import passive as pv, rings as rg
from flapping_formations.solvers.fixed_step import delay_monodromy

CHI = 1.0
N, D = 4, 0.3


@pytest.fixture(scope="module")
def leader():
    return ff.solve_leader(1.315)


@pytest.fixture(scope="module")
def state(leader):
    return rg.passive_ring(leader, CHI, N, N * D)


@pytest.fixture(scope="module")
def history(state):
    return state.as_leader()


@pytest.fixture(scope="module")
def bloch(state):
    return rg.ring_stability(state)


def _bloch_gaps(k, eps, n=N, d=D):
    """Initial gaps d_n = d + eps cos(2 pi k n / N) in simulate's order (d_2..d_N, then d_1)."""
    g = d + eps * np.cos(2 * np.pi * k * np.arange(1, n + 1) / n)
    return np.concatenate([g[1:], g[:1]])


def test_collocation_is_resolved(state):
    # the residual between the collocation points is an independent accuracy measure
    assert state.residual < 1e-10 and state.spectral_tail < 1e-13
    t = np.linspace(0, 1, 9)
    assert np.allclose(state.X(t + 1) - state.X(t), state.mean_speed, atol=1e-12)
    s = state.earlier_time(t)
    assert np.allclose(state.X(t) - state.X(s), D, atol=1e-12)


def test_symmetric_state_is_a_periodic_orbit_of_the_full_ring(state, history, leader):
    # independent route: the solo flyer flapping with B(t) (solve_leader's collocation) as every
    # flyer's history, then the full N-flyer ring integrated by the delay formulation (DOP853)
    assert abs(history.mean_speed - state.mean_speed) < 1e-10
    r = ff.simulate(history, leader.flapping, N, 2.0, formation="ring", gaps=D, U0=history.U0, chi=CHI,
                    rtol=1e-11, atol=1e-13)
    assert r.outcome is ff.Outcome.COMPLETED
    t = np.linspace(0, 1, 21)
    U = r.U(t)
    assert np.max(np.abs(U - state.U(t)[None])) < 1e-8                # every flyer on the orbit
    assert np.max(np.abs(r.U(t + 1) - U)) < 1e-8                        # back to itself after a period
    assert np.max(np.abs(r.X(t + 1) - r.X(t) - state.mean_speed)) < 1e-8
    tt = np.linspace(0, 2, 41)
    assert np.max(np.abs(r.gaps(tt).sum(axis=0) - N * D)) <= 1e-9     # circumference conserved


def test_ring_at_the_lattice_spacing_moves_at_the_leaders_speed(leader):
    # exact special case: deep in a passive chain every flyer repeats the one ahead, shifted by the
    # lattice gap, so the ring with that gap is the chain's limit orbit (RK4 shooting down the chain)
    lat = pv.passive_lattice(leader, CHI, 6, steps_per_period=100)
    d = float(lat.mean_gap[-1])
    st = rg.passive_ring(leader, CHI, 5, 5 * d)
    assert abs(st.mean_speed - leader.mean_speed) < 1e-6


def test_bloch_multiplier_matches_nonlinear_growth(state, history, leader, bloch):
    k = 1
    r = ff.simulate(history, leader.flapping, N, 5.0, formation="ring", gaps=_bloch_gaps(k, 1e-7), U0=history.U0,
                    chi=CHI, rtol=1e-11, atol=1e-13)
    _, A, growth = rg.bloch_growth(r, D, k, t_fit=[3.5, 4.5])
    mu = abs(bloch.of(k)[0])
    assert abs(growth / mu - 1) < 1e-3
    assert bloch.rk4_error < 1e-4


def test_translation_is_exactly_neutral(bloch):
    # a rigid shift of the whole ring changes no gap and no wake age: multiplier 1 in mode 0
    assert abs(bloch.translation - 1) < 1e-12
    assert np.all(bloch.max_abs[1:] > 0)


def test_bloch_decomposition_equals_the_full_ring(state, bloch):
    # independent formulation: all N delay blocks coupled around the ring (no Bloch reduction)
    n = bloch.n_steps
    tg = np.arange(2 * n + 1) / (2 * n)
    F, c, lag = state.coefficients(tg)
    full = np.linalg.eigvals(delay_monodromy(state.leader.gamma, np.tile(F, (N, 1)), c, lag, n, 1.0)[0])
    lead = np.sort(np.abs(full))[::-1][:6]
    union = np.sort(np.abs(np.concatenate([bloch.of(k) for k in range(N)])))[::-1][:6]
    assert np.allclose(lead, union, rtol=1e-8)


def test_alternating_bloch_reduction_equals_the_full_ring(leader):
    # alternating signs: the blocks agree only through sigma_n sigma_{n-1} = -1; the full N-block ring checks it
    sep = rg.ring_separation_flapping(leader, 0.3, CHI, 4, "out-of-phase")
    bl = rg.ring_separation_stability(sep)
    n = bl.n_steps
    tg = np.arange(2 * n + 1) / (2 * n)
    F, c, lag = rg._separation_coefficients(sep)(tg)
    full = np.linalg.eigvals(delay_monodromy(leader.gamma, F, c, lag, n, 1.0)[0])
    lead = np.sort(np.abs(full))[::-1][:5]
    union = np.sort(np.abs(np.concatenate([bl.of(k) for k in range(4)])))[::-1][:5]
    assert np.allclose(lead, union, rtol=1e-8)


def test_separation_ring_closes_on_itself(leader):
    t = np.linspace(0, 1, 17)
    for n, signs in ((4, "in-phase"), (5, "out-of-phase")):
        sep = rg.ring_separation_flapping(leader, 0.7, CHI, n, signs)
        assert np.max(np.abs(sep.residual(t))) < 1e-12          # the recursion in physical time


def test_closing_patterns_equal_the_infinite_chain_limits(leader):
    # exact special case: going round a closing ring forever is the infinite chain's fixed point
    t = np.linspace(0, 1, 17)
    ring = rg.ring_separation_flapping(leader, 0.3, CHI, 3, "in-phase")
    assert np.max(np.abs(ring.V(t) - ff.limit_flapping(leader, 0.3, CHI, "in-phase").V(t)[None])) < 1e-12
    ring = rg.ring_separation_flapping(leader, 0.7, CHI, 4, "out-of-phase")
    lim = ff.limit_flapping(leader, 0.7, CHI, "out-of-phase").V(t)
    assert np.max(np.abs(ring.signs[:, None] * ring.V(t) - lim[None])) < 1e-12
    assert ring.closes and np.ptp(ring.rms()) < 1e-12


def test_odd_alternating_ring_has_a_defect_and_still_keeps_its_gaps(leader):
    sep = rg.ring_separation_flapping(leader, 0.3, CHI, 3, "out-of-phase")
    assert not sep.closes and list(sep.signs) == [1, -1, 1]
    assert np.ptp(sep.rms()) > 1e-2                             # flyers flap differently round the ring
    r = ff.simulate(leader, sep.flappings(), 3, 2.0, formation="ring", gaps=0.3, chi=CHI, rtol=1e-11, atol=1e-13)
    t = np.linspace(0, 2, 21)
    assert r.outcome is ff.Outcome.COMPLETED and np.max(np.abs(r.gaps(t) - 0.3)) < 1e-8
    st = rg.ring_separation_stability(sep)
    assert st.k.tolist() == [0] and abs(st.translation - 1) < 1e-10


def test_separation_ring_multiplier_matches_nonlinear_growth(leader):
    sep = rg.ring_separation_flapping(leader, D, CHI, N, "in-phase")
    st = rg.ring_separation_stability(sep)
    r = ff.simulate(leader, sep.flappings(), N, 5.0, formation="ring", gaps=_bloch_gaps(1, 1e-7), chi=CHI,
                    rtol=1e-11, atol=1e-13)
    _, _, growth = rg.bloch_growth(r, D, 1, t_fit=[3.5, 4.5])
    # the second multiplier of the mode (0.23 against 1.14) still contributes ~0.3 % over this window
    assert abs(growth / abs(st.of(1)[0]) - 1) < 6e-3


def test_comparison_with_the_open_line(leader):
    c = rg.compare_ring_line(leader, 0.3, CHI, 3, "in-phase")
    line = ff.separation_flapping(leader, 0.3, CHI, 3, "in-phase").rms()
    assert np.allclose(c.line_rms, line) and abs(c.line_rms[0] - 1 / np.sqrt(2)) < 1e-9
    assert c.ring_closes and c.line_max_abs < 1 and c.ring_cost > 0


@pytest.mark.parametrize("call, match", [
    (lambda L: rg.passive_ring(L, 0.0, 4, 1.0), "chi"),
    (lambda L: rg.passive_ring(L, 1.0, 1, 1.0), "n_flyers"),
    (lambda L: rg.passive_ring(L, 1.0, 4, -1.0), "circumference"),
    (lambda L: rg.passive_ring(L, 1.0, 4, float("nan")), "circumference"),
    (lambda L: rg.passive_ring("leader", 1.0, 4, 1.0), "leader"),
    (lambda L: rg.passive_ring(L, 1.0, 4, 1.0, tol=1.0), "tol"),
    (lambda L: rg.ring_stability("state"), "state"),
    (lambda L: rg.ring_separation_flapping(L, 0.0, 1.0, 4), "d"),
    (lambda L: rg.ring_separation_flapping(L, 0.3, 1.0, 4, [1, 2, 1, 1]), "sig"),
    (lambda L: rg.ring_separation_stability("sep"), "sep"),
    (lambda L: rg.passive_ring_family(L, 1.0, 4, []), "circumferences"),
    (lambda L: delay_monodromy(1.0, np.ones((1, 9)), np.ones(9), np.full(9, 0.1), 4, 1.0), "n_steps"),
    (lambda L: delay_monodromy(1.0, np.ones((1, 17)), np.ones(17), np.full(17, 0.05), 8, 1.0), "wake age"),
])
def test_bad_input(leader, call, match):
    with pytest.raises(ValueError, match=match):
        call(leader)


def test_bad_modes_and_keep(state):
    with pytest.raises(ValueError, match="modes"):
        rg.ring_stability(state, modes=[N])
    with pytest.raises(ValueError, match="keep"):
        rg.ring_stability(state, keep=0)
    with pytest.raises(ValueError, match="n_steps"):
        rg.ring_stability(state, n_steps=10)


# -- issue 27: the second symmetric state, and the margin of large rings ----------------------
@pytest.fixture(scope="module")
def states07(leader):
    return rg.symmetric_states(leader, CHI, 6, 0.7)


def test_two_symmetric_states_at_d07(states07, leader):
    slow, fast = states07
    assert abs(slow.mean_speed - 0.8543) < 1e-3 and abs(fast.mean_speed - 1.8533) < 1e-3
    # independent route: each state's relative flapping, given to the solo flyer's Chebyshev collocation,
    # gives back the state's own orbit (a periodic orbit of the ring)
    for st in states07:
        H = st.as_leader()
        assert abs(H.mean_speed - st.mean_speed) < 1e-9
    mu = np.abs(rg.bloch_spectrum(slow, [1e-3, np.pi], keep=1)[0][:, 0])
    assert 4.6 < mu[0] < 4.75 and mu[1] > mu[0]                        # every wave grows


def test_large_ring_margin_vanishes_like_n_to_the_minus_two(states07):
    """|mu(q)| is even in q (real coefficients), so 1 - |mu(2 pi / N)| ~ c N^-2: the fitted exponent."""
    fast = states07[-1]
    m = rg.ring_margins(fast, [25, 50, 100, 200])
    assert np.all(m.worst_mode == 1) and np.all(m.margin > 0)
    assert abs(m.exponent + 2) < 0.02
    # the worst mode of the 6-ring against the full ring of six delay blocks (no Bloch reduction)
    m6 = rg.ring_margins(fast, [6])
    n = rg.bloch_spectrum(fast, [0.0])[1]
    tg = np.arange(2 * n + 1) / (2 * n)
    F, c, lag = fast.coefficients(tg)
    full = np.abs(np.linalg.eigvals(delay_monodromy(fast.leader.gamma, np.tile(F, (6, 1)), c, lag, n, 1.0)[0]))
    full = np.sort(full[np.abs(full - 1) > 1e-9])[::-1]                # the translation's 1 removed
    assert abs(full[0] - m6.worst[0]) < 1e-8


def test_ring_margins_bad_input(states07):
    with pytest.raises(ValueError, match="sizes must be"):
        rg.ring_margins(states07[0], [1.5])
    with pytest.raises(ValueError, match="state must be a RingState"):
        rg.ring_margins("ring", [6])


def test_bloch_gaps_widen_one_mode_and_keep_the_circumference():
    g = rg.bloch_gaps(D, 1, N, 1e-7)
    assert np.array_equal(g, _bloch_gaps(1, 1e-7))
    assert abs(g.sum() - N * D) < 1e-15
    with pytest.raises(ValueError, match="k must"):
        rg.bloch_gaps(D, N, N, 1e-7)
    with pytest.raises(ValueError, match="epsilon must"):
        rg.bloch_gaps(D, 1, N, D)


def test_bloch_run_grows_at_the_mode_multiplier(state, bloch):
    """The chapter's check in one call: the passive ring's mode 1 grows at its multiplier, the circumference kept."""
    r = rg.bloch_run(state, 1, 5.0, 1e-7, stability=bloch)
    assert r.multiplier == abs(bloch.of(1)[0]) and r.k == 1 and r.gap == D
    assert r.mean_speed == state.mean_speed
    assert abs(r.difference) < 1e-2 and r.drift < 1e-12
    assert r.t[0] == 0.5 and r.amplitude.shape == r.t.shape
    with pytest.raises(ValueError, match="RingState or a RingSeparationFlapping"):
        rg.bloch_run(object(), 1, 5.0, 1e-7)


def test_ring_family_judges_the_translation_out(leader):
    fam = rg.ring_family(leader, CHI, N, [0.3, 0.7], np.linspace(0, np.pi, 3))
    assert len(fam.states) >= 1 and fam.worst.shape == (len(fam.states),)
    for st, w in zip(fam.states, fam.worst):
        s = fam.spectra[st.gap]
        assert w == max(s[1:, 0].max(), s[0, 1])       # at q = 0 the translation's 1 is not counted
    assert fam.states[fam.nearest(0.31)].gap == 0.3
    assert fam.state(0.3) is fam.states[fam.nearest(0.3)]
    other = fam.state(0.35)                            # off the family: solved afresh from the solo orbit
    assert other.gap == 0.35 and other.n_flyers == N
    ends = [g for ab in fam.stable_intervals() for g in ab]          # runs of stable sampled gaps, ends included
    assert set(ends) <= set(fam.gaps[fam.stable]) and (len(ends) > 0) == bool(fam.stable.any())
    with pytest.raises(ValueError, match="q must"):
        rg.ring_family(leader, CHI, N, [0.3], [0.5, 1.0])
