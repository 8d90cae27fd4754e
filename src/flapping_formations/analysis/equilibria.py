r"""Emergent equilibrium spacings of flyers with prescribed flapping :math:`V_n=\pm\cos2\pi t`.

Averaged theory
---------------
For small :math:`\gamma` (:math:`U_1\approx1`, delay :math:`\Delta\approx d`) the follower's period-mean
interaction thrust is :math:`\gamma(e^{-2\Delta/\chi}\mp2\cos(2\pi\Delta)e^{-\Delta/\chi})` (upper sign: in
phase, the follower flaps with :math:`+\cos2\pi t`; lower: out of phase, :math:`-\cos2\pi t`).  Its zeros

.. math::  \cos(2\pi d^*)=\pm\tfrac12e^{-d^*/\chi}

are the candidate spacings; a zero is restoring (a larger gap brings more thrust) iff the slope
of the mean thrust in :math:`\Delta` is positive there.  Both are derived in
:mod:`flapping_formations.symbolic.stability`.

Exact periodic orbits
---------------------
:func:`emergent_orbit` finds the follower's periodic orbit behind the exact leader (any
:math:`\gamma`) by Newton shooting over one period in the variable :math:`s=X_1^{-1}(X_2)`, with the
variational equations integrated alongside; its Floquet multipliers decide stability and its
mean gap is the true equilibrium spacing, which differs from :math:`d^*` by terms of order R
(the time-dependent thrust neglected by the averaging).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..numerics.validate import duration, grid, in_range, positive, positive_int
from ..model.equations import CHI_RANGE
from ..model.laws import check_chi, check_gap
from .floquet import check_leader, floquet_multipliers
from ..numerics.neutral import below_one
from ..numerics.roots import newton_system
from .perturbed import follower_runs
from ..model.signs import STRATEGIES, parse_sigma
from ..model.leader import Leader
from ..solvers.ode import dop853

__all__ = ["EquilibriumSpacings", "equilibrium_spacings", "EquilibriumBranches", "equilibrium_branches",
           "EmergentOrbit", "emergent_orbit", "Relaxation", "emergent_relaxation"]

def _phase(phase) -> int:
    if not (isinstance(phase, str) and phase in STRATEGIES):
        raise ValueError(f"phase must be 'in-phase' or 'out-of-phase'; got {phase!r}")
    return parse_sigma(phase, "phase")


@dataclass(frozen=True, repr=False)
class EquilibriumSpacings:
    r"""Roots of the averaged equilibrium condition for one :math:`\chi` and phase.

    Attributes
    ----------
    d_star : ndarray, shape (n_roots,)
        Roots in (0, d_max], increasing.
    slope : ndarray, shape (n_roots,)
        :math:`\partial_\Delta` of the mean interaction thrust per unit :math:`\gamma`.
    restoring : ndarray of bool
        ``slope > 0``: the averaged prescribed-flapping dynamics return to :math:`d^*`.
    S_stable : ndarray of bool
        The small-:math:`\gamma` criterion of separation-preserving flapping, :math:`S(\sigma,d^*,\chi)>0`
        (what the paper uses for the branches' line styles).
    """

    chi: float
    phase: str
    d_star: np.ndarray
    slope: np.ndarray
    restoring: np.ndarray
    S_stable: np.ndarray

    def __repr__(self):
        roots = ", ".join(f"{x:.6g}{'' if r else ' (not restoring)'}" for x, r in zip(self.d_star, self.restoring))
        return f"EquilibriumSpacings(chi={self.chi:g}, {self.phase}, d_star=[{roots}])"


def _condition(phase):
    from ..symbolic import numeric
    return numeric("emergent_in" if phase == 1 else "emergent_out")


def equilibrium_spacings(chi, d_max, phase="in-phase", *, n_grid: int = 4000) -> EquilibriumSpacings:
    r"""Emergent equilibrium spacings :math:`d^*` in (0, d_max] with their stability.

    Parameters
    ----------
    chi : float
        Wake persistence, > 0.
    d_max : float
        Largest spacing searched, > 0.
    phase : {'in-phase', 'out-of-phase'}
        Follower flapping :math:`+\cos2\pi t` or :math:`-\cos2\pi t`.
    n_grid : int
        Samples per unit of d used to bracket sign changes (roots closer than 1/n_grid may be missed).

    Returns
    -------
    EquilibriumSpacings
    """
    from ..symbolic import numeric
    chi, d_max = in_range("chi", chi, 1e-2, 1e4), positive("d_max", d_max)
    if d_max / chi > 600:
        raise ValueError(f"d_max / chi must be <= 600 (e^(d/chi) overflows beyond); got d_max = {d_max:g}, "
                         f"chi = {chi:g}: lower d_max (roots beyond a few chi are at cos(2 pi d) = 0 anyway)")
    sg = _phase(phase)
    n_grid = positive_int("n_grid", n_grid, minimum=10)
    if d_max * n_grid > 1e7:
        raise ValueError(f"d_max * n_grid must be <= 1e7 samples (memory); got {d_max:g} * {n_grid}")
    cond = _condition(sg)
    dd = np.linspace(1e-9, d_max, int(n_grid * d_max) + 2)
    c = cond(dd, chi)
    idx = np.flatnonzero(np.sign(c[:-1]) * np.sign(c[1:]) < 0)
    roots = np.array([brentq(cond, dd[i], dd[i + 1], args=(chi,), xtol=1e-15, rtol=1e-15) for i in idx])
    slope_f = numeric("emergent_slope_in" if sg == 1 else "emergent_slope_out")
    slope = slope_f(roots, 1.0, chi) if roots.size else np.zeros(0)
    S = numeric("stability_S")(float(sg), roots, chi) if roots.size else np.zeros(0)
    if not (np.all(np.isfinite(slope)) and np.all(np.isfinite(S))):   # pragma: no cover - guarded above
        raise RuntimeError(f"equilibrium slopes are not finite at chi = {chi:g}, d_max = {d_max:g}")
    out = [np.asarray(a) for a in (roots, slope, slope > 0, S > 0)]
    for a in out:
        a.setflags(write=False)
    return EquilibriumSpacings(chi=chi, phase=phase, d_star=out[0], slope=out[1], restoring=out[2],
                               S_stable=out[3])


@dataclass(frozen=True, repr=False)
class EquilibriumBranches:
    r"""Roots :math:`d^*(\chi)` of :func:`equilibrium_spacings` for many :math:`\chi`, as branches.

    Attributes
    ----------
    chi : ndarray, shape (n_chi,)
    phase : str
    d_star, restoring, S_stable : ndarray, shape (n_chi, n_branches)
        Branch j is the j-th root from below, padded with NaN / False where it has no root below ``d_max``.
    """

    chi: np.ndarray
    phase: str
    d_star: np.ndarray
    restoring: np.ndarray
    S_stable: np.ndarray

    def __repr__(self):
        return f"EquilibriumBranches({self.phase}, {self.chi.size} chi, {self.d_star.shape[1]} branches)"


def equilibrium_branches(chi_values, d_max, phase="in-phase", *, n_grid: int = 2000) -> EquilibriumBranches:
    r"""Roots :math:`d^*(\chi)` for many :math:`\chi`, as branches (see :class:`EquilibriumBranches`)."""
    chi = grid("chi_values", chi_values, *CHI_RANGE)
    res = [equilibrium_spacings(c, d_max, phase, n_grid=n_grid) for c in chi]
    nb = max(r.d_star.size for r in res)
    D = np.full((chi.size, nb), np.nan)
    Rs = np.zeros((chi.size, nb), bool)
    Ss = np.zeros((chi.size, nb), bool)
    for i, r in enumerate(res):
        k = r.d_star.size
        D[i, :k], Rs[i, :k], Ss[i, :k] = r.d_star, r.restoring, r.S_stable
    for a in (chi, D, Rs, Ss):
        a.setflags(write=False)
    return EquilibriumBranches(chi=chi, phase=phase, d_star=D, restoring=Rs, S_stable=Ss)


@dataclass(frozen=True, repr=False)
class EmergentOrbit:
    r"""The follower's periodic orbit with prescribed flapping :math:`\pm V_1(t)` behind the leader.

    Attributes
    ----------
    mean_gap : float
        Period mean of :math:`X_1(t)-X_2(t)` (the equilibrium spacing).
    delay_mean : float
        Period mean of :math:`t-s(t)`, the time since the leader passed (the averaged theory's Delta).
    multipliers : ndarray of complex, shape (2,)
        Floquet multipliers of the orbit (larger modulus first).
    stable : bool
    t, gap : ndarray
        One period of the gap, for plots.
    residual : float
        Closing error of the periodic orbit.
    """

    gamma: float
    chi: float
    phase: str
    mean_gap: float
    delay_mean: float
    multipliers: np.ndarray
    stable: bool
    s0: float
    U0: float
    t: np.ndarray
    gap: np.ndarray
    residual: float

    def __repr__(self):
        return (f"EmergentOrbit(gamma={self.gamma:g}, chi={self.chi:g}, {self.phase}, mean_gap={self.mean_gap:.8g}, "
                f"{'stable' if self.stable else 'unstable'})")


def _orbit_period(leader, chi, sg, s0, U0, dense=False):
    """One period of the follower with its variational matrix (scalar RHS in plain Python floats)."""
    f, model = leader.flapping, leader.model
    U_s = leader.U_scalar
    fs = f.scalar
    lead = model.scalar_acceleration(leader.gamma)          # the leader's dU_1/dt at s
    jac = model.scalar_jacobian(model.gamma_of(2))          # the follower's acceleration and its slopes
    K = model.kernel(chi).scalar_with_derivative

    def rhs(t, y):
        s, u, a, b, c, e = y.tolist()        # state and the variational matrix [[a, c], [b, e]]
        U1s = U_s(s)
        Vs, dVs = fs(s)
        Vt = fs(t)[0]
        k, dk = K(t - s)
        B = model.relative_flapping(sg * Vt, Vs, k)
        dB = -(dVs * k - Vs * dk)            # dB/ds
        acc, acc_B, acc_u = jac(B, u)
        j11 = -u * lead(Vs, U1s) / (U1s * U1s)
        j12 = 1 / U1s
        j21 = acc_B * dB
        return np.array([u / U1s, acc,
                         j11 * a + j12 * b, j21 * a + acc_u * b, j11 * c + j12 * e, j21 * c + acc_u * e])

    return dop853(rhs, (0.0, 1.0), [s0, U0, 1.0, 0.0, 0.0, 1.0], rtol=1e-12, atol=1e-14, dense_output=dense,
                  what="emergent-orbit integration")


def emergent_orbit(leader: Leader, chi, phase="in-phase", d_guess=None, *, tol: float = 1e-11,
                   n_out: int = 200) -> EmergentOrbit:
    r"""Periodic orbit of a follower flapping with :math:`\pm V_1(t)` behind ``leader`` (Newton shooting).

    Parameters
    ----------
    leader : Leader
    chi : float
    phase : {'in-phase', 'out-of-phase'}
    d_guess : float
        Starting gap for Newton's method (e.g. a root from :func:`equilibrium_spacings`), > 0.
    tol : float
        Closing tolerance on :math:`s(1)-s(0)-1` and :math:`U(1)-U(0)`.

    Returns
    -------
    EmergentOrbit
    """
    check_leader(leader)
    chi = check_chi("chi", chi)
    sg = _phase(phase)
    d_guess = check_gap("d_guess", d_guess)
    tol = in_range("tol", tol, 1e-14, 1e-3)
    n_out = positive_int("n_out", n_out, minimum=2)
    last = {}

    def closing(z):          # one period from (s, U) = z: the mismatch of the orbit and its Jacobian
        last["sol"] = sol = _orbit_period(leader, chi, sg, z[0], z[1], dense=True)
        y = sol.y[:, -1]
        last["M"] = M = np.array([[y[2], y[4]], [y[3], y[5]]])
        last["r"] = r = np.array([y[0] - z[0] - 1.0, y[1] - z[1]])
        return r, M - np.eye(2)

    z = newton_system(closing, [float(leader.X_inv(-d_guess)), leader.U0], tol=tol, max_iter=40,
                      what=f"the emergent periodic orbit from d_guess = {d_guess:g}",
                      hint="try a guess closer to a root of the averaged condition")
    sol, M, r = last["sol"], last["M"], last["r"]           # the run of the returned point
    tt = np.linspace(0.0, 1.0, n_out + 1)
    s_t = sol.sol(tt)[0]
    gap = leader.X(tt) - leader.X(s_t)
    mu = floquet_multipliers(M[None])[0]
    w = np.full(tt.size, 1.0 / n_out)
    w[[0, -1]] *= 0.5
    for a in (mu, tt, gap):
        a.setflags(write=False)
    return EmergentOrbit(gamma=leader.gamma, chi=chi, phase=phase, mean_gap=float(w @ gap),
                         delay_mean=float(w @ (tt - s_t)), multipliers=mu,
                         stable=below_one(float(np.max(np.abs(mu)))), s0=float(z[0]), U0=float(z[1]), t=tt, gap=gap,
                         residual=float(np.max(np.abs(r))))


@dataclass(frozen=True, repr=False)
class Relaxation:
    r"""A follower with prescribed flapping released at a gap: the gap ``gap`` at times ``t``
    (NaN after a collision or break-up) and its mean over each whole period, ``period_mean_gap``."""

    t: np.ndarray
    gap: np.ndarray
    period_mean_gap: np.ndarray

    def __repr__(self):
        last = self.period_mean_gap[-1] if self.period_mean_gap.size else float("nan")
        return f"Relaxation(t_end={self.t[-1]:g}, last period-mean gap {last:.6g})"


def emergent_relaxation(leader: Leader, chi, phase, d0, t_end, *, n_out: int = 20) -> Relaxation:
    r"""Two flyers with prescribed flapping (:math:`V_2=\pm V_1`), follower released at gap ``d0``.

    An initial-value problem (same integrator as :func:`flapping_formations.perturbed_follower`),
    the gap sampled ``n_out`` times per unit time; see :class:`Relaxation`.
    """
    check_leader(leader)
    chi = check_chi("chi", chi)
    sg = _phase(phase)
    d0, t_end = check_gap("d0", d0), duration("t_end", t_end)
    n_out = positive_int("n_out", n_out, minimum=2)
    f = leader.flapping
    t_eval = np.linspace(0, t_end, int(round(n_out * t_end)) + 1)
    runs = follower_runs(leader, lambda t, idx: sg * f(t) * np.ones(len(idx)),
                         np.array([leader.X_inv(-d0)]), np.array([leader.U0]), t_end, chi=chi,
                         d_break=np.array([d0 + 5.0]), t_eval=t_eval)
    S = runs.s
    gap = leader.X(t_eval) - leader.X(np.nan_to_num(S[0]))
    gap[np.isnan(S[0])] = np.nan
    n_per = int(np.floor(t_end))
    pm = np.array([np.mean(gap[k * n_out:(k + 1) * n_out]) for k in range(n_per)])
    for a in (t_eval, gap, pm):
        a.setflags(write=False)
    return Relaxation(t=t_eval, gap=gap, period_mean_gap=pm)
