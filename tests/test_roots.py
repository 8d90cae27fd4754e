"""The numerics layer's Newton iterations (numerics/roots.py), against closed-form roots."""

import math

import numpy as np
import pytest

from flapping_formations.numerics.roots import (NotConverged, bracketed_newton, bracketed_newton_scalar, newton,
                                               newton_system)


def cube(x, c):
    return x ** 3 - c, 3 * x ** 2


def test_bracketed_newton_finds_cube_roots_to_round_off():
    c = np.linspace(0.01, 7.9, 200)
    x = bracketed_newton(lambda x: cube(x, c), np.full(c.shape, 1.0), np.zeros(c.shape), np.full(c.shape, 2.0))
    np.testing.assert_allclose(x, np.cbrt(c), rtol=4e-16, atol=0)


def test_a_step_out_of_the_bracket_bisects():
    # arctan: Newton from x = 3 overshoots far beyond the root 0 (|x_1| ~ 9.5); the bracket keeps it
    x = bracketed_newton(lambda x: (np.arctan(x), 1 / (1 + x * x)), np.array([3.0, -2.5]),
                         np.array([-4.0, -4.0]), np.array([4.0, 4.0]))
    assert np.max(np.abs(x)) < 1e-15
    with pytest.raises(NotConverged):            # without the bracket the same iteration diverges
        newton(lambda x: (np.arctan(x), 1 / (1 + x * x)), np.array([3.0]), max_iter=5)


def test_a_zero_derivative_falls_back_to_bisection():
    # g = x^3 - 1/8 has g'(0) = 0 at the start: the step is not finite, bisection takes over
    x = bracketed_newton(lambda x: cube(x, 0.125), np.array([0.0]), np.array([-1.0]), np.array([1.0]))
    assert x[0] == pytest.approx(0.5, rel=1e-15)


def test_tolerance_form_stops_at_the_given_accuracy():
    c = np.array([2.0, 5.0])
    x = bracketed_newton(lambda x: cube(x, c), np.ones(2), np.zeros(2), np.full(2, 2.0),
                         xtol=1e-15, gtol=1e-15)
    np.testing.assert_allclose(x, np.cbrt(c), rtol=1e-15)


def test_scalar_form_equals_the_closed_form():
    for c in (0.3, 1.0, 6.5):
        x = bracketed_newton_scalar(lambda x: (x ** 3 - c, 3 * x ** 2), 1.0, 0.0, 2.0, 1e-16, 1e-16)
        assert x == pytest.approx(c ** (1 / 3), rel=1e-15)


def test_unconverged_iterations_raise_naming_what():
    # a bracket without a sign change and a budget of 3: the iteration cannot finish
    with pytest.raises(NotConverged, match="the test root did not converge in 3 iterations"):
        bracketed_newton(lambda x: (x * x + 1.0, 2 * x), np.array([0.5]), np.array([0.0]), np.array([1.0]),
                         max_iter=3, what="the test root")
    with pytest.raises(NotConverged, match="did not converge in 60"):
        bracketed_newton_scalar(lambda x: (x * x + 1.0, 2 * x), 0.5, 0.0, 1.0, 0.0, 0.0)
    with pytest.raises(NotConverged):
        newton(lambda x: (x * x + 1.0, 2 * x), np.array([0.5]))


def test_unbracketed_newton_converges_quadratically():
    x = newton(lambda x: (np.exp(x) - 2.0, np.exp(x)), np.array([0.0, 1.0]))
    np.testing.assert_allclose(x, math.log(2.0), rtol=2e-16)


def test_a_floor_accepts_an_iteration_that_stalls_at_round_off_and_only_that():
    # the slope given is twice the true one: Newton converges only linearly (halving the error)
    def residual(x):
        return x - 0.3, np.full_like(x, 2.0)
    x = newton(residual, np.array([1.0]), max_iter=40, floor=1e-11)          # 0.7 / 2^40 ~ 6e-13 < floor
    assert abs(x[0] - 0.3) < 1e-12
    with pytest.raises(NotConverged):
        newton(residual, np.array([1.0]), max_iter=40)                        # no floor: not converged
    with pytest.raises(NotConverged):
        newton(residual, np.array([1.0]), max_iter=10, floor=1e-11)           # 7e-4 is not round-off


def _circle_line(z):
    """x^2 + y^2 = 4 and y = x/2: the root (4/sqrt 5, 2/sqrt 5) from (1, 1)."""
    x, y = z
    return np.array([x * x + y * y - 4.0, y - 0.5 * x]), np.array([[2 * x, 2 * y], [-0.5, 1.0]])


@pytest.mark.parametrize("rule", [{"tol": 1e-14}, {"step_tol": lambda z: 1e-15 * np.max(np.abs(z))}])
def test_newton_system_solves_a_circle_and_a_line_exactly(rule):
    z = newton_system(_circle_line, [1.0, 1.0], **rule)
    np.testing.assert_allclose(z, [4 / math.sqrt(5), 2 / math.sqrt(5)], rtol=4e-16, atol=0)


