r"""A general drag law :math:`D\sim U^\beta`: the solo flyer and the pair's stability, derived for symbolic :math:`\beta`.

Model
    :math:`\dot U=\gamma(2V^2-U^\beta)`, :math:`V=\cos2\pi t`, so :math:`2V^2=1+\cos\omega t`,
    :math:`\omega=4\pi`; :math:`\beta=3/2` is the paper's Blasius law, :math:`\beta=1` linear drag.
Small-amplitude expansion
    With a book-keeping amplitude :math:`a` on the oscillating thrust, :math:`U=1+au_1+a^2u_2`;
    :math:`U^\beta` is expanded binomially with :math:`\beta` a symbol, and each order's periodic
    solution is found by undetermined coefficients in :math:`z=e^{i\omega t}` (as in
    :mod:`~flapping_formations.symbolic.solo`).  Reversing the sign of :math:`a` is a shift of
    :math:`t` by half a period, so the mean speed is even in :math:`a`: the first neglected mean term
    is :math:`O(a^4)=O(R^4)`.
Quasi-steady limit and composite
    :math:`\gamma\to\infty`: :math:`U_0=(2V^2)^{1/\beta}`; the composite
    :math:`(1+\beta R\cos(\omega t+\varphi))^{1/\beta}` has both limits (checked here).
Kinematics
    :math:`X_1`, :math:`X_1^{-1}` and :math:`t_2` to first order in :math:`R` are the forms of
    ``flapping_formations.symbolic.solo.kinematics`` (derived there for symbols :math:`R,\varphi,C`)
    with the :math:`\beta`-dependent :math:`R,\varphi,C` substituted.
Stability of the pair
    Differentiating :math:`\gamma(2B^2-U_2^\beta)` about the constant-gap state gives
    :math:`\dot x=u`, :math:`\dot u=\gamma(F(t)x-\beta U_1^{\beta-1}u)` with the same :math:`F` as for
    :math:`\beta=3/2`; Liouville's formula gives :math:`\det M` and, for a complex pair, the modulus of
    the stable multipliers.  The small-:math:`\gamma` reduction is averaged to first order in
    :math:`\gamma` (the :math:`O(R)` correction of the mean stiffness and the Kapitza term of the
    fast parametric forcing), which shows where :math:`\beta` first enters the criterion.
"""

from __future__ import annotations

import sympy as sp

from ..model.equations import PAPER
from . import Cc, Derived, R, d, derivation, chi, gamma, is_zero, omega, phi, t, x

__all__ = ["derived", "expansion", "quasi_steady", "composite", "kinematics", "linearisation", "averaged",
           "beta"]

beta = sp.Symbol("beta", positive=True)
sigma = sp.Symbol("sigma", real=True)


