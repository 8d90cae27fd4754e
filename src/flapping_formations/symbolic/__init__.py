r"""Symbolic derivations (SymPy): the one place where formulas are derived.

Every asymptotic expansion and closed form used by the numerics, the chapters and the
errata is derived here from the model equations and turned into a NumPy function once,
with its arguments in a fixed, documented order.

Submodules, one per part of the paper:

- :mod:`~flapping_formations.symbolic.solo` -- the solo flyer (R, phi, A0, B, C, limits,
  composite, X1 and t2 to first order) and the non-dimensionalisation (:math:`\gamma`).
- :mod:`~flapping_formations.symbolic.separation` -- separation-preserving flapping
  (:math:`J_n`, :math:`Q_n`, transfer factors, :math:`V_n^{(1)}`).
- :mod:`~flapping_formations.symbolic.stability` -- the Hill equation, S, chi_crit and the
  equilibrium-spacing conditions.
- :mod:`~flapping_formations.symbolic.chains` -- waves along a chain: the follower's stiffness
  about its orbit and the averaged flyer-to-flyer transfer (beyond the paper).
- :mod:`~flapping_formations.symbolic.drag` -- beyond the paper: the solo flyer and the pair's
  stability for a general drag law :math:`U^\beta` (names prefixed ``drag_``).
- :mod:`~flapping_formations.symbolic.feedback` -- beyond the paper: the small-gain shift of the
  averaged flyer-to-flyer transfer under gap feedback (names prefixed ``feedback_``).
- :mod:`~flapping_formations.symbolic.fleets` -- beyond the paper: separation-preserving flapping of
  flyers of unequal mass and its existence bound (names prefixed ``fleet_``).

Use :func:`numeric` to get the lambdified version of a derived expression.
"""

from __future__ import annotations

import functools
import importlib
import json
import re
from functools import lru_cache
from pathlib import Path

import sympy as sp

# Common symbols, shared by all submodules (real and positive where the model says so).
t = sp.Symbol("t", real=True)
gamma = sp.Symbol("gamma", positive=True)
d = sp.Symbol("d", positive=True)
chi = sp.Symbol("chi", positive=True)
n = sp.Symbol("n", positive=True, integer=True)
R = sp.Symbol("R", positive=True)
phi = sp.Symbol("varphi", real=True)
Cc = sp.Symbol("C", real=True)
x = sp.Symbol("x", real=True)
omega = 4 * sp.pi   # angular frequency of the solo flyer's speed for V1 = cos(2 pi t)

# fleets first: its derivations are tiny, and derived(name) derives the submodules in order until it finds name
_SUBMODULES = ("fleets", "solo", "separation", "stability", "chains", "drag", "feedback")


@lru_cache(maxsize=None)
def _source_key(name: str) -> str:
    """Cache key of artifact ``name``: the SymPy version and every file of this package."""
    from ..numerics import cache as _cache
    # the derivations take the model's laws from model/equations.py, so its source is part of the key
    files = list(Path(__file__).parent.glob("*.py")) + [Path(__file__).parent.parent / "model" / "equations.py"]
    return _cache.key(name, files, sp.__version__)


def derivation(func):
    """Cache a zero-argument derivation: in memory always, and on disk when asked.

    With the disk cache on (``flapping_formations.numerics.cache``; the book build turns it on)
    the result is stored keyed by the SymPy version and every file of this package, so each
    derivation runs once per source version across all chapters.  An entry is data only
    (JSON: each SymPy object as a tree of class names and arguments, see ``_encode``),
    rebuilt by a walker that calls nothing but SymPy classes: no entry is ever executed.  The test
    suite leaves the cache off: CI always derives afresh.
    """
    @functools.wraps(func)
    def wrapper():
        if not wrapper.cache:
            from ..numerics import cache as _cache
            wrapper.cache.append(_cache.cached("symbolic", _source_key(f"{func.__module__}.{func.__qualname__}"),
                                               func, _encode, _decode))
        return wrapper.cache[0]

    wrapper.cache = []
    wrapper.cache_clear = wrapper.cache.clear
    return wrapper