def test_newton_system_returns_the_point_it_evaluated_last_under_tol():
    seen = []

    def f(z):
        seen.append(z.copy())
        return _circle_line(z)

    z = newton_system(f, [1.0, 1.0], tol=1e-12)
    np.testing.assert_array_equal(z, seen[-1])           # a caller's saved quantities are for z


def test_newton_system_without_a_root_or_a_rule_says_so():
    no_root = lambda z: (np.array([z[0] ** 2 + 1.0]), np.array([[2 * z[0]]]))    # noqa: E731
    with pytest.raises(NotConverged, match="the test system did not converge in 20 iterations.*a hint"):
        newton_system(no_root, [0.5], tol=1e-12, max_iter=20, what="the test system", hint="a hint")
    with pytest.raises(ValueError, match="stopping rule"):
        newton_system(_circle_line, [1.0, 1.0])


def test_newton_system_passes_on_what_the_residual_raises():
    class Outside(Exception):
        pass

    def f(z):
        if z[0] > 1.5:
            raise Outside
        return _circle_line(z)

    with pytest.raises(Outside):
        newton_system(f, [1.0, 1.0], tol=1e-14)


def test_newton_iterates_complex_roots_in_complex_arithmetic():
    # z^2 + 1 = 0 has no real root; from 0.5 + 0.5i Newton reaches i, and e^{iw} = mu gives w = -i log mu
    z = newton(lambda z: (z * z + 1.0, 2 * z), np.array([0.5 + 0.5j, -0.3 - 0.8j]), rtol=1e-15, scale=0.0)
    np.testing.assert_allclose(z, [1j, -1j], rtol=0, atol=1e-15)
    mu = np.array([1.3 * np.exp(0.7j), 0.6 * np.exp(-2.1j)])
    w = newton(lambda w: (np.exp(1j * w) - mu, 1j * np.exp(1j * w)), np.array([0.6, -2.0]) + 0j, rtol=1e-15, scale=0.0)
    np.testing.assert_allclose(w, -1j * np.log(mu), rtol=1e-15)
    with pytest.raises(NotConverged, match="did not converge in 4 iterations.*another guess"):
        newton(lambda z: (z * z + 1.0, 2 * z), np.array([0.5 + 0.5j]), max_iter=4, hint="another guess")


def test_a_lazy_jacobian_is_evaluated_only_where_an_update_is_taken():
    calls = {"F": 0, "J": 0}

    def lazy(z):
        calls["F"] += 1
        F, J = _circle_line(z)

        def jac():
            calls["J"] += 1
            return J
        return F, jac

    eager = newton_system(_circle_line, [1.0, 1.0], tol=1e-14)
    z = newton_system(lazy, [1.0, 1.0], tol=1e-14)
    np.testing.assert_array_equal(z, eager)                 # the same iterates
    assert calls["J"] == calls["F"] - 1                      # none at the point it stopped at


def test_damping_keeps_the_iteration_in_the_domain_and_converges():
    # log x = log 2 from x = 10: the full Newton step x - x log(x/2) = -6.1 leaves x > 0, where the
    # residual is undefined; halved steps inside the domain reach 2 (the closed form)
    def f(x):
        return np.log(x / 2.0), np.diag(1.0 / x)
    with pytest.raises(FloatingPointError):
        with np.errstate(invalid="raise"):
            newton_system(f, [10.0], step_tol=lambda x: 1e-15 * np.max(np.abs(x)))
    x = newton_system(f, [10.0], step_tol=lambda x: 1e-15 * np.max(np.abs(x)), min_damping=1e-4,
                      admissible=lambda x: bool(np.all(x > 0)))
    assert x[0] == pytest.approx(2.0, rel=1e-15)
    # arctan from 3: the undamped iteration diverges (|x| grows); the damped one rejects the full first
    # step (it raises |F|) and converges
    g = lambda x: (np.arctan(x), np.diag(1 / (1 + x * x)))     # noqa: E731
    with pytest.raises(NotConverged):
        newton_system(g, [3.0], tol=1e-15, max_iter=8)
    seen = []
    x = newton_system(lambda x: (seen.append(float(abs(np.arctan(x[0])))) or g(x)), [3.0], tol=1e-15, min_damping=1e-4)
    assert abs(x[0]) < 1e-15 and seen[1] > seen[0]


def test_damping_that_accepts_no_step_and_a_singular_jacobian_raise_not_converged():
    with pytest.raises(NotConverged, match="the test system did not converge in 1 iterations.*no damped step.*a hint"):
        newton_system(_circle_line, [1.0, 1.0], tol=1e-14, min_damping=1e-4, admissible=lambda x: False,
                      what="the test system", hint="a hint")
    flat = lambda z: (np.array([z[0] ** 2 - 1.0, z[0] ** 2 - 1.0]), np.array([[2 * z[0], 0.0], [2 * z[0], 0.0]]))  # noqa: E731
    with pytest.raises(NotConverged, match="singular Jacobian"):
        newton_system(flat, [2.0, 0.0], tol=1e-14)
    with pytest.raises(ValueError, match="min_damping must be in"):
        newton_system(_circle_line, [1.0, 1.0], tol=1e-14, min_damping=1.0)