@derivation
def expansion() -> dict:
    r"""Second-order periodic expansion of :math:`\dot U=\gamma(2V^2-U^\beta)` (a dict of SymPy objects)."""
    a, z = sp.symbols("a z")
    V = sp.cos(2 * sp.pi * t)
    assert is_zero(PAPER.thrust_expr(V) - (1 + sp.cos(omega * t)))
    two_V2 = 1 + a * (z + 1 / z) / 2
    orders = {1: (-1, 0, 1), 2: (-2, -1, 0, 1, 2)}
    coef = {o: {k: sp.Symbol(f"u{o}_{k}".replace("-", "m")) for k in ks} for o, ks in orders.items()}
    us = {o: sum(c * z**k for k, c in cs.items()) for o, cs in coef.items()}
    w = a * us[1] + a**2 * us[2]
    # binomial series of (1 + w)^beta to second order in a (beta symbolic)
    drag = sp.expand(sum(sp.expand_func(sp.binomial(beta, j)) * w**j for j in range(3)))
    assert is_zero(sp.series((1 + a) ** beta, a, 0, 3).removeO()
                   - sum(sp.expand_func(sp.binomial(beta, j)) * a**j for j in range(3)))

    def ddt(expr):  # d/dt of a Laurent polynomial in z = exp(i omega t)
        return sp.expand(sp.I * omega * z * sp.diff(expr, z))

    U = 1 + w
    residual = sp.expand((ddt(U) - gamma * (two_V2 - drag)) * z**4)
    sol = {}
    for order, unknowns in coef.items():
        eq = sp.expand(residual.coeff(a, order).subs(sol))
        eqs = [eq.coeff(z, k + 4) for k in unknowns]
        sol.update(sp.solve(eqs, list(unknowns.values()), dict=True)[0])
    A0 = sp.factor(sol[coef[1][1]])
    B = sp.factor(sol[coef[2][2]])
    Cval = sp.factor(sol[coef[2][0]])
    R_expr = sp.simplify(2 * sp.sqrt(sp.factor(sp.expand(A0 * sp.conjugate(A0)))))
    phi_expr = sp.simplify(sp.atan(sp.simplify(sp.im(A0) / sp.re(A0))))

    def real_mode(c, k):  # c z^k + conj(c) z^-k in terms of t
        re, im = sp.simplify(sp.re(c)), sp.simplify(sp.im(c))
        return 2 * (re * sp.cos(k * omega * t) - im * sp.sin(k * omega * t))

    first = 1 + R_expr * sp.cos(omega * t + phi_expr)
    return dict(
        A0=A0, B=B, C=Cval, u1_mean=sp.simplify(sol[coef[1][0]]), R=R_expr, phi=phi_expr,
        U_first=first, U_first_C=first + Cval,
        U_second=1 + Cval + real_mode(A0, 1) + real_mode(B, 2),
        C_in_R=sp.simplify(Cval / R_expr**2),          # C = -(beta - 1) R^2 / 4
        first_check=is_zero(1 + real_mode(A0, 1) - first),
    )


@derivation
def mean_fourth_order() -> dict:
    r"""The next mean-speed term :math:`C_4` (order :math:`a^4`): the error of :math:`1+C`.

    Each order :math:`k` solves :math:`(im\omega+\beta\gamma)u_{k,m}=\gamma(f_{k,m}-N_{k,m})`, with
    :math:`f` the forcing and :math:`N_k` the order-:math:`a^k` part of the drag's nonlinear terms
    :math:`\sum_{j\ge2}\binom{\beta}{j}w^j`.  Only the harmonics that reach the order-4 mean are
    kept (order k has harmonics of the parity of k; :math:`u_{3,\pm3}` meets no :math:`u_{1,\mp3}`).
    """
    a, z = sp.symbols("a z")
    keep = {1: (-1, 1), 2: (-2, 0, 2), 3: (-1, 1), 4: (0,)}
    u = {(k, m): sp.Symbol(f"u{k}_{m}".replace("-", "m")) for k, ms in keep.items() for m in ms}
    w = sum(a**k * c * z**m for (k, m), c in u.items() if k < 4)
    nonlinear = sp.expand(sum(sp.expand_func(sp.binomial(beta, j)) * w**j for j in range(2, 5)))
    forcing = {(1, 1): sp.Rational(1, 2), (1, -1): sp.Rational(1, 2)}
    vals = {}
    for k, ms in keep.items():
        Nk = nonlinear.coeff(a, k)
        for m in ms:
            rhs = gamma * (forcing.get((k, m), 0) - sp.expand(Nk.coeff(z, m)).subs(vals))
            vals[u[(k, m)]] = sp.together(rhs / (sp.I * m * omega + gamma * beta))
    C4 = sp.factor(sp.simplify(vals[u[(4, 0)]]))
    small = sp.factor(sp.limit(C4 / gamma**4, gamma, 0))
    R_small = sp.limit(expansion()["R"] / gamma, gamma, 0)          # R = gamma/omega + O(gamma^3)
    return dict(C4=C4, C2=sp.factor(sp.simplify(vals[u[(2, 0)]])), small_gamma=small,
                in_R4=sp.factor(small / R_small**4))


