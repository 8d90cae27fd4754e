r"""The energy–stability trade-off of separation-preserving chains: cost, margin and their Pareto front.

A *candidate* is a chain of :math:`N` flyers (leader included) holding the gap :math:`d` with the
signs :math:`\sigma_2,\dots,\sigma_N` of its separation-preserving flapping
(:func:`~flapping_formations.separation_flapping`; :math:`\sigma_1=+1`).

Cost
    .. math::  c=\frac1{N-1}\sum_{n=2}^{N}\frac{\|V_n\|_2^2}{\|V_1\|_2^2},\qquad
               \|f\|_2^2=\int_0^1f(t)^2\,dt ,

    the followers' mean flapping effort (:math:`V_n^2` sets the energy spent per period) in
    units of a solo flyer's, which flaps :math:`V_1`: :math:`c<1` means that flying in this
    formation is cheaper than flying alone.  Counting the leader too gives
    :math:`(1+(N-1)c)/N`, an increasing function of :math:`c`, so the Pareto front is the same.
Margin
    .. math::  m=1-\max_{2\le n\le N}\max|\mu_n| ,

    with :math:`\mu_n` the two Floquet multipliers of follower n's block
    (:mod:`flapping_formations.analysis.floquet`); the chain is linearly stable iff :math:`m>0`, and a
    perturbation of the least stable flyer shrinks by the factor :math:`1-m` per period.  The
    decay rate :math:`-\ln(1-m)` is an increasing function of :math:`m`: same front.
Pareto front
    The stable candidates that no other stable candidate beats in both objectives (no one is
    at most as expensive *and* at least as stable, and strictly better in one): the cheapest
    way of buying each level of margin (:func:`pareto_front`).

Two routes to the stable set
----------------------------
``method='enumerate'`` integrates every block of every one of the :math:`2^{N-1}` sign
sequences at every gap, :math:`(N-1)2^{N-1}` monodromies per gap: exact, feasible up to
about N = 12.

``method='tree'`` uses the structure of the chain's linearisation, and is just as exact:

1. The linearisation is block lower-triangular (a displaced flyer n-1 only *forces*
   flyer n), so the chain's multipliers are the union of the diagonal blocks'.
2. Block n depends on :math:`\sigma_n` and on the upstream flapping :math:`V_{n-1}`, which depends
   on :math:`\sigma_2..\sigma_{n-1}` only, never on the signs downstream.  So each block belongs
   to a *prefix* of the sequence and is integrated once for the :math:`2^{N-n}` sequences that
   extend it.
3. A prefix with an unstable block has only unstable extensions (the maximum over the blocks
   can only grow as blocks are added), so it is dropped at once.

Nothing is approximated: every block is integrated with the full upstream :math:`V_{n-1}`
(the explicit sum of :mod:`flapping_formations.analysis.separation`), and the stable set, hence the
front, is the enumeration's (``tests/test_tradeoff.py`` checks that, multipliers and costs).
The work is two blocks per stable prefix instead of :math:`(N-1)2^{N-1}`; it grows
exponentially only where both signs are stable flyer after flyer (``max_prefixes`` guards
against that).  What is *not* used is the convergence of :math:`V_n` with n
(:func:`~flapping_formations.analysis.separation.convergence_in_n`): the influence of :math:`\sigma_{n-j}` on block n
fades like :math:`e^{-j\delta/\chi}` (:math:`\delta=d/\bar U`), so blocks whose prefixes share
their last K signs differ by :math:`O(e^{-K\delta/\chi})`; merging them would be a truncation
(an approximation, poor at small gaps where :math:`\delta/\chi` is small), not needed here.

All blocks of one step (all gaps, all prefixes, both signs) are integrated together by
:func:`~flapping_formations.solvers.fixed_step.monodromy_rk4`; the signs enter only through
:math:`V_n=\sum_{j<n}\sigma_{n-j}W_j` with the sign-free terms
:meth:`SeparationFlapping.wake_terms <flapping_formations.model.laws.SeparationFlapping.wake_terms>`
evaluated once per gap.
"""

from __future__ import annotations

import io
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np

from ..numerics.validate import in_range, positive_int, real_array
from ..analysis.floquet import finite_result, check_leader, floquet_multipliers
from ..solvers.fixed_step import monodromy_rk4, rk4_steps
from ..numerics.neutral import below_one
from ..model.laws import check_chi, check_gap, check_gaps, default_samples
from ..analysis.separation import separation_flapping
from ..model.signs import parse_signs, sign_string
from ..model.leader import Leader

__all__ = ["ChainTradeoff", "ChainTradeoffs", "chain_tradeoff", "chain_tradeoffs", "pareto_front",
           "margin_cap", "METHODS", "MARGIN_RESOLUTION", "sequence_max_abs", "GapMargins", "gap_margins",
           "TreeCheck", "tree_check"]

METHODS = ("tree", "enumerate")
MAX_ENUMERATE = 14           # 2^13 sequences x 13 blocks per gap
MAX_TREE = 64
MARGIN_RESOLUTION = 1e-6     # margins closer than this are equal for the front (well above the RK4 error)
_CHUNK = 4096                # monodromies per RK4 batch (memory: chunk x (2 n_steps + 1) floats)


