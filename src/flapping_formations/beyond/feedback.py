r"""Flyers that sense and adapt: feedback flapping in long chains, and their string stability.

Every follower of a passive chain flaps :math:`\cos2\pi t`; here follower :math:`n` flaps under the
law of :class:`~flapping_formations.model.feedback.FeedbackFlapping`,

.. math::
    V_n&=a_n\cos(2\pi t+\varphi_n),\qquad \dot\varphi_n=-k_\varphi e_n(t-\tau_s),\\
    a_n&=1+\operatorname{clip}(k_pe_n+k_d\dot e_n)(t-\tau_s),\\
    e_n&=X_{n-1}-X_n-d_n^\ast,

and the chain runs on the same engine as the passive chains
(:func:`~flapping_formations.solvers.chain.run_chains`, with a
:class:`~flapping_formations.solvers.chain.ChainControl`).

Runs
    :func:`feedback_runs` perturbs the first gap of a chain that starts on its passive lattice
    (targets :math:`d_n^\ast` its lattice gaps), with an optional noisy gap sensor.
Linear theory
    About the deep lattice (every follower on the same orbit, its gap constant, so
    :math:`e_n=0`, :math:`a_n=1`), a position perturbation obeys

    .. math:: \ddot x_n+c\dot x_n+kx_n&=k\,x_{n-1}(t-\Delta)+G\,\delta V_n(t)\\
              &\quad-GK(\Delta)\,\delta V_{n-1}(t-\Delta),\qquad G=\gamma T'(B),

    with :math:`\delta V_n=\cos2\pi t\,\delta a_n-\sin2\pi t\,\delta\varphi_n` driven by the gap
    :math:`x_{n-1}-x_n`.  The flyer two ahead enters through the wake of the flyer ahead, so the
    flyer-to-flyer map acts on pairs :math:`(x_n,x_{n-1})`; :func:`feedback_transfer` gives its
    harmonic-balance matrix at each Floquet frequency and the largest growth per flyer
    :math:`\rho_{\max}` (:math:`k_p=k_d=k_\varphi=0`: the passive chain's
    :func:`~flapping_formations.beyond.passive.wave_transfer`).
Studies
    :func:`~flapping_formations.beyond.rings.ring_closure` closes the transfer into a ring and checks it against the passive ring;
    :func:`surge_chains` sends the leader's surge down chains of several lengths, passive and
    controlled, beside the linear predictions; :func:`cohesive_size` counts the flyers that noisy,
    disturbed chains keep over rate gains and sensing delays, and :func:`cohesive_verdict` judges
    each of its cells by the linear transfer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..model.feedback import FeedbackFlapping, smooth_step
from ..numerics.validate import grid, in_range, positive, positive_int
from ..numerics.roots import NotConverged, newton_system
from ..solvers.chain import ChainControl, ChainStack, run_chains
from . import passive as pv

__all__ = ["FeedbackLattice", "feedback_lattice", "FeedbackRun", "feedback_runs", "TransferParts", "transfer_parts",
           "FeedbackTransfer", "feedback_transfer", "StabilityMap", "stability_map", "SmallGain", "small_gain",
           "SurgeChains", "surge_chains", "CohesiveSize", "cohesive_size",
           "CohesiveVerdict", "cohesive_verdict"]


def _check_law(law) -> FeedbackFlapping:
    if not isinstance(law, FeedbackFlapping):
        raise ValueError(f"law must be a FeedbackFlapping; got {type(law).__name__}")
    return law


# --------------------------------------------------------------------------------------------
# the closed-loop lattice
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FeedbackLattice:
    r"""Every follower's periodic orbit under feedback (immutable).

    Attributes
    ----------
    law : FeedbackFlapping
    passive : Lattice
        The passive lattice it was continued from; its mean gaps are the targets :math:`d_n^\ast`.
    lattice : Lattice
        The closed-loop orbits in the passive lattice's layout (``P, U, dU, lag, gap, mean_gap``;
        ``multipliers`` those of each follower's shooting map, ``residual`` its closing error).
    u, du, phi, dphi : ndarray, shape (N, M)
        :math:`a_n-1`, its rate, :math:`\varphi_n` and its rate on the grid (row 0, the leader: 0).
    converged_at : int or None
        Row from which every orbit repeats the one ahead (to round-off), or None.
    """

    law: FeedbackFlapping
    passive: object
    lattice: object
    u: np.ndarray
    du: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    converged_at: int | None

    @property
    def target(self):
        return self.passive.mean_gap


def _periodic_rows(L_arrays, tg, M, Ub, shift=0.0):
    """Grid values of one periodic orbit at the grid times ``tg``: X, U, dU, u, du, phi, dphi."""
    P, U, dU, u, du, ph, dph = L_arrays
    k = np.rint(tg * M).astype(int) % M
    return (Ub * tg + P[k] + shift, U[k], dU[k], u[k], du[k], ph[k], dph[k])


def _shoot(model, law, gam, chi, M, Ub, up_orbit, a_own, a_up, guess, target, tol):
    """Periodic orbit of one follower under ``law`` behind the periodic ``up_orbit`` (shooting).

    ``guess`` = (P, U, dU, u, du, phi, dphi, lag) of the follower; returns the same for the orbit,
    the closing residual and the multipliers of the shooting map."""
    tau_s = law.tau_s
    lag_max = float(np.max(guess[7]))
    n_hist = int(math.ceil((lag_max + tau_s + 1.0) * M)) + 2
    total = n_hist + M + 1
    tg = (np.arange(total) - n_hist) / M
    free_phase = law.k_phi != 0.0
    orbit = guess
    for sweep in range(40):                     # the own delayed gap reads the previous orbit: iterate
        rows = [_periodic_rows(up_orbit, tg, M, Ub), _periodic_rows(orbit[:7], tg, M, Ub)]
        H = [np.array([rows[0][q], rows[1][q]]) for q in range(7)]
        Xh, Uh, dUh, u, du, ph, dph = H
        base = [A.copy() for A in H]

        def run(z):
            for A, B in zip(H, base):
                A[1, n_hist + 1:] = B[1, n_hist + 1:]
            S = ChainStack(M=M, n_steps=M, n_hist=n_hist, tgrid=tg, Xh=Xh, Uh=Uh, dUh=dUh, fol=[1], up=[0],
                           gamma=[gam], chi=[chi], c_own=[np.array([0.0, a_own], complex)],
                           c_up=[np.array([0.0, a_up], complex)], kmax=2, gap_lattice=[np.full(M, target)],
                           mean_gap=[target], run_of=[0], pos=[2], model=model)
            taus = np.zeros_like(Xh)
            S.set_control(ChainControl(law=law, target=[target], u=u, du=du, phi=ph, dphi=dph, up_follower=[-1],
                                       state0=(z[:1], z[1:2], z[2:3] if free_phase else np.zeros(1)), tau=taus))
            run_chains(S, np.array([-z[0]]), 1, 1, (1e-9, 1e9))
            Uf, tf, pf = (float(v[0]) for v in S.final_state)
            F = [tf - z[0] - 1.0, Uf - z[1]] + ([pf - z[2]] if free_phase else [])
            return np.array(F), taus

        def residual(z):
            F, _ = run(z)
            eps = 1e-7
            J = np.empty((z.size, z.size))
            for i in range(z.size):
                dz = np.zeros(z.size)
                dz[i] = eps
                J[:, i] = (run(z + dz)[0] - F) / eps
            residual.J = J
            return F, J
        k0 = n_hist
        z0 = [-orbit[7][0], orbit[1][0]] + ([orbit[5][0]] if free_phase else [])
        z = newton_system(residual, np.array(z0), tol=tol, max_iter=30,
                          what="the closed-loop orbit's shooting", hint="the feedback may have no periodic orbit "
                          "near the passive one (smaller gains, or another target)")
        F, taus = run(z)
        cols = slice(k0, k0 + M)
        new = (Xh[1, cols] - Ub * tg[cols], Uh[1, cols].copy(), dUh[1, cols].copy(), u[1, cols].copy(),
               du[1, cols].copy(), ph[1, cols].copy(), dph[1, cols].copy(), tg[cols] - taus[1, cols])
        change = max(float(np.max(np.abs(a - b))) for a, b in zip(new, orbit))
        orbit = new
        if tau_s == 0.0 or change < 1e-12:
            mult = np.linalg.eigvals(residual.J + np.eye(z.size))
            return orbit, float(np.max(np.abs(F))), mult
    raise NotConverged("the closed-loop orbit's delayed-sensing iteration", 40, change,
                       "the sensed gap's periodic part may be unstable under this delay")


_FB_LATTICES: dict = {}


def feedback_lattice(lattice, law: FeedbackFlapping, *, tol: float = 1e-12) -> FeedbackLattice:
    r"""The periodic orbit of every follower of ``lattice`` under ``law``, one after another.

    Follower :math:`n` senses the error of its gap from its passive lattice mean,
    :math:`e_n=g_n-\bar d_n`, and flaps by the law; its orbit behind the closed-loop orbit of
    flyer :math:`n-1` is found by shooting on the chain engine over one period (unknowns
    :math:`t_n(0)`, :math:`U_n(0)` and, with :math:`k_\varphi\ne0`, :math:`\varphi_n(0)`;
    Newton by :func:`~flapping_formations.numerics.roots.newton_system`); with a sensing delay the
    follower's own past is its orbit, so the shooting is repeated until the orbit repeats itself
    (to :math:`10^{-12}`).  Once an orbit repeats the one ahead to round-off, the rest are copies.

    Parameters
    ----------
    lattice : Lattice
        A passive lattice (:func:`~flapping_formations.beyond.passive.passive_lattice`).
    law : FeedbackFlapping
    tol : float
        Closing residual of each shooting, in :math:`[10^{-14},10^{-6}]`.
    """
    if not isinstance(lattice, pv.Lattice) or lattice.kind != "passive":
        raise ValueError(f"lattice must be a passive Lattice; got {type(lattice).__name__}")
    law = _check_law(law)
    tol = in_range("tol", tol, 1e-14, 1e-6)
    key = (id(lattice), law, tol)
    hit = _FB_LATTICES.get(key)
    if hit is not None and hit.passive is lattice:
        return hit
    M, N, Ub = lattice.steps_per_period, lattice.n_flyers, lattice.mean_speed
    law.check_step(M)
    model = lattice.leader.model
    amps = lattice.flapping.a
    P, U, dU = (np.array(A) for A in (lattice.P, lattice.U, lattice.dU))
    lag, gap = np.array(lattice.lag), np.array(lattice.gap)
    u, du, ph, dph = (np.zeros((N, M)) for _ in range(4))
    mult = np.zeros((N, 3), complex)
    res = np.zeros(N)
    converged_at = None
    for n in range(1, N):
        if converged_at is not None:
            P[n] = P[n - 1] - gap[n - 1]
            for A in (U, dU, lag, gap, u, du, ph, dph, mult, res):
                A[n] = A[n - 1]
            continue
        up = (P[n - 1], U[n - 1], dU[n - 1], u[n - 1], du[n - 1], ph[n - 1], dph[n - 1])
        guess = (P[n], U[n], dU[n], u[n], du[n], ph[n], dph[n], lag[n]) if n == 1 else \
            (P[n - 1] - gap[n - 1], U[n - 1], dU[n - 1], u[n - 1], du[n - 1], ph[n - 1], dph[n - 1], lag[n - 1])
        orbit, res[n], m = _shoot(model, law, float(lattice.gammas[n]), lattice.chi, M, Ub, up, float(amps[n]),
                                  float(amps[n - 1]), guess, float(lattice.mean_gap[n]), tol)
        mult[n, :m.size] = m
        P[n], U[n], dU[n], u[n], du[n], ph[n], dph[n], lag[n] = orbit
        gap[n] = P[n - 1] - P[n]
        if n >= 2 and max(float(np.max(np.abs(A[n] - A[n - 1]))) for A in (U, u, ph, gap)) < 1e-13:
            converged_at = n
    arrays = dict(P=P, U=U, dU=dU, lag=lag, gap=gap, mean_gap=gap.mean(axis=1), multipliers=mult, residual=res)
    for A in list(arrays.values()) + [u, du, ph, dph]:
        A.setflags(write=False)
    out = FeedbackLattice(law=law, passive=lattice, lattice=replace(lattice, **arrays), u=u, du=du, phi=ph, dphi=dph,
                          converged_at=converged_at)
    if len(_FB_LATTICES) >= 16:
        _FB_LATTICES.pop(next(iter(_FB_LATTICES)))
    _FB_LATTICES[key] = out
    return out


# --------------------------------------------------------------------------------------------
# runs
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FeedbackRun:
    r"""A perturbed run of a chain under feedback (immutable).

    Attributes
    ----------
    law : FeedbackFlapping
    epsilon : float
        The disturbance: the leader's surge or the widening of the first gap.
    chain : ChainRun
        Deviations of the gaps (from the undisturbed twin, or from the passive lattice), their
        peaks and the run's outcome.
    cost : ndarray, shape (N - 1,)
        Each follower's mean :math:`V_n^2/\overline{V_1^2}` over the last period (1: as costly as
        the passive flyer; NaN behind a failure).
    amplitude_range : (float, float)
        Smallest and largest :math:`a_n` over the run (flyers intact).
    """

    law: FeedbackFlapping
    epsilon: float
    chain: pv.ChainRun
    cost: np.ndarray
    amplitude_range: tuple

    @property
    def peak(self):
        return self.chain.peak

    @property
    def n_intact(self):
        return self.chain.n_intact


def _line_control(law, noise_level, seed, surges=None, switch_on=1.0):
    """The :class:`ChainControl` of stacked line chains: every follower under ``law``, its target its
    lattice mean gap, the controllers off in the (passive) history and switched on smoothly over
    ``switch_on`` periods.  ``surges``: per run ``(epsilon, duration)``, the leader moved ahead
    smoothly by epsilon (its rows)."""

    def build(S, runs):
        if surges is not None:
            leaders = np.flatnonzero(np.isin(np.arange(S.Xh.shape[0]), S.fol, invert=True))
            for row, (eps, T) in zip(leaders, surges):
                b, db, ddb = smooth_step(S.tgrid, T)
                S.Xh[row] += eps * b
                S.Uh[row] += eps * db
                S.dUh[row] += eps * ddb
        idx = np.arange(S.R)
        noise = None
        if noise_level:
            noise = noise_level * np.random.default_rng(seed).standard_normal(S.Xh.shape)
        zeros = [np.zeros_like(S.Xh) for _ in range(4)]
        C = ChainControl(law=law, target=S.mean_gap, u=zeros[0], du=zeros[1], phi=zeros[2], dphi=zeros[3],
                         up_follower=np.where(S.pos >= 2, idx - 1, -1), noise=noise, switch_on=switch_on)
        return C
    return build


def _case(case, n_flyers):
    """(Lattice, epsilon, n_flyers) of one case of :func:`feedback_runs`."""
    try:
        parts = tuple(case)
    except TypeError:
        parts = ()
    if len(parts) not in (2, 3):
        raise ValueError(f"cases must hold (Lattice, epsilon) or (Lattice, epsilon, n_flyers) tuples; got {case!r}")
    return parts if len(parts) == 3 else parts + (n_flyers,)


def _flapping_on_grid(S, law, noise_level):
    """Times, :math:`a_n` and :math:`V_n` of every follower on the run's grid columns (after the run)."""
    cols = np.arange(S.n_hist, S.total)
    t = S.tgrid[cols]
    a = 1.0 + S.control.u[S.fol][:, cols]
    base = (S.a_own[0][:, None] * np.cos(2 * np.pi * t)[None], S.a_own[0][:, None] * np.sin(2 * np.pi * t)[None])
    return t, a, law.flapping(base, a, S.control.phi[S.fol][:, cols])


