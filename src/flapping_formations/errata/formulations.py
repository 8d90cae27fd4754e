"""Checks of the model's two formulations (section 2: delay equations and iterative ODEs)."""

from __future__ import annotations

import numpy as np

from .prose import num
from .registry import Finding, claim
from ..model.flapping import Flapping
from ..analysis.separation import separation_flapping
from ..solvers.simulation import compare_formulations, simulate
from ..analysis.solo import solve_leader

CH = "formulations"
_AGREE = 1e-9      # both formulations at rtol 1e-12 must agree in every gap to this
ROUTE = "both formulations run independently on their engines (the delay engine: the method of steps; the iterative " \
        "engine: DOP853 flyer by flyer with Newton inversion of the dense output), at relative tolerance $10^{-12}$"


@claim("formulations_equivalent", where="§2.1–2.2 (eqs. for $(X_n,U_n,t_n)$ and the iterative ODEs)", chapter=CH,
       route=ROUTE,
       claim="The delay-differential system for $(X_n,U_n,t_n)$ can be written as ordinary differential equations "
             "solved flyer after flyer, with $t_n(t)=X_{n-1}^{-1}(X_n(t))$")
def equivalence() -> Finding:
    L = solve_leader(1.0)
    pair = compare_formulations(L, Flapping.cosine(), 2, 10.0, gaps=0.8, rtol=1e-12)
    sep = separation_flapping(L, 0.3, 1.0, 6)
    chain = compare_formulations(L, sep, 6, 3.0, gaps=0.3, rtol=1e-12, target_gap=0.3, n_samples=151)
    diff = max(float(np.max(pair.max_difference)), float(np.max(chain.max_difference)))
    ok = diff < _AGREE
    return Finding("agrees" if ok else "substantive error",
                   why=f"the two formulations agree in every gap to {num(_AGREE, '.0e')}" if ok else
                   "the formulations differ",
                   evidence=f"The largest difference in a gap is {num(diff, '.1e')}, for two flyers over 10 periods "
                            f"and a six-flyer separation-preserving chain over 3 periods.",
                   numbers={"max_gap_difference": diff})


@claim("formulations_tn_equation", where="§2.1, equation for $\\dot t_n$", chapter=CH, route=ROUTE,
       claim=r"$\dot t_n(t)=U_n(t)/U_{n-1}(t_n(t))$, from the chain rule applied to $X_{n-1}(t_n(t))=X_n(t)$")
def tn_equation() -> Finding:
    L = solve_leader(1.0)
    runs = {f: simulate(L, Flapping.cosine(), 3, 3.0, gaps=[0.4, 0.6], U0=1.03 * L.U0, formulation=f,
                        rtol=1e-12, atol=1e-14) for f in ("iterative", "delay")}
    T = min(r.t_end for r in runs.values())
    tt = np.linspace(0.0, T, 121)
    dt = float(np.max(np.abs(runs["delay"].earlier_times(tt) - runs["iterative"].earlier_times(tt))))
    ok = dt < _AGREE
    return Finding("agrees" if ok else "substantive error",
                   why="$t_n$ integrated from this equation (delay engine) equals $t_n$ found by inversion "
                       "(iterative engine)" if ok else
                   "the integrated $t_n$ drifts from the inverted one",
                   evidence=(f"$t_n$ integrated from this equation (the delay engine) and $t_n$ found by inverting "
                             f"$X_{{n-1}}$ (the iterative engine) differ by at most {num(dt, '.1e')} over $t\\in[0,{T:.3g}]$ "
                             f"for three flyers started 3% faster than the leader."),
                   numbers={"max_tn_difference": dt})
