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

__all__ = ["Plot", "perturbed_gaps"]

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
