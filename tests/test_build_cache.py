"""The incremental build re-executes exactly the chapters whose inputs changed.

Runs ``book/_tools/build.py --root <scratch>`` on a tiny scratch tree (two chapters, a
two-module stand-in package, a lock), so that the real sources are never touched, and
changes one input at a time: a module used by one chapter, a chapter source, a
parameter, the lock, a new module nobody imports.
"""

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "book" / "_tools" / "build.py"

HEADER = textwrap.dedent("""\
    ---
    jupytext:
      text_representation:
        extension: .md
        format_name: myst
    kernelspec:
      display_name: Python 3
      language: python
      name: python3
    ---
    """)


def chapter(title, module, factor):
    return HEADER + textwrap.dedent(f"""
        # {title}

        ```{{code-cell}} ipython3
        :tags: [parameters, remove-cell]
        fidelity = "full"
        factor = {factor}
        ```

        ```{{code-cell}} ipython3
        from flapping_formations import {module}
        print("value", {module}.VALUE * factor)
        ```
        """)


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("scratch")
    (root / "book").mkdir()
    pkg = root / "src" / "flapping_formations"
    pkg.mkdir(parents=True)
    (root / "_toc.yml").write_text("format: jb-book\nroot: index\nchapters:\n  - file: alpha\n  - file: beta\n")
    (root / "environment.lock").write_text("numpy==0.0.1\n")
    (root / "book" / "index.md").write_text("# Scratch book\n")
    (root / "book" / "alpha.md").write_text(chapter("Alpha", "a", 2))
    (root / "book" / "beta.md").write_text(chapter("Beta", "b", 3))
    (pkg / "__init__.py").write_text('"""Scratch stand-in; imports nothing eagerly."""\n')
    (pkg / "a.py").write_text("VALUE = 10\n")
    (pkg / "b.py").write_text("VALUE = 100\n")
    return root


