"""The general drag law U^beta: symbolic identities of the derived forms (reductions, exact special cases)."""

import sympy as sp

from flapping_formations import symbolic
from flapping_formations.symbolic import drag as sym
from flapping_formations.symbolic import solo as sym_solo
from flapping_formations.symbolic import stability as sym_stab

b, g, t = sym.beta, symbolic.gamma, symbolic.t
THREE_HALVES = sp.Rational(3, 2)


def _zero(expr):
    return symbolic.is_zero(sp.expand_complex(sp.sympify(expr)))


def test_three_halves_reduces_to_the_paper_model_forms():
    """beta = 3/2 gives, symbolically, every form derived for the paper's U^(3/2)."""
    e, s = sym.expansion(), sym_solo.expansion()
    for key in ("A0", "B", "C", "R", "U_first", "U_first_C", "U_second"):
        assert _zero(e[key].subs(b, THREE_HALVES) - s[key]), key
    # phi: compare through cos and sin (atan branches are not canonical)
    for f in (sp.cos, sp.sin):
        assert _zero(sp.simplify(f(e["phi"].subs(b, THREE_HALVES)) - f(s["phi"]))), f
    c, cs = sym.composite(), sym_solo.composite()
    assert _zero(sp.expand_power_base(c["U"].subs(b, THREE_HALVES) - cs["U"], force=True))
    k = sym.kinematics()
    k32 = sym_solo.kinematics()
    sub = {symbolic.R: s["R"], symbolic.phi: s["phi"], symbolic.Cc: s["C"]}
    assert _zero(k["t2"].subs(b, THREE_HALVES) - k32["t2"].subs(sub))
    assert _zero(k["X"].subs(b, THREE_HALVES) - k32["X"].subs(sub))


def test_linear_drag_is_exact_at_first_order():
    """beta = 1: the equation is linear, so C = 0 and B = 0 exactly and U_first solves it exactly."""
    e = sym.expansion()
    assert e["C"].subs(b, 1) == 0
    assert sp.simplify(e["B"].subs(b, 1)) == 0
    U = e["U_first"].subs(b, 1)
    resid = sp.diff(U, t) - g * (2 * sp.cos(2 * sp.pi * t) ** 2 - U)
    assert _zero(sp.expand_trig(resid))


def test_first_order_solves_the_linearised_equation_for_every_beta():
    e = sym.expansion()
    w = e["U_first"] - 1
    assert _zero(sp.expand_trig(sp.diff(w, t) + b * g * w - g * sp.cos(4 * sp.pi * t)))
    assert e["u1_mean"] == 0
    # C = -(beta - 1) R^2 / 4 = -(beta - 1)|A0|^2
    assert sp.simplify(e["C"] + (b - 1) * e["R"] ** 2 / 4) == 0
    assert e["first_check"]


def test_limits_quasi_steady_and_composite():
    q, c = sym.quasi_steady(), sym.composite()
    assert q["balance"] == 0 or _zero(sp.powdenest(q["balance"], force=True))
    assert c["R_inf"] == 1 / b and c["phi_inf"] == 0
    assert c["large_is_quasi_steady"]
    assert _zero(c["small_R"] - (1 + symbolic.R * sp.cos(4 * sp.pi * t + symbolic.phi)))


def test_linearisation_damping_and_liouville():
    lin = sym.linearisation()
    U1 = sp.Function("U_1")
    assert _zero(lin["trace"] + g * b * U1(t) ** (b - 1))
    assert lin["same_F_as_three_halves"]
    # beta = 3/2: damping 3/2 sqrt(U1), the paper model's
    assert _zero(lin["dU"].subs(b, THREE_HALVES) + g * THREE_HALVES * sp.sqrt(U1(t)))
    # the modulus of a complex pair squares to det M
    assert _zero(lin["mu_abs"] ** 2 - lin["det_M"])


def test_averaged_criterion_is_beta_free_through_first_order():
    a = sym.averaged()
    assert a["S_is_beta_free"] and a["S_same_as_three_halves"]
    assert _zero(a["S"] - sym_stab.hill()["S"])
    assert a["first_is_beta_free"]
    assert a["beta_enters_at_second"]
    # the Kapitza term is sigma^2 <q^2>/omega^2 >= 0 and the same for both signs
    assert sp.simplify(a["kapitza"].subs(sym.sigma, 1) - a["kapitza"].subs(sym.sigma, -1)) == 0


def test_riccati_substitution_for_quadratic_drag():
    r = sym.riccati()
    assert r["reduces"]


def test_fourth_order_mean():
    """C4 vanishes for linear drag; the direct order-by-order solve reproduces C at second order."""
    m, e = sym.mean_fourth_order(), sym.expansion()
    assert m["C4"].subs(b, 1) == 0
    assert sp.simplify(m["C2"] - e["C"]) == 0
