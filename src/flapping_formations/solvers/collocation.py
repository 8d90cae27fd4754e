r"""The ``"collocation"`` formulation: each follower by spectral-element collocation in time.

Like the iterative formulation, the followers are integrated one after another, each behind
the finished motion of the flyer ahead.  Instead of a Runge--Kutta stepper, follower
:math:`n`'s speed is a Chebyshev polynomial of degree ``DEGREE`` on each *window*
:math:`[a,b]`, fixed by collocation at the window's Chebyshev--Lobatto nodes :math:`t_j`:

.. math::
    &U_j = U(a) + \int_a^{t_j} F\,dt,\qquad X_j = X(a) + \int_a^{t_j} U\,dt,\\
    &F_j=\gamma_n\big(T(V_n(t_j)-V_{n-1}(s_j)K(t_j-s_j))-D(U_j)\big),\quad X_{n-1}(s_j)=X_j,

the integrals being exact for the interpolating polynomials (the same method that solves the
leader's periodic orbit, :mod:`flapping_formations.analysis.solo`).  The nonlinear equations of a
window are solved by Newton's method (:func:`~flapping_formations.numerics.roots.newton_system`,
a chord iteration once the updates are small) with the exact coupling through :math:`X` (the
derivative :math:`\partial F/\partial X=(\partial F/\partial s)/U_{n-1}(s)`), all node
values at once in NumPy, so the cost is a few dozen array operations per window, not a
Python call per stage.  The window length adapts so that the Chebyshev tail of the speed
stays below ``atol + rtol max|U|``.  Windows end at the breaking points (where the follower
reaches the place where the flyer ahead was at one of its own breaking points), located
exactly on the polynomial and iterated until the window's end lies on it (Newton,
:func:`~flapping_formations.numerics.roots.newton`); collisions and
separations are found on the polynomials of the gap.  The result is the same
:class:`~flapping_formations.solvers.contract.RawRun` as the other formulations'.
"""

from __future__ import annotations


import numpy as np
from numpy.polynomial import chebyshev as C
from scipy.linalg import lu_factor, lu_solve
from scipy.optimize import brentq

from ..numerics.chebyshev import lobatto, trig_vander
from ..numerics.roots import NotConverged, bracketed_newton, newton, newton_system
from ..numerics.tables import PeriodicTable
from ..model.formation import Outcome
from .contract import Problem, RawRun

__all__ = ["collocation", "chain_collocation", "ChebTrack", "DEGREE"]

DEGREE = 32          # Chebyshev degree of the speed on each window
_MIN_WINDOW = 1e-9
_CHAIN_MIN_DELAY = 1e-3    # common windows stop being worth it below this delay (periods)
_EPS = np.finfo(float).eps


class _Unresolved(Exception):
    """A window's Newton iteration met a value it cannot continue from (the window is retried shorter)."""


class _Long(Exception):
    """A common window longer than a follower's wake delay (a follower would read the window itself)."""


def _time_derivative(coef, M: int):
    """Coefficients of d/dt of each panel's series (same length): d/dx times dx/dt = 2M."""
    d = C.chebder(coef, axis=-1) * (2 * M)
    return np.concatenate([d, np.zeros(d.shape[:-1] + (1,))], axis=-1)


class _Periodic:
    """Fast evaluation of rows of a :class:`~flapping_formations.numerics.tables.PeriodicTable` (and their derivatives)."""

    def __init__(self, table, rows, derivative: bool = False):
        coef = np.asarray(table.coef[list(rows)], dtype=float)         # (r, M, deg+1)
        if derivative:
            coef = np.concatenate([coef, _time_derivative(coef, table.M)])
        self.coef = np.ascontiguousarray(coef)
        self.M = table.M
        self.deg = self.coef.shape[-1] - 1

    def __call__(self, t):
        tau = (t - np.floor(t)) * self.M
        k = np.minimum(tau.astype(int), self.M - 1)
        T = trig_vander(2.0 * (tau - k) - 1.0, self.deg)
        return np.einsum("rnk,nk->rn", self.coef[:, k, :], T)


class _Velocity:
    """Flyer n's flapping velocity and its derivative (None for a plain callable) at a time array."""

    def __init__(self, flap, n: int, size: int):
        tab = flap.tabulated_row(n)
        self.plain = flap.vector(np.full(size, n)) if tab is None else None
        self.table = None if tab is None else _Periodic(tab[0], [tab[1]], derivative=True)

    def __call__(self, t):
        if self.table is None:
            return self.plain(t), None
        V, dV = self.table(t)
        return V, dV


