"""Checked claims: the list of statements a chapter makes, each with its evidence and verdict.

Every chapter ends with such a list.  A claim is either a statement checked by a boolean test
(``holds``) or a number compared with a reference from a second route (``close``: value,
reference, tolerance; the numbers written as :func:`.figures.number` writes them, never in
e-notation).  The list renders itself as a Markdown table (a notebook shows it when it
is the last expression of a cell), with every ``|`` of a cell escaped so that maths such as
``$|\\mu|$`` stays inside its cell.  A claim whose value or reference is not finite never holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .figures import number

__all__ = ["Claim", "Claims"]


@dataclass(frozen=True)
class Claim:
    """One checked statement: ``text``, its verdict ``holds`` and the ``evidence`` shown beside it;
    for a numerical comparison also ``value``, ``reference`` and the tolerance ``rtol``/``atol``."""

    text: str
    holds: bool
    evidence: str
    value: float | None = None
    reference: float | None = None
    rtol: float = 0.0
    atol: float = 0.0


def _cell(text: str) -> str:
    """``text`` as one Markdown table cell: pipes escaped, line breaks folded."""
    return " ".join(str(text).split()).replace("|", r"\|")


def _number(x: float, digits: int = 10) -> str:
    """``x`` for a cell: ``digits`` significant digits, small or large numbers as ``$1.2\\times10^{-7}$``."""
    return number(x, digits) if math.isfinite(x) else str(x)


class Claims:
    """The checked claims of one chapter, in the order they are made.

    >>> c = Claims()
    >>> c.holds("two is even", 2 % 2 == 0, "2 mod 2 = 0")
    True
    >>> c.close("pi to three digits", 3.14159, 3.142, rtol=1e-3)
    True
    >>> c.all_hold
    True
    """

    def __init__(self):
        self.items: list[Claim] = []

    def holds(self, text: str, holds, evidence: str) -> bool:
        """Record ``text`` with the verdict ``bool(holds)``; return the verdict."""
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"text must be a non-empty string; got {text!r}")
        verdict = bool(holds)
        self.items.append(Claim(text, verdict, str(evidence)))
        return verdict

    __call__ = holds

    def close(self, text: str, value, reference, *, rtol: float = 0.0, atol: float = 0.0,
              evidence: str = "") -> bool:
        """Record that ``value`` agrees with ``reference`` (from a second route) within
        ``atol + rtol·|reference|``; a non-finite value or reference fails.  Return the verdict."""
        for name, tol in (("rtol", rtol), ("atol", atol)):
            if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol >= 0):
                raise ValueError(f"{name} must be a finite number >= 0; got {tol!r}")
        if rtol == 0 and atol == 0:
            raise ValueError("close needs a tolerance: rtol > 0 or atol > 0")
        v, r = float(value), float(reference)
        ok = math.isfinite(v) and math.isfinite(r) and abs(v - r) <= atol + rtol * abs(r)
        tol = " + ".join(s for s in (_number(atol, 3) if atol else "", f"{_number(rtol, 3)}·|ref|" if rtol else "") if s)
        shown = f"{_number(v)} against {_number(r)} (tolerance {tol})"
        if evidence:
            shown = f"{evidence}: {shown}"
        self.items.append(Claim(text, bool(ok), shown, v, r, float(rtol), float(atol)))
        return bool(ok)

    @property
    def all_hold(self) -> bool:
        """Whether every recorded claim holds."""
        return all(c.holds for c in self.items)

    @property
    def failed(self) -> list[Claim]:
        """The claims that do not hold."""
        return [c for c in self.items if not c.holds]

    def __len__(self) -> int:
        return len(self.items)

    def __iter__(self):
        return iter(self.items)

    def table(self) -> str:
        """The claims as a Markdown table: claim, verdict, evidence."""
        rows = ["| claim | verdict | evidence |", "|---|---|---|"]
        for c in self.items:
            rows.append(f"| {_cell(c.text)} | {'holds' if c.holds else '**fails**'} | {_cell(c.evidence)} |")
        return "\n".join(rows)

    def _repr_markdown_(self) -> str:
        return self.table()
