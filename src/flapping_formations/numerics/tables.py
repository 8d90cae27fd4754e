r"""Periodic tables: unit-period functions sampled once and evaluated by Chebyshev sums on panels
(:class:`PeriodicTable`), vectorised and as plain-Python scalars for right-hand sides."""

from __future__ import annotations

import math
import numpy as np
from numpy.polynomial import chebyshev as C
from .chebyshev import clenshaw_scalar, trig_vander

__all__ = ["PeriodicTable"]


_DEG = 16


_NODES = np.cos(np.pi * (np.arange(_DEG + 1) + 0.5) / (_DEG + 1))[::-1]   # first-kind nodes, ascending


_TO_COEF = np.linalg.inv(C.chebvander(_NODES, _DEG))


_SMALL = 12        # PeriodicTable.vector evaluates up to this many points in pure Python


def _clenshaw(coef, x):
    """sum_k coef[..., k] T_k(x), vectorised (coef has the series on its last axis)."""
    b1 = np.zeros_like(x)
    b2 = np.zeros_like(x)
    x2 = 2 * x
    for k in range(coef.shape[-1] - 1, 0, -1):
        b1, b2 = coef[..., k] + x2 * b1 - b2, b1
    return coef[..., 0] + x * b1 - b2


class PeriodicTable:
    r"""Rows :math:`f_r(t)` of unit-period functions as Chebyshev series on ``M`` uniform panels.

    The panel count doubles until the interpolant matches ``sampler`` at off-node test
    points to ``tol`` (absolute, relative to the largest value); the attained error is
    kept in ``error``.  At 4096 panels an error up to :math:`10^{-12}` (the round-off of samplers such as
    :math:`t_2` at :math:`\gamma\sim100`, where :math:`4\cdot10^{-15}` is out of reach) is accepted and kept in
    ``error``; a larger one raises ``RuntimeError``.

    Parameters
    ----------
    sampler : callable
        ``sampler(t)`` with ``t`` of shape (m,) returns shape (n_rows, m).
    """

    def __init__(self, sampler, n_rows: int, *, tol: float = 4e-15, m0: int = 16):
        M = m0
        while True:
            tt = (np.arange(M)[:, None] + (_NODES[None, :] + 1) / 2) / M
            vals = np.asarray(sampler(tt.ravel()), dtype=float).reshape(n_rows, M, _DEG + 1)
            coef = vals @ _TO_COEF.T                                   # (n_rows, M, DEG+1)
            self.M, self.coef = M, coef
            probe = ((np.arange(M)[:, None] + np.array([0.0, 0.137, 0.5, 0.871])[None, :]) / M).ravel()
            exact = np.asarray(sampler(probe), dtype=float).reshape(n_rows, -1)
            scale = max(1.0, float(np.max(np.abs(vals))))
            err = float(np.max(np.abs(self.vector_all(probe) - exact))) / scale
            if err <= tol:
                break
            if M >= 4096:
                if err <= 1e-12:        # the sampler's own round-off (e.g. t_2 at gamma ~ 100): keep it
                    break
                raise RuntimeError(f"periodic table not resolved by {M} panels (error {err:.2e} > {tol:.1e})")
            M *= 2
        self.error = err
        self.n_rows = n_rows
        self.vmin = np.min(vals, axis=(1, 2)) - 2 * err * scale
        self.vmax = np.max(vals, axis=(1, 2)) + 2 * err * scale
        self._lists = [[list(map(float, reversed(c))) for c in coef[r]] for r in range(n_rows)]

    def _locate(self, t):
        tau = (t - np.floor(t)) * self.M
        k = np.minimum(tau.astype(int), self.M - 1)
        return k, 2 * (tau - k) - 1

    def vector_all(self, t):
        """All rows at times ``t`` (1-D), shape (n_rows, len t)."""
        t = np.asarray(t, dtype=float)
        k, x = self._locate(t)
        return _clenshaw(self.coef[:, k, :], x[None, :])

    def vector(self, rows, t):
        """Row ``rows[i]`` at time ``t[i]`` (equal-shape 1-D arrays)."""
        t = np.asarray(t, dtype=float)
        if t.ndim == 1 and t.size <= _SMALL:
            # a few points (one per flyer): the same recurrence in plain Python is faster than
            # ~50 NumPy calls on tiny arrays, and gives bit-identical results
            return np.array([self.scalar(int(r), x) for r, x in zip(rows, t.tolist())])
        k, x = self._locate(t)
        return _clenshaw(self.coef[rows, k, :], x)

    def vector_many(self, rows, t):
        r""":meth:`vector` (to round-off) in a few array operations: :math:`T_k(x)=\cos(k\arccos x)`.

        For many points the Clenshaw recurrence's ~50 array calls cost more than one matrix of
        cosines; this form is used by the chain integrators that read every row at once.
        """
        t = np.asarray(t, dtype=float)
        k, x = self._locate(t)
        return np.einsum("nk,nk->n", self.coef[rows, k, :], trig_vander(x, _DEG))

    def scalar(self, row: int, t: float) -> float:
        """Row ``row`` at one time, in pure Python (for scalar right-hand sides)."""
        tau = (t - math.floor(t)) * self.M
        k = int(tau)
        if k >= self.M:
            k = self.M - 1
        x = 2.0 * (tau - k) - 1.0
        return clenshaw_scalar(self._lists[row][k], x)    # coefficients listed highest degree first

