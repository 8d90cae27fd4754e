#!/usr/bin/env python
"""Build the book: execute every chapter with papermill, then run Jupyter Book on the results.

Sources (``book/*.md``, jupytext MyST notebooks, never with outputs) are converted to
``.ipynb`` in ``_build/notebooks``, executed in parallel into ``_build/site`` (a tree
outside the sources), and ``jupyter-book build`` runs on ``_build/site`` with execution
off, writing ``_build/html``.  A chapter is re-executed only when the content hash of
what it depends on changed (its source, its parameters, the lock, and the package
modules it imported when last run).

Usage::

    python book/_tools/build.py                       # execute what changed, build HTML
    python book/_tools/build.py --fidelity quick      # quick mode
    python book/_tools/build.py --only solo-flyer -p gamma=5   # one chapter, other parameters
    python book/_tools/build.py --execute-only --out DIR       # execute into DIR, no HTML
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
BOOK = ROOT / "book"
SRC = ROOT / "src" / "flapping_formations"
LOCK = ROOT / "environment.lock"
HOOK = "flapping_formations_modules"  # metadata key written by the dependency-recording cell


def chapters() -> list[str]:
    """Chapter names in table-of-contents order."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    names = [toc["root"]]
    for part in toc.get("parts", [{"chapters": toc.get("chapters", [])}]):
        for ch in part.get("chapters", []):
            names.append(ch["file"])
            names.extend(s["file"] for s in ch.get("sections", []))
    return names


def is_notebook(name: str) -> bool:
    text = (BOOK / f"{name}.md").read_text()
    return text.startswith("---") and "kernelspec" in text.split("---", 2)[1]


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def module_hash(modules: list[str]) -> str:
    """Hash of the source files of the given package modules (all modules if empty)."""
    files = []
    for mod in sorted(set(modules)):
        rel = mod.split(".")[1:]
        base = SRC.joinpath(*rel) if rel else SRC
        for cand in (base.with_suffix(".py"), base / "__init__.py"):
            if cand.exists():
                files.append(cand)
    if not modules:
        files = sorted(SRC.rglob("*.py"))
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(SRC)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def chapter_hash(name: str, params: dict, modules: list[str] | None) -> str:
    parts = [(BOOK / f"{name}.md").read_bytes(), json.dumps(params, sort_keys=True).encode(),
             LOCK.read_bytes(), (BOOK / "_tools" / "build.py").read_bytes(),
             module_hash(modules or []).encode()]
    return _sha(b"\0".join(parts))


DEPENDENCY_CELL = """\
import json as _json, sys as _sys
from IPython.display import display as _display
_display({"application/json": {"%s": sorted(m for m in _sys.modules if m.startswith("flapping_formations"))}}, raw=True)
""" % HOOK


def convert(name: str, dest: Path) -> Path:
    """jupytext MyST -> ipynb, with a final hidden cell recording the package modules imported."""
    import jupytext
    import nbformat
    nb = jupytext.read(BOOK / f"{name}.md")
    cell = nbformat.v4.new_code_cell(DEPENDENCY_CELL)
    cell.metadata["tags"] = ["remove-cell"]
    nb.cells.append(cell)
    nb.metadata.setdefault("kernelspec", {"name": "python3", "display_name": "Python 3", "language": "python"})
    nb.metadata["kernelspec"]["name"] = "python3"
    out = dest / f"{name}.ipynb"
    nbformat.write(nb, out)
    return out


def recorded_modules(executed: Path) -> list[str] | None:
    import nbformat
    try:
        nb = nbformat.read(executed, as_version=4)
    except (OSError, ValueError):
        return None
    for cell in reversed(nb.cells):
        for output in cell.get("outputs", []):
            data = output.get("data", {}).get("application/json")
            if isinstance(data, dict) and HOOK in data:
                return list(data[HOOK])
    return None


def execute(name: str, src_nb: Path, out_dir: Path, params: dict, timeout: int, env: dict) -> float:
    """Execute one notebook with papermill in a subprocess; returns seconds, raises on failure."""
    t0 = time.perf_counter()
    out_nb = out_dir / f"{name}.ipynb"
    cmd = [sys.executable, "-m", "papermill", str(src_nb), str(out_nb), "-k", "python3",
           "--cwd", str(out_dir), "--execution-timeout", str(timeout), "--no-progress-bar",
           "--log-level", "ERROR"]
    for k, v in params.items():
        cmd += ["-y", json.dumps({k: v})]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        tail = "\n".join((proc.stderr or proc.stdout).strip().splitlines()[-25:])
        raise RuntimeError(f"chapter '{name}' failed (papermill exit {proc.returncode}); "
                           f"executed notebook with the failing cell: {out_nb}\n{tail}")
    _tag_injected(out_nb)
    return time.perf_counter() - t0


