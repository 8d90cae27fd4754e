r"""The delay-differential formulation, solved by the method of steps, and its dense-output tools.

The state of a formation of N flyers is :math:`(X_1..X_N,\,U_1..U_N,\,t_2..t_N)` with

.. math::
    \dot X_n&=U_n,\qquad \dot t_n=\frac{U_n(t)}{U_{n-1}(t_n(t))},\\
    \dot U_n&=\gamma\Big(2\big[V_n(t)-V_{n-1}(t_n)e^{-(t-t_n)/\chi}\big]^2-U_n^{3/2}\Big),

a system with a state-dependent delay :math:`t-t_n(t)`.  While the gap is positive the
delay is bounded below, :math:`t-t_n\ge d_n/\max U_{n-1}>0`: the wake flyer n meets was
laid down a finite time ago.  A one-step method whose step is shorter than the current
smallest delay therefore reads :math:`U_{n-1}(t_n)` only from steps already accepted --
the *method of steps*.  :func:`method_of_steps` drives SciPy's DOP853 stepper one step at a
time, caps each step at half the time in which the earliest :math:`t_n` would reach the
start of the step, :math:`h\le\tfrac12\min_n(t-t_n)/\dot t_n`, stores every accepted step's
7th-degree interpolant in a :class:`Track` (the dense history), and stops and restarts
at every breaking point (where :math:`t_n` crosses a discontinuity time of flyer n-1).

No package in the environment integrates state-dependent delay equations (SciPy has no
delay solver; ``ddeint`` targets fixed delays; ``jitcdde`` accepts state-dependent delays
but is not installed and compiles generated C code at run time), hence this small driver
around SciPy's well-tested DOP853 stepper.

Also here, shared with the iterative formulation:

* :class:`PeriodicTable` -- rows of unit-period functions held as piecewise Chebyshev
  series on uniform panels, with a measured (never assumed) interpolation error; a
  scalar pure-Python path for the right-hand sides of scalar ODEs and a vectorised path.
* :class:`Track` -- the step-by-step dense output of a DOP853 integration, evaluable per
  query component, with a safeguarded Newton inversion of a monotone component.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

from scipy.integrate import DOP853
from scipy.optimize import brentq

from ..model.formation import Outcome
from ..numerics.roots import bracketed_newton, bracketed_newton_scalar
from .contract import Problem, RawRun

__all__ = [ "Track", "method_of_steps"]


PYTHON_RHS_MAX_FOLLOWERS = 24  # method_of_steps: plain-Python right-hand side up to this many followers
#                               (measured crossover ~28 followers, tests/benchmarks/bench_hot_paths.py)


class Track:
    r"""Dense output of a DOP853 integration, step by step.

    For step ``k`` on :math:`[t_k, t_k+h_k]` and :math:`\theta=(t-t_k)/h_k`, component ``c``
    is SciPy's DOP853 interpolant
    :math:`y=y_k+\theta(F_0+(1-\theta)(F_1+\theta(F_2+\dots)))` (nested from the top).
    Arrays: ``t0`` (K,), ``h`` (K,), ``y0`` (K, n), ``F`` (K, 7, n).  ``t_end`` is the end
    of the last step.
    """

    def __init__(self, n_comp: int, capacity: int = 256):
        self.n = n_comp
        self.K = 0
        self.t0 = np.empty(capacity)
        self.h = np.empty(capacity)
        self.y0 = np.empty((capacity, n_comp))
        self.F = np.empty((capacity, 7, n_comp))
        self.t_end = -np.inf
        self._py = None
        self._watch = None

    def watch(self, comps):
        """Also keep components ``comps`` as Python lists while steps are appended, for
        :meth:`watched_value` (a right-hand side in plain Python reads them without NumPy)."""
        if self.K:
            raise RuntimeError("watch() must be called before the first step is appended")
        self._watch = (list(comps), [], [], [], [])   # comps, t0, h, y0 per comp, F reversed per comp
        return self

    def watched_value(self, i: int, t: float) -> float:
        """Watched component ``comps[i]`` at one time: :meth:`value` in plain Python, the same arithmetic."""
        _, t0, h, y0, F = self._watch
        k = bisect_right(t0, t) - 1
        if k < 0:
            k = 0
        return self._spoly(F[k][i], y0[k][i], (t - t0[k]) / h[k])

    def append(self, t_old, h, y_old, F):
        if self._watch is not None:
            comps, wt, wh, wy, wF = self._watch
            wt.append(float(t_old))
            wh.append(float(h))
            wy.append(np.asarray(y_old)[comps].tolist())
            wF.append(np.asarray(F)[::-1, comps].T.tolist())
        if self.K == len(self.t0):
            cap = 2 * len(self.t0)
            for name in ("t0", "h", "y0", "F"):
                a = getattr(self, name)
                b = np.empty((cap,) + a.shape[1:])
                b[:self.K] = a[:self.K]
                setattr(self, name, b)
        k = self.K
        self.t0[k], self.h[k], self.y0[k], self.F[k] = t_old, h, y_old, F
        self.K += 1
        self.t_end = t_old + h

    def extend_from_solution(self, ode_solution):
        """Append every interpolant of a SciPy ``OdeSolution`` produced by DOP853."""
        for it in ode_solution.interpolants:
            self.append(it.t_old, it.h, it.y_old, np.asarray(it.F))

    def freeze(self):
        for name in ("t0", "h", "y0", "F"):
            a = getattr(self, name)[:self.K].copy()
            a.setflags(write=False)
            setattr(self, name, a)
        return self

    @property
    def t_start(self):
        return float(self.t0[0])

    def _poly(self, k, theta, comp):
        y = np.zeros_like(theta)
        for i in range(6, -1, -1):
            y = y + self.F[k, i, comp]
            y = y * (theta if (6 - i) % 2 == 0 else (1 - theta))
        return y + self.y0[k, comp]

    def value(self, t, comp):
        """Component ``comp[i]`` at ``t[i]`` (broadcast 1-D arrays; ``t`` within the track)."""
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self.t0[:self.K], t, side="right") - 1, 0, self.K - 1)
        return self._poly(k, (t - self.t0[k]) / self.h[k], comp)

    def value_all(self, t):
        """All components at ``t`` (1-D), shape (n, len t)."""
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self.t0[:self.K], t, side="right") - 1, 0, self.K - 1)
        th = ((t - self.t0[k]) / self.h[k])[:, None]
        y = np.zeros((t.size, self.n))
        for i in range(6, -1, -1):
            y += self.F[k, i, :]
            y *= th if (6 - i) % 2 == 0 else (1 - th)
        return (y + self.y0[k, :]).T

    def invert(self, x, comp_x: int, comp_dx: int):
        r"""Times :math:`s` with :math:`y_{c}(s)=x` for a monotone increasing component (vectorised).

        Safeguarded Newton on the step polynomial in :math:`\theta\in[0,1]`, using
        component ``comp_dx`` (the speed) as the derivative; bisection when a Newton
        step leaves the bracket.  ``x`` must lie within the track's range.
        """
        x = np.asarray(x, dtype=float)
        xs = self.y0[:self.K, comp_x]
        k = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, self.K - 1)
        x_lo = xs[k]
        x_hi = np.where(k + 1 < self.K, xs[np.minimum(k + 1, self.K - 1)], self.y0[k, comp_x] + self.F[k, 0, comp_x])
        th = np.clip((x - x_lo) / np.where(x_hi > x_lo, x_hi - x_lo, 1.0), 0.0, 1.0)
        h = self.h[k]

        def residual(th):
            return self._poly(k, th, comp_x) - x, h * self._poly(k, th, comp_dx)
        # converged in time, or the residual at the round-off of the position
        th = bracketed_newton(residual, th, np.zeros_like(th), np.ones_like(th),
                              xtol=4.5e-16 * (1 + np.abs(self.t0[k])) / h, gtol=4.5e-16 * (1 + np.abs(x)),
                              what="inversion of a flyer's position")
        return self.t0[k] + h * th

    # -- scalar pure-Python path ------------------------------------------------------
    def scalar_setup(self, comp_x: int, comp_dx: int):
        """Prepare Python lists for :meth:`scalar_value` and :meth:`scalar_invert`."""
        K = self.K
        xs = self.y0[:K, comp_x]
        x_end = float(self.y0[K - 1, comp_x] + self.F[K - 1, 0, comp_x])
        self._py = dict(
            t0=self.t0[:K].tolist(), h=self.h[:K].tolist(), xs=xs.tolist() + [x_end],
            yx=self.y0[:K, comp_x].tolist(), yd=self.y0[:K, comp_dx].tolist(),
            Fx=self.F[:K, ::-1, comp_x].tolist(), Fd=self.F[:K, ::-1, comp_dx].tolist(), last=[0])
        return self

    @staticmethod
    def _spoly(F, y0, th):
        y = 0.0
        odd = False
        for f in F:                     # F reversed: F_6 first
            y += f
            y *= (1.0 - th) if odd else th
            odd = not odd
        return y + y0

    def scalar_value(self, t: float) -> float:
        """Component ``comp_x`` of :meth:`scalar_setup` at one time."""
        p = self._py
        k = bisect_right(p["t0"], t) - 1
        k = min(max(k, 0), len(p["t0"]) - 1)
        return self._spoly(p["Fx"][k], p["yx"][k], (t - p["t0"][k]) / p["h"][k])

    def scalar_invert(self, x: float) -> float:
        """Scalar version of :meth:`invert` for the components given to :meth:`scalar_setup`."""
        p = self._py
        xs = p["xs"]
        k = p["last"][0]
        if not (xs[k] <= x < xs[k + 1]):
            k = min(max(bisect_right(xs, x) - 1, 0), len(p["t0"]) - 1)
            p["last"][0] = k
        Fx, yx, Fd, yd, h = p["Fx"][k], p["yx"][k], p["Fd"][k], p["yd"][k], p["h"][k]
        span = xs[k + 1] - xs[k]
        th = min(max((x - xs[k]) / span if span > 0 else 0.5, 0.0), 1.0)
        spoly = self._spoly

        def residual(th):
            return spoly(Fx, yx, th) - x, h * spoly(Fd, yd, th)
        # converged in time, or the residual is at the round-off of the position
        th = bracketed_newton_scalar(residual, th, 0.0, 1.0, 4.5e-16 * (1.0 + abs(p["t0"][k])) / h,
                                     4.5e-16 * (1.0 + abs(x)), what="inversion of a flyer's position")
        return p["t0"][k] + h * th


def method_of_steps(problem: Problem, *, step_fraction: float = 0.5, collision_gap: float = 1e-10,
                    max_break_level: int = 8) -> RawRun:
    r"""Integrate the delay equations of a formation (:class:`~flapping_formations.solvers.contract.Problem`) from t = 0.

    The state is :math:`(X_1..X_N, U_1..U_N, t_f)` with one earlier time :math:`t_f` per flyer
    that reads a wake (:math:`3N-1` equations for a line, :math:`3N` for a ring).  The history
    for :math:`t\le0` is the leader's periodic orbit for every flyer, so
    :math:`t_f(0)=X_1^{-1}(-d_f(0))` with :math:`d_f` the gap ahead of flyer f.  Every step is
    capped at ``step_fraction`` times :math:`\min_f(t-t_f)/\dot t_f`, the time in which
    :math:`t_f` would reach the start of the step; a query of the history beyond the last
    accepted step raises ``RuntimeError`` (it cannot happen while the cap holds).

    A closing gap makes the delay, hence the step, vanish in proportion to the gap; the
    collision is declared once a gap is below ``collision_gap`` plus ten times the error the
    steps allow in a position, :math:`10(\mathrm{atol}+\mathrm{rtol}\,|X_f|)` (a smaller gap
    is not resolved), and its time extrapolated linearly, :math:`t_c=t+d_f/(U_f-U_{up})`
    (error :math:`O(d_f^2)`).

    For up to ``PYTHON_RHS_MAX_FOLLOWERS`` followers the right-hand side runs in plain Python,
    flyer by flyer (several times faster on arrays this small); beyond, on NumPy arrays.  Both
    do the same arithmetic (``tests/test_delay.py`` checks that they take the same steps).

    Breaking points are stopped at and handed down the chain (around a ring) up to
    ``max_break_level`` hand-overs (the order of the discontinuity grows by one per hand-over).

    Returns
    -------
    RawRun
    """
    pb = problem
    N, LT, model, kernel = pb.n_flyers, pb.leader_table, pb.model, pb.kernel
    fol = pb.formation.followers(N)          # 0-based followers
    up = pb.formation.upstream(N)            # 0-based upstream flyer of each
    shift = pb.shift
    nf = fol.size
    nc = 2 * N + nf
    gammas = pb.gammas
    rtol, atol, t_end, d_break = pb.rtol, pb.atol, pb.t_end, pb.d_break
    hist = Track(nc)
    comp_U_up = N + up
    V_up = pb.flapping.vector(up + 1)
    V_all = pb.flapping.vector(np.arange(1, N + 1))
    state = {"overrun": 0.0}

    def rhs_vector(t, y):
        U = y[N:2 * N]
        s = y[2 * N:]
        U_up = LT.U_vec(s)
        fut = s > 0
        if fut.any():
            if s.max() > hist.t_end:
                state["overrun"] = max(state["overrun"], float(s.max() - hist.t_end))
            if hist.K:
                U_up[fut] = hist.value(s[fut], comp_U_up[fut])
        rel = V_all(np.full(N, t))
        rel[fol] = model.relative_flapping(rel[fol], V_up(s), kernel(t - s))
        dU = model.acceleration(gammas, rel, U)
        return np.concatenate([U, dU, U[fol] / U_up])

    # The same right-hand side in plain Python, one flyer at a time: for a few followers the
    # ~40 NumPy calls on arrays of a few elements above cost several times the arithmetic.
    rhs = rhs_vector
    if nf <= PYTHON_RHS_MAX_FOLLOWERS:
        fol_l, up_l = fol.tolist(), up.tolist()
        V_py = [pb.flapping.scalar(n) for n in range(1, N + 1)]
        g_py = np.asarray(gammas, dtype=float).tolist()
        free = sorted(set(range(N)) - set(fol_l))                # the leader of a line
        acc_py = {n: model.scalar_acceleration(g_py[n]) for n in free}
        fol_py = [model.scalar_follower(g_py[f], kernel) for f in fol_l]   # the model's B and acceleration
        U_lead = LT.U
        n2 = 2 * N
        hist.watch((N + up).tolist())

        def rhs(t, y):
            yl = y.tolist()
            out = yl[N:n2] + [0.0] * (N + nf)
            for n in free:
                out[N + n] = acc_py[n](V_py[n](t), yl[N + n])
            for j in range(nf):
                f, s = fol_l[j], yl[n2 + j]
                if s > 0:
                    if s > hist.t_end:
                        state["overrun"] = max(state["overrun"], s - hist.t_end)
                    U_up = hist.watched_value(j, s) if hist.K else U_lead(s)
                else:
                    U_up = U_lead(s)
                out[N + f] = fol_py[j](yl[N + f], V_py[f](t), V_py[up_l[j]](s), t - s)
                out[n2 + j] = yl[N + f] / U_up
            return np.array(out)

    def gaps_of(y):
        return y[up] + shift - y[fol]

    y0 = np.concatenate([-pb.offsets, [pb.leader.U0] if not pb.formation.closed else [], pb.U0,
                         [LT.X_inv(-g) for g in pb.gap_ahead]])
    breaks = [[] for _ in range(N)]          # discontinuity times of each flyer
    levels = [[] for _ in range(N)]          # their orders (hand-overs since t = 0)
    active = [[] for _ in range(N)]          # those still below the integrator's order
    active_lv = [[] for _ in range(N)]
    for f in fol:
        breaks[f], levels[f], active[f], active_lv[f] = [0.0], [0], [0.0], [0]
    passed = [0] * N                         # index of the next unpassed upstream break
    counters = {"nfev": 0}
    first = None

    def detect(t_old, y_old, t_new, y_new, dense):
        """Earliest breaking-point crossing / gap event inside the step, or None."""
        best = None
        for j in range(nf):
            f, u = fol[j], up[j]
            B, k = active[u], passed[f]
            c = 2 * N + j
            if k < len(B) and y_new[c] >= B[k]:
                b = B[k]
                if y_old[c] >= b:      # already reached at the start of the step
                    tau = t_old
                else:
                    tau = brentq(lambda s: dense(s)[c] - b, t_old, t_new, xtol=1e-15,
                                 rtol=4 * np.finfo(float).eps)
                if best is None or tau < best[0]:
                    best = (tau, "break", j)
        g_new = gaps_of(y_new)
        g_old = gaps_of(y_old)
        for j in range(nf):
            f, u, sh = fol[j], up[j], shift[j]
            for kind, level, cross in ((Outcome.COLLISION, 0.0, g_new[j] <= 0.0),
                                       (Outcome.BREAK_UP, d_break, d_break is not None and g_new[j] >= d_break)):
                if cross and (kind is Outcome.COLLISION or g_old[j] < level):
                    tau = brentq(lambda s: dense(s)[u] + sh - dense(s)[f] - level, t_old, t_new,
                                 xtol=1e-15, rtol=4 * np.finfo(float).eps)
                    if best is None or tau < best[0]:
                        best = (tau, kind, j)
        return best

    def advance(t0, y0, bound, final_window):
        solver = DOP853(rhs, t0, y0, bound, rtol=rtol, atol=atol)
        try:
            while solver.status == "running":
                t_old, y_old = solver.t, solver.y.copy()
                # t_f(t_old + h) ~ t_f(t_old) + h dt_f/dt must stay below t_old
                solver.max_step = step_fraction * float(np.min((t_old - y_old[2 * N:]) / solver.f[2 * N:]))
                state["overrun"] = 0.0
                solver.step()
                if solver.status == "failed":
                    raise RuntimeError(f"delay formulation: DOP853 failed at t = {solver.t:.6g}")
                if state["overrun"] > 0:
                    raise RuntimeError("delay formulation: a stage read the history "
                                       f"{state['overrun']:.2e} beyond the last accepted step")
                dense = solver.dense_output()
                ev = detect(t_old, y_old, solver.t, solver.y, dense)
                if ev is not None and ev[0] < final_window:
                    return ("event", t_old, y_old, ev)
                hist.append(t_old, solver.t - t_old, y_old, dense.F)
                g = gaps_of(solver.y)
                # a gap below the positions' own error (atol + rtol |X| per step) is not resolved:
                # integrating on into it only shrinks the steps until DOP853 gives up
                floor = collision_gap + 10.0 * (atol + rtol * np.abs(solver.y[fol]))
                j = int(np.argmin(g - floor))
                if g[j] <= floor[j]:
                    dv = solver.y[N + fol[j]] - solver.y[N + up[j]]
                    return ("floor", solver.t, solver.y.copy(), (solver.t + g[j] / dv if dv > 0 else solver.t,
                                                                 Outcome.COLLISION, j))
            return ("done", solver.t, solver.y.copy(), None)
        finally:
            counters["nfev"] += solver.nfev

    def pair(j):
        return (int(up[j]) + 1, int(fol[j]) + 1)

    t, y, bound, pending = 0.0, y0, t_end, None
    while True:
        window = bound - 1e-9 * (1 + abs(bound)) if pending is not None else np.inf
        if bound - t <= 1e-13 * (1 + abs(t)):       # the pending event is where we stand
            kind, ev = "done", None
        else:
            kind, t1, y1, ev = advance(t, y, bound, window)
            if kind == "event":
                t, y, bound, pending = t1, y1, ev[0], ev
                continue
            t, y = t1, y1
        if kind == "floor":
            # the result ends at the extrapolated collision, a gap/(U_f - U_up) < 1e-9 ahead;
            # the last step's interpolant covers that sliver
            first = (ev[0], ev[1], pair(ev[2]))
            t = ev[0]
            break
        if pending is None:
            break
        _, what, jn = pending
        if what == "break":
            # register every follower whose t_f has reached its next upstream breaking point
            # here (to within the integration tolerance): in a rigid formation they all
            # arrive at once, and separate restarts a round-off apart would only cost work
            for j in range(nf):
                f, u = fol[j], up[j]
                B, k = active[u], passed[f]
                if j == jn or (k < len(B) and y[2 * N + j] >= B[k] - max(1e-10, rtol) * (1 + abs(B[k]))):
                    lv = active_lv[u][k] + 1
                    breaks[f].append(t)
                    levels[f].append(lv)
                    if lv + 1 < max_break_level:       # its hand-over downstream still matters
                        active[f].append(t)
                        active_lv[f].append(lv)
                    passed[f] += 1
        else:
            first = (t, what, pair(jn))
            break
        pending, bound = None, t_end

    track = hist.freeze()

    def X(s):
        return track.value_all(s)[:N]

    def U(s):
        return track.value_all(s)[N:2 * N]

    def T(s):
        return track.value_all(s)[2 * N:]

    return RawRun(t_end=t, event=first, nfev=counters["nfev"], n_steps=track.K,
                  breaks=tuple(tuple(b) for b in breaks), X=X, U=U, T=T)
