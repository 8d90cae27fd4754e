"""The model lives in one module: the drag exponent, thrust law, drag law, wake kernel and wake coupling
B = V_n - V_up K are written only in model/equations.py.

The syntax tree of every module of the package is walked (so docstrings, comments and strings
never match, and a reformatted expression still does); the same scan applied to model/equations.py must find what it forbids elsewhere, so the test can fail.
"""

import ast

import pytest

from _walk import PKG, finding, modules, name as _name, tree, where

MODEL = PKG / "model" / "equations.py"


# What writes the model by hand, recognised in the syntax tree of each module (so strings, comments
# and docstrings never match, and a reformatted expression still does).
def _const(node, value):
    return isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and node.value == value


def _same(a, b):
    return ast.dump(a) == ast.dump(b)


KERNELS = {"kernel", "_kernel", "K", "k", "kern", "wake"}


def _is_kernel_value(node):
    """``kernel(lag)``, ``model.kernel(chi)(lag)``, ``K(lag)`` or a plain ``K``: a wake kernel evaluated."""
    if isinstance(node, ast.Call):
        f = node.func
        return _name(f) in KERNELS or _name(f).endswith(("_kernel", "_wake", "wake_py")) \
            or (isinstance(f, ast.Call) and _name(f) == "kernel") or _is_kernel_value(f)
    if isinstance(node, ast.Subscript):
        return _is_kernel_value(node.value)
    return isinstance(node, ast.Name) and node.id in ("K", "k")


def _is_exp_decay(node):
    """``exp(-x / chi)`` or ``exp(-(t - s) / chi)`` (numpy, math or SymPy)."""
    if not (isinstance(node, ast.Call) and _name(node) == "exp" and node.args):
        return False
    return any(isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div) and _name(n.right) == "chi"
               for n in ast.walk(node.args[0])) and any(isinstance(n, ast.USub) for n in ast.walk(node.args[0]))


def _coupling(node):
    """``a - b * K`` (or ``a -= b * K``) with K a wake kernel evaluated: the wake coupling B."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Sub):
        right = node.right
    elif isinstance(node, ast.AugAssign) and isinstance(node.op, ast.Sub):
        right = node.value
    else:
        return False
    return isinstance(right, ast.BinOp) and isinstance(right.op, ast.Mult) and any(
        _is_kernel_value(x) or _is_exp_decay(x) for x in (right.left, right.right))


def _thrust(node):
    """``2 * B * B`` or ``2 * B ** 2``: the thrust law."""
    if not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult)):
        return False
    left, right = node.left, node.right
    if isinstance(left, ast.BinOp) and isinstance(left.op, ast.Mult) and (_const(left.left, 2) or _const(left.left, 2.0)):
        return _same(left.right, right)
    return (_const(left, 2) or _const(left, 2.0)) and isinstance(right, ast.BinOp) and isinstance(right.op, ast.Pow) \
        and _const(right.right, 2)


def _drag_exponent(node):
    """``** 1.5``, ``** Rational(3, 2)`` or ``1.5 * sqrt(...)``: the paper's drag exponent."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        e = node.right
        return _const(e, 1.5) or (isinstance(e, ast.Call) and _name(e) == "Rational"
                                  and [getattr(a, "value", None) for a in e.args] == [3, 2])
    return isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult) and _const(node.left, 1.5) \
        and _name(node.right) == "sqrt"