def pareto_front(cost, margin) -> np.ndarray:
    r"""Indices of the points not dominated in (lower ``cost``, higher ``margin``), sorted by cost.

    Point i is dominated if some j has :math:`c_j\le c_i` and :math:`m_j\ge m_i` with one of them
    strict.  Of exactly equal points the first is kept.  O(n log n): sort by cost (ties: larger
    margin first), keep each point whose margin beats every cheaper one.

    Parameters
    ----------
    cost, margin : array_like, shape (n,)
        Finite values.

    Returns
    -------
    ndarray of int, shape (n_front,)
    """
    c, m = real_array("cost", cost), real_array("margin", margin)
    if c.ndim != 1 or c.shape != m.shape:
        raise ValueError(f"cost and margin must be 1-D of equal length; got shapes {c.shape} and {m.shape}")
    order = np.lexsort((np.arange(c.size), -m, c))
    ms = m[order]
    before = np.concatenate([[-np.inf], np.maximum.accumulate(ms)[:-1]])   # best margin of every cheaper point
    return order[ms > before].astype(int)


def _rounded(margin):
    """Margins on the grid of MARGIN_RESOLUTION (the front does not distinguish closer values)."""
    return np.round(np.asarray(margin, dtype=float) / MARGIN_RESOLUTION) * MARGIN_RESOLUTION


def margin_cap(leader: Leader) -> float:
    r"""The largest margin any block can have: :math:`1-e^{-\frac{\gamma}{2}\int_0^1D'(U_1)\,dt}`.

    The two multipliers of a block multiply to :math:`\det M=e^{-\gamma\int_0^1D'(U_1)dt}`
    (Liouville; the same for every gap, sign and flyer, since the damping is the leader's), so
    :math:`\max|\mu|\ge\sqrt{\det M}`, with equality exactly when the multipliers are a complex
    pair (or equal).  Computed from the leader's orbit by the midpoint rule, not from a monodromy.
    """
    check_leader(leader)
    t = (np.arange(4096) + 0.5) / 4096
    return float(1 - np.sqrt(leader.model.liouville(leader.gamma, leader.U(t))))


# --------------------------------------------------------------------------------------------
# blocks of prefixes
# --------------------------------------------------------------------------------------------
class _GapTerms:
    """Everything a block needs at one gap that does not depend on the signs."""

    def __init__(self, leader: Leader, d: float, chi: float, n_flyers: int, n_steps: int, t_cost):
        model = leader.model
        self.tg = tg = np.arange(2 * n_steps + 1) / (2 * n_steps)
        s = leader.earlier_time(tg, d)
        sep = separation_flapping(leader, d, chi, n_flyers)
        W, dW = sep.wake_terms(s)
        self.Ws, self.dWs = W[:-1], dW[:-1]                      # terms of V_{n-1}(t_2), n = 2..N
        self.lag = tg - s
        self.kernel = model.kernel(chi)
        f1 = leader.flapping(tg)
        self.gain = {sg: model.block_gain(sg * f1, leader.U(s)) for sg in (1, -1)}
        self.Wt = sep.wake_terms(t_cost, derivative=False)[0]                       # terms of V_n on the cost samples
        self.solo = float(np.mean(self.Wt[0] ** 2))                # ||V_1||^2 (W_0 = V_1)
        self.model = model


def _block_F(terms: _GapTerms, prefixes, sigma):
    r"""F(t) of block n = prefixes.shape[1] + 1 on the half-step grid, shape (k, 2 n_steps + 1)."""
    coef = prefixes[:, ::-1].astype(float)                         # sigma_{n-1} .. sigma_1
    k = coef.shape[1]
    V = coef @ terms.Ws[:k]
    dV = coef @ terms.dWs[:k]
    slope = terms.model.wake_slope(V, dV, terms.lag[None], terms.kernel)
    return np.where(np.asarray(sigma)[:, None] > 0, terms.gain[1][None], terms.gain[-1][None]) * slope


def _block_cost(terms: _GapTerms, prefixes, sigma):
    r""":math:`\|V_n\|^2/\|V_1\|^2` of flyer n = prefixes.shape[1] + 1, shape (k,)."""
    coef = prefixes[:, ::-1].astype(float)
    k = coef.shape[1]
    V = np.asarray(sigma, dtype=float)[:, None] * terms.Wt[0][None] + coef @ terms.Wt[1:k + 1]
    return np.mean(V ** 2, axis=1) / terms.solo


def _max_abs(gamma, c_damp, F, n_steps):
    """max|mu| of the monodromies of the rows of F (shape (R, 2 n_steps + 1)), in chunks."""
    out = np.empty(F.shape[0])
    for a in range(0, F.shape[0], _CHUNK):
        Fa = F[a:a + _CHUNK]
        M = monodromy_rk4(gamma, c_damp, lambda k: Fa[:, k], n_steps, (Fa.shape[0],))
        out[a:a + _CHUNK] = np.max(np.abs(floquet_multipliers(M)), axis=-1)
    return finite_result(out, "chain_tradeoff")


def _evaluate(leader, terms_list, c_damp, n_steps, gap_index, prefixes, sigma):
    """(max|mu|, cost) of the blocks (gap, prefix, sigma), all integrated together."""
    gi = np.asarray(gap_index)
    F = np.empty((gi.size, c_damp.size))
    cost = np.empty(gi.size)
    for g in np.unique(gi):
        rows = np.flatnonzero(gi == g)
        F[rows] = _block_F(terms_list[g], prefixes[rows], sigma[rows])
        cost[rows] = _block_cost(terms_list[g], prefixes[rows], sigma[rows])
    return _max_abs(leader.gamma, c_damp, F, n_steps), cost


