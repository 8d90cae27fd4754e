#!/usr/bin/env python
"""Build the book: execute every chapter with papermill, then run Jupyter Book on the results.

Sources (``book/*.md``, jupytext MyST notebooks, never with outputs) are converted to
``.ipynb`` in ``_build/site-notebooks``, executed in parallel into ``_build/site`` (a
tree outside the sources), and ``jupyter-book build`` runs on ``_build/site`` with
execution off, writing ``_build/html``.

Incremental: a chapter is re-executed only when the content hash of what it depends on
changed -- the converted notebook (its source plus the cells this script adds), its
parameters, ``environment.lock``, and the source files of every module under the
repository that it had imported when it last ran (recorded by a hidden final cell from
``sys.modules``; the package imports lazily, so a chapter depends only on what it
uses), plus any files a chapter declares in a ``book_dependencies`` list of globs.

Parallel: chapters run concurrently (``--jobs``, default: number of cores), longest
first (by the time recorded at the last run), with a line per chapter when it starts
and finishes.  Long loops inside a chapter that use
``flapping_formations.figures.progress`` report their progress here, not in the book.

Usage::

    python book/_tools/build.py                       # execute what changed, build HTML
    python book/_tools/build.py --fidelity quick      # quick mode
    python book/_tools/build.py --only solo-flyer -p gamma=5   # one chapter, other parameters
    python book/_tools/build.py --execute-only --out DIR       # execute into DIR, no HTML
    python book/_tools/build.py --root DIR            # build another source tree (tests)
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import yaml

from figindex import toc_pages  # beside this file: one parser of _toc.yml

HOOK = "flapping_formations_modules"  # metadata key written by the dependency-recording cell
PACKAGE = "flapping_formations"
# How chapters are executed; part of every chapter's hash (bump when execution semantics change).
EXECUTION = {"version": 2, "MPLBACKEND": "module://matplotlib_inline.backend_inline"}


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


def _module_files(modules) -> list[Path]:
    """Source files of the named package modules (``flapping_formations.x.y``)."""
    files = []
    for mod in sorted(set(modules)):
        rel = mod.split(".")[1:]
        base = SRC.joinpath(*rel) if rel else SRC
        for cand in (base.with_suffix(".py"), base / "__init__.py"):
            if cand.exists():
                files.append(cand)
    return files


def dependency_files(deps) -> list[Path]:
    """All files a chapter depends on besides its source: recorded modules, files and globs.

    ``deps`` is what the hidden cell recorded at the last run (``None`` if the chapter
    never ran: then every package file counts, which only matters before the first run).
    """
    if not deps:
        return sorted(SRC.rglob("*.py"))
    if isinstance(deps, list):  # stamps written by an older build.py: module names only
        deps = {"modules": deps}
    files = set(_module_files(deps.get("modules", [])))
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
        h.update(_sha(f.read_bytes()).encode() if f.exists() else b"missing")
    return h.hexdigest()


DEPENDENCY_CELL = """\
import sys as _sys, pathlib as _pl
from IPython.display import display as _display
_root = _pl.Path(%(root)r)
_files = set()
_env = tuple({_sys.prefix, _sys.base_prefix, _sys.exec_prefix})   # the interpreter's own modules: never sources
for _m in list(_sys.modules.values()):
    _f = getattr(_m, "__file__", None)
    if _f and _f.endswith(".py") and not _f.startswith(_env):
        _p = _pl.Path(_f).resolve()
        if _p.is_relative_to(_root) and not {".venv", "site-packages"} & set(_p.parts):
            _files.add(str(_p.relative_to(_root)))
_display({"application/json": {"%(hook)s": {
    "modules": sorted(_m for _m in _sys.modules if _m == "%(pkg)s" or _m.startswith("%(pkg)s.")),
    "files": sorted(_files), "globs": list(globals().get("book_dependencies", []))}}}, raw=True)
