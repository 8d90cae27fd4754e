r"""Time-dependent simulation of a formation of N flyers with prescribed flapping.

Flyer :math:`n\ge2` obeys, in the paper's dimensionless variables,

.. math::
    \dot X_n&=U_n,\qquad X_{n-1}(t_n(t))=X_n(t),\\
    \dot U_n&=\gamma\Big(2\big[V_n(t)-V_{n-1}(t_n)\,e^{-(t-t_n)/\chi}\big]^2-U_n^{3/2}\Big),

and the leader is the periodic orbit of :func:`~flapping_formations.solve_leader`.  Three
formulations of the same model are implemented and return the same
:class:`SimulationResult`:

``"collocation"`` (the default for a line)
    flyer after flyer, like ``"iterative"``, but each follower's motion is a Chebyshev
    polynomial on adaptive time windows fixed by collocation and Newton's method over all
    nodes of a window at once (:mod:`flapping_formations.solvers.collocation`): spectrally accurate
    and several times faster than a Runge--Kutta stepper called from Python.

``"iterative"``
    flyer after flyer; the earlier time :math:`t_n=X_{n-1}^{-1}(X_n(t))` is found by a
    safeguarded Newton inversion of the upstream flyer's finished dense output (the
    leader's own exact representation for flyer 2).  Only :math:`(X_n,U_n)` are
    integrated, so the inversion is algebraic, not a further differential equation.
``"delay"``
    the :math:`3N-1` delay-differential equations in :math:`(X_n,U_n,t_n)`, with
    :math:`\dot t_n=U_n(t)/U_{n-1}(t_n(t))`, integrated all together by the method of
    steps (:mod:`flapping_formations.solvers.delay`).  The leader is integrated too.

History (t <= 0)
----------------
The leader is its periodic orbit for every :math:`t`.  Follower :math:`n` is taken to have
moved rigidly with the leader, :math:`X_n(t)=X_1(t)-D_n`, :math:`U_n(t)=U_1(t)` for
:math:`t<0`, where :math:`D_n=d_2(0)+\dots+d_n(0)` is its initial offset; hence
:math:`t_n(0)=X_1^{-1}(-d_n(0))` is consistent with the positions.  At :math:`t=0` the
follower switches to its own flapping and (optionally) to a speed ``U0`` different from
:math:`U_1(0)`: its speed, or its acceleration, jumps there.  The jump reaches flyer
:math:`n+1` when :math:`t_{n+1}(t)` crosses 0, and so on downstream.  Both formulations
stop their integrator at every such *breaking point* (where :math:`t_{n}(t)` crosses a
breaking point of flyer :math:`n-1`) and restart it, so no step straddles a
discontinuity; the breaking points are reported.  Each hand-over raises the order of
the discontinuity by one; from ``BREAK_LEVELS`` (8) hand-overs on it lies beyond the
order of DOP853 and is no longer tracked.  The prescribed flapping velocities are
evaluated at negative times as given (periodic functions continue into the past).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from ..numerics.validate import duration, in_range, per_follower, positive, positive_int, real_array
from ..numerics.roots import bracketed_newton_scalar
from .collocation import collocation
from ..numerics.tables import PeriodicTable
from .delay import Track, method_of_steps
from ..model.flapping import Flapping
from ..model.formation import Formation, Outcome, as_formation
from .contract import Problem, RawRun, engine, register_engine
from ..model.equations import SPEED_MAX, Model
from ..model.laws import GAP_MAX, GAP_MIN, SeparationFlapping, check_chi
from ..model.leader import Leader

__all__ = ["simulate", "SimulationResult", "compare_formulations", "FormulationComparison",
           "formulation_convergence", "ConvergenceStudy"]

FORMULATIONS = ("iterative", "delay", "collocation")    # the engines this module registers (below)
# A follower's own start (t = 0) is a level-0 breaking point; each hand-over down the chain
# raises the order of the discontinuity by one.  From level BREAK_LEVELS on, the jump sits in
# a derivative beyond the order of DOP853 and no longer degrades a step: such points are
# neither stopped at nor propagated.
BREAK_LEVELS = 8


# -- prescribed flapping --------------------------------------------------------------
class PrescribedTable:
    """Flapping velocities V_n, n = 1..N (row n-1), periodic ones tabulated, others called."""

    def __init__(self, leader: Leader, flapping, n_flyers: int, closed: bool = False):
        N = n_flyers
        funcs: list = [None] * N          # callables for non-periodic rows
        periodic: list = [None] * N       # (kind, object) for tabulated rows
        first = 0 if closed else 1        # a ring's flyer 1 flaps as prescribed; a line's is the leader
        if not closed:
            periodic[0] = ("flapping", leader.flapping)
        if isinstance(flapping, SeparationFlapping) and closed:
            raise ValueError("flapping: a SeparationFlapping belongs to an open line behind a leader; a ring "
                             "needs one callable for all flyers or n_flyers callables")
        if isinstance(flapping, SeparationFlapping):
            if flapping.n_flyers < N:
                raise ValueError(f"flapping is a SeparationFlapping for {flapping.n_flyers} flyers; "
                                 f"n_flyers = {N} needs at least {N}")
            if (flapping.leader.gamma != leader.gamma
                    or abs(flapping.leader.mean_speed - leader.mean_speed) > 1e-12 * leader.mean_speed):
                raise ValueError("flapping was computed for a different leader (gamma or mean speed differ); "
                                 "pass the same Leader to separation_flapping and simulate")
            for n in range(1, N):
                periodic[n] = ("separation", n)
            self.label = f"separation-preserving ({flapping!r})"
        else:
            n_seq = N - first
            what = "n_flyers" if closed else "n_flyers - 1"
            seq = per_follower(flapping, n_seq, is_item=callable, item="callable", count_name=what,
                               expected=f"a SeparationFlapping, a callable V(t) or a sequence of {what} callables",
                               first_flyer=first + 1)
            for n, f in enumerate(seq, start=first):
                if isinstance(f, Flapping):
                    periodic[n] = ("flapping", f)
                else:
                    funcs[n] = f
            self.label = "prescribed"
        rows = [n for n in range(N) if periodic[n] is not None]

        def sampler(t):
            out = np.empty((len(rows), t.size))
            sep_rows = [i for i, n in enumerate(rows) if periodic[n][0] == "separation"]
            if sep_rows:
                V = flapping.V(t)
                for i in sep_rows:
                    out[i] = V[rows[i]]
            for i, n in enumerate(rows):
                if periodic[n][0] == "flapping":
                    out[i] = periodic[n][1](t)
            return out

        try:
            self.table = PeriodicTable(sampler, len(rows)) if rows else None
        except RuntimeError as e:
            # at large gamma the leader nearly stops once a period and V_n(t) has kinks ~1e-6 wide
            # (t_2 jumps across the slow stretch) that uniform panels cannot resolve
            raise ValueError(f"gamma = {leader.gamma:g} is beyond the range of simulate's tabulated flapping (tested "
                             f"up to gamma = 100): the flapping velocities are not resolved ({e})") from None
        self._table_row = {n: i for i, n in enumerate(rows)}
        self._funcs = funcs
        self.N = N

    @property
    def error(self) -> float:
        return 0.0 if self.table is None else self.table.error

    def tabulated_row(self, n: int):
        """``(table, row)`` of flyer n's tabulated velocity (n = 1..N), or None for a plain callable."""
        r = self._table_row.get(n - 1)
        return None if r is None else (self.table, r)

    def scalar(self, n: int):
        """A pure-Python function t -> V_n(t) (n = 1..N)."""
        r = self._table_row.get(n - 1)
        if r is not None:
            tab = self.table
            return lambda t: tab.scalar(r, t)
        f = self._funcs[n - 1]
        return lambda t: float(np.asarray(f(np.array([t])), dtype=float).reshape(-1)[0])

    def vector(self, ns):
        """A function times -> V_{ns[i]}(times[i]) for a fixed integer array ``ns`` (1-based)."""
        ns = np.asarray(ns, dtype=int)
        tab_mask = np.array([(n - 1) in self._table_row for n in ns])
        tab_rows = np.array([self._table_row.get(n - 1, 0) for n in ns])[tab_mask]
        others = [(i, self._funcs[n - 1]) for i, n in enumerate(ns) if not tab_mask[i]]
        tab = self.table
        if not others:
            return lambda t: tab.vector(tab_rows, t)

        def f(t):
            out = np.empty(ns.size)
            if tab is not None:              # a ring of plain callables has no tabulated row
                out[tab_mask] = tab.vector(tab_rows, t[tab_mask])
            for i, g in others:
                out[i] = np.asarray(g(t[i:i + 1]), dtype=float).reshape(-1)[0]
            return out
        return f


