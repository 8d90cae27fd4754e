r"""Beyond the paper: the solo flyer and the pair under a general drag law :math:`D\sim U^\beta`.

The equations are the model's (:class:`~flapping_formations.model.equations.Model` with ``beta``); the
asymptotic forms are the lambdified derivations of :mod:`flapping_formations.symbolic.drag`
(nothing typed by hand).  This module adds what the comparison needs:

- NumPy versions of the :math:`\beta`-dependent asymptotics (broadcasting);
- :func:`error_orders`: errors of each approximation against the periodic orbit and their
  fitted orders in :math:`\gamma`;
- :func:`riccati_mean_speed`: the mean speed for :math:`\beta=2` by an independent route, the
  growing Floquet multiplier of :math:`\ddot y=\gamma^2T(V_1)y` (Riccati substitution
  :math:`U=\dot y/(\gamma y)`, derived in ``flapping_formations.symbolic.drag.riccati``);
- :func:`pair_multiplier_modulus`: the closed form
  :math:`|\mu|=\exp(-\tfrac{\gamma}{2}\langle D'(U_1)\rangle)=\exp(-\tfrac{\beta\gamma}{2}\langle U_1^{\beta-1}\rangle)`
  of a complex pair of Floquet multipliers of the pair (Liouville).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics.validate import in_range, positive_int, real_array, times
from ..model.laws import check_chi, check_gaps
from ..model.leader import Leader
from ..analysis.asymptotics import broadcast_numeric
from ..model.equations import BETA_RANGE, GAMMA_RANGE
from ..symbolic import numeric
from ..solvers.ode import dop853

__all__ = ["R", "phi", "A0", "B", "C", "U_first", "U_first_C", "U_second", "U_composite", "U_quasi_steady",
           "t2_first", "ErrorOrders", "error_orders", "riccati_mean_speed", "pair_multiplier_modulus",
           "APPROXIMATIONS", "unit_amplitude_gaps"]


def _g(gamma):
    return real_array("gamma", gamma, lo=GAMMA_RANGE[0], hi=GAMMA_RANGE[1])


def _b(beta):
    return real_array("beta", beta, lo=BETA_RANGE[0], hi=BETA_RANGE[1])


def R(gamma, beta):
    r"""First-order amplitude :math:`R(\gamma,\beta)=\gamma/\sqrt{\beta^2\gamma^2+16\pi^2}`."""
    return broadcast_numeric("drag_R", gamma=_g(gamma), beta=_b(beta))


def phi(gamma, beta):
    r"""First-order phase :math:`\varphi(\gamma,\beta)`."""
    return broadcast_numeric("drag_phi", gamma=_g(gamma), beta=_b(beta))


def A0(gamma, beta):
    r"""Complex amplitude of :math:`e^{4\pi it}` in :math:`U_1`."""
    return broadcast_numeric("drag_A0", gamma=_g(gamma), beta=_b(beta), dtype=complex)


def B(gamma, beta):
    r"""Complex amplitude of :math:`e^{8\pi it}` in :math:`U_1` (zero for :math:`\beta=1`)."""
    return broadcast_numeric("drag_B", gamma=_g(gamma), beta=_b(beta), dtype=complex)


def C(gamma, beta):
    r"""Mean-speed correction :math:`C(\gamma,\beta)=-(\beta-1)R^2/4` (zero for :math:`\beta=1`)."""
    return broadcast_numeric("drag_C", gamma=_g(gamma), beta=_b(beta))


def _t(t, name="t"):
    return times(name, t)


def U_first(t, gamma, beta):
    r""":math:`1+R\cos(4\pi t+\varphi)`."""
    return broadcast_numeric("drag_U_first", t=_t(t), gamma=_g(gamma), beta=_b(beta))


def U_first_C(t, gamma, beta):
    r""":math:`1+C+R\cos(4\pi t+\varphi)`."""
    return broadcast_numeric("drag_U_first_C", t=_t(t), gamma=_g(gamma), beta=_b(beta))


def U_second(t, gamma, beta):
    r"""Second order :math:`1+C+A_0e^{i\omega t}+Be^{2i\omega t}+\text{c.c.}`."""
    return broadcast_numeric("drag_U_second", t=_t(t), gamma=_g(gamma), beta=_b(beta))


def U_composite(t, gamma, beta):
    r"""Composite :math:`(1+\beta R\cos(4\pi t+\varphi))^{1/\beta}` (both limits)."""
    return broadcast_numeric("drag_U_composite", t=_t(t), gamma=_g(gamma), beta=_b(beta))


def U_quasi_steady(t, beta):
    r"""Quasi-steady limit :math:`(1+\cos4\pi t)^{1/\beta}` (:math:`\gamma\to\infty`)."""
    return broadcast_numeric("drag_U_quasi_steady", t=_t(t), beta=_b(beta))


def t2_first(t, d, gamma, beta):
    r""":math:`t_2(t)=X_1^{-1}(X_1(t)-d)` to first order in :math:`R`."""
    return broadcast_numeric("drag_t2_first", t=_t(t), d=real_array("d", d, lo=0.0, hi=1e6), gamma=_g(gamma),
                             beta=_b(beta))


APPROXIMATIONS = {"first order": U_first, "first order + C": U_first_C, "second order": U_second}
_ROUND_OFF = 1e-12


@dataclass(frozen=True)
class ErrorOrders:
    r"""Errors of the small-:math:`\gamma` approximations against the periodic orbit.

    Attributes
    ----------
    beta : float
    gamma : ndarray, shape (n,)
    errors : dict
        ``{'first order', 'first order + C', 'second order', 'mean speed'}`` -> shape (n,):
        :math:`\max_t|U_{\rm approx}-U_1|` and :math:`|\bar U-(1+C)|`.
    slopes : dict
        Fitted exponent p of error :math:`\propto\gamma^p` (least squares in log-log), or None
        where every error is at round-off (:math:`<10^{-12}`): the approximation is then exact.
    """

    beta: float
    gamma: np.ndarray
    errors: dict
    slopes: dict


def error_orders(beta, gammas, *, n_t: int = 801) -> ErrorOrders:
    r"""Fit the order in :math:`\gamma` of each approximation's error, for drag exponent ``beta``."""
    from ..analysis.solo import solve_leader
    beta = in_range("beta", beta, *BETA_RANGE)
    gs = _g(np.atleast_1d(gammas))
    if gs.size < 2:
        raise ValueError(f"gammas needs at least two values to fit an order; got {gammas!r}")
    tt = np.linspace(0.0, 0.5, positive_int("n_t", n_t, minimum=2, maximum=10**6))
    errs = {k: np.empty(gs.size) for k in (*APPROXIMATIONS, "mean speed")}
    for i, g in enumerate(gs):
        L = solve_leader(float(g), beta=beta)
        U = L.U(tt)
        for k, f in APPROXIMATIONS.items():
            errs[k][i] = np.max(np.abs(f(tt, g, beta) - U))
        errs["mean speed"][i] = abs(L.mean_speed - 1 - float(C(g, beta)))
    slopes = {}
    for k, v in errs.items():
        v.setflags(write=False)
        slopes[k] = None if np.all(v < _ROUND_OFF) else float(np.polyfit(np.log(gs), np.log(v), 1)[0])
    gs.setflags(write=False)
    return ErrorOrders(beta=beta, gamma=gs, errors=errs, slopes=slopes)