def feedback_runs(cases, law: FeedbackFlapping, t_end, *, n_flyers=None, perturbed: int = 2,
                  samples_per_period: int = 10, gap_limits=(0.0, 2.0), noise: float = 0.0, seed=None,
                  disturbance: str = "leader", surge_time: float = 1.0, switch_on: float = 1.0,
                  relative: bool = True) -> list:
    r"""Chains that start on their passive lattice, first gap ``perturbed`` widened, under ``law``.

    Parameters
    ----------
    cases : sequence of (Lattice, float) or (Lattice, float, int)
        Passive lattices (:func:`~flapping_formations.beyond.passive.passive_lattice`) and the
        initial widening :math:`\epsilon` of gap ``perturbed`` (as in
        :func:`~flapping_formations.beyond.passive.chain_runs`), optionally each with its own
        number of flyers (else ``n_flyers``); all integrated together.
    law : FeedbackFlapping
        Every follower's law; the targets :math:`d_n^\ast` are the lattice's mean gaps.
    t_end : float
        Periods, > 0.
    n_flyers, perturbed, samples_per_period, gap_limits
        As in :func:`~flapping_formations.beyond.passive.chain_runs`.
    noise : float
        Standard deviation of the gap sensor's error, in [0, 1] (independent normal values on the
        step grid, linearly interpolated), drawn from ``numpy.random.default_rng(seed)``.
    disturbance : {"gap", "leader"}
        ``"gap"``: the passive chains' convention (flyers ``perturbed``.. N start, and had moved,
        :math:`\epsilon` further back; the jump of their acceleration at :math:`t=0` travels down
        the chain as a kink, so the fixed-step scheme converges at second order in the step);
        ``"leader"``: the chain starts on its lattice and the leader moves ahead by :math:`\epsilon`
        along a smooth step of ``surge_time`` periods (the first gap widens by :math:`\epsilon`;
        everything stays smooth and the scheme converges at fourth order).
    switch_on : float
        The controllers, off in the passive history, switch on smoothly over this many periods,
        in [0.05, 100].
    relative : bool
        Report the deviations from an undisturbed twin of each chain run alongside (the response
        to the disturbance alone; the first followers also settle from their passive orbits onto
        their closed-loop ones); else from the passive lattice.

    Returns
    -------
    list of FeedbackRun
    """
    law = _check_law(law)
    t_end = positive("t_end", t_end)
    noise = in_range("noise", noise, 0.0, 1.0)
    sp_ = positive_int("samples_per_period", samples_per_period, minimum=1)
    lo, hi = (float(v) for v in gap_limits)
    if not (0 <= lo < 1 < hi):
        raise ValueError(f"gap_limits must satisfy 0 <= lo < 1 < hi; got {gap_limits!r}")
    if disturbance not in ("gap", "leader"):
        raise ValueError(f"disturbance must be 'gap' or 'leader'; got {disturbance!r}")
    surge_time = in_range("surge_time", surge_time, 0.05, 100.0)
    switch_on = in_range("switch_on", switch_on, 0.05, 100.0)
    runs = [pv._check_run(*_case(c, n_flyers), perturbed) for c in cases]
    if not runs:
        raise ValueError("cases must not be empty")
    Ms = {r[0].steps_per_period for r in runs}
    if len(Ms) != 1:
        raise ValueError(f"all lattices must have the same steps_per_period; got {sorted(Ms)}")
    surges = None
    n_cases = len(runs)
    eps_of = [eps for L, eps, N, p in runs]
    if disturbance == "leader":
        surges = [(eps, surge_time) for L, eps, N, p in runs]
        runs = [(L, 0.0, N, p) for L, eps, N, p in runs]
    if relative:                          # undisturbed twins, integrated with the runs
        runs = runs + [(L, 0.0, N, p) for L, eps, N, p in runs]
        if surges is not None:
            surges = surges + [(0.0, surge_time)] * n_cases
    M = Ms.pop()
    law.check_step(M)
    chains, S = pv._integrate(runs, M, t_end, "lattice", sp_, (lo, hi),
                              control=_line_control(law, noise, seed, surges, switch_on))
    t, a, V = _flapping_on_grid(S, law, noise)
    last = t >= t[-1] - 1.0 + 0.5 / M                      # the last period (M columns)
    out, base = [], 0
    for q in range(n_cases):
        L, eps, N, p = runs[q]
        ch = chains[q]
        sl = slice(base, base + N - 1)
        base += N - 1
        if relative:
            twin = chains[n_cases + q]
            dev = ch.deviation - twin.deviation
            absdev = np.abs(np.where(np.isfinite(dev), dev, 0.0))
            ok_rows = np.arange(2, N + 1) <= min(ch.n_intact, twin.n_intact)
            peak = np.where(ok_rows, np.max(absdev, axis=1), np.nan)          # over the samples
            peak_t = np.where(ok_rows, ch.t[np.argmax(absdev, axis=1)], np.nan)
            for A in (dev, peak, peak_t):
                A.setflags(write=False)
            ch = replace(ch, deviation=dev, peak=peak, peak_time=peak_t)
        cost = np.mean(V[sl][:, last] ** 2, axis=1) / 0.5
        ok = np.arange(2, N + 1) <= ch.n_intact
        cost = np.where(ok, cost, np.nan)
        amp = a[sl][ok]
        rng_a = (float(np.min(amp)), float(np.max(amp))) if amp.size else (1.0, 1.0)
        cost.setflags(write=False)
        out.append(FeedbackRun(law=law, epsilon=float(eps_of[q]), chain=ch, cost=cost, amplitude_range=rng_a))
    return out


