r"""Solo flyer: asymptotics derived from :math:`\dot U=\gamma(2V^2-U^{3/2})`, :math:`V=\cos 2\pi t`.

Small-amplitude expansion
    With :math:`2V^2 = 1 + a\cos\omega t` (:math:`\omega=4\pi`, :math:`a=1` a book-keeping
    amplitude), :math:`U = 1 + a u_1 + a^2 u_2 + O(a^3)`; the periodic solutions of each
    order are found by undetermined coefficients in :math:`z=e^{i\omega t}`.
Quasi-steady limit
    :math:`\gamma\to\infty`: :math:`U=U_0+U_1/\gamma+\dots` with :math:`2V^2=U_0^{3/2}`.
Non-dimensionalisation
    :math:`\gamma` and :math:`U^*` from matching the dimensional momentum balance to the form
    :math:`\gamma(2\tilde V^2-\tilde U^{3/2})`.
"""

from __future__ import annotations


import sympy as sp

from ..model.equations import PAPER
from . import Cc, Derived, R, d, derivation, gamma, is_zero, omega, phi, t, x

__all__ = ["derived", "expansion", "dimensional"]


@derivation
def expansion() -> dict:
    """Second-order periodic expansion of the solo flyer's speed (a dict of SymPy objects)."""
    a, z = sp.symbols("a z")
    # 2 V^2 with V = cos(2 pi t): the forcing at frequency omega = 4 pi
    V = sp.cos(2 * sp.pi * t)
    assert is_zero(PAPER.thrust_expr(V) - (1 + sp.cos(omega * t)))
    two_V2 = 1 + a * (z + 1 / z) / 2
    # unknown Fourier coefficients of u1 (modes -1..1) and u2 (modes -2..2)
    c1 = {k: sp.Symbol(f"u1_{k}".replace("-", "m")) for k in (-1, 0, 1)}
    c2 = {k: sp.Symbol(f"u2_{k}".replace("-", "m")) for k in (-2, -1, 0, 1, 2)}
    u1 = sum(c * z**k for k, c in c1.items())
    u2 = sum(c * z**k for k, c in c2.items())
    U = 1 + a * u1 + a**2 * u2

    def ddt(expr):  # d/dt acting on a Laurent polynomial in z = exp(i omega t)
        return sp.expand(sp.I * omega * z * sp.diff(expr, z))

    drag = sp.series(PAPER.drag_expr(U), a, 0, 3).removeO()
    residual = sp.expand((ddt(U) - gamma * (two_V2 - drag)) * z**4)
    sol = {}
    for order, unknowns in ((1, c1), (2, c2)):
        eq = residual.coeff(a, order)
        eqs = [sp.expand(eq.coeff(z, k + 4).subs(sol)) for k in unknowns]
        sol.update(sp.solve(eqs, list(unknowns.values()), dict=True)[0])
    A0 = sp.simplify(sol[c1[1]])
    B = sp.simplify(sol[c2[2]])
    Cval = sp.simplify(sol[c2[0]])
    u1_mean = sp.simplify(sol[c1[0]])
    R_expr = sp.simplify(2 * sp.sqrt(sp.expand(A0 * sp.conjugate(A0))))
    phi_expr = sp.simplify(sp.atan(sp.simplify(sp.im(A0) / sp.re(A0))))

    def real_mode(coef, k):  # coef z^k + conj(coef) z^-k in terms of t
        re, im = sp.simplify(sp.re(coef)), sp.simplify(sp.im(coef))
        return 2 * (re * sp.cos(k * omega * t) - im * sp.sin(k * omega * t))

    first = 1 + R_expr * sp.cos(omega * t + phi_expr)
    return dict(
        A0=A0, B=B, C=Cval, u1_mean=u1_mean, R=R_expr, phi=phi_expr,
        U_first=first,
        U_first_C=first + Cval,
        U_second=1 + Cval + real_mode(A0, 1) + real_mode(B, 2),
        U_first_check=(sp.Integer(0) if is_zero(1 + real_mode(A0, 1) - first)
                       else sp.simplify(1 + real_mode(A0, 1) - first)),
    )


@derivation
def quasi_steady() -> dict:
    r"""Large-:math:`\gamma` expansion :math:`U=U_0+U_1/\gamma`."""
    eps = sp.Symbol("epsilon", positive=True)        # 1/gamma
    U0s, U1s = sp.symbols("U0 U1", positive=True)
    V = sp.cos(2 * sp.pi * t)
    U0 = sp.solve(sp.Eq(PAPER.thrust_expr(V), PAPER.drag_expr(U0s)), U0s)
    U0 = [s for s in U0 if s.is_real is not False][0]
    U0 = sp.simplify(U0)
    # order gamma^0 of  eps dU/dt = 2V^2 - U^(3/2)  with U = U0 + eps U1
    U = U0 + eps * U1s
    balance = sp.series(eps * sp.diff(U0, t) - (PAPER.thrust_expr(V) - PAPER.drag_expr(U)), eps, 0, 2).removeO()
    U1 = sp.solve(sp.expand(balance).coeff(eps, 1), U1s)[0]
    U0_cos = (1 + sp.cos(omega * t)) ** sp.Rational(2, 3)
    return dict(U0=U0, U0_cos4=U0_cos, U1=sp.simplify(U1),
                same_form=is_zero(sp.expand_trig(U0**3 - U0_cos**3)),
                max_U0=sp.Integer(2) ** sp.Rational(2, 3))


