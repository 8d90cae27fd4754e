r"""Long chains: the emergent lattice of passive flyers, its flonons, and whole-chain runs.

A *passive* chain: every follower flaps :math:`V_n=\cos2\pi t` behind the free leader (the
experiments' set-up), so its gap is not imposed but emerges.  Flyer :math:`n` obeys the
delay form of the model (the paper's eq. for :math:`(X_n,U_n,t_n)`),

.. math::
    \dot X_n&=U_n,\qquad \dot t_n=\frac{U_n(t)}{U_{n-1}(t_n)},\\
    \dot U_n&=\gamma_n\big(T(B_n)-D(U_n)\big),\qquad B_n=V_n(t)-V_{n-1}(t_n)e^{-(t-t_n)/\chi},

which needs the upstream flyer only at the earlier time :math:`t_n`.

Lattice
-------
Each follower has a periodic orbit behind the periodic orbit of the flyer ahead of it:
:math:`t_n(t+1)=t_n(t)+1`, :math:`U_n(t+1)=U_n(t)`.  :func:`passive_lattice` finds them one after
another by Newton shooting over one period (two unknowns, :math:`t_n(0)` and :math:`U_n(0)`),
with the fixed-step RK4 scheme of the runs below and the upstream orbit as a periodic cubic
Hermite table on the same grid; the orbit found is therefore a fixed point of the scheme
itself, and an unperturbed run stays on it to round-off.

Runs
----
:func:`chain_run` integrates all flyers together on the chain engine
(:func:`~flapping_formations.solvers.chain.run_chains`: vectorised over flyers; classical RK4 with
``steps_per_period`` steps; the history :math:`t\le0` is the lattice, optionally shifted, and
every lookup at :math:`t_n<t-h` reads the stored grid by cubic Hermite interpolation, whose
derivative data are the stored speeds and accelerations).  The leader is prescribed exactly.
A flyer whose gap reaches 0 (collision) or twice its lattice mean (break-up) ends the run for
itself and everyone behind it.

Wave theory
-----------
About the lattice, a position perturbation :math:`x_n` of follower :math:`n` changes only the
earlier time, :math:`\delta t_n=(x_n(t)-x_{n-1}(t_n))/U_{n-1}(t_n)`, so

.. math:: \ddot x_n+c(t)\dot x_n+k(t)x_n=k(t)\,x_{n-1}(t-\Delta(t)),

with the *same* coefficient :math:`k` on both sides (a rigid translation of the chain is
neutral).  Gap perturbations :math:`\delta d_n=x_{n-1}-x_n` obey the same relation.
:func:`wave_transfer` gives the period-averaged (constant coefficient) transfer
:math:`H(\omega)` (derived in :mod:`flapping_formations.symbolic.chains`) and the exact
transfer of the periodic coefficients, the harmonic transfer matrix of
:func:`harmonic_transfer`, whose spectral radius at Floquet frequency :math:`\omega` is the
growth factor per flyer of a wave with that frequency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..numerics.validate import check_steps, duration, grid, in_range, positive, positive_int
from ..model.laws import check_gap, check_gaps, check_chi
from ..model.equations import GAMMA_RANGE
from ..model.leader import Leader
from ..numerics.hermite import hermite
from ..numerics.roots import newton_system
from ..solvers.fixed_step import period_rk4
from ..numerics.fourier import FourierRows
from ..solvers.chain import ChainStack, run_chains

__all__ = ["Lattice", "passive_lattice", "separation_lattice", "ChainRun", "chain_run", "chain_runs",
           "WaveTransfer", "harmonic_transfer", "wave_transfer", "linear_peaks", "passive_branches", "BranchSurvey",
           "branch_survey", "HeterogeneousGrowth", "heterogeneous_growth", "SeparationScan", "separation_scan",
           "run_gaps"]


# --------------------------------------------------------------------------------------------
# flapping evaluators: V(rows, t) for arrays of rows (0-based flyer index) and times
# --------------------------------------------------------------------------------------------
class _Cosines:
    """V_n(t) = a_n cos(2 pi t) (passive flapping, a_n = +-1)."""

    def __init__(self, amplitudes):
        self.a = np.asarray(amplitudes, dtype=float)

    def __call__(self, rows, t):
        return self.a[rows] * np.cos(2 * np.pi * t)

    def derivative(self, rows, t):
        return -2 * np.pi * self.a[rows] * np.sin(2 * np.pi * t)


# --------------------------------------------------------------------------------------------
# the lattice
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Lattice:
    r"""Periodic state of a whole chain on the grid :math:`t_k=k/M`, k = 0..M-1 (immutable).

    Attributes
    ----------
    gamma, chi : float
    n_flyers : int
        N, leader included (row 0).
    steps_per_period : int
        M.
    mean_speed : float
        :math:`\bar U`, the same for every flyer.
    P, U, dU : ndarray, shape (N, M)
        :math:`X_n(t_k)-\bar Ut_k`, :math:`U_n(t_k)`, :math:`\dot U_n(t_k)`.
    lag : ndarray, shape (N, M)
        :math:`t_k-t_n(t_k)` (row 0 unused, zero).
    gap : ndarray, shape (N, M)
        :math:`d_n(t_k)=X_{n-1}-X_n` (row 0 zero).
    mean_gap : ndarray, shape (N,)
    multipliers : ndarray of complex, shape (N, 2)
        Floquet multipliers of each follower's own period map (upstream held on its orbit).
    residual : ndarray, shape (N,)
        Closing error of each shooting.
    kind : str
        ``"passive"`` or ``"separation"``.
    gammas : ndarray, shape (N,)
        :math:`\gamma_n` of every flyer (from the leader's model).
    """

    gamma: float
    chi: float
    n_flyers: int
    steps_per_period: int
    mean_speed: float
    P: np.ndarray
    U: np.ndarray
    dU: np.ndarray
    lag: np.ndarray
    gap: np.ndarray
    mean_gap: np.ndarray
    multipliers: np.ndarray
    residual: np.ndarray
    kind: str
    gammas: np.ndarray
    flapping: object = field(repr=False)
    leader: Leader = field(repr=False)

    def _periodic(self, table, rows, t, dtable):
        M = self.steps_per_period
        h = 1.0 / M
        x = (t - np.floor(t)) * M
        j = np.minimum(np.floor(x).astype(int), M - 1)
        s = x - j
        j1 = (j + 1) % M
        return hermite(table[rows, j], table[rows, j1], dtable[rows, j], dtable[rows, j1], h, s)

    def X(self, rows, t):
        """Positions of the flyers ``rows`` (0-based) at times ``t`` on the lattice."""
        return self.mean_speed * t + self._periodic(self.P, rows, t, self.U - self.mean_speed)

    def speed(self, rows, t):
        return self._periodic(self.U, rows, t, self.dU)

    @property
    def max_abs(self):
        """Largest multiplier modulus of each follower's own block, shape (N - 1,)."""
        return np.max(np.abs(self.multipliers[1:]), axis=1)


def _up_X(P, U, Ub, M, tau):
    """Position of the upstream flyer at the times ``tau`` (periodic Hermite table, vectorised)."""
    h = 1.0 / M
    x = (tau - np.floor(tau)) * M
    j = np.minimum(np.floor(x).astype(int), M - 1)
    f = x - j
    j1 = (j + 1) % M
    return Ub * tau + hermite(P[j], P[j1], U[j] - Ub, U[j1] - Ub, h, f)


def _check_leader(leader):
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    return leader


def _leader_rows(leader, M):
    tg = np.arange(M) / M
    return leader.X(tg) - leader.mean_speed * tg, leader.U(tg), leader.dU(tg)


def _averaged_spacing(model, chi, sign):
    """Smallest delay whose period-mean interaction thrust vanishes with a restoring slope (numerical)."""
    roots = _averaged_spacings(model, chi, sign, 3.0)
    if not roots:
        raise ValueError(f"no restoring spacing below 3 for chi = {chi:g}; pass d_guess")
    return roots[0]


def _averaged_spacings(model, chi, sign, d_max):
    """Every delay below ``d_max`` whose period-mean interaction thrust vanishes with a restoring slope."""
    t = (np.arange(256) + 0.5) / 256
    D = np.linspace(1e-3, d_max, int(round(1000 * d_max)))
    B = model.relative_flapping(sign * np.cos(2 * np.pi * t)[None], np.cos(2 * np.pi * (t[None] - D[:, None])), model.kernel(chi)(D[:, None]))
    solo = np.mean(model.thrust(np.cos(2 * np.pi * t)))
    f = np.mean(model.thrust(B), axis=1) - solo   # mean thrust minus the solo flyer's
    idx = np.flatnonzero((f[:-1] > 0) & (f[1:] <= 0) | (f[:-1] < 0) & (f[1:] >= 0))
    # more thrust when further back: restoring
    return [float(D[i] - f[i] * (D[i + 1] - D[i]) / (f[i + 1] - f[i])) for i in idx if f[i + 1] > f[i]]


_LATTICES: dict = {}          # (leader, arguments) -> Lattice: the last few lattices computed (immutable)


def passive_lattice(leader: Leader, chi, n_flyers, *, d_guess=None, amplitudes=None, gammas=None,
                    steps_per_period: int = 200, tol: float = 1e-12) -> Lattice:
    r"""The emergent lattice of a passive chain: every follower's periodic orbit, by shooting.

    Parameters
    ----------
    leader : Leader
        Solved leader (its flapping :math:`V_1`).
    chi : float
        Wake persistence, > 0.
    n_flyers : int
        N >= 2, leader included.
    d_guess : float, optional
        Gap from which Newton starts for flyer 2; default the smallest restoring root of the
        averaged in-phase condition (:func:`flapping_formations.equilibrium_spacings`).
        Flyer n > 2 starts from flyer n - 1's orbit.
    amplitudes : array, shape (N,), optional
        :math:`V_n=a_n\cos2\pi t` with :math:`0.1\le|a_n|\le10`; default all +1 (row 0 must be
        +1, the leader's flapping).  Unequal amplitudes give a heterogeneous chain's own lattice.
    gammas : array, shape (N,), optional
        Every flyer's :math:`\gamma_n` (row 0 the leader's); default the leader's model.
    steps_per_period : int
        M, RK4 steps per period (also the table grid), >= 40.
    tol : float
        Newton stops when both closing residuals are below ``tol``.

    Returns
    -------
    Lattice
    """
    _check_leader(leader)
    # the same lattice is asked for again (by a chapter and by the ensembles it runs): it is immutable,
    # and a leader from solve_leader is one object per model, so the result is kept for equal arguments
    try:
        key = (leader, float(chi), n_flyers, d_guess, None if amplitudes is None else
               tuple(np.asarray(amplitudes, dtype=float).ravel().tolist()), None if gammas is None else
               tuple(np.asarray(gammas, dtype=float).ravel().tolist()), steps_per_period, float(tol))
        hash(key)
    except (TypeError, ValueError):
        key = None
    if key is not None and key in _LATTICES:
        return _LATTICES[key]
    lat = _passive_lattice(leader, chi, n_flyers, d_guess, amplitudes, gammas, steps_per_period, tol)
    if key is not None:
        if len(_LATTICES) >= 16:
            _LATTICES.pop(next(iter(_LATTICES)))
        _LATTICES[key] = lat
    return lat


def _shoot(accel, M, a_own, a_up, up, guess, tol, flyer):
    r"""Shooting for one follower's periodic orbit: :math:`(t_n(0), U_n(0))` closing one period of
    :func:`~flapping_formations.solvers.fixed_step.period_rk4`, by
    :func:`~flapping_formations.numerics.roots.newton_system` with a finite-difference Jacobian.

    Returns the root, the period run from it, and the last Jacobian evaluated (at the previous
    iterate; at the root when the guess already closes): ``J + I`` is the monodromy matrix.
    """
    eps = 1e-7
    seen = {"calls": 0, "J": None}

    def residual(z):
        seen["calls"] += 1
        try:
            base = seen["base"] = period_rk4(accel, M, a_own, a_up, up, z[0], z[1])
        except (ArithmeticError, ValueError):     # Newton left every orbit (e.g. a negative wake age)
            raise RuntimeError(f"passive lattice: shooting for flyer {flyer} diverged (iteration "
                               f"{seen['calls'] - 1}); try another d_guess, or flyers closer to their neighbours") from None

        def jacobian():
            p1 = period_rk4(accel, M, a_own, a_up, up, z[0] + eps, z[1])
            p2 = period_rk4(accel, M, a_own, a_up, up, z[0], z[1] + eps)
            seen["J"] = np.array([[p1[0][M] - eps - base[0][M], p2[0][M] - base[0][M]],
                                  [p1[1][M] - base[1][M], p2[1][M] - eps - base[1][M]]]) / eps
            return seen["J"]
        return np.array([base[0][M] - z[0] - 1.0, base[1][M] - z[1]]), jacobian

    z = newton_system(residual, guess, tol=tol, max_iter=30, what=f"passive lattice: shooting for flyer {flyer}",
                      hint="try another d_guess or more steps_per_period")
    if seen["J"] is None:                         # the guess closed at once: the Jacobian there
        residual(z)[1]()
    return z, seen["base"], seen["J"]


def _passive_lattice(leader, chi, n_flyers, d_guess, amplitudes, gammas, steps_per_period, tol):
    chi = check_chi("chi", chi)
    N = positive_int("n_flyers", n_flyers, minimum=2)
    M = positive_int("steps_per_period", steps_per_period, minimum=40, maximum=10**5)
    a = np.ones(N) if amplitudes is None else np.asarray(amplitudes, dtype=float)
    if a.shape != (N,) or not np.all(np.isfinite(a)) or not np.all((np.abs(a) >= 0.1) & (np.abs(a) <= 10)) \
            or a[0] != 1:
        raise ValueError(f"amplitudes must be N = {N} finite values with 0.1 <= |a_n| <= 10, the leader's a_1 = 1; "
                         f"got {amplitudes!r}")
    flap = _Cosines(a)
    if d_guess is None:
        d_guess = _averaged_spacing(leader.model, chi, a[1] * a[0])
    d_guess = check_gap("d_guess", d_guess)
    g, Ub = leader.gamma, leader.mean_speed
    model = leader.model
    gam = model.gammas(N)                  # per-flyer gamma if the model has one
    if gammas is not None:
        gam = np.array(gammas, dtype=float)
        if gam.shape != (N,) or not np.all(np.isfinite(gam)) or np.any(gam < GAMMA_RANGE[0]) \
                or np.any(gam > GAMMA_RANGE[1]) or abs(gam[0] - g) > 1e-12 * g:
            raise ValueError(f"gammas must be N = {N} values in [{GAMMA_RANGE[0]:g}, {GAMMA_RANGE[1]:g}], the first "
                             f"the leader's gamma = {g:g}; got {gammas!r}")
    kernel = model.kernel(chi)
    P, U, dU = (np.zeros((N, M)) for _ in range(3))
    lag, gap = np.zeros((N, M)), np.zeros((N, M))
    mult = np.zeros((N, 2), complex)
    res = np.zeros(N)
    P[0], U[0], dU[0] = _leader_rows(leader, M)
    tg = np.arange(M) / M
    guess = np.array([float(leader.X_inv(-d_guess)), leader.U0])
    converged_at = None
    for n in range(1, N):
        if converged_at is not None:           # orbit n-1 reproduces orbit n-2 to round-off: so will n
            P[n] = P[n - 1] - gap[n - 1]
            U[n], dU[n], lag[n], gap[n] = U[n - 1], dU[n - 1], lag[n - 1], gap[n - 1]
            res[n], mult[n] = res[n - 1], mult[n - 1]
            continue
        up = (P[n - 1].tolist(), U[n - 1].tolist(), dU[n - 1].tolist(), Ub)
        accel = model.scalar_follower(float(gam[n]), kernel)
        z, base, J = _shoot(accel, M, a[n], a[n - 1], up, guess, tol, n + 1)
        r = np.array([base[0][M] - z[0] - 1.0, base[1][M] - z[1]])
        res[n] = float(np.max(np.abs(r)))
        mult[n] = np.linalg.eigvals(J + np.eye(2))
        tau, Un, dUn = (np.array(v[:M]) for v in base)
        P[n] = _up_X(P[n - 1], U[n - 1], Ub, M, tau) - Ub * tg
        U[n], dU[n] = Un, dUn
        lag[n] = tg - tau
        gap[n] = P[n - 1] - P[n]
        if n >= 2 and max(np.max(np.abs(U[n] - U[n - 1])), np.max(np.abs(gap[n] - gap[n - 1]))) < 1e-14:
            converged_at = n
        guess = np.array([tau[0], Un[0]])
    mean_gap = gap.mean(axis=1)
    for arr in (P, U, dU, lag, gap, mean_gap, mult, res, gam):
        arr.setflags(write=False)
    return Lattice(g, chi, N, M, Ub, P, U, dU, lag, gap, mean_gap, mult, res, "passive", gam, flap, leader)


def separation_lattice(leader: Leader, d, chi, n_flyers, signs="in-phase", *, steps_per_period: int = 200,
                       k_max: int = 24) -> Lattice:
    r"""The constant-gap state of a separation-preserving chain as a :class:`Lattice`.

    Exact: :math:`X_n=X_1-(n-1)d`, :math:`U_n=U_1`, :math:`t_n=t_2(t)`; the flapping
    :math:`V_n` of :func:`flapping_formations.separation_flapping` enters as its first
    ``k_max`` harmonics (their truncation error is reported by the tests).
    ``multipliers`` are those of :func:`flapping_formations.chain_stability`.
    """
    from ..analysis.separation import separation_flapping
    from ..analysis.floquet import chain_stability
    _check_leader(leader)
    N = positive_int("n_flyers", n_flyers, minimum=2)
    M = positive_int("steps_per_period", steps_per_period, minimum=40, maximum=10**5)
    d, chi = check_gap("d", d), check_chi("chi", chi)
    sep = separation_flapping(leader, d, chi, N, signs)
    flap = FourierRows(sep.fourier(positive_int("k_max", k_max, minimum=1)))
    P0, U0, dU0 = _leader_rows(leader, M)
    n = np.arange(N)[:, None]
    tg = np.arange(M) / M
    P = P0[None] - n * d
    U = np.repeat(U0[None], N, axis=0)
    dU = np.repeat(dU0[None], N, axis=0)
    lag = np.where(n > 0, (tg - leader.earlier_time(tg, d))[None], 0.0)
    gap = np.where(n > 0, d, 0.0) * np.ones((1, M))
    cs = chain_stability(leader, d, chi, N, sep.signs)
    mult = np.zeros((N, 2), complex)
    mult[1:] = cs.multipliers
    out = [P, U, dU, lag, gap, gap.mean(axis=1), mult, np.zeros(N)]
    gam = leader.model.gammas(N)
    for arr in out + [gam]:
        arr.setflags(write=False)
    return Lattice(leader.gamma, chi, N, M, leader.mean_speed, *out, "separation", gam, flap, leader)


# --------------------------------------------------------------------------------------------
# runs
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ChainRun:
    r"""A perturbed run of a chain about its lattice (immutable).

    Attributes
    ----------
    epsilon : float
        Initial change of gap ``perturbed``: flyers ``perturbed``.. N start (and had moved)
        ``epsilon`` further back than on the lattice.
    t : ndarray, shape (n_samples,)
        Sample times.
    deviation : ndarray, shape (N - 1, n_samples)
        :math:`d_n(t)-d_n^{\rm lat}(t)`, n = 2..N (NaN after a flyer's run ended).
    peak : ndarray, shape (N - 1,)
        :math:`\max_t|d_n(t)-d_n^{\rm lat}(t)|` over the grid (all steps, not only samples).
    peak_time : ndarray, shape (N - 1,)
    n_intact : int
        Flyers (leader included) whose gaps stayed in (0, 2 mean gap) up to ``t_end``.
    event : tuple or None
        ``(time, flyer, kind)`` of the first failure along the chain, kind ``Outcome.COLLISION`` or ``Outcome.BREAK_UP`` (:class:`~flapping_formations.model.formation.Outcome`).
    steps : int
        RK4 steps taken.
    """

    epsilon: float
    perturbed: int
    t_end: float
    t: np.ndarray
    deviation: np.ndarray
    peak: np.ndarray
    peak_time: np.ndarray
    n_intact: int
    event: tuple | None
    steps: int

    def _window(self, window):
        a, b = (int(v) for v in window)
        if not 2 <= a < b <= self.peak.size + 1:
            raise ValueError(f"window must be two flyers 2 <= a < b <= N = {self.peak.size + 1}; got {window!r}")
        return a, b

    def growth(self, window) -> float:
        r"""Growth factor per flyer of the peak deviation between flyers ``window = (a, b)``,
        :math:`(\hat d_b/\hat d_a)^{1/(b-a)}` (NaN if either flyer's run ended)."""
        a, b = self._window(window)
        pa, pb = self.peak[a - 2], self.peak[b - 2]
        return float((pb / pa) ** (1.0 / (b - a))) if np.isfinite(pa) and np.isfinite(pb) and pa > 0 else math.nan

    def periods_per_flyer(self, window) -> float:
        """Periods the peak takes from one flyer to the next: least-squares slope of the peak times
        over flyers ``window = (a, b)`` (NaN if a flyer of the window has no peak)."""
        a, b = self._window(window)
        tp = self.peak_time[a - 2:b - 1]
        if not np.all(np.isfinite(tp)):
            return math.nan
        return float(np.polyfit(np.arange(a, b + 1), tp, 1)[0])


def _coefficients(flap, rows):
    """Fourier rows (one-sided, as :class:`FourierRows` stores them) of a flapping evaluator."""
    if isinstance(flap, _Cosines):
        c = np.zeros((len(rows), 2), complex)
        c[:, 1] = flap.a[rows]          # a cos 2 pi t = Re(a e^{2 pi i t})
        return c
    return flap.c[rows]


def _stack(runs, M, t_end, history, fleet=None):
    """The stacked chains of ``runs`` as the chain engine's problem (:class:`~flapping_formations.solvers.chain.ChainStack`)."""
    h = 1.0 / M
    n_steps = int(math.ceil(t_end * M - 1e-9))
    lags = [float(np.max(L.lag[1:N])) for L, eps, N, p in runs]
    if min(float(np.min(L.lag[1:N])) for L, eps, N, p in runs) < 2 * h:
        raise ValueError("a wake delay is shorter than two steps; increase steps_per_period")
    n_hist = int(math.ceil((max(lags) + 2.0) * M)) + 2
    total = n_hist + n_steps + 1
    tgrid = (np.arange(total) - n_hist) * h
    n_rows = sum(N for L, eps, N, p in runs)          # history rows: leader + followers per run
    Xh = np.zeros((n_rows, total))
    Uh = np.zeros((n_rows, total))
    dUh = np.zeros((n_rows, total))
    fol, up, g, chi, c_own, c_up, gl, mg, run_of, pos = ([] for _ in range(10))
    kmax = max(_coefficients(L.flapping, [0]).shape[1] for L, *_ in runs)
    base = 0
    past = slice(0, n_hist + 1)
    kk = (np.arange(n_hist + 1) - n_hist) % M
    for q, (L, eps, N, perturbed) in enumerate(runs):
        lead = L.leader
        Xh[base], Uh[base], dUh[base] = lead.X(tgrid), lead.U(tgrid), lead.dU(tgrid)
        tp = tgrid[past]
        shift = np.where(np.arange(N) >= perturbed - 1, -eps, 0.0)
        if history == "lattice":
            Xh[base + 1:base + N, past] = L.P[1:N][:, kk] + L.mean_speed * tp[None] + shift[1:, None]
            Uh[base + 1:base + N, past] = L.U[1:N][:, kk]
            dUh[base + 1:base + N, past] = L.dU[1:N][:, kk]
        else:
            offs = np.cumsum(np.concatenate([[0.0], L.mean_gap[1:N]])) - shift
            Xh[base + 1:base + N, past] = Xh[base, past][None] - offs[1:, None]
            Uh[base + 1:base + N, past] = Uh[base, past][None]
            dUh[base + 1:base + N, past] = dUh[base, past][None]
        c = _coefficients(L.flapping, np.arange(N))
        c = np.pad(c, ((0, 0), (0, kmax - c.shape[1])))
        gam_q = L.gammas
        if fleet is not None:                    # the run's own masses and amplitudes (followers)
            gam_q = np.concatenate([L.gammas[:1], fleet[q][0]])
            c = c * np.concatenate([[1.0], fleet[q][1]])[:, None]
        for n in range(1, N):
            fol.append(base + n)
            up.append(base + n - 1)
            c_own.append(c[n])
            c_up.append(c[n - 1])
            g.append(gam_q[n])
            chi.append(L.chi)
            gl.append(L.gap[n])
            mg.append(L.mean_gap[n])
            run_of.append(q)
            pos.append(n)
        base += N
    models = {(type(L.leader.model), L.leader.model.beta, L.leader.model.wake) for L, *_ in runs}
    if len(models) != 1:
        raise ValueError("all lattices of a stacked run must share the model's drag exponent and wake kernel")
    return ChainStack(M=M, n_steps=n_steps, n_hist=n_hist, tgrid=tgrid, Xh=Xh, Uh=Uh, dUh=dUh, fol=fol, up=up,
                      gamma=g, chi=chi, c_own=c_own, c_up=c_up, kmax=kmax, gap_lattice=gl, mean_gap=mg, run_of=run_of,
                      pos=pos, model=runs[0][0].leader.model)


def _integrate(runs, M, t_end, history, samples_per_period, gap_limits, fleet=None, control=None):
    """Run the stacked ``runs`` on the chain engine; ``control(S, runs)``, if given, returns the
    :class:`~flapping_formations.solvers.chain.ChainControl` of the stack (feedback flapping)."""
    S = _stack(runs, M, t_end, history, fleet)
    if control is not None:
        S.set_control(control(S, runs))
    h = S.h
    lag0 = np.concatenate([L.lag[1:N, 0] for L, eps, N, p in runs])
    t_s, dev, peak, peak_t, events = run_chains(S, lag0, len(runs), samples_per_period, gap_limits)
    out = []
    base = 0
    for q, (L, eps, N, perturbed) in enumerate(runs):
        sl = slice(base, base + N - 1)
        base += N - 1
        ev = events[q]
        arrs = [t_s.copy(), dev[sl].copy(), peak[sl].copy(), peak_t[sl].copy()]
        if ev is not None:                       # flyers behind the failed one: not meaningful
            arrs[2][ev[1] - 1:] = np.nan
            arrs[3][ev[1] - 1:] = np.nan
        for a in arrs:
            a.setflags(write=False)
        out.append(ChainRun(epsilon=eps, perturbed=perturbed, t_end=S.n_steps * h, t=arrs[0], deviation=arrs[1],
                            peak=arrs[2], peak_time=arrs[3], n_intact=N if ev is None else ev[1] - 1, event=ev,
                            steps=S.n_steps))
    if control is not None:
        return out, S
    return out


def _check_run(L, epsilon, n_flyers, perturbed):
    if not isinstance(L, Lattice):
        raise ValueError(f"lattice must be a Lattice; got {type(L).__name__}")
    N = L.n_flyers if n_flyers is None else positive_int("n_flyers", n_flyers, minimum=2)
    if N > L.n_flyers:
        raise ValueError(f"n_flyers must be <= the lattice's {L.n_flyers}; got {N}")
    perturbed = positive_int("perturbed", perturbed, minimum=2)
    if perturbed > N:
        raise ValueError(f"perturbed must be in [2, n_flyers = {N}]; got {perturbed}")
    g_min = float(np.min(L.mean_gap[1:N]))
    epsilon = in_range("epsilon", epsilon, -g_min, g_min)
    if abs(epsilon) >= g_min:
        raise ValueError(f"epsilon must be finite with |epsilon| < the smallest lattice gap "
                         f"{np.min(L.mean_gap[1:N]):.4g}; got {epsilon!r}")
    return (L, epsilon, N, perturbed)


def chain_run(lattice: Lattice, epsilon, t_end, *, n_flyers=None, perturbed: int = 2, samples_per_period: int = 10,
              history: str = "lattice", gap_limits=(0.0, 2.0)) -> ChainRun:
    r"""Run the chain of ``lattice`` (its first ``n_flyers``) with gap ``perturbed`` changed by ``epsilon``.

    Parameters
    ----------
    lattice : Lattice
    epsilon : float
        Initial change of the gap of flyer ``perturbed`` (every flyer behind it is moved with
        it), ``|epsilon|`` below the smallest lattice gap.
    t_end : float
        Periods, > 0.
    n_flyers : int, optional
        Use the first N flyers of the lattice (default all).
    perturbed : int
        2 <= perturbed <= N.
    samples_per_period : int
        Samples of the deviations per period in the result.
    history : {"lattice", "rigid"}
        For t <= 0 every follower moved on its (shifted) lattice orbit, or rigidly with the
        leader at its mean lattice gap (the convention of :func:`flapping_formations.simulate`).
    gap_limits : (float, float)
        A flyer's run ends (with everyone behind it) when its gap leaves
        (lo, hi) times its lattice mean gap: ``Outcome.COLLISION`` below (also when the gap falls
        below the distance flown in 4 steps, where the delay form can no longer be
        integrated explicitly), ``Outcome.BREAK_UP`` above.

    Returns
    -------
    ChainRun
    """
    return chain_runs([(lattice, epsilon)], t_end, n_flyers=n_flyers, perturbed=perturbed,
                      samples_per_period=samples_per_period, history=history, gap_limits=gap_limits)[0]


def chain_runs(cases, t_end, *, n_flyers=None, perturbed: int = 2, samples_per_period: int = 10,
               history: str = "lattice", gap_limits=(0.0, 2.0), gammas=None, amplitudes=None) -> list:
    r"""Several runs of :func:`chain_run` integrated together (one vectorised RK4 over all their flyers).

    ``cases`` is a sequence of ``(lattice, epsilon)`` pairs; the lattices must share
    ``steps_per_period``.  Returns a list of :class:`ChainRun`, in order.

    Fleets of unequal flyers: ``gammas`` and ``amplitudes`` (optional, one array of shape (N-1,)
    per case, followers 2..N) give each run's followers their own :math:`\gamma_n` and scale
    their flapping, :math:`V_n\to a_nV_n`.  The run still starts on the lattice (computed for
    the lattice's own flyers), so the differences act from :math:`t=0` on; the deviations are
    measured from that lattice.
    """
    t_end = duration("t_end", t_end)
    if history not in ("lattice", "rigid"):
        raise ValueError(f"history must be 'lattice' or 'rigid'; got {history!r}")
    sp_ = positive_int("samples_per_period", samples_per_period, minimum=1, maximum=10**4)
    lo, hi = (float(v) for v in gap_limits)
    if not (0 <= lo < 1 < hi):
        raise ValueError(f"gap_limits must satisfy 0 <= lo < 1 < hi; got {gap_limits!r}")
    runs = [_check_run(L, e, n_flyers, perturbed) for L, e in cases]
    if not runs:
        raise ValueError("cases must not be empty")
    Ms = {r[0].steps_per_period for r in runs}
    if len(Ms) != 1:
        raise ValueError(f"all lattices must have the same steps_per_period; got {sorted(Ms)}")
    check_steps(t_end * max(Ms), f"t_end = {t_end:g} x the lattice's steps_per_period = {max(Ms)}")
    fleet = None
    if gammas is not None or amplitudes is not None:
        fleet = [(_fleet_row("gammas", None if gammas is None else gammas, q, N, L.gammas[1:N], GAMMA_RANGE),
                  _fleet_row("amplitudes", None if amplitudes is None else amplitudes, q, N, np.ones(N - 1), None))
                 for q, (L, e, N, p) in enumerate(runs)]
    return _integrate(runs, Ms.pop(), t_end, history, sp_, (lo, hi), fleet)


def _fleet_row(name, values, q, N, default, bounds):
    """Case ``q``'s row of a per-case, per-follower argument of :func:`chain_runs` (shape (N-1,))."""
    if values is None:
        return np.asarray(default, dtype=float)
    try:
        row = np.asarray(values[q], dtype=float)
    except (IndexError, TypeError, ValueError):
        raise ValueError(f"{name} must hold one array per case (shape (n_flyers - 1,) = ({N - 1},)); "
                         f"case {q} has none") from None
    if row.shape != (N - 1,) or not np.all(np.isfinite(row)):
        raise ValueError(f"{name}[{q}] must be {N - 1} finite values (followers 2..{N}); got {values[q]!r}")
    if bounds is not None and (np.any(row < bounds[0]) or np.any(row > bounds[1])):
        raise ValueError(f"{name}[{q}] must lie in [{bounds[0]:g}, {bounds[1]:g}]; got {row.tolist()}")
    if bounds is None and np.any(row == 0):
        raise ValueError(f"{name}[{q}] must be non-zero (a flyer that does not flap has no lattice); got {row.tolist()}")
    return row


# --------------------------------------------------------------------------------------------
# wave theory
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WaveTransfer:
    r"""Flyer-to-flyer transfer of a perturbation about the lattice orbit of follower ``n``.

    Attributes
    ----------
    n : int
        The follower whose orbit supplies the coefficients (1-based, >= 2).
    k, c, delay : ndarray, shape (M,)
        :math:`k(t)`, :math:`c(t)=\tfrac32\gamma\sqrt{U_n}`, :math:`\Delta(t)=t-t_n(t)` on the grid.
    k_mean, c_mean, delay_mean : float
        Period means (the averaged theory's constants).
    omega : ndarray, shape (n_omega,)
        Frequencies (rad per unit time) of the gain curves.
    gain_averaged : ndarray, shape (n_omega,)
        :math:`|H(i\omega)|` of the averaged transfer.
    rho : ndarray, shape (n_omega,)
        Spectral radius of the harmonic transfer matrix at Floquet frequency ``omega`` (exact
        linear growth factor per flyer of a wave at that frequency).
    peak_gain_averaged, peak_frequency_averaged : float
        From the derived closed forms (NaN-free: 1 and 0 when :math:`2\bar k\le\bar c^2`).
    rho_max, rho_max_frequency : float
        Largest ``rho`` over the sampled frequencies and where.
    translation_check : float
        :math:`|\rho(0)-1|`-type check: distance of the nearest eigenvalue of H(0) to 1
        (a rigid shift of the chain is neutral, so 1 is an eigenvalue exactly).
    """

    n: int
    k: np.ndarray
    c: np.ndarray
    delay: np.ndarray
    k_mean: float
    c_mean: float
    delay_mean: float
    omega: np.ndarray
    gain_averaged: np.ndarray
    rho: np.ndarray
    peak_gain_averaged: float
    peak_frequency_averaged: float
    rho_max: float
    rho_max_frequency: float
    translation_check: float

    def window_growth(self, window, *, averaged: bool = False) -> float:
        r"""Predicted growth per flyer of a wave packet's peak between flyers ``window = (a, b)``.

        The largest gain per flyer (``rho_max``, or with ``averaged`` the averaged theory's
        ``peak_gain_averaged``) times the spreading of the packet, :math:`n^{-1/2}`:
        :math:`g\,(a/b)^{1/(2(b-a))}`.  Both theories get the same correction (like with like).
        """
        a, b = (int(v) for v in window)
        if not 2 <= a < b:
            raise ValueError(f"window must be two flyers 2 <= a < b; got {window!r}")
        g = self.peak_gain_averaged if averaged else self.rho_max
        return float(g * (a / b) ** (0.5 / (b - a)))


def _orbit_coefficients(L: Lattice, n: int):
    """k(t), c(t), Delta(t) of follower n (1-based) on the lattice grid."""
    from ..symbolic import numeric
    M = L.steps_per_period
    tg = np.arange(M) / M
    i = n - 1
    lag = L.lag[i]
    s = tg - lag
    rows_up = np.full(M, i - 1)
    Vn = L.flapping(np.full(M, i), tg)
    Vu = L.flapping(rows_up, s)
    dVu = L.flapping.derivative(rows_up, s)
    Uu = L.speed(rows_up, s)
    from ..model.equations import ExponentialWake
    model = L.leader.model
    if model.wake is not ExponentialWake or model.beta != 1.5:
        raise ValueError("the derived stiffness assumes the paper's exponential wake and drag exponent 3/2; "
                         f"got wake {model.wake.__name__}, beta = {model.beta:g}")
    k = numeric("chain_stiffness")(float(L.gammas[i]), L.chi, Vn, Vu, dVu, Uu, lag)
    c = float(L.gammas[i]) * model.drag_slope(L.U[i])
    return k, c, lag


def harmonic_transfer(k, c, delay, omega, n_harmonics: int = 12):
    r"""Harmonic transfer matrix of :math:`\ddot x+c\dot x+kx=k\,x_{up}(t-\Delta(t))` at Floquet frequency ``omega``.

    With :math:`x_{up}=e^{i\omega t}\sum_mp_me^{2\pi imt}` and :math:`x=e^{i\omega t}\sum_jq_je^{2\pi ijt}`
    (:math:`|j|,|m|\le` ``n_harmonics``), returns H with q = H p, shape (2J+1, 2J+1).
    ``k, c, delay`` are samples on a uniform grid of one period.
    """
    J = positive_int("n_harmonics", n_harmonics, minimum=1)
    k, c, delay = (np.asarray(v, dtype=float) for v in (k, c, delay))
    M = k.size
    if M < 4 * J + 2:
        raise ValueError(f"need at least 4 n_harmonics + 2 = {4 * J + 2} samples per period; got {M}")
    j = np.arange(-J, J + 1)
    wj = omega + 2 * np.pi * j
    D = j[:, None] - j[None, :]                        # index of the convolution coefficient

    def coef(f):
        F = np.fft.fft(f, axis=-1) / M
        return F[..., D % M]

    Lm = np.diag(-wj ** 2).astype(complex) + coef(c) * (1j * wj[None, :]) + coef(k)
    E = k[None, :] * np.exp(-1j * wj[:, None] * delay[None, :])      # (2J+1 columns m, M)
    Fe = np.fft.fft(E, axis=-1) / M                                   # (m, M)
    R = Fe[np.arange(j.size)[None, :], D % M]                         # R[j, m] = E_m coefficient j - m
    return np.linalg.solve(Lm, R)


def wave_transfer(lattice: Lattice, n: int, omega=None, *, n_harmonics: int = 12) -> WaveTransfer:
    r"""Averaged and exact (harmonic-balance) transfer of gap perturbations through follower ``n``.

    Parameters
    ----------
    lattice : Lattice
    n : int
        Follower (2 <= n <= N) whose lattice orbit gives the periodic coefficients.
    omega : array, optional
        Frequencies; default 400 values in :math:`(0,\pi]` (the Floquet zone: a wave at
        :math:`\omega+2\pi` is the same wave).
    n_harmonics : int
        Harmonics kept on each side in the harmonic transfer matrix.
    """
    from ..symbolic import numeric
    if not isinstance(lattice, Lattice):
        raise ValueError(f"lattice must be a Lattice; got {type(lattice).__name__}")
    n = positive_int("n", n, minimum=2, maximum=lattice.n_flyers)
    k, c, lag = _orbit_coefficients(lattice, n)
    km, cm, dm = float(np.mean(k)), float(np.mean(c)), float(np.mean(lag))
    om = np.linspace(np.pi / 400, np.pi, 400) if omega is None else grid("omega", omega, 0.0, 1e3)
    if km <= 0:
        raise ValueError(f"follower {n}'s mean stiffness is {km:.3g} <= 0: its orbit is not restoring")
    gain = numeric("chain_gain")(om, km, cm)
    if 2 * km > cm ** 2:
        gpk = float(numeric("chain_peak_gain")(km, cm))
        wpk = float(numeric("chain_peak_frequency")(km, cm))
    else:
        gpk, wpk = 1.0, 0.0
    rho = np.array([np.max(np.abs(np.linalg.eigvals(harmonic_transfer(k, c, lag, w, n_harmonics)))) for w in om])
    ev0 = np.linalg.eigvals(harmonic_transfer(k, c, lag, 0.0, n_harmonics))
    i = int(np.argmax(rho))
    out = [k, c, lag, om, gain, rho]
    for a in out:
        a.setflags(write=False)
    return WaveTransfer(n=n, k=k, c=c, delay=lag, k_mean=km, c_mean=cm, delay_mean=dm, omega=om,
                        gain_averaged=gain, rho=rho, peak_gain_averaged=gpk, peak_frequency_averaged=wpk,
                        rho_max=float(rho[i]), rho_max_frequency=float(om[i]),
                        translation_check=float(np.min(np.abs(ev0 - 1))))


def linear_peaks(transfer: WaveTransfer, epsilon, n_flyers: int, t_max, *, dt: float = 0.05):
    r"""Peak gap deviation of every follower predicted by the averaged linear theory.

    The first gap starts ``epsilon`` wider (everyone behind moved with its flyer); the Laplace
    transforms of the first two gap deviations (``chain_D2``, ``chain_D3``) and the transfer
    ``chain_H`` (all derived in :mod:`flapping_formations.symbolic.chains`) give
    :math:`\delta d_n=H^{n-3}\delta d_3`, inverted numerically on a Bromwich line
    :math:`\operatorname{Re}s=a` by FFT over a window of twice ``t_max``.

    Returns (peak, peak_time), each of shape (n_flyers - 1,), for n = 2..N.
    """
    from ..symbolic import numeric
    N = positive_int("n_flyers", n_flyers, minimum=2)
    t_max = duration("t_max", t_max)
    dt = positive("dt", dt, upper=1.0)
    epsilon = in_range("epsilon", epsilon, -1.0, 1.0)      # a gap perturbation (the lattice's gaps are ~1)
    check_steps(2.0 * t_max / dt, f"t_max = {t_max:g} / dt = {dt:g}")
    T = 2.0 * t_max
    n = int(2 ** math.ceil(math.log2(T / dt)))
    a = 3.0 / T
    omega = 2 * np.pi * np.fft.fftfreq(n, d=T / n)
    s = a + 1j * omega
    k, c, D = transfer.k_mean, transfer.c_mean, transfer.delay_mean
    H = numeric("chain_H")(s, k, c, D)
    D2 = numeric("chain_D2")(s, k, c, epsilon)
    D3 = numeric("chain_D3")(s, k, c, D, epsilon)
    t = np.arange(n) * (T / n)
    keep = t <= t_max
    peaks, times = np.zeros(N - 1), np.zeros(N - 1)
    spec = D2
    for i in range(N - 1):
        if i == 1:
            spec = D3
        elif i > 1:
            spec = spec * H
        x = np.real(np.fft.ifft(spec)) * (n / T) * np.exp(a * t)
        j = int(np.argmax(np.abs(x[keep])))
        peaks[i], times[i] = abs(x[keep][j]), t[keep][j]
    return peaks, times


# --------------------------------------------------------------------------------------------
# lattice branches, and chains of unequal flyers
# --------------------------------------------------------------------------------------------
def passive_branches(leader: Leader, chi, n_flyers, *, count: int = 3, steps_per_period: int = 200) -> tuple:
    r"""The first ``count`` stable lattices of a passive (in-phase) chain, tightest first.

    Each branch starts from a restoring root of the period-averaged equilibrium condition (the
    mean thrust of the follower behind the leader equals the solo flyer's, the condition of
    :func:`flapping_formations.equilibrium_spacings`: :math:`d^\ast\approx0.18, 1.23, 2.24,\dots`
    at :math:`\chi=1`), from which :func:`passive_lattice` shoots every follower's orbit; a
    branch whose followers are not all Floquet-stable (:attr:`Lattice.max_abs` < 1) is skipped.
    Returns a tuple of :class:`Lattice`.
    """
    _check_leader(leader)
    count = positive_int("count", count, minimum=1, maximum=12)
    chi = check_chi("chi", chi)
    d_max = 2.0 * count + 2.0
    roots = _averaged_spacings(leader.model, chi, 1.0, d_max)
    out = []
    for d in roots:
        try:
            lat = passive_lattice(leader, chi, n_flyers, d_guess=float(d), steps_per_period=steps_per_period)
        except RuntimeError:                    # no periodic orbit near this root
            continue
        if np.all(lat.max_abs < 1) and not any(abs(lat.mean_gap[-1] - o.mean_gap[-1]) < 1e-6 for o in out):
            out.append(lat)
        if len(out) == count:
            return tuple(out)
    raise ValueError(f"only {len(out)} stable passive lattices found below d = {d_max:g} "
                     f"(chi = {chi:g}); ask for count <= {len(out)}")


@dataclass(frozen=True)
class BranchSurvey:
    r"""Waves on several lattice branches of a passive chain (immutable).

    Attributes
    ----------
    lattices : tuple of Lattice
        One per branch, tightest first.
    epsilons : tuple of float
        Widenings of the first gap; every branch is run with each.
    runs : tuple of tuple of ChainRun
        ``runs[b][e]``: branch b, widening ``epsilons[e]``, all integrated together.
    transfers : tuple of WaveTransfer
        Linear theory of each branch (follower ``n_transfer``'s orbit).
    linear : tuple of (ndarray, ndarray)
        Peak and peak time of every follower from the averaged theory's full inverse transform
        (:func:`linear_peaks`, for ``epsilons[0]``).
    window : (int, int)
        Flyers between which growth and speed are measured.
    """

    lattices: tuple
    epsilons: tuple
    runs: tuple
    transfers: tuple
    linear: tuple
    window: tuple

    @property
    def spacing(self) -> np.ndarray:
        """Mean gap of each branch's last follower (the infinite lattice's spacing), shape (B,)."""
        return np.array([L.mean_gap[-1] for L in self.lattices])

    @property
    def block_max(self) -> np.ndarray:
        """Largest multiplier modulus of any follower's own block, per branch, shape (B,)."""
        return np.array([L.max_abs.max() for L in self.lattices])

    def growth(self, e: int = 0) -> np.ndarray:
        """Measured peak growth per flyer over ``window`` for widening ``epsilons[e]``, shape (B,)."""
        return np.array([r[e].growth(self.window) for r in self.runs])

    def periods_per_flyer(self, e: int = 0) -> np.ndarray:
        """Periods the peak takes per flyer over ``window`` (the inverse wave speed), shape (B,)."""
        return np.array([r[e].periods_per_flyer(self.window) for r in self.runs])

    def predicted(self, *, averaged: bool = False) -> np.ndarray:
        """Linear growth per flyer with the packet's :math:`n^{-1/2}` spreading (:meth:`WaveTransfer.window_growth`)."""
        return np.array([w.window_growth(self.window, averaged=averaged) for w in self.transfers])

    def linear_growth(self) -> np.ndarray:
        """Growth per flyer over ``window`` of the averaged theory's full inverse transform, shape (B,)."""
        a, b = self.window
        return np.array([(p[b - 2] / p[a - 2]) ** (1.0 / (b - a)) for p, _ in self.linear])

    def longest(self, e: int = -1) -> np.ndarray:
        """Flyers (leader included) still cohesive at the end for widening ``epsilons[e]``, shape (B,)."""
        return np.array([r[e].n_intact for r in self.runs])


def branch_survey(lattices, epsilons, t_end, *, window=(10, 20), n_transfer: int = 15, omega=None) -> BranchSurvey:
    r"""Run every lattice of ``lattices`` (e.g. :func:`passive_branches`) with every widening in
    ``epsilons`` (stacked integrations, :func:`chain_runs`: one per distinct horizon) and give each
    its linear theory (:func:`wave_transfer` of follower ``n_transfer``, :func:`linear_peaks` for
    ``epsilons[0]``).  ``t_end`` is one horizon, or one per lattice (a slow wave needs longer to
    cross a chain than a fast one).
    """
    lattices = tuple(lattices)
    if not lattices or not all(isinstance(L, Lattice) for L in lattices):
        raise ValueError("lattices must be a non-empty sequence of Lattice")
    eps = tuple(float(e) for e in np.atleast_1d(epsilons))
    a, b = (int(v) for v in window)
    N = min(L.n_flyers for L in lattices)
    if not 2 <= a < b <= N:
        raise ValueError(f"window must be two flyers 2 <= a < b <= {N}; got {window!r}")
    T = np.atleast_1d(np.asarray(t_end, dtype=float))
    if T.size == 1:
        T = np.full(len(lattices), T[0])
    if T.shape != (len(lattices),):
        raise ValueError(f"t_end must be one horizon or one per lattice ({len(lattices)}); got {t_end!r}")
    runs = [None] * len(lattices)
    for h in dict.fromkeys(T.tolist()):
        idx = [i for i in range(len(lattices)) if T[i] == h]
        flat = chain_runs([(lattices[i], e) for i in idx for e in eps], h)
        for k, i in enumerate(idx):
            runs[i] = tuple(flat[k * len(eps):(k + 1) * len(eps)])
    runs = tuple(runs)
    wts = tuple(wave_transfer(L, min(n_transfer, L.n_flyers), omega) for L in lattices)
    lin = tuple(linear_peaks(w, eps[0], L.n_flyers, h) for w, L, h in zip(wts, lattices, T))
    return BranchSurvey(lattices=lattices, epsilons=eps, runs=runs, transfers=wts, linear=lin, window=(a, b))


@dataclass(frozen=True, repr=False)
class HeterogeneousGrowth:
    r"""Growth per flyer of a small wave in chains of unequal flyers, over seeded ensembles (immutable).

    Attributes
    ----------
    vary : str
        What differs: :math:`\gamma_n=\gamma e^{\sigma z_n}` or :math:`V_n=e^{\sigma z_n}\cos2\pi t`
        (``distribution`` "lognormal"; "uniform": factor :math:`1+\sqrt3\sigma u_n`).
    sigma : ndarray, shape (S,)
    values : ndarray, shape (S, B, N-1)
        Factors of the followers (member m draws the same :math:`z_n` at every :math:`\sigma`).
    growth : ndarray, shape (S, B)
        Peak growth per flyer over ``window`` about the member's own lattice (NaN: no lattice
        found, or the run ended before the window's last flyer).
    interval : MeanInterval
        95 % Student-t interval of the mean growth at each :math:`\sigma`.
    spacing : ndarray, shape (S, B)
        Mean gap of the member's last follower.
    window, epsilon, seed, distribution : as given
    """

    vary: str
    sigma: np.ndarray
    values: np.ndarray
    growth: np.ndarray
    interval: object
    spacing: np.ndarray
    window: tuple
    epsilon: float
    seed: int
    distribution: str

    @property
    def lost(self) -> np.ndarray:
        """Members without a growth at each spread, shape (S,)."""
        return np.sum(~np.isfinite(self.growth), axis=1)

    def __repr__(self):
        return (f"HeterogeneousGrowth({self.vary}, sigma={self.sigma.tolist()}, members={self.growth.shape[1]}, "
                f"mean growth={np.round(self.interval.mean, 4).tolist()})")


def heterogeneous_growth(leader: Leader, chi, n_flyers, sigmas, n_members, seed, *, vary: str = "gamma",
                         distribution: str = "lognormal", d_guess=None, epsilon=1e-7, t_end=30.0, window=(4, 12),
                         steps_per_period: int = 50) -> HeterogeneousGrowth:
    r"""Seeded ensembles of passive chains of unequal flyers: the growth of a small wave about each chain's own lattice.

    Member m of spread :math:`\sigma` draws its followers' factors with
    :func:`flapping_formations.beyond.fleets.draw` from the generator seeded ``(seed, m)`` (so the
    same :math:`z_n` at every :math:`\sigma`); its lattice is shot with those flyers
    (:func:`passive_lattice` with ``gammas`` or ``amplitudes``; ``d_guess`` picks the branch), and
    the first gap widened by ``epsilon``; all members are integrated together (:func:`chain_runs`)
    and each gives :meth:`ChainRun.growth` over ``window``.
    """
    from ..numerics.stats import mean_interval
    from ..numerics.stats import draw
    if vary not in ("gamma", "amplitude"):
        raise ValueError(f"vary must be 'gamma' or 'amplitude'; got {vary!r}")
    _check_leader(leader)
    N = positive_int("n_flyers", n_flyers, minimum=3)
    B = positive_int("n_members", n_members, minimum=2)
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2 ** 32:
        raise ValueError(f"seed must be an integer in [0, 2**32); got {seed!r}")
    seed = int(seed)
    sig = np.atleast_1d(np.asarray(sigmas, dtype=float))
    a, b = (int(v) for v in window)
    if not 2 <= a < b <= N:
        raise ValueError(f"window must be two flyers 2 <= a < b <= n_flyers = {N}; got {window!r}")
    vals = np.array([[draw(distribution, float(s), N - 1, np.random.default_rng([seed, m])) for m in range(B)]
                     for s in sig])
    lats, where = [], []
    for i in range(sig.size):
        for m in range(B):
            f = np.concatenate([[1.0], vals[i, m]])
            kw = {"gammas": leader.gamma * f} if vary == "gamma" else {"amplitudes": f}
            if np.all(f == 1.0):
                kw = {}
            try:
                lats.append(passive_lattice(leader, chi, N, d_guess=d_guess, steps_per_period=steps_per_period, **kw))
                where.append((i, m))
            except (RuntimeError, ValueError):      # no orbit for these flyers (or a wake too young)
                pass
    growth = np.full((sig.size, B), np.nan)
    spacing = np.full((sig.size, B), np.nan)
    ok = [k for k, L in enumerate(lats) if float(np.min(L.lag[1:])) >= 5.0 / steps_per_period]
    runs = chain_runs([(lats[k], epsilon) for k in ok], t_end) if ok else []
    for k, r in zip(ok, runs):
        i, m = where[k]
        growth[i, m] = r.growth((a, b))
        spacing[i, m] = lats[k].mean_gap[-1]
    for arr in (sig, vals, growth, spacing):
        arr.setflags(write=False)
    return HeterogeneousGrowth(vary=vary, sigma=sig, values=vals, growth=growth, interval=mean_interval(growth, axis=1),
                               spacing=spacing, window=(a, b), epsilon=float(epsilon), seed=seed,
                               distribution=distribution)


@dataclass(frozen=True, repr=False)
class SeparationScan:
    r"""Block stability and wave growth of separation-preserving chains over the gap (immutable).

    Attributes
    ----------
    d : ndarray, shape (D,)
    signs : tuple of str
        ``("in-phase", "out-of-phase")``.
    block : ndarray, shape (2, D)
        Largest multiplier modulus of the chain's blocks (follower ``n``'s chain), per sign.
    rho : ndarray, shape (2, D)
        Largest linear growth per flyer :math:`\rho_{\max}` (:func:`wave_transfer`); NaN where a
        block is unstable or the mean stiffness is not restoring (no transfer is defined).
    """

    d: np.ndarray
    signs: tuple
    block: np.ndarray
    rho: np.ndarray

    @property
    def amplifies(self) -> np.ndarray:
        """Stable blocks whose chain amplifies a wave (:math:`\\rho_{\\max}>1`), shape (2, D)."""
        return (self.block < 1) & (self.rho > 1)

    @property
    def decays(self) -> np.ndarray:
        """Stable blocks whose chain lets every wave decay or stay (:math:`\\rho_{\\max}\\le1`), shape (2, D)."""
        return (self.block < 1) & (self.rho <= 1)


def separation_scan(leader: Leader, d_values, chi, n: int = 15, *, steps_per_period: int = 100,
                    omega=None) -> SeparationScan:
    r"""Blocks and wave growth of separation-preserving chains at each gap of ``d_values``, both signs.

    Follower ``n``'s orbit of :func:`separation_lattice` gives the transfer (:func:`wave_transfer`
    at the frequencies ``omega``, default 80 in :math:`[0.05,\pi]`).
    """
    d = check_gaps("d_values", d_values)
    om = np.linspace(0.05, np.pi, 80) if omega is None else grid("omega", omega, 0.0, 1e3)
    signs = ("in-phase", "out-of-phase")
    block, rho = np.full((2, d.size), np.nan), np.full((2, d.size), np.nan)
    for i, s in enumerate(signs):
        for j, dd in enumerate(d):
            sl = separation_lattice(leader, dd, chi, n, s, steps_per_period=steps_per_period)
            block[i, j] = sl.max_abs.max()
            if block[i, j] < 1:                 # the transfer is defined about a restoring orbit only
                try:
                    rho[i, j] = wave_transfer(sl, n, omega=om).rho_max
                except ValueError:              # a stable block need not have a restoring mean stiffness
                    pass
    for a in (d, block, rho):
        a.setflags(write=False)
    return SeparationScan(d=d, signs=signs, block=block, rho=rho)


def run_gaps(lattice: Lattice, run: ChainRun) -> np.ndarray:
    r"""The gaps :math:`d_n(t)` of ``run`` at its sample times, shape (N - 1, n_samples) (NaN after a flyer's run ended).

    ``run`` must be a run of ``lattice`` (its deviations are measured from the lattice gaps).
    """
    if not isinstance(lattice, Lattice) or not isinstance(run, ChainRun):
        raise ValueError("run_gaps needs a Lattice and a ChainRun of it")
    M = lattice.steps_per_period
    k = np.rint(run.t * M).astype(int) % M
    return run.deviation + lattice.gap[1:run.deviation.shape[0] + 1][:, k]
