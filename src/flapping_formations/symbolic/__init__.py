r"""Symbolic derivations (SymPy): the one place where formulas are derived.

Every asymptotic expansion and closed form used by the numerics, the chapters and the
errata is derived here from the model equations and turned into a NumPy function once,
with its arguments in a fixed, documented order.

Submodules, one per part of the paper:

- :mod:`~flapping_formations.symbolic.solo` -- the solo flyer (R, phi, A0, B, C, limits,
  composite, X1 and t2 to first order) and the non-dimensionalisation (gamma).
- :mod:`~flapping_formations.symbolic.separation` -- separation-preserving flapping
  (J_n, Q_n, transfer factors, V_n^(1)).
- :mod:`~flapping_formations.symbolic.stability` -- the Hill equation, S, chi_crit and the
  equilibrium-spacing conditions.
- :mod:`~flapping_formations.symbolic.drag` -- beyond the paper: the solo flyer and the pair's
  stability for a general drag law :math:`U^\beta` (names prefixed ``drag_``).

Use :func:`numeric` to get the lambdified version of a derived expression.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import inspect
import json
import os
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

_SUBMODULES = ("solo", "separation", "stability", "drag")
CACHE_ENV = "FLAPPING_FORMATIONS_SYMBOLIC_CACHE"


@lru_cache(maxsize=1)
def _source_key() -> str:
    h = hashlib.sha256(sp.__version__.encode())
    for f in sorted(Path(__file__).parent.glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:20]


def derivation(func):
    """Cache a zero-argument derivation: in memory always, and on disk when asked.

    When the environment variable ``FLAPPING_FORMATIONS_SYMBOLIC_CACHE`` names a folder
    (the book build sets it), the result is pickled there, keyed by the SymPy version and a
    hash of every file of this package, so each derivation runs once per source version
    across all chapters.  The test suite does not set it: CI always derives afresh.
    """
    @functools.wraps(func)
    def wrapper():
        if wrapper.cache:
            return wrapper.cache[0]
        folder = os.environ.get(CACHE_ENV)
        if not folder:
            wrapper.cache.append(func())
            return wrapper.cache[0]
        import fcntl
        path = Path(folder) / f"{func.__module__}.{func.__qualname__}-{_source_key()}.pkl"
        path.parent.mkdir(parents=True, exist_ok=True)
        # one process derives, concurrent chapters wait for it instead of deriving the same thing
        with open(path.with_suffix(".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if path.exists():
                try:
                    wrapper.cache.append(_load(path.read_bytes()))
                    return wrapper.cache[0]
                except Exception:  # unreadable cache entry: derive again
                    pass
            value = func()
            wrapper.cache.append(value)
            try:
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_bytes(pickle.dumps(value))
                tmp.replace(path)
            except Exception:  # caching is an optimisation only
                pass
        return value

    wrapper.cache = []
    wrapper.cache_clear = wrapper.cache.clear
    return wrapper


def is_zero(expr) -> bool:
    """True when ``expr`` simplifies to zero.

    Expanding (trigonometric functions included) is tried first: it is an equivalence
    transformation, so a zero there is a proof, at a fraction of the cost of ``simplify``,
    which decides every other case exactly as before.
    """
    expr = sp.sympify(expr)
    if sp.expand(sp.expand_trig(expr)) == 0:
        return True
    return sp.simplify(expr) == 0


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
    """A derived expression with its argument order and a one-line description."""

    __slots__ = ("name", "expr", "args", "description")

    def __init__(self, name, expr, args, description):
        self.name = name
        self.expr = expr
        self.args = tuple(args)
        self.description = description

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
    kept too, so a later process compiles it again without rebuilding any SymPy expression
    (unpickling SymPy trees re-runs their assumption queries, which costs more than deriving
    the small ones).  Only functions whose code refers to nothing but lambdify's standard
    NumPy namespace are kept that way.
    """
    folder = os.environ.get(CACHE_ENV)
    path = Path(folder) / f"numeric.{name}-{_source_key()}.py" if folder else None
    if path is not None and path.exists():
        try:
            text = path.read_text()
            head, src = text.split("\n", 1)
            meta = json.loads(head[2:])
            namespace = dict(_numpy_namespace())
            exec(compile(src, f"<flapping_formations.symbolic.numeric {name}>", "exec"), namespace)
            f = namespace[meta["function"]]
            args, description = meta["args"], meta["description"]
        except Exception:  # unreadable entry: lambdify again
            f, args, description = _lambdified(name)
    else:
        f, args, description = _lambdified(name)
        if path is not None and all(n in _numpy_namespace() for n in f.__code__.co_names):
            try:
                meta = {"function": f.__name__, "args": args, "description": description}
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp.write_text("# " + json.dumps(meta) + "\n" + inspect.getsource(f))
                tmp.replace(path)
            except Exception:  # caching is an optimisation only
                pass
    f.__doc__ = f"{description}\n\nArguments: {', '.join(args)}"
    return f