# --------------------------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, repr=False)
class ChainTradeoff:
    r"""Stable sign sequences and gaps of an N-flyer chain, their cost and margin, and the Pareto front.

    The candidates are listed flat (one row per stable (gap, signs) pair, gaps in grid order,
    sequences in lexicographic order with + before -).

    Attributes
    ----------
    gamma, chi : float
    n_flyers : int
    d_values : ndarray, shape (n_d,)
        The gap grid.
    method : str
        ``'tree'`` or ``'enumerate'`` (see the module docstring).
    d : ndarray, shape (K,)
        Gap of each stable candidate.
    signs : ndarray of int, shape (K, n_flyers)
        :math:`\sigma_1..\sigma_N`.
    cost : ndarray, shape (K,)
        Followers' mean :math:`\|V_n\|^2/\|V_1\|^2` (1: as costly as flying solo).
    margin : ndarray, shape (K,)
        :math:`1-\max_n\max|\mu_n|`, > 0.
    block_max_abs, block_cost : ndarray, shape (K, n_flyers - 1)
        :math:`\max|\mu_n|` and :math:`\|V_n\|^2/\|V_1\|^2` of follower n = 2..N.
    n_stable : ndarray of int, shape (n_d,)
        Stable sign sequences at each gap (of :math:`2^{N-1}`).
    n_blocks : int
        Monodromies integrated (the work).
    n_steps : int
        RK4 steps per period.
    front : ndarray of int, shape (n_front,)
        Indices of the Pareto-optimal candidates, by increasing cost (and margin); margins are
        compared on a grid of ``MARGIN_RESOLUTION`` (:math:`10^{-6}`), so that candidates whose margins differ
        by round-off (every block with a complex pair has the same, :func:`margin_cap`) tie.
    rk4_error : float
        Largest change of a front candidate's :math:`\max|\mu_n|` when the RK4 step is halved.
    """

    gamma: float
    chi: float
    n_flyers: int
    d_values: np.ndarray
    method: str
    d: np.ndarray
    signs: np.ndarray
    cost: np.ndarray
    margin: np.ndarray
    block_max_abs: np.ndarray
    block_cost: np.ndarray
    n_stable: np.ndarray
    n_blocks: int
    n_steps: int
    rk4_error: float
    front: np.ndarray = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "front", pareto_front(self.cost, _rounded(self.margin)) if self.cost.size
                           else np.zeros(0, dtype=int))
        for a in (self.d_values, self.d, self.signs, self.cost, self.margin, self.block_max_abs,
                  self.block_cost, self.n_stable, self.front):
            a.setflags(write=False)

    def __repr__(self):
        if not self.cost.size:
            return (f"ChainTradeoff(gamma={self.gamma:g}, chi={self.chi:g}, n_flyers={self.n_flyers}, "
                    f"{self.d_values.size} gaps, no stable candidate)")
        lo, hi = self.front[0], self.front[-1]
        return (f"ChainTradeoff(gamma={self.gamma:g}, chi={self.chi:g}, n_flyers={self.n_flyers}, "
                f"{self.d_values.size} gaps, {self.cost.size} stable candidates, front of {self.front.size}: "
                f"cheapest cost={self.cost[lo]:.4g} margin={self.margin[lo]:.4g} (d={self.d[lo]:g}), "
                f"most stable cost={self.cost[hi]:.4g} margin={self.margin[hi]:.4g} (d={self.d[hi]:g}))")

    @property
    def max_abs(self) -> np.ndarray:
        r""":math:`\max_n\max|\mu_n|=1-` ``margin``, shape (K,)."""
        return 1 - self.margin

    def sign_strings(self, index=None) -> list:
        """The candidates' signs as strings (``'+-+'``), all or those at ``index``."""
        rows = self.signs if index is None else self.signs[np.atleast_1d(index)]
        return [sign_string(r) for r in rows]

    def at(self, d) -> np.ndarray:
        """Indices of the stable candidates at the grid gap ``d`` (exact match)."""
        d = float(d)
        if not np.any(self.d_values == d):
            raise ValueError(f"d = {d!r} is not on the gap grid (allowed: one of the {self.d_values.size} values "
                             f"in [{self.d_values[0]:g}, {self.d_values[-1]:g}] of d_values)")
        return np.flatnonzero(self.d == d)

    def strategies(self) -> np.ndarray:
        """Each candidate's kind, shape (K,): ``'in-phase'`` (all +1), ``'out-of-phase'`` (alternating) or ``'mixed'``."""
        n = np.arange(self.n_flyers)
        alt = (-1) ** n
        kind = np.full(self.cost.size, "mixed", dtype=object)
        kind[np.all(self.signs == 1, axis=1)] = "in-phase"
        kind[np.all(self.signs == alt[None], axis=1)] = "out-of-phase"
        return kind

    def per_gap(self) -> dict:
        r"""At every gap with a stable sequence: the cheapest and the most stable one.

        Returns
        -------
        dict of ndarray, each shape (n_gaps_with_a_stable_sequence,)
            ``d``; ``cheapest`` and ``safest`` (candidate indices); ``cost_premium`` (cost of the
            safest minus the cheapest; 0 where they coincide); ``margin_gain`` (their margins'
            difference).  Ties in margin (``MARGIN_RESOLUTION``) go to the cheaper sequence.
        """
        gaps = self.d_values[self.n_stable > 0]
        cheap, safe = [], []
        mr = _rounded(self.margin)
        for g in gaps:
            rows = np.flatnonzero(self.d == g)
            cheap.append(rows[np.argmin(self.cost[rows])])
            best = rows[mr[rows] == np.max(mr[rows])]
            safe.append(best[np.argmin(self.cost[best])])
        cheap, safe = np.array(cheap, dtype=int), np.array(safe, dtype=int)
        return {"d": gaps, "cheapest": cheap, "safest": safe, "cost_premium": self.cost[safe] - self.cost[cheap],
                "margin_gain": self.margin[safe] - self.margin[cheap]}

    def _need(self):
        if not self.cost.size:
            raise ValueError("this trade-off has no stable candidate")

    def cheapest(self) -> int:
        """Index of the cheapest stable candidate (the front's first)."""
        self._need()
        return int(self.front[0])

    def min_cost(self, margin) -> float:
        r"""Least cost of a stable candidate with margin at least ``margin`` (read off the front)."""
        self._need()
        top = float(self.margin[self.front[-1]])
        m = float(margin)
        if not (0 <= m <= top):
            raise ValueError(f"margin must lie in [0, {top:.6g}] (the largest margin of a stable candidate); "
                             f"got {margin!r}")
        return float(np.min(self.cost[self.front][self.margin[self.front] >= m]))

    def premium(self, margins) -> np.ndarray:
        r"""Extra cost over the cheapest stable candidate needed for each margin in ``margins``, shape like it.

        ``min_cost(m) - cost[cheapest()]``, in units of a solo flyer's cost: what the formation
        pays, per follower, for a stability margin of at least m.
        """
        c0 = self.cost[self.cheapest()]
        return np.array([self.min_cost(m) - c0 for m in np.atleast_1d(margins)])

    def ceiling_premium(self) -> float:
        r"""Extra cost of the most stable front candidate over the cheapest, as a fraction of the cheapest's cost."""
        return float(self.premium([self.margin[int(self.front[-1])]])[0] / self.cost[self.cheapest()])

    def at_right_edge(self, index) -> bool:
        r"""Whether candidate ``index`` sits at the right end, on the grid, of the range of gaps where its sign
        sequence is stable: the next larger grid gap exists and has no stable candidate with the same signs."""
        self._need()
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < self.cost.size:
            raise ValueError(f"index must be an integer in [0, {self.cost.size - 1}] (a stable candidate); "
                             f"got {index!r}")
        nxt = int(np.searchsorted(self.d_values, self.d[index])) + 1
        return bool(nxt < self.d_values.size
                    and not any((self.signs[self.at(self.d_values[nxt])] == self.signs[index]).all(axis=1)))

    def best_margin(self, cost) -> float:
        r"""Largest margin of a stable candidate costing at most ``cost``."""
        self._need()
        c0 = float(self.cost[self.front[0]])
        c = float(cost)
        if not (np.isfinite(c) and c >= c0):
            raise ValueError(f"cost must lie in [{c0:.6g}, inf) (the cheapest stable candidate's cost); got {cost!r}")
        return float(np.max(self.margin[self.front][self.cost[self.front] <= c]))


