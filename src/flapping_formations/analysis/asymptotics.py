r"""NumPy versions of the solo-flyer asymptotics derived in :mod:`flapping_formations.symbolic.solo`.

Nothing here is typed by hand: each function calls the lambdified SymPy expression.
All functions broadcast over their array arguments: times and positions in :math:`[-10^6, 10^6]`, gaps
in :math:`[0, 10^6]`, :math:`\gamma` in :math:`[10^{-8}, 10^{12}]`; other values raise ``ValueError``.
"""

from __future__ import annotations

import numpy as np

from ..numerics.validate import broadcast_shape, real_array, times
from ..symbolic import numeric

__all__ = ["R", "phi", "A0", "B", "C", "U_first", "U_first_C", "U_second", "U_composite",
           "U_quasi_steady", "X1_first", "X1_inv_first", "t2_first", "transient_free_U0"]


def broadcast_numeric(name: str, *args, dtype=float, **named) -> np.ndarray:
    """The lambdified expression ``name`` (:func:`~flapping_formations.symbolic.numeric`) at ``args``,
    validated by the caller, as ``dtype``, broadcast to the arguments' common shape.  Arguments given
    by name (in the expression's order) are first checked to broadcast (a ``ValueError`` naming them
    and their shapes, instead of a broadcast error inside the generated code).

    The one evaluation path of this module and of :mod:`flapping_formations.beyond.drag_law`.
    """
    if named:
        broadcast_shape(**named)
        args = args + tuple(named.values())
    return np.asarray(numeric(name)(*args), dtype=dtype) * np.ones(np.broadcast(*args).shape)


def _numeric(name: str, dtype=float, **args) -> np.ndarray:
    """:func:`broadcast_numeric` after checking that the named arguments broadcast (a ``ValueError``
    naming them and their shapes, instead of a broadcast error inside the generated code)."""
    broadcast_shape(**args)
    return broadcast_numeric(name, *args.values(), dtype=dtype)


def _g(gamma):
    try:
        g = np.asarray(gamma, dtype=float)
    except (TypeError, ValueError):
        g = np.array(np.nan)
    if np.any(~np.isfinite(g)) or np.any(g < 1e-8) or np.any(g > 1e12):
        raise ValueError(f"gamma must lie in [1e-08, 1e12] (every closed form is finite there, the composite "
                         f"tending to the quasi-steady speed as gamma grows); got {gamma!r}")
    return g


def _t(t, name="t"):
    return times(name, t)


def R(gamma):
    r"""Amplitude :math:`R(\gamma)` of the first-order speed oscillation."""
    return broadcast_numeric("R", _g(gamma))


def phi(gamma):
    r"""Phase :math:`\varphi(\gamma)` of the first-order speed oscillation."""
    return broadcast_numeric("phi", _g(gamma))


def A0(gamma):
    r"""Complex amplitude :math:`A_0(\gamma)` of :math:`e^{4\pi i t}` in :math:`U_1`."""
    return broadcast_numeric("A0", _g(gamma), dtype=complex)


def B(gamma):
    r"""Complex amplitude :math:`B(\gamma)` of :math:`e^{8\pi i t}` in :math:`U_1`."""
    return broadcast_numeric("B", _g(gamma), dtype=complex)


def C(gamma):
    r"""Mean-speed correction :math:`C(\gamma)` (second order)."""
    return broadcast_numeric("C", _g(gamma))


def U_first(t, gamma):
    r"""First order: :math:`1+R\cos(4\pi t+\varphi)`."""
    return _numeric("U_first", t=_t(t), gamma=_g(gamma))


def U_first_C(t, gamma):
    r"""First order with the mean correction: :math:`1+C+R\cos(4\pi t+\varphi)`."""
    return _numeric("U_first_C", t=_t(t), gamma=_g(gamma))


def U_second(t, gamma):
    r"""Full second order: :math:`1+C+A_0e^{i\omega t}+Be^{2i\omega t}+\text{c.c.}`."""
    return _numeric("U_second", t=_t(t), gamma=_g(gamma))


def U_composite(t, gamma):
    r"""Composite: :math:`(1+\tfrac32R\cos(4\pi t+\varphi))^{2/3}`."""
    return _numeric("U_composite", t=_t(t), gamma=_g(gamma))


def U_quasi_steady(t):
    r"""Quasi-steady limit :math:`(1+\cos 4\pi t)^{2/3}` (:math:`\gamma\to\infty`)."""
    return broadcast_numeric("U_quasi_steady", _t(t))


def X1_first(t, gamma):
    r""":math:`X_1(t)` to first order in :math:`R`."""
    return _numeric("X1_first", t=_t(t), gamma=_g(gamma))


def X1_inv_first(x, gamma):
    r""":math:`X_1^{-1}(x)` to first order in :math:`R`."""
    return _numeric("X1_inv_first", x=_t(x, "x"), gamma=_g(gamma))


def t2_first(t, d, gamma):
    r""":math:`t_2(t)=X_1^{-1}(X_1(t)-d)` to first order in :math:`R` (finite ``t``, finite ``d >= 0``; they and
    ``gamma`` broadcast)."""
    return _numeric("t2_first", t=_t(t), d=real_array("d", d, lo=0.0, hi=1e6), gamma=_g(gamma))


def transient_free_U0(gamma):
    r"""Initial speed :math:`U_1(0)=1+w(0)=1+R\cos\varphi` that removes first-order transients."""
    return U_first(0.0, gamma)