def riccati_mean_speed(gamma, flapping=None, *, rtol: float = 1e-13) -> float:
    r"""Mean speed of the solo flyer with quadratic drag (:math:`\beta=2`), by the Riccati route.

    :math:`U=\dot y/(\gamma y)` linearises :math:`\dot U=\gamma(T(V_1)-U^2)` to
    :math:`\ddot y=\gamma^2T(V_1(t))y` (thrust law :math:`T` from the model).  Its monodromy over one
    period has real multipliers :math:`\lambda_+\lambda_-=1`; the attracting periodic speed is the
    logarithmic derivative of the growing Floquet solution, so :math:`\bar U=\ln\lambda_+/\gamma`.
    Independent of :func:`~flapping_formations.solve_leader` (no collocation, no drag law evaluated).
    """
    from ..model.flapping import as_flapping
    from ..model.equations import Model
    gamma = in_range("gamma", gamma, 1e-2, 20.0)   # ln(lambda) ~ gamma: keep y(1) representable
    rtol = in_range("rtol", rtol, 1e-14, 1e-6)
    f = as_flapping(flapping)
    thrust = Model(gamma=gamma, beta=2.0).thrust

    def rhs(t, y):
        q = gamma**2 * thrust(f(np.array([t]))[0])
        return [y[1], q * y[0], y[3], q * y[2]]

    sol = dop853(rhs, (0.0, 1.0), [1.0, 0.0, 0.0, 1.0], rtol=rtol, atol=rtol * 1e-3,
                 what=f"Riccati monodromy integration (gamma = {gamma:g})")
    M = sol.y[:, -1].reshape(2, 2).T
    tr = M[0, 0] + M[1, 1]
    lam = tr / 2 + np.sqrt(max(tr * tr / 4 - np.linalg.det(M), 0.0))
    return float(np.log(lam) / gamma)