# --------------------------------------------------------------------------------------------
# the computation
# --------------------------------------------------------------------------------------------
def _gaps(d_values) -> np.ndarray:
    d = check_gaps("d_values", d_values)
    if np.unique(d).size != d.size:
        raise ValueError(f"d_values must not repeat a gap; got {d_values!r}")
    return d


def _flyer_counts(n_flyers, maximum):
    seq = [n_flyers] if isinstance(n_flyers, (int, np.integer)) and not isinstance(n_flyers, bool) else n_flyers
    try:
        ns = sorted({positive_int("n_flyers", n, minimum=2, maximum=maximum) for n in seq})
    except TypeError:
        raise ValueError(f"n_flyers must be an integer in [2, {maximum}] or a sequence of them; got {n_flyers!r}") from None
    if not ns:
        raise ValueError(f"n_flyers must name at least one chain length in [2, {maximum}]; got {n_flyers!r}")
    return ns


def _result(leader, chi, n, d, method, gi, full, mu, cost, n_blocks, m, t_cost):
    if gi.size == 0:
        full, mu, cost = np.zeros((0, n), dtype=int), np.zeros((0, n - 1)), np.zeros((0, n - 1))
    total = np.mean(cost, axis=1)
    margin = 1 - np.max(mu, axis=1) if gi.size else np.zeros(0)
    err = _front_rk4_error(leader, chi, t_cost, 2 * m, d[gi], full, mu,
                           pareto_front(total, _rounded(margin)) if gi.size else np.zeros(0, dtype=int))
    return ChainTradeoff(gamma=leader.gamma, chi=chi, n_flyers=n, d_values=d, method=method, d=d[gi],
                         signs=full, cost=total, margin=margin, block_max_abs=mu, block_cost=cost,
                         n_stable=np.bincount(gi, minlength=d.size).astype(int), n_blocks=int(n_blocks), n_steps=m,
                         rk4_error=err)


