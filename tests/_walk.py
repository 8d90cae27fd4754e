"""The package's modules as syntax trees, for the tests that read its code (test_one_engine.py,
test_model_layer.py): which modules, how each is parsed, how a node is named and reported."""

import ast
import warnings
from pathlib import Path

import flapping_formations

PKG = Path(flapping_formations.__file__).parent


def modules(where=None):
    """Every module of the package, sorted; with ``where(relative_path) -> bool`` only those it accepts."""
    return sorted(p for p in PKG.rglob("*.py") if where is None or where(p.relative_to(PKG)))


def tree(path, source=None):
    """The syntax tree of a module (or of ``source``), without the module's own escape-sequence or
    deprecation warnings (they are not the reading test's)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SyntaxWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        return ast.parse(path.read_text() if source is None else source)


def name(node):
    """The last name of a Name, Attribute or Call's function (``np.exp`` -> ``exp``), else ''."""
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Attribute):
        return node.attr
    return node.id if isinstance(node, ast.Name) else ""


def where(path):
    """A module's path inside the package, as the findings name it."""
    return str(path.relative_to(PKG))


def finding(where_, node, what):
    """``module:line: what: code`` (the code cut at 80 characters)."""
    return f"{where_}:{node.lineno}: {what}: {ast.unparse(node)[:80]}"
