r"""Perturbed nonlinear runs of a follower behind the leader (the check of the Floquet verdicts).

The two-flyer problem is integrated in the variable :math:`s(t)=X_1^{-1}(X_2(t))`:
:math:`\dot s=U_2/U_1(s)`, gap :math:`=X_1(t)-X_1(s)`, collision when :math:`s=t`; no root
finding in the right-hand side.  Many runs share one stacked adaptive run (:func:`~flapping_formations.solvers.ode.dop853`); a terminal event
(the smallest margin to collision or break-up over the active runs) stops the integrator,
the finished run is removed and the others continue.  The follower's equation is the
model's (:meth:`~flapping_formations.model.equations.Model.follower_rhs`) with :math:`\gamma_2`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics.validate import broadcast_shape, duration, in_range, positive_int, real_array
from ..model.laws import GAP_RANGE, check_chi
from .floquet import check_leader
from ..model.formation import Outcome
from ..model.signs import parse_sigma
from ..model.leader import LagSpline, Leader
from ..solvers.ode import RTOL_RANGE, dop853

__all__ = ["PerturbedRuns", "FollowerRuns", "perturbed_follower", "follower_runs", "TRENDS"]

TRENDS = ("returns", "settles", "grows")


@dataclass(frozen=True, repr=False)
class FollowerRuns:
    r"""Raw output of :func:`follower_runs` on the output times (NaN after a run ended).

    Attributes
    ----------
    s, U : ndarray, shape (n_runs, n_t)
        :math:`s=X_1^{-1}(X_2)` and :math:`U_2`.
    end_time : ndarray, shape (n_runs,)
        Collision or break-up time (NaN if the run completed).
    outcome : tuple of Outcome
    """

    s: np.ndarray
    U: np.ndarray
    end_time: np.ndarray
    outcome: tuple

    def __repr__(self):
        return f"FollowerRuns({len(self.outcome)} runs, {sum(o is Outcome.COMPLETED for o in self.outcome)} completed)"


def follower_runs(leader: Leader, V2, s0, U0, t_end, *, chi, d_break, t_eval, rtol=1e-10, atol=1e-12,
                  _flapping_pair=None) -> FollowerRuns:
    r"""Integrate many followers behind ``leader`` in the variable :math:`s=X_1^{-1}(X_2)`.

    .. math::  \dot s=\frac{U_2}{U_1(s)},\qquad
               \dot U_2=\gamma_2\Big(T\big(V_2(t)-V_1(s)K(t-s)\big)-D(U_2)\Big).

    ``V2(t, idx)`` returns the prescribed flapping of the runs ``idx`` at time t (shape (len(idx),)).
    Runs stop at collision (:math:`s=t`) or when the gap :math:`X_1(t)-X_1(s)` reaches ``d_break``
    (terminal events, located by the integrator).
    """
    f, model = leader.flapping, leader.model
    U1 = leader.U_small
    g = model.gamma_of(2)
    kernel = model.kernel(chi, checked=False)
    n_runs = len(s0)
    S = np.full((n_runs, len(t_eval)), np.nan)
    U = np.full((n_runs, len(t_eval)), np.nan)
    end_time = np.full(n_runs, np.nan)
    outcome = [Outcome.COMPLETED] * n_runs
    active = np.arange(n_runs)
    y = np.concatenate([np.asarray(s0, float), np.asarray(U0, float)])
    t0 = 0.0
    d_break = np.asarray(d_break, dtype=float)
    while active.size and t0 < t_end:
        m = active.size
        idx = active

        def rhs(t, y):
            s, u = y[:m], y[m:]
            out = np.empty(2 * m)
            out[:m] = u / U1(s)
            # (V_2(t), V_1(s)); _flapping_pair: the same in one call (see perturbed_follower)
            v2, v1 = (V2(t, idx), f(s)) if _flapping_pair is None else _flapping_pair(t, idx, s)
            out[m:] = model.follower_rhs(g, u, v2, v1, t - s, kernel)
            return out

        def margin(t, y):
            s = y[:m]
            return float(min(np.min(t - s), np.min(d_break[idx] - (leader.X(t) - leader.X(s)))))

        margin.terminal = True
        margin.direction = -1
        # output only at t_eval (no dense output kept: the integrator interpolates, with the same
        # interpolant, only the steps that hold output times or an event)
        sel = np.flatnonzero(t_eval >= t0) if t0 == 0.0 else np.flatnonzero(t_eval > t0)
        sol = dop853(rhs, (t0, t_end), y, rtol=rtol, atol=atol, t_eval=t_eval[sel], events=margin,
                     what=f"follower integration after t = {t0:.6g}")
        t1 = float(sol.t_events[0][0]) if sol.status == 1 else t_end
        if len(sol.t):                  # a list when no output time was reached
            cols = sel[:len(sol.t)]
            S[np.ix_(idx, cols)] = sol.y[:m]
            U[np.ix_(idx, cols)] = sol.y[m:]
        if sol.status == 1:
            ye = sol.y_events[0][0]
            s = ye[:m]
            coll = t1 - s
            cohe = d_break[idx] - (leader.X(t1) - leader.X(s))
            j = int(np.argmin(np.minimum(coll, cohe)))
            end_time[idx[j]] = t1
            outcome[idx[j]] = Outcome.COLLISION if coll[j] <= cohe[j] else Outcome.BREAK_UP
            keep = np.ones(m, bool)
            keep[j] = False
            active = idx[keep]
            y = np.concatenate([s[keep], ye[m:][keep]])
            # step just past the event so that the finished run's zero is not found again
            t0 = t1
        else:
            break
    for a in (S, U, end_time):
        a.setflags(write=False)
    return FollowerRuns(s=S, U=U, end_time=end_time, outcome=tuple(outcome))


@dataclass(frozen=True, repr=False)
class PerturbedRuns:
    r"""Outcome of nonlinear two-flyer runs (one row per run).

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Output times.
    gap : ndarray, shape (n_runs, n_t)
        :math:`X_1(t)-X_2(t)`; NaN after a run ended (collision or break-up).
    d, sigma, epsilon : ndarray, shape (n_runs,)
    outcome : tuple of Outcome
        ``COLLISION``, ``BREAK_UP`` (the gap reached ``d_break``: cohesion lost) or ``COMPLETED``.
    trend : tuple of str or None
        For completed runs: ``'returns'`` (the deviation from d decayed below half of :math:`|\epsilon|`
        by t_end), ``'settles'`` (a new gap: the deviation exceeds :math:`10|\epsilon|` and its period
        mean changed by less than :math:`10^{-3}` over the last two periods) or ``'grows'`` (neither); None for a
        run that ended.
    event_time : ndarray, shape (n_runs,)
        Collision or break-up time from the integrator's event location (NaN otherwise).
    final_gap : ndarray, shape (n_runs,)
        Period-mean gap over the last period (NaN if the run ended).
    d_break : ndarray, shape (n_runs,)
    """

    t: np.ndarray
    gap: np.ndarray
    d: np.ndarray
    sigma: np.ndarray
    epsilon: np.ndarray
    outcome: tuple
    trend: tuple
    event_time: np.ndarray
    final_gap: np.ndarray
    d_break: np.ndarray

    def __repr__(self):
        counts = {}
        for o, tr in zip(self.outcome, self.trend):
            key = tr or o.value
            counts[key] = counts.get(key, 0) + 1
        return f"PerturbedRuns({self.d.size} runs to t = {self.t[-1]:g}: {counts})"


MAX_SAMPLES = 5e7   # perturbed_follower's output bound (gap samples over all runs, ~400 MB)


_NO_TIMES = np.empty(0)


def perturbed_follower(leader: Leader, d, chi, sigma, epsilon, t_end, *, d_break=None, n_out: int = 50,
                       rtol: float = 1e-10) -> PerturbedRuns:
    r"""Nonlinear two-flyer runs: the follower flaps with its separation-preserving :math:`V_2` but starts at gap :math:`d+\epsilon`.

    .. math::  V_2(t)&=\sigma_2V_1(t)+V_1(t_2)K(t-t_2),\\
               X_2(0)&=-(d+\epsilon),\qquad U_2(0)=U_1(0).

    ``d``, ``sigma`` and ``epsilon`` broadcast against each other (one run per element); all runs
    are integrated in one stacked system (see the module docstring).

    Parameters
    ----------
    leader : Leader
    d : float or array
        Gap the follower's flapping is designed for, > 0.
    chi : float
    sigma : a single sign (see :func:`~flapping_formations.model.signs.parse_sigma`), or an array of them
    epsilon : float or array
        Initial gap error, :math:`0<|\epsilon|<d`.
    t_end : float
        Final time, > 0.
    d_break : float or array, optional
        Break-up gap (loss of cohesion); default d + 1.
    n_out : int
        Output samples per unit time, >= 4.

    Returns
    -------
    PerturbedRuns
    """
    check_leader(leader)
    chi = check_chi("chi", chi)
    t_end = duration("t_end", t_end)
    n_out = positive_int("n_out", n_out, minimum=4)
    rtol = in_range("rtol", rtol, *RTOL_RANGE)
    sig_in = np.atleast_1d(np.asarray(sigma, dtype=object))
    s_list = np.array([parse_sigma(v) for v in sig_in.ravel()], dtype=int).reshape(sig_in.shape)
    d_in = np.atleast_1d(real_array("d", d, lo=GAP_RANGE[0], hi=GAP_RANGE[1]))
    e_in = np.atleast_1d(real_array("epsilon", epsilon))
    broadcast_shape(d=d_in, sigma=s_list, epsilon=e_in)
    d_a, s_a, e_a = np.broadcast_arrays(d_in, s_list, e_in)
    d_a, s_a, e_a = d_a.ravel().copy(), s_a.ravel().copy(), e_a.ravel().copy()
    if n_out * t_end * d_a.size > MAX_SAMPLES:
        raise ValueError(f"n_out * t_end * (number of runs) must be <= {MAX_SAMPLES:g} stored gap samples (memory); "
                         f"got n_out = {n_out}, t_end = {t_end:g}, {d_a.size} runs: lower t_end or n_out")
    if np.any(np.abs(e_a) >= d_a) or np.any(e_a == 0):
        raise ValueError(f"epsilon must satisfy 0 < |epsilon| < d (a perturbation); got {epsilon}")
    gm = d_a + 1.0 if d_break is None else np.broadcast_to(real_array("d_break", d_break), d_a.shape).copy()
    if np.any(~(gm > d_a + np.abs(e_a))):
        raise ValueError(f"d_break must exceed d + |epsilon|; got {d_break}")
    ud, inv = np.unique(d_a, return_inverse=True)
    lag = LagSpline(leader, ud)
    f = leader.flapping
    kernel = leader.model.kernel(chi)

    def V2(t, idx):
        return pair(t, idx, _NO_TIMES)[0]

    def pair(t, idx, s):             # (V2(t, idx), V_1(s)) with one evaluation of the flapping
        psi = lag.scalar(t)[inv[idx]]
        m = idx.size
        fv = f(np.concatenate((t - psi, s, [t])))
        return s_a[idx] * fv[-1] + fv[:m] * kernel(psi), fv[m:2 * m]

    t_eval = np.linspace(0.0, t_end, int(round(n_out * t_end)) + 1)
    s0 = leader.X_inv(-(d_a + e_a))
    runs = follower_runs(leader, V2, s0, np.full(d_a.size, leader.U0), t_end, chi=chi, d_break=gm,
                         t_eval=t_eval, rtol=rtol, atol=rtol * 1e-2, _flapping_pair=pair)
    S = runs.s
    gap = np.where(np.isnan(S), np.nan, leader.X(t_eval)[None, :] - leader.X(np.nan_to_num(S)))
    trend = []
    final = np.full(d_a.size, np.nan)
    last = t_eval >= t_end - 1 + 1e-12
    prev = (t_eval >= t_end - 2 + 1e-12) & (t_eval < t_end - 1 + 1e-12)
    for i in range(d_a.size):
        if runs.outcome[i] is not Outcome.COMPLETED:
            trend.append(None)
            continue
        gl = float(np.mean(gap[i, last]))
        final[i] = gl
        dev = abs(gl - d_a[i])
        if dev < 0.5 * abs(e_a[i]):
            trend.append("returns")
        elif t_end >= 2 and dev > 10 * abs(e_a[i]) and abs(gl - np.mean(gap[i, prev])) < 1e-3 * max(dev, 1e-3):
            trend.append("settles")
        else:
            trend.append("grows")
    for a in (gap, d_a, s_a, e_a, final, gm, t_eval):
        a.setflags(write=False)
    return PerturbedRuns(t=t_eval, gap=gap, d=d_a, sigma=s_a, epsilon=e_a, outcome=runs.outcome,
                         trend=tuple(trend), event_time=runs.end_time, final_gap=final, d_break=gm)
