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

__all__ = ["tex", "num", "cnum", "nums", "broken", "visible_length", "inline_or_display", "plain", "prose_math",
           "LONG_INLINE"]

LONG_INLINE = 60   # visible characters of an inline formula beyond which it is set on its own line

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


# ------------------------------------------------------------------ ASCII mathematics and words as Markdown

_GREEK = "Delta|gamma|sigma|epsilon|varphi|omega|theta|zeta|iota|beta|rho|chi|tau|phi|mu|pi"
_GREEK_RE = re.compile(rf"(?<![A-Za-z\\])({_GREEK})(?![A-Za-z])")
_FUNC_RE = re.compile(r"(?<![A-Za-z\\])(exp|cosh|sinh|tanh|cos|sin|cot|log|arg|sqrt|Abs)\(")
_E_NUM = re.compile(r"(?<![\w.])([-+]?\d+(?:\.\d+)?)[eE]([-+]?\d+)\b")
_CODE = re.compile(r"[a-z][a-z0-9]*(?:_[a-z0-9]+)+(?:\(\))?")
_MATHY = re.compile(rf"[*^~|]|(?<![A-Za-z\\])(?:{_GREEK})(?![A-Za-z])|(?<![A-Za-z])(?:exp|cosh|sinh|tanh|cos|sin|cot|log|"
                    rf"sqrt|Abs)\(|(?<![\w.])\d+(?:\.\d+)?[eE][-+]?\d+\b|[A-Za-z]_\w|\boo\b")


def _to_tex(tok: str) -> str:
    """One token of ASCII mathematics (SymPy's sstr, or the evidence's shorthand) as TeX."""
    t = tok.replace("**", "^")
    t = re.sub(r"\^\(([^()]*)\)", r"^{(\1)}", t)
    t = re.sub(r"(?<![\w*])([dU])\*(?=\()", r"\1^*", t)   # d*(chi): the paper's starred d*, U* as a function
    t = re.sub(r"(\w)\*(?![\w(*])", r"\1^*", t)          # d*, U*: a starred symbol
    t = re.sub(r"(?<!\^)\*", r"\\,", t)                 # a product (not the star of d^*)
    t = _E_NUM.sub(lambda m: rf"{m.group(1)}\times10^{{{int(m.group(2))}}}", t)
    t = re.sub(r"(\w)~", r"\\tilde{\1}", t)
    t = re.sub(r"_inf\b", r"_\\infty", t)
    t = re.sub(r"\boo\b", r"\\infty", t)
    t = _FUNC_RE.sub(lambda m: (r"\operatorname{%s}(" % m.group(1)) if m.group(1) in ("sqrt", "Abs")
                     else "\\" + m.group(1) + "(", t)
    t = _GREEK_RE.sub(lambda m: "\\" + ("varphi" if m.group(1) == "phi" else m.group(1)) + " ", t)
    t = re.sub(r"_([A-Za-z]{2,})", r"_{\\mathrm{\1}}", t)
    return t.replace("|", r"\vert ").replace("%", r"\%").replace("#", r"\#")


def _mathy(core: str) -> bool:
    if _CODE.fullmatch(core) and not _GREEK_RE.match(core) and max(map(len, core.split("_"))) >= 4:
        return False
    return bool(_MATHY.search(core))


def _prose_part(text: str) -> str:
    """Text without $math$: tokens of ASCII mathematics become inline math, code names become code."""
    out, pieces = [], re.split(r"(\s+)", text)
    i = 0
    while i < len(pieces):
        tok = pieces[i]
        m = re.fullmatch(r"([(\"']*)(.*?)([),.;:\"']*)", tok, re.S)
        lead, core, trail = m.groups() if m else ("", tok, "")
        if core and _CODE.fullmatch(core) and not _GREEK_RE.match(core) and max(map(len, core.split("_"))) >= 4:
            out.append(f"{lead}`{core}`{trail}")
        elif core and _mathy(core):
            span = core
            # keep braces balanced inside one math span: absorb the following tokens until they close
            while span.count("{") > span.count("}") and i + 2 < len(pieces):
                span += pieces[i + 1] + pieces[i + 2]
                i += 2
                m2 = re.fullmatch(r"(.*?)([),.;:\"']*)", span, re.S)
                span, trail = m2.groups()
            # closing parentheses the span opened belong to it, not to the prose: cos(4*pi*d*)
            while trail.startswith(")") and span.count("(") > span.count(")"):
                span, trail = span + ")", trail[1:]
            while lead.endswith("(") and lead.count("(") and span.count(")") > span.count("("):
                span, lead = "(" + span, lead[:-1]
            out.append(f"{lead}${_to_tex(span)}${trail}")
        else:
            out.append(tok.replace("*", r"\*").replace("_", r"\_"))
        i += 1
    return "".join(out)


def plain(text: str) -> str:
    """Plain text (with optional TeX between dollar signs) as Markdown, its ASCII mathematics typeset (the prose shows no ``pi*rho``,
    no ``gamma``, no ``1e-03``): Greek names, products, powers, functions and e-notation become inline math,
    package names become code."""
    parts = text.split("$")
    return "".join(_inline_or_display(p) if i % 2 else _prose_part(p) for i, p in enumerate(parts))


def inline_or_display(tex: str) -> str:
    """``$tex$``, or a display formula (:func:`broken` over aligned rows) when it is too long for a line:
    MathJax does not break inline maths, so a long ``$...$`` would run out of the column."""
    return f"\n\n$${broken(tex)}$$\n\n" if visible_length(tex) > LONG_INLINE else f"${tex}$"


def _inline_or_display(tex: str) -> str:
    # a formula with a bar |x| stays inline: a table cell (where these texts go) escapes its bars
    return f"${tex}$" if "|" in tex else inline_or_display(tex)


def prose_math(tex: str) -> str:
    r"""MyST prose for a TeX statement that mixes formulas and words (``\text{...}``).

    MathJax cannot break a formula across lines, so one long ``$...$`` would run out of the
    column; the statement is split at its top-level ``\text{...}`` pieces into formulas and
    plain words: ``a<b\text{ for }d>0`` becomes ``$a<b$ for $d>0$``.
    """
    out, math, i, depth = [], [], 0, 0

    def flush():
        chunk = re.sub(r"^(?:\\[ ,;:!]|\\q?quad\b|\s)+|(?:\\[ ,;:!]|\\q?quad\b|\s)+$", "", "".join(math))
        math.clear()
        if chunk:
            out.append(_inline_or_display(chunk))

    while i < len(tex):
        if depth == 0 and tex.startswith("\\text{", i):
            j, d = i + len("\\text{"), 1
            while j < len(tex) and d:
                d += {"{": 1, "}": -1}.get(tex[j], 0)
                j += 1
            flush()
            out.append(tex[i + len("\\text{"):j - 1])
            i = j
            continue
        ch = tex[i]
        if ch == "\\" and i + 1 < len(tex):
            math.append(tex[i:i + 2])
            i += 2
            continue
        depth += {"{": 1, "}": -1}.get(ch, 0)
        math.append(ch)
        i += 1
    flush()
    # words on one line; a display formula keeps the blank lines that make it a display
    return " ".join(piece if piece.startswith("\n\n$$") else " ".join(piece.split())
                    for piece in out if piece.strip())
