#!/usr/bin/env python
"""Build the book: execute every chapter with papermill, then run Jupyter Book on the results.

Sources (``book/*.md``, jupytext MyST notebooks, never with outputs) are converted to
``.ipynb`` in ``_build/site-notebooks``, executed in parallel, and ``jupyter-book build``
runs on ``_build/site`` (a tree outside the sources) with execution off, writing
``_build/html``.

Honest: each chapter executes in its own staging folder (``_build/site-staging/<name>``:
the executed notebook, its figure files, its working directory).  Only a chapter that
finished is moved into ``_build/site``, and only then is its stamp written: the hash of
what was executed (converted notebook, parameters, lock, the files it imported) and the
SHA-256 of every file it produced.  A page whose notebook or figure files are missing or
differ from its stamp runs again; an unreadable stamp file means every chapter runs
again.  An interrupted or failed run leaves the previous good page (or none).

Parameters: ``-p name=value`` (or ``--params "a=1 b=[1, 2]"``, or ``--params-env VAR``
to read that text from an environment variable, which is how ``make chapter PARAMS=...``
passes them, never through a shell command line) are checked against the chapter's
parameters cell before anything runs: an unknown name or a value of the wrong type
fails, listing the chapter's parameters with their types; a value outside the range the
parameter declares at the start of its comment (see "declared ranges" below), a NaN or
infinite number, a name given twice, and parameters for a build of every chapter or for a
page without a parameters cell fail too.  Each chapter declares the
values of its quick version in a ``quick_parameters`` dict in that cell; at
``--fidelity quick`` the build merges them in before papermill injects the parameters,
and explicit ``-p`` values go on top, so the notebook records what ran.

One build per build folder (a file lock; a second build waits).  Ctrl-C (or SIGTERM)
stops the build: no new chapter starts, every process it started is ended, the staging
folders are removed, and it exits with status 130.

Incremental: a chapter is re-executed only when the content hash of what it depends on
changed -- the converted notebook (its source plus the cells this script adds), its
parameters, ``environment.lock``, and the source files of every module under the
repository that it had imported when it last ran (recorded by a hidden final cell from
``sys.modules``, plus the files that keys of the package's disk cache were computed from;
the package imports lazily, so a chapter depends only on what it uses), plus any files a
chapter declares in a ``book_dependencies`` list of globs.

Parallel: chapters run concurrently (``--jobs``, default: number of cores + 1), longest
first (by the time recorded at the last run), with a line per chapter when it starts and
finishes.  Long loops inside a chapter that use ``flapping_formations.numerics.progress.progress``
report their progress here, not in the book.  Each chapter gets a fresh kernel process, forked
from an interpreter that has already imported NumPy, SciPy, Matplotlib, SymPy and ipykernel
(``kernelfork.py`` beside this file; ``FLAPPING_BOOK_FORK_KERNELS=0`` starts every kernel as a
new interpreter instead).

Usage::

    python book/_tools/build.py                       # execute what changed, build HTML
    python book/_tools/build.py --fidelity quick      # quick mode
    python book/_tools/build.py --only solo-flyer -p gamma_speed="[1, 5]"   # one chapter, other parameters
    python book/_tools/build.py --execute-only --out DIR       # execute into DIR, no HTML
    python book/_tools/build.py --root DIR            # build another source tree (tests)
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import hashlib
import io
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import tokenize
from pathlib import Path

import yaml

from figindex import toc_pages  # beside this file: one parser of _toc.yml

HOOK = "flapping_formations_modules"  # metadata key written by the dependency-recording cell
PACKAGE = "flapping_formations"
QUICK = "quick_parameters"            # the parameters cell's dict of quick-fidelity values
# How chapters are executed; part of every chapter's hash (bump when execution semantics change).
EXECUTION = {"version": 4, "MPLBACKEND": "module://matplotlib_inline.backend_inline", "BLAS_THREADS": "1"}
# One BLAS/OpenMP thread per kernel: the chapters run --jobs at a time on few cores, and the
# package's linear algebra is small matrices (eigvals, solve of a few hundred rows).  With
# OpenBLAS's default (one thread per core) every kernel's threads spin against the others':
# the rings chapter took 204 s in a 3-job build on 2 cores, 26 s with one thread.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
INTERRUPTED = 130


class ParameterError(ValueError):
    """A chapter parameter that does not exist, or a value of the wrong type."""


def set_root(root) -> None:
    """Point the build at a source tree (``book/``, ``src/``, ``environment.lock``, ``_toc.yml``)."""
    global ROOT, BOOK, SRC, LOCK, TOOLS
    ROOT = Path(root).resolve()
    BOOK = ROOT / "book"
    TOOLS = BOOK / "_tools"
    SRC = ROOT / "src" / PACKAGE
    LOCK = ROOT / "environment.lock"


set_root(os.environ.get("FLAPPING_BOOK_ROOT") or Path(__file__).resolve().parents[2])


def chapters() -> list[str]:
    """Chapter names in table-of-contents order."""
    return toc_pages(ROOT)


def is_notebook(name: str) -> bool:
    text = (BOOK / f"{name}.md").read_text()
    return text.startswith("---") and "kernelspec" in text.split("---", 2)[1]


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _file_sha(path: Path) -> str | None:
    try:
        return _sha(path.read_bytes())
    except OSError:
        return None


# ------------------------------------------------------------------ dependencies and hashes

def _module_files(modules) -> list[Path]:
    """Source files of the named package modules (``flapping_formations.x.y``)."""
    files = []
    for mod in sorted(set(modules)):
        rel = str(mod).split(".")[1:]
        base = SRC.joinpath(*rel) if rel else SRC
        for cand in (base.with_suffix(".py"), base / "__init__.py"):
            if cand.exists():
                files.append(cand)
    return files


def _relative_path(text) -> bool:
    """``text`` is a relative path that stays below the folder it is joined to (no ``..``, not absolute)."""
    if not isinstance(text, str) or not text or "\0" in text or "\\" in text:
        return False
    p = Path(text)
    return not p.is_absolute() and ".." not in p.parts


def inside(folder: Path, rel) -> bool:
    """``folder / rel`` is inside ``folder`` after resolving every link (never a path outside the build)."""
    if not _relative_path(rel):
        return False
    base = folder.resolve()
    return (base / rel).resolve().is_relative_to(base)


def _valid_deps(deps) -> bool:
    return isinstance(deps, dict) and set(deps) <= {"modules", "files", "globs"} and all(
        isinstance(deps.get(k, []), list) and all(isinstance(x, str) for x in deps.get(k, []))
        for k in ("modules", "files", "globs")) and all(
        _relative_path(x) for k in ("files", "globs") for x in deps.get(k, []))


def dependency_files(deps) -> list[Path]:
    """All files a chapter depends on besides its source: recorded modules, files and globs.

    ``deps`` is what the hidden cell recorded at the last run (``None``, or anything
    malformed, if the chapter never ran properly: then every package file counts).
    """
    if not _valid_deps(deps) or not deps:
        return sorted(SRC.rglob("*.py"))
    files = set(_module_files(m for m in deps.get("modules", []) if re.fullmatch(r"[A-Za-z_][\w.]*", m)))
    files.update(ROOT / f for f in deps.get("files", []))
    for pattern in deps.get("globs", []):
        files.update(p for p in ROOT.glob(pattern) if p.is_file())
    return sorted(files)


def chapter_hash(nb_bytes: bytes, params: dict, deps) -> str:
    """Content hash of one chapter run: notebook as converted, parameters, lock, dependencies."""
    h = hashlib.sha256()
    for part in (nb_bytes, json.dumps(params, sort_keys=True).encode(), LOCK.read_bytes(),
                 json.dumps(EXECUTION, sort_keys=True).encode()):
        h.update(_sha(part).encode())
    for f in dependency_files(deps):
        h.update(str(f.relative_to(ROOT) if f.is_relative_to(ROOT) else f).encode())
        h.update((_file_sha(f) or "missing").encode())
    return h.hexdigest()


DEPENDENCY_CELL = """\
import sys as _sys, pathlib as _pl
from IPython.display import display as _display
_root = _pl.Path(%(root)r)
_files = set()
_env = tuple({_sys.prefix, _sys.base_prefix, _sys.exec_prefix})   # the interpreter's own modules: never sources
_paths = [getattr(_m, "__file__", None) for _m in list(_sys.modules.values())]
_cache = _sys.modules.get("%(pkg)s.numerics.cache")   # files that disk-cache keys were computed from
_paths += [str(_p) for _p in (_cache.used_files() if _cache else [])]
for _f in _paths:
    if _f and _f.endswith((".py", ".lock")) and not _f.startswith(_env):
        _p = _pl.Path(_f).resolve()
        if _p.is_relative_to(_root) and not {".venv", "site-packages"} & set(_p.parts):
            _files.add(str(_p.relative_to(_root)))
