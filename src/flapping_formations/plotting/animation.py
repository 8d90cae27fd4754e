r"""A formation in motion: a light in-page player over a run's data (HTML, SVG and a little JavaScript).

:func:`formation_animation` takes sampled times, positions and flapping velocities of every flyer
and the nominal gaps, and returns an :class:`Animation`: a self-contained HTML snippet (no network,
no external script) that draws the flyers as markers along the line (or around the ring), each
displaced across the line by its flapping velocity with a short stroke from the line to the marker,
and every gap as a segment (an arc on a ring) coloured by its deviation from the nominal gap, blue
where the gap is closer, red where it is wider.  A play/pause button and a time slider drive it.
The data are embedded as compact JSON (positions and velocities to four decimals, deviations to
three significant digits), a few hundred kB at most.

:func:`run_animation` animates a :class:`~flapping_formations.solvers.simulation.SimulationResult`
(what :func:`flapping_formations.simulate` returns, line or ring) and :func:`chain_animation` a
passive or separation-preserving chain run (:func:`flapping_formations.beyond.passive.chain_run`)
about its lattice.  In a notebook an :class:`Animation` shows itself (``text/html``); where HTML
cannot be shown (the PDF) four of its frames stand for it (``image/png``).
"""

from __future__ import annotations

import hashlib
import html as _html
import json
import math
from dataclasses import dataclass, field

import numpy as np

from ..numerics.validate import positive, positive_int, real_array

__all__ = ["Animation", "formation_animation", "run_animation", "chain_animation"]

MAX_BYTES = 600_000
"""Largest player :func:`formation_animation` writes (bytes of HTML); ``max_bytes`` may lower it."""
MAX_FRAMES = 2000
"""Most frames a player holds."""
_X_DIGITS, _V_DIGITS, _E_DIGITS = 4, 3, 3      # decimals of positions and velocities, significant digits of deviations


