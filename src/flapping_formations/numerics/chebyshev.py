"""Piecewise Chebyshev representation of a periodic function and its antiderivative."""

from __future__ import annotations

import bisect
from functools import lru_cache

import numpy as np
from numpy.polynomial import chebyshev as C
from .roots import bracketed_newton


@lru_cache(maxsize=8)
def lobatto(p: int):
    """Chebyshev-Lobatto nodes on [-1, 1] (ascending), values->coefficients matrix, integration matrix."""
    x = -np.cos(np.pi * np.arange(p + 1) / p)
    V = C.chebvander(x, p)                      # V[i, k] = T_k(x_i)
    to_coef = np.linalg.inv(V)
    # S[i, m]: integral from -1 to x_i of the interpolant of the unit vector e_m
    Icoef = C.chebint(to_coef, m=1, lbnd=-1, axis=0)   # (p+2, p+1)
    S = C.chebvander(x, p + 1) @ Icoef
    for arr in (x, to_coef, S):
        arr.setflags(write=False)
    return x, to_coef, S


_ARANGE = np.arange(256.0)


def trig_vander(x: np.ndarray, deg: int) -> np.ndarray:
    r""":math:`T_k(x_i)=\cos(k\arccos x_i)`, k = 0..deg, shape (len x, deg + 1), for x in [-1, 1].

    A few array calls whatever the degree: cheaper than a Clenshaw recurrence (one call per
    degree) when many points are evaluated at once.
    """
    th = np.arccos(np.minimum(np.maximum(x, -1.0), 1.0))     # (np.clip costs more for short arrays)
    return np.cos(th[:, None] * _ARANGE[:deg + 1])


