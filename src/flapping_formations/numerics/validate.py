"""Input validation helpers shared by the public functions."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def _real(value) -> float:
    """``float(value)`` for a real number only: a string, bytes or a bool is not a number here."""
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise TypeError(type(value).__name__)
    return float(value)


def positive(name: str, value, *, upper: float | None = None, allow_inf: bool = False) -> float:
    """Return ``value`` as a float, raising ``ValueError`` unless it is finite and > 0."""
    try:
        v = _real(value)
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
        v = _real(value)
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
    """Return ``value`` as a float array, raising ``ValueError`` (naming ``name``) unless it holds only finite reals."""
    return real_array(name, value)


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


MAX_WORK_BYTES = 4 * 2**30
"""Largest working array set a public function allocates (4 GiB): larger requests are refused up front."""


def _size(nbytes: float) -> str:
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes:.0f} B"


def check_work(nbytes: float, what: str, *, limit: float = MAX_WORK_BYTES) -> None:
    """Raise ``ValueError`` before allocating when ``nbytes`` of working arrays exceed ``limit``.

    ``what`` names the arguments that set the size and how (e.g. ``"n_flyers = 1000000 (an
    n_flyers x n_flyers sign matrix)"``); the message gives the estimated size and the limit.
    """
    if not nbytes <= limit:
        raise ValueError(f"{what} needs about {_size(nbytes)} of working arrays, above the limit of {_size(limit)} "
                         "(numerics.validate.MAX_WORK_BYTES); use fewer flyers, samples or a shorter time")


def broadcast_shape(**arrays) -> tuple:
    """The common shape of the named arrays, or ``ValueError`` naming each argument and its shape."""
    shapes = {k: np.shape(v) for k, v in arrays.items()}
    try:
        return np.broadcast_shapes(*shapes.values())
    except ValueError:
        got = ", ".join(f"{k} {s}" for k, s in shapes.items())
        raise ValueError(f"{', '.join(shapes)} must broadcast against each other; got shapes {got}") from None


def real_array(name: str, value, *, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False
               ) -> np.ndarray:
    """``value`` as a float array with every element finite and in [lo, hi] (``(lo, hi]`` with
    ``lo_open``), else ``ValueError`` naming ``name``, the allowed range and the value."""
    rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{']' if math.isfinite(hi) else ')'}"
    try:
        a = np.asarray(value)
        if a.dtype.kind not in "fiuO":       # strings, bytes, booleans and complex numbers are not reals here
            raise TypeError(a.dtype)
        a = a.astype(float, copy=False)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be real numbers in {rng}; got {value!r}") from None
    ok = np.isfinite(a) & (a > lo if lo_open else a >= lo) & (a <= hi)
    if not np.all(ok):
        raise ValueError(f"{name} must be finite and in {rng}; got {value!r}")
    return a


DURATION_RANGE = (1e-6, 1e4)
"""Allowed length ``t_end`` (periods) of a run or of a table in time: the chapters run at most 1000 periods;
below :math:`10^{-6}` a step is at the round-off of the times (a collocation window then never shrinks to its end)."""


def duration(name: str, value) -> float:
    """``value`` as a float in ``DURATION_RANGE``, else ``ValueError`` naming ``name``, the value and the range."""
    return in_range(name, value, *DURATION_RANGE)


MAX_STEPS = 10**7
"""Most fixed steps (or noise knots, or output samples) a public function takes along time (seconds to
minutes of work): more are refused up front."""


def check_steps(n_steps: float, what: str, *, limit: int = MAX_STEPS) -> None:
    """Raise ``ValueError`` before a run of ``n_steps`` steps when that exceeds ``limit``; ``what`` names the
    arguments that set it (e.g. ``"t_end = 1e4 x steps_per_period = 5000"``)."""
    if not n_steps <= limit:
        raise ValueError(f"{what} asks for {n_steps:.3g} steps, above the limit of {limit:.3g} "
                         "(numerics.validate.MAX_STEPS); use a shorter t_end or fewer steps per period")


TIME_RANGE = (-1e6, 1e6)
"""Allowed times t (periods) at which a solution or a flapping law is evaluated: beyond, the phase
t - floor(t) keeps fewer than ten digits (at :math:`10^{15}` none)."""


def times(name: str, value) -> np.ndarray:
    """``value`` as a float array of times in ``TIME_RANGE``, else ``ValueError`` naming ``name``."""
    return real_array(name, value, lo=TIME_RANGE[0], hi=TIME_RANGE[1])


def grid(name: str, values, lo: float = -math.inf, hi: float = math.inf, *, increasing: bool = False) -> np.ndarray:
    """``values`` (a scalar or 1-D) as a new non-empty 1-D float array, every element finite and in [lo, hi]
    (and strictly increasing with ``increasing``), else ``ValueError`` naming ``name``, the range and the value."""
    a = np.array(real_array(name, values, lo=lo, hi=hi), ndmin=1)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array (or a scalar) of values in [{lo:g}, {hi:g}]; "
                         f"got shape {np.shape(values)}")
    if increasing and np.any(np.diff(a) <= 0):
        i = int(np.flatnonzero(np.diff(a) <= 0)[0])
        raise ValueError(f"{name} must be strictly increasing (pass np.unique({name})); got {name}[{i}] = {a[i]:g} >= "
                         f"{name}[{i + 1}] = {a[i + 1]:g}")
    return a