class LeaderTable:
    r"""The leader as a table of :math:`P=X_1-\bar Ut` and :math:`U_1` (unit period), with inversion."""

    def __init__(self, leader: Leader):
        Ub = leader.mean_speed
        self.Ubar = Ub
        self.table = PeriodicTable(lambda t: np.stack([leader.X(t) - Ub * t, leader.U(t)]), 2)
        # the extremes of P between the sampled nodes: widen the bracket generously (it only
        # has to contain the root; Newton with bisection fallback does the rest)
        pad = 0.5 * float(self.table.vmax[0] - self.table.vmin[0]) + 1e-3
        self.pmin, self.pmax = float(self.table.vmin[0]) - pad, float(self.table.vmax[0]) + pad

    def X(self, t: float) -> float:
        return self.Ubar * t + self.table.scalar(0, t)

    def U(self, t: float) -> float:
        return self.table.scalar(1, t)

    def U_vec(self, t):
        return self.table.vector(np.ones(np.shape(t), dtype=int), t)

    def X_inv(self, x: float) -> float:
        """Safeguarded scalar Newton for X_1(s) = x."""
        Ub, scalar = self.Ubar, self.table.scalar
        lo, hi = (x - self.pmax) / Ub, (x - self.pmin) / Ub
        s = 0.5 * (lo + hi)

        def residual(s):
            return Ub * s + scalar(0, s) - x, scalar(1, s)
        return bracketed_newton_scalar(residual, s, lo, hi, 4.5e-16 * (1.0 + abs(s)), 4.5e-16 * (1.0 + abs(x)),
                                       what="inversion of the leader's position")


