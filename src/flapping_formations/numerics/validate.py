"""Input validation helpers shared by the public functions."""

from __future__ import annotations

import math
from collections.abc import Sequence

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


def per_follower(value, count: int, *, is_item, item: str, count_name: str, expected: str,
                 name: str = "flapping", first_flyer: int = 2) -> list:
    """One value per follower, as a list of ``count``: ``value`` itself, shared by all, when
    ``is_item(value)``, else a sequence (not a string) of exactly ``count`` items.

    ``item`` names one item ("callable", "Flapping"), ``count_name`` the expected count
    ("n_flyers - 1"), ``expected`` every accepted form (for the error when ``value`` is none of
    them); element ``i`` belongs to flyer ``first_flyer + i``.
    """
    if is_item(value):
        return [value] * count
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise ValueError(f"{name} must be {expected}; got {value!r}")
    if len(value) != count:
        raise ValueError(f"{name} must give one {item} per follower, i.e. {count_name} = {count}; got {len(value)}")
    for i, v in enumerate(value):
        if not is_item(v):
            raise ValueError(f"{name}[{i}] (flyer {first_flyer + i}) must be a {item}; got {v!r}")
    return list(value)