def _compute(leader, d, chi, ns, method, n_steps, max_prefixes, progress):
    m = rk4_steps(leader, n_steps)
    n_cost = default_samples(leader, 8)
    t_cost = np.arange(n_cost) / n_cost
    n_max = ns[-1]
    gaps = progress(d, "gap terms") if progress is not None else d
    terms = [_GapTerms(leader, float(di), chi, n_max, m, t_cost) for di in gaps]
    c_damp = leader.model.damping(leader.U(terms[0].tg))
    out = {}
    steps = range(2, n_max + 1)
    steps = progress(steps, "flyers") if progress is not None else steps
    if method == "enumerate":
        for n in ns:                                   # every length on its own: no shared prefixes
            seqs = np.array([(1,) + s for s in itertools.product((1, -1), repeat=n - 1)], dtype=int)
            gi = np.repeat(np.arange(d.size), seqs.shape[0])
            full = np.tile(seqs, (d.size, 1))
            mu = np.empty((gi.size, n - 1))
            cost = np.empty((gi.size, n - 1))
            for k in range(2, n + 1):
                mu[:, k - 2], cost[:, k - 2] = _evaluate(leader, terms, c_damp, m, gi, full[:, :k - 1], full[:, k - 1])
            keep = np.all(below_one(mu), axis=1)
            out[n] = _result(leader, chi, n, d, method, gi[keep], full[keep], mu[keep], cost[keep], mu.size, m, t_cost)
        return out
    gi = np.arange(d.size)
    full = np.ones((d.size, 1), dtype=int)
    mu = np.empty((d.size, 0))
    cost = np.empty((d.size, 0))
    n_blocks = 0
    for n in steps:
        if gi.size:
            g2, p2, s2 = np.repeat(gi, 2), np.repeat(full, 2, axis=0), np.tile([1, -1], gi.size)
            mu_n, cost_n = _evaluate(leader, terms, c_damp, m, g2, p2, s2)
            n_blocks += g2.size
            keep = below_one(mu_n)                      # a prefix with an unstable block has no stable extension
            gi = g2[keep]
            full = np.concatenate([p2[keep], s2[keep, None]], axis=1)
            mu = np.concatenate([np.repeat(mu, 2, axis=0)[keep], mu_n[keep, None]], axis=1)
            cost = np.concatenate([np.repeat(cost, 2, axis=0)[keep], cost_n[keep, None]], axis=1)
            if gi.size > max_prefixes:
                raise RuntimeError(f"{gi.size} stable prefixes of {n} flyers exceed max_prefixes = {max_prefixes} "
                                   f"(both signs stable for many flyers in a row); raise max_prefixes, or use fewer "
                                   f"gaps per call")
        if n in ns:
            out[n] = _result(leader, chi, n, d, method, gi, full, mu, cost, n_blocks, m, t_cost)
    return out


@dataclass(frozen=True, repr=False)
class ChainTradeoffs(Mapping):
    r"""The :class:`ChainTradeoff` of several chain lengths from one pass (:func:`chain_tradeoffs`).

    A read-only mapping chain length N -> :class:`ChainTradeoff` (``res[5]``, ``res.items()``,
    ``max(res)``), in increasing N.

    Attributes
    ----------
    n_flyers : tuple of int
        The chain lengths, increasing.
    tradeoffs : tuple of ChainTradeoff
        One per chain length, in the same order.
    """

    n_flyers: tuple
    tradeoffs: tuple

    def __getitem__(self, n):
        for m, r in zip(self.n_flyers, self.tradeoffs):
            if m == n:
                return r
        raise KeyError(f"n_flyers = {n!r} was not computed (chain lengths {list(self.n_flyers)})")

    def __iter__(self):
        return iter(self.n_flyers)

    def __len__(self):
        return len(self.n_flyers)

    def __repr__(self):
        r = self.tradeoffs[0]
        return (f"ChainTradeoffs(gamma={r.gamma:g}, chi={r.chi:g}, n_flyers={list(self.n_flyers)}, "
                f"{r.d_values.size} gaps)")


def chain_tradeoffs(leader: Leader, d_values, chi, n_flyers, *, method: str = "tree", n_steps: int | None = None,
                    max_prefixes: int = 100000, refine: int = 0, n_fine: int = 4, progress=None
                    ) -> ChainTradeoffs:
    r"""Cost and margin of every stable sign sequence of N-flyer chains over a grid of gaps, for several N.

    With ``method='tree'`` one pass up to the largest N gives every shorter chain too: the
    stable prefixes of n flyers *are* the stable sign sequences of the n-flyer chain.

    Parameters
    ----------
    leader : Leader
        From :func:`~flapping_formations.solve_leader` (one :math:`\gamma` for every flyer, the
        exponential wake).
    d_values : array_like, shape (n_d,)
        Gaps, each > 0, no repeats.
    chi : float
        Wake persistence, > 0.
    n_flyers : int or sequence of int
        Chain lengths N, leader included: in [2, 64] for ``'tree'``, [2, 14] for ``'enumerate'``.
    method : {'tree', 'enumerate'}
        See the module docstring; both give the same stable set.
    n_steps : int, optional
        RK4 steps per period (default :func:`~flapping_formations.solvers.fixed_step.default_steps`, raised
        where the damping needs it).
    max_prefixes : int
        ``'tree'``: most stable prefixes alive at one step, over all gaps, in :math:`[1,10^7]`; more
        raises ``RuntimeError`` (both signs stable for many flyers in a row).
    refine : int
        Rounds of refinement, in [0, 20]: each adds ``n_fine`` gaps on either side of every front
        gap (up to its grid neighbours) and computes only those.  The cheap end of a front sits
        where the margin rises from 0 at a stability boundary, within a grid step or two.
    n_fine : int
        In [1, 1000].
    progress : callable, optional
        ``progress(iterable, label)`` wraps the long loops, e.g. :func:`flapping_formations.numerics.progress.progress`.

    Returns
    -------
    ChainTradeoffs
        A mapping N -> :class:`ChainTradeoff`, one entry per requested N.

    Notes
    -----
    With the package's disk cache on (the book build sets ``FLAPPING_FORMATIONS_CACHE``) the
    result is stored under a key made of the package's source, the leader and every argument,
    and re-used when they are unchanged.
    """
    check_leader(leader)
    d = _gaps(d_values)
    chi = check_chi("chi", chi)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {method!r}")
    ns = _flyer_counts(n_flyers, MAX_TREE if method == "tree" else MAX_ENUMERATE)
    max_prefixes = positive_int("max_prefixes", max_prefixes, minimum=1, maximum=10**7)
    refine = positive_int("refine", refine, minimum=0, maximum=20)
    n_fine = positive_int("n_fine", n_fine, minimum=1, maximum=1000)
    if n_steps is not None:
        n_steps = positive_int("n_steps", n_steps, minimum=8, maximum=10**6)
    from ..numerics import cache as _cache
    files = sorted(Path(__file__).resolve().parents[1].rglob("*.py"))   # the whole package
    key = _cache.key("chain_tradeoffs", files, repr(leader), repr(leader.model), leader.rtol, d.tobytes().hex(), repr(chi), ns, method,
                     n_steps, max_prefixes, refine, n_fine)

    def compute():
        out = _compute(leader, d, chi, ns, method, n_steps, max_prefixes, progress)
        for _ in range(refine):
            new = _new_gaps(out, n_fine)
            if not new.size:
                break
            more = _compute(leader, new, chi, ns, method, n_steps, max_prefixes, progress)
            out = {n: _merge([out[n], more[n]]) for n in ns}
        return out

    out = _cache.cached("chain_tradeoffs", key, compute, _encode, lambda b: _decode(b, ns))
    ns_out = tuple(sorted(out))
    return ChainTradeoffs(n_flyers=ns_out, tradeoffs=tuple(out[n] for n in ns_out))


