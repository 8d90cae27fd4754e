"""Real Fourier series of unit period, one row per flyer: :class:`FourierRows`."""

from __future__ import annotations

import numpy as np

__all__ = ["FourierRows"]


class FourierRows:
    r"""Rows :math:`V_n(t)=\mathrm{Re}\sum_k c_{n,k}e^{2\pi ikt}` (one-sided: the factor 2 of :math:`k\ge1` applied), one per flyer."""

    def __init__(self, coefficients):
        c = np.array(coefficients, dtype=complex)
        c[:, 1:] *= 2
        self.c = c
        self.k = np.arange(c.shape[1])

    def _powers(self, t):
        """e^{2 pi i k t}, k = 0..K-1, by repeated products of e^{2 pi i t} (one exponential per time)."""
        z = np.exp(2j * np.pi * np.asarray(t, dtype=float))
        Z = np.empty(z.shape + (self.k.size,), complex)
        Z[..., 0] = 1.0
        for j in range(1, self.k.size):
            Z[..., j] = Z[..., j - 1] * z
        return Z

    def __call__(self, rows, t):
        return np.real(np.sum(self.c[rows] * self._powers(t), axis=-1))

    def derivative(self, rows, t):
        z = np.exp(2j * np.pi * np.multiply.outer(t, self.k)) * (2j * np.pi * self.k)
        return np.real(np.sum(self.c[rows] * z, axis=-1))