class ChebTrack:
    r"""A follower's motion on :math:`[0, t_{end}]` as Chebyshev windows (speed and exact position).

    Window ``k`` spans ``[start[k], start[k] + h[k]]``; ``cU[k]`` and ``cX[k]`` are the
    Chebyshev coefficients of :math:`U` and of :math:`X=X(a)+\int U` in the local coordinate.
    Built by :meth:`append`, then :meth:`freeze`; the methods match those of
    :class:`~flapping_formations.solvers.delay.Track` that a :class:`RawRun` uses.
    """

    def __init__(self, degree: int = DEGREE, capacity: int = 64):
        self.p = degree
        self.K = 0
        self.start = np.empty(capacity)
        self.h = np.empty(capacity)
        self.cU = np.empty((capacity, degree + 1))
        self.cX = np.empty((capacity, degree + 2))
        self.xs = np.empty(capacity + 1)
        self.u0 = np.empty(capacity)
        self.cA = np.zeros((capacity, degree + 1))

    def append(self, a: float, h: float, u_nodes, x_a: float, aux=None):
        """Add the window [a, a + h] with speed ``u_nodes`` at its Lobatto nodes and X(a) = ``x_a``.

        ``aux`` (node values of any other quantity, e.g. the wake's lag) is kept as a series too
        (:meth:`state_aux`)."""
        _, to_coef, _ = lobatto(self.p)
        cu = to_coef @ u_nodes
        cx = C.chebint(cu, lbnd=-1) * (h / 2)
        cx[0] += x_a
        k = self.K
        if k == len(self.start):
            for name in ("start", "h", "cU", "cX", "xs", "u0", "cA"):
                a_ = getattr(self, name)
                b_ = np.empty((2 * len(self.start) + (name == "xs"),) + a_.shape[1:])
                b_[:a_.shape[0]] = a_
                setattr(self, name, b_)
        self.start[k], self.h[k], self.cU[k], self.cX[k], self.xs[k], self.u0[k] = a, h, cu, cx, x_a, u_nodes[0]
        if aux is not None:
            self.cA[k] = to_coef @ aux
        self.xs[k + 1] = float(np.sum(cx))           # X at the window's end (T_k(1) = 1)
        self.K = k + 1
        return cu, cx

    @classmethod
    def from_windows(cls, start, h, cU, cX, x0, u0, degree: int):
        """A finished track from arrays of windows (starts, lengths, coefficients, initial values)."""
        tr = cls(degree, capacity=max(1, len(start)))
        K = len(start)
        tr.start[:K], tr.h[:K], tr.cU[:K], tr.cX[:K], tr.u0[:K] = start, h, cU, cX, u0
        tr.xs[:K] = x0
        tr.xs[K] = float(np.sum(cX[-1])) if K else 0.0
        tr.K = K
        return tr.freeze()

    def freeze(self):
        """Trim the arrays to the windows appended and make them read-only; returns the track."""
        K = self.K
        for name in ("start", "h", "cU", "cX", "u0", "cA"):
            a_ = getattr(self, name)[:K].copy()
            a_.setflags(write=False)
            setattr(self, name, a_)
        self.xs = self.xs[:K + 1].copy()
        self.xs.setflags(write=False)
        self.t_end = float(self.start[-1] + self.h[-1])
        return self

    def _local(self, t):
        k = np.minimum(np.maximum(np.searchsorted(self.start[:self.K], t, side="right") - 1, 0), self.K - 1)
        return k, 2.0 * (t - self.start[k]) / self.h[k] - 1.0

    def state(self, t):
        """``(X(t), U(t))`` for a 1-D array ``t`` within the track."""
        t = np.asarray(t, dtype=float)
        k, x = self._local(t)
        T = trig_vander(x, self.p + 1)
        X, U = np.einsum("nk,nk->n", self.cX[k], T), np.einsum("nk,nk->n", self.cU[k], T[:, :-1])
        at = t == self.start[k]                 # a window's start: its exact initial values
        if at.any():
            X[at], U[at] = self.xs[k[at]], self.u0[k[at]]
        return X, U

    def state_aux(self, t):
        """``(U(t), aux(t))`` for a 1-D array ``t`` within the track (no exact-start correction)."""
        k, x = self._local(np.asarray(t, dtype=float))
        T = trig_vander(x, self.p)
        return np.einsum("nk,nk->n", self.cU[k], T), np.einsum("nk,nk->n", self.cA[k], T)

    def value(self, t, comp):
        """Component ``comp`` (0: X, 1: U; scalar or per point) at ``t``."""
        X, U = self.state(t)
        return np.where(np.asarray(comp) == 0, X, U)

    def invert(self, x, comp_x: int = 0, comp_dx: int = 1):
        r"""Times :math:`s` with :math:`X(s)=x` (the position must increase; ``x`` within the track)."""
        x = np.asarray(x, dtype=float)
        k = np.clip(np.searchsorted(self.xs[:self.K + 1], x, side="right") - 1, 0, self.K - 1)
        span = self.xs[k + 1] - self.xs[k]
        z = np.clip(2 * (x - self.xs[k]) / np.where(span > 0, span, 1.0) - 1, -1, 1)
        half = self.h[k] / 2

        def residual(z):
            T = trig_vander(z, self.p + 1)
            return np.einsum("nk,nk->n", self.cX[k], T) - x, half * np.einsum("nk,nk->n", self.cU[k], T[:, :-1])
        z = bracketed_newton(residual, z, np.full(x.shape, -1.0), np.ones(x.shape), what="inversion of a flyer's position")
        return self.start[k] + half * (z + 1)