def is_zero(expr, *, simplify: bool = True) -> bool:
    """True when ``expr`` is proved to be zero symbolically.

    Expanding (trigonometric functions included) is tried first: it is an equivalence
    transformation, so a zero there is a proof, at a fraction of the cost of ``simplify``,
    which decides the remaining cases.  With ``simplify=False`` the cheap second route is
    exponentials written out and rational functions cancelled, and False means only "not
    proved" (the errata's ``flapping_formations.errata.compare.is_zero`` then samples).
    """
    expr = sp.sympify(expr)
    if sp.expand(sp.expand_trig(expr)) == 0:
        return True
    if simplify:
        return sp.simplify(expr) == 0
    return sp.cancel(sp.expand(sp.expand(expr.rewrite(sp.exp)), power_exp=True)) == 0


# ---------------------------------------------------------------- the disk cache's data-only form
#
# A cached derivation is JSON: containers and scalars tagged by type, every SymPy object as a
# tree of lists ``[class name, arg, ...]`` made from its ``.args`` (SymPy's invariant
# ``expr.func(*expr.args) == expr``; ``srepr`` text would not do: it prints the terms of a sum
# in printing order, not in the stored one).  Nothing in an entry is ever evaluated: _rebuild
# calls only SymPy classes found by name in the ``sympy`` namespace, with rebuilt SymPy
# objects as arguments, integers as decimal strings, and a string only as the name (an
# identifier) of a Symbol, Dummy or undefined Function.  A forged entry can at worst describe
# another expression, which then fails the checks here or the caller's, and is derived afresh.

_FORMAT = 2
_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_INT = re.compile(r"-?[0-9]{1,4000}\Z")


class _NotData(ValueError):
    """A value (or cache text) outside the data-only form."""


def _assumptions(expr) -> dict:
    d = dict(expr._assumptions_orig)
    if not all(isinstance(k, str) and isinstance(v, bool) for k, v in d.items()):
        raise _NotData("assumptions that are not booleans")
    return d


def _name(name) -> str:
    if not (isinstance(name, str) and _IDENT.match(name)):
        raise _NotData(f"a name that is not a plain identifier: {name!r}")
    return name


def _sympy_class(name):
    obj = getattr(sp, _name(name), None)
    if isinstance(obj, type) and issubclass(obj, (sp.Basic, sp.MatrixBase)):
        return obj
    raise _NotData(f"{name!r} is not a SymPy class")


def _tree(expr):
    """The data-only tree of one SymPy object."""
    from sympy.core.function import AppliedUndef
    if isinstance(expr, sp.MatrixBase):
        return ["Matrix", type(expr).__name__, expr.rows, expr.cols, [_tree(e) for e in expr]]
    if isinstance(expr, sp.Dummy):
        return ["Dummy", _name(expr.name), str(expr.dummy_index), _assumptions(expr)]
    if isinstance(expr, sp.Symbol):
        if type(expr) is not sp.Symbol:
            raise _NotData(f"a symbol of class {type(expr).__name__}")
        return ["Symbol", _name(expr.name), _assumptions(expr)]
    if isinstance(expr, sp.Integer):
        return ["Integer", str(int(expr))]
    if isinstance(expr, sp.Rational):
        return ["Rational", str(expr.p), str(expr.q)]
    if getattr(sp.S, type(expr).__name__, None) is expr:        # a singleton: pi, I, 0, 1, -1, 1/2, oo
        return ["S", type(expr).__name__]
    if isinstance(expr, AppliedUndef):
        return ["Apply", _name(expr.func.__name__), [_tree(a) for a in expr.args]]
    if isinstance(expr, sp.Basic) and not expr.is_Atom and getattr(sp, type(expr).__name__, None) is type(expr):
        return [type(expr).__name__, *[_tree(a) for a in expr.args]]
    raise _NotData(f"not cacheable as data: {type(expr).__name__}")


