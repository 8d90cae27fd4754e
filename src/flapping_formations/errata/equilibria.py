"""Checks of the emergent equilibrium spacings (section connectionEqmDist)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp

from .compare import is_zero
from .prose import nums as numbers_tex
from .registry import Finding, claim
from ..analysis.equilibria import emergent_orbit, equilibrium_branches, equilibrium_spacings
from ..analysis.separation import limit_flapping, separation_flapping
from ..analysis.solo import solve_leader
from ..symbolic import chi, gamma, t
from ..symbolic import stability as sym

CH = "equilibria"
D = sym.Delta
AVERAGED = r"SymPy: period mean of the follower's thrust $2\gamma B^2$ for prescribed flapping $\cos2\pi t$"
STEP_TOL = 1e-3      # neighbour-to-neighbour phase steps below this count as gone
FEW = 10             # "the first few followers": the steps must be gone by this flyer


@lru_cache(maxsize=1)
def _d_star() -> float:
    """The in-phase root near 1.227 at chi = 1 (third root of cos 2 pi d = e^{-d}/2)."""
    return float(equilibrium_spacings(1.0, 1.5, "in-phase").d_star[2])


def _condition_claim(phase, key, label):
    sgn = "" if phase == "in" else "-"

    @claim(f"equilibrium-{phase}-phase", where=f"eq. ({label})", chapter=CH, route=AVERAGED,
           claim=rf"$\cos(2\pi d^*)={sgn}\frac12e^{{-d^*/\chi}}$")
    def check() -> Finding:
        E, P = sym.emergent(), sym.printed()
        ratio = sp.simplify(E[phase]["condition"] / P[key])
        ok = bool(ratio.is_constant()) and ratio != 0
        return Finding("agrees" if ok else "substantive error",
                       why="its zeros are those of the mean interaction thrust" if ok else
                       "its zeros are not those of the mean interaction thrust",
                       evidence=rf"The period mean of $2\gamma B^2$ minus the solo thrust $\gamma$, with "
                                rf"$V_2={sgn}\cos2\pi t$ and a constant delay $\Delta$, is "
                                rf"${sp.latex(E[phase]['interaction'])}$; its zeros "
                                rf"{'are' if ok else 'are not'} those of the printed condition (the ratio of the two "
                                rf"is ${sp.latex(ratio)}$).")
    return check


_condition_claim("in", "condition_in", "transcendentalS")
_condition_claim("out", "condition_out", "transcendentalSout")


@claim("B2-thrust", where="eq. (B2stableDist)", chapter=CH,
       route=r"SymPy: the printed $B_2$ and its printed expansion against the model's "
             r"$B_n=V_n-V_{n-1}(s)e^{-(t-s)/\chi}$ with a constant delay",
       claim=r"$B_2=2\gamma\left(V_2(t)-V_1(t-\Delta t)e^{-\Delta t/\chi}\right)^2=2\gamma\big(\tfrac12+\dots\big)$")
def thrust_B2() -> Finding:
    cos = sp.cos
    z = sp.exp(-D / chi)
    V = lambda s: cos(2 * sp.pi * s)  # noqa: E731   (V_1 = V_2 = cos 2 pi t, as the section prescribes)
    model_B = V(t) - V(t - D) * z                     # the model's B_2 (effective flapping velocity)
    printed = 2 * gamma * (V(t) - V(t - D) * z) ** 2  # first line of eq. (B2stableDist)
    expansion = 2 * gamma * (sp.Rational(1, 2) + z**2 / 2 - cos(2 * sp.pi * D) * z + cos(4 * sp.pi * t) / 2
                             + cos(4 * sp.pi * (t - D)) * z**2 / 2 - cos(4 * sp.pi * (t - D / 2)) * z)
    is_velocity = is_zero(printed - model_B)
    is_thrust = is_zero(printed - 2 * gamma * model_B**2)
    expansion_ok = is_zero(expansion - 2 * gamma * model_B**2)
    yes = lambda b: "equals" if b else "differs from"  # noqa: E731
    ev = (rf"The printed $B_2$ {yes(is_velocity)} the model's $B_2=V_2-V_1(t-\Delta)e^{{-\Delta/\chi}}$ and "
          rf"{yes(is_thrust)} the thrust per unit mass $2\gamma B_2^2$ of eq. (undotopen) ({is_thrust.route} zero "
          rf"test); the printed expansion {yes(expansion_ok)} $2\gamma B_2^2$ ({expansion_ok.route})"
          + (", so the mean thrust and the transcendental conditions built on it are right." if expansion_ok else "."))
    nums = dict(is_velocity=bool(is_velocity), is_thrust=bool(is_thrust), expansion_ok=bool(expansion_ok))
    if is_velocity:
        return Finding("agrees", why="the symbol means what it means elsewhere", evidence=ev, numbers=nums)
    if is_thrust and expansion_ok:
        return Finding("notation", why=r"here $B_2$ names the thrust $2\gamma B_2^2$, elsewhere $B_n$ is the "
                                       "effective flapping velocity; every formula that follows is right",
                       corrected=r"2\gamma B_2^2=2\gamma\left(V_2(t)-V_1(t-\Delta t)e^{-\Delta t/\chi}\right)^2",
                       evidence=ev, numbers=nums)
    return Finding("substantive error", why="the printed thrust or its expansion is not the model's", evidence=ev,
                   numbers=nums)


@claim("equilibrium-amplitude-one", where="section connectionEqmDist", chapter=CH, route=AVERAGED,
       claim=r"the same conditions follow from $|J_\infty|=1$ and $|Q_\infty|=1$")
def amplitude_one() -> Finding:
    E = sym.emergent()
    ok = E["in"]["same_as_amplitude"] and E["out"]["same_as_amplitude"]
    return Finding("agrees" if ok else "substantive error",
                   why=r"$|1\mp\zeta|^2-1$ is the mean interaction thrust divided by $\gamma$, identically" if ok
                   else "the amplitude condition and the thrust condition differ",
                   evidence=r"With $\zeta=e^{-\Delta(1/\chi+2\pi i)}$, $|1-\zeta|^2-1$ and $|1+\zeta|^2-1$ "
                            + ("equal" if ok else "do not both equal") + r" the in- and out-of-phase interaction "
                            r"thrust divided by $\gamma$, identically (SymPy). The amplitude formulas use "
                            r"$\tilde d=d/(1+C)$ where the thrust uses the delay; the two agree at the order kept.")


@claim("equilibrium-d-star", where="figure EmergentEquilibriumDistances", chapter=CH,
       route="bracketing and Brent's method on the derived condition (`equilibrium_spacings`)",
       claim=r"$d^*\approx1.227$ at $\chi=1$ (a stable in-phase root)")
def d_star() -> Finding:
    roots = equilibrium_spacings(1.0, 2.0, "in-phase").d_star
    near = float(roots[np.argmin(np.abs(roots - 1.227))])
    ok = abs(near - 1.227) < 5e-4
    return Finding("agrees" if ok else "substantive error", why="the root rounds to the printed 1.227" if ok else
                   "no root is at 1.227",
                   evidence=rf"The root of $\cos2\pi d=\frac12e^{{-d}}$ nearest 1.227, by bracketing and Brent's "
                            rf"method, is $d^*={near:.6f}$.",
                   numbers=dict(d_star=near))


@claim("equilibrium-branch-stability", where="section connectionEqmDist, figure EmergentEquilibriumDistances(a)",
       chapter=CH, route=r"sign of the restoring slope of the mean thrust on 120 values of $\chi$; exact periodic "
                         r"orbits by Newton shooting with Floquet multipliers (`emergent_orbit`)",
       claim="branch stability (solid/dotted) 'based on the stability analysis' of section StabilityMainText")
def branch_stability() -> Finding:
    chis = np.geomspace(0.05, 20, 120)
    agree = total = 0
    for ph in ("in-phase", "out-of-phase"):
        br = equilibrium_branches(chis, 3.0, ph, n_grid=1000)
        Dd, Rr, Ss = br.d_star, br.restoring, br.S_stable
        m = ~np.isnan(Dd)
        agree += int(np.sum(Rr[m] == Ss[m]))
        total += int(np.sum(m))
    L = solve_leader(0.1)
    rows, exact_ok = [], True
    for ph in ("in-phase", "out-of-phase"):
        sp_ = equilibrium_spacings(1.0, 1.5, ph)
        for ds, rst in zip(sp_.d_star, sp_.restoring):
            o = emergent_orbit(L, 1.0, ph, ds)
            exact_ok &= bool(o.stable == rst)
            rows.append(rf"{ph.replace('-', ' ')} at $d^*={ds:.4f}$ the averaged slope is "
                        rf"{'restoring' if rst else 'not restoring'} and the exact orbit at $\gamma=0.1$ has the gap "
                        rf"${o.mean_gap:.4f}$ and $\max|\mu|={np.max(np.abs(o.multipliers)):.4f}$")
    pr = equilibrium_spacings(1.0, 1.5, "in-phase")
    ok = agree == total and exact_ok
    return Finding(
        "agrees" if ok else "substantive error",
        why="the $S$ labels coincide with the restoring slope and with the exact orbits' multipliers" if ok else
        "the labels disagree with the exact orbits",
        evidence=(rf"The criterion $S$ is derived for separation-preserving flapping, not for prescribed flapping "
                  rf"$\cos2\pi t$; the relevant test is the sign of the derivative in $\Delta$ of the mean "
                  rf"interaction thrust, proportional at a root to $2\pi\chi\sin4\pi d^*-1-\cos4\pi d^*$. On "
                  rf"{total} branch points ($\chi$ from 0.05 to 20, $d^*<3$) the two labels coincide at {agree}, so the "
                  rf"figure is right with the corrected sign of $S$ (with the printed 'unstable when $S<0$' the "
                  rf"in-phase root ${pr.d_star[2]:.3f}$ would be unstable). Exact periodic orbits: "
                  + "; ".join(rows) + "."))


def phase_lag_frames(gamma_value: float = 1.315, n_flyers: int = 40, chi_value: float = 1.0) -> dict:
    """First-harmonic phases of the in-phase V_n at the gap d* in the two frames.

    Returns ``d_star``, ``leader`` (phase of V_n relative to V_1, n = 2..N), ``neighbour`` (relative to V_{n-1}),
    ``limit`` (of the n -> oo limit relative to V_1) and ``arg_J`` (the small-gamma limit arg J_inf).
    """
    ds = _d_star()
    L = solve_leader(gamma_value)
    c = separation_flapping(L, ds, chi_value, n_flyers, "in-phase").fourier(1)[:, 1]
    lim = limit_flapping(L, ds, chi_value, "in-phase").fourier(1)[1]
    zeta = np.exp(-ds * (1 / chi_value + 2j * np.pi))
    return dict(d_star=ds, leader=np.angle(c[1:] / c[0]), neighbour=np.angle(c[1:] / c[:-1]),
                limit=float(np.angle(lim / c[0])), arg_J=float(np.angle(1 / (1 - zeta))),
                abs_one_minus_zeta=float(abs(1 - zeta)))


@claim("equilibrium-phase-lag", where="section connectionEqmDist, figure EmergentEquilibriumDistances(b)",
       chapter=CH, route="exact separation-preserving orbits of 40 flyers at $d^*$ (`separation_flapping`, "
                         "`limit_flapping`): first-harmonic phases relative to the leader and to the upstream neighbour",
       claim="while $V_n$ for large $n$ matches the leader's flapping in amplitude, a small phase shift is present for "
             "the first few followers, attributed to leader-edge effects and to the approximations behind the "
             "transcendental conditions")
def phase_lag() -> Finding:
    fr = {g: phase_lag_frames(g) for g in (1.315, 0.02)}
    a = fr[1.315]
    big = np.nonzero(np.abs(a["neighbour"]) >= STEP_TOL)[0]
    gone_from = int(big[-1]) + 3 if big.size else 2            # first flyer n after which every step is < STEP_TOL
    steps_fade = gone_from <= FEW
    offset = float(a["leader"][-1])
    persists = abs(offset) > 0.1
    set_by_leader = abs(offset - a["limit"]) < 1e-3 and abs(fr[0.02]["leader"][-1] - fr[0.02]["arg_J"]) < 0.02
    ev = (rf"At $d^*={a['d_star']:.6f}$, $\chi=1$, $\gamma=1.315$ (40 flyers). Relative to the leader the "
          rf"first-harmonic phase of $V_n$ is " + numbers_tex(a["leader"][:5], ".3f") + rf", …, ${offset:.4f}$ rad at "
          rf"$n=40$ (the limit $n\to\infty$ gives ${a['limit']:.4f}$): every follower lags by about the same amount, "
          rf"and the lag does not fade. Relative to the upstream neighbour the steps are "
          + numbers_tex(a["neighbour"][:5], "+.4f") + rf" rad for $n=2,\dots,6$ and below $10^{{{int(np.log10(STEP_TOL))}}}$ "
          rf"from $n={gone_from}$ on: neighbour to neighbour the shift is confined to the first few followers, and "
          rf"deep in the chain neighbours flap identically, as the equilibrium picture requires "
          rf"($|1-\zeta|={a['abs_one_minus_zeta']:.6f}$ at $d^*$, with $\zeta=e^{{-d^*(1/\chi+2\pi i)}}$). The "
          rf"common offset is set by the leader, which has no upstream wake ($B_1=V_1$): $V_\infty=V_1/(1-\zeta)$ at "
          rf"small $\gamma$, and $\arg J_\infty={a['arg_J']:.4f}$; at $\gamma=0.02$ the lag at $n=40$ is "
          rf"${fr[0.02]['leader'][-1]:.4f}$, so the remaining ${abs(offset - a['arg_J']):.3f}$ rad at "
          rf"$\gamma=1.315$ is an effect of finite $\gamma$, which the transcendental condition cannot see: it "
          rf"matches only the mean thrust, not the thrust at every instant.")
    nums = dict(arg_J=a["arg_J"], offset=offset, limit=a["limit"], gone_from=gone_from,
                neighbour=[float(v) for v in a["neighbour"]], leader=[float(v) for v in a["leader"]])
    if steps_fade and not persists:
        return Finding("agrees", why="the shift fades in both frames", evidence=ev, numbers=nums)
    if steps_fade and set_by_leader:
        return Finding(
            "imprecise wording",
            why=r"'a phase shift for the first few followers' is true neighbour to neighbour, but relative to the "
                r"leader every follower lags by about $\arg J_\infty$, an offset set by the leader edge as the paper "
                r"says",
            corrected=(f"neighbour to neighbour the phase steps fade within the first {gone_from} flyers; relative "
                       f"to the leader every follower lags by about $\\arg J_\\infty(d^*)\\approx{a['arg_J']:.2f}$ rad"),
            evidence=ev, numbers=nums)
    return Finding("substantive error", why="the neighbour-to-neighbour phase steps do not fade down the chain",
                   evidence=ev, numbers=nums)