# --------------------------------------------------------------------------------------------
# linear theory: the flyer-to-flyer transfer under feedback
# --------------------------------------------------------------------------------------------
def _toeplitz(f, D):
    """Multiplication by the periodic samples ``f`` in harmonic space (coefficient j - m)."""
    M = f.shape[-1]
    return (np.fft.fft(f, axis=-1) / M)[..., D % M]


def _delayed(weight, delay, wj, D):
    r"""The operator :math:`z\mapsto w(t)\,z(t-\Delta(t))` in harmonic space, one per frequency row of ``wj``."""
    M = weight.size
    E = weight[None, None, :] * np.exp(-1j * wj[:, :, None] * delay[None, None, :])    # (n_omega, m, M)
    Fe = np.fft.fft(E, axis=-1) / M
    j = np.arange(D.shape[0])
    return Fe[:, j[None, :], D % M]                                                  # [w, j, m] = coefficient j - m of E_m


class TransferParts:
    r"""The gain-independent pieces of the harmonic-balance transfer about one lattice orbit.

    Built once per (lattice, follower, frequencies); :meth:`rho` then evaluates the growth per
    flyer for any law.  Operators act on the harmonics :math:`e^{i(\omega+2\pi j)t}`,
    :math:`|j|\le J`, and are stacked over the frequencies ``omega``.
    """

    def __init__(self, lattice, n: int, omega, n_harmonics: int):
        self.kc = pv._orbit_coefficients(lattice, n)
        k_t, c_t, lag = self.kc
        M = lattice.steps_per_period
        J = positive_int("n_harmonics", n_harmonics, minimum=1)
        if M < 4 * J + 2:
            raise ValueError(f"n_harmonics must be <= (steps_per_period - 2) / 4 = {(M - 2) // 4}; got {J}")
        self.omega = np.asarray(omega, dtype=complex if np.iscomplexobj(omega) else float)   # complex: a growing mode
        j = np.arange(-J, J + 1)
        self.wj = self.omega[:, None] + 2 * np.pi * j[None, :]
        D = j[:, None] - j[None, :]
        tg = np.arange(M) / M
        i = n - 1
        model = lattice.leader.model
        kernel = model.kernel(lattice.chi, checked=False)
        Vn = lattice.flapping(np.full(M, i), tg)
        Vu = lattice.flapping(np.full(M, i - 1), tg - lag)
        B = model.relative_flapping(Vn, Vu, kernel(lag))
        G = float(lattice.gammas[i]) * model.thrust_slope(B)          # d(U')/dB = gamma T'(B)
        wake_gain = G * kernel(lag)
        self.G, self.wake_gain = G, wake_gain
        eye = np.eye(2 * J + 1)
        self.L = (-self.wj[:, :, None] ** 2 * eye + _toeplitz(c_t, D)[None] * (1j * self.wj[:, None, :])
                  + _toeplitz(k_t, D)[None])
        self.R = _delayed(k_t, lag, self.wj, D)
        self.Gop = _toeplitz(G, D)[None]
        self.W = _delayed(wake_gain, lag, self.wj, D)
        self.cos = _toeplitz(Vn, D)[None]                    # the base flapping a_n cos 2 pi t = V_n
        Vs = lattice.flapping(np.full(M, i), tg - 0.25)       # a_n cos(2 pi t - pi/2) = a_n sin 2 pi t
        self.sin = _toeplitz(Vs, D)[None]
        self.n, self.J = n, J
        # period means for the averaged theory
        Vu_s = lattice.flapping(np.full(M, i - 1), tg - lag - 0.25)
        self.means = dict(k=float(np.mean(k_t)), c=float(np.mean(c_t)), delay=float(np.mean(lag)),
                          beta0=float(np.mean(G * Vn)), beta1=float(np.mean(wake_gain * Vu)),
                          alpha0=float(-np.mean(G * Vs)), alpha1=float(-np.mean(wake_gain * Vu_s)))

    def matrices(self, law: FeedbackFlapping):
        r"""The flyer-to-flyer map :math:`(x_n,x_{n-1})=T(x_{n-1},x_{n-2})`, shape (n_omega, 2(2J+1), 2(2J+1))."""
        amp, phase = law.linear_gains(self.wj)
        C = self.cos * amp[:, None, :] - self.sin * phase[:, None, :]     # delta V = C (gap harmonics)
        GC = self.Gop @ C
        WC = self.W @ C
        A0 = self.L + GC
        A = np.linalg.solve(A0, self.R + GC + WC)
        Bm = -np.linalg.solve(A0, WC)
        m = A.shape[-1]
        T = np.zeros(A.shape[:-2] + (2 * m, 2 * m), complex)
        T[..., :m, :m], T[..., :m, m:] = A, Bm
        T[..., m:, :m] = np.eye(m)
        return T

    def rho(self, law: FeedbackFlapping):
        """Spectral radius of the flyer-to-flyer map at every frequency, shape (n_omega,)."""
        law = _check_law(law)
        if law.passive:                                        # the pair map's second block is zero
            return np.max(np.abs(np.linalg.eigvals(np.linalg.solve(self.L, self.R))), axis=-1)
        return np.max(np.abs(np.linalg.eigvals(self.matrices(law))), axis=-1)


