"""Checks of the emergent equilibrium spacings (section connectionEqmDist)."""

from __future__ import annotations

import numpy as np
import sympy as sp

from . import Check
from ..equilibria import emergent_orbit, equilibrium_branches, equilibrium_spacings
from ..separation import limit_flapping, separation_flapping
from ..solo import solve_leader
from ..symbolic import chi
from ..symbolic import stability as sym

CH = "equilibria"


def checks() -> list[Check]:
    P = sym.printed()
    E = sym.emergent()
    D = sym.Delta
    out = []
    for phase, key, label in (("in", "condition_in", "transcendentalS"), ("out", "condition_out", "transcendentalSout")):
        ratio = sp.simplify(E[phase]["condition"] / P[key])
        sgn = "" if phase == "in" else "-"
        out.append(Check(
            key=f"equilibrium-{phase}-phase", where=f"eq. ({label})",
            claim=rf"$\cos(2\pi d^*)={sgn}\frac12e^{{-d^*/\chi}}$",
            verdict="agrees" if ratio.is_constant() and ratio != 0 else "differs",
            evidence=f"Period mean of 2 gamma B^2 minus the solo thrust gamma, with V_2 = {sgn or '+'}cos 2 pi t and a "
                     f"constant delay Delta: {sp.sstr(E[phase]['interaction'])}; its zeros are those of the printed "
                     f"condition (ratio {sp.sstr(ratio)}).", chapter=CH))
    ok = E["in"]["same_as_amplitude"] and E["out"]["same_as_amplitude"]
    out.append(Check(
        key="equilibrium-amplitude-one", where="section connectionEqmDist",
        claim=r"the same conditions follow from $|J_\infty|=1$ and $|Q_\infty|=1$",
        verdict="agrees" if ok else "differs",
        evidence="With zeta = exp(-Delta(1/chi + 2 pi i)), |1 - zeta|^2 - 1 and |1 + zeta|^2 - 1 equal the in- and "
                 "out-of-phase interaction thrust divided by gamma, identically (SymPy). The amplitude formulas use "
                 "d~ = d/(1+C) where the thrust uses the delay; the two agree at the order kept.", chapter=CH))
    roots = equilibrium_spacings(1.0, 2.0, "in-phase").d_star
    near = float(roots[np.argmin(np.abs(roots - 1.227))])
    out.append(Check(
        key="equilibrium-d-star", where="figure EmergentEquilibriumDistances",
        claim=r"$d^*\approx1.227$ at $\chi=1$ (a stable in-phase root)",
        verdict="agrees" if abs(near - 1.227) < 5e-4 else "differs",
        evidence=f"Root of cos(2 pi d) = exp(-d)/2 by bracketing and Brent's method: d* = {near:.6f}.",
        chapter=CH, numbers=dict(d_star=near)))
    # --- branch stability: S criterion vs restoring slope vs exact periodic orbits -----------------
    chis = np.geomspace(0.05, 20, 120)
    agree = 0
    total = 0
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
            rows.append(f"{ph} d* = {ds:.4f}: averaged slope {'restoring' if rst else 'not restoring'}, exact orbit "
                        f"at gamma = 0.1 has gap {o.mean_gap:.4f} and max|mu| = {np.max(np.abs(o.multipliers)):.4f}")
    # with the printed inequality (unstable when S < 0) the labels would be the opposite
    pr = equilibrium_spacings(1.0, 1.5, "in-phase")
    out.append(Check(
        key="equilibrium-branch-stability", where="section connectionEqmDist, figure EmergentEquilibriumDistances(a)",
        claim="branch stability (solid/dotted) 'based on the stability analysis' of section StabilityMainText",
        verdict="agrees" if agree == total and exact_ok else "differs",
        evidence=(f"The S criterion is derived for separation-preserving flapping, not for prescribed cos 2 pi t; the "
                  f"relevant test is the sign of d/dDelta of the mean interaction thrust, proportional at a root to "
                  f"2 pi chi sin(4 pi d*) - 1 - cos(4 pi d*). On {total} branch points (chi from 0.05 to 20, d* < 3) "
                  f"the two labels coincide at {agree}, so the figure is right with the corrected sign of S (with the "
                  f"printed 'unstable when S < 0' the in-phase root {pr.d_star[2]:.3f} would be unstable). Exact "
                  f"periodic orbits: " + "; ".join(rows) + "."),
        chapter=CH))
    # --- phase lag of V_n at d* (figure EmergentEquilibriumDistances(b)) ---------------------------
    ds = float(equilibrium_spacings(1.0, 1.5, "in-phase").d_star[2])
    lags = {}
    for g in (1.315, 0.02):
        Lg = solve_leader(g)
        c = separation_flapping(Lg, ds, 1.0, 10, "in-phase").fourier(1)[:, 1]
        lags[g] = (np.angle(c[1:] / c[0]), float(np.angle(limit_flapping(Lg, ds, 1.0, "in-phase").fourier(1)[1] / c[0])))
    z = np.exp(-ds * (1 + 2j * np.pi))
    arg_J = float(np.angle(1 / (1 - z)))
    persists = all(abs(v[0][-1]) > 0.5 * abs(v[0][0]) for v in lags.values())
    out.append(Check(
        key="equilibrium-phase-lag", where="section connectionEqmDist, figure EmergentEquilibriumDistances(b)",
        claim="a small phase shift is present for the first few followers, attributed to leader-edge effects and to "
              "the approximations behind the transcendental conditions",
        verdict="differs" if persists else "agrees",
        corrected=r"\text{every follower lags by about }\arg J_\infty(d^*)\approx%.3f\text{ rad; the lag is exact at "
                  r"small }\gamma\text{ and does not fade down the chain}" % arg_J,
        evidence=(f"First-harmonic phase of V_n relative to V_1 at d* = {ds:.4f}, chi = 1: at gamma = 1.315, n = 2..10: "
                  + ", ".join(f"{v:.3f}" for v in lags[1.315][0]) + f" rad (limit {lags[1.315][1]:.3f}); at gamma = "
                  f"0.02: n = 2: {lags[0.02][0][0]:.3f}, n = 10: {lags[0.02][0][-1]:.3f}, limit {lags[0.02][1]:.3f}. "
                  f"The small-gamma limit amplitude J_inf = 1/(1 - zeta) has |J_inf| = 1 at d* but arg J_inf = "
                  f"{arg_J:.4f}: the shift is part of the exact separation-preserving flapping, not an edge effect "
                  f"or an artefact of the averaging."),
        chapter=CH, numbers=dict(arg_J=arg_J)))
    return out
