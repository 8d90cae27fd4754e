r"""Stability of separation-preserving flapping: Floquet multipliers and perturbed nonlinear runs.

Linearisation
-------------
Follower :math:`n` flaps with its separation-preserving :math:`V_n` and is displaced by
:math:`x` from the constant-gap state :math:`X_n=X_1-(n-1)d` (upstream flyers unperturbed).
Its thrust is :math:`2B_n^2`, :math:`B_n=V_n(t)-V_{n-1}(s)e^{-(t-s)/\chi}`, :math:`s=X_{n-1}^{-1}(X_n)`,
which equals :math:`t_2(t)` in the base state.  With :math:`\mathrm ds/\mathrm dx=1/U_1(s)` and
:math:`B_n=\sigma_nV_1(t)` in the base state,

.. math::  \dot x=u,\qquad \dot u=\gamma\Big(F_n(t)\,x-\tfrac32\sqrt{U_1(t)}\,u\Big),\qquad
           F_n=-\frac{4\sigma_nV_1(t)}{U_1(t_2)}\Big[V_{n-1}'(t_2)+\frac{V_{n-1}(t_2)}{\chi}\Big]e^{-(t-t_2)/\chi},

(derived in :mod:`flapping_formations.symbolic.stability`).  The coefficients have period 1;
the Floquet multipliers are the eigenvalues of the monodromy matrix over one period and the
constant-gap state is stable when both lie inside the unit circle.  For a chain the
linearisation is block lower-triangular (flyer :math:`n` feels :math:`x_{n-1}` only through a
forcing term), so the chain is stable iff every follower's own block is.

Monodromies in bulk
-------------------
:func:`floquet_map` integrates thousands of monodromies at once with classical RK4 on a
fixed grid, after evaluating :math:`t_2` on the grid once; :func:`two_flyer_stability`
uses DOP853 at tight tolerance for a single point (the tests compare the two).

Nonlinear runs
--------------
The two-flyer problem is integrated in the variable :math:`s(t)=X_1^{-1}(X_2(t))`:
:math:`\dot s=U_2/U_1(s)`, gap :math:`=X_1(t)-X_1(s)`, collision when :math:`s=t`; no root
finding in the right-hand side.  Many runs share one stacked ``solve_ivp``; a terminal event
(the smallest margin to collision or loss of cohesion over the active runs) stops the
integrator, the finished run is removed and the others continue.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from ._validate import in_range, positive, positive_int
from .separation import parse_signs, separation_flapping
from .solo import Leader

__all__ = ["FloquetResult", "ChainStability", "PerturbedRuns", "two_flyer_stability", "chain_stability",
           "floquet_map", "monodromy_rk4", "perturbed_follower", "stability_criterion", "block_coefficient",
           "follower_runs", "block_sweep", "goldilocks_zones", "Goldilocks", "intervals",
           "select_signs", "SignSelection", "chain_criterion", "goldilocks_map"]


def _check_leader(leader):
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    return leader


def _sign(name, sign):
    if sign in ("in-phase", "+", 1, 1.0):
        return 1
    if sign in ("out-of-phase", "-", -1, -1.0):
        return -1
    raise ValueError(f"{name} must be +1 / 'in-phase' or -1 / 'out-of-phase'; got {sign!r}")


# --------------------------------------------------------------------------------------------
# linearisation
# --------------------------------------------------------------------------------------------
def block_coefficient(leader: Leader, t, d, chi, sigma, V_up, dV_up):
    r"""The coefficient :math:`F_n(t)` of a follower's block, shape of ``t``.

    ``V_up`` and ``dV_up`` evaluate the upstream neighbour's :math:`V_{n-1}` and :math:`V'_{n-1}`.
    """
    t = np.asarray(t, dtype=float)
    s = leader.earlier_time(t, d)
    return (-4 * sigma * leader.flapping(t) * (dV_up(s) + V_up(s) / chi) * np.exp(-(t - s) / chi)
            / leader.U(s))


def stability_criterion(sigma, d, chi):
    r"""Small-:math:`\gamma` criterion :math:`S=\sigma[\cos2\pi d+2\pi\chi\sin2\pi d]`; stable iff S > 0.

    Derived (not transcribed) in :mod:`flapping_formations.symbolic.stability`; broadcasts.
    """
    from .symbolic import numeric
    return numeric("stability_S")(np.asarray(sigma, dtype=float), np.asarray(d, dtype=float),
                                  np.asarray(chi, dtype=float))


def monodromy_rk4(gamma, c_damp, F_at, n_steps, batch_shape):
    r"""Monodromy matrices of :math:`\dot x=u,\ \dot u=\gamma(F x-c\,u)` over [0, 1] by fixed-step RK4.

    Parameters
    ----------
    gamma : float
    c_damp : ndarray, shape (2 n_steps + 1,)
        :math:`c=\tfrac32\sqrt{U_1}` on the half-step grid :math:`t_k=k/(2n)`.
    F_at : callable
        ``F_at(k)`` returns :math:`F(t_k)` broadcastable to ``batch_shape``.
    n_steps : int
    batch_shape : tuple

    Returns
    -------
    ndarray, shape batch_shape + (2, 2)
    """
    h = 1.0 / n_steps
    x = np.zeros((2,) + batch_shape)
    u = np.zeros((2,) + batch_shape)
    x[0] = 1.0
    u[1] = 1.0
    Fk = F_at(0)
    for j in range(n_steps):
        k0 = 2 * j
        Fm, F1 = F_at(k0 + 1), F_at(k0 + 2)
        c0, cm, c1 = c_damp[k0], c_damp[k0 + 1], c_damp[k0 + 2]
        a1x, a1u = u, gamma * (Fk * x - c0 * u)
        x2, u2 = x + 0.5 * h * a1x, u + 0.5 * h * a1u
        a2x, a2u = u2, gamma * (Fm * x2 - cm * u2)
        x3, u3 = x + 0.5 * h * a2x, u + 0.5 * h * a2u
        a3x, a3u = u3, gamma * (Fm * x3 - cm * u3)
        x4, u4 = x + h * a3x, u + h * a3u
        a4x, a4u = u4, gamma * (F1 * x4 - c1 * u4)
        x = x + h / 6 * (a1x + 2 * a2x + 2 * a3x + a4x)
        u = u + h / 6 * (a1u + 2 * a2u + 2 * a3u + a4u)
        Fk = F1
    M = np.empty(batch_shape + (2, 2))
    M[..., 0, 0], M[..., 0, 1] = x[0], x[1]
    M[..., 1, 0], M[..., 1, 1] = u[0], u[1]
    return M


def _eig2(M):
    """Eigenvalues of 2 x 2 matrices (closed form), shape M.shape[:-2] + (2,), larger modulus first."""
    tr = M[..., 0, 0] + M[..., 1, 1]
    det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
    disc = np.sqrt((tr / 2) ** 2 - det + 0j)
    mu = np.stack([tr / 2 + disc, tr / 2 - disc], axis=-1)
    order = np.argsort(-np.abs(mu), axis=-1)
    return np.take_along_axis(mu, order, axis=-1)


def _default_steps(gamma):
    return int(max(200, min(4000, 40 * gamma)))


@dataclass(frozen=True)
class FloquetResult:
    r"""Floquet multipliers of one follower's block.

    Attributes
    ----------
    multipliers : ndarray of complex, shape (2,)
        Eigenvalues of the monodromy over one period, larger modulus first.
    max_abs : float
        :math:`\max|\mu|`; the state is linearly stable iff it is < 1.
    stable : bool
    verdict : str
        ``'stable'`` or ``'unstable'``.
    monodromy : ndarray, shape (2, 2)
    det_error : float
        :math:`|\det M-e^{-\frac32\gamma\int_0^1\sqrt{U_1}}|` (Liouville), an accuracy check.
    """

    d: float
    chi: float
    sigma: int
    multipliers: np.ndarray
    max_abs: float
    stable: bool
    verdict: str
    monodromy: np.ndarray
    det_error: float


def _liouville(leader, gamma):
    t = (np.arange(4096) + 0.5) / 4096
    return float(np.exp(-1.5 * gamma * np.mean(np.sqrt(leader.U(t)))))


def _result(d, chi, sigma, M, liouville):
    mu = _eig2(M)
    m = float(np.max(np.abs(mu)))
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    M = M.copy()
    M.setflags(write=False)
    mu.setflags(write=False)
    return FloquetResult(d=d, chi=chi, sigma=sigma, multipliers=mu, max_abs=m, stable=m < 1,
                         verdict="stable" if m < 1 else "unstable", monodromy=M,
                         det_error=float(abs(det - liouville)))


def two_flyer_stability(leader: Leader, d, chi, sign, *, rtol: float = 1e-12, exact_t2: bool = False
                        ) -> FloquetResult:
    r"""Floquet multipliers of the follower of a two-flyer formation (DOP853 at tolerance ``rtol``).

    Parameters
    ----------
    leader : Leader
    d : float
        Gap, > 0.
    chi : float
        Wake persistence, > 0.
    sign : {+1, -1, 'in-phase', 'out-of-phase'}
        :math:`\sigma_2`.
    rtol : float
        Relative tolerance of DOP853 (absolute tolerance ``rtol * 1e-2``).
    exact_t2 : bool
        Evaluate :math:`t_2` by :meth:`Leader.earlier_time` at every right-hand-side call (slow)
        instead of a periodic cubic spline through 8192 exact values (error < 1e-12).

    Returns
    -------
    FloquetResult
    """
    _check_leader(leader)
    d, chi = positive("d", d), positive("chi", chi)
    sigma = _sign("sign", sign)
    rtol = in_range("rtol", rtol, 1e-14, 1e-4)
    g, f = leader.gamma, leader.flapping
    lag = None if exact_t2 else _Lag(leader, [d])

    def rhs(t, y):
        tt = np.array([t])
        s = leader.earlier_time(tt, d) if exact_t2 else tt - lag(tt)[0]
        F = (-4 * sigma * f(tt) * (f.derivative(s) + f(s) / chi) * np.exp(-(tt - s) / chi) / leader.U(s))[0]
        c = 1.5 * np.sqrt(leader.U(tt)[0])
        x, u = y.reshape(2, 2)
        return np.concatenate([u, g * (F * x - c * u)])

    sol = solve_ivp(rhs, (0.0, 1.0), [1.0, 0.0, 0.0, 1.0], method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    if not sol.success:
        raise RuntimeError(f"monodromy integration failed (d = {d:g}, chi = {chi:g}): {sol.message}")
    x, u = sol.y[:, -1].reshape(2, 2)
    M = np.array([[x[0], x[1]], [u[0], u[1]]])
    return _result(d, chi, sigma, M, _liouville(leader, g))


def floquet_map(leader: Leader, d_values, chi_values, signs=(1, -1), *, n_steps: int | None = None):
    r"""Largest Floquet multiplier modulus of the two-flyer block on a (sign, d, chi) grid.

    All monodromies are integrated together by :func:`monodromy_rk4`; :math:`t_2` is evaluated
    once on the half-step grid for every ``d``.

    Returns
    -------
    ndarray, shape (len(signs), len(d_values), len(chi_values))
        :math:`\max|\mu|`.
    """
    _check_leader(leader)
    d = np.atleast_1d(np.asarray(d_values, dtype=float))
    chi = np.atleast_1d(np.asarray(chi_values, dtype=float))
    if np.any(~np.isfinite(d)) or np.any(d <= 0):
        raise ValueError("d_values must be finite and positive, allowed range (0, inf)")
    if np.any(~np.isfinite(chi)) or np.any(chi <= 0):
        raise ValueError("chi_values must be finite and positive, allowed range (0, inf)")
    sig = np.array([_sign("signs", s) for s in signs], dtype=float)
    n = positive_int("n_steps", n_steps if n_steps is not None else _default_steps(leader.gamma), minimum=8)
    tg = np.arange(2 * n + 1) / (2 * n)
    s = leader.earlier_time(tg[None, :], d[:, None])                  # (n_d, 2n+1)
    f = leader.flapping
    a = -4 * f(tg)[None, :] / leader.U(s)                             # (n_d, 2n+1)
    b, cvals, lag = f.derivative(s), f(s), tg[None, :] - s
    inv_chi = 1 / chi
    sg = sig[:, None, None]

    def F_at(k):
        e = np.exp(-lag[:, k, None] * inv_chi[None, :])
        return sg * (a[:, k, None] * (b[:, k, None] + cvals[:, k, None] * inv_chi[None, :]) * e)[None]

    c_damp = 1.5 * np.sqrt(leader.U(tg))
    M = monodromy_rk4(leader.gamma, c_damp, F_at, n, (len(sig), len(d), len(chi)))
    return np.max(np.abs(_eig2(M)), axis=-1)


@dataclass(frozen=True)
class ChainStability:
    r"""Floquet multipliers of every follower's block in a chain.

    Attributes
    ----------
    signs : ndarray of int, shape (n_flyers,)
    multipliers : ndarray of complex, shape (n_flyers - 1, 2)
        Row n-2 belongs to flyer n (n = 2..N), larger modulus first.
    max_abs : ndarray, shape (n_flyers - 1,)
    stable : ndarray of bool, shape (n_flyers - 1,)
    chain_stable : bool
        Every block stable.
    margin : float
        :math:`1-\max_n\max|\mu_n|` (positive when the chain is stable).
    rk4_error : float
        Largest change of a multiplier between ``n_steps`` and ``2 n_steps`` (an error estimate).
    """

    d: float
    chi: float
    signs: np.ndarray
    multipliers: np.ndarray
    max_abs: np.ndarray
    stable: np.ndarray
    chain_stable: bool
    margin: float
    rk4_error: float


def chain_stability(leader: Leader, d, chi, signs, n_flyers, *, n_steps: int | None = None,
                    tol: float = 1e-6) -> ChainStability:
    r"""Every follower's Floquet multipliers in a chain with separation-preserving flapping.

    Block n uses the upstream neighbour's :math:`V_{n-1}` (from
    :func:`flapping_formations.separation_flapping`).  The blocks are integrated together by
    RK4 with ``n_steps`` and ``2 n_steps`` steps; if the multipliers differ by more than ``tol``
    the step count is doubled (up to 16000), else a ``RuntimeError`` says so.

    Parameters
    ----------
    leader : Leader
    d, chi : float
    signs : {'in-phase', 'out-of-phase'} or sequence of +1/-1 of length n_flyers
    n_flyers : int
        N >= 2, the leader included.

    Returns
    -------
    ChainStability
    """
    _check_leader(leader)
    n_flyers = positive_int("n_flyers", n_flyers, minimum=2)
    d, chi = positive("d", d), positive("chi", chi)
    sig = parse_signs(signs, n_flyers)
    sep = separation_flapping(leader, d, chi, n_flyers - 1, sig[:-1])
    n = _default_steps(leader.gamma) if n_steps is None else positive_int("n_steps", n_steps, minimum=8)

    def monodromies(n):
        tg = np.arange(2 * n + 1) / (2 * n)
        s = leader.earlier_time(tg, d)
        Vup, dVup = sep.V(s), sep.derivative(s)                       # (N-1, 2n+1)
        F = (-4 * sig[1:, None] * leader.flapping(tg)[None] * (dVup + Vup / chi)
             * np.exp(-(tg - s) / chi)[None] / leader.U(s)[None])
        return monodromy_rk4(leader.gamma, 1.5 * np.sqrt(leader.U(tg)), lambda k: F[:, k], n, (n_flyers - 1,))

    while True:
        mu_a = _eig2(monodromies(n))
        mu_b = _eig2(monodromies(2 * n))
        err = float(np.max(np.abs(np.abs(mu_a) - np.abs(mu_b))))
        if err <= tol:
            break
        n *= 2
        if n > 16000:
            raise RuntimeError(f"chain monodromies not converged (change {err:.2e} > tol = {tol:g} at "
                               f"{n} RK4 steps); the leader may be too close to stopping")
    m = np.max(np.abs(mu_b), axis=-1)
    for arr in (mu_b, m):
        arr.setflags(write=False)
    st = m < 1
    st.setflags(write=False)
    return ChainStability(d=d, chi=chi, signs=sig, multipliers=mu_b, max_abs=m, stable=st,
                          chain_stable=bool(np.all(st)), margin=float(1 - np.max(m)), rk4_error=err)


# --------------------------------------------------------------------------------------------
# nonlinear runs
# --------------------------------------------------------------------------------------------
class _Lag:
    """Periodic cubic spline of psi(t) = t - t2(t) for several gaps (exact values at 8192 nodes)."""

    def __init__(self, leader, d_values, n=8192):
        tg = np.arange(n + 1) / n
        psi = tg[None, :] - leader.earlier_time(tg[None, :], np.asarray(d_values)[:, None])
        psi[:, -1] = psi[:, 0]
        self.spline = CubicSpline(tg, psi.T, bc_type="periodic")

    def __call__(self, t):
        return self.spline(t - np.floor(t))


@dataclass(frozen=True)
class PerturbedRuns:
    r"""Outcome of nonlinear two-flyer runs (one row per run).

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Output times.
    gap : ndarray, shape (n_runs, n_t)
        :math:`X_1(t)-X_2(t)`; NaN after a run ended (collision or loss of cohesion).
    d, sigma, epsilon : ndarray, shape (n_runs,)
    outcome : tuple of str
        ``'returns'`` (the deviation from d decayed below half of |epsilon| by t_end),
        ``'collides'``, ``'loses cohesion'`` (gap > gap_max), ``'settles'`` (a new gap: the
        deviation exceeds 10 |epsilon| and its period mean changed by < 1e-3 over the last two
        periods) or ``'grows'`` (none of these within t_end).
    event_time : ndarray, shape (n_runs,)
        Collision or cohesion-loss time from the integrator's event location (NaN otherwise).
    final_gap : ndarray, shape (n_runs,)
        Period-mean gap over the last period (NaN if the run ended).
    gap_max : ndarray, shape (n_runs,)
    """

    t: np.ndarray
    gap: np.ndarray
    d: np.ndarray
    sigma: np.ndarray
    epsilon: np.ndarray
    outcome: tuple
    event_time: np.ndarray
    final_gap: np.ndarray
    gap_max: np.ndarray


def follower_runs(leader: Leader, V2, s0, U0, t_end, *, chi, gap_max, t_eval, rtol=1e-10, atol=1e-12):
    r"""Integrate many followers behind ``leader`` in the variable :math:`s=X_1^{-1}(X_2)`.

    .. math::  \dot s=\frac{U_2}{U_1(s)},\qquad
               \dot U_2=\gamma\Big(2\big[V_2(t)-V_1(s)e^{-(t-s)/\chi}\big]^2-U_2^{3/2}\Big).

    ``V2(t, idx)`` returns the prescribed flapping of the runs ``idx`` at time t (shape (len(idx),)).
    Runs stop at collision (:math:`s=t`) or when the gap :math:`X_1(t)-X_1(s)` reaches ``gap_max``
    (terminal events, located by the integrator).  Returns (s, U, end_time, end_kind) on ``t_eval``
    (NaN after the end).
    """
    g, f = leader.gamma, leader.flapping
    n_runs = len(s0)
    S = np.full((n_runs, len(t_eval)), np.nan)
    U = np.full((n_runs, len(t_eval)), np.nan)
    end_time = np.full(n_runs, np.nan)
    end_kind = [""] * n_runs
    active = np.arange(n_runs)
    y = np.concatenate([np.asarray(s0, float), np.asarray(U0, float)])
    t0 = 0.0
    gap_max = np.asarray(gap_max, dtype=float)
    while active.size and t0 < t_end:
        m = active.size
        idx = active

        def rhs(t, y):
            s, u = y[:m], y[m:]
            B = V2(t, idx) - f(s) * np.exp(-(t - s) / chi)
            return np.concatenate([u / leader.U(s), g * (2 * B * B - u * np.sqrt(np.abs(u)))])

        def margin(t, y):
            s = y[:m]
            return float(min(np.min(t - s), np.min(gap_max[idx] - (leader.X(t) - leader.X(s)))))

        margin.terminal = True
        margin.direction = -1
        sol = solve_ivp(rhs, (t0, t_end), y, method="DOP853", rtol=rtol, atol=atol, dense_output=True,
                        events=margin)
        if sol.status < 0:
            raise RuntimeError(f"follower integration failed at t = {sol.t[-1]:.6g}: {sol.message}")
        t1 = sol.t[-1]
        sel = (t_eval >= t0) & (t_eval <= t1)
        if np.any(sel):
            Y = sol.sol(t_eval[sel])
            S[np.ix_(idx, np.flatnonzero(sel))] = Y[:m]
            U[np.ix_(idx, np.flatnonzero(sel))] = Y[m:]
        if sol.status == 1:
            ye = sol.y_events[0][0]
            s = ye[:m]
            coll = t1 - s
            cohe = gap_max[idx] - (leader.X(t1) - leader.X(s))
            j = int(np.argmin(np.minimum(coll, cohe)))
            end_time[idx[j]] = t1
            end_kind[idx[j]] = "collides" if coll[j] <= cohe[j] else "loses cohesion"
            keep = np.ones(m, bool)
            keep[j] = False
            active = idx[keep]
            y = np.concatenate([s[keep], ye[m:][keep]])
            # step just past the event so that the finished run's zero is not found again
            t0 = t1
        else:
            break
    return S, U, end_time, end_kind


def perturbed_follower(leader: Leader, d, chi, sign, epsilon, t_end, *, gap_max=None, n_out: int = 50,
                       rtol: float = 1e-10) -> PerturbedRuns:
    r"""Nonlinear two-flyer runs: the follower flaps with its separation-preserving :math:`V_2` but starts at gap d + epsilon.

    .. math::  V_2(t)=\sigma_2V_1(t)+V_1(t_2)e^{-(t-t_2)/\chi},\qquad X_2(0)=-(d+\epsilon),\quad U_2(0)=U_1(0).

    ``d``, ``sign`` and ``epsilon`` broadcast against each other (one run per element); all runs
    are integrated in one stacked system (see the module docstring).

    Parameters
    ----------
    leader : Leader
    d : float or array
        Gap the follower's flapping is designed for, > 0.
    chi : float
    sign : +1/-1 (or 'in-phase'/'out-of-phase'), or array of +1/-1
    epsilon : float or array
        Initial gap error, |epsilon| < d.
    t_end : float
        Final time, > 0.
    gap_max : float or array, optional
        Loss-of-cohesion bound on the gap; default d + 1.
    n_out : int
        Output samples per unit time.

    Returns
    -------
    PerturbedRuns
    """
    _check_leader(leader)
    chi = positive("chi", chi)
    t_end = positive("t_end", t_end)
    n_out = positive_int("n_out", n_out, minimum=4)
    if isinstance(sign, str):
        sign = _sign("sign", sign)
    d_a, s_a, e_a = np.broadcast_arrays(np.atleast_1d(np.asarray(d, float)), np.atleast_1d(np.asarray(sign)),
                                        np.atleast_1d(np.asarray(epsilon, float)))
    d_a, e_a = d_a.ravel().copy(), e_a.ravel().copy()
    s_a = np.array([_sign("sign", int(v)) for v in s_a.ravel()], dtype=int)
    if np.any(~np.isfinite(d_a)) or np.any(d_a <= 0):
        raise ValueError(f"d must be finite and positive, allowed range (0, inf); got {d}")
    if np.any(~np.isfinite(e_a)) or np.any(np.abs(e_a) >= d_a):
        raise ValueError(f"epsilon must satisfy |epsilon| < d; got {epsilon}")
    gm = d_a + 1.0 if gap_max is None else np.broadcast_to(np.asarray(gap_max, float), d_a.shape).copy()
    if np.any(gm <= d_a + np.abs(e_a)):
        raise ValueError(f"gap_max must exceed d + |epsilon|; got {gap_max}")
    ud, inv = np.unique(d_a, return_inverse=True)
    lag = _Lag(leader, ud)
    f = leader.flapping

    def V2(t, idx):
        psi = lag(t)[inv[idx]]
        return s_a[idx] * f(t) + f(t - psi) * np.exp(-psi / chi)

    t_eval = np.linspace(0.0, t_end, int(round(n_out * t_end)) + 1)
    s0 = leader.X_inv(-(d_a + e_a))
    S, U, t_ev, kind = follower_runs(leader, V2, s0, np.full(d_a.size, leader.U0), t_end, chi=chi,
                                     gap_max=gm, t_eval=t_eval, rtol=rtol, atol=rtol * 1e-2)
    gap = np.where(np.isnan(S), np.nan, leader.X(t_eval)[None, :] - leader.X(np.nan_to_num(S)))
    outcome = []
    final = np.full(d_a.size, np.nan)
    last = t_eval >= t_end - 1 + 1e-12
    prev = (t_eval >= t_end - 2 + 1e-12) & (t_eval < t_end - 1 + 1e-12)
    for i in range(d_a.size):
        if kind[i]:
            outcome.append(kind[i])
            continue
        gl = float(np.mean(gap[i, last]))
        final[i] = gl
        dev = abs(gl - d_a[i])
        if dev < 0.5 * abs(e_a[i]):
            outcome.append("returns")
        elif t_end >= 2 and dev > 10 * abs(e_a[i]) and abs(gl - np.mean(gap[i, prev])) < 1e-3 * max(dev, 1e-3):
            outcome.append("settles")
        else:
            outcome.append("grows")
    for a in (gap, d_a, s_a, e_a, t_ev, final, gm):
        a.setflags(write=False)
    return PerturbedRuns(t=t_eval, gap=gap, d=d_a, sigma=s_a, epsilon=e_a, outcome=tuple(outcome),
                         event_time=t_ev, final_gap=final, gap_max=gm)


def block_sweep(leader: Leader, d_values, chi, signs, n: int, *, n_steps: int | None = None):
    r"""Largest Floquet multiplier modulus of follower ``n``'s block for many gaps, shape (len(d_values),).

    Block n involves the upstream :math:`V_{n-1}` of a chain with sign sequence ``signs``
    (``'in-phase'`` or ``'out-of-phase'``); n = 2 is the two-flyer problem, a large n approaches
    the block of a flyer deep in the chain (upstream :math:`V_\infty`).
    """
    _check_leader(leader)
    n = positive_int("n", n, minimum=2)
    chi = positive("chi", chi)
    d = np.atleast_1d(np.asarray(d_values, dtype=float))
    if np.any(~np.isfinite(d)) or np.any(d <= 0):
        raise ValueError("d_values must be finite and positive, allowed range (0, inf)")
    sig = parse_signs(signs, n)
    m = _default_steps(leader.gamma) if n_steps is None else positive_int("n_steps", n_steps, minimum=8)
    tg = np.arange(2 * m + 1) / (2 * m)
    F = np.empty((d.size, tg.size))
    for i, di in enumerate(d):
        sep = separation_flapping(leader, di, chi, n - 1, sig[:-1])
        s = leader.earlier_time(tg, di)
        F[i] = (-4 * sig[-1] * leader.flapping(tg) * (sep.derivative(s)[-1] + sep.V(s)[-1] / chi)
                * np.exp(-(tg - s) / chi) / leader.U(s))
    M = monodromy_rk4(leader.gamma, 1.5 * np.sqrt(leader.U(tg)), lambda k: F[:, k], m, (d.size,))
    return np.max(np.abs(_eig2(M)), axis=-1)


def intervals(x, mask):
    r"""Maximal intervals of ``x`` (sorted) where ``mask`` holds, as a list of (start, end) pairs."""
    x = np.asarray(x, dtype=float)
    mask = np.asarray(mask, dtype=bool)
    out = []
    i = 0
    while i < x.size:
        if mask[i]:
            j = i
            while j + 1 < x.size and mask[j + 1]:
                j += 1
            out.append((float(x[i]), float(x[j])))
            i = j + 1
        else:
            i += 1
    return out


@dataclass(frozen=True)
class Goldilocks:
    r"""Gaps where a strategy is both linearly stable and cheaper than solo flight (amplitude < 1).

    Attributes
    ----------
    d : ndarray, shape (n_d,)
    amplitude : dict
        ``{'in-phase': ..., 'out-of-phase': ...}``, first-harmonic amplitude :math:`2|\hat V^1|` of
        :math:`V_n` (or of the limit), shape (n_d,).
    max_abs : dict
        Largest Floquet multiplier modulus of the block, shape (n_d,).
    zones : dict
        Lists of (d_start, d_end) intervals (grid resolution).
    """

    gamma: float
    chi: float
    n: object
    d: np.ndarray
    amplitude: dict
    max_abs: dict
    zones: dict


def goldilocks_zones(leader: Leader, chi, d_values, n=2, *, n_block: int = 20, n_steps: int | None = None):
    r"""Goldilocks zones of the in-phase and out-of-phase strategies.

    ``n = 2`` uses :math:`J_2,Q_2` (the follower of a pair, block with upstream :math:`V_1`);
    ``n = None`` uses the limits :math:`J_\infty,Q_\infty` with the block of flyer ``n_block``
    (whose upstream neighbour's flapping has converged to the limit) for the stability.
    """
    from .separation import limit_fourier_sweep
    _check_leader(leader)
    chi = positive("chi", chi)
    d = np.atleast_1d(np.asarray(d_values, dtype=float))
    amp, mx, zones = {}, {}, {}
    for signs in ("in-phase", "out-of-phase"):
        amp[signs] = 2 * np.abs(limit_fourier_sweep(leader, d, chi, signs, k_max=1, n=n)[:, 1])
        mx[signs] = block_sweep(leader, d, chi, signs, 2 if n == 2 else n_block, n_steps=n_steps)
        zones[signs] = intervals(d, (mx[signs] < 1) & (amp[signs] < 1))
    return Goldilocks(gamma=leader.gamma, chi=chi, n=n, d=d, amplitude=amp, max_abs=mx, zones=zones)


@dataclass(frozen=True)
class SignSelection:
    r"""A chain built flyer by flyer by :func:`select_signs`.

    Attributes
    ----------
    signs : ndarray of int, shape (n_flyers,)
    max_abs : ndarray, shape (n_flyers - 1,)
        Largest multiplier modulus of each follower's block with the chosen signs.
    rms : ndarray, shape (n_flyers,)
        :math:`\|V_n\|_2` with the chosen signs (the leader's is :math:`1/\sqrt2`).
    all_stable : bool
        False if some follower had no stable sign (it then took the less unstable one).
    """

    d: float
    chi: float
    signs: np.ndarray
    max_abs: np.ndarray
    rms: np.ndarray
    all_stable: bool


def _block_max_abs(leader, d, chi, sig, n_steps):
    """max |mu| of the last flyer's block for the sign sequence ``sig`` (length n >= 2)."""
    n = len(sig)
    sep = separation_flapping(leader, d, chi, n - 1, sig[:-1])
    tg = np.arange(2 * n_steps + 1) / (2 * n_steps)
    s = leader.earlier_time(tg, d)
    F = (-4 * sig[-1] * leader.flapping(tg) * (sep.derivative(s)[-1] + sep.V(s)[-1] / chi)
         * np.exp(-(tg - s) / chi) / leader.U(s))
    M = monodromy_rk4(leader.gamma, 1.5 * np.sqrt(leader.U(tg)), lambda k: F[k], n_steps, ())
    return float(np.max(np.abs(_eig2(M[None])[0])))


def select_signs(leader: Leader, d, chi, n_flyers, *, n_steps: int | None = None) -> SignSelection:
    r"""Choose :math:`\sigma_2,\dots,\sigma_N` one follower at a time: stable first, then cheaper.

    Follower n tries both signs given the signs already chosen upstream; it keeps a sign whose
    block is Floquet-stable and, if both are, the one with the smaller RMS flapping velocity
    :math:`\|V_n\|_2`.  If neither is stable it takes the one with the smaller :math:`\max|\mu|`
    and ``all_stable`` is False.
    """
    _check_leader(leader)
    n_flyers = positive_int("n_flyers", n_flyers, minimum=2)
    d, chi = positive("d", d), positive("chi", chi)
    m = _default_steps(leader.gamma) if n_steps is None else positive_int("n_steps", n_steps, minimum=8)
    sig = [1]
    mx = []
    ok = True
    for _ in range(1, n_flyers):
        cand = []
        for s in (1, -1):
            trial = np.array(sig + [s])
            mu = _block_max_abs(leader, d, chi, trial, m)
            rms = float(separation_flapping(leader, d, chi, len(trial), trial).rms()[-1])
            cand.append((mu >= 1, rms if mu < 1 else mu, s, mu))
        best = min(cand)
        ok &= not best[0]
        sig.append(best[2])
        mx.append(best[3])
    sig = np.array(sig, dtype=int)
    rms = separation_flapping(leader, d, chi, n_flyers, sig).rms()
    mx = np.array(mx)
    for a in (sig, rms, mx):
        a.setflags(write=False)
    return SignSelection(d=d, chi=chi, signs=sig, max_abs=mx, rms=rms, all_stable=bool(ok))


def chain_criterion(leader: Leader, d, chi, signs, n_flyers):
    r"""Small-:math:`\gamma` chain criterion for every follower, shape (n_flyers - 1,); block n stable iff > 0.

    With the upstream neighbour's first harmonic :math:`V_{n-1}\approx A\cos(2\pi t+\theta)`
    (:math:`A=2|\hat V^1_{n-1}|`, :math:`\theta=\arg\hat V^1_{n-1}`), the mean stiffness of block n is
    proportional to :math:`\sigma_nA[\cos(2\pi d-\theta)+2\pi\chi\sin(2\pi d-\theta)]`
    (``stability_S_chain`` in :mod:`flapping_formations.symbolic.stability`); for n = 2 it is S.
    """
    from .symbolic import numeric
    _check_leader(leader)
    n_flyers = positive_int("n_flyers", n_flyers, minimum=2)
    d, chi = positive("d", d), positive("chi", chi)
    sig = parse_signs(signs, n_flyers)
    c1 = separation_flapping(leader, d, chi, n_flyers - 1, sig[:-1]).fourier(1)[:, 1]
    return numeric("stability_S_chain")(sig[1:].astype(float), 2 * np.abs(c1), np.angle(c1), d, chi)


def goldilocks_map(leader: Leader, d_values, chi_values, *, n_steps: int | None = None):
    r"""Goldilocks regions of the follower of a pair on a (d, chi) grid.

    Returns ``{'in-phase': mask, 'out-of-phase': mask}``, masks of shape (len(d_values), len(chi_values)),
    true where the two-flyer block is Floquet-stable and the first-harmonic amplitude of
    :math:`V_2` is below 1.
    """
    from .separation import limit_fourier_sweep
    _check_leader(leader)
    d = np.atleast_1d(np.asarray(d_values, dtype=float))
    chi = np.atleast_1d(np.asarray(chi_values, dtype=float))
    mx = floquet_map(leader, d, chi, n_steps=n_steps)
    out = {}
    for k, signs in enumerate(("in-phase", "out-of-phase")):
        amp = np.stack([2 * np.abs(limit_fourier_sweep(leader, d, c, signs, k_max=1, n=2)[:, 1]) for c in chi], axis=1)
        out[signs] = (mx[k] < 1) & (amp < 1)
    return out