@derivation
def quasi_steady() -> dict:
    r"""Large-:math:`\gamma` limit: :math:`U_0^\beta=2V^2`, i.e. :math:`U_0=(1+\cos\omega t)^{1/\beta}`."""
    U0 = (1 + sp.cos(omega * t)) ** (1 / beta)
    V = sp.cos(2 * sp.pi * t)
    balance = sp.simplify(sp.expand_trig(U0**beta - PAPER.thrust_expr(V)))
    return dict(U0=U0, balance=balance, max_U0=sp.Integer(2) ** (1 / beta))


@derivation
def composite() -> dict:
    r"""Composite :math:`(1+\beta R\cos(\omega t+\varphi))^{1/\beta}` and its two limits."""
    e = expansion()
    Uc = (1 + beta * R * sp.cos(omega * t + phi)) ** (1 / beta)
    small = sp.simplify(sp.series(Uc, R, 0, 2).removeO())
    R_inf = sp.limit(e["R"], gamma, sp.oo)
    phi_inf = sp.limit(e["phi"], gamma, sp.oo)
    large = Uc.subs({R: R_inf, phi: phi_inf})
    return dict(U=Uc, small_R=small, R_inf=R_inf, phi_inf=phi_inf, large_gamma=large,
                large_is_quasi_steady=sp.simplify(large - quasi_steady()["U0"]) == 0,
                U_gamma=Uc.subs({R: e["R"], phi: e["phi"]}))


@derivation
def kinematics() -> dict:
    r""":math:`X_1`, :math:`X_1^{-1}`, :math:`t_2` to first order in :math:`R` with the :math:`\beta`-dependent R, phi, C."""
    from .solo import kinematics as generic
    e = expansion()
    k = generic()
    sub = {R: e["R"], phi: e["phi"], Cc: e["C"]}
    return dict(X=k["X"].subs(sub), X_inv=k["X_inv"].subs(sub), t2=k["t2"].subs(sub), generic=k)


@derivation
def riccati() -> dict:
    r"""Quadratic drag: :math:`U=\dot y/(\gamma y)` turns :math:`\dot U=\gamma(T(t)-U^2)` into :math:`\ddot y=\gamma^2T(t)y`.

    Over one period :math:`\int_0^1U\,dt=\ln(y(1)/y(0))/\gamma`; on the attracting periodic orbit
    :math:`y` is the Floquet solution of the growing multiplier :math:`\lambda`, so the mean speed
    is :math:`\ln\lambda/\gamma`: an independent route to the leader's mean speed for
    :math:`\beta=2`.
    """
    y, T = sp.Function("y"), sp.Function("T")
    U = sp.diff(y(t), t) / (gamma * y(t))
    riccati_residual = sp.diff(U, t) - gamma * (T(t) - U**2)
    linear = sp.diff(y(t), t, 2) - gamma**2 * T(t) * y(t)
    return dict(U=U, linear=linear, reduces=is_zero(sp.simplify(riccati_residual - linear / (gamma * y(t)))))


@derivation
def linearisation() -> dict:
    r"""Follower's linearised equations for drag :math:`U^\beta`, and Liouville's formula for the monodromy."""
    Xn, Un = sp.symbols("X_n U_n", real=True)
    V1, Vup, Xinv, U1 = (sp.Function(nm) for nm in ("V_1", "V_up", "X_up_inv", "U_1"))
    s = Xinv(Xn)
    Vn = sp.Symbol("V_n", real=True)
    rhs = PAPER.follower_rhs_expr(gamma, Un, Vn, Vup(s), t - s, chi, beta=beta)
    sS = sp.Symbol("s", real=True)
    base = {Vn: sigma * V1(t) + Vup(s) * sp.exp(-(t - s) / chi)}

    def at_base(expr):
        expr = expr.subs(base).subs(sp.Derivative(Xinv(Xn), Xn), 1 / U1(sS)).subs(Xinv(Xn), sS)
        return sp.simplify(expr.subs(Un, U1(t)).doit())

    dX = at_base(sp.diff(rhs, Xn))          # gamma F(t)
    dU = at_base(sp.diff(rhs, Un))          # -gamma beta U1^(beta - 1)
    # A(t) = [[0, 1], [dX, dU]];  Liouville: det M = exp(int_0^1 tr A dt)
    A = sp.Matrix([[0, 1], [dX, dU]])
    trace = sp.simplify(A.trace())
    mean_sym = sp.Symbol("m_beta", positive=True)   # <U1^(beta-1)> over one period
    det_M = sp.exp(-gamma * beta * mean_sym)
    # a complex pair mu, conj(mu) with mu conj(mu) = det M has modulus sqrt(det M)
    mu_abs = sp.sqrt(det_M)
    from .stability import linearisation as lin32
    F32 = lin32()["F"]
    same_F = is_zero(sp.simplify(dX / gamma) - F32)
    return dict(dX=dX, dU=dU, A=A, trace=trace, det_M=det_M, mu_abs=sp.simplify(mu_abs), m_beta=mean_sym,
                same_F_as_three_halves=same_F, s=sS)