class _Upstream:
    """The flyer ahead of follower n: its state at any time and its flapping velocity."""

    def __init__(self, leader_state, leader_invert, leader_full, track, offset, V):
        self.leader_state, self.leader_invert = leader_state, leader_invert
        self.leader_full = leader_full if track is None else None
        self.track, self.offset, self.V = track, offset, V
        self.slopeless = self.leader_full is None and V.table is None      # no slope of its flapping (V' None)

    def full(self, s):
        """``(X, U, V, V')`` of the flyer ahead at ``s`` (``V'`` None for a plain callable)."""
        if self.leader_full is not None:
            return self.leader_full(s)
        X, U = self.state(s)
        V, dV = self.V(s)
        return X, U, V, dV

    def state(self, s):
        if self.track is None:
            return self.leader_state(s)
        past = s < 0.0
        if not past.any():
            return self.track.state(s)
        X, U = np.empty_like(s), np.empty_like(s)
        X[past], U[past] = self.leader_state(s[past])
        X[past] -= self.offset
        if not past.all():
            X[~past], U[~past] = self.track.state(s[~past])
        return X, U

    def invert(self, x, s):
        """:math:`X_{up}(s)=x`: Newton from the guess ``s`` (a window's previous iterate), else bracketed."""
        last = [None]

        def residual(s):
            X, U = self.state(s)
            last[0] = U
            return np.where(U > 0, X - x, np.nan), U     # a stalling flyer ahead: the safeguarded route
        try:
            s = newton(residual, s, rtol=None, gtol=16 * _EPS * (1.0 + float(np.abs(x).max())), max_iter=12,
                       what="inversion of the flyer ahead's position")
            return s, last[0]
        except NotConverged:
            pass
        s = self.robust_invert(x)          # the flyer ahead nearly stops (stiff flyers): safeguarded
        return s, self.state(s)[1]

    def robust_invert(self, x):
        """Safeguarded (bracketed Newton) inversion of the flyer ahead's position."""
        if self.track is None:
            return self.leader_invert(x)
        past = x <= -self.offset
        s = np.empty_like(x)
        if np.any(past):
            s[past] = self.leader_invert(x[past] + self.offset)
        if not np.all(past):
            s[~past] = self.track.invert(x[~past])
        return s


