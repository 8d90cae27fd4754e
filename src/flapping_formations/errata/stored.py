"""The errata checks kept in the package's disk cache as JSON data, never a pickle.

:func:`cached_checks` computes :func:`~flapping_formations.errata.all_checks` once per content of
the files given (the package's sources and the lock): the book's pages that show the checks (the
index, the errata, the reproduction report) share one computation, a second caller waiting for the
first.  The entry is JSON (:func:`checks_to_json`), read back field by field
(:func:`checks_from_json`): nothing read from it is executed.
"""

from __future__ import annotations

import json

from ..numerics import cache as _cache
from .registry import Check

_CHECK_TEXT = ("key", "where", "claim", "verdict", "corrected", "evidence", "chapter", "why", "route")


def cached_checks(files):
    """``all_checks()``, cached under a key of ``files`` (computed afresh when the cache is off)."""
    def compute():
        from . import all_checks
        return all_checks()

    return _cache.cached("errata", _cache.key("errata.all_checks", files), compute, checks_to_json, checks_from_json)


class _NotData(ValueError):
    pass


def _number_to_data(v):
    """A value of ``Check.numbers`` as tagged JSON (numbers, text, booleans, None, lists, tuples, dicts of them)."""
    import numpy as np
    if type(v) in (np.float64, np.int64, np.bool_):        # kept as NumPy scalars, as computed
        return {type(v).__name__: _number_to_data(v.item())}
    if isinstance(v, (bool, np.bool_)):
        return {"bool": bool(v)}
    if isinstance(v, (int, np.integer)):
        return {"int": int(v)}
    if isinstance(v, (float, np.floating)):
        return {"float": repr(float(v))}
    if isinstance(v, str) or v is None:
        return v
    if isinstance(v, (list, tuple)):
        return {type(v).__name__: [_number_to_data(x) for x in v]}
    if isinstance(v, dict):
        return {"dict": [[_number_to_data(k), _number_to_data(x)] for k, x in v.items()]}
    raise _NotData(type(v).__name__)


def _number_from_data(d):
    if isinstance(d, str) or d is None:
        return d
    if not isinstance(d, dict) or len(d) != 1:
        raise _NotData("malformed number")
    (tag, body), = d.items()
    if tag in ("float64", "int64", "bool_"):
        import numpy as np
        value = _number_from_data(body)
        want = {"float64": float, "int64": int, "bool_": bool}[tag]
        if type(value) is not want:
            raise _NotData(f"malformed {tag}")
        return getattr(np, tag)(value)
    if tag == "bool" and isinstance(body, bool):
        return body
    if tag == "int" and isinstance(body, int) and not isinstance(body, bool):
        return body
    if tag == "float" and isinstance(body, str):
        return float(body)          # float() parses text only ('nan', 'inf' included)
    if tag in ("list", "tuple") and isinstance(body, list):
        items = [_number_from_data(x) for x in body]
        return items if tag == "list" else tuple(items)
    if tag == "dict" and isinstance(body, list) and all(isinstance(kv, list) and len(kv) == 2 for kv in body):
        return {_number_from_data(k): _number_from_data(x) for k, x in body}
    raise _NotData(f"unknown tag {tag!r}")


def checks_to_json(checks) -> bytes | None:
    """The errata checks as JSON (``None``: a value that is not plain data, kept in memory only)."""
    try:
        rows = [{**{f: getattr(c, f) for f in _CHECK_TEXT}, "numbers": _number_to_data(dict(c.numbers))}
                for c in checks]
    except _NotData:
        return None
    if not all(isinstance(r[f], str) for r in rows for f in _CHECK_TEXT):
        return None
    return json.dumps({"checks": rows}).encode()


def checks_from_json(payload: bytes) -> list:
    """The checks of :func:`checks_to_json`, each field checked (``Check`` validates the verdict)."""
    rows = json.loads(payload)["checks"]
    out = []
    for r in rows:
        if not (isinstance(r, dict) and set(r) == set(_CHECK_TEXT) | {"numbers"}
                and all(isinstance(r[f], str) for f in _CHECK_TEXT)):
            raise _NotData("malformed check")
        numbers = _number_from_data(r["numbers"])
        if not isinstance(numbers, dict):
            raise _NotData("malformed numbers")
        out.append(Check(**{f: r[f] for f in _CHECK_TEXT}, numbers=numbers))
    return out


