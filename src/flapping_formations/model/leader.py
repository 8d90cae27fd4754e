r"""The solved leader as an object: :class:`Leader` (a solo flyer on its periodic orbit) and
:class:`LagSpline` (a fast periodic table of its lag :math:`t-t_2(t)`).

The model layer holds the types that the engines consume; :func:`~flapping_formations.analysis.solo.solve_leader`
(the analysis layer) computes a :class:`Leader`.
"""

from __future__ import annotations

import math
import numpy as np
from scipy.interpolate import CubicSpline
from ..numerics.chebyshev import PiecewiseChebyshev
from ..numerics.validate import broadcast_shape, positive_int, real_array, times
from .equations import Model

__all__ = ["Leader", "LagSpline"]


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

        ``t`` (times in ``numerics.validate.TIME_RANGE``) and ``d`` (finite, >= 0) broadcast against each other.
        """
        d = real_array("d", d, lo=0.0)
        t = times("t", t)
        broadcast_shape(t=t, d=d)
        return self.X_inv(self.X(t) - d)

    def sample(self, n: int):
        """Uniform samples :math:`t_j=j/n`, :math:`j<n`, and :math:`U(t_j)`; ``n`` an integer in :math:`[1, 2^{26}]`."""
        n = positive_int("n", n, maximum=2**26)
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
        k_max = positive_int("k_max", k_max, minimum=0, maximum=2**16)
        n = max(4096, 8 * (k_max + 1)) if n_samples is None else positive_int(
            "n_samples", n_samples, minimum=2 * k_max + 1, maximum=2**26)
        t = period * np.arange(n) / n
        return (np.fft.rfft(self.U(t)) / n)[:k_max + 1]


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
        d = np.atleast_1d(real_array("d_values", d_values, lo=0.0))
        n = positive_int("n", n, minimum=8, maximum=2**20)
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