@dataclass(frozen=True, repr=False)
class Animation:
    r"""An in-page player of a formation in motion (what :func:`formation_animation` returns; immutable).

    Attributes
    ----------
    t : ndarray, shape (n_frames,)
        The frames' times (periods).
    x : ndarray, shape (N, n_frames)
        Positions in the frame moving at ``frame_speed`` (NaN: a flyer no longer in the run).
    v : ndarray, shape (N, n_frames)
        Flapping velocities :math:`V_n`.
    deviation : ndarray, shape (n_gaps, n_frames)
        Gap minus its nominal value; gap k lies between flyers k and k + 1 (0-based), a ring's last
        gap between flyer N - 1 and flyer 0.
    circumference : float or None
        A ring's :math:`C` (None: a line).
    frame_speed : float
        Speed of the frame the positions are shown in.
    color_scale : float
        Deviation at which a gap's colour saturates.
    decades : int or None
        Colours on a logarithmic scale over this many decades below ``color_scale`` (None: linear).
    title : str
    html : str
        The player: HTML with the data embedded as JSON and its script inline.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    deviation: np.ndarray
    circumference: float | None
    frame_speed: float
    color_scale: float
    decades: int | None
    title: str
    html: str = field(compare=False)

    @property
    def n_frames(self) -> int:
        return int(self.t.size)

    @property
    def nbytes(self) -> int:
        """Size of the player's HTML in bytes (UTF-8)."""
        return len(self.html.encode())

    def __repr__(self):
        kind = "ring" if self.circumference is not None else "line"
        return (f"Animation({kind}, {self.x.shape[0]} flyers, {self.n_frames} frames, t = {self.t[0]:.4g}.."
                f"{self.t[-1]:.4g}, {self.nbytes / 1e3:.0f} kB)")

    def _repr_html_(self):
        return self.html

    def _repr_mimebundle_(self, include=None, exclude=None):
        """The player as ``text/html``; for builders without HTML (the PDF, whose render priority puts
        ``image/png`` first) four frames of it as ``image/png`` (:meth:`still_png`)."""
        return {"text/html": self.html, "image/png": self.still_png(), "text/plain": repr(self)}

    def still_png(self, frames: int = 4) -> bytes:
        """PNG of ``frames`` evenly spaced frames (first and last included), drawn as the player draws them."""
        import io

        import matplotlib
        from matplotlib.figure import Figure
        frames = positive_int("frames", frames, minimum=1, maximum=12)
        idx = np.unique(np.round(np.linspace(0, self.n_frames - 1, frames)).astype(int))
        ring = self.circumference is not None
        fig = Figure(figsize=(10.0, 1.1 * len(idx) + 0.4) if not ring else (2.6 * len(idx), 3.0), layout="constrained")
        axes = fig.subplots(len(idx), 1, squeeze=False)[:, 0] if not ring else fig.subplots(1, len(idx), squeeze=False)[0]
        cmap = matplotlib.colormaps["RdBu_r"]
        x_all = self.x[np.isfinite(self.x)]
        v = self.v[np.isfinite(self.v)]
        v_max = float(np.max(np.abs(v))) if v.size and np.max(np.abs(v)) > 0 else 1.0
        lo, hi = (0.0, self.circumference) if ring else (float(x_all.min()), float(x_all.max()))
        pad = 0.04 * (hi - lo if hi > lo else 1.0)
        for ax, i in zip(axes, idx):
            X, V, E = self.x[:, i], self.v[:, i], self.deviation[:, i]
            a = np.abs(E) / self.color_scale
            with np.errstate(divide="ignore", invalid="ignore"):
                level = (np.clip(1 + np.log10(a) / self.decades, 0, 1) if self.decades else np.minimum(a, 1))
            c = 0.5 + 0.5 * np.sign(E) * np.nan_to_num(level)
            N = X.size
            for k in range(E.size):
                a_, b_ = k, (k + 1) % N
                if not (np.isfinite(X[a_]) and np.isfinite(X[b_])):
                    continue
                if ring:
                    th1 = 2 * np.pi * X[b_] / self.circumference
                    th2 = th1 + 2 * np.pi * ((X[a_] - X[b_]) % self.circumference) / self.circumference
                    th = np.linspace(th1, th2, 30)
                    ax.plot(np.cos(th), np.sin(th), color=cmap(c[k]), lw=4, solid_capstyle="butt")
                else:
                    ax.plot([X[b_], X[a_]], [0, 0], color=cmap(c[k]), lw=4, solid_capstyle="butt")
            ok = np.isfinite(X)
            off = 0.25 * V[ok] / v_max
            if ring:
                th = 2 * np.pi * X[ok] / self.circumference
                ax.scatter(np.cos(th) * (1 + off), np.sin(th) * (1 + off), s=14, color="0.15", zorder=3)
                ax.set_xlim(-1.4, 1.4)
                ax.set_ylim(-1.4, 1.4)
                ax.set_aspect("equal")
                ax.set_title(f"t = {self.t[i]:.2f}", fontsize=11)
            else:
                ax.scatter(X[ok], off, s=14, color="0.15", zorder=3)
                ax.set_xlim(lo - pad, hi + pad)
                ax.set_ylim(-0.4, 0.4)
                ax.text(0.005, 0.95, f"t = {self.t[i]:.2f}", transform=ax.transAxes, va="top", fontsize=11)
            ax.set_axis_off()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100)
        return buf.getvalue()


def _number(x: float) -> str:
    """A short plain-text number for the legend: decimals, or a power of ten in Unicode (no e-notation)."""
    if x == 0 or 1e-3 <= abs(x) < 1e4:
        return f"{x:.3g}"
    e = int(math.floor(math.log10(abs(x))))
    m = x / 10 ** e
    sup = str(e).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))
    return (f"10{sup}" if abs(m - 1) < 5e-3 else f"{m:.2g}×10{sup}").replace("-", "−")


def _rows(name, a, n_t):
    """``a`` as a float array (rows, n_t); NaN allowed (a flyer whose run ended), infinities not."""
    try:
        arr = np.array(a, dtype=float, ndmin=2)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real array of shape (n_flyers, n_times); got {type(a).__name__}") from None
    if np.asarray(a).dtype.kind not in "fiu":
        raise ValueError(f"{name} must hold real numbers; got dtype {np.asarray(a).dtype}")
    if arr.ndim != 2 or arr.shape[1] != n_t:
        raise ValueError(f"{name} must have shape (n_flyers, n_times = {n_t}); got shape {np.shape(a)}")
    if np.any(np.isinf(arr)) or np.any(np.abs(arr[np.isfinite(arr)]) > 1e12):
        raise ValueError(f"{name} must be finite (NaN marks a flyer no longer in the run) and below 1e12 in size")
    return arr


