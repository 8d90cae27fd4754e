r"""The adaptive engine for ordinary differential equations: DOP853 (SciPy's ``solve_ivp``), with
one failure rule.

Every integration of an ODE in the analyses goes through :func:`dop853`, which raises
:class:`IntegrationError` (naming what was integrated and SciPy's reason) instead of returning a
failed solution.
"""

from __future__ import annotations

from scipy.integrate import solve_ivp

__all__ = ["IntegrationError", "dop853"]


class IntegrationError(RuntimeError):
    """An integration stopped before its end (step size underflow, a non-finite right-hand side...)."""


def dop853(rhs, t_span, y0, *, rtol: float, atol: float, what: str, **options):
    """Integrate ``y' = rhs(t, y)`` over ``t_span`` from ``y0`` with DOP853.

    ``options`` are passed to ``solve_ivp`` (``dense_output``, ``t_eval``, ``events``).  Returns its
    solution; a run that ends in failure (status < 0) raises :class:`IntegrationError`
    "``what`` failed: <reason>".  A terminal event (status 1) is a success.
    """
    sol = solve_ivp(rhs, t_span, y0, method="DOP853", rtol=rtol, atol=atol, **options)
    if sol.status < 0:
        raise IntegrationError(f"{what} failed: {sol.message}")
    return sol
