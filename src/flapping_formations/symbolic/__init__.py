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
- :mod:`~flapping_formations.symbolic.fleets` -- beyond the paper: separation-preserving flapping of
  flyers of unequal mass and its existence bound (names prefixed ``fleet_``).

Use :func:`numeric` to get the lambdified version of a derived expression.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import json
import pickle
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
_SUBMODULES = ("fleets", "solo", "separation", "stability", "chains", "drag")


@lru_cache(maxsize=None)
def _source_key(name: str) -> str:
    """Cache key of artifact ``name``: the SymPy version and every file of this package."""
    from ..numerics import cache as _cache
    # the derivations take the model's laws from model/equations.py, so its source is part of the key
    files = list(Path(__file__).parent.glob("*.py")) + [Path(__file__).parent.parent / "model" / "equations.py"]
    return _cache.key(name, files, sp.__version__)


def _pickled(value):
    try:
        return pickle.dumps(value)
    except Exception:  # not picklable: kept in memory only
        return None


def derivation(func):
    """Cache a zero-argument derivation: in memory always, and on disk when asked.

    With the disk cache on (``flapping_formations.numerics.cache``; the book build turns it on)
    the result is stored keyed by the SymPy version and every file of this package, so each
    derivation runs once per source version across all chapters; entries are verified
    before they are unpickled.  The test suite leaves it off: CI always derives afresh.
    """
    @functools.wraps(func)
    def wrapper():
        if not wrapper.cache:
            from ..numerics import cache as _cache
            wrapper.cache.append(_cache.cached("symbolic", _source_key(f"{func.__module__}.{func.__qualname__}"),
                                               func, _pickled, _load))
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


def _load(data: bytes):
    """Unpickle derived SymPy objects exactly as they were derived.

    A pickled expression is rebuilt by calling its constructors, which normally evaluate
    again: that re-runs assumption queries (slow) and can rewrite the expression (for
    example ``re(a + b)`` split into parts), so the cached and the freshly derived forms
    would differ.  Rebuilding with evaluation off gives back the derived trees unchanged;
    the constructor cache filled meanwhile holds unevaluated results, so it is cleared.
    """
    from sympy.core.cache import clear_cache
    try:
        with sp.evaluate(False):
            return pickle.loads(data)
    finally:
        clear_cache()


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

    Submodules are derived in order until the name is found, so asking for a solo-flyer
    formula never pays for the (slower) stability derivations.
    """
    for m in _submodules():
        recs = m.derived()
        if name in recs:
            return recs[name]
    raise KeyError(f"no derived expression called {name!r}; known: {sorted(registry())}")


@lru_cache(maxsize=1)
def _numpy_namespace() -> dict:
    """The globals lambdify gives a ``modules="numpy"`` function (the same for every expression)."""
    return dict(sp.lambdify([], 0, modules="numpy").__globals__)


def _lambdified(name: str):
    rec = derived(name)
    f = sp.lambdify(rec.args, rec.expr, modules="numpy")
    return f, [str(a) for a in rec.args], rec.description


@lru_cache(maxsize=None)
def numeric(name: str):
    """The NumPy function of derived expression ``name`` (arguments in ``derived(name).args``).

    With the disk cache on (see :func:`derivation`) the generated source of the function is
    kept too (verified before it is compiled), so a later process compiles it again without
    rebuilding any SymPy expression (unpickling SymPy trees re-runs their assumption
    queries, which costs more than deriving the small ones).  Only functions whose code
    refers to nothing but lambdify's standard NumPy namespace are kept that way.
    """
    from ..numerics import cache as _cache

    def encode(result):
        f, args, description = result
        if not all(n in _numpy_namespace() for n in f.__code__.co_names):
            return None
        return json.dumps({"function": f.__name__, "args": args, "description": description,
                           "source": inspect.getsource(f)}).encode()

    def decode(payload):
        meta = json.loads(payload)
        namespace = dict(_numpy_namespace())
        exec(compile(meta["source"], f"<flapping_formations.symbolic.numeric {name}>", "exec"), namespace)
        return namespace[meta["function"]], meta["args"], meta["description"]

    f, args, description = _cache.cached("numeric", _source_key(f"numeric.{name}"),
                                         lambda: _lambdified(name), encode, decode)
    f.__doc__ = f"{description}\n\nArguments: {', '.join(args)}"
    return f