# -- the result -----------------------------------------------------------------------
@dataclass(frozen=True, repr=False)
class SimulationResult:
    r"""The motion of a formation (immutable); the same type for both formulations and both formations.

    Attributes
    ----------
    formulation : str
        ``"iterative"`` or ``"delay"``.
    formation : Formation
        ``flapping_formations.model.formation.LINE`` or ``flapping_formations.model.formation.RING``.
    n_flyers : int
    t_end : float
        Time actually reached (the first collision or separation, or the requested end).
    t_end_requested : float
    outcome : Outcome
        ``Outcome.COMPLETED``, ``Outcome.COLLISION`` (a gap reached 0) or ``Outcome.BREAK_UP``
        (a gap reached ``d_break``).
    event_time : float or None
        Time of the first collision or separation.
    event_pair : tuple of int or None
        ``(m, n)``: the flyers (1-based; m ahead of n) whose gap closed or opened.
    initial_gaps : ndarray, shape (n_gaps,)
        :math:`d_2(0)..d_N(0)`, and for a ring the closing gap :math:`d_1(0)` last.
    initial_speeds : ndarray
        Initial speeds of the flyers that read a wake (N - 1 for a line, N for a ring).
    circumference : float or None
        A ring's :math:`C`.
    model : Model
    nfev : int
        Right-hand-side evaluations of the integrator(s); one evaluation of the delay
        formulation covers all N flyers, one of the iterative formulation one follower.
    flyer_evaluations : int
        Single-flyer right-hand-side evaluations (``nfev`` times N for ``"delay"``),
        the work measure used to compare the formulations.
    wall_time : float
        Seconds spent integrating.
    n_steps : int
        Accepted integrator steps (all flyers).
    breaking_points : tuple of tuple of float
        For flyer n (entry n-1), the times at which its integration was restarted because
        a discontinuity arrived (always 0 for a follower).
    flapping_table_error : float
        Measured error of the tabulated periodic flapping velocities (relative to max abs(V)).
    rtol, atol : float
    """

    formulation: str
    formation: Formation
    n_flyers: int
    t_end: float
    t_end_requested: float
    outcome: Outcome
    event_time: float | None
    event_pair: tuple | None
    initial_gaps: np.ndarray
    initial_speeds: np.ndarray
    circumference: float | None
    model: Model
    nfev: int
    flyer_evaluations: int
    wall_time: float
    n_steps: int
    breaking_points: tuple
    flapping_table_error: float
    rtol: float
    atol: float
    _offsets: np.ndarray = field(compare=False)
    _X: Callable = field(compare=False)
    _U: Callable = field(compare=False)
    _T: Callable = field(compare=False)
    _leader: Leader = field(compare=False)

    def __repr__(self):
        ev = "" if self.event_time is None else f" at t = {self.event_time:.6g} between flyers {self.event_pair}"
        return (f"SimulationResult({self.formulation}, {self.formation!r}, n_flyers={self.n_flyers}, "
                f"t_end={self.t_end:.6g}, outcome={self.outcome.value}{ev}, {self.model!r})")

    @property
    def collided(self) -> bool:
        return self.outcome is Outcome.COLLISION

    def _times(self, t):
        t = np.asarray(t, dtype=float)
        if t.ndim > 1:
            raise ValueError(f"t must be a scalar or 1-D array; got shape {t.shape}")
        t1 = np.atleast_1d(t)
        if not np.all(np.isfinite(t1)) or np.any(t1 > self.t_end * (1 + 1e-14) + 1e-14):
            raise ValueError(f"t must be finite and <= t_end = {self.t_end:.17g} (the time reached); "
                             f"got max {np.max(t1)!r}")
        return t1

    def _with_history(self, t, history, solved):
        """Evaluate ``solved`` for t >= 0 and the rigid-translation ``history`` for t < 0."""
        t1 = self._times(t)
        out = np.empty((self.n_flyers, t1.size))
        past = t1 < 0
        if np.any(past):
            out[:, past] = history(t1[past])
        if np.any(~past):
            out[:, ~past] = solved(t1[~past])
        return out

    def X(self, t):
        r"""Positions :math:`X_n(t)`, shape (N, len t); for t < 0 the history :math:`X_1(t)-D_n`."""
        return self._with_history(t, lambda s: self._leader.X(s)[None] - self._offsets[:, None], self._X)

    def U(self, t):
        r"""Speeds :math:`U_n(t)`, shape (N, len t); for t < 0 the history :math:`U_1(t)`."""
        return self._with_history(t, lambda s: self._leader.U(s)[None], self._U)

    def earlier_times(self, t):
        r"""The earlier times of the flyers that read a wake, shape (n_followers, len t), t >= 0.

        For a line :math:`t_n(t)`, n = 2..N, with :math:`X_{n-1}(t_n)=X_n(t)`; a ring adds flyer 1's
        (:math:`X_N(t_1)+C=X_1(t)`) first.  Integrated as states by ``"delay"``; found by
        inverting the upstream flyer's dense output by ``"iterative"``.
        """
        t1 = self._times(t)
        if np.any(t1 < 0):
            raise ValueError("earlier_times needs t >= 0")
        return self._T(t1)

    def gaps(self, t):
        r"""Gaps :math:`d_n(t)=X_{n-1}(t)-X_n(t)`, n = 2..N, shape (n_gaps, len t); a ring's closing gap :math:`X_N+C-X_1` last."""
        X = self.X(t)
        g = X[:-1] - X[1:]
        if self.formation.closed:
            g = np.concatenate([g, (X[-1] + self.circumference - X[0])[None]])
        return g


# -- validation -----------------------------------------------------------------------
MAX_FLYER_PERIODS = 2e5   # simulate's work bound: t_end * n_flyers
MIN_GAP = GAP_MIN         # smallest initial gap simulate accepts


def _per_flyer(name, value, n, default, what, hi):
    """One value per gap or follower, shape (n,), from a scalar or (n,), each in (0, hi]."""
    a = real_array(name, default if value is None else value, lo=0.0, hi=hi, lo_open=True)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have length {what} = {n}; got shape {a.shape}")
    return a


