"""Figure output: one style, one output folder, and provenance attached to every figure.

Each figure of the book is saved as PNG (and PDF, see :func:`figure_formats`) named
after the paper's LaTeX label, with its parameters and the source revision in the file
metadata, and its plotted data beside it as CSV.  The output folder is resolved here and
nowhere else: the environment variable ``FLAPPING_FORMATIONS_OUTPUT`` if set (the book
build sets it), otherwise ``_build/figures`` under the current directory.
"""

from __future__ import annotations

import csv
import json
import os
import re
from pathlib import Path

import numpy as np
from ..numerics.jsonable import jsonable
from ..numerics.validate import positive_int, real_array
from ..numerics.progress import progress, revision   # re-exported: chapters call figures.progress
from .style import COLORS, apply_style              # re-exported: chapters call figures.apply_style

__all__ = ["output_dir", "revision", "apply_style", "progress", "COLORS", "figure_formats", "save_figure", "provenance",
           "publish", "PublishedFigure", "number", "listing", "equation", "public_name", "documented_name", "min_font_size", "legible_fonts", "schematic"]


def output_dir() -> Path:
    """Folder receiving figure files (created if needed)."""
    env = os.environ.get("FLAPPING_FORMATIONS_OUTPUT")
    path = Path(env) if env else Path.cwd() / "_build" / "figures"
    path.mkdir(parents=True, exist_ok=True)
    return path


def provenance(functions, params) -> str:
    """Caption sentence naming the package functions and parameter values behind a figure."""
    funcs = ", ".join(f"`flapping_formations.{f}`" for f in functions)
    pars = ", ".join(f"{k} = {_fmt(v)}" for k, v in params.items())
    return f"Computed with {funcs}; parameters: {pars}; source revision `{revision()}`."


def number(x, digits: int = 3) -> str:
    r"""``x`` to ``digits`` significant digits for prose and tables, never in e-notation.

    Plain decimals for :math:`10^{-3}\le|x|<10^{\text{digits}}` (``0.01``, ``9430``), else
    MyST math ``$1.2\times10^{-7}$``; trailing zeros dropped.
    """
    import math
    a = real_array("x", x)
    if a.ndim:
        raise ValueError(f"x must be one number; got {x!r}")
    x = float(a)
    if not math.isfinite(x):
        raise ValueError(f"x must be a finite number; got {x!r}")
    digits = positive_int("digits", digits, minimum=1, maximum=17)
    if x == 0:
        return "0"
    exp = math.floor(math.log10(abs(x)))
    mant = round(x / 10 ** exp, digits - 1)
    if abs(mant) >= 10:       # rounding carried into the next decade
        mant, exp = mant / 10, exp + 1
    if -3 <= exp < digits:
        text = f"{round(x, digits - 1 - exp):.{max(digits - 1 - exp, 0)}f}"
        return text.rstrip("0").rstrip(".") if "." in text else text
    m = f"{mant:.{digits - 1}f}".rstrip("0").rstrip(".")
    return f"${m}\\times10^{{{exp}}}$" if m not in ("1", "-1") else f"${'-' if m == '-1' else ''}10^{{{exp}}}$"


def listing(values, fmt: str = "{}") -> str:
    """``values`` as a list for prose, each formatted by ``fmt``: ``"a"``, ``"a and b"``, ``"a, b and c"``."""
    items = [fmt.format(v) for v in values]
    if not items:
        raise ValueError("values must hold at least one value; got none")
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _visual_length(tex: str) -> int:
    """Rough printed width of a LaTeX string, in characters (a command counts as one glyph)."""
    import re
    tex = re.sub(r"\\(left|right|Big|big|Bigg|bigg)\b", "", tex)
    tex = re.sub(r"\\(quad|qquad)\b", "   ", tex)
    tex = re.sub(r"\\[A-Za-z]+", "x", tex)
    return len(re.sub(r"[{}^_\\ ]", "", tex))