def _encode(a, digits, significant=False):
    """Nested lists per frame (columns of ``a``), rounded, NaN as null."""
    out = []
    for col in np.asarray(a).T:
        row = []
        for v in col:
            if not math.isfinite(v):
                row.append(None)
            elif significant:
                row.append(float(f"{v:.{digits}g}"))
            else:
                r = round(float(v), digits)
                row.append(0.0 if r == 0 else r)
        out.append(row)
    return out


def formation_animation(t, x, v, gap, *, circumference=None, frame_speed=None, max_frames: int = 300,
                        color_scale=None, decades=None, title: str = "", play_seconds=15.0,
                        max_bytes: int = MAX_BYTES) -> Animation:
    r"""A player of a formation in motion from sampled data (see the module docstring).

    Parameters
    ----------
    t : array, shape (n_t,)
        Strictly increasing times (periods), at least two.
    x : array, shape (N, n_t)
        Positions :math:`X_n(t)` of the N flyers (N >= 2, leader first); NaN where a flyer is no longer
        in the run (after a collision or break-up).
    v : array, shape (N, n_t)
        Flapping velocities :math:`V_n(t)` (NaN like ``x``).
    gap : float or array, shape (n_gaps,) or (n_gaps, n_t)
        The nominal gaps (> 0): the lattice's, or the formation's unperturbed gap; n_gaps = N - 1 for a
        line (gap k between flyers k and k + 1, 0-based), N for a ring (the closing gap
        :math:`X_N+C-X_1` last).
    circumference : float, optional
        A ring's :math:`C` (the flyers are drawn around a circle); default a line.
    frame_speed : float, optional
        The positions are shown in the frame moving at this speed; default the leader's mean speed over
        the data.
    max_frames : int
        At most this many frames, in [2, MAX_FRAMES]: more samples are thinned evenly (first and last kept).
    color_scale : float, optional
        Deviation at which a gap's colour saturates (> 0); default the largest deviation in the data,
        but at least 1 % of the smallest nominal gap.
    decades : int, optional
        Colours on a logarithmic scale over this many decades below ``color_scale``, in [1, 15] (a wave
        that grows by orders of magnitude); default linear.
    title : str
        Plain text shown above the player (and the sentence that stands for it in the PDF).
    play_seconds : float
        Seconds one pass through all frames takes, in [1, 600].
    max_bytes : int
        Largest HTML accepted, in [10 000, MAX_BYTES]; a bigger player raises ``ValueError`` (use fewer
        frames or flyers).

    Returns
    -------
    Animation
    """
    t = real_array("t", t, lo=-1e6, hi=1e6)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError(f"t must be a 1-D strictly increasing array of at least two times; got shape {t.shape}")
    x = _rows("x", x, t.size)
    N = x.shape[0]
    if N < 2:
        raise ValueError(f"x must hold at least two flyers (rows); got {N}")
    v = _rows("v", v, t.size)
    if v.shape != x.shape:
        raise ValueError(f"v must have the shape of x, {x.shape}; got {v.shape}")
    ring = circumference is not None
    C = positive("circumference", circumference) if ring else None
    n_gaps = N if ring else N - 1
    g = real_array("gap", gap, lo=0.0, hi=1e12, lo_open=True)
    if g.ndim == 0:
        g = np.full((n_gaps, t.size), float(g))
    elif g.shape == (n_gaps,):
        g = np.repeat(g[:, None], t.size, axis=1)
    elif g.shape != (n_gaps, t.size):
        raise ValueError(f"gap must be a number or have shape (n_gaps,) = ({n_gaps},) or (n_gaps, n_t) = "
                         f"({n_gaps}, {t.size}); got shape {g.shape}")
    max_frames = positive_int("max_frames", max_frames, minimum=2, maximum=MAX_FRAMES)
    play_seconds = positive("play_seconds", play_seconds, upper=600.0)
    if play_seconds < 1:
        raise ValueError(f"play_seconds must lie in [1, 600]; got {play_seconds!r}")
    max_bytes = positive_int("max_bytes", max_bytes, minimum=10_000, maximum=MAX_BYTES)
    if decades is not None:
        decades = positive_int("decades", decades, minimum=1, maximum=15)
    if not isinstance(title, str) or len(title) > 500:
        raise ValueError(f"title must be a str of at most 500 characters; got {type(title).__name__}")
    if not np.all(np.isfinite(x[:, 0])) or not np.all(np.isfinite(v[:, 0])):
        raise ValueError("x and v must be finite at the first time (every flyer starts in the run)")
    if np.any(np.isfinite(x) != np.isfinite(v)):
        raise ValueError("v must be NaN exactly where x is (a flyer no longer in the run)")

    idx = np.unique(np.round(np.linspace(0, t.size - 1, min(max_frames, t.size))).astype(int))
    t, x, v, g = t[idx], x[:, idx], v[:, idx], g[:, idx]
    if frame_speed is None:
        lead = x[0]
        ok = np.flatnonzero(np.isfinite(lead))
        frame_speed = float((lead[ok[-1]] - lead[ok[0]]) / (t[ok[-1]] - t[ok[0]])) if ok.size > 1 else 0.0
    else:
        frame_speed = float(real_array("frame_speed", frame_speed, lo=-1e6, hi=1e6))
    with np.errstate(invalid="ignore"):
        xs = x - frame_speed * t[None]
        gaps = x[:-1] - x[1:]
        if ring:
            gaps = np.concatenate([gaps, (x[-1] + C - x[0])[None]])
        dev = gaps - g
    finite = dev[np.isfinite(dev)]
    if color_scale is None:
        top = float(np.max(np.abs(finite))) if finite.size else 0.0
        color_scale = max(top, 0.01 * float(np.min(g)))       # round-off deviations stay grey
    else:
        color_scale = positive("color_scale", color_scale)
    vv = v[np.isfinite(v)]
    v_max = float(np.max(np.abs(vv))) if vv.size else 0.0
    xx = xs[np.isfinite(xs)]
    if ring:
        xs = np.where(np.isfinite(xs), np.mod(xs, C), np.nan)
        span = (0.0, C)
    else:
        pad = 0.6 * float(np.median(g))
        span = (float(xx.min()) - pad, float(xx.max()) + pad)
    for a in (t, xs, v, dev):
        a.setflags(write=False)

    data = {"t": [round(float(s), 4) for s in t], "x": _encode(xs, _X_DIGITS), "v": _encode(v, _V_DIGITS),
            "e": _encode(dev, _E_DIGITS, significant=True), "span": [round(span[0], 4), round(span[1], 4)],
            "ring": ring, "vmax": v_max, "scale": color_scale, "decades": decades,
            "ms": max(15, int(round(1000 * play_seconds / t.size)))}
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False)
    uid = "ffanim-" + hashlib.sha256((payload + title).encode()).hexdigest()[:12]
    page = _player(uid, payload, title, N, ring, color_scale, decades)
    if len(page.encode()) > max_bytes:
        raise ValueError(f"the player would take {len(page.encode()) / 1e3:.0f} kB, above max_bytes = {max_bytes}: "
                         f"use fewer frames (max_frames = {max_frames}) or flyers")
    return Animation(t, xs, v, dev, C, frame_speed, float(color_scale), decades, title, page)