def clenshaw(coef: np.ndarray, idx: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Evaluate sum_k coef[idx, k] T_k(x) for per-point panel indices ``idx``.

    Each degree's coefficients are gathered from their column (a table of one value per panel,
    which stays in cache) as the recurrence needs them: for many points this is several times
    faster than gathering every point's whole row first, and the arithmetic is the same.
    """
    cT = coef.T
    b1 = np.zeros_like(x)
    b2 = np.zeros_like(x)
    x2 = 2 * x
    for k in range(coef.shape[1] - 1, 0, -1):
        b1, b2 = cT[k][idx] + x2 * b1 - b2, b1
    return cT[0][idx] + x * b1 - b2


def clenshaw_scalar(c_desc, x: float) -> float:
    """sum_k c_k T_k(x) at one point in pure Python; ``c_desc`` lists the coefficients highest degree first."""
    x2 = 2.0 * x
    b1 = b2 = 0.0
    for ck in c_desc[:-1]:
        b1, b2 = ck + x2 * b1 - b2, b1
    return c_desc[-1] + x * b1 - b2


class PiecewiseChebyshev:
    """A function on [0, 1) as Chebyshev series on panels, with exact antiderivative.

    ``values`` has shape (P, p+1): the function at the Lobatto nodes of each panel.
    """

    def __init__(self, edges: np.ndarray, values: np.ndarray):
        edges = np.asarray(edges, dtype=float)
        values = np.asarray(values, dtype=float)
        p = values.shape[1] - 1
        _, to_coef, _ = lobatto(p)
        self.edges = edges
        self.h = np.diff(edges)
        self.coef = values @ to_coef.T                            # (P, p+1)
        icoef = C.chebint(self.coef, m=1, lbnd=-1, axis=1) * (self.h[:, None] / 2)
        panel_int = C.chebval(1.0, icoef.T)                        # integral over each panel
        self.cum = np.concatenate([[0.0], np.cumsum(panel_int)])  # antiderivative at edges
        icoef[:, 0] += self.cum[:-1]
        self.icoef = icoef                                         # (P, p+2)
        self.total = float(self.cum[-1])
        for arr in (self.edges, self.h, self.coef, self.icoef, self.cum):
            arr.setflags(write=False)
        # plain-Python copies for scalar evaluation inside scalar ODE right-hand sides
        self._edges_list = self.edges.tolist()
        self._h_list = self.h.tolist()
        self._coef_lists = [row[::-1].tolist() for row in self.coef]   # highest degree first
        self._inv_coef = None                                      # built by the first inversion

    def locate(self, tau: np.ndarray):
        """Panel index and local coordinate in [-1, 1] for points ``tau`` in [0, 1]."""
        idx = np.searchsorted(self.edges, tau, side="right") - 1
        idx = np.clip(idx, 0, len(self.h) - 1)
        x = 2 * (tau - self.edges[idx]) / self.h[idx] - 1
        return idx, x

    def value(self, tau):
        idx, x = self.locate(tau)
        return clenshaw(self.coef, idx, x)

    def value_few(self, tau):
        r"""``value`` for a short 1-d array ``tau`` in [0, 1] (tens of points, inside a right-hand side).

        The series summed through :math:`T_k(x)=\cos(k\arccos x)` in a few array calls instead of a
        Clenshaw recurrence (one call per degree); equal to ``value`` to round-off.
        """
        idx = self.edges[1:-1].searchsorted(tau, side="right")     # panel index, in [0, P - 1] for tau in [0, 1]
        x = 2 * (tau - self.edges[idx]) / self.h[idx] - 1
        return np.einsum("ij,ij->i", self.coef[idx], trig_vander(x, self.coef.shape[1] - 1))

    def scalar_value(self, tau: float) -> float:
        """``value`` at one point ``tau`` in [0, 1], in pure Python (no array overhead)."""
        idx = bisect.bisect_right(self._edges_list, tau) - 1
        if idx < 0:
            idx = 0
        elif idx >= len(self._h_list):
            idx = len(self._h_list) - 1
        x = 2.0 * (tau - self._edges_list[idx]) / self._h_list[idx] - 1.0
        return clenshaw_scalar(self._coef_lists[idx], x)

    def integral(self, tau):
        idx, x = self.locate(tau)
        return clenshaw(self.icoef, idx, x)

    def _inverse_guess(self):
        """Chebyshev coefficients, panel by panel, of the local coordinate x as a function of the
        local coordinate of y = integral(tau) on [cum_i, cum_i+1] (the inverse's interpolant at
        the Lobatto nodes in y, from the safeguarded Newton started at the linear guess)."""
        if self._inv_coef is None:
            p = self.coef.shape[1] - 1
            xk, to_coef, _ = lobatto(p)
            P = len(self.h)
            idx = np.repeat(np.arange(P), p + 1)
            yk = self.cum[idx] + (self.cum[idx + 1] - self.cum[idx]) * (np.tile(xk, P) + 1) / 2
            x = self._newton(yk, idx, self._linear_guess(yk, idx))
            x = x.reshape(P, p + 1)
            x[:, 0], x[:, -1] = -1.0, 1.0
            inv = x @ to_coef.T
            inv.setflags(write=False)
            self._inv_coef = inv
        return self._inv_coef

    def _linear_guess(self, y, idx):
        span = self.cum[idx + 1] - self.cum[idx]
        return np.clip(2 * (y - self.cum[idx]) / np.where(span > 0, span, 1) - 1, -1, 1)

    def _newton(self, y, idx, x):
        """Local coordinates x in [-1, 1] of the points with integral = y on panels ``idx`` (safeguarded Newton)."""
        half_h = self.h[idx] / 2

        def residual(x):
            return clenshaw(self.icoef, idx, x) - y, half_h * clenshaw(self.coef, idx, x)
        return bracketed_newton(residual, x, np.full(y.shape, -1.0), np.full(y.shape, 1.0),
                                what="the inverse of the antiderivative")

    def invert_integral(self, y: np.ndarray) -> np.ndarray:
        r"""The ``tau`` in [0, 1] with ``integral(tau) = y``, for :math:`0\le y\le` ``total`` (the function must be > 0).

        Newton's method on each point's panel, started from the interpolant of the inverse
        (``_inverse_guess``), which is usually so close that one step reaches round-off.
        """
        idx = np.searchsorted(self.cum, y, side="right") - 1
        idx = np.clip(idx, 0, len(self.h) - 1)
        x0 = np.clip(clenshaw(self._inverse_guess(), idx, self._linear_guess(y, idx)), -1.0, 1.0)
        x = self._newton(y, idx, x0)
        return self.edges[idx] + self.h[idx] / 2 * (x + 1)