def chain_tradeoff(leader: Leader, d_values, chi, n_flyers: int, **options) -> ChainTradeoff:
    r"""The :class:`ChainTradeoff` of one chain length: ``chain_tradeoffs(..., [n_flyers], ...)[n_flyers]``."""
    if isinstance(n_flyers, bool) or not isinstance(n_flyers, (int, np.integer)):
        raise ValueError(f"n_flyers must be an integer >= 2; got {n_flyers!r}")
    return chain_tradeoffs(leader, d_values, chi, [n_flyers], **options)[int(n_flyers)]


@dataclass(frozen=True)
class TreeCheck:
    r"""The pruned prefix tree against the enumeration of every sign sequence, on the same gaps.

    Attributes
    ----------
    tree, enumerated : ChainTradeoff
        The two results (``method='tree'`` and ``'enumerate'``).
    same_set : bool
        Both list the same stable (gap, signs) candidates in the same order.
    max_abs_difference, cost_difference : float
        Largest differences of the blocks' :math:`\max|\mu_n|` and costs (``inf`` unless ``same_set``).
    """

    tree: ChainTradeoff
    enumerated: ChainTradeoff
    same_set: bool
    max_abs_difference: float
    cost_difference: float


def tree_check(leader: Leader, d_values, chi, n_flyers: int) -> TreeCheck:
    r"""Compute the stable set of an ``n_flyers`` chain (at most ``MAX_ENUMERATE``) on the gaps ``d_values`` twice,
    by the pruned prefix tree and by enumerating all :math:`2^{N-1}` sequences, and compare (:class:`TreeCheck`)."""
    brute = chain_tradeoff(leader, d_values, chi, n_flyers, method="enumerate")
    tree = chain_tradeoffs(leader, d_values, chi, [n_flyers])[int(n_flyers)]
    same = bool(np.array_equal(tree.signs, brute.signs) and np.array_equal(tree.d, brute.d))
    dmu = float(np.max(np.abs(tree.block_max_abs - brute.block_max_abs), initial=0.0)) if same else math.inf
    dc = float(np.max(np.abs(tree.block_cost - brute.block_cost), initial=0.0)) if same else math.inf
    return TreeCheck(tree=tree, enumerated=brute, same_set=same, max_abs_difference=dmu, cost_difference=dc)


_ARRAYS = ("d_values", "d", "signs", "cost", "margin", "block_max_abs", "block_cost", "n_stable")
_SCALARS = ("gamma", "chi", "n_flyers", "method", "n_blocks", "n_steps", "rk4_error")


def sequence_max_abs(leader: Leader, d, chi, signs, *, n_steps: int | None = None) -> float:
    r""":math:`\max_n\max|\mu_n|` of the chain with signs ``signs`` (:math:`\sigma_1..\sigma_N`) at gap ``d``.

    The blocks of :func:`chain_tradeoff` (the same RK4 and step), for one sequence at any gap.
    """
    from ..numerics.validate import in_range
    from ..model.laws import CHI_RANGE
    check_leader(leader)
    chi = in_range("chi", chi, *CHI_RANGE)
    d = check_gap("d", d)
    sg = parse_signs(signs)
    if sg.size < 2:
        raise ValueError(f"signs must be a 1-D sequence of +1/-1 starting with +1 (the leader), length >= 2; got {signs!r}")
    if n_steps is not None:
        n_steps = positive_int("n_steps", n_steps, minimum=8, maximum=10**6)
    m = rk4_steps(leader, n_steps)
    n_cost = default_samples(leader, 8)
    terms = _GapTerms(leader, float(d), chi, sg.size, m, np.arange(n_cost) / n_cost)
    c_damp = leader.model.damping(leader.U(terms.tg))
    F = np.concatenate([_block_F(terms, sg[None, :k - 1], sg[k - 1:k]) for k in range(2, sg.size + 1)])
    return float(np.max(_max_abs(leader.gamma, c_damp, F, m)))


