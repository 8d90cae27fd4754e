r"""Checks of the separation-preserving flapping (sections 4.1-4.2, appendices F and G, section 5).

Each printed formula is compared with the SymPy derivation of
:mod:`flapping_formations.symbolic.separation` (symbolically where cheap, otherwise at seeded
random points) and, where it is a statement about numbers, with the periodic-orbit numerics of
:mod:`flapping_formations.separation`.  Verdicts are computed from these comparisons.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp

from . import Check
from ..flapping import Flapping
from ..separation import compare_strategies, convergence_in_n, limit_fourier_sweep, separation_flapping
from ..solo import solve_leader
from ..symbolic import Cc, chi, d, n, phi, t
from ..symbolic import separation as sym

dt, k, j = sym.dt, sym.k, sym.j
_L = 1 / chi + 2 * sp.pi * sp.I

# Printed forms (transcribed claims; used only here, to be checked).  The paper writes d~ for
# d/(1+C); a plain d where the paper prints d is kept as the symbol d.
PRINTED = {
    "J_n": (1 - sp.exp(-dt * n * _L)) / (1 - sp.exp(-dt * _L)),
    "abs_J_n_sq": sp.exp(-d * (n - 1) / chi) * (sp.cos(2 * sp.pi * dt * n) - sp.cosh(dt * n / chi))
                  / (sp.cos(2 * sp.pi * dt) - sp.cosh(dt / chi)),
    "V0_n_chi_inf": sp.cos(sp.pi * (2 * t - dt * n + dt)) * sp.sin(sp.pi * dt * n) / sp.sin(sp.pi * dt),
    "J_inf": 1 / (1 - sp.exp(-dt * _L)),
    "abs_J_inf_sq": sp.Rational(1, 2) * sp.exp(dt / chi) / (sp.cosh(dt / chi) - sp.cos(2 * sp.pi * dt)),
    "Q_n": (-1) ** (n + 1) * (1 + (-1) ** (n + 1) * sp.exp(-dt * n * _L)) / (1 + sp.exp(-dt * _L)),
    "V0_n_out_chi_inf": (-1) ** n * sp.cos(sp.pi * (2 * t - n / 2 - dt * (n - 1) - sp.Rational(1, 2)))
                        * sp.sin(sp.pi * n * (d + sp.Rational(1, 2))) / sp.cos(sp.pi * dt),
    "Q_inf": 1 / (1 + sp.exp(-dt * _L)),
    "abs_Q_inf_sq": sp.Rational(1, 2) * sp.exp(dt / chi) / (sp.cosh(dt / chi) + sp.cos(2 * sp.pi * dt)),
    # eq. (CkCoefficientsVn): derived there with t2 = t - d and weight e^{-jd/chi}
    "transfer_factor": (1 - sp.exp(-d * n * (1 / chi + 2 * sp.pi * sp.I * k)))
                       / (1 - sp.exp(-d * (1 / chi + 2 * sp.pi * sp.I * k))),
    # appendix G, chi -> oo, in phase: summand of V_n^(1) over j = 0..n-1
    "V1_summand_chi_inf": -1 / (2 * sp.pi * (1 + Cc)) * sp.sin(2 * sp.pi * j * dt)
                          * sp.cos(4 * sp.pi * t + phi - 2 * sp.pi * j * dt) * sp.sin(2 * sp.pi * (t - j * dt)),
}

_CH_IN, _CH_OUT, _CH_H, _CH_L = "in-phase", "out-of-phase", "harmonics", "leader-harmonics"


def _sample(rng, syms):
    """Seeded random values avoiding the poles (integer and half-integer d~)."""
    vals = {}
    for s in syms:
        if s in (n,):
            vals[s] = int(rng.integers(1, 25))
        elif s == k:
            vals[s] = int(rng.choice([-3, -2, -1, 1, 2, 3, 4]))
        elif s == chi:
            vals[s] = rng.uniform(0.2, 5.0)
        elif s == Cc:
            vals[s] = rng.uniform(-0.05, 0.0)
        elif s in (dt, d):
            x = rng.uniform(0.05, 1.95)
            while min(abs(x - np.round(2 * x) / 2), 1) < 0.02:
                x = rng.uniform(0.05, 1.95)
            vals[s] = x
        else:
            vals[s] = rng.uniform(-1.5, 1.5)
    return vals


def _max_rel_diff(a, b, rng, n_points=16, extra=None) -> float:
    """Largest relative difference of a and b at seeded random points (extra: substitutions first)."""
    a = a.subs(extra or {})
    b = b.subs(extra or {})
    syms = sorted(a.free_symbols | b.free_symbols, key=str)
    fa, fb = sp.lambdify(syms, a, "numpy"), sp.lambdify(syms, b, "numpy")
    worst = 0.0
    for _ in range(n_points):
        v = _sample(rng, syms)
        args = [v[s] for s in syms]
        va, vb = complex(fa(*args)), complex(fb(*args))
        worst = max(worst, abs(va - vb) / max(abs(vb), 1e-300))
    return worst


def _symbolic_zero(expr) -> bool:
    """Cheap symbolic test (no general simplify): expand exponentials and cancel."""
    e = sp.expand(sp.expand(expr.rewrite(sp.exp)), power_exp=True)
    return sp.cancel(e) == 0


def _verdict(printed, derived, rng, *, notation_subs=None, symbolic=True):
    """('agrees' | 'notation' | 'differs', worst relative difference as printed, after the d -> d~ reading)."""
    sym_ok = symbolic and _symbolic_zero(printed - derived)
    worst = 0.0 if sym_ok else _max_rel_diff(printed, derived, rng)
    if worst < 1e-10:
        return "agrees", worst, worst
    if notation_subs is not None:
        w2 = _max_rel_diff(printed, derived, rng, extra=notation_subs)
        if w2 < 1e-10:
            return "notation", worst, w2
        return "differs", worst, w2
    return "differs", worst, worst


@lru_cache(maxsize=8)
def _leader(gamma, flapping=None):
    return solve_leader(gamma, None if flapping is None else Flapping.two_frequency())


def _fit(x, y):
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def checks() -> list[Check]:  # noqa: C901  (one block per printed claim)
    rng = np.random.default_rng(20261214)
    lo = sym.leading_order()
    fo = sym.first_order()
    out = []
    to_dt = {d: dt}

    # --- J_n, |J_n|^2 ---------------------------------------------------------------------
    v, w, _ = _verdict(PRINTED["J_n"], lo["J_n"], rng)
    out.append(Check(
        key="J_n", where="eq. (analyticVns)",
        claim=r"$J_n=\frac{1-e^{-\tilde d n(1/\chi+2\pi i)}}{1-e^{-\tilde d(1/\chi+2\pi i)}}$",
        verdict=v, evidence="Geometric sum of the leading-order recursion in SymPy; the difference with the "
                            f"printed form cancels symbolically (largest relative difference {w:.1e}).",
        chapter=_CH_IN))
    g0, d0 = 1.0, 0.6
    L = _leader(g0)
    ns = np.arange(2, 21)
    C0 = float(sym.numeric("C")(g0))
    amp2 = np.array([4 * abs(limit_fourier_sweep(L, [d0], 1.0, "in-phase", 1, n=int(m))[0, 1]) ** 2 for m in ns])
    fJ = sym.numeric("abs_J_n_sq")
    fP = sp.lambdify((d, dt, chi, n), PRINTED["abs_J_n_sq"])
    e_der = float(np.max(np.abs(amp2 - fJ(d0 / (1 + C0), 1.0, ns))))
    e_pr = float(np.max(np.abs(amp2 - fP(d0, d0 / (1 + C0), 1.0, ns))))
    v, w, w2 = _verdict(PRINTED["abs_J_n_sq"], lo["abs_J_n_sq"], rng, notation_subs=to_dt, symbolic=False)
    out.append(Check(
        key="abs_J_n_sq", where="eq. (analyticVns)",
        claim=r"$|J_n|^2=e^{-d(n-1)/\chi}\frac{\cos(2\pi\tilde dn)-\cosh(\tilde dn/\chi)}"
              r"{\cos(2\pi\tilde d)-\cosh(\tilde d/\chi)}$",
        verdict=v,
        corrected=r"|J_n|^2=e^{-\tilde d(n-1)/\chi}\frac{\cosh(\tilde dn/\chi)-\cos(2\pi\tilde dn)}"
                  r"{\cosh(\tilde d/\chi)-\cos(2\pi\tilde d)}",
        evidence=(f"|1-e^{{-a-i theta}}|^2 = 2e^{{-a}}(cosh a - cos theta) gives the prefactor e^{{-d~(n-1)/chi}}; "
                  f"the printed d there differs from the derived form when d and d~ are independent (relative "
                  f"difference up to {w:.2g} at random points) and agrees exactly (to {w2:.0e}) once d is read as d~. Against the numerical "
                  f"|2 V_n^1|^2 at gamma = {g0:g}, d = {d0:g}, n = 2..20: largest difference {e_der:.2e} with the "
                  f"derived form, {e_pr:.2e} with the printed one (the O(R) truncation dominates, C = {C0:.1e})."),
        chapter=_CH_IN, numbers=dict(err_derived=e_der, err_printed=e_pr)))

    # --- chi -> oo, in phase -------------------------------------------------------------
    v, w, _ = _verdict(PRINTED["V0_n_chi_inf"], lo["V0_chi"], rng, symbolic=False)
    out.append(Check(
        key="V0_n_chi_inf", where="section 4.1, strong-interaction limit",
        claim=r"$V_n^{(0)}\to\cos(\pi[2t-\tilde dn+\tilde d])\frac{\sin(\pi\tilde dn)}{\sin(\pi\tilde d)}$",
        verdict=v, evidence=f"Real part of J_n e^{{2 pi i t}} at 1/chi = 0; largest relative difference with the "
                            f"printed form at seeded random points {w:.1e}.", chapter=_CH_IN))

    # --- J_inf ------------------------------------------------------------------------------
    v1, w1, _ = _verdict(PRINTED["J_inf"], lo["J_inf"], rng)
    v2, w2, _ = _verdict(PRINTED["abs_J_inf_sq"], lo["abs_J_inf_sq"], rng)
    gs = np.array([0.01, 0.03, 0.1])
    dd = np.linspace(0.05, 2.0, 120)
    e_lead, e_first, e_plain = [], [], []
    for g in gs:
        c1 = limit_fourier_sweep(_leader(float(g)), dd, 1.0, "in-phase", 1)[:, 1]
        C, R, ph = float(sym.numeric("C")(g)), float(sym.numeric("R")(g)), float(sym.numeric("phi")(g))
        dtt = dd / (1 + C)
        J = sym.numeric("J_inf")(dtt, 1.0)
        e_lead.append(np.max(np.abs(2 * c1 - J)))
        e_first.append(np.max(np.abs(c1 - J / 2 - R * sym.numeric("V1_inf_coef_1")(dtt, 1.0, ph, C))))
        e_plain.append(np.max(np.abs(2 * c1 - sym.numeric("J_inf")(dd, 1.0))))
    s_lead, s_first = _fit(gs, e_lead), _fit(gs, e_first)
    out.append(Check(
        key="J_inf", where="eq. (J_infinity)",
        claim=r"$J_\infty=\frac{1}{1-e^{-\tilde d(1/\chi+2\pi i)}}$, "
              r"$|J_\infty|^2=\frac12\frac{e^{\tilde d/\chi}}{\cosh(\tilde d/\chi)-\cos 2\pi\tilde d}$, "
              r"$\hat V_\infty^1\approx J_\infty/2$",
        verdict="agrees" if v1 == v2 == "agrees" and abs(s_lead - 1) < 0.15 and abs(s_first - 2) < 0.15
        else "differs",
        evidence=(f"Fixed point J = 1 + zJ of the leading-order recursion (symbolic differences {w1:.0e}, {w2:.0e}). "
                  f"Numerics (exact limit, chi = 1, 120 gaps in [0.05, 2]): max |2 V_inf^1 - J_inf| = "
                  f"{e_lead[0]:.2e}, {e_lead[1]:.2e}, {e_lead[2]:.2e} at gamma = 0.01, 0.03, 0.1, slope "
                  f"{s_lead:.2f} in gamma (O(R)); adding the derived first-order coefficient R V_inf^(1),1 "
                  f"leaves {e_first[0]:.1e}, {e_first[1]:.1e}, {e_first[2]:.1e}, slope {s_first:.2f} (O(R^2)). "
                  f"With d instead of d~ the leading-order error at gamma = 0.1 is {e_plain[2]:.2e}."),
        chapter=_CH_IN, numbers=dict(slope_leading=s_lead, slope_first=s_first)))

    # --- J_n -> 1 for large d; convergence in n ----------------------------------------------
    rates = {}
    for g in (1.0, 10.0):
        for dv in (0.3, 0.6, 0.9):
            c = convergence_in_n(_leader(g), dv, 1.0, 20)
            rates[(g, dv)] = (c.rate, c.predicted_rate, dv / (1 + float(sym.numeric("C")(g))))
    worst = max(abs(r / p - 1) for r, p, _ in rates.values())
    txt = "; ".join(f"gamma = {g:g}, d = {dv:g}: fitted {r:.4f}, d/Ubar = {p:.4f}, d/(1+C) = {q:.4f}"
                    for (g, dv), (r, p, q) in rates.items())
    out.append(Check(
        key="convergence-in-n", where="section 4.1 and appendix F",
        claim=r"convergence of $V_n$ to $V_\infty$ is exponential in $n\tilde d/\chi$; $J_n\to1$ as $d\to\infty$",
        verdict="agrees" if worst < 0.02 and lo["J_far"] == 1 else "differs",
        evidence=(f"Leading order: J_n - J_inf = -z^n/(1-z), so |J_n - J_inf| = e^{{-n d~/chi}}/|1-z| exactly; "
                  f"and J_n -> {lo['J_far']} as |z| = e^{{-d~/chi}} -> 0. For every gamma the rate is d/(Ubar chi) per "
                  f"mode in uniformised time (Ubar the mean speed, = 1+C to second order). Rates fitted to the "
                  f"distance of the first five Fourier coefficients from the limit, n = 2..20, chi = 1: {txt} "
                  f"(largest relative deviation from d/Ubar {worst:.1%})."),
        chapter=_CH_H, numbers={f"rate_{g:g}_{dv:g}": r for (g, dv), (r, _, _) in rates.items()}))

    # --- Q_n and its chi -> oo form ------------------------------------------------------------
    v, w, _ = _verdict(PRINTED["Q_n"], lo["Q_n"], rng, symbolic=False)
    out.append(Check(
        key="Q_n", where="section 4.2",
        claim=r"$Q_n=(-1)^{n+1}\frac{1+(-1)^{n+1}e^{-\tilde dn(1/\chi+2\pi i)}}{1+e^{-\tilde d(1/\chi+2\pi i)}}$",
        verdict=v, evidence=f"Geometric sum with alternating signs; largest relative difference at seeded random "
                            f"points (integer n) {w:.1e}.", chapter=_CH_OUT))
    v, w, w2 = _verdict(PRINTED["V0_n_out_chi_inf"], lo["V0_out_chi"], rng, notation_subs=to_dt, symbolic=False)
    # the phase alone: printed cosine argument and sign against the derived ones, with sin(pi n [d~+1/2])
    ph_pr = (-1) ** n * sp.cos(sp.pi * (2 * t - n / 2 - dt * (n - 1) - sp.Rational(1, 2)))
    ph_der = (-1) ** (n + 1) * sp.cos(sp.pi * (2 * t - (n - 1) * (dt + sp.Rational(1, 2))))
    w_phase = _max_rel_diff(ph_pr, ph_der, rng)
    gC = 1.0
    Cg = float(sym.numeric("C")(gC))
    f_pr = sp.lambdify((t, d, dt, n), PRINTED["V0_n_out_chi_inf"])
    f_der = sym.numeric("V0_n_out_chi_inf")
    tt = np.linspace(0, 1, 64, endpoint=False)
    e_num = max(float(np.max(np.abs(f_pr(tt, 0.6, 0.6 / (1 + Cg), m) - f_der(tt, 0.6 / (1 + Cg), m))))
                for m in (5, 20))
    out.append(Check(
        key="V0_n_out_chi_inf", where="section 4.2, strong-interaction limit",
        claim=r"$V_n^{(0)}=(-1)^n\cos(\pi[2t-\frac n2-\tilde d(n-1)-\frac12])\frac{\sin(\pi n[d+1/2])}{\cos\pi\tilde d}$",
        verdict=v,
        corrected=r"V_n^{(0)}=(-1)^{n+1}\cos\big(\pi[2t-(n-1)(\tilde d+\tfrac12)]\big)"
                  r"\frac{\sin(\pi n[\tilde d+1/2])}{\cos\pi\tilde d}",
        evidence=(f"Real part of Q_n e^{{2 pi i t}} at 1/chi = 0. The printed phase and sign are right: the printed "
                  f"(-1)^n cos(pi[2t - n/2 - d~(n-1) - 1/2]) equals (-1)^(n+1) cos(pi[2t - (n-1)(d~+1/2)]) "
                  f"(two sign changes cancel; largest difference at random points {w_phase:.0e}). The printed d in "
                  f"sin(pi n[d+1/2]) must be d~: with d and d~ independent the relative difference reaches {w:.2f}, "
                  f"with d = d~ it is {w2:.0e}; at gamma = {gC:g}, d = 0.6 (C = {Cg:.1e}) the two readings differ by "
                  f"{e_num:.1e} for n = 5, 20."),
        chapter=_CH_OUT, numbers=dict(phase_diff=w_phase)))

    # --- Q_inf ---------------------------------------------------------------------------------
    v1, w1, _ = _verdict(PRINTED["Q_inf"], lo["Q_inf"], rng)
    v2, w2, _ = _verdict(PRINTED["abs_Q_inf_sq"], lo["abs_Q_inf_sq"], rng)
    cq = limit_fourier_sweep(_leader(0.1), dd, 1.0, "out-of-phase", 1)[:, 1]
    eq = float(np.max(np.abs(2 * cq - sym.numeric("Q_inf")(dd / (1 + float(sym.numeric("C")(0.1))), 1.0))))
    out.append(Check(
        key="Q_inf", where="eq. (Q_infinity)",
        claim=r"$(-1)^{n+1}Q_n\to\frac{1}{1+e^{-\tilde d(1/\chi+2\pi i)}}$, "
              r"$|Q_\infty|^2=\frac12\frac{e^{\tilde d/\chi}}{\cosh(\tilde d/\chi)+\cos2\pi\tilde d}$",
        verdict="agrees" if v1 == v2 == "agrees" else "differs",
        evidence=(f"Fixed point P = 1 - zP of the sign-modified recursion (symbolic differences {w1:.0e}, {w2:.0e}); "
                  f"against the exact sign-modified limit at gamma = 0.1: max |2 V_inf^1 - Q_inf| = {eq:.2e} "
                  f"over d in [0.05, 2]."), chapter=_CH_OUT))

    # --- which strategy is cheaper; amplitudes below 1 -----------------------------------------
    ratio = sp.simplify(1 / lo["abs_Q_inf_sq"] - 1 / lo["abs_J_inf_sq"])
    dgrid = np.linspace(0.005, 2.0, 1200)
    comps = {g: compare_strategies(_leader(g), dgrid, 1.0) for g in (0.1, 1.0, 10.0)}
    quarter = np.array([0.25, 0.75, 1.25, 1.75])
    dev = {g: float(np.max(np.abs(c.crossings - quarter))) if c.crossings.size == 4 else np.inf
           for g, c in comps.items()}
    cr = "; ".join(f"gamma = {g:g}: " + ", ".join(f"{x:.3f}" for x in c.crossings) for g, c in comps.items())
    out.append(Check(
        key="cheaper-intervals", where="section 4.2, discussion of figure (in_phase_out_phase_comparison)",
        claim=r"for $\chi\gtrsim1$ in phase is cheaper for $d\in(0.25,0.75)\cup(1.25,1.75)\cup\cdots$, out of phase "
              r"for $d\in(0,0.25)\cup(0.75,1.25)\cup\cdots$",
        verdict="agrees" if dev[0.1] < 0.01 and dev[1.0] < 0.03 else "differs",
        evidence=(f"At leading order 1/|Q_inf|^2 - 1/|J_inf|^2 = {sp.sstr(ratio)}, so |J_inf| < |Q_inf| exactly when "
                  f"cos(2 pi d~) < 0, i.e. d~ in (1/4, 3/4) mod 1, for every chi (not only chi >~ 1). Numerical "
                  f"crossings of the two exact amplitudes 2|V_inf^1| (chi = 1, 1200 gaps): {cr}. The boundaries "
                  f"drift below the quarter points as gamma grows (by up to {dev[10.0]:.3f} at gamma = 10)."),
        chapter=_CH_OUT, numbers={f"crossing_dev_{g:g}": v for g, v in dev.items()}))
    worst_min = {g: float(np.max(np.minimum(c.amplitude_in, c.amplitude_out))) for g, c in comps.items()}
    out.append(Check(
        key="cheaper-below-one", where="section 4.2",
        claim=r"in those ranges the amplitudes are less than unity",
        verdict="agrees" if max(worst_min.values()) < 1 else "differs",
        evidence=(r"At leading order |J_inf| < 1 iff 2cos(2 pi d~) < e^{-d~/chi} and |Q_inf| < 1 iff "
                  r"-2cos(2 pi d~) < e^{-d~/chi}; where cos(2 pi d~) < 0 the first holds and where it is > 0 the "
                  r"second, so the cheaper strategy always has amplitude < 1, for every chi. Numerically (chi = 1, "
                  r"d in (0, 2]) the largest amplitude of the cheaper strategy is " +
                  ", ".join(f"{v:.4f} at gamma = {g:g}" for g, v in worst_min.items()) + "."),
        chapter=_CH_OUT, numbers={f"max_min_amp_{g:g}": v for g, v in worst_min.items()}))

    # --- figure 4: small-gamma theory ---------------------------------------------------------
    rel = {}
    for g, c in comps.items():
        dtt = c.d / (1 + float(sym.numeric("C")(g)))
        rel[g] = (float(np.max(np.abs(c.amplitude_in / sym.numeric("abs_J_inf")(dtt, 1.0) - 1))),
                  float(np.max(np.abs(c.amplitude_out / sym.numeric("abs_Q_inf")(dtt, 1.0) - 1))))
    out.append(Check(
        key="figure4-theory", where="figure (in_phase_out_phase_comparison)",
        claim=r"$|J_\infty|$ and $|Q_\infty|$ approximate the first Fourier amplitude of $V_\infty$ for $\gamma\lesssim1$",
        verdict="agrees" if max(rel[0.1]) < 0.01 and max(rel[1.0]) < 0.05 and max(rel[10.0]) > max(rel[1.0])
        else "differs",
        evidence="Largest relative error of |J_inf|, |Q_inf| (with d~ = d/(1+C)) against the exact 2|V_inf^1| over "
                 "d in (0, 2], chi = 1: " + "; ".join(f"gamma = {g:g}: {a:.2%} (in), {b:.2%} (out)"
                                                      for g, (a, b) in rel.items()) + ".",
        chapter=_CH_OUT, numbers={f"rel_err_{g:g}": max(v) for g, v in rel.items()}))

    # --- ||V_n||_2 ~ 0.6 at d = 0.6 and the d-trends -------------------------------------------
    norms = {}
    for g in (1.0, 10.0):
        for dv in (0.6, 0.9):
            for sg in ("in-phase", "out-of-phase"):
                S = separation_flapping(_leader(g), dv, 1.0, 20, sg)
                norms[(g, dv, sg)] = (float(S.rms()[-1]), float(2 * abs(S.fourier(1)[-1, 1])))
    rms06 = [norms[(g, 0.6, "in-phase")][0] for g in (1.0, 10.0)]
    amp06 = [norms[(g, 0.6, "in-phase")][1] for g in (1.0, 10.0)]
    close = all(abs(x - 0.6) < 0.05 for x in rms06)
    out.append(Check(
        key="norm-0.6", where="section 4.1, discussion of figure (Vn_gamma_d_inphase)",
        claim=r"at $d=0.6$, $\|V_n\|_2\approx0.6<1$",
        verdict="agrees" if close else "differs",
        corrected=r"\|V_N\|_2\approx %.2f\ (\gamma=1),\ %.2f\ (\gamma=10)<\|V_1\|_2=1/\sqrt2\approx0.71;"
                  r"\ \text{first-harmonic amplitude}\ %.2f,\ %.2f<1" % (rms06[0], rms06[1], amp06[0], amp06[1]),
        evidence=(f"For flyer N = 20 (chi = 1): L2 norm (RMS over a period) {rms06[0]:.3f} at gamma = 1 and "
                  f"{rms06[1]:.3f} at gamma = 10; first-harmonic amplitude 2|V_N^1| {amp06[0]:.3f} and {amp06[1]:.3f}. "
                  f"Neither is 0.6, and the L2 norm must be compared with the leader's ||cos 2 pi t||_2 = 0.707, "
                  f"not with 1 (the amplitude is the quantity to compare with 1)."),
        chapter=_CH_IN, numbers=dict(rms_g1=rms06[0], rms_g10=rms06[1], amp_g1=amp06[0], amp_g10=amp06[1])))
    trend = all(norms[(g, 0.6, "in-phase")][0] < norms[(g, 0.9, "in-phase")][0]
                and norms[(g, 0.6, "out-of-phase")][0] > norms[(g, 0.9, "out-of-phase")][0] for g in (1.0, 10.0))
    out.append(Check(
        key="d-trend", where="sections 4.1 and 4.2",
        claim=r"in phase $\|V_n\|_2$ is small at $d=0.6$ and large at $d=0.9$; out of phase the opposite",
        verdict="agrees" if trend else "differs",
        evidence="RMS of V_20 (chi = 1): " + "; ".join(
            f"gamma = {g:g}: in phase {norms[(g, 0.6, 'in-phase')][0]:.3f} (d = 0.6) vs "
            f"{norms[(g, 0.9, 'in-phase')][0]:.3f} (d = 0.9), out of phase {norms[(g, 0.6, 'out-of-phase')][0]:.3f} "
            f"vs {norms[(g, 0.9, 'out-of-phase')][0]:.3f}" for g in (1.0, 10.0)) + ".",
        chapter=_CH_OUT))

    # --- harmonics: even modes, odd modes growing ---------------------------------------------
    gam = [0.01, 0.1, 1.0, 10.0, 100.0, 300.0]
    cs = {g: np.abs(limit_fourier_sweep(_leader(g), [0.3, 0.6, 0.9], 1.0, "in-phase", 5)) for g in gam}
    even = max(float(np.max(c[:, [2, 4]])) for c in cs.values())
    S = separation_flapping(_leader(100.0), 0.3, 1.0, 20)
    tt = np.linspace(0, 0.5, 128, endpoint=False)
    anti = float(np.max(np.abs(S.V(tt + 0.5) + S.V(tt))))
    out.append(Check(
        key="even-modes", where="section 4.1 and appendix G",
        claim=r"even modes remain negligible even for very large $\gamma$",
        verdict="agrees" if even < 1e-12 and anti < 1e-12 else "differs",
        corrected=r"\hat V_n^{2m}=0\ \text{exactly, for every }\gamma",
        evidence=(f"They vanish identically: V_1(t+1/2) = -V_1(t) and U_1 has period 1/2, so X_1(t+1/2) = X_1(t) + "
                  f"Ubar/2, every earlier time shifts by 1/2 and V_n(t+1/2) = -V_n(t). Numerically max |V_n(t+1/2) + "
                  f"V_n(t)| = {anti:.1e} (gamma = 100, d = 0.3, N = 20) and the largest |V_inf^2|, |V_inf^4| over "
                  f"gamma in [0.01, 300], d = 0.3, 0.6, 0.9 is {even:.1e} (round-off)."),
        chapter=_CH_H, numbers=dict(even=even, antiperiodic=anti)))
    grow = all(np.all(np.diff([cs[g][i, kk] for g in gam if g <= 100]) > 0) for i in range(3) for kk in (3, 5))
    settle = max(abs(cs[300.0][i, kk] / cs[100.0][i, kk] - 1) for i in range(3) for kk in (3, 5))
    out.append(Check(
        key="odd-modes-grow", where="section 4.1 and appendix G (figure higher_order_frequencies)",
        claim=r"the third and fifth modes grow with $\gamma$ and converge to finite values as $\gamma\to\infty$",
        verdict="agrees" if grow and settle < 0.1 else "differs",
        evidence="|V_inf^3| at d = 0.3, 0.6, 0.9 (chi = 1) for gamma = " + ", ".join(f"{g:g}" for g in gam) + ": " +
                 "; ".join(", ".join(f"{cs[g][i, 3]:.2e}" for g in gam) for i in range(3)) +
                 f". Increasing from gamma = 0.01 to 100: {grow}; relative change of |V_inf^3|, |V_inf^5| from gamma = 100 to 300: "
                 f"at most {settle:.1%}.", chapter=_CH_H, numbers=dict(settle=settle)))

    # --- V_n^(1) ---------------------------------------------------------------------------------
    nn, dv1 = 7, 0.45     # (at d = 0.6, n = 6 the chi -> oo sum cancels almost exactly: avoid it)
    f_sum_pr = sp.lambdify((t, j, dt, phi, Cc), PRINTED["V1_summand_chi_inf"])
    f_der = sym.numeric("V1_n_chi_inf")
    tt = np.linspace(0, 1, 48, endpoint=False)
    ratios = []
    for _ in range(5):
        dtv, phv, Cv = rng.uniform(0.1, 0.9), rng.uniform(-1.5, 0), rng.uniform(-0.05, 0)
        pr = sum(f_sum_pr(tt, jj, dtv, phv, Cv) for jj in range(nn))
        de = f_der(tt, dtv, nn, phv, Cv)
        ratios.append(float(np.dot(de, pr) / np.dot(pr, pr)))
    ratio_ok = all(abs(r - 2 * np.pi) < 1e-9 for r in ratios)
    gs = np.array([0.01, 0.02, 0.04])
    e_der, e_pr = [], []
    for g in gs:
        V = separation_flapping(_leader(float(g)), dv1, 1e8, nn).V(tt)[-1]
        C, R, ph = float(sym.numeric("C")(g)), float(sym.numeric("R")(g)), float(sym.numeric("phi")(g))
        dtv = dv1 / (1 + C)
        V0 = sym.numeric("V0_n_chi_inf")(tt, dtv, nn)
        V1 = f_der(tt, dtv, nn, ph, C)
        e_der.append(np.max(np.abs(V - V0 - R * V1)))
        e_pr.append(np.max(np.abs(V - V0 - R * V1 / (2 * np.pi))))
    s_der, s_pr = _fit(gs, e_der), _fit(gs, e_pr)
    out.append(Check(
        key="V1_n", where="appendix G, first-order correction",
        claim=r"$V_n^{(1)}=-\frac{1}{2\pi(1+C)}\sum_{j=0}^{n-1}\sigma_{n-j}\sin(2\pi j\tilde d)"
              r"\cos(4\pi t+\varphi-2\pi j\tilde d)\sin(2\pi(t-j\tilde d))$ ($\chi\to\infty$)",
        verdict="agrees" if abs(s_pr - 2) < 0.15 and not ratio_ok else "differs",
        corrected=r"V_n^{(1)}=-\frac{1}{1+C}\sum_{j=0}^{n-1}\sigma_{n-j}\sin(2\pi j\tilde d)"
                  r"\cos(4\pi t+\varphi-2\pi j\tilde d)\sin(2\pi(t-j\tilde d))",
        evidence=(f"The middle expression dV_1/ds t_(j+1)^(1) is right, but dV_1/ds = -2 pi sin(2 pi s) brings a factor "
                  f"2 pi that the printed prefactor lacks: derived/printed = {np.mean(ratios):.10f} (2 pi = "
                  f"{2 * np.pi:.10f}) at seeded random points. Against numerics with chi = 1e8 (n = {nn}, d = {dv1}): "
                  f"max |V_n - V_n^(0) - R V_n^(1)| = {e_der[0]:.1e}, {e_der[1]:.1e}, {e_der[2]:.1e} at gamma = 0.01, "
                  f"0.02, 0.04 with the derived prefactor (slope {s_der:.2f}, O(R^2)), and {e_pr[0]:.1e}, "
                  f"{e_pr[1]:.1e}, {e_pr[2]:.1e} with the printed one (slope {s_pr:.2f}, O(R)). At finite chi the "
                  f"weight e^{{-(t-t_(j+1))/chi}} is perturbed too and adds R tau_1/chi cos(2 pi(t - j d~)) e^{{-j d~/chi}} "
                  f"to each term (derived in the package)."),
        chapter=_CH_H, numbers=dict(ratio=float(np.mean(ratios)), slope_derived=s_der, slope_printed=s_pr)))
    out.append(Check(
        key="V1_harmonics", where="appendix G",
        claim=r"$V_n^{(1)}$ contains only the first and third harmonics (the second is skipped)",
        verdict="agrees" if fo["harmonics_finite"] == fo["harmonics_chi_inf"] == [-3, -1, 1, 3] else "differs",
        evidence=(f"Written as a Laurent polynomial in Z = e^{{2 pi i t}}, V_n^(1) has powers {fo['harmonics_finite']} "
                  f"at finite chi and {fo['harmonics_chi_inf']} for chi -> oo; each harmonic is a geometric sum in j, "
                  f"summed in closed form (the package's V1_n, V1_inf)."), chapter=_CH_H))

    # --- transfer factor, general leader --------------------------------------------------------
    v, w, w2 = _verdict(PRINTED["transfer_factor"], lo["G_n"], rng, notation_subs=to_dt, symbolic=False)
    flap = Flapping.two_frequency()
    ck = flap.fourier(2)
    d3 = np.linspace(0.02, 3.0, 300)
    errs = {}
    for g in (0.1, 1.0, 10.0):
        Lg = _leader(g, "two")
        c = np.abs(limit_fourier_sweep(Lg, d3, 1.0, "in-phase", 2))
        dtt = d3 / Lg.mean_speed
        th = np.array([np.abs(ck[kk] * sym.numeric("transfer_factor_inf")(kk, dtt, 1.0)) for kk in (1, 2)]).T
        th_d = np.array([np.abs(ck[kk] * sym.numeric("transfer_factor_inf")(kk, d3, 1.0)) for kk in (1, 2)]).T
        errs[g] = (float(np.max(np.abs(c[:, 1:] - th))), float(np.max(np.abs(c[:, 1:] - th_d))),
                   float(np.max(c[:, 1:])))
    good = errs[0.1][0] < 0.01 * errs[0.1][2] and errs[10.0][0] > 5 * errs[1.0][0]
    out.append(Check(
        key="transfer-factor", where="eq. (CkCoefficientsVn) and figure (CkFunctionofD)",
        claim=r"$c_k\mapsto c_k\frac{1-e^{-dn(1/\chi+2\pi ik)}}{1-e^{-d(1/\chi+2\pi ik)}}$; accurate for "
              r"$\gamma\lesssim1$, deteriorating for $\gamma\gg1$",
        verdict=v if good else "differs",
        corrected=r"c_k\mapsto c_k\frac{1-e^{-\tilde dn(1/\chi+2\pi ik)}}{1-e^{-\tilde d(1/\chi+2\pi ik)}},"
                  r"\quad\tilde d=d/\bar U",
        evidence=(f"Geometric sum of mode k with t_(j+1) = t - j d~: the printed d equals the derived form once read "
                  f"as d~ (difference {w2:.0e}; as printed {w:.2f} relative at random points). Two-frequency leader, "
                  f"chi = 1, 300 gaps in (0, 3): max ||V_inf^k| - |G_inf(k) c_k|| for k = 1, 2 = " +
                  "; ".join(f"{e[0]:.2e} with d/Ubar, {e[1]:.2e} with d (gamma = {g:g})" for g, e in errs.items()) +
                  f". Relative to the largest coefficient {errs[0.1][2]:.3f} the error is {errs[0.1][0] / errs[0.1][2]:.1%} at "
                  f"gamma = 0.1 and {errs[10.0][0] / errs[1.0][0]:.0f} times larger at gamma = 10 than at 1."),
        chapter=_CH_L, numbers={f"err_{g:g}": e[0] for g, e in errs.items()}))
    return out