@dataclass(frozen=True)
class FeedbackTransfer:
    r"""Growth per flyer of a gap wave under feedback (immutable).

    Attributes
    ----------
    law : FeedbackFlapping
    n : int
        Follower whose lattice orbit gives the coefficients.
    omega, rho : ndarray, shape (n_omega,)
        Floquet frequencies and the spectral radius of the flyer-to-flyer map there.
    rho_max, rho_max_frequency : float
    string_stable : bool
        :math:`\rho_{\max}<1`: every wave decays from flyer to flyer.
    """

    law: FeedbackFlapping
    n: int
    omega: np.ndarray
    rho: np.ndarray
    rho_max: float
    rho_max_frequency: float
    string_stable: bool


def transfer_parts(lattice, n: int, omega=None, *, n_harmonics: int = 8) -> TransferParts:
    """The gain-independent pieces of :func:`feedback_transfer` (reuse them over many laws)."""
    if not isinstance(lattice, pv.Lattice):
        raise ValueError(f"lattice must be a Lattice; got {type(lattice).__name__}")
    n = positive_int("n", n, minimum=2, maximum=lattice.n_flyers)
    om = np.linspace(np.pi / 120, np.pi, 120) if omega is None else grid("omega", omega, 0.0, 1e3)
    if om.ndim != 1 or om.size == 0 or not np.all(np.isfinite(om)) or np.any(om <= 0) or np.any(om > np.pi + 1e-12):
        raise ValueError(f"omega must be a non-empty 1-D array in (0, pi] (the Floquet zone); got {omega!r}")
    return TransferParts(lattice, n, om, n_harmonics)


