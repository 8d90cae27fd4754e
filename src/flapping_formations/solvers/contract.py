r"""The solver contract: a :class:`Problem` (what is run) given to a formulation, which returns a
:class:`RawRun` (dense positions, speeds and earlier times, and the event that ended it).

Formulations register as engines (:func:`register_engine`): a name, ``run(problem) -> RawRun`` and
the formations they can run; ``simulate`` looks them up by name (:func:`engine`), so a new
formulation of the same model is one registered function.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable
import numpy as np

from ..model.formation import Formation, as_formation

__all__ = ["Problem", "RawRun", "Engine", "ENGINES", "register_engine", "engine"]


@dataclass(frozen=True, repr=False)
class Problem:
    r"""A formation run as prepared by ``simulate`` (immutable).

    Attributes
    ----------
    leader : Leader
        Supplies the model and, for :math:`t\le0`, every flyer's history.
    leader_table : object
        The leader's tabulated :math:`X_1, U_1` with a scalar inverse (``X``, ``U``, ``U_vec``, ``X_inv``).
    flapping : object
        The prescribed flapping (``scalar(n)``, ``vector(ns)``: flyer numbers 1-based).
    formation : Formation
    n_flyers : int
    gammas : ndarray, shape (N,)
    kernel : WakeKernel
    offsets : ndarray, shape (N,)
        :math:`D_n`: flyer n starts at :math:`X_n(0)=-D_n` (:math:`D_1=0`).
    gaps : ndarray, shape (n_gaps,)
        Initial gaps (the ring's closing gap last).
    circumference : float or None
        :math:`C` of a ring.
    U0 : ndarray, shape (n_followers,)
        Initial speeds of the flyers that read a wake.
    t_end, rtol, atol : float
    d_break : float or None
        Break-up gap (``Outcome.BREAK_UP`` when a gap reaches it).
    """

    leader: object
    leader_table: object
    flapping: object
    formation: Formation
    n_flyers: int
    gammas: np.ndarray
    kernel: object
    offsets: np.ndarray
    gaps: np.ndarray
    circumference: float | None
    U0: np.ndarray
    t_end: float
    rtol: float
    atol: float
    d_break: float | None

    def __repr__(self):
        return (f"Problem({self.formation!r}, n_flyers={self.n_flyers}, t_end={self.t_end:g}, "
                f"model={self.leader.model!r}, kernel={self.kernel!r})")

    @property
    def model(self):
        return self.leader.model

    @property
    def gap_ahead(self) -> np.ndarray:
        """Initial gap in front of each follower, shape (n_followers,)."""
        fol = self.formation.followers(self.n_flyers)
        return self.gaps[(fol - 1) % self.gaps.size]

    @property
    def shift(self) -> np.ndarray:
        r"""Position added to the upstream flyer's :math:`X` for each follower (:math:`C` for a ring's flyer 1, else 0)."""
        fol = self.formation.followers(self.n_flyers)
        return np.where(fol == 0, self.circumference or 0.0, 0.0)


@dataclass(frozen=True, repr=False)
class RawRun:
    r"""What a formulation returns (immutable).

    ``X(t)``, ``U(t)`` have shape (N, len t) and ``T(t)`` (the earlier times of the followers)
    (n_followers, len t), for :math:`0\le t\le` ``t_end``; ``event`` is ``(time, Outcome, (m, n))``
    for the first collision/separation between flyers m (ahead) and n (1-based), or None.
    """

    t_end: float
    event: tuple | None
    nfev: int
    n_steps: int
    breaks: tuple
    X: Callable
    U: Callable
    T: Callable

    def __repr__(self):
        return f"RawRun(t_end={self.t_end:g}, event={self.event!r}, nfev={self.nfev})"

    @classmethod
    def from_line(cls, leader, offsets, tracks, **fields):
        r"""The run of an open line whose followers were integrated one after another.

        ``tracks[k]`` is follower k + 2's dense motion (``value(t, comp)`` with component 0 the
        position and 1 the speed, ``invert(x, 0, 1)`` the time of a position); ``offsets`` are the
        :math:`D_n` of :class:`Problem`.  The earlier times are inverted positions: the leader's
        for flyer 2, and for flyer n >= 3 flyer n - 1's history (:math:`X_1(s)-D_{n-1}`, s < 0)
        or its track.  ``fields`` are the other attributes (t_end, event, nfev, n_steps, breaks).
        """
        N = len(tracks) + 1

        def X(t):
            return np.stack([leader.X(t)] + [tr.value(t, np.zeros(t.shape, dtype=int)) for tr in tracks])

        def U(t):
            return np.stack([leader.U(t)] + [tr.value(t, np.ones(t.shape, dtype=int)) for tr in tracks])

        def T(t):
            Xs = X(t)
            out = np.empty((N - 1, t.size))
            out[0] = leader.X_inv(Xs[1])
            for n in range(3, N + 1):
                x = Xs[n - 1]
                past = x <= -offsets[n - 2]
                out[n - 2, past] = leader.X_inv(x[past] + offsets[n - 2])
                out[n - 2, ~past] = tracks[n - 3].invert(x[~past], 0, 1)
            return out
        return cls(X=X, U=U, T=T, **fields)


# -- the engines ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Engine:
    r"""A registered way of running a :class:`Problem` (immutable).

    Attributes
    ----------
    name : str
        What ``simulate(..., formulation=name)`` calls it.
    run : callable
        ``run(problem) -> RawRun``.
    formations : frozenset of str
        The formations it can run (``"line"``, ``"ring"``).
    whole_formation : bool
        True when one right-hand-side evaluation advances every flyer (the work measure counts
        N flyer evaluations per call), False when the flyers are integrated one after another.
    description : str
    """

    name: str
    run: Callable
    formations: frozenset
    whole_formation: bool
    description: str


ENGINES: dict = {}


def register_engine(name: str, run: Callable, *, formations=("line",), whole_formation: bool = False,
                    description: str = "") -> Engine:
    """Register ``run(problem) -> RawRun`` under ``name`` (a new formulation of the same model)."""
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"an engine's name must be an identifier; got {name!r}")
    if name in ENGINES:
        raise ValueError(f"an engine named {name!r} is already registered ({ENGINES[name].description})")
    kinds = frozenset(formations)
    if not kinds or not kinds <= {"line", "ring"}:
        raise ValueError(f"formations must be a non-empty subset of ('line', 'ring'); got {formations!r}")
    ENGINES[name] = Engine(name, run, kinds, bool(whole_formation), description)
    return ENGINES[name]


def engine(name: str, formation: Formation) -> Engine:
    """The engine registered as ``name`` for ``formation``; a clear error for any other name or formation."""
    if not isinstance(name, str) or name not in ENGINES:
        raise ValueError(f"formulation must be one of {tuple(ENGINES)}; got {name!r}")
    formation = as_formation(formation)
    eng = ENGINES[name]
    if formation.kind not in eng.formations:
        able = tuple(n for n, e in ENGINES.items() if formation.kind in e.formations)
        raise ValueError(f"formulation must be one of {able} for a {formation.kind}: the {name} formulation runs "
                         f"{' and '.join(sorted(eng.formations))} formations only"
                         + (" (every flyer of a ring reads the wake of the one ahead, so no flyer can be "
                            "integrated before the others)" if formation.closed else ""))
    return eng