def _rebuild(node):
    """The SymPy object of one tree made by _tree (evaluation is off while this runs)."""
    if not (isinstance(node, list) and node and isinstance(node[0], str)):
        raise _NotData("malformed expression tree")
    tag, rest = node[0], node[1:]
    if tag in ("Symbol", "Dummy"):
        name, assumptions = rest[0], rest[-1]
        if (len(rest) != (2 if tag == "Symbol" else 3) or not isinstance(assumptions, dict)
                or not all(isinstance(v, bool) for v in assumptions.values())):
            raise _NotData("malformed symbol")
        if tag == "Symbol":
            return sp.Symbol(_name(name), **assumptions)
        if not (isinstance(rest[1], str) and _INT.match(rest[1])):
            raise _NotData("malformed dummy index")
        return sp.Dummy(_name(name), dummy_index=int(rest[1]), **assumptions)
    if tag == "Integer" and len(rest) == 1 and isinstance(rest[0], str) and _INT.match(rest[0]):
        return sp.Integer(int(rest[0]))
    if tag == "Rational" and len(rest) == 2 and all(isinstance(r, str) and _INT.match(r) for r in rest):
        return sp.Rational(int(rest[0]), int(rest[1]))
    if tag == "S" and len(rest) == 1:
        obj = getattr(sp.S, _name(rest[0]), None)
        if isinstance(obj, sp.Basic) and getattr(sp.S, type(obj).__name__, None) is obj:
            return obj
        raise _NotData("not a SymPy singleton")
    if tag == "Apply" and len(rest) == 2 and isinstance(rest[1], list):
        return sp.Function(_name(rest[0]))(*[_rebuild(a) for a in rest[1]])
    if tag == "Matrix" and len(rest) == 4:
        cls, rows, cols, flat = rest
        if not (isinstance(rows, int) and isinstance(cols, int) and isinstance(flat, list)
                and 0 <= rows and 0 <= cols and rows * cols == len(flat)):
            raise _NotData("malformed matrix")
        cls = _sympy_class(cls)
        if not issubclass(cls, sp.MatrixBase):
            raise _NotData("not a matrix class")
        return cls(rows, cols, [_rebuild(e) for e in flat])
    cls = _sympy_class(tag)
    if not issubclass(cls, sp.Basic) or issubclass(cls, (sp.Atom, sp.MatrixBase)):
        raise _NotData(f"{tag!r} is not a SymPy expression class")
    return cls(*[_rebuild(a) for a in rest])


def _to_data(value):
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int):
        return {"int": str(value)}
    if isinstance(value, Derived):
        return {"Derived": [_to_data(value.name), _to_data(value.expr), _to_data(value.args),
                            _to_data(value.description), _to_data(value.domain)]}
    if isinstance(value, (sp.Basic, sp.MatrixBase)):
        return {"sympy": _tree(value)}
    if isinstance(value, (tuple, list)):
        return {type(value).__name__: [_to_data(v) for v in value]}
    if isinstance(value, dict):
        return {"dict": [[_to_data(k), _to_data(v)] for k, v in value.items()]}
    raise _NotData(f"not cacheable as data: {type(value).__name__}")


def _from_data(data):
    if data is None or isinstance(data, (bool, str)):
        return data
    if not isinstance(data, dict) or len(data) != 1:
        raise _NotData("malformed entry")
    (tag, body), = data.items()
    if tag == "int" and isinstance(body, str) and _INT.match(body):
        return int(body)
    if tag == "sympy":
        return _rebuild(body)
    if isinstance(body, list):
        if tag == "list":
            return [_from_data(v) for v in body]
        if tag == "tuple":
            return tuple(_from_data(v) for v in body)
        if tag == "dict" and all(isinstance(kv, list) and len(kv) == 2 for kv in body):
            return {_from_data(k): _from_data(v) for k, v in body}
        if tag == "Derived" and len(body) == 5:
            name, expr, args, description, domain = (_from_data(v) for v in body)
            if not (isinstance(name, str) and isinstance(description, str) and isinstance(args, tuple)
                    and isinstance(expr, sp.Basic) and all(isinstance(a, sp.Symbol) for a in args)
                    and (domain is None or isinstance(domain, sp.Basic))):
                raise _NotData("malformed Derived record")
            return Derived(name, expr, args, description, domain)
    raise _NotData(f"unknown tag {tag!r}")