def feedback_transfer(parts_or_lattice, law: FeedbackFlapping, n: int | None = None, omega=None, *,
                      n_harmonics: int = 8) -> FeedbackTransfer:
    r"""Exact (harmonic-balance) transfer of gap waves from flyer to flyer under ``law``.

    About the lattice orbit of follower ``n`` (a deep one: its gap constant, :math:`e=0`), with
    the controller linearised inside its saturation.  The map acts on the pairs
    :math:`(x_n,x_{n-1})` (the wake of flyer :math:`n-1` carries its response to flyer
    :math:`n-2`); its spectral radius at Floquet frequency :math:`\omega` is the growth of a
    wave per flyer.  ``k_p = k_d = k_phi = 0`` gives :func:`~flapping_formations.beyond.passive.wave_transfer`'s ``rho``.

    Parameters
    ----------
    parts_or_lattice : TransferParts or Lattice
    law : FeedbackFlapping
    n, omega, n_harmonics
        With a Lattice: as in :func:`transfer_parts`.
    """
    parts = parts_or_lattice
    if not isinstance(parts, TransferParts):
        if n is None:
            raise ValueError("n (the follower whose orbit gives the coefficients) is needed with a Lattice")
        parts = transfer_parts(parts, n, omega, n_harmonics=n_harmonics)
    rho = parts.rho(law)
    i = int(np.argmax(rho))
    rho.setflags(write=False)
    return FeedbackTransfer(law=law, n=parts.n, omega=parts.omega, rho=rho, rho_max=float(rho[i]),
                            rho_max_frequency=float(parts.omega[i]), string_stable=bool(rho[i] < 1.0))


@dataclass(frozen=True)
class StabilityMap:
    r""":math:`\rho_{\max}` over a grid of gains for several sensing delays (immutable).

    Attributes
    ----------
    k_p, k_d : ndarray, shape (n_p,), (n_d,)
    tau_s : ndarray, shape (n_tau,)
    rho_max : ndarray, shape (n_tau, n_d, n_p)
    passive_rho_max : float
    k_phi, u_max : float
    """

    k_p: np.ndarray
    k_d: np.ndarray
    tau_s: np.ndarray
    rho_max: np.ndarray
    passive_rho_max: float
    k_phi: float

    @property
    def stable(self):
        """Where the chain is string stable (:math:`\\rho_{\\max}<1`), shape of ``rho_max``."""
        return self.rho_max < 1.0

    def best(self):
        """(rho_max, k_p, k_d, tau_s) of the smallest :math:`\\rho_{\\max}` on the grid."""
        q = np.unravel_index(int(np.argmin(self.rho_max)), self.rho_max.shape)
        return float(self.rho_max[q]), float(self.k_p[q[2]]), float(self.k_d[q[1]]), float(self.tau_s[q[0]])


def stability_map(parts: TransferParts, k_p, k_d, tau_s, *, k_phi: float = 0.0) -> StabilityMap:
    r""":math:`\rho_{\max}(k_p,k_d,\tau_s)` on a grid (the transfer's pieces reused for every law)."""
    if not isinstance(parts, TransferParts):
        raise ValueError(f"parts must come from transfer_parts(); got {type(parts).__name__}")
    kp, kd, ts = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (k_p, k_d, tau_s))
    out = np.empty((ts.size, kd.size, kp.size))
    for a, tau in enumerate(ts):
        for b, d in enumerate(kd):
            for c, p in enumerate(kp):
                out[a, b, c] = float(np.max(parts.rho(FeedbackFlapping(k_p=p, k_d=d, k_phi=k_phi, tau_s=tau))))
    out.setflags(write=False)
    return StabilityMap(k_p=kp, k_d=kd, tau_s=ts, rho_max=out, passive_rho_max=float(np.max(parts.rho(FeedbackFlapping()))),
                        k_phi=float(k_phi))


