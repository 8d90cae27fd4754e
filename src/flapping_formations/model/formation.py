r"""Geometry as data: who reads whose wake, and the typed problem/run exchanged by the formulations.

Two formations of the same :class:`~flapping_formations.model.equations.Model`:

``LINE``
    An open line led by a flyer on its periodic orbit (the paper): flyer :math:`n\ge2` reads
    the wake of flyer :math:`n-1`; the leader reads none.  Gaps :math:`d_n=X_{n-1}-X_n`,
    n = 2..N (N - 1 of them).
``RING``
    A closed ring of N flyers on a circuit of circumference :math:`C`: every flyer reads the
    wake of the one ahead, flyer 1 that of flyer N one lap ahead, i.e. where
    :math:`X_N(s)+C=X_1(t)`.  Gaps :math:`d_2..d_N` as for the line plus the closing gap
    :math:`d_1=X_N+C-X_1`; :math:`C=d_1+d_2+\dots+d_N` is conserved exactly.  The ring has no
    leader: the solved leader passed to ``simulate`` only supplies the model and the
    history (every flyer moved rigidly with its periodic orbit for :math:`t\le0`).

:class:`Problem` is what :func:`~flapping_formations.simulate` prepares and both formulations
consume; :class:`RawRun` is what they return (``simulate`` wraps it in a
:class:`~flapping_formations.SimulationResult`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

__all__ = ["Formation", "LINE", "RING", "as_formation", "Outcome"]


class Outcome(str, enum.Enum):
    """How a run ended, the one vocabulary of every engine and analysis.

    ``COMPLETED`` (reached ``t_end``), ``COLLISION`` (a gap closed) or ``BREAK_UP`` (a gap opened to
    the break-up gap ``d_break``: cohesion lost; never called "separation", which is the paper's
    separation-preserving strategy).

    One definition of a collision for every engine: the gap reaches 0.  A gap smaller than an
    engine resolves counts as closed, and the collision time is extrapolated linearly to the
    closing, :math:`t+d_n/(U_n-U_{n-1})`: below ``collision_gap`` (:func:`~flapping_formations.simulate_batch`,
    :math:`10^{-9}`), below ``collision_gap`` plus ten times the position tolerance (the delay formulation), or a
    wake younger than two steps, :math:`t-t_n<2h` (the fixed-step chain engine,
    :func:`~flapping_formations.solvers.chain.run_chains`; a gap of about :math:`2hU`).  The chain
    engine's break-up gap is twice the flyer's lattice gap.

    Arrays of many runs store :attr:`code` (the member's index, small integers) and read them back
    with :meth:`from_code`.
    """

    COMPLETED = "completed"
    COLLISION = "collision"
    BREAK_UP = "break-up"

    def __str__(self):
        return self.value

    @property
    def code(self) -> int:
        """The member's index (0, 1, 2): how arrays of outcomes store it."""
        return _OUTCOME_ORDER.index(self)

    @classmethod
    def from_code(cls, code) -> "Outcome":
        """The member stored as ``code`` (raises ValueError for any other value)."""
        if isinstance(code, (bool, np.bool_)) or not isinstance(code, (int, np.integer)) \
                or not 0 <= code < len(_OUTCOME_ORDER):
            raise ValueError(f"an outcome code must be an integer in [0, {len(_OUTCOME_ORDER) - 1}]; got {code!r}")
        return _OUTCOME_ORDER[int(code)]


_OUTCOME_ORDER = tuple(Outcome)


@dataclass(frozen=True)
class Formation:
    r"""Who reads whose wake (see the module docstring).  Use ``LINE`` or ``RING``."""

    kind: str

    def __post_init__(self):
        if not isinstance(self.kind, str) or self.kind not in ("line", "ring"):
            raise ValueError(f"formation must be 'line' or 'ring'; got {self.kind!r}")

    def __repr__(self):
        return self.kind.upper()

    @property
    def closed(self) -> bool:
        return self.kind == "ring"

    def followers(self, n_flyers: int) -> np.ndarray:
        """0-based indices of the flyers that read a wake, in order."""
        return np.arange(0 if self.closed else 1, n_flyers)

    def upstream(self, n_flyers: int) -> np.ndarray:
        """0-based index of the flyer whose wake each follower reads."""
        return (self.followers(n_flyers) - 1) % n_flyers

    def n_gaps(self, n_flyers: int) -> int:
        """Number of gaps: N - 1 for a line, N for a ring."""
        return n_flyers if self.closed else n_flyers - 1


LINE = Formation("line")
RING = Formation("ring")


def as_formation(formation) -> Formation:
    """``'line'``, ``'ring'`` or a :class:`Formation`."""
    if isinstance(formation, Formation):
        return formation
    if isinstance(formation, str) and formation in ("line", "ring"):
        return Formation(formation)
    raise ValueError(f"formation must be 'line' or 'ring'; got {formation!r}")


