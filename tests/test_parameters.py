import math

import numpy as np
import pytest

from flapping_formations import DimensionalParameters


def test_gamma_two_routes_agree():
    p = DimensionalParameters()
    assert p.gamma == pytest.approx(p.gamma_from_groups, rel=1e-13)
    # and for a different, arbitrary parameter set
    q = DimensionalParameters(rho=1.2, mu=0.03, mass=55.0, chord=5.5, span=12.0, amplitude=7.0, frequency=0.7,
                              tau=1.3, C_T=0.9, C_D=7.0)
    assert q.gamma == pytest.approx(q.gamma_from_groups, rel=1e-13)


def test_speed_scale_balances_mean_thrust_and_drag():
    # U* is where the mean thrust of V = pi A f cos(2 pi f t) equals the drag (independent of gamma)
    p = DimensionalParameters()
    V = math.pi * p.amplitude * p.frequency
    mean_thrust = p.rho * p.C_T * p.chord * p.span * V**2 / 4          # <cos^2> = 1/2
    drag = p.C_D * p.span * math.sqrt(p.rho * p.mu * p.chord) * p.U_star**1.5 / 2
    assert mean_thrust == pytest.approx(drag, rel=1e-13)


def test_default_groups():
    p = DimensionalParameters(initial_gap=30.0)
    assert p.chi == pytest.approx(1.25)
    assert p.M_star == pytest.approx(20 / (16 * 8))
    assert p.Re_f == pytest.approx(3000.0)
    assert p.d0 == pytest.approx(30.0 * 2.5 / p.U_star)
    assert 67 < p.U_star < 68


@pytest.mark.parametrize("name", ["rho", "mu", "mass", "chord", "span", "amplitude", "frequency", "tau", "C_T",
                                  "C_D", "initial_gap"])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_rejects_bad_values(name, bad):
    with pytest.raises(ValueError, match=name):
        DimensionalParameters(**{name: bad})


def test_d0_needs_initial_gap():
    with pytest.raises(ValueError, match="initial_gap"):
        DimensionalParameters().d0


def test_table_rows_are_finite():
    rows = DimensionalParameters(initial_gap=10.0).table()
    assert all(np.isfinite(r[2]) for r in rows)
    assert {r[0] for r in rows} >= {r"\gamma", r"\chi", r"\mathrm{Re}_f", r"\mathrm{Wo}", "M^*", "U^*", "d_0"}