def _player(uid, payload, title, N, ring, scale, decades):
    """The player's HTML: a figure with the SVG, the controls, a legend, the JSON and the script."""
    legend = f"gap closer than nominal by {_number(scale)} or more"
    legend_w = f"wider by {_number(scale)} or more"
    lscale = (f"; colour on a log scale over {decades} decades" if decades else "")
    vb = "0 0 420 420" if ring else "0 0 800 130"
    svg_style = "width:100%;max-width:380px;height:auto;display:block;margin:0 auto" if ring else \
        "width:100%;height:auto;display:block"
    cap = _html.escape(title)
    label = _html.escape(title or "A formation in motion")
    return f"""<figure class="ff-animation" id="{uid}" data-flyers="{N}" data-frame="0" style="margin:1em 0;max-width:100%">
<svg viewBox="{vb}" role="img" aria-label="{label}" style="{svg_style};box-sizing:border-box;background:#fafafa;border:1px solid #ddd;border-radius:4px"></svg>
<div class="ff-controls" style="display:flex;flex-wrap:wrap;align-items:center;gap:0.5em;margin-top:0.4em;font-size:0.9em">
<button type="button" class="ff-play" style="min-width:5em;padding:0.2em 0.6em">Play</button>
<input type="range" class="ff-slider" min="0" max="0" value="0" step="1" aria-label="time" style="flex:1 1 10em;min-width:8em;max-width:100%">
<span class="ff-time" style="font-variant-numeric:tabular-nums;min-width:6.5em">t = 0</span>
</div>
<figcaption style="font-size:0.85em;margin-top:0.3em">{cap}{' ' if cap else ''}<span style="white-space:nowrap">
<span style="display:inline-block;width:1.6em;height:0.6em;background:#2166ac;vertical-align:middle"></span> {legend},</span>
<span style="white-space:nowrap"><span style="display:inline-block;width:1.6em;height:0.6em;background:#b2182b;vertical-align:middle"></span>
{legend_w}</span>{lscale}; a marker's offset from the {'circle' if ring else 'line'} is its flapping velocity, the
larger marker is flyer 1{'' if ring else ', the leader'}.</figcaption>
<script type="application/json" class="ff-data">{payload}</script>
<script>{_SCRIPT}</script>
</figure>"""