def _drag_law(node):
    """``U * sqrt(abs(U))`` or ``abs(U) ** e`` (e not a number: ``abs(c) ** 2`` is a power spectrum): the drag law."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        return isinstance(node.left, ast.Call) and _name(node.left) == "abs" and len(node.left.args) == 1 \
            and isinstance(node.left.args[0], ast.Name) and not isinstance(node.right, ast.Constant)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult) and isinstance(node.right, ast.Call) \
            and _name(node.right) == "sqrt" and node.right.args:
        arg = node.right.args[0]
        arg = arg.args[0] if isinstance(arg, ast.Call) and _name(arg) == "abs" and arg.args else arg
        return isinstance(node.left, (ast.Name, ast.Attribute)) and _same(arg, node.left)
    return False


DETECTORS = {"wake coupling B": _coupling, "wake kernel": _is_exp_decay, "thrust law 2B^2": _thrust,
             "drag exponent 3/2": _drag_exponent, "drag law": _drag_law}
# the symbolic closed forms and the errata's printed forms (results such as S = sigma e^{-d/chi}[...])
# legitimately contain e^{-d/chi}; their kernel *definitions* come from the model like everybody else's
NUMERIC_ONLY = {"wake kernel", "wake coupling B"}


def hits(path):
    found = []
    symbolic = {"symbolic", "errata"} & set(path.relative_to(PKG).parts)
    for node in ast.walk(tree(path)):
        for what, detect in DETECTORS.items():
            if symbolic and what in NUMERIC_ONLY:
                continue
            if detect(node):
                found.append(finding(where(path), node, what))
    return found


def test_model_is_written_in_one_module():
    offenders = [h for p in modules() if p != MODEL for h in hits(p)]
    assert offenders == [], "\n".join(offenders)


def test_the_scan_finds_the_model_in_its_module():
    kinds = {h.split(": ")[1] for h in hits(MODEL)}
    assert kinds == set(DETECTORS), kinds


@pytest.mark.parametrize("code, kind", [
    ("B = f(t) - f(s) * kernel(t - s)", "wake coupling B"),
    ("B = vn - V_up * model.kernel(chi)(lag)", "wake coupling B"),
    ("rel[fol] -= V_up(s) * kernel(t - s)", "wake coupling B"),
    ("B = V_py[f](t) - V_py[u](s) * wake_py(t - s)", "wake coupling B"),
    ("B = sg * Vt - Vs * k", "wake coupling B"),
    ("b = v - w *  np.exp(-(t - s) / self.chi)", "wake coupling B"),
    ("a = g * (2.0 * B * B - d)", "thrust law 2B^2"),
    ("a = 2 * (v - w) ** 2", "thrust law 2B^2"),
    ("d = u * np.sqrt(np.abs(u))", "drag law"),
    ("d = u ** 1.5", "drag exponent 3/2"),
    ("d = u * abs(u) ** (beta - 1)", "drag law"),
])
def test_the_scan_recognises_a_retyped_law(tmp_path, code, kind):
    probe = PKG / "analysis" / "_probe.py"           # a path inside the package, read from a string
    found = [what for node in ast.walk(ast.parse(code)) for what, det in DETECTORS.items() if det(node)]
    assert kind in found, (code, found)
    assert probe.parent.is_dir()


def _private_imports(path, source=None):
    """Names with a leading underscore that ``path`` imports from another module of the package
    (private modules such as ``_cache`` and renamings ``x as _x`` are allowed: only the imported
    name counts)."""
    out = []
    for node in ast.walk(tree(path, source)):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            out += [f"{path.relative_to(PKG)}: from {'.' * node.level}{node.module or ''} import {a.name}"
                    for a in node.names if a.name.startswith("_") and not a.name.startswith("__")
                    and not (path.parent / f"{a.name}.py").exists()]
    return out


def test_no_private_helper_is_imported_across_modules():
    """One owner per idea: a helper two modules share is part of its owner's internal API
    (a plain name, not exported), never an underscore name reached into from outside."""
    offenders = [h for p in modules() for h in _private_imports(p)]
    assert offenders == [], "\n".join(offenders)
    # the scan sees such an import when there is one (a source text, nothing written into the package)
    probe = PKG / "analysis" / "_probe.py"
    assert _private_imports(probe, "from .floquet import _grid_block\n") == [
        "analysis/_probe.py: from .floquet import _grid_block"]
