r"""Numbers and formulas in the errata's sentences: Markdown with ``$...$`` TeX, never program output.

Every text field of a check (claim, why, route, evidence, correction) is written for a reader:
words, and mathematics in TeX between dollars.  These helpers put computed values into such
sentences: a SymPy expression (:func:`tex`), a real number in decimal or scientific notation
(:func:`num`), a complex number (:func:`cnum`), a list of numbers (:func:`nums`).

>>> num(1.24e-3, ".2e")
'$1.24\\times10^{-3}$'
>>> num(0.0, ".0e")
'$0$'
>>> cnum(-0.44823 + 0.149941j, 4)
'$-0.4482+0.1499\\,i$'
"""

from __future__ import annotations

import re

import sympy as sp

__all__ = ["tex", "num", "cnum", "nums"]

_E = re.compile(r"^([-+]?\d+(?:\.\d+)?)e([-+]\d+)$")


def _tex_number(text: str) -> str:
    m = _E.match(text)
    if not m:
        return text
    mant, exp = m.group(1), int(m.group(2))
    if float(mant) == 0:
        return "0"
    if exp == 0:
        return mant
    return (rf"10^{{{exp}}}" if mant in ("1", "+1") else rf"{mant}\times10^{{{exp}}}")


def num(x, spec: str = ".3g", *, dollars: bool = True) -> str:
    """``x`` formatted with ``spec`` (a Python format), e-notation as a power of ten, as inline maths."""
    text = _tex_number(format(float(x), spec))
    return f"${text}$" if dollars else text


def nums(values, spec: str = ".3g") -> str:
    """A comma-separated list of numbers, each as inline maths."""
    return ", ".join(num(v, spec) for v in values)


def cnum(z, digits: int = 4) -> str:
    r"""A complex number as ``$a\pm b\,i$`` with ``digits`` decimals."""
    z = complex(z)
    sign = "-" if z.imag < 0 else "+"
    return f"${z.real:.{digits}f}{sign}{abs(z.imag):.{digits}f}\\,i$"


def tex(expr, **kwargs) -> str:
    """A SymPy expression as inline maths."""
    return f"${sp.latex(expr, **kwargs)}$"
