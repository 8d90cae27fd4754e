"""Parameters and provenance as JSON values: the one conversion the sweeps' keys and the figures'
provenance files share."""

from __future__ import annotations

import numpy as np


def jsonable(obj, *, strict: bool = True, array_limit: int | None = None):
    """``obj`` as plain JSON values: dicts (keys as strings), lists, numbers, strings, booleans, None.

    NumPy scalars become Python numbers and arrays lists; with ``array_limit`` an array of more
    elements is summarised as ``"array(shape=...)"``.  Anything else raises ``ValueError`` when
    ``strict`` (a sweep's parameters are hashed, so a value without a faithful JSON form must not
    pass), and is written as its ``repr`` otherwise (provenance, which is read, not hashed).
    """
    def conv(v):
        if isinstance(v, dict):
            return {str(k): conv(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        if isinstance(v, np.ndarray):
            if array_limit is not None and v.size > array_limit:
                return f"array(shape={v.shape})"
            return conv(v.tolist())
        if isinstance(v, (np.integer, np.floating, np.bool_)):
            return v.item()
        if isinstance(v, (bool, int, float, str)) or v is None:
            return v
        if strict:
            raise ValueError(f"sweep parameters must be numbers, strings, booleans, None or lists/dicts of them "
                             f"(they are hashed and saved as JSON); got {type(v).__name__}: {v!r}")
        return repr(v)
    return conv(obj)
