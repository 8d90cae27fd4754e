r"""Beyond the paper: the solo flyer and the pair under a general drag law :math:`D\sim U^\beta`.

The equations are the model's (:class:`~flapping_formations.model.equations.Model` with ``beta``); the
asymptotic forms are the lambdified derivations of :mod:`flapping_formations.symbolic.drag`
(nothing typed by hand).  This module adds what the comparison needs:

- NumPy versions of the :math:`\beta`-dependent asymptotics (broadcasting);
- :func:`error_orders`: errors of each approximation against the periodic orbit and their
  fitted orders in :math:`\gamma`;
- :func:`riccati_mean_speed`: the mean speed for :math:`\beta=2` by an independent route, the
  growing Floquet multiplier of :math:`\ddot y=\gamma^2T(V_1)y` (Riccati substitution
  :math:`U=\dot y/(\gamma y)`, derived in ``flapping_formations.symbolic.drag.riccati``), and
  :func:`quadratic_check`, the periodic orbit's mean speed against it and against :math:`1+C`;
- :func:`pair_multiplier_modulus`: the closed form
  :math:`|\mu|=\exp(-\tfrac{\gamma}{2}\langle D'(U_1)\rangle)=\exp(-\tfrac{\beta\gamma}{2}\langle U_1^{\beta-1}\rangle)`
  of a complex pair of Floquet multipliers of the pair (Liouville);
- :func:`criterion_check`, :func:`pair_check` and :func:`map_differences`: the small-:math:`\gamma`
  criteria against exact Floquet boundaries, Floquet verdicts against nonlinear runs, and
  stability maps of several laws against one another;
- :func:`unit_amplitude_branches`: the gaps :math:`d^*(\chi)` of unit limit amplitude.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics.validate import in_range, positive_int, real_array, times
from ..model.laws import check_chi, check_gaps
from ..model.leader import Leader
from ..analysis.asymptotics import broadcast_numeric
from ..model.equations import BETA_RANGE, GAMMA_RANGE, ExponentialWake
from ..symbolic import numeric
from ..solvers.ode import dop853

__all__ = ["R", "phi", "A0", "B", "C", "C4", "U_first", "U_first_C", "U_second", "U_composite", "U_quasi_steady",
           "t2_first", "ErrorOrders", "PREDICTED_ORDERS", "error_orders", "riccati_mean_speed", "QuadraticCheck",
           "quadratic_check", "pair_multiplier_modulus",
           "APPROXIMATIONS", "unit_amplitude_gaps", "unit_amplitude_branches", "CriterionCheck", "criterion_check",
           "PairCheck", "pair_check", "stability_maps_by_law", "map_differences", "FormationComparison",
           "formation_comparison"]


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


def C4(gamma, beta):
    r"""Fourth-order mean-speed term :math:`C_4(\gamma,\beta)`: :math:`\bar U=1+C+C_4+O(a^6)`."""
    return broadcast_numeric("drag_C4", gamma=_g(gamma), beta=_b(beta))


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
#: Orders in :math:`\gamma` of each approximation's error predicted by counting: first order misses
#: :math:`C\sim\gamma^2`, first order + C misses :math:`B\sim\gamma^3`, second order and the mean
#: speed err at :math:`\gamma^4`.
PREDICTED_ORDERS = {"first order": 2, "first order + C": 3, "second order": 4, "mean speed": 4}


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

    @property
    def exact(self) -> bool:
        """Whether every approximation is exact (every error at round-off, no order fitted)."""
        return all(v is None for v in self.slopes.values())

    @property
    def largest_error(self) -> float:
        r"""The largest error of any approximation at any :math:`\gamma`."""
        return float(max(v.max() for v in self.errors.values()))

    @property
    def predicted(self) -> dict:
        r"""The orders of :data:`PREDICTED_ORDERS` that apply to this :math:`\beta`.

        For :math:`\beta=3` the small-:math:`\gamma` part of :math:`C_4`, proportional to
        :math:`\beta(\beta-1)(\beta-3)`, vanishes: the mean speed's error has no :math:`\gamma^4` term
        and no order is predicted for it.
        """
        return {k: p for k, p in PREDICTED_ORDERS.items() if not (self.beta == 3.0 and k == "mean speed")}

    def as_predicted(self, tol: float = 0.1) -> bool:
        """Whether every fitted order is within ``tol`` of :attr:`predicted` (an exact approximation is not)."""
        tol = in_range("tol", tol, 1e-12, 10.0)
        return all(self.slopes[k] is not None and abs(self.slopes[k] - p) < tol for k, p in self.predicted.items())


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


@dataclass(frozen=True)
class QuadraticCheck:
    r"""The solo flyer with quadratic drag (:math:`\beta=2`): its periodic orbit's mean speed by two routes.

    Attributes
    ----------
    gamma : float
    mean_speed : float
        :math:`\bar U` of the periodic orbit (:func:`~flapping_formations.solve_leader`, ``beta=2``).
    riccati : float
        :math:`\ln\lambda_+/\gamma` of :func:`riccati_mean_speed`.
    R, C, C4 : float
        The first-order amplitude and the second- and fourth-order mean-speed terms at :math:`\beta=2`.
    """

    gamma: float
    mean_speed: float
    riccati: float
    R: float
    C: float
    C4: float

    @property
    def difference(self) -> float:
        r""":math:`|\bar U-\ln\lambda_+/\gamma|`: the two routes against each other."""
        return abs(self.mean_speed - self.riccati)

    @property
    def excess(self) -> float:
        r""":math:`\bar U-(1+C)`, the error of the second-order mean speed."""
        return self.mean_speed - 1 - self.C

    @property
    def in_R4(self) -> float:
        """:attr:`excess` in units of :math:`R^4`."""
        return self.excess / self.R**4


def quadratic_check(gamma: float = 1.0) -> QuadraticCheck:
    r"""The periodic orbit of the solo flyer with :math:`\beta=2` against the Riccati route and :math:`1+C`."""
    from ..analysis.solo import solve_leader
    gamma = in_range("gamma", gamma, 1e-2, 20.0)
    L = solve_leader(gamma, beta=2.0)
    return QuadraticCheck(gamma=gamma, mean_speed=float(L.mean_speed), riccati=riccati_mean_speed(gamma),
                          R=float(R(gamma, 2.0)), C=float(C(gamma, 2.0)), C4=float(C4(gamma, 2.0)))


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


def unit_amplitude_branches(leader, chi_values, signs, d_values, *, n=None):
    r"""The gaps of :func:`unit_amplitude_gaps` for each wake parameter of ``chi_values``.

    Returns ``(d_star, chi)``: two arrays of equal length, every root found at every :math:`\chi`
    (in the order of ``chi_values``, then of the gaps); both empty if there is none.
    """
    from ..model.laws import CHI_RANGE
    chis = np.atleast_1d(real_array("chi_values", chi_values, lo=CHI_RANGE[0], hi=CHI_RANGE[1]))
    if chis.ndim != 1 or chis.size == 0:
        raise ValueError(f"chi_values must be a non-empty 1-d array of wake parameters; got {chi_values!r}")
    pts = [(c, r) for c in chis for r in unit_amplitude_gaps(leader, c, signs, d_values, n=n)]
    if not pts:
        return np.array([]), np.array([])
    cc, rr = np.array(pts).T
    return rr, cc


@dataclass(frozen=True)
class CriterionCheck:
    r"""Exact Floquet stability boundaries of the pair against the small-:math:`\gamma` criteria.

    Attributes
    ----------
    chi : float
    d0 : float
        Root of the leading criterion :math:`S(+1,d,\chi)=0` near the exchange of stability.
    rows : tuple of (:math:`\gamma`, sign, boundary, d0, d1)
        For each leader and sign: the gap where the largest multiplier crosses 1, the leading
        prediction ``d0`` and the root ``d1`` of the first-order criterion :math:`q_0+\gamma q_1=0`.
    """

    chi: float
    d0: float
    rows: tuple

    @property
    def errors_leading(self) -> np.ndarray:
        """:math:`|d_{\rm Floquet}-d_0|` of every row."""
        return np.array([abs(dn - d0) for _, _, dn, d0, _ in self.rows])

    @property
    def errors_first(self) -> np.ndarray:
        """:math:`|d_{\rm Floquet}-d_1|` of every row."""
        return np.array([abs(dn - d1) for _, _, dn, _, d1 in self.rows])


def _crossing(d, f):
    """The first gap where ``f`` (sampled on ``d``) changes sign, interpolated linearly."""
    i = np.flatnonzero(np.sign(f[:-1]) != np.sign(f[1:]))
    if not i.size:
        raise ValueError(f"no stability boundary on the gaps [{d[0]:g}, {d[-1]:g}]")
    j = int(i[0])
    return j, d[j] - f[j] * (d[j + 1] - d[j]) / (f[j + 1] - f[j])


def criterion_check(gammas, chi, *, n_grid: int = 161, n_steps: int = 800) -> CriterionCheck:
    r"""Where each sign of the pair's follower loses stability near :math:`d\approx0.475`, for the paper's law.

    For each leader :math:`\gamma` of ``gammas`` (:math:`\beta=3/2`), the largest Floquet multiplier of
    each sign is found on ``n_grid`` gaps in :math:`[d_0-0.01, d_0+0.002]` (``floquet_map`` with
    ``n_steps`` RK4 steps), its crossing of 1 refined on 21 gaps of the bracketing cell and interpolated
    linearly; :math:`d_0` is the root of the leading criterion :math:`S=0` and :math:`d_1` that of the
    first-order criterion :math:`q_0+\gamma q_1=0`, both from the lambdified derivations of
    :mod:`flapping_formations.symbolic.drag`.  The criterion is derived for :math:`\chi` near 1, where
    :math:`S(+1,\cdot,\chi)` changes sign in :math:`(0.3, 0.49)`.
    """
    from scipy.optimize import brentq

    from ..analysis import floquet
    from ..analysis.solo import solve_leader
    gs = np.atleast_1d(real_array("gammas", gammas, lo=1e-3, hi=1.0))
    if gs.ndim != 1 or gs.size == 0:
        raise ValueError(f"gammas must be a non-empty 1-d array in [0.001, 1]; got {gammas!r}")
    chi = check_chi("chi", chi)
    n_grid = positive_int("n_grid", n_grid, minimum=3, maximum=5000)
    n_steps = positive_int("n_steps", n_steps, minimum=8, maximum=10**6)
    Sf, S1 = numeric("drag_S"), numeric("drag_S_first")
    if np.sign(Sf(1, 0.3, chi)) == np.sign(Sf(1, 0.49, chi)):
        raise ValueError(f"chi = {chi:g}: the criterion S changes no sign on (0.3, 0.49); use chi near 1")
    d0 = brentq(lambda dd: Sf(1, dd, chi), 0.3, 0.49)
    wake = ExponentialWake(chi)           # the paper's kernel e^{-d/chi}, from the model layer
    rows = []
    for g in gs:
        L = solve_leader(float(g))
        grid = np.linspace(d0 - 0.01, d0 + 0.002, n_grid)
        mx = floquet.floquet_map(L, grid, [chi], n_steps=n_steps).max_abs[:, :, 0]
        for k, sg in enumerate((1, -1)):
            i, _ = _crossing(grid, mx[k] - 1)
            fine = np.linspace(grid[i], grid[i + 1], 21)             # second stage, then linear interpolation
            _, dn = _crossing(fine, floquet.floquet_map(L, fine, [chi], signs=(sg,), n_steps=n_steps).max_abs[0, :, 0] - 1)
            d1 = brentq(lambda dd: Sf(sg, dd, chi) * 2 * wake(dd) / chi + g * S1(sg, dd, chi), d0 - 0.02, d0 + 0.02)
            rows.append((float(g), sg, float(dn), float(d0), float(d1)))
    return CriterionCheck(chi=chi, d0=float(d0), rows=tuple(rows))


@dataclass(frozen=True)
class PairCheck:
    r"""Floquet multipliers of the pair at a few gaps and both signs, with nonlinear runs started off them.

    Attributes
    ----------
    leader : Leader
    closed : float
        :func:`pair_multiplier_modulus` of the leader.
    stability : dict
        ``(d, sign) -> FloquetResult`` of :func:`~flapping_formations.two_flyer_stability`.
    nonlinear : dict
        ``(d, sign) -> list of str``: the trend (or outcome) of the runs started at :math:`d+\epsilon` and
        :math:`d-\epsilon`; empty lists when no runs were made.
    """

    leader: Leader
    closed: float
    stability: dict
    nonlinear: dict

    @property
    def agree(self) -> dict:
        """``(d, sign) -> bool``: every nonlinear run returns exactly when the Floquet verdict is stable."""
        return {k: all((n == "returns") == self.stability[k].stable for n in v) for k, v in self.nonlinear.items()}

    @property
    def stable_signs(self) -> dict:
        """``d -> tuple`` of the signs whose Floquet verdict is stable at that gap."""
        out = {}
        for (dd, sg), r in self.stability.items():
            out.setdefault(dd, ())
            if r.stable:
                out[dd] += (sg,)
        return out

    @property
    def pair_deviation(self) -> list:
        r""":math:`||\mu|-|\mu|_{\rm closed}|` of each complex pair of multipliers."""
        return [abs(abs(r.multipliers[0]) - self.closed) for r in self.stability.values()
                if abs(r.multipliers[0].imag) > 1e-12]


def pair_check(leader, gaps, chi, *, epsilon: float = 1e-4, t_end=None, n_out: int = 20) -> PairCheck:
    r"""Floquet multipliers of the pair (both signs, each gap of ``gaps``) and, with ``t_end``, nonlinear runs.

    The runs (:func:`~flapping_formations.analysis.perturbed.perturbed_follower`, all in one stacked
    system) start the follower at :math:`d\pm\epsilon` and integrate ``t_end`` periods.
    """
    from ..analysis import perturbed
    from ..analysis.floquet import two_flyer_stability
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    d = check_gaps("gaps", gaps)
    chi = check_chi("chi", chi)
    epsilon = in_range("epsilon", epsilon, 1e-12, 0.1)
    n_out = positive_int("n_out", n_out, minimum=2, maximum=10**5)
    ds = [float(x) for x in np.atleast_1d(d)]
    stability = {(dd, sg): two_flyer_stability(leader, dd, chi, sg) for dd in ds for sg in (1, -1)}
    nonlinear = {k: [] for k in stability}
    if t_end is not None:
        D = np.repeat(ds, 4)
        SG = np.tile([1, 1, -1, -1], len(ds))
        EP = np.tile([epsilon, -epsilon], 2 * len(ds))
        runs = perturbed.perturbed_follower(leader, D, chi, SG, EP, t_end, n_out=n_out)
        for i in range(D.size):
            nonlinear[float(D[i]), int(SG[i])].append(runs.trend[i] or runs.outcome[i].value)
    return PairCheck(leader=leader, closed=pair_multiplier_modulus(leader), stability=stability, nonlinear=nonlinear)


def stability_maps_by_law(gammas, betas, d_values, chi_values) -> dict:
    r"""The pair's Floquet and Goldilocks maps on one :math:`(d,\chi)` grid for each leader and drag law.

    Returns ``(gamma, beta) -> (FloquetMap, GoldilocksMap)`` (:func:`~flapping_formations.floquet_map`,
    :func:`~flapping_formations.goldilocks_map`), each leader solved with its own :math:`\beta`, in the
    order of ``gammas`` then ``betas``.
    """
    from ..analysis import floquet, strategies
    from ..analysis.solo import solve_leader
    gs = np.atleast_1d(real_array("gammas", gammas, lo=GAMMA_RANGE[0], hi=GAMMA_RANGE[1]))
    bs = np.atleast_1d(real_array("betas", betas, lo=BETA_RANGE[0], hi=BETA_RANGE[1]))
    if gs.ndim != 1 or bs.ndim != 1 or not gs.size or not bs.size:
        raise ValueError(f"gammas and betas must be non-empty 1-d arrays; got {gammas!r} and {betas!r}")
    maps = {}
    for g in gs.tolist():
        for b in bs.tolist():
            L = solve_leader(g, beta=b)
            fm = floquet.floquet_map(L, d_values, chi_values)
            maps[g, b] = (fm, strategies.goldilocks_map(L, d_values, chi_values, floquet=fm))
    return maps


def map_differences(maps: dict, reference: float = 1.5):
    r"""How far the stability maps of each drag law differ from those of ``reference``.

    ``maps`` maps ``(gamma, beta)`` to ``(FloquetMap, GoldilocksMap)`` on a common grid (:func:`stability_maps_by_law`) (each leader
    with its own :math:`\beta`, the ``reference`` among them for every :math:`\gamma`).  Returns
    ``(diff, neither)``: ``diff[gamma, beta]`` is the fraction of grid points whose stable sign differs
    and the pair of fractions where the in-phase and the out-of-phase Goldilocks zones differ
    (``reference`` excluded); ``neither[gamma, beta]`` the fraction with neither sign stable.
    """
    from ..analysis.floquet import below_one

    def stable_signs(fm):
        return below_one(fm.of(1)).astype(int) + 2 * below_one(fm.of(-1)).astype(int)

    if not isinstance(maps, dict) or not maps:
        raise ValueError(f"maps must be a non-empty dict (gamma, beta) -> (FloquetMap, GoldilocksMap); got {maps!r}")
    missing = sorted({g for g, _ in maps if (g, reference) not in maps})
    if missing:
        raise ValueError(f"maps must hold the reference beta = {reference:g} for every gamma; missing at {missing}")
    diff, neither = {}, {}
    for (g, b), (fm, gm) in maps.items():
        ref_fm, ref_gm = maps[g, reference]
        neither[g, b] = float(np.mean(stable_signs(fm) == 0))
        if b != reference:
            diff[g, b] = (float(np.mean(stable_signs(fm) != stable_signs(ref_fm))),
                          [float(np.mean(gm[s] != ref_gm[s])) for s in ("in-phase", "out-of-phase")])
    return diff, neither


@dataclass(frozen=True)
class FormationComparison:
    r"""Limit flapping of separation-preserving chains for several drag laws.

    Attributes
    ----------
    d : ndarray
        Gaps of the amplitude curves.
    amplitude : dict
        ``(beta, signs) -> ndarray``: first-harmonic amplitude :math:`2|\hat V_\infty^1|` on ``d``.
    branches : dict
        ``(beta, signs) -> (d_star, chi)``: :func:`unit_amplitude_branches`.
    roots : dict
        ``beta -> ndarray``: the in-phase unit-amplitude gaps at the comparison's ``chi``.
    reference : float
        The drag exponent the others are compared with.
    """

    d: np.ndarray
    amplitude: dict
    branches: dict
    roots: dict
    reference: float

    @property
    def spread(self) -> float:
        """Largest difference of an amplitude curve from the reference law's."""
        return float(max(np.max(np.abs(a - self.amplitude[self.reference, s])) for (b, s), a in self.amplitude.items()))

    @property
    def same_branches(self) -> bool:
        """Whether every law has as many in-phase unit-amplitude gaps as the reference."""
        return all(r.size == self.roots[self.reference].size for r in self.roots.values())

    @property
    def shift(self) -> float:
        """Largest shift of an in-phase unit-amplitude gap from the reference law's (laws with as many gaps)."""
        ref = self.roots[self.reference]
        return float(max(np.max(np.abs(r - ref)) for r in self.roots.values() if r.size == ref.size))