def _decode(data: bytes):
    """A derivation rebuilt from its data-only cache entry exactly as it was derived (no code runs).

    SymPy constructors normally evaluate again, which re-runs assumption queries (slow) and
    can rewrite the expression (``re(a + b)`` split into parts), so the cached and the freshly
    derived forms would differ: with evaluation off the derived trees come back node for node.
    The constructor cache filled meanwhile holds unevaluated results, so it is cleared.
    """
    from sympy.core.cache import clear_cache
    try:
        with sp.evaluate(False):
            meta = json.loads(data)
            if not isinstance(meta, dict) or meta.get("format") != _FORMAT or set(meta) != {"format", "value"}:
                raise _NotData("not a derivation entry of this format")
            return _from_data(meta["value"])
    except RecursionError:
        raise _NotData("nested too deeply") from None
    finally:
        clear_cache()


def _encode(value) -> bytes | None:
    """The data-only cache entry of a derivation; ``None`` (kept in memory only) if it has no such form
    or does not come back node for node."""
    try:
        form = _to_data(value)
        data = json.dumps({"format": _FORMAT, "value": form}).encode()
        if _to_data(_decode(data)) != form:
            return None
    except (_NotData, RecursionError, TypeError, ValueError):
        return None
    return data


class Derived:
    """A derived expression with its argument order, a one-line description and, where the
    expression is real only on part of its arguments' range, that part (``domain``, a SymPy
    relation such as ``2*k > c**2``; ``None`` for everywhere)."""

    __slots__ = ("name", "expr", "args", "description", "domain")

    def __init__(self, name, expr, args, description, domain=None):
        self.name = name
        self.expr = expr
        self.args = tuple(args)
        self.description = description
        self.domain = domain

    def __repr__(self):
        return f"Derived({self.name!r}, args={[str(a) for a in self.args]})"

    def latex(self) -> str:
        return sp.latex(self.expr)


def _submodules():
    for mod in _SUBMODULES:
        try:
            yield importlib.import_module(f"{__name__}.{mod}")
        except ModuleNotFoundError as exc:  # a part of the paper not yet derived
            if exc.name != f"{__name__}.{mod}":
                raise


def registry() -> dict[str, Derived]:
    """All derived expressions, by name (derivations run once per process and are cached)."""
    out = {}
    for m in _submodules():
        out.update(m.derived())
    return out


def derived(name: str) -> Derived:
    """The :class:`Derived` record called ``name``.

    A submodule that lists its names in ``NAMES`` is asked directly (a chain or feedback
    formula never pays for the stability and drag derivations ahead of it); otherwise the
    submodules are derived in order until the name is found, so asking for a solo-flyer
    formula never pays for the (slower) stability derivations.
    """
    if not isinstance(name, str):
        raise UnknownExpression(f"name must be the name (a str) of a derived expression; got {name!r}")
    for m in _submodules():
        if name in getattr(m, "NAMES", ()):
            return m.derived()[name]
    for m in _submodules():
        recs = m.derived()
        if name in recs:
            return recs[name]
    raise UnknownExpression(f"name must be a derived expression; no derived expression called {name!r}; known: "
                            f"{sorted(registry())}")


class UnknownExpression(KeyError, ValueError):
    """No derived expression of that name (a ``KeyError`` of the registry and a ``ValueError`` of the argument)."""

    def __str__(self):
        return str(self.args[0])


def _lambdified(name: str):
    rec = derived(name)
    f = sp.lambdify(rec.args, rec.expr, modules="numpy")
    return f, [str(a) for a in rec.args], rec.description


def numeric(name: str):
    """The NumPy function of derived expression ``name`` (arguments in ``derived(name).args``).

    Always lambdified in this process from the derived expression (which the disk cache of
    :func:`derivation` may supply as data): generated code is never stored, so no cache file
    is ever compiled.  Rebuilding the expressions from the cache costs about 0.2 s for all of
    them, lambdifying all 74 about 3 s.
    """
    if not isinstance(name, str):
        raise UnknownExpression(f"name must be the name (a str) of a derived expression; got {name!r}")
    return _numeric(name)


@lru_cache(maxsize=None)
def _numeric(name: str):
    """:func:`numeric`, lambdified once per name."""
    f, args, description = _lambdified(name)
    f.__doc__ = f"{description}\n\nArguments: {', '.join(args)}"
    return f
