r"""The chain engine: fixed-step RK4 for many chains of followers at once, each follower reading
the flyer ahead at its earlier time from a stored history (the delay form of the model).

The passive chains of :mod:`flapping_formations.beyond.passive` (and the fleets built on them)
are problems for this engine: :class:`ChainStack` holds the histories, who reads whose wake,
the masses, wakes and flappings as arrays; :func:`run_chains` advances them and reports the
deviations, peaks and the first collision or break-up of each chain.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.formation import Outcome
from ..numerics.fourier import FourierRows
from ..numerics.hermite import hermite
from ..numerics.roots import newton
from ..numerics.tables import PeriodicTable

__all__ = ["ChainStack", "run_chains"]


class ChainStack:
    r"""Several chains integrated together (the problem of :func:`run_chains`): follower rows, each
    reading one upstream row of a stored history.  Every argument is given by keyword.

    Parameters
    ----------
    M : int
        Steps per period (:math:`h=1/M`).
    n_steps, n_hist : int
        Steps to take, and history columns before :math:`t=0`.
    tgrid : ndarray, shape (n_hist + n_steps + 1,)
        The grid times :math:`(j-n_{hist})h`.
    Xh, Uh, dUh : ndarray, shape (n_rows, len(tgrid))
        Positions, speeds and accelerations of every row (leaders included) on the grid; the
        columns up to ``n_hist`` are the history, the rest is written by the run.
    fol, up : sequence of int
        Each follower's row and the row whose wake it reads.
    gamma, chi : sequence of float
        Each follower's :math:`\gamma_n` and :math:`\chi`.
    c_own, c_up : sequence of complex arrays, length ``kmax``
        Fourier rows (:class:`~flapping_formations.numerics.fourier.FourierRows` layout) of each
        follower's flapping and of the flapping of the row it reads.
    gap_lattice, mean_gap : arrays
        Each follower's reference gap over one period (M samples) and its mean.
    run_of, pos : sequence of int
        The chain each follower belongs to and its flyer number there.
    model : Model
    """

    def __init__(self, *, M, n_steps, n_hist, tgrid, Xh, Uh, dUh, fol, up, gamma, chi, c_own, c_up, kmax,
                 gap_lattice, mean_gap, run_of, pos, model):
        self.M, self.h, self.n_steps, self.n_hist = M, 1.0 / M, n_steps, n_hist
        self.tgrid, self.Xh, self.Uh, self.dUh = tgrid, Xh, Uh, dUh
        total = tgrid.size
        g, gl, mg = gamma, gap_lattice, mean_gap
        self.fol, self.up = np.array(fol), np.array(up)
        self.g, self.chi = np.array(g), np.array(chi)
        self.model = model
        self.kernel = self.model.kernel(self.chi)
        self.own = FourierRows.__new__(FourierRows)
        self.own.c, self.own.k = np.array(c_own), np.arange(kmax)
        self.upf = FourierRows.__new__(FourierRows)
        self.upf.c, self.upf.k = np.array(c_up), np.arange(kmax)
        self.cos_only = kmax == 2 and np.all(self.own.c[:, 0] == 0) and np.all(self.upf.c[:, 0] == 0)
        self.gap_lat, self.mean_gap = np.array(gl), np.array(mg)
        self.run_of, self.pos = np.array(run_of), np.array(pos)
        self.R = len(fol)
        self.rows = np.arange(self.R)

        self.Xf, self.Uf, self.dUf = self.Xh.reshape(-1), self.Uh.reshape(-1), self.dUh.reshape(-1)
        self.up_base = self.up * total
        self.total = total
        self.a_own = (np.real(self.own.c[:, 1]), -np.imag(self.own.c[:, 1]))
        self.a_up = (np.real(self.upf.c[:, 1]), -np.imag(self.upf.c[:, 1]))
        self.t0 = float(self.tgrid[0])
        self.cos_real = bool(self.cos_only and not np.any(self.a_own[1]) and not np.any(self.a_up[1]))
        if not self.cos_only:
            # unit-period Fourier rows: the own flapping on the half-step grid, the upstream one as a
            # piecewise Chebyshev table (error measured, ~1e-15; each row read at its own delayed time)
            self._own_grid = np.real(self.own.c @ self.own._powers(np.arange(2 * M) / (2 * M)).T)
            upf = self.upf
            self._up_table = PeriodicTable(lambda t: np.real(upf.c @ upf._powers(t).T), self.R)

    def V_own(self, t):
        if self.cos_only:
            if self.cos_real:                    # a_n cos 2 pi t: the sine term is exactly zero
                return self.a_own[0] * math.cos(2 * math.pi * t)
            return self.a_own[0] * math.cos(2 * math.pi * t) + self.a_own[1] * math.sin(2 * math.pi * t)
        # the RK4 stages sit on the half-step grid: exact values from a table of one period
        j = t * 2 * self.M
        jr = round(j)
        if abs(j - jr) <= 1e-9 * (1.0 + abs(j)):
            return self._own_grid[:, int(jr) % (2 * self.M)]
        return np.real(self.own.c @ self.own._powers(t))

    def V_up(self, s):
        if self.cos_only:
            w = 2 * np.pi * s
            if self.cos_real:
                return self.a_up[0] * np.cos(w)
            return self.a_up[0] * np.cos(w) + self.a_up[1] * np.sin(w)
        return self._up_table.vector_many(self.rows, s)

    def _index(self, s, limit):
        x = (s - self.t0) * self.M
        j = np.minimum(x.astype(int), limit - 1)          # x > 0 always: the history covers every delay
        return self.up_base + j, x - j

    def lookup(self, r, s, which, limit):
        """Hermite lookup of the upstream rows at times s (``r`` must be ``self.up``)."""
        idx, f = self._index(s, limit)
        if which == "U":
            Y, D = self.Uf, self.dUf
        else:
            Y, D = self.Xf, self.Uf
        return hermite(Y[idx], Y[idx + 1], D[idx], D[idx + 1], self.h, f)

    def rhs(self, t, U, tau, col):
        idx, f = self._index(tau, col)
        return self._rhs(t, U, tau, self._eval(self.Uf, self.dUf, idx, idx + 1, self._basis(f)))

    def _rhs(self, t, U, tau, Uup):
        return self.model.follower_rhs(self.g, U, self.V_own(t), self.V_up(tau), t - tau, self.kernel), U / Uup

    def _basis(self, f):
        """The cubic Hermite weights of :func:`hermite` at fractions ``f`` (its arithmetic, shared by lookups)."""
        s2 = f * f
        s3 = s2 * f
        a, b = 2 * s3, 3 * s2
        return a - b + 1, (s3 - 2 * s2 + f) * self.h, b - a, (s3 - s2) * self.h

    @staticmethod
    def _eval(Y, D, idx, idx1, w):
        return w[0] * Y[idx] + w[1] * D[idx] + w[2] * Y[idx1] + w[3] * D[idx1]


def run_chains(S: ChainStack, lag0, n_runs: int, samples_per_period: int, gap_limits):
    r"""Classical RK4 over every follower of ``S`` at once, in :math:`(U_n, t_n)` (the delay form).

    Each follower reads its upstream row at its earlier time :math:`t_n` by cubic Hermite
    interpolation of the stored grid (the history, then the columns this run writes); the
    positions follow from the earlier times, :math:`X_n(t)=X_{n-1}(t_n(t))`.  A follower whose gap
    leaves (lo, hi) times its mean (``gap_limits``) ends its chain's run there (with everyone behind
    it): ``Outcome.COLLISION`` below (the gap closed: lo = 0), ``Outcome.BREAK_UP`` above.  As in the
    other engines, a gap too small to resolve counts as closed: here a wake younger than two steps,
    :math:`t-t_n<2h` (a gap of about :math:`2hU`; the stages would read the flyer ahead beyond the
    columns written), with the closing time extrapolated linearly, :math:`t+d_n/(U_n-U_{n-1})`.
    Event times are where the gap crosses its limit, interpolated linearly within the step.
    ``lag0`` are the wake ages :math:`t-t_n` at :math:`t=0`.

    Returns
    -------
    t, deviation, peak, peak_time, events
        Sample times (``samples_per_period`` per period), each follower's gap minus its reference
        gap there (NaN after its run ended), the largest deviation over every step and when, and
        per chain ``(time, flyer, Outcome)`` of its first failure or None.
    """
    M = S.M
    h, nh = S.h, S.n_hist
    lo, hi = gap_limits
    x0 = S.Xh[S.fol, nh]

    def residual(tau):                     # X_{n-1}(tau) = X_n(0) on the history
        return S.lookup(S.up, tau, "X", nh) - x0, S.lookup(S.up, tau, "U", nh)
    # below 1e-15, or at the round-off of the positions after 40 steps (|X| grows down a long chain:
    # the updates of a chain of 100 stall near 2e-15, the rounding of positions ~30)
    tau = newton(residual, -lag0, scale=0.0, max_iter=40, floor=1e-13 * (1 + float(np.max(np.abs(x0), initial=0.0))),
                 what="the earlier times at t = 0 of the chain")
    U = S.Uh[S.fol, nh].copy()
    active = np.ones(S.R, bool)
    every = max(1, M // samples_per_period)
    n_samp = S.n_steps // every + 1
    dev = np.full((S.R, n_samp), np.nan)
    peak, peak_t = np.zeros(S.R), np.zeros(S.R)
    events = [None] * n_runs

    lo_gap, hi_gap, min_age = lo * S.mean_gap, hi * S.mean_gap, 2 * h
    state = {"all": True}                 # every row active (the masks below are then identities)

    def record(k, tau, U, dU, X):
        nonlocal active
        col = nh + k
        # X_n(t) = X_{n-1}(t_n(t)): positions follow from the earlier times, so they are consistent
        # with the wake each flyer reads (and the lattice is reproduced to round-off)
        # finished rows continue as a flyer at unit speed (finite values; no active row reads them)
        every_row = state["all"]
        if every_row:
            S.Xh[S.fol, col] = X
            S.Uh[S.fol, col] = U
            S.dUh[S.fol, col] = dU
        else:
            S.Xh[S.fol, col] = np.where(active, X, S.Xh[S.fol, col - 1] + h)
            S.Uh[S.fol, col] = np.where(active, U, 1.0)
            S.dUh[S.fol, col] = np.where(active, dU, 0.0)
        gp = S.Xh[S.up, col] - X
        dd = gp - S.gap_lat[:, k % M]
        a = np.abs(dd) if every_row else np.where(active, np.abs(dd), 0.0)
        better = a > peak
        np.copyto(peak, a, where=better)
        np.copyto(peak_t, k * h, where=better)
        if k % every == 0:
            if every_row:
                dev[:, k // every] = dd
            else:
                dev[active, k // every] = dd[active]
        bad = (gp <= lo_gap) | (gp >= hi_gap) | (k * h - tau < min_age)
        if not every_row:
            bad &= active
        if bad.any():
            for i in np.flatnonzero(bad):
                q = S.run_of[i]
                up_ = gp[i] >= hi_gap[i]
                kind = Outcome.BREAK_UP if up_ else Outcome.COLLISION
                level, rate = (hi_gap[i] if up_ else lo_gap[i]), S.Uh[S.up[i], col] - U[i]   # the gap's rate
                te = k * h + ((level - gp[i]) / rate if (rate > 0) == up_ and rate != 0 else 0.0)
                if events[q] is None or S.pos[i] + 1 < events[q][1]:
                    events[q] = (max(te, (k - 1) * h, 0.0), int(S.pos[i]) + 1, kind)
            for q in set(S.run_of[bad].tolist()):
                active &= ~((S.run_of == q) & (S.pos >= events[q][1] - 1))
            state["all"] = bool(active.all())

    def lookups(tau, col_rhs, col_rec):
        """U_{n-1}(tau) for rhs (index limit col_rhs) and X_{n-1}(tau) for record (limit col_rec)."""
        idx, f = S._index(tau, col_rhs)
        w = S._basis(f)
        Uup = S._eval(S.Uf, S.dUf, idx, idx + 1, w)
        if col_rec != col_rhs:
            idx2, f2 = S._index(tau, col_rec)
            if not np.array_equal(idx2, idx):                          # (never, with delays above two steps)
                idx, w = idx2, S._basis(f2)
        return Uup, S._eval(S.Xf, S.Uf, idx, idx + 1, w)

    Uup, X = lookups(tau, nh, nh)
    d1 = S._rhs(0.0, U, tau, Uup)
    record(0, tau, U, d1[0], X)
    for k in range(S.n_steps):
        if not active.any():
            break
        t = k * h
        col = nh + k
        b1, c1 = d1
        b2, c2 = S.rhs(t + h / 2, U + h / 2 * b1, tau + h / 2 * c1, col)
        b3, c3 = S.rhs(t + h / 2, U + h / 2 * b2, tau + h / 2 * c2, col)
        b4, c4 = S.rhs(t + h, U + h * b3, tau + h * c3, col)
        U = U + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
        tau = tau + h / 6 * (c1 + 2 * c2 + 2 * c3 + c4)
        # finished rows are frozen harmlessly (no active row reads them)
        if not state["all"]:
            U = np.where(active, U, 1.0)
            tau = np.where(active, tau, t + h - lag0)
        Uup, X = lookups(tau, col, col + 1)      # column col + 1 is written by record()
        d1 = S._rhs(t + h, U, tau, Uup)
        record(k + 1, tau, U, d1[0], X)
    t_s = np.arange(n_samp) * every * h
    return t_s, dev, peak, peak_t, events