def equation(lhs: str, expr, *, latex=None, width: int = 60, before: str = "", after: str = ""):
    r"""A display equation ``lhs = before expr after`` that fits the page column.

    MathJax does not break long formulas, so a SymPy sum whose LaTeX would print wider than
    about ``width`` characters is broken after its top-level ``+``/``-`` signs into aligned
    lines.  ``latex`` prints one term (default :func:`sympy.latex`); ``before``/``after`` wrap
    the right-hand side (use ``\Big[``/``\Big]`` rather than ``\left``/``\right``, which cannot
    span lines).  Returns an :class:`IPython.display.Math`.
    """
    import sympy as sp
    from IPython.display import Math

    if width < 10:
        raise ValueError(f"width must be at least 10 characters; got {width!r}")
    latex = latex or sp.latex
    whole = latex(expr)
    terms = sp.Add.make_args(expr) if isinstance(expr, sp.Add) else ()
    if _visual_length(lhs + before + whole + after) <= width or len(terms) < 2:
        return Math(f"{lhs} = {before}{whole}{after}")
    pieces = []
    for i, term in enumerate(sp.Add(*terms, evaluate=False).as_ordered_terms()):
        neg = term.could_extract_minus_sign()
        body = latex(-term if neg else term)
        pieces.append(("-" if neg else ("+" if i else "")) + body)
    lines, current = [], before
    for piece in pieces:
        if current.strip() and _visual_length(current + piece) > width - 4:
            lines.append(current)
            current = ""
        current += piece
    lines.append(current + after)
    body = r" \\ &\quad ".join(lines)
    return Math(rf"\begin{{aligned}} {lhs} ={{}} & {body} \end{{aligned}}")


def _fmt(v):
    if isinstance(v, float):
        return number(v, 6) if v != int(v) or abs(v) >= 1e6 else f"{v:g}"
    if isinstance(v, (list, tuple, np.ndarray)) and len(v) > 8:
        arr = np.asarray(v)
        return f"{len(arr)} values in [{arr.min():g}, {arr.max():g}]"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


FORMATS_ENV = "FLAPPING_FORMATIONS_FIGURE_FORMATS"
CSV_GZIP_BYTES = 200_000     # a figure's data larger than this is written as <label>.csv.gz (about 4x smaller)
PNG_COLORS = 256             # a figure's PNG is stored with a palette of this many colours when that is faithful:
PNG_TOLERANCE = 24           # no pixel's channel off by more than this (of 255; antialiased edges of ten-colour ramps reach 21) ...
PNG_OFF_FRACTION = 0.002     # ... for more than this fraction of the pixels; else it stays full colour


def figure_formats() -> tuple[str, ...]:
    """File formats :func:`save_figure` writes: ``$FLAPPING_FORMATIONS_FIGURE_FORMATS`` or ``png,pdf``.

    PNG is always among them (the notebook shows it); the book build drops the PDF at quick
    fidelity, where the book is a check of the pages rather than a publication.
    """
    raw = os.environ.get(FORMATS_ENV, "png,pdf")
    fmts = tuple(dict.fromkeys(f.strip().lower() for f in raw.split(",") if f.strip()))
    if not _valid_formats(fmts):
        raise ValueError(f"{FORMATS_ENV} must be 'png' or 'png,pdf' (comma-separated formats, png required); "
                         f"got {raw!r}")
    return fmts


def _valid_formats(fmts) -> bool:
    return "png" in fmts and all(f in ("png", "pdf") for f in fmts)


_LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.:-]{0,199}")


def check_label(label) -> str:
    """``label`` if it is a plain file stem (letters, digits, ``_ . : -``, starting with a letter or
    digit, at most 200 characters, no ``..``), else ``ValueError``: the files go inside
    :func:`output_dir`, never beside or above it."""
    if not isinstance(label, str) or not _LABEL.fullmatch(label) or ".." in label or label.endswith("."):
        raise ValueError("label must be a file stem of letters, digits and '_', '.', ':', '-', starting with a letter "
                         f"or digit, at most 200 characters, without '..' or a path separator; got {label!r}")
    return label