_display({"application/json": {"%(hook)s": {
    "modules": sorted(_m for _m in _sys.modules if _m == "%(pkg)s" or _m.startswith("%(pkg)s.")),
    "files": sorted(_files), "globs": list(globals().get("book_dependencies", []))}}}, raw=True)
"""


# ------------------------------------------------------------------ parameters

def parameter_cell(nb):
    for cell in nb.cells:
        if cell.cell_type == "code" and "parameters" in cell.metadata.get("tags", []):
            return cell
    return None


def _assignments(nb) -> list[tuple[str, str, object, bool]]:
    """(name, source text of the value, literal value or None, is literal) per assignment of the parameters cell."""
    cell = parameter_cell(nb)
    if cell is None:
        return []
    src = cell.source
    try:
        tree = ast.parse(src)
    except SyntaxError:
        return []
    out = []
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            text = ast.get_source_segment(src, node.value) or ""
            try:
                value, literal = ast.literal_eval(node.value), True
            except ValueError:
                value, literal = None, False
            out.append((node.targets[0].id, text, value, literal))
    return out


def chapter_parameters(nb) -> list[tuple[str, str, object]]:
    """(name, source text of the value, literal value or None) of each parameter (not ``quick_parameters``)."""
    return [(n, text, value) for n, text, value, _ in _assignments(nb) if n != QUICK]


def quick_values(nb) -> dict:
    """The chapter's declared quick-fidelity values (``quick_parameters = {...}`` in its parameters cell)."""
    for n, text, value, literal in _assignments(nb):
        if n == QUICK:
            if not literal or not isinstance(value, dict):
                raise ParameterError(f"{QUICK} must be a dict literal of parameter values; got {text}")
            return value
    return {}


def _kind(value):
    """The type a parameter declared with ``value`` accepts: a name, or ('list', element kind)."""
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "str"
    if isinstance(value, (list, tuple)):
        kinds = {_kind(v) for v in value}
        if kinds == {"int", "float"}:
            kinds = {"float"}
        return ("list", kinds.pop() if len(kinds) == 1 else "any")
    if isinstance(value, dict):
        return "dict"
    return "any"


def _kind_name(kind) -> str:
    if isinstance(kind, tuple):
        return "list" if kind[1] == "any" else f"list of {_kind_name(kind[1])}"
    return kind


def _coerce(kind, value):
    """``value`` as a value of ``kind`` (an int is a float), or ``ParameterError``."""
    if kind == "any":
        return value
    if isinstance(kind, tuple):
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"expected a {_kind_name(kind)}")
        return [_coerce(kind[1], v) for v in value]
    if kind == "float" and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    ok = {"bool": bool, "int": int, "str": str, "dict": dict}.get(kind)
    if ok is not None and isinstance(value, ok) and not (kind == "int" and isinstance(value, bool)):
        return value
    raise ParameterError(f"expected {'an' if kind == 'int' else 'a'} {_kind_name(kind)}")


def parameter_table(nb) -> str:
    rows = [f"  {n}: {_kind_name(_kind(v)) if v is not None else 'any'} = {text}"
            for n, text, v in chapter_parameters(nb)]
    return "\n".join(rows) if rows else "  (none)"


def check_parameters(name: str, nb, values: dict, source: str) -> dict:
    """``values`` checked against the chapter's parameters cell: coerced to the declared types, then
    checked against the range each parameter declares in its comment (and finite)."""
    declared = {n: v for n, _, v in chapter_parameters(nb)}
    ranges = declared_ranges(name, nb)
    out = {}
    for key, value in values.items():
        if key not in declared:
            raise ParameterError(f"{source}: chapter '{name}' has no parameter {key!r}. Its parameters "
                                 f"(name: type = default):\n{parameter_table(nb)}")
        default = declared[key]
        bad = _not_finite(value)
        if bad is not None:
            raise ParameterError(f"{source}: parameter {key!r} of chapter '{name}' = {value!r} is refused: {bad!r} "
                                 "is not a finite number (no NaN or inf, YAML .nan/.inf included)")
        try:
            out[key] = _coerce(_kind(default) if default is not None else "any", value)
        except ParameterError as exc:
            raise ParameterError(f"{source}: parameter {key!r} of chapter '{name}': {exc}, got {value!r} "
                                 f"({type(value).__name__}). Its parameters (name: type = default):\n"
                                 f"{parameter_table(nb)}") from None
        why = range_error(ranges.get(key), default, out[key])
        if why is not None:
            allowed = ranges.get(key)[1] if ranges.get(key) else "finite numbers"
            raise ParameterError(f"{source}: parameter {key!r} of chapter '{name}' = {value!r} is refused: {why}. "
                                 f"Allowed: {allowed} (declared in book/{name}.md next to its default "
                                 f"{key} = {_default_text(nb, key)})")
    return out


def _default_text(nb, key) -> str:
    return next((text for n, text, _ in chapter_parameters(nb) if n == key), "?")


# ------------------------------------------------------------------ declared ranges
#
# Each parameter declares the values it accepts at the start of the comment on its line
# (the comment papermill's inspection records as the parameter's help):
#
#     k_max = 60          # [1, 400] highest Fourier mode shown      closed numeric range
#     t_end = 10.0        # (0, 200] periods                         open end: ( or )
#     fidelity = "full"   # {"quick", "full"} set by the build       a choice of literals
#     d = None            # (0, 3] | {None}                          either
#     cases = [[0.3, 1]]  # [(0, 3], {1, -1}] (gap, sign)            a record: one spec per component
#     d_range = [0.02, 1.5]   # (0, 5] len 2 increasing              modifiers of a list
#
# For a list default the spec applies to every element and the list must not be empty;
# ``len N`` / ``len [a, b]`` bound its length, ``increasing`` asks for strictly increasing
# elements.  Every number given (anywhere in a value) must be finite: no NaN, no inf.

_SPEC_TOKEN = re.compile(r"""\s*(?:(?P<punct>[\[\](){},|])|(?P<str>"[^"]*"|'[^']*')|"""
                         r"""(?P<num>[-+]?(?:inf|(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?))|(?P<word>[A-Za-z_]\w*))""")


