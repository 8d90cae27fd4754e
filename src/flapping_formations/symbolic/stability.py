r"""Stability of separation-preserving flapping and emergent equilibrium spacings (SymPy).

Linearisation, any :math:`\gamma`
    The follower's thrust is :math:`2B^2` with :math:`B=V_n(t)-V_{n-1}(s)e^{-(t-s)/\chi}`,
    :math:`s=X_{n-1}^{-1}(X_n)`.  Differentiating with respect to :math:`X_n` (kept as undefined
    functions) about the constant-gap state, where :math:`B=\sigma_nV_1(t)`, gives the
    coefficient :math:`F(t)` of :math:`\dot u=\gamma(Fx-\tfrac32\sqrt{U_1}u)`.
Small :math:`\gamma`
    :math:`U_1\to1`, :math:`t_2\to t-d`, :math:`V_1=\cos2\pi t`: the perturbation obeys a damped Hill
    equation :math:`\ddot x+\tfrac32\gamma\dot x+(p_0+p(t))x=0`, with :math:`p_0` the period mean.
    Stable (for small :math:`\gamma`) iff :math:`p_0>0`, i.e. :math:`S>0` below.
Chains, small :math:`\gamma`
    If the upstream neighbour flaps with :math:`A\cos(2\pi t+\theta)` the same reduction gives
    :math:`p_0` proportional to :math:`\sigma_nA[\cos(2\pi d-\theta)+2\pi\chi\sin(2\pi d-\theta)]`.
Emergent spacing
    With prescribed :math:`V_1=\cos2\pi t`, :math:`V_2=\pm\cos2\pi t` and a constant delay
    :math:`\Delta`, the period-averaged interaction thrust and its zeros, and the slope whose sign
    decides whether a zero is restoring.
"""

from __future__ import annotations


import sympy as sp

from ..model.equations import PAPER, ExponentialWake
from . import Derived, chi, d, derivation, gamma, is_zero, t

K = ExponentialWake.expr           # the model's wake kernel, K(lag, chi)

__all__ = ["derived", "linearisation", "hill", "emergent", "printed"]

sigma = sp.Symbol("sigma", real=True)
A = sp.Symbol("A", positive=True)
theta = sp.Symbol("theta", real=True)
xp = sp.Symbol("x", real=True)          # position perturbation of the follower
Delta = sp.Symbol("Delta", positive=True)


def _mean(expr):
    """Period mean over t in [0, 1] of a trigonometric polynomial in t (its t-independent Fourier term)."""
    e = sp.powsimp(sp.expand(sp.powsimp(sp.expand(expr.rewrite((sp.cos, sp.sin), sp.exp)))))
    m = sp.Add(*[a for a in sp.Add.make_args(e) if not a.has(t)])
    return sp.simplify(sp.expand_complex(m))


@derivation
def linearisation() -> dict:
    r"""Thrust derivative :math:`\partial(2B^2)/\partial X_n` about the constant-gap state, general functions."""
    V1, Vup, Xinv, U1 = (sp.Function(n) for n in ("V_1", "V_up", "X_up_inv", "U_1"))
    Xn = sp.Symbol("X_n", real=True)
    s = Xinv(Xn)
    Vn = sp.Symbol("V_n", real=True)
    B = Vn - Vup(s) * K(t - s, chi)
    dthrust = sp.diff(PAPER.thrust_expr(B), Xn)
    # base state: V_n = sigma V1(t) + Vup(s) e^{-(t-s)/chi}; X_inv' = 1/U1(s)
    base = dthrust.subs(Vn, sigma * V1(t) + Vup(s) * K(t - s, chi))
    sS = sp.Symbol("s", real=True)
    base = base.subs(sp.Derivative(Xinv(Xn), Xn), 1 / U1(s)).subs(Xinv(Xn), sS).doit()
    F = sp.simplify(base)
    lead = -4 * sigma * V1(t) * (sp.Subs(sp.Derivative(Vup(sp.Symbol("y")), sp.Symbol("y")), sp.Symbol("y"), sS).doit()
                                 + Vup(sS) / chi) * K(t - sS, chi) / U1(sS)
    return dict(F=F, lead_form=lead, agrees_with_lead=is_zero(F - lead), s=sS)


@derivation
def hill() -> dict:
    r"""Small-:math:`\gamma` reduction: :math:`F(t)`, :math:`p_0`, :math:`p(t)`, S, :math:`\chi_{crit}`, chain form."""
    s = t - d + xp                                   # X1^{-1}(X2) with X1 = t and X2 = t - d + x
    V1 = lambda y: sp.cos(2 * sp.pi * y)             # noqa: E731
    B = sigma * V1(t) + V1(t - d) * K(d, chi) - V1(s) * K(t - s, chi)
    F = sp.simplify(sp.diff(PAPER.thrust_expr(B), xp).subs(xp, 0))
    p_total = -gamma * F                             # x'' + 3/2 gamma x' - gamma F x = 0
    p0 = sp.factor(_mean(p_total))
    p_osc = sp.simplify(sp.expand_trig(p_total - p0))
    S = sp.simplify(p0 * chi / (2 * gamma * sp.exp(-d / chi)))
    chi_crit = sp.solve(sp.Eq(S.subs(sigma, 1), 0), chi)[0]
    # closed form of the oscillating part, in the variable 2t - d
    p_osc_form = sigma * 2 * gamma * sp.exp(-d / chi) / chi * (sp.cos(2 * sp.pi * (2 * t - d))
                                                               - 2 * sp.pi * chi * sp.sin(2 * sp.pi * (2 * t - d)))
    # chain block with an upstream flyer flapping A cos(2 pi t + theta) (and V_n built from it)
    Vup = lambda y: A * sp.cos(2 * sp.pi * y + theta)  # noqa: E731
    Bc = sigma * V1(t) + Vup(t - d) * K(d, chi) - Vup(s) * K(t - s, chi)
    Fc = sp.diff(PAPER.thrust_expr(Bc), xp).subs(xp, 0)
    p0_chain = sp.factor(_mean(-gamma * Fc))
    S_chain = sp.simplify(p0_chain * chi / (2 * gamma * sp.exp(-d / chi)))
    return dict(F=F, p_total=p_total, p0=p0, p_osc=p_osc, p_osc_form=p_osc_form,
                p_osc_form_ok=is_zero(sp.expand_trig(p_osc - p_osc_form)),
                S=S, chi_crit=chi_crit, p0_chain=p0_chain, S_chain=S_chain,
                mean_p_osc=_mean(p_osc))


