"""Time integration lives in the engines (solvers/), Newton iterations in the numerics layer (numerics/).

The syntax tree of every other module of the package is walked for what would bring an integrator or
a Newton loop back into an analysis module:

- an ODE integrator imported from ``scipy.integrate`` (``solve_ivp``, ``odeint``, ``DOP853``, ...);
- a Runge-Kutta combination ``h / 6 * (k1 + 2 k2 + 2 k3 + k4)``;
- an explicit step inside a loop, ``y += h * f`` or ``y = y + h * f`` (h a step size);
- a Newton update inside a loop that can stop early: ``x = x - g / dg``, ``z = z - solve(J, r)``, or
  ``x = x + lam * dx`` with ``dx`` a quotient or a linear solve of the same loop.

The same scan must find these in the engines and in numerics/roots.py, and in the loops that were
moved there (kept here as text), so that the test can fail.  Inside the engines and the numerics
layer, Newton loops are written only in numerics/roots.py (the collocation engine's window
iterations, inversions and breaking-point handovers call it); a loop's body is read without the
functions defined in it (a residual handed to numerics.roots is iterated there).
"""

import ast
import textwrap

import pytest

from _walk import PKG, finding, modules, name as _name, tree, where
ENGINE_LAYERS = {"solvers", "numerics"}
SCIPY_INTEGRATORS = {"solve_ivp", "odeint", "ode", "complex_ode", "RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA",
                     "solve_bvp"}
STEP_SIZES = {"h", "dt", "h2", "h6", "hj", "step_size"}
SOLVES = {"solve", "lu_solve", "lstsq", "cho_solve"}