class _SpecParser:
    def __init__(self, text: str):
        self.text, self.pos = text, 0

    def peek(self):
        m = _SPEC_TOKEN.match(self.text, self.pos)
        if m is None:
            return None, None, self.pos
        kind = m.lastgroup
        return kind, m.group(kind), m.end()

    def take(self, *expected):
        kind, tok, end = self.peek()
        if tok is None or (expected and tok not in expected):
            want = " or ".join(repr(e) for e in expected) or "more"
            raise ParameterError(f"expected {want} at {self.text[self.pos:]!r}")
        self.pos = end
        return kind, tok

    def number(self):
        kind, tok = self.take()
        if kind != "num":
            raise ParameterError(f"expected a number, got {tok!r}")
        return float(tok)

    def spec(self):
        alts = [self.single()]
        while self.peek()[1] == "|":
            self.take("|")
            alts.append(self.single())
        return alts[0] if len(alts) == 1 else ("union", tuple(alts))

    def single(self):
        kind, tok, _ = self.peek()
        if tok == "{":
            self.take("{")
            values = [self.literal()]
            while self.peek()[1] == ",":
                self.take(",")
                values.append(self.literal())
            self.take("}")
            return ("choice", tuple(values))
        if tok == "(" or (tok == "[" and self._interval_after_bracket()):
            self.take()
            lo = self.number()
            self.take(",")
            hi = self.number()
            _, close = self.take("]", ")")
            if not lo <= hi:
                raise ParameterError(f"empty range {tok}{lo}, {hi}{close}")
            return ("interval", lo, hi, tok == "(", close == ")")
        if tok == "[":
            self.take("[")
            parts = [self.spec()]
            while self.peek()[1] == ",":
                self.take(",")
                parts.append(self.spec())
            self.take("]")
            return ("record", tuple(parts))
        raise ParameterError(f"expected [a, b], (a, b], {{choices}} or [spec, ...] at {self.text[self.pos:]!r}")

    def _interval_after_bracket(self):
        m = _SPEC_TOKEN.match(self.text, self.pos)
        nxt = _SPEC_TOKEN.match(self.text, m.end()) if m else None
        return nxt is not None and nxt.lastgroup == "num"

    def literal(self):
        kind, tok = self.take()
        if kind in ("str", "num") or tok in ("None", "True", "False"):
            return ast.literal_eval(tok) if "inf" not in tok else float(tok)
        raise ParameterError(f"a choice must list literals; got {tok!r}")

    def modifiers(self):
        length, increasing = None, False
        while True:
            kind, tok, _ = self.peek()
            if tok == "len" and length is None:
                self.take()
                if self.peek()[1] == "[":
                    self.take("[")
                    lo = self.number()
                    self.take(",")
                    hi = self.number()
                    self.take("]")
                else:
                    lo = hi = self.number()
                length = (int(lo), int(hi))
            elif tok == "increasing" and not increasing:
                self.take()
                increasing = True
            else:
                return length, increasing


def parse_range(comment: str):
    """The declared range at the start of a parameter's comment: (spec, text of the declaration, length,
    increasing), or None when the comment does not start with one (``ParameterError`` if malformed)."""
    text = comment.lstrip("#").strip()
    if not text or text[0] not in "[({":
        return None
    p = _SpecParser(text)
    spec = p.spec()
    length, increasing = p.modifiers()
    return spec, text[:p.pos].strip(), length, increasing


def parameter_comments(nb) -> dict:
    """{name: comment on the last line of its assignment} in the parameters cell (papermill's ``help``).

    Read with ``tokenize``: papermill's ``PythonTranslator.inspect`` records the same trailing comment
    as the parameter's help, but it skips a line whose comment holds an ``=``."""
    cell = parameter_cell(nb)
    if cell is None:
        return {}
    src = cell.source
    try:
        tree = ast.parse(src)
        tokens = list(tokenize.generate_tokens(io.StringIO(src).readline))
    except (SyntaxError, tokenize.TokenError):
        return {}
    comments = {t.start[0]: t.string for t in tokens if t.type == tokenize.COMMENT}
    out = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            out[node.targets[0].id] = comments.get(node.end_lineno, "")
    return out


def declared_ranges(name: str, nb) -> dict:
    """{parameter: parse_range(...) or None} for every parameter of the chapter (not ``quick_parameters``)."""
    comments = parameter_comments(nb)
    out = {}
    for pname, _, _ in chapter_parameters(nb):
        try:
            out[pname] = parse_range(comments.get(pname, ""))
        except ParameterError as exc:
            raise ParameterError(f"book/{name}.md: the range declared for parameter {pname!r} "
                                 f"({comments[pname]!r}) cannot be read: {exc}") from None
    return out


def _not_finite(value):
    """A NaN or infinite number anywhere in ``value``, or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return value
    if isinstance(value, (list, tuple)):
        for v in value:
            bad = _not_finite(v)
            if bad is not None:
                return bad
    if isinstance(value, dict):
        return _not_finite(list(value.values()))
    return None


def _spec_text(spec) -> str:
    kind = spec[0]
    if kind == "interval":
        _, lo, hi, lo_open, hi_open = spec
        num = lambda x: repr(int(x)) if x.is_integer() else repr(x)   # noqa: E731
        return f"{'(' if lo_open else '['}{num(lo)}, {num(hi)}{')' if hi_open else ']'}"
    if kind == "choice":
        return "{" + ", ".join(json.dumps(v) if isinstance(v, str) else repr(v) for v in spec[1]) + "}"
    if kind == "record":
        return "[" + ", ".join(_spec_text(s) for s in spec[1]) + "]"
    return " | ".join(_spec_text(s) for s in spec[1])


def _outside(spec, value) -> bool:
    """Whether ``value`` lies outside ``spec``."""
    kind = spec[0]
    if kind == "interval":
        _, lo, hi, lo_open, hi_open = spec
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return True
        return not ((lo < value if lo_open else lo <= value) and (value < hi if hi_open else value <= hi))
    if kind == "choice":
        return not any(type(value) is type(c) and value == c or
                       (isinstance(c, (int, float)) and not isinstance(c, bool) and
                        isinstance(value, (int, float)) and not isinstance(value, bool) and value == c)
                       for c in spec[1])
    if kind == "record":
        return not isinstance(value, (list, tuple)) or len(value) != len(spec[1]) or \
            any(_outside(s, v) for s, v in zip(spec[1], value))
    return all(_outside(s, value) for s in spec[1])


def range_error(declared, default, value):
    """Why ``value`` is outside the declared range (text), or None."""
    bad = _not_finite(value)
    if bad is not None:
        return f"{bad!r} is not a finite number (no NaN or inf)"
    if isinstance(default, (list, tuple)) and isinstance(value, (list, tuple)) and not value:
        each = f", each in {_spec_text(declared[0])}" if declared else ""
        return f"an empty list; it needs at least one element{each}"
    if declared is None:
        return None
    spec, text, length, increasing = declared
    if isinstance(default, (list, tuple)):
        for v in value:
            if _outside(spec, v):
                return f"the element {v!r} is outside {_spec_text(spec)}"
        if length is not None and not length[0] <= len(value) <= length[1]:
            want = str(length[0]) if length[0] == length[1] else f"{length[0]} to {length[1]}"
            return f"{len(value)} elements; it takes {want}"
        if increasing and any(not a < b for a, b in zip(value, value[1:])):
            return "not strictly increasing"
        return None
    if _outside(spec, value):
        return f"outside {_spec_text(spec)}"
    return None


def _parse_value(text: str):
    """A parameter value: a Python literal (as in the parameters cell), else YAML (``true``, bare words)."""
    text = text.strip()
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        pass
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterError(f"cannot read the value {text!r}: {exc}") from None


NAME_EQUALS = re.compile(r"(?:^|\s+)([A-Za-z_]\w*)=")


def parse_params_text(text: str) -> dict:
    """``"a=1 b=[1, 2] c=text"`` -> dict; a value runs until the next ``name=``, so it may hold spaces."""
    text = text.strip()
    if not text:
        return {}
    marks = list(NAME_EQUALS.finditer(text))
    if not marks or marks[0].start() != 0:
        raise ParameterError(f"parameters must look like name=value ...; got {text!r}")
    out = {}
    for m, nxt in zip(marks, marks[1:] + [None]):
        _refuse_twice(out, m.group(1))
        out[m.group(1)] = _parse_value(text[m.end():nxt.start() if nxt else len(text)])
    return out


def _refuse_twice(seen: dict, key: str) -> None:
    if key in seen:
        raise ParameterError(f"parameter {key!r} is given twice; give each parameter once")


def parse_params(items) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError(f"parameter {item!r} must look like name=value")
        k, v = item.split("=", 1)
        _refuse_twice(out, k.strip())
        out[k.strip()] = _parse_value(v)
    return out


def _shown_value(value) -> str:
    """A parameter value as it would be written in ``make chapter PARAMS="..."``."""
    if isinstance(value, str):
        return value if value and value.replace("_", "").isalnum() else repr(value)
    return json.dumps(value, separators=(", ", ": "))


def rerun_cell_source(name: str, nb, params: dict) -> str:
    """Markdown for the 'Re-running this chapter' section appended to every chapter notebook."""
    rows = []
    example = None
    for pname, text, value in chapter_parameters(nb):
        if pname in params:
            shown = _shown_value(params[pname])
            note = " (set for this build)"
        else:
            shown, note = text.strip(), ""
        rows.append(f"| `{pname}` | `{shown}`{note} |")
        if example is None and pname != "fidelity" and value is not None and not isinstance(value, bool):
            example = f"{pname}={_shown_value(value)}"
    example = example or "fidelity=quick"
    table = "\n".join(["| parameter | value used on this page |", "|---|---|", *rows]) if rows else \
        "This chapter has no parameters."
    quick = quick_values(nb)
    quick_note = ("The quick version (`FIDELITY=quick`) runs with the values of the cell's "
                  f"`{QUICK}` dict instead of the defaults: " +
                  ", ".join(f"`{k}={_shown_value(v)}`" for k, v in quick.items()) + ".") if quick else \
        "The quick version (`FIDELITY=quick`) runs with the same values."
    return f"""## Re-running this chapter