# --------------------------------------------------------------------------------------------
# the small-gain limit (averaged theory, derived in symbolic.feedback) against the exact transfer
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SmallGain:
    r"""First-order change of the growth per flyer with a gain, two routes (immutable).

    Attributes
    ----------
    direction : FeedbackFlapping
        The gains per unit of the small parameter :math:`g` (law :math:`g\cdot` direction).
    averaged : float
        :math:`\partial|\lambda|/\partial g` of the averaged transfer at its peak frequency
        (:mod:`flapping_formations.symbolic.feedback`).
    exact : float
        :math:`(\rho_{\max}(g)-\rho_{\max}(0))/g` of the exact transfer at ``g = step``.
    averaged_peak, exact_peak : float
        The passive peak gains of the two routes.
    """

    direction: FeedbackFlapping
    averaged: float
    exact: float
    averaged_peak: float
    exact_peak: float


def small_gain(parts: TransferParts, direction: FeedbackFlapping, *, step: float = 1e-4) -> SmallGain:
    r"""The slope of :math:`\rho_{\max}` with a gain at zero gain: averaged (SymPy) and exact routes."""
    from ..symbolic import numeric
    if not isinstance(parts, TransferParts):
        raise ValueError(f"parts must come from transfer_parts(); got {type(parts).__name__}")
    direction = _check_law(direction)
    step = in_range("step", step, 1e-8, 1e-2)
    m = parts.means
    k, c, D = m["k"], m["c"], m["delay"]
    if 2 * k <= c * c:
        raise ValueError(f"the averaged transfer has no peak (2 k = {2 * k:.3g} <= c^2 = {c * c:.3g})")
    w = float(numeric("chain_peak_frequency")(k, c))
    sj = 1j * w
    H = complex(numeric("chain_H")(sj, k, c, D))
    amp, ph = direction.linear_gains(np.array([w]))
    b0 = m["beta0"] * amp[0] + m["alpha0"] * ph[0]
    b1 = m["beta1"] * amp[0] + m["alpha1"] * ph[0]
    lam1 = complex(numeric("feedback_dlambda_db0")(sj, k, c, D)) * b0 + complex(numeric("feedback_dlambda_db1")(sj, k, c, D)) * b1
    averaged = float(np.real(np.conj(H) * lam1) / abs(H))
    scaled = FeedbackFlapping(k_p=step * direction.k_p, k_d=step * direction.k_d, k_phi=step * direction.k_phi,
                              tau_s=direction.tau_s, u_max=direction.u_max)
    r0 = float(np.max(parts.rho(FeedbackFlapping())))
    exact = (float(np.max(parts.rho(scaled))) - r0) / step
    return SmallGain(direction=direction, averaged=averaged, exact=exact, averaged_peak=abs(H), exact_peak=r0)


# --------------------------------------------------------------------------------------------
# a surge down chains of several lengths, passive and controlled, against the linear theory
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SurgeChains:
    r"""The leader's surge down chains of increasing length, passive and under one law (immutable).

    Attributes
    ----------
    law : FeedbackFlapping
    epsilon, t_end : float
    sizes : tuple of int
        Flyers of each chain, leader included, increasing.
    passive, controlled : tuple of FeedbackRun
        One run per size; the controlled runs' deviations are taken from undisturbed twins.
    passive_rho_max : float
        The passive transfer's largest growth per flyer :math:`\rho_{\max}`.
    anchor : int
        Flyer at which the linear predictions meet the runs.
    reach : int
        Last flyer of the longest controlled chain whose peak exceeds ``reach_fraction`` of flyer 2's:
        the flyers the wave reached within the run.
    fit_from : int
        First flyer of the power-law fit of the controlled peaks (it ends at ``reach``).
    slope : float
        Exponent of that fit, :math:`\text{peak}\propto n^{\text{slope}}` (NaN over fewer than three flyers).
    linear_passive, linear_controlled : ndarray, shape (sizes[-1] - 1,)
        Per unit :math:`\epsilon`, for flyers 2..N of the longest chain: :math:`\rho_{\max}^{\,n-n_0}\sqrt{n_0/n}`
        through the passive peak at the anchor :math:`n_0` (NaN where a gap would have closed, and beyond
        ``reach``), and the diffusive :math:`\sqrt{n_0/n}` through the controlled peak (NaN beyond ``reach``).
    causal_difference : float
        Largest difference between the deviations of a shorter chain and the first flyers of the next
        longer one, over both laws (a chain is causal: zero up to round-off).
    """

    law: FeedbackFlapping
    epsilon: float
    t_end: float
    sizes: tuple
    passive: tuple
    controlled: tuple
    passive_rho_max: float
    anchor: int
    reach: int
    fit_from: int
    slope: float
    linear_passive: np.ndarray
    linear_controlled: np.ndarray
    causal_difference: float

    @property
    def breaks(self) -> list:
        """Flyers kept by each passive chain (leader included)."""
        return [r.n_intact for r in self.passive]

    @property
    def controlled_cost(self) -> float:
        r"""Mean cost :math:`V_n^2/\overline{V_1^2}` of the followers of the longest controlled chain over the
        last period (NaN if none is intact)."""
        cost = self.controlled[-1].cost
        return float(np.nanmean(cost)) if np.any(np.isfinite(cost)) else math.nan

    @property
    def controlled_whole(self) -> bool:
        """Every controlled chain kept all its flyers."""
        return all(r.n_intact == N for r, N in zip(self.controlled, self.sizes))

    @property
    def passive_peak(self) -> np.ndarray:
        r"""Peak deviation per unit :math:`\epsilon` of flyers 2..N of the longest passive chain."""
        return self.passive[-1].peak / self.epsilon

    @property
    def controlled_peak(self) -> np.ndarray:
        r"""Peak deviation per unit :math:`\epsilon` of flyers 2..N of the longest controlled chain."""
        return self.controlled[-1].peak / self.epsilon


