r"""Checks of the separation-preserving flapping (sections 4.1-4.2, appendices F and G, section 5).

Each printed formula is compared with the SymPy derivation of
:mod:`flapping_formations.symbolic.separation` (symbolically where cheap, otherwise at seeded
random points, through ``flapping_formations.errata.compare.is_zero``) and, where it is a
statement about numbers, with the periodic-orbit numerics of
:mod:`flapping_formations.analysis.separation`.  Verdicts are computed from these comparisons.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp

from .compare import is_zero
from .prose import num, nums
from .registry import Finding, claim
from ..model.flapping import Flapping
from ..analysis.separation import compare_strategies, convergence_in_n, limit_fourier_sweep, separation_flapping
from ..analysis.solo import solve_leader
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
SYMBOLIC = "SymPy: leading-order recursion summed in closed form, against the printed form"
SYMBOLIC_NUM = SYMBOLIC + "; exact periodic orbits (`separation_flapping`) for the numbers"
NUMERICS = "numerics: exact separation-preserving periodic orbits (`separation_flapping`, `limit_fourier_sweep`)"
NOTATION_WHY = (r"the printed $d$ stands for $\tilde d=d/(1+C)$, as everywhere else in the formula; with $d$ read as "
                r"$\tilde d$ it is exact")


def _rng():
    return np.random.default_rng(20261214)


def _verdict(printed, derived, rng, *, notation_subs=None, symbolic=True):
    """('agrees' | 'notation' | 'differs', the zero test as printed, the zero test after the d -> d~ reading)."""
    as_printed = is_zero(printed - derived, relative_to=derived, rng=rng, symbolic=symbolic)
    if as_printed:
        return "agrees", as_printed, as_printed
    if notation_subs is not None:
        read = is_zero(printed - derived, relative_to=derived, subs=notation_subs, rng=rng, symbolic=symbolic)
        return ("notation" if read else "differs"), as_printed, read
    return "differs", as_printed, as_printed


def _severity(status, if_differs="substantive error"):
    return if_differs if status == "differs" else status


@lru_cache(maxsize=8)
def _leader(gamma, flapping=None):
    return solve_leader(gamma, None if flapping is None else Flapping.two_frequency())


def _fit(x, y):
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def _C(g):
    return float(sym.numeric("C")(g))


@claim("J_n", where="eq. (analyticVns)", chapter=_CH_IN, route=SYMBOLIC,
       claim=r"$J_n=\frac{1-e^{-\tilde d n(1/\chi+2\pi i)}}{1-e^{-\tilde d(1/\chi+2\pi i)}}$")
def amplitude_J_n() -> Finding:
    v, z, _ = _verdict(PRINTED["J_n"], sym.leading_order()["J_n"], _rng())
    return Finding(_severity(v), why="the printed $J_n$ is the geometric sum of the leading-order recursion" if
                   v == "agrees" else "the printed $J_n$ is not the recursion's sum",
                   evidence="The geometric sum of the leading-order recursion (SymPy) "
                            f"{'equals' if z else 'differs from'} the printed form ({z.route} zero test, largest "
                            f"relative difference {num(z.worst, '.1e')}).")


@claim("abs_J_n_sq", where="eq. (analyticVns)", chapter=_CH_IN, route=SYMBOLIC_NUM,
       claim=r"$|J_n|^2=e^{-d(n-1)/\chi}\frac{\cos(2\pi\tilde dn)-\cosh(\tilde dn/\chi)}"
             r"{\cos(2\pi\tilde d)-\cosh(\tilde d/\chi)}$")
def modulus_J_n() -> Finding:
    g0, d0 = 1.0, 0.6
    L = _leader(g0)
    ns = np.arange(2, 21)
    C0 = _C(g0)
    amp2 = np.array([4 * abs(limit_fourier_sweep(L, [d0], 1.0, "in-phase", 1, n=int(m)).coefficients[0, 1]) ** 2 for m in ns])
    fP = sp.lambdify((d, dt, chi, n), PRINTED["abs_J_n_sq"])
    e_der = float(np.max(np.abs(amp2 - sym.numeric("abs_J_n_sq")(d0 / (1 + C0), 1.0, ns))))
    e_pr = float(np.max(np.abs(amp2 - fP(d0, d0 / (1 + C0), 1.0, ns))))
    v, w, w2 = _verdict(PRINTED["abs_J_n_sq"], sym.leading_order()["abs_J_n_sq"], _rng(), notation_subs={d: dt},
                        symbolic=False)
    return Finding(
        _severity(v), why=NOTATION_WHY if v == "notation" else "compared with the derived modulus",
        corrected=r"|J_n|^2=e^{-\tilde d(n-1)/\chi}\frac{\cosh(\tilde dn/\chi)-\cos(2\pi\tilde dn)}"
                  r"{\cosh(\tilde d/\chi)-\cos(2\pi\tilde d)}" if v != "agrees" else "",
        evidence=(r"The identity $|1-e^{-a-i\theta}|^2=2e^{-a}(\cosh a-\cos\theta)$ gives the prefactor "
                  r"$e^{-\tilde d(n-1)/\chi}$; the printed $d$ there differs from the derived form when $d$ and "
                  rf"$\tilde d$ are independent (relative difference up to {num(w.worst, '.2g')} at random points) and "
                  rf"agrees exactly (to {num(w2.worst, '.0e')}) once $d$ is read as $\tilde d$. Against the numerical "
                  rf"$|2\hat V_n^1|^2$ at $\gamma={g0:g}$, $d={d0:g}$, $n=2,\dots,20$ the largest difference is "
                  rf"{num(e_der, '.2e')} with the derived form and {num(e_pr, '.2e')} with the printed one (the "
                  rf"truncation at $O(R)$ dominates; $C={num(C0, '.1e', dollars=False)}$)."),
        numbers=dict(err_derived=e_der, err_printed=e_pr))


@claim("V0_n_chi_inf", where="section 4.1, strong-interaction limit", chapter=_CH_IN, route=SYMBOLIC,
       claim=r"$V_n^{(0)}\to\cos(\pi[2t-\tilde dn+\tilde d])\frac{\sin(\pi\tilde dn)}{\sin(\pi\tilde d)}$")
def strong_interaction_in() -> Finding:
    v, z, _ = _verdict(PRINTED["V0_n_chi_inf"], sym.leading_order()["V0_chi"], _rng(), symbolic=False)
    return Finding(_severity(v), why=r"it is the real part of $J_ne^{2\pi it}$ at $1/\chi=0$" if v == "agrees" else
                   "it is not the limit of $J_n$", evidence=r"The real part of $J_ne^{2\pi it}$ at $1/\chi=0$ "
                   rf"differs from the printed form by at most {num(z.worst, '.1e')} (relative) at seeded random "
                   rf"points.")


@claim("J_inf", where="eq. (J_infinity)", chapter=_CH_IN, route=SYMBOLIC_NUM + r", with fitted orders in $\gamma$",
       claim=r"$J_\infty=\frac{1}{1-e^{-\tilde d(1/\chi+2\pi i)}}$, "
             r"$|J_\infty|^2=\frac12\frac{e^{\tilde d/\chi}}{\cosh(\tilde d/\chi)-\cos 2\pi\tilde d}$, "
             r"$\hat V_\infty^1\approx J_\infty/2$")
def limit_J_inf() -> Finding:
    lo = sym.leading_order()
    rng = _rng()
    v1, w1, _ = _verdict(PRINTED["J_inf"], lo["J_inf"], rng)
    v2, w2, _ = _verdict(PRINTED["abs_J_inf_sq"], lo["abs_J_inf_sq"], rng)
    gs = np.array([0.01, 0.03, 0.1])
    dd = np.linspace(0.05, 2.0, 120)
    e_lead, e_first, e_plain = [], [], []
    for g in gs:
        c1 = limit_fourier_sweep(_leader(float(g)), dd, 1.0, "in-phase", 1).harmonic(1)
        C, R, ph = _C(g), float(sym.numeric("R")(g)), float(sym.numeric("phi")(g))
        dtt = dd / (1 + C)
        J = sym.numeric("J_inf")(dtt, 1.0)
        e_lead.append(np.max(np.abs(2 * c1 - J)))
        e_first.append(np.max(np.abs(c1 - J / 2 - R * sym.numeric("V1_inf_coef_1")(dtt, 1.0, ph, C))))
        e_plain.append(np.max(np.abs(2 * c1 - sym.numeric("J_inf")(dd, 1.0))))
    s_lead, s_first = _fit(gs, e_lead), _fit(gs, e_first)
    ok = v1 == v2 == "agrees" and abs(s_lead - 1) < 0.15 and abs(s_first - 2) < 0.15
    return Finding(
        "agrees" if ok else "substantive error",
        why=r"the fixed point of the recursion is the printed $J_\infty$, and the exact limit approaches it at "
            r"$O(R)$" if ok
        else "the printed limit or its accuracy does not hold",
        evidence=(rf"The fixed point $J=1+zJ$ of the leading-order recursion is the printed form (differences "
                  rf"{num(w1.worst, '.0e')}, {num(w2.worst, '.0e')}). Against the exact limit ($\chi=1$, 120 gaps in "
                  rf"$[0.05,2]$), $\max|2\hat V_\infty^1-J_\infty|$ is {nums(e_lead, '.2e')} at "
                  rf"$\gamma=0.01$, $0.03$, $0.1$: slope {num(s_lead, '.2f')} in $\gamma$, an $O(R)$ error; adding "
                  rf"the derived first-order coefficient $R\,\hat V_\infty^{{(1),1}}$ leaves "
                  rf"{nums(e_first, '.1e')}, slope {num(s_first, '.2f')}, an $O(R^2)$ error. With $d$ instead of "
                  rf"$\tilde d$ the leading-order error at $\gamma=0.1$ is {num(e_plain[2], '.2e')}."),
        numbers=dict(slope_leading=s_lead, slope_first=s_first))


@claim("convergence-in-n", where="section 4.1 and appendix F", chapter=_CH_H,
       route=r"exact periodic orbits for $n=2,\dots,20$: fitted decay rate of the distance to the limit "
             r"(`convergence_in_n`)",
       claim=r"convergence of $V_n$ to $V_\infty$ is exponential in $n\tilde d/\chi$; $J_n\to1$ as $d\to\infty$")
def convergence_n() -> Finding:
    lo = sym.leading_order()
    rates = {}
    for g in (1.0, 10.0):
        for dv in (0.3, 0.6, 0.9):
            c = convergence_in_n(_leader(g), dv, 1.0, 20)
            rates[(g, dv)] = (c.rate, c.predicted_rate, dv / (1 + _C(g)))
    worst = max(abs(r / p - 1) for r, p, _ in rates.values())
    txt = "; ".join(rf"at $\gamma={g:g}$, $d={dv:g}$ fitted {num(r, '.4f')}, $d/\bar U={p:.4f}$, $d/(1+C)={q:.4f}$"
                    for (g, dv), (r, p, q) in rates.items())
    ok = worst < 0.02 and lo["J_far"] == 1
    return Finding(
        "agrees" if ok else "substantive error",
        why=r"the fitted rates are $d/(\bar U\chi)$ to within 2%" if ok else r"the fitted rates are not $\tilde d/\chi$",
        evidence=(rf"At leading order $J_n-J_\infty=-z^n/(1-z)$, so $|J_n-J_\infty|=e^{{-n\tilde d/\chi}}/|1-z|$ "
                  rf"exactly, and $J_n\to{lo['J_far']}$ as $|z|=e^{{-\tilde d/\chi}}\to0$. For every $\gamma$ the "
                  rf"rate is $d/(\bar U\chi)$ per mode in uniformised time ($\bar U$ the mean speed, $1+C$ to second "
                  rf"order). Rates fitted to the distance of the first five Fourier coefficients from the limit, "
                  rf"$n=2,\dots,20$, $\chi=1$: {txt} (largest relative deviation from $d/\bar U$: "
                  rf"{100 * worst:.1f}%)."),
        numbers={f"rate_{g:g}_{dv:g}": r for (g, dv), (r, _, _) in rates.items()})


@claim("Q_n", where="section 4.2", chapter=_CH_OUT, route=SYMBOLIC,
       claim=r"$Q_n=(-1)^{n+1}\frac{1+(-1)^{n+1}e^{-\tilde dn(1/\chi+2\pi i)}}{1+e^{-\tilde d(1/\chi+2\pi i)}}$")
def amplitude_Q_n() -> Finding:
    v, z, _ = _verdict(PRINTED["Q_n"], sym.leading_order()["Q_n"], _rng(), symbolic=False)
    return Finding(_severity(v), why="it is the alternating geometric sum" if v == "agrees" else
                   "it is not the alternating sum", evidence="The geometric sum with alternating signs differs from "
                   f"the printed form by at most {num(z.worst, '.1e')} (relative) at seeded random points (integer "
                   f"$n$).")


@claim("V0_n_out_chi_inf", where="section 4.2, strong-interaction limit", chapter=_CH_OUT, route=SYMBOLIC,
       claim=r"$V_n^{(0)}=(-1)^n\cos(\pi[2t-\frac n2-\tilde d(n-1)-\frac12])\frac{\sin(\pi n[d+1/2])}{\cos\pi\tilde d}$")
def strong_interaction_out() -> Finding:
    rng = _rng()
    v, w, w2 = _verdict(PRINTED["V0_n_out_chi_inf"], sym.leading_order()["V0_out_chi"], rng, notation_subs={d: dt},
                        symbolic=False)
    # the phase alone: printed cosine argument and sign against the derived ones, with sin(pi n [d~+1/2])
    ph_pr = (-1) ** n * sp.cos(sp.pi * (2 * t - n / 2 - dt * (n - 1) - sp.Rational(1, 2)))
    ph_der = (-1) ** (n + 1) * sp.cos(sp.pi * (2 * t - (n - 1) * (dt + sp.Rational(1, 2))))
    w_phase = is_zero(ph_pr - ph_der, relative_to=ph_der, rng=rng, symbolic=False)
    Cg = _C(1.0)
    f_pr = sp.lambdify((t, d, dt, n), PRINTED["V0_n_out_chi_inf"])
    f_der = sym.numeric("V0_n_out_chi_inf")
    tt = np.linspace(0, 1, 64, endpoint=False)
    e_num = max(float(np.max(np.abs(f_pr(tt, 0.6, 0.6 / (1 + Cg), m) - f_der(tt, 0.6 / (1 + Cg), m))))
                for m in (5, 20))
    return Finding(
        _severity(v), why=NOTATION_WHY if v == "notation" else "compared with the derived limit",
        corrected=r"V_n^{(0)}=(-1)^{n+1}\cos\big(\pi[2t-(n-1)(\tilde d+\tfrac12)]\big)"
                  r"\frac{\sin(\pi n[\tilde d+1/2])}{\cos\pi\tilde d}" if v != "agrees" else "",
        evidence=(rf"This is the real part of $Q_ne^{{2\pi it}}$ at $1/\chi=0$. The printed phase and sign are "
                  rf"right: the printed $(-1)^n\cos(\pi[2t-\frac n2-\tilde d(n-1)-\frac12])$ equals "
                  rf"$(-1)^{{n+1}}\cos(\pi[2t-(n-1)(\tilde d+\frac12)])$ (two sign changes cancel; largest "
                  rf"difference at random points {num(w_phase.worst, '.0e')}). The printed $d$ in "
                  rf"$\sin(\pi n[d+\frac12])$ must be $\tilde d$: with $d$ and $\tilde d$ independent the relative "
                  rf"difference reaches {num(w.worst, '.2f')}, with $d=\tilde d$ it is {num(w2.worst, '.0e')}; at "
                  rf"$\gamma=1$, $d=0.6$ ($C={num(Cg, '.1e', dollars=False)}$) the two readings differ by "
                  rf"{num(e_num, '.1e')} for $n=5$ and $20$."),
        numbers=dict(phase_diff=w_phase.worst))


@claim("Q_inf", where="eq. (Q_infinity)", chapter=_CH_OUT, route=SYMBOLIC_NUM,
       claim=r"$(-1)^{n+1}Q_n\to\frac{1}{1+e^{-\tilde d(1/\chi+2\pi i)}}$, "
             r"$|Q_\infty|^2=\frac12\frac{e^{\tilde d/\chi}}{\cosh(\tilde d/\chi)+\cos2\pi\tilde d}$")
def limit_Q_inf() -> Finding:
    lo = sym.leading_order()
    rng = _rng()
    v1, w1, _ = _verdict(PRINTED["Q_inf"], lo["Q_inf"], rng)
    v2, w2, _ = _verdict(PRINTED["abs_Q_inf_sq"], lo["abs_Q_inf_sq"], rng)
    dd = np.linspace(0.05, 2.0, 120)
    cq = limit_fourier_sweep(_leader(0.1), dd, 1.0, "out-of-phase", 1).harmonic(1)
    eq = float(np.max(np.abs(2 * cq - sym.numeric("Q_inf")(dd / (1 + _C(0.1)), 1.0))))
    ok = v1 == v2 == "agrees"
    return Finding("agrees" if ok else "substantive error",
                   why="it is the fixed point of the sign-modified recursion" if ok else "it is not the fixed point",
                   evidence=(rf"The fixed point $P=1-zP$ of the sign-modified recursion is the printed form "
                             rf"(differences {num(w1.worst, '.0e')}, {num(w2.worst, '.0e')}); against the exact "
                             rf"sign-modified limit at $\gamma=0.1$, $\max|2\hat V_\infty^1-Q_\infty|$ is "
                             rf"{num(eq, '.2e')} over $d\in[0.05,2]$."))


@lru_cache(maxsize=None)
def _strategies(g):
    return compare_strategies(_leader(g), np.linspace(0.005, 2.0, 1200), 1.0)


@claim("cheaper-intervals", where="section 4.2, discussion of figure (in_phase_out_phase_comparison)",
       chapter=_CH_OUT, route=r"SymPy: $1/|Q_\infty|^2-1/|J_\infty|^2$ in closed form; crossings of the exact "
                              r"amplitudes (`compare_strategies`)",
       claim=r"for $\chi\gtrsim1$ in phase is cheaper for $d\in(0.25,0.75)\cup(1.25,1.75)\cup\cdots$, out of phase "
             r"for $d\in(0,0.25)\cup(0.75,1.25)\cup\cdots$")
def cheaper_intervals() -> Finding:
    lo = sym.leading_order()
    ratio = sp.simplify(1 / lo["abs_Q_inf_sq"] - 1 / lo["abs_J_inf_sq"])
    quarter = np.array([0.25, 0.75, 1.25, 1.75])
    comps = {g: _strategies(g) for g in (0.1, 1.0, 10.0)}
    dev = {g: float(np.max(np.abs(c.crossings - quarter))) if c.crossings.size == 4 else np.inf
           for g, c in comps.items()}
    cr = "; ".join(nums(c.crossings, ".3f") + rf" at $\gamma={g:g}$" for g, c in comps.items())
    ratio_tex = sp.latex(ratio, symbol_names={dt: r"\tilde d"})
    ok = dev[0.1] < 0.01 and dev[1.0] < 0.03
    return Finding(
        "agrees" if ok else "substantive error",
        why=r"the amplitudes cross at the quarter points, for every $\chi$" if ok else "the crossings are elsewhere",
        evidence=(rf"At leading order $1/|Q_\infty|^2-1/|J_\infty|^2={ratio_tex}$, so "
                  rf"$|J_\infty|<|Q_\infty|$ exactly when $\cos2\pi\tilde d<0$, that is for $\tilde d$ in "
                  rf"$(\frac14,\frac34)$ modulo 1, for every $\chi$ (not only $\chi\gtrsim1$). The two exact "
                  rf"amplitudes $2|\hat V_\infty^1|$ ($\chi=1$, 1200 gaps) cross at {cr}. The boundaries drift below "
                  rf"the quarter points as $\gamma$ grows (by up to {num(dev[10.0], '.3f')} at $\gamma=10$)."),
        numbers={f"crossing_dev_{g:g}": v for g, v in dev.items()})


@claim("cheaper-below-one", where="section 4.2", chapter=_CH_OUT,
       route=r"leading-order inequalities; exact amplitudes over $d\in(0,2]$ (`compare_strategies`)",
       claim=r"in those ranges the amplitudes are less than unity")
def cheaper_below_one() -> Finding:
    worst_min = {g: float(np.max(np.minimum(c.amplitude_in, c.amplitude_out)))
                 for g, c in ((g, _strategies(g)) for g in (0.1, 1.0, 10.0))}
    ok = max(worst_min.values()) < 1
    return Finding(
        "agrees" if ok else "substantive error",
        why="the cheaper strategy's amplitude stays below 1 at every gap" if ok else "it exceeds 1 somewhere",
        evidence=(r"At leading order $|J_\infty|<1$ if and only if $2\cos2\pi\tilde d<e^{-\tilde d/\chi}$, and "
                  r"$|Q_\infty|<1$ if and only if $-2\cos2\pi\tilde d<e^{-\tilde d/\chi}$; where "
                  r"$\cos2\pi\tilde d<0$ the first holds and where it is positive the second, so the cheaper "
                  r"strategy always has amplitude below 1, for every $\chi$. Numerically ($\chi=1$, $d\in(0,2]$) "
                  r"the largest amplitude of the cheaper strategy is " +
                  ", ".join(rf"{num(v, '.4f')} at $\gamma={g:g}$" for g, v in worst_min.items()) + "."),
        numbers={f"max_min_amp_{g:g}": v for g, v in worst_min.items()})


@claim("figure4-theory", where="figure (in_phase_out_phase_comparison)", chapter=_CH_OUT, route=NUMERICS,
       claim=r"$|J_\infty|$ and $|Q_\infty|$ approximate the first Fourier amplitude of $V_\infty$ for $\gamma\lesssim1$")
def figure4_theory() -> Finding:
    rel = {}
    for g in (0.1, 1.0, 10.0):
        c = _strategies(g)
        dtt = c.d / (1 + _C(g))
        rel[g] = (float(np.max(np.abs(c.amplitude_in / sym.numeric("abs_J_inf")(dtt, 1.0) - 1))),
                  float(np.max(np.abs(c.amplitude_out / sym.numeric("abs_Q_inf")(dtt, 1.0) - 1))))
    ok = max(rel[0.1]) < 0.01 and max(rel[1.0]) < 0.05 and max(rel[10.0]) > max(rel[1.0])
    return Finding(
        "agrees" if ok else "substantive error",
        why=r"the relative error is below 1% at $\gamma=0.1$ and 5% at $\gamma=1$, and grows beyond" if ok else
        "the approximation fails where it is claimed",
        evidence=r"Largest relative error of $|J_\infty|$, $|Q_\infty|$ (with $\tilde d=d/(1+C)$) against the exact "
                 r"$2|\hat V_\infty^1|$ over $d\in(0,2]$, $\chi=1$: " + "; ".join(
                     rf"at $\gamma={g:g}$ {100 * a:.2f}% in phase and {100 * b:.2f}% out of phase"
                     for g, (a, b) in rel.items()) + ".",
        numbers={f"rel_err_{g:g}": max(v) for g, v in rel.items()})


@lru_cache(maxsize=None)
def _chain(g, dv, signs):
    """The separation-preserving chain of 20 flyers at chi = 1."""
    return separation_flapping(_leader(g), dv, 1.0, 20, signs)


NORM_CLAIM = 0.6


def norm_readings(gammas=(1.0, 10.0), d_value=0.6) -> dict:
    """Both readings of ||V_n||_2 for the in-phase followers n = 2..20 at chi = 1: RMS and first-harmonic amplitude.

    Returns a dict with ``rms`` and ``amp`` (arrays of shape (len(gammas), 19)), ``n`` and the leader's RMS and
    amplitude (``solo_rms``, ``solo_amp``), the flyer-1 values of the same chains.
    """
    S = [_chain(float(g), float(d_value), "in-phase") for g in gammas]
    rms = np.array([s.rms()[1:] for s in S])
    amp = np.array([2 * np.abs(s.fourier(1)[1:, 1]) for s in S])
    return dict(rms=rms, amp=amp, n=np.arange(2, 21), gammas=tuple(gammas), solo_rms=float(S[0].rms()[0]),
                solo_amp=float(2 * abs(S[0].fourier(1)[0, 1])))


@claim("norm-0.6", where="section 4.1, discussion of figure (Vn_gamma_d_inphase)", chapter=_CH_IN,
       route=r"exact separation-preserving orbits of 20 flyers (`separation_flapping`): RMS and first-harmonic "
             r"amplitude of $V_n$, $n=2,\dots,20$, $\gamma=1$ and $10$",
       claim=r"at $d=0.6$, $\|V_n\|_2\approx0.6<1$")
def norm_at_06() -> Finding:
    r = norm_readings()
    rms, amp = r["rms"], r["amp"]
    lo, hi = float(min(rms.min(), amp.min())), float(max(rms.max(), amp.max()))
    close = min(float(np.max(np.abs(x - NORM_CLAIM))) for x in (rms, amp)) < 0.05   # one reading fits 0.6 everywhere
    inside = lo <= NORM_CLAIM <= hi
    cheaper = bool(np.all(rms < r["solo_rms"]) and np.all(amp < r["solo_amp"]))      # the conclusion, either reading
    rms_vs_one = bool(np.all(rms < 1))
    where = lambda a, f: np.unravel_index(f(a), a.shape)  # noqa: E731
    i_rms, i_amp = where(rms, np.argmax), where(amp, np.argmax)
    i_rlo, i_alo = where(rms, np.argmin), where(amp, np.argmin)
    at = lambda i: rf"$\gamma={r['gammas'][i[0]]:g}$, $n={r['n'][i[1]]}$"  # noqa: E731
    if close:
        verdict, why = "agrees", "one reading of the norm is 0.6 to within 0.05 for every follower"
    elif inside and cheaper:
        verdict = "imprecise wording"
        why = (r"the values spread over both sides of 0.6 depending on $n$, $\gamma$ and on whether the norm is the "
               "RMS or the amplitude, while the conclusion (cheaper than solo flight) holds under either reading; the "
               "comparison with 1 fits only the amplitude reading")
    else:
        verdict, why = "substantive error", "0.6 is outside every reading, or the followers are not cheaper than solo"
    return Finding(
        verdict, why=why,
        corrected=(f"for $n=2,\\dots,20$ and $\\gamma=1, 10$ the RMS of $V_n$ lies between {rms.min():.2f} and {rms.max():.2f}, "
                   f"below the leader's $1/\\sqrt2\\approx{r['solo_rms']:.3f}$, and the first-harmonic amplitude "
                   f"$2|\\hat V_n^1|$ between {amp.min():.2f} and {amp.max():.2f}, below 1")
        if verdict != "agrees" else "",
        evidence=(rf"In an in-phase chain of 20 flyers at $d=0.6$, $\chi=1$ (followers $n=2,\dots,20$, $\gamma=1$ "
                  rf"and $10$) the RMS (the $L^2$ norm over a period) runs from {num(rms.min(), '.3f')} "
                  rf"({at(i_rlo)}) to {num(rms.max(), '.3f')} ({at(i_rms)}), the first-harmonic amplitude "
                  rf"$2|\hat V_n^1|$ from {num(amp.min(), '.3f')} ({at(i_alo)}) to {num(amp.max(), '.3f')} "
                  rf"({at(i_amp)}): together {lo:.2f} to {hi:.2f}, which {'contains' if inside else 'excludes'} 0.6. "
                  rf"At $n=2$ the RMS is {num(rms[0, 0], '.3f')} ($\gamma=1$) and {num(rms[1, 0], '.3f')} "
                  rf"($\gamma=10$), the amplitude {num(amp[0, 0], '.3f')} and {num(amp[1, 0], '.3f')}. "
                  rf"{'Every' if cheaper else 'Not every'} follower is cheaper than the leader under either reading "
                  rf"(RMS below the leader's {num(r['solo_rms'], '.4f')}, amplitude below its "
                  rf"{num(r['solo_amp'], '.4f')}). The comparison with 1 is a comparison with the solo amplitude; "
                  rf"the solo RMS is $1/\sqrt2$, so that the RMS {'stays' if rms_vs_one else 'does not stay'} below 1 "
                  rf"says nothing about the cost."),
        numbers=dict(rms_min=float(rms.min()), rms_max=float(rms.max()), amp_min=float(amp.min()),
                     amp_max=float(amp.max()), solo_rms=r["solo_rms"], solo_amp=r["solo_amp"], cheaper=cheaper,
                     inside=inside, rms_n2_g10=float(rms[1, 0]), amp_n2_g1=float(amp[0, 0])))


@claim("d-trend", where="sections 4.1 and 4.2", chapter=_CH_OUT, route=NUMERICS,
       claim=r"in phase $\|V_n\|_2$ is small at $d=0.6$ and large at $d=0.9$; out of phase the opposite")
def d_trend() -> Finding:
    nm = {(g, dv, s): float(_chain(g, dv, s).rms()[-1]) for g in (1.0, 10.0) for dv in (0.6, 0.9)
          for s in ("in-phase", "out-of-phase")}
    ok = all(nm[(g, 0.6, "in-phase")] < nm[(g, 0.9, "in-phase")] and nm[(g, 0.6, "out-of-phase")]
             > nm[(g, 0.9, "out-of-phase")] for g in (1.0, 10.0))
    return Finding(
        "agrees" if ok else "substantive error", why=r"the RMS orders as stated at both values of $\gamma$" if ok else
        "the RMS does not order as stated",
        evidence=r"RMS of $V_{20}$ ($\chi=1$) at $d=0.6$ against $d=0.9$: " + "; ".join(
            rf"at $\gamma={g:g}$ in phase {num(nm[(g, 0.6, 'in-phase')], '.3f')} against "
            rf"{num(nm[(g, 0.9, 'in-phase')], '.3f')}, out of phase {num(nm[(g, 0.6, 'out-of-phase')], '.3f')} "
            rf"against {num(nm[(g, 0.9, 'out-of-phase')], '.3f')}" for g in (1.0, 10.0)) + ".")


_GAMMAS_H = (0.01, 0.1, 1.0, 10.0, 100.0, 300.0)


@lru_cache(maxsize=1)
def _harmonics():
    return {g: np.abs(limit_fourier_sweep(_leader(g), [0.3, 0.6, 0.9], 1.0, "in-phase", 5).coefficients) for g in _GAMMAS_H}


@claim("even-modes", where="section 4.1 and appendix G", chapter=_CH_H,
       route=r"the symmetry $V_n(t+\frac12)=-V_n(t)$, checked on exact orbits up to $\gamma=300$",
       claim=r"even modes remain negligible even for very large $\gamma$")
def even_modes() -> Finding:
    cs = _harmonics()
    even = max(float(np.max(c[:, [2, 4]])) for c in cs.values())
    S = separation_flapping(_leader(100.0), 0.3, 1.0, 20)
    tt = np.linspace(0, 0.5, 128, endpoint=False)
    anti = float(np.max(np.abs(S.V(tt + 0.5) + S.V(tt))))
    ok = even < 1e-12 and anti < 1e-12
    return Finding(
        "agrees" if ok else "substantive error",
        why="they vanish exactly, which is stronger than negligible" if ok else "even modes are present",
        corrected=r"\hat V_n^{2m}=0\ \text{exactly, for every }\gamma" if ok else "",
        evidence=(rf"They vanish identically: $V_1(t+\frac12)=-V_1(t)$ and $U_1$ has period $\frac12$, so "
                  rf"$X_1(t+\frac12)=X_1(t)+\bar U/2$, every earlier time shifts by $\frac12$ and "
                  rf"$V_n(t+\frac12)=-V_n(t)$. Numerically $\max|V_n(t+\frac12)+V_n(t)|$ is {num(anti, '.1e')} "
                  rf"($\gamma=100$, $d=0.3$, $N=20$) and the largest $|\hat V_\infty^2|$, $|\hat V_\infty^4|$ over "
                  rf"$\gamma\in[0.01,300]$, $d=0.3$, $0.6$, $0.9$ is {num(even, '.1e')}, round-off."),
        numbers=dict(even=even, antiperiodic=anti))


@claim("odd-modes-grow", where="section 4.1 and appendix G (figure higher_order_frequencies)", chapter=_CH_H,
       route=NUMERICS, claim=r"the third and fifth modes grow with $\gamma$ and converge to finite values as "
                             r"$\gamma\to\infty$")
def odd_modes_grow() -> Finding:
    cs = _harmonics()
    gam = _GAMMAS_H
    grow = all(np.all(np.diff([cs[g][i, kk] for g in gam if g <= 100]) > 0) for i in range(3) for kk in (3, 5))
    settle = max(abs(cs[300.0][i, kk] / cs[100.0][i, kk] - 1) for i in range(3) for kk in (3, 5))
    ok = grow and settle < 0.1
    return Finding(
        "agrees" if ok else "substantive error",
        why=r"$|\hat V^3|$, $|\hat V^5|$ increase up to $\gamma=100$ and change by under 10% from 100 to 300" if ok else
        "the modes do not grow and settle",
        evidence=r"$|\hat V_\infty^3|$ ($\chi=1$) for $\gamma=" + ",".join(f"{g:g}" for g in gam) + "$: " +
                 "; ".join(f"at $d={dv}$ " + nums([cs[g][i, 3] for g in gam], ".2e")
                           for i, dv in enumerate((0.3, 0.6, 0.9))) +
                 f". Both modes {'increase' if grow else 'do not increase'} from $\\gamma=0.01$ to $100$, and "
                 f"from $\\gamma=100$ to $300$ they change by at most {100 * settle:.1f}%.",
        numbers=dict(settle=settle))


@claim("V1_n", where="appendix G, first-order correction", chapter=_CH_H,
       route=r"closed-form sum of the derived $V_n^{(1)}$ against the printed summand at random points; fitted "
             r"order of the error against orbits at $\chi=10^4$",
       claim=r"$V_n^{(1)}=-\frac{1}{2\pi(1+C)}\sum_{j=0}^{n-1}\sigma_{n-j}\sin(2\pi j\tilde d)"
             r"\cos(4\pi t+\varphi-2\pi j\tilde d)\sin(2\pi(t-j\tilde d))$ ($\chi\to\infty$)")
def first_order_V1() -> Finding:
    rng = _rng()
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
    constant = max(ratios) - min(ratios) < 1e-9 * abs(np.mean(ratios))     # a dropped constant factor
    gs = np.array([0.01, 0.02, 0.04])
    e_der, e_pr = [], []
    chi_big = 1e4          # the largest wake memory the solver accepts; finite-chi forms of V^(0), V^(1)
    for g in gs:
        V = separation_flapping(_leader(float(g)), dv1, chi_big, nn).V(tt)[-1]
        C, R, ph = _C(g), float(sym.numeric("R")(g)), float(sym.numeric("phi")(g))
        dtv = dv1 / (1 + C)
        V0 = sym.numeric("V0_n")(tt, dtv, chi_big, nn)
        V1 = sym.numeric("V1_n")(tt, dtv, chi_big, nn, ph, C)
        e_der.append(np.max(np.abs(V - V0 - R * V1)))
        e_pr.append(np.max(np.abs(V - V0 - R * V1 / (2 * np.pi))))
    s_der, s_pr = _fit(gs, e_der), _fit(gs, e_pr)
    fo = sym.first_order()
    same_harmonics = fo["harmonics_chi_inf"] == [-3, -1, 1, 3]
    if abs(s_pr - 2) < 0.15:
        verdict, why = "agrees", "the printed correction leaves an O(R^2) error"
    elif constant and same_harmonics:
        verdict = "typo"
        why = (r"the printed closed form drops the factor $2\pi$ that $dV_1/ds=-2\pi\sin2\pi s$ brings, so it "
               r"leaves an $O(R)$ error, but the appendix uses it only for its harmonic content, which a constant factor does "
               "not change")
    else:
        verdict, why = "substantive error", "the printed correction has the wrong form, not only the wrong size"
    return Finding(
        verdict, why=why,
        corrected=r"V_n^{(1)}=-\frac{1}{1+C}\sum_{j=0}^{n-1}\sigma_{n-j}\sin(2\pi j\tilde d)"
                  r"\cos(4\pi t+\varphi-2\pi j\tilde d)\sin(2\pi(t-j\tilde d))" if verdict != "agrees" else "",
        evidence=(rf"The middle expression $\frac{{dV_1}}{{ds}}\,t_{{j+1}}^{{(1)}}$ is right, but "
                  rf"$dV_1/ds=-2\pi\sin2\pi s$ brings a factor $2\pi$ that the printed prefactor lacks: the ratio of "
                  rf"the derived to the printed form is {num(np.mean(ratios), '.10f')} ($2\pi={2 * np.pi:.10f}$) at "
                  rf"seeded random points, {'the same at every point' if constant else 'not the same at every point'}. "
                  rf"Against orbits with $\chi=10^4$ ($n={nn}$, $d={dv1}$, the finite-$\chi$ forms of $V_n^{{(0)}}$, "
                  rf"$V_n^{{(1)}}$), $\max|V_n-V_n^{{(0)}}-RV_n^{{(1)}}|$ is {nums(e_der, '.1e')} at $\gamma=0.01$, "
                  rf"$0.02$, $0.04$ with the derived prefactor (slope {num(s_der, '.2f')}, an $O(R^2)$ error) and "
                  rf"{nums(e_pr, '.1e')} with the printed one (slope {num(s_pr, '.2f')}, an $O(R)$ error). At finite "
                  rf"$\chi$ the weight $e^{{-(t-t_{{j+1}})/\chi}}$ is perturbed too and adds "
                  rf"$R\tau_1\chi^{{-1}}\cos(2\pi(t-j\tilde d))\,e^{{-j\tilde d/\chi}}$ to each term (derived in "
                  rf"the package)."),
        numbers=dict(ratio=float(np.mean(ratios)), slope_derived=s_der, slope_printed=s_pr))


@claim("V1_harmonics", where="appendix G", chapter=_CH_H,
       route=r"SymPy: $V_n^{(1)}$ as a Laurent polynomial in $e^{2\pi it}$, at finite $\chi$ and as "
             r"$\chi\to\infty$",
       claim=r"$V_n^{(1)}$ contains only the first and third harmonics (the second is skipped)")
def first_order_harmonics() -> Finding:
    fo = sym.first_order()
    ok = fo["harmonics_finite"] == fo["harmonics_chi_inf"] == [-3, -1, 1, 3]
    return Finding(
        "agrees" if ok else "substantive error", why=r"only the powers $-3$, $-1$, $1$, $3$ occur" if ok else
        "other harmonics occur",
        evidence=(rf"Written as a Laurent polynomial in $Z=e^{{2\pi it}}$, $V_n^{{(1)}}$ has the powers "
                  rf"{nums(fo['harmonics_finite'], '.0f')} of $Z$ at finite $\chi$ and "
                  rf"{nums(fo['harmonics_chi_inf'], '.0f')} as $\chi\to\infty$; each harmonic is a geometric sum in "
                  rf"$j$, summed in closed form (the package's `V1_n`, `V1_inf`)."))


@claim("transfer-factor", where="eq. (CkCoefficientsVn) and figure (CkFunctionofD)", chapter=_CH_L,
       route=SYMBOLIC + "; two-frequency leader's exact limit orbits for the accuracy",
       claim=r"$c_k\mapsto c_k\frac{1-e^{-dn(1/\chi+2\pi ik)}}{1-e^{-d(1/\chi+2\pi ik)}}$; accurate for "
             r"$\gamma\lesssim1$, deteriorating for $\gamma\gg1$")
def transfer_factor() -> Finding:
    v, w, w2 = _verdict(PRINTED["transfer_factor"], sym.leading_order()["G_n"], _rng(), notation_subs={d: dt},
                        symbolic=False)
    ck = Flapping.two_frequency().fourier(2)
    d3 = np.linspace(0.02, 3.0, 300)
    errs = {}
    for g in (0.1, 1.0, 10.0):
        Lg = _leader(g, "two")
        c = np.abs(limit_fourier_sweep(Lg, d3, 1.0, "in-phase", 2).coefficients)
        dtt = d3 / Lg.mean_speed
        th = np.array([np.abs(ck[kk] * sym.numeric("transfer_factor_inf")(kk, dtt, 1.0)) for kk in (1, 2)]).T
        th_d = np.array([np.abs(ck[kk] * sym.numeric("transfer_factor_inf")(kk, d3, 1.0)) for kk in (1, 2)]).T
        errs[g] = (float(np.max(np.abs(c[:, 1:] - th))), float(np.max(np.abs(c[:, 1:] - th_d))),
                   float(np.max(c[:, 1:])))
    good = errs[0.1][0] < 0.01 * errs[0.1][2] and errs[10.0][0] > 5 * errs[1.0][0]
    verdict = _severity(v) if good else "substantive error"
    return Finding(
        verdict, why=NOTATION_WHY if verdict == "notation" else
        ("the factor and its accuracy hold as printed" if verdict == "agrees" else "the accuracy claim fails"),
        corrected=r"c_k\mapsto c_k\frac{1-e^{-\tilde dn(1/\chi+2\pi ik)}}{1-e^{-\tilde d(1/\chi+2\pi ik)}},"
                  r"\quad\tilde d=d/\bar U" if verdict != "agrees" else "",
        evidence=(rf"The geometric sum of mode $k$ with $t_{{j+1}}=t-j\tilde d$ is the printed form once its $d$ is "
                  rf"read as $\tilde d$ (difference {num(w2.worst, '.0e')}; as printed, {num(w.worst, '.2f')} "
                  rf"relative at random points). For the two-frequency leader ($\chi=1$, 300 gaps in $(0,3)$) the "
                  rf"largest $\bigl||\hat V_\infty^k|-|G_\infty(k)c_k|\bigr|$ over $k=1,2$ is "
                  + "; ".join(rf"{num(e[0], '.2e')} with $d/\bar U$ and {num(e[1], '.2e')} with $d$ at "
                              rf"$\gamma={g:g}$" for g, e in errs.items())
                  + rf". Relative to the largest coefficient, {num(errs[0.1][2], '.3f')}, the error is "
                  rf"{100 * errs[0.1][0] / errs[0.1][2]:.1f}% at $\gamma=0.1$, and it is "
                  rf"{errs[10.0][0] / errs[1.0][0]:.0f} times larger at $\gamma=10$ than at $\gamma=1$."),
        numbers={f"err_{g:g}": e[0] for g, e in errs.items()})
