r"""Robustness of separation-preserving flapping: aerodynamic lags of the thrust, and noise.

The paper assumes (its stated limitations) that a follower implements its flapping
instantly and exactly.  This module relaxes both assumptions for the two-flyer block and
measures the consequences.

What the follower senses and commands
-------------------------------------
In the paper's rule the follower flaps :math:`V_2(t)=\sigma V_1(t)+V_1(t_2)K(t-t_2)` for its
*believed* gap d: it needs the leader's flapping and d, neither of which depends on where the
follower actually is.  A delay in sensing those inputs is a known time shift of a periodic
signal, which the follower can compensate by advancing its schedule; the flapping is open
loop (it does not depend on the follower's measured position), so a sensing or actuation delay
cannot move a stability boundary.  Sensing delays matter only in a feedback law (the feedback
chapter).  The loop through which the formation is (de)stabilised is the wake: a displaced
follower meets another phase of the wake, its *relative flapping* :math:`B=V_2-V_1(s)K(t-s)` (the
flow it feels, :math:`s=X_1^{-1}(X_2)`) changes, and so does its thrust.  The two lags studied here
are *aerodynamic lags*: lags in the thrust's response to the wake met, on that loop, named
``thrust_delay`` (:math:`\tau`, a pure delay) and ``thrust_lag`` (:math:`\tau_a`, a for aerodynamic:
the time constant of a first-order lag) in the signatures.  A sensing delay is the feedback
law's ``tau_s`` (:mod:`flapping_formations.model.feedback`).

Aerodynamic delay :math:`\tau` (``thrust_delay``)
    The thrust the follower produces at time t is the one set by the relative flow it met at
    :math:`t-\tau`: :math:`\dot U_2=\gamma\,(T(B(t-\tau))-D(U_2(t)))`.  The follower knows
    :math:`\tau` and plans ahead so that the constant-gap state stays exact:
    :math:`V_2(t)=\sigma V_1(t+\tau)+V_1(t_2)K(t-t_2)`, hence :math:`B(t-\tau)=\sigma V_1(t)` on the
    base state and the follower's thrust equals the leader's.
First-order aerodynamic lag :math:`\tau_a` (``thrust_lag``)
    The effective relative flapping that sets the thrust, b, follows the relative flow met through a
    first-order lag (the thrust builds up over a time :math:`\tau_a`), :math:`\tau_a\dot b=B-b`, and the thrust is :math:`T(b)`; the command is pre-compensated,
    :math:`V_2=\sigma(V_1+\tau_aV_1')+V_1(t_2)K(t-t_2)`, so that again :math:`b=\sigma V_1` on the
    base state.

Both together: :math:`\tau_a\dot b=B-b`, :math:`\dot U_2=\gamma(T(b(t-\tau))-D(U_2))`.

Linearisation with delay and lag
--------------------------------
With :math:`x=\delta X_2` and :math:`k(t)=\partial B/\partial X_2=-W_s(t)/U_1(t_2)`
(:meth:`~flapping_formations.model.equations.Model.wake_slope`), :math:`g(t)=T'(\sigma V_1(t))` and
:math:`c(t)=D'(U_1(t))`:

.. math::
    \tau_a=0:&\quad \dot x=u,\quad \dot u=\gamma\big(g(t)k(t-\tau)\,x(t-\tau)-c(t)u\big),\\
    \tau_a>0:&\quad \dot x=u,\quad \dot u=\gamma\big(g(t)\beta(t-\tau)-c(t)u\big),\quad
    \tau_a\dot\beta=k(t)x-\beta .

At :math:`\tau=\tau_a=0` this is the block of :mod:`flapping_formations.analysis.floquet`
(:math:`g\,k=F`).  For :math:`\tau>0` it is a linear DDE with period-1 coefficients, whose
state is a history segment: its Floquet multipliers are the eigenvalues of the monodromy
operator that maps the segment on :math:`[-\tau,0]` to the one on :math:`[1-\tau,1]`.

Discretised monodromy operator
------------------------------
:func:`delayed_stability` represents the segment by its values on the uniform grid
:math:`t_j=j/n` and hands it to the fixed-step engine
:func:`~flapping_formations.solvers.fixed_step.delay_march`, which advances it by classical RK4
with the delayed values read by 4-point Lagrange interpolation on the grid (for :math:`\tau\ge h` every delayed time lies in the
stored past; the stencil and weights are the same at every step because the grid is
uniform).  One period is n steps, so the segment maps onto the same grid and the discrete
operator is a square matrix, built by propagating every unit segment.  This is a
fourth-order method of steps: its eigenvalues converge to the exact multipliers like
:math:`h^4` (the eigenfunctions are smooth although the unit segments are not; Breda, Maset &
Vermiglio's analysis of discretised monodromy operators), and ``tests/test_robustness.py``
fits the order.  Nonlinear runs of the same model (:func:`delayed_runs`: the full equations
on the same engine) grow or decay at the rate of the leading multiplier.

Noise
-----
:class:`FlappingNoise` perturbs every follower's flapping by :math:`\eta\,\xi_n(t)`, where
:math:`\xi_n` is a discrete Ornstein--Uhlenbeck (AR(1)) sequence of correlation time
:math:`\tau_c` on knots spaced :math:`\Delta`, smoothed by a cubic B-spline and scaled to unit
variance at the knots (so :math:`\eta` is the RMS perturbation, in units of the leader's
flapping amplitude); :math:`\xi_n=0` before t = 0.  The process is smooth (C²), so the batched
adaptive engine (:func:`~flapping_formations.solvers.batch.simulate_batch`, which takes it as
``noise``) stays accurate, and is evaluated at any time, including the earlier times at
which a follower meets the noisy wake of the flyer ahead.  :func:`noise_outcomes` runs
a seeded ensemble for each noise level on that engine (through
:func:`~flapping_formations.solvers.sweep.sweep`, cached by content) and reports the probability of collision (gap to 0) or break-up (a gap
doubles) within the horizon, with Wilson score intervals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..numerics.validate import MAX_STEPS, check_work, duration, grid, in_range, positive, positive_int, real_array, times
from ..model.equations import CHI_RANGE
from ..model.laws import GAP_RANGE, check_chi, check_gap, check_gaps
from ..analysis.floquet import check_leader, two_flyer_stability
from ..solvers.fixed_step import delay_march, history_points, rk4_steps
from ..numerics.neutral import EIGEN_BAND, below_one, verdict
from ..model.signs import parse_sigma
from ..solvers.simulation import LeaderTable
from ..model.leader import Leader
from ..numerics.stats import wilson_interval

__all__ = ["THRUST_DELAY_RANGE", "THRUST_LAG_RANGE", "ETA_RANGE", "DelayedStability", "delayed_stability", "delay_coefficients",
           "DelayMap", "delay_map", "TolerableDelay", "tolerable_delay", "lag_boundary", "DelayedRuns", "delayed_runs", "growth_rate", "FlappingNoise",
           "NoiseOutcomes", "noise_outcomes", "ensemble_point", "OperatorChecks", "operator_checks", "delay_summary",
           "matched_noise"]

THRUST_DELAY_RANGE = (1e-3, 2.0)     # thrust_delay = 0 or in this range (>= one step h is needed by the scheme)
THRUST_LAG_RANGE = (1e-3, 10.0)      # thrust_lag = 0 or in this range
ETA_RANGE = (0.0, 100.0)       # RMS noise level (leader amplitude 1); the chapter's levels are in [0, 10]


def _delay(name, value, rng):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 0 or a real number in [{rng[0]:g}, {rng[1]:g}]; got {value!r}") from None
    if v == 0.0:
        return 0.0
    if not (rng[0] <= v <= rng[1]):
        raise ValueError(f"{name} must be 0 or lie in [{rng[0]:g}, {rng[1]:g}]; got {value!r}")
    return v


# --------------------------------------------------------------------------------------------
# the fixed-step method of steps (shared by the linear monodromy and the nonlinear runs)
# --------------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------------
# linearisation
# --------------------------------------------------------------------------------------------
def delay_coefficients(leader: Leader, d, chi, sigma, thrust_delay, n_steps: int):
    r"""Coefficients of the delayed block on the half-step grid :math:`t_j=j/(2n)`, j = 0..2n.

    Returns ``(g, k, k_delayed, c)``, each shape (..., 2n+1) broadcasting over ``d``, ``chi``,
    ``sigma`` (arrays allowed): :math:`g=T'(\sigma V_1(t))`, :math:`k(t)=-W_s/U_1(t_2)`,
    :math:`k(t-\tau)` (:math:`\tau` = ``thrust_delay``, a scalar or one per member) and :math:`c=D'(U_1(t))` (see the module docstring).
    """
    check_leader(leader)
    model, f = leader.model, leader.flapping
    n_steps = positive_int("n_steps", n_steps, minimum=2, maximum=10**6)
    tg = np.arange(2 * n_steps + 1) / (2 * n_steps)
    d = real_array("d", d, lo=GAP_RANGE[0], hi=GAP_RANGE[1])[..., None]
    chi = real_array("chi", chi, lo=CHI_RANGE[0], hi=CHI_RANGE[1])[..., None]
    sigma = real_array("sigma", sigma)[..., None]
    if not np.all(np.abs(sigma) == 1):
        raise ValueError(f"sigma must be +1 or -1 (or an array of them); got {sigma.ravel()!r}")
    tau = real_array("thrust_delay", thrust_delay, lo=0.0, hi=THRUST_DELAY_RANGE[1])
    tau = float(tau) if tau.ndim == 0 else tau
    kernel = model.kernel(chi, checked=False)

    def k_of(t):
        s = leader.earlier_time(np.broadcast_to(t, np.broadcast(t, d).shape), np.broadcast_to(d, np.broadcast(t, d).shape))
        return -model.wake_slope(f(s), f.derivative(s), t - s, kernel) / leader.U(s)

    g = model.thrust_slope(sigma * f(tg))
    k = k_of(tg)
    if np.ndim(tau) > 0:                                   # one delay per member (root finding)
        kd = k_of(tg - np.asarray(tau, dtype=float)[..., None])
    else:
        kd = k if tau == 0 else k_of(tg - tau)
    c = model.damping(leader.U(tg))
    return g, k, kd, c


@dataclass(frozen=True, repr=False)
class DelayedStability:
    r"""Floquet multipliers of the follower's block with an aerodynamic delay and first-order lag.

    Attributes
    ----------
    d, chi, thrust_delay, thrust_lag : float
        ``thrust_delay`` is :math:`\tau`, ``thrust_lag`` :math:`\tau_a` (periods).
    sigma : int
    multipliers : ndarray of complex, shape (n_keep,)
        The largest eigenvalues of the discretised monodromy operator, by decreasing modulus.
    max_abs : float
        :math:`\max|\mu|`; stable iff < 1.
    stable : bool
    verdict : str
    n_steps : int
        Grid steps per period.
    size : int
        Dimension of the discretised operator (history values plus the undelayed state).
    """

    d: float
    chi: float
    sigma: int
    thrust_delay: float
    thrust_lag: float
    multipliers: np.ndarray
    max_abs: float
    stable: bool
    verdict: str
    n_steps: int
    size: int

    def __repr__(self):
        return (f"DelayedStability(d={self.d:g}, chi={self.chi:g}, sigma={self.sigma:+d}, "
                f"thrust_delay={self.thrust_delay:g}, thrust_lag={self.thrust_lag:g}, max_abs={self.max_abs:.6g}, {self.verdict}, n_steps={self.n_steps})")


def _n_steps(leader, tau, n_steps, tau_a=0.0):
    n = rk4_steps(leader, n_steps)
    if tau_a > 0 and tau_a * n < 1:
        if n_steps is not None:
            raise ValueError(f"n_steps must be >= 1/thrust_lag = {math.ceil(1 / tau_a)} for thrust_lag = {tau_a:g} (RK4 resolves "
                             f"the lag only with steps h <= tau_a); got {n_steps!r}")
        n = int(math.ceil(1 / tau_a))
    if tau > 0 and tau * n < 1:
        if n_steps is not None:
            raise ValueError(f"n_steps must be >= 1/thrust_delay = {math.ceil(1 / tau)} for thrust_delay = {tau:g} (the delayed "
                             f"times must lie in the stored past); got {n_steps!r}")
        n = int(math.ceil(1 / tau))
    return n


def _monodromy_operators(leader, d, chi, sigma, tau, tau_a, n):
    """Discretised monodromy operators, shape batch + (m, m), for broadcast arrays d, chi, sigma."""
    g, k, kd, c = delay_coefficients(leader, d, chi, sigma, tau, n)
    gam = leader.gamma
    batch = np.broadcast(g[..., 0], kd[..., 0]).shape
    g, k, kd, c = (np.broadcast_to(a, batch + (2 * n + 1,)) for a in (g, k, kd, c))
    lag = tau_a > 0
    p = 3 if lag else 2
    dl = 2 if lag else 0                                 # the delayed component: beta or x
    if np.ndim(tau) > 0:
        tau = np.broadcast_to(np.asarray(tau, dtype=float), batch)
    L = history_points(tau, n)
    m = L + p - 1                                         # unknowns: delayed component on L points, others at 0
    hist = np.zeros((L, p) + batch + (m,))
    for i in range(L):
        hist[i, dl, ..., i] = 1.0
    others = [q for q in range(p) if q != dl]
    for j, q in enumerate(others):
        hist[-1, q, ..., L + j] = 1.0
    expand = (Ellipsis, None)

    if lag:
        def rhs(j, y, yd):
            x, u, b = y
            return np.stack([u, gam * (g[..., j][expand] * yd - c[..., j][expand] * u),
                             (k[..., j][expand] * x - b) / tau_a])
    else:
        def rhs(j, y, yd):
            x, u = y
            return np.stack([u, gam * (g[..., j][expand] * kd[..., j][expand] * yd - c[..., j][expand] * u)])

    buf = delay_march(rhs, hist, tau, n, 1, dl)
    M = np.concatenate([buf[:, dl], buf[-1, others]], axis=0)       # (m, batch..., m)
    return np.moveaxis(M, 0, -2)


def delayed_stability(leader: Leader, d, chi, sigma, *, thrust_delay=0.0, thrust_lag=0.0, n_steps: int | None = None,
                      n_keep: int = 4) -> DelayedStability:
    r"""Floquet multipliers of the two-flyer block with an aerodynamic delay and a first-order aerodynamic lag of the thrust.

    Parameters
    ----------
    leader : Leader
    d, chi : float
        Gap and wake persistence, > 0.
    sigma : sign (see :func:`~flapping_formations.model.signs.parse_sigma`)
    thrust_delay : float
        :math:`\tau`, the delay of the thrust behind the wake met, 0 or in ``THRUST_DELAY_RANGE`` (periods).
    thrust_lag : float
        :math:`\tau_a`, the time constant of the first-order aerodynamic lag, 0 or in ``THRUST_LAG_RANGE``.
    n_steps : int, optional
        Grid steps per period (default :func:`~flapping_formations.solvers.fixed_step.default_steps`, raised so
        that the step does not exceed ``thrust_delay`` or ``thrust_lag``).
    n_keep : int
        Number of multipliers returned (>= 1).

    Returns
    -------
    DelayedStability
    """
    check_leader(leader)
    d, chi = check_gap("d", d), check_chi("chi", chi)
    sig = parse_sigma(sigma)
    tau = _delay("thrust_delay", thrust_delay, THRUST_DELAY_RANGE)
    tau_a = _delay("thrust_lag", thrust_lag, THRUST_LAG_RANGE)
    n_keep = positive_int("n_keep", n_keep, minimum=1)
    n = _n_steps(leader, tau, n_steps, tau_a)
    M = _monodromy_operators(leader, d, chi, sig, tau, tau_a, n)
    mu = np.linalg.eigvals(M)
    if not np.all(np.isfinite(mu)):
        raise RuntimeError(f"delayed monodromy not finite (d = {d:g}, chi = {chi:g}, thrust_delay = {tau:g}); pass a larger "
                           "n_steps")
    mu = mu[np.argsort(-np.abs(mu))][:n_keep]
    mu.setflags(write=False)
    mx = float(np.abs(mu[0]))
    return DelayedStability(d=d, chi=chi, sigma=sig, thrust_delay=tau, thrust_lag=tau_a, multipliers=mu, max_abs=mx,
                            stable=below_one(mx, EIGEN_BAND), verdict=verdict(mx, EIGEN_BAND), n_steps=n, size=M.shape[-1])


# --------------------------------------------------------------------------------------------
# the delay map
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, repr=False)
class DelayMap:
    r"""Stability of both signs on a :math:`(d,\chi)` grid for several delays, and the largest tolerable delay.

    Attributes
    ----------
    d, chi, thrust_delay : ndarray, shapes (n_d,), (n_chi,), (n_delay,)
        ``thrust_delay`` (the delays :math:`\tau`) increasing, starting at 0.
    thrust_lag : float
    max_abs : ndarray, shape (2, n_delay, n_d, n_chi)
        :math:`\max|\mu|` for :math:`\sigma=+1` (row 0) and :math:`-1` (row 1).
    max_delay : ndarray, shape (n_d, n_chi)
        Largest delay up to which a stable sign exists: the first delay at which neither sign is
        stable (:math:`\log\min_\sigma\max|\mu_\sigma|` interpolated linearly between grid delays); the
        follower may change its sign with the delay.  0 where no sign is stable at :math:`\tau=0`.
    censored : ndarray of bool, shape (n_d, n_chi)
        A sign stays stable up to the largest delay scanned (``max_delay`` is then ``thrust_delay[-1]``, a
        lower bound).
    best_sign : ndarray of int, shape (n_d, n_chi)
        The sign that is stable just below ``max_delay`` (0 where none is stable at :math:`\tau=0`).
    n_steps : int
    """

    d: np.ndarray
    chi: np.ndarray
    thrust_delay: np.ndarray
    thrust_lag: float
    max_abs: np.ndarray
    max_delay: np.ndarray
    censored: np.ndarray
    best_sign: np.ndarray
    n_steps: int

    def __repr__(self):
        return (f"DelayMap({self.d.size} d x {self.chi.size} chi, thrust_delay in [{self.thrust_delay[0]:g}, {self.thrust_delay[-1]:g}] "
                f"({self.thrust_delay.size}), thrust_lag={self.thrust_lag:g}, median max_delay {float(np.median(self.max_delay)):.3g})")

    def stable(self, sigma, delay_index: int) -> np.ndarray:
        """Boolean (n_d, n_chi): sign ``sigma`` stable at the delay ``thrust_delay[delay_index]``."""
        return self.max_abs[0 if parse_sigma(sigma) > 0 else 1, delay_index] < 1


def _first_loss(tau, mx):
    """First delay at which log(mx) crosses 0 along the first axis (tau[-1] and True if it never does)."""
    lg = np.log(mx)
    n = tau.size
    out = np.full(lg.shape[1:], tau[-1])
    cens = np.ones(lg.shape[1:], dtype=bool)
    for i in range(n - 1, 0, -1):                          # keep the first crossing: sweep from the end
        cross = (lg[i - 1] < 0) & (lg[i] >= 0)
        frac = np.where(cross, -lg[i - 1] / np.where(cross, lg[i] - lg[i - 1], 1.0), 0.0)
        t = tau[i - 1] + frac * (tau[i] - tau[i - 1])
        out = np.where(cross, t, out)
        cens = np.where(cross, False, cens)
    # a sign unstable at tau = 0 never counts
    out = np.where(lg[0] < 0, out, 0.0)
    cens = cens & (lg[0] < 0)
    # stability lost at some grid delay but never crossed between neighbours cannot happen: lg[0] < 0 and
    # some later lg >= 0 implies a first crossing
    return out, cens


def delay_map(leader: Leader, d_values, chi_values, delay_values, *, thrust_lag=0.0, n_steps: int | None = None,
              label: str = "delay map") -> DelayMap:
    r"""Stability of :math:`\sigma=\pm1` with delay on a :math:`(d,\chi)` grid, and the largest delay with a stable sign.

    ``delay_values`` (thrust delays :math:`\tau`) must be increasing, start at 0 and lie in ``THRUST_DELAY_RANGE`` otherwise (``thrust_lag``: see :func:`delayed_stability`); all
    points :math:`(\sigma,d,\chi)` of one delay are marched together (one batch of the fixed-step engine).  Progress is shown per delay.

    Returns
    -------
    DelayMap
    """
    from ..numerics.progress import progress
    check_leader(leader)
    d = check_gaps("d_values", d_values)
    chi = grid("chi_values", chi_values, *CHI_RANGE)
    tau = grid("delay_values", delay_values, 0.0, THRUST_DELAY_RANGE[1])
    if tau.ndim != 1 or tau.size < 2 or tau[0] != 0 or np.any(np.diff(tau) <= 0):
        raise ValueError(f"delay_values must be increasing, start at 0 and have >= 2 values; got {delay_values!r}")
    for t in tau[1:]:
        _delay("delay_values", t, THRUST_DELAY_RANGE)
    tau_a = _delay("thrust_lag", thrust_lag, THRUST_LAG_RANGE)
    n = _n_steps(leader, float(tau[1]), n_steps, tau_a)
    sig = np.array([1, -1])

    def compute():
        mx = np.empty((2, tau.size, d.size, chi.size))
        for i, t in enumerate(progress(tau, label)):
            M = _monodromy_operators(leader, d[None, :, None], chi[None, None, :], sig[:, None, None], float(t),
                                     tau_a, n)
            mx[:, i] = np.max(np.abs(np.linalg.eigvals(M)), axis=-1)
        if not np.all(np.isfinite(mx)):
            raise RuntimeError("delay_map: a multiplier is not finite; pass a larger n_steps")
        return mx

    mx = _cached_array("delay_map", compute, leader, d, chi, tau, tau_a, n)
    # some sign is stable at a delay iff the smaller of the two signs' max|mu| is < 1
    max_delay, cens = _first_loss(tau, np.min(mx, axis=0))
    # the sign stable just below max_delay: the better one at the last grid delay before the loss
    last = np.clip(np.searchsorted(tau, max_delay, side="left") - 1, 0, tau.size - 1)
    last = np.where(cens, tau.size - 1, last)
    at_last = np.take_along_axis(mx, np.broadcast_to(last[None, None], (2, 1) + last.shape), 1)[:, 0]
    best_sign = np.where(max_delay > 0, sig[np.argmin(at_last, axis=0)], 0)
    for a in (d, chi, tau, mx, max_delay, cens, best_sign):
        a.setflags(write=False)
    return DelayMap(d=d, chi=chi, thrust_delay=tau, thrust_lag=tau_a, max_abs=mx, max_delay=max_delay, censored=cens,
                    best_sign=best_sign, n_steps=n)


@dataclass(frozen=True, repr=False)
class TolerableDelay:
    r"""The largest lag up to which a stable sign exists, each stability boundary found by root finding.

    Attributes
    ----------
    d, chi : ndarray, shapes (n_d,), (n_chi,)
    max_delay : ndarray, shape (n_d, n_chi)
        First lag at which neither sign is stable (0 where none is stable without lag): each sign's
        loss of stability located by regula falsi on :math:`\log\max|\mu_\sigma(\tau)|` to ``xtol``,
        the follower switching to the other sign where that one is stable at the loss.
    censored : ndarray of bool, shape (n_d, n_chi)
        A sign is still stable at the largest lag of the bracketing grid (``max_delay`` its value).
    best_sign : ndarray of int, shape (n_d, n_chi)
        The sign whose loss ends the range (0 where none is stable without lag).
    switches : ndarray of int, shape (n_d, n_chi)
        How often the follower changes its sign below ``max_delay``.
    grid_max_delay : ndarray, shape (n_d, n_chi)
        The estimate interpolated on the bracketing grid (``DelayMap.max_delay``), for comparison.
    xtol : float
    n_evaluations : int
        Multipliers evaluated by the root finding (each one delayed monodromy).
    """

    d: np.ndarray
    chi: np.ndarray
    max_delay: np.ndarray
    censored: np.ndarray
    best_sign: np.ndarray
    switches: np.ndarray
    grid_max_delay: np.ndarray
    xtol: float
    n_evaluations: int

    def __repr__(self):
        ok = self.max_delay > 0
        return (f"TolerableDelay({self.d.size} d x {self.chi.size} chi, median max_delay "
                f"{float(np.median(self.max_delay[ok])) if ok.any() else 0.0:.4g}, xtol={self.xtol:g})")


def tolerable_delay(leader: Leader, dmap: DelayMap, *, xtol: float = 1e-4, max_rounds: int = 8) -> TolerableDelay:
    r"""The largest lag with a stable sign on the grid of ``dmap``, by root finding on the multipliers.

    The lag grid of ``dmap`` only brackets: for each point the sign :math:`\sigma` stable at the
    current lag is followed to the first grid lag where it is unstable, and the crossing
    :math:`\max|\mu_\sigma(\tau)|=1` in that cell is found by
    :func:`~flapping_formations.numerics.roots.bracketed_secant` (every point at its own lag in one
    batched monodromy per iteration).  If the other sign is stable there, the follower switches and
    the search goes on from that lag; otherwise the crossing is ``max_delay``.  Narrow windows in which
    neither sign is stable are found whenever each sign's own crossing is bracketed by the grid (a
    sign that loses and regains stability inside one grid cell is still missed).

    Parameters
    ----------
    leader : Leader
        The leader ``dmap`` was computed for.
    dmap : DelayMap
    xtol : float
        Tolerance in :math:`\tau` (periods), in :math:`[10^{-8},10^{-2}]`.
    max_rounds : int
        Sign switches allowed per point (>= 1).

    Returns
    -------
    TolerableDelay
    """
    from ..numerics.roots import bracketed_secant
    check_leader(leader)
    if not isinstance(dmap, DelayMap):
        raise ValueError(f"dmap must be a DelayMap from delay_map(); got {type(dmap).__name__}")
    xtol = in_range("xtol", xtol, 1e-8, 1e-2)
    max_rounds = positive_int("max_rounds", max_rounds, minimum=1, maximum=100)
    n, tau = dmap.n_steps, dmap.thrust_delay
    D, C = np.meshgrid(dmap.d, dmap.chi, indexing="ij")
    D, C = D.ravel(), C.ravel()
    lg = np.log(dmap.max_abs.reshape(2, tau.size, -1))              # (sign, lag, point)
    P = D.size
    sig = np.array([1, -1])
    count = [0]

    def f(t, idx, s_idx):
        count[0] += idx.size
        M = _monodromy_operators(leader, D[idx], C[idx], sig[s_idx], np.asarray(t, dtype=float), dmap.thrust_lag, n)
        return np.log(np.max(np.abs(np.linalg.eigvals(M)), axis=-1))

    h = 1.0 / n
    out = np.zeros(P)
    cens = np.zeros(P, dtype=bool)
    best = np.zeros(P, dtype=int)
    switches = np.zeros(P, dtype=int)
    s_cur = np.argmin(lg[:, 0], axis=0)                           # the more stable sign at tau = 0
    active = lg[s_cur, 0, np.arange(P)] < 0
    t_cur = np.zeros(P)
    f_cur = lg[s_cur, 0, np.arange(P)]
    for _ in range(max_rounds + 1):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        s = s_cur[idx]
        row = lg[s, :, idx]                                          # (k, n_tau)
        after = (tau[None, :] > t_cur[idx, None]) & (row >= 0)
        none = ~after.any(axis=1)
        cens[idx[none]] = True
        out[idx[none]] = tau[-1]
        best[idx[none]] = sig[s[none]]
        active[idx[none]] = False
        keep = ~none
        idx, s = idx[keep], s[keep]
        if idx.size == 0:
            break
        j = np.argmax(after[keep], axis=1)
        lo = np.maximum(t_cur[idx], tau[j - 1])
        f_lo = np.where(tau[j - 1] > t_cur[idx], lg[s, j - 1, idx], f_cur[idx])
        hi, f_hi = tau[j], lg[s, j, idx]
        small = lo < h                                               # the scheme needs a lag >= one step
        if np.any(small):
            lo = np.where(small, h, lo)
            f_lo = np.where(small, np.nan, f_lo)
            ks = np.flatnonzero(small)
            f_lo[ks] = f(lo[ks], idx[ks], s[ks])
        early = f_lo >= 0                                            # lost within the first step: report h
        root = np.where(early, h, 0.0)
        go = np.flatnonzero(~early)
        if go.size:
            root[go] = bracketed_secant(lambda t, k: f(t, idx[go][k], s[go][k]), lo[go], hi[go], f_lo[go], f_hi[go],
                                        xtol=xtol, ftol=1e-12, what="the lag at which a sign loses stability")
        other = 1 - s
        f_o = f(root, idx, other)
        cont = f_o < 0
        fin = idx[~cont]
        out[fin], best[fin] = root[~cont], sig[s[~cont]]
        active[fin] = False
        sw = idx[cont]
        t_cur[sw], f_cur[sw], s_cur[sw] = root[cont], f_o[cont], other[cont]
        switches[sw] += 1
    if np.any(active):
        raise RuntimeError(f"tolerable_delay: {int(active.sum())} points still switch sign after "
                           f"{max_rounds} rounds; pass a larger max_rounds")
    shape = (dmap.d.size, dmap.chi.size)
    arrays = [a.reshape(shape) for a in (out, cens, best, switches)]
    for a in arrays + [dmap.d, dmap.chi]:
        a.setflags(write=False)
    return TolerableDelay(d=dmap.d, chi=dmap.chi, max_delay=arrays[0], censored=arrays[1], best_sign=arrays[2],
                          switches=arrays[3], grid_max_delay=dmap.max_delay, xtol=xtol, n_evaluations=int(count[0]))


def lag_boundary(leader: Leader, d, chi, sigma, thrust_lags, *, n_steps: int | None = None, xtol: float = 1e-5):
    r"""The first first-order lag :math:`\tau_a` at which sign ``sigma`` loses stability at ``(d, chi)``.

    ``thrust_lags`` (increasing, positive values of :math:`\tau_a`) bracket the search: the first value at which
    :math:`\max|\mu|\ge1` and its predecessor (or the smallest lag the scheme resolves) bracket the
    crossing, which :func:`scipy.optimize.brentq` locates on :math:`\log\max|\mu(\tau_a)|`.
    Returns the crossing, or ``None`` if the sign is stable at every value given.
    """
    from scipy.optimize import brentq
    lags = np.atleast_1d(np.asarray(thrust_lags, dtype=float))
    if lags.ndim != 1 or lags.size < 1 or np.any(np.diff(lags) <= 0) or np.any(lags <= 0):
        raise ValueError(f"thrust_lags must be increasing and positive; got {thrust_lags!r}")

    def g(ta):
        return math.log(delayed_stability(leader, d, chi, sigma, thrust_lag=float(ta), n_steps=n_steps).max_abs)

    prev = max(THRUST_LAG_RANGE[0], 1.0 / _n_steps(leader, 0.0, n_steps, float(lags[0])))
    g_prev = g(prev)
    if g_prev >= 0:
        return prev
    for ta in lags:
        if ta <= prev:
            continue
        g_ta = g(ta)
        if g_ta >= 0:
            return float(brentq(g, prev, float(ta), xtol=xtol))
        prev, g_prev = float(ta), g_ta
    return None


# what each cached array must be: its shape from the inputs, and finite and >= 0 (a max |mu|)
_CACHED_SHAPES = {"delay_map": lambda d, chi, tau, tau_a, n: (2, np.size(tau), np.size(d), np.size(chi))}


def _cached_array(name, compute, leader, *inputs):
    """``compute()`` (an array), stored in the package's content-addressed cache when it is on.

    The key hashes the package's source, the NumPy version, the leader (its model, flapping
    and sampled orbit) and ``inputs``.  The entry is a plain ``.npy`` (read with
    ``allow_pickle=False``) and is used only if it is a float64 array of the promised shape,
    finite and >= 0; anything else is computed again (one warning).
    """
    import io
    from pathlib import Path

    from ..numerics import cache as _cache
    if _cache.folder() is None:
        return compute()
    files = sorted(Path(__file__).resolve().parents[1].rglob("*.py"))   # the whole package
    orbit = leader.U(np.linspace(0.0, 1.0, 65)).tobytes().hex()
    k = _cache.key(f"robustness.{name}", files, np.__version__, repr(leader.model), repr(leader.flapping), orbit,
                   *[np.asarray(a, dtype=float).tobytes().hex() for a in inputs])
    shape = _CACHED_SHAPES[name](*inputs)

    def encode(a):
        if a.dtype != np.float64 or a.shape != shape:
            return None
        buf = io.BytesIO()
        np.save(buf, a, allow_pickle=False)
        return buf.getvalue()

    def decode(b):
        a = np.load(io.BytesIO(b), allow_pickle=False)
        if not isinstance(a, np.ndarray) or a.dtype != np.float64 or a.shape != shape:
            raise ValueError(f"expected a float64 array of shape {shape}, got {getattr(a, 'dtype', '?')} "
                             f"{getattr(a, 'shape', '?')}")
        if not (np.all(np.isfinite(a)) and np.all(a >= 0)):
            raise ValueError("values that are not finite and >= 0")
        return a

    return _cache.cached(f"robustness-{name}", k, compute, encode, decode)


# --------------------------------------------------------------------------------------------
# nonlinear runs of the delayed model
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, repr=False)
class DelayedRuns:
    r"""Nonlinear two-flyer runs with aerodynamic delay and first-order lag (one row per run).

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Grid times (every step).
    gap : ndarray, shape (n_runs, n_t)
        :math:`X_1(t)-X_2(t)`; NaN after the period at which a deviation from the unperturbed run
        (marched alongside on the same engine) first exceeded :math:`10^{-3}`, or that run's own
        deviation from d exceeded :math:`10^{-5}` (the runs stop there; an unstable state amplifies the
        scheme's error in the unperturbed run, and its product with the perturbation must stay small).
    epsilon : ndarray, shape (n_runs,)
        Initial gap errors.
    d, chi, thrust_delay, thrust_lag : float
    sigma : int
    growth : ndarray, shape (n_runs,)
        :math:`\log` of the leading per-period growth factor of the deviation from the unperturbed
        run (fitted, see :func:`growth_rate`); compare :math:`\log\max|\mu|`.
    """

    t: np.ndarray
    gap: np.ndarray
    epsilon: np.ndarray
    d: float
    chi: float
    sigma: int
    thrust_delay: float
    thrust_lag: float
    growth: np.ndarray

    def __repr__(self):
        return (f"DelayedRuns({self.epsilon.size} runs, d={self.d:g}, chi={self.chi:g}, sigma={self.sigma:+d}, "
                f"thrust_delay={self.thrust_delay:g}, thrust_lag={self.thrust_lag:g}, growth per period {np.round(self.growth, 4).tolist()})")


def growth_rate(t, deviation, *, skip: float = 0.5) -> np.ndarray:
    r"""Log of the leading per-period growth factor of a deviation, fitted; shape deviation.shape[:-1].

    Sampled once per period at every phase, a deviation dominated by the leading Floquet pair
    obeys :math:`x_{j+2}=a\,x_{j+1}+b\,x_j` (the same a, b at every phase); a, b are fitted by least
    squares over the periods after the first ``skip`` fraction, and the result is
    :math:`\log\max|z|` over the roots of :math:`z^2=az+b` (a complex pair or two real multipliers).
    When one real multiplier dominates (:math:`x_{j+1}=\mu x_j` fits to :math:`10^{-4}`) that order-1 fit
    is used instead.
    ``t`` are uniform grid times with an integer number of samples per period.
    """
    t = times("t", t)
    dev = real_array("deviation", deviation)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0) or dev.ndim < 1 or dev.shape[-1] != t.size:
        raise ValueError(f"t must be increasing uniform times, shape (m,) with m >= 2, and deviation of shape "
                         f"(..., m); got shapes {t.shape} and {dev.shape}")
    skip = in_range("skip", skip, 0.0, 1.0)
    per = int(round(1.0 / (t[1] - t[0])))
    if per < 1 or per * (t.size - 1) > MAX_STEPS:
        raise ValueError(f"t must have an integer number of samples per period (>= 1); got a step of {t[1] - t[0]:g}")
    n_per = (t.size - 1) // per
    if n_per < 4:
        raise ValueError(f"growth_rate needs >= 4 periods of samples; got {n_per}")
    j0 = max(min(int(skip * n_per), n_per - 5), 0)
    seq = dev[..., :n_per * per].reshape(dev.shape[:-1] + (n_per, per))[..., j0:, :]
    seq = seq / np.max(np.abs(seq), axis=(-2, -1), keepdims=True)
    # one real multiplier dominating: x_{j+1} = mu x_j at every phase (the order-2 fit is then degenerate)
    y0, y1 = seq[..., :-1, :], seq[..., 1:, :]
    mu1 = np.sum(y1 * y0, axis=(-2, -1)) / np.sum(y0 * y0, axis=(-2, -1))
    res1 = np.sqrt(np.sum((y1 - mu1[..., None, None] * y0) ** 2, axis=(-2, -1)) / np.sum(y1 * y1, axis=(-2, -1)))
    x0, x1, x2 = seq[..., :-2, :], seq[..., 1:-1, :], seq[..., 2:, :]
    A11, A12, A22 = (np.sum(p * q, axis=(-2, -1)) for p, q in ((x1, x1), (x1, x0), (x0, x0)))
    r1, r2 = np.sum(x1 * x2, axis=(-2, -1)), np.sum(x0 * x2, axis=(-2, -1))
    det = A11 * A22 - A12 * A12
    a = (r1 * A22 - r2 * A12) / det
    b = (A11 * r2 - A12 * r1) / det
    disc = np.sqrt(a * a / 4 + b + 0j)
    two = np.log(np.maximum(np.abs(a / 2 + disc), np.abs(a / 2 - disc)))
    return np.where(res1 < 1e-4, np.log(np.abs(mu1)), two)


def delayed_runs(leader: Leader, d, chi, sigma, epsilon, n_periods: int, *, thrust_delay=0.0, thrust_lag=0.0,
                 n_steps: int | None = None) -> DelayedRuns:
    r"""Nonlinear runs of the follower with aerodynamic delay and first-order lag (the module's model).

    The follower starts rigidly at gap :math:`d+\epsilon` (for every :math:`t\le0`); its state, in
    :math:`s=X_1^{-1}(X_2)`, is advanced by the fixed-step engine of :func:`delayed_stability`
    (:func:`~flapping_formations.solvers.fixed_step.delay_march`):

    .. math::  \dot s&=\frac{U_2}{U_1(s)},\qquad \tau_a\dot b=B(t,s)-b,\\
               \dot U_2&=\gamma\big(T(b(t-\tau))-D(U_2)\big),

    with :math:`B(t,s)=V_2(t)-V_1(s)K(t-s)` and the compensated :math:`V_2` of the module
    docstring (:math:`b=B` when :math:`\tau_a=0`).  ``epsilon`` is a float or array (one run each),
    :math:`0<|\epsilon|<d/2`.
    """
    check_leader(leader)
    d, chi = check_gap("d", d), check_chi("chi", chi)
    sig = parse_sigma(sigma)
    tau = _delay("thrust_delay", thrust_delay, THRUST_DELAY_RANGE)
    tau_a = _delay("thrust_lag", thrust_lag, THRUST_LAG_RANGE)
    n_periods = positive_int("n_periods", n_periods, minimum=4, maximum=10**4)
    eps = np.atleast_1d(np.asarray(epsilon, dtype=float))
    if eps.ndim != 1 or not np.all(np.isfinite(eps)) or np.any(eps == 0) or np.any(np.abs(eps) >= d / 2):
        raise ValueError(f"epsilon must be nonzero with abs(epsilon) < d/2 = {d / 2:g}; got {epsilon!r}")
    n = _n_steps(leader, tau, n_steps, tau_a)
    h = 1.0 / n
    model, f = leader.model, leader.flapping
    gam = model.gamma_of(2)
    kernel = model.kernel(chi)
    # U_1 at the few s of one step: the table's pure-Python Clenshaw (bit-identical to FastTable, far
    # fewer calls for a handful of runs)
    U_1 = LeaderTable(leader).U_vec
    eps = np.concatenate([[0.0], eps])                    # run 0: the unperturbed state, same scheme
    tg = np.arange(2 * n + 1) / (2 * n)
    s2 = leader.earlier_time(tg, np.full_like(tg, d))
    V2 = sig * (f(tg + tau) + tau_a * f.derivative(tg + tau)) + f(s2) * kernel(tg - s2)   # periodic, period 1
    lag = tau_a > 0
    # state rows: s, U, (b); delayed: b, or s (B(t - tau, s(t - tau)) is then formed from it)
    L = history_points(tau, n)
    back = L - 1
    th = (np.arange(L) - back) * h                        # history times, last = 0
    s_hist = leader.earlier_time(np.repeat(th[:, None], eps.size, 1), np.broadcast_to(d + eps, (L, eps.size)))

    def B_of(t, j, s):
        return model.relative_flapping(V2[j % (2 * n)], f(s), kernel(t - s))

    p = 3 if lag else 2
    hist = np.zeros((L, p, eps.size))
    hist[:, 0] = s_hist
    hist[:, 1] = leader.U(th)[:, None]
    if lag:
        # the lag's settled state: b = B - sigma tau_a V_1'(t + tau) (= sigma V_1(t + tau) at the gap d)
        for i in range(L):
            hist[i, 2] = B_of(th[i], (2 * (i - back)) % (2 * n), s_hist[i]) \
                - sig * tau_a * f.derivative(np.array([th[i] + tau]))[0]
    # tau_a = 0: B at the delayed time t - tau, from the delayed s; V_2(t - tau) tabulated on the half grid
    s2d = leader.earlier_time(tg - tau, np.full_like(tg, d))
    V2d = sig * f(tg) + f(s2d) * kernel(tg - tau - s2d)

    def rhs(j, y, yd):
        t = j * h / 2
        s, U = y[0], y[1]
        ds = U / U_1(s)
        if lag:
            dU = model.acceleration(gam, yd, U)
            return np.stack([ds, dU, (B_of(t, j, s) - y[2]) / tau_a])
        bd = model.relative_flapping(V2d[j % (2 * n)], f(yd), kernel(t - tau - yd))
        return np.stack([ds, model.acceleration(gam, bd, U)])

    n_t = n * n_periods + 1
    S = np.empty((eps.size, n_t))
    S[:, 0] = hist[-1, 0]

    S[:, 1:] = np.nan

    class _Large(Exception):
        pass

    def record(k, y):
        S[:, k] = y[0]
        if k % n == 0 and (np.max(np.abs(y[0, 1:] - y[0, 0])) > 1e-3
                           or abs(leader.X(k * h) - leader.X(y[0, 0]) - d) > 1e-5):
            raise _Large        # a run, or the unperturbed one (an unstable state amplifies the scheme's error), left the linear regime

    delayed = 2 if lag else 0
    try:
        delay_march(rhs, hist, tau, n, n_periods, delayed, record)
    except _Large:
        pass
    t = np.arange(n_t) * h
    done = np.isfinite(S[0])
    gap = np.full(S.shape, np.nan)
    gap[:, done] = leader.X(t[done])[None, :] - leader.X(S[:, done])
    dev = gap[1:] - gap[0]
    n_done = int(np.sum(done))
    if n_done < 4 * n + 1:
        raise RuntimeError(f"delayed_runs: the perturbation left the linear regime (> 1e-3) within "
                           f"{(n_done - 1) // n} periods; use a smaller epsilon")
    gr = growth_rate(t[:n_done], dev[:, :n_done])
    gap = gap[1:]
    eps = eps[1:]
    for a in (t, gap, eps, gr):
        a.setflags(write=False)
    return DelayedRuns(t=t, gap=gap, epsilon=eps, d=d, chi=chi, sigma=sig, thrust_delay=tau, thrust_lag=tau_a, growth=gr)


# --------------------------------------------------------------------------------------------
# noise
# --------------------------------------------------------------------------------------------
def _seeds(seeds) -> list:
    """``seeds`` as a list of Python ints in [0, 2**64), one per member, else ``ValueError``."""
    arr = np.atleast_1d(np.asarray(seeds, dtype=object))
    if arr.ndim != 1:
        raise ValueError(f"seeds must be a sequence of integers in [0, 2**64), one per member; got {seeds!r}")
    out = []
    for i, s in enumerate(arr):
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer)) or not 0 <= int(s) < 2**64:
            raise ValueError(f"seeds[{i}] must be an integer in [0, 2**64) (a seed of numpy.random.default_rng); "
                             f"got {s!r}")
        out.append(int(s))
    return out


class FlappingNoise:
    r"""Seeded smooth Ornstein--Uhlenbeck perturbations :math:`\eta_b\,\xi_{b,n}(t)` of the followers' flapping (immutable).

    For member b and follower n (0 = flyer 2), the knot values :math:`c_j`, :math:`t_j=j\Delta`,
    j >= 0, are an AR(1) sequence :math:`c_{j+1}=\rho c_j+\sqrt{1-\rho^2}\,w_j`,
    :math:`\rho=e^{-\Delta/\tau_c}`, :math:`w_j` standard normal from the member's seed, scaled so
    that the cubic B-spline :math:`\xi(t)=\sum_jc_jB_3(t/\Delta-j)` has unit variance at the knots
    (:math:`\mathrm{Var}=(18+16\rho+2\rho^2)/36` before scaling); :math:`c_j=0` for j < 0, so
    :math:`\xi=0` for :math:`t\le-2\Delta`.

    Parameters
    ----------
    eta : float or array of shape (B,)
        RMS level per member, >= 0 (units of the leader's flapping amplitude).
    seeds : sequence of int, length B
    n_followers : int
    t_end : float
        Last time at which the noise is needed (> 0).
    correlation_time : float
        :math:`\tau_c` in [0.01, 100] periods.
    spacing : float
        :math:`\Delta` in :math:`[10^{-3},1]` periods.
    """

    def __init__(self, eta, seeds, n_followers: int, t_end, *, correlation_time=0.5, spacing=1 / 16):
        seeds = _seeds(seeds)
        B = len(seeds)
        if B == 0:
            raise ValueError("seeds must hold one integer per member (at least one); got none")
        eta = real_array("eta", eta, lo=ETA_RANGE[0], hi=ETA_RANGE[1])
        eta = np.full(B, float(eta)) if eta.ndim == 0 else eta
        if eta.shape != (B,):
            raise ValueError(f"eta must be a level in [{ETA_RANGE[0]:g}, {ETA_RANGE[1]:g}], scalar or one per member "
                             f"(B = {B}); got {eta!r}")
        M = positive_int("n_followers", n_followers)
        t_end = duration("t_end", t_end)
        tc = in_range("correlation_time", correlation_time, 1e-2, 1e2)
        dx = in_range("spacing", spacing, 1e-3, 1.0)
        rho = math.exp(-dx / tc)
        n_k = math.ceil(t_end / dx) + 4
        check_work(24.0 * B * M * n_k, f"FlappingNoise with {B} members x n_followers = {M} x {n_k} knots "
                   f"(t_end = {t_end:g} / spacing = {dx:g})")
        w = np.stack([np.random.default_rng(sd).standard_normal((M, n_k)) for sd in seeds])
        c = np.empty((B, M, n_k))
        c[:, :, 0] = w[:, :, 0]
        a = math.sqrt(1 - rho * rho)
        for j in range(1, n_k):                  # the recursion along the knots, every member at once
            c[:, :, j] = rho * c[:, :, j - 1] + a * w[:, :, j]
        c *= (eta / math.sqrt((9 + 8 * rho + rho * rho) / 18))[:, None, None]
        # two zero knots in front (j = -2, -1): index = j + 2
        self._c = np.concatenate([np.zeros((B, M, 2)), c, np.zeros((B, M, 2))], axis=2)
        self._c.setflags(write=False)
        self.eta, self.seeds, self.n_members, self.n_followers = eta, tuple(seeds), B, M
        self.eta.setflags(write=False)
        self.t_end, self.correlation_time, self.spacing, self.rho = t_end, tc, dx, rho

    def __repr__(self):
        return (f"FlappingNoise({self.n_members} members x {self.n_followers} followers, eta in "
                f"[{self.eta.min():g}, {self.eta.max():g}], tau_c={self.correlation_time:g}, spacing={self.spacing:g}, "
                f"t_end={self.t_end:g})")

    def __call__(self, times, members, followers):
        """Perturbation of follower ``followers[j]`` of member ``members[i]`` at ``times[i, j]``, shape (A, k)."""
        times = np.asarray(times, dtype=float)
        u = times / self.spacing
        j = np.floor(u)
        f = u - j
        j = np.clip(j.astype(np.intp) + 2, 1, self._c.shape[2] - 3)    # knot j-1 .. j+2 at indices j+1 .. j+4 - 2
        f2, f3 = f * f, f * f * f
        w0 = (1 - f) ** 3 / 6
        w1 = (3 * f3 - 6 * f2 + 4) / 6
        w2 = (-3 * f3 + 3 * f2 + 3 * f + 1) / 6
        w3 = f3 / 6
        n_k = self._c.shape[2]
        row = (np.asarray(members)[:, None] * self.n_followers + np.asarray(followers)[None, :]) * n_k + j
        flat = self._c.reshape(-1)
        out = w0 * flat[row - 1] + w1 * flat[row] + w2 * flat[row + 1] + w3 * flat[row + 2]
        return np.where(times < -2 * self.spacing, 0.0, out)


def _ci(successes, trials):
    """Wilson interval as one array, shape successes.shape + (2,)."""
    ci = wilson_interval(successes, trials)
    return np.stack([ci.low, ci.high], axis=-1)


KINDS = ("in-phase", "out-of-phase", "passive")


@lru_cache(maxsize=8)
def _leader(gamma):
    from ..analysis.solo import solve_leader
    return solve_leader(gamma)


@lru_cache(maxsize=8)
def _formation(kind, gamma, chi, d, n_flyers):
    """(leader, flapping, initial gaps, initial speeds, break-up gap) of one configuration."""
    from .passive import passive_lattice
    from ..analysis.separation import separation_flapping
    L = _leader(gamma)
    if kind == "passive":
        lat = passive_lattice(L, chi, n_flyers)
        return L, L.flapping, tuple(lat.gap[1:, 0]), tuple(lat.U[1:, 0]), 2 * float(np.max(lat.mean_gap[1:]))
    sep = separation_flapping(L, d, chi, n_flyers, kind)
    return L, sep, (d,) * (n_flyers - 1), (L.U0,) * (n_flyers - 1), 2 * d


def ensemble_point(eta, seed, *, kind, gamma, chi, d, n_flyers, t_end, correlation_time, rtol):
    r"""One chunk of :func:`noise_outcomes` (a batched point function of :func:`~flapping_formations.solvers.sweep.sweep`).

    ``eta`` and ``seed`` are arrays over the chunk's members; all run together on the batched engine
    (:func:`~flapping_formations.solvers.batch.simulate_batch`) with :class:`FlappingNoise`.  Returns the
    members' outcome codes (``batch.OUTCOMES``), event times (``t_end`` if none) and mean final gap
    error :math:`|d_n(t_{end})/d_n(0)-1|` (over the followers; 1 for a run that ended).
    """
    from ..solvers.batch import simulate_batch
    L, flap, g0, u0, d_break = _formation(kind, float(gamma), float(chi), float(d), int(n_flyers))
    eta = np.atleast_1d(np.asarray(eta, dtype=float))
    noise = FlappingNoise(eta, seed, n_flyers - 1, t_end, correlation_time=correlation_time)
    B = eta.size
    res = simulate_batch(L, flap, n_flyers, t_end, gaps=np.array(g0), U0=np.array(u0), chi=chi,
                         d_break=d_break, n_members=B, t_eval=np.array([0.0, t_end]), rtol=rtol,
                         atol=rtol * 1e-2, noise=noise)
    final = res.gaps[:, :, -1]
    err = np.where(res.status == 0, np.mean(np.abs(np.nan_to_num(final, nan=0.0) / np.array(g0) - 1), axis=1), 1.0)
    return {"status": np.asarray(res.status, dtype=np.int8),
            "event_time": np.where(np.isfinite(res.event_time), res.event_time, t_end),
            "final_error": err}


@dataclass(frozen=True, repr=False)
class NoiseOutcomes:
    r"""Probability of collision and break-up within a horizon against the noise level (one configuration).

    Attributes
    ----------
    kind : str
        ``'in-phase'``, ``'out-of-phase'`` (separation-preserving) or ``'passive'``.
    gamma, chi, d : float
        ``d`` is the imposed gap (the lattice's mean gap for a passive chain).
    n_flyers, n_members : int
    t_end : float
        Horizon.
    eta : ndarray, shape (n_eta,)
    collisions, breakups : ndarray of int, shape (n_eta,)
        Members that collided (a gap reached 0) / broke up (a gap doubled) before ``t_end``.
    p_collision, p_breakup, p_loss : ndarray, shape (n_eta,)
        Fractions; ``p_loss`` is either outcome.
    ci_collision, ci_breakup, ci_loss : ndarray, shape (n_eta, 2)
        95 % Wilson intervals.
    event_time : ndarray, shape (n_eta, n_members)
        Collision or break-up time (``t_end`` for a member that lasted).
    final_error : ndarray, shape (n_eta, n_members)
        Mean over the followers of abs(gap / initial gap - 1) at ``t_end`` (1 for a member that ended).
    from_cache : bool
    key : str
    """

    kind: str
    gamma: float
    chi: float
    d: float
    n_flyers: int
    n_members: int
    t_end: float
    eta: np.ndarray
    collisions: np.ndarray
    breakups: np.ndarray
    p_collision: np.ndarray
    p_breakup: np.ndarray
    p_loss: np.ndarray
    ci_collision: np.ndarray
    ci_breakup: np.ndarray
    ci_loss: np.ndarray
    event_time: np.ndarray
    final_error: np.ndarray
    from_cache: bool
    key: str

    def __repr__(self):
        pl = ", ".join(f"{e:g}: {p:.2f}" for e, p in zip(self.eta, self.p_loss))
        return (f"NoiseOutcomes({self.kind}, N={self.n_flyers}, d={self.d:.4g}, chi={self.chi:g}, "
                f"{self.n_members} members to t={self.t_end:g}; P(loss) by eta {{{pl}}})")

    def levels_apart(self, other: "NoiseOutcomes") -> tuple:
        """Noise levels where this ensemble's 95 % loss interval lies wholly above ``other``'s, and wholly below.

        Returns ``(above, below)``, two lists of levels: where this formation is surely lost more
        often than ``other``, and surely less often (the intervals do not overlap).
        """
        if not np.array_equal(self.eta, other.eta):
            raise ValueError(f"other must have the same noise levels; got {list(other.eta)} against {list(self.eta)}")
        above = [float(e) for e, a, b in zip(self.eta, self.ci_loss, other.ci_loss) if a[0] > b[1]]
        below = [float(e) for e, a, b in zip(self.eta, self.ci_loss, other.ci_loss) if a[1] < b[0]]
        return above, below


def noise_outcomes(kind, eta_values, *, gamma=1.0, chi=1.0, d=None, n_flyers: int = 2, n_members: int = 64,
                   t_end=20.0, seed: int = 0, correlation_time=0.5, rtol=1e-8, cache_dir=None,
                   workers: int = 1) -> NoiseOutcomes:
    r"""Seeded ensembles of noisy formations: probability of collision / break-up within ``t_end`` against eta.

    Parameters
    ----------
    kind : {'in-phase', 'out-of-phase', 'passive'}
        Separation-preserving flapping with that sign at gap ``d``, or a passive chain (every
        follower flaps like the leader) started on its lattice.
    eta_values : sequence of float
        Noise levels (RMS, see :class:`FlappingNoise`), >= 0.
    gamma, chi : float
    d : float
        Gap of the separation-preserving runs (> 0); ignored (must be None) for a passive chain.
    n_flyers : int
        N >= 2.
    n_members : int
        Ensemble size per level, >= 2 (the members' seeds are common to every level).
    t_end : float
        Horizon (periods), > 0.
    seed : int
    correlation_time : float
    rtol : float
        Tolerance of the batched engine, in :math:`[10^{-12},10^{-4}]`.
    cache_dir : path, optional
        Where the sweep is cached; default the package's cache folder (``sweeps/``) when it is on.
    workers : int
        Local processes of the sweep.

    Returns
    -------
    NoiseOutcomes
    """
    from ..numerics import cache as _cache
    from ..solvers.sweep import sweep
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}; got {kind!r}")
    gamma = positive("gamma", gamma)
    chi = check_chi("chi", chi)
    if kind == "passive":
        if d is not None:
            raise ValueError(f"d must be None for a passive chain (its gaps emerge); got {d!r}")
        dd = 0.0
    else:
        if d is None:
            raise ValueError("d (the imposed gap, > 0) is required for separation-preserving flapping")
        dd = check_gap("d", d)
    n_flyers = positive_int("n_flyers", n_flyers, minimum=2, maximum=64)
    n_members = positive_int("n_members", n_members, minimum=2, maximum=100000)
    t_end = duration("t_end", t_end)
    rtol = in_range("rtol", rtol, 1e-12, 1e-4)
    correlation_time = in_range("correlation_time", correlation_time, 1e-2, 1e2)
    eta = grid("eta_values", eta_values, *ETA_RANGE)
    if cache_dir is None and _cache.folder() is not None:
        cache_dir = _cache.folder() / "sweeps"
    res = sweep(ensemble_point, {"eta": eta.tolist()}, ensemble=n_members, seed=int(seed), batched=True,
                chunk_size=n_members * eta.size, workers=workers, cache_dir=cache_dir,
                fixed={"kind": kind, "gamma": gamma, "chi": chi, "d": dd, "n_flyers": n_flyers, "t_end": t_end,
                       "correlation_time": correlation_time, "rtol": rtol},
                label=f"noise ensembles ({kind})")
    if not res.complete:
        raise RuntimeError(f"noise ensembles incomplete: missing {res.missing_points()[:5]}")
    st = np.asarray(res["status"])                       # (n_eta, n_members)
    col = np.sum(st == 1, axis=1)
    brk = np.sum(st == 2, axis=1)
    loss = col + brk
    if kind == "passive":                                # the lattice's mean gap (over a period and the followers)
        from .passive import passive_lattice
        d_out = float(np.mean(passive_lattice(_leader(gamma), chi, n_flyers).mean_gap[1:]))
    else:
        d_out = dd
    arrays = dict(collisions=col, breakups=brk, p_collision=col / n_members, p_breakup=brk / n_members,
                  p_loss=loss / n_members, ci_collision=_ci(col, n_members),
                  ci_breakup=_ci(brk, n_members), ci_loss=_ci(loss, n_members),
                  event_time=np.array(res["event_time"]), final_error=np.array(res["final_error"]))
    for a in list(arrays.values()) + [eta]:
        a.setflags(write=False)
    return NoiseOutcomes(kind=kind, gamma=gamma, chi=chi, d=d_out, n_flyers=n_flyers, n_members=n_members,
                         t_end=t_end, eta=eta, from_cache=res.from_cache, key=res.key, **arrays)


# --------------------------------------------------------------------------------------------
# checks of the delayed operator
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OperatorChecks:
    r"""Three checks of :func:`delayed_stability` (what :func:`operator_checks` returns).

    Attributes
    ----------
    no_delay : list of tuple
        Largest absolute difference between the delayed operator's multipliers without delay or lag
        and the two-flyer block's (:func:`~flapping_formations.analysis.floquet.two_flyer_stability`), at each point.
    n_steps_no_delay : int
        Grid steps per period of that comparison.
    convergence : tuple
        The point of the convergence study.
    conv_steps : tuple of int
        Its grid sizes; ``errors`` the leading multiplier's error at each, against ``conv_ref`` times the finest.
    errors : ndarray, shape (len(conv_steps),)
    order : float
        Fitted order of convergence (NaN with a single grid size).
    runs : list of tuple
        Per-period log growth of a nonlinear delayed run started a small distance off the constant
        gap, against :math:`\log\max|\mu|` of the same delayed model.
    """

    no_delay: list
    n_steps_no_delay: int
    convergence: tuple
    conv_steps: tuple
    errors: np.ndarray
    order: float
    runs: list

    @property
    def worst_no_delay(self) -> float:
        """Largest multiplier difference without delay or lag."""
        return max(x[2] for x in self.no_delay)

    @property
    def worst_growth(self) -> float:
        """Largest difference between a run's per-period log growth and the log of its leading multiplier."""
        return max(abs(g - m) for *_, g, m in self.runs)


def operator_checks(leader: Leader, points, chi, *, n_steps: int, rtol_ref, conv_delay, conv_steps, conv_ref: int,
                    thrust_delays, thrust_lags, t_check, n_steps_runs: int) -> OperatorChecks:
    r"""Check the delayed monodromy operator three ways at the points ``(d, sigma)``.

    1. Without delay or lag it has the two-flyer block's multipliers
       (:func:`~flapping_formations.analysis.floquet.two_flyer_stability`,
       tolerance ``rtol_ref``), on ``4 n_steps`` steps per period.
    2. With the thrust delay ``conv_delay`` at the first point, the leading multiplier converges at the
       scheme's order: error on each of ``conv_steps`` against ``conv_ref`` times the finest, order fitted.
    3. Nonlinear runs of the delayed model (:func:`delayed_runs`, every delay of ``thrust_delays`` and lag of
       ``thrust_lags``, ``t_check`` periods, started :math:`10^{-9}` off the constant gap when unstable,
       :math:`10^{-6}` when stable, since an unstable run leaves the linear regime sooner) grow at
       the rate of the leading multiplier.
    """
    points = [(float(d), parse_sigma(s)) for d, s in points]
    if not points:
        raise ValueError("points must hold at least one (d, sigma) pair; got none")
    no_delay = []
    for d, s in points:
        ref = two_flyer_stability(leader, d, chi, s, rtol=rtol_ref)
        r = delayed_stability(leader, d, chi, s, n_steps=4 * n_steps)
        no_delay.append((d, s, float(np.max(np.abs(np.sort_complex(r.multipliers[:2]) - np.sort_complex(ref.multipliers))))))
    d0, s0 = points[0]
    conv_steps = tuple(int(m) for m in conv_steps)
    ref_mu = delayed_stability(leader, d0, chi, s0, thrust_delay=conv_delay, n_steps=conv_ref * conv_steps[-1]).multipliers[0]
    errs = np.array([abs(delayed_stability(leader, d0, chi, s0, thrust_delay=conv_delay, n_steps=m).multipliers[0] - ref_mu)
                     for m in conv_steps])
    order = float(-np.polyfit(np.log(conv_steps), np.log(errs), 1)[0]) if len(conv_steps) > 1 else float("nan")
    runs = []
    for d, s in points:
        for tau in thrust_delays:
            for tau_a in thrust_lags:
                lin = delayed_stability(leader, d, chi, s, thrust_delay=tau, thrust_lag=tau_a, n_steps=n_steps_runs)
                eps = 1e-9 if lin.max_abs > 1 else 1e-6
                run = delayed_runs(leader, d, chi, s, [eps], t_check, thrust_delay=tau, thrust_lag=tau_a, n_steps=n_steps_runs)
                runs.append((d, s, float(tau), float(tau_a), float(run.growth[0]), float(np.log(lin.max_abs))))
    return OperatorChecks(no_delay, 4 * n_steps, (d0, s0, float(conv_delay)), conv_steps, errs, order, runs)


def delay_summary(dmap: DelayMap, tol: TolerableDelay, delay_index: int) -> dict:
    r"""What the delay map and its root-found largest lags say, as named numbers (the robustness chapter's prose).

    Returns
    -------
    dict
        ``one``, ``both``: per cent of the grid points where exactly one sign / both signs are stable
        without lag; ``all_stable``: a sign is stable at every point without lag; ``tmin``, ``tmed``:
        least and median root-found largest lag over the points with a stable sign; ``tmed_grid``: the
        median read off the lag grid instead; ``n_over``, ``over_max``: points where the grid's value
        exceeds the root-found one by more than 0.05, and the largest excess; ``n_stable0``: points with
        a stable sign; ``n_switch``: points where the follower must change its sign on the way;
        ``n_cens``: points where a sign is still stable at the largest lag scanned, ``delay_top``;
        ``delay_last``, ``switched``: the lag ``dmap.thrust_delay[delay_index]`` and the per cent of points whose
        only stable sign has swapped there; ``n_eval``, ``xtol``: monodromies and tolerance of the
        root finding; ``delay_step``: the largest spacing of the lag grid.
    """
    if not isinstance(dmap, DelayMap):
        raise ValueError(f"dmap must be a DelayMap from delay_map(); got {type(dmap).__name__}")
    if not isinstance(tol, TolerableDelay):
        raise ValueError(f"tol must be a TolerableDelay from tolerable_delay(); got {type(tol).__name__}")
    if np.shape(tol.max_delay) != np.shape(dmap.max_delay):
        raise ValueError(f"tol must come from tolerable_delay(leader, dmap) of this dmap; got its largest lags of shape "
                         f"{np.shape(tol.max_delay)} for a map of shape {np.shape(dmap.max_delay)}")
    i = positive_int("delay_index", delay_index, minimum=0, maximum=dmap.thrust_delay.size - 1)
    st0p, st0m = dmap.stable(1, 0), dmap.stable(-1, 0)
    stable0 = st0p | st0m
    if not stable0.any():
        raise ValueError("dmap has no grid point with a stable sign without lag; nothing to summarise")
    over = dmap.max_delay[stable0] - tol.max_delay[stable0]
    sp_, sm_ = dmap.stable(1, i), dmap.stable(-1, i)
    switched = float(np.mean((st0p & ~st0m & sm_ & ~sp_) | (st0m & ~st0p & sp_ & ~sm_)))
    return dict(one=100 * float(np.mean(st0p ^ st0m)), both=100 * float(np.mean(st0p & st0m)),
                all_stable=bool(stable0.all()), tmin=float(np.min(tol.max_delay[stable0])),
                tmed=float(np.median(tol.max_delay[stable0])), tmed_grid=float(np.median(dmap.max_delay[stable0])),
                n_over=int(np.sum(over > 0.05)), n_stable0=int(stable0.sum()), over_max=float(over.max()),
                n_points=int(stable0.size), n_switch=int(np.sum(tol.switches > 0)), n_cens=int(tol.censored.sum()),
                delay_last=float(dmap.thrust_delay[i]), switched=100 * switched, delay_top=float(dmap.thrust_delay[-1]),
                n_eval=tol.n_evaluations, xtol=tol.xtol, delay_step=float(np.max(np.diff(dmap.thrust_delay))))


def matched_noise(leader: Leader, outcomes, chi, **options) -> dict:
    r"""Separation-preserving ensembles at the gaps of the passive ensembles among ``outcomes``, same ``N``.

    For each passive :class:`NoiseOutcomes` the sign stable at its lattice's mean gap ``d`` (in phase first,
    :func:`~flapping_formations.analysis.floquet.chain_stability`) flies the same noise levels with
    ``options`` (``n_members``, ``t_end``, ``correlation_time``, ... of :func:`noise_outcomes`).

    Returns
    -------
    dict of int -> (NoiseOutcomes, NoiseOutcomes)
        By chain length: the passive ensemble and its separation-preserving twin (lengths whose gap
        has no stable sign are left out).
    """
    from ..analysis.floquet import chain_stability
    matched = {}
    for o in [o for o in outcomes if o.kind == "passive"]:
        sign = next((s for s in ("in-phase", "out-of-phase") if chain_stability(leader, o.d, chi, o.n_flyers, s).chain_stable),
                    None)
        if sign is not None:
            matched[o.n_flyers] = (o, noise_outcomes(sign, o.eta, gamma=o.gamma, chi=chi, d=o.d, n_flyers=o.n_flyers,
                                                     **options))
    return matched
