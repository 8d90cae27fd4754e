r"""Figures and tables of the pair's stability (the stability chapter): which sign is stable, and where it pays.

Each function takes what the chapter computed -- perturbed nonlinear runs, Floquet maps
(:class:`~flapping_formations.analysis.floquet.FloquetMap`), the small-:math:`\gamma` criterion on a grid,
goldilocks zones and maps (:mod:`flapping_formations.analysis.strategies`) -- and returns a
:class:`~flapping_formations.plotting.style.Plot` or a numbered table
(:func:`flapping_formations.plotting.tables.table`).  The exchange curve :math:`\chi_{\rm crit}(d)` is
handed in as a callable (the chapter's ``symbolic.numeric("chi_crit")``; this layer does not import SymPy).
"""

from __future__ import annotations

import numpy as np

from ..numerics.neutral import below_one
from .style import COLORS, Plot
from .tables import table

__all__ = ["sign_code", "pair_outcome_table", "sign_maps", "agreement_text", "stability_diagram", "goldilocks_table",
           "goldilocks_map"]

_BOTH = "#7b3294"


def sign_code(stable_in, stable_out):
    """0 where neither sign is stable, 1 in phase only, 2 out of phase only, 3 both (the colours of the maps)."""
    return np.asarray(stable_in) * 1 + np.asarray(stable_out) * 2


def _sign_cmap(neither: str):
    from matplotlib.colors import ListedColormap
    return ListedColormap([neither, COLORS["in"], COLORS["out"], _BOTH])   # neither, in phase, out of phase, both


def _exchange(ax, chi_crit, d_range, n: int, chi_lim, **kw):
    """Draw the exchange curve over ``d_range`` where it lies inside ``chi_lim``; the y range is ``chi_lim``."""
    dd = np.linspace(*d_range, n)
    cc = chi_crit(dd)
    ax.plot(dd, np.where((cc >= chi_lim[0]) & (cc <= chi_lim[-1]), cc, np.nan), "k", **kw)
    ax.set_ylim(chi_lim[0], chi_lim[-1])


def _outcomes(run, d, sigma) -> str:
    """The outcomes (epsilon > 0 / < 0) of the runs of ``run`` at gap ``d`` with sign ``sigma``."""
    out = []
    for i in [i for i in np.flatnonzero(np.isclose(run.d, d)) if run.sigma[i] == sigma]:
        o = run.trend[i] or {"collision": "collides", "break-up": "loses cohesion"}[run.outcome[i].value]
        if run.trend[i] is None:
            o += f" at $t={run.event_time[i]:.2f}$"
        elif o == "settles":
            o += f" at gap {run.final_gap[i]:.3f}"
        out.append(o)
    return " / ".join(out)


def pair_outcome_table(runs: dict, maps: dict, d_values, *, name: str, caption: str):
    r"""Numbered table: per :math:`\gamma` and gap, the largest multiplier of each sign and the outcomes of
    the perturbed nonlinear runs (:math:`\epsilon>0` / :math:`<0`).

    Parameters
    ----------
    runs : dict of float -> flapping_formations.analysis.perturbed.PerturbedRuns
        By :math:`\gamma`, the runs of :func:`flapping_formations.plotting.plots.perturbed_gaps`.
    maps : dict of float -> FloquetMap
        By :math:`\gamma`, the Floquet map on ``d_values`` at one :math:`\chi` (signs +1, -1).
    d_values : sequence of float
    """
    rows = ["| $\\gamma$ | $d$ | $\\max\\lvert\\mu\\rvert$, in phase | $\\max\\lvert\\mu\\rvert$, out of phase | "
            "in phase, $\\epsilon>0$ / $<0$ | out of phase, $\\epsilon>0$ / $<0$ |", "|---|---|---|---|---|---|"]
    for g, run in runs.items():
        mx = maps[g].max_abs[:, :, 0]
        for j, dd in enumerate(d_values):
            rows.append(f"| {g:g} | {dd:g} | {mx[0, j]:.3f} | {mx[1, j]:.3f} | {_outcomes(run, dd, 1)} | "
                        f"{_outcomes(run, dd, -1)} |")
    return table(rows, name=name, caption=caption)


