"""Figures of result objects: each function takes what the package computed and returns a :class:`Plot`.

A chapter calls one of these, then :func:`flapping_formations.figures.publish` with the
plot (its figure and the plotted data, saved as CSV beside the PNG).  Layouts are chosen
for the book's column (about 750 CSS px): figures at most 10 inches wide, so that the
smallest text (9.5 pt tick labels of :func:`~flapping_formations.figures.apply_style`)
shows at 9 CSS px or more.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Plot", "perturbed_gaps", "tradeoff_fronts", "tradeoff_along_gap", "margin_price"]

PAGE_WIDTH_IN = 10.0   # widest figure legible at the column width (see the module docstring)


@dataclass(frozen=True)
class Plot:
    """A figure and the data it shows (columns of equal or unequal length, by name)."""
    figure: object
    data: dict = field(default_factory=dict)

    def __repr__(self):
        w, h = self.figure.get_size_inches()
        return f"Plot({w:.1f}x{h:.1f} in, {len(self.data)} data columns)"


def perturbed_gaps(runs: dict, *, ncols: int = 3) -> Plot:
    """Gap of every perturbed two-flyer run (figure ``numerical_stability``): one panel per ``(gamma, d)``.

    Parameters
    ----------
    runs : dict of float -> flapping_formations.perturbed.PerturbedRuns
        Runs of :func:`flapping_formations.perturbed_follower` by the leader's ``gamma``, each with
        the same separations ``d`` (both signs, both signs of ``epsilon`` per ``d``).
    ncols : int
        Panels per row; the separations of one ``gamma`` fill ``ceil(n_d / ncols)`` rows, one
        block of rows per ``gamma``.

    Returns
    -------
    Plot
        Blue: in phase, red: out of phase; solid ``epsilon > 0``, dashed ``epsilon < 0``; grey: ``d``.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from .figures import COLORS

    if not runs:
        raise ValueError("runs must hold at least one gamma -> PerturbedRuns entry; got an empty dict")
    if not isinstance(ncols, (int, np.integer)) or ncols < 1:
        raise ValueError(f"ncols must be a positive integer; got {ncols!r}")
    gammas = list(runs)
    d_values = list(dict.fromkeys(float(x) for x in np.asarray(runs[gammas[0]].d)))
    for g in gammas[1:]:
        if list(dict.fromkeys(float(x) for x in np.asarray(runs[g].d))) != d_values:
            raise ValueError(f"runs must share their separations d; gamma={g:g} has "
                             f"{sorted(set(np.asarray(runs[g].d)))}, gamma={gammas[0]:g} has {d_values}")
    ncols = min(ncols, len(d_values))
    rows_per = -(-len(d_values) // ncols)
    nrows = rows_per * len(gammas)
    fig, axes = plt.subplots(nrows, ncols, figsize=(PAGE_WIDTH_IN * 0.95, 1.9 * nrows + 0.9), sharex=True,
                             squeeze=False)
    data = {"t": runs[gammas[0]].t}
    blue, red = COLORS["in"], COLORS["out"]
    for b, g in enumerate(gammas):
        run = runs[g]
        for k, dd in enumerate(d_values):
            ax = axes[b * rows_per + k // ncols, k % ncols]
            for i in np.flatnonzero(np.isclose(run.d, dd)):
                ax.plot(run.t, run.gap[i], "-" if run.epsilon[i] > 0 else "--",
                        color=blue if run.sigma[i] == 1 else red, lw=1.3)
                data[f"gap_gamma{g:g}_d{dd:g}_s{int(run.sigma[i]):+d}_e{np.sign(run.epsilon[i]):+.0f}"] = run.gap[i]
            ax.axhline(dd, color="0.6", lw=0.6, zorder=0)
            ax.set_ylim(-0.03, dd + 1.05)
            ax.set_title(f"$\\gamma={g:g}$, $d={dd:g}$", fontsize=10.5)
            if k % ncols == 0:
                ax.set_ylabel("$X_1-X_2$")
        for k in range(len(d_values), rows_per * ncols):   # unused panels of the block
            axes[b * rows_per + k // ncols, k % ncols].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("$t$")
    handles = [Line2D([], [], color=blue, label=r"$\sigma_2=+1$, $\epsilon>0$"),
               Line2D([], [], color=blue, ls="--", label=r"$\sigma_2=+1$, $\epsilon<0$"),
               Line2D([], [], color=red, label=r"$\sigma_2=-1$, $\epsilon>0$"),
               Line2D([], [], color=red, ls="--", label=r"$\sigma_2=-1$, $\epsilon<0$")]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=10)
    return Plot(fig, data)


_KIND_COLORS = {"in-phase": "in", "out-of-phase": "out"}


def _kind_color(kind):
    from .figures import COLORS
    return COLORS[_KIND_COLORS[kind]] if kind in _KIND_COLORS else "#2ca02c"


def tradeoff_fronts(results: dict, *, cap: float | None = None) -> Plot:
    """Cost against margin of every stable candidate, one panel per chain length, the Pareto front in black.

    Parameters
    ----------
    results : dict of int -> flapping_formations.tradeoff.ChainTradeoff
        By chain length N (panels in this order).
    cap : float, optional
        The largest possible margin (:func:`flapping_formations.tradeoff.margin_cap`), drawn dashed.

    Returns
    -------
    Plot
        Points coloured by their gap d (one colour scale for all panels); cost on a log scale.
    """
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    if not results:
        raise ValueError("results must hold at least one N -> ChainTradeoff entry; got an empty dict")
    ns = list(results)
    fig, axes = plt.subplots(1, len(ns), figsize=(PAGE_WIDTH_IN * 0.95, 3.9), squeeze=False)
    axes = axes[0]
    lo = min(float(np.min(r.d_values)) for r in results.values())
    hi = max(float(np.max(r.d_values)) for r in results.values())
    data = {}
    sc = None
    for ax, n in zip(axes, ns):
        r = results[n]
        sc = ax.scatter(r.cost, r.margin, c=r.d, cmap="viridis", vmin=lo, vmax=hi, s=9, lw=0, zorder=2)
        f = r.front
        ax.plot(r.cost[f], r.margin[f], "-o", color="k", ms=3.5, lw=1.3, zorder=3, label="Pareto front")
        if cap is not None:
            ax.axhline(cap, color="0.35", lw=0.9, ls="--", zorder=1, label="ceiling $m_{\\max}$")
        ax.set_title(f"$N={n}$")
        ax.set_xscale("log")
        ticks = [t for t in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20) if r.cost.size and r.cost.min() / 1.3 <= t <= r.cost.max() * 1.3]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("cost $c$ (solo flight = 1)")
        ax.set_ylim(0, (cap if cap is not None else max(float(np.max(r.margin, initial=0)), 1e-3)) * 1.12)
        data[f"cost_N{n}"], data[f"margin_N{n}"], data[f"d_N{n}"] = r.cost, r.margin, r.d
        data[f"front_cost_N{n}"], data[f"front_margin_N{n}"] = r.cost[f], r.margin[f]
    axes[0].set_ylabel("margin $1-\\max|\\mu|$")
    axes[0].legend(loc="lower right", fontsize=10)
    cb = fig.colorbar(sc, ax=list(axes), shrink=0.9, pad=0.01)
    cb.set_label("gap $d$")
    return Plot(fig, data)


def tradeoff_along_gap(results: dict) -> Plot:
    """Cost (top) and margin (bottom) of every stable candidate against the gap, one column per chain length.

    Parameters
    ----------
    results : dict of int -> flapping_formations.tradeoff.ChainTradeoff

    Returns
    -------
    Plot
        Blue: all in phase; red: all out of phase; green: mixed sign sequences; black rings: the
        Pareto front.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    if not results:
        raise ValueError("results must hold at least one N -> ChainTradeoff entry; got an empty dict")
    ns = list(results)
    fig, axes = plt.subplots(2, len(ns), figsize=(PAGE_WIDTH_IN * 0.95, 5.6), sharex=True, squeeze=False)
    data = {}
    for j, n in enumerate(ns):
        r = results[n]
        kind = r.strategies()
        for row, y in ((0, r.cost), (1, r.margin)):
            ax = axes[row, j]
            for k in ("mixed", "out-of-phase", "in-phase"):
                sel = kind == k
                if np.any(sel):
                    ax.plot(r.d[sel], y[sel], ".", ms=3.5, color=_kind_color(k))
            ax.plot(r.d[r.front], y[r.front], "o", mfc="none", mec="k", ms=6, mew=1.0)
        axes[0, j].axhline(1.0, color="0.4", lw=0.8)
        axes[0, j].set_title(f"$N={n}$")
        axes[1, j].set_xlabel("gap $d$")
        data[f"d_N{n}"], data[f"cost_N{n}"], data[f"margin_N{n}"] = r.d, r.cost, r.margin
        data[f"kind_N{n}"] = np.array([{"in-phase": 1, "out-of-phase": -1}.get(k, 0) for k in kind])
    axes[0, 0].set_ylabel("cost $c$")
    axes[1, 0].set_ylabel("margin $1-\\max|\\mu|$")
    handles = [Line2D([], [], ls="", marker="o", color=_kind_color("in-phase"), label="all in phase"),
               Line2D([], [], ls="", marker="o", color=_kind_color("out-of-phase"), label="all out of phase"),
               Line2D([], [], ls="", marker="o", color=_kind_color("mixed"), label="mixed signs"),
               Line2D([], [], ls="", marker="o", mfc="none", mec="k", label="Pareto front")]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=10)
    return Plot(fig, data)


def margin_price(results: dict, *, n_margins: int = 400) -> Plot:
    """The price of stability: least extra cost (per cent of the cheapest stable chain's) for a margin of at least m.

    Parameters
    ----------
    results : dict of int -> flapping_formations.tradeoff.ChainTradeoff
        One curve per chain length (read off its Pareto front).
    n_margins : int
        Margins sampled between 0 and each front's largest.

    Returns
    -------
    Plot
    """
    import matplotlib.pyplot as plt

    if not results:
        raise ValueError("results must hold at least one N -> ChainTradeoff entry; got an empty dict")
    if not isinstance(n_margins, (int, np.integer)) or n_margins < 2:
        raise ValueError(f"n_margins must be an integer >= 2; got {n_margins!r}")
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH_IN * 0.62, 3.8))
    cmap = plt.get_cmap("viridis")
    data = {}
    for k, (n, r) in enumerate(results.items()):
        top = float(r.margin[r.front[-1]])
        m = np.linspace(0.0, top, n_margins)
        pct = 100 * r.premium(m) / r.cost[r.cheapest()]
        ax.step(m, pct, where="post", color=cmap(0.85 * k / max(1, len(results) - 1)), lw=2, label=f"$N={n}$")
        data[f"margin_N{n}"], data[f"extra_cost_percent_N{n}"] = m, pct
    ax.set_xlabel("required margin $m$")
    ax.set_ylabel("extra cost (% of the cheapest)")
    ax.set_ylim(bottom=0)
    ax.legend(loc="upper left")
    return Plot(fig, data)