This page is the executed notebook `{name}.ipynb`; the download button at the top of the
page offers it (`.ipynb`) with all outputs. Its parameters (the first cell, tagged
`parameters`) were:

{table}

{quick_note}

To execute it again with other values and rebuild the book, run from the repository root
(values as Python literals, separated by spaces):

```bash
make chapter NAME={name} PARAMS="{example}"
```

`FIDELITY=quick make chapter NAME={name}` runs the quick version used by the tests; values
given in `PARAMS` take precedence over it. A misspelt name, a value of the wrong type, or a
value outside the range declared at the start of the parameter's comment in the first cell
(`[a, b]`, `(a, b]`, `{{"a", "b"}}`; NaN and inf never) stops the build before anything runs. The values used end up in the notebook metadata
(`metadata.papermill.parameters`) and in the metadata of every figure file. Opening the
downloaded notebook in Jupyter and editing its first cell works as well.
"""


# ------------------------------------------------------------------ conversion

def read_source(name: str):
    return read_source_path(BOOK / f"{name}.md")


def read_source_path(path: Path):
    import jupytext
    return jupytext.read(path)


def convert(name: str, dest: Path, params: dict | None = None, nb=None) -> Path:
    """jupytext MyST -> ipynb, plus the 'Re-running' section and a hidden dependency-recording cell."""
    import nbformat
    nb = read_source(name) if nb is None else nb
    if name != chapters()[0] and parameter_cell(nb) is not None:
        nb.cells.append(nbformat.v4.new_markdown_cell(rerun_cell_source(name, nb, params or {})))
    cell = nbformat.v4.new_code_cell(DEPENDENCY_CELL % {"root": str(ROOT), "hook": HOOK, "pkg": PACKAGE})
    cell.metadata["tags"] = ["remove-cell"]
    nb.cells.append(cell)
    nb.metadata.setdefault("kernelspec", {"name": "python3", "display_name": "Python 3", "language": "python"})
    nb.metadata["kernelspec"]["name"] = "python3"
    for i, c in enumerate(nb.cells):  # deterministic ids, so that an unchanged source gives an unchanged hash
        c["id"] = f"cell-{i}"
    out = dest / f"{name}.ipynb"
    tmp = dest / f".{name}.ipynb.tmp"
    nbformat.write(nb, tmp)
    tmp.replace(out)
    return out


def recorded_dependencies(executed: Path):
    import nbformat
    try:
        nb = nbformat.read(executed, as_version=4)
    except (OSError, ValueError):
        return None
    for cell in reversed(nb.cells):
        for output in cell.get("outputs", []):
            data = output.get("data", {}).get("application/json")
            if isinstance(data, dict) and HOOK in data:
                return data[HOOK]
    return None


# ------------------------------------------------------------------ logging and progress

_print_lock = threading.Lock()


def log(msg: str) -> None:
    with _print_lock:
        print(msg, flush=True)


def _last_progress_line(path: Path) -> str:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return ""
    parts = [p.strip() for p in text.replace("\r", "\n").split("\n") if p.strip()]
    return parts[-1] if parts else ""


def _report_progress(running: dict, stop: threading.Event, every: float):
    """Print the latest progress-bar line of each running chapter, when it changed."""
    last = {}
    while not stop.wait(every):
        for name, path in list(running.items()):
            line = _last_progress_line(path)
            if line and line != last.get(name):
                last[name] = line
                log(f"[progress] {name}: {line}")


# ------------------------------------------------------------------ execution

def _papermill_worker(src_nb: str, out_nb: str, params: dict, timeout: int, env: dict, cwd: str,
                      log_path: str) -> None:
    """Run papermill on one notebook in a (long-lived) worker process; errors become RuntimeError.

    The process-level output of papermill and of the kernel it starts goes to ``log_path``;
    a failure quotes its end.
    """
    os.environ.clear()
    os.environ.update(env)
    import papermill
    from kernelfork import ForkKernelManager   # beside this file: kernels forked from a preloaded interpreter
    saved = [os.dup(1), os.dup(2)]
    with open(log_path, "w") as log_file:
        os.dup2(log_file.fileno(), 1)
        os.dup2(log_file.fileno(), 2)
        try:
            papermill.execute_notebook(src_nb, out_nb, parameters=params, kernel_name="python3", cwd=cwd,
                                       execution_timeout=timeout, progress_bar=False, log_output=False,
                                       kernel_manager_class=ForkKernelManager)
            error = None
        except Exception as exc:  # papermill's exception types do not always survive pickling
            error = f"{type(exc).__name__}: {exc}"
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
    if error is not None:
        raise RuntimeError("\n".join(error.strip().splitlines()[-25:]))


def _worker_init(build_pid: int) -> None:
    """Workers leave Ctrl-C to the build, which ends them (and their kernels) itself; a build killed
    outright (SIGKILL) takes them with it: each watches the build's process and exits with it."""
    from kernelfork import die_with   # beside this file
    die_with(build_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def papermill_workers(n: int):
    """A pool of ``n`` worker processes that run papermill (imported once, not once per chapter).

    The workers are forked from a clean multiprocessing server that imported papermill (not
    from this multi-threaded process, and without one fresh interpreter per worker).
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in multiprocessing.get_all_start_methods()
                                      else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(["papermill", "nbclient", "jupyter_client"])
    return ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),))


def _tag_injected(path: Path) -> str:
    """Hide papermill's injected-parameters cell (papermill does not copy the tags).

    Returns a note on the slowest cell (from papermill's per-cell durations).
    """
    import nbformat
    nb = nbformat.read(path, as_version=4)
    slow = (0.0, 0, "")
    for i, cell in enumerate(nb.cells):
        tags = cell.metadata.get("tags", [])
        if "injected-parameters" in tags and "remove-cell" not in tags:
            cell.metadata["tags"] = tags + ["remove-cell"]
        dur = cell.metadata.get("papermill", {}).get("duration") or 0.0
        if cell.cell_type == "code" and dur > slow[0]:
            first = next((ln for ln in cell.source.splitlines() if ln.strip() and not ln.startswith("#")), "")
            slow = (dur, i, first.strip()[:50])
    nbformat.write(nb, path)
    return f"slowest cell #{slow[1]} {slow[0]:.1f} s: {slow[2]}" if slow[0] else ""


def schedule(todo: list) -> list:
    """Order the chapters to run: longest first, for the best use of the cores.

    Durations come from the previous run (the stamps).  A chapter never run before is
    estimated from its source length, except for pages that share the errata checks
    (``cached_checks``, computed once by whichever asks first): the first such page goes
    first (it computes them, the longest job of a build), the others last (they would only
    wait for it while holding a worker).
    """
    texts = {job.name: (BOOK / f"{job.name}.md").read_text() for job in todo if job.seconds is None}
    first_checks = next((name for name, text in texts.items() if "cached_checks(" in text), None)

    def expected(job):
        if job.seconds is not None:
            return job.seconds
        if "cached_checks(" in texts[job.name]:
            return float("inf") if job.name == first_checks else 0.0
        return len(texts[job.name]) / 2000.0
    return sorted(todo, key=lambda job: -expected(job))


class Job:
    """One chapter to execute: its converted notebook, parameters and staging folder."""

    def __init__(self, name, nb_path, nb_bytes, params, seconds, staging):
        self.name, self.nb_path, self.nb_bytes, self.params = name, nb_path, nb_bytes, params
        self.seconds, self.staging = seconds, staging
        self.started = None


# ------------------------------------------------------------------ stamps

SHA256 = re.compile(r"[0-9a-f]{64}\Z")
CHAPTER_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*\Z")


def _is_sha(value) -> bool:
    return isinstance(value, str) and bool(SHA256.match(value))


def _is_seconds(value) -> bool:
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool)
                             and value == value and 0 <= value < 1e9)


def stamp_problem(site: Path, name, stamp) -> str | None:
    """Why one entry of the stamps file does not follow its schema (``None``: it does).

    ``{"hash": sha256, "outputs": {relative path: sha256}, "deps": deps or null, "params": {...},
    "seconds": number >= 0 or null}``; every output path must lie inside ``site`` (the
    build deletes outputs a chapter no longer makes, so a path elsewhere would delete a file
    outside the build).
    """
    if not (isinstance(name, str) and CHAPTER_NAME.match(name)):
        return f"chapter name {name!r}"
    if not isinstance(stamp, dict) or not {"hash", "outputs"} <= set(stamp) <= {"hash", "outputs", "deps", "params",
                                                                                "seconds"}:
        return f"{name}: not a stamp (fields {sorted(stamp) if isinstance(stamp, dict) else type(stamp).__name__})"
    if not _is_sha(stamp["hash"]):
        return f"{name}: hash {stamp['hash']!r}"
    if not isinstance(stamp["outputs"], dict) or not all(_is_sha(v) for v in stamp["outputs"].values()):
        return f"{name}: outputs must map paths to SHA-256 digests"
    outside = [k for k in stamp["outputs"] if not inside(site, k)]
    if outside:
        return f"{name}: output path {outside[0]!r} is not inside {site}"
    if stamp.get("deps") is not None and not _valid_deps(stamp["deps"]):
        return f"{name}: malformed dependencies"
    if not isinstance(stamp.get("params", {}), dict):
        return f"{name}: params must be a dict"
    if not _is_seconds(stamp.get("seconds")):
        return f"{name}: seconds {stamp.get('seconds')!r} is not a number of seconds"
    return None


def read_stamps(path: Path) -> dict:
    """The stamps file, checked against its schema (:func:`stamp_problem`).

    Unreadable, malformed, or with any entry that breaks the schema: the whole file counts as
    absent (one line says why), so every chapter runs again and none of its paths is used.
    """
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except (OSError, ValueError) as exc:
        log(f"[stamps]   {path} is unreadable ({type(exc).__name__}): every chapter runs again")
        return {}
    if not isinstance(data, dict):
        log(f"[stamps]   {path} is not a stamp file: every chapter runs again")
        return {}
    for name, stamp in data.items():
        problem = stamp_problem(path.parent, name, stamp)
        if problem:
            log(f"[stamps]   {path} is not a valid stamp file ({problem[:200]}): every chapter runs again")
            return {}
    return data


def write_stamps(path: Path, stamps: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(stamps, indent=1, sort_keys=True))
    tmp.replace(path)


def stale_reason(site: Path, stamp: dict | None, h: str) -> str | None:
    """Why the chapter's page cannot be reused (``None``: it can)."""
    if not stamp:
        return "never built"
    if stamp.get("hash") != h:
        return "inputs changed"
    for rel, sha in stamp["outputs"].items():
        actual = _file_sha(site / rel)
        if actual is None:
            return f"{rel} is missing"
        if actual != sha:
            return f"{rel} was modified"
    return None


# ------------------------------------------------------------------ processes, signals, lock

def _children_map() -> dict[int, list[int]]:
    out: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z":   # zombies are already dead
            out.setdefault(int(fields[1]), []).append(int(d))
    return out


def descendants(pid: int | None = None) -> list[int]:
    """Every living process below ``pid`` (default: this one), from ``/proc`` (empty elsewhere)."""
    if not os.path.isdir("/proc"):
        return []
    children = _children_map()
    out, stack = [], [pid or os.getpid()]
    while stack:
        for c in children.get(stack.pop(), []):
            out.append(c)
            stack.append(c)
    return out


def end_descendants(grace: float = 3.0) -> None:
    """SIGTERM every process this build started (workers, kernels, ...), SIGKILL what is left after ``grace``."""
    deadline = time.monotonic() + grace
    sig = signal.SIGTERM
    while True:
        pids = descendants()
        if not pids:
            return
        for p in pids:
            try:
                os.kill(p, sig)
            except ProcessLookupError:
                pass
        time.sleep(0.1)
        if time.monotonic() > deadline:
            if sig == signal.SIGKILL and time.monotonic() > deadline + grace:
                return
            sig = signal.SIGKILL


def _raise_interrupt(signum, _frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


@contextlib.contextmanager
def deferred_signals():
    """Hold Ctrl-C and SIGTERM while a finished chapter is moved into place (they arrive after)."""
    sigs = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def build_lock(site: Path):
    """One build per build folder: a second one waits (and says so)."""
    import fcntl
    path = site.parent / f".{site.name}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            log(f"[lock]     another build (pid {holder}) is using {site}; waiting for it to finish")
            fcntl.flock(fh, fcntl.LOCK_EX)
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        yield


# ------------------------------------------------------------------ the build

def html_dir(site: Path, default_site: Path) -> Path:
    """Where the HTML goes: ``_build/html`` for the default site, else ``<out>/../_build/html``."""
    base = ROOT if site.resolve() == default_site.resolve() else site.parent
    return base / "_build" / "html"


def _environment(args, site: Path) -> dict:
    env = dict(os.environ)
    env["FLAPPING_FORMATIONS_REVISION"] = _revision()
    # every figure as PNG (shown on the page) and CSV; the PDF copies only in the published book
    env["FLAPPING_FORMATIONS_FIGURE_FORMATS"] = "png" if args.fidelity == "quick" else "png,pdf"
    env["FLAPPING_BOOK_ROOT"] = str(ROOT)
    # derived artifacts (SymPy derivations, lambdified code, errata checks), shared by the chapters
    env["FLAPPING_FORMATIONS_CACHE"] = str(site.parent / "cache")
    env["MPLBACKEND"] = EXECUTION["MPLBACKEND"]  # inline: plt.show() embeds the figure in the page
    for var in THREAD_VARIABLES:
        env[var] = EXECUTION["BLAS_THREADS"]
    env["PYTHONWARNINGS"] = "ignore::DeprecationWarning"
    env["PYDEVD_DISABLE_FILE_VALIDATION"] = "1"
    # the chapters import the package and the book helpers from the tree being built
    env["PYTHONPATH"] = os.pathsep.join([str(SRC.parent), str(TOOLS)] +
                                        ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    return env


def plan(args, names: list[str]) -> dict:
    """Read, check and parametrise every chapter to consider, before anything runs (errors: ParameterError)."""
    only = args.only or names
    overrides = parse_params(args.param)
    for more in (parse_params_text(args.params) if args.params else {},
                 parse_params_text(os.environ.get(args.params_env, "")) if args.params_env else {}):
        for key in more:
            _refuse_twice(overrides, key)
        overrides.update(more)
    if overrides and not args.only:
        raise ParameterError(f"parameters (-p, PARAMS) given: {' '.join(sorted(overrides))}, but they need the "
                             "chapter(s) they are for: --only NAME (make chapter NAME=... PARAMS=...); "
                             "make book and make quick-book take no PARAMS")
    if overrides:
        bare = [n for n in args.only if not is_notebook(n) or parameter_cell(read_source(n)) is None]
        if bare:
            raise ParameterError(f"parameters (-p, PARAMS) given: {' '.join(sorted(overrides))}, but page(s) "
                                 f"{', '.join(bare)} have no parameters cell: no parameter applies to them")
    if "fidelity" in overrides:
        raise ParameterError("fidelity is chosen with --fidelity (FIDELITY=quick|full), not as a parameter")
    out = {}
    for name in names:
        if not is_notebook(name):
            continue
        nb = read_source(name)
        params = {"fidelity": args.fidelity}
        if args.fidelity == "quick":
            params.update(check_parameters(name, nb, quick_values(nb), f"{QUICK} of book/{name}.md"))
        if name in (args.only or []):
            params.update(check_parameters(name, nb, overrides, "PARAMS"))
        out[name] = (nb, params, name in only)
    return out


def run(args) -> int:
    if args.root:
        set_root(args.root)
    names = chapters()
    absent = [n for n in names if not (BOOK / f"{n}.md").exists()]
    if absent:
        raise SystemExit(f"_toc.yml lists chapter(s) without a source book/<name>.md: {absent}")
    unknown = [n for n in (args.only or []) if n not in names]
    if unknown:
        raise SystemExit(f"unknown chapter(s) {unknown}; chapters are {names}")
    try:
        planned = plan(args, names)
    except ParameterError as exc:
        print(f"BUILD STOPPED before running anything: {exc}", file=sys.stderr)
        return 2
    build = ROOT / "_build"
    site = Path(args.out).resolve() if args.out else build / "site"
    try:
        site.mkdir(parents=True, exist_ok=True)
        lock = build_lock(site)
        lock.__enter__()
    except OSError as exc:   # a read-only or full build folder (or a file where a folder should be)
        print(f"BUILD FAILED: cannot write the build folder {site.parent} ({_os_error(exc)})", file=sys.stderr)
        return 1
    try:
        return _run_locked(args, names, planned, site, build)
    except OSError as exc:   # before any chapter ran (converting, stamps): one line, no staging left
        end_descendants()
        shutil.rmtree(site.parent / (site.name + "-staging"), ignore_errors=True)
        print(f"BUILD FAILED: cannot write ({_os_error(exc)}); no chapter was run", file=sys.stderr)
        return 1
    finally:
        lock.__exit__(None, None, None)


def _run_locked(args, names, planned, site: Path, build: Path) -> int:
    nbdir = site.parent / (site.name + "-notebooks")
    staging_root = site.parent / (site.name + "-staging")
    fig_dir = site / "figures"
    shutil.rmtree(staging_root, ignore_errors=True)   # left by a build that was killed
    for p in (nbdir, fig_dir, staging_root):
        p.mkdir(parents=True, exist_ok=True)
    env = _environment(args, site)
    stamps_path = site / "_hashes.json"
    stamps = read_stamps(stamps_path)

    todo = []
    for name in names:
        if not is_notebook(name):
            (site / f"{name}.ipynb").unlink(missing_ok=True)  # a page that stopped being a notebook
            shutil.copy2(BOOK / f"{name}.md", site / f"{name}.md")
            continue
        (site / f"{name}.md").unlink(missing_ok=True)  # a page that became a notebook: one file per stem
        nb, params, asked = planned[name]
        if not asked and args.execute_only:
            continue  # not asked for; with HTML every page is checked (and re-run if stale): none is published stale
        nb_path = convert(name, nbdir, params, nb)
        nb_bytes = nb_path.read_bytes()
        prev = stamps.get(name)
        h = chapter_hash(nb_bytes, params, (prev or {}).get("deps"))
        reason = "forced" if args.force else stale_reason(site, prev, h)
        if reason is None:
            log(f"[cached]   {name}")
            continue
        if prev:
            log(f"[stale]    {name}: {reason}")
        todo.append(Job(name, nb_path, nb_bytes, params, (prev or {}).get("seconds"), staging_root / name))
    todo = schedule(todo)

    running: dict = {}
    stop = threading.Event()
    reporter = threading.Thread(target=_report_progress, args=(running, stop, args.progress_every), daemon=True)
    reporter.start()
    failures = []
    t_all = time.perf_counter()
    workers = papermill_workers(max(1, args.jobs)) if todo else None
    # the HTML step's process, importing while the chapters run (htmlwarm.py); it waits on its stdin
    warm = None if args.execute_only or not todo else subprocess.Popen(
        [sys.executable, str(Path(__file__).resolve().parent / "htmlwarm.py")], stdin=subprocess.PIPE, env=env, text=True)
    try:
        return _finish_run(args, names, todo, site, build, env, stamps, stamps_path, running, failures, workers,
                           staging_root, stop, t_all, warm)
    finally:
        if warm is not None and warm.poll() is None:
            warm.kill()         # not used (a failure), or interrupted while building (as subprocess.run does)
            warm.wait()


def _os_error(exc: OSError) -> str:
    """``[Errno 28] No space left on device: '<file>'`` in words: what failed, on which file."""
    where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
    return f"{exc.strerror or exc}{where}"


def _finish_run(args, names, todo, site, build, env, stamps, stamps_path, running, failures, workers, staging_root,
                stop, t_all, warm) -> int:
    try:
        return _finish_run_checked(args, names, todo, site, build, env, stamps, stamps_path, running, failures,
                                   workers, staging_root, stop, t_all, warm)
    except OSError as exc:   # a full disk, a read-only folder: one line, nothing half-done left behind
        stop.set()
        end_descendants()
        shutil.rmtree(staging_root, ignore_errors=True)
        html = html_dir(site, build / "site")
        if not args.execute_only:
            shutil.rmtree(html, ignore_errors=True)   # never a half-built book looking complete
        print(f"BUILD FAILED: cannot write ({_os_error(exc)}); finished chapters are kept, the others keep their "
              "previous page (if any)", file=sys.stderr, flush=True)
        return 1


def _finish_run_checked(args, names, todo, site, build, env, stamps, stamps_path, running, failures, workers,
                        staging_root, stop, t_all, warm) -> int:
    try:
        _execute_all(args, todo, site, env, stamps, stamps_path, running, failures, workers)
    except KeyboardInterrupt as exc:
        stop.set()
        what = f" ({exc})" if str(exc) else ""
        log(f"[interrupted]{what} stopping: {len(running)} running chapter(s) abandoned, none started after")
        end_descendants()
        shutil.rmtree(staging_root, ignore_errors=True)
        print("BUILD INTERRUPTED: finished chapters are kept, the others keep their previous page (if any)",
              file=sys.stderr, flush=True)
        return INTERRUPTED
    finally:
        stop.set()
    if workers is not None:
        workers.shutdown()
    shutil.rmtree(staging_root, ignore_errors=True)
    if todo:
        log(f"executed {len(todo)} chapter(s) in {time.perf_counter() - t_all:.1f} s on {args.jobs} worker(s)")
    else:
        log("no chapter needed re-executing")
    html = html_dir(site, build / "site")
    if failures:
        if html.exists() and not args.execute_only:
            shutil.rmtree(html)  # never leave a half-built book looking complete
        print(f"BUILD FAILED: {len(failures)} chapter(s) failed: {', '.join(failures)}", file=sys.stderr)
        return 1
    if args.execute_only:
        return 0
    import report  # beside this file: the data of the execution report page
    report.write(site, LOCK, [n for n in names if is_notebook(n)], {j.name: stamps[j.name]["seconds"] for j in todo},
                 stamps, fidelity=args.fidelity, jobs=args.jobs, seconds=time.perf_counter() - t_all,
                 revision=env.get("FLAPPING_FORMATIONS_REVISION", "unknown"))
    rc = _build_html(site, html, stamps, env, warm)
    if rc == 0 and args.pdf:
        rc = _build_pdf(site, stamps, env)
    return rc


def _execute_all(args, todo, site, env, stamps, stamps_path, running, failures, workers) -> None:
    """Run the jobs, at most ``args.jobs`` at once, committing each as it finishes (main thread only)."""
    from concurrent.futures import FIRST_COMPLETED, wait
    pending = list(todo)
    in_flight = {}
    done = 0
    while pending or in_flight:
        while pending and len(in_flight) < max(1, args.jobs):
            job = pending.pop(0)
            in_flight[_submit(job, args, env, running, workers)] = job
        finished, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
        for fut in finished:
            job = in_flight.pop(fut)
            running.pop(job.name, None)
            done += 1
            try:
                fut.result()
                slowest = _tag_injected(job.staging / f"{job.name}.ipynb")
                _commit(job, site, stamps, stamps_path, {j.name for j in pending} | {j.name for j in in_flight.values()})
            except Exception as exc:  # report every failing chapter, then fail
                msg = str(exc)
                if isinstance(exc, RuntimeError) and not msg.startswith("chapter"):
                    msg = (f"chapter '{job.name}' failed (the previous page, if any, is kept; the failed run is "
                           f"{site.parent / 'failed' / (job.name + '.ipynb')})\n{msg}")
                    _keep_failed(job, site)
                log(f"[FAILED]   {job.name}: {msg}")
                failures.append(job.name)
                continue
            secs = time.perf_counter() - job.started
            log(f"[finished] {job.name}  {secs:6.1f} s  ({done}/{len(todo)})  [{slowest}]")


def _submit(job, args, env, running, workers):
    log(f"[start]    {job.name}")
    job.started = time.perf_counter()
    job.t_wall = time.time()
    shutil.rmtree(job.staging, ignore_errors=True)
    (job.staging / "figures").mkdir(parents=True)
    progress = job.staging / "progress.txt"
    progress.write_text("")
    running[job.name] = progress
    jenv = dict(env, FLAPPING_FORMATIONS_OUTPUT=str(job.staging / "figures"),
                FLAPPING_FORMATIONS_PROGRESS=str(progress))
    return workers.submit(_papermill_worker, str(job.nb_path), str(job.staging / f"{job.name}.ipynb"), job.params,
                          args.timeout, jenv, str(job.staging), str(job.staging / "papermill.log"))


def _keep_failed(job, site: Path) -> None:
    """The executed notebook of a failed chapter, for reading the error (never part of the book).

    Keeping it is a courtesy: a disk that cannot take it (full, read-only) is said in one line and
    leaves no partial copy; the build fails for the chapter all the same."""
    src = job.staging / f"{job.name}.ipynb"
    if src.exists():
        dest = site.parent / "failed" / src.name
        try:
            dest.parent.mkdir(exist_ok=True)
            shutil.copy2(src, dest)
        except OSError as exc:
            with contextlib.suppress(OSError):
                dest.unlink(missing_ok=True)
            log(f"[FAILED]   {job.name}: its failed notebook could not be kept in {dest.parent} ({_os_error(exc)})")


def _commit(job, site: Path, stamps: dict, stamps_path: Path, still_running: set) -> None:
    """Move a finished chapter's notebook and figures into the site, then write its stamp."""
    deps = recorded_dependencies(job.staging / f"{job.name}.ipynb")
    changed = [f for f in dependency_files(deps) if f.exists() and f.stat().st_mtime > job.t_wall]
    if LOCK.stat().st_mtime > job.t_wall:
        changed.append(LOCK)
    if changed:
        raise RuntimeError(f"chapter '{job.name}': {', '.join(str(f.relative_to(ROOT)) for f in changed[:3])} "
                           "changed while it ran; its result is discarded (run the build again)")
    figures = sorted(p for p in (job.staging / "figures").iterdir() if p.is_file())
    owners = {rel: other for other, st in stamps.items() if other != job.name and other not in still_running
              for rel in st["outputs"]}
    clash = [f"figures/{p.name}" for p in figures if f"figures/{p.name}" in owners]
    if clash:
        raise RuntimeError(f"chapter '{job.name}' writes {clash[0]}, which chapter '{owners[clash[0]]}' writes too; "
                           "every figure label belongs to one chapter")
    outputs = {f"figures/{p.name}": _file_sha(p) for p in figures}
    outputs[f"{job.name}.ipynb"] = _file_sha(job.staging / f"{job.name}.ipynb")
    with deferred_signals():
        old = stamps.get(job.name, {}).get("outputs", {})
        for rel in old:
            if rel not in outputs and inside(site, rel):
                (site / rel).unlink(missing_ok=True)   # a figure this chapter no longer makes
        for p in figures:
            os.replace(p, site / "figures" / p.name)
        os.replace(job.staging / f"{job.name}.ipynb", site / f"{job.name}.ipynb")
        stamps[job.name] = {"hash": chapter_hash(job.nb_bytes, job.params, deps), "deps": deps,
                            "params": job.params, "seconds": round(time.perf_counter() - job.started, 2),
                            "outputs": outputs}
        write_stamps(stamps_path, stamps)


# ------------------------------------------------------------------ what Sphinx reads back

HTML_STAMP = "_html.json"       # beside _hashes.json: what the last HTML step left (see verify_sphinx_state)
PDF_STAMP = "_pdf.json"
PUBLISHED = ("_images", "_downloads")   # files Sphinx copies only for the pages it writes


def _folder_hashes(folder: Path, subfolders=None) -> dict:
    """SHA-256 of every file below ``folder`` (or below the named subfolders), by relative path."""
    out = {}
    for top in ([folder / s for s in subfolders] if subfolders else [folder]):
        if top.is_dir():
            for p in sorted(top.rglob("*")):
                if not p.is_dir():
                    out[p.relative_to(folder).as_posix()] = _file_sha(p) or "unreadable"
    return out


def _read_record(path: Path) -> dict:
    """A record written by :func:`record_sphinx_state`, or ``{}`` (absent, unreadable, or off its schema)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    ok = isinstance(data, dict) and set(data) <= {"doctrees", "published"} and all(
        isinstance(v, dict) and all(_relative_path(k) and _is_sha(h) for k, h in v.items()) for v in data.values())
    return data if ok else {}


def verify_sphinx_state(record: Path, doctrees: Path, html: Path | None = None) -> None:
    """Before Sphinx starts: discard the state it would read back unless it is exactly what this build recorded.

    Sphinx unpickles ``<doctrees>/environment.pickle`` and every ``*.doctree`` of an incremental
    build, so a file there that this build did not write (a restored CI cache, an edit) would run
    code: the folder is removed (Sphinx then reads every page again) unless every file in it has
    the SHA-256 recorded after the last successful build.  ``html``: the published files that a
    no-change build does not copy again (``_images``, ``_downloads``) are checked the same way; a
    missing or altered one removes the HTML and the doctrees, so that everything is written again.
    The record is removed until the next success (an interrupted build leaves none: not trusted).
    """
    saved = _read_record(record)
    if doctrees.exists() and _folder_hashes(doctrees) != saved.get("doctrees"):
        log(f"[html]     {doctrees} is not what this build recorded: removed, every page is read again")
        shutil.rmtree(doctrees)
    elif html is not None and html.exists():
        recorded = saved.get("published", {})
        actual = _folder_hashes(html, PUBLISHED)
        bad = sorted(rel for rel in set(recorded) | set(actual) if recorded.get(rel) != actual.get(rel))
        if bad:
            why = "missing" if bad[0] not in actual else "not the file published"
            log(f"[html]     {html / bad[0]} is {why}{f' (and {len(bad) - 1} more)' if len(bad) > 1 else ''}: "
                "the HTML is written again from scratch")
            shutil.rmtree(html)
            shutil.rmtree(doctrees, ignore_errors=True)
    record.unlink(missing_ok=True)


def record_sphinx_state(record: Path, doctrees: Path, html: Path | None = None) -> None:
    data = {"doctrees": _folder_hashes(doctrees)}
    if html is not None:
        data["published"] = _folder_hashes(html, PUBLISHED)
    tmp = record.with_name(f".{record.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    tmp.replace(record)


def _build_html(site: Path, html: Path, stamps: dict, env: dict, warm=None) -> int:
    doctrees = html.parent / ".doctrees"      # jupyter-book --path-output X: X/_build/{html,.doctrees}
    verify_sphinx_state(site / HTML_STAMP, doctrees, html)
    owned = {rel for st in stamps.values() for rel in st["outputs"]}
    for p in (site / "figures").iterdir():   # figures of no current chapter (an older version of the book)
        if p.is_file() and f"figures/{p.name}" not in owned:
            p.unlink()
    for f in ("_config.yml", "_toc.yml"):
        shutil.copy2(ROOT / f, site / f)
    for extra in BOOK.glob("*.bib"):
        shutil.copy2(extra, site / extra.name)
    if (BOOK / "_static").is_dir():  # the book's stylesheet
        shutil.copytree(BOOK / "_static", site / "_static", dirs_exist_ok=True)
    t0 = time.perf_counter()
    cmd = [str(Path(sys.executable).parent / "jupyter-book"), "build", str(site),
           "--path-output", str(html.parents[1]), "-W", "--keep-going", "-q"]
    proc, how = None, ""
    if warm is not None and warm.poll() is None:     # the process that has imported it all: the same command
        try:
            warm.stdin.write(json.dumps(cmd[1:]) + "\n")
            warm.stdin.close()
        except OSError:                               # it died meanwhile: run the command itself
            warm.kill()
            warm.wait()
        else:
            proc = subprocess.CompletedProcess(cmd, warm.wait())
            how = ", in the process started with the chapters"
    if proc is None:
        proc = subprocess.run(cmd, env=env)
    if proc.returncode != 0:
        if html.exists():
            shutil.rmtree(html)
        print("BUILD FAILED: jupyter-book reported errors or warnings (see above)", file=sys.stderr)
        return proc.returncode
    # the figure files (PNG, PDF, CSV) beside the pages, where the captions say they are: exactly the current ones
    shutil.rmtree(html / "figures", ignore_errors=True)
    shutil.copytree(site / "figures", html / "figures")
    record_sphinx_state(site / HTML_STAMP, doctrees, html)
    log(f"jupyter-book build {time.perf_counter() - t0:.1f} s{how} -> {html / 'index.html'}")
    return 0


def pdf_missing_figures(tex: str, stamps: dict) -> list[str]:
    """Figures the chapters saved (``figures/<label>.png`` in their stamps) that ``tex`` does not include."""
    names = re.findall(r"\\(?:sphinx)?includegraphics(?:\[[^\]]*\])?\{\{?([^}.]+)", tex)
    # Sphinx appends a number to an image whose name it has seen from another folder (U1velocities1)
    included = set(names) | {re.sub(r"\d+$", "", n) for n in names}
    saved = {Path(rel).stem for st in stamps.values() for rel in st["outputs"]
             if rel.startswith("figures/") and rel.endswith(".png") and rel.count("/") == 1}
    return sorted(saved - included)


def _build_pdf(site: Path, stamps: dict, env: dict) -> int:
    """``make pdf``: the whole book as one PDF (XeLaTeX), from the same executed notebooks as the HTML."""
    out = site.parent / "pdf"
    t0 = time.perf_counter()
    verify_sphinx_state(site / PDF_STAMP, out / "_build" / ".doctrees")
    cmd = [str(Path(sys.executable).parent / "jupyter-book"), "build", str(site), "--builder", "pdflatex",
           "--path-output", str(out), "-q"]
    proc = subprocess.run(cmd, env=env)
    latex = out / "_build" / "latex"
    pdf = latex / "book.pdf"
    if proc.returncode != 0 or not pdf.exists():
        print(f"PDF FAILED: jupyter-book/latexmk exit {proc.returncode} (the LaTeX log: {latex / 'book.log'})",
              file=sys.stderr)
        return proc.returncode or 1
    missing = pdf_missing_figures((latex / "book.tex").read_text(), stamps)
    if missing:
        print(f"PDF FAILED: {len(missing)} saved figure(s) not in the PDF: {', '.join(missing)}", file=sys.stderr)
        return 1
    record_sphinx_state(site / PDF_STAMP, out / "_build" / ".doctrees")
    target = site.parent / "book.pdf"
    shutil.copy2(pdf, target)
    info = subprocess.run(["pdfinfo", str(target)], capture_output=True, text=True) if shutil.which("pdfinfo") else None
    found = re.search(r"^Pages:\s+(\d+)", info.stdout, re.M) if info else None
    pages = found.group(1) if found else "?"
    n_fig = len({Path(rel).stem for st in stamps.values() for rel in st["outputs"] if rel.endswith(".png")})
    log(f"PDF {time.perf_counter() - t0:.1f} s -> {target} ({target.stat().st_size / 1e6:.1f} MB, {pages} pages, "
        f"all {n_fig} figures)")
    return 0


def _revision() -> str:
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=ROOT, capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fidelity", choices=("quick", "full"), default="full")
    ap.add_argument("--only", nargs="*", help="chapters to (re-)execute")
    ap.add_argument("-p", "--param", action="append", help="chapter parameter override name=value (with --only)")
    ap.add_argument("--params", help='parameter overrides in one string: "a=1 b=[1, 2]" (with --only)')
    ap.add_argument("--params-env", metavar="VAR", help="read that string from environment variable VAR "
                                                          "(make chapter PARAMS=...)")
    ap.add_argument("--force", action="store_true", help="re-execute even if nothing changed")
    ap.add_argument("--execute-only", action="store_true", help="execute notebooks, do not build HTML")
    ap.add_argument("--pdf", action="store_true", help="also build the whole book as one PDF (XeLaTeX): "
                    "_build/book.pdf")
    ap.add_argument("--out", help="folder for executed notebooks (default _build/site); the HTML then goes "
                                  "to <out>/../_build/html")
    ap.add_argument("--root", help="source tree to build (default: this repository, or $FLAPPING_BOOK_ROOT)")
    ap.add_argument("--jobs", type=int, default=(os.cpu_count() or 2) + 1,
                    help="chapters executed at once (default: cores + 1, which hides kernel start-up latency)")
    ap.add_argument("--timeout", type=int, default=600, help="per-cell timeout in seconds")
    ap.add_argument("--progress-every", type=float, default=5.0, help="seconds between progress reports")
    args = ap.parse_args(argv)
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, _raise_interrupt)
    # Ctrl-C raises KeyboardInterrupt even when the parent ignored SIGINT (a shell starts background
    # jobs, `cmd &`, with SIGINT ignored, and Python then installs no handler of its own)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    t0 = time.perf_counter()
    try:
        rc = run(args)
    except KeyboardInterrupt:   # before any chapter started (e.g. waiting for the lock)
        end_descendants()
        rc = INTERRUPTED
    print(f"total {time.perf_counter() - t0:.1f} s", flush=True)
    if rc == INTERRUPTED:
        os._exit(rc)   # no waiting for the worker pool's threads at exit: its processes are gone
    return rc


if __name__ == "__main__":
    sys.exit(main())