# -- the iterative formulation --------------------------------------------------------
def _iterative(problem: Problem) -> RawRun:
    pb = problem
    leader, LT, flap, N = pb.leader, pb.leader_table, pb.flapping, pb.n_flyers
    offsets, U0, t_end, rtol, atol, d_break = pb.offsets, pb.U0, pb.t_end, pb.rtol, pb.atol, pb.d_break
    model, kernel = pb.model, pb.kernel
    tracks = [None] * N
    breaks = [()] + [None] * (N - 1)
    levels = [()] + [None] * (N - 1)
    horizon = [t_end] * N
    nfev = n_steps = 0
    first = (np.inf, None, None)           # (time, outcome, pair)
    for n in range(2, N + 1):
        i = n - 1
        D_prev, D_n = offsets[i - 1], offsets[i]
        if n == 2:
            inv, Xprev = LT.X_inv, LT.X
        else:
            tr = tracks[i - 1]
            x0_prev = -D_prev

            def inv(x, tr=tr, x0_prev=x0_prev, D_prev=D_prev):
                return LT.X_inv(x + D_prev) if x <= x0_prev else tr.scalar_invert(x)
            Xprev = tr.scalar_value
        Vn, Vp = flap.scalar(n), flap.scalar(n - 1)
        acc = model.scalar_follower(pb.gammas[i], kernel)

        def rhs(t, y, inv=inv, Vn=Vn, Vp=Vp, acc=acc):
            x, u = float(y[0]), float(y[1])
            s = inv(x)
            return [u, acc(u, Vn(t), Vp(s), t - s)]

        def collide(t, y, Xprev=Xprev):
            return Xprev(t) - float(y[0])
        collide.terminal, collide.direction = True, -1
        events = [collide]
        if d_break is not None:
            def separate(t, y, Xprev=Xprev):
                return Xprev(t) - float(y[0]) - d_break
            separate.terminal, separate.direction = True, 1
            events.append(separate)
        h_end = horizon[i - 1]
        # upstream discontinuities still below DOP853's order (see BREAK_LEVELS)
        targets = [(Xprev(b), lv) for b, lv in zip(breaks[i - 1], levels[i - 1])
                   if 0 <= b < h_end and lv + 1 < BREAK_LEVELS]
        track = Track(2)
        t, y = 0.0, np.array([-D_n, U0[i - 1]])
        my_breaks, my_levels = [0.0], [0]
        while t < h_end:
            ev = list(events)
            if targets:
                p = targets[0][0]

                def brk(t, y, p=p):
                    return float(y[0]) - p
                brk.terminal, brk.direction = True, 1
                ev.append(brk)
            sol = solve_ivp(rhs, (t, h_end), y, method="DOP853", rtol=rtol, atol=atol, dense_output=True,
                            events=ev)
            if sol.status == -1:
                raise RuntimeError(f"iterative formulation: integration of flyer {n} failed at t = {sol.t[-1]:.6g}: "
                                   f"{sol.message}")
            nfev += sol.nfev
            n_steps += len(sol.sol.interpolants)
            track.extend_from_solution(sol.sol)
            if sol.status == 0:
                break
            hit = [k for k, te in enumerate(sol.t_events) if te.size]
            k = hit[0]
            t, y = float(sol.t_events[k][0]), sol.y_events[k][0].copy()
            if k < len(events):          # collision or separation: this flyer stops here
                h_end = t
                kind = Outcome.COLLISION if k == 0 else Outcome.BREAK_UP
                if t < first[0]:
                    first = (t, kind, (n - 1, n))
                break
            my_breaks.append(t)
            my_levels.append(targets.pop(0)[1] + 1)
        horizon[i] = min(h_end, horizon[i - 1])
        tracks[i] = track.freeze().scalar_setup(0, 1)
        breaks[i] = tuple(my_breaks)
        levels[i] = tuple(my_levels)

    return RawRun.from_line(leader, offsets, tracks[1:], t_end=min(horizon),
                            event=None if first[1] is None else first, nfev=nfev, n_steps=n_steps,
                            breaks=tuple(breaks))


# -- the public function --------------------------------------------------------------
register_engine("iterative", _iterative, description="flyer after flyer, DOP853 with the earlier time by "
                "inversion of the finished upstream motion")
register_engine("delay", lambda problem: method_of_steps(problem, max_break_level=BREAK_LEVELS),
                formations=("line", "ring"), whole_formation=True,
                description="the 3N - 1 delay equations together, DOP853 by the method of steps")
register_engine("collocation", lambda problem: collocation(problem, max_break_level=BREAK_LEVELS),
                description="flyer after flyer, Chebyshev collocation on adaptive windows")


