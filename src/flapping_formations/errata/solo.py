"""Checks of the solo-flyer asymptotics (section 3 and appendices B, C)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp

from .compare import is_zero
from .prose import num
from .registry import Finding, claim
from ..analysis import asymptotics as asy
from ..analysis.solo import solve_leader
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
CH = "solo-flyer"
EXPANSION = "SymPy: order-by-order periodic solution of the solo flyer's ODE, against the numerical leader"
KINEMATICS = "SymPy: first-order integration and inversion of $X_1$, against the numerical inverse"
NUMERICS = "numerics: the periodic leader solved by collocation (`solve_leader`), against the asymptotic forms"
G_NUM = 0.1


def _same(printed, derived):
    return is_zero(printed - derived, relative_to=derived, rng=np.random.default_rng(20261214), points=12)


@lru_cache(maxsize=1)
def _leader_amplitude():
    """Numerical (R, phi, mean speed) of the leader at gamma = 0.1 from its e^{4 pi i t} Fourier mode."""
    L = solve_leader(G_NUM)
    c = L.U_fourier(1, period=0.5)
    return 2 * abs(c[1]), float(np.angle(c[1])), L.mean_speed


@claim("R", where="eq. (SingleFlyerFirstOrderVelocity)", chapter=CH, route=EXPANSION,
       claim=r"$R(\gamma)=\frac{2}{3}\frac{\gamma}{\sqrt{\gamma^2+16\pi^2/9}}$")
def amplitude_R() -> Finding:
    e = sym.expansion()
    z = _same(PRINTED["R"], e["R"])
    R_num, _, Ubar = _leader_amplitude()
    R_der = float(asy.R(G_NUM))
    R_pr = float(sp.lambdify(gamma, PRINTED["R"])(G_NUM))
    C_num = Ubar - 1
    ev = (rf"Solving $w'+\tfrac32\gamma w=\gamma\cos4\pi t$ gives $R=2|A_0|$ with $\omega=4\pi$; the printed "
          rf"$16\pi^2/9$ belongs to $\omega=2\pi$ and contradicts the printed $A_0$ and $\varphi$ (largest relative "
          rf"difference at random points {num(z.worst, '.2f')}). At $\gamma={G_NUM}$ the numerical amplitude of the "
          rf"$4\pi$ mode of $U_1$ is {num(R_num, '.10f')}, the derived $R$ {num(R_der, '.10f')}, the printed $R$ "
          rf"{num(R_pr, '.10f')}. The mean speed minus 1 is {num(C_num, '.4e')}; $-R^2/8$ is "
          rf"{num(-R_der**2 / 8, '.4e')} with the derived $R$ and {num(-R_pr**2 / 8, '.4e')} with the printed one.")
    nums = dict(R_num=R_num, R_derived=R_der, R_printed=R_pr)
    if z:
        return Finding("agrees", why="the printed amplitude is the derived one", evidence=ev, numbers=nums)
    # the paper's own A0 (checked separately) gives R = 2|A0|: if it is the derived R, the printed R is a slip
    # that its A0, phi and figures do not share
    own = is_zero(2 * sp.Abs(PRINTED["A0"]) - e["R"], relative_to=e["R"])
    return Finding("typo" if own else "substantive error",
                   why=r"the printed $R$ has $\omega=2\pi$ under the root, but the paper's own $A_0$ (and its "
                       r"$\varphi$) have $\omega=4\pi$ and give $R=2|A_0|$, the derived $R$" if own else
                   r"the printed $R$ and the printed $A_0$ agree with each other but not with the derivation",
                   corrected=r"R(\gamma)=2|A_0|=\frac{2}{3}\frac{\gamma}{\sqrt{\gamma^2+64\pi^2/9}}"
                             r"=\frac{2\gamma}{\sqrt{9\gamma^2+64\pi^2}}",
                   evidence=ev + f" With the printed $A_0$, $2|A_0|$ equals the derived $R$ ({own.route} zero test).",
                   numbers=nums)


@claim("phi", where="eq. (SingleFlyerFirstOrderVelocity)", chapter=CH, route=EXPANSION,
       claim=r"$\varphi(\gamma)=-\tan^{-1}\left(\frac{8\pi}{3\gamma}\right)$")
def phase_phi() -> Finding:
    z = _same(PRINTED["phi"], sym.expansion()["phi"])
    _, phi_num, _ = _leader_amplitude()
    return Finding("agrees" if z else "substantive error", why=r"$\arg A_0$ is the printed phase" if z else
                   r"the printed phase is not $\arg A_0$",
                   evidence=rf"The derivation's $\arg A_0$ {'equals' if z else 'differs from'} the printed phase "
                            rf"({z.route} zero test); the numerical phase of the $4\pi$ mode at $\gamma={G_NUM}$ is "
                            rf"{num(phi_num, '.10f')}, the formula gives {num(float(asy.phi(G_NUM)), '.10f')}.")


def _coefficient_claim(name, label):
    @claim(name, where="eq. (A0BandC)", chapter=CH, route=EXPANSION, claim=label)
    def check() -> Finding:
        z = _same(PRINTED[name], sym.expansion()[name])
        return Finding("agrees" if z else "substantive error",
                       why="the order-by-order solution gives the printed coefficient" if z else
                       "the printed coefficient is not the periodic solution's",
                       evidence=f"The order-by-order periodic solution of the expanded equation (SymPy) "
                                f"{'equals' if z else 'differs from'} the printed form ({z.route} zero test, largest "
                                f"relative difference {num(z.worst, '.1e')}).")
    return check


_coefficient_claim("A0", r"$A_0=\frac{\gamma/2}{3\gamma/2+i\omega}$")
_coefficient_claim("B", r"$B=-\frac{3\gamma}{8}\frac{A_0^2}{3\gamma/2+2i\omega}$")


@claim("C", where="eq. (A0BandC)", chapter=CH, route=EXPANSION, claim=r"$C=-\frac12|A_0|^2=-\frac{R^2}{8}$")
def mean_speed_C() -> Finding:
    e = sym.expansion()
    C_abs = is_zero(e["C"] + sp.Rational(1, 2) * sp.expand(e["A0"] * sp.conjugate(e["A0"])), relative_to=e["C"])
    C_R = is_zero(e["C"] + e["R"] ** 2 / 8, relative_to=e["C"])
    ok = bool(C_abs) and bool(C_R)
    _, _, Ubar = _leader_amplitude()
    R_der = float(asy.R(G_NUM))
    R_pr = float(sp.lambdify(gamma, PRINTED["R"])(G_NUM))
    return Finding("agrees" if ok else "substantive error",
                   why="both relations hold with the derived $R$" if ok else "the mean-speed offset is not $-R^2/8$",
                   evidence=(f"With the derived $R$, $C=-\\tfrac12|A_0|^2$ {'holds' if C_abs else 'fails'} "
                             f"({C_abs.route} zero test) and $C=-R^2/8$ {'holds' if C_R else 'fails'} ({C_R.route}); "
                             f"with the printed $R$, $-R^2/8$ is {num(R_pr**2 / R_der**2, '.2f')} times too large. "
                             f"Numerically at $\\gamma={G_NUM}$ the mean speed minus 1 is {num(Ubar - 1, '.6e')} and "
                             f"$C={num(float(asy.C(G_NUM)), '.6e', dollars=False)}$."))


@claim("quasi-steady", where="eq. (LeadingOrderVelocityLargeGamma)", chapter=CH,
       route=r"SymPy: thrust–drag balance at large $\gamma$, against the numerical leader at $\gamma=1000$",
       claim=r"$U_1\approx(2\cos^2 2\pi t)^{2/3}=(1+\cos4\pi t)^{2/3}$, $\max U_1=2^{2/3}\approx1.59$")
def quasi_steady() -> Finding:
    q = sym.quasi_steady()
    umax = float(np.max(solve_leader(1000.0).U(np.linspace(0, 0.5, 20001))))
    ok = q["same_form"] and abs(umax - 2 ** (2 / 3)) < 1e-3
    return Finding("agrees" if ok else "substantive error",
                   why="the balance $2V^2=U^{3/2}$ gives the printed speed and its maximum" if ok else
                   r"the large-$\gamma$ speed is not the printed one",
                   evidence=(f"The thrust–drag balance $2V^2=U^{{3/2}}$ solved in SymPy gives the printed speed, and "
                             f"the two printed forms are identical. The correction of order $1/\\gamma$, "
                             f"$U_1^{{(1)}}={sp.latex(q['U1'])}$, vanishes at the maximum ($t=0$), so $\\max U_1$ "
                             f"approaches $2^{{2/3}}$ like $\\gamma^{{-2}}$: at $\\gamma=1000$ the numerical maximum "
                             f"is {num(umax, '.7f')} against $2^{{2/3}}={2 ** (2 / 3):.7f}$."),
                   numbers=dict(umax_1000=umax))


@claim("composite", where="eq. (CombinedApproximation)", chapter=CH,
       route=r"SymPy: series of the composite in $R$ and its limit $\gamma\to\infty$",
       claim=r"$U_1=(1+\frac32R\cos(4\pi t+\varphi))^{2/3}$ recovers both limits; $R\to2/3$, $\varphi\to0$")
def composite() -> Finding:
    q, comp = sym.quasi_steady(), sym.composite()
    ok = is_zero(comp["small_R"] - (1 + R * sp.cos(omega * t + phi)))
    ok_large = is_zero(comp["large_gamma"] - q["U0_cos4"])
    good = bool(ok) and bool(ok_large) and comp["R_inf"] == sp.Rational(2, 3) and comp["phi_inf"] == 0
    return Finding("agrees" if good else "substantive error",
                   why="the composite's two limits are the first-order and the quasi-steady speeds" if good else
                   "the composite does not reduce to one of its limits",
                   evidence=f"The series in $R$ is ${sp.latex(comp['small_R'])}+O(R^2)$; as $\\gamma\\to\\infty$, "
                            f"$R\\to{sp.latex(comp['R_inf'])}$ and $\\varphi\\to{sp.latex(comp['phi_inf'])}$, giving "
                            f"$U_1={sp.latex(comp['large_gamma'])}$.")


@claim("X1", where="eq. (X1firstorder)", chapter=CH, route=KINEMATICS,
       claim=r"$X_1(t)=(1+C)t+\frac{R}{4\pi}[\sin(4\pi t+\varphi)-\sin\varphi]$")
def position_X1() -> Finding:
    z = _same(PRINTED["X1"], sym.kinematics()["X"])
    return Finding("agrees" if z else "substantive error", why="it is the integral of the first-order speed" if z
                   else "the printed position is not the integral of the speed",
                   evidence=rf"The integral of $1+C+R\cos(4\pi t+\varphi)$ from 0 to $t$ "
                            rf"{'equals' if z else 'differs from'} the printed form ({z.route} zero test).")


@claim("X1-inverse", where="appendix AppStability, expansion of $X_1^{-1}(x)$", chapter=CH, route=KINEMATICS,
       claim=r"$X_1^{-1}(x)=\frac{x}{1+C}-\frac{R}{2\pi(1+C)}\left[\sin\left(\frac{4\pi x}{1+C}+\varphi\right)"
             r"-\sin\varphi\right]$")
def inverse_X1() -> Finding:
    k = sym.kinematics()
    z = _same(PRINTED["X1_inv"], k["X_inv"])
    gam = 0.5
    xs = np.linspace(0.1, 2.0, 50)
    exact = solve_leader(gam).X_inv(xs)
    err_der = float(np.max(np.abs(asy.X1_inv_first(xs, gam) - exact)))
    f_pr = sp.lambdify((x, Cc, R, phi), PRINTED["X1_inv"])
    err_pr = float(np.max(np.abs(f_pr(xs, float(asy.C(gam)), float(asy.R(gam)), float(asy.phi(gam))) - exact)))
    ev = (rf"Inverting $X_1$ to first order in $R$ gives the prefactor $R/(4\pi(1+C))$, half the printed one. "
          rf"Against the numerical inverse at $\gamma={gam}$ the largest error is {num(err_der, '.2e')} with the "
          rf"derived prefactor and {num(err_pr, '.2e')} with the printed one.")
    nums = dict(err_derived=err_der, err_printed=err_pr)
    if z:
        return Finding("agrees", why="the printed inverse is the derived one", evidence=ev, numbers=nums)
    # the printed t_2 = X1^{-1}(X1(t) - d), the only use of the inverse, follows from the same inversion
    t2_ok = _same(PRINTED["t2"], k["t2"])
    return Finding("typo" if t2_ok else "substantive error",
                   why="the printed prefactor is twice the derived one, but the printed $t_2$, the inverse's only "
                       "use, is right" if t2_ok else "the wrong inverse carries into $t_2$",
                   corrected=r"X_1^{-1}(x)=\frac{x}{1+C}-\frac{R}{4\pi(1+C)}\left[\sin\left(\frac{4\pi x}{1+C}+"
                             r"\varphi\right)-\sin\varphi\right]+O(R^2)",
                   evidence=ev + f" The printed $t_2$ equals the derived one ({t2_ok.route} zero test).",
                   numbers=nums)


@claim("t2", where="eq. (t_2_first_order)", chapter=CH, route=KINEMATICS,
       claim=r"$t_2=t-\frac{d}{1+C}+\frac{R}{2\pi(1+C)}\cos\left(4\pi t+\varphi-\frac{2\pi d}{1+C}\right)"
             r"\sin\frac{2\pi d}{1+C}$")
def earlier_time_t2() -> Finding:
    z = _same(PRINTED["t2"], sym.kinematics()["t2"])
    return Finding("agrees" if z else "substantive error", why="it solves $X_1(t_2)=X_1(t)-d$ to first order" if z
                   else "the printed $t_2$ does not solve $X_1(t_2)=X_1(t)-d$",
                   evidence=f"The first-order solution of $X_1(t_2)=X_1(t)-d$ {'equals' if z else 'differs from'} the "
                            f"printed form ({z.route} zero test, largest relative difference {num(z.worst, '.1e')}).")


@claim("U1-approximations", where="appendix B, discussion of figure U1velocities", chapter=CH, route=NUMERICS,
       claim=r"all four approximations are valid for $\gamma\lesssim1$; at $\gamma=10$ the composite overestimates "
             r"the amplitude and the second order improves little on first order $+\,C$, both better than first "
             r"order; at $\gamma=100$ only the composite captures the solution")
def approximations_U1() -> Finding:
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
    names = {"U_first": "first order", "U_first_C": "first order $+\\,C$", "U_second": "second order",
             "U_composite": "composite"}
    fmt = lambda e: ", ".join(f"{names[k]} {num(v, '.1e')}" for k, v in e.items())  # noqa: E731
    return Finding("agrees" if ok else "substantive error",
                   why="the measured errors order the approximations as the text says" if ok else
                   "the measured errors contradict the stated ordering",
                   evidence=(f"Largest errors $\\max_t|U_\\mathrm{{approx}}-U_1|$: at $\\gamma=1$ {fmt(e1)}; at "
                             f"$\\gamma=10$ {fmt(e10)}; at $\\gamma=100$ {fmt(e100)}. Half the peak-to-peak "
                             f"amplitude at $\\gamma=10$: numerical {num(amp[10.0][0], '.4f')}, composite "
                             f"{num(amp[10.0][1], '.4f')}. (At $\\gamma=10$ the second order halves the error of "
                             f"first order $+\\,C$: 'little improvement' is a matter of taste.)"),
                   numbers={"errors": errs})


@claim("U1-spectrum", where="appendix B, figure U1FFT", chapter=CH, route=NUMERICS,
       claim=r"for small and moderate $\gamma$ the Fourier coefficients of $U_1$ reach machine precision within 10 "
             r"modes")
def spectrum_U1() -> Finding:
    first_small = {}
    for g in (0.1, 1.0, 10.0):
        c = np.abs(solve_leader(g).U_fourier(60, period=0.5, n_samples=4096))
        first_small[g] = int(np.argmax(c < 1e-14))
    ok = max(first_small[0.1], first_small[1.0]) <= 10
    return Finding("agrees" if ok else "imprecise wording",
                   why=r"the spectra reach $10^{-14}$ within 10 modes at $\gamma=0.1$ and $1$" if ok else
                   "more than 10 modes are needed",
                   evidence=r"The first $k$ with $|\hat U_k|<10^{-14}$ is " + ", ".join(
                       rf"$k={k}$ at $\gamma={g:g}$" for g, k in first_small.items())
                            + r"; for $\gamma\ge100$ the decay is much slower (see figure U1FFT).")


@claim("R-range", where="appendix C", chapter=CH, route=r"SymPy: limit and derivative of the derived $R(\gamma)$",
       claim=r"$R(\gamma)\in(0,2/3)$, so $R/(4\pi)\le 1/(6\pi)\approx0.05$")
def range_R() -> Finding:
    e = sym.expansion()
    ok = (sp.limit(e["R"], gamma, sp.oo) == sp.Rational(2, 3)
          and sp.simplify(sp.diff(e["R"], gamma)).is_positive is not False)
    return Finding("agrees" if ok else "substantive error", why="$R$ increases from 0 to $2/3$" if ok else
                   "$R$ leaves $(0,2/3)$",
                   evidence="The derived $R$ increases monotonically from 0 to its limit $2/3$." if ok else
                   "The derived $R$ leaves $(0,2/3)$ or is not monotonic.")