"""


def parameter_cell(nb):
    for cell in nb.cells:
        if cell.cell_type == "code" and "parameters" in cell.metadata.get("tags", []):
            return cell
    return None


def chapter_parameters(nb) -> list[tuple[str, str, object]]:
    """(name, source text of the value, literal value or None) of each assignment in the parameters cell."""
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
                value = ast.literal_eval(node.value)
            except ValueError:
                value = None
            out.append((node.targets[0].id, text, value))
    return out


def _yaml_value(value) -> str:
    """A parameter value as one shell word for ``make chapter PARAMS="..."`` (YAML flow syntax)."""
    if isinstance(value, str):
        return value if value and value.replace("_", "").isalnum() else json.dumps(value)
    return json.dumps(value, separators=(",", ":"))


def rerun_cell_source(name: str, nb, params: dict) -> str:
    """Markdown for the 'Re-run this chapter' section appended to every chapter notebook."""
    rows = []
    example = None
    for pname, text, value in chapter_parameters(nb):
        if pname in params:
            shown = _yaml_value(params[pname])
            note = " (set for this build)"
        else:
            shown, note = text.strip(), ""
        rows.append(f"| `{pname}` | `{shown}`{note} |")
        if example is None and pname != "fidelity" and value is not None and not isinstance(value, bool):
            example = f"{pname}={_yaml_value(value)}"
    example = example or "fidelity=quick"
    table = "\n".join(["| parameter | value used on this page |", "|---|---|", *rows]) if rows else \
        "This chapter has no parameters."
    return f"""## Re-running this chapter

This page is the executed notebook `{name}.ipynb`; the download button at the top of the
page offers it (`.ipynb`) with all outputs. Its parameters (the first cell, tagged
`parameters`) were:

{table}

To execute it again with other values and rebuild the book, run from the repository root
(values in YAML syntax, separated by spaces, no spaces inside one value):

```bash
make chapter NAME={name} PARAMS="{example}"
```

