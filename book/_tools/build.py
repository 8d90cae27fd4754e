#!/usr/bin/env python
"""Build the book: execute the chapters with papermill, then Jupyter Book on the executed notebooks.

Each source ``book/<name>.md`` (a jupytext MyST notebook) is converted into
``_build/site-notebooks``, executed by papermill in ``_build/site-staging/<name>`` (its own
working directory and figure folder), and only a chapter that finished is moved into
``_build/site`` with its stamp: the hash of what it ran (the converted notebook's code cells, its
parameters, the lock, and the package modules it imported, recorded by a hidden last cell)
and the SHA-256 of every file it wrote.  A chapter runs again when any of that changed; when only
its Markdown changed, the executed page takes the new prose and keeps its outputs.
Parameters (``-p``, ``--params``, ``--params-env``) are checked against the chapter's
parameters cell (read with ``papermill.inspect_notebook``) and the range each declares at the
start of its comment, before anything runs.  One build per build folder (a lock); Ctrl-C ends
every process the build started and keeps the previous good pages; a build killed outright
takes its processes with it.  Then ``jupyter-book build -W`` writes ``_build/html``, reusing
Sphinx's saved state only when it is byte for byte what the last successful build recorded.

    python book/_tools/build.py [--fidelity quick] [--only NAME -p name=value] [--execute-only] [--root DIR]
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import functools
import hashlib
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

HOOK = "flapping_formations_modules"  # metadata key written by the dependency-recording cell
PACKAGE = "flapping_formations"
QUICK = "quick_parameters"            # the parameters cell's dict of quick-fidelity values
# How chapters are executed; part of every chapter's hash (bump when execution semantics change).
# One BLAS thread per kernel: the chapters run in parallel on few cores (threads spin against each other).
EXECUTION = {"version": 5, "MPLBACKEND": "module://matplotlib_inline.backend_inline", "BLAS_THREADS": "1"}
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
INTERRUPTED = 130
HTML_STAMP, PDF_STAMP = "_html.json", "_pdf.json"   # beside _hashes.json: what the last Sphinx run left
REPORT = "_execution.json"                          # the execution report's data
PUBLISHED = ("_images", "_downloads")               # files Sphinx copies only for the pages it writes
SHA256 = re.compile(r"[0-9a-f]{64}\Z")
CHAPTER_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*\Z")


class ParameterError(ValueError):
    """A chapter parameter that does not exist, or a value of the wrong type or outside its range."""


def set_root(root) -> None:
    """Point the build at a source tree (``book/``, ``src/``, ``environment.lock``, ``_toc.yml``)."""
    global ROOT, BOOK, SRC, LOCK, TOOLS
    ROOT = Path(root).resolve()
    BOOK, TOOLS = ROOT / "book", ROOT / "book" / "_tools"
    SRC, LOCK = ROOT / "src" / PACKAGE, ROOT / "environment.lock"


set_root(os.environ.get("FLAPPING_BOOK_ROOT") or Path(__file__).resolve().parents[2])


def chapters() -> list[str]:
    """Every page of ``_toc.yml``, in order (root, then parts, chapters, sections)."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    names = [toc["root"]]
    for part in toc.get("parts", [{"chapters": toc.get("chapters", [])}]):
        for ch in part.get("chapters", []):
            names += [ch["file"]] + [s["file"] for s in ch.get("sections", [])]
    return names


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


def log(msg: str) -> None:
    print(msg, flush=True)


# ------------------------------------------------------------------ dependencies and hashes

def _relative_path(text) -> bool:
    """``text`` is a relative path that stays below the folder it is joined to (no ``..``, not absolute)."""
    if not isinstance(text, str) or not text or "\0" in text or "\\" in text:
        return False
    return not Path(text).is_absolute() and ".." not in Path(text).parts


def inside(folder: Path, rel) -> bool:
    """``folder / rel`` is inside ``folder`` after resolving every link (never a path outside the build)."""
    return _relative_path(rel) and (folder.resolve() / rel).resolve().is_relative_to(folder.resolve())


def _valid_deps(deps) -> bool:
    return isinstance(deps, dict) and set(deps) <= {"modules", "files", "globs"} and all(
        isinstance(deps.get(k, []), list) and all(isinstance(x, str) for x in deps.get(k, []))
        for k in ("modules", "files", "globs")) and all(
        _relative_path(x) for k in ("files", "globs") for x in deps.get(k, []))


def dependency_files(deps) -> list[Path]:
    """The files a chapter depended on at its last run (modules, files, globs); every package file if unknown."""
    if not _valid_deps(deps) or not deps:
        return sorted(SRC.rglob("*.py"))
    files = set()
    for mod in deps.get("modules", []):
        if re.fullmatch(r"[A-Za-z_][\w.]*", mod):
            base = SRC.joinpath(*mod.split(".")[1:])
            files.update(c for c in (base.with_suffix(".py"), base / "__init__.py") if c.exists())
    files.update(ROOT / f for f in deps.get("files", []))
    for pattern in deps.get("globs", []):
        files.update(p for p in ROOT.glob(pattern) if p.is_file())
    return sorted(files)


def chapter_hash(nb_bytes: bytes, params: dict, deps) -> str:
    """Content hash of one chapter run: what executes of the notebook as converted (its metadata and code
    cells; the Markdown cells are prose, see ``new_prose``), parameters, lock, dependencies."""
    nb = json.loads(nb_bytes)
    code = [[c["source"], c.get("metadata", {}).get("tags", [])] for c in nb["cells"] if c["cell_type"] == "code"]
    h = hashlib.sha256()
    for part in (json.dumps([nb.get("metadata"), code], sort_keys=True).encode(),
                 json.dumps(params, sort_keys=True).encode(), LOCK.read_bytes(),
                 json.dumps(EXECUTION, sort_keys=True).encode()):
        h.update(_sha(part).encode())
    for f in dependency_files(deps):
        h.update(str(f.relative_to(ROOT) if f.is_relative_to(ROOT) else f).encode())
        h.update((_dependency_sha(f) or "missing").encode())
    return h.hexdigest()


_READ_OF_A_CHAPTER = re.compile(r"\A---\n(?s:.*?)^---$|^```\{code-cell\}(?s:.*?)^```|^#{1,6} [^\n]*$", re.M)