def build(root, *args):
    """Run the build; returns (sets of executed and cached chapters, stdout, returncode)."""
    proc = subprocess.run([sys.executable, str(BUILD), "--root", str(root), "--fidelity", "quick",
                           "--execute-only", "--jobs", "2", *args], capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    started = set(re.findall(r"^\[start\]\s+(\S+)", out, re.M))
    cached = set(re.findall(r"^\[cached\]\s+(\S+)", out, re.M))
    return started, cached, out, proc.returncode


def printed_value(root, name):
    nb = nbformat.read(root / "_build" / "site" / f"{name}.ipynb", as_version=4)
    text = "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []) if o.get("name") == "stdout")
    return float(re.search(r"value (\S+)", text).group(1))


def test_incremental_build(tree):
    # first build: everything runs; the scratch package (not the installed one) is used
    started, cached, out, rc = build(tree)
    assert rc == 0, out
    assert started == {"alpha", "beta"} and not cached, out
    assert printed_value(tree, "alpha") == 20 and printed_value(tree, "beta") == 300
    stamps = json.loads((tree / "_build" / "site" / "_hashes.json").read_text())
    assert "src/flapping_formations/a.py" in stamps["alpha"]["deps"]["files"]
    assert "src/flapping_formations/b.py" not in stamps["alpha"]["deps"]["files"]
    assert stamps["beta"]["deps"]["modules"] == ["flapping_formations", "flapping_formations.b"]

    # nothing changed: nothing runs
    started, cached, out, rc = build(tree)
    assert rc == 0 and not started and cached == {"alpha", "beta"}, out

    # a module used by one chapter only, plus a new module that nobody imports
    (tree / "src" / "flapping_formations" / "a.py").write_text("VALUE = 11\n")
    (tree / "src" / "flapping_formations" / "unused.py").write_text("VALUE = 0\n")
    started, cached, out, rc = build(tree)
    assert rc == 0 and started == {"alpha"} and cached == {"beta"}, out
    assert printed_value(tree, "alpha") == 22

    # a chapter's prose only: the executed page takes the new text and keeps its outputs, nothing runs,
    # and the next build trusts the page so written (its stamp records it)
    src = tree / "book" / "beta.md"
    src.write_text(src.read_text() + "\nOne more sentence.\n")
    started, cached, out, rc = build(tree)
    assert rc == 0 and not started and cached == {"alpha"} and re.search(r"^\[prose\]\s+beta\b", out, re.M), out
    page = nbformat.read(tree / "_build" / "site" / "beta.ipynb", as_version=4)
    assert any("One more sentence." in c.source for c in page.cells if c.cell_type == "markdown")
    assert printed_value(tree, "beta") == 300
    started, cached, out, rc = build(tree)
    assert rc == 0 and not started and cached == {"alpha", "beta"}, out
    # a code cell's source (however slight the change): the chapter runs
    src.write_text(src.read_text().replace('print("value"', 'print( "value"'))
    started, cached, out, rc = build(tree)
    assert rc == 0 and started == {"beta"} and cached == {"alpha"}, out

    # a parameter: only the chapter asked for; back to the defaults re-runs it again
    started, cached, out, rc = build(tree, "--only", "alpha", "-p", "factor=5")
    assert rc == 0 and started == {"alpha"}, out
    assert printed_value(tree, "alpha") == 55
    started, cached, out, rc = build(tree)
    assert rc == 0 and started == {"alpha"} and cached == {"beta"}, out
    assert printed_value(tree, "alpha") == 22

    # the lock: every chapter; in the same build, a failing chapter fails the build, names itself, and
    # keeps its previous good page and stamp, while the other chapter's new run is kept
    before = (tree / "_build" / "site" / "beta.ipynb").read_bytes()
    stamps_before = json.loads((tree / "_build" / "site" / "_hashes.json").read_text())
    (tree / "environment.lock").write_text("numpy==0.0.2\n")
    (tree / "src" / "flapping_formations" / "b.py").write_text("VALUE = 1 / 0\n")
    started, cached, out, rc = build(tree)
    assert rc != 0 and started == {"alpha", "beta"} and not cached, out
    assert "chapter 'beta' failed" in out and "ZeroDivisionError" in out
    assert "chapter 'alpha' failed" not in out and re.search(r"^\[finished\] alpha ", out, re.M), out
    stamps = json.loads((tree / "_build" / "site" / "_hashes.json").read_text())
    assert stamps["beta"] == stamps_before["beta"] and stamps["alpha"]["hash"] != stamps_before["alpha"]["hash"]
    assert (tree / "_build" / "site" / "beta.ipynb").read_bytes() == before
    assert (tree / "_build" / "failed" / "beta.ipynb").exists()      # the failed run, for reading the error
    # ... and runs again once fixed (to a new value; back to the old one, the kept page is current); the
    # other chapter ran with the new lock already
    (tree / "src" / "flapping_formations" / "b.py").write_text("VALUE = 101\n")
    started, cached, out, rc = build(tree)
    assert rc == 0 and started == {"beta"} and cached == {"alpha"} and printed_value(tree, "beta") == 303, out


def test_package_import_is_lazy():
    """A chapter depends only on what it imports: `import flapping_formations` loads no submodule."""
    code = ("import sys, flapping_formations as ff; from flapping_formations.plotting import figures; "
            "print(sorted(m for m in sys.modules if m.startswith('flapping_formations')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    # the figure module and only what it imports: its layer's style, the numerics' JSON values,
    # progress and validation
    assert eval(out) == ["flapping_formations", "flapping_formations.numerics", "flapping_formations.numerics.jsonable",
                         "flapping_formations.numerics.progress", "flapping_formations.numerics.validate",
                         "flapping_formations.plotting", "flapping_formations.plotting.figures",
                         "flapping_formations.plotting.style"]


def test_rerun_section_names_parameters_and_command(tree):
    sys.path.insert(0, str(BUILD.parent))
    import build as b
    import jupytext
    nb = jupytext.read(tree / "book" / "alpha.md")
    md = b.rerun_cell_source("alpha", nb, {"fidelity": "quick"})
    assert "`factor` | `2`" in md and "`fidelity` | `quick` (set for this build)" in md
    assert 'make chapter NAME=alpha PARAMS="factor=2"' in md


def test_progress_bar_goes_to_the_build_log_not_the_book(tmp_path):
    """figures.progress inside a chapter: the build prints it per chapter; the notebook stays clean."""
    import shutil
    root = tmp_path
    (root / "book").mkdir()
    pkg = root / "src" / "flapping_formations"
    shutil.copytree(ROOT / "src" / "flapping_formations", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    (root / "_toc.yml").write_text("format: jb-book\nroot: index\nchapters:\n  - file: sweep\n")
    (root / "environment.lock").write_text("numpy==0.0.1\n")
    (root / "book" / "index.md").write_text("# Scratch\n")
    (root / "book" / "sweep.md").write_text(HEADER + textwrap.dedent("""
        # Sweep

        ```{code-cell} ipython3
        :tags: [parameters]
        fidelity = "full"
        ```

        ```{code-cell} ipython3
        import time
        from flapping_formations.plotting import figures
        total = sum(x for x in figures.progress(range(4), "d sweep") if time.sleep(0.5) is None)
        print("total", total)
        ```
        """))
    started, cached, out, rc = build(root, "--progress-every", "0.2")
    assert rc == 0 and started == {"sweep"}, out
    assert re.search(r"^\[progress\] sweep: d sweep: +\d+%", out, re.M), out
    nb = nbformat.read(root / "_build" / "site" / "sweep.ipynb", as_version=4)
    outputs = [o for c in nb.cells for o in c.get("outputs", [])]
    assert any("total 6" in o.get("text", "") for o in outputs)
    assert not any("sweep" in o.get("text", "") for o in outputs if o.get("name") == "stderr")


def test_each_chapter_runs_in_a_fresh_kernel_in_its_own_staging_folder(tmp_path):
    """A fresh kernel process per chapter; working directory, figure folder and progress file its own.
    Two chapters on one worker (``--jobs 1``): the second runs after the first, in a new process."""
    root = tmp_path
    (root / "book").mkdir()
    (root / "src" / "flapping_formations").mkdir(parents=True)
    (root / "src" / "flapping_formations" / "__init__.py").write_text("")
    (root / "environment.lock").write_text("numpy==0.0.1\n")
    (root / "book" / "index.md").write_text("# Scratch\n")
    probe = HEADER + textwrap.dedent("""
        # Probe

        ```{code-cell} ipython3
        :tags: [parameters]
        fidelity = "full"
        ```

        ```{code-cell} ipython3
        import json, os, sys
        print("probe", json.dumps({"pid": os.getpid(), "cwd": os.getcwd(),
                                   "output": os.environ.get("FLAPPING_FORMATIONS_OUTPUT"),
                                   "progress": os.environ.get("FLAPPING_FORMATIONS_PROGRESS")}))
        ```
        """)
    names = ["one", "two"]      # one worker: the second chapter starts where a reused kernel would be
    (root / "_toc.yml").write_text("format: jb-book\nroot: index\nchapters:\n" + "".join(f"  - file: {n}\n" for n in names))
    for n in names:
        (root / "book" / f"{n}.md").write_text(probe.replace("# Probe", f"# Probe {n}"))
    started, _, out, rc = build(root, "--force", "--jobs", "1")
    assert rc == 0 and started == set(names), out
    found = {}
    for n in names:
        nb = nbformat.read(root / "_build" / "site" / f"{n}.ipynb", as_version=4)
        text = "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []))
        found[n] = json.loads(re.search(r"probe (\{.*\})", text).group(1))
    assert len({v["pid"] for v in found.values()}) == 2                      # a fresh process per chapter
    staging = (root / "_build" / "site-staging").resolve()
    for n, v in found.items():
        assert v["cwd"] == str(staging / n)
        assert v["output"] == str(staging / n / "figures")
        assert v["progress"] == str(staging / n / "progress.txt")
    assert not staging.exists()                                              # removed after the build


def test_chapter_kernels_get_one_blas_thread(tmp_path):
    """Parallel chapter kernels must not each start a BLAS thread per core (they spin against each other)."""
    import argparse
    import importlib.util
    sys.path.insert(0, str(BUILD.parent))
    try:
        spec = importlib.util.spec_from_file_location("_build_for_test", BUILD)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        env = mod._environment(argparse.Namespace(fidelity="quick"), tmp_path / "site")
    finally:
        sys.path.remove(str(BUILD.parent))
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        assert env[var] == "1", var
    assert mod.EXECUTION["BLAS_THREADS"] == "1"      # part of every chapter's hash


def test_pages_reading_other_sources_see_their_code_and_headings_not_their_prose(tmp_path):
    """A page that depends on chapter sources (the index, errata and reproduction pages glob ``book/*.md``
    for figure labels, titles and the headings above figures) runs again when a source's front matter,
    code or headings change, not when its prose does; any other file counts byte for byte."""
    sys.path.insert(0, str(BUILD.parent))
    import build as buildpy
    saved = buildpy.ROOT
    try:
        buildpy.set_root(tmp_path)
        (tmp_path / "book").mkdir()
        src = tmp_path / "book" / "x.md"
        base = HEADER + "# Title\n\nSome prose.\n\n```{code-cell} ipython3\n# a comment\nprint(1)\n```\n\n## Part\n\nMore.\n"
        src.write_text(base)
        ref = buildpy._dependency_sha(src)
        src.write_text(base.replace("Some prose.", "Other words, more of them.").replace("More.", "Less."))
        assert buildpy._dependency_sha(src) == ref
        for edit in ("print(1)", "print(2)"), ("# a comment", "# another"), ("## Part", "## Other part"), \
                    ("# Title", "# New title"), ("name: python3", "name: python2"):
            src.write_text(base.replace(*edit))
            assert buildpy._dependency_sha(src) != ref, edit
        notes = tmp_path / "notes.md"                  # not a chapter source
        notes.write_text(base)
        first = buildpy._dependency_sha(notes)
        notes.write_text(base.replace("More.", "Less."))
        assert buildpy._dependency_sha(notes) != first
    finally:
        buildpy.set_root(saved)