def _mean(expr):
    """Period mean over t in [0, 1] of a trigonometric polynomial in t."""
    e = sp.powsimp(sp.expand(sp.powsimp(sp.expand(expr.rewrite((sp.cos, sp.sin), sp.exp)))))
    m = sp.Add(*[a for a in sp.Add.make_args(e) if not a.has(t)])
    return sp.simplify(sp.expand_complex(m))


@derivation
def averaged() -> dict:
    r"""Small-:math:`\gamma` stability criterion for drag :math:`U^\beta`, to first order in :math:`\gamma`.

    The perturbation obeys :math:`\ddot x+\gamma\beta U_1^{\beta-1}\dot x-\gamma F(t)x=0`.  With
    :math:`U_1=1+R\cos(\omega t+\varphi)`, :math:`t_2` to first order in :math:`R` and :math:`R=O(\gamma)`,
    write :math:`-\gamma F=\gamma[q_0+q(t)]` (:math:`q` of zero mean).  Averaging over the fast period
    (Kapitza) gives the slow equation :math:`\ddot X+\gamma\beta\dot X+k_{\rm eff}X=0` with
    :math:`k_{\rm eff}=\gamma q_0+\gamma^2\langle q^2\rangle/\omega_q^2+O(\gamma^3)` for a forcing of one
    frequency :math:`\omega_q`; stable iff :math:`k_{\rm eff}>0`.  Returned: the leading-order
    :math:`q_0` (which is :math:`\beta`-free), the :math:`O(\gamma)` part of :math:`k_{\rm eff}/\gamma`, and the
    :math:`\beta`-derivatives that show where the drag exponent enters.
    """
    e = expansion()
    kin = kinematics()["generic"]
    V1 = lambda y: sp.cos(2 * sp.pi * y)                                  # noqa: E731
    dV1 = lambda y: -2 * sp.pi * sp.sin(2 * sp.pi * y)                    # noqa: E731
    s = kin["t2"].subs(Cc, 0)                                             # C = O(R^2) is dropped
    U1s = 1 + R * sp.cos(omega * s + phi)
    F = -4 * sigma * V1(t) * (dV1(s) + V1(s) / chi) * sp.exp(-(t - s) / chi) / U1s
    F0 = F.subs(R, 0)
    F1 = sp.diff(F, R).subs(R, 0)
    q0_lead = sp.factor(_mean(-F0))                                       # mean of -F at R = 0
    q_osc = sp.expand(-F0 - q0_lead)                                      # zero-mean part, frequency 4 pi
    q1 = _mean(-F1)                                                       # O(R) change of the mean
    kapitza = _mean(q_osc**2) / omega**2                                  # <q^2>/omega^2, forcing frequency 4 pi
    # q1 is linear in cos(phi), sin(phi); R cos(phi) = 2 Re A0 and R sin(phi) = 2 Im A0 are rational in gamma
    q1e = sp.expand(sp.expand_trig(q1))
    qa, qb = q1e.coeff(sp.cos(phi)), q1e.coeff(sp.sin(phi))
    assert is_zero(q1e - qa * sp.cos(phi) - qb * sp.sin(phi))
    A0 = e["A0"]
    Rc, Rs = sp.simplify(2 * sp.re(A0)), sp.simplify(2 * sp.im(A0))
    Rc_s = sp.series(Rc, gamma, 0, 3).removeO()
    Rs_s = sp.series(Rs, gamma, 0, 3).removeO()
    q1_g = sp.expand(qa * Rc_s + qb * Rs_s)          # R q1 to O(gamma^2)
    # k_eff / gamma = q0 + gamma * first + O(gamma^2)
    first = sp.simplify(q1_g.coeff(gamma, 1) + kapitza)
    second_from_q1 = sp.simplify(q1_g.coeff(gamma, 2))
    S_lead = sp.simplify(q0_lead * chi / (2 * sp.exp(-d / chi)))
    from .stability import hill
    S32 = hill()["S"]
    return dict(F=F, q0=q0_lead, q_osc=q_osc, q1=sp.simplify(q1), kapitza=sp.simplify(kapitza),
                first=first, second_from_q1=second_from_q1, S=S_lead,
                S_is_beta_free=not S_lead.has(beta), S_same_as_three_halves=is_zero(S_lead - S32),
                first_is_beta_free=sp.simplify(sp.diff(first, beta)) == 0,
                beta_enters_at_second=sp.simplify(sp.diff(second_from_q1, beta)) != 0)


