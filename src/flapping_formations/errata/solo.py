"""Checks of the solo-flyer asymptotics (section 3 and appendices B, C)."""

from __future__ import annotations

import numpy as np
import sympy as sp

from . import Check
from .. import asymptotics as asy
from ..solo import solve_leader
from ..symbolic import Cc, R, d, gamma, omega, phi, t, x
from ..symbolic import solo as sym

# Printed forms (transcribed claims; used only here, to be checked).
PRINTED = {
    "R": sp.Rational(2, 3) * gamma / sp.sqrt(gamma**2 + 16 * sp.pi**2 / 9),
    "phi": -sp.atan(8 * sp.pi / (3 * gamma)),
    "A0": (gamma / 2) / (3 * gamma / 2 + sp.I * omega),
    "B": -sp.Rational(3, 8) * gamma * ((gamma / 2) / (3 * gamma / 2 + sp.I * omega)) ** 2
         / (3 * gamma / 2 + 2 * sp.I * omega),
    "X1": (1 + Cc) * t + R / (4 * sp.pi) * (sp.sin(4 * sp.pi * t + phi) - sp.sin(phi)),
    "X1_inv": x / (1 + Cc) - R / (2 * sp.pi * (1 + Cc)) * (sp.sin(4 * sp.pi * x / (1 + Cc) + phi) - sp.sin(phi)),
    "t2": t - d / (1 + Cc) + R / (2 * sp.pi * (1 + Cc)) * sp.cos(4 * sp.pi * t + phi - 2 * sp.pi * d / (1 + Cc))
          * sp.sin(2 * sp.pi * d / (1 + Cc)),
}


def _same(a, b, symbols, rng, n=12) -> tuple[bool, float]:
    """Equality of two expressions: symbolic when cheap, else at seeded random points.

    Returns (equal, largest relative difference at the random points).
    """
    diff = a - b
    if diff.has(sp.sin, sp.cos, sp.tan):
        if sp.cancel(sp.expand_trig(sp.expand(diff))) == 0:
            return True, 0.0
    elif sp.simplify(diff) == 0:
        return True, 0.0
    f = sp.lambdify(symbols, diff, "numpy")
    g = sp.lambdify(symbols, b, "numpy")
    worst = 0.0
    for _ in range(n):
        vals = [rng.uniform(0.05, 2.0) for _ in symbols]
        worst = max(worst, abs(complex(f(*vals))) / max(abs(complex(g(*vals))), 1e-300))
    return worst < 1e-12, worst


def _leader_amplitude(gamma_value):
    """Numerical (R, phi, mean speed) of the leader from its e^{4 pi i t} Fourier mode."""
    L = solve_leader(gamma_value)
    c = L.U_fourier(1, period=0.5)
    return 2 * abs(c[1]), float(np.angle(c[1])), L.mean_speed