_SCRIPT = r"""(function () {
var root = document.currentScript.parentElement;
var D = JSON.parse(root.querySelector('script.ff-data').textContent);
var svg = root.querySelector('svg'), NS = svg.namespaceURI;
var btn = root.querySelector('.ff-play'), sl = root.querySelector('.ff-slider'), lab = root.querySelector('.ff-time');
var nF = D.t.length, N = D.x[0].length, G = D.e[0].length;
sl.max = String(nF - 1);
function el(tag, attrs) { var e = document.createElementNS(NS, tag); for (var k in attrs) e.setAttribute(k, attrs[k]); svg.appendChild(e); return e; }
var R = 150, cx = 210, cy = 210, amp = D.ring ? 32 : 40, base = 65;
if (D.ring) el('circle', {cx: cx, cy: cy, r: R, fill: 'none', stroke: '#e4e4e4', 'stroke-width': 1});
else el('line', {x1: 10, y1: base, x2: 790, y2: base, stroke: '#e4e4e4', 'stroke-width': 1});
var gaps = [], wings = [], dots = [];
for (var k = 0; k < G; k++) gaps.push(el(D.ring ? 'path' : 'line', {'stroke-width': 5, 'stroke-linecap': 'butt', fill: 'none'}));
for (var n = 0; n < N; n++) wings.push(el('line', {stroke: '#555', 'stroke-width': 1.5}));
for (var n = 0; n < N; n++) dots.push(el('circle', {r: n === 0 ? 6 : 4.5, fill: n === 0 ? '#000' : '#333'}));
function mix(a, b, s) { return Math.round(a + (b - a) * s); }
function colour(e) {
  if (e === null) return 'none';
  var a = Math.abs(e) / D.scale, s;
  if (D.decades) s = a > 0 ? Math.min(1, Math.max(0, 1 + Math.log10(a) / D.decades)) : 0; else s = Math.min(1, a);
  var c = e < 0 ? [33, 102, 172] : [178, 24, 43];
  return 'rgb(' + mix(217, c[0], s) + ',' + mix(217, c[1], s) + ',' + mix(217, c[2], s) + ')';
}
function at(x, off) {
  if (D.ring) { var th = 2 * Math.PI * x / D.span[1], r = R + off; return [cx + r * Math.cos(th), cy - r * Math.sin(th)]; }
  return [10 + 780 * (x - D.span[0]) / (D.span[1] - D.span[0]), base - off];
}
function show(i) {
  var X = D.x[i], V = D.v[i], E = D.e[i];
  for (var k = 0; k < G; k++) {
    var a = k, b = (k + 1) % N, g = gaps[k];
    if (X[a] === null || X[b] === null) { g.setAttribute('visibility', 'hidden'); continue; }
    g.setAttribute('visibility', 'visible'); g.setAttribute('stroke', colour(E[k]));
    var p = at(X[a], 0), q = at(X[b], 0);
    if (D.ring) {
      var d = ((X[a] - X[b]) % D.span[1] + D.span[1]) % D.span[1];
      g.setAttribute('d', 'M' + q[0].toFixed(1) + ' ' + q[1].toFixed(1) + ' A' + R + ' ' + R + ' 0 ' +
                     (d > D.span[1] / 2 ? 1 : 0) + ' 0 ' + p[0].toFixed(1) + ' ' + p[1].toFixed(1));
    } else { g.setAttribute('x1', p[0].toFixed(1)); g.setAttribute('y1', p[1]); g.setAttribute('x2', q[0].toFixed(1)); g.setAttribute('y2', q[1]); }
  }
  for (var n = 0; n < N; n++) {
    if (X[n] === null) { dots[n].setAttribute('visibility', 'hidden'); wings[n].setAttribute('visibility', 'hidden'); continue; }
    var off = D.vmax > 0 ? amp * V[n] / D.vmax : 0, p0 = at(X[n], 0), p1 = at(X[n], off);
    dots[n].setAttribute('visibility', 'visible'); wings[n].setAttribute('visibility', 'visible');
    dots[n].setAttribute('cx', p1[0].toFixed(1)); dots[n].setAttribute('cy', p1[1].toFixed(1));
    wings[n].setAttribute('x1', p0[0].toFixed(1)); wings[n].setAttribute('y1', p0[1].toFixed(1));
    wings[n].setAttribute('x2', p1[0].toFixed(1)); wings[n].setAttribute('y2', p1[1].toFixed(1));
  }
  sl.value = String(i); lab.textContent = 't = ' + D.t[i].toFixed(2); root.setAttribute('data-frame', String(i));
}
var timer = null, frame = 0;
function stop() { if (timer !== null) { clearInterval(timer); timer = null; } btn.textContent = 'Play'; }
btn.addEventListener('click', function () {
  if (timer !== null) { stop(); return; }
  if (frame >= nF - 1) frame = 0;
  btn.textContent = 'Pause';
  timer = setInterval(function () { frame += 1; if (frame >= nF) { frame = nF - 1; stop(); } show(frame); }, D.ms);
});
sl.addEventListener('input', function () { frame = parseInt(sl.value, 10) || 0; show(frame); });
show(0); root.setAttribute('data-ready', '1');
})();"""