@derivation
def derived() -> dict[str, Derived]:
    e = expansion()
    c = composite()
    k = kinematics()
    a = averaged()
    lin = linearisation()
    recs = [
        Derived("drag_R", e["R"], (gamma, beta), "Amplitude R(gamma, beta) of the first-order speed oscillation"),
        Derived("drag_phi", e["phi"], (gamma, beta), "Phase phi(gamma, beta) of the first-order speed oscillation"),
        Derived("drag_A0", e["A0"], (gamma, beta), "Complex amplitude A0 of exp(i omega t), drag U^beta"),
        Derived("drag_B", e["B"], (gamma, beta), "Complex amplitude B of exp(2 i omega t), drag U^beta"),
        Derived("drag_C", e["C"], (gamma, beta), "Second-order mean-speed correction C(gamma, beta)"),
        Derived("drag_C4", mean_fourth_order()["C4"], (gamma, beta),
                "Fourth-order mean-speed term C4(gamma, beta): U_mean = 1 + C + C4 + O(a^6)"),
        Derived("drag_U_first", e["U_first"], (t, gamma, beta), "U1 to first order, drag U^beta"),
        Derived("drag_U_first_C", e["U_first_C"], (t, gamma, beta), "U1 to first order plus C, drag U^beta"),
        Derived("drag_U_second", e["U_second"], (t, gamma, beta), "U1 to second order, drag U^beta"),
        Derived("drag_U_composite", c["U_gamma"], (t, gamma, beta),
                "Composite (1 + beta R cos(4 pi t + phi))^(1/beta)"),
        Derived("drag_U_quasi_steady", quasi_steady()["U0"], (t, beta), "Quasi-steady limit (1 + cos 4 pi t)^(1/beta)"),
        Derived("drag_t2_first", k["t2"], (t, d, gamma, beta), "t2(t) to first order in R, drag U^beta"),
        Derived("drag_X1_first", k["X"], (t, gamma, beta), "X1(t) to first order in R, drag U^beta"),
        Derived("drag_S", a["S"], (sigma, d, chi), "Small-gamma stability criterion for drag U^beta (stable iff > 0)"),
        Derived("drag_S_first", a["first"], (sigma, d, chi),
                "O(gamma) correction of k_eff/gamma (O(R) mean stiffness plus Kapitza term)"),
        Derived("drag_mu_abs", lin["mu_abs"], (gamma, beta, lin["m_beta"]),
                "Modulus of a complex pair of multipliers: exp(-gamma beta <U1^(beta-1)> / 2)"),
    ]
    return {r.name: r for r in recs}