@derivation
def emergent() -> dict:
    r"""Period-averaged thrust for prescribed :math:`V_1=\cos2\pi t`, :math:`V_2=\pm\cos2\pi t`, delay :math:`\Delta`."""
    z = sp.exp(-Delta / chi)
    out = {}
    for phase, sgn in (("in", 1), ("out", -1)):
        B = sgn * sp.cos(2 * sp.pi * t) - sp.cos(2 * sp.pi * (t - Delta)) * z
        thrust = _mean(2 * gamma * B**2)
        interaction = sp.simplify(thrust - gamma)            # the solo flyer's own mean thrust is gamma
        condition = sp.simplify(interaction / (gamma * z))   # zero set of the interaction thrust
        slope = sp.diff(interaction, Delta)
        # eliminate the exponential with the condition (exp(-Delta/chi) = 2 cos or -2 cos)
        zr = 2 * sgn * sp.cos(2 * sp.pi * Delta)
        slope_root = sp.factor(sp.simplify(sp.expand(slope).subs(sp.exp(Delta / chi), 1 / zr)))
        # |J_inf| = 1 (in phase) and |Q_inf| = 1 (out of phase) with zeta = exp(-Delta(1/chi + 2 pi i))
        zeta_abs2 = z**2
        re_zeta = z * sp.cos(2 * sp.pi * Delta)
        amp_eq = (1 + zeta_abs2 - 2 * sgn * re_zeta) - 1   # |1 -/+ zeta|^2 - 1 (1/|J|^2 - 1 up to sign)
        out[phase] = dict(interaction=interaction, condition=condition, slope=sp.simplify(slope),
                          slope_at_root=slope_root, amplitude_equation=sp.simplify(amp_eq),
                          same_as_amplitude=is_zero(amp_eq - interaction / gamma))
    return out


@derivation
def printed() -> dict:
    """The paper's printed forms of appendix (AppStability) and section (StabilityMainText), to be checked."""
    pref = 2 * gamma * sp.exp(-d / chi) / chi
    return dict(
        F=-sigma * 4 / chi * sp.exp(-d / chi) * sp.cos(2 * sp.pi * t)
        * (2 * sp.pi * chi * sp.sin(2 * sp.pi * (t - d)) + sp.cos(2 * sp.pi * (t - d))),
        p0=-sigma * pref * (2 * sp.pi * chi * sp.sin(2 * sp.pi * d) + sp.cos(2 * sp.pi * d)),
        p_osc=-sigma * pref * (2 * sp.pi * chi * sp.sin(2 * sp.pi * (d - 2 * t)) + sp.cos(2 * sp.pi * (2 * t - d))),
        S=-sigma * (sp.cos(2 * sp.pi * d) + 2 * sp.pi * chi * sp.sin(2 * sp.pi * d)),
        chi_crit=-sp.cot(2 * sp.pi * d) / (2 * sp.pi),
        condition_in=sp.cos(2 * sp.pi * Delta) - sp.exp(-Delta / chi) / 2,
        condition_out=sp.cos(2 * sp.pi * Delta) + sp.exp(-Delta / chi) / 2,
    )


def derived() -> dict[str, Derived]:
    h = hill()
    e = emergent()
    recs = [
        Derived("hill_F", h["F"], (t, sigma, d, chi), "Small-gamma thrust derivative F(t) = d(2B^2)/dX_2"),
        Derived("hill_p0", h["p0"], (sigma, gamma, d, chi), "Mean stiffness p0 of the damped Hill equation"),
        Derived("hill_p", h["p_osc_form"], (t, sigma, gamma, d, chi), "Zero-mean stiffness p(t) of the Hill equation"),
        Derived("stability_S", h["S"], (sigma, d, chi), "S = sigma[cos 2 pi d + 2 pi chi sin 2 pi d]; stable iff S > 0"),
        Derived("chi_crit", h["chi_crit"], (d,), "Exchange curve chi_crit(d) where S changes sign"),
        Derived("stability_S_chain", h["S_chain"], (sigma, A, theta, d, chi),
                "Chain block S for an upstream neighbour flapping A cos(2 pi t + theta)"),
        Derived("emergent_in", e["in"]["condition"], (Delta, chi),
                "In-phase interaction thrust / (gamma e^{-Delta/chi}); zero at equilibrium"),
        Derived("emergent_out", e["out"]["condition"], (Delta, chi),
                "Out-of-phase interaction thrust / (gamma e^{-Delta/chi}); zero at equilibrium"),
        Derived("emergent_slope_in", e["in"]["slope"], (Delta, gamma, chi),
                "d/dDelta of the in-phase mean interaction thrust (restoring if > 0)"),
        Derived("emergent_slope_out", e["out"]["slope"], (Delta, gamma, chi),
                "d/dDelta of the out-of-phase mean interaction thrust (restoring if > 0)"),
    ]
    return {r.name: r for r in recs}