@derivation
def composite() -> dict:
    r"""The composite :math:`U=(1+\tfrac32 R\cos(4\pi t+\varphi))^{2/3}` and its two limits."""
    e = expansion()
    theta = omega * t + phi
    Uc = (1 + sp.Rational(3, 2) * R * sp.cos(theta)) ** sp.Rational(2, 3)
    small = sp.series(Uc, R, 0, 2).removeO()
    R_inf = sp.limit(e["R"], gamma, sp.oo)
    phi_inf = sp.limit(e["phi"], gamma, sp.oo)
    large = Uc.subs({R: R_inf, phi: phi_inf})
    return dict(U=Uc, small_R=sp.simplify(small), R_inf=R_inf, phi_inf=phi_inf, large_gamma=large,
                U_gamma=Uc.subs({R: e["R"], phi: e["phi"]}))


@derivation
def kinematics() -> dict:
    r""":math:`X_1`, :math:`X_1^{-1}` and :math:`t_2` to first order in :math:`R` (C kept in :math:`1+C`)."""
    s = sp.Symbol("s", real=True)
    U = 1 + Cc + R * sp.cos(omega * s + phi)
    X = sp.integrate(U, (s, 0, t))
    Xs = lambda arg: X.subs(t, arg)  # noqa: E731
    tau1 = sp.Symbol("tau1")

    def first_order(eq):  # coefficient of R in the Taylor expansion of eq about R = 0
        e0 = eq.subs(R, 0)
        assert sp.cancel(e0) == 0, "leading order must vanish"
        return sp.diff(eq, R).subs(R, 0)

    def linear_root(eq):  # root of an expression linear in tau1
        return sp.cancel(-eq.subs(tau1, 0) / sp.diff(eq, tau1))

    # inverse: X(tau) = x with tau = x/(1+C) + R tau1
    inv1 = linear_root(first_order(Xs(x / (1 + Cc) + R * tau1) - x))
    X_inv = x / (1 + Cc) + R * inv1
    # earlier time: X(t2) = X(t) - d with t2 = t - d/(1+C) + R tau1
    t21 = linear_root(first_order(Xs(t - d / (1 + Cc) + R * tau1) - (X - d)))
    t2 = t - d / (1 + Cc) + R * t21
    return dict(X=X, X_inv=X_inv, t2=t2, t2_first=t21)


@derivation
def dimensional() -> dict:
    r"""Match :math:`M\dot U=\rho C_T c s V^2/2-C_D s\sqrt{\rho\mu c}U^{3/2}/2` to :math:`\gamma(2\tilde V^2-\tilde U^{3/2})`."""
    rho, mu, M, c, s, A, f, CT, CD, Us = sp.symbols("rho mu M c s A f C_T C_D U_star", positive=True)
    thrust = rho * CT * c * s * (sp.pi * A * f) ** 2 / (2 * M)           # coefficient of tilde V^2
    drag = CD * s * sp.sqrt(rho * mu * c) * PAPER.drag_expr(Us) / (2 * M)  # coefficient of tilde U^(3/2)
    # f U* dU~/dt~ = thrust V~^2 - drag U~^(3/2)  ==  f U* gamma (2 V~^2 - U~^(3/2))
    U_star = sp.solve(sp.Eq(thrust, 2 * drag), Us)[0]
    g = sp.simplify((drag / (f * Us)).subs(Us, U_star))
    Re_f = rho * A * f * c / mu
    M_star = M / (rho * c**2 * s)
    Wo = c * sp.sqrt(2 * sp.pi * f * rho / mu)
    symbols = dict(rho=rho, mu=mu, M=M, c=c, s=s, A=A, f=f, C_T=CT, C_D=CD)
    return dict(U_star=sp.simplify(U_star), gamma=g, Re_f=Re_f, M_star=M_star, Wo=Wo, symbols=symbols)


@derivation
def derived() -> dict[str, Derived]:
    e = expansion()
    q = quasi_steady()
    c = composite()
    k = kinematics()
    recs = [
        Derived("R", e["R"], (gamma,), "Amplitude R(gamma) of the first-order speed oscillation"),
        Derived("phi", e["phi"], (gamma,), "Phase phi(gamma) of the first-order speed oscillation"),
        Derived("A0", e["A0"], (gamma,), "Complex amplitude A0 of exp(i omega t) in U1"),
        Derived("B", e["B"], (gamma,), "Complex amplitude B of exp(2 i omega t) in U1"),
        Derived("C", e["C"], (gamma,), "Second-order mean-speed correction C(gamma)"),
        Derived("U_first", e["U_first"].subs({}), (t, gamma), "U1 to first order: 1 + R cos(4 pi t + phi)"),
        Derived("U_first_C", e["U_first_C"], (t, gamma), "First order plus the mean correction C"),
        Derived("U_second", e["U_second"], (t, gamma), "U1 to second order"),
        Derived("U_quasi_steady", q["U0_cos4"], (t,), "Quasi-steady limit (1 + cos 4 pi t)^(2/3)"),
        Derived("U_quasi_steady_1", q["U1"], (t,), "O(1/gamma) quasi-steady correction U_1(t)"),
        Derived("U_composite", c["U_gamma"], (t, gamma), "Composite (1 + 3/2 R cos(4 pi t + phi))^(2/3)"),
        Derived("X1_first", k["X"].subs({R: e["R"], phi: e["phi"], Cc: e["C"]}), (t, gamma),
                "X1(t) to first order in R"),
        Derived("X1_inv_first", k["X_inv"].subs({R: e["R"], phi: e["phi"], Cc: e["C"]}), (x, gamma),
                "X1^{-1}(x) to first order in R"),
        Derived("t2_first", k["t2"].subs({R: e["R"], phi: e["phi"], Cc: e["C"]}), (t, d, gamma),
                "t2(t) = X1^{-1}(X1(t) - d) to first order in R"),
    ]
    return {r.name: r for r in recs}