def collocation(problem: Problem, *, degree: int = DEGREE, max_break_level: int = 8, chain: bool = True) -> RawRun:
    """Integrate an open line (:class:`~flapping_formations.solvers.contract.Problem`).

    Three flyers or more go through :func:`chain_collocation` (all followers at once) when it
    applies (``chain``); otherwise, and for a pair, follower by follower.
    """
    pb = problem
    if pb.formation.closed:
        raise ValueError("formulation 'collocation' needs an open line (the flyers of a ring are coupled "
                         "both ways); use formulation='delay'")
    leader, N, flap, model, kernel = pb.leader, pb.n_flyers, pb.flapping, pb.model, pb.kernel
    if N >= 3 and chain:
        run = chain_collocation(pb, degree=degree, max_break_level=max_break_level)
        if run is not None:
            return run
    LT = pb.leader_table
    Ub = LT.Ubar
    lead_tab = _Periodic(LT.table, (0, 1))

    def leader_state(s):
        P, U = lead_tab(s)
        return Ub * s + P, U

    # the leader as the flyer ahead of flyer 2: position, speed, flapping and its slope in one call
    V1 = leader.flapping
    lead_all = _Periodic(PeriodicTable(lambda t: np.stack([leader.X(t) - Ub * t, leader.U(t), V1(t)]), 3),
                         (0, 1, 2), derivative=True)

    def leader_full(s):
        P, U, V, _, _, dV = lead_all(s)
        return Ub * s + P, U, V, dV

    p = degree
    nodes, to_coef, S = lobatto(p)
    Sm = S[1:, :]
    eye = np.eye(p)
    rtol, atol, d_break, t_end = pb.rtol, pb.atol, pb.d_break, pb.t_end
    tracks, breaks, levels = [None] * N, [()] + [None] * (N - 1), [()] + [None] * (N - 1)
    horizon = [t_end] * N
    nfev = n_windows = 0
    first = (np.inf, None, None)
    vander_fine = C.chebvander(np.linspace(-1.0, 1.0, 2 * p + 1), p + 1)   # event search points
    for n in range(2, N + 1):
        i = n - 1
        up = _Upstream(leader_state, leader.X_inv, leader_full, tracks[i - 1], pb.offsets[i - 1],
                       _Velocity(flap, n - 1, p + 1))
        Vn = _Velocity(flap, n, p + 1)
        gamma = float(pb.gammas[i])

        def acc(u, vn, vup, lag):
            return model.follower_rhs(gamma, u, vn, vup, lag, kernel)

        h_end = horizon[i - 1]
        up_breaks = [(b, lv) for b, lv in zip(breaks[i - 1], levels[i - 1])
                     if 0 <= b < h_end and lv + 1 < max_break_level]
        targets = []
        for b, lv in up_breaks:
            targets.append((float(up.state(np.array([b]))[0][0]), lv))
        track = ChebTrack(p)
        t, xa, ua = 0.0, -float(pb.offsets[i]), float(pb.U0[i - 1])
        # every follower starts behind the place where the flyer ahead was at t = 0: its wake is history
        sa = float(leader.X_inv(np.array([xa + pb.offsets[i - 1]]))[0])
        my_breaks, my_levels = [0.0], [0]
        errs = []
        h = 0.25

        def solve(a, b, xa, ua, sa):
            """Collocation on [a, b]: (u, x, s, f at the nodes, tail / tolerance) or None (not converged)."""
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                got = solve_window(a, b, xa, ua, sa)
            if got is not None and not all(np.all(np.isfinite(v)) for v in got[:4]):
                return None
            return got

        def solve_window(a, b, xa, ua, sa):
            hh = b - a
            tt = a + hh * (nodes + 1) / 2
            Sh = (hh / 2) * Sm
            Xmat = np.vstack([np.zeros(p + 1), Sh])
            vn = Vn(tt)[0]
            periodic = track.K and a >= 1.0 and hh <= 1.0
            if periodic:           # the motion one period earlier (unit-period flapping), shifted to fit
                ug, lag_g = track.state_aux(tt - 1.0)
                u = ug + (ua - ug[0])
                s = tt - lag_g + ((a - sa) - lag_g[0])
            else:                  # the flyer ahead's motion at the same times (exact for a rigid formation)
                ug = up.state(tt)[1]
                u = ug + (ua - ug[0])
            u[0] = ua
            x = xa + np.concatenate([[0.0], Sh @ u])
            if not periodic:
                s, _ = up.invert(x, tt - (a - sa))
            tol = atol + rtol * max(abs(ua), 1.0)
            xtol = 64 * _EPS * (1.0 + abs(xa))
            # the unknowns are u at the nodes after the first; each evaluation also takes one Newton
            # step of the earlier times s (X_up(s) = x), so that u and s converge together
            it = dict(s=s, f=None, gmax=0.0)

            def residual(v):
                nonlocal nfev
                u[1:] = v
                x[0] = xa
                x[1:] = xa + Sh @ u
                s = it["s"]
                X_up, U_up, V_up, dV_up = up.full(s)
                g = X_up - x
                gmax = float(np.abs(g).max())
                if gmax > 1e-4 or (U_up <= 0).any():
                    s, _ = up.invert(x, s)              # far off (or a stalling flyer ahead): invert in full
                    X_up, U_up, V_up, dV_up = up.full(s)
                    g = X_up - x
                    gmax = 0.0
                ds = -g / U_up                          # one Newton step of the inversion per sweep
                if float(np.abs(ds).max()) > 1e-4:    # the flyer ahead nearly stops here: invert in full
                    s, _ = up.invert(x, s)
                    X_up, U_up, V_up, dV_up = up.full(s)
                    ds = np.zeros_like(s)
                    gmax = 0.0
                s = s + ds
                V_up = V_up + (0.0 if dV_up is None else dV_up * ds)
                lag = tt - s
                f = acc(u, vn, V_up, lag)
                nfev += p + 1                           # (a non-finite f: a non-finite update, NotConverged)
                it.update(s=s, f=f, gmax=gmax)

                def jacobian():
                    nonlocal nfev
                    if dV_up is None:                   # a plain callable: its slope by a difference
                        eps = 1e-7
                        fX = (acc(u, vn, up.V(s + eps)[0], lag - eps) - f) / (eps * U_up)
                        nfev += p + 1
                    else:
                        fX = gamma * model.block_coefficient(model.relative_flapping(vn, V_up, kernel(lag)), V_up,
                                                             dV_up, lag, U_up, kernel)
                    fU = -gamma * model.drag_slope(u)
                    A = Sh * fU[None, :] + (Sh * fX[None, :]) @ Xmat
                    if not np.isfinite(A).all():
                        raise _Unresolved
                    return lu_factor(eye - A[:, 1:], check_finite=False)
                return u[1:] - (ua + Sh @ f), jacobian

            def converged(scale):
                return lambda v: scale(v) if it["gmax"] <= xtol else -1.0
            try:
                # Newton on a fresh Jacobian while the updates are large, a chord iteration after
                # (a plain callable's slope is a difference: kept from the first)
                v = newton_system(residual, u[1:], step_tol=converged(lambda v: 1e-3 * tol),
                                  stall_tol=converged(lambda v: 1e3 * _EPS * max(abs(ua), float(np.abs(v).max()))),
                                  reuse_jacobian_below=np.inf if up.slopeless else 1e-7, max_iter=30,
                                  linear_solve=lambda lu, r: lu_solve(lu, r, check_finite=False),
                                  what="a collocation window")
            except (NotConverged, _Unresolved):
                return None
            u[1:] = v
            if not np.isfinite(u).all():
                return None
            x[0] = xa
            x[1:] = xa + Sh @ u
            s, f = it["s"], it["f"]
            c = to_coef @ u
            tail = float(np.max(np.abs(c[-3:])))
            tail_tol = max(atol + rtol * float(np.max(np.abs(u))), 30 * _EPS * float(np.max(np.abs(u))))
            return u, x, s, f, tail / tail_tol

        while t < h_end:
            b = min(t + h, h_end)
            got = solve(t, b, xa, ua, sa)
            if got is None or got[4] > 1.0:
                if b - t < _MIN_WINDOW:
                    raise RuntimeError(f"collocation: follower {n} could not be resolved near t = {t:.6g} "
                                       f"(window below {_MIN_WINDOW:g})")
                shrink = 0.5 if got is None else min(0.9, max(0.3, 0.9 * got[4] ** (-1.0 / p)))
                h = (b - t) * shrink
                continue
            u, x, s, f, err = got
            level = None
            if targets and x[-1] >= targets[0][0]:
                px = targets[0][0]
                cx = C.chebint(to_coef @ u, lbnd=-1) * ((b - t) / 2)
                cx[0] += xa
                z = brentq(lambda z: C.chebval(z, cx) - px, -1.0, 1.0, xtol=1e-15)
                bb = t + (b - t) * (z + 1) / 2
                got2 = [None]

                def miss(bb):                  # the window's end onto the breaking point
                    bb = float(bb)
                    if bb - t <= 1e-14 * (1 + abs(t)):
                        return 0.0, 1.0        # the breaking point is the window's start: no window left
                    got2[0] = solve(t, bb, xa, ua, sa)
                    if got2[0] is None:
                        raise RuntimeError(f"collocation: follower {n} failed on the window ending at its breaking "
                                           f"point t = {bb:.6g}")
                    return got2[0][1][-1] - px, got2[0][0][-1]
                b = float(newton(miss, bb, rtol=None, gtol=4 * _EPS * (1 + abs(px)), max_iter=6,
                                 what=f"collocation: follower {n}'s window end onto its breaking point"))
                if got2[0] is not None and b - t > 1e-14 * (1 + abs(t)):
                    u, x, s, f, err = got2[0]
                level = targets.pop(0)[1] + 1
                if b - t <= 1e-14 * (1 + abs(t)):      # the breaking point is the window's start
                    my_breaks.append(t)
                    my_levels.append(level)
                    continue
            cu, cx = track.append(t, b - t, u, xa, aux=t + (b - t) * (nodes + 1) / 2 - s)   # the lag t - s
            n_windows += 1
            # collisions and separations, on the polynomials of the gap
            zf = np.linspace(-1.0, 1.0, 2 * p + 1)
            tf = t + (b - t) * (zf + 1) / 2
            gap = up.state(tf)[0] - vander_fine @ cx
            hit = None
            for kind, g in ((Outcome.COLLISION, gap), (Outcome.BREAK_UP, None if d_break is None else d_break - gap)):
                if g is None:
                    continue
                neg = np.nonzero(g <= 0)[0]
                if neg.size:
                    j = neg[0]
                    if j == 0:
                        te = t
                    else:
                        def gfun(tv, kind=kind):
                            gg = up.state(np.array([tv]))[0][0] - C.chebval(2 * (tv - t) / (b - t) - 1, cx)
                            return gg if kind is Outcome.COLLISION else d_break - gg
                        te = brentq(gfun, tf[j - 1], tf[j], xtol=1e-14)
                    if hit is None or te < hit[0]:
                        hit = (te, kind)
            if hit is not None:
                h_end = hit[0]
                if hit[0] < first[0]:
                    first = (hit[0], hit[1], (n - 1, n))
                break
            if level is not None:
                my_breaks.append(float(b))
                my_levels.append(level)
            grow = 2.0 if err <= 0 else min(2.0, max(1.0, 0.9 * err ** (-1.0 / p)))
            h = (b - t) * grow if level is None else max(h, b - t)
            t, xa, ua, sa = b, float(x[-1]), float(u[-1]), float(s[-1])
            errs.append(err)
            if t >= 1.0:
                # the flapping has unit period: the window that served one period earlier knows the
                # local difficulty better than the last window's tail does
                k = int(np.searchsorted(track.start[:track.K], t - 1.0, side="right")) - 1
                if 0 <= k < track.K - 1 and level is None:
                    e = errs[k]
                    h = float(track.h[k]) * (1.5 if e <= 0 else min(1.5, max(0.5, 0.9 * e ** (-1.0 / p))))
        horizon[i] = min(h_end, horizon[i - 1])
        tracks[i] = track.freeze()
        breaks[i] = tuple(my_breaks)
        levels[i] = tuple(my_levels)

    return RawRun.from_line(leader, pb.offsets, tracks[1:], t_end=min(horizon),
                            event=None if first[1] is None else first, nfev=nfev, n_steps=n_windows,
                            breaks=tuple(breaks))