@dataclass(frozen=True, repr=False)
class GapMargins:
    r"""How far each stable candidate's gap may be misjudged before its chain is unstable.

    For a candidate (gap :math:`d`, signs :math:`\sigma`) the *gap margin* is the distance from
    :math:`d` to the nearest gap at which the same sign sequence is unstable,
    :math:`\delta=\min(d-d_-,\,d_+-d)`, with :math:`[d_-,d_+]` the interval of stable gaps of the
    sequence around :math:`d`.  Its ends are roots of :math:`\max|\mu(d)|=1`
    (:func:`sequence_max_abs`, :func:`scipy.optimize.brentq`), bracketed by the gap grid.

    Attributes
    ----------
    margin : ndarray, shape (K,)
        The gap margin where the ends were root-found, else NaN.
    upper : ndarray, shape (K,)
        Upper bound from the grid: distance to the nearest grid gap at which the sequence is unstable.
    exact : ndarray of bool, shape (K,)
        Root-found (every member of ``front`` is).
    censored : ndarray of bool, shape (K,)
        An end of the interval is the end of the gap grid (the margin is then a lower bound on that side).
    front : ndarray of int
        Pareto front of cost against gap margin (cheapest first).
    n_roots : int
        Interval ends located by root finding (each a few chain monodromies).
    """

    margin: np.ndarray
    upper: np.ndarray
    exact: np.ndarray
    censored: np.ndarray
    front: np.ndarray
    n_roots: int

    def __repr__(self):
        return f"GapMargins({self.margin.size} candidates, front of {self.front.size}, {self.n_roots} roots)"

    def min_cost(self, result: ChainTradeoff, delta) -> float:
        """Least cost of a candidate of ``result`` whose gap margin is at least ``delta`` (NaN if none)."""
        ok = self.margin[self.front] >= float(delta)
        return float(np.min(result.cost[self.front][ok])) if np.any(ok) else float("nan")


def gap_margins(leader: Leader, result: ChainTradeoff, *, xtol: float = 1e-6, n_steps: int | None = None) -> GapMargins:
    r"""Gap margins of the candidates of ``result`` and the Pareto front of cost against them.

    Only the intervals needed for the front are root-found: with the grid's upper bounds for the
    others, the front is recomputed until every member's margin is exact (a candidate dominated
    with its upper bound is dominated with its exact margin, which is smaller).
    """
    from scipy.optimize import brentq
    if not isinstance(result, ChainTradeoff):
        raise ValueError(f"result must be a ChainTradeoff; got {type(result).__name__}")
    check_leader(leader)
    xtol = in_range("xtol", xtol, 1e-12, 1e-2)
    grid, K = result.d_values, result.cost.size
    gidx = np.searchsorted(grid, result.d)
    runs, run_of = [], np.empty(K, dtype=int)                 # (signs, first, last grid index) of each run
    by_seq = {}
    for i in range(K):
        by_seq.setdefault(result.signs[i].tobytes(), []).append(i)
    for members in by_seq.values():
        members = sorted(members, key=lambda i: gidx[i])
        start = 0
        for j in range(1, len(members) + 1):
            if j == len(members) or gidx[members[j]] != gidx[members[j - 1]] + 1:
                for i in members[start:j]:
                    run_of[i] = len(runs)
                runs.append((result.signs[members[start]], int(gidx[members[start]]), int(gidx[members[j - 1]])))
                start = j
    lo_b = np.array([grid[a - 1] if a > 0 else grid[0] for _, a, _ in runs])
    hi_b = np.array([grid[b + 1] if b + 1 < grid.size else grid[-1] for _, _, b in runs])
    cens_run = np.array([a == 0 or b + 1 == grid.size for _, a, b in runs])
    upper = np.minimum(result.d - lo_b[run_of], hi_b[run_of] - result.d)
    ends = {}
    chi = result.chi

    def g(x, sg):
        return math.log(sequence_max_abs(leader, x, chi, sg, n_steps=n_steps))

    def refine(r):
        sg, a, b = runs[r]
        lo = grid[0] if a == 0 else brentq(g, grid[a - 1], grid[a], args=(sg,), xtol=xtol)
        hi = grid[-1] if b + 1 == grid.size else brentq(g, grid[b], grid[b + 1], args=(sg,), xtol=xtol)
        ends[r] = (lo, hi)

    while True:
        est = upper.copy()
        for r, (lo, hi) in ends.items():
            rows = run_of == r
            est[rows] = np.minimum(result.d[rows] - lo, hi - result.d[rows])
        front = pareto_front(result.cost, est)
        todo = sorted({int(run_of[i]) for i in front} - set(ends))
        if not todo:
            break
        for r in todo:
            refine(r)
    exact = np.isin(run_of, list(ends))
    margin = np.where(exact, est, np.nan)
    n_roots = sum(int(runs[r][1] > 0) + int(runs[r][2] + 1 < grid.size) for r in ends)
    for a in (margin, upper, exact, front):
        a.setflags(write=False)
    cens = cens_run[run_of]
    cens.setflags(write=False)
    return GapMargins(margin=margin, upper=upper, exact=exact, censored=cens, front=front, n_roots=n_roots)


def _encode(results: dict) -> bytes:
    buf = io.BytesIO()
    arrays = {}
    for n, r in results.items():
        for a in _ARRAYS:
            arrays[f"{n}:{a}"] = getattr(r, a)
        arrays[f"{n}:scalars"] = np.array(json.dumps({a: getattr(r, a) for a in _SCALARS}))
    np.savez(buf, **arrays)
    return buf.getvalue()


_FLOATS = ("d_values", "d", "cost", "margin", "block_max_abs", "block_cost")   # finite, float64
_SCALAR_TYPES = {"gamma": float, "chi": float, "n_flyers": int, "method": str, "n_blocks": int, "n_steps": int,
                 "rk4_error": float}


