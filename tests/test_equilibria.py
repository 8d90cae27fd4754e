"""Emergent equilibrium spacings: averaged roots against exact periodic orbits and relaxation runs."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.analysis import equilibria as eq


def test_roots_solve_the_transcendental_conditions():
    for phase, sgn in (("in-phase", 1), ("out-of-phase", -1)):
        r = eq.equilibrium_spacings(0.7, 3.0, phase)
        assert r.d_star.size == 6
        assert np.max(np.abs(np.cos(2 * np.pi * r.d_star) - sgn * np.exp(-r.d_star / 0.7) / 2)) < 1e-13
        # restoring roots alternate with non-restoring ones
        assert np.all(r.restoring[:-1] != r.restoring[1:])


def test_restoring_slope_matches_finite_difference_of_mean_thrust():
    """Slope from SymPy against a centred difference of the period-mean thrust computed by quadrature."""
    chi = 1.0
    t = (np.arange(2000) + 0.5) / 2000

    def mean_thrust(D):
        return np.mean(2 * (np.cos(2 * np.pi * t) - np.cos(2 * np.pi * (t - D)) * np.exp(-D / chi)) ** 2) - 1

    r = eq.equilibrium_spacings(chi, 2.0, "in-phase")
    h = 1e-5
    fd = np.array([(mean_thrust(D + h) - mean_thrust(D - h)) / (2 * h) for D in r.d_star])
    assert np.allclose(fd, r.slope, atol=1e-6)
    assert abs(mean_thrust(r.d_star[0])) < 1e-12


def test_periodic_orbit_matches_long_relaxation(leaders):
    L = leaders(1.315)
    o = eq.emergent_orbit(L, 1.0, "in-phase", 1.2266)
    assert o.stable and o.residual < 1e-10
    rel = eq.emergent_relaxation(L, 1.0, "in-phase", 1.25, 40.0)
    t, gap, pm = rel.t, rel.gap, rel.period_mean_gap
    assert abs(pm[-1] - o.mean_gap) < 1e-7


def test_equilibrium_gap_tends_to_root_like_gamma():
    d_star = eq.equilibrium_spacings(1.0, 1.5, "in-phase").d_star[2]
    gammas = np.array([0.02, 0.04, 0.08])
    diff = [abs(eq.emergent_orbit(ff.solve_leader(g), 1.0, "in-phase", d_star).mean_gap - d_star) for g in gammas]
    assert np.polyfit(np.log(gammas), np.log(diff), 1)[0] == pytest.approx(1.0, abs=0.1)


def test_orbit_stability_matches_averaged_slope(leaders):
    L = leaders(0.1)
    r = eq.equilibrium_spacings(1.0, 1.0, "out-of-phase")
    for d, rest in zip(r.d_star, r.restoring):
        assert eq.emergent_orbit(L, 1.0, "out-of-phase", d).stable == rest


def test_equilibria_validation(leaders):
    with pytest.raises(ValueError, match="phase must be"):
        eq.equilibrium_spacings(1.0, 2.0, "sideways")
    with pytest.raises(ValueError, match="chi must lie in"):
        eq.equilibrium_spacings(0.0, 2.0)
    with pytest.raises(ValueError, match="d_max must be"):
        eq.equilibrium_spacings(1.0, -2.0)
    with pytest.raises(ValueError, match="d_guess must be"):
        eq.emergent_orbit(leaders(1.0), 1.0, "in-phase", None)


def test_simulate_settles_on_the_periodic_orbit(leaders):
    """The full model (ff.simulate, another formulation) settles on the shooting method's orbit."""
    L = leaders(1.315)
    o = eq.emergent_orbit(L, 1.0, "in-phase", 1.2266)
    res = ff.simulate(L, ff.Flapping.cosine(), 2, 30.0, gaps=1.25, chi=1.0)
    t = np.linspace(29.0, 30.0, 401)[:-1]
    assert abs(np.mean(res.gaps(t)[0]) - o.mean_gap) < 1e-7