def formation_comparison(leaders: dict, chi, d_values, chi_values, d_fine, *, reference: float = 1.5
                         ) -> FormationComparison:
    r"""Limit amplitudes and unit-amplitude gaps of in-phase and out-of-phase chains, per drag law.

    ``leaders`` maps :math:`\beta` to the leader solved with it (``reference`` among them); the amplitudes
    are on the gaps ``d_values`` at ``chi`` (:func:`~flapping_formations.limit_fourier_sweep`), the branches
    over ``chi_values`` and the roots at ``chi`` are searched on the gaps ``d_fine``.
    """
    from ..analysis.separation import limit_fourier_sweep
    if not isinstance(leaders, dict) or reference not in leaders:
        raise ValueError(f"leaders must be a dict beta -> Leader holding the reference beta = {reference:g}; "
                         f"got {leaders!r}")
    chi = check_chi("chi", chi)
    d = check_gaps("d_values", d_values)
    from ..model.laws import CHI_RANGE
    real_array("chi_values", chi_values, lo=CHI_RANGE[0], hi=CHI_RANGE[1])
    if np.sort(check_gaps("d_fine", d_fine)).size < 2:
        raise ValueError(f"d_fine must hold at least two gaps; got {d_fine!r}")
    signs = ("in-phase", "out-of-phase")
    amplitude = {(b, s): limit_fourier_sweep(L, d, chi, s, k_max=1).amplitude for b, L in leaders.items() for s in signs}
    branches = {(b, s): unit_amplitude_branches(L, chi_values, s, d_fine) for b, L in leaders.items() for s in signs}
    roots = {b: unit_amplitude_gaps(L, chi, "in-phase", d_fine) for b, L in leaders.items()}
    return FormationComparison(d=d, amplitude=amplitude, branches=branches, roots=roots, reference=float(reference))