def simulate(leader: Leader, flapping, n_flyers: int | None = None, t_end=None, *, gaps=None, U0=None,
             formulation: str | None = None, formation="line", chi=None, rtol: float = 1e-10,
             atol: float = 1e-12, d_break=None) -> SimulationResult:
    r"""Simulate a formation of ``n_flyers`` flyers of ``leader.model``, from t = 0 to ``t_end``.

    Parameters
    ----------
    leader : Leader
        The solved leader (:func:`~flapping_formations.solve_leader`).  Its model (per-flyer
        :math:`\gamma`, drag exponent :math:`\beta`, wake kernel) governs every flyer; its periodic
        orbit is every flyer's history for :math:`t\le0` and, in a line, the leader's motion.
    flapping : SeparationFlapping, callable, or sequence of callables
        Prescribed flapping velocities of the flyers that read a wake (n = 2..N in a line, all
        N in a ring): a :class:`~flapping_formations.SeparationFlapping` (line only; its rows
        n >= 2 are used; it must belong to the same leader and have at least ``n_flyers``
        rows; its ``d`` and ``chi`` are the defaults of ``gaps`` and ``chi``), a single
        vectorised callable :math:`V(t)` shared by all (e.g. ``Flapping.cosine()``), or one
        callable per follower.  Unit-period :class:`~flapping_formations.Flapping` objects and
        separation-preserving velocities are tabulated as piecewise Chebyshev series (measured
        error in ``flapping_table_error``); other callables are called as given.
    n_flyers : int
        N >= 2 (leader included); default the rows of a ``SeparationFlapping`` or the length of
        a per-flyer :math:`\gamma`.
    t_end : float
        Final time (periods), > 0 (required).
    gaps : float or array of shape (n_gaps,)
        Initial gaps :math:`d_n(0)=X_{n-1}(0)-X_n(0)` > 0, n = 2..N (a ring: then its closing gap
        :math:`d_1(0)`, N values); follower n starts at :math:`X_n(0)=-(d_2(0)+\dots+d_n(0))`.
        Default: the ``d`` of a ``SeparationFlapping``, else 1.  With a ``SeparationFlapping`` every gap
        must lie within 10 % of its ``d`` (a perturbation of the state it preserves), else ``ValueError``.
    U0 : float or array of shape (n_followers,), optional
        Initial speeds of the flyers that read a wake; default :math:`U_1(0)`.
    formulation : {"collocation", "iterative", "delay"}, optional
        Spectral collocation flyer by flyer, iterative DOP853 ODEs flyer by flyer, or the
        delay-differential system by the method of steps.  Default: collocation for a line,
        delay for a ring (the only one that can couple a ring).
    formation : {"line", "ring"} or Formation
        An open line behind the leader, or a closed ring (:mod:`flapping_formations.model.formation`).
    chi : float, optional
        Time scale :math:`\chi>0` of the wake kernel; default the ``chi`` of a
        ``SeparationFlapping`` (a different value raises), else 1.
    rtol, atol : float
        Tolerances, :math:`\mathrm{rtol}\in[10^{-13},10^{-3}]`, :math:`\mathrm{atol}\in[10^{-16},10^{-2}]`: of
        the DOP853 steps, or of the Chebyshev tail of each collocation window.
    d_break : float, optional
        Break-up gap: stop with ``Outcome.BREAK_UP`` when a gap grows to this value (a flyer
        left behind); must exceed every initial gap.

    Returns
    -------
    SimulationResult
        Dense ``X(t)``, ``U(t)`` (shape (N, len t)) and ``gaps(t)`` (shape (n_gaps, len t)) for
        :math:`t\le` ``t_end`` reached.  The run stops at the first collision (a gap reaching
        0, located by an event) or separation.

    Notes
    -----
    The history convention for :math:`t\le0` and the treatment of the discontinuities it
    launches at :math:`t=0` are described in the module docstring.
    """
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader; got {type(leader).__name__}")
    geo = as_formation(formation)
    model = leader.model
    sep = flapping if isinstance(flapping, SeparationFlapping) else None
    if n_flyers is None:
        n_flyers = sep.n_flyers if sep is not None else model.n_flyers
        if n_flyers is None:
            raise ValueError("n_flyers is required (an integer >= 2) unless the flapping is a SeparationFlapping "
                             "or the model has one gamma per flyer")
    N = positive_int("n_flyers", n_flyers, minimum=2)
    gam = model.gammas(N)
    if t_end is None:
        raise ValueError("t_end is required: the final time, a positive number of periods")
    t_end = duration("t_end", t_end)
    if t_end * N > MAX_FLYER_PERIODS:
        raise ValueError(f"t_end * n_flyers must be <= {MAX_FLYER_PERIODS:g} flyer-periods (the run keeps a dense "
                         f"solution of every flyer, whose work and memory grow with it); got t_end = {t_end:g} "
                         f"with n_flyers = {N}. For long ensembles of short runs use simulate_batch")
    if formulation is None:
        formulation = "delay" if geo.closed else "collocation"
    eng = engine(formulation, geo)
    if sep is not None:
        if chi is not None and check_chi("chi", chi) != sep.chi:
            raise ValueError(f"chi = {chi!r} contradicts the SeparationFlapping's chi = {sep.chi:g} (its "
                             "velocities preserve the gaps only for that wake); omit chi or pass the same value")
        chi = sep.chi
        gaps = sep.d if gaps is None else gaps
    chi = check_chi("chi", 1.0 if chi is None else chi)
    rtol = in_range("rtol", rtol, 1e-13, 1e-3)
    atol = in_range("atol", atol, 1e-16, 1e-2)
    n_gaps = geo.n_gaps(N)
    n_fol = geo.followers(N).size
    g0 = _per_flyer("gaps", 1.0 if gaps is None else gaps, n_gaps, 1.0, "n_flyers" if geo.closed else "n_flyers - 1",
                    GAP_MAX)
    if np.min(g0) < MIN_GAP:
        raise ValueError(f"gaps must be >= {MIN_GAP:g} (a smaller gap is a collision at the model's resolution: the "
                         f"wake read is younger than the integrator's smallest step); got min {np.min(g0):g}")
    if sep is not None:
        sep.check_run(g0, chi)
    u0 = _per_flyer("U0", U0, n_fol, leader.U0, "n_flyers" if geo.closed else "n_flyers - 1", SPEED_MAX)
    if d_break is not None:
        d_break = positive("d_break", d_break)
        if d_break <= np.max(g0):
            raise ValueError(f"d_break must exceed every initial gap (max {np.max(g0):g}); got {d_break!r}")
    flap = PrescribedTable(leader, flapping, N, closed=geo.closed)
    LT = LeaderTable(leader)
    offsets = np.concatenate([[0.0], np.cumsum(g0[:N - 1])])
    C = float(np.sum(g0)) if geo.closed else None
    for a in (g0, u0, offsets):
        a.setflags(write=False)
    problem = Problem(leader=leader, leader_table=LT, flapping=flap, formation=geo, n_flyers=N, gammas=gam,
                      kernel=model.kernel(chi, checked=False), offsets=offsets, gaps=g0, circumference=C, U0=u0, t_end=t_end,
                      rtol=rtol, atol=atol, d_break=d_break)
    start = time.perf_counter()
    run = eng.run(problem)
    wall = time.perf_counter() - start
    t_ev, outcome, pair = run.event if run.event is not None else (None, Outcome.COMPLETED, None)
    return SimulationResult(
        formulation=formulation, formation=geo, n_flyers=N, t_end=float(run.t_end), t_end_requested=t_end,
        outcome=outcome, event_time=None if t_ev is None else float(t_ev), event_pair=pair, initial_gaps=g0,
        initial_speeds=u0, circumference=C, model=model,
        nfev=int(run.nfev), flyer_evaluations=int(run.nfev) * (N if eng.whole_formation else 1),
        wall_time=wall, n_steps=int(run.n_steps), breaking_points=run.breaks,
        flapping_table_error=max(flap.error, LT.table.error), rtol=rtol, atol=atol,
        _offsets=offsets, _X=run.X, _U=run.U, _T=run.T, _leader=leader)



