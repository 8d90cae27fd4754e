"""Tables of unequal flyers (the unequal-flyers chapter): fleet flappings, closed-loop runs and passive-fleet ensembles.

Each function takes the result objects a chapter computed and returns a numbered table
(:func:`flapping_formations.plotting.tables.table`) or, for :func:`growth_text`, the words of one cell.
"""

from __future__ import annotations

import numpy as np

from .tables import table

__all__ = ["flyer_table", "gap_samples", "strategy_table", "growth_text", "cohesion_table"]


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


def gap_samples(run, per_period: int = 50) -> np.ndarray:
    """The gaps of a chain run at ``per_period`` samples per period over the whole run, shape (N - 1, n_t)."""
    return run.gaps(np.linspace(0, run.t_end, int(per_period * run.t_end) + 1))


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
