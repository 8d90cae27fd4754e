r"""Root finding for the package: one safeguarded Newton iteration, and the error it raises.

Every inversion of a monotone function in the package (a flyer's position :math:`X(s)=x`, the
leader's antiderivative, a periodic orbit's uniformised time) is a Newton iteration; they all
run here, vectorised over points or in plain Python for one point inside a right-hand side.

``bracketed_newton(residual, x, lo, hi)``
    Elementwise Newton for an increasing function on brackets :math:`[lo, hi]` that contain the
    root: a step that leaves the bracket (or is not finite) is replaced by bisection, and the
    bracket shrinks with the sign of the residual, so the iteration cannot diverge.
``bracketed_newton_scalar(residual, x, lo, hi, xtol, gtol)``
    The same for one point, in plain Python (no NumPy call per iteration).
``bracketed_secant(f, lo, hi, f_lo, f_hi, xtol)``
    Derivative-free, elementwise: regula falsi with the Illinois modification on brackets with a
    sign change, each point evaluated only until it has converged (the function is evaluated
    on the unconverged points together, e.g. a batch of Floquet multipliers).
``newton(residual, x)``
    Newton without a bracket, elementwise, for functions known to be monotone with a good
    starting point (e.g. :math:`t(\xi)=\xi+\psi(\xi)` with :math:`1+\psi'>0`), real or complex.
``newton_system(residual, x)``
    Newton for a square system with its Jacobian (shooting for a periodic orbit, collocation),
    or a stack of independent ones, the Jacobian evaluated lazily if wanted (finite differences)
    or kept once the updates are small (a chord iteration, on a factorisation), with optional
    damping by step halving inside the equations' domain (a collocated periodic orbit started
    far away).

Each raises :class:`NotConverged` naming what was solved and how far it got, never returning an
unconverged value.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NotConverged", "bracketed_newton", "bracketed_newton_scalar", "bracketed_secant", "newton", "newton_system"]

# quadratic convergence: once every update is below this, the next iterate is at round-off
# (a step delta leaves an error C delta^2 with C = |F''/2F'|, tens at most here)
QUADRATIC_STEP = 1e-9


class NotConverged(RuntimeError):
    """An iteration did not reach its tolerance in its budget of iterations."""

    def __init__(self, what: str, iterations: int, size: float, hint: str = ""):
        self.what, self.iterations, self.size = what, iterations, size
        super().__init__(f"{what} did not converge in {iterations} iterations (last update or residual "
                         f"{size:.2e}){'; ' + hint if hint else ''}")


def bracketed_newton(residual, x, lo, hi, *, xtol=None, gtol=None, max_iter: int = 60, what: str = "a root"):
    r"""Safeguarded Newton for :math:`g(x)=0`, elementwise, with :math:`g` increasing on each bracket.

    Parameters
    ----------
    residual : callable
        ``residual(x) -> (g, dg)``: the function and its derivative at the points ``x``.
    x, lo, hi : ndarray
        Starting points and brackets (:math:`g(lo)\le0\le g(hi)`), same shape.
    xtol, gtol : ndarray or float, optional
        Stop when, for every point, the update or the bracket is below ``xtol`` or :math:`|g|` is
        below ``gtol``.  Without them: stop once every update is below ``QUADRATIC_STEP`` (Newton
        then is at round-off), after one more iteration if some point just took a bisection step.
    max_iter : int
    what : str
        Named in the :class:`NotConverged` error.

    Returns
    -------
    ndarray
        The roots, shape of ``x``.
    """
    with np.errstate(divide="ignore", invalid="ignore"):     # a zero slope: bisection takes the step
        return _bracketed(residual, x, np.array(lo, dtype=float), np.array(hi, dtype=float), xtol, gtol, max_iter,
                          what)


def _bracketed(residual, x, lo, hi, xtol, gtol, max_iter, what):
    finishing = False
    moved = np.inf
    for _ in range(max_iter):
        g, dg = residual(x)
        lo = np.where(g < 0, x, lo)
        hi = np.where(g > 0, x, hi)
        xn = x - g / dg
        bad = ~((xn >= lo) & (xn <= hi)) | ~np.isfinite(xn)
        xn = np.where(bad, 0.5 * (lo + hi), xn)
        if xtol is not None:
            done = np.all((np.abs(xn - x) <= xtol) | (hi - lo <= xtol) | (np.abs(g) <= gtol))
            x = xn
            if done:
                return x
            continue
        moved = np.max(np.abs(xn - x), initial=0.0)
        x = xn
        if moved < QUADRATIC_STEP:
            if finishing or not np.any(bad):
                return x
            finishing = True
    raise NotConverged(what, max_iter, float(moved) if xtol is None else float(np.max(hi - lo, initial=0.0)))


def bracketed_newton_scalar(residual, x: float, lo: float, hi: float, xtol: float, gtol: float, *,
                            max_iter: int = 60, what: str = "a root") -> float:
    """:func:`bracketed_newton` for one point in plain Python (``residual(x) -> (g, dg)`` of floats).

    Stops when the update or the bracket is below ``xtol`` or :math:`|g|` below ``gtol``.
    """
    for _ in range(max_iter):
        g, dg = residual(x)
        if g <= 0:
            lo = x
        if g >= 0:
            hi = x
        new = x - g / dg
        if not (lo <= new <= hi):
            new = 0.5 * (lo + hi)
        if abs(new - x) <= xtol or hi - lo <= xtol or abs(g) <= gtol:
            return new
        x = new
    raise NotConverged(what, max_iter, hi - lo)


def newton(residual, x, *, rtol: float | None = 1e-15, scale=1.0, max_iter: int = 50, floor: float | None = None,
           gtol: float | None = None, what: str = "a root", hint: str = ""):
    r"""Newton for :math:`g(x)=0` without a bracket, elementwise (``residual(x) -> (g, dg)``).

    For monotone functions started close to the root, real or complex (a complex ``x`` is iterated
    in complex arithmetic, e.g. a Floquet frequency with a derivative by finite differences).
    Two stopping rules, either or both:

    ``rtol``
        after an update, once every update is below ``rtol * (1 + scale)``;
    ``gtol``
        before an update, once every :math:`|g|\le` ``gtol``: the returned ``x`` is the point
        evaluated last (a caller that keeps quantities of that evaluation holds them for the
        returned point).  A residual that marks a point it cannot continue from with a NaN
        ``g`` (or ``dg``) ends the iteration with :class:`NotConverged`.

    With ``floor``: an iteration whose updates never get below ``rtol`` but stay below ``floor``
    for its last step has converged to the round-off of the residual (the derivative given is not
    exactly the residual's, or ``g`` is not smooth at round-off), and its last iterate is
    returned.  Otherwise (or when an update is not finite) raises :class:`NotConverged` (with
    ``hint`` appended).
    """
    if rtol is None and gtol is None:
        raise ValueError("newton needs a stopping rule: rtol or gtol")
    x = np.asarray(x)
    x = x.astype(np.result_type(x.dtype, float))          # a copy: the caller's array is not iterated
    tol = None if rtol is None else rtol * (1 + scale)
    step = np.inf
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):     # a non-finite step: NotConverged
        for _ in range(max_iter):
            g, dg = residual(x)
            if gtol is not None and np.abs(g).max(initial=0.0) <= gtol:
                return x
            dx = g / dg
            step = np.abs(dx).max(initial=0.0)
            if not np.isfinite(step):
                break
            x = x - dx
            if tol is not None and step < tol:
                return x
    if floor is not None and step < floor:
        return x
    raise NotConverged(what, max_iter, float(step), hint)


def bracketed_secant(f, lo, hi, f_lo, f_hi, *, xtol: float, ftol: float = 0.0, max_iter: int = 60,
                     what: str = "a root"):
    r"""Roots of :math:`f` on brackets with a sign change, elementwise, without derivatives.

    Regula falsi with the Illinois modification (the retained end's value is halved when the same
    end is kept twice running), which converges superlinearly and never leaves the bracket.

    Parameters
    ----------
    f : callable
        ``f(x, index) -> values``: ``f`` at the points ``x`` (1-D) of the members ``index`` (the
        positions in ``lo``); called only for the members not yet converged.
    lo, hi, f_lo, f_hi : ndarray, shape (P,)
        Brackets and the values of ``f`` at their ends, of opposite signs (or zero).
    xtol, ftol : float
        A member has converged when its bracket is below ``xtol`` or :math:`|f|\le` ``ftol``.
    max_iter : int
    what : str
        Named in the :class:`NotConverged` error.

    Returns
    -------
    ndarray, shape (P,)
        The roots (the last iterate; the midpoint of the bracket if that is below ``xtol``).
    """
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    a, b = np.array(f_lo, dtype=float), np.array(f_hi, dtype=float)
    if np.any(np.sign(a) * np.sign(b) > 0) or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError(f"{what}: every bracket must hold a sign change of f with finite end values")
    x = np.where(a == 0, lo, np.where(b == 0, hi, 0.5 * (lo + hi)))
    todo = (a != 0) & (b != 0) & (hi - lo > xtol)
    side = np.zeros(lo.shape, dtype=int)               # which end was kept last time (-1 lo, +1 hi)
    for _ in range(max_iter):
        idx = np.flatnonzero(todo)
        if idx.size == 0:
            return x
        A, B, l, h = a[idx], b[idx], lo[idx], hi[idx]
        xn = h - B * (h - l) / (B - A)
        xn = np.where(np.isfinite(xn) & (xn > l) & (xn < h), xn, 0.5 * (l + h))
        fx = np.asarray(f(xn, idx), dtype=float)
        if not np.all(np.isfinite(fx)):
            raise NotConverged(what, _ + 1, float("nan"), "f is not finite inside a bracket")
        x[idx] = xn
        left = np.sign(fx) == np.sign(A)                # the root lies in [xn, h]: move lo
        keep = np.where(left, 1, -1)
        # Illinois: halve the value at the end kept twice running
        B = np.where(left & (side[idx] == 1), 0.5 * B, B)
        A = np.where(~left & (side[idx] == -1), 0.5 * A, A)
        lo[idx], a[idx] = np.where(left, xn, l), np.where(left, fx, A)
        hi[idx], b[idx] = np.where(left, h, xn), np.where(left, B, fx)
        side[idx] = keep
        done = (np.abs(fx) <= ftol) | (hi[idx] - lo[idx] <= xtol)
        x[idx] = np.where(hi[idx] - lo[idx] <= xtol, 0.5 * (lo[idx] + hi[idx]), xn)
        todo[idx] = ~done
    raise NotConverged(what, max_iter, float(np.max(hi[todo] - lo[todo], initial=0.0)))


def _linear_solve(J, b):
    """``J dx = b``; a stack of independent systems when ``b`` has more than one axis (J: (..., m, m))."""
    return np.linalg.solve(J, b) if b.ndim == 1 else np.linalg.solve(J, b[..., None])[..., 0]


def newton_system(residual, x, *, tol: float | None = None, step_tol=None, max_iter: int = 50,
                  what: str = "a root", hint: str = "", min_damping: float | None = None, admissible=None,
                  step_floor: float = 0.0, stall_tol=None, reuse_jacobian_below: float | None = None,
                  linear_solve=None):
    r"""Newton for a square system :math:`F(x)=0` (``residual(x) -> (F, J)``, :math:`J=\partial F/\partial x`).

    ``J`` may be an array, or a callable without arguments that returns it: then it is evaluated
    only where an update is taken (a finite-difference Jacobian costs many residuals; none is spent
    on the point the iteration stops at, nor on a trial point that the damping rejects).  ``x``
    may hold a stack of independent systems, shape (..., m) with ``J`` of shape (..., m, m)
    (solved together; the rules below apply to the largest value over all of them).

    Stopping rules, any of them:

    ``tol``
        before an update, once :math:`\max|F|<` ``tol``: the returned ``x`` is then the point
        evaluated last, so a caller that keeps quantities of that evaluation (a shooting run, its
        monodromy matrix) holds them for the returned point;
    ``step_tol(x)``
        after an update, once :math:`\max|\Delta x|\le` ``step_tol(x)`` of the updated point
        (with ``min_damping``: the full update :math:`\Delta x` against ``step_tol`` of the point
        it starts from);
    ``stall_tol(x)`` (without damping)
        after an update, once :math:`\max|\Delta x|\le` ``stall_tol(x)`` and the update is more
        than half the one before: the iteration has stalled at the round-off of the residual
        (converging, Newton would shrink it far more).

    A chord iteration (``reuse_jacobian_below``): once an update is below that, the next one reuses
    the Jacobian last obtained (``J`` is then not evaluated); it is evaluated afresh on the first
    iteration and after every larger update.  ``linear_solve(J, b)`` solves :math:`J\Delta x=b`
    (default :func:`numpy.linalg.solve`); ``J`` may then be anything it accepts (e.g. an LU
    factorisation, which the chord iteration keeps).

    Safeguards for an iteration started far from the root (``min_damping``, and ``admissible``):
    the update is taken as :math:`\lambda\Delta x` with :math:`\lambda=1,\frac12,\frac14,\dots`
    (while :math:`\lambda>` ``min_damping``), the first trial point accepted that is
    ``admissible(x) -> bool`` (a point outside the equations' domain is never evaluated), has a
    finite residual, and either lowers :math:`\max|F|` or moves by less than ``step_floor`` (where
    round-off rules the residual) or completes an update that meets the step rule.

    An exception raised by ``residual`` (e.g. a state that left the model's domain) propagates.
    Raises :class:`NotConverged` (with ``hint`` appended) when no rule is met in ``max_iter``
    iterations, an update is not finite, the Jacobian is singular, or no damped step is accepted.
    """
    if tol is None and step_tol is None and stall_tol is None:
        raise ValueError("newton_system needs a stopping rule: tol, step_tol or stall_tol")
    if min_damping is not None and not 0.0 < min_damping < 1.0:
        raise ValueError(f"min_damping must be in (0, 1) or None; got {min_damping!r}")
    if min_damping is not None and stall_tol is not None:
        raise ValueError("stall_tol applies to the undamped iteration; give min_damping=None")
    if reuse_jacobian_below is not None and not reuse_jacobian_below >= 0:
        raise ValueError(f"reuse_jacobian_below must be >= 0 or None; got {reuse_jacobian_below!r}")
    solve = _linear_solve if linear_solve is None else linear_solve
    x = np.array(x, dtype=float)
    size = np.inf
    last = np.inf                 # the previous update's largest component
    kept = None                   # the Jacobian last obtained (chord iteration)
    F = J = None                  # the residual at x, once evaluated (a damped step evaluates its point)
    measure = tol is not None or min_damping is not None      # else max|F| only for the error message
    for it in range(max_iter):
        if F is None:
            F, J = residual(x)
        if measure:
            size = float(np.max(np.abs(F), initial=0.0))
            if tol is not None and size < tol:
                return x
        if kept is None or reuse_jacobian_below is None or last > reuse_jacobian_below:
            kept = J() if callable(J) else J
        try:
            dx = solve(kept, -F)
        except np.linalg.LinAlgError:
            raise NotConverged(what, it + 1, float(np.max(np.abs(F), initial=0.0)),
                               "singular Jacobian" + ("; " + hint if hint else "")) from None
        if not np.isfinite(dx).all():
            size = float(np.max(np.abs(F), initial=0.0))
            break
        if min_damping is None:
            x, F = x + dx, None
            if step_tol is not None or stall_tol is not None or reuse_jacobian_below is not None:
                step = float(np.abs(dx).max(initial=0.0))
                if step_tol is not None and step <= step_tol(x):
                    return x
                if stall_tol is not None and step <= stall_tol(x) and step > 0.5 * last:
                    return x
                last = size = step
            continue
        small = step_tol is not None and float(np.max(np.abs(dx), initial=0.0)) <= step_tol(x)
        lam = 1.0
        while lam > min_damping:
            trial = x + lam * dx
            if admissible is None or admissible(trial):
                Fn, Jn = residual(trial)
                if np.all(np.isfinite(Fn)) and (small or np.max(np.abs(Fn)) < size
                                                or np.max(np.abs(lam * dx)) < step_floor):
                    break
            lam *= 0.5
        else:
            raise NotConverged(what, it + 1, size, "no damped step along the Newton direction was accepted"
                               + ("; " + hint if hint else ""))
        last = float(np.max(np.abs(lam * dx), initial=0.0))
        x, F, J = trial, Fn, Jn
        if small:
            return x
    raise NotConverged(what, max_iter, size, hint)