def _tag_injected(path: Path):
    """Hide papermill's injected-parameters cell (papermill does not copy the tags)."""
    import nbformat
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        tags = cell.metadata.get("tags", [])
        if "injected-parameters" in tags and "remove-cell" not in tags:
            cell.metadata["tags"] = tags + ["remove-cell"]
    nbformat.write(nb, path)


def parse_params(items) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise SystemExit(f"parameter {item!r} must look like name=value")
        k, v = item.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def run(args) -> int:
    names = chapters()
    only = args.only or names
    unknown = [n for n in only if n not in names]
    if unknown:
        raise SystemExit(f"unknown chapter(s) {unknown}; chapters are {names}")
    build = ROOT / "_build"
    site = Path(args.out) if args.out else build / "site"
    nbdir = site.parent / (site.name + "-notebooks")
    fig_dir = site / "figures"
    for p in (site, nbdir, fig_dir):
        p.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env["FLAPPING_FORMATIONS_OUTPUT"] = str(fig_dir)
    env["FLAPPING_FORMATIONS_REVISION"] = _revision()
    env["MPLBACKEND"] = "Agg"
    env["PYTHONWARNINGS"] = "ignore::DeprecationWarning"
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    params_common = {"fidelity": args.fidelity}
    overrides = parse_params(args.param)
    stamps_path = site / "_hashes.json"
    stamps = json.loads(stamps_path.read_text()) if stamps_path.exists() else {}

    todo = []
    for name in names:
        if not is_notebook(name):
            shutil.copy2(BOOK / f"{name}.md", site / f"{name}.md")
            continue
        if name not in only:
            continue
        params = dict(params_common)
        if args.only:
            params.update(overrides)
        prev = stamps.get(name, {})
        h = chapter_hash(name, params, prev.get("modules"))
        if not args.force and prev.get("hash") == h and (site / f"{name}.ipynb").exists():
            print(f"[cached]   {name}", flush=True)
            continue
        todo.append((name, params))

    failures = []
    t_all = time.perf_counter()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futs = {}
        for name, params in todo:
            nb = convert(name, nbdir)
            print(f"[start]    {name}", flush=True)
            futs[pool.submit(execute, name, nb, site, params, args.timeout, env)] = (name, params)
        for fut in as_completed(futs):
            name, params = futs[fut]
            try:
                secs = fut.result()
            except Exception as exc:  # report every failing chapter, then fail
                print(f"[FAILED]   {name}: {exc}", flush=True)
                failures.append(name)
                stamps.pop(name, None)
                continue
            mods = recorded_modules(site / f"{name}.ipynb")
            stamps[name] = {"hash": chapter_hash(name, params, mods), "modules": mods, "params": params,
                            "seconds": round(secs, 2)}
            print(f"[finished] {name}  {secs:6.1f} s", flush=True)
    stamps_path.write_text(json.dumps(stamps, indent=1, sort_keys=True))
    if todo:
        print(f"executed {len(todo)} chapter(s) in {time.perf_counter() - t_all:.1f} s", flush=True)
    if failures:
        html = build / "html"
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
    t0 = time.perf_counter()
    cmd = [str(Path(sys.executable).parent / "jupyter-book"), "build", str(site), "--path-output", str(ROOT),
           "-W", "--keep-going", "-q"]
    proc = subprocess.run(cmd, env=env)
    if proc.returncode != 0:
        print("BUILD FAILED: jupyter-book reported errors or warnings (see above)", file=sys.stderr)
        return proc.returncode
    print(f"jupyter-book build {time.perf_counter() - t0:.1f} s -> {build / 'html' / 'index.html'}", flush=True)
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
    ap.add_argument("--out", help="folder for executed notebooks (default _build/site)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--timeout", type=int, default=600, help="per-cell timeout in seconds")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rc = run(args)
    print(f"total {time.perf_counter() - t0:.1f} s", flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