def surge_chains(lattice, parts: TransferParts, law: FeedbackFlapping, epsilon, sizes, t_end, *, anchor: int = 4,
                 reach_fraction: float = 0.05, fit_from: int = 10) -> SurgeChains:
    r"""Chains of every length in ``sizes`` after the leader's surge ``epsilon``, passive and under ``law``.

    Both laws run every size together (:func:`feedback_runs`, ``disturbance="leader"``); the
    controlled deviations are taken from undisturbed twins, the passive ones from the lattice.
    The linear predictions drawn against the runs come from the passive transfer ``parts``
    (:math:`\rho_{\max}` per flyer, with the :math:`n^{-1/2}` spreading of a wave packet) and from
    the diffusive :math:`n^{-1/2}` of a transfer :math:`\rho\approx1-a\omega^2`.

    Parameters
    ----------
    lattice : Lattice
        A passive lattice of at least ``sizes[-1]`` flyers.
    parts : TransferParts
        The transfer's pieces about a deep orbit of ``lattice`` (:func:`transfer_parts`).
    law : FeedbackFlapping
    epsilon : float
        The leader's surge, in (0, 0.1].
    sizes : sequence of int
        Increasing chain lengths, leader included, each in [3, lattice.n_flyers].
    t_end : float
        Periods, > 0.
    anchor : int
        Flyer where the predictions meet the runs, in [2, sizes[-1]].
    reach_fraction : float
        A flyer counts as reached while its controlled peak exceeds this fraction of flyer 2's, in (0, 1).
    fit_from : int
        First flyer of the power-law fit (lowered to ``reach - 1`` when the wave reached fewer), >= 2.
    """
    if not isinstance(lattice, pv.Lattice) or lattice.kind != "passive":
        raise ValueError(f"lattice must be a passive Lattice; got {type(lattice).__name__}")
    if not isinstance(parts, TransferParts):
        raise ValueError(f"parts must come from transfer_parts(); got {type(parts).__name__}")
    law = _check_law(law)
    epsilon = in_range("epsilon", epsilon, 1e-12, 0.1)
    Ns = grid("sizes", sizes, 3, lattice.n_flyers, increasing=True)
    if not np.all(Ns == np.round(Ns)):
        raise ValueError(f"sizes must be whole numbers of flyers; got {sizes!r}")
    Ns = tuple(int(v) for v in Ns)
    anchor = positive_int("anchor", anchor, minimum=2, maximum=Ns[-1])
    reach_fraction = in_range("reach_fraction", reach_fraction, 1e-9, 1 - 1e-9)
    fit_from = positive_int("fit_from", fit_from, minimum=2)
    cases = [(lattice, epsilon, N) for N in Ns]
    passive = feedback_runs(cases, FeedbackFlapping(), t_end, relative=False)
    controlled = feedback_runs(cases, law, t_end)
    pk, pp = controlled[-1].peak / epsilon, passive[-1].peak / epsilon
    n = np.arange(2, Ns[-1] + 1)
    above = np.flatnonzero(pk > reach_fraction * pk[0])
    reach = int(above.max()) + 2 if above.size else 2
    rho0 = float(np.max(parts.rho(FeedbackFlapping())))
    lin_p = pp[anchor - 2] * rho0 ** (n - anchor) * np.sqrt(anchor / n)
    lin_p[(lin_p > float(lattice.mean_gap[-1]) / epsilon) | (n > reach)] = np.nan    # a closed gap; no wave yet
    lin_c = np.where(n <= reach, pk[anchor - 2] * np.sqrt(anchor / n), np.nan)
    lo = min(fit_from, reach - 1)
    fit = slice(lo - 2, reach - 1)
    ok = reach - lo >= 3 and bool(np.all(np.isfinite(pk[fit]) & (pk[fit] > 0)))
    slope = float(np.polyfit(np.log(n[fit]), np.log(pk[fit]), 1)[0]) if ok else math.nan
    causal = max((float(np.nanmax(np.abs(r.chain.deviation - R.chain.deviation[:r.chain.deviation.shape[0]])))
                  for rs in (passive, controlled) for r, R in zip(rs[:-1], rs[1:])), default=0.0)
    for A in (lin_p, lin_c):
        A.setflags(write=False)
    return SurgeChains(law=law, epsilon=float(epsilon), t_end=float(t_end), sizes=Ns, passive=tuple(passive),
                       controlled=tuple(controlled), passive_rho_max=rho0, anchor=anchor, reach=reach, fit_from=lo,
                       slope=slope, linear_passive=lin_p, linear_controlled=lin_c, causal_difference=causal)


# --------------------------------------------------------------------------------------------
# the size of noisy chains
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CohesiveSize:
    r"""The largest cohesive size of disturbed, noisy chains over sensing delay and rate gain (immutable).

    Attributes
    ----------
    k_d, tau_s : ndarray, shape (n_d,), (n_tau,)
        Rate gains and sensing delays of the grid (``k_p`` fixed).
    k_p, noise, epsilon, t_end : float
    n_flyers, n_members : int
    n_intact : ndarray of int, shape (n_tau, n_d, n_members)
        Flyers (leader included) of the longest prefix still in formation at ``t_end`` (no collision,
        no gap beyond its limits; :class:`~flapping_formations.beyond.passive.ChainRun`'s ``n_intact``).
    mean, low, high : ndarray, shape (n_tau, n_d)
        Mean of ``n_intact`` over the members and its Student-t interval
        (:func:`~flapping_formations.numerics.stats.mean_interval`; a zero spread gives a zero-width interval).
    confidence : float
    cost : ndarray, shape (n_tau, n_d)
        Mean :math:`V_n^2/\overline{V_1^2}` over the followers of the members kept whole (last period;
        NaN when none is whole).
    """

    k_d: np.ndarray
    tau_s: np.ndarray
    k_p: float
    noise: float
    epsilon: float
    t_end: float
    n_flyers: int
    n_members: int
    n_intact: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    confidence: float
    cost: np.ndarray

    def law(self, a: int, b: int) -> FeedbackFlapping:
        r"""The law of grid cell (:math:`\tau_s` index ``a``, :math:`k_d` index ``b``)."""
        return FeedbackFlapping(k_p=self.k_p, k_d=float(self.k_d[b]), tau_s=float(self.tau_s[a]))