def save_figure(fig, label: str, *, functions, params: dict, data: dict | None = None,
                formats: tuple[str, ...] | None = None) -> str:
    """Save ``fig`` as ``<label>.png`` (and ``<label>.pdf``) with metadata, and ``data`` as CSV.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    label : str
        The paper's LaTeX label of the figure (file stem).
    functions : list of str
        Package functions that produced the data (named in metadata and caption).
    params : dict
        Parameter values (recorded in metadata and caption).
    data : dict of str -> 1-D array, optional
        Columns of plotted data; columns of unequal length are padded with blanks.
    formats : tuple of str, optional
        ``("png",)`` or ``("png", "pdf")``; default :func:`figure_formats`.

    Returns
    -------
    str
        The provenance sentence for the caption.
    """
    check_label(label)
    if formats is None:
        formats = figure_formats()
    elif not _valid_formats(formats):
        raise ValueError(f"formats must be ('png',) or ('png', 'pdf'); got {formats!r}")
    out = output_dir()
    legible_fonts(fig)
    # Lay the figure out once and freeze it: otherwise every savefig runs the constrained
    # layout twice (a dry-run draw, then the real one), for the PNG and again for the PDF.
    # The layout is computed at the PNG's resolution, so the PNG is exactly what a plain
    # savefig would write (text extents, hence margins, depend slightly on the dpi).
    import matplotlib as mpl
    from matplotlib.layout_engine import PlaceHolderLayoutEngine
    # The legend check measures at that resolution too, with the layout's renderer: the PNG's
    # savefig then finds the canvas's renderer made for its size and dpi and reuses it, with the
    # mathtext layouts it has parsed (a renderer made at another dpi in between would make
    # savefig build a new one and parse every $...$ label again, ~10 ms each).
    engine = fig.get_layout_engine()
    save_dpi = mpl.rcParams["savefig.dpi"]
    screen_dpi = fig.dpi
    if save_dpi != "figure":
        fig.dpi = float(save_dpi)
    try:
        laid_out = engine is not None and not isinstance(engine, PlaceHolderLayoutEngine)
        if laid_out:
            engine.execute(fig)
        before = tick_label_overlap(fig)
        ticks = tick_label_overlap(fig, thin=True) if before > 0 else 0.0
        if ticks != before and laid_out:          # minor labels were dropped: lay the figure out again
            engine.execute(fig)
        overflow = legend_overflow(fig)
    finally:
        fig.dpi = screen_dpi
    meta = {"label": label, "functions": list(functions), "parameters": jsonable(params, strict=False, array_limit=64),
            "revision": revision(), "min_font_pt": min_font_size(fig), "width_in": float(fig.get_figwidth()),
            "legend_overflow_px": overflow, "tick_overlap_px": ticks}
    text = json.dumps(meta, sort_keys=True)
    pdf = out / f"{label}.pdf"
    # No layout engine at all while saving, not even "none": savefig gives a figure that has one
    # (PlaceHolderLayoutEngine included) a dry-run draw before the real one.  Inside this context
    # savefig's own switch to "none" and back restores None, not the rcParams' constrained layout.
    with mpl.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)
        _save_png(fig, out / f"{label}.png", {"Title": label, "Description": text, "Software": "flapping_formations"})
        if "pdf" in formats:
            fig.savefig(pdf, metadata={"Title": label, "Subject": text, "Creator": "flapping_formations"})
    if "pdf" not in formats:
        pdf.unlink(missing_ok=True)  # never leave a PDF of an earlier run beside a newer PNG
    for stale in (out / f"{label}.csv", out / f"{label}.csv.gz"):
        stale.unlink(missing_ok=True)   # never leave the data of an earlier run beside a newer figure
    if data:
        import gzip
        import io
        cols = {k: np.ravel(np.asarray(v)) for k, v in data.items()}
        n = max(len(v) for v in cols.values())
        buf = io.StringIO(newline="")
        buf.write(f"# {text}\n")
        w = csv.writer(buf)
        w.writerow(list(cols))
        # one column at a time (tolist gives Python floats, so repr is that of float(v[i])), padded with blanks
        text_cols = [[repr(x) for x in np.real(v).astype(float).tolist()] + [""] * (n - len(v)) for v in cols.values()]
        w.writerows(zip(*text_cols))
        raw = buf.getvalue().encode()
        if len(raw) > CSV_GZIP_BYTES:   # large tables ship compressed (every value kept); mtime 0: reproducible
            (out / f"{label}.csv.gz").write_bytes(gzip.compress(raw, compresslevel=9, mtime=0))
        else:
            (out / f"{label}.csv").write_bytes(raw)
    return provenance(functions, params)