# -- the two formulations side by side -------------------------------------------------
def _growth_rate(t, y, lo, hi):
    """Least-squares slope of log y over the longest run of samples with lo < y < hi (None if < 6)."""
    ok = (y > lo) & (y < hi)
    best, start = (0, 0), None
    for i, flag in enumerate(np.append(ok, False)):
        if flag and start is None:
            start = i
        elif not flag and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    a, b = best
    if b - a < 6:
        return None, None
    return float(np.polyfit(t[a:b], np.log(y[a:b]), 1)[0]), (float(t[a]), float(t[b - 1]))


@dataclass(frozen=True, repr=False)
class FormulationComparison:
    r"""The iterative and the delay formulation run on the same problem (immutable).

    Attributes
    ----------
    t : ndarray, shape (M,)
        Sample times, up to the earlier of the two ``t_end`` reached.
    iterative, delay : SimulationResult
    difference : ndarray, shape (N-1, M)
        :math:`|d_n^{\rm iter}(t)-d_n^{\rm delay}(t)|`.
    max_difference : ndarray, shape (M,)
        Largest difference over the gaps.
    deviation : ndarray, shape (M,) or None
        :math:`\max_n|d_n(t)-d|` of the iterative run when a target gap ``d`` is known
        (separation-preserving flapping), else None.
    growth_rate_difference, growth_rate_deviation : float or None
        Exponential rates (per period) fitted to ``max_difference`` and ``deviation``
        where they lie between ``fit_range`` (None when they never grow through it).
    fit_window_difference, fit_window_deviation : tuple or None
        The time windows of those fits.
    """

    t: np.ndarray
    iterative: SimulationResult
    delay: SimulationResult
    difference: np.ndarray
    max_difference: np.ndarray
    deviation: np.ndarray | None
    growth_rate_difference: float | None
    growth_rate_deviation: float | None
    fit_window_difference: tuple | None
    fit_window_deviation: tuple | None

    def __repr__(self):
        return (f"FormulationComparison(n_flyers={self.iterative.n_flyers}, t_end={self.t[-1]:g}, "
                f"max difference {float(np.max(self.max_difference)):.2e}, outcomes "
                f"{self.iterative.outcome.value}/{self.delay.outcome.value})")


def compare_formulations(leader: Leader, flapping, n_flyers: int, t_end, *, gaps, chi=1.0, rtol=1e-12,
                         atol=None, U0=None, target_gap=None, n_samples: int = 401,
                         fit_range=(1e-11, 1e-4)) -> FormulationComparison:
    r"""Run ``simulate`` with the iterative and the delay formulation and compare every gap.

    Parameters are those of :func:`simulate` (``atol`` defaults to ``rtol / 100``);
    ``target_gap`` is the gap the flapping is meant to preserve (for
    :class:`~flapping_formations.SeparationFlapping`), ``n_samples`` the number of
    uniform sample times, ``fit_range`` the band of values used for the growth-rate fits.
    """
    n_samples = positive_int("n_samples", n_samples, minimum=8, maximum=10**6)
    atol = rtol * 1e-2 if atol is None else atol
    runs = {f: simulate(leader, flapping, n_flyers, t_end, gaps=gaps, U0=U0, chi=chi, rtol=rtol, atol=atol,
                        formulation=f) for f in ("iterative", "delay")}
    T = min(r.t_end for r in runs.values())
    t = np.linspace(0.0, T, n_samples)
    g_it = runs["iterative"].gaps(t)
    diff = np.abs(g_it - runs["delay"].gaps(t))
    mx = np.max(diff, axis=0)
    dev = None if target_gap is None else np.max(np.abs(g_it - positive("target_gap", target_gap)), axis=0)
    lo, hi = fit_range
    rd, wd = _growth_rate(t, mx, lo, hi)
    rv, wv = (None, None) if dev is None else _growth_rate(t, dev, lo, hi)
    for a in (t, diff, mx) + (() if dev is None else (dev,)):
        a.setflags(write=False)
    return FormulationComparison(t=t, iterative=runs["iterative"], delay=runs["delay"], difference=diff,
                                 max_difference=mx, deviation=dev, growth_rate_difference=rd,
                                 growth_rate_deviation=rv, fit_window_difference=wd, fit_window_deviation=wv)