def cohesive_size(lattice, k_d, tau_s, *, n_members: int, t_end, noise, epsilon, n_flyers=None, k_p: float = 0.0,
                  seed: int = 0, confidence: float = 0.95) -> CohesiveSize:
    r"""How many flyers a disturbed chain with a noisy gap sensor keeps, over rate gains and sensing delays.

    Every cell :math:`(\tau_s, k_d)` runs ``n_members`` chains of ``n_flyers`` flyers together (one
    vectorised engine run of :func:`feedback_runs`): each starts on its passive lattice, the leader
    surges ahead by ``epsilon`` over one period (the first gap widens), the controllers switch on over
    one period and read the gap with independent normal noise of standard deviation ``noise``.  The
    noise of every cell is drawn from ``numpy.random.default_rng(seed)`` (the same draws in every cell:
    common random numbers).  The measured size is each member's longest intact prefix at ``t_end``.

    Parameters
    ----------
    lattice : Lattice
        A passive lattice of at least ``n_flyers`` flyers.
    k_d, tau_s : sequence of float
        Increasing rate gains in [-100, 100] and sensing delays in [0, 2] periods (each a multiple of the step).
    n_members : int
        Chains per cell, in [2, 10000] (an interval needs a spread).
    t_end, noise, epsilon, n_flyers
        As in :func:`feedback_runs` (``epsilon`` the leader's surge).
    k_p : float
        The proportional gain of every cell.
    seed : int
    confidence : float
        Of the interval of the mean, in (0, 1).
    """
    from ..numerics.stats import mean_interval
    if not isinstance(lattice, pv.Lattice) or lattice.kind != "passive":
        raise ValueError(f"lattice must be a passive Lattice; got {type(lattice).__name__}")
    kd = grid("k_d", k_d, -100.0, 100.0, increasing=True)
    ts = grid("tau_s", tau_s, 0.0, 2.0, increasing=True)
    K = positive_int("n_members", n_members, minimum=2, maximum=10000)
    noise = in_range("noise", noise, 0.0, 1.0)
    epsilon = in_range("epsilon", epsilon, -0.1, 0.1)
    confidence = in_range("confidence", confidence, 1e-6, 1 - 1e-6)
    N = lattice.n_flyers if n_flyers is None else positive_int("n_flyers", n_flyers, minimum=2,
                                                                maximum=lattice.n_flyers)
    laws = [[FeedbackFlapping(k_p=k_p, k_d=float(d), tau_s=float(t)) for d in kd] for t in ts]
    n_int = np.zeros((ts.size, kd.size, K), int)
    cost = np.full((ts.size, kd.size), np.nan)
    done = {}
    for a in range(ts.size):
        for b in range(kd.size):
            law = laws[a][b]
            key = "passive" if law.passive else law        # no gain: no sensor, the delay plays no part
            if key not in done:
                runs = feedback_runs([(lattice, epsilon)] * K, law, t_end, n_flyers=N, noise=noise, seed=seed,
                                     relative=False)
                whole = [r.cost for r in runs if r.n_intact == N]
                done[key] = ([r.n_intact for r in runs], float(np.mean(whole)) if whole else np.nan)
            n_int[a, b], cost[a, b] = done[key]
    mi = mean_interval(n_int.astype(float), axis=-1, confidence=confidence)
    for A in (n_int, cost, kd, ts):
        A.setflags(write=False)
    return CohesiveSize(k_d=kd, tau_s=ts, k_p=float(k_p), noise=noise, epsilon=float(epsilon), t_end=float(t_end),
                        n_flyers=N, n_members=K, n_intact=n_int, mean=mi.mean, low=mi.low, high=mi.high,
                        confidence=confidence, cost=cost)


@dataclass(frozen=True)
class CohesiveVerdict:
    r"""The cells of a :class:`CohesiveSize` grid judged by the linear transfer (immutable).

    Attributes
    ----------
    sizes : CohesiveSize
    rho_max : ndarray, shape (n_tau, n_d)
        The linear transfer's largest growth per flyer under each cell's law.
    cells : tuple of (int, int)
        Every cell (:math:`\tau_s` index, :math:`k_d` index), delay by delay.
    whole : ndarray of bool, shape (n_tau, n_d)
        Every member of the cell kept all its flyers.
    rank : float
        Spearman rank correlation of :math:`\rho_{\max}` and the mean size over the string-unstable cells
        (NaN over fewer than three).
    """

    sizes: CohesiveSize
    rho_max: np.ndarray
    cells: tuple
    whole: np.ndarray
    rank: float

    @property
    def stable(self) -> list:
        r"""The string-stable cells, :math:`\rho_{\max}<1`."""
        return [c for c in self.cells if self.rho_max[c] < 1.0]

    @property
    def unstable(self) -> list:
        r"""The string-unstable cells, :math:`\rho_{\max}\ge1`."""
        return [c for c in self.cells if self.rho_max[c] >= 1.0]

    @property
    def whole_cells(self) -> list:
        """The cells in which every member kept all its flyers."""
        return [c for c in self.cells if self.whole[c]]

    @property
    def mild(self) -> list:
        """String-unstable cells that nevertheless kept every member whole."""
        return [c for c in self.unstable if self.whole[c]]

    @property
    def stable_keep_whole(self) -> bool:
        """There is a string-stable cell, and every one of them kept every member whole."""
        return bool(self.stable) and all(self.whole[c] for c in self.stable)

    @property
    def worst(self) -> tuple:
        """The cell with the smallest mean size (of equal ones, the largest rate gain)."""
        cs = self.sizes
        return min(self.cells, key=lambda c: (cs.mean[c], -cs.k_d[c[1]]))

    @property
    def widest(self) -> tuple:
        """The cell with the widest interval of the mean size."""
        cs = self.sizes
        return max(self.cells, key=lambda c: cs.high[c] - cs.low[c])


def cohesive_verdict(sizes: CohesiveSize, parts: TransferParts) -> CohesiveVerdict:
    r"""Each cell of ``sizes`` with the linear transfer's :math:`\rho_{\max}` under its law (from ``parts``),
    which cells kept every flyer, and how the size ranks against :math:`\rho_{\max}` where the chain is
    string unstable."""
    from scipy.stats import spearmanr
    if not isinstance(sizes, CohesiveSize):
        raise ValueError(f"sizes must come from cohesive_size(); got {type(sizes).__name__}")
    if not isinstance(parts, TransferParts):
        raise ValueError(f"parts must come from transfer_parts(); got {type(parts).__name__}")
    cells = tuple((a, b) for a in range(sizes.tau_s.size) for b in range(sizes.k_d.size))
    rho = np.full(sizes.mean.shape, np.nan)
    for a, b in cells:
        rho[a, b] = feedback_transfer(parts, sizes.law(a, b)).rho_max
    whole = np.all(sizes.n_intact == sizes.n_flyers, axis=-1)
    unstable = [c for c in cells if rho[c] >= 1.0]
    rank = math.nan
    x, y = [rho[c] for c in unstable], [sizes.mean[c] for c in unstable]
    if len(unstable) > 2 and np.ptp(x) > 0 and np.ptp(y) > 0:            # a constant has no rank correlation
        rank = float(spearmanr(x, y).statistic)
    for A in (rho, whole):
        A.setflags(write=False)
    return CohesiveVerdict(sizes=sizes, rho_max=rho, cells=cells, whole=whole, rank=rank)