`FIDELITY=quick make chapter NAME={name}` runs the fast version used by the tests; the
values used end up in the notebook metadata (`metadata.papermill.parameters`) and in
the metadata of every figure file. Opening the downloaded notebook in Jupyter and
editing its first cell works as well.
"""


def convert(name: str, dest: Path, params: dict | None = None) -> Path:
    """jupytext MyST -> ipynb, plus the 'Re-running' section and a hidden dependency-recording cell."""
    import jupytext
    import nbformat
    nb = jupytext.read(BOOK / f"{name}.md")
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
    nbformat.write(nb, out)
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


recorded_modules = recorded_dependencies  # old name


_print_lock = threading.Lock()


def log(msg: str) -> None:
    with _print_lock:
        print(msg, flush=True)


def _papermill_worker(src_nb: str, out_nb: str, params: dict, timeout: int, env: dict, cwd: str,
                      log_path: str) -> None:
    """Run papermill on one notebook in this (long-lived) worker process; errors become RuntimeError.

    The process-level output of papermill and of the kernel it starts (which inherits this
    process's standard streams) goes to ``log_path``, as it went to a captured pipe when
    each chapter ran in its own papermill process; a failure quotes its end.
    """
    os.environ.clear()
    os.environ.update(env)
    import papermill
    saved = [os.dup(1), os.dup(2)]
    with open(log_path, "w") as log_file:
        os.dup2(log_file.fileno(), 1)
        os.dup2(log_file.fileno(), 2)
        try:
            papermill.execute_notebook(src_nb, out_nb, parameters=params, kernel_name="python3", cwd=cwd,
                                       execution_timeout=timeout, progress_bar=False, log_output=False)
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
    return ProcessPoolExecutor(max_workers=n, mp_context=ctx)


def execute(name: str, src_nb: Path, out_dir: Path, params: dict, timeout: int, env: dict,
            progress_file: Path | None, workers) -> float:
    """Execute one notebook with papermill in a worker process; returns seconds, raises on failure."""
    log(f"[start]    {name}")
    t0 = time.perf_counter()
    out_nb = out_dir / f"{name}.ipynb"
    env = dict(env)
    if progress_file is not None:
        progress_file.write_text("")
        env["FLAPPING_FORMATIONS_PROGRESS"] = str(progress_file)
    try:
        log_path = (progress_file or out_nb).with_suffix(".log")
        workers.submit(_papermill_worker, str(src_nb), str(out_nb), params, timeout, env,
                              str(out_dir), str(log_path)).result()
    except RuntimeError as exc:
        raise RuntimeError(f"chapter '{name}' failed; executed notebook with the failing cell: {out_nb}\n{exc}")
    slowest = _tag_injected(out_nb)
    return time.perf_counter() - t0, slowest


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


def _write_stamps(path: Path, updates: dict) -> None:
    """Merge this run's chapter stamps into the file (another build may have written it meanwhile)."""
    import fcntl
    with open(path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        stamps = json.loads(path.read_text()) if path.exists() else {}
        for name, stamp in updates.items():
            if stamp is None:
                stamps.pop(name, None)
            else:
                stamps[name] = stamp
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(stamps, indent=1, sort_keys=True))
        tmp.replace(path)


def schedule(todo: list) -> list:
    """Order the chapters to run: longest first, for the best use of the cores.

    Durations come from the previous run (the stamps).  A chapter never run before is
    estimated from its source length, except for pages that share the errata checks
    (``cached_checks``, computed once by whichever asks first): the first such page goes
    first (it computes them, the longest job of a build), the others last (they would only
    wait for it while holding a worker).
    """
    texts = {item[0]: (BOOK / f"{item[0]}.md").read_text() for item in todo if item[4] is None}
    first_checks = next((name for name, text in texts.items() if "cached_checks(" in text), None)

    def expected(item):
        name, *_, seconds = item
        if seconds is not None:
            return seconds
        if "cached_checks(" in texts[name]:
            return float("inf") if name == first_checks else 0.0
        return len(texts[name]) / 2000.0
    return sorted(todo, key=lambda item: -expected(item))


def start_kernel_server(env: dict, base: Path):
    """Start the kernel fork server (``kernel_forkserver.py``) and its ``python3`` kernelspec.

    The server imports NumPy, SciPy, Matplotlib, SymPy and ipykernel while the notebooks are
    converted; each chapter's kernel is then a fork of it (a fresh process per chapter).
    Returns ``None`` where that is not available (no ``os.pidfd_open``): kernels then start
    the ordinary way.
    """
    if not hasattr(os, "pidfd_open") or not hasattr(os, "fork"):
        return None
    import tempfile
    sockdir = Path(tempfile.mkdtemp(prefix="ff-kernels-"))  # short path: UNIX sockets allow ~100 bytes
    sock = sockdir / "server.sock"
    script = Path(__file__).resolve().parent / "kernel_forkserver.py"   # the build's own tools, whatever --root is
    proc = subprocess.Popen([sys.executable, str(script), "serve", str(sock)], env=env, stdin=subprocess.DEVNULL)
    return {"proc": proc, "socket": sock, "dir": sockdir, "jupyter": base / "jupyter"}


def wait_kernel_server(server: dict, env: dict, timeout: float = 60.0) -> None:
    """Wait until the server listens, then point the ``python3`` kernelspec at it (via ``JUPYTER_PATH``)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))   # the build's own tools, whatever --root is
    import kernel_forkserver
    t0 = time.perf_counter()
    while not server["socket"].exists():
        if server["proc"].poll() is not None or time.perf_counter() - t0 > timeout:
            log("[kernels]  fork server unavailable: kernels start the ordinary way")
            return
        time.sleep(0.05)
    kernel_forkserver.kernelspec(server["jupyter"], str(server["socket"]))
    env["JUPYTER_PATH"] = os.pathsep.join([str(server["jupyter"])] +
                                          ([env["JUPYTER_PATH"]] if env.get("JUPYTER_PATH") else []))
    log(f"[kernels]  fork server ready in {time.perf_counter() - t0:.1f} s (pid {server['proc'].pid})")


def stop_kernel_server(server) -> None:
    if server is None:
        return
    server["proc"].terminate()
    try:
        server["proc"].wait(timeout=10)
    except subprocess.TimeoutExpired:
        server["proc"].kill()
    shutil.rmtree(server["dir"], ignore_errors=True)


def parse_params(items) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise SystemExit(f"parameter {item!r} must look like name=value")
        k, v = item.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def html_dir(site: Path, default_site: Path) -> Path:
    """Where the HTML goes: ``_build/html`` for the default site, else ``<out>/../_build/html``."""
    base = ROOT if site.resolve() == default_site.resolve() else site.parent
    return base / "_build" / "html"


def run(args) -> int:
    if args.root:
        set_root(args.root)
    names = chapters()
    absent = [n for n in names if not (BOOK / f"{n}.md").exists()]
    if absent:
        raise SystemExit(f"_toc.yml lists chapter(s) without a source book/<name>.md: {absent}")
    only = args.only or names
    unknown = [n for n in only if n not in names]
    if unknown:
        raise SystemExit(f"unknown chapter(s) {unknown}; chapters are {names}")
    build = ROOT / "_build"
    site = Path(args.out).resolve() if args.out else build / "site"
    nbdir = site.parent / (site.name + "-notebooks")
    fig_dir = site / "figures"
    for p in (site, nbdir, fig_dir):
        p.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env["FLAPPING_FORMATIONS_OUTPUT"] = str(fig_dir)
    env["FLAPPING_FORMATIONS_REVISION"] = _revision()
    # every figure as PNG (shown on the page) and CSV; the PDF copies only in the published book
    env["FLAPPING_FORMATIONS_FIGURE_FORMATS"] = "png" if args.fidelity == "quick" else "png,pdf"
    env["FLAPPING_BOOK_ROOT"] = str(ROOT)
    # SymPy derivations run once per source version and are shared by the chapters
    env["FLAPPING_BOOK_CACHE"] = str(site.parent / "cache")  # the errata checks, shared by index and errata
    env["FLAPPING_FORMATIONS_SYMBOLIC_CACHE"] = str(site.parent / "cache" / "symbolic")
    env["MPLBACKEND"] = EXECUTION["MPLBACKEND"]  # inline: plt.show() embeds the figure in the page
    env["PYTHONWARNINGS"] = "ignore::DeprecationWarning"
    env["PYDEVD_DISABLE_FILE_VALIDATION"] = "1"
    # the chapters import the package and the book helpers from the tree being built
    env["PYTHONPATH"] = os.pathsep.join([str(SRC.parent), str(TOOLS)] +
                                        ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    params_common = {"fidelity": args.fidelity}
    server = start_kernel_server(env, site.parent) if args.kernel_server else None
    overrides = parse_params(args.param)
    stamps_path = site / "_hashes.json"
    stamps = json.loads(stamps_path.read_text()) if stamps_path.exists() else {}

    todo = []
    for name in names:
        if not is_notebook(name):
            (site / f"{name}.ipynb").unlink(missing_ok=True)  # a page that stopped being a notebook
            shutil.copy2(BOOK / f"{name}.md", site / f"{name}.md")
            continue
        (site / f"{name}.md").unlink(missing_ok=True)  # a page that became a notebook: one file per stem
        if name not in only and (args.execute_only or (site / f"{name}.ipynb").exists()):
            continue  # not asked for (a chapter never executed is run anyway, so the HTML is complete)
        params = dict(params_common)
        if name in (args.only or []):
            params.update(overrides)
        nb = convert(name, nbdir, params)
        nb_bytes = nb.read_bytes()
        prev = stamps.get(name, {})
        h = chapter_hash(nb_bytes, params, prev.get("deps", prev.get("modules")))
        if not args.force and prev.get("hash") == h and (site / f"{name}.ipynb").exists():
            log(f"[cached]   {name}")
            continue
        todo.append((name, nb, nb_bytes, params, prev.get("seconds")))
    todo = schedule(todo)

    failures = []
    if server is not None and todo:
        wait_kernel_server(server, env)
    t_all = time.perf_counter()
    running = {}
    stop = threading.Event()
    reporter = threading.Thread(target=_report_progress, args=(running, stop, args.progress_every), daemon=True)
    reporter.start()

    done = []
    executed = {}

    def job(name, nb, params):
        pfile = nbdir / f"{name}.progress"
        running[name] = pfile
        try:
            secs, slowest = execute(name, nb, site, params, args.timeout, env, pfile, workers)
        finally:
            running.pop(name, None)
        done.append(name)
        log(f"[finished] {name}  {secs:6.1f} s  ({len(done)}/{len(todo)})  [{slowest}]")
        return secs

    workers = papermill_workers(max(1, args.jobs))   # processes start on the first submission
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futs = {pool.submit(job, name, nb, params): (name, nb_bytes, params)
                for name, nb, nb_bytes, params, _ in todo}
        for fut in as_completed(futs):
            name, nb_bytes, params = futs[fut]
            try:
                secs = fut.result()
            except Exception as exc:  # report every failing chapter, then fail
                log(f"[FAILED]   {name}: {exc}")
                failures.append(name)
                stamps.pop(name, None)
                continue
            deps = recorded_dependencies(site / f"{name}.ipynb")
            stamps[name] = {"hash": chapter_hash(nb_bytes, params, deps), "deps": deps, "params": params,
                            "seconds": round(secs, 2)}
            executed[name] = secs
    stop.set()
    workers.shutdown()
    stop_kernel_server(server)
    _write_stamps(stamps_path, {name: stamps.get(name) for name, *_ in todo})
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
    for f in ("_config.yml", "_toc.yml"):
        shutil.copy2(ROOT / f, site / f)
    for extra in BOOK.glob("*.bib"):
        shutil.copy2(extra, site / extra.name)
    if (BOOK / "_static").is_dir():  # the book's stylesheet
        shutil.copytree(BOOK / "_static", site / "_static", dirs_exist_ok=True)
    import report  # beside this file: the execution report page's data
    report.write(site, LOCK, [n for n in names if is_notebook(n)], executed, stamps, fidelity=args.fidelity,
                 jobs=args.jobs, seconds=time.perf_counter() - t_all, revision=env["FLAPPING_FORMATIONS_REVISION"])
    t0 = time.perf_counter()
    cmd = [str(Path(sys.executable).parent / "jupyter-book"), "build", str(site),
           "--path-output", str(html.parents[1]), "-W", "--keep-going", "-q"]
    proc = subprocess.run(cmd, env=env)
    if proc.returncode != 0:
        if html.exists():
            shutil.rmtree(html)
        print("BUILD FAILED: jupyter-book reported errors or warnings (see above)", file=sys.stderr)
        return proc.returncode
    # the figure files (PNG, PDF, CSV) beside the pages, where the captions say they are
    shutil.copytree(fig_dir, html / "figures", dirs_exist_ok=True)
    log(f"jupyter-book build {time.perf_counter() - t0:.1f} s -> {html / 'index.html'}")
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
    ap.add_argument("--force", action="store_true", help="re-execute even if nothing changed")
    ap.add_argument("--execute-only", action="store_true", help="execute notebooks, do not build HTML")
    ap.add_argument("--out", help="folder for executed notebooks (default _build/site); the HTML then goes "
                                  "to <out>/../_build/html")
    ap.add_argument("--root", help="source tree to build (default: this repository, or $FLAPPING_BOOK_ROOT)")
    ap.add_argument("--jobs", type=int, default=(os.cpu_count() or 2) + 1,
                    help="chapters executed at once (default: cores + 1, which hides kernel start-up latency)")
    ap.add_argument("--no-kernel-server", dest="kernel_server", action="store_false",
                    help="start every kernel the ordinary way instead of forking it from a pre-imported server")
    ap.add_argument("--timeout", type=int, default=600, help="per-cell timeout in seconds")
    ap.add_argument("--progress-every", type=float, default=5.0, help="seconds between progress reports")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rc = run(args)
    print(f"total {time.perf_counter() - t0:.1f} s", flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