@dataclass(frozen=True, repr=False)
class ConvergenceStudy:
    r"""Error against tolerance and work for each formulation (immutable).

    Attributes
    ----------
    rtols : ndarray, shape (K,)
    error : dict
        formulation -> ndarray (K,): :math:`\max_{n,t}|d_n(t)-d_n^{\rm ref}(t)|` over the samples.
    flyer_evaluations, nfev, wall_time : dict
        formulation -> ndarray (K,) of the work measures.
    reference : str
        How the reference gaps were obtained.
    runs : dict
        ``(formulation, rtol) -> SimulationResult`` of each measured run when the study was
        asked to keep them (``keep_runs=True``), else empty.
    gaps : dict
        ``(formulation, rtol) -> ndarray (N-1, M)``: each measured run's gaps at the times
        ``keep_gaps_at`` the study was given, else empty.
    """

    rtols: np.ndarray
    error: dict
    flyer_evaluations: dict
    nfev: dict
    wall_time: dict
    reference: str
    runs: dict = field(default_factory=dict)
    gaps: dict = field(default_factory=dict)

    def __repr__(self):
        return f"ConvergenceStudy({self.rtols.size} tolerances {self.rtols.max():.0e}..{self.rtols.min():.0e}, vs {self.reference})"

    def work_to_reach(self, target: float, measure: str = "flyer_evaluations") -> dict:
        r"""Work each formulation needs for an error <= ``target``, interpolated in log-log.

        Between the last tolerance whose error exceeds ``target`` and the first that meets
        it, :math:`\log W` is interpolated linearly in :math:`\log(\text{error})`.
        ``measure`` is ``"flyer_evaluations"``, ``"nfev"`` or ``"wall_time"``.  A
        formulation that never reaches ``target`` maps to None.
        """
        if measure not in ("flyer_evaluations", "nfev", "wall_time"):
            raise ValueError(f"measure must be 'flyer_evaluations', 'nfev' or 'wall_time'; got {measure!r}")
        target = positive("target", target)
        out = {}
        for f, err in self.error.items():
            W = getattr(self, measure)[f]
            ok = np.nonzero(err <= target)[0]
            if ok.size == 0:
                out[f] = None
                continue
            i = ok[0]
            if i == 0 or err[i - 1] <= err[i]:
                out[f] = float(W[i])
                continue
            a = (np.log(target) - np.log(err[i - 1])) / (np.log(err[i]) - np.log(err[i - 1]))
            out[f] = float(np.exp(np.log(W[i - 1]) + a * (np.log(W[i]) - np.log(W[i - 1]))))
        return out


