r"""Many independent runs of one formation integrated together: the delay formulation, batched.

A *batch* is B runs (members) of the same formation -- the same leader, the same number of
flyers N and the same flapping -- that differ in their initial gaps, initial speeds, wake
decay :math:`\chi` and break-up bound.  Each member obeys the delay-differential system of
:mod:`flapping_formations.solvers.delay` for its followers n = 2..N,

.. math::
    \dot X_n&=U_n,\qquad \dot t_n=\frac{U_n(t)}{U_{n-1}(t_n(t))},\\
    \dot U_n&=\text{Model.follower\_rhs}\big(U_n,V_n(t),V_{n-1}(t_n),t-t_n\big),

with the leader's periodic orbit as flyer 1 (not integrated: it is known exactly) and the
rigid-translation history of :func:`~flapping_formations.simulate` for :math:`t\le0`.  The
equations come from :class:`flapping_formations.model.equations.Model`; this module only integrates.

How the members are batched
---------------------------
All members are advanced by *one* vectorised DOP853 (the coefficients of SciPy's DOP853,
its error estimator, step-size controller and 7th-degree dense output) in which every
member has **its own time, step size, error norm and accept/reject decision**.  One
iteration attempts one step of every unfinished member; a member's discontinuities,
rejections or near-collision only cost that member extra iterations, never the others.
The number of iterations is the largest member's step count, and each iteration's cost is
that of a few NumPy operations on arrays of size B x 3(N-1).

* **Method of steps, per member.**  Member b caps its step at half the time in which its
  earliest :math:`t_n` (n >= 3) would reach its own current time, so every stage reads the
  history of flyer n-1 only from the member's accepted steps.  Flyer 2's upstream is the
  leader, whose orbit is known at every time: it needs no cap.
* **History.**  The accepted steps' dense output of :math:`U_2..U_{N-1}` is kept per member
  in a ragged buffer (steps older than every :math:`t_n` of the member are dropped), and
  looked up for all (member, flyer) queries by one ``searchsorted``.
* **Events, per member.**  Collision (a gap reaches 0; located in the step's dense output
  by bisection, or, for n >= 3, where the capped steps shrink with the gap, declared at
  ``collision_gap`` and extrapolated linearly as in the serial delay formulation) and
  break-up (a gap reaches ``d_break``).  The member stops there; the others go on.
* **Breaking points** (the discontinuities launched at t = 0) are not stopped at: the
  member's own error control shortens its steps around them, which costs it a few
  rejected steps and nobody else anything.

The serial path (:func:`~flapping_formations.simulate`, one run at a time) and this one agree
on every gap to the integration tolerance (``tests/test_batch.py``); their speed is
compared side by side in ``tests/benchmarks/bench_batch.py``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dc

from ..numerics.validate import duration, in_range, per_follower, positive, positive_int, real_array
from ..model.equations import CHI_RANGE, SPEED_MAX
from ..model.flapping import Flapping
from ..model.formation import Outcome
from ..model.laws import GAP_RANGE, SeparationFlapping
from .simulation import LeaderTable, PrescribedTable      # the serial path's tabulations, shared
from ..model.leader import Leader

__all__ = ["OUTCOMES", "BatchResult", "simulate_batch"]

# SciPy's DOP853 tableau (scipy/integrate/_ivp/rk.py, class DOP853), used unchanged
_NS = _dc.N_STAGES
_A = _dc.A[:_NS, :_NS]
_B = _dc.B
_C = _dc.C[:_NS]
_E3, _E5, _D = _dc.E3, _dc.E5, _dc.D
_A_EXTRA = _dc.A[_NS + 1:]
_C_EXTRA = _dc.C[_NS + 1:]
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_ERR_EXP = -1.0 / 8.0          # -1 / (error estimator order + 1)


# a member's outcome is stored as its index in OUTCOMES (arrays of small ints)
OUTCOMES = tuple(Outcome)
_COMPLETED, _COLLISION, _BREAK_UP = (o.code for o in OUTCOMES)


@dataclass(frozen=True)
class BatchResult:
    r"""B runs of one formation (immutable); one row per member.

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Sample times.
    gaps : ndarray, shape (B, N-1, n_t)
        :math:`d_n(t)=X_{n-1}(t)-X_n(t)`, n = 2..N; NaN at samples after the member's end.
    U : ndarray, shape (B, N-1, n_t)
        Follower speeds :math:`U_n(t)`, n = 2..N (NaN after the end).
    status : ndarray of int, shape (B,)
        Outcome codes: ``OUTCOMES[status[b]]`` is member b's
        :class:`~flapping_formations.model.formation.Outcome`.
    event_time : ndarray, shape (B,)
        Time of the collision or break-up (NaN for completed members).
    event_flyer : ndarray of int, shape (B,)
        The downstream flyer n of the pair (n-1, n) whose gap closed or opened (0 if none).
    t_end : ndarray, shape (B,)
        Time each member reached.
    initial_gaps, initial_speeds : ndarray, shape (B, N-1)
    chi, d_break : ndarray, shape (B,)
        Each member's :math:`\chi` and break-up gap (inf when none was given).
    n_steps, n_rejected : ndarray of int, shape (B,)
        Accepted and rejected steps per member.
    n_iterations : int
        Batched step attempts (the largest member's steps plus rejections).
    member_evaluations : int
        Single-member right-hand-side evaluations (each covers the N-1 followers).
    wall_time : float
    rtol, atol : float
    """

    t: np.ndarray
    gaps: np.ndarray
    U: np.ndarray
    status: np.ndarray
    event_time: np.ndarray
    event_flyer: np.ndarray
    t_end: np.ndarray
    initial_gaps: np.ndarray
    initial_speeds: np.ndarray
    chi: np.ndarray
    d_break: np.ndarray
    n_steps: np.ndarray
    n_rejected: np.ndarray
    n_iterations: int
    member_evaluations: int
    wall_time: float
    rtol: float
    atol: float

    @property
    def n_members(self) -> int:
        return int(self.status.size)

    @property
    def n_flyers(self) -> int:
        return int(self.gaps.shape[1]) + 1

    @property
    def outcomes(self) -> tuple:
        """The members' :class:`~flapping_formations.model.formation.Outcome` (equal to 'completed', ...)."""
        return tuple(Outcome.from_code(s) for s in self.status)


# -- inputs ---------------------------------------------------------------------------
def _members(name, value, B, M, default, lo, hi):
    """A per-member, per-follower array of shape (B, M) from a scalar, (M,), (B,) as (B, 1) or (B, M), each
    value in (lo, hi] (``ValueError`` naming ``name`` otherwise)."""
    a = real_array(name, default if value is None else value, lo=lo, hi=hi, lo_open=True)
    if a.ndim == 0:
        a = np.full((B, M), float(a))
    elif a.ndim == 1 and a.size == M and B == 1:
        a = a[None, :]
    elif a.ndim == 1 and a.size == B:
        a = np.repeat(a[:, None], M, axis=1)
    elif a.ndim == 1 and a.size == M:
        a = np.broadcast_to(a, (B, M))
    if a.shape != (B, M):
        raise ValueError(f"{name} must be a scalar, one value per follower (N-1 = {M}), one per member "
                         f"(B = {B}) or shape (B, N-1) = ({B}, {M}); got shape {np.shape(value)}")
    return np.array(a, dtype=float)


def _per_member(name, value, B, lo=0.0, hi=np.inf):
    """One value per member, shape (B,), from a scalar or (B,), each in (lo, hi]."""
    a = real_array(name, value, lo=lo, hi=hi, lo_open=True)
    a = np.full(B, float(a)) if a.ndim == 0 else a
    if a.shape != (B,):
        raise ValueError(f"{name} must be a scalar or have one value per member (B = {B}); got shape {a.shape}")
    return a


class FastTable:
    """Vectorised evaluation of :class:`~flapping_formations.numerics.tables.PeriodicTable` rows (the same Clenshaw sums).

    ``table`` is one table or a sequence of tables: their rows are numbered on, in order (row
    ``r`` of the second table is row ``n_rows_1 + r``), so that one call evaluates rows of
    several tables at once; each row keeps its own panels, and every value is bit-identical
    to the one-table evaluation.  The coefficients are stored degree-major, so that the
    gathered series of many query points are contiguous rows.
    """

    def __init__(self, table):
        tables = list(table) if isinstance(table, (list, tuple)) else [table]
        degs = {t.coef.shape[2] for t in tables}
        if len(degs) != 1:
            raise ValueError(f"the tables of a FastTable must share the Chebyshev degree; got {sorted(degs)}")
        Ms = [t.M for t in tables]
        self.M = Ms[0] if len(set(Ms)) == 1 else None       # one panel count: the index is row * M + k
        self.Mrow = np.concatenate([np.full(t.coef.shape[0], t.M, dtype=np.intp) for t in tables])
        sizes = np.concatenate([[0], np.cumsum([t.coef.shape[0] * t.M for t in tables])[:-1]])
        self.off = np.concatenate([o + np.arange(t.coef.shape[0], dtype=np.intp) * t.M for o, t in zip(sizes, tables)])
        self.C = np.ascontiguousarray(np.concatenate(
            [t.coef.transpose(2, 0, 1).reshape(t.coef.shape[2], -1) for t in tables], axis=1))

    def __call__(self, row, t):
        if self.M is not None:
            M, base = self.M, row * self.M
        else:
            M, base = self.Mrow[row], self.off[row]
        tau = (t - np.floor(t)) * M
        k = np.minimum(tau.astype(np.intp), M - 1)
        x = 2 * (tau - k) - 1
        G = self.C[:, base + k]
        b1 = np.zeros_like(x)
        b2 = np.zeros_like(x)
        x2 = 2 * x
        for j in range(G.shape[0] - 1, 0, -1):
            b1, b2 = G[j] + x2 * b1 - b2, b1
        return G[0] + x * b1 - b2


class _Flappings:
    """The prescribed flapping: V_n(t) of the followers and V_{n-1}(t_n) of their upstream neighbours.

    :class:`~flapping_formations.Flapping` objects (Fourier series) are evaluated as they are,
    once per distinct object; a :class:`~flapping_formations.SeparationFlapping` is tabulated
    as in the serial path (:class:`~flapping_formations.numerics.tables.PeriodicTable`).
    """

    def __init__(self, leader, flapping, N):
        M = N - 1
        if isinstance(flapping, SeparationFlapping):
            pre = PrescribedTable(leader, flapping, N)
            self.error = pre.error
            tab = FastTable(pre.table)
            rows = np.array([pre._table_row[n] for n in range(N)])
            self.table, self.rows_self, self.rows_up = pre.table, rows[1:], rows[:-1]
            self.self_groups = [(lambda t, r=rows[1:]: tab(r[None, :], t[:, None]), slice(None))]
            self.up_groups = [(lambda s, r=rows[:-1]: tab(r[None, :], s), slice(None))]
            self.tabulated = True
            return
        seq = per_follower(flapping, M, is_item=lambda f: isinstance(f, Flapping), item="Flapping",
                           count_name="n_flyers - 1", expected="a Flapping (shared by every follower), a sequence "
                           "of n_flyers - 1 Flapping objects or a SeparationFlapping")
        self.error = 0.0
        self.tabulated = False
        ups = [leader.flapping] + seq[:-1]

        def groups(objs):
            out = {}
            for j, f in enumerate(objs):
                out.setdefault(id(f), (f, []))[1].append(j)
            return [(f, np.array(cols)) for f, cols in out.values()]
        self.self_groups = groups(seq)
        self.up_groups = groups(ups)

    def V_self(self, t, M):
        """V_n(t_b), n = 2..N, for member times t (A,): shape (A, M)."""
        if self.tabulated:
            return self.self_groups[0][0](t)
        out = np.empty((t.size, M))
        for f, cols in self.self_groups:
            out[:, cols] = f(t)[:, None]
        return out

    def V_up(self, S):
        """V_{n-1}(t_n) for the earlier times S (A, M)."""
        if self.tabulated:
            return self.up_groups[0][0](S)
        if len(self.up_groups) == 1:
            return self.up_groups[0][0](S)
        out = np.empty_like(S)
        for f, cols in self.up_groups:
            out[:, cols] = f(S[:, cols])
        return out


class _History:
    r"""Ragged per-member buffer of accepted steps' dense output of :math:`U_2..U_{N-1}`."""

    def __init__(self, B, n_comp, t_span, capacity=64):
        self.B, self.n = B, n_comp
        self.span = float(t_span) + 8.0            # > every queried time
        self.K = np.zeros(B, dtype=int)
        self._alloc(capacity)

    def _alloc(self, cap):
        self.cap = cap
        self.t0 = np.zeros((self.B, cap))
        self.h = np.ones((self.B, cap))
        self.y0 = np.zeros((self.B, cap, self.n))
        self.F = np.zeros((7, self.B, cap, self.n))
        self.keys = np.empty((self.B, cap))
        self._pad()

    def _pad(self):
        base = np.arange(self.B)[:, None] * (2 * self.span)
        self.keys[:] = base + self.span                  # unused slots sort after every query of their row
        used = np.arange(self.cap)[None, :] < self.K[:, None]
        self.keys[used] = (base + self.t0)[used]

    def _reshape(self, first, cap):
        """Keep steps first[b].. of each member, in a buffer of capacity ``cap``."""
        K_new = self.K - first
        idx = np.minimum(first[:, None] + np.arange(cap)[None, :], self.cap - 1)
        rows = np.arange(self.B)[:, None]
        t0, h, y0, F = self.t0[rows, idx], self.h[rows, idx], self.y0[rows, idx], self.F[:, rows, idx]
        self.K = K_new
        self.cap, self.t0, self.h, self.y0, self.F = cap, t0, h, y0, F
        self.keys = np.empty((self.B, cap))
        self._pad()

    def make_room(self, members, oldest_needed):
        """Ensure a free slot for ``members``, dropping steps that end before ``oldest_needed`` (shape (B,))."""
        if np.all(self.K[members] < self.cap):
            return
        ends = self.t0 + self.h
        used = np.arange(self.cap)[None, :] < self.K[:, None]
        first = np.sum(used & (ends < oldest_needed[:, None]), axis=1)
        first = np.minimum(first, np.maximum(self.K - 1, 0))
        need = int(np.max(self.K - first)) + 1
        cap = self.cap if need <= (3 * self.cap) // 4 else 2 * self.cap
        self._reshape(first, cap)

    def append(self, members, t_old, h, y_old, F):
        """Append one step for each of ``members``: y_old (A, n), F (7, A, n)."""
        k = self.K[members]
        self.t0[members, k] = t_old
        self.h[members, k] = h
        self.y0[members, k] = y_old
        self.F[:, members, k] = F
        self.keys[members, k] = members * (2 * self.span) + t_old
        self.K[members] = k + 1

    def value(self, b, c, s):
        """Component ``c[i]`` of member ``b[i]`` at time ``s[i]`` (within the member's accepted steps)."""
        flat = np.searchsorted(self.keys.ravel(), b * (2 * self.span) + s, side="right") - 1
        k = np.clip(flat - b * self.cap, 0, np.maximum(self.K[b] - 1, 0))
        th = (s - self.t0[b, k]) / self.h[b, k]
        Fq = self.F[:, b, k, c]                            # (7, Q)
        y = np.zeros_like(s)
        for i in range(6, -1, -1):
            y += Fq[i]
            y *= th if (6 - i) % 2 == 0 else (1.0 - th)
        return y + self.y0[b, k, c]


def _dense_eval(F, y_old, th):
    """DOP853 dense output: F (7, ...), y_old (...), th broadcasting against y_old."""
    y = np.zeros(np.broadcast(y_old, th).shape)
    for i in range(6, -1, -1):
        y += F[i]
        y *= th if (6 - i) % 2 == 0 else (1.0 - th)
    return y + y_old


# -- the batched integrator ------------------------------------------------------------
def simulate_batch(leader: Leader, flapping, n_flyers: int, t_end, *, gaps=1.0, U0=None, chi=1.0,
                   d_break=None, n_members: int | None = None, t_eval=None, rtol: float = 1e-10,
                   atol: float = 1e-12, collision_gap: float = 1e-9,
                   step_fraction: float = 0.5, noise=None) -> BatchResult:
    r"""Integrate B independent runs of one formation together (see the module docstring).

    Parameters
    ----------
    leader : Leader
        The common leader (its periodic orbit is flyer 1 of every member); every flyer obeys
        ``leader.model`` (per-flyer :math:`\gamma`, drag exponent, wake kernel).
    flapping : Flapping, sequence of N-1 Flapping, or SeparationFlapping
        The followers' prescribed flapping, common to all members.
    n_flyers : int
        N >= 2.
    t_end : float
        Final time (periods), > 0.
    gaps, U0 : float or array
        Initial gaps :math:`d_n(0)` and follower speeds (default :math:`U_1(0)`): a scalar,
        one value per follower (shape (N-1,)), one per member (shape (B,)) or shape (B, N-1).
    chi : float or array of shape (B,)
        Wake decay :math:`\chi` per member.
    d_break : float or array of shape (B,), optional
        Break-up gap: a member stops when one of its gaps reaches it (default: never).
    n_members : int, optional
        B, when no argument has a member axis (all members then start alike).
    t_eval : array, optional
        Sample times in [0, t_end] (default 20 per period).
    rtol, atol : float
        DOP853 tolerances per member, :math:`\mathrm{rtol}\in[10^{-13},10^{-3}]`, :math:`\mathrm{atol}\in[10^{-16},10^{-2}]`.
    collision_gap : float
        For n >= 3 a collision is declared once the gap is below this value (see the module docstring).
    noise : optional
        A perturbation added to the followers' flapping, member by member: an object with
        ``noise(times, members, followers)`` returning the perturbation of follower
        ``followers[j]`` (0 = flyer 2) of member ``members[i]`` at ``times[i, j]``, shape (A, k)
        (:class:`flapping_formations.beyond.robustness.FlappingNoise`).  It is felt both in the
        follower's own flapping and, at the earlier time, in the wake it leaves behind.

    Returns
    -------
    BatchResult
    """
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader; got {type(leader).__name__}")
    N = positive_int("n_flyers", n_flyers, minimum=2)
    M = N - 1
    t_end = duration("t_end", t_end)
    rtol = in_range("rtol", rtol, 1e-13, 1e-3)
    atol = in_range("atol", atol, 1e-16, 1e-2)
    collision_gap = positive("collision_gap", collision_gap)
    step_fraction = in_range("step_fraction", step_fraction, 1e-3, 0.9)
    shapes = [np.shape(v) for v in (gaps, U0, chi, d_break) if v is not None]
    B = None
    for name, v in (("gaps", gaps), ("U0", U0)):
        sh = np.shape(v)
        if len(sh) == 2 or (len(sh) == 1 and sh[0] != M):
            B = sh[0]
            break
    for v in (chi, d_break):
        if v is not None and np.ndim(v) == 1:
            B = np.shape(v)[0] if B is None else B
    if n_members is not None:
        nb = positive_int("n_members", n_members)
        if B is not None and B != nb:
            raise ValueError(f"n_members = {nb} contradicts the member axis of the arguments (length {B}); "
                             f"shapes {shapes}")
        B = nb
    B = 1 if B is None else B
    if noise is not None:
        if not callable(noise):
            raise ValueError(f"noise must be callable as noise(times, members, followers) (e.g. a FlappingNoise); "
                             f"got {type(noise).__name__}")
        nb, nf = getattr(noise, "n_members", B), getattr(noise, "n_followers", M)
        if nb != B or nf < M:
            raise ValueError(f"noise has {nb} members and {nf} followers; this batch needs {B} members and "
                             f"{M} followers (n_flyers - 1)")
    g0 = _members("gaps", gaps, B, M, 1.0, 0.0, GAP_RANGE[1])
    u0 = _members("U0", U0, B, M, leader.U0, 0.0, SPEED_MAX)
    chi_b = _per_member("chi", chi, B, CHI_RANGE[0], CHI_RANGE[1])
    if isinstance(flapping, SeparationFlapping):
        flapping.check_run(g0, chi_b)
    if d_break is None:
        gmax = np.full(B, np.inf)
    else:
        gmax = _per_member("d_break", d_break, B)
        if np.any(gmax <= np.max(g0, axis=1)):
            raise ValueError(f"d_break must exceed every initial gap of its member; got {d_break!r}")
    if t_eval is None:
        t_eval = np.linspace(0.0, t_end, int(round(20 * t_end)) + 1)
    t_eval = real_array("t_eval", t_eval)
    if t_eval.ndim != 1 or t_eval.size == 0 or np.any(np.diff(t_eval) <= 0) or t_eval[0] < 0 \
            or t_eval[-1] > t_end:
        raise ValueError(f"t_eval must be increasing times in [0, t_end = {t_end:g}]")
    mdl = leader.model
    gam = mdl.gammas(N)[1:]                          # followers' gamma, shape (M,)
    flap = _Flappings(leader, flapping, N)
    hist = _History(B, max(M - 1, 1), t_end)
    counters = {"evals": 0}

    LT = LeaderTable(leader)                        # the leader's orbit tabulated (error ~1e-15)
    LTf = FastTable(LT.table)
    kern = {"mem": None, "k": None}

    def U_leader(s):
        return LTf(1, s)

    if flap.tabulated:
        # V_n(t), V_{n-1}(t_n) and U_1(t_n) in one evaluation of both tables (bit-identical to three)
        JT = FastTable([flap.table, LT.table])
        row_U1 = flap.table.coef.shape[0] + 1

    def X_leader(t):
        return LT.Ubar * t + LTf(0, t)

    def kernel(mem):
        if kern["mem"] is not mem:
            kern["mem"], kern["k"] = mem, mdl.kernel(chi_b[mem][:, None], checked=False)
        return kern["k"]

    def rhs(t, Y, mem):
        """Y (A, 3, M) = (X, U, t_n) of followers 2..N of members ``mem``; t (A,)."""
        A = mem.size
        counters["evals"] += A
        U, S = Y[:, 1], Y[:, 2]
        Uup = np.empty_like(S)
        past = S <= 0.0
        past[:, 0] = True                                  # flyer 2 follows the leader itself
        if flap.tabulated:
            Sp = S[past]
            n1 = A * M
            v = JT(np.concatenate([np.broadcast_to(flap.rows_self, (A, M)).ravel(),
                                   np.broadcast_to(flap.rows_up, (A, M)).ravel(), np.full(Sp.size, row_U1)]),
                   np.concatenate([np.repeat(t, M), S.ravel(), Sp]))
            Vn, Vup = v[:n1].reshape(A, M), v[n1:2 * n1].reshape(A, M)
            Uup[past] = v[2 * n1:]
        else:
            Uup[past] = U_leader(S[past])
            Vn = flap.V_self(t, M)
            Vup = flap.V_up(S)
        fut = ~past
        if fut.any():
            bi, ci = np.nonzero(fut)
            Uup[fut] = hist.value(mem[bi], ci - 1, S[fut])
        if noise is not None:
            if M > 1:                                      # own and upstream perturbations in one call
                nz = noise(np.concatenate([np.broadcast_to(t[:, None], (A, M)), S[:, 1:]], axis=1), mem,
                           np.concatenate([np.arange(M), np.arange(M - 1)]))
                Vn = Vn + nz[:, :M]
                Vup = Vup.copy()
                Vup[:, 1:] += nz[:, M:]
            else:
                Vn = Vn + noise(np.broadcast_to(t[:, None], (A, M)), mem, np.arange(M))
        dU = mdl.follower_rhs(gam[None, :], U, Vn, Vup, t[:, None] - S, kernel(mem))
        return np.stack([U, dU, U / Uup], axis=1)

    def nrm(x):
        return np.sqrt(np.mean(x * x, axis=(1, 2)))

    start = time.perf_counter()
    s0 = leader.X_inv(-g0)                                # t_n(0): X_{n-1}(t_n) = X_n(0) in the rigid past
    offsets = np.cumsum(g0, axis=1)
    Y = np.stack([-offsets, u0, s0], axis=1)              # (B, 3, M)
    t = np.zeros(B)
    allm = np.arange(B)
    f = rhs(t, Y, allm)
    # initial step (Hairer, Norsett & Wanner; scipy's select_initial_step), per member
    sc = atol + np.abs(Y) * rtol
    d0, d1 = nrm(Y / sc), nrm(f / sc)
    h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / np.maximum(d1, 1e-300))
    h0 = np.minimum(h0, t_end)
    f1 = rhs(t + h0, Y + h0[:, None, None] * f, allm)
    d2 = nrm((f1 - f) / sc) / h0
    h1 = np.where((d1 <= 1e-15) & (d2 <= 1e-15), np.maximum(1e-6, h0 * 1e-3),
                  (0.01 / np.maximum(np.maximum(d1, d2), 1e-300)) ** (1.0 / 8.0))
    h = np.minimum(100 * h0, h1)

    n_t = t_eval.size
    XS = np.full((B, M, n_t), np.nan)
    US = np.full((B, M, n_t), np.nan)
    ptr = np.zeros(B, dtype=int)
    at0 = t_eval[0] == 0.0
    if at0:
        XS[:, :, 0], US[:, :, 0] = Y[:, 0], Y[:, 1]
        ptr[:] = 1
    status = np.zeros(B, dtype=np.int8)
    ev_t = np.full(B, np.nan)
    ev_n = np.zeros(B, dtype=int)
    t_reached = np.zeros(B)
    n_acc = np.zeros(B, dtype=int)
    n_rej = np.zeros(B, dtype=int)
    rejected = np.zeros(B, dtype=bool)
    active = allm.copy()
    iterations = 0
    K = np.empty((_dc.N_STAGES_EXTENDED, B, 3, M))

    def samples(mem, t_old, hh, Fd, y_old, t_cut):
        """Fill the sample times in (t_old, t_cut] of members ``mem`` from their step's dense output."""
        loc = np.arange(mem.size)
        while True:
            p = ptr[mem]
            sel = p < n_t
            sel[sel] = t_eval[p[sel]] <= t_cut[sel]
            if not sel.any():
                return
            li, mi = loc[sel], mem[sel]
            th = (t_eval[p[sel]] - t_old[li]) / hh[li]
            yy = _dense_eval(Fd[:, li, :2], y_old[li, :2], th[:, None, None])
            XS[mi, :, p[sel]] = yy[:, 0]
            US[mi, :, p[sel]] = yy[:, 1]
            ptr[mi] += 1

    while active.size:
        iterations += 1
        a = active
        A = a.size
        ta, ya, fa = t[a], Y[a], f[a]
        # method of steps: t_n (n >= 3) must not pass the member's own time within the step
        if M > 1:
            Sd = fa[:, 2, 1:]
            lag = ta[:, None] - ya[:, 2, 1:]
            cap = step_fraction * np.min(np.where(Sd > 0, lag / np.where(Sd > 0, Sd, 1.0), np.inf), axis=1)
        else:
            cap = np.full(A, np.inf)
        left = t_end - ta
        ha = np.minimum(np.minimum(h[a], cap), left)
        last = ha >= left
        min_step = 10 * np.abs(np.nextafter(ta, np.inf) - ta)
        if np.any(ha < min_step):
            b = int(a[np.argmax(ha < min_step)])
            raise RuntimeError(f"batched integration: member {b} needs a step below the round-off of t = "
                               f"{t[b]:.6g} (gaps {g0[b].tolist()}); loosen rtol or check its inputs")
        Ka = K[:, :A]
        Ka[0] = fa
        hh = ha[:, None, None]
        for s in range(1, _NS):
            dy = np.tensordot(_A[s, :s], Ka[:s], axes=1) * hh
            Ka[s] = rhs(ta + _C[s] * ha, ya + dy, a)
        y_new = ya + hh * np.tensordot(_B, Ka[:_NS], axes=1)
        t_new = np.where(last, t_end, ta + ha)
        Ka[_NS] = rhs(t_new, y_new, a)
        scale = atol + np.maximum(np.abs(ya), np.abs(y_new)) * rtol
        e5 = np.sum((np.tensordot(_E5, Ka[:_NS + 1], axes=1) / scale) ** 2, axis=(1, 2))
        e3 = np.sum((np.tensordot(_E3, Ka[:_NS + 1], axes=1) / scale) ** 2, axis=(1, 2))
        den = e5 + 0.01 * e3
        err = np.where(den > 0, ha * e5 / np.sqrt(np.where(den > 0, den, 1.0) * 3 * M), 0.0)
        with np.errstate(divide="ignore"):
            grow = np.where(err == 0, _MAX_FACTOR, np.minimum(_MAX_FACTOR, _SAFETY * err ** _ERR_EXP))
        ok = err < 1
        grow = np.where(rejected[a], np.minimum(1.0, grow), grow)
        shrink = np.maximum(_MIN_FACTOR, _SAFETY * np.where(err > 0, err, 1.0) ** _ERR_EXP)
        h[a] = ha * np.where(ok, grow, shrink)
        rejected[a] = ~ok
        n_rej[a[~ok]] += 1
        if not ok.any():
            continue
        # accepted members: dense output (3 extra stages), history, samples, events
        li = np.flatnonzero(ok)
        acc = a[li]
        Kc = Ka[:, li]
        ho, hk = ha[li], hh[li]
        yo, yn, to, tn = ya[li], y_new[li], ta[li], t_new[li]
        dense = {}

        def dense_output():
            """The step's dense output (three extra stages), computed once and only when it is read."""
            if not dense:
                for s, (aa, c) in enumerate(zip(_A_EXTRA, _C_EXTRA), start=_NS + 1):
                    dy = np.tensordot(aa[:s], Kc[:s], axes=1) * hk
                    Kc[s] = rhs(to + c * ho, yo + dy, acc)
                dY = yn - yo
                F = np.empty((7,) + yo.shape)
                F[0] = dY
                F[1] = hk * Kc[0] - dY
                F[2] = 2 * dY - hk * (Kc[_NS] + Kc[0])
                F[3:] = hk[None] * np.tensordot(_D, Kc, axes=1)
                dense["F"] = F
            return dense["F"]
        if M > 1:                                  # the history of U_2..U_{N-1} is read by the flyers behind
            dense_output()
        n_acc[acc] += 1
        # events: collision (gap <= 0), the floor for n >= 3, break-up (gap >= d_break)
        X1 = X_leader(tn)
        up = np.concatenate([X1[:, None], yn[:, 0, :-1]], axis=1)
        gap = up - yn[:, 0]
        t_ev = np.full(acc.size, np.inf)
        n_ev = np.zeros(acc.size, dtype=int)
        k_ev = np.zeros(acc.size, dtype=np.int8)
        cross_c = gap <= 0
        cross_s = gap >= gmax[acc][:, None]
        for kind, cross, level in ((_COLLISION, cross_c, np.zeros(acc.size)),
                                   (_BREAK_UP, cross_s, gmax[acc])):
            if not cross.any():
                continue
            i, c = np.nonzero(cross)
            Fd = dense_output()
            lo, hi = np.zeros(i.size), np.ones(i.size)
            for _ in range(60):                     # bisection in the step's dense output
                mid = 0.5 * (lo + hi)
                tm = to[i] + mid * ho[i]
                Xn = _dense_eval(Fd[:, i, 0, c], yo[i, 0, c], mid)
                Xu = np.where(c == 0, X_leader(tm),
                              _dense_eval(Fd[:, i, 0, np.maximum(c - 1, 0)], yo[i, 0, np.maximum(c - 1, 0)], mid))
                g = Xu - Xn - level[i]
                inside = (g > 0) if kind == _COLLISION else (g < 0)
                lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
            te = to[i] + hi * ho[i]
            for j in np.argsort(-te):                # keep each member's earliest crossing
                if te[j] < t_ev[i[j]]:
                    t_ev[i[j]], n_ev[i[j]], k_ev[i[j]] = te[j], c[j] + 2, kind
        if M > 1:
            # the floor: the gap, or the delay's image U_{n-1} (t - t_n) of it (integrated separately,
            # so the two reach zero a round-off apart), below collision_gap
            near = np.minimum(gap[:, 1:], yn[:, 1, :-1] * (tn[:, None] - yn[:, 2, 1:]))
            floor = (gap[:, 1:] > 0) & (near <= collision_gap)
            for i, c in zip(*np.nonzero(floor)):
                dv = yn[i, 1, c + 1] - yn[i, 1, c]
                te = tn[i] + gap[i, c + 1] / dv if dv > 0 else tn[i]
                if te < t_ev[i]:
                    t_ev[i], n_ev[i], k_ev[i] = te, c + 3, _COLLISION
        ended = np.isfinite(t_ev)
        t_cut = np.where(ended, np.minimum(t_ev, tn), tn)
        p = ptr[acc]
        if np.any(t_eval[np.minimum(p, n_t - 1)][p < n_t] <= t_cut[p < n_t]):   # a sample in this step
            samples(acc, to, ho, dense_output(), yo, t_cut)
        t[acc] = np.where(ended, np.minimum(t_ev, tn), tn)
        Y[acc] = yn
        f[acc] = Kc[_NS]
        if M > 1:
            oldest = np.where(Y[:, 2, 1:] > 0, Y[:, 2, 1:], 0.0).min(axis=1)
            hist.make_room(acc, oldest)
            hist.append(acc, to, ho, yo[:, 1, :M - 1], dense_output()[:, :, 1, :M - 1])
        done = ended | (tn >= t_end)
        e = acc[ended]
        status[e], ev_t[e], ev_n[e] = k_ev[ended], t_ev[ended], n_ev[ended]
        t_reached[acc[done]] = np.where(ended, t_ev, tn)[done]
        if done.any():
            active = np.setdiff1d(active, acc[done], assume_unique=True)
    wall = time.perf_counter() - start

    X1 = X_leader(t_eval)
    up = np.concatenate([np.broadcast_to(X1, (B, 1, n_t)), XS[:, :-1]], axis=1)
    gaps_out = up - XS
    for arr in (t_eval, gaps_out, US, status, ev_t, ev_n, t_reached, g0, u0, chi_b, gmax, n_acc, n_rej):
        arr.setflags(write=False)
    return BatchResult(t=t_eval, gaps=gaps_out, U=US, status=status, event_time=ev_t, event_flyer=ev_n,
                       t_end=t_reached, initial_gaps=g0, initial_speeds=u0, chi=chi_b, d_break=gmax,
                       n_steps=n_acc, n_rejected=n_rej, n_iterations=iterations,
                       member_evaluations=counters["evals"], wall_time=wall, rtol=rtol, atol=atol)
