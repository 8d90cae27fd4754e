"""The book's figure style: colours, Matplotlib settings and :class:`Plot` (a figure with the data it shows)."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["COLORS", "apply_style", "PAGE_WIDTH_IN", "Plot"]


COLORS = {"in": "#1f5fbf", "out": "#c8322d", "leader": "0.55", "limit": "#d62728", "theory": "0.2",
          "third": "#2a8a4a"}


def apply_style():
    """Matplotlib settings for legible figures (sizes in points at the printed width).

    The smallest text is 10.5 pt: in a figure up to 10.3 inches wide shown at the book's column
    width (``COLUMN_PX``) it is at least 9 CSS px, the size the browser test requires;
    :func:`~flapping_formations.plotting.figures.save_figure` raises the type of wider figures (:func:`~flapping_formations.plotting.figures.legible_fonts`).
    """
    import matplotlib as mpl
    mpl.rcParams.update({
        "figure.dpi": 110, "savefig.dpi": 160, "font.size": 12, "axes.titlesize": 11.5,
        "axes.labelsize": 12, "legend.fontsize": 10.5, "xtick.labelsize": 10.5, "ytick.labelsize": 10.5,
        "lines.linewidth": 1.5, "axes.grid": True, "grid.alpha": 0.25, "figure.constrained_layout.use": True,
        "mathtext.fontset": "cm",
    })



PAGE_WIDTH_IN = 10.0   # widest figure legible at the column width (see the module docstring)


@dataclass(frozen=True)
class Plot:
    """A figure and the data it shows (columns of equal or unequal length, by name)."""
    figure: object
    data: dict = field(default_factory=dict)

    def __repr__(self):
        w, h = self.figure.get_size_inches()
        return f"Plot({w:.1f}x{h:.1f} in, {len(self.data)} data columns)"