def formulation_convergence(leader: Leader, flapping, n_flyers: int, t_end, *, gaps, rtols, chi=1.0,
                            target_gap=None, n_samples: int = 201, repeat: int = 1,
                            formulations=FORMULATIONS, keep_runs: bool = False, keep_gaps_at=None,
                            cache: bool = False) -> ConvergenceStudy:
    r"""Gap error of each of ``formulations`` for each ``rtol`` (``atol = rtol / 100``).

    The reference is the exact gap ``target_gap`` when given (separation-preserving
    flapping); otherwise each formulation is measured against another one run at
    ``min(rtols) / 10`` (at least :math:`10^{-13}`), an independent route: the iterative and
    the collocation formulation against the delay one, the delay formulation against the
    iterative one.  Each run is repeated ``repeat`` times and the shortest wall time kept
    (the machine may be shared).  With ``keep_runs`` the study also holds each measured run
    (:attr:`ConvergenceStudy.runs`), for a caller that shows those runs too instead of
    integrating them again; with ``keep_gaps_at`` (times in :math:`[0, t_{\rm end}]`) it holds
    the gaps of each measured run at those times (:attr:`ConvergenceStudy.gaps`), which, unlike
    the runs, can be stored.

    With ``cache`` and the package's disk cache on (:mod:`flapping_formations.numerics.cache`,
    the book build turns it on), the study is stored, keyed on the package's source, the NumPy and
    SciPy versions, the leader (its orbit sampled), the flapping (its velocities sampled; only a
    :class:`~flapping_formations.model.flapping.Flapping` or a ``SeparationFlapping``, other
    callables are computed afresh) and every argument, and read back instead of integrating
    again.  Its wall times are then those measured when it was stored.  ``cache`` and
    ``keep_runs`` exclude each other (runs are not stored).
    """
    repeat = positive_int("repeat", repeat, minimum=1)
    for name, flag in (("keep_runs", keep_runs), ("cache", cache)):
        if not isinstance(flag, (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False; got {flag!r}")
    if keep_runs and cache:
        raise ValueError("keep_runs and cache exclude each other (runs are not stored): pass keep_gaps_at instead")
    formulations = tuple(formulations) if isinstance(formulations, (list, tuple)) else (formulations,)
    bad = [f for f in formulations if f not in FORMULATIONS]
    if bad or not formulations:
        raise ValueError(f"formulations must be a non-empty sequence of {FORMULATIONS}; got {formulations!r}")
    rtols = np.array(sorted(rtols, reverse=True), dtype=float)
    if rtols.size == 0 or rtols[-1] < 1e-12 or rtols[0] > 1e-3:
        raise ValueError(f"rtols must be non-empty values in [1e-12, 1e-3] (the reference runs 10x tighter); "
                         f"got {rtols.tolist()}")
    t = np.linspace(0.0, duration("t_end", t_end), positive_int("n_samples", n_samples, minimum=8))
    t_keep = None
    if keep_gaps_at is not None:
        t_keep = real_array("keep_gaps_at", keep_gaps_at, lo=0.0, hi=float(t[-1]))
        if t_keep.ndim != 1 or t_keep.size == 0:
            raise ValueError(f"keep_gaps_at must be a non-empty 1-d array of times in [0, t_end = {t[-1]:g}]; "
                             f"got {keep_gaps_at!r}")
    if cache and isinstance(flapping, (Flapping, SeparationFlapping)):
        return _cached_convergence(leader, flapping, n_flyers, t, gaps, rtols, chi, target_gap, repeat, formulations,
                                   t_keep)
    return _convergence(leader, flapping, n_flyers, t, gaps, rtols, chi, target_gap, repeat, formulations,
                        keep_runs, t_keep)


def _convergence(leader, flapping, n_flyers, t, gaps, rtols, chi, target_gap, repeat, formulations, keep_runs,
                 t_keep) -> ConvergenceStudy:
    t_end = t[-1]
    ref = {}
    if target_gap is None:
        r_ref = max(min(rtols) / 10, 1e-13)
        judge = {f: "iterative" if f == "delay" else "delay" for f in formulations}
        runs = {g: simulate(leader, flapping, n_flyers, t_end, gaps=gaps, chi=chi, rtol=r_ref,
                            atol=r_ref * 1e-2, formulation=g).gaps(t) for g in sorted(set(judge.values()))}
        ref = {f: runs[judge[f]] for f in formulations}
        reference = f"another formulation at rtol = {r_ref:.0e}"
    else:
        ref = {f: np.full((n_flyers - 1, t.size), float(target_gap)) for f in formulations}
        reference = f"the exact gap d = {target_gap:g}"
    err, work, nfev, wall = ({f: np.empty(rtols.size) for f in formulations} for _ in range(4))
    kept, sampled = {}, {}
    for f in formulations:
        for i, rt in enumerate(rtols):
            runs = [simulate(leader, flapping, n_flyers, t_end, gaps=gaps, chi=chi, rtol=rt, atol=rt * 1e-2,
                             formulation=f) for _ in range(repeat)]
            r = runs[0]
            if r.t_end < t_end:
                raise RuntimeError(f"convergence study: the {f} run stopped at t = {r.t_end:g} ({r.outcome.value})")
            err[f][i] = np.max(np.abs(r.gaps(t) - ref[f]))
            work[f][i], nfev[f][i], wall[f][i] = r.flyer_evaluations, r.nfev, min(q.wall_time for q in runs)
            if keep_runs:
                kept[(f, float(rt))] = r
            if t_keep is not None:
                sampled[(f, float(rt))] = r.gaps(t_keep)
    return ConvergenceStudy(rtols=rtols, error=err, flyer_evaluations=work, nfev=nfev, wall_time=wall,
                            reference=reference, runs=kept, gaps=sampled)


def _cached_convergence(leader, flapping, n_flyers, t, gaps, rtols, chi, target_gap, repeat, formulations,
                        t_keep) -> ConvergenceStudy:
    """:func:`_convergence` through the disk cache (see :func:`formulation_convergence`)."""
    import io
    import json
    from pathlib import Path

    import scipy

    from ..numerics import cache as _cache
    if _cache.folder() is None:
        return _convergence(leader, flapping, n_flyers, t, gaps, rtols, chi, target_gap, repeat, formulations,
                            False, t_keep)
    s = np.linspace(0.0, 1.0, 257)
    velocities = flapping.V(s) if isinstance(flapping, SeparationFlapping) else flapping(s)
    args = (repr(leader), repr(leader.model), leader.U(s), repr(flapping), velocities, n_flyers, t, gaps, rtols, chi,
            target_gap, repeat, formulations, t_keep)
    files = sorted(Path(__file__).resolve().parents[1].rglob("*.py"))   # the whole package
    k = _cache.key("formulation_convergence", files, np.__version__, scipy.__version__,
                   *(np.asarray(a, dtype=float).tobytes().hex() if isinstance(a, np.ndarray) else repr(a) for a in args))
    fields = ("error", "flyer_evaluations", "nfev", "wall_time")

    def encode(st):
        arrays = {"rtols": st.rtols}
        for name in fields:
            arrays.update({f"{name}|{f}": v for f, v in getattr(st, name).items()})
        arrays.update({f"gaps|{f}|{r!r}": v for (f, r), v in st.gaps.items()})
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        return json.dumps({"reference": st.reference}).encode() + b"\n" + buf.getvalue()

    def decode(b):
        head, _, body = b.partition(b"\n")
        reference = json.loads(head)["reference"]
        with np.load(io.BytesIO(body), allow_pickle=False) as z:
            arrays = {name: z[name] for name in z.files}
        want = rtols.shape
        out = {name: {} for name in fields + ("gaps",)}
        for name, v in arrays.items():
            if v.dtype != np.float64 or not np.all(np.isfinite(v)):
                raise ValueError(f"{name}: not finite float64 values")
            if name == "rtols":
                continue
            kind, f, *r = name.split("|")
            if f not in formulations or kind not in out:
                raise ValueError(f"unexpected entry {name!r}")
            if kind == "gaps":
                if v.shape != (n_flyers - 1, t_keep.size):
                    raise ValueError(f"{name}: shape {v.shape}")
                out[kind][(f, float(r[0]))] = v
            elif v.shape != want:
                raise ValueError(f"{name}: shape {v.shape}, expected {want}")
            else:
                out[kind][f] = v
        if any(set(out[name]) != set(formulations) for name in fields) or not np.array_equal(arrays["rtols"], rtols):
            raise ValueError("another study's formulations or tolerances")
        return ConvergenceStudy(rtols=arrays["rtols"], reference=reference, gaps=out["gaps"],
                                **{name: out[name] for name in fields})

    def compute():
        return _convergence(leader, flapping, n_flyers, t, gaps, rtols, chi, target_gap, repeat, formulations, False,
                            t_keep)

    return _cache.cached("formulation_convergence", k, compute, encode, decode)
