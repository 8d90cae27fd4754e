r"""The adaptive engines for ordinary differential equations of one flyer.

:func:`dop853`
    DOP853 (SciPy's ``solve_ivp``) with one failure rule: every initial-value integration of an
    ODE in the analyses goes through it, and it raises :class:`IntegrationError` (naming what was
    integrated and SciPy's reason) instead of returning a failed solution.
:func:`periodic_collocation`
    The periodic orbit of the solo flyer's :math:`\dot U=\gamma(T(V(t))-D(U))`: spectral-element
    collocation (Chebyshev-Lobatto panels of degree 20, split until the Chebyshev tail is below
    the tolerance) marched over one period, closed by Newton's method on :math:`U(0)`.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..numerics.chebyshev import lobatto
from ..numerics.roots import NotConverged, newton_system
from ..numerics.validate import real_array

__all__ = ["IntegrationError", "dop853", "RTOL_RANGE", "periodic_collocation"]

RTOL_RANGE = (1e-15, 1e-2)
r"""Relative tolerances DOP853 is run at (every caller's own range lies inside; SciPy raises :math:`10^{-15}` to :math:`2.2\times10^{-14}`)."""


class IntegrationError(RuntimeError):
    """An integration stopped before its end (step size underflow, a non-finite right-hand side...)."""


def dop853(rhs, t_span, y0, *, rtol: float, atol: float, what: str, **options):
    """Integrate ``y' = rhs(t, y)`` over ``t_span`` from ``y0`` with DOP853.

    ``options`` are passed to ``solve_ivp`` (``dense_output``, ``t_eval``, ``events``).  Returns its
    solution; ``rtol`` (in ``RTOL_RANGE``) and ``atol`` (in [0, 1]) are refused with ``ValueError`` naming
    them; a run that ends in failure (status < 0) raises :class:`IntegrationError`
    "``what`` failed: <reason>".  A terminal event (status 1) is a success.
    """
    rtol = real_array("rtol", rtol, lo=RTOL_RANGE[0], hi=RTOL_RANGE[1])
    atol = real_array("atol", atol, lo=0.0, hi=1.0)
    sol = solve_ivp(rhs, t_span, y0, method="DOP853", rtol=rtol if rtol.ndim else float(rtol),
                    atol=atol if atol.ndim else float(atol), **options)
    if sol.status < 0:
        raise IntegrationError(f"{what} failed: {sol.message}")
    return sol


# -- the solo flyer's periodic orbit: spectral-element collocation -----------------------------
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


def periodic_collocation(model, gamma, flapping, u0, edges, rtol):
    r"""The periodic orbit of :math:`\dot U=\gamma(T(V(t))-D(U))` by spectral-element collocation.

    Parameters
    ----------
    model : Model
        Supplies the thrust :math:`T`, the drag :math:`D` and its slope.
    gamma : float
    flapping : Flapping
        :math:`V(t)`, of unit period.
    u0 : float
        Newton's first guess for :math:`U(0)` (> 0).
    edges : ndarray
        The first panels' edges on [0, 1] (split where the Chebyshev tail exceeds ``rtol``, on the
        first four marches and once more on the closed orbit if needed).
    rtol : float
        Target relative accuracy of :math:`U` (the Chebyshev tail of each panel).

    Returns
    -------
    edges : ndarray, shape (P + 1,)
    vals : ndarray, shape (P, 21)
        :math:`U` at the Chebyshev-Lobatto nodes of each panel (:class:`~flapping_formations.numerics.chebyshev.PiecewiseChebyshev`).

    Raises
    ------
    NotConverged
        When the closing Newton on :math:`U(0)` does not converge in 40 iterations.
    RuntimeError
        When a panel narrower than :math:`10^{-7}` does not resolve the solution.
    """
    march = {"edges": edges, "calls": 0}

    def closing(u):
        """U(1) - U(0) of the march from U(0) = u, and its slope g - 1 (the mesh adapts on the first four)."""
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
    closing([u0])                                   # the march from the closed U(0)
    edges, vals = march["edges"], march["vals"]
    # final check of resolution on the converged mesh
    worst = max(_tail_ok(v, rtol)[1] for v in vals)
    if worst > 1:
        edges, vals, g = _march(model, gamma, flapping, u0, edges, rtol, adapt=True)
    return edges, vals
