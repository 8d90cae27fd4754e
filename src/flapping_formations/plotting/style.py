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
    _register_log_scale()


def _label_extent_pt(text: str, fontproperties) -> tuple[float, float]:
    """Width and height in points of a tick label (mathtext included), measured from the font."""
    from matplotlib.textpath import text_to_path
    w, h, _ = text_to_path.get_text_width_height_descent(text, fontproperties, ismath="$" in text)
    return w, h


def _minor_log_formatter(base: float = 10.0):
    """The minor-tick formatter of the book's log axes: Matplotlib's, with no label overlapping another.

    Matplotlib labels minor ticks of a log axis spanning at most one decade at the coefficients
    2, 3, 4, 6 (all of 2-9 under 0.4 decade), whatever the axis' length, so on a short axis
    "3×10⁻²" and "4×10⁻²" run together.  This formatter keeps the densest of those label sets,
    then 2 and 5, then 3 alone, then the decades only, whose neighbouring labels (their measured
    width along an x axis, height along a y axis) are at least a space apart at the axis'
    drawn length.
    """
    import math

    from matplotlib.ticker import LogFormatterSciNotation

    class SpacedLogFormatter(LogFormatterSciNotation):
        def set_locs(self, locs=None):
            super().set_locs(locs)
            if not self._sublabels or self._sublabels <= {1} or self.axis is None or locs is None:
                return
            try:
                self._sublabels = self._spaced(list(locs))
            except Exception:          # never fail a draw over label spacing: fall back to the decades
                self._sublabels = {1}

        def _spaced(self, locs):
            axis = self.axis
            ax, fig = axis.axes, axis.figure
            vertical = axis.axis_name == "y"
            pos = ax.get_position()
            length_pt = (pos.height * fig.get_figheight() if vertical else pos.width * fig.get_figwidth()) * 72.0
            lo, hi = sorted(axis.get_view_interval())
            if not (lo > 0 and hi > lo and length_pt > 0):
                return {1}
            pt_per_dec = length_pt / math.log(hi / lo, self._base)
            ticks = axis.minorTicks
            prop = ticks[0].label1.get_fontproperties() if ticks else None
            if prop is None:
                import matplotlib as mpl
                from matplotlib.font_manager import FontProperties
                prop = FontProperties(size=mpl.rcParams[f"{axis.axis_name}tick.labelsize"])
            gap = 0.6 * prop.get_size_in_points()
            inview = [x for x in locs if lo * (1 - 1e-9) <= x <= hi * (1 + 1e-9)]
            # the decades, labelled by the major formatter, count as neighbours too
            decades = [self._base ** k for k in range(math.floor(math.log(lo, self._base)),
                                                      math.ceil(math.log(hi, self._base)) + 1)]
            decades = [d for d in decades if lo * (1 - 1e-9) <= d <= hi * (1 + 1e-9)]
            def fits(subset):
                """How many labels ``subset`` shows, or 0 if two of them would touch."""
                self._sublabels = subset
                shown = sorted({*[x for x in inview if self(x)], *decades})
                sizes = {x: _label_extent_pt(self(x) or "$10^{0}$", prop)[1 if vertical else 0] for x in shown}
                ok = all(pt_per_dec * math.log(b / a, self._base) >= (sizes[a] + sizes[b]) / 2 + gap
                         for a, b in zip(shown, shown[1:]))
                return len(shown) if ok else 0

            # densest first; a decade in view is always labelled (by the major formatter)
            candidates = [self._sublabels, {1, 2, 5}, {1, 3}, {1}]
            counts = [fits(c) for c in candidates]
            best = next((c for c, n in zip(candidates, counts) if n >= 2), None)
            if best is None:            # too short for two labels: one, rather than none
                best = next((c for c, n in zip(candidates, counts) if n >= 1), {1})
            return best

    return SpacedLogFormatter(base, labelOnlyBase=False)


def _register_log_scale():
    """Make ``"log"`` (``set_xscale("log")``, ``semilogy``, ``loglog``) the book's log scale:
    Matplotlib's, with minor-tick labels that never overlap (:func:`_minor_log_formatter`)."""
    from matplotlib import scale

    if getattr(scale._scale_mapping.get("log"), "_book", False):
        return

    class BookLogScale(scale.LogScale):
        """Matplotlib's log scale; minor ticks labelled only where their labels have room."""
        _book = True

        def __init__(self, *, base=10, subs=None, nonpositive="clip"):   # no axis argument (Matplotlib >= 3.11)
            super().__init__(None, base=base, subs=subs, nonpositive=nonpositive)

        def set_default_locators_and_formatters(self, axis):
            super().set_default_locators_and_formatters(axis)
            if self.subs is None:
                axis.set_minor_formatter(_minor_log_formatter(self.base))

    scale.register_scale(BookLogScale)



PAGE_WIDTH_IN = 10.0   # widest figure legible at the column width (see the module docstring)


@dataclass(frozen=True)
class Plot:
    """A figure and the data it shows (columns of equal or unequal length, by name)."""
    figure: object
    data: dict = field(default_factory=dict)

    def __repr__(self):
        w, h = self.figure.get_size_inches()
        return f"Plot({w:.1f}x{h:.1f} in, {len(self.data)} data columns)"

