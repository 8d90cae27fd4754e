r"""The adaptive engine for ordinary differential equations: DOP853 (SciPy's ``solve_ivp``), with
one failure rule.

Every integration of an ODE in the analyses goes through :func:`dop853`, which raises
:class:`IntegrationError` (naming what was integrated and SciPy's reason) instead of returning a
failed solution.
"""

from __future__ import annotations

from scipy.integrate import solve_ivp

from ..numerics.validate import real_array

__all__ = ["IntegrationError", "dop853", "RTOL_RANGE"]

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
