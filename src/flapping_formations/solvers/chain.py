r"""The chain engine: fixed-step RK4 for many chains of followers at once, each follower reading
the flyer ahead at its earlier time from a stored history (the delay form of the model).

The passive chains of :mod:`flapping_formations.beyond.passive` (and the fleets built on them)
are problems for this engine: :class:`ChainStack` holds the histories, who reads whose wake,
the masses, wakes and flappings as arrays; :func:`run_chains` advances them and reports the
deviations, peaks and the first collision or break-up of each chain.

Feedback flapping (:class:`~flapping_formations.model.feedback.FeedbackFlapping`) is a
:class:`ChainControl` given to the stack: each follower's phase :math:`\varphi_n` joins its state
:math:`(U_n,t_n)`, its phase history is stored with the positions and speeds, and its sensed gap
error (now, or :math:`\tau_s` late) is read from the stored past of itself and the flyer ahead.
The wake a controlled flyer leaves is its actual flapping: a follower reading the flyer ahead at
:math:`t_n` evaluates that flyer's law there, from the stored gaps of the two flyers ahead of it.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.formation import Outcome
from ..numerics.fourier import FourierRows
from ..numerics.hermite import hermite
from ..numerics.roots import newton
from ..numerics.tables import PeriodicTable
from .fixed_step import Components, rk4_step

__all__ = ["ChainControl", "ChainStack", "run_chains"]


def _switch(t: float, duration: float):
    """:func:`~flapping_formations.model.feedback.smooth_step` and its rate at one time (plain floats:
    the switch-on factor of every stage)."""
    x = min(max(t / duration, 0.0), 1.0)
    return x ** 4 * (35 - 84 * x + 70 * x ** 2 - 20 * x ** 3), 140 * x ** 3 * (1 - x) ** 3 / duration


class ChainControl:
    r"""The feedback of a :class:`ChainStack`'s followers (every argument by keyword).

    The wake a flyer leaves carries its actual flapping :math:`a\cos(2\pi t+\varphi)`; the stack
    stores, for every row, the correction :math:`u=a-1` and the phase :math:`\varphi` with their
    rates on the grid, and a follower reading the flyer ahead at :math:`t_n` interpolates them there
    (zero rows: a flyer flapping as its Fourier row prescribes, such as the leader).

    Parameters
    ----------
    law : FeedbackFlapping
        The law every follower of the stack obeys.
    target : sequence of float
        Each follower's target gap :math:`d_n^\ast`.
    u, du, phi, dphi : ndarray, shape (n_rows, len(tgrid))
        :math:`u=a-1`, :math:`\dot u`, :math:`\varphi`, :math:`\dot\varphi` of every row on the grid:
        given for the history (columns up to ``n_hist``) and for the whole span of prescribed rows;
        the run writes its followers' columns.
    up_follower : sequence of int
        Index among the followers of the row each follower reads, -1 if that row is prescribed
        (a leader, or an orbit given on the whole grid).
    state0 : tuple of arrays, optional
        Initial earlier times, speeds and phases (shooting); default: the earlier times from the
        positions at :math:`t=0`, the speeds and phases of the history there.
    noise : ndarray, shape (n_rows, len(tgrid)), optional
        Error of each row's gap sensor on the grid, added to the sensed gap error (read by linear
        interpolation: a piecewise-linear signal of the step's resolution).
    tau : ndarray, shape (n_rows, len(tgrid)), optional
        If given, the run writes each follower's earlier time :math:`t_n` at every grid column.
    switch_on : float
        The controllers are switched on smoothly over this many periods from :math:`t=0`
        (:func:`~flapping_formations.model.feedback.smooth_step` times the sensed error), so that a
        history of passive flight meets no kink; 0: on from the start (the history is then under
        control already, as for shooting).
    """

    def __init__(self, *, law, target, u, du, phi, dphi, up_follower, state0=None, noise=None, tau=None,
                 switch_on=0.0):
        self.law = law
        self.target = np.array(target, float)
        self.u, self.du, self.phi, self.dphi = u, du, phi, dphi
        self.up_fol = np.array(up_follower, int)
        self.state0 = state0
        self.noise = None if noise is None else np.asarray(noise, float)
        self.tau = tau
        self.switch_on = float(switch_on)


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
    control : ChainControl, optional
        Feedback flapping of the followers (then the flappings must be :math:`\pm\cos2\pi t`).
    """

    def __init__(self, *, M, n_steps, n_hist, tgrid, Xh, Uh, dUh, fol, up, gamma, chi, c_own, c_up, kmax,
                 gap_lattice, mean_gap, run_of, pos, model, control=None):
        self.M, self.h, self.n_steps, self.n_hist = M, 1.0 / M, n_steps, n_hist
        self.tgrid, self.Xh, self.Uh, self.dUh = tgrid, Xh, Uh, dUh
        total = tgrid.size
        g, gl, mg = gamma, gap_lattice, mean_gap
        self.fol, self.up = np.array(fol), np.array(up)
        self.g, self.chi = np.array(g), np.array(chi)
        self.model = model
        self.kernel = self.model.kernel(self.chi, checked=False)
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
        self.control = None
        if control is not None:
            self.set_control(control)

    def set_control(self, control: ChainControl) -> None:
        """Make the followers flap under ``control`` (a :class:`ChainControl` of this stack's rows)."""
        if not self.cos_real:
            raise ValueError("feedback flapping modulates a_n cos 2 pi t: every flapping of a controlled stack "
                             "must be a multiple of cos 2 pi t")
        control.law.check_step(self.M)
        arrays = ("u", "du", "phi", "dphi") + (("noise",) if control.noise is not None else ())
        for name in arrays:
            A = getattr(control, name)
            if A.shape != self.Xh.shape or not np.all(np.isfinite(A)):
                raise ValueError(f"control.{name} must be finite with the shape of the history, {self.Xh.shape}")
        C = self.control = control
        self.own_rows = self.fol * self.total
        self.uf, self.duf, self.phif, self.dphif = (getattr(C, n).reshape(-1) for n in ("u", "du", "phi", "dphi"))
        self.pres = np.flatnonzero(C.up_fol < 0)          # followers reading a prescribed row
        self.pres_base = self.up_base[self.pres]
        self.up_fol_safe = np.maximum(C.up_fol, 0)
        if C.noise is not None:
            self.noisef = C.noise.reshape(-1)
        # no phase gain and every phase zero: the phases stay zero (their rate is -0 e)
        ph0 = C.state0[2] if C.state0 is not None else None
        self.phase_free = bool(control.law.k_phi == 0.0 and not np.any(C.phi) and not np.any(C.dphi)
                               and (ph0 is None or not np.any(ph0)))

    def _noise(self, base, s):
        """The sensor noise of rows ``base`` at times ``s`` (linear interpolation of the grid)."""
        x = (np.asarray(s, dtype=float) - self.t0) * self.M
        j = np.minimum(x.astype(int), self.total - 2)
        f = x - j
        i = base + j
        return (1.0 - f) * self.noisef[i] + f * self.noisef[i + 1]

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

    # -- feedback ----------------------------------------------------------------------------------
    def _at(self, base, s, limit):
        """Flat indices and Hermite fractions of rows ``base`` (row * total) at times ``s``."""
        x = (s - self.t0) * self.M
        j = np.minimum(np.asarray(x).astype(int), limit - 1)
        return base + j, x - j

    @staticmethod
    def _slope(Y, D, idx, h, f):
        """Derivative in time of the cubic Hermite interpolant (:func:`hermite`) at fractions ``f``."""
        f2 = f * f
        return ((6 * f2 - 6 * f) * (Y[idx] - Y[idx + 1]) / h + (3 * f2 - 4 * f + 1) * D[idx]
                + (3 * f2 - 2 * f) * D[idx + 1])

    def feedback_rhs(self, t, U, tau, phi, col, node=False):
        r"""Rates :math:`(\dot U_n,\dot t_n,\dot\varphi_n)` under feedback and the positions :math:`X_n(t)`;
        at a grid node (``node``) also the correction :math:`u_n` and its rate, to be stored.

        Every stored row is gathered once per call (the Hermite weights shared); with no phase
        gain and every stored phase zero (``self.phase_free``) the phases stay exactly zero, and
        :math:`a\cos(2\pi t+0)` is computed as :math:`a\cos2\pi t` (the same floating-point result)."""
        C, law = self.control, self.control.law
        idx, f = self._index(tau, col)
        idx1 = idx + 1
        w0, w1, w2, w3 = self._basis(f)
        U0, U1 = self.Uf[idx], self.Uf[idx1]
        Uup = w0 * U0 + w1 * self.dUf[idx] + w2 * U1 + w3 * self.dUf[idx1]
        X = w0 * self.Xf[idx] + w1 * U0 + w2 * self.Xf[idx1] + w3 * U1         # X_n(t) = X_{n-1}(t_n)
        if law.tau_s == 0.0:
            Xa, Ua = X[self.up_fol_safe], U[self.up_fol_safe]     # the flyer ahead now: X_{n-1}(t) = X_{n-2}(t_{n-1})
            if self.pres.size:
                ip, fp = self._at(self.pres_base, np.full(self.pres.size, t), self.total - 1)
                wp = self._basis(fp)
                Xa[self.pres] = self._eval(self.Xf, self.Uf, ip, ip + 1, wp)
                Ua[self.pres] = self._eval(self.Uf, self.dUf, ip, ip + 1, wp)
            e, ed = Xa - X - C.target, Ua - U
        else:
            x = (t - law.tau_s - self.t0) * self.M
            j = min(int(x), col - 1)
            fs = x - j
            ws = self._basis(fs)
            i0, i1 = self.up_base + j, self.own_rows + j
            e = self._eval(self.Xf, self.Uf, i0, i0 + 1, ws) - self._eval(self.Xf, self.Uf, i1, i1 + 1, ws) - C.target
            ed = self._eval(self.Uf, self.dUf, i0, i0 + 1, ws) - self._eval(self.Uf, self.dUf, i1, i1 + 1, ws)
        if C.noise is not None:
            e = e + self._noise(self.own_rows, np.full(self.R, t - law.tau_s))
        switching = C.switch_on and t < C.switch_on        # after it the factor is 1 exactly, its rate 0
        if switching:
            r, dr = _switch(t, C.switch_on)
            e, ed, e_raw, ed_raw = r * e, r * ed, e, ed
        a = law.amplitude(e, ed)
        a_up = 1.0 + (w0 * self.uf[idx] + w1 * self.duf[idx] + w2 * self.uf[idx1] + w3 * self.duf[idx1])
        wt = 2 * np.pi * tau
        if self.phase_free:                 # phases identically zero: a cos(2 pi t + 0) = a cos 2 pi t
            dphi = law.phase_rate(e)
            Vo = self.a_own[0] * math.cos(2 * math.pi * t) * a
            Vu = self.a_up[0] * np.cos(wt) * a_up                        # the flapping the wake carries
        else:
            dphi = law.phase_rate(e)
            Vo = law.flapping(self._own_base(t), a, phi)
            ph_up = w0 * self.phif[idx] + w1 * self.dphif[idx] + w2 * self.phif[idx1] + w3 * self.dphif[idx1]
            Vu = law.flapping((self.a_up[0] * np.cos(wt), self.a_up[0] * np.sin(wt)), a_up, ph_up)
        dU = self.model.follower_rhs(self.g, U, Vo, Vu, t - tau, self.kernel)
        if not node:
            return (dU, U / Uup, dphi), X
        # the rate of u = clip(k_p e + k_d e'): k_p e' + k_d e'' inside the saturation
        if law.tau_s == 0.0:
            dd = dU[self.up_fol_safe]
            if self.pres.size:
                dd[self.pres] = self._slope(self.Uf, self.dUf, ip, self.h, fp)
            edd = dd - dU
        else:
            edd = (self._slope(self.Uf, self.dUf, i0, self.h, fs) - self._slope(self.Uf, self.dUf, i1, self.h, fs))
        inside = np.abs(law.k_p * e + law.k_d * ed) < law.u_max
        if switching:                      # d/dt of r (k_p e + k_d e')
            du = np.where(inside, dr * (law.k_p * e_raw + law.k_d * ed_raw) + r * (law.k_p * ed_raw + law.k_d * edd), 0.0)
        else:
            du = np.where(inside, law.k_p * ed + law.k_d * edd, 0.0)
        return (dU, U / Uup, dphi), X, a - 1.0, du

    def _own_base(self, t):
        w = 2 * math.pi * t
        return self.a_own[0] * math.cos(w), self.a_own[0] * math.sin(w)

    def _up_base(self, s):
        w = 2 * np.pi * s
        return self.a_up[0] * np.cos(w), self.a_up[0] * np.sin(w)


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

    With a :class:`ChainControl` the state is :math:`(U_n,t_n,\varphi_n)` and each step also writes
    the flapping corrections and phases into ``control.u``, ``du``, ``phi``, ``dphi``.  The state at the end is left in
    ``S.final_state`` (``[U, t_n]``, and the phases under control).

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
    given = S.control is not None and S.control.state0 is not None
    tau = np.array(S.control.state0[0], float) if given else newton(residual, -lag0, scale=0.0, max_iter=40, floor=1e-13 * (1 + float(np.max(np.abs(x0), initial=0.0))),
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

    C = S.control
    # the state for rk4_step: (U, t_n) as the rows of one array (half the array operations of two);
    # under control (U, t_n, phi) as Components (a phase rate may be a number)
    if C is None:
        y = np.array([U, tau])

        def stage(t, y, col):
            return np.array(S.rhs(t, y[0], y[1], col))

        def node(t, y, col):
            Uup, X = lookups(y[1], col, col + 1)      # column col + 1 is written by record()
            return np.array(S._rhs(t, y[0], y[1], Uup)), X
    else:
        y = Components([U, tau, S.control.phi[S.fol, nh].astype(float)])
        if given:
            y = Components([np.array(C.state0[1], float), tau, np.array(C.state0[2], float)])

        def stage(t, y, col):
            return Components(S.feedback_rhs(t, y[0], y[1], y[2], col)[0])

        def node(t, y, col):
            d, X, u, du = S.feedback_rhs(t, y[0], y[1], y[2], col, node=True)
            nodal[:] = u, du
            return Components(d), X
    nodal = [None, None]

    def record_node(k, y, d1, X):
        record(k, y[1], y[0], d1[0], X)
        if C is not None:              # the flapping this flyer leaves in its wake
            C.u[S.fol, nh + k], C.du[S.fol, nh + k] = nodal
            C.phi[S.fol, nh + k], C.dphi[S.fol, nh + k] = y[2], d1[2]
            if C.tau is not None:
                C.tau[S.fol, nh + k] = y[1]

    d1, X = node(0.0, y, nh)
    record_node(0, y, d1, X)
    stage_t = (0.0, h / 2, h / 2, h)
    for k in range(S.n_steps):
        if not active.any():
            break
        t = k * h
        col = nh + k
        y = rk4_step(lambda i, ys: stage(t + stage_t[i], ys, col), y, h, d1)
        # finished rows are frozen harmlessly (no active row reads them)
        if not state["all"]:
            y[0] = np.where(active, y[0], 1.0)
            y[1] = np.where(active, y[1], t + h - lag0)
        d1, X = node(t + h, y, col)
        record_node(k + 1, y, d1, X)
    S.final_state = list(y)
    t_s = np.arange(n_samp) * every * h
    return t_s, dev, peak, peak_t, events
