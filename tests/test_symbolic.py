import numpy as np
import pytest
import sympy as sp

from flapping_formations import symbolic
from flapping_formations.symbolic import solo as sym


def _names():
    return sorted(symbolic.registry())


@pytest.mark.parametrize("name", _names())
def test_lambdified_matches_subs(name, rng):
    """Every lambdified expression equals the expression evaluated by SymPy at seeded random
    points: expr.evalf(30, subs=point), which carries the point's exact binary values and aims
    at 30 correct digits, raising its working precision where terms cancel (the former reference,
    expr.subs(point).evalf(30), did the substitution's arithmetic in 15-digit Floats and cost
    2.6x the CPU time; the two agreed to 4e-15 at five points of every expression).  Arguments
    declared integer (the flyer index n and the Fourier mode k) are sampled as integers 1..8,
    values they take; the others uniformly in [0.1, 2]."""
    rec = symbolic.derived(name)
    f = symbolic.numeric(name)
    for _ in range(5):
        for _try in range(200):     # a point inside the expression's domain of real values
            vals = {a: int(rng.integers(1, 9)) if a.is_integer else rng.uniform(0.1, 2.0) for a in rec.args}
            if rec.domain is None or bool(rec.domain.subs(vals)):
                break
        else:
            raise AssertionError(f"{name}: no sample point inside its domain {rec.domain}")
        ref = complex(rec.expr.evalf(30, subs=vals))
        got = complex(f(*[vals[a] for a in rec.args]))
        assert abs(got - ref) <= 1e-12 * max(1.0, abs(ref)), (name, vals)


def test_first_order_solves_linearised_equation():
    """w = R cos(4 pi t + phi) solves w' + 3 gamma w / 2 = gamma cos 4 pi t exactly."""
    e = sym.expansion()
    t, g = symbolic.t, symbolic.gamma
    w = e["U_first"] - 1
    assert sp.simplify(sp.expand_trig(sp.diff(w, t) + sp.Rational(3, 2) * g * w - g * sp.cos(4 * sp.pi * t))) == 0


def test_derived_relations():
    e = sym.expansion()
    assert e["u1_mean"] == 0
    assert sp.simplify(e["C"] + e["R"] ** 2 / 8) == 0
    assert sp.limit(e["R"], symbolic.gamma, sp.oo) == sp.Rational(2, 3)
    assert sp.limit(e["phi"], symbolic.gamma, sp.oo) == 0


def test_gamma_from_dimensional_matching():
    dim = sym.dimensional()
    s = dim["symbols"]
    printed = (s["s"] * (s["C_T"] * s["mu"] / s["f"]) ** sp.Rational(1, 3)
               * (sp.pi * s["C_D"] * s["A"] * s["rho"] * s["c"]) ** sp.Rational(2, 3) / (2 ** sp.Rational(4, 3) * s["M"]))
    assert sp.simplify(dim["gamma"] / printed) == 1


def test_kinematics_first_order_residual_is_second_order(rng):
    """X1(t2) - (X1(t) - d) with the first-order t2 is O(R^2) (fitted slope in R)."""
    k = sym.kinematics()
    t, d, R, C, phi = symbolic.t, symbolic.d, symbolic.R, symbolic.Cc, symbolic.phi
    resid = k["X"].subs(t, k["t2"]) - (k["X"] - d)
    f = sp.lambdify((t, d, R, C, phi), resid)
    Rs = np.geomspace(1e-4, 1e-2, 5)
    err = [abs(f(0.3, 0.7, r, -r**2 / 8, -1.2)) for r in Rs]
    assert np.polyfit(np.log(Rs), np.log(err), 1)[0] == pytest.approx(2.0, abs=0.05)