def pair_multiplier_modulus(leader, *, n_samples: int = 4096) -> float:
    r"""Closed-form modulus of the pair's Floquet multipliers when they form a complex pair.

    .. math:: |\mu|=\sqrt{\det M}=\exp\Big(-\frac{\gamma\beta}{2}\int_0^1U_1^{\beta-1}\,dt\Big),

    from the trace :math:`-\gamma D'(U_1)` of the linearised block (Liouville); it involves only
    :math:`\gamma`, :math:`\beta` and the leader's orbit, not :math:`d`, :math:`\chi` or the sign.
    For :math:`\beta=1` it is :math:`e^{-\gamma/2}`; for :math:`\beta=2` it is :math:`e^{-\gamma\bar U}`.
    """
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    n = positive_int("n_samples", n_samples, minimum=1, maximum=2**24)
    t = (np.arange(n) + 0.5) / n
    model = leader.model
    m_beta = float(np.mean(leader.U(t) ** (model.beta - 1)))
    return float(numeric("drag_mu_abs")(leader.gamma, model.beta, m_beta))


def unit_amplitude_gaps(leader, chi, signs, d_values, *, n=None) -> np.ndarray:
    r"""Gaps where the first-harmonic amplitude :math:`2|\hat V^1|` of :math:`V_\infty` (or of flyer ``n``) equals 1.

    These are the candidate equilibrium spacings :math:`d^*` (neutral interaction thrust, where
    :math:`|J_\infty|=1` or :math:`|Q_\infty|=1` at small :math:`\gamma`).  Sign changes of
    :math:`2|\hat V^1|-1` on the sorted grid ``d_values`` are refined by Brent's method.
    Returns the sorted roots, shape (m,) (empty if the amplitude never crosses 1 on the grid).
    """
    from scipy.optimize import brentq
    from ..analysis.separation import limit_fourier_sweep
    chi = check_chi("chi", chi)
    d = np.sort(check_gaps("d_values", d_values))
    if d.size < 2:
        raise ValueError(f"d_values must hold at least two gaps; got {d_values!r}")

    def excess(dd):
        return limit_fourier_sweep(leader, dd, chi, signs, k_max=1, n=n).amplitude - 1

    f = excess(d)
    roots = [brentq(lambda x: float(excess([x])[0]), d[i], d[i + 1], xtol=1e-12)
             for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)]
    return np.array(roots)