def sign_maps(maps: dict, criterion, chi_crit) -> Plot:
    r"""Which sign is stable on a :math:`(d,\chi)` grid: one panel per Floquet map, and one for the
    small-:math:`\gamma` criterion (figure ``floquet_stability_map``).

    Parameters
    ----------
    maps : dict of float -> FloquetMap
        By :math:`\gamma`, on one grid (signs +1, -1).
    criterion : ndarray, shape (n_d, n_chi)
        The in-phase criterion :math:`S` on the maps' grid (in phase stable where > 0, out of phase where < 0).
    chi_crit : callable
        The exchange curve :math:`\chi_{\rm crit}(d)`, drawn black.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    first = next(iter(maps.values()))
    d_grid, chi_grid = first.d, first.chi
    Dg, Cg = np.meshgrid(d_grid, chi_grid, indexing="ij")
    panels = [(f"Floquet, $\\gamma={g:g}$", sign_code(below_one(m.max_abs[0]), below_one(m.max_abs[1])))
              for g, m in maps.items()]
    panels.append(("small-$\\gamma$ criterion $S>0$", sign_code(criterion > 0, criterion < 0)))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8), sharey=True)
    data = {"d": Dg, "chi": Cg, "S_in": criterion}
    cmap = _sign_cmap("0.85")
    for ax, (title, z) in zip(axes, panels):
        ax.pcolormesh(d_grid, chi_grid, z.T, cmap=cmap, vmin=-0.5, vmax=3.5, shading="nearest", rasterized=True)
        _exchange(ax, chi_crit, (0.001, 0.999), 2000, chi_grid, lw=1.2)
        ax.set_yscale("log")
        ax.set_title(title)
        ax.set_xlabel("$d$")
    for g, m in maps.items():
        data[f"maxmu_in_gamma{g:g}"], data[f"maxmu_out_gamma{g:g}"] = m.max_abs[0], m.max_abs[1]
    axes[0].set_ylabel(r"$\chi$")
    fig.legend(handles=[Patch(color=COLORS["in"], label="in phase stable"),
                        Patch(color=COLORS["out"], label="out of phase stable"),
                        Patch(color="0.85", label="neither"), Patch(color=_BOTH, label="both"),
                        Line2D([], [], color="k", label=r"$\chi_{\rm crit}(d)$")],
               loc="outside lower center", ncol=5, fontsize=10)
    return Plot(fig, data)


def agreement_text(maps: dict, criterion) -> dict:
    """Two MyST lists (:class:`IPython.display.Markdown`, to be glued) over the maps (by :math:`\\gamma`):
    ``"agree"``, the share of the grid where the exact in-phase verdict agrees with the criterion, and
    ``"same"``, the share where both signs or neither are stable."""
    from IPython.display import Markdown
    agree, same = [], []
    for g, m in maps.items():
        s_in, s_out = below_one(m.max_abs[0]), below_one(m.max_abs[1])
        agree.append(f"{100 * float(np.mean(s_in == (criterion > 0))):.1f}% of the grid at $\\gamma={g:g}$")
        same.append(f"{100 * float(np.mean(s_in == s_out)):.1f}% at $\\gamma={g:g}$")
    return {"agree": Markdown(", ".join(agree)), "same": Markdown(", ".join(same))}


def stability_diagram(criterion, d_grid, chi_grid, zones: dict, chi_crit) -> Plot:
    r"""The small-:math:`\gamma` map of the stable sign and the amplitudes of the follower of a pair and of the
    limit, solid where Floquet-stable, goldilocks zones shaded (figure ``StabilityDiagram``).

    Parameters
    ----------
    criterion : ndarray, shape (n_d, n_chi)
        The in-phase criterion :math:`S` on ``d_grid`` x ``chi_grid`` (panel (a)).
    zones : dict
        ``{2: Goldilocks, None: Goldilocks}`` of one leader and :math:`\chi`: the follower of a pair
        (panel (b)) and the limit :math:`n\to\infty` (panel (c)).
    chi_crit : callable
        The exchange curve.
    """
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(9.5, 7.6))
    mosaic = fig.subplot_mosaic([["a", "a"], ["b", "c"]], height_ratios=[1, 1.1])
    ax = mosaic["a"]
    ax.pcolormesh(d_grid, chi_grid, sign_code(criterion > 0, criterion < 0).T, cmap=_sign_cmap("0.85"), vmin=-0.5,
                  vmax=3.5, shading="nearest", rasterized=True)
    _exchange(ax, chi_crit, (0.001, 0.999), 2000, chi_grid, lw=1.2)
    ax.set_yscale("log")
    ax.set_ylim(chi_grid[0], chi_grid[-1])
    ax.set_xlabel("$d$")
    ax.set_ylabel(r"$\chi$")
    ax.set_title(r"(a) stable sign: blue $\sigma_2=+1$, red $\sigma_2=-1$", fontsize=11)
    data = {"d": zones[2].d}
    for ax, n, lab in ((mosaic["b"], 2, ("|J_2|", "|Q_2|")), (mosaic["c"], None, ("|J_\\infty|", "|Q_\\infty|"))):
        z = zones[n]
        for signs, col, name in (("in-phase", COLORS["in"], lab[0]), ("out-of-phase", COLORS["out"], lab[1])):
            a, stab = z.amplitude[signs], z.max_abs[signs] < 1
            ax.plot(z.d, np.where(stab, a, np.nan), "-", color=col, lw=1.8, label=f"${name}$")
            ax.plot(z.d, np.where(~stab, a, np.nan), ":", color=col, lw=1.6)
            for lo, hi in z.zones[signs]:
                ax.axvspan(lo, hi, color=col, alpha=0.15, lw=0)
            data[f"amp_{signs}_n{n}"], data[f"maxmu_{signs}_n{n}"] = a, z.max_abs[signs]
        ax.axhline(1, color="0.4", lw=0.8)
        ax.set_ylim(0, 2.6)
        ax.set_xlabel("$d$")
        ax.set_ylabel("first-harmonic amplitude")
        ax.legend(loc="upper right")
    z = zones[2]
    mosaic["b"].set_title(f"(b) follower of a pair,\n$\\gamma={z.gamma:g}$, $\\chi={z.chi:g}$", fontsize=11)
    mosaic["c"].set_title(f"(c) limit $n\\to\\infty$,\n$\\gamma={z.gamma:g}$, $\\chi={z.chi:g}$", fontsize=11)
    return Plot(fig, data)


def goldilocks_table(zones, *, name: str, caption: str):
    """Numbered table of goldilocks zones: per :math:`\\chi` and strategy, the zones of :math:`V_2` and of
    :math:`V_\\infty`.  ``zones`` is a sequence of ``(Goldilocks for n = 2, Goldilocks for the limit)`` pairs,
    one per :math:`\\chi`."""
    def fmt(zs):
        return ", ".join(f"({a:.3f}, {b:.3f})" for a, b in zs) or "none"
    rows = ["| $\\chi$ | strategy | zones for $V_2$ | zones for $V_\\infty$ |", "|---|---|---|---|"]
    for z2, zi in zones:
        rows += [f"| {z2.chi:g} | {s} | {fmt(z2.zones[s])} | {fmt(zi.zones[s])} |" for s in ("in-phase", "out-of-phase")]
    return table(rows, name=name, caption=caption)


def goldilocks_map(gmap, chi_crit) -> Plot:
    r"""Goldilocks regions of the follower of a pair on a :math:`(d,\chi)` grid, with the exchange curve
    (figure ``goldilocks_map``); ``gmap`` is a :class:`~flapping_formations.analysis.strategies.GoldilocksMap`."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    d, chi = gmap.d, gmap.chi
    fig, ax = plt.subplots(figsize=(8.5, 4.2))
    ax.pcolormesh(d, chi, sign_code(gmap["in-phase"], gmap["out-of-phase"]).T, cmap=_sign_cmap("white"), vmin=-0.5,
                  vmax=3.5, shading="nearest", rasterized=True)
    _exchange(ax, chi_crit, (0.001, 1.999), 4000, chi, lw=1.0)
    ax.set_yscale("log")
    ax.set_ylim(chi[0], chi[-1])
    ax.set_xlabel("$d$")
    ax.set_ylabel(r"$\chi$")
    ax.legend(handles=[Patch(color=COLORS["in"], label="in phase"), Patch(color=COLORS["out"], label="out of phase"),
                       Line2D([], [], color="k", label=r"$\chi_{\rm crit}(d)$")], loc="lower center",
              bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=10.5, frameon=False)
    return Plot(fig, {"d": np.repeat(d, chi.size), "chi": np.tile(chi, d.size), "in": gmap["in-phase"],
                      "out": gmap["out-of-phase"]})
