r"""Fleets of unequal flyers: the relative flapping that keeps a follower of another mass at its gap.

Model
    Flyer :math:`n` obeys :math:`\dot U_n=\gamma_n(T(B_n)-D(U_n))` (:class:`~flapping_formations.model.equations.Model`),
    :math:`\gamma_n\propto1/\text{mass}_n`, with :math:`B_n=V_n-V_{n-1}(t_n)K` its flapping relative to
    the wake it meets.  The drag is kept as an unspecified positive value :math:`D` of the common
    speed: every result here holds for any drag law.
Separation preservation
    All flyers keep their gaps when each moves exactly like the leader, :math:`U_n(t)=U_1(t)`, so
    :math:`\dot U_n=\dot U_1` at every instant: :math:`\gamma_n(T(B_n)-D)=\gamma_1(T(V_1)-D)`.
    Solved for :math:`B_n^2` with :math:`r_n=\gamma_1/\gamma_n` (``fleet_B2``).  The same equation
    written against the upstream neighbour, :math:`\gamma_n(T(B_n)-D)=\gamma_{n-1}(T(B_{n-1})-D)`, gives
    the same :math:`B_n^2` once :math:`B_{n-1}^2` is substituted (checked: ``telescopes``).
Existence
    Real flapping needs :math:`B_n^2\ge0` at every instant.  :math:`B_n^2` is linear in :math:`1/\gamma_n`,
    and it vanishes at :math:`\gamma_n=\gamma_1(1-T(V_1)/D)` (``fleet_gamma_min``); above that value it is
    positive.  So the fleet exists iff :math:`\gamma_n\ge\gamma_1\max_t\big(1-T(V_1)/D(U_1)\big)`; a
    zero-mean :math:`V_1` vanishes somewhere, where the bound is :math:`\gamma_1` itself.
Mean square
    On the leader's periodic orbit :math:`\langle D(U_1)\rangle=\langle T(V_1)\rangle`, so the period mean of
    :math:`T(B_n)` equals the leader's for every :math:`\gamma_n` (``mean_thrust_is_mass_free``).
"""

from __future__ import annotations

import sympy as sp

from ..model.equations import PAPER
from . import Derived, derivation, is_zero

__all__ = ["derived", "follower", "g1", "gn", "gup", "V", "D"]

g1, gn, gup = sp.symbols("gamma_1 gamma_n gamma_up", positive=True)
V = sp.Symbol("V_1", real=True)          # the leader's flapping at the instant
D = sp.Symbol("D", positive=True)        # the drag at the common speed
_B2 = sp.Symbol("B2", real=True)          # B_n^2 as the unknown
_Bup = sp.Symbol("B_up", real=True)


@derivation
def follower() -> dict:
    """Relative flapping of a follower moving exactly like the leader, its existence bound and checks."""
    T = PAPER.thrust_expr
    # T(B) = 2 B^2 is a function of B^2: write it through a symbol for B^2
    TB = T(sp.sqrt(_B2)).subs(sp.sqrt(_B2) ** 2, _B2)
    eq = sp.Eq(gn * (TB - D), g1 * (T(V) - D))
    B2 = sp.solve(eq, _B2)
    assert len(B2) == 1
    B2 = sp.expand(B2[0])
    g_min = sp.solve(sp.Eq(B2, 0), gn)
    assert len(g_min) == 1
    g_min = sp.simplify(g_min[0])
    # against the upstream neighbour (which itself moves like the leader)
    B2_up = sp.solve(sp.Eq(gn * (TB - D), gup * (T(_Bup) - D)), _B2)[0]
    B2_up_leader = B2.subs(gn, gup)                      # the upstream flyer's own B^2
    telescopes = is_zero(B2_up.subs(_Bup ** 2, B2_up_leader) - B2)
    # B^2 is increasing in gamma_n whenever the leader's own B^2 = V^2 is below D/2 (where it can fail)
    slope = sp.simplify(sp.diff(B2, gn))
    # mean thrust: <T(B_n)> = r <T(V)> + (1 - r) <D>, and <D> = <T(V)> on the periodic orbit
    mT, mD = sp.symbols("mean_T mean_D", positive=True)
    r = g1 / gn
    mean_TB = sp.expand(2 * B2).subs(V ** 2, mT / 2).subs(D, mD)
    mean_free = is_zero(mean_TB.subs(mD, mT) - mT)
    return {"B2": B2, "gamma_min": g_min, "B2_upstream": B2_up, "telescopes": telescopes, "slope": slope,
            "ratio": r, "mean_thrust_is_mass_free": mean_free}


@derivation
def derived() -> dict[str, Derived]:
    f = follower()
    return {
        "fleet_B2": Derived("fleet_B2", f["B2"], (V, D, g1, gn),
                            "B_n^2 of a follower moving like the leader (V_1, drag D at the common speed)",
                            domain=None),
        "fleet_gamma_min": Derived("fleet_gamma_min", f["gamma_min"], (V, D, g1),
                                   "gamma_n at which B_n^2 = 0 at this instant (real flapping needs gamma_n above it)"),
    }
