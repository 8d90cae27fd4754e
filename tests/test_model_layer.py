"""The model lives in one module: the drag exponent, thrust law, drag law and wake kernel are written only in model/equations.py.

The package's code (docstrings, comments and strings excluded) is scanned token by token; the
same scan applied to model/equations.py must find what it forbids elsewhere, so the test can fail.
"""

import io
import re
import tokenize
from pathlib import Path

import flapping_formations

PKG = Path(flapping_formations.__file__).parent
MODEL = PKG / "model" / "equations.py"

# what writes the model by hand, on the code of one line (strings and comments removed)
PATTERNS = {
    "drag exponent 3/2": re.compile(r"\*\* *\(?1\.5|\*\* *(sp\.)?Rational\(3, *2\)|1\.5 \* (\w+ \* )?(np|math)\.sqrt"),
    "drag law": re.compile(r"([A-Za-z_]\w*) \* (np|math)\.sqrt\(((np\.)?abs\()?\1\)?\)|abs\(\w+\) *\*\*"),
    "thrust law 2B^2": re.compile(r"(?<![\w.*])2(\.0)? \* (\w+) \* \2\b|(?<![\w.*] )(?<![\w.*])2(\.0)? \* \w+ ?\*\* ?2\b"),
    "wake kernel": re.compile(r"exp\(\s*-\s*[\w.(),= \[\]:]*?/ *(self\.)?chi\b|exp\(\(\w+ - \w+\) */ *chi"),
}


def code_lines(path):
    """Each line's code with string literals and comments blanked (docstrings included)."""
    src = path.read_text()
    lines = src.splitlines()
    out = [list(line) for line in lines]
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type in (tokenize.STRING, tokenize.COMMENT) or tok.type == getattr(tokenize, "FSTRING_MIDDLE", -1):
            (r0, c0), (r1, c1) = tok.start, tok.end
            for r in range(r0, r1 + 1):
                a = c0 if r == r0 else 0
                b = c1 if r == r1 else len(out[r - 1])
                for c in range(a, b):
                    out[r - 1][c] = " "
    return ["".join(chars) for chars in out]


# the symbolic closed forms and the errata's printed forms (results such as S = sigma e^{-d/chi}[...])
# legitimately contain e^{-d/chi};
# their kernel *definitions* come from model.py like everybody else's
NUMERIC_ONLY = {"wake kernel"}


def hits(path):
    found = []
    symbolic = {"symbolic", "errata"} & set(path.relative_to(PKG).parts)
    for i, line in enumerate(code_lines(path), start=1):
        for what, pat in PATTERNS.items():
            if symbolic and what in NUMERIC_ONLY:
                continue
            if pat.search(line):
                found.append(f"{path.relative_to(PKG)}:{i}: {what}: {line.strip()}")
    return found


def test_model_is_written_in_one_module():
    offenders = [h for p in sorted(PKG.rglob("*.py")) if p != MODEL for h in hits(p)]
    assert offenders == [], "\n".join(offenders)


def test_the_scan_finds_the_model_in_its_module():
    kinds = {h.split(": ")[1] for h in hits(MODEL)}
    assert kinds == set(PATTERNS), kinds


def _private_imports(path, source=None):
    """Names with a leading underscore that ``path`` imports from another module of the package
    (private modules such as ``_cache`` and renamings ``x as _x`` are allowed: only the imported
    name counts)."""
    import ast
    out = []
    for node in ast.walk(ast.parse(path.read_text() if source is None else source)):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            out += [f"{path.relative_to(PKG)}: from {'.' * node.level}{node.module or ''} import {a.name}"
                    for a in node.names if a.name.startswith("_") and not a.name.startswith("__")
                    and not (path.parent / f"{a.name}.py").exists()]
    return out


def test_no_private_helper_is_imported_across_modules():
    """One owner per idea: a helper two modules share is part of its owner's internal API
    (a plain name, not exported), never an underscore name reached into from outside."""
    offenders = [h for p in sorted(PKG.rglob("*.py")) for h in _private_imports(p)]
    assert offenders == [], "\n".join(offenders)
    # the scan sees such an import when there is one (a source text, nothing written into the package)
    probe = PKG / "analysis" / "_probe.py"
    assert _private_imports(probe, "from .floquet import _grid_block\n") == [
        "analysis/_probe.py: from .floquet import _grid_block"]
