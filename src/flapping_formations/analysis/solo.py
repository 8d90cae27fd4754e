r"""The solo flyer (the formation's leader) in its periodic steady state.

The leader obeys :math:`\dot X_1 = U_1`, :math:`\dot U_1=\gamma_1(T(V_1)-D(U_1))` (the laws of
:class:`~flapping_formations.model.equations.Model`; the paper's :math:`2V_1^2-U_1^{3/2}`) with a
prescribed unit-period flapping :math:`V_1`.  Its periodic orbit is computed by
spectral-element collocation (Chebyshev-Lobatto panels, adaptively split until the
Chebyshev tail is below the requested tolerance), marched over one period and closed
by Newton's method on :math:`U_1(0)`.  The result is stored as a piecewise Chebyshev
series whose exact antiderivative gives :math:`X_1`, so that :math:`X_1' = U_1` holds
identically and :math:`X_1^{-1}` is a safeguarded Newton inversion of a monotone
polynomial.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..numerics.chebyshev import PiecewiseChebyshev, lobatto
from ..numerics.roots import NotConverged, newton_system
from ..numerics.validate import duration, in_range, positive
from ..model.flapping import Flapping, as_flapping
from ..model.equations import GAMMA_RANGE, SPEED_MAX, Model
from ..model.leader import Leader
from ..solvers.ode import dop853

__all__ = [ "solve_leader", "leader_transient", "LeaderTransient"]

_P = 20            # Chebyshev degree per panel
_MIN_PANEL = 1e-7


class _LeftDomain(Exception):
    """A collocation iterate with a speed <= 0 (outside the drag law's domain)."""


def _solve_panel(model, gamma, flapping, a, h, ua, guess=None):
    """Collocation on one panel: node values, d(u_end)/d(u_a), and a success flag."""
    x, to_coef, S = lobatto(_P)
    t = a + h * (x + 1) / 2
    v2 = model.thrust(flapping(t))
    u = np.full(_P + 1, ua) if guess is None else guess.copy()
    Sh = (h / 2) * S[1:, :]
    eye = np.eye(_P)

    def collocation(w):      # the node values after the first, w = u[1:]: residual and Jacobian
        u = np.concatenate(([ua], w))
        if np.any(u <= 0):
            raise _LeftDomain
        r = u[1:] - ua - Sh @ (gamma * (v2 - model.drag(u)))
        return r, eye - Sh[:, 1:] * (-gamma * model.drag_slope(u))[1:]

    try:
        w = newton_system(collocation, u[1:], step_tol=lambda w: 1e-15 * max(abs(ua), np.max(np.abs(w))),
                          max_iter=30, what="the collocation panel")
    except (_LeftDomain, NotConverged):
        return None, None, False             # the caller halves the panel
    u = np.concatenate(([ua], w))
    if np.any(u <= 0):
        return None, None, False
    fu = -gamma * model.drag_slope(u)
    J = eye - Sh[:, 1:] * fu[1:]
    dr_dua = -1 - Sh[:, 0] * fu[0]
    sens = np.linalg.solve(J, -dr_dua)
    return u, sens[-1], True


def _tail_ok(u, rtol):
    _, to_coef, _ = lobatto(_P)
    a = to_coef @ u
    tail = max(abs(a[-1]), abs(a[-2]), abs(a[-3]))
    tol = max(rtol * np.min(np.abs(u)), 30 * np.finfo(float).eps * np.max(np.abs(u)))
    return tail <= tol, tail / max(tol, 1e-300)


def _march(model, gamma, flapping, u0, edges, rtol, adapt):
    """March the collocation over [0, 1]; returns edges, node values, d u(1)/d u(0)."""
    out_edges = [0.0]
    vals = []
    g = 1.0
    ua = u0
    queue = list(zip(edges[:-1], np.diff(edges)))[::-1]
    while queue:
        a, h = queue.pop()
        u, s, ok = _solve_panel(model, gamma, flapping, a, h, ua)
        good = ok and (not adapt or _tail_ok(u, rtol)[0])
        if not good:
            if h < _MIN_PANEL:
                raise RuntimeError(f"solo flyer collocation could not resolve the solution near t = {a:.6g} "
                                   f"(gamma = {gamma:g}); panel width fell below {_MIN_PANEL:g}")
            queue.append((a + h / 2, h / 2))
            queue.append((a, h / 2))
            continue
        vals.append(u)
        out_edges.append(a + h)
        g *= s
        ua = u[-1]
    return np.array(out_edges), np.array(vals), g


def _leader_model(gamma, beta) -> Model:
    """The model of ``solve_leader``/``leader_transient``: a Model, or a gamma (scalar or per flyer) and beta."""
    if isinstance(gamma, Model):
        if beta is not None and float(beta) != gamma.beta:
            raise ValueError(f"beta = {beta!r} contradicts the model's beta = {gamma.beta:g}; pass one of them")
        return gamma
    if isinstance(gamma, bool) or gamma is None:
        raise ValueError(f"gamma must be a Model, a float in [{GAMMA_RANGE[0]:g}, {GAMMA_RANGE[1]:g}] or one "
                         f"float per flyer; got {gamma!r}")
    return Model(gamma=gamma) if beta is None else Model(gamma=gamma, beta=beta)


def solve_leader(gamma, flapping=None, *, beta=None, rtol: float = 1e-13) -> Leader:
    r"""Solve for the periodic steady state of a solo flyer.

    Parameters
    ----------
    gamma : float, sequence of float, or Model
        :math:`\gamma\in[10^{-3},10^4]` (validated; the tested range is :math:`10^{-2}` to :math:`10^3`), one value per
        flyer (the leader's is the first), or a :class:`~flapping_formations.model.equations.Model`.
    flapping : Flapping, mapping of Fourier coefficients, callable, or None
        Leader flapping velocity :math:`V_1(t)` of unit period; None means :math:`\cos 2\pi t`.
    beta : float, optional
        Drag exponent :math:`\beta` in [1, 4] (default 3/2, the paper); must agree with a given Model.
    rtol : float
        Target relative accuracy of :math:`U_1` (Chebyshev-tail criterion on each panel).

    Returns
    -------
    Leader
        Carrying the model (``leader.model``), which every formation behind it uses.  For the
        default flapping (``None``) the orbit of a model and ``rtol`` is solved once and the same
        (immutable) Leader is returned by later calls, so that work keyed on the leader
        (e.g. its uniformised-time spectrum) is shared.
    """
    model = _leader_model(gamma, beta)
    rtol = in_range("rtol", rtol, 1e-15, 1e-4)
    if flapping is None:                  # the paper's cosine: one (immutable) Leader per model and rtol
        return _cosine_leader(model, rtol)
    return _solve_leader(model, as_flapping(flapping), rtol)


@lru_cache(maxsize=128)
def _cosine_leader(model: Model, rtol: float) -> Leader:
    return _solve_leader(model, as_flapping(None), rtol)


def _solve_leader(model: Model, flapping: Flapping, rtol: float) -> Leader:
    gamma = model.leader_gamma
    # a good first guess for U(0): linear response for small gamma, quasi-steady otherwise
    v0 = float(flapping(np.array([0.0]))[0])
    u0 = 1.0 if gamma < 3 else max(float(model.thrust(v0)) ** (1 / model.beta), 0.05)
    n0 = int(min(256, max(8, 4 * np.sqrt(gamma))))
    edges = np.linspace(0, 1, n0 + 1)
    march = {"edges": edges, "calls": 0}

    def closing(u):
        """u(1) - u(0) of the march from u(0) = u, and its slope g - 1 (the mesh adapts on the first four)."""
        march["edges"], march["vals"], g = _march(model, gamma, flapping, float(u[0]), march["edges"], rtol,
                                                  adapt=march["calls"] < 4)
        march["calls"] += 1
        march["F"] = march["vals"][-1, -1] - u[0]
        return np.array([march["F"]]), np.array([[g - 1.0]])

    def step_tol(u):
        # |F| at round-off means converged (the closing error is then eps/(1 - g), tiny): the update stops it
        return np.inf if abs(march["F"]) <= 4 * np.finfo(float).eps * abs(u[0]) else 1e-15 * abs(u[0])

    u0 = float(newton_system(closing, [u0], step_tol=step_tol, max_iter=40,
                             what=f"the closing of the solo flyer's periodic orbit (gamma = {gamma:g})")[0])
    closing([u0])                                   # the march from the closed U_1(0)
    edges, vals = march["edges"], march["vals"]
    # final check of resolution on the converged mesh
    worst = max(_tail_ok(v, rtol)[1] for v in vals)
    if worst > 1:
        edges, vals, g = _march(model, gamma, flapping, u0, edges, rtol, adapt=True)
    vals[-1, -1] = vals[0, 0]  # close the orbit exactly (differs from u(1) by < 1e-15)
    return Leader(model, flapping, PiecewiseChebyshev(edges, vals), rtol)


@dataclass(frozen=True, repr=False)
class LeaderTransient:
    r"""An initial-value solution of the solo flyer, :math:`U_1(0)=U_0`, :math:`X_1(0)=0` (:func:`~flapping_formations.solvers.ode.dop853`).

    Attributes
    ----------
    gamma, beta : float
        The leader's :math:`\gamma` and the drag exponent.
    U0, t_end : float
    t : ndarray, shape (m,)
        Output times (``t_eval``, else the integrator's steps).
    position, speed : ndarray, shape (m,)
        :math:`X_1` and :math:`U_1` at ``t``.
    nfev : int
        Right-hand-side evaluations.
    dense : scipy.integrate.OdeSolution
        The dense output; :meth:`X` and :meth:`U` evaluate it.
    """

    gamma: float
    beta: float
    U0: float
    t_end: float
    t: np.ndarray
    position: np.ndarray
    speed: np.ndarray
    nfev: int
    dense: object = field(compare=False)

    def X(self, t):
        r""":math:`X_1(t)` for :math:`t\in[0,t_{end}]` (same shape as ``t``)."""
        return self.dense(np.asarray(t, dtype=float))[0]

    def U(self, t):
        r""":math:`U_1(t)` for :math:`t\in[0,t_{end}]` (same shape as ``t``)."""
        return self.dense(np.asarray(t, dtype=float))[1]

    def __repr__(self):
        return (f"LeaderTransient(gamma={self.gamma:g}, beta={self.beta:g}, U0={self.U0:.6g}, t_end={self.t_end:g}, "
                f"{self.t.size} outputs)")


def leader_transient(gamma, U0, t_end, flapping=None, *, beta=None, rtol=1e-11, atol=1e-13, t_eval=None
                     ) -> LeaderTransient:
    r"""Integrate the solo flyer from :math:`U_1(0)=U_0` (an initial-value problem, :func:`~flapping_formations.solvers.ode.dop853`).

    ``gamma`` and ``beta`` are as for :func:`solve_leader` (a Model is accepted).  Returns a
    :class:`LeaderTransient` (with dense output :meth:`~LeaderTransient.X`, :meth:`~LeaderTransient.U`).
    Used to show transients and as an independent check of :func:`solve_leader`.
    """
    model = _leader_model(gamma, beta)
    gamma = model.leader_gamma
    U0 = positive("U0", U0, upper=SPEED_MAX)
    t_end = duration("t_end", t_end)
    flapping = as_flapping(flapping)

    accel = model.scalar_acceleration(gamma)           # the model's laws at one point, plain Python

    def rhs(t, y):
        return [y[1], accel(flapping.scalar(t)[0], y[1])]

    sol = dop853(rhs, (0.0, t_end), [0.0, U0], rtol=rtol, atol=atol, dense_output=True, t_eval=t_eval,
                 what="solo-flyer transient integration")
    for a in (sol.t, sol.y):
        a.setflags(write=False)
    return LeaderTransient(gamma=float(gamma), beta=float(model.beta), U0=U0, t_end=t_end, t=sol.t,
                           position=sol.y[0], speed=sol.y[1], nfev=int(sol.nfev), dense=sol.sol)


