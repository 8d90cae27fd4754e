r"""The solo flyer (the formation's leader) in its periodic steady state.

The leader obeys :math:`\dot X_1 = U_1`, :math:`\dot U_1=\gamma_1(T(V_1)-D(U_1))` (the laws of
:class:`~flapping_formations.model.equations.Model`; the paper's :math:`2V_1^2-U_1^{3/2}`) with a
prescribed unit-period flapping :math:`V_1`.  Its periodic orbit is computed by
spectral-element collocation (Chebyshev-Lobatto panels, adaptively split until the
Chebyshev tail is below the requested tolerance), marched over one period and closed
by Newton's method on :math:`U_1(0)` (:func:`~flapping_formations.solvers.ode.periodic_collocation`).  The result is stored as a piecewise Chebyshev
series whose exact antiderivative gives :math:`X_1`, so that :math:`X_1' = U_1` holds
identically and :math:`X_1^{-1}` is a safeguarded Newton inversion of a monotone
polynomial.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..numerics.chebyshev import PiecewiseChebyshev
from ..numerics.validate import duration, in_range, positive
from ..model.flapping import Flapping, as_flapping
from ..model.equations import GAMMA_RANGE, SPEED_MAX, Model
from ..model.leader import Leader
from ..solvers.ode import dop853, periodic_collocation

__all__ = [ "solve_leader", "leader_transient", "LeaderTransient"]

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
    edges, vals = periodic_collocation(model, gamma, flapping, u0, edges, rtol)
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