def _check_flapping(flapping, t, N):
    """(N, n_t) flapping velocities from an object with ``V(t)`` (rows for every flyer), one callable
    shared by all flyers, or one callable per flyer."""
    if flapping is None:
        raise ValueError("flapping must be given: an object with V(t) (a SeparationFlapping or RingSeparationFlapping), "
                         "one callable V(t) shared by every flyer, or a sequence of N callables")
    if hasattr(flapping, "V") and callable(flapping.V):
        V = np.asarray(flapping.V(t), dtype=float)
        if V.ndim != 2 or V.shape[0] < N:
            raise ValueError(f"flapping.V(t) must have at least n_flyers = {N} rows; got shape {V.shape}")
        return V[:N]
    if callable(flapping):
        V = np.broadcast_to(np.asarray(flapping(t), dtype=float), t.shape)
        return np.repeat(V[None], N, axis=0)
    try:
        funcs = list(flapping)
    except TypeError:
        raise ValueError(f"flapping must be a flapping object, a callable or a sequence of callables; "
                         f"got {type(flapping).__name__}") from None
    if len(funcs) != N or not all(callable(f) for f in funcs):
        raise ValueError(f"flapping as a sequence must hold one callable per flyer, n_flyers = {N} (leader first); "
                         f"got {len(funcs)} items")
    return np.stack([np.broadcast_to(np.asarray(f(t), dtype=float), t.shape) for f in funcs])


