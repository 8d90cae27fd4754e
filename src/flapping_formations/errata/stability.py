"""Checks of the stability analysis (section StabilityMainText, appendix AppStability, conclusions)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp

from . import Check
from ..solo import solve_leader
from ..floquet import floquet_map
from ..perturbed import perturbed_follower
from ..strategies import goldilocks_zones
from ..symbolic import chi, d, gamma, t
from ..symbolic import stability as sym

CH = "stability"


def _zero(expr) -> bool:
    return sp.simplify(sp.expand_trig(sp.expand(expr))) == 0


@lru_cache(maxsize=None)
def _floquet_sets():
    """Floquet verdicts at gamma = 0.05, 1, 10 on a (d, chi) grid avoiding the exchange curve."""
    dd = np.linspace(0.02, 0.98, 25)
    cc = np.array([0.2, 0.5, 1.0, 2.0, 5.0])
    out = {}
    for g in (0.05, 1.0, 10.0):
        m = floquet_map(solve_leader(g), dd, cc).max_abs
        out[g] = m
    return dd, cc, out


def checks() -> list[Check]:
    P = sym.printed()
    h = sym.hill()
    lin = sym.linearisation()
    sigma = sym.sigma
    out = []

    # --- first-order (any gamma) problem ------------------------------------------------
    out.append(Check(
        key="stability-first-order", where="appendix AppStability, first-order problem",
        claim=r"$\frac1\gamma\dot U_2^{(1)}=-4\sigma_2e^{-(t-t_2)/\chi}[V_1'(t_2)+V_1(t_2)/\chi]V_1(t)X_2^{(1)}"
              r"(X_1^{-1})'(X_1(t)-d)-\frac32\sqrt{U_1}U_2^{(1)}$",
        verdict="agrees" if lin["agrees_with_lead"] else "differs",
        evidence=f"Differentiating 2B^2 with respect to X_2 with undefined functions V_1, X_1^(-1) gives "
                 f"{sp.sstr(lin['F'])}; (X_1^(-1))'(X_1(t)-d) = 1/U_1(t_2), so this is the printed term.",
        chapter=CH))

    # --- leading-order Hill equation -----------------------------------------------------
    dF = sp.simplify(sp.expand_trig(P["F"] - h["F"]))
    vals = {t: 0.1, d: 0.3, chi: 1.0, sigma: 1}
    out.append(Check(
        key="hill-forcing", where="appendix AppStability, leading order in R",
        claim=r"$\frac1\gamma\dot U_2^{(1)}=-\sigma\frac4\chi e^{-d/\chi}\cos(2\pi t)[2\pi\chi\sin(2\pi(t-d))"
              r"+\cos(2\pi(t-d))]X_2^{(1)}-\frac32U_2^{(1)}$",
        verdict="agrees" if _zero(P["F"] - h["F"]) else "differs",
        corrected=r"\frac1\gamma\dot U_2^{(1)}=-\sigma\frac4\chi e^{-d/\chi}\cos(2\pi t)[\cos(2\pi(t-d))"
                  r"-2\pi\chi\sin(2\pi(t-d))]X_2^{(1)}-\frac32U_2^{(1)}",
        evidence=f"With U_1 = 1, t_2 = t - d, s = t - d + x, d(2B^2)/dx at x = 0 is {sp.sstr(h['F'])}: "
                 f"d/ds of cos(2 pi s) brings -2 pi sin. Printed minus derived at (t, d, chi, sigma) = "
                 f"(0.1, 0.3, 1, 1): {float(dF.subs(vals)):.4f}.", chapter=CH))
    ok0 = _zero(P["p0"] - h["p0"])
    opp0 = _zero(P["p0"] + h["p0"])
    out.append(Check(
        key="hill-p0", where="appendix AppStability, Hill equation",
        claim=r"$p_0=-\sigma\frac{2\gamma e^{-d/\chi}}{\chi}(2\pi\chi\sin2\pi d+\cos2\pi d)$",
        verdict="agrees" if ok0 else "differs",
        corrected=r"p_0=+\sigma\frac{2\gamma e^{-d/\chi}}{\chi}(2\pi\chi\sin2\pi d+\cos2\pi d)",
        evidence=f"Period mean of -gamma F(t) derived in SymPy: {sp.sstr(h['p0'])}; printed + derived = 0: {opp0} "
                 f"(the printed p0 has the opposite sign; note it does not follow from the printed forcing "
                 f"either, whose mean has -2 pi chi sin).", chapter=CH))
    okp = _zero(P["p_osc"] - h["p_osc_form"])
    oppp = _zero(P["p_osc"] + h["p_osc_form"])
    out.append(Check(
        key="hill-p", where="appendix AppStability, Hill equation",
        claim=r"$p(t)=-\sigma\frac{2\gamma e^{-d/\chi}}{\chi}(2\pi\chi\sin(2\pi(d-2t))+\cos(2\pi(2t-d)))$",
        verdict="agrees" if okp else "differs",
        corrected=r"p(t)=\sigma\frac{2\gamma e^{-d/\chi}}{\chi}(\cos(2\pi(2t-d))-2\pi\chi\sin(2\pi(2t-d)))",
        evidence=f"Zero-mean part of -gamma F(t) (mean of p: {h['mean_p_osc']}); printed + derived = 0: {oppp}.",
        chapter=CH))

    # --- the criterion, against Floquet multipliers ------------------------------------------
    dd, cc, F = _floquet_sets()
    D, Cg = np.meshgrid(dd, cc, indexing="ij")
    Sd = sp.lambdify((sigma, d, chi), h["S"])
    Sp = sp.lambdify((sigma, d, chi), P["S"])
    rows = {}
    for g, m in F.items():
        st_in, st_out = m[0] < 1, m[1] < 1
        der_in = Sd(1, D, Cg) > 0                        # derived: stable iff S > 0
        pr_in = ~(Sp(1, D, Cg) < 0)                      # printed: unstable iff S < 0
        rows[g] = dict(derived=float(np.mean(der_in == st_in)), printed=float(np.mean(pr_in == st_in)),
                       exactly_one=float(np.mean(st_in != st_out)))
    small = rows[0.05]
    ev = "; ".join(f"gamma = {g:g}: derived rule matches Floquet at {100 * r['derived']:.0f}% of points, printed "
                   f"rule at {100 * r['printed']:.0f}%" for g, r in rows.items())
    out.append(Check(
        key="criterion-S", where="eq. (signofS_stability)",
        claim=r"unstable when $S(\sigma_2,d,\chi)=-\sigma_2[\cos(2\pi d)+2\pi\chi\sin(2\pi d)]<0$",
        verdict="agrees" if small["printed"] > 0.99 else "differs",
        corrected=r"\text{stable iff }\sigma_2[\cos(2\pi d)+2\pi\chi\sin(2\pi d)]>0"
                  r"\ (\text{the printed inequality selects the unstable sign})",
        evidence=f"Floquet multipliers of the exact linearisation on a 25 x 5 (d, chi) grid: {ev}.",
        chapter=CH, numbers={str(g): r for g, r in rows.items()}))
    out.append(Check(
        key="criterion-conclusions", where="section conclusions",
        claim=r"$-\sigma_2[\cos(2\pi d)+2\pi\chi\sin(2\pi d)]>0$ selects the stable sign",
        verdict="agrees" if small["printed"] > 0.99 else "differs",
        corrected=r"\sigma_2[\cos(2\pi d)+2\pi\chi\sin(2\pi d)]>0",
        evidence=f"Same test as criterion-S: at gamma = 0.05 this inequality picks the Floquet-stable sign at "
                 f"{100 * small['printed']:.0f}% of the grid points, its negation at {100 * small['derived']:.0f}%.",
        chapter=CH))
    cr = sp.simplify(h["chi_crit"] - P["chi_crit"])
    out.append(Check(
        key="chi-crit", where="appendix AppStability and section StabilityMainText",
        claim=r"$\chi_\mathrm{crit}(d)=-\frac{1}{2\pi}\cot(2\pi d)$", verdict="agrees" if cr == 0 else "differs",
        evidence="The zero set of S does not depend on its overall sign; solving S = 0 for chi gives "
                 f"{sp.sstr(h['chi_crit'])}.", chapter=CH))
    out.append(Check(
        key="exactly-one-stable", where="section StabilityMainText",
        claim="only one of the two sign choices is stable for any given $(d,\\chi)$",
        verdict="agrees" if small["exactly_one"] > 0.99 else "differs",
        evidence="Stated for gamma <~ 1 from the small-gamma criterion. Fraction of grid points with exactly one "
                 "Floquet-stable sign: " + ", ".join(
            f"{100 * r['exactly_one']:.0f}% at gamma = {g:g}" for g, r in rows.items())
            + "; at finite gamma the exchange curves of the two signs separate slightly, leaving thin bands near "
              "chi_crit where both signs are unstable (or both stable).",
        chapter=CH))

    # --- appendix statement at d = 0.1..0.9 (chi = 1) -------------------------------------------
    dvals = np.round(np.arange(1, 10) / 10, 10)
    good = True
    notes = []
    for g in (1.0, 10.0):
        L = solve_leader(g)
        mx = floquet_map(L, dvals, [1.0]).max_abs[:, :, 0]
        fl_in, fl_out = mx[0] < 1, mx[1] < 1
        runs = perturbed_follower(L, np.repeat(dvals, 2), 1.0, np.tile([1, -1], 9), 1e-4, 10.0, rtol=1e-8)
        ret = np.array([tr == "returns" for tr in runs.trend]).reshape(9, 2)
        claim_in = dvals < 0.45
        good &= bool(np.all(fl_in == claim_in) and np.all(fl_out == ~claim_in) and np.all(ret[:, 0] == claim_in)
                     and np.all(ret[:, 1] == ~claim_in))
        notes.append(f"gamma = {g:g}: in phase Floquet-stable at d = {dvals[fl_in].tolist()}, out of phase at "
                     f"{dvals[fl_out].tolist()}; nonlinear runs (epsilon = 1e-4, t <= 10, rtol = 1e-8) return to d for "
                     f"in phase at {dvals[ret[:, 0]].tolist()} and out of phase at {dvals[ret[:, 1]].tolist()}")
    out.append(Check(
        key="appendix-d-sweep", where="appendix AppStability, figure numerical_stability",
        claim=r"in phase stable for $d=0.1,\dots,0.4$, out of phase for $d=0.5,\dots,0.9$ ($\chi=1$, $\gamma=1,10$)",
        verdict="agrees" if good else "differs",
        evidence="; ".join(notes) + ". This agrees with the derived sign of S and contradicts the printed inequality.",
        chapter=CH))
    # --- caption of figure 5(a) -------------------------------------------------------------
    blue = Sp(1, D, Cg) > 0                             # caption: S / sigma_2 > 0 is blue = in phase stable
    frac = float(np.mean(blue == (F[0.05][0] < 1)))
    out.append(Check(
        key="fig5a-colours", where="caption of figure StabilityDiagram (a)",
        claim=r"blue where $S/\sigma_2>0$ (in phase stable), red where $S/\sigma_2<0$ (out of phase stable)",
        verdict="agrees" if frac > 0.99 else "differs",
        corrected=r"\text{in phase is stable where }\cos2\pi d+2\pi\chi\sin2\pi d>0\text{, i.e. where the printed }"
                  r"S/\sigma_2<0",
        evidence=f"With the printed S, S/sigma_2 = -[cos 2 pi d + 2 pi chi sin 2 pi d]; its positive region "
                 f"coincides with the Floquet-stable in-phase region at {100 * frac:.0f}% of the grid points at "
                 f"gamma = 0.05 (the colours are right only if S/sigma_2 means the bracket without the minus).",
        chapter=CH))
    # --- perturbation sign ------------------------------------------------------------------
    out.append(Check(
        key="perturbation-sign", where="section StabilityMainText",
        claim=r"$X_2(0)=-d+\epsilon$ described as a follower 'at distance $d+\epsilon$'",
        verdict="notation",
        corrected=r"X_2(0)=-(d+\epsilon)\text{ for a gap }d+\epsilon",
        evidence="X_1(0) = 0, so X_2(0) = -d + epsilon is a gap d - epsilon; since both signs of epsilon are run, "
                 "the figure is unaffected. The book uses gap(0) = d + epsilon.", chapter=CH))
    # --- goldilocks troughs ---------------------------------------------------------------------
    L = solve_leader(0.1)
    dg = np.linspace(0.01, 1.0, 100)
    z = goldilocks_zones(L, dg, 1.0, 2)
    msgs, close = [], True
    for s, window in (("in-phase", (0.0, 0.75)), ("out-of-phase", (0.5, 1.0))):
        sel = (dg > window[0]) & (dg < window[1])
        trough = float(dg[sel][np.argmin(z.amplitude[s][sel])])
        zs = [iv for iv in z.zones[s] if iv[0] >= window[0] - 1e-9 and iv[1] <= window[1] + 0.3]
        if not zs:
            close = False
            continue
        iv = max(zs, key=lambda v: v[1] - v[0])
        dist = trough - iv[1]
        close &= abs(dist) <= 0.1 * (iv[1] - iv[0]) + 0.01
        msgs.append(f"{s}: zone ({iv[0]:.3f}, {iv[1]:.3f}), amplitude trough at d = {trough:.3f} "
                    f"({'beyond' if dist > 0 else 'inside'} the right edge by {abs(dist):.3f})")
    out.append(Check(
        key="goldilocks-troughs", where="section StabilityMainText",
        claim="the troughs of the amplitude curves lie close to the stability boundary, typically at the right "
              "edge of the goldilocks zones",
        verdict="agrees" if close else "differs",
        evidence="J_2, Q_2 at gamma = 0.1, chi = 1 (Floquet stability, amplitude < 1): " + "; ".join(msgs) + ".",
        chapter=CH))
    return out