def _save_png(fig, path: Path, metadata: dict) -> None:
    """Write ``fig`` as PNG with ``metadata`` (tEXt chunks): with a 256-colour palette when every pixel
    of the palette image is within :data:`PNG_TOLERANCE` of the full-colour one but for a fraction
    :data:`PNG_OFF_FRACTION` (line plots: a third of the bytes or less), else in full colour."""
    import io

    from PIL import Image, PngImagePlugin
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    rgba = Image.open(buf)
    rgba.load()
    info = PngImagePlugin.PngInfo()
    for k, v in metadata.items():
        info.add_text(k, v)
    rgb = rgba.convert("RGB")          # the book's figures are opaque (white face colour)
    # maximum coverage: ~90 ms for a page-wide figure, the white and the line colours exact (median cut:
    # as faithful, three times as slow; the fast octree shifts even the white background by one level)
    image = rgb.quantize(colors=PNG_COLORS, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.NONE)
    full = np.asarray(rgb, dtype=np.int16)
    off = np.abs(np.asarray(image.convert("RGB"), dtype=np.int16) - full).max(axis=2) > PNG_TOLERANCE
    if off.mean() > PNG_OFF_FRACTION or np.asarray(rgba)[..., 3].min() < 255:
        # a smooth colour map, or transparency: every colour kept
        rgba.save(path, format="PNG", pnginfo=info, compress_level=6)
    else:
        image.save(path, format="PNG", pnginfo=info, compress_level=9)


def alt_text(caption: str, limit: int = 240) -> str:
    """A figure's alt text: the caption's first sentence as plain text (maths spelled without TeX)."""
    def plain(m):
        tex = m.group(1)
        tex = re.sub(r"\\([A-Za-z]+)", lambda c: _SYMBOLS.get(c.group(1), ""), tex)   # \gamma -> γ, \mathrm -> ''
        tex = re.sub(r"\\[,;! ]", " ", tex)
        return re.sub(r"\s+", " ", re.sub(r"[{}$\\]", "", tex)).strip()
    text = re.sub(r"\$\$?([^$]*)\$\$?", plain, " ".join(caption.split()))
    text = re.sub(r"\{[a-z:]+\}`([^`<]*?)\s*(?:<[^`]*>)?`", r"\1", text)      # {numref}`x`, {doc}`text <x>`
    text = text.replace("`", "").replace("*", "").strip()
    first = re.split(r"(?<=[a-z0-9)\]])\.\s+(?=[A-Z(])", text, maxsplit=1)[0].rstrip(".")
    if len(first) > limit:
        first = first[:limit].rsplit(" ", 1)[0] + " …"
    return first + "."


_SYMBOLS = {"infty": "∞", "pm": "±", "le": "≤", "leq": "≤", "ge": "≥", "geq": "≥", "times": "×", "cdot": "·",
            "dots": "…", "ldots": "…", "cdots": "…", "to": "→", "approx": "≈", "ne": "≠", "quad": " ", "qquad": " ",
            "lvert": "|", "rvert": "|", "lVert": "‖", "rVert": "‖", "partial": "∂", "sqrt": "√"}
