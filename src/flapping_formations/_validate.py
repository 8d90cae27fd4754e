"""Input validation helpers shared by the public functions."""

from __future__ import annotations

import math

import numpy as np


def positive(name: str, value, *, upper: float | None = None, allow_inf: bool = False) -> float:
    """Return ``value`` as a float, raising ``ValueError`` unless it is finite and > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive real number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf) or v <= 0:
        rng = "(0, inf]" if allow_inf else "(0, inf)"
        raise ValueError(f"{name} must be finite and positive, allowed range {rng}; got {value!r}")
    if upper is not None and v > upper:
        raise ValueError(f"{name} must lie in (0, {upper:g}]; got {value!r}")
    return v


def in_range(name: str, value, lo: float, hi: float) -> float:
    """Return ``value`` as a float in the closed interval [lo, hi] or raise ``ValueError``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number in [{lo:g}, {hi:g}], got {value!r}") from None
    if not (lo <= v <= hi):
        raise ValueError(f"{name} must lie in [{lo:g}, {hi:g}]; got {value!r}")
    return v


def positive_int(name: str, value, *, minimum: int = 1, maximum: int | None = None) -> int:
    """Return ``value`` as an int >= minimum (and <= maximum), or raise ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    v = int(value)
    if v < minimum or (maximum is not None and v > maximum):
        hi = "inf" if maximum is None else str(maximum)
        raise ValueError(f"{name} must lie in [{minimum}, {hi}]; got {value!r}")
    return v


def finite_array(name: str, value) -> np.ndarray:
    """Return ``value`` as a float array, raising ``ValueError`` on NaN or infinity."""
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must contain only finite values")
    return a
