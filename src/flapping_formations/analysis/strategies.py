r"""Flapping strategies: Goldilocks zones (stable and cheaper than solo flight) and sign selection.

A strategy is a sign sequence :math:`\sigma_n` of the separation-preserving flapping
(:mod:`flapping_formations.model.signs`).  Its cost is the first-harmonic amplitude (or the RMS) of
:math:`V_n`; its stability comes from the Floquet blocks (:mod:`flapping_formations.analysis.floquet`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics.validate import positive_int
from ..solvers.fixed_step import default_steps
from .floquet import FloquetMap, block_sweep, check_leader, floquet_map, last_block_max_abs
from ..numerics.neutral import below_one
from .separation import intervals_where, limit_fourier_sweep, separation_flapping
from ..model.signs import STRATEGIES, sign_string
from ..model.leader import Leader
from ..model.laws import check_chi, check_gap, check_gaps

__all__ = ["Goldilocks", "goldilocks_zones", "GoldilocksMap", "goldilocks_map", "SignSelection", "select_signs"]


def _crossing_zones(d, excess) -> list[tuple[float, float]]:
    """Intervals where every criterion in ``excess`` (arrays over ``d``) is negative, each end at
    the crossing of the criterion that turns positive there, located by linear interpolation
    between the two samples that bracket it (the grid's ends stay ends).  A zone caught by a
    single sample gets its true, positive width instead of (d_i, d_i)."""
    g = np.vstack(excess)
    inside = np.all(g < 0, axis=0)
    out = []
    for a, b in intervals_where(np.arange(d.size, dtype=float), inside, endpoints="samples"):
        a, b = int(a), int(b)

        def cross(i, j):   # i outside, j inside: where the blocking criteria reach zero between d_i and d_j
            xs = [d[i] + (d[j] - d[i]) * g[k, i] / (g[k, i] - g[k, j]) for k in range(g.shape[0]) if g[k, i] >= 0]
            return max(xs) if j > i else min(xs)

        lo = float(d[0]) if a == 0 else float(cross(a - 1, a))
        hi = float(d[-1]) if b == d.size - 1 else float(cross(b + 1, b))
        out.append((lo, hi))
    return out


def _d_array(values, *, increasing: bool = False):
    """Gaps in GAP_RANGE (strictly increasing with ``increasing``: the zones are intervals between samples)."""
    return check_gaps("d_values", values, increasing=increasing)


@dataclass(frozen=True, repr=False)
class Goldilocks:
    r"""Gaps where a strategy is both linearly stable and cheaper than solo flight (amplitude < 1).

    Attributes
    ----------
    gamma, chi : float
    n : int or None
        2: the follower of a pair; None: the limit :math:`n\to\infty`.
    d : ndarray, shape (n_d,)
        The gaps, strictly increasing (``goldilocks_zones`` refuses others).
    amplitude : dict
        ``{'in-phase': ..., 'out-of-phase': ...}``, first-harmonic amplitude :math:`2|\hat V^1|` of
        :math:`V_n` (or of the limit), shape (n_d,).
    max_abs : dict
        Largest Floquet multiplier modulus of the block, shape (n_d,).
    zones : dict
        Lists of (d_start, d_end) intervals; each end where the criterion that ends the zone
        (:math:`\max|\mu|=1` or amplitude 1) crosses, by linear interpolation between the
        bracketing grid samples (the grid's first and last gap stay ends).
    """

    gamma: float
    chi: float
    n: object
    d: np.ndarray
    amplitude: dict
    max_abs: dict
    zones: dict

    def __repr__(self):
        z = "; ".join(f"{k}: {len(v)} zone(s)" for k, v in self.zones.items())
        return f"Goldilocks(gamma={self.gamma:g}, chi={self.chi:g}, n={self.n}, {z})"


def goldilocks_zones(leader: Leader, d_values, chi, n=2, *, n_block: int = 20, n_steps: int | None = None
                     ) -> Goldilocks:
    r"""Goldilocks zones of the in-phase and out-of-phase strategies.

    ``n = 2`` uses :math:`J_2,Q_2` (the follower of a pair, block with upstream :math:`V_1`);
    ``n = None`` uses the limits :math:`J_\infty,Q_\infty` with the block of flyer ``n_block``
    (whose upstream neighbour's flapping has converged to the limit) for the stability.
    """
    check_leader(leader)
    chi = check_chi("chi", chi)
    d = _d_array(d_values, increasing=True)
    if n is not None and n != 2:
        raise ValueError(f"n must be 2 (a pair) or None (the limit n -> infinity); got {n!r}")
    n_block = positive_int("n_block", n_block, minimum=2)
    amp, mx, zones = {}, {}, {}
    for signs in STRATEGIES:
        amp[signs] = limit_fourier_sweep(leader, d, chi, signs, k_max=1, n=n).amplitude
        mx[signs] = block_sweep(leader, d, chi, 2 if n == 2 else n_block, signs, n_steps=n_steps).max_abs
        zones[signs] = _crossing_zones(d, [mx[signs] - 1.0, amp[signs] - 1.0])
    return Goldilocks(gamma=leader.gamma, chi=chi, n=n, d=d, amplitude=amp, max_abs=mx, zones=zones)


@dataclass(frozen=True, repr=False)
class GoldilocksMap:
    r"""Goldilocks regions of the follower of a pair on a :math:`(d,\chi)` grid.

    Attributes
    ----------
    d : ndarray, shape (n_d,)
    chi : ndarray, shape (n_chi,)
    mask : dict
        ``{'in-phase': mask, 'out-of-phase': mask}``, shape (n_d, n_chi): true where the two-flyer
        block is Floquet-stable and the first-harmonic amplitude of :math:`V_2` is below 1.
    """

    d: np.ndarray
    chi: np.ndarray
    mask: dict

    def __getitem__(self, signs):
        return self.mask[signs]

    def __repr__(self):
        f = ", ".join(f"{k}: {float(np.mean(v)):.3f}" for k, v in self.mask.items())
        return f"GoldilocksMap({self.d.size} d x {self.chi.size} chi, fraction {f})"


def goldilocks_map(leader: Leader, d_values, chi_values, *, n_steps: int | None = None,
                   floquet: FloquetMap | None = None) -> GoldilocksMap:
    r"""Goldilocks regions of the follower of a pair on a :math:`(d,\chi)` grid (see :class:`GoldilocksMap`).

    ``floquet``: the :func:`~flapping_formations.floquet_map` of this leader on the same ``d_values``
    and ``chi_values`` (signs +1 and -1), if already computed; it is then used instead of computing it
    again (``n_steps`` is then ignored).
    """
    check_leader(leader)
    d = _d_array(d_values)
    if floquet is None:
        fm = floquet_map(leader, d, chi_values, n_steps=n_steps)
    else:
        fm = floquet
        chi_in = np.atleast_1d(np.asarray(chi_values, dtype=float))
        if not (isinstance(fm, FloquetMap) and np.array_equal(fm.d, d) and np.array_equal(fm.chi, chi_in)
                and set(fm.sigma.tolist()) >= {1, -1}):
            raise ValueError("floquet must be the floquet_map of this leader on the same d_values and chi_values "
                             "with both signs; got " + repr(fm))
    chi = fm.chi
    out = {}
    for signs in STRATEGIES:
        amp = np.stack([limit_fourier_sweep(leader, d, c, signs, k_max=1, n=2).amplitude for c in chi], axis=1)
        out[signs] = below_one(fm.of(1 if signs == "in-phase" else -1)) & below_one(amp)
    return GoldilocksMap(d=d, chi=chi, mask=out)


@dataclass(frozen=True, repr=False)
class SignSelection:
    r"""A chain built flyer by flyer by :func:`select_signs`.

    Attributes
    ----------
    d, chi : float
    signs : ndarray of int, shape (n_flyers,)
    max_abs : ndarray, shape (n_flyers - 1,)
        Largest multiplier modulus of each follower's block with the chosen signs.
    rms : ndarray, shape (n_flyers,)
        :math:`\|V_n\|_2` with the chosen signs (the leader's is :math:`1/\sqrt2`).
    all_stable : bool
        False if some follower had no stable sign (it then took the less unstable one).
    """

    d: float
    chi: float
    signs: np.ndarray
    max_abs: np.ndarray
    rms: np.ndarray
    all_stable: bool

    def __repr__(self):
        return f"SignSelection(d={self.d:g}, chi={self.chi:g}, signs={sign_string(self.signs)!r}, all_stable={self.all_stable})"


def select_signs(leader: Leader, d, chi, n_flyers, *, n_steps: int | None = None) -> SignSelection:
    r"""Choose :math:`\sigma_2,\dots,\sigma_N` one follower at a time: stable first, then cheaper.

    Follower n tries both signs given the signs already chosen upstream; it keeps a sign whose
    block is Floquet-stable and, if both are, the one with the smaller RMS flapping velocity
    :math:`\|V_n\|_2`.  If neither is stable it takes the one with the smaller :math:`\max|\mu|`
    and ``all_stable`` is False.
    """
    check_leader(leader)
    n_flyers = positive_int("n_flyers", n_flyers, minimum=2, maximum=1000)   # one Floquet block per follower and sign
    d, chi = check_gap("d", d), check_chi("chi", chi)
    m = default_steps(leader.gamma) if n_steps is None else positive_int("n_steps", n_steps, minimum=8)
    sig = [1]
    mx = []
    ok = True
    for _ in range(1, n_flyers):
        cand = []
        for s in (1, -1):
            trial = np.array(sig + [s])
            mu = last_block_max_abs(leader, d, chi, trial, m)
            rms = float(separation_flapping(leader, d, chi, len(trial), trial).rms()[-1])
            stable = below_one(mu)
            cand.append((not stable, rms if stable else mu, s, mu))
        best = min(cand)
        ok &= not best[0]
        sig.append(best[2])
        mx.append(best[3])
    sig = np.array(sig, dtype=int)
    rms = separation_flapping(leader, d, chi, n_flyers, sig).rms()
    mx = np.array(mx)
    for a in (sig, rms, mx):
        a.setflags(write=False)
    return SignSelection(d=d, chi=chi, signs=sig, max_abs=mx, rms=rms, all_stable=bool(ok))