def _decode(payload: bytes, ns=None) -> dict:
    """The results of :func:`_encode` (``.npz`` read with ``allow_pickle=False``), checked: exactly the
    keys written for the chain lengths ``ns`` (when given), float64 finite and integer arrays of
    consistent shapes, signs of +-1, scalars of the written types; else ``ValueError``."""
    out = {}
    with np.load(io.BytesIO(payload), allow_pickle=False) as z:
        files = set(z.files)
        found = {int(k.split(":")[0]) for k in files if k.split(":")[0].isdigit()}
        expected = set(ns) if ns is not None else found
        want = {f"{n}:{a}" for n in expected for a in _ARRAYS + ("scalars",)}
        if not expected or files != want:
            raise ValueError(f"entry holds {sorted(files)[:6]}..., not the arrays of N = {sorted(expected)}")
        for n in sorted(expected):
            raw = z[f"{n}:scalars"]
            if raw.dtype.kind != "U" or raw.ndim != 0:
                raise ValueError("scalars are not a JSON string")
            sc = json.loads(str(raw))
            if not isinstance(sc, dict) or set(sc) != set(_SCALAR_TYPES) or not all(
                    isinstance(sc[k], t) and not isinstance(sc[k], bool) or (t is float and type(sc[k]) is int)
                    for k, t in _SCALAR_TYPES.items()):
                raise ValueError(f"malformed scalars for N = {n}")
            if sc["n_flyers"] != n or sc["method"] not in METHODS or not all(
                    np.isfinite(sc[k]) for k in ("gamma", "chi", "rk4_error")):
                raise ValueError(f"scalars for N = {n} do not match")
            arrays = {a: z[f"{n}:{a}"] for a in _ARRAYS}
            k_rows = arrays["d"].shape[0] if arrays["d"].ndim == 1 else -1
            shapes = {"d_values": (arrays["d_values"].size,), "d": (k_rows,), "signs": (k_rows, n),
                      "cost": (k_rows,), "margin": (k_rows,), "block_max_abs": (k_rows, n - 1),
                      "block_cost": (k_rows, n - 1), "n_stable": (arrays["d_values"].size,)}
            for a, arr in arrays.items():
                kind_ok = arr.dtype == np.float64 if a in _FLOATS else arr.dtype.kind in "iu"
                if arr.shape != shapes[a] or not kind_ok or (a in _FLOATS and not np.all(np.isfinite(arr))):
                    raise ValueError(f"{n}:{a} is {arr.dtype} {arr.shape}, expected {shapes[a]}")
            if not (np.all(np.abs(arrays["signs"]) == 1) and int(arrays["n_stable"].sum()) == k_rows):
                raise ValueError(f"signs or counts of N = {n} are inconsistent")
            out[n] = ChainTradeoff(**{k: t(sc[k]) for k, t in _SCALAR_TYPES.items()}, **arrays)
    return out


def _new_gaps(results: dict, n_fine: int) -> np.ndarray:
    """Gaps between each front gap of every result and its grid neighbours (not already on the grid)."""
    grid = next(iter(results.values())).d_values
    grid = np.sort(grid)
    new = []
    for g in np.unique(np.concatenate([r.d[r.front] for r in results.values()])):
        i = int(np.searchsorted(grid, g))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        new.append(np.linspace(lo, hi, 2 * n_fine + 1))
    if not new:
        return np.zeros(0)
    new = np.unique(np.concatenate(new))
    return new[~np.isin(new, grid)]


def _merge(parts) -> ChainTradeoff:
    """One ChainTradeoff from results on disjoint gap grids (same leader, chi, N, method, steps)."""
    p0 = parts[0]
    d_values = np.concatenate([p.d_values for p in parts])
    order = np.argsort(d_values, kind="stable")
    d = np.concatenate([p.d for p in parts])
    rows = np.argsort(d, kind="stable")                      # one part per gap: its order within the gap stays
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])[rows]   # noqa: E731
    return ChainTradeoff(gamma=p0.gamma, chi=p0.chi, n_flyers=p0.n_flyers, d_values=d_values[order], method=p0.method,
                         d=d[rows], signs=cat("signs"), cost=cat("cost"), margin=cat("margin"),
                         block_max_abs=cat("block_max_abs"), block_cost=cat("block_cost"),
                         n_stable=np.concatenate([p.n_stable for p in parts])[order],
                         n_blocks=int(sum(p.n_blocks for p in parts)), n_steps=p0.n_steps,
                         rk4_error=float(max(p.rk4_error for p in parts)))   # the merged front is in the parts' fronts


def _front_rk4_error(leader, chi, t_cost, n_steps, d, signs, block_max_abs, front) -> float:
    """Largest change of the front's block max|mu| when integrated with ``n_steps`` (twice the steps used)."""
    if not front.size:
        return 0.0
    n_flyers = signs.shape[1]
    gaps = np.unique(d[front])
    terms = [_GapTerms(leader, float(g), chi, n_flyers, n_steps, t_cost) for g in gaps]
    c_damp = leader.model.damping(leader.U(terms[0].tg))
    gi = np.searchsorted(gaps, d[front])
    F = np.concatenate([np.concatenate([_block_F(terms[g], signs[front[gi == g], :n - 1], signs[front[gi == g], n - 1])
                                        for g in np.unique(gi)]) for n in range(2, n_flyers + 1)])
    ref = np.concatenate([np.concatenate([block_max_abs[front[gi == g], n - 2] for g in np.unique(gi)])
                          for n in range(2, n_flyers + 1)])
    return float(np.max(np.abs(_max_abs(leader.gamma, c_damp, F, n_steps) - ref)))