# --------------------------------------------------------------------------------------------
# all followers at once: common windows shorter than every wake delay (collocation by steps)
# --------------------------------------------------------------------------------------------
class _RowTable:
    """Rows of a PeriodicTable, each read at its own times, with their time derivatives."""

    def __init__(self, table, rows):
        coef = np.asarray(table.coef[list(rows)], dtype=float)        # (R, M, deg+1)
        self.coef = coef
        self.dcoef = _time_derivative(coef, table.M)
        self.M, self.deg = table.M, coef.shape[-1] - 1

    def __call__(self, t):
        """Row r at times t[r] (shape (R, m)): values and derivatives."""
        R, m = t.shape
        tau = (t - np.floor(t)) * self.M
        k = np.minimum(tau.astype(int), self.M - 1)
        T = trig_vander((2.0 * (tau - k) - 1.0).ravel(), self.deg).reshape(R, m, -1)
        rr = np.arange(R)[:, None]
        return (np.einsum("rmk,rmk->rm", self.coef[rr, k], T), np.einsum("rmk,rmk->rm", self.dcoef[rr, k], T))


def chain_collocation(problem: Problem, *, degree: int = DEGREE, max_break_level: int = 8):
    r"""All followers of an open line together, on common windows (``None`` if this route does not apply).

    The followers of a line are coupled only through wakes laid at least
    :math:`d_n/\max U_{n-1}` earlier.  On a window :math:`[a,b]` shorter than every delay, every
    follower reads the flyer ahead only before :math:`a`, on windows already finished, so the
    nodal equations of all followers separate into one small system each and are solved
    together as one batched Newton iteration (the method of steps for collocation).  The
    windows end at every follower's breaking points; tail control, events and the output are
    those of :func:`collocation`.  Requires tabulated flapping (``Flapping`` objects or
    separation-preserving rows); returns ``None`` otherwise, or when a window cannot be
    resolved this way (a nearly stopping flyer ahead, or a gap closing so far that some delay
    falls below ``_CHAIN_MIN_DELAY`` and the windows would shrink with it), so that the caller
    integrates flyer by flyer.
    """
    pb = problem
    leader, N, flap, model, kernel = pb.leader, pb.n_flyers, pb.flapping, pb.model, pb.kernel
    R = N - 1
    tabs = [flap.tabulated_row(n) for n in range(1, N + 1)]
    if any(tb is None for tb in tabs) or len({id(tb[0]) for tb in tabs}) != 1:
        return None
    table = tabs[0][0]
    own = _RowTable(table, [tb[1] for tb in tabs[1:]])
    upv = _RowTable(table, [tb[1] for tb in tabs[:-1]])
    Ub = pb.leader_table.Ubar
    lead = _Periodic(pb.leader_table.table, (0, 1))
    p = degree
    nodes, to_coef, S = lobatto(p)
    Sh1 = S[1:, :]
    eye = np.eye(p)
    gam = np.asarray(pb.gammas[1:], dtype=float)[:, None]
    off_up = np.asarray(pb.offsets[:-1], dtype=float)          # D_{n-1} of the flyer ahead of each follower
    rtol, atol, d_break, t_end = pb.rtol, pb.atol, pb.d_break, pb.t_end
    rows = np.arange(R)

    # the finished windows, common to all followers
    cap = 64
    W = dict(start=np.empty(cap), h=np.empty(cap), cU=np.empty((cap, R, p + 1)), cX=np.empty((cap, R, p + 2)),
             cA=np.empty((cap, R, p + 1)), x0=np.empty((cap, R)), u0=np.empty((cap, R)), err=np.empty(cap))
    K = 0

    def leader_state(s):
        P, U = lead(s.ravel())
        return (Ub * s.ravel() + P).reshape(s.shape), U.reshape(s.shape)

    def upstream(s):
        """(X, U) of the flyer ahead of each follower at its times s (R, m); s < the current window."""
        X, U = leader_state(s)                     # the leader, and the history of every flyer (s < 0)
        X = X - off_up[:, None]
        late = s >= 0.0
        late[0] = False                            # flyer 2 reads the leader at every time
        if late.any() and K:
            r_idx, j_idx = np.nonzero(late)
            sv = s[r_idx, j_idx]
            k = np.minimum(np.maximum(np.searchsorted(W["start"][:K], sv, side="right") - 1, 0), K - 1)
            z = 2.0 * (sv - W["start"][k]) / W["h"][k] - 1.0
            T = trig_vander(z, p + 1)
            X[r_idx, j_idx] = np.einsum("nk,nk->n", W["cX"][k, r_idx - 1], T)
            U[r_idx, j_idx] = np.einsum("nk,nk->n", W["cU"][k, r_idx - 1], T[:, :-1])
        return X, U

    def own_state(t):
        """Every follower's (U, lag) at common times t (m,), within the finished windows."""
        k = np.minimum(np.maximum(np.searchsorted(W["start"][:K], t, side="right") - 1, 0), K - 1)
        z = 2.0 * (t - W["start"][k]) / W["h"][k] - 1.0
        T = trig_vander(z, p)
        return np.einsum("mrk,mk->rm", W["cU"][k], T), np.einsum("mrk,mk->rm", W["cA"][k], T)

    work = [0]

    def solve(a, b, xa, ua, sa, periodic):
        hh = b - a
        tt = a + hh * (nodes + 1) / 2
        Sh = (hh / 2) * Sh1
        Xmat = np.vstack([np.zeros(p + 1), Sh])
        vn = own(np.broadcast_to(tt, (R, p + 1)).copy())[0]
        if periodic:
            ug, lag_g = own_state(tt - 1.0)
            u = ug + (ua - ug[:, 0])[:, None]
            s = tt[None, :] - lag_g + ((a - sa) - lag_g[:, 0])[:, None]
        else:
            P, Ul = lead(tt)
            u = np.broadcast_to(Ul, (R, p + 1)) + (ua - Ul[0])[:, None]
            s = tt[None, :] - (a - sa)[:, None]
        u = np.array(u)
        u[:, 0] = ua
        x = np.empty_like(u)
        x[:, 0] = xa
        x[:, 1:] = xa[:, None] + u @ Sh.T
        tol = atol + rtol * np.maximum(np.abs(ua), 1.0)
        xtol = 64 * _EPS * (1.0 + np.max(np.abs(xa)))
        # the unknowns are every follower's u at the nodes after the first (one small system each);
        # each evaluation also takes Newton steps of the earlier times s (X_up(s) = x): while the
        # positions are far off, those alone (at most 31 evaluations), then one per sweep
        it = dict(s=s, n=0, last=None)

        def upstream_residual(s):
            it["n"] += 1
            if it["n"] > 40:
                raise _Unresolved
            X_up, U_up = upstream(s)
            g = X_up - x
            if (U_up <= 0).any() or not np.isfinite(g).all():
                raise _Unresolved
            it["last"] = (s, g, U_up)
            if it["n"] > 31 and float(np.abs(g).max()) > 1e-3:
                raise _Unresolved
            return g, U_up

        def residual(v):
            u[:, 1:] = v
            x[:, 1:] = xa[:, None] + u @ Sh.T
            g, U_up = upstream_residual(it["s"])
            gmax = float(np.abs(g).max())
            if gmax > 1e-3:                        # far from the earlier times: refine them alone first,
                newton(upstream_residual, it["s"] - g / U_up, rtol=None, gtol=1e-3, max_iter=40,
                       what="the earlier times of a window")     # from this evaluation's step
                _, g, U_up = it["last"]
                gmax = float(np.abs(g).max())
            it["gmax"] = gmax
            s = it["last"][0] - g / U_up
            it["s"] = s
            if (s[1:] >= a).any():                 # a follower would read the current window
                raise _Long
            V_up, dV_up = upv(s)
            lag = tt[None, :] - s
            f = model.follower_rhs(gam, u, vn, V_up, lag, kernel)
            work[0] += R * (p + 1)

            def jacobian():
                fX = gam * model.block_coefficient(model.relative_flapping(vn, V_up, kernel(lag)), V_up, dV_up, lag,
                                                   U_up, kernel)
                fU = -gam * model.drag_slope(u)
                A = Sh[None] * fU[:, None, :] + np.matmul(Sh[None] * fX[:, None, :], Xmat[None])
                J = eye[None] - A[:, :, 1:]
                if not np.isfinite(J).all():
                    raise _Unresolved
                return J
            res = ua[:, None] + f @ Sh.T - u[:, 1:]
            if not np.isfinite(res).all():
                raise _Unresolved
            return -res, jacobian

        def converged(scale):
            return lambda v: scale(v) if it["gmax"] <= xtol else -1.0
        try:
            v = newton_system(residual, u[:, 1:], step_tol=converged(lambda v: 1e-3 * tol.min()),
                              stall_tol=converged(lambda v: 1e3 * _EPS * max(float(np.abs(ua).max()),
                                                                             float(np.abs(v).max()))),
                              reuse_jacobian_below=1e-7, max_iter=40, what="a common collocation window")
        except _Long:
            return "long"
        except (NotConverged, _Unresolved):
            return None
        u[:, 1:] = v
        x[:, 1:] = xa[:, None] + u @ Sh.T
        s = it["s"]
        c = u @ to_coef.T
        tail = np.max(np.abs(c[:, -3:]), axis=1)
        tolr = np.maximum(atol + rtol * np.max(np.abs(u), axis=1), 30 * _EPS * np.max(np.abs(u), axis=1))
        return u, x, s, c, float(np.max(tail / tolr))

    t = 0.0
    xa = -np.asarray(pb.offsets[1:], dtype=float)
    ua = np.asarray(pb.U0, dtype=float).copy()
    sa = leader.X_inv(xa + off_up)
    breaks = [[] for _ in range(R)]
    levels = [[] for _ in range(R)]
    targets = [[] for _ in range(R)]               # (position, level) where each follower breaks next
    for r in range(R):
        breaks[r].append(0.0)
        levels[r].append(0)
        if r + 1 < R and 1 < max_break_level:
            targets[r + 1].append((float(xa[r]), 1))
    h = 0.25
    first = None
    n_windows = 0
    fine = np.linspace(-1.0, 1.0, 2 * p + 1)
    vander_fine = C.chebvander(fine, p + 1)
    while t < t_end:
        periodic = K > 0 and t >= 1.0 and h <= 1.0
        if R > 1:                                   # the method of steps: shorter than every delay
            delay = float(np.min(t - sa[1:]))
            if delay < _CHAIN_MIN_DELAY:
                return None                         # a gap closing: flyer by flyer, with no such limit
            h = min(h, 0.9 * delay)
        b = min(t + h, t_end)
        got = solve(t, b, xa, ua, sa, periodic)
        if isinstance(got, str):                    # longer than a delay: the method of steps' limit
            h = 0.8 * (b - t)
            if h < _MIN_WINDOW:
                return None
            continue
        if got is None or got[4] > 1.0:
            if got is None and b - t < 1e-3:
                return None                         # leave it to the flyer-by-flyer route
            h = (b - t) * (0.5 if got is None else min(0.9, max(0.3, 0.9 * got[4] ** (-1.0 / p))))
            continue
        u, x, s, c, err = got
        # the earliest breaking point inside the window
        cx = np.zeros((R, p + 2))
        cx[:, :] = C.chebint(c, lbnd=-1, axis=1) * ((b - t) / 2)
        cx[:, 0] += xa
        hit_break = None
        for r in range(R):
            if targets[r] and x[r, -1] >= targets[r][0][0]:
                px = targets[r][0][0]
                z = brentq(lambda z: C.chebval(z, cx[r]) - px, -1.0, 1.0, xtol=1e-15)
                tb = t + (b - t) * (z + 1) / 2
                if hit_break is None or tb < hit_break[0]:
                    hit_break = (tb, r, px)
        if hit_break is not None:
            bb, q, px = hit_break
            got2 = [None]

            def miss(bb):                            # the window's end onto follower q's breaking point
                bb = float(bb)
                if bb - t <= 1e-14 * (1 + abs(t)):
                    return 0.0, 1.0                  # the breaking point is the window's start: no window left
                got2[0] = solve(t, bb, xa, ua, sa, periodic)
                if got2[0] is None or isinstance(got2[0], str):
                    raise _Unresolved
                return got2[0][1][q, -1] - px, got2[0][0][q, -1]
            try:
                b = float(newton(miss, bb, rtol=None, gtol=4 * _EPS * (1 + abs(px)), max_iter=6,
                                 what="a common window's end onto a breaking point"))
            except (NotConverged, _Unresolved):
                return None                         # leave it to the flyer-by-flyer route
            if b - t <= 1e-14 * (1 + abs(t)):
                b = t                               # the breaking point is the window's start
                x = np.broadcast_to(xa[:, None], x.shape)
            else:
                u, x, s, c, err = got2[0]
            cx = C.chebint(c, lbnd=-1, axis=1) * ((b - t) / 2)
            cx[:, 0] += xa
        if b - t <= 1e-14 * (1 + abs(t)):           # a breaking point at the window's start
            b = t
        else:
            if K == len(W["start"]):
                for key, arr in W.items():
                    new = np.empty((2 * arr.shape[0],) + arr.shape[1:])
                    new[:K] = arr[:K]
                    W[key] = new
            tt = t + (b - t) * (nodes + 1) / 2
            W["start"][K], W["h"][K], W["cU"][K], W["cX"][K] = t, b - t, c, cx
            W["cA"][K] = (tt[None, :] - s) @ to_coef.T
            W["x0"][K], W["u0"][K], W["err"][K] = xa, ua, err
            K += 1
            n_windows += 1
        # every follower whose breaking point is the window's end
        for r in range(R):
            while targets[r] and abs(x[r, -1] - targets[r][0][0]) <= 1e-11 * (1 + abs(targets[r][0][0])):
                lv = targets[r].pop(0)[1]
                breaks[r].append(float(b))
                levels[r].append(lv)
                if r + 1 < R and lv + 1 < max_break_level:
                    targets[r + 1].append((float(x[r, -1]), lv + 1))
            if targets[r] and x[r, -1] > targets[r][0][0]:
                return None                         # a breaking point passed unnoticed: flyer by flyer
        if b == t:
            continue
        # collisions and separations, on the gap polynomials (the flyer ahead in this same window)
        tf = t + (b - t) * (fine + 1) / 2
        Xf = cx @ vander_fine.T                     # (R, 2p+1)
        ahead = np.vstack([Ub * tf + lead(tf)[0], Xf[:-1]])
        gap = ahead - Xf
        ev = None
        for kind, g in ((Outcome.COLLISION, gap), (Outcome.BREAK_UP, None if d_break is None else d_break - gap)):
            if g is None:
                continue
            for r in np.nonzero((g <= 0).any(axis=1))[0]:
                j = int(np.nonzero(g[r] <= 0)[0][0])
                if j == 0:
                    te = t
                else:
                    def gfun(tv, r=r, kind=kind):
                        zv = 2 * (tv - t) / (b - t) - 1
                        xa_ = (Ub * tv + lead(np.array([tv]))[0][0]) if r == 0 else C.chebval(zv, cx[r - 1])
                        gg = xa_ - C.chebval(zv, cx[r])
                        return gg if kind is Outcome.COLLISION else d_break - gg
                    te = brentq(gfun, tf[j - 1], tf[j], xtol=1e-14)
                if ev is None or te < ev[0]:
                    ev = (te, kind, (int(r) + 1, int(r) + 2))
        if ev is not None:
            first = ev
            t = ev[0]
            break
        grow = 2.0 if err <= 0 else min(2.0, max(1.0, 0.9 * err ** (-1.0 / p)))
        h = (b - t) * grow if hit_break is None else max(h, b - t)
        t, xa, ua, sa = b, x[:, -1].copy(), u[:, -1].copy(), s[:, -1].copy()
        if t >= 1.0 and hit_break is None:
            k = int(np.searchsorted(W["start"][:K], t - 1.0, side="right")) - 1
            if 0 <= k < K - 1:
                e = W["err"][k]
                h = float(W["h"][k]) * (1.5 if e <= 0 else min(1.5, max(0.5, 0.9 * e ** (-1.0 / p))))
    nfev = work[0]
    tracks = [ChebTrack.from_windows(W["start"][:K], W["h"][:K], W["cU"][:K, r], W["cX"][:K, r], W["x0"][:K, r],
                                     W["u0"][:K, r], p) for r in range(R)]
    return RawRun.from_line(leader, pb.offsets, tracks, t_end=float(min(t, t_end)), event=first, nfev=nfev,
                            n_steps=n_windows, breaks=((),) + tuple(tuple(b) for b in breaks))
