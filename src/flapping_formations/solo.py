r"""The solo flyer (the formation's leader) in its periodic steady state.

The leader obeys :math:`\dot X_1 = U_1`, :math:`\dot U_1=\gamma_1(T(V_1)-D(U_1))` (the laws of
:class:`~flapping_formations.model.Model`; the paper's :math:`2V_1^2-U_1^{3/2}`) with a
prescribed unit-period flapping :math:`V_1`.  Its periodic orbit is computed by
spectral-element collocation (Chebyshev-Lobatto panels, adaptively split until the
Chebyshev tail is below the requested tolerance), marched over one period and closed
by Newton's method on :math:`U_1(0)`.  The result is stored as a piecewise Chebyshev
series whose exact antiderivative gives :math:`X_1`, so that :math:`X_1' = U_1` holds
identically and :math:`X_1^{-1}` is a safeguarded Newton inversion of a monotone
polynomial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from ._chebyshev import PiecewiseChebyshev, lobatto
from ._validate import in_range, positive
from .flapping import Flapping, as_flapping
from .model import GAMMA_RANGE, Model

__all__ = ["Leader", "LagSpline", "solve_leader", "leader_transient", "LeaderTransient"]

_P = 20            # Chebyshev degree per panel
_MIN_PANEL = 1e-7


def _solve_panel(model, gamma, flapping, a, h, ua, guess=None):
    """Collocation on one panel: node values, d(u_end)/d(u_a), and a success flag."""
    x, to_coef, S = lobatto(_P)
    t = a + h * (x + 1) / 2
    v2 = model.thrust(flapping(t))
    u = np.full(_P + 1, ua) if guess is None else guess.copy()
    u[0] = ua
    Sh = (h / 2) * S[1:, :]
    eye = np.eye(_P)
    for _ in range(30):
        if np.any(u <= 0):
            return None, None, False
        f = gamma * (v2 - model.drag(u))
        r = u[1:] - ua - Sh @ f
        fu = -gamma * model.drag_slope(u)
        J = eye - Sh[:, 1:] * fu[1:]
        du = np.linalg.solve(J, -r)
        u[1:] += du
        if np.max(np.abs(du)) <= 1e-15 * np.max(np.abs(u)):
            break
    else:
        return None, None, False
    if np.any(u <= 0):
        return None, None, False
    fu = -gamma * model.drag_slope(u)
    J = eye - Sh[:, 1:] * fu[1:]
    dr_dua = -1 - Sh[:, 0] * fu[0]
    sens = np.linalg.solve(J, -dr_dua)
    return u, sens[-1], True


def _tail_ok(u, rtol):
    _, to_coef, _ = lobatto(_P)
    a = to_coef @ u
    tail = max(abs(a[-1]), abs(a[-2]), abs(a[-3]))
    tol = max(rtol * np.min(np.abs(u)), 30 * np.finfo(float).eps * np.max(np.abs(u)))
    return tail <= tol, tail / max(tol, 1e-300)


def _march(model, gamma, flapping, u0, edges, rtol, adapt):
    """March the collocation over [0, 1]; returns edges, node values, d u(1)/d u(0)."""
    out_edges = [0.0]
    vals = []
    g = 1.0
    ua = u0
    queue = list(zip(edges[:-1], np.diff(edges)))[::-1]
    while queue:
        a, h = queue.pop()
        u, s, ok = _solve_panel(model, gamma, flapping, a, h, ua)
        good = ok and (not adapt or _tail_ok(u, rtol)[0])
        if not good:
            if h < _MIN_PANEL:
                raise RuntimeError(f"solo flyer collocation could not resolve the solution near t = {a:.6g} "
                                   f"(gamma = {gamma:g}); panel width fell below {_MIN_PANEL:g}")
            queue.append((a + h / 2, h / 2))
            queue.append((a, h / 2))
            continue
        vals.append(u)
        out_edges.append(a + h)
        g *= s
        ua = u[-1]
    return np.array(out_edges), np.array(vals), g


class Leader:
    r"""A solo flyer in its periodic steady state (immutable).

    All methods are vectorised over their array argument and valid for every real time
    (the orbit is periodic), negative times included.

    Attributes
    ----------
    model : Model
        The flyer-wake model the orbit solves (its :math:`\gamma_1`, drag law); the same model
        governs the followers of any formation this leader leads.
    gamma : float
        The leader's :math:`\gamma_1` (``model.leader_gamma``).
    flapping : Flapping
        The prescribed flapping velocity :math:`V_1`.
    mean_speed : float
        :math:`\bar U = X_1(t+1)-X_1(t)`.
    U0 : float
        :math:`U_1(0)` on the periodic orbit.
    n_panels : int
        Number of collocation panels used.
    """

    __slots__ = ("model", "gamma", "flapping", "_rep", "mean_speed", "U0", "n_panels", "rtol", "_fourier_cache")

    def __init__(self, model: Model, flapping, rep: PiecewiseChebyshev, rtol):
        self.model = model
        self.gamma = model.leader_gamma
        self.flapping = flapping
        self._rep = rep
        self.mean_speed = rep.total
        self.U0 = float(rep.value(np.array([0.0]))[0])
        self.n_panels = len(rep.h)
        self.rtol = rtol
        self._fourier_cache = {}

    def __setattr__(self, name, value):
        if hasattr(self, "_fourier_cache") and name != "_fourier_cache":
            raise AttributeError("Leader is immutable")
        object.__setattr__(self, name, value)

    def __repr__(self):
        beta = "" if self.model.beta == 1.5 else f", beta={self.model.beta:g}"
        return (f"Leader(gamma={self.gamma:g}{beta}, flapping={self.flapping.label!r}, "
                f"mean_speed={self.mean_speed:.12g})")

    # -- state ------------------------------------------------------------------------
    def U(self, t):
        r"""Propulsive speed :math:`U_1(t)`, same shape as ``t``."""
        t = np.asarray(t, dtype=float)
        return self._rep.value(t - np.floor(t))

    def U_small(self, t):
        """:meth:`U` for a short 1-d array ``t`` (tens of points, inside a right-hand side; see
        ``PiecewiseChebyshev.value_few``)."""
        return self._rep.value_few(t - np.floor(t))

    def U_scalar(self, t: float) -> float:
        """:meth:`U` at one time, as a Python float (for scalar ODE right-hand sides)."""
        t = float(t)
        return self._rep.scalar_value(t - math.floor(t))

    def dU(self, t):
        r"""Acceleration :math:`\dot U_1=\gamma_1(T(V_1)-D(U_1))`, same shape as ``t``."""
        t = np.asarray(t, dtype=float)
        return self.model.leader_rhs(self.gamma, self.flapping(t), self.U(t))

    def X(self, t):
        r"""Position :math:`X_1(t)` with :math:`X_1(0)=0`, same shape as ``t``."""
        t = np.asarray(t, dtype=float)
        n = np.floor(t)
        return n * self.mean_speed + self._rep.integral(t - n)

    def X_inv(self, x):
        r"""The time :math:`X_1^{-1}(x)` at which the leader is at position ``x``."""
        x = np.asarray(x, dtype=float)
        n = np.floor(x / self.mean_speed)
        y = x - n * self.mean_speed
        # guard the top end against round-off (y may equal mean_speed)
        over = y >= self.mean_speed
        n = np.where(over, n + 1, n)
        y = np.where(over, y - self.mean_speed, y)
        y = np.clip(y, 0.0, self.mean_speed)
        return n + self._rep.invert_integral(y)

    def earlier_time(self, t, d):
        r""":math:`t_2(t) = X_1^{-1}(X_1(t)-d)`: when the leader was a distance ``d`` behind its position at ``t``.

        ``t`` and ``d`` broadcast against each other; ``d`` must be non-negative.
        """
        d = np.asarray(d, dtype=float)
        if np.any(d < 0) or not np.all(np.isfinite(d)):
            raise ValueError("d must be finite and non-negative")
        return self.X_inv(self.X(t) - d)

    def sample(self, n: int):
        """Uniform samples t_j = j/n, j < n, and U(t_j)."""
        t = np.arange(n) / n
        return t, self.U(t)

    def U_fourier(self, k_max: int, *, period: float = 1.0, n_samples: int | None = None):
        r"""Fourier coefficients :math:`\hat U^k`, k = 0..k_max, of :math:`U_1(t)=\sum_k \hat U^k e^{2\pi i k t/T}`.

        ``period`` T may be 1 or, for a leader with only odd harmonics (whose speed has
        period 1/2), 0.5 -- the paper's expansion in :math:`e^{4\pi i k t}`.
        """
        if period not in (1.0, 0.5):
            raise ValueError(f"period must be 1.0 or 0.5; got {period!r}")
        if period == 0.5 and not self.flapping.half_antiperiodic:
            raise ValueError("period=0.5 needs a flapping velocity with only odd harmonics")
        n = n_samples or max(4096, 8 * (k_max + 1))
        t = period * np.arange(n) / n
        return (np.fft.rfft(self.U(t)) / n)[:k_max + 1]


def _leader_model(gamma, beta) -> Model:
    """The model of ``solve_leader``/``leader_transient``: a Model, or a gamma (scalar or per flyer) and beta."""
    if isinstance(gamma, Model):
        if beta is not None and float(beta) != gamma.beta:
            raise ValueError(f"beta = {beta!r} contradicts the model's beta = {gamma.beta:g}; pass one of them")
        return gamma
    if isinstance(gamma, bool) or gamma is None:
        raise ValueError(f"gamma must be a Model, a float in [{GAMMA_RANGE[0]:g}, {GAMMA_RANGE[1]:g}] or one "
                         f"float per flyer; got {gamma!r}")
    return Model(gamma=gamma) if beta is None else Model(gamma=gamma, beta=beta)


def solve_leader(gamma, flapping=None, *, beta=None, rtol: float = 1e-13) -> Leader:
    r"""Solve for the periodic steady state of a solo flyer.

    Parameters
    ----------
    gamma : float, sequence of float, or Model
        :math:`\gamma\in[10^{-3},10^4]` (validated; the tested range is :math:`10^{-2}` to :math:`10^3`), one value per
        flyer (the leader's is the first), or a :class:`~flapping_formations.model.Model`.
    flapping : Flapping, mapping of Fourier coefficients, callable, or None
        Leader flapping velocity :math:`V_1(t)` of unit period; None means :math:`\cos 2\pi t`.
    beta : float, optional
        Drag exponent :math:`\beta` in [1, 4] (default 3/2, the paper); must agree with a given Model.
    rtol : float
        Target relative accuracy of :math:`U_1` (Chebyshev-tail criterion on each panel).

    Returns
    -------
    Leader
        Carrying the model (``leader.model``), which every formation behind it uses.  For the
        default flapping (``None``) the orbit of a model and ``rtol`` is solved once and the same
        (immutable) Leader is returned by later calls, so that work keyed on the leader
        (e.g. its uniformised-time spectrum) is shared.
    """
    model = _leader_model(gamma, beta)
    rtol = in_range("rtol", rtol, 1e-15, 1e-4)
    if flapping is None:                  # the paper's cosine: one (immutable) Leader per model and rtol
        return _cosine_leader(model, rtol)
    return _solve_leader(model, as_flapping(flapping), rtol)


@lru_cache(maxsize=128)
def _cosine_leader(model: Model, rtol: float) -> Leader:
    return _solve_leader(model, as_flapping(None), rtol)


def _solve_leader(model: Model, flapping: Flapping, rtol: float) -> Leader:
    gamma = model.leader_gamma
    # a good first guess for U(0): linear response for small gamma, quasi-steady otherwise
    v0 = float(flapping(np.array([0.0]))[0])
    u0 = 1.0 if gamma < 3 else max(float(model.thrust(v0)) ** (1 / model.beta), 0.05)
    n0 = int(min(256, max(8, 4 * np.sqrt(gamma))))
    edges = np.linspace(0, 1, n0 + 1)
    edges, vals, g = _march(model, gamma, flapping, u0, edges, rtol, adapt=True)
    for it in range(40):
        F = vals[-1, -1] - u0
        du0 = -F / (g - 1)
        u0 = u0 + du0
        edges, vals, g = _march(model, gamma, flapping, u0, edges, rtol, adapt=(it < 3))
        # |F| at round-off means converged; the closing error is then eps/(1 - g), tiny
        if abs(du0) <= 1e-15 * abs(u0) or abs(F) <= 4 * np.finfo(float).eps * abs(u0):
            break
    else:
        raise RuntimeError(f"periodic orbit of the solo flyer did not close (gamma = {gamma:g})")
    # final check of resolution on the converged mesh
    worst = max(_tail_ok(v, rtol)[1] for v in vals)
    if worst > 1:
        edges, vals, g = _march(model, gamma, flapping, u0, edges, rtol, adapt=True)
    vals[-1, -1] = vals[0, 0]  # close the orbit exactly (differs from u(1) by < 1e-15)
    return Leader(model, flapping, PiecewiseChebyshev(edges, vals), rtol)


@dataclass(frozen=True, repr=False)
class LeaderTransient:
    r"""An initial-value solution of the solo flyer, :math:`U_1(0)=U_0`, :math:`X_1(0)=0` (DOP853).

    Attributes
    ----------
    gamma, beta : float
        The leader's :math:`\gamma` and the drag exponent.
    U0, t_end : float
    t : ndarray, shape (m,)
        Output times (``t_eval``, else the integrator's steps).
    position, speed : ndarray, shape (m,)
        :math:`X_1` and :math:`U_1` at ``t``.
    nfev : int
        Right-hand-side evaluations.
    dense : scipy.integrate.OdeSolution
        The dense output; :meth:`X` and :meth:`U` evaluate it.
    """

    gamma: float
    beta: float
    U0: float
    t_end: float
    t: np.ndarray
    position: np.ndarray
    speed: np.ndarray
    nfev: int
    dense: object = field(compare=False)

    def X(self, t):
        r""":math:`X_1(t)` for :math:`t\in[0,t_{end}]` (same shape as ``t``)."""
        return self.dense(np.asarray(t, dtype=float))[0]

    def U(self, t):
        r""":math:`U_1(t)` for :math:`t\in[0,t_{end}]` (same shape as ``t``)."""
        return self.dense(np.asarray(t, dtype=float))[1]

    def __repr__(self):
        return (f"LeaderTransient(gamma={self.gamma:g}, beta={self.beta:g}, U0={self.U0:.6g}, t_end={self.t_end:g}, "
                f"{self.t.size} outputs)")


def leader_transient(gamma, U0, t_end, flapping=None, *, beta=None, rtol=1e-11, atol=1e-13, t_eval=None
                     ) -> LeaderTransient:
    r"""Integrate the solo flyer from :math:`U_1(0)=U_0` (an initial-value problem, DOP853).

    ``gamma`` and ``beta`` are as for :func:`solve_leader` (a Model is accepted).  Returns a
    :class:`LeaderTransient` (with dense output :meth:`~LeaderTransient.X`, :meth:`~LeaderTransient.U`).
    Used to show transients and as an independent check of :func:`solve_leader`.
    """
    model = _leader_model(gamma, beta)
    gamma = model.leader_gamma
    U0 = positive("U0", U0)
    t_end = positive("t_end", t_end)
    flapping = as_flapping(flapping)

    accel = model.scalar_acceleration(gamma)           # the model's laws at one point, plain Python

    def rhs(t, y):
        return [y[1], accel(flapping.scalar(t)[0], y[1])]

    sol = solve_ivp(rhs, (0.0, t_end), [0.0, U0], method="DOP853", rtol=rtol, atol=atol,
                    dense_output=True, t_eval=t_eval)
    if not sol.success:
        raise RuntimeError(f"solo-flyer transient integration failed: {sol.message}")
    for a in (sol.t, sol.y):
        a.setflags(write=False)
    return LeaderTransient(gamma=float(gamma), beta=float(model.beta), U0=U0, t_end=t_end, t=sol.t,
                           position=sol.y[0], speed=sol.y[1], nfev=int(sol.nfev), dense=sol.sol)


class LagSpline:
    r"""Periodic cubic spline of the lag :math:`\psi(t)=t-t_2(t)` behind ``leader`` for several gaps.

    Built from exact values of :meth:`Leader.earlier_time` at ``n`` uniform nodes per period;
    ``lag(t)`` has shape ``t.shape + (len(d_values),)``.  A fast replacement for
    ``earlier_time`` inside right-hand sides.

    Accuracy: :math:`|\psi_{spline}-\psi|\le10^{-12}` where the uniform table reaches it (checked
    at the ``n`` midpoints for every gap; :math:`\gamma\lesssim100`).  At large :math:`\gamma` the
    leader nearly stops once a period and :math:`t_2(t)` jumps across that stretch
    (:math:`dt_2/dt=U_1(t)/U_1(t_2)`, a kink about :math:`10^{-6}` wide at :math:`\gamma=10^4`; the uniform
    table was then off by up to :math:`5\cdot10^{-3}`); for such a gap the nodes are the uniform ones plus the
    ``n`` times at which :math:`t_2` is uniform (:math:`t=X_1^{-1}(X_1(\tau)+d)`), and the error is
    below :math:`10^{-9}` for :math:`\gamma\le10^4` (tested against a root-finder on :math:`X_1`).
    """

    TOL = 1e-12

    def __init__(self, leader: Leader, d_values, n: int = 8192):
        d = np.atleast_1d(np.asarray(d_values, dtype=float))
        tg = np.arange(n + 1) / n
        psi = tg[None, :] - leader.earlier_time(tg[None, :], d[:, None])
        psi[:, -1] = psi[:, 0]
        self.spline = CubicSpline(tg, psi.T, bc_type="periodic")
        self._nodes = self.spline.x.tolist()
        self._c = np.asarray(self.spline.c)          # (4, n, n_d): the property costs more than the cubic
        tm = (np.arange(n) + 0.5) / n
        err = np.max(np.abs(self.spline(tm).T - (tm[None, :] - leader.earlier_time(tm[None, :], d[:, None]))), axis=1)
        self.refined = {}
        for i in np.flatnonzero(~(err <= self.TOL)):
            s0 = leader.earlier_time(0.0, d[i])
            tb = leader.X_inv(leader.X(s0 + (np.arange(n) + 0.5) / n) + d[i])
            t = np.unique(np.concatenate([tg, tb[(tb > 0) & (tb < 1)]]))
            p = t - leader.earlier_time(t, d[i])
            p[-1] = p[0]
            self.refined[int(i)] = CubicSpline(t, p, bc_type="periodic")

    def scalar(self, t: float) -> np.ndarray:
        r"""The lags at one time ``t`` (a float), shape (len(d_values),): calling the spline without its
        array overhead (the spline's cubic on the uniform node interval holding ``t``, by Horner)."""
        if self.refined:
            return self(np.array(t, dtype=float))
        tt = t - math.floor(t)
        c = self._c
        n = c.shape[1]
        i = min(int(tt * n), n - 1)
        dx = tt - self._nodes[i]
        return ((c[0, i] * dx + c[1, i]) * dx + c[2, i]) * dx + c[3, i]

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        tt = t - np.floor(t)
        out = self.spline(tt)
        for i, sp in self.refined.items():
            out[..., i] = sp(tt)
        return out
