"""The errata's one test of "is this zero?": a symbolic proof when cheap, else seeded random points."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef

from ..symbolic import is_zero as _proved_zero

__all__ = ["ZeroTest", "is_zero", "sample"]

TOL = 1e-10     # relative size below which a sampled difference counts as zero (round-off of the lambdified forms)


@dataclass(frozen=True)
class ZeroTest:
    """Outcome of :func:`is_zero`: ``zero``, the ``route`` that decided it and the largest relative size found."""

    zero: bool
    route: str
    worst: float

    def __bool__(self):
        return self.zero


def sample(rng, symbols) -> dict:
    """Seeded random values for ``symbols``, inside their assumptions and away from the poles of the closed forms.

    Integers (``n``) in 1..24, a mode number ``k`` in {-3..4} without 0, ``chi`` in (0.2, 5), the speed offset
    ``C`` in (-0.05, 0), gaps ``d`` and ``d~`` in (0.05, 1.95) away from integers and half-integers, other positive
    symbols in (0.05, 2), other real symbols in (-1.5, 1.5).
    """
    vals = {}
    for s in symbols:
        name = str(s)
        if name == "k":
            vals[s] = int(rng.choice([-3, -2, -1, 1, 2, 3, 4]))
        elif s.is_integer:
            vals[s] = int(rng.integers(1, 25))
        elif name == "chi":
            vals[s] = rng.uniform(0.2, 5.0)
        elif name == "C":
            vals[s] = rng.uniform(-0.05, 0.0)
        elif name in ("d", "tilde_d", "Delta"):
            x = rng.uniform(0.05, 1.95)
            while min(abs(x - np.round(2 * x) / 2), 1) < 0.02:
                x = rng.uniform(0.05, 1.95)
            vals[s] = x
        elif s.is_positive:
            vals[s] = rng.uniform(0.05, 2.0)
        else:
            vals[s] = rng.uniform(-1.5, 1.5)
    return vals


def is_zero(expr, *, relative_to=None, subs=None, rng=None, points: int = 16, symbolic: bool = True) -> ZeroTest:
    r"""Decide whether ``expr`` vanishes identically.

    First a symbolic proof by cheap equivalence transformations
    (:func:`flapping_formations.symbolic.is_zero` without ``simplify``); failing that (or with
    ``symbolic=False``, for expressions too large to expand), the largest value of
    :math:`|{\rm expr}|/|{\rm relative\_to}|` at ``points`` seeded random points (``sample``), zero when
    below ``TOL``.

    Parameters
    ----------
    expr : sympy expression
        Typically printed minus derived.
    relative_to : sympy expression, optional
        Scale for the sampled size (typically the derived form); absolute size when omitted.
    subs : dict, optional
        Substitutions made first (e.g. ``{d: dt}`` to read a printed ``d`` as :math:`\tilde d`).
    rng : numpy Generator, optional
        Source of the random points (seed 20261214 when omitted).
    """
    if points < 1:
        raise ValueError(f"points must be >= 1; got {points}")
    expr = sp.sympify(expr).subs(subs or {})
    scale = sp.sympify(1 if relative_to is None else relative_to).subs(subs or {})
    if symbolic and _proved_zero(expr, simplify=False):
        return ZeroTest(True, "symbolic", 0.0)
    if (expr.atoms(AppliedUndef) | scale.atoms(AppliedUndef)):
        raise ValueError(f"expr must be free of undefined functions to be sampled (not proved zero symbolically): "
                         f"{sorted(map(str, expr.atoms(AppliedUndef)))}; substitute symbols for their values")
    rng = np.random.default_rng(20261214) if rng is None else rng
    syms = sorted(expr.free_symbols | scale.free_symbols, key=str)
    fe, fs = sp.lambdify(syms, expr, "numpy"), sp.lambdify(syms, scale, "numpy")
    worst = 0.0
    for _ in range(points):
        v = sample(rng, syms)
        args = [v[s] for s in syms]
        worst = max(worst, abs(complex(fe(*args))) / max(abs(complex(fs(*args))), 1e-300))
    return ZeroTest(worst < TOL, "random points", worst)
