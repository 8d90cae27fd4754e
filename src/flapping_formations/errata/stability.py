"""Checks of the stability analysis (section StabilityMainText, appendix AppStability, conclusions)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp

from .compare import is_zero
from .prose import nums
from .registry import Finding, claim
from ..analysis.solo import solve_leader
from ..numerics.neutral import below_one
from ..analysis.floquet import floquet_map
from ..analysis.perturbed import perturbed_follower
from ..analysis.strategies import goldilocks_zones
from ..symbolic import chi, d, gamma, t
from ..symbolic import stability as sym

CH = "stability"
sigma = sym.sigma
LINEARISE = "SymPy: thrust derivative of the model about the constant-gap state, against the printed form"
FLOQUET = r"Floquet multipliers of the exact linearisation (`floquet_map`) on a $(d,\chi)$ grid"


@lru_cache(maxsize=None)
def _floquet_sets():
    """Floquet verdicts at gamma = 0.05, 1, 10 on a (d, chi) grid avoiding the exchange curve."""
    dd = np.linspace(0.02, 0.98, 25)
    cc = np.array([0.2, 0.5, 1.0, 2.0, 5.0])
    return dd, cc, {g: floquet_map(solve_leader(g), dd, cc).max_abs for g in (0.05, 1.0, 10.0)}


@lru_cache(maxsize=1)
def _criterion_rows():
    """Per gamma: fraction of grid points where the derived / printed rule matches Floquet, and where one sign is stable."""
    h, P = sym.hill(), sym.printed()
    dd, cc, F = _floquet_sets()
    D, Cg = np.meshgrid(dd, cc, indexing="ij")
    Sd = sp.lambdify((sigma, d, chi), h["S"])
    Sp = sp.lambdify((sigma, d, chi), P["S"])
    rows = {}
    for g, m in F.items():
        st_in, st_out = m[0] < 1, m[1] < 1
        rows[g] = dict(derived=float(np.mean((Sd(1, D, Cg) > 0) == st_in)),       # derived: stable iff S > 0
                       printed=float(np.mean((~(Sp(1, D, Cg) < 0)) == st_in)),    # printed: unstable iff S < 0
                       exactly_one=float(np.mean(st_in != st_out)))
    return rows


def _period_mean(expr):
    """Period mean over t of a trigonometric polynomial of degree < 32, as a function of its other symbols (exact)."""
    syms = sorted(expr.free_symbols - {t}, key=str)
    f = sp.lambdify([t] + syms, expr, "numpy")
    tt = np.arange(64) / 64
    return syms, lambda *a: float(np.mean(f(tt, *a)))


@claim("stability-first-order", where="appendix AppStability, first-order problem", chapter=CH, route=LINEARISE,
       claim=r"$\frac1\gamma\dot U_2^{(1)}=-4\sigma_2e^{-(t-t_2)/\chi}[V_1'(t_2)+V_1(t_2)/\chi]V_1(t)X_2^{(1)}"
             r"(X_1^{-1})'(X_1(t)-d)-\frac32\sqrt{U_1}U_2^{(1)}$")
def first_order_problem() -> Finding:
    lin = sym.linearisation()
    ok = lin["agrees_with_lead"]
    return Finding("agrees" if ok else "substantive error",
                   why="the derivative of $2B^2$ with respect to $X_2$ is the printed coefficient" if ok else
                   "the printed coefficient is not the derivative",
                   evidence=f"Differentiating $2B^2$ with respect to $X_2$, with $V_1$ and $X_1^{{-1}}$ left as "
                            f"undefined functions, gives ${sp.latex(lin['F']).replace('V_{up}', 'V_1')}$; since "
                            f"$(X_1^{{-1}})'(X_1(t)-d)=1/U_1(t_2)$, this {'is' if ok else 'is not'} the printed term.")


@claim("V2-main-text", where="section StabilityMainText, the follower's flapping $V_2$", chapter=CH,
       route="SymPy: the constraint $U_2=U_1$ (that is $B_2^2=B_1^2$) solved for $V_2$ with $V_1$ undefined, against "
             "the main text's and the appendix's printed $V_2$",
       claim=r"$V_2(t)=\sigma_2V_1(t)+V_1\bigl(X_1^{-1}(X_1(t)-d)\bigr)$")
def main_text_V2() -> Finding:
    s = sp.Symbol("t_2", real=True)                 # t_2 = X_1^{-1}(X_1(t) - d), the wake's emission time
    v_t, v_s = sp.symbols("V_1(t) V_1(t_2)", real=True)   # the leader's flapping at t and at t_2
    V2 = sp.Symbol("V_2", real=True)
    decay = sp.exp(-(t - s) / chi)
    B2 = V2 - v_s * decay                           # the model's B_2 at the constant gap
    roots = sp.solve(sp.Eq(B2**2, v_t**2), V2)      # equal speeds need equal thrust: B_2^2 = B_1^2 = V_1^2
    derived = sigma * v_t + v_s * decay
    both = len(roots) == 2 and all(any(is_zero(r - derived.subs(sigma, sg)) for r in roots) for sg in (1, -1))
    main = sigma * v_t + v_s                        # printed in section StabilityMainText
    appendix = sigma * v_t + v_s * decay            # printed in eq. (flapping_velocity_follower)
    z_main, z_app = is_zero(main - derived), is_zero(appendix - derived)
    only_factor = is_zero(main - derived - v_s * (1 - decay))
    limit = is_zero(main - derived.subs(chi, sp.oo))
    # what the appendix's analysis is built on: at the base state B_2 = sigma V_1(t) (the printed first-order
    # problem's coefficient -4 sigma V_1(t) ...); with the main text's V_2 it would not be
    base_main = is_zero(B2.subs(V2, main) - sigma * v_t)
    base_app = is_zero(B2.subs(V2, appendix) - sigma * v_t)
    lin_ok = sym.linearisation()["agrees_with_lead"]
    yes = lambda b, a, n: a if b else n  # noqa: E731
    ev = (rf"Solving $B_2^2=V_1^2$ for $V_2$ gives {yes(both, 'the', 'other than the')} two roots "
          rf"$\sigma V_1(t)+V_1(t_2)e^{{-(t-t_2)/\chi}}$, $\sigma=\pm1$. The main text's form "
          rf"{yes(z_main, 'equals', 'differs from')} the derived one"
          + (rf": it lacks exactly $V_1(t_2)(1-e^{{-(t-t_2)/\chi}})$, so it is the limit $\chi\to\infty$ of the "
             rf"derived form" if only_factor and limit else "") + ". "
          rf"The appendix's eq. (flapping_velocity_follower) {yes(z_app, 'equals', 'differs from')} the derived form. "
          rf"With the appendix's form the base-state thrust is $B_2=\sigma V_1(t)$ "
          rf"({yes(base_app, 'as required', 'not as required')}; with the main text's form it "
          rf"{yes(base_main, 'is too', 'is not')}), which is what the printed first-order problem uses (that check "
          rf"{yes(lin_ok, 'agrees', 'fails')}).")
    if z_main:
        return Finding("agrees", why="the main text's V_2 is the separation-preserving flapping", evidence=ev)
    propagates = not (z_app and base_app and lin_ok)
    return Finding("substantive error" if propagates else "typo",
                   why=r"the main text's $V_2$ lacks the wake decay factor $e^{-(t-t_2)/\chi}$, which the appendix's "
                       r"equation and the whole stability analysis carry" if not propagates else
                   "the analysis inherits the missing decay factor",
                   corrected=r"V_2(t)=\sigma_2V_1(t)+V_1(t_2)e^{-(t-t_2)/\chi},\quad t_2=X_1^{-1}(X_1(t)-d)",
                   evidence=ev, numbers=dict(main_agrees=bool(z_main), appendix_agrees=bool(z_app),
                                             only_decay_factor=bool(only_factor)))


@claim("hill-forcing", where="appendix AppStability, leading order in R", chapter=CH,
       route=LINEARISE + "; period means by 64-point sums (exact for these trigonometric polynomials)",
       claim=r"$\frac1\gamma\dot U_2^{(1)}=-\sigma\frac4\chi e^{-d/\chi}\cos(2\pi t)[2\pi\chi\sin(2\pi(t-d))"
             r"+\cos(2\pi(t-d))]X_2^{(1)}-\frac32U_2^{(1)}$")
def hill_forcing() -> Finding:
    P, h = sym.printed(), sym.hill()
    z = is_zero(P["F"] - h["F"], relative_to=h["F"])
    dF = float((P["F"] - h["F"]).subs({t: 0.1, d: 0.3, chi: 1.0, sigma: 1}))
    ev = (rf"With $U_1=1$, $t_2=t-d$ and $s=t-d+x$, the derivative $\partial(2B^2)/\partial x$ at $x=0$ is "
          rf"${sp.latex(h['F'])}$: the derivative of $\cos2\pi s$ brings $-2\pi\sin2\pi s$. The printed minus the "
          rf"derived forcing at $(t,d,\chi,\sigma)=(0.1,0.3,1,1)$ is ${dF:.4f}$.")
    if z:
        return Finding("agrees", why="the printed forcing is the derived one", evidence=ev)
    # does the printed p0 (the criterion's source) follow from this forcing?  Compare period means at random points.
    syms, mean_pr = _period_mean(-gamma * P["F"])
    f_p0 = sp.lambdify(syms, P["p0"])
    rng = np.random.default_rng(20261214)
    pts = [dict(sigma=rng.choice([-1, 1]), gamma=rng.uniform(0.1, 2), d=rng.uniform(0.05, 0.95),
                chi=rng.uniform(0.2, 5)) for _ in range(8)]
    rel = max(abs(mean_pr(*[p[str(s)] for s in syms]) - f_p0(*[p[str(s)] for s in syms]))
              / abs(f_p0(*[p[str(s)] for s in syms])) for p in pts)
    follows = rel < 1e-10
    return Finding("substantive error" if follows else "typo",
                   why=r"the sign of the $2\pi\chi\sin$ term is wrong, but the printed $p_0$ (and so $S$ and "
                       r"$\chi_\mathrm{crit}$) does not follow from this line: its bracket $\cos+2\pi\chi\sin$ is "
                       r"the derived one" if not follows else "the printed $p_0$ inherits the wrong sign",
                   corrected=r"\frac1\gamma\dot U_2^{(1)}=-\sigma\frac4\chi e^{-d/\chi}\cos(2\pi t)[\cos(2\pi(t-d))"
                             r"-2\pi\chi\sin(2\pi(t-d))]X_2^{(1)}-\frac32U_2^{(1)}",
                   evidence=ev + rf" The period mean of $-\gamma$ times the printed forcing differs from the printed "
                                 rf"$p_0$ by up to ${rel:.2f}$ (relative) at 8 random points "
                                 rf"$(\sigma,\gamma,d,\chi)$.",
                   numbers=dict(mean_vs_p0=rel))


@claim("hill-p0", where="appendix AppStability, Hill equation", chapter=CH, route=LINEARISE + "; " + FLOQUET,
       claim=r"$p_0=-\sigma\frac{2\gamma e^{-d/\chi}}{\chi}(2\pi\chi\sin2\pi d+\cos2\pi d)$")
def hill_p0() -> Finding:
    P, h = sym.printed(), sym.hill()
    z = is_zero(P["p0"] - h["p0"], relative_to=h["p0"])
    opp = is_zero(P["p0"] + h["p0"])
    # the printed S is the printed p0 without its positive factor: the criterion inherits p0's sign
    inherits = is_zero(P["p0"] * chi / (2 * gamma * sp.exp(-d / chi)) - P["S"])
    rows = _criterion_rows()
    ev = (rf"The period mean of $-\gamma F(t)$, derived in SymPy, is $p_0={sp.latex(h['p0'])}$; the printed "
          rf"$p_0$ is {'exactly its negative' if opp else 'not its negative'}"
          + (" (nor does it follow from the printed forcing, whose mean has $-2\\pi\\chi\\sin$)" if opp else "")
          + rf". The printed $S$ {'is' if inherits else 'is not'} the printed $p_0$ divided by the positive factor "
          rf"$2\gamma e^{{-d/\chi}}/\chi$; the rule it gives matches the Floquet multipliers at "
          rf"{100 * rows[0.05]['printed']:.0f}% of the grid points at $\gamma=0.05$.")
    if z:
        return Finding("agrees", why="the printed p0 is the derived mean stiffness", evidence=ev)
    return Finding("substantive error" if inherits else "typo",
                   why="the sign of $p_0$ decides stability, and the printed criterion $S$ inherits the wrong sign"
                   if inherits else "the wrong sign does not reach the criterion",
                   corrected=r"p_0=+\sigma\frac{2\gamma e^{-d/\chi}}{\chi}(2\pi\chi\sin2\pi d+\cos2\pi d)",
                   evidence=ev)


@claim("hill-p", where="appendix AppStability, Hill equation", chapter=CH,
       route=LINEARISE + "; a time shift leaves Floquet multipliers unchanged",
       claim=r"$p(t)=-\sigma\frac{2\gamma e^{-d/\chi}}{\chi}(2\pi\chi\sin(2\pi(d-2t))+\cos(2\pi(2t-d)))$")
def hill_p() -> Finding:
    P, h = sym.printed(), sym.hill()
    z = is_zero(P["p_osc"] - h["p_osc_form"], relative_to=h["p_osc_form"])
    opp = is_zero(P["p_osc"] + h["p_osc_form"])
    shifted = is_zero(P["p_osc"] - h["p_osc_form"].subs(t, t + sp.Rational(1, 4)))
    ev = (rf"The zero-mean part of $-\gamma F(t)$ (the mean of $p$ is ${sp.latex(h['mean_p_osc'])}$) is "
          rf"{'exactly the negative of' if opp else 'not the negative of'} the printed $p(t)$. The printed $p(t)$ "
          rf"{'is' if shifted else 'is not'} the derived one a quarter period later, $p(t+\frac14)$; the stiffness "
          rf"has period $\frac12$, so this is a shift of the time origin, which leaves the Floquet multipliers of "
          rf"$\ddot x+\frac32\gamma\dot x+(p_0+p(t))\,x=0$ unchanged.")
    if z:
        return Finding("agrees", why="the printed p(t) is the derived one", evidence=ev)
    return Finding("typo" if shifted else "substantive error",
                   why="the printed sign of $p(t)$ is wrong, but a sign change of $p(t)$ is a quarter-period shift "
                       "of time and changes no stability result" if shifted else "the oscillating stiffness is wrong",
                   corrected=r"p(t)=\sigma\frac{2\gamma e^{-d/\chi}}{\chi}(\cos(2\pi(2t-d))-2\pi\chi\sin(2\pi(2t-d)))",
                   evidence=ev)


@claim("criterion-S", where="eq. (signofS_stability)", chapter=CH, route=FLOQUET,
       claim=r"unstable when $S(\sigma_2,d,\chi)=-\sigma_2[\cos(2\pi d)+2\pi\chi\sin(2\pi d)]<0$")
def criterion_S() -> Finding:
    rows = _criterion_rows()
    ok = rows[0.05]["printed"] > 0.99
    ev = r"Against the Floquet multipliers of the exact linearisation on a $25\times5$ grid of $(d,\chi)$: " + "; ".join(
        rf"for $\gamma={g:g}$ the derived rule picks the stable sign at {100 * r['derived']:.0f}% of the points, the "
        rf"printed rule at {100 * r['printed']:.0f}%" for g, r in rows.items()) + "."
    return Finding("agrees" if ok else "substantive error",
                   why="the printed rule picks the Floquet-stable sign" if ok else
                   "the printed inequality selects the unstable sign wherever it is applied",
                   corrected="" if ok else r"stable iff $\sigma_2[\cos(2\pi d)+2\pi\chi\sin(2\pi d)]>0$ (the printed "
                                           r"inequality selects the unstable sign)",
                   evidence=ev, numbers={str(g): r for g, r in rows.items()})


@claim("criterion-conclusions", where="section conclusions", chapter=CH, route=FLOQUET,
       claim=r"$-\sigma_2[\cos(2\pi d)+2\pi\chi\sin(2\pi d)]>0$ selects the stable sign")
def criterion_conclusions() -> Finding:
    small = _criterion_rows()[0.05]
    ok = small["printed"] > 0.99
    return Finding("agrees" if ok else "substantive error",
                   why="it picks the Floquet-stable sign" if ok else
                   "the conclusions restate the reversed criterion as the rule a flyer should follow",
                   corrected="" if ok else r"\sigma_2[\cos(2\pi d)+2\pi\chi\sin(2\pi d)]>0",
                   evidence=rf"The same test as for the criterion $S$: at $\gamma=0.05$ this inequality picks the "
                            rf"Floquet-stable sign at {100 * small['printed']:.0f}% of the grid points, its negation at "
                            rf"{100 * small['derived']:.0f}%.")


@claim("chi-crit", where="appendix AppStability and section StabilityMainText", chapter=CH,
       route="SymPy: zero set of the derived $S$", claim=r"$\chi_\mathrm{crit}(d)=-\frac{1}{2\pi}\cot(2\pi d)$")
def chi_crit() -> Finding:
    h, P = sym.hill(), sym.printed()
    z = is_zero(h["chi_crit"] - P["chi_crit"])
    return Finding("agrees" if z else "substantive error",
                   why="the zero set of $S$ does not depend on its overall sign" if z else "the exchange curve is wrong",
                   evidence=r"The zero set of $S$ does not depend on its overall sign; solving $S=0$ for $\chi$ gives "
                            rf"$\chi_\mathrm{{crit}}={sp.latex(h['chi_crit'])}$.")


@claim("exactly-one-stable", where="section StabilityMainText", chapter=CH, route=FLOQUET,
       claim="only one of the two sign choices is stable for any given $(d,\\chi)$")
def exactly_one_stable() -> Finding:
    rows = _criterion_rows()
    ok = rows[0.05]["exactly_one"] > 0.99
    return Finding(
        "agrees" if ok else "imprecise wording",
        why=r"at small $\gamma$, where it is stated, exactly one sign is Floquet-stable at every grid point" if ok else
        "both or neither sign is stable on part of the grid",
        evidence=r"The statement is made for $\gamma\lesssim1$, from the small-$\gamma$ criterion. Exactly one sign "
                 r"is Floquet-stable at " + ", ".join(rf"{100 * r['exactly_one']:.0f}% of the grid points at "
                                                      rf"$\gamma={g:g}$" for g, r in rows.items())
                 + r"; at finite $\gamma$ the exchange curves of the two signs separate slightly, leaving thin bands "
                   r"near $\chi_\mathrm{crit}$ where both signs are unstable (or both stable).")


@claim("appendix-d-sweep", where="appendix AppStability, figure numerical_stability", chapter=CH,
       route=FLOQUET + " and perturbed nonlinear runs (`perturbed_follower`)",
       claim=r"in phase stable for $d=0.1,\dots,0.4$, out of phase for $d=0.5,\dots,0.9$ ($\chi=1$, $\gamma=1,10$)")
def appendix_d_sweep() -> Finding:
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
        notes.append(rf"at $\gamma={g:g}$ in phase is Floquet-stable at $d=$ {nums(dvals[fl_in], 'g')} and out of "
                     rf"phase at {nums(dvals[fl_out], 'g')}; nonlinear runs ($\epsilon=10^{{-4}}$, $t\le10$, relative "
                     rf"tolerance $10^{{-8}}$) return to $d$ in phase at {nums(dvals[ret[:, 0]], 'g')} and out of "
                     rf"phase at {nums(dvals[ret[:, 1]], 'g')}")
    return Finding("agrees" if good else "substantive error",
                   why="Floquet multipliers and nonlinear runs give the stated signs at every $d$" if good else
                   "the computed stable signs differ from the stated ones",
                   evidence="A" + "; ".join(notes)[1:]
                            + ". This agrees with the derived sign of $S$ and contradicts the printed inequality.")


@claim("fig5a-colours", where="caption of figure StabilityDiagram (a)", chapter=CH, route=FLOQUET,
       claim=r"blue where $S/\sigma_2>0$ (in phase stable), red where $S/\sigma_2<0$ (out of phase stable)")
def fig5a_colours() -> Finding:
    P = sym.printed()
    dd, cc, F = _floquet_sets()
    D, Cg = np.meshgrid(dd, cc, indexing="ij")
    blue = sp.lambdify((sigma, d, chi), P["S"])(1, D, Cg) > 0   # caption: S / sigma_2 > 0 is blue = in phase stable
    frac = float(np.mean(blue == below_one(F[0.05][0])))
    ok = frac > 0.99
    return Finding(
        "agrees" if ok else "substantive error",
        why="the caption's rule marks the Floquet-stable regions" if ok else
        "with the printed $S$ the caption's rule marks in phase stable exactly where it is unstable",
        corrected="" if ok else r"in phase is stable where $\cos2\pi d+2\pi\chi\sin2\pi d>0$, i.e. where the "
                                r"printed $S/\sigma_2<0$",
        evidence=rf"With the printed $S$, $S/\sigma_2=-[\cos2\pi d+2\pi\chi\sin2\pi d]$; its positive region "
                 rf"coincides with the Floquet-stable in-phase region at {100 * frac:.0f}% of the grid points at "
                 rf"$\gamma=0.05$ (the colours are right only if $S/\sigma_2$ means the bracket without the minus).")


@claim("perturbation-sign", where="section StabilityMainText", chapter=CH,
       route=r"SymPy: the gap $X_1(0)-X_2(0)$ of the printed initial condition; symmetry of the runs under "
             r"$\epsilon\to-\epsilon$",
       claim=r"$X_2(0)=-d+\epsilon$ described as a follower 'at distance $d+\epsilon$'")
def perturbation_sign() -> Finding:
    eps = sp.Symbol("epsilon", real=True)
    gap = 0 - (-d + eps)                                  # X_1(0) = 0
    as_described = is_zero(gap - (d + eps))
    mirrored = is_zero(gap.subs(eps, -eps) - (d + eps))   # the runs use epsilon = +-1e-4: a relabelling
    ev = (rf"Since $X_1(0)=0$, $X_2(0)=-d+\epsilon$ is a gap ${sp.latex(gap)}$, "
          rf"{'the' if as_described else 'not the'} described $d+\epsilon$"
          + (r"; with $\epsilon\to-\epsilon$ it is, and since both signs of $\epsilon$ are run, the figure is "
             r"unaffected" if mirrored and not as_described else "")
          + r". The book starts from the gap $d+\epsilon$.")
    if as_described:
        return Finding("agrees", why="the initial condition is the described gap", evidence=ev)
    return Finding("notation" if mirrored else "substantive error",
                   why=r"$\epsilon$ enters with the opposite sign to the words, a relabelling since both signs are run"
                   if mirrored else "the initial condition is not the described one",
                   corrected=r"$X_2(0)=-(d+\epsilon)$ for a gap $d+\epsilon$", evidence=ev)


@claim("goldilocks-troughs", where="section StabilityMainText", chapter=CH,
       route="Floquet stability and the amplitudes $J_2$, $Q_2$ over 100 gaps (`goldilocks_zones`)",
       claim="the troughs of the amplitude curves lie close to the stability boundary, typically at the right "
             "edge of the goldilocks zones")
def goldilocks_troughs() -> Finding:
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
        msgs.append(f"{s.replace('-', ' ')}, the zone is $({iv[0]:.3f},{iv[1]:.3f})$ and the amplitude trough at "
                    f"$d={trough:.3f}$, {'beyond' if dist > 0 else 'inside'} the right edge by ${abs(dist):.3f}$")
    return Finding("agrees" if close else "imprecise wording",
                   why="each trough lies within a tenth of the zone's width of its right edge" if close else
                   "the troughs are not at the right edges",
                   evidence=r"For $J_2$, $Q_2$ at $\gamma=0.1$, $\chi=1$ (zones: Floquet-stable with amplitude "
                            r"below 1): " + "; ".join(msgs) + ".")