def _dependency_sha(f: Path) -> str | None:
    """SHA-256 of a dependency; of a chapter source (``book/*.md``, which the pages generated from all
    sources read: figindex) only what other pages read of it, its front matter, code cells and headings,
    so that an edit of its prose re-runs no other page."""
    if f.suffix != ".md" or f.parent != BOOK:
        return _file_sha(f)
    try:
        text = f.read_text()
    except (OSError, UnicodeDecodeError):
        return None
    return _sha("\n".join(m.group(0) for m in _READ_OF_A_CHAPTER.finditer(text)).encode())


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


# ------------------------------------------------------------------ parameters (papermill's inspection)

def parameter_cell(nb):
    return next((c for c in nb.cells if c.cell_type == "code" and "parameters" in c.metadata.get("tags", [])), None)


@functools.lru_cache(maxsize=None)
def _inspect(source: str) -> tuple:
    """(name, default text, literal value or None, help) per parameter, by ``papermill.inspect_notebook``."""
    import nbformat
    import papermill
    from papermill.log import logger
    nb = nbformat.v4.new_notebook(metadata={"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}})
    nb.cells = [nbformat.v4.new_code_cell(source, metadata={"tags": ["parameters"]})]
    with tempfile.TemporaryDirectory() as tmp, _captured(logger) as unread:
        nbformat.write(nb, f"{tmp}/cell.ipynb")
        found = papermill.inspect_notebook(f"{tmp}/cell.ipynb")
    if unread:   # papermill reads one assignment a line; its pattern cannot take an "=" in the comment
        raise ParameterError(f"papermill cannot read the parameters cell: {unread[0]} (one `name = value  "
                             "# range and words` a line, no '=' in the comment)")
    out = []
    for p in found.values():
        try:
            value = ast.literal_eval(p["default"])
        except (ValueError, SyntaxError):
            value = None
        out.append((p["name"], p["default"], value, p["help"]))
    return tuple(out)


@contextlib.contextmanager
def _captured(logger):
    import logging
    warnings = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = lambda record: warnings.append(record.getMessage())
    logger.addHandler(handler)
    old, logger.propagate = logger.propagate, False
    try:
        yield warnings
    finally:
        logger.removeHandler(handler)
        logger.propagate = old


def _all_parameters(nb) -> tuple:
    cell = parameter_cell(nb)
    return _inspect(cell.source) if cell is not None else ()


def chapter_parameters(nb) -> list[tuple[str, str, object]]:
    """(name, source text of the default, literal value or None) of each parameter (not ``quick_parameters``)."""
    return [(n, text, value) for n, text, value, _ in _all_parameters(nb) if n != QUICK]


def quick_values(nb) -> dict:
    """The chapter's declared quick-fidelity values (``quick_parameters = {...}`` in its parameters cell)."""
    for n, text, value, _ in _all_parameters(nb):
        if n == QUICK:
            if not isinstance(value, dict):
                raise ParameterError(f"{QUICK} must be a dict literal of parameter values; got {text}")
            return value
    return {}


def _kind(value):
    """The type a parameter declared with ``value`` accepts: a name, or ('list', element kind)."""
    for t, name in ((bool, "bool"), (int, "int"), (float, "float"), (str, "str"), (dict, "dict")):
        if isinstance(value, t):
            return name
    if isinstance(value, (list, tuple)):
        kinds = {_kind(v) for v in value}
        kinds = {"float"} if kinds == {"int", "float"} else kinds
        return ("list", kinds.pop() if len(kinds) == 1 else "any")
    return "any"


def _kind_name(kind) -> str:
    return kind if not isinstance(kind, tuple) else "list" if kind[1] == "any" else f"list of {_kind_name(kind[1])}"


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
    rows = [f"  {n}: {_kind_name(_kind(v)) if v is not None else 'any'} = {text}" for n, text, v in chapter_parameters(nb)]
    return "\n".join(rows) or "  (none)"


def check_parameters(name: str, nb, values: dict, source: str) -> dict:
    """``values`` coerced to the types of the chapter's defaults, then checked against the declared ranges."""
    declared = {n: (text, v) for n, text, v in chapter_parameters(nb)}
    ranges = declared_ranges(name, nb)
    out = {}
    for key, value in values.items():
        if key not in declared:
            raise ParameterError(f"{source}: chapter '{name}' has no parameter {key!r}. Its parameters "
                                 f"(name: type = default):\n{parameter_table(nb)}")
        text, default = declared[key]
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
            allowed = ranges[key][1] if ranges.get(key) else "finite numbers"
            raise ParameterError(f"{source}: parameter {key!r} of chapter '{name}' = {value!r} is refused: {why}. "
                                 f"Allowed: {allowed} (declared in book/{name}.md next to its default {key} = {text})")
    return out


# ------------------------------------------------------------------ declared ranges
#
# Each parameter's comment (papermill's "help") starts with the values it accepts:
#     k_max = 60          # [1, 400] highest mode          closed range; ( or ) for an open end
#     fidelity = "full"   # {"quick", "full"}              a choice of literals;  A | B: either
#     cases = [[0.3, 1]]  # [(0, 3], {1, -1}] (gap, sign)  a record: one spec per component
#     d_range = [0.1, 1]  # (0, 5] len 2 increasing        for a list: each element, and modifiers
# A list must not be empty; no number anywhere in a value may be NaN or infinite.

_TOKEN = re.compile(r"""\s*(?:(?P<punct>[\[\](){},|])|(?P<str>"[^"]*"|'[^']*')|"""
                    r"""(?P<num>[-+]?(?:inf|(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?))|(?P<word>[A-Za-z_]\w*))""")


def parse_range(comment: str):
    """(spec, text of the declaration, length bounds or None, increasing) at the start of a parameter's
    comment, or None when it does not start with one (``ParameterError`` if malformed)."""
    text = comment.lstrip("#").strip()
    if not text or text[0] not in "[({":
        return None
    pos = 0

    def peek(at=None):
        m = _TOKEN.match(text, pos if at is None else at)
        return (m.lastgroup, m.group(m.lastgroup), m.end()) if m else (None, None, pos)

    def take(*expected):
        nonlocal pos
        kind, tok, end = peek()
        if tok is None or (expected and tok not in expected):
            raise ParameterError(f"expected {' or '.join(map(repr, expected)) or 'more'} at {text[pos:]!r}")
        pos = end
        return kind, tok

    def number():
        kind, tok = take()
        if kind != "num":
            raise ParameterError(f"expected a number, got {tok!r}")
        return float(tok)

    def items(close, item):
        out = [item()]
        while peek()[1] == ",":
            take(",")
            out.append(item())
        take(close)
        return tuple(out)

    def literal():
        kind, tok = take()
        if kind in ("str", "num") or tok in ("None", "True", "False"):
            return float(tok) if "inf" in tok else ast.literal_eval(tok)
        raise ParameterError(f"a choice must list literals; got {tok!r}")

    def single():
        _, tok, end = peek()
        if tok == "{":
            take("{")
            return ("choice", items("}", literal))
        if tok == "(" or (tok == "[" and peek(end)[0] == "num"):
            take()
            lo, _, hi = number(), take(","), number()
            close = take("]", ")")[1]
            if not lo <= hi:
                raise ParameterError(f"empty range {tok}{lo}, {hi}{close}")
            return ("interval", lo, hi, tok == "(", close == ")")
        if tok == "[":
            take("[")
            return ("record", items("]", spec))
        raise ParameterError(f"expected [a, b], (a, b], {{choices}} or [spec, ...] at {text[pos:]!r}")

    def spec():
        alts = [single()]
        while peek()[1] == "|":
            take("|")
            alts.append(single())
        return alts[0] if len(alts) == 1 else ("union", tuple(alts))

    found = spec()
    length, increasing = None, False
    while True:
        tok = peek()[1]
        if tok == "len" and length is None:
            take()
            if peek()[1] == "[":
                take("[")
                lo, _, hi, _ = number(), take(","), number(), take("]")
            else:
                lo = hi = number()
            length = (int(lo), int(hi))
        elif tok == "increasing" and not increasing:
            take()
            increasing = True
        else:
            return found, text[:pos].strip(), length, increasing


def declared_ranges(name: str, nb) -> dict:
    """{parameter: parse_range(its help) or None} for every parameter of the chapter."""
    out = {}
    for pname, _, _, comment in _all_parameters(nb):
        if pname != QUICK:
            try:
                out[pname] = parse_range(comment)
            except ParameterError as exc:
                raise ParameterError(f"book/{name}.md: the range declared for parameter {pname!r} "
                                     f"({comment!r}) cannot be read: {exc}") from None
    return out


def _not_finite(value):
    """A NaN or infinite number anywhere in ``value``, or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return value
    values = value.values() if isinstance(value, dict) else value if isinstance(value, (list, tuple)) else ()
    return next((bad for bad in map(_not_finite, values) if bad is not None), None)


def _spec_text(spec) -> str:
    kind = spec[0]
    if kind == "interval":
        num = lambda x: repr(int(x)) if x.is_integer() else repr(x)   # noqa: E731
        return f"{'(' if spec[3] else '['}{num(spec[1])}, {num(spec[2])}{')' if spec[4] else ']'}"
    if kind == "choice":
        return "{" + ", ".join(json.dumps(v) if isinstance(v, str) else repr(v) for v in spec[1]) + "}"
    if kind == "record":
        return "[" + ", ".join(map(_spec_text, spec[1])) + "]"
    return " | ".join(map(_spec_text, spec[1]))


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _outside(spec, value) -> bool:
    kind = spec[0]
    if kind == "interval":
        _, lo, hi, lo_open, hi_open = spec
        return not _is_number(value) or not ((lo < value if lo_open else lo <= value) and
                                             (value < hi if hi_open else value <= hi))
    if kind == "choice":
        return not any(type(value) is type(c) and value == c or (_is_number(c) and _is_number(value) and value == c)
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
        return "an empty list; it needs at least one element" + (f", each in {_spec_text(declared[0])}" if declared else "")
    if declared is None:
        return None
    spec, _, length, increasing = declared
    if not isinstance(default, (list, tuple)):
        return f"outside {_spec_text(spec)}" if _outside(spec, value) else None
    for v in value:
        if _outside(spec, v):
            return f"the element {v!r} is outside {_spec_text(spec)}"
    if length is not None and not length[0] <= len(value) <= length[1]:
        return f"{len(value)} elements; it takes {length[0] if length[0] == length[1] else f'{length[0]} to {length[1]}'}"
    if increasing and any(not a < b for a, b in zip(value, value[1:])):
        return "not strictly increasing"
    return None


def _parse_value(text: str):
    """A parameter value: a Python literal (as in the parameters cell), else YAML (``true``, bare words)."""
    with contextlib.suppress(ValueError, SyntaxError):
        return ast.literal_eval(text.strip())
    try:
        return yaml.safe_load(text.strip())
    except yaml.YAMLError as exc:
        raise ParameterError(f"cannot read the value {text.strip()!r}: {exc}") from None


def _add(out: dict, key: str, value) -> None:
    if key in out:
        raise ParameterError(f"parameter {key!r} is given twice; give each parameter once")
    out[key] = value


def parse_params_text(text: str, out=None) -> dict:
    """``"a=1 b=[1, 2] c=text"`` -> dict; a value runs until the next ``name=``, so it may hold spaces."""
    out = {} if out is None else out
    text = text.strip()
    marks = list(re.finditer(r"(?:^|\s+)([A-Za-z_]\w*)=", text))
    if text and (not marks or marks[0].start() != 0):
        raise ParameterError(f"parameters must look like name=value ...; got {text!r}")
    for m, nxt in zip(marks, marks[1:] + [None]):
        _add(out, m.group(1), _parse_value(text[m.end():nxt.start() if nxt else len(text)]))
    return out


def _shown_value(value) -> str:
    """A parameter value as it would be written in ``make chapter PARAMS="..."``."""
    if isinstance(value, str):
        return value if value and value.replace("_", "").isalnum() else repr(value)
    return json.dumps(value, separators=(", ", ": "))


def rerun_cell_source(name: str, nb, params: dict) -> str:
    """Markdown for the 'Re-running this chapter' section appended to every chapter notebook."""
    rows, example = [], None
    for pname, text, value in chapter_parameters(nb):
        given = pname in params
        rows.append(f"| `{pname}` | `{_shown_value(params[pname]) if given else text.strip()}`"
                    f"{' (set for this build)' if given else ''} |")
        if example is None and pname != "fidelity" and value is not None and not isinstance(value, bool):
            example = f"{pname}={_shown_value(value)}"
    table = "\n".join(["| parameter | value used on this page |", "|---|---|", *rows])
    quick = quick_values(nb)
    quick_note = ("instead of the defaults: " + ", ".join(f"`{k}={_shown_value(v)}`" for k, v in quick.items())
                  if quick else "with the same values")
    return f"""## Re-running this chapter

This page is the executed notebook `{name}.ipynb` (the download button at the top offers it with all
outputs). Its parameters (the first cell, tagged `parameters`) were:

{table}

The quick version (`FIDELITY=quick`) runs with the values of the cell's `{QUICK}` dict {quick_note}.
To execute it again with other values and rebuild the book, run from the repository root (values as
Python literals, separated by spaces):

```bash
make chapter NAME={name} PARAMS="{example or 'fidelity=quick'}"
```

`FIDELITY=quick make chapter NAME={name}` runs the quick version used by the tests; values given in
`PARAMS` take precedence over it. A misspelt name, a value of the wrong type, or a value outside the
range declared at the start of the parameter's comment (`[a, b]`, `(a, b]`, `{{"a", "b"}}`; NaN and
inf never) stops the build before anything runs. The values used end up in the notebook metadata
(`metadata.papermill.parameters`) and in the metadata of every figure file.
"""


# ------------------------------------------------------------------ conversion

def read_source(name: str):
    return read_source_path(BOOK / f"{name}.md")


def read_source_path(path: Path):
    import jupytext
    return jupytext.read(path)


def convert(name: str, dest: Path, params: dict, nb) -> Path:
    """jupytext MyST -> ipynb, plus the 'Re-running' section and a hidden dependency-recording cell."""
    import nbformat
    if name != chapters()[0] and parameter_cell(nb) is not None:
        nb.cells.append(nbformat.v4.new_markdown_cell(rerun_cell_source(name, nb, params)))
    cell = nbformat.v4.new_code_cell(DEPENDENCY_CELL % {"root": str(ROOT), "hook": HOOK, "pkg": PACKAGE})
    cell.metadata["tags"] = ["remove-cell"]
    nb.cells.append(cell)
    nb.metadata.setdefault("kernelspec", {"display_name": "Python 3", "language": "python"})["name"] = "python3"
    for i, c in enumerate(nb.cells):  # deterministic ids: an unchanged source gives an unchanged hash
        c["id"] = f"cell-{i}"
    return write_notebook(nb, dest / f"{name}.ipynb")


def write_notebook(nb, path: Path) -> Path:
    """Write ``nb`` to ``path`` atomically (a temporary file beside it, then a rename)."""
    import nbformat
    tmp = path.with_name(f".{path.name}.tmp")
    nbformat.write(nb, tmp)
    tmp.replace(path)
    return path


def new_prose(page: Path, converted: Path):
    """The executed ``page`` with the Markdown cells of ``converted`` (a source whose code, parameters and
    dependencies are those the page ran: the stamp's hash says so), or None when its prose is unchanged
    or the two do not line up cell for cell (then the chapter runs again)."""
    import nbformat
    new, old = nbformat.read(converted, as_version=4), nbformat.read(page, as_version=4)
    ran = [c for c in old.cells if c.cell_type == "code"]
    cells, k = [], 0
    for c in new.cells:
        if c.cell_type != "code":
            cells.append(c)
            continue
        if k >= len(ran) or ran[k].source != c.source:
            return None
        cells.append(ran[k])
        k += 1
        if k < len(ran) and "injected-parameters" in ran[k].metadata.get("tags", []):   # papermill's, after it
            cells.append(ran[k])
            k += 1
    prose = [c.source for c in cells if c.cell_type != "code"]
    if k != len(ran) or prose == [c.source for c in old.cells if c.cell_type != "code"]:
        return None
    for i, c in enumerate(cells):
        c["id"] = f"cell-{i}"
    old.cells = cells
    return old


def _finish_notebook(path: Path):
    """Hide papermill's injected-parameters cell (papermill does not copy the tags); returns the
    dependencies the last cell recorded and a note on the slowest cell."""
    import nbformat
    nb = nbformat.read(path, as_version=4)
    deps, slow = None, (0.0, 0, "")
    for i, cell in enumerate(nb.cells):
        tags = cell.metadata.get("tags", [])
        if "injected-parameters" in tags and "remove-cell" not in tags:
            cell.metadata["tags"] = tags + ["remove-cell"]
        dur = cell.metadata.get("papermill", {}).get("duration") or 0.0
        if cell.cell_type == "code" and dur > slow[0]:
            slow = (dur, i, next((ln.strip()[:50] for ln in cell.source.splitlines() if ln.strip()), ""))
        for output in cell.get("outputs", []):
            data = output.get("data", {}).get("application/json")
            if isinstance(data, dict) and HOOK in data:
                deps = data[HOOK]
    nbformat.write(nb, path)
    return deps, f"slowest cell #{slow[1]} {slow[0]:.1f} s: {slow[2]}" if slow[0] else ""


# ------------------------------------------------------------------ execution

# One process per chapter, killed with the build even if the build is killed outright (setpriv's
# PR_SET_PDEATHSIG); its kernel follows it (ipykernel exits when its parent, JPY_PARENT_PID, is gone).
RUNNER = """\
import json, sys, papermill
a = json.load(open(sys.argv[1]))
try:
    papermill.execute_notebook(a["input"], a["output"], parameters=a["params"], kernel_name="python3", cwd=a["cwd"],
                               execution_timeout=a["timeout"], progress_bar=False)
except Exception as exc:
    print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
    sys.exit(1)
"""


def _progress_line(path: Path) -> str:
    try:
        lines = path.read_text(errors="replace").replace("\r", "\n").split("\n")
    except OSError:
        return ""
    return next((ln.strip() for ln in reversed(lines) if ln.strip()), "")


class Job:
    """One chapter to execute: its converted notebook, parameters and staging folder."""

    def __init__(self, name, nb_path, nb_bytes, params, seconds, staging):
        self.name, self.nb_path, self.nb_bytes, self.params = name, nb_path, nb_bytes, params
        self.seconds, self.staging, self.started = seconds, staging, None


def schedule(todo: list) -> list:
    """Longest first (the time of the last run; a new chapter by its length).  Of the pages sharing the
    errata checks (``cached_checks``: computed once, by whichever asks first) the first goes first, the
    others last (they would only wait for it while holding a worker)."""
    texts = {job.name: (BOOK / f"{job.name}.md").read_text() for job in todo if job.seconds is None}
    first_checks = next((name for name, text in texts.items() if "cached_checks(" in text), None)

    def expected(job):
        if job.seconds is not None:
            return job.seconds
        if "cached_checks(" in texts[job.name]:
            return float("inf") if job.name == first_checks else 0.0
        return len(texts[job.name]) / 2000.0
    return sorted(todo, key=lambda job: -expected(job))


# ------------------------------------------------------------------ stamps

def _is_sha(value) -> bool:
    return isinstance(value, str) and bool(SHA256.match(value))


def stamp_problem(site: Path, name, stamp) -> str | None:
    """Why one entry of the stamps file breaks its schema (``None``: it follows it).

    ``{"hash": sha256, "outputs": {path inside site: sha256}, "deps": deps or null, "params": {...},
    "seconds": number >= 0 or null}`` (the build deletes outputs a chapter no longer makes: a path
    elsewhere would delete a file outside the build)."""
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
    s = stamp.get("seconds")
    if s is not None and not (_is_number(s) and 0 <= s < 1e9):
        return f"{name}: seconds {s!r} is not a number of seconds"
    return None


def read_stamps(path: Path) -> dict:
    """The stamps file if every entry follows the schema; else (unreadable too) ``{}``: every chapter runs again."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except (OSError, ValueError) as exc:
        log(f"[stamps]   {path} is unreadable ({type(exc).__name__}): every chapter runs again")
        return {}
    problem = "not a dict" if not isinstance(data, dict) else \
        next(filter(None, (stamp_problem(path.parent, n, s) for n, s in data.items())), None)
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
        if actual != sha:
            return f"{rel} is missing" if actual is None else f"{rel} was modified"
    return None


# ------------------------------------------------------------------ processes, signals, lock

def descendants() -> list[int]:
    """Every living process below this one, from ``/proc`` (empty elsewhere)."""
    children: dict[int, list[int]] = {}
    for d in filter(str.isdigit, os.listdir("/proc") if os.path.isdir("/proc") else []):
        with contextlib.suppress(OSError, IndexError):
            with open(f"/proc/{d}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            if fields[0] != "Z":   # zombies are already dead
                children.setdefault(int(fields[1]), []).append(int(d))
    out, stack = [], [os.getpid()]
    while stack:
        kids = children.get(stack.pop(), [])
        out += kids
        stack += kids
    return out


def end_descendants(grace: float = 3.0) -> None:
    """SIGTERM every process this build started (workers, kernels, ...), SIGKILL what is left after ``grace``."""
    deadline, sig = time.monotonic() + grace, signal.SIGTERM
    while (pids := descendants()) and time.monotonic() < deadline + grace:
        for p in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p, sig)
        time.sleep(0.1)
        sig = signal.SIGKILL if time.monotonic() > deadline else sig


def _raise_interrupt(signum, _frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


@contextlib.contextmanager
def deferred_signals():
    """Hold Ctrl-C and SIGTERM while a finished chapter is moved into place (they arrive after)."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def build_lock(site: Path):
    """One build per build folder: a second one waits (and says so)."""
    import fcntl
    path = site.parent / f".{site.name}.lock"
    with open(path, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            log(f"[lock]     another build (pid {fh.read().strip() or '?'}) is using {site}; waiting for it to finish")
            fcntl.flock(fh, fcntl.LOCK_EX)
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        yield


def _with_parent(cmd: list[str]) -> list[str]:
    """``cmd`` run so that it dies with the build even if the build is killed outright (util-linux setpriv)."""
    return ["setpriv", "--pdeathsig", "KILL", "--", *cmd] if shutil.which("setpriv") else cmd


def _os_error(exc: OSError) -> str:
    """``[Errno 28] No space left on device: '<file>'`` in words: what failed, on which file."""
    return f"{exc.strerror or exc}{f': {exc.filename}' if getattr(exc, 'filename', None) else ''}"


# ------------------------------------------------------------------ the build

def _revision() -> str:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=ROOT, capture_output=True,
                              text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _environment(args, site: Path) -> dict:
    env = dict(os.environ, FLAPPING_FORMATIONS_REVISION=_revision(), FLAPPING_BOOK_ROOT=str(ROOT),
               # every figure as PNG (shown on the page) and CSV; PDF copies only in the published book
               FLAPPING_FORMATIONS_FIGURE_FORMATS="png" if args.fidelity == "quick" else "png,pdf",
               FLAPPING_FORMATIONS_CACHE=str(site.parent / "cache"),   # derivations and checks shared by chapters
               MPLBACKEND=EXECUTION["MPLBACKEND"], PYTHONWARNINGS="ignore::DeprecationWarning",
               PYDEVD_DISABLE_FILE_VALIDATION="1")
    env.update({var: EXECUTION["BLAS_THREADS"] for var in THREAD_VARIABLES})
    # the chapters import the package and the book helpers from the tree being built
    env["PYTHONPATH"] = os.pathsep.join([str(SRC.parent), str(TOOLS)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    return env


def plan(args, names: list[str]) -> dict:
    """Read, check and parametrise every chapter, before anything runs: {name: (nb, params, asked)}."""
    overrides = {}
    for item in args.param or []:
        if "=" not in item:
            raise ParameterError(f"parameter {item!r} must look like name=value")
        _add(overrides, item.split("=", 1)[0].strip(), _parse_value(item.split("=", 1)[1]))
    parse_params_text(args.params or "", overrides)
    parse_params_text(os.environ.get(args.params_env, "") if args.params_env else "", overrides)
    if overrides and not args.only:
        raise ParameterError(f"parameters (-p, PARAMS) given: {' '.join(sorted(overrides))}, but they need the "
                             "chapter(s) they are for: --only NAME (make chapter NAME=... PARAMS=...); "
                             "make book and make quick-book take no PARAMS")
    bare = overrides and [n for n in args.only if not is_notebook(n) or parameter_cell(read_source(n)) is None]
    if bare:
        raise ParameterError(f"parameters (-p, PARAMS) given: {' '.join(sorted(overrides))}, but page(s) "
                             f"{', '.join(bare)} have no parameters cell: no parameter applies to them")
    if "fidelity" in overrides:
        raise ParameterError("fidelity is chosen with --fidelity (FIDELITY=quick|full), not as a parameter")
    out = {}
    for name in filter(is_notebook, names):
        nb = read_source(name)
        params = {"fidelity": args.fidelity}
        if args.fidelity == "quick":
            params.update(check_parameters(name, nb, quick_values(nb), f"{QUICK} of book/{name}.md"))
        if name in (args.only or []):
            params.update(check_parameters(name, nb, overrides, "PARAMS"))
        out[name] = (nb, params, name in (args.only or names))
    return out


def run(args) -> int:
    if args.root:
        set_root(args.root)
    names = chapters()
    absent = [n for n in names if not (BOOK / f"{n}.md").exists()]
    unknown = [n for n in args.only or [] if n not in names]
    if absent or unknown:
        raise SystemExit(f"_toc.yml lists chapter(s) without a source book/<name>.md: {absent}" if absent else
                         f"unknown chapter(s) {unknown}; chapters are {names}")
    try:
        planned = plan(args, names)
    except ParameterError as exc:
        print(f"BUILD STOPPED before running anything: {exc}", file=sys.stderr)
        return 2
    site = Path(args.out).resolve() if args.out else ROOT / "_build" / "site"
    staging = site.parent / (site.name + "-staging")
    html = (ROOT if site == (ROOT / "_build" / "site").resolve() else site.parent) / "_build" / "html"
    try:
        site.mkdir(parents=True, exist_ok=True)
        lock = build_lock(site)
        lock.__enter__()
    except OSError as exc:   # a read-only or full build folder (or a file where a folder should be)
        print(f"BUILD FAILED: cannot write the build folder {site.parent} ({_os_error(exc)})", file=sys.stderr)
        return 1
    todo = []
    try:
        return _run_locked(args, names, planned, site, staging, html, todo)
    except KeyboardInterrupt as exc:
        end_descendants()
        shutil.rmtree(staging, ignore_errors=True)
        log(f"[interrupted]{f' ({exc})' if str(exc) else ''} stopping: running chapter(s) abandoned, none started after")
        print("BUILD INTERRUPTED: finished chapters are kept, the others keep their previous page (if any)",
              file=sys.stderr, flush=True)
        return INTERRUPTED
    except OSError as exc:   # a full disk, a read-only folder: one line, nothing half-done left behind
        end_descendants()
        shutil.rmtree(staging, ignore_errors=True)
        if todo and not args.execute_only:
            shutil.rmtree(html, ignore_errors=True)   # never a half-built book looking complete
        print(f"BUILD FAILED: cannot write ({_os_error(exc)}); finished chapters are kept, the others keep their "
              "previous page (if any)", file=sys.stderr, flush=True)
        return 1
    finally:
        lock.__exit__(None, None, None)


def _run_locked(args, names, planned, site: Path, staging: Path, html: Path, todo: list) -> int:
    nbdir = site.parent / (site.name + "-notebooks")
    shutil.rmtree(staging, ignore_errors=True)   # left by a build that was killed
    for p in (nbdir, site / "figures", staging):
        p.mkdir(parents=True, exist_ok=True)
    env = _environment(args, site)
    stamps_path = site / "_hashes.json"
    stamps = read_stamps(stamps_path)
    for name in names:
        if name not in planned:
            (site / f"{name}.ipynb").unlink(missing_ok=True)  # a page that stopped being a notebook
            shutil.copy2(BOOK / f"{name}.md", site / f"{name}.md")
            continue
        (site / f"{name}.md").unlink(missing_ok=True)  # a page that became a notebook: one file per stem
        nb, params, asked = planned[name]
        if not asked and args.execute_only:
            continue  # not asked for; with HTML every page is checked (and re-run if stale): none is published stale
        nb_bytes = convert(name, nbdir, params, nb).read_bytes()
        prev = stamps.get(name) or {}
        reason = "forced" if args.force else stale_reason(site, prev, chapter_hash(nb_bytes, params, prev.get("deps")))
        page = None if reason else new_prose(site / f"{name}.ipynb", nbdir / f"{name}.ipynb")
        if page is not None:   # only the prose changed: the page takes it, nothing runs
            with deferred_signals():
                write_notebook(page, site / f"{name}.ipynb")
                prev["outputs"][f"{name}.ipynb"] = _file_sha(site / f"{name}.ipynb")
                write_stamps(stamps_path, stamps)
            log(f"[prose]    {name}: only its Markdown changed; the executed page takes the new text, nothing runs")
            continue
        if reason is None:
            log(f"[cached]   {name}")
            continue
        if prev:
            log(f"[stale]    {name}: {reason}")
        todo.append(Job(name, nbdir / f"{name}.ipynb", nb_bytes, params, prev.get("seconds"), staging / name))
    todo[:] = schedule(todo)
    t0 = time.perf_counter()
    failures = _execute_all(args, todo, site, env, stamps, stamps_path) if todo else []
    shutil.rmtree(staging, ignore_errors=True)
    log(f"executed {len(todo)} chapter(s) in {time.perf_counter() - t0:.1f} s on {args.jobs} worker(s)" if todo else
        "no chapter needed re-executing")
    if failures:
        if html.exists() and not args.execute_only:
            shutil.rmtree(html)  # never leave a half-built book looking complete
        print(f"BUILD FAILED: {len(failures)} chapter(s) failed: {', '.join(failures)}", file=sys.stderr)
        return 1
    if args.execute_only:
        return 0
    write_report(site, list(planned), {j.name: stamps[j.name]["seconds"] for j in todo}, stamps, args,
                 time.perf_counter() - t0, env["FLAPPING_FORMATIONS_REVISION"])
    rc = _build_html(site, html, stamps, env)
    return _build_pdf(site, stamps, env) if rc == 0 and args.pdf else rc


def write_report(site: Path, names: list, executed: dict, stamps: dict, args, seconds: float, revision: str):
    """``_execution.json`` beside the executed notebooks: the execution report page's data (``paperrefs``)."""
    import platform
    rows = [{"chapter": n, "status": "executed", "cached": False, "seconds": round(executed[n], 2)} if n in executed
            else {"chapter": n, "status": "executed earlier", "cached": True, "seconds": stamps[n].get("seconds")}
            for n in names if n in executed or stamps.get(n)]
    write_stamps(site / REPORT, {
        "rows": rows, "fidelity": args.fidelity, "jobs": args.jobs, "execution_seconds": round(seconds, 2),
        "python": f"{platform.python_implementation()} {sys.version.split()[0]}", "platform": platform.platform(),
        "cpu_count": os.cpu_count(), "lock_sha256": _sha(LOCK.read_bytes()), "revision": revision,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())})


def _execute_all(args, todo, site, env, stamps, stamps_path) -> list[str]:
    """Run the jobs, ``args.jobs`` at once, each in a papermill process; commit each as it finishes."""
    pending, running, failures, last_line, next_report = list(todo), {}, [], {}, time.monotonic() + args.progress_every
    while pending or running:
        while pending and len(running) < max(1, args.jobs):
            job = pending.pop(0)
            log(f"[start]    {job.name}")
            job.started, job.t_wall = time.perf_counter(), time.time()
            shutil.rmtree(job.staging, ignore_errors=True)
            (job.staging / "figures").mkdir(parents=True)
            (job.staging / "progress.txt").write_text("")
            (job.staging / "run.json").write_text(json.dumps({
                "input": str(job.nb_path), "output": str(job.staging / f"{job.name}.ipynb"), "params": job.params,
                "cwd": str(job.staging), "timeout": args.timeout}))
            with open(job.staging / "papermill.log", "w") as out:
                running[job.name] = (job, subprocess.Popen(
                    _with_parent([sys.executable, "-c", RUNNER, str(job.staging / "run.json")]), stdout=out,
                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=job.staging,
                    env=dict(env, FLAPPING_FORMATIONS_OUTPUT=str(job.staging / "figures"),
                             FLAPPING_FORMATIONS_PROGRESS=str(job.staging / "progress.txt"))))
        time.sleep(0.1)
        if time.monotonic() > next_report:   # the latest progress-bar line of each running chapter, when it changed
            next_report = time.monotonic() + args.progress_every
            for name, (job, _) in running.items():
                line = _progress_line(job.staging / "progress.txt")
                if line and line != last_line.get(name):
                    log(f"[progress] {name}: {line}")
                    last_line[name] = line
        for name, (job, proc) in list(running.items()):
            if proc.poll() is None:
                continue
            del running[name]
            try:
                if proc.returncode != 0:
                    tail = (job.staging / "papermill.log").read_text(errors="replace").strip().splitlines()[-25:]
                    raise RuntimeError("\n".join(tail) or f"papermill exited with status {proc.returncode}")
                deps, slowest = _finish_notebook(job.staging / f"{job.name}.ipynb")
                _commit(job, deps, site, stamps, stamps_path, {j.name for j in pending} | set(running))
            except Exception as exc:  # report every failing chapter, then fail
                msg = str(exc)
                if isinstance(exc, RuntimeError) and not msg.startswith("chapter"):
                    failed = site.parent / "failed" / f"{job.name}.ipynb"
                    msg = (f"chapter '{job.name}' failed (the previous page, if any, is kept; the failed run is "
                           f"{failed})\n{msg}")
                    _keep_failed(job.staging / f"{job.name}.ipynb", failed)
                log(f"[FAILED]   {job.name}: {msg}")
                failures.append(job.name)
                continue
            log(f"[finished] {job.name}  {time.perf_counter() - job.started:6.1f} s  "
                f"({len(todo) - len(pending) - len(running)}/{len(todo)})  [{slowest}]")
    return failures


def _keep_failed(src: Path, dest: Path) -> None:
    """A failed chapter's notebook, for reading the error; a disk that cannot take it leaves no partial copy."""
    if src.exists():
        try:
            dest.parent.mkdir(exist_ok=True)
            shutil.copy2(src, dest)
        except OSError as exc:
            with contextlib.suppress(OSError):
                dest.unlink(missing_ok=True)
            log(f"[FAILED]   {src.stem}: its failed notebook could not be kept in {dest.parent} ({_os_error(exc)})")


def _commit(job, deps, site: Path, stamps: dict, stamps_path: Path, still_running: set) -> None:
    """Move a finished chapter's notebook and figures into the site, then write its stamp."""
    changed = [f for f in dependency_files(deps) + [LOCK] if f.exists() and f.stat().st_mtime > job.t_wall]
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
        for rel in stamps.get(job.name, {}).get("outputs", {}):
            if rel not in outputs and inside(site, rel):
                (site / rel).unlink(missing_ok=True)   # a figure this chapter no longer makes
        for p in figures:
            os.replace(p, site / "figures" / p.name)
        os.replace(job.staging / f"{job.name}.ipynb", site / f"{job.name}.ipynb")
        stamps[job.name] = {"hash": chapter_hash(job.nb_bytes, job.params, deps), "deps": deps, "params": job.params,
                            "seconds": round(time.perf_counter() - job.started, 2), "outputs": outputs}
        write_stamps(stamps_path, stamps)


# ------------------------------------------------------------------ what Sphinx reads back

def _folder_hashes(folder: Path, subfolders=("",)) -> dict:
    """SHA-256 of every file below ``folder`` (or below the named subfolders), by relative path."""
    return {p.relative_to(folder).as_posix(): _file_sha(p) or "unreadable"
            for s in subfolders if (folder / s).is_dir() for p in sorted((folder / s).rglob("*")) if not p.is_dir()}


def verify_sphinx_state(record: Path, doctrees: Path, html: Path | None = None) -> None:
    """Before Sphinx starts: discard what it would read back unless it is exactly what this build recorded.

    Sphinx unpickles ``environment.pickle`` and the ``*.doctree`` files of an incremental build: a
    file there that this build did not write (a restored CI cache, an edit) would run code, so the
    folder goes unless every file has the SHA-256 recorded after the last success.  The published
    files a no-change build does not copy again (``_images``, ``_downloads``) are checked likewise.
    The record is removed until the next success (an interrupted build leaves none to trust)."""
    try:
        saved = json.loads(record.read_text())
    except (OSError, ValueError):
        saved = {}
    if not (isinstance(saved, dict) and set(saved) <= {"doctrees", "published"} and all(
            isinstance(v, dict) and all(_relative_path(k) and _is_sha(h) for k, h in v.items()) for v in saved.values())):
        saved = {}
    if doctrees.exists() and _folder_hashes(doctrees) != saved.get("doctrees"):
        log(f"[html]     {doctrees} is not what this build recorded: removed, every page is read again")
        shutil.rmtree(doctrees)
    elif html is not None and html.exists():
        recorded, actual = saved.get("published", {}), _folder_hashes(html, PUBLISHED)
        bad = sorted(rel for rel in set(recorded) | set(actual) if recorded.get(rel) != actual.get(rel))
        if bad:
            log(f"[html]     {html / bad[0]} is {'missing' if bad[0] not in actual else 'not the file published'}"
                f"{f' (and {len(bad) - 1} more)' if len(bad) > 1 else ''}: the HTML is written again from scratch")
            shutil.rmtree(html)
            shutil.rmtree(doctrees, ignore_errors=True)
    record.unlink(missing_ok=True)


def record_sphinx_state(record: Path, doctrees: Path, html: Path | None = None) -> None:
    data = {"doctrees": _folder_hashes(doctrees), **({"published": _folder_hashes(html, PUBLISHED)} if html else {})}
    write_stamps(record, data)


def prune_published(html: Path) -> list[str]:
    """One copy of every published file: delete what no page links (an image or download of an earlier
    build, since Sphinx never removes one), the theme's source maps and its translation catalogues."""
    refs = re.compile(r"(?:%s)/[^\"'\s()<>#?]+" % "|".join(PUBLISHED))
    linked = {m for page in html.rglob("*") if page.suffix in (".html", ".js") and page.is_file()   # pages, hover data
              for m in refs.findall(page.read_text(errors="replace"))}
    gone = [p for folder in PUBLISHED if (html / folder).is_dir() for p in (html / folder).rglob("*")
            if p.is_file() and p.relative_to(html).as_posix() not in linked]
    # source maps (for browser debuggers) and the theme's translation catalogues (read by Sphinx, not a browser)
    gone += [p for pattern in ("*.map", "*.mo", "*.po") for p in (html / "_static").rglob(pattern)] \
        if (html / "_static").is_dir() else []
    for p in gone:
        p.unlink()
    for folder in PUBLISHED:                      # _downloads/<digest>/ folders left empty
        for d in sorted((html / folder).rglob("*"), reverse=True) if (html / folder).is_dir() else ():
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()
    return sorted(p.relative_to(html).as_posix() for p in gone)


def _jupyter_book(site: Path, out: Path, env: dict, *options) -> int:
    cmd = [str(Path(sys.executable).parent / "jupyter-book"), "build", str(site), "--path-output", str(out), *options]
    return subprocess.run(_with_parent(cmd), env=env).returncode


def _build_html(site: Path, html: Path, stamps: dict, env: dict) -> int:
    doctrees = html.parent / ".doctrees"      # jupyter-book --path-output X: X/_build/{html,.doctrees}
    verify_sphinx_state(site / HTML_STAMP, doctrees, html)
    owned = {rel for st in stamps.values() for rel in st["outputs"]}
    for p in (site / "figures").iterdir():   # figures of no current chapter (an older version of the book)
        if p.is_file() and f"figures/{p.name}" not in owned:
            p.unlink()
    for f in [ROOT / "_config.yml", ROOT / "_toc.yml", *BOOK.glob("*.bib")]:
        shutil.copy2(f, site / f.name)
    if (BOOK / "_static").is_dir():  # the book's stylesheet
        shutil.copytree(BOOK / "_static", site / "_static", dirs_exist_ok=True)
    t0 = time.perf_counter()
    rc = _jupyter_book(site, html.parents[1], env, "-W", "--keep-going", "-q")
    if rc != 0:
        shutil.rmtree(html, ignore_errors=True)
        print("BUILD FAILED: jupyter-book reported errors or warnings (see above)", file=sys.stderr)
        return rc
    shutil.rmtree(html / "figures", ignore_errors=True)   # (an older build's copy: the pages link Sphinx's)
    prune_published(html)
    record_sphinx_state(site / HTML_STAMP, doctrees, html)
    log(f"jupyter-book build {time.perf_counter() - t0:.1f} s -> {html / 'index.html'}")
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
    out, t0 = site.parent / "pdf", time.perf_counter()
    verify_sphinx_state(site / PDF_STAMP, out / "_build" / ".doctrees")
    rc = _jupyter_book(site, out, env, "--builder", "pdflatex", "-q")
    latex = out / "_build" / "latex"
    if rc != 0 or not (latex / "book.pdf").exists():
        print(f"PDF FAILED: jupyter-book/latexmk exit {rc} (the LaTeX log: {latex / 'book.log'})", file=sys.stderr)
        return rc or 1
    missing = pdf_missing_figures((latex / "book.tex").read_text(), stamps)
    if missing:
        print(f"PDF FAILED: {len(missing)} saved figure(s) not in the PDF: {', '.join(missing)}", file=sys.stderr)
        return 1
    from pdfbook import overfull_boxes
    wide = overfull_boxes((latex / "book.log").read_text(errors="replace"))
    if wide:   # a line or table wider than the text by more than 5 pt: reported (tests/test_pdf.py holds the rules)
        log(f"PDF WARNING: {len(wide)} overfull box(es) over 5 pt in {latex / 'book.log'}, the widest "
            f"{max(wide)[0]:.1f} pt ({max(wide)[1]})")
    record_sphinx_state(site / PDF_STAMP, out / "_build" / ".doctrees")
    target = site.parent / "book.pdf"
    shutil.copy2(latex / "book.pdf", target)
    n_fig = len({Path(rel).stem for st in stamps.values() for rel in st["outputs"] if rel.endswith(".png")})
    log(f"PDF {time.perf_counter() - t0:.1f} s -> {target} ({target.stat().st_size / 1e6:.1f} MB, all {n_fig} figures)")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fidelity", choices=("quick", "full"), default="full")
    ap.add_argument("--only", nargs="*", help="chapters to (re-)execute")
    ap.add_argument("-p", "--param", action="append", help="chapter parameter override name=value (with --only)")
    ap.add_argument("--params", help='parameter overrides in one string: "a=1 b=[1, 2]" (with --only)')
    ap.add_argument("--params-env", metavar="VAR", help="read that string from environment variable VAR")
    ap.add_argument("--force", action="store_true", help="re-execute even if nothing changed")
    ap.add_argument("--execute-only", action="store_true", help="execute notebooks, do not build HTML")
    ap.add_argument("--pdf", action="store_true", help="also build the whole book as one PDF: _build/book.pdf")
    ap.add_argument("--out", help="folder for executed notebooks (default _build/site); HTML in <out>/../_build/html")
    ap.add_argument("--root", help="source tree to build (default: this repository, or $FLAPPING_BOOK_ROOT)")
    ap.add_argument("--jobs", type=int, default=(os.cpu_count() or 2) + 1, help="chapters executed at once")
    ap.add_argument("--timeout", type=int, default=600, help="per-cell timeout in seconds")
    ap.add_argument("--progress-every", type=float, default=5.0, help="seconds between progress reports")
    args = ap.parse_args(argv)
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, _raise_interrupt)
    # Ctrl-C raises KeyboardInterrupt even when the parent ignored SIGINT (`make book &`)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    t0 = time.perf_counter()
    try:
        rc = run(args)
    except KeyboardInterrupt:   # before any chapter started (e.g. waiting for the lock)
        end_descendants()
        rc = INTERRUPTED
    print(f"total {time.perf_counter() - t0:.1f} s", flush=True)
    if rc == INTERRUPTED:
        os._exit(rc)   # at once: every process of the build is gone
    return rc


if __name__ == "__main__":
    sys.exit(main())