# -- the rules the collocation engine's iterations need (a residual stop, stacks, stalls, chords) --

def test_a_residual_stop_returns_the_point_evaluated_last_within_gtol():
    # sqrt(c) by g = x^2 - c from 1: stop before an update once |g| <= 1e-12
    c = np.array([2.0, 3.0, 0.5])
    seen = []

    def g(x):
        seen.append(x.copy())
        return x * x - c, 2 * x
    x = newton(g, np.ones(3), rtol=None, gtol=1e-12)
    np.testing.assert_array_equal(x, seen[-1])             # no update after the last evaluation
    assert np.max(np.abs(x * x - c)) <= 1e-12
    np.testing.assert_allclose(x, np.sqrt(c), rtol=1e-12)
    # the Babylonian recurrence x <- (x + c / x) / 2 from 1: the first iterate with every |x^2 - c| <= 1e-12
    z, n = [1.0, 1.0, 1.0], 1
    while max(abs(v * v - ci) for v, ci in zip(z, c)) > 1e-12:
        z, n = [(v + ci / v) / 2 for v, ci in zip(z, c)], n + 1
    assert len(seen) == n
    with pytest.raises(ValueError, match="stopping rule"):
        newton(g, np.ones(3), rtol=None)


def test_a_nan_residual_marks_a_point_the_iteration_cannot_continue_from():
    with pytest.raises(NotConverged, match="the marked root"):
        newton(lambda x: (np.where(x > 0.5, x - 1.0, np.nan), np.ones_like(x)), np.array([0.2, 2.0]), rtol=None,
               gtol=1e-14, what="the marked root")


def test_a_stack_of_systems_is_solved_together():
    # circles x^2 + y^2 = r^2 cut by y = x/2: each root (2r/sqrt5, r/sqrt5)
    r = np.array([1.0, 2.0, 5.0])

    def f(z):
        x, y = z[:, 0], z[:, 1]
        J = np.zeros((3, 2, 2))
        J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1] = 2 * x, 2 * y, -0.5, 1.0
        return np.stack([x * x + y * y - r * r, y - 0.5 * x], axis=1), J
    z = newton_system(f, np.ones((3, 2)), step_tol=lambda z: 1e-15 * np.max(np.abs(z)))
    np.testing.assert_allclose(z, np.stack([2 * r, r], axis=1) / math.sqrt(5), rtol=1e-15)


def test_a_stall_rule_stops_a_linearly_converging_iteration_where_it_says():
    # F = x - 0.3 with a slope 3 times the true one: every update is 2/3 of the one before (x_k - 0.3 =
    # 0.7 (2/3)^k); stall_tol 1e-6 stops at the first update below it, k with 0.7/3 (2/3)^(k-1) <= 1e-6
    seen = []

    def f(x):
        seen.append(x.copy())
        return x - 0.3, np.array([[3.0]])
    x = newton_system(f, [1.0], stall_tol=lambda x: 1e-6, max_iter=100)
    k = math.ceil(1 + math.log(1e-6 * 3 / 0.7) / math.log(2 / 3))
    assert len(seen) == k                                   # k updates, the last not evaluated
    assert x[0] == pytest.approx(0.3 + 0.7 * (2 / 3) ** k, rel=1e-12)
    # quadratic convergence never stalls: each update is far below half the one before
    z = newton_system(_circle_line, [1.0, 1.0], stall_tol=lambda z: 1e-3, step_tol=lambda z: 1e-15)
    np.testing.assert_allclose(z, [4 / math.sqrt(5), 2 / math.sqrt(5)], rtol=4e-16)
    with pytest.raises(ValueError, match="stall_tol applies"):
        newton_system(f, [1.0], stall_tol=lambda x: 1e-6, min_damping=0.1)


def test_a_chord_iteration_keeps_the_jacobian_once_the_updates_are_small():
    from scipy.linalg import lu_factor, lu_solve
    calls = {"J": 0}

    def f(z):
        F, J = _circle_line(z)

        def jac():
            calls["J"] += 1
            return lu_factor(J)
        return F, jac
    z = newton_system(f, [1.0, 1.0], step_tol=lambda z: 1e-15, reuse_jacobian_below=1e-3,
                      linear_solve=lambda lu, b: lu_solve(lu, b))
    np.testing.assert_allclose(z, [4 / math.sqrt(5), 2 / math.sqrt(5)], rtol=4e-16)
    newton_steps = calls["J"]
    calls["J"] = 0
    z = newton_system(f, [1.0, 1.0], step_tol=lambda z: 1e-15, linear_solve=lambda lu, b: lu_solve(lu, b))
    assert calls["J"] > newton_steps >= 2          # fewer Jacobians, the same root
    # a Jacobian kept from the start (a chord from 1.0): the root still, linearly
    calls["J"] = 0
    z = newton_system(f, [1.7, 0.9], step_tol=lambda z: 1e-15, reuse_jacobian_below=np.inf, max_iter=200,
                      linear_solve=lambda lu, b: lu_solve(lu, b))
    np.testing.assert_allclose(z, [4 / math.sqrt(5), 2 / math.sqrt(5)], rtol=1e-15)
    assert calls["J"] == 1
