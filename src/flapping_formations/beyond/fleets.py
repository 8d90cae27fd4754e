r"""Fleets of unequal flyers: per-flyer mass (:math:`\gamma_n\propto1/\text{mass}_n`) and flapping amplitude.

Beyond the paper, whose flyers are identical.  The model is :class:`~flapping_formations.model.equations.Model`
with one :math:`\gamma` per flyer (``Model(gamma=[g1, g2, ...])``); every integrator of the package
already reads :math:`\gamma_n` from it.  This module adds what changes when the flyers differ.

Separation-preserving flapping
------------------------------
If every flyer moves exactly like the leader, :math:`U_n(t)=U_1(t)`, the gaps stay at ``d``.
Follower :math:`n` must then have :math:`\dot U_n=\dot U_1`, i.e.
:math:`\gamma_n(T(B_n)-D(U_1))=\gamma_1(T(V_1)-D(U_1))` for its relative flapping
:math:`B_n=V_n(t)-V_{n-1}(t_2)K(t-t_2)`.  Solved (``symbolic.fleets``, ``fleet_B2``), with
:math:`r_n=\gamma_1/\gamma_n`,

.. math:: B_n^2=q_n(t)=r_nV_1^2+(1-r_n)\,D(U_1)/2 ,

and :math:`V_n=B_n+V_{n-1}(t_2)K(t-t_2)`, or explicitly
:math:`V_n(t)=\sum_{j=0}^{n-1}B_{n-j}(t_{j+1})K(t-t_{j+1})` with the paper's earlier times
:math:`t_{j+1}=X_1^{-1}(X_1(t)-jd)`.  The drag law enters only when the masses differ.

Existence
    :math:`q_n\ge0` at every instant, i.e. :math:`\gamma_n\ge\gamma_1\max_t(1-T(V_1)/D(U_1))`
    (``fleet_gamma_min``).  A zero-mean flapping :math:`V_1` vanishes somewhere, where the bound
    is :math:`\gamma_1`: **no follower may be heavier than the leader**.  Between followers
    the order is free (the bound refers to the leader only).
Branch
    :math:`T` depends on :math:`B_n^2` only, so the sign of :math:`B_n` is a choice.  For a flyer as
    heavy as the leader (:math:`r_n=1`) the package takes the paper's :math:`B_n=\sigma_nV_1`.
    For a lighter one :math:`q_n\ge(1-r_n)\min D/2>0`, so the only continuous choices are
    :math:`B_n=\sigma_n\sqrt{q_n}`, a relative flapping that never reverses (one-signed):
    following the sign of :math:`V_1` instead would make :math:`V_n` jump wherever :math:`V_1=0`.
    So :math:`\sigma_n` keeps its meaning as a sign, but "in phase" and "out of phase" describe
    only the flyers of the leader's mass.
Mean thrust
    On the leader's periodic orbit :math:`\langle D(U_1)\rangle=\langle T(V_1)\rangle`, hence
    :math:`\langle T(B_n)\rangle=\langle T(V_1)\rangle` for every :math:`\gamma_n` (symbolic and
    numeric check).

Passive fleets
--------------
:func:`fleet_runs` starts a passive chain (every follower flaps :math:`a_n\cos2\pi t`) on the
lattice of equal flyers (:func:`~flapping_formations.passive_lattice`) and gives its followers
their own :math:`\gamma_n` and :math:`a_n` (:func:`~flapping_formations.beyond.passive.chain_runs`, all members
in one vectorised integration).  :func:`fleet_ensemble` does it for seeded ensembles over a
spread :math:`\sigma` (``"lognormal"``: :math:`\gamma_n=\bar\gamma e^{\sigma z_n}`, ``"uniform"``:
:math:`\bar\gamma(1+\sqrt3\sigma u_n)`, :math:`z_n` standard normal, :math:`u_n` uniform on
[-1, 1]) through :func:`flapping_formations.solvers.sweep.sweep` (members seeded by ``SeedSequence``,
cached by content) and reports the fraction of chains that stay cohesive with Wilson intervals
(:func:`~flapping_formations.numerics.stats.wilson_interval`) and the growth of the peak gap deviation down the chain.

Names
-----
``FleetFlapping``, ``fleet_flapping(leader, d, chi, n_flyers=None, signs='in-phase')``,
``gamma_bound(leader)``, ``mass_bound(leader, d, chi)`` -> ``MassBound``,
``steady_parts(flapping)`` -> ``SteadyParts``, ``draw(distribution, sigma, n, rng)``, ``fleet_runs(lattice, values, t_end, vary=...)``,
``fleet_ensemble(...)`` -> ``FleetEnsemble``, ``DISTRIBUTIONS``, ``VARY``; the intervals come from :func:`~flapping_formations.numerics.stats.wilson_interval`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..numerics.validate import duration, in_range, positive_int, real_array
from ..model.laws import check_chi
from ..model.equations import GAMMA_RANGE
from ..model.signs import parse_signs
from ..model.formation import Outcome
from ..model.leader import Leader
from ..numerics.stats import wilson_interval
from ..analysis.fleet_flapping import FleetFlapping, gamma_bound  # noqa: F401 (gamma_bound: part of this module's interface)

__all__ = [ "fleet_flapping", "MassBound", "mass_bound", "branch_means", "SteadyParts", "steady_parts",
           "zero_mean_flappings", "draw", "fleet_runs", "FleetEnsemble",
           "fleet_ensemble", "fleet_ensembles", "DISTRIBUTIONS", "VARY"]

from ..numerics.stats import DISTRIBUTIONS, draw  # noqa: E402  (random factors live below both fleets and passive)
VARY = ("gamma", "amplitude")


def fleet_flapping(leader: Leader, d, chi, n_flyers=None, signs="in-phase") -> FleetFlapping:
    r"""Separation-preserving flapping for the fleet of ``leader.model`` (one :math:`\gamma` per flyer).

    Parameters
    ----------
    leader : Leader
        Solved with ``Model(gamma=[g1, ..., gN])`` (any per-flyer or scalar :math:`\gamma`).
    d, chi : float
        Gap to keep and wake persistence, > 0.
    n_flyers : int, optional
        Default: the length of the model's per-flyer :math:`\gamma`.
    signs : {'in-phase', 'out-of-phase'} or sequence of +1/-1
        :math:`\sigma_n` (see the module docstring for its meaning when the masses differ).

    Raises
    ------
    ValueError
        When a follower is heavier than :func:`gamma_bound` allows (no real flapping).
    """
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    if n_flyers is None:
        n_flyers = leader.model.n_flyers
        if n_flyers is None:
            raise ValueError("n_flyers is required (an integer >= 1) when the model has one gamma for all flyers")
    return FleetFlapping(leader, d, chi, parse_signs(signs, n_flyers))


@dataclass(frozen=True)
class MassBound:
    r"""The existence bound of separation-preserving flapping, tested on either side of it.

    Attributes
    ----------
    gamma1 : float
        The leader's :math:`\gamma_1`.
    bound : float
        :func:`gamma_bound`: the smallest follower :math:`\gamma_n` that has a real flapping.
    refused : bool
        Whether a follower with :math:`\gamma_n=\gamma_1(1-\text{rel})` (slightly heavier than the
        leader) is refused by :func:`~flapping_formations.separation_flapping`.
    q_min : float
        :math:`\min_tB_n^2` of a follower with :math:`\gamma_n=\gamma_1(1+\text{rel})` (slightly lighter).
    rel : float
    """

    gamma1: float
    bound: float
    refused: bool
    q_min: float
    rel: float


def mass_bound(leader: Leader, d, chi, *, rel: float = 1e-9) -> MassBound:
    r"""The bound :math:`\gamma_n\ge` :func:`gamma_bound` of ``leader`` (one :math:`\gamma` for all flyers) and
    two-flyer fleets just across it: a follower heavier than the leader by the factor ``1 - rel`` (refused
    or not) and one lighter by ``1 + rel`` (its smallest :math:`B_n^2`), both keeping the gap ``d``."""
    from ..analysis.separation import separation_flapping
    from ..analysis.solo import solve_leader
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    if not isinstance(leader.model.gamma, float):
        raise ValueError(f"leader must have one gamma for all flyers; got the per-flyer gamma {leader.model.gamma!r}")
    rel = in_range("rel", rel, 1e-15, 0.5)
    g1 = leader.model.gamma
    try:
        separation_flapping(solve_leader([g1, g1 * (1 - rel)]), d, chi, 2)
        refused = False
    except ValueError:
        refused = True
    light = separation_flapping(solve_leader([g1, g1 * (1 + rel)]), d, chi, 2)
    return MassBound(gamma1=g1, bound=float(gamma_bound(leader)), refused=refused, q_min=float(light.q_min[1]), rel=rel)


def branch_means(leader: Leader, d, chi, n_flyers=None, *, n_samples: int = 4096) -> tuple:
    r"""Period means :math:`\langle V_n\rangle` of every continuous separation-preserving flapping of the fleet.

    For a follower lighter than the leader the relative flapping :math:`B_n=\sigma_n\sqrt{q_n}` is
    one-signed, and the continuous solutions are exactly the :math:`2^{N-1}` choices of the
    followers' signs :math:`\sigma_2..\sigma_N` (a flyer of the leader's mass has :math:`B_n=\sigma_nV_1`).

    Returns
    -------
    signs : ndarray of int, shape (M, N), one row for each of the M sign choices
    means : ndarray, shape (M, N)
        :math:`\langle V_n\rangle` of each branch (the leader's is 0).
    """
    import itertools
    if n_flyers is None:
        n_flyers = leader.model.n_flyers
    N = positive_int("n_flyers", n_flyers, minimum=2, maximum=12)
    n_samples = positive_int("n_samples", n_samples, minimum=64)
    t = np.arange(n_samples) / n_samples
    signs = np.array([(1,) + s for s in itertools.product((1, -1), repeat=N - 1)], dtype=int)
    means = np.array([fleet_flapping(leader, d, chi, N, signs=sg).V(t).mean(axis=-1) for sg in signs])
    for a in (signs, means):
        a.setflags(write=False)
    return signs, means


@dataclass(frozen=True)
class SteadyParts:
    r"""The steady part of a fleet's separation-preserving flapping, over every continuous sign branch.

    Attributes
    ----------
    signs, means : ndarray, shape (M, N)
        :func:`branch_means`: the :math:`2^{N-1}` sign branches and the period mean :math:`\langle V_n\rangle` of each.
    lighter : ndarray of int
        The flyers (0-based) lighter than the leader, whose relative flapping is one-signed.
    mean, share : ndarray, shape (N,)
        For the flapping's own branch: :math:`\langle V_n\rangle` and the share
        :math:`\langle V_n\rangle^2/\langle V_n^2\rangle` of :math:`\lVert V_n\rVert_2^2` that is steady.
    """

    signs: np.ndarray
    means: np.ndarray
    lighter: np.ndarray
    mean: np.ndarray
    share: np.ndarray

    @property
    def floor(self) -> float:
        r"""The smallest :math:`|\langle V_n\rangle|` of a lighter follower over every branch (NaN if none is lighter)."""
        return float(np.min(np.abs(self.means[:, self.lighter]))) if self.lighter.size else float("nan")


def steady_parts(flapping: FleetFlapping, *, n_samples: int = 4096) -> SteadyParts:
    r"""The period means of ``flapping`` and of every other sign branch of its fleet (:func:`branch_means`)."""
    if not isinstance(flapping, FleetFlapping):
        raise ValueError(f"flapping must be a FleetFlapping from fleet_flapping(); got {type(flapping).__name__}")
    n_samples = positive_int("n_samples", n_samples, minimum=64)
    signs, means = branch_means(flapping.leader, flapping.d, flapping.chi, flapping.n_flyers, n_samples=n_samples)
    V = flapping.V(np.arange(n_samples) / n_samples)
    mean = V.mean(axis=1)
    arrays = dict(lighter=np.flatnonzero(flapping.one_signed), mean=mean, share=mean**2 / np.mean(V**2, axis=1))
    for a in arrays.values():
        a.setflags(write=False)
    return SteadyParts(signs=signs, means=means, **arrays)


def zero_mean_flappings(flapping: FleetFlapping, *, n_samples: int = 4096) -> list:
    r"""The zero-mean flapping closest to ``flapping`` in :math:`L^2`: :math:`V_n-\langle V_n\rangle` per follower.

    One :class:`~flapping_formations.Flapping` per follower (n = 2..N), for
    ``simulate(leader, flappings, ...)``; it keeps the oscillating part of the separation-preserving
    flapping and drops its steady part, so the gaps are no longer kept.
    """
    from ..model.flapping import Flapping
    if not isinstance(flapping, FleetFlapping):
        raise ValueError(f"flapping must be a FleetFlapping from fleet_flapping(); got {type(flapping).__name__}")
    n_samples = positive_int("n_samples", n_samples, minimum=64)
    mean = flapping.V(np.arange(n_samples) / n_samples).mean(axis=-1)

    def make(n):
        def f(t):
            return flapping.V(np.asarray(t, dtype=float))[n] - mean[n]

        def df(t):
            return flapping.derivative(np.asarray(t, dtype=float))[n]
        return Flapping(func=f, dfunc=df, label=f"zero-mean part of V_{n + 1}", normalize=False)
    return [make(n) for n in range(1, flapping.n_flyers)]


# -- passive fleets ------------------------------------------------------------------------------
def fleet_runs(lattice, values, t_end, *, vary: str = "gamma", steps: int | None = None):
    r"""Passive chains started on ``lattice`` whose followers have factors ``values`` (shape (B, N-1)).

    ``vary='gamma'``: :math:`\gamma_n=\gamma_n^{\rm lat}\cdot` value; ``'amplitude'``: :math:`V_n=`
    value :math:`\cdot\cos2\pi t`.  All B chains are integrated together
    (:func:`~flapping_formations.beyond.passive.chain_runs`, lattice history, no other perturbation).
    Returns the list of :class:`~flapping_formations.beyond.passive.ChainRun`.
    """
    from .passive import Lattice, chain_runs
    if not isinstance(lattice, Lattice):
        raise ValueError(f"lattice must be a Lattice from passive_lattice(); got {type(lattice).__name__}")
    if vary not in VARY:
        raise ValueError(f"vary must be one of {VARY}; got {vary!r}")
    v = real_array("values", values, lo=0.0, hi=1e3, lo_open=True)
    N = lattice.n_flyers
    if v.ndim != 2 or v.shape[1] != N - 1 or v.shape[0] < 1:
        raise ValueError(f"values must have shape (n_chains, n_flyers - 1 = {N - 1}); got shape {v.shape}")
    gam, amp = _chain_factors(lattice, v, [vary] * v.shape[0])
    return chain_runs([(lattice, 0.0)] * v.shape[0], t_end, gammas=gam, amplitudes=amp)


def _chain_factors(lattice, values, varies):
    """Followers' (gamma_n, a_n) of each chain: ``vary`` 'gamma' scales the lattice's gamma_n (a_n = 1),
    'amplitude' sets a_n (the lattice's gamma_n)."""
    g_lat = np.asarray(lattice.gammas[1:], dtype=float)
    gam, amp = [], []
    for v, vary in zip(values, varies):
        gam.append(v * g_lat if vary == "gamma" else g_lat)
        amp.append(np.ones(g_lat.size) if vary == "gamma" else v)
    return gam, amp


@lru_cache(maxsize=8)
def _lattice(gamma_mean, chi, n_flyers, steps):
    from .passive import passive_lattice
    from ..analysis.solo import solve_leader
    return passive_lattice(solve_leader(gamma_mean), chi, n_flyers, steps_per_period=steps)


def _ensembles_chunk(case, seed, *, cases, gamma_mean, chi, n_flyers, t_end, steps, distribution, epsilon=0.0):
    r"""Point function of :func:`fleet_ensembles`: members of several ``(vary, sigma)`` cases in one stacked run.

    Member i of case ``cases[case[i]]`` draws its factors with :func:`draw` from its own seed; every
    chain starts on the same lattice, and the rows of the stacked integration do not interact, so
    each chain's result is the one it has integrated alone (bit for bit).  Chains with equal
    followers' :math:`\gamma_n`, amplitudes and initial perturbation are integrated once.  With
    ``epsilon`` > 0 member i's second gap starts :math:`\epsilon z_i` off the lattice, :math:`z_i`
    standard normal from its own seed (stream 1, so the factors drawn are those without it) and the
    same at every spread: the :math:`\sigma=0` control receives the same perturbations.
    """
    from .passive import chain_runs
    L = _lattice(gamma_mean, chi, n_flyers, steps)
    case = np.atleast_1d(case).astype(int)
    seed = np.atleast_1d(seed)
    vals = np.array([draw(distribution, float(cases[c][1]), n_flyers - 1, np.random.default_rng(int(sd)))
                     for c, sd in zip(case, seed)])
    gam, amp = _chain_factors(L, vals, [cases[c][0] for c in case])
    cap = 0.5 * float(np.min(L.mean_gap[1:]))
    eps = np.array([float(np.clip(epsilon * np.random.default_rng([int(sd), 1]).standard_normal(), -cap, cap))
                    if epsilon > 0 else 0.0 for sd in seed])
    key = np.concatenate([np.array(gam), np.array(amp), eps[:, None]], axis=1)
    uniq, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.sort(first)                           # the distinct chains, in order of first appearance
    where = {int(i): q for q, i in enumerate(order)}
    runs = chain_runs([(L, float(eps[i])) for i in order], t_end, gammas=[gam[i] for i in order],
                      amplitudes=[amp[i] for i in order])
    pick = [runs[where[int(first[u])]] for u in np.ravel(inverse)]
    return {"values": vals,
            "cohesive": np.array([r.event is None for r in pick]),
            "event_flyer": np.array([0 if r.event is None else r.event[1] for r in pick]),
            "collision": np.array([r.event is not None and r.event[2] is Outcome.COLLISION for r in pick]),
            "event_time": np.array([np.nan if r.event is None else r.event[0] for r in pick]),
            "peak": np.array([r.peak for r in pick])}


@dataclass(frozen=True, repr=False)
class FleetEnsemble:
    r"""Seeded ensembles of passive fleets over a spread :math:`\sigma` (immutable).

    Attributes
    ----------
    sigma : ndarray, shape (S,)
    values : ndarray, shape (S, B, N-1)
        Drawn factors of the followers' :math:`\gamma_n` (or amplitudes).
    cohesive : ndarray of bool, shape (S, B)
        No gap closed or doubled within ``t_end``.
    collision : ndarray of bool, shape (S, B)
        The first failure was a collision (else a break-up, where not cohesive).
    event_flyer : ndarray of int, shape (S, B)
        Follower whose gap failed first (0 if cohesive).
    peak : ndarray, shape (S, B, N-1)
        :math:`\max_t|d_n-d_n^{\rm lat}|`, n = 2..N (NaN behind a failed flyer).
    fraction, low, high : ndarray, shape (S,)
        Cohesive fraction and its 95 % Wilson interval.
    growth, growth_low, growth_high : ndarray, shape (S,)
        Peak-deviation growth factor per flyer, :math:`e^{s}` with :math:`s` the mean over
        cohesive members of the least-squares slope of :math:`\ln` peak against n, and its
        95 % interval (:math:`\pm1.96` standard errors; NaN with fewer than 3 cohesive members
        or when the deviations are at round-off).
    parameters : dict
    """

    sigma: np.ndarray
    values: np.ndarray
    cohesive: np.ndarray
    collision: np.ndarray
    event_flyer: np.ndarray
    peak: np.ndarray
    fraction: np.ndarray
    low: np.ndarray
    high: np.ndarray
    growth: np.ndarray
    growth_low: np.ndarray
    growth_high: np.ndarray
    parameters: dict

    def __repr__(self):
        return (f"FleetEnsemble(sigma={self.sigma.tolist()}, members={self.cohesive.shape[1]}, "
                f"cohesive={np.round(self.fraction, 3).tolist()})")

    @property
    def n_members(self) -> int:
        return int(self.cohesive.shape[1])

    @property
    def estimated(self) -> list:
        """The indices of the spreads whose growth per flyer was estimated (finite)."""
        return [i for i in range(self.sigma.size) if np.isfinite(self.growth[i])]

    def distinct(self, i: int) -> int:
        """How many of the members at spread ``i`` differ (by their peak deviations, to 14 decimals)."""
        return int(np.unique(np.round(np.nan_to_num(self.peak[i]), 14), axis=0).shape[0])


def _growth(peak, cohesive):
    S, B, M = peak.shape
    n = np.arange(2, M + 2)
    g, lo, hi = (np.full(S, np.nan) for _ in range(3))
    for i in range(S):
        P = peak[i][cohesive[i]]
        if P.shape[0] < 3 or np.median(P) < 1e-11:
            continue
        slopes = np.polyfit(n, np.log(P).T, 1)[0]
        m, se = float(np.mean(slopes)), float(np.std(slopes, ddof=1) / np.sqrt(slopes.size))
        g[i], lo[i], hi[i] = np.exp(m), np.exp(m - 1.96 * se), np.exp(m + 1.96 * se)
    return g, lo, hi


def fleet_ensemble(sigmas, n_members: int, seed: int, *, gamma_mean: float = 1.315, chi: float = 1.0,
                   n_flyers: int = 10, t_end: float = 40.0, steps: int = 100, distribution: str = "lognormal",
                   vary: str = "gamma", epsilon: float = 0.0, cache_dir=None) -> FleetEnsemble:
    r"""Ensembles of passive fleets: for each spread :math:`\sigma`, ``n_members`` seeded chains.

    Parameters
    ----------
    sigmas : sequence of float
        Spreads :math:`\sigma\ge0` of the followers' factors (see :func:`draw`).
    n_members : int
        Chains per spread (member m has the same random numbers at every :math:`\sigma`:
        common random numbers, so the curves are smooth in :math:`\sigma`).
    seed : int
        Root seed (``numpy.random.SeedSequence``); the same seed gives the same numbers.
    gamma_mean, chi : float
        :math:`\bar\gamma` of the leader and of the lattice the chains start on, and :math:`\chi`.
    n_flyers : int
        N >= 3, leader included.
    t_end : float
        Horizon (periods) over which a chain must stay cohesive.
    steps : int
        RK4 steps per period (runs and lattice).
    distribution : str
        ``'lognormal'`` or ``'uniform'``.
    vary : str
        ``'gamma'`` or ``'amplitude'``: spread the followers' :math:`\gamma_n` or their flapping
        amplitudes :math:`a_n`.
    epsilon : float
        RMS of a seeded initial displacement of the second gap from the lattice, the same for a
        member at every spread (so the :math:`\sigma=0` control is perturbed too and its cohesive
        fraction is a statistical estimate); in [0, 0.1].
    cache_dir : path, optional
        Passed to :func:`~flapping_formations.solvers.sweep.sweep` (default: ``<cache>/sweeps`` when the
        package's disk cache is on, else no cache).
    """
    return fleet_ensembles([(sigmas, vary)], n_members, seed, gamma_mean=gamma_mean, chi=chi, n_flyers=n_flyers,
                           t_end=t_end, steps=steps, distribution=distribution, epsilon=epsilon,
                           cache_dir=cache_dir)[0]


def fleet_ensembles(specs, n_members: int, seed: int, *, gamma_mean: float = 1.315, chi: float = 1.0,
                    n_flyers: int = 10, t_end: float = 40.0, steps: int = 100, distribution: str = "lognormal",
                    epsilon: float = 0.0, cache_dir=None) -> list:
    r"""Several :func:`fleet_ensemble` in one stacked integration: ``specs`` is a sequence of ``(sigmas, vary)``.

    Returns one :class:`FleetEnsemble` per spec, each equal to what :func:`fleet_ensemble` gives for
    it (the members' chains do not interact in the stacked run; identical chains, e.g. every member
    at :math:`\sigma=0`, are integrated once).  The other arguments are those of :func:`fleet_ensemble`.
    """
    from ..numerics import cache as _cache
    from ..solvers.sweep import sweep
    specs = list(specs)
    if not specs:
        raise ValueError("specs must hold at least one (sigmas, vary) pair; got none")
    cases = []
    for sigmas, vary in specs:
        sig = np.atleast_1d(np.asarray(sigmas, dtype=float))
        if sig.ndim != 1 or sig.size == 0:
            raise ValueError(f"sigmas must be a non-empty 1-D sequence; got {sigmas!r}")
        for x in sig:
            in_range("sigmas[i]", x, 0.0, 2.0)
        if vary not in VARY:
            raise ValueError(f"vary must be one of {VARY}; got {vary!r}")
        cases.append((sig, vary))
    B = positive_int("n_members", n_members)
    N = positive_int("n_flyers", n_flyers, minimum=3)
    if distribution not in DISTRIBUTIONS:
        raise ValueError(f"distribution must be one of {DISTRIBUTIONS}; got {distribution!r}")
    fixed = {"gamma_mean": in_range("gamma_mean", gamma_mean, *GAMMA_RANGE), "chi": check_chi("chi", chi),
             "n_flyers": N, "t_end": duration("t_end", t_end), "steps": positive_int("steps", steps, minimum=40),
             "distribution": distribution}
    epsilon = in_range("epsilon", epsilon, 0.0, 0.1)
    flat = [[vary, float(x)] for sig, vary in cases for x in sig]
    if cache_dir is None and _cache.folder() is not None:
        cache_dir = _cache.folder() / "sweeps"
    # one chunk: every spread's chains in one stacked RK4 (the per-step cost of the integrator is
    # mostly per call, so 5 x 48 chains together cost far less than 5 calls of 48)
    res = sweep(_ensembles_chunk, {"case": list(range(len(flat)))}, ensemble=B, seed=int(seed),
                fixed=dict(fixed, cases=flat, **({"epsilon": epsilon} if epsilon > 0 else {})), batched=True, chunk_size=B * len(flat), workers=1,
                cache_dir=cache_dir, label="fleet ensembles (" + ", ".join(v for _, v in cases) + ")")
    out, start = [], 0
    for sig, vary in cases:
        part = slice(start, start + sig.size)
        start += sig.size
        coh = np.asarray(res["cohesive"], dtype=bool)[part]
        k = coh.sum(axis=1)
        ci = wilson_interval(k, B)
        peak = np.asarray(res["peak"], dtype=float)[part]
        g, glo, ghi = _growth(peak, coh)
        arrays = dict(sigma=sig, values=np.asarray(res["values"])[part], cohesive=coh,
                      collision=np.asarray(res["collision"], dtype=bool)[part],
                      event_flyer=np.asarray(res["event_flyer"], dtype=int)[part],
                      peak=peak, fraction=k / B, low=ci.low, high=ci.high, growth=g, growth_low=glo, growth_high=ghi)
        for arr in arrays.values():
            arr.setflags(write=False)
        out.append(FleetEnsemble(**arrays, parameters=dict(fixed, vary=vary, seed=int(seed), n_members=B,
                                                           epsilon=epsilon)))
    return out