def run_animation(run, flapping, *, t_start=0.0, t_end=None, n_frames: int = 240, gap=None, **options) -> Animation:
    r"""The player of a run of :func:`flapping_formations.simulate` (line or ring).

    Parameters
    ----------
    run : SimulationResult
    flapping : object with ``V(t)``, callable, or sequence of callables
        The flyers' flapping velocities, the leader's included: a
        :class:`~flapping_formations.SeparationFlapping` or
        :class:`~flapping_formations.beyond.rings.RingSeparationFlapping` (rows for every flyer), one
        vectorised callable shared by every flyer (``Flapping.cosine()``), or one callable per flyer.
    t_start, t_end : float
        The animated span, :math:`0\le` ``t_start`` < ``t_end`` :math:`\le` the time the run reached
        (default that time).
    n_frames : int
        Frames, evenly spaced, in [2, MAX_FRAMES].
    gap : float or array, optional
        Nominal gaps; default a ring's :math:`C/N`, a line's initial gaps.
    options
        Passed on to :func:`formation_animation` (``title``, ``color_scale``, ``decades``, ...).
    """
    needed = ("X", "t_end", "n_flyers", "formation", "circumference", "initial_gaps")
    if not all(hasattr(run, a) for a in needed):
        raise ValueError(f"run must be a SimulationResult (flapping_formations.simulate); got {type(run).__name__}")
    n_frames = positive_int("n_frames", n_frames, minimum=2, maximum=MAX_FRAMES)
    reached = float(run.t_end)
    t1 = reached if t_end is None else float(real_array("t_end", t_end, lo=0.0, hi=reached, lo_open=True))
    t0 = float(real_array("t_start", t_start, lo=0.0, hi=reached))
    if not t0 < t1:
        raise ValueError(f"t_start must be below t_end = {t1:g}; got {t0!r}")
    t = np.linspace(t0, t1, n_frames)
    N = int(run.n_flyers)
    ring = bool(run.formation.closed)
    V = _check_flapping(flapping, t, N)
    if gap is None:
        gap = run.circumference / N if ring else np.asarray(run.initial_gaps, dtype=float)
    return formation_animation(t, run.X(t), V, gap, circumference=run.circumference if ring else None,
                               max_frames=n_frames, **options)


def chain_animation(lattice, run, *, n_flyers=None, t_end=None, max_frames: int = 300, **options) -> Animation:
    r"""The player of a chain run about its lattice (:func:`flapping_formations.beyond.passive.chain_run`).

    The gaps are the lattice's, :math:`d_n^{\rm lat}(t)`, plus the run's deviations; positions follow
    from the leader's (on the lattice), the flapping from the lattice's law, and each gap is coloured by
    its deviation from the lattice gap at that time.  Frames are the run's own samples (thinned to
    ``max_frames``), in the frame moving at the lattice's mean speed.

    Parameters
    ----------
    lattice : Lattice
        The lattice the run started from (:func:`~flapping_formations.beyond.passive.passive_lattice`,
        :func:`~flapping_formations.beyond.passive.separation_lattice`).
    run : ChainRun
    n_flyers : int, optional
        Show the first ``n_flyers`` (>= 2, leader included); default all of the run.
    t_end : float, optional
        Last time shown (default the run's end).
    max_frames : int
        At most this many frames.
    options
        Passed on to :func:`formation_animation` (``title``, ``color_scale``, ``decades``, ...).
    """
    if not all(hasattr(lattice, a) for a in ("X", "flapping", "mean_speed", "n_flyers", "gap")):
        raise ValueError(f"lattice must be a Lattice (beyond.passive); got {type(lattice).__name__}")
    if not all(hasattr(run, a) for a in ("t", "deviation", "epsilon")):
        raise ValueError(f"run must be a ChainRun (beyond.passive.chain_run); got {type(run).__name__}")
    dev = np.asarray(run.deviation, dtype=float)
    N_run = dev.shape[0] + 1
    if N_run > lattice.n_flyers:
        raise ValueError(f"run has {N_run} flyers, more than the lattice's {lattice.n_flyers}: not a run of this lattice")
    N = N_run if n_flyers is None else positive_int("n_flyers", n_flyers, minimum=2, maximum=N_run)
    t_all = np.asarray(run.t, dtype=float)
    last = t_all[-1] if t_end is None else float(real_array("t_end", t_end, lo=t_all[0], hi=t_all[-1], lo_open=True))
    keep = np.flatnonzero(t_all <= last + 1e-12)
    if keep.size < 2:
        raise ValueError(f"t_end must leave at least two samples of the run; got {t_end!r}")
    t = t_all[keep]
    rows = np.arange(N)
    X = lattice.X(rows[:, None], t[None])
    d_lat = X[:-1] - X[1:]
    d = d_lat + dev[:N - 1, keep]
    pos = np.concatenate([X[:1], X[:1] - np.cumsum(d, axis=0)])
    V = np.asarray(lattice.flapping(rows[:, None], t[None]), dtype=float) * np.ones_like(pos)
    V = np.where(np.isfinite(pos), V, np.nan)
    return formation_animation(t, pos, V, d_lat, frame_speed=lattice.mean_speed, max_frames=max_frames, **options)
