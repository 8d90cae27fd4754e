"""Tables, equations and quoted numbers of unequal flyers (the unequal-flyers chapter): fleet flappings,
closed-loop runs and passive-fleet ensembles.

Each function takes the result objects a chapter computed and returns a numbered table
(:func:`flapping_formations.plotting.tables.table`), a display equation, the evidence of a claim
(``*_evidence``, ``growth_text``) or the numbers a paragraph quotes (``*_values``: a dict for ``glue``).
"""

from __future__ import annotations

import numpy as np

from .figures import number
from .tables import table

__all__ = ["follower_equations", "bound_values", "bound_evidence", "flyer_table", "steady_values", "steady_evidence",
           "gap_samples", "gap_changes", "strategy_values", "strategy_table", "growth_text", "growth_evidence",
           "cohesion_evidence", "cohesion_table", "cohesion_values"]


def _md(text: str):
    from IPython.display import Markdown
    return Markdown(text)


def follower_equations(follower: dict, D):
    r"""The follower's :math:`B_n^2` and the :math:`\gamma_n` at which it vanishes (one display equation).

    ``follower`` is :func:`flapping_formations.symbolic.fleets.follower`, ``D`` the drag symbol :math:`B_n^2` is
    collected in.
    """
    import sympy as sp
    from IPython.display import Math
    return Math(r"\begin{gathered}B_n^2=" + sp.latex(sp.collect(follower["B2"], D)) + r",\\ B_n^2=0\ \text{at}\ \gamma_n="
                + sp.latex(follower["gamma_min"]) + r"\end{gathered}")


def bound_values(bound) -> dict:
    """The numbers the chapter quotes from a :class:`~flapping_formations.beyond.fleets.MassBound`, for ``glue``."""
    return {"gamma1": float(bound.gamma1), "bound": float(bound.bound), "refused": "refused" if bound.refused else "accepted",
            "q_min": _md(number(bound.q_min, 2))}


def bound_evidence(bound) -> str:
    r"""The bound against :math:`\gamma_1` and whether a slightly heavier follower is refused."""
    return f"bound {bound.bound:.15g} for $\\gamma_1={bound.gamma1:g}$; $\\gamma_1(1-10^{{-9}})$ refused: {bound.refused}"


def flyer_table(unequal, equal, *, name: str, caption: str):
    r"""Per flyer: :math:`\gamma_n`, :math:`\|V_n\|_2` of the unequal fleet and of the equal chain, mean thrust.

    ``unequal`` is a :class:`~flapping_formations.analysis.fleet_flapping.FleetFlapping` (with ``gammas``),
    ``equal`` the separation-preserving flapping of the same chain with every flyer of the leader's mass.
    """
    if unequal.n_flyers != equal.n_flyers:
        raise ValueError(f"unequal and equal must have the same n_flyers; got {unequal.n_flyers} and {equal.n_flyers}")
    rows = ["| flyer $n$ | $\\gamma_n$ | $\\lVert V_n\\rVert_2$, this fleet | $\\lVert V_n\\rVert_2$, equal chain | "
            "$\\langle T(B_n)\\rangle$ |", "|---|---|---|---|---|"]
    rms_u, rms_e, mt = unequal.rms(), equal.rms(), unequal.mean_thrust()
    for n in range(unequal.n_flyers):
        rows.append(f"| {n + 1} | {unequal.gammas[n]:g} | {rms_u[n]:.5f} | {rms_e[n]:.5f} | {mt[n]:.12f} |")
    return table(rows, name=name, caption=caption)


def steady_values(parts) -> dict:
    """The numbers the chapter quotes from a :class:`~flapping_formations.beyond.fleets.SteadyParts`, for ``glue``:
    branches, the smallest steady part of a lighter follower, its share of the flapping (%) and the first
    follower's mean."""
    light = parts.lighter
    return {"n_branch": int(parts.signs.shape[0]), "floor": parts.floor,
            "share_lo": 100 * float(parts.share[light].min()), "share_hi": 100 * float(parts.share[light].max()),
            "mean2": float(parts.mean[1])}


def steady_evidence(parts) -> str:
    """The smallest steady part of a lighter follower over every branch."""
    return (f"smallest $|\\langle V_n\\rangle|$ over the {parts.signs.shape[0]} branches and the lighter followers: "
            f"{parts.floor:.4f}")


def gap_samples(run, per_period: int = 50) -> np.ndarray:
    """The gaps of a chain run at ``per_period`` samples per period over the whole run, shape (N - 1, n_t)."""
    return run.gaps(np.linspace(0, run.t_end, int(per_period * run.t_end) + 1))


def gap_changes(runs: dict, d) -> dict:
    """Per strategy (name -> closed-loop run started at the gap ``d``): the largest change of any gap."""
    return {label: float(np.max(np.abs(gap_samples(r) - d))) for label, r in runs.items()}


