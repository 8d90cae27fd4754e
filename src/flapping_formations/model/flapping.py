r"""Periodic flapping velocities :math:`V(t)` of unit period.

A flapping velocity is held either as complex Fourier coefficients
:math:`V(t)=\sum_{k\ne0} c_k e^{2\pi i k t}` with :math:`c_{-k}=c_k^*`, or as a
user-supplied periodic callable.  The paper's normalisation
:math:`\int_0^1 V^2\,dt=\sum_k |c_k|^2=\tfrac12` makes the solo flyer's mean speed
close to one; it is checked, enforced on request, or accepted and reported, never
silently ignored.
"""

from __future__ import annotations

import math
from typing import Callable, Mapping

import numpy as np

from ..numerics.validate import positive_int

__all__ = ["Flapping", "as_flapping"]

_NORMALISE_TOL = 1e-10
_K_MAX = 256        # largest wavenumber accepted from a Fourier series
_N_PROBE = 4096



_N_CHECK = 256   # sub-intervals of the period on which a user's derivative is checked


def _check_derivative(func, derivative, v_max: float) -> None:
    """Refuse ``derivative`` unless its integral over each sub-interval is ``func``'s change."""
    if not callable(derivative):
        raise ValueError(f"derivative must be callable (V'(t)); got {derivative!r}")
    x, w = np.polynomial.legendre.leggauss(8)
    edges = np.arange(_N_CHECK + 1) / _N_CHECK
    h = 1.0 / _N_CHECK
    nodes = edges[:-1, None] + 0.5 * h * (x[None, :] + 1.0)
    dv = np.asarray(derivative(nodes.ravel()), dtype=float)
    if dv.shape != (nodes.size,) or not np.all(np.isfinite(dv)):
        raise ValueError("derivative must map an array of times to a finite real array of the same shape")
    integral = 0.5 * h * (dv.reshape(nodes.shape) @ w)
    change = np.diff(np.asarray(func(edges), dtype=float))
    err = float(np.max(np.abs(integral - change)))
    tol = 1e-6 * max(v_max, 1e-300)
    if err > tol:
        raise ValueError(f"derivative does not match func: its integral over a 1/{_N_CHECK} sub-interval differs "
                         f"from func's change by up to {err:.3g} (allowed {tol:.1g}, 1e-6 max|V|); pass the "
                         "derivative of func, or omit it to differentiate func spectrally")