def _terms(node):
    """The summands of an ``a + b + c`` chain."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _terms(node.left) + _terms(node.right)
    return [node]


def _twice(node):
    return isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult) and any(
        isinstance(x, ast.Constant) and x.value in (2, 2.0) for x in (node.left, node.right))


def _sixth(node):
    return isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div) and isinstance(node.right, ast.Constant) \
        and node.right.value in (6, 6.0)


def _rk_combination(node):
    """``h / 6 * (a + 2 * b + 2 * c + d)`` (either order, the 2 b + 2 c grouped or not)."""
    if not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult)):
        return False
    for w, s in ((node.left, node.right), (node.right, node.left)):
        if _sixth(w):
            terms = [t for x in _terms(s) for t in ([x] if _twice(x) else _terms(_inner(x)))]
            if sum(_twice(t) for t in terms) >= 2 or any(_twice(t) and _terms(_inner(t)) != [_inner(t)] for t in _terms(s)):
                return True
    return False


def _inner(node):
    """``2 * (a + b)`` -> ``a + b``; anything else as is."""
    if _twice(node):
        return node.right if isinstance(node.left, ast.Constant) else node.left
    return node


def _has_step_size(node):
    return any(isinstance(n, ast.Name) and n.id in STEP_SIZES for n in ast.walk(node))


def _explicit_step(node):
    """``y += h * f`` or ``y = y + h * f`` (not ``t += h``: a clock, not a state)."""
    if isinstance(node, ast.AugAssign) and isinstance(node.op, ast.Add):
        v = node.value
        return isinstance(v, ast.BinOp) and isinstance(v.op, ast.Mult) and _has_step_size(v)
    if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
        v = node.value
        return isinstance(v, ast.BinOp) and isinstance(v.op, ast.Add) and _name(v.left) == node.targets[0].id \
            and isinstance(v.right, ast.BinOp) and isinstance(v.right.op, ast.Mult) and _has_step_size(v.right)
    return False


def _quotient(node):
    """``a / b`` with ``b`` not a number (a slope; ``(b - a) / 2`` is a midpoint, no Newton update)."""
    return isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div) and not isinstance(node.right, ast.Constant)


def _loop_body(loop):
    """Every node the loop's body runs, not descending into functions defined there (a residual
    handed to numerics.roots is iterated there, not by this loop)."""
    todo, out = list(loop.body), []
    while todo:
        n = todo.pop()
        out.append(n)
        if not isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            todo.extend(ast.iter_child_nodes(n))
    return out


def _is_update(node, updates):
    """A Newton update: a quotient, a linear solve, a name assigned one, or a damping factor times one."""
    if _quotient(node):
        return True
    if isinstance(node, ast.Call) and _name(node) in SOLVES:
        return True
    if isinstance(node, ast.Name) and node.id in updates:
        return True
    return isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult) and any(
        isinstance(x, ast.Name) and x.id in updates for x in (node.left, node.right))


def _newton_loop(loop):
    """A ``for``/``while`` loop that can stop early and updates a variable by a Newton step."""
    body = _loop_body(loop)
    if not any(isinstance(n, (ast.Break, ast.Return)) for n in body):
        return False
    updates = {t.id for n in body if isinstance(n, ast.Assign) for t in n.targets if isinstance(t, ast.Name)
               and (isinstance(n.value, ast.Call) and _name(n.value) in SOLVES or _quotient(n.value))}
    for n in body:
        if isinstance(n, ast.AugAssign) and isinstance(n.op, ast.Sub) and _is_update(n.value, updates):
            return True
        if not (isinstance(n, ast.Assign) and len(n.targets) == 1):
            continue
        pairs = [(n.targets[0], n.value)]
        if isinstance(n.targets[0], ast.Tuple) and isinstance(n.value, ast.Tuple):     # x, F = x + dx, None
            pairs = list(zip(n.targets[0].elts, n.value.elts))
        for target, value in pairs:
            if isinstance(target, ast.Name) and isinstance(value, ast.BinOp) and isinstance(value.op, (ast.Sub, ast.Add)) \
                    and isinstance(value.left, ast.Name) and target.id.startswith(value.left.id) \
                    and _is_update(value.right, updates):
                return True            # x = x - g / dg, or a trial point xn = x + lam * dx
    return False


def scan(tree, where=""):
    """What integrates or iterates Newton by hand in a syntax tree: lines ``where:line: what: code``."""
    found = []

    def add(node, what):
        found.append(finding(where, node, what))

    loops = [n for n in ast.walk(tree) if isinstance(n, (ast.For, ast.While))]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("scipy.integrate"):
            if any(a.name in SCIPY_INTEGRATORS for a in node.names):
                add(node, "an ODE integrator from scipy.integrate")
        elif isinstance(node, ast.Attribute) and node.attr in SCIPY_INTEGRATORS and _name(node.value) == "integrate":
            add(node, "an ODE integrator from scipy.integrate")
        elif _rk_combination(node):
            add(node, "a Runge-Kutta combination")
    for loop in loops:
        for node in (n for stmt in loop.body for n in ast.walk(stmt)):
            if _explicit_step(node):
                add(node, "an explicit time step in a loop")
        if _newton_loop(loop):
            add(loop, "a Newton loop")
    return sorted(set(found))


def hits(path):
    return scan(tree(path), where(path))


def _modules(inside):
    return modules(lambda rel: (rel.parts[0] in ENGINE_LAYERS) == inside)


def test_no_integrator_or_newton_loop_outside_the_engines_and_numerics():
    found = [h for p in _modules(inside=False) for h in hits(p)]
    assert not found, "\n".join(found)


def _innermost_newtons(path):
    """(module, innermost enclosing function) of each Newton loop of a module that holds no other one."""
    module = tree(path)
    loops = [n for n in ast.walk(module) if isinstance(n, (ast.For, ast.While)) and _newton_loop(n)]
    inner = [n for n in loops if not any(m is not n and m in ast.walk(n) for m in loops)]
    out = set()
    for fn in (f for f in ast.walk(module) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))):
        for loop in inner:
            if loop in ast.walk(fn) and not any(g is not fn and isinstance(g, (ast.FunctionDef, ast.AsyncFunctionDef))
                                                and loop in ast.walk(g) for g in ast.walk(fn)):
                out.add((where(path), fn.name))
    return out


def test_the_engines_write_no_newton_loop():
    # every Newton iteration of the engines (the collocation windows, the inversion of the flyer
    # ahead's position, the handover of a window's end onto a breaking point) runs in numerics/roots.py
    found = set().union(*(_innermost_newtons(p) for p in _modules(inside=True) if p != PKG / "numerics" / "roots.py"))
    assert not found, f"a Newton loop in the engines or the numerics layer (call numerics.roots): {sorted(found)}"


def test_the_rk4_step_is_written_once():
    # chain.run_chains, delay_march, delay_monodromy and period_rk4 step with fixed_step.rk4_step
    found = [h for p in modules() for h in hits(p) if "Runge-Kutta combination" in h]
    assert len(found) == 1 and found[0].startswith("solvers/fixed_step.py:"), "\n".join(found)


def test_the_scan_finds_the_engines_and_the_numerics_layer():
    fixed_step, roots = PKG / "solvers" / "fixed_step.py", PKG / "numerics" / "roots.py"
    assert any("Runge-Kutta combination" in h for h in hits(fixed_step))
    assert sum("Newton loop" in h for h in hits(roots)) >= 3        # bracketed_newton, newton, newton_system


# the loops moved into the engines and numerics/roots.py (as they were written in the analyses)
MOVED = {
    "the ring state's damped Newton (rings._newton)": """
        for it in range(max_iter):
            J = jacobian(Z, r)
            dz = np.linalg.solve(J, -r)
            lam = 1.0
            while lam > 1e-4:
                Zn = Z + lam * dz
                if ok(Zn):
                    break
                lam *= 0.5
            Z, r = Zn, rn
            if small:
                return Z
    """,
    "the lattice shooting (passive_lattice)": """
        for it in range(30):
            r = closing(z)
            if np.max(np.abs(r)) < tol:
                break
            z = z - np.linalg.solve(J, r)
    """,
    "the Bloch frequency (rings.feedback_bloch)": """
        for it in range(40):
            step = f / df
            w = w - step
            if np.max(np.abs(step)) < tol:
                break
    """,
    "a scalar Newton with an in-place update": """
        while True:
            x -= g(x) / dg(x)
            if abs(g(x)) < tol:
                break
    """,
    "an RK4 period (passive._rk4_period)": """
        for k in range(M):
            a1, b1 = rhs(t, tau, U)
            a2, b2 = rhs(t + h / 2, tau + h / 2 * a1, U + h / 2 * b1)
            a3, b3 = rhs(t + h / 2, tau + h / 2 * a2, U + h / 2 * b2)
            a4, b4 = rhs(t + h, tau + h * a3, U + h * b3)
            tau += h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            U += h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
    """,
    "an RK4 stage sum with the inner stages grouped": """
        y = y + h / 6 * (k1 + 2 * (k2 + k3) + k4)
    """,
    "an Euler march": """
        for j in range(n):
            x = x + dt * f(x)
    """,
    "a collocation window's Newton (collocation.solve_window)": """
        for it in range(30):
            X_up, U_up, V_up, dV_up = up.full(s)
            g = X_up - x
            ds = -g / U_up
            s = s + ds
            du = lu_solve(lu, ua + Sh @ f - u[1:], check_finite=False)
            u[1:] += du
            if step <= 1e-3 * tol:
                break
    """,
    "the inversion of the flyer ahead (collocation._Upstream.invert)": """
        for _ in range(12):
            X, U = self.state(s)
            g = X - x
            if np.abs(g).max() <= tol:
                return s, U
            s = s - g / U
    """,
    "a window's end onto its breaking point (collocation)": """
        for _ in range(6):
            got2 = solve(t, bb, xa, ua, sa)
            miss = x[-1] - px
            if abs(miss) <= 4 * _EPS * (1 + abs(px)):
                break
            bb -= miss / u[-1]
    """,
    "scipy's integrator": """
        from scipy.integrate import solve_ivp
    """,
}


@pytest.mark.parametrize("what", sorted(MOVED))
def test_the_scan_recognises_a_moved_loop(what):
    assert scan(ast.parse(textwrap.dedent(MOVED[what]))), what


@pytest.mark.parametrize("code", [
    "for i in range(n):\n    t += dt\n",                                   # a clock
    "for i in range(n):\n    lo = x - w / 2\n",                             # no early stop
    "while True:\n    psi = t - xi\n    xi = a / M\n    if ok:\n        break\n",      # a difference, no update
    "while hi - lo > tol:\n    mid = (lo + hi) / 2\n    if f(mid) > 0:\n        hi = mid\n    else:\n        lo = mid\n",
    "y = a / 6 * (b + c)\n",
    "while t < t_end:\n    tf = t + (b - t) * (z + 1) / 2\n    if hit:\n        break\n",   # a midpoint, no update
    "for k in range(n):\n    def residual(s):\n        s = s - g / U\n        return s\n    x = newton(residual, x)\n",
])
def test_the_scan_passes_over_what_is_no_integrator(code):
    assert scan(ast.parse(code)) == []