def strategy_values(changes: dict) -> dict:
    """The better strategy of :func:`gap_changes`, its largest gap change and the other's, for ``glue``."""
    best = min(changes, key=changes.get)
    return {"best": best, "best_drift": changes[best], "worst_drift": max(changes.values())}


def strategy_table(runs: dict, d, *, name: str, caption: str):
    """Per strategy (name -> closed-loop SimulationResult started at the gap ``d``): outcome, largest gap change
    and the gaps at the end."""
    rows = ["| zero-mean strategy | outcome | largest gap change | gaps at the end |", "|---|---|---|---|"]
    for label, r in runs.items():
        G = gap_samples(r)
        rows.append(f"| {label} | {r.outcome.value} at $t={r.t_end:g}$ | {float(np.max(np.abs(G - d))):.3f} | "
                    + ", ".join(f"{g:.3f}" for g in G[:, -1]) + " |")
    return table(rows, name=name, caption=caption)


def growth_text(ensemble, i: int) -> str:
    """Growth per flyer of spread ``i`` of a fleet ensemble with its 95 % interval (``n/a`` if not estimated)."""
    if not np.isfinite(ensemble.growth[i]):
        return "n/a"
    return f"{ensemble.growth[i]:.3f} [{ensemble.growth_low[i]:.3f}, {ensemble.growth_high[i]:.3f}]"


def growth_evidence(ensemble) -> str:
    """The growth per flyer with its interval at every spread where it was estimated."""
    return "; ".join(f"$\\sigma={ensemble.sigma[i]:g}$: {growth_text(ensemble, i)}" for i in ensemble.estimated)


def cohesion_evidence(ensemble, i0: int, i1: int) -> str:
    """The cohesive fractions and their intervals at spreads ``i0`` and ``i1``."""
    E = ensemble
    return (f"cohesive {E.fraction[i0]:.3f} [{E.low[i0]:.3f}, {E.high[i0]:.3f}] at $\\sigma={E.sigma[i0]:g}$, "
            f"{E.fraction[i1]:.3f} [{E.low[i1]:.3f}, {E.high[i1]:.3f}] at $\\sigma={E.sigma[i1]:g}$ ({E.n_members} chains each)")


def cohesion_values(masses, amplitudes, i0: int, i1: int) -> dict:
    r"""The numbers and words the chapter's answer quotes, for ``glue``.

    ``masses`` and ``amplitudes`` are the ensembles spreading :math:`\ln\gamma_n` and :math:`\ln a_n`; ``i0`` and
    ``i1`` the spreads of the masses compared.  Keys: the verdict (``destabilises``, ``stabilises`` or ``does not
    measurably change``, by disjoint intervals), the cohesive fraction and interval ``f``, ``lo``, ``hi`` suffixed
    ``0`` and ``1`` (the two spreads), ``a`` and ``g`` (amplitudes and masses at the first spread ``s0`` both
    ensembles have), ``sigma1``, ``members`` and ``where``: a sentence on the flyer whose gap failed first (empty
    when no chain failed).
    """
    E = masses
    drop, rise = E.high[i1] < E.low[i0], E.low[i1] > E.high[i0]
    out = {"verdict": "destabilises" if drop else "stabilises" if rise else "does not measurably change"}
    s0 = next(s for s in amplitudes.sigma if s in E.sigma)
    ia, ig = int(np.flatnonzero(amplitudes.sigma == s0)[0]), int(np.flatnonzero(E.sigma == s0)[0])
    for tag, ens, i in (("0", E, i0), ("1", E, i1), ("a", amplitudes, ia), ("g", E, ig)):
        out.update({f"{k}{tag}": float(a[i]) for k, a in (("f", ens.fraction), ("lo", ens.low), ("hi", ens.high))})
    failed = E.event_flyer[~E.cohesive]
    where = (f" Where a chain failed, the first gap to close or double was that of flyer {int(np.median(failed))} "
             f"(median over the {failed.size} failed chains; flyers 2 to {E.parameters['n_flyers']})." if failed.size else "")
    return dict(out, s0=float(s0), sigma1=float(E.sigma[i1]), members=E.n_members, where=where)


def cohesion_table(ensembles, labels, *, name: str, caption: str):
    """Per ensemble and spread: cohesive chains, their 95 % interval, collisions / break-ups, growth per flyer.

    ``ensembles`` are :class:`~flapping_formations.beyond.fleets.FleetEnsemble` results, ``labels`` what each spreads.
    """
    rows = ["| spread of | $\\sigma$ | cohesive | 95 % interval | collisions / break-ups | growth per flyer [95 %] |",
            "|---|---|---|---|---|---|"]
    for E, what in zip(ensembles, labels):
        for i, s in enumerate(E.sigma):
            k, col = int(E.cohesive[i].sum()), int(E.collision[i].sum())
            rows.append(f"| {what} | {s:g} | {k} / {E.n_members} | [{E.low[i]:.3f}, {E.high[i]:.3f}] | {col} / "
                        f"{E.n_members - k - col} | {growth_text(E, i)} |")
    return table(rows, name=name, caption=caption)