_SYMBOLS.update({f: f + " " for f in ("cos", "sin", "tan", "exp", "log", "ln", "max", "min", "arg", "Re", "Im")})
_SYMBOLS.update({name: chr(code) for name, code in (
    ("alpha", 0x3B1), ("beta", 0x3B2), ("gamma", 0x3B3), ("delta", 0x3B4), ("epsilon", 0x3B5), ("varepsilon", 0x3B5),
    ("zeta", 0x3B6), ("eta", 0x3B7), ("theta", 0x3B8), ("kappa", 0x3BA), ("lambda", 0x3BB), ("mu", 0x3BC),
    ("nu", 0x3BD), ("xi", 0x3BE), ("pi", 0x3C0), ("rho", 0x3C1), ("sigma", 0x3C3), ("tau", 0x3C4), ("phi", 0x3C6),
    ("varphi", 0x3C6), ("chi", 0x3C7), ("psi", 0x3C8), ("omega", 0x3C9), ("Gamma", 0x393), ("Delta", 0x394),
    ("Phi", 0x3A6), ("Omega", 0x3A9), ("Sigma", 0x3A3))})


def schematic():
    """Figure 1 (modelSchem): the flyer-wake model, drawn (not computed).

    (a) a flyer leaves a wake signal W1(x, t) set by its flapping V1, decaying in time;
    (b) the follower's thrust depends on V2 - W1(X2, t); (c) a line of N flyers.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse, FancyArrowPatch

    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.6), gridspec_kw={"height_ratios": [1.15, 1.15, 0.9]})
    for ax in axes:
        ax.set_axis_off()
        ax.set_xlim(-0.3, 10.3)

    def flyer(ax, x0, color, label=None, v_up=True):
        ax.add_patch(Ellipse((x0, 0), 0.9, 0.22, color=color, zorder=3))
        dy = 0.45 if v_up else -0.45
        ax.add_patch(FancyArrowPatch((x0, 0), (x0, dy), arrowstyle="-|>", mutation_scale=12, color=color, lw=1.5))
        ax.add_patch(FancyArrowPatch((x0 + 0.5, 0), (x0 + 1.2, 0), arrowstyle="-|>", mutation_scale=12,
                                     color="0.25", lw=1.3))
        if label:
            ax.text(x0 if v_up else x0 - 0.55, -0.42 if v_up else -0.2, label, ha="center" if v_up else "right",
                    va="top", fontsize=11)

    # (a) wake of one flyer: a flapping signal left behind, decaying with the time since it was made
    ax = axes[0]
    ax.set_ylim(-0.8, 1.0)
    xs = np.linspace(0.2, 7.4, 600)
    age = (7.6 - xs) / 7.4 * 3.0
    ax.plot(xs, 0.55 * np.cos(2 * np.pi * (7.6 - xs) / 1.6) * np.exp(-age / 1.4), color=COLORS["in"], lw=1.6)
    flyer(ax, 8.1, "k", r"$X_1(t)$")
    ax.text(8.3, 0.55, r"$V_1(t)$", fontsize=11)
    ax.text(9.0, 0.12, r"$U_1(t)$", fontsize=11)
    ax.text(3.0, 0.72, r"wake $W_1(x,t)=V_1(t_x)\,e^{-(t-t_x)/\chi}$,  $X_1(t_x)=x$", fontsize=11, ha="center")
    ax.annotate("", xy=(0.6, -0.55), xytext=(7.2, -0.55),
                arrowprops=dict(arrowstyle="->", color="0.4"))
    ax.text(3.9, -0.72, "older wake: more decayed", ha="center", fontsize=10.5, color="0.3")
    ax.text(-0.2, 0.9, "(a)", fontsize=12, fontweight="bold")

    # (b) one-way interaction: the follower meets the leader's wake at X2
    ax = axes[1]
    ax.set_ylim(-0.8, 1.0)
    xs = np.linspace(0.2, 7.4, 600)
    ax.plot(xs, 0.5 * np.cos(2 * np.pi * (7.6 - xs) / 1.6) * np.exp(-(7.6 - xs) / 4.0), color=COLORS["in"], lw=1.6)
    flyer(ax, 8.1, "k", r"$X_1(t)$")
    flyer(ax, 3.4, COLORS["out"], r"$X_2(t)$", v_up=False)
    ax.text(3.55, -0.42, r"$V_2(t)$", fontsize=11, color=COLORS["out"])
    ax.text(5.75, 0.72, r"thrust $\propto\,[V_2(t)-W_1(X_2(t),t)]^2$", fontsize=11, ha="center")
    ax.text(-0.2, 0.9, "(b)", fontsize=12, fontweight="bold")

    # (c) a line of N flyers with gaps d_n
    ax = axes[2]
    ax.set_ylim(-0.9, 0.8)
    pos = [8.9, 7.2, 5.5, 3.1, 1.1]          # the leader's forward arrow ends at 10.1, inside the axes
    labels = [r"$n=1$", r"$n=2$", r"$n=3$", r"$n$", r"$N$"]
    for x0, lab in zip(pos, labels):
        flyer(ax, x0, "k", lab)
    ax.text(4.6, 0.0, r"$\cdots$", fontsize=16, ha="center", va="center")
    for a, b, lab in ((pos[1], pos[0], r"$d_2$"), (pos[2], pos[1], r"$d_3$")):
        ax.annotate("", xy=(a, 0.5), xytext=(b, 0.5), arrowprops=dict(arrowstyle="<->", color="0.3"))
        ax.text((a + b) / 2, 0.58, lab, ha="center", fontsize=11)
    ax.text(5.0, -0.8, r"gap $d_n(t)=X_{n-1}(t)-X_n(t)\geq 0$; flight direction $\rightarrow$", ha="center",
            fontsize=10.5)
    ax.text(-0.2, 0.7, "(c)", fontsize=12, fontweight="bold")
    return fig


COLUMN_PX = 640.0        # a figure's width in the book's column (CSS px; 670-676 at a 1280 px window), with margin
MIN_TEXT_PX = 9.0        # smallest legible text as displayed there (checked by tests/test_browser.py)


def legible_fonts(fig) -> float:
    """Raise every font of ``fig`` below the legible size to it; returns that size in points.

    A figure ``W`` inches wide is shown ``COLUMN_PX`` CSS px wide, so ``s`` points of its
    text appear as ``s * COLUMN_PX / (72 W)`` px; text must reach ``MIN_TEXT_PX`` there.
    :func:`save_figure` calls this before the layout, so a wide figure gets larger type (and
    the constrained layout makes room for it) instead of illegible labels.
    """
    from matplotlib.text import Text
    need = MIN_TEXT_PX * 72.0 * float(fig.get_figwidth()) / COLUMN_PX
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            labels = axis.get_ticklabels(which="both")   # updates the ticks: their labels get text and size
            if labels and min(t.get_fontsize() for t in labels) < need:
                axis.set_tick_params(which="both", labelsize=need)
    for t in fig.findobj(Text):
        if t.get_fontsize() < need:
            t.set_fontsize(need)
    return need


def legend_overflow(fig) -> float:
    """How far (pixels at the figure's current dpi, 0.0 if not at all) a legend sticks out of the axes it is placed in.

    :func:`save_figure` measures it at the saved PNG's resolution, so its metadata gives PNG pixels.

    Only legends positioned in their own axes (a ``loc`` without ``bbox_to_anchor``) count: one
    anchored elsewhere on purpose (beside or below the axes) is not checked.  A legend wider
    than its panel runs over the axis labels and the neighbouring panel; :func:`save_figure`
    records this in each figure's metadata, and the book's tests require less than a pixel.
    """
    renderer = fig.canvas.get_renderer()
    worst = 0.0
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is None or not leg.get_visible() or leg.get_bbox_to_anchor() is not ax.bbox:
            continue
        b, a = leg.get_window_extent(renderer), ax.bbox
        worst = max(worst, a.x0 - b.x0, b.x1 - a.x1, a.y0 - b.y0, b.y1 - a.y1)
    return round(float(worst), 1)


def tick_label_overlap(fig, *, thin: bool = False) -> float:
    """Largest overlap (pixels at the figure's current dpi) of two neighbouring tick labels on one axis.

    With ``thin``, an axis whose labels collide first loses its minor-tick labels (a log axis spanning
    less than a decade labels ``3×10⁻²`` beside ``4×10⁻²``); the overlap is then measured again.
    :func:`save_figure` does this for every figure and records what is left in its metadata.
    """
    from matplotlib.ticker import NullFormatter
    renderer = fig.canvas.get_renderer()

    def worst(axis, horizontal):
        lo, hi = sorted(axis.get_view_interval())
        ticks = [(loc, t) for locs, labels in ((axis.get_majorticklocs(), axis.get_majorticklabels()),
                                               (axis.get_minorticklocs(), axis.get_minorticklabels()))
                 for loc, t in zip(locs, labels)]
        boxes = sorted((t.get_window_extent(renderer) for loc, t in ticks      # the labels drawn: ticks in view
                        if lo <= loc <= hi and t.get_visible() and t.get_text().strip()),
                       key=lambda b: b.x0 if horizontal else b.y0)
        return max([0.0] + [(a.x1 - b.x0) if horizontal else (a.y1 - b.y0) for a, b in zip(boxes, boxes[1:])])

    most = 0.0
    for ax in fig.axes:
        for axis, horizontal in ((ax.xaxis, True), (ax.yaxis, False)):
            over = worst(axis, horizontal)
            if over > 0 and thin and any(t.get_text().strip() for t in axis.get_ticklabels(minor=True)):
                axis.set_minor_formatter(NullFormatter())
                over = worst(axis, horizontal)
            most = max(most, over)
    return round(float(most), 1)


def min_font_size(fig) -> float:
    """Smallest font size (points) of the visible, non-empty text of ``fig`` (tick labels included)."""
    from matplotlib.text import Text
    sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()
             and t.get_figure() is not None]
    return float(min(sizes)) if sizes else float("nan")


def public_name(obj) -> str:
    """The name a caption prints for ``obj`` (a function, class, method or module of the package).

    ``flapping_formations.<name>`` for what the package exports at its top level (``solve_leader``,
    ``Leader.U_fourier``), else the shortest dotted path that re-exports it (``errata.Finding``) or
    its module's path (``stability.block_sweep``, ``asymptotics.U_first``).  Raises ``ValueError``
    for anything outside the package.
    """
    import importlib
    import inspect
    import flapping_formations as pkg

    if inspect.ismodule(obj):
        mod, qual = obj.__name__, ""
    else:
        func = getattr(obj, "__func__", obj)
        mod, qual = getattr(func, "__module__", None), getattr(func, "__qualname__", None)
    if not mod or not (mod == pkg.__name__ or mod.startswith(pkg.__name__ + ".")) or "<" in (qual or ""):
        raise ValueError(f"functions must be functions, classes or modules of {pkg.__name__}; got {obj!r}")
    head = qual.split(".")[0] if qual else ""
    own = importlib.import_module(mod).__dict__.get(head) if head else None
    parts = mod.split(".")
    for i in range(1, len(parts)):   # the shortest path that re-exports it: the package, then subpackages
        parent = ".".join(parts[:i])
        pmod = importlib.import_module(parent)
        exported = getattr(pmod, head, None) if parent == pkg.__name__ and head in pkg.__all__ else \
            pmod.__dict__.get(head)
        if own is not None and exported is own:
            rel = parent[len(pkg.__name__) + 1:]
            return f"{rel}.{qual}" if rel else qual
    rel = mod[len(pkg.__name__) + 1:]
    if not qual:
        return rel
    return f"{rel}.{qual}" if rel else qual


def documented_name(obj) -> str:
    """Where the API reference documents ``obj``: its defining module and qualified name."""
    import inspect
    if inspect.ismodule(obj):
        return obj.__name__
    func = getattr(obj, "__func__", obj)
    return f"{func.__module__}.{func.__qualname__}"


class PublishedFigure:
    """What :func:`publish` displays: a numbered figure element with its caption and files.

    In the book (myst-nb renders the Markdown as MyST) it is a ``{figure}`` directive named after
    the label; in Jupyter the HTML form shows the same image and caption text.
    """

    def __init__(self, label: str, png: Path, caption: str, names, targets, params: dict, files):
        self.label, self.png, self.caption, self.params, self.files = label, png, caption, dict(params), list(files)
        self.names, self.targets = list(names), list(targets)

    def _relpath(self, path: Path) -> str:
        return os.path.relpath(path, Path.cwd()).replace(os.sep, "/")

    def markdown(self) -> str:
        funcs = ", ".join(f"{{py:obj}}`flapping_formations.{n} <{t}>`" for n, t in zip(self.names, self.targets))
        pars = ", ".join(f"`{k}` = {_fmt(v)}" for k, v in self.params.items())
        # the PNG is the image itself (it links to its full-size file); the downloads are the other files
        files = ", ".join(f"{{download}}`{p.name.split('.', 1)[1].upper()} <{self._relpath(p)}>`" for p in self.files
                          if p.suffix != ".png")
        caption = " ".join(self.caption.split())
        # a width makes Sphinx link the image to its full-size copy (html_scaled_image_link): a reader on a
        # phone opens it by tapping; 100 % is what the page shows anyway (every figure is wider than the column)
        return (f"::::{{figure}} {self._relpath(self.png)}\n:name: {self.label}\n:alt: {alt_text(self.caption)}\n"
                f":width: 100%\n\n"
                f"{caption}\n\n"
                f"Computed with {funcs}; parameters: {pars}; source revision `{revision()}`."
                f"{f' Files: {files}.' if files else ''}\n"
                f"::::\n")

    def _repr_mimebundle_(self, include=None, exclude=None):
        import html
        img = f'<img src="{html.escape(self._relpath(self.png))}" style="max-width:100%">'
        return {"text/markdown": self.markdown(),
                "text/html": f"<figure>{img}<figcaption>{html.escape(self.caption)}</figcaption></figure>",
                "text/plain": f"Figure {self.label}"}

    def __repr__(self):
        return f"PublishedFigure({self.label!r}, files={[p.name for p in self.files]})"


def publish(fig, label: str, caption: str, *, functions, params: dict, data: dict | None = None,
            formats: tuple[str, ...] | None = None) -> None:
    """Save, show and caption one figure of the book: the one call a chapter makes per figure.

    Saves ``fig`` with :func:`save_figure` (PNG, PDF, CSV with provenance metadata), closes it
    and displays a :class:`PublishedFigure`: in the book a numbered figure named ``label``
    (referenced as ``{numref}`label```), whose caption is ``caption`` followed by the
    provenance sentence -- the package callables in ``functions`` linked to the API
    reference under their public names (:func:`public_name`), the parameters, the source
    revision -- and links to the saved files.

    Parameters
    ----------
    fig : matplotlib.figure.Figure or flapping_formations.plotting.style.Plot
        A plot of :mod:`flapping_formations.plotting.plots` brings its data (then ``data`` is not given).
    label : str
        The paper's LaTeX label for a figure of the paper, else a new name (file stem, figure name).
    caption : str
        Caption text (MyST Markdown; ``$...$`` math).
    functions : sequence of callables or modules of ``flapping_formations``
        What computed the data; strings are rejected, so every name printed resolves.
    params, data, formats
        As for :func:`save_figure`.
    """
    import matplotlib.pyplot as plt
    from IPython.display import display

    from .style import Plot
    if isinstance(fig, Plot):
        if data is not None:
            raise ValueError("data must not be given with a Plot: the Plot carries the data it shows")
        fig, data = fig.figure, fig.data
    if isinstance(functions, (str, bytes)) or any(isinstance(f, str) for f in functions):
        raise ValueError(f"functions must be the package's callables or modules, not names; got {functions!r}")
    names = [public_name(f) for f in functions]
    if not names:
        raise ValueError("functions must name at least one package function that computed the figure")
    save_figure(fig, label, functions=names, params=params, data=data, formats=formats)
    out = output_dir()
    files = [out / f"{label}.{ext}" for ext in ("png", "pdf", "csv", "csv.gz") if (out / f"{label}.{ext}").exists()]
    plt.close(fig)
    display(PublishedFigure(label, out / f"{label}.png", caption, names, [documented_name(f) for f in functions],
                            params, files))


