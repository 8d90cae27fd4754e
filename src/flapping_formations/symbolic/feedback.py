r"""Feedback along a chain (SymPy): the small-gain limit of the averaged flyer-to-flyer transfer.

Averaged over a period, a follower's position perturbation obeys (see
:mod:`flapping_formations.beyond.feedback`)

.. math::
    P(s)x_n&=\bar ke^{-s\Delta}x_{n-1}+b_0(x_{n-1}-x_n)\\
    &\quad-b_1e^{-s\Delta}(x_{n-2}-x_{n-1}),\qquad P=s^2+\bar cs+\bar k,

where :math:`b_0` and :math:`b_1` are the controller's transfer weighted by the period means of
the thrust slope (own flapping, and the flapping carried by the wake ahead).  A wave
:math:`x_n=\lambda^n` solves the quadratic
:math:`Q=(P+b_0)\lambda^2-(\bar ke^{-s\Delta}+b_0+b_1e^{-s\Delta})\lambda+b_1e^{-s\Delta}=0`,
whose root through the passive transfer :math:`H=\bar ke^{-s\Delta}/P` moves, to first order in
the gains, by :math:`\partial\lambda/\partial b_0\,b_0+\partial\lambda/\partial b_1\,b_1`
(implicit differentiation of Q).
"""

from __future__ import annotations

import sympy as sp

from . import Derived, derivation, is_zero

__all__ = ["derived", "small_gain"]

kk = sp.Symbol("k", positive=True)
cc = sp.Symbol("c", positive=True)
Delta = sp.Symbol("Delta", positive=True)
s = sp.Symbol("s")
lam, b0, b1 = sp.symbols("lambda b_0 b_1")


@derivation
def small_gain() -> dict:
    r"""The quadratic of a wave under feedback, its passive root, and the root's first-order shift."""
    E = sp.exp(-s * Delta)
    P = s**2 + cc * s + kk
    Q = (P + b0) * lam**2 - (kk * E + b0 + b1 * E) * lam + b1 * E
    H = kk * E / P
    passive_root = is_zero(sp.simplify(Q.subs({b0: 0, b1: 0, lam: H})))
    Ql = sp.diff(Q, lam).subs({b0: 0, b1: 0, lam: H})
    d0 = sp.simplify(-sp.diff(Q, b0).subs({b0: 0, b1: 0, lam: H}) / Ql)
    d1 = sp.simplify(-sp.diff(Q, b1).subs({b0: 0, b1: 0, lam: H}) / Ql)
    # checks: the shifts are H (1 - H) / (k E) and (H - 1) / k (a rigid shift, H = 1, does not move)
    ok0 = is_zero(sp.simplify(d0 - H * (1 - H) / (kk * E)))
    ok1 = is_zero(sp.simplify(d1 - (H - 1) / kk))
    return dict(Q=Q, H=H, passive_root=passive_root, d0=d0, d1=d1, checks=ok0 and ok1)


# the names derived() returns, so that symbolic.derived(name) asks this module without deriving the ones before it
NAMES = frozenset({"feedback_dlambda_db0", "feedback_dlambda_db1"})


def derived() -> dict[str, Derived]:
    sg = small_gain()
    recs = [
        Derived("feedback_dlambda_db0", sg["d0"], (s, kk, cc, Delta),
                "First-order shift of the wave root per unit own-flapping feedback weight b_0"),
        Derived("feedback_dlambda_db1", sg["d1"], (s, kk, cc, Delta),
                "First-order shift of the wave root per unit wake-carried feedback weight b_1"),
    ]
    return {r.name: r for r in recs}