def checks() -> list[Check]:
    rng = np.random.default_rng(20261214)
    e = sym.expansion()
    k = sym.kinematics()
    q = sym.quasi_steady()
    comp = sym.composite()
    out = []

    # --- R(gamma) -------------------------------------------------------------------
    same, worst = _same(e["R"], PRINTED["R"], (gamma,), rng)
    g_num = 0.1
    R_num, phi_num, Ubar = _leader_amplitude(g_num)
    R_der = float(asy.R(g_num))
    R_pr = float(sp.lambdify(gamma, PRINTED["R"])(g_num))
    C_num = Ubar - 1
    out.append(Check(
        key="R", where="eq. (SingleFlyerFirstOrderVelocity)",
        claim=r"$R(\gamma)=\frac{2}{3}\frac{\gamma}{\sqrt{\gamma^2+16\pi^2/9}}$",
        verdict="agrees" if same else "differs",
        corrected=r"R(\gamma)=2|A_0|=\frac{2}{3}\frac{\gamma}{\sqrt{\gamma^2+64\pi^2/9}}"
                  r"=\frac{2\gamma}{\sqrt{9\gamma^2+64\pi^2}}",
        evidence=(f"Solving w' + (3 gamma/2) w = gamma cos(4 pi t) gives R = 2|A0| with omega = 4 pi; the printed "
                  f"16 pi^2/9 corresponds to omega = 2 pi and contradicts the printed A0 and phi (largest relative "
                  f"difference at random points {worst:.2f}). At gamma = {g_num}: numerical amplitude of the "
                  f"4 pi mode of U1 = {R_num:.10f}, derived R = {R_der:.10f}, printed R = {R_pr:.10f}. "
                  f"Mean speed - 1 = {C_num:.4e}; -R^2/8 with the derived R = {-R_der**2 / 8:.4e}, with the "
                  f"printed R = {-R_pr**2 / 8:.4e}."),
        chapter="solo-flyer", numbers=dict(R_num=R_num, R_derived=R_der, R_printed=R_pr)))

    # --- phi, A0, B, C ----------------------------------------------------------------
    same, worst = _same(e["phi"], PRINTED["phi"], (gamma,), rng)
    out.append(Check(
        key="phi", where="eq. (SingleFlyerFirstOrderVelocity)",
        claim=r"$\varphi(\gamma)=-\tan^{-1}\left(\frac{8\pi}{3\gamma}\right)$",
        verdict="agrees" if same else "differs",
        evidence=f"arg(A0) from the derivation; numerical phase of the 4 pi mode at gamma = {g_num}: "
                 f"{phi_num:.10f}, formula {float(asy.phi(g_num)):.10f}.",
        chapter="solo-flyer"))
    for name, label in (("A0", r"$A_0=\frac{\gamma/2}{3\gamma/2+i\omega}$"),
                        ("B", r"$B=-\frac{3\gamma}{8}\frac{A_0^2}{3\gamma/2+2i\omega}$")):
        same, worst = _same(e[name], PRINTED[name], (gamma,), rng)
        out.append(Check(key=name, where="eq. (A0BandC)", claim=label,
                         verdict="agrees" if same else "differs",
                         evidence="Order-by-order periodic solution of the expanded ODE in SymPy; "
                                  f"difference with the printed form simplifies to 0: {same}.",
                         chapter="solo-flyer"))
    C_abs = sp.simplify(e["C"] + sp.Rational(1, 2) * sp.expand(e["A0"] * sp.conjugate(e["A0"])))
    C_R = sp.simplify(e["C"] + e["R"] ** 2 / 8)
    out.append(Check(
        key="C", where="eq. (A0BandC)", claim=r"$C=-\frac12|A_0|^2=-\frac{R^2}{8}$",
        verdict="agrees" if C_abs == 0 and C_R == 0 else "differs",
        evidence=(f"Both relations hold with the derived R (C + |A0|^2/2 = {C_abs}, C + R^2/8 = {C_R}); "
                  f"with the printed R, -R^2/8 is {R_pr**2 / R_der**2:.2f} times too large. Numerically at "
                  f"gamma = {g_num}: mean speed - 1 = {C_num:.6e}, C = {float(asy.C(g_num)):.6e}."),
        chapter="solo-flyer"))

    # --- large gamma ------------------------------------------------------------------
    Lbig = solve_leader(1000.0)
    umax = float(np.max(Lbig.U(np.linspace(0, 0.5, 20001))))
    out.append(Check(
        key="quasi-steady", where="eq. (LeadingOrderVelocityLargeGamma)",
        claim=r"$U_1\approx(2\cos^2 2\pi t)^{2/3}=(1+\cos4\pi t)^{2/3}$, $\max U_1=2^{2/3}\approx1.59$",
        verdict="agrees" if q["same_form"] else "differs",
        evidence=(f"Thrust-drag balance 2V^2 = U^(3/2) solved in SymPy; the two printed forms are identical. "
                  f"The O(1/gamma) correction U_1 = {sp.sstr(q['U1'])} vanishes at the maximum (t = 0), so "
                  f"max U1 approaches 2^(2/3) like gamma^-2: at gamma = 1000 the numerical maximum is "
                  f"{umax:.7f} against 2^(2/3) = {2 ** (2 / 3):.7f}."),
        chapter="solo-flyer", numbers=dict(umax_1000=umax)))
    ok = sp.simplify(comp["small_R"] - e["U_first"].subs({e["R"]: R, e["phi"]: phi})) == 0 or \
        sp.simplify(comp["small_R"] - (1 + R * sp.cos(omega * t + phi))) == 0
    ok_large = sp.simplify(comp["large_gamma"] - q["U0_cos4"]) == 0
    out.append(Check(
        key="composite", where="eq. (CombinedApproximation)",
        claim=r"$U_1=(1+\frac32R\cos(4\pi t+\varphi))^{2/3}$ recovers both limits; $R\to2/3$, $\varphi\to0$",
        verdict="agrees" if ok and ok_large and comp["R_inf"] == sp.Rational(2, 3) and comp["phi_inf"] == 0
        else "differs",
        evidence=f"Series in R: {sp.sstr(comp['small_R'])} + O(R^2); limits gamma -> oo: R -> {comp['R_inf']}, "
                 f"phi -> {comp['phi_inf']}, giving {sp.sstr(comp['large_gamma'])}.",
        chapter="solo-flyer"))

    # --- kinematics -------------------------------------------------------------------
    same, worst = _same(k["X"], PRINTED["X1"], (t, Cc, R, phi), rng)
    out.append(Check(key="X1", where="eq. (X1firstorder)",
                     claim=r"$X_1(t)=(1+C)t+\frac{R}{4\pi}[\sin(4\pi t+\varphi)-\sin\varphi]$",
                     verdict="agrees" if same else "differs",
                     evidence="Integral of 1 + C + R cos(4 pi t + phi) from 0 to t.", chapter="solo-flyer"))
    same, worst = _same(k["X_inv"], PRINTED["X1_inv"], (x, Cc, R, phi), rng)
    gam = 0.5
    xs = np.linspace(0.1, 2.0, 50)
    L = solve_leader(gam)
    exact = L.X_inv(xs)
    err_der = float(np.max(np.abs(asy.X1_inv_first(xs, gam) - exact)))
    f_pr = sp.lambdify((x, Cc, R, phi), PRINTED["X1_inv"])
    err_pr = float(np.max(np.abs(f_pr(xs, float(asy.C(gam)), float(asy.R(gam)), float(asy.phi(gam))) - exact)))
    out.append(Check(
        key="X1-inverse", where="appendix E (stability), expansion of X_1^{-1}(x)",
        claim=r"$X_1^{-1}(x)=\frac{x}{1+C}-\frac{R}{2\pi(1+C)}\left[\sin\left(\frac{4\pi x}{1+C}+\varphi\right)"
              r"-\sin\varphi\right]$",
        verdict="agrees" if same else "differs",
        corrected=r"X_1^{-1}(x)=\frac{x}{1+C}-\frac{R}{4\pi(1+C)}\left[\sin\left(\frac{4\pi x}{1+C}+\varphi\right)"
                  r"-\sin\varphi\right]+O(R^2)",
        evidence=(f"Inverting X1 to first order in R gives the prefactor R/(4 pi (1+C)), half the printed one "
                  f"(the printed t_2 expansion, which follows from the same inversion, is correct). Against the "
                  f"numerical inverse at gamma = {gam}: max error {err_der:.2e} with the derived prefactor, "
                  f"{err_pr:.2e} with the printed one."),
        chapter="solo-flyer", numbers=dict(err_derived=err_der, err_printed=err_pr)))
    same, worst = _same(k["t2"], PRINTED["t2"], (t, d, Cc, R, phi), rng)
    out.append(Check(
        key="t2", where="eq. (t_2_first_order)",
        claim=r"$t_2=t-\frac{d}{1+C}+\frac{R}{2\pi(1+C)}\cos\left(4\pi t+\varphi-\frac{2\pi d}{1+C}\right)"
              r"\sin\frac{2\pi d}{1+C}$",
        verdict="agrees" if same else "differs",
        evidence=f"First-order solution of X1(t2) = X1(t) - d; equal to the printed form at seeded random points "
                 f"(largest relative difference {worst:.1e}).",
        chapter="solo-flyer"))
    # --- appendix B: quality of the four approximations (figure U1velocities) ------------
    tt = np.linspace(0, 1, 4001)
    errs, amp = {}, {}
    for g in (1.0, 10.0, 100.0):
        U = solve_leader(g).U(tt)
        errs[g] = {n: float(np.max(np.abs(getattr(asy, n)(tt, g) - U)))
                   for n in ("U_first", "U_first_C", "U_second", "U_composite")}
        amp[g] = ((U.max() - U.min()) / 2, float(np.ptp(asy.U_composite(tt, g)) / 2))
    e1, e10, e100 = errs[1.0], errs[10.0], errs[100.0]
    ok = (max(e1.values()) < 2e-3 and amp[10.0][1] > amp[10.0][0]
          and max(e10["U_first_C"], e10["U_second"]) < e10["U_first"]
          and e100["U_composite"] < min(e100["U_first"], e100["U_first_C"], e100["U_second"]))
    fmt = lambda e: ", ".join(f"{k[2:]} {v:.1e}" for k, v in e.items())  # noqa: E731
    out.append(Check(
        key="U1-approximations", where="appendix B, discussion of figure U1velocities",
        claim="all four approximations are valid for gamma <~ 1; at gamma = 10 the composite overestimates the "
              "amplitude and the second order improves little on first order + C, both better than first order; "
              "at gamma = 100 only the composite captures the solution",
        verdict="agrees" if ok else "differs",
        evidence=(f"Largest errors max_t|U_approx - U1|: gamma = 1: {fmt(e1)}; gamma = 10: {fmt(e10)}; gamma = 100: "
                  f"{fmt(e100)}. Half peak-to-peak amplitude at gamma = 10: numerical {amp[10.0][0]:.4f}, composite "
                  f"{amp[10.0][1]:.4f}. (At gamma = 10 the second order halves the error of first order + C: "
                  f"'little improvement' is a matter of taste.)"),
        chapter="solo-flyer", numbers={"errors": errs}))
    first_small = {}
    for g in (0.1, 1.0, 10.0):
        c = np.abs(solve_leader(g).U_fourier(60, period=0.5, n_samples=4096))
        first_small[g] = int(np.argmax(c < 1e-14))
    out.append(Check(
        key="U1-spectrum", where="appendix B, figure U1FFT",
        claim="for small and moderate gamma the Fourier coefficients of U1 reach machine precision within 10 modes",
        verdict="agrees" if max(first_small[0.1], first_small[1.0]) <= 10 else "differs",
        evidence="First k with |U_k| < 1e-14: " + ", ".join(f"gamma = {g:g}: k = {k}" for g, k in first_small.items())
                 + "; for gamma >= 100 the decay is much slower (see figure U1FFT).",
        chapter="solo-flyer"))
    out.append(Check(
        key="R-range", where="appendix C",
        claim=r"$R(\gamma)\in(0,2/3)$, so $R/(4\pi)\le 1/(6\pi)\approx0.05$",
        verdict="agrees" if sp.limit(e["R"], gamma, sp.oo) == sp.Rational(2, 3)
        and sp.simplify(sp.diff(e["R"], gamma)).is_positive is not False else "differs",
        evidence="The derived R increases monotonically from 0 to its limit 2/3.", chapter="solo-flyer"))
    return out
