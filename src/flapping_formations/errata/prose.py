r"""Numbers and formulas in the errata's sentences: Markdown with ``$...$`` TeX, never program output.

Every text field of a check (claim, why, route, evidence, correction) is written for a reader:
words, and mathematics in TeX between dollars.  These helpers put computed values into such
sentences: a SymPy expression (:func:`tex`), a real number in decimal or scientific notation
(:func:`num`), a complex number (:func:`cnum`), a list of numbers (:func:`nums`).  A formula too
long for the page column is broken over aligned rows (:func:`broken`): MathJax does not break
a display formula, so it would have to scroll.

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

__all__ = ["tex", "num", "cnum", "nums", "broken", "visible_length"]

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


_BREAK_BEFORE = ("\\cos", "\\sin", "\\exp", "\\sum", "\\tan", "\\log")
_TOKEN = re.compile(r"\\(?:[A-Za-z]+|.)|.", re.S)


def visible_length(tex: str) -> int:
    """Rough printed width of a TeX formula, in characters: a command prints about one glyph."""
    return len(re.sub(r"[{}^_\s]", "", re.sub(r"\\[A-Za-z]+", "x", str(tex))))


def _cuts(tex: str):
    """Where ``tex`` may be broken: (index, sign) after its first top-level ``=``, before a binary
    ``+``/``-`` outside braces and parentheses (``"+"``) or before a function of a product outside
    braces, parentheses and brackets (``"*"``)."""
    brace = paren = bracket = 0
    rel, prev, out = None, "", []
    for m in _TOKEN.finditer(tex):
        tok, i = m.group(0), m.start()
        if tok in ("{", "}"):
            brace += 1 if tok == "{" else -1
        elif tok in ("(", ")"):
            paren += 1 if tok == "(" else -1
        elif tok in ("[", "]"):
            bracket += 1 if tok == "[" else -1
        elif brace == 0 and paren == 0:
            if tok == "=" and rel is None:
                rel = i
            elif rel is not None and tok in "+-" and prev not in ("=", "(", "[", "{", "^", "_", ",", "&"):
                out.append((i, "+"))
            elif rel is not None and bracket == 0 and tok in _BREAK_BEFORE and prev not in ("=", "-", "+"):
                out.append((i, "*"))
        if not tok.isspace():
            prev = tok
    return rel, out


def broken(tex: str, width: int = 44) -> str:
    r"""A display formula that fits the page column: ``tex`` itself when it is short enough, else its
    right-hand side broken over rows aligned at the first ``=``, each about ``width`` visible
    characters at most.

    A row is broken before a ``+`` or ``-`` outside braces and parentheses, or before a function
    (``\cos``, ``\sin``, ``\sum``, ...) of a top-level product, whose row then starts with ``\times``.
    A formula with ``\left``/``\right`` (which cannot span rows), an environment of its own, or
    nowhere to break is returned unchanged.

    >>> print(broken("y=a+b", 3))
    \begin{aligned}y&=a\\&\quad+b\end{aligned}
    """
    if not isinstance(tex, str):
        raise ValueError(f"tex must be a string of TeX; got {tex!r}")
    if isinstance(width, bool) or not isinstance(width, int) or width < 1:
        raise ValueError(f"width must be an integer number of characters >= 1; got {width!r}")
    if visible_length(tex) <= width or re.search(r"\\(?:left|right|begin)(?![A-Za-z])", tex):
        return tex
    rel, cuts = _cuts(tex)
    if rel is None or not cuts:
        return tex
    lhs = tex[:rel]
    bounds = [rel + 1] + [i for i, _ in cuts] + [len(tex)]
    signs = [""] + ["\\times" if kind == "*" else "" for _, kind in cuts]
    rows, budget = [], width - visible_length(lhs)
    for k in range(len(bounds) - 1):
        piece = tex[bounds[k]:bounds[k + 1]]
        if rows and visible_length(rows[-1] + piece) <= budget:
            rows[-1] += piece
        else:
            if rows:
                budget = width
            rows.append(signs[k] + piece)
    return r"\begin{aligned}" + lhs + "&=" + r"\\&\quad".join(rows) + r"\end{aligned}"
