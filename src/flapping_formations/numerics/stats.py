r"""Statistics of seeded ensembles: the binomial confidence interval every ensemble reports.

``wilson_interval(successes, trials, z=1.96)`` -> :class:`WilsonInterval` (``low``, ``high``), the Wilson score interval
of a proportion (arrays broadcast); used by :mod:`~flapping_formations.beyond.fleets` (cohesive
fraction of passive fleets) and :mod:`~flapping_formations.beyond.robustness` (probability of loss
under noise).
``mean_interval(values, axis=-1, confidence=0.95)`` -> :class:`MeanInterval` (``mean``, ``low``, ``high``), the
Student-t interval of the mean of a seeded sample (a continuous quantity, e.g. a growth factor per
flyer; used by :mod:`~flapping_formations.beyond.passive`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .validate import broadcast_shape, in_range, positive, real_array

__all__ = ["DISTRIBUTIONS", "MeanInterval", "WilsonInterval", "draw", "mean_interval", "wilson_interval"]

DISTRIBUTIONS = ("lognormal", "uniform")


@dataclass(frozen=True, repr=False)
class WilsonInterval:
    r"""Wilson score interval of binomial proportions :math:`k/n` (arrays of the broadcast shape).

    Attributes
    ----------
    successes, trials : ndarray
        :math:`k` and :math:`n`, broadcast to one shape.
    z : float
        Normal quantile (1.96: 95 %).
    low, high : ndarray
        Ends of the interval, in [0, 1], always containing :math:`k/n`.
    """

    successes: np.ndarray
    trials: np.ndarray
    z: float
    low: np.ndarray
    high: np.ndarray

    @property
    def estimate(self) -> np.ndarray:
        r"""The proportions :math:`k/n`."""
        return self.successes / self.trials

    def __repr__(self):
        if self.low.ndim == 0:
            return (f"WilsonInterval({self.successes:g}/{self.trials:g}: [{self.low:.4g}, {self.high:.4g}], "
                    f"z={self.z:g})")
        return f"WilsonInterval({self.low.size} proportions, shape {self.low.shape}, z={self.z:g})"


def _counts(name, value) -> np.ndarray:
    """``value`` as a float array of whole numbers in [0, 2**53] (counts), else ``ValueError``."""
    a = real_array(name, value, lo=0.0, hi=2.0**53)
    if not np.all(a == np.floor(a)):
        raise ValueError(f"{name} must be whole numbers (counts), allowed range [0, 2**53]; got {value!r}")
    return a


def wilson_interval(successes, trials, *, z: float = 1.96) -> WilsonInterval:
    r"""Wilson score interval of a binomial proportion :math:`\hat p=k/n` (arrays broadcast), a :class:`WilsonInterval`.

    .. math:: \frac{\hat p+z^2/2n\pm z\sqrt{\hat p(1-\hat p)/n+z^2/4n^2}}{1+z^2/n}

    ``successes`` and ``trials`` are counts (whole numbers, ``0 <= successes <= trials``, ``trials >= 1``)
    that broadcast against each other; ``z`` lies in (0, 1000].  The interval always contains :math:`k/n` (where round-off would put an end a few ulps
    inside, at :math:`k=0` or :math:`k=n`, the end is :math:`k/n`).
    """
    n = _counts("trials", trials)
    k = _counts("successes", successes)
    broadcast_shape(successes=k, trials=n)
    if np.any(n < 1) or np.any(k > n):
        raise ValueError(f"successes must lie in [0, trials] and trials >= 1; got {successes!r} of {trials!r}")
    z = positive("z", z, upper=1e3)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    k, n = np.broadcast_arrays(k, n)
    out = dict(successes=k.copy(), trials=n.copy(), low=np.clip(np.minimum(mid - half, p), 0, 1),
               high=np.clip(np.maximum(mid + half, p), 0, 1))
    for a in out.values():
        a.setflags(write=False)
    return WilsonInterval(z=z, **out)


@dataclass(frozen=True, repr=False)
class MeanInterval:
    r"""Student-t confidence interval of a mean (arrays: one interval per sample).

    Attributes
    ----------
    mean, low, high : ndarray
        Sample mean :math:`\bar x` and the ends :math:`\bar x\mp t_{n-1}\,s/\sqrt n` (NaN where a
        sample has fewer than two finite values).
    n : ndarray
        Finite values in each sample (NaN values are left out).
    confidence : float
    """

    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    n: np.ndarray
    confidence: float

    def __repr__(self):
        if self.mean.ndim == 0:
            return f"MeanInterval({self.mean:.6g} in [{self.low:.6g}, {self.high:.6g}], n={self.n:g}, {self.confidence:g})"
        return f"MeanInterval({self.mean.size} means, shape {self.mean.shape}, {self.confidence:g})"


def mean_interval(values, *, axis: int = -1, confidence: float = 0.95) -> MeanInterval:
    r"""Student-t interval of the mean of ``values`` along ``axis`` (NaN entries left out), a :class:`MeanInterval`.

    .. math:: \bar x\pm t_{1-\alpha/2,\,n-1}\,\frac{s}{\sqrt n},\qquad s^2=\frac{1}{n-1}\sum(x_i-\bar x)^2

    ``confidence`` lies in (0, 1); ``values`` holds at least two samples along ``axis``; a sample left with
    fewer than two finite values (the others NaN: missing) has a NaN interval.
    """
    from scipy.stats import t as student

    try:
        x = np.asarray(values)
        if x.dtype.kind not in "fiu":        # strings, booleans, complex numbers and objects are not samples
            raise TypeError(x.dtype)
        x = x.astype(float)
    except (TypeError, ValueError):
        raise ValueError(f"values must be an array of real numbers (NaN: missing); got {values!r}") from None
    if x.ndim == 0:
        raise ValueError(f"values must be an array of samples; got {values!r}")
    if np.any(np.abs(x) > 1e150):            # beyond, the squared deviations overflow
        raise ValueError("values must be finite and of magnitude at most 1e150, or NaN (a missing value); "
                         f"got {values!r}")
    c = in_range("confidence", confidence, 1e-9, 1 - 1e-9)
    if isinstance(axis, (bool, np.bool_)) or not isinstance(axis, (int, np.integer)) or not -x.ndim <= axis < x.ndim:
        raise ValueError(f"axis must be an integer in [{-x.ndim}, {x.ndim}) for values of shape {x.shape}; got {axis!r}")
    if x.shape[axis] < 2:
        raise ValueError(f"values must hold at least 2 samples along axis {axis} (a mean's interval needs a spread); "
                         f"got shape {x.shape}")
    x = np.moveaxis(x, axis, -1)
    ok = np.isfinite(x)
    n = ok.sum(axis=-1).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = np.where(n > 0, np.nansum(x, axis=-1) / np.maximum(n, 1), np.nan)
        dev = np.where(ok, x - m[..., None], 0.0)
        s = np.sqrt(np.sum(dev * dev, axis=-1) / np.maximum(n - 1, 1))
        half = np.where(n >= 2, student.ppf(0.5 + c / 2, np.maximum(n - 1, 1)) * s / np.sqrt(np.maximum(n, 1)), np.nan)
    out = dict(mean=np.asarray(m), low=np.asarray(m - half), high=np.asarray(m + half), n=np.asarray(n))
    for a in out.values():
        a.setflags(write=False)
    return MeanInterval(confidence=c, **out)


def draw(distribution: str, sigma, n: int, rng) -> np.ndarray:
    r"""Relative factors of ``n`` flyers with spread :math:`\sigma`: :math:`e^{\sigma z}` or :math:`1+\sqrt3\sigma u`."""
    if distribution not in DISTRIBUTIONS:
        raise ValueError(f"distribution must be one of {DISTRIBUTIONS}; got {distribution!r}")
    sigma = in_range("sigma", sigma, 0.0, 2.0 if distribution == "lognormal" else 1 / np.sqrt(3) - 1e-9)
    if distribution == "lognormal":
        return np.exp(sigma * rng.standard_normal(n))
    return 1 + np.sqrt(3) * sigma * rng.uniform(-1.0, 1.0, n)
