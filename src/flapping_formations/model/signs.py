r"""The flapping signs :math:`\sigma_n=\pm1`: one type, one parser for a sequence, one for a single sign.

Vocabulary (used by every public function):

``sigma``
    One sign: ``+1`` / ``-1`` (int, or a float exactly ±1), ``'+'`` / ``'-'``, or the strategy
    names ``'in-phase'`` (+1) / ``'out-of-phase'`` (-1).  Anything else (1.7, True, 0) raises.
``signs``
    A chain's sequence :math:`\sigma_1..\sigma_N`: ``'in-phase'`` (all +1), ``'out-of-phase'``
    (:math:`(-1)^{n+1}`), a :class:`Signs`, or an explicit sequence whose entries are each a
    ``sigma`` (so ``'+'``/``'-'`` are accepted there too, e.g. ``'+-+'`` or ``[1, '-', 1]``);
    :math:`\sigma_1=+1` (the leader flaps with :math:`V_1` itself).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics.validate import positive_int

__all__ = ["Signs", "parse_signs", "parse_sigma", "STRATEGIES", "strategy_name", "sign_string"]

STRATEGIES = ("in-phase", "out-of-phase")
_NAMES = {"in-phase": 1, "out-of-phase": -1, "+": 1, "-": -1}


def parse_sigma(sigma, name: str = "sigma") -> int:
    r"""One sign :math:`\sigma=\pm1` from ``+1``/``-1``, ``'+'``/``'-'``, ``'in-phase'``/``'out-of-phase'``."""
    if isinstance(sigma, str):
        if sigma in _NAMES:
            return _NAMES[sigma]
    elif not isinstance(sigma, (bool, np.bool_)):
        try:
            v = float(sigma)
        except (TypeError, ValueError):
            v = None
        if v in (1.0, -1.0):
            return int(v)
    raise ValueError(f"{name} must be +1, -1, '+', '-', 'in-phase' or 'out-of-phase'; got {sigma!r}")


@dataclass(frozen=True)
class Signs:
    r"""A sign sequence :math:`\sigma_1..\sigma_N` (immutable); ``name`` is the strategy when it is one."""

    values: tuple
    name: str | None = None

    def __post_init__(self):
        # the values as parse_signs checks them (+1/-1 each, the leader's +1 first), stored as ints
        object.__setattr__(self, "values", tuple(int(s) for s in parse_signs(self.values, name="values")))
        if self.name is not None and self.name not in STRATEGIES:
            raise ValueError(f"name must be None or one of {STRATEGIES}; got {self.name!r}")

    def __len__(self):
        return len(self.values)

    def __array__(self, dtype=None, copy=None):
        return np.array(self.values, dtype=dtype or int)

    def __repr__(self):
        return f"Signs({self.name or sign_string(self.values)!r}, n={len(self.values)})"

    @classmethod
    def of(cls, signs, n_flyers: int) -> "Signs":
        """Parse ``signs`` (see the module docstring) for ``n_flyers`` flyers."""
        arr = parse_signs(signs, n_flyers)
        name = signs if isinstance(signs, str) and signs in STRATEGIES else (
            signs.name if isinstance(signs, Signs) else None)
        return cls(tuple(int(v) for v in arr), name)


def parse_signs(signs, n_flyers: int | None = None, *, name: str = "signs") -> np.ndarray:
    r"""The sign sequence :math:`\sigma_1,\dots,\sigma_N` as an int array of shape (n_flyers,).

    ``signs`` is ``"in-phase"`` (all +1), ``"out-of-phase"`` (:math:`(-1)^{n+1}`), a :class:`Signs`,
    or an explicit sequence of length ``n_flyers`` of single signs (see :func:`parse_sigma`)
    whose first entry (the leader) is +1.  Without ``n_flyers``, an explicit sequence gives it
    (its length); ``name`` is the argument named by the errors.
    """
    if n_flyers is None:
        if isinstance(signs, Signs):
            signs = signs.values
        if isinstance(signs, (str, bytes, dict)) or not hasattr(signs, "__len__"):
            raise ValueError(f"{name} must be a sequence of +1/-1 (sigma_1 .. sigma_N, sigma_1 = +1); got {signs!r}")
        n_flyers = max(len(signs), 1)
    n_flyers = positive_int("n_flyers", n_flyers, minimum=1, maximum=10**6)
    if isinstance(signs, str) and signs in STRATEGIES:
        if signs == "in-phase":
            return np.ones(n_flyers, dtype=int)
        return np.array([(-1) ** n for n in range(n_flyers)], dtype=int)
    if isinstance(signs, Signs):
        signs = signs.values
    if isinstance(signs, str) and not set(signs) <= {"+", "-"}:
        raise ValueError(f"{name} must be 'in-phase', 'out-of-phase' or a sequence of +1/-1 (or '+'/'-'); "
                         f"got {signs!r}")
    seq = list(signs) if isinstance(signs, str) else signs
    try:
        arr = np.asarray(seq, dtype=object)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim != 1:
        raise ValueError(f"{name} must be 'in-phase', 'out-of-phase' or a sequence of +1/-1; got {signs!r}")
    if arr.size != n_flyers:
        raise ValueError(f"{name} must have length n_flyers = {n_flyers} (sigma_1 .. sigma_N); got length {arr.size}")
    try:
        out = np.array([parse_sigma(v, name) for v in arr], dtype=int)
    except ValueError:
        raise ValueError(f"{name} must contain only +1 and -1 (or '+'/'-'); got {list(arr)!r}") from None
    if out[0] != 1:
        raise ValueError(f"{name}[0] is the leader's sigma_1 and must be +1 (the leader flaps with V_1 itself)")
    return out


def strategy_name(signs, name: str = "signs") -> str:
    """``'in-phase'`` or ``'out-of-phase'`` (the two named strategies), else ``ValueError``."""
    if isinstance(signs, Signs) and signs.name in STRATEGIES:
        return signs.name
    if isinstance(signs, str) and signs in STRATEGIES:
        return signs
    raise ValueError(f"{name} must be 'in-phase' or 'out-of-phase' (a named strategy); got {signs!r}")


def sign_string(signs) -> str:
    """``'+-++'`` for the sign sequence (+1, -1, +1, +1) (each a ``sigma``, see :func:`parse_sigma`)."""
    if isinstance(signs, Signs):
        signs = signs.values
    if isinstance(signs, (str, bytes, dict)) or not hasattr(signs, "__len__"):
        raise ValueError(f"signs must be a sequence of +1/-1; got {signs!r}")
    try:
        values = np.asarray(signs, dtype=object).ravel()
    except ValueError:
        raise ValueError(f"signs must be a sequence of +1/-1; got {signs!r}") from None
    return "".join("+" if parse_sigma(v, "signs") > 0 else "-" for v in values)