class Flapping:
    r"""A real, zero-mean, unit-period flapping velocity.

    Build one with :meth:`cosine`, :meth:`from_fourier` or :meth:`from_callable`.

    Attributes
    ----------
    mean_square : float
        :math:`\int_0^1 V^2\,dt` (0.5 under the paper's normalisation).
    scale : float
        Factor applied to the input to enforce the normalisation (1 if none).
    label : str
        A short human-readable description, used in captions.
    """

    __slots__ = ("_k", "_c", "_func", "_dfunc", "mean_square", "scale", "label", "_probe", "_scalar_terms")

    def __init__(self, *, k=None, c=None, func=None, dfunc=None, label="", normalize="check"):
        if normalize not in ("check", True, False):
            raise ValueError(f"normalize must be 'check', True or False; got {normalize!r}")
        self._k = None if k is None else np.asarray(k, dtype=int)
        self._c = None if c is None else np.asarray(c, dtype=complex)
        self._func = func
        self._dfunc = dfunc
        self.label = label
        self.scale = 1.0
        self._probe = None
        self._scalar_terms = None
        ms = self._mean_square()
        if not np.isfinite(ms) or ms <= 0:
            raise ValueError(f"flapping velocity must be non-zero with finite mean square; got {ms!r}")
        if normalize is True:
            self.scale = float(np.sqrt(0.5 / ms))
            ms = 0.5
        elif normalize == "check" and abs(ms - 0.5) > _NORMALISE_TOL:
            raise ValueError(
                f"flapping velocity has mean square {ms:.12g}, but the paper's normalisation requires "
                f"sum |c_k|^2 = 1/2; pass normalize=True to rescale it, or normalize=False to accept it "
                f"(the solo flyer's mean speed is then not close to 1)")
        self.mean_square = float(ms)

    # -- constructors -----------------------------------------------------------------
    @classmethod
    def cosine(cls) -> "Flapping":
        r"""The paper's sinusoidal leader :math:`V_1(t)=\cos 2\pi t` (:math:`c_{\pm1}=1/2`)."""
        return cls(k=[1], c=[0.5], label="cos(2πt)")

    @classmethod
    def two_frequency(cls) -> "Flapping":
        r"""The two-frequency leader :math:`V_1=(\cos 2\pi t+\cos 4\pi t)/\sqrt2`."""
        c = 1 / (2 * np.sqrt(2))
        return cls(k=[1, 2], c=[c, c], label="(cos 2πt + cos 4πt)/√2")

    @classmethod
    def from_fourier(cls, coefficients, *, normalize="check", label="Fourier series") -> "Flapping":
        r"""Flapping from complex Fourier coefficients.

        Parameters
        ----------
        coefficients : mapping {k: c_k} or array of shape (2K+1,)
            A mapping over integer wavenumbers (both signs, or positive only, in which case
            :math:`c_{-k}=c_k^*` is implied), or a two-sided array ordered
            :math:`k=-K,\dots,K`.  :math:`c_0` must vanish and :math:`c_{-k}=c_k^*`
            must hold to :math:`10^{-12}`.
        normalize : {'check', True, False}
            'check' raises unless :math:`\sum|c_k|^2=1/2`; True rescales; False accepts.
        """
        if isinstance(coefficients, Mapping):
            items = {}
            for k, v in coefficients.items():
                try:
                    kf, cv = float(k), complex(v)
                except (TypeError, ValueError):
                    raise ValueError(f"coefficients must map integer wavenumbers to complex numbers; got {k!r}: {v!r}"
                                     ) from None
                if not kf.is_integer() or abs(kf) > _K_MAX:
                    raise ValueError(f"coefficients: wavenumbers must be integers with |k| <= {_K_MAX} (the tables "
                                     f"resolve the flapping with a few thousand samples per period); got k = {k!r}")
                if not (math.isfinite(cv.real) and math.isfinite(cv.imag)):
                    raise ValueError(f"coefficients: c_k must be finite; got c_{int(kf)} = {v!r}")
                items[int(kf)] = cv
        else:
            arr = np.asarray(coefficients, dtype=complex)
            if arr.ndim != 1 or arr.size % 2 != 1:
                raise ValueError("coefficients array must be one-dimensional of odd length 2K+1 (k = -K..K); "
                                 f"got shape {arr.shape}")
            K = arr.size // 2
            if K > _K_MAX or not np.all(np.isfinite(arr)):
                raise ValueError(f"coefficients array must be finite with K <= {_K_MAX}; got K = {K}")
            items = {k: arr[k + K] for k in range(-K, K + 1)}
        c0 = items.pop(0, 0.0)
        if abs(c0) > 1e-12:
            raise ValueError(f"coefficients: the zero mode c_0 must vanish (zero-mean flapping); got c_0 = {c0!r}")
        pos = {}
        for k, v in items.items():
            kk = abs(k)
            val = v if k > 0 else np.conj(v)
            if kk in pos:
                if abs(pos[kk] - val) > 1e-12 * max(1.0, abs(val)):
                    raise ValueError(f"coefficients: c_{{-{kk}}} must equal conj(c_{kk}) for a real velocity; "
                                     f"got c_{kk} = {pos[kk]!r}, conj(c_-{kk}) = {val!r}")
            else:
                pos[kk] = val
        if not pos:
            raise ValueError("coefficients: at least one non-zero mode is required")
        ks = np.array(sorted(pos))
        return cls(k=ks, c=np.array([pos[k] for k in ks]), label=label, normalize=normalize)

    @classmethod
    def from_callable(cls, func: Callable, *, derivative: Callable | None = None, normalize="check",
                      label="callable") -> "Flapping":
        """Flapping from a vectorised periodic callable ``func(t)`` of unit period.

        ``derivative`` (optional) gives :math:`V'(t)`; without it the derivative is obtained
        spectrally, which requires the callable's Fourier series to be resolved by
        4096 samples (checked when the derivative is first needed).  A given ``derivative``
        is checked against ``func``: its integral over each of 256 sub-intervals of the
        period (8-point Gauss-Legendre) must equal the change of ``func`` across it, to
        :math:`10^{-6}\\max|V|` (a wrong sign or factor, or the derivative of another
        function, is refused instead of silently changing every Floquet verdict).
        """
        if not callable(func):
            raise ValueError(f"func must be callable; got {func!r}")
        t = np.arange(_N_PROBE) / _N_PROBE
        v = np.asarray(func(t), dtype=float)
        if v.shape != t.shape or not np.all(np.isfinite(v)):
            raise ValueError("func must map an array of times to a finite real array of the same shape")
        v_shift = np.asarray(func(t + 1.0), dtype=float)
        if np.max(np.abs(v_shift - v)) > 1e-9 * max(1.0, np.max(np.abs(v))):
            raise ValueError("func must be periodic with period 1: func(t + 1) differs from func(t)")
        mean = v.mean()
        if abs(mean) > 1e-10 * max(1.0, np.max(np.abs(v))):
            raise ValueError(f"func must have zero mean over a period (c_0 = 0); its mean is {mean:.3g}")
        if derivative is not None:
            _check_derivative(func, derivative, np.max(np.abs(v)))
        return cls(func=func, dfunc=derivative, label=label, normalize=normalize)

    # -- evaluation -------------------------------------------------------------------
    def _mean_square(self) -> float:
        if self._c is not None:
            return float(2 * np.sum(np.abs(self._c) ** 2))
        t = np.arange(_N_PROBE) / _N_PROBE
        return float(np.mean(np.asarray(self._func(t), dtype=float) ** 2))

    @property
    def is_fourier(self) -> bool:
        """True when the velocity is held as a finite Fourier series."""
        return self._c is not None

    @property
    def half_antiperiodic(self) -> bool:
        r"""True when :math:`V(t+1/2)=-V(t)` exactly (only odd harmonics)."""
        return self._c is not None and bool(np.all(self._k % 2 == 1))

    def __call__(self, t):
        """V(t), vectorised over ``t`` (any shape)."""
        t = np.asarray(t, dtype=float)
        if self._c is None:
            return self.scale * np.asarray(self._func(t), dtype=float)
        out = np.zeros(t.shape)
        for k, c in zip(self._k, self._c):
            ph = 2 * np.pi * k * t
            out += 2 * (c.real * np.cos(ph) - c.imag * np.sin(ph))
        return self.scale * out

    def scalar(self, t: float) -> tuple[float, float]:
        """(V(t), V'(t)) at one time, as Python floats (for scalar ODE right-hand sides)."""
        t = float(t)
        if self._c is None:
            ta = np.array([t])
            return float(self(ta)[0]), float(self.derivative(ta)[0])
        if self._scalar_terms is None:
            self._scalar_terms = [(2 * math.pi * int(k), float(c.real), float(c.imag))
                                  for k, c in zip(self._k, self._c)]
        v = dv = 0.0
        for w, cr, ci in self._scalar_terms:
            cs, sn = math.cos(w * t), math.sin(w * t)
            v += cr * cs - ci * sn
            dv -= w * (cr * sn + ci * cs)
        return 2 * self.scale * v, 2 * self.scale * dv

    def derivative(self, t):
        """V'(t), vectorised over ``t``."""
        t = np.asarray(t, dtype=float)
        if self._c is None:
            if self._dfunc is not None:
                return self.scale * np.asarray(self._dfunc(t), dtype=float)
            return self._spectral_probe().derivative(t)
        out = np.zeros(t.shape)
        for k, c in zip(self._k, self._c):
            ph = 2 * np.pi * k * t
            out += -4 * np.pi * k * (c.real * np.sin(ph) + c.imag * np.cos(ph))
        return self.scale * out

    def _spectral_probe(self) -> "Flapping":
        if self._probe is None:
            t = np.arange(_N_PROBE) / _N_PROBE
            chat = np.fft.rfft(self(t)) / _N_PROBE
            tail = np.max(np.abs(chat[-_N_PROBE // 8:]))
            if tail > 1e-12 * np.max(np.abs(chat)):
                raise ValueError(
                    f"the flapping callable is not resolved by {_N_PROBE} Fourier samples (tail |c_k| = {tail:.2e}); "
                    "pass derivative=... to Flapping.from_callable, or give Fourier coefficients")
            keep = np.nonzero(np.abs(chat) > 1e-17)[0]
            keep = keep[keep > 0]
            self._probe = Flapping(k=keep, c=chat[keep], label=self.label, normalize=False)
        return self._probe

    def fourier(self, k_max: int) -> np.ndarray:
        """Complex coefficients :math:`c_k`, k = 0..k_max (an integer in [0, 65536]), shape (k_max + 1,)."""
        k_max = positive_int("k_max", k_max, minimum=0, maximum=2**16)
        out = np.zeros(k_max + 1, dtype=complex)
        if self._c is None:
            n = max(_N_PROBE, 4 * (k_max + 1))
            t = np.arange(n) / n
            chat = np.fft.rfft(self(t)) / n
            out[:] = chat[:k_max + 1]
            return out
        for k, c in zip(self._k, self._c):
            if k <= k_max:
                out[k] = self.scale * c
        return out

    def __repr__(self):
        return f"Flapping({self.label!r}, mean_square={self.mean_square:.6g})"


def as_flapping(flapping) -> Flapping:
    """Coerce ``None`` (cosine), a :class:`Flapping`, a mapping of coefficients or a callable."""
    if flapping is None:
        return Flapping.cosine()
    if isinstance(flapping, Flapping):
        return flapping
    if isinstance(flapping, Mapping) or isinstance(flapping, (list, tuple, np.ndarray)):
        return Flapping.from_fourier(flapping)
    if callable(flapping):
        return Flapping.from_callable(flapping)
    raise ValueError(f"flapping must be None, a Flapping, Fourier coefficients or a callable; got {flapping!r}")
