"""Passive chains: lattice, vectorised chain runs, flyer-to-flyer wave transfer."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import passive as pv


@pytest.fixture(scope="module")
def leader():
    return ff.solve_leader(1.315)


@pytest.fixture(scope="module")
def lattice(leader):
    return pv.passive_lattice(leader, 1.0, 6, steps_per_period=100)


def test_first_follower_matches_emergent_orbit(leader, lattice):
    # independent route: DOP853 shooting in the variable s = X1^{-1}(X2)
    eo = ff.emergent_orbit(leader, 1.0, "in-phase", d_guess=float(lattice.mean_gap[1]))
    assert abs(eo.mean_gap - lattice.mean_gap[1]) < 1e-6
    assert abs(np.max(np.abs(eo.multipliers)) - lattice.max_abs[0]) < 1e-5
    assert np.all(lattice.residual[1:] < 1e-11)


def test_unperturbed_run_stays_on_the_lattice(lattice):
    r = pv.chain_run(lattice, 0.0, 4.0)
    assert r.event is None and np.max(r.peak) < 1e-11


def test_run_agrees_with_simulate(leader):
    # rigid history = the convention of ff.simulate (iterative formulation, DOP853): another route.
    # The history's kink at t = 0 reaches flyer 3 between grid nodes, so the fixed-step scheme
    # converges at second order there: check the error and its decrease with the step.
    eps, T = 2e-3, 3.0
    err = {}
    for M in (100, 200):
        lat = pv.passive_lattice(leader, 1.0, 3, steps_per_period=M)
        r = pv.chain_run(lat, eps, T, history="rigid", samples_per_period=10)
        gaps0 = [lat.mean_gap[1] + eps, lat.mean_gap[2]]
        sim = ff.simulate(leader, ff.Flapping.cosine(), 3, T, gaps=gaps0, chi=1.0)
        k = np.rint(r.t * M).astype(int) % M
        err[M] = np.max(np.abs(r.deviation + lat.gap[1:3][:, k] - sim.gaps(r.t)))
    assert err[200] < 5e-6 and err[200] < err[100] / 3


def test_stacked_runs_equal_single_runs(lattice):
    a = pv.chain_run(lattice, 1e-4, 2.0)
    b, c = pv.chain_runs([(lattice, 1e-4), (lattice, -1e-4)], 2.0)
    assert np.allclose(a.peak, b.peak, rtol=0, atol=1e-15)
    assert np.max(np.abs(c.peak - b.peak)) < 1e-2 * np.max(b.peak)     # linear regime: sign-symmetric


def test_harmonic_transfer_constant_coefficients():
    # constant k, c, Delta: the exact transfer is diagonal, with |H(i w)| from the derived closed form
    from flapping_formations.symbolic import numeric
    k, c, D, w = 11.4, 1.97, 0.18, 2.7
    H = pv.harmonic_transfer(np.full(64, k), np.full(64, c), np.full(64, D), w, n_harmonics=4)
    rho = np.max(np.abs(np.linalg.eigvals(H)))
    gains = numeric("chain_gain")(w + 2 * np.pi * np.arange(-4, 5), k, c)
    assert abs(rho - np.max(gains)) < 1e-12
    assert abs(numeric("chain_peak_gain")(k, c) - np.max(numeric("chain_gain")(np.linspace(0.01, 6, 200001), k, c))) < 1e-8


def test_derived_stiffness_matches_model_linearisation(lattice):
    # SymPy's k(t) against the model layer's Floquet block coefficient F: k = -gamma F
    from flapping_formations.beyond import passive as p
    k, c, lag = p._orbit_coefficients(lattice, 3)
    M = lattice.steps_per_period
    tg = np.arange(M) / M
    s = tg - lag
    m = lattice.leader.model
    up = np.full(M, 1)
    B = lattice.flapping(np.full(M, 2), tg) - lattice.flapping(up, s) * np.exp(-lag)
    F = m.block_coefficient(B, lattice.flapping(up, s), lattice.flapping.derivative(up, s), lag,
                            lattice.speed(up, s), m.kernel(1.0))
    assert np.max(np.abs(k + lattice.gamma * F)) < 1e-10 * np.max(np.abs(k))


def test_wave_transfer_translation_neutral(lattice):
    wt = pv.wave_transfer(lattice, 4, omega=np.linspace(0.1, np.pi, 30))
    assert wt.translation_check < 1e-12 and wt.rho_max > 1 and wt.k_mean > 0


def test_validation(leader, lattice):
    with pytest.raises(ValueError, match="epsilon"):
        pv.chain_run(lattice, 1.0, 1.0)
    with pytest.raises(ValueError, match="n_flyers"):
        pv.passive_lattice(leader, 1.0, 1)
    with pytest.raises(ValueError, match="history"):
        pv.chain_run(lattice, 0.0, 1.0, history="none")
    with pytest.raises(ValueError, match="n_harmonics"):
        pv.harmonic_transfer(np.ones(8), np.ones(8), np.ones(8), 0.0, n_harmonics=4)
    with pytest.raises(ValueError, match="perturbed"):
        pv.chain_run(lattice, 0.0, 1.0, perturbed=9)


def test_separation_chain_holds_its_gap(leader):
    # the constant-gap state is exact: an unperturbed run keeps every gap at d to the truncation
    # of V_n to 24 harmonics and the RK4 error (independent of the lattice bookkeeping)
    sl = pv.separation_lattice(leader, 0.3, 1.0, 4, "in-phase", steps_per_period=100)
    r = pv.chain_run(sl, 0.0, 3.0)
    assert r.event is None and np.max(r.peak) < 1e-7
    tg = np.linspace(0, 1, 7)
    V = ff.separation_flapping(leader, 0.3, 1.0, 4, "in-phase").V(tg)
    assert np.max(np.abs(sl.flapping(np.repeat(np.arange(4), 7), np.tile(tg, 4)).reshape(4, 7) - V)) < 1e-9
