"""Errata verdicts of the separation-preserving flapping, and the helpers they use."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.analysis import separation
import flapping_formations.errata as er
from flapping_formations.errata import separation as es
from flapping_formations.analysis.separation import compare_strategies, convergence_in_n, intervals_where
from flapping_formations.symbolic import separation as sym


def test_first_order_prefactor_numerics_side_with_derivation():
    c = er.run("V1_n")
    n = c.numbers
    assert n["ratio"] == pytest.approx(2 * np.pi, rel=1e-10)
    assert n["slope_derived"] == pytest.approx(2.0, abs=0.1)
    assert n["slope_printed"] == pytest.approx(1.0, abs=0.1)
    assert c.verdict == "typo"      # a dropped constant factor; the appendix uses only the harmonic content


def test_verdict_machinery_detects_a_wrong_form():
    rng = np.random.default_rng(1)
    lo = sym.leading_order()
    assert es._verdict(es.PRINTED["J_inf"], lo["J_inf"], rng)[0] == "agrees"
    assert es._verdict(1.01 * es.PRINTED["J_inf"], lo["J_inf"], rng)[0] == "differs"
    wrong = es.PRINTED["abs_J_n_sq"].subs(sym.dt, 1.01 * sym.dt)
    assert es._verdict(wrong, lo["abs_J_n_sq"], rng, notation_subs={es.d: sym.dt}, symbolic=False)[0] == "differs"
    assert es._verdict(es.PRINTED["abs_J_n_sq"], lo["abs_J_n_sq"], rng, notation_subs={es.d: sym.dt},
                       symbolic=False)[0] == "notation"


def test_intervals_where():
    x = np.linspace(0, 1, 11)
    assert intervals_where(x, x > 0.45) == [(0.45, 1.0)]
    assert intervals_where(x, (x < 0.25) | (x > 0.75)) == [(0.0, 0.25), (0.75, 1.0)]
    assert intervals_where(x, x > 2) == []
    with pytest.raises(ValueError, match="equal length"):
        intervals_where(x, x[:-1] > 0)


def test_compare_strategies_small_gamma_crossings(leaders):
    """At small gamma the amplitudes cross where cos(2 pi d/Ubar) = 0 (leading-order closed form)."""
    L = leaders(0.01)
    sc = compare_strategies(L, np.linspace(0.01, 1.99, 800), 1.0)
    expected = np.array([0.25, 0.75, 1.25, 1.75]) * L.mean_speed
    assert np.max(np.abs(sc.crossings - expected)) < 2e-3
    assert sc.cheaper("in-phase")[0][0] == pytest.approx(0.25, abs=5e-3)
    assert all(hi - lo > 0 for lo, hi in sc.below_one("out-of-phase"))
    with pytest.raises(ValueError, match="signs must be"):
        sc.cheaper("sideways")
    with pytest.raises(ValueError, match="signs must be"):
        sc.below_one("both")


@pytest.mark.parametrize("signs", ["in-phase", "out-of-phase"])
def test_convergence_rate_is_d_over_mean_speed(signs, leaders):
    L = leaders(1.0)
    c = convergence_in_n(L, 0.45, 1.3, 25, signs)
    assert c.rate == pytest.approx(0.45 / (L.mean_speed * 1.3), rel=5e-3)
    assert c.predicted_rate == pytest.approx(0.45 / (L.mean_speed * 1.3), rel=1e-14)
    assert c.error[-1] < c.error[0] * np.exp(-20 * c.predicted_rate)
    # flyer 1 is the leader itself: its coefficient is the leader's (1/2 at k = 1)
    assert abs(c.coefficients[0, 1] - 0.5) < 1e-13


def test_convergence_validation(leaders):
    L = leaders(1.0)
    with pytest.raises(ValueError, match="n_max"):
        convergence_in_n(L, 0.3, 1.0, 2)
    with pytest.raises(ValueError, match="signs must be"):
        convergence_in_n(L, 0.3, 1.0, 10, "sideways")
    with pytest.raises(ValueError, match="d must"):
        convergence_in_n(L, -0.3, 1.0, 10)
    with pytest.raises(ValueError, match="too few flyers"):
        convergence_in_n(L, 8.0, 0.2, 10)


def test_limit_rms_is_parseval_of_its_fourier_coefficients(leaders):
    lim = ff.limit_flapping(leaders(10.0), 0.6, 1.0)
    c = lim.fourier(160)
    parseval = np.sqrt(abs(c[0]) ** 2 + 2 * np.sum(np.abs(c[1:]) ** 2))
    assert lim.rms() == pytest.approx(parseval, rel=1e-12)
    assert separation.compare_strategies is compare_strategies and separation.convergence_in_n is convergence_in_n
