"""The build never publishes a stale or half-run page (issue 10, items 1-7; issue 14, item 8).

Each test builds a tiny scratch book (``book/_tools/build.py --root <scratch>``) whose
chapters sleep, print their parameters and save a figure, and then does what a careless
user does: interrupts it, corrupts its stamps, runs two builds at once, passes a quote
through ``make chapter PARAMS=...``, mistypes a parameter, deletes a figure.  One real build per
code path; the other inputs of that path go through build.py's own functions in-process
(``read_stamps``, ``stale_reason``, ``verify_sphinx_state``, ``plan``, and ``main`` itself for builds
that stop before anything runs), which costs no interpreter, kernel or jupyter-book start.
"""

import functools
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import nbformat
import pytest

from _users import as_user, unavailable

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "book" / "_tools" / "build.py"
sys.path.insert(0, str(BUILD.parent))
import build as buildpy  # noqa: E402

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


def chapter(title, *, sleep=0.0, quick=None, label=None, extra=""):
    """A scratch chapter: parameters (one of each type), an optional sleep, an optional figure."""
    quick_line = f"quick_parameters = {quick!r}\n" if quick is not None else ""
    fig = ""
    if label:
        fig = textwrap.dedent(f"""
            ```{{code-cell}} ipython3
            import os, pathlib
            out = pathlib.Path(os.environ["FLAPPING_FORMATIONS_OUTPUT"])
            (out / "{label}.csv").write_text(f"t_end,{{t_end}}\\n")
            ```

            The data: {{download}}`CSV <figures/{label}.csv>`.
            """)
    return HEADER + textwrap.dedent(f"""
        # {title}

        ```{{code-cell}} ipython3
        :tags: [parameters, remove-cell]
        fidelity = "full"
        t_end = 10.0
        n_grid = 200
        label = "plain"
        sleep = {sleep}
        gammas = [1.0, 10.0]
        """) + quick_line + textwrap.dedent("""\
        ```

        ```{code-cell} ipython3
        import json, os, time
        with open(os.path.join(os.environ["FLAPPING_BOOK_ROOT"], "pids.txt"), "a") as fh:
            fh.write(f"{os.getpid()}\\n")
        time.sleep(sleep)
        print("params", json.dumps({"t_end": t_end, "n_grid": n_grid, "label": label, "gammas": gammas}))
        ```
        """) + fig + extra


def make_tree(root: Path, chapters: dict) -> Path:
    (root / "book").mkdir(parents=True)
    (root / "src" / "flapping_formations").mkdir(parents=True)
    (root / "src" / "flapping_formations" / "__init__.py").write_text("")
    (root / "environment.lock").write_text("numpy==0.0.1\n")
    (root / "book" / "index.md").write_text("# Scratch\n")
    (root / "_config.yml").write_text('title: Scratch\nexecute:\n  execute_notebooks: "off"\n'
                                      'only_build_toc_files: true\nexclude_patterns: ["_build", "*-notebooks"]\n')
    (root / "_toc.yml").write_text("format: jb-book\nroot: index\nchapters:\n" +
                                   "".join(f"  - file: {n}\n" for n in chapters))
    for name, text in chapters.items():
        (root / "book" / f"{name}.md").write_text(text)
    return root


def cmd(root, *args):
    return [sys.executable, str(BUILD), "--root", str(root), "--fidelity", "quick", "--execute-only",
            "--jobs", "1", *args]


def env_for(root, **extra):
    return dict(os.environ, FLAPPING_BOOK_ROOT=str(root), **extra)


def build(root, *args, **env):
    proc = subprocess.run(cmd(root, *args), capture_output=True, text=True, timeout=300, env=env_for(root, **env))
    out = proc.stdout + proc.stderr
    return proc.returncode, out, set(re.findall(r"^\[start\]\s+(\S+)", out, re.M))


def build_in_process(capsys, root, *args):
    """build.py's ``main`` with the arguments of ``build``, in this process, for a build that stops before
    anything runs (no interpreter, jupytext and papermill start: the argument and parameter checks are
    the same code).  The build's root and signal handlers are restored afterwards."""
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    saved_root = buildpy.ROOT
    try:
        rc = buildpy.main(cmd(root, *args)[2:])
    finally:
        buildpy.set_root(saved_root)
        for s, h in handlers.items():
            signal.signal(s, h)
    captured = capsys.readouterr()
    out = captured.out + captured.err
    return rc, out, set(re.findall(r"^\[start\]\s+(\S+)", out, re.M))


def planned_in(root, **args):
    """``plan`` of the build of ``root`` (the parameters each chapter would run with), in this process."""
    saved_root = buildpy.ROOT
    try:
        buildpy.set_root(root)
        namespace = dict(only=None, param=[], params=None, params_env=None, fidelity="quick")
        return buildpy.plan(buildpy.argparse.Namespace(**{**namespace, **args}), buildpy.chapters())
    finally:
        buildpy.set_root(saved_root)


def site(root):
    return root / "_build" / "site"


def printed(root, name):
    nb = nbformat.read(site(root) / f"{name}.ipynb", as_version=4)
    text = "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []) if o.get("name") == "stdout")
    return json.loads(re.search(r"params (\{.*\})", text).group(1)), nb


def processes_of(root) -> list[int]:
    """Living processes whose environment names this scratch tree (everything a build started)."""
    marker = f"FLAPPING_BOOK_ROOT={root}".encode()
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == os.getpid():
            continue
        try:
            with open(f"/proc/{d}/environ", "rb") as fh:
                environ = fh.read().split(b"\0")
            with open(f"/proc/{d}/stat") as fh:
                state = fh.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if marker in environ and state != "Z":
            found.append(int(d))
    return found


# ---------------------------------------------------------------- item 1 and 2: interrupts

def _interrupted_run(root, how, *args, parent_ignores_sigint=False):
    """Start a build, wait until its chapter runs, interrupt it ``how``; returns its output."""
    (root / "pids.txt").unlink(missing_ok=True)
    ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if parent_ignores_sigint else None
    proc = subprocess.Popen(cmd(root, *args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env_for(root), start_new_session=True, preexec_fn=ignore)
    deadline = time.monotonic() + 180
    while not (root / "pids.txt").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert (root / "pids.txt").exists(), "the chapter never started"
    time.sleep(0.5)
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)   # what the terminal does on Ctrl-C: the whole foreground group
    else:
        os.kill(proc.pid, signal.SIGTERM)
    out, _ = proc.communicate(timeout=90)    # promptly (a hang here fails the test), not after the 120 s sleep
    assert proc.returncode == 130, out
    assert "[interrupted]" in out and "BUILD INTERRUPTED" in out, out
    deadline = time.monotonic() + 10
    while processes_of(root) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert processes_of(root) == [], (processes_of(root), out)   # no kernel, worker or server left behind
    assert not (root / "_build" / "site-staging").exists()
    return out


def test_interrupt_keeps_the_good_page_and_leaves_no_process(tmp_path):
    root = make_tree(tmp_path / "tree", {"slow": chapter("Slow", label="slowfig"), "later": chapter("Later")})
    rc, out, _ = build(root)
    assert rc == 0, out
    good = (site(root) / "slow.ipynb").read_bytes()
    good_later = (site(root) / "later.ipynb").read_bytes()
    good_fig = (site(root) / "figures" / "slowfig.csv").read_bytes()
    stamps = (site(root) / "_hashes.json").read_bytes()
    # long runs with other parameters, interrupted while the chapter executes (Ctrl-C, then SIGTERM)
    for how in ("ctrl-c", "sigterm"):
        out = _interrupted_run(root, how, "--only", "slow", "later", "-p", "sleep=120", "-p", "t_end=3")
        # the build orders chapters longest first, so either may be the one running; once it
        # is interrupted, no other chapter starts
        assert len(re.findall(r"^\[start\]", out, re.M)) == 1, out
        # the previous good pages, figure and stamps, untouched
        assert (site(root) / "slow.ipynb").read_bytes() == good
        assert (site(root) / "later.ipynb").read_bytes() == good_later
        assert (site(root) / "figures" / "slowfig.csv").read_bytes() == good_fig
        assert (site(root) / "_hashes.json").read_bytes() == stamps
    # the next plain build finds it current: nothing half-run is published as cached
    rc, out, started = build(root)
    assert rc == 0 and not started, out
    assert printed(root, "slow")[0]["t_end"] == 10.0


def test_ctrl_c_stops_a_build_started_with_sigint_ignored_and_a_first_run_leaves_no_page(tmp_path):
    """A shell starts background jobs (``make book &``) with SIGINT ignored; Python then installs no
    KeyboardInterrupt handler, and Ctrl-C (SIGINT to the group) was ignored until the chapter ended.
    The build was a first run: it leaves no page and no stamp.  (Once the build has installed its
    handler, Ctrl-C takes the same path however the parent set SIGINT: the interrupts of a plain
    start are in test_interrupt_keeps_the_good_page_and_leaves_no_process.)"""
    root = make_tree(tmp_path / "tree", {"slow": chapter("Slow", sleep=120)})
    _interrupted_run(root, "ctrl-c", parent_ignores_sigint=True)
    assert not (site(root) / "slow.ipynb").exists()
    stamps = site(root) / "_hashes.json"
    assert not stamps.exists() or "slow" not in json.loads(stamps.read_text())


def test_html_step_leaves_no_process_after_success_failure_or_interrupt(tmp_path):
    """The HTML step (jupyter-book, started when the chapters are done) builds the book; no process of
    the build is left after a success, a failed chapter (one BUILD FAILED line, no staging folder), or
    Ctrl-C while a chapter runs."""
    root = make_tree(tmp_path / "tree", {"a": chapter("A")})
    rc, out, started = html_build(root)
    assert rc == 0 and started == {"a"}, out
    assert re.search(r"^jupyter-book build [\d.]+ s -> ", out, re.M), out
    assert (root / "_build" / "html" / "a.html").exists()
    assert processes_of(root) == [], out
    (root / "book" / "a.md").write_text(chapter("A", extra="```{code-cell} ipython3\nraise ValueError('boom')\n```\n"))
    rc, out, _ = html_build(root)
    assert rc == 1 and "chapter(s) failed: a" in _one_clear_line(out) and "jupyter-book build" not in out, out
    assert not (root / "_build" / "html").exists()       # never a half-built book looking complete
    assert not (root / "_build" / "site-staging").exists()
    _no_process_left(root, out)
    (root / "book" / "a.md").write_text(chapter("A", sleep=120))
    proc = subprocess.Popen([sys.executable, str(BUILD), "--root", str(root), "--fidelity", "quick", "--jobs", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env_for(root),
                            start_new_session=True)
    (root / "pids.txt").unlink(missing_ok=True)
    deadline = time.monotonic() + 180
    while not (root / "pids.txt").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)       # Ctrl-C while the chapter runs
    out, _ = proc.communicate(timeout=90)
    assert proc.returncode == 130 and "BUILD INTERRUPTED" in out, out
    assert "Traceback" not in out.split("BUILD INTERRUPTED")[0], out
    _no_process_left(root, out)


def _no_process_left(root, out):
    deadline = time.monotonic() + 10
    while processes_of(root) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = {p: Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ")[:120] for p in processes_of(root)}
    assert not left, (left, out)


# ---------------------------------------------------------------- corrupt state, deleted figures

CORRUPT_STAMPS = {"{not json": "is unreadable (JSONDecodeError)", "\x00\xff": "is unreadable (JSONDecodeError)",
                  b"\x00\xff": "is unreadable (UnicodeDecodeError)", "[1, 2]": "is not a valid stamp file (not a dict)",
                  '{"a": {"hash": 1, "outputs": 3}}': "is not a valid stamp file (a: hash 1)"}


def test_corrupt_stamps_rebuild(tmp_path, capsys):
    """A stamps file that cannot be read, or is not a stamps file, means the chapter runs again.

    ``read_stamps`` has two ways of refusing a file (it does not parse; it parses to something off
    the schema): one real build each; every corrupt content goes through ``read_stamps`` in-process."""
    root = make_tree(tmp_path / "tree", {"a": chapter("A")})
    assert build(root)[0] == 0
    stamps_path = site(root) / "_hashes.json"
    for content, why in CORRUPT_STAMPS.items():
        stamps_path.write_bytes(content if isinstance(content, bytes) else content.encode())
        assert buildpy.read_stamps(stamps_path) == {}, content
        assert why in capsys.readouterr().out, content
    for content in ("{not json", '{"a": {"hash": 1, "outputs": 3}}'):
        stamps_path.write_text(content)
        rc, out, started = build(root)
        assert rc == 0 and started == {"a"} and CORRUPT_STAMPS[content] in out, (content, out)
        assert json.loads(stamps_path.read_text())["a"]["outputs"]
    assert buildpy.read_stamps(stamps_path)["a"]["outputs"]        # what the build wrote back follows the schema


def html_build(root):
    proc = subprocess.run([sys.executable, str(BUILD), "--root", str(root), "--fidelity", "quick", "--jobs", "2"],
                          capture_output=True, text=True, timeout=600, env=env_for(root))
    out = proc.stdout + proc.stderr
    return proc.returncode, out, set(re.findall(r"^\[start\]\s+(\S+)", out, re.M))


def test_missing_or_modified_outputs_rerun_and_html_has_no_stale_figure(tmp_path):
    """A page whose outputs are not what its stamp recorded (a figure or the executed notebook, missing
    or modified) runs again; a chapter that stops making a figure loses it, in the site and in the HTML.

    Two HTML builds: the first publishes both chapters' figures; then ``afig`` is deleted and
    ``a.ipynb`` forged (``a`` runs again and both come back, published once), and ``b`` stops making
    ``bfig`` (gone from the site and from the HTML it was published in).  Which output
    ``stale_reason`` names for each of the four damages is checked in-process on the first build."""
    root = make_tree(tmp_path / "tree", {"a": chapter("A", label="afig"), "b": chapter("B", label="bfig")})
    html = root / "_build" / "html"
    published = lambda name: sorted((html / "_downloads").rglob(name))    # noqa: E731  (one copy, Sphinx's)
    rc, out, started = html_build(root)
    assert rc == 0 and started == {"a", "b"}, out
    assert len(published("afig.csv")) == 1 and len(published("bfig.csv")) == 1
    afig, bfig = site(root) / "figures" / "afig.csv", site(root) / "figures" / "bfig.csv"
    nbfile = site(root) / "a.ipynb"

    stamps = json.loads((site(root) / "_hashes.json").read_text())
    for path, damage, reason in [(afig, None, "figures/afig.csv is missing"),
                                 (afig, "edited\n", "figures/afig.csv was modified"),
                                 (nbfile, None, "a.ipynb is missing"), (nbfile, "forged", "a.ipynb was modified")]:
        kept = path.read_bytes()
        path.unlink() if damage is None else path.write_text(damage)
        assert buildpy.stale_reason(site(root), stamps["a"], stamps["a"]["hash"]) == reason
        path.write_bytes(kept)
        assert buildpy.stale_reason(site(root), stamps["a"], stamps["a"]["hash"]) is None

    afig.unlink()                                            # a deleted figure and a modified executed notebook ...
    nbfile.write_text(nbfile.read_text().replace("params", "forged"))
    (root / "book" / "b.md").write_text(chapter("B"))        # ... and a chapter that stops making its figure
    rc, out, started = html_build(root)
    assert rc == 0 and started == {"a", "b"}, out
    assert "[stale]    a: a.ipynb was modified" in out, out    # (the first output, in the stamp's sorted order)
    assert afig.read_text().startswith("t_end") and "forged" not in nbfile.read_text()
    assert len(published("afig.csv")) == 1                   # deleted after a complete build: re-run, copied again
    assert not bfig.exists() and not published("bfig.csv") and not (html / "figures").exists()


# ---------------------------------------------------------------- item 4: two builds at once

def test_two_builds_at_once_take_turns(tmp_path):
    root = make_tree(tmp_path / "tree", {"a": chapter("A", sleep=2.0), "b": chapter("B", sleep=2.0)})
    procs = [subprocess.Popen(cmd(root, "--jobs", "2"), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, env=env_for(root)) for _ in range(2)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert sum("another build" in o and "waiting" in o for o in outs) == 1, outs
    # the second one found the first one's pages current: each chapter ran exactly once
    starts = sum(len(re.findall(r"^\[start\]", o, re.M)) for o in outs)
    assert starts == 2, outs
    stamps = json.loads((site(root) / "_hashes.json").read_text())
    assert set(stamps) == {"a", "b"}
    for n in ("a", "b"):
        nbformat.read(site(root) / f"{n}.ipynb", as_version=4)   # valid JSON notebooks


# ---------------------------------------------------------------- items 3 and 5: parameters

def make(root, *args, **env):
    """The real Makefile's recipe, pointed at the scratch tree."""
    proc = subprocess.run(["make", "--no-print-directory", "-C", str(ROOT), *args], capture_output=True, text=True,
                          timeout=600, env=env_for(root, **env))
    return proc.returncode, proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def param_tree(tmp_path_factory):
    if not (ROOT / ".venv" / ".installed").exists():
        pytest.skip("make needs the project's .venv")
    return make_tree(tmp_path_factory.mktemp("params"), {"a": chapter("A", quick={"t_end": 6.0, "n_grid": 16})})


def test_unknown_parameter_or_wrong_type_fails_before_running(param_tree, capsys, monkeypatch):
    """Through make (its PARAMS reach build.py's --params-env), an unknown name; through build.py's
    main in-process, the same PARAMS route with a wrong type; then one wrong type each."""
    rc, out = make(param_tree, "chapter", "NAME=a", "PARAMS=no_such_param=5", FIDELITY="quick")
    assert rc != 0
    assert "has no parameter 'no_such_param'" in out and "[start]" not in out, out
    for line in ("t_end: float = 10.0", "n_grid: int = 200", "label: str = \"plain\"", "gammas: list of float"):
        assert line in out, out
    assert "quick_parameters" not in out.split("Its parameters")[1]
    monkeypatch.setenv("PARAMS", "t_end=6 n_grid=2.5")
    rc, out, _ = build_in_process(capsys, param_tree, "--only", "a", "--params-env", "PARAMS")
    assert rc != 0 and "'n_grid'" in out and "expected an int" in out and "[start]" not in out, out
    # the same checks, one wrong type each, without make
    nb = buildpy.read_source_path(param_tree / "book" / "a.md")
    for key, value, why in [("t_end", "fast", "expected a float"), ("gammas", 3, "expected a list of float"),
                            ("label", [1], "expected a str"), ("n_grid", True, "expected an int"),
                            ("gammas", [1, "x"], "expected a float")]:
        with pytest.raises(buildpy.ParameterError, match=why):
            buildpy.check_parameters("a", nb, {key: value}, "PARAMS")
    assert buildpy.check_parameters("a", nb, {"t_end": 20, "gammas": [1, 2]}, "PARAMS") == \
        {"t_end": 20.0, "gammas": [1.0, 2.0]}


def test_quotes_and_shell_syntax_reach_the_chapter_as_text_and_quick_values_yield_to_params(param_tree, tmp_path):
    marker = tmp_path / "pwned"
    nasty = f"it's'; touch {marker}; echo '$(shell touch {marker})`touch {marker}`$(touch {marker})"
    # FIDELITY=quick ... PARAMS="t_end=20 ..." runs with 20 (and the quick grid), and says so
    rc, out = make(param_tree, "chapter", "NAME=a", f"PARAMS=t_end=20 label={nasty!r} gammas=[1, 2, 3]",
                   FIDELITY="quick")
    assert rc == 0, out
    assert not marker.exists(), "a parameter value was run as shell code"
    params, nb = printed(param_tree, "a")
    assert params == {"t_end": 20.0, "n_grid": 16, "label": nasty, "gammas": [1.0, 2.0, 3.0]}
    recorded = nb.metadata["papermill"]["parameters"]
    assert recorded == {"fidelity": "quick", "t_end": 20.0, "n_grid": 16, "label": nasty, "gammas": [1.0, 2.0, 3.0]}
    rerun = next(c.source for c in nb.cells if c.cell_type == "markdown" and "Re-running" in c.source)
    assert "| `t_end` | `20.0` (set for this build) |" in rerun and "| `n_grid` | `16` (set for this build) |" in rerun
    # quick alone: the declared quick values; full: the defaults (what the build hands papermill, in-process:
    # that papermill runs the chapter with what it is handed is the make run above)
    nb, params, asked = planned_in(param_tree, only=["a"])["a"]
    assert asked and params == {"fidelity": "quick", "t_end": 6.0, "n_grid": 16}
    nb, params, asked = planned_in(param_tree, only=["a"], fidelity="full")["a"]
    assert asked and params == {"fidelity": "full"}
    assert {n: v for n, _, v in buildpy.chapter_parameters(nb)} == {
        "fidelity": "full", "t_end": 10.0, "n_grid": 200, "label": "plain", "sleep": 0.0, "gammas": [1.0, 10.0]}


def test_bad_quick_values_are_a_chapter_error(tmp_path, capsys):
    root = make_tree(tmp_path / "tree", {"a": chapter("A", quick={"t_ned": 6.0})})
    rc, out, started = build_in_process(capsys, root)
    assert rc == 2 and not started and "quick_parameters of book/a.md" in out and "'t_ned'" in out, out


def test_params_text_parsing():
    assert buildpy.parse_params_text("a=1 b=[1, 10] c=x d=1e-4 e='it''s' f=true") == \
        {"a": 1, "b": [1, 10], "c": "x", "d": 1e-4, "e": "its", "f": True}
    with pytest.raises(buildpy.ParameterError, match="name=value"):
        buildpy.parse_params_text("[1, 10]")


# ---------------------------------------------------------------- the real chapters (issue 14, item 8)

NOTEBOOKS = [n for n in buildpy.chapters() if buildpy.is_notebook(n)]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_chapters_declare_their_quick_version(name):
    """No chapter branches on the fidelity; its quick values are declared, and valid parameters."""
    text = (ROOT / "book" / f"{name}.md").read_text()
    assert not re.search(r"fidelity\s*==|\bif quick\b|\bquick\s*=\s*fidelity|if quick else", text), name
    nb = buildpy.read_source(name)
    buildpy.check_parameters(name, nb, buildpy.quick_values(nb), "quick_parameters")


def test_stability_quick_with_t_end_20_runs_with_20():
    args = buildpy.argparse.Namespace(only=["stability"], param=[], params="t_end=20", params_env=None,
                                      fidelity="quick")
    nb, params, asked = buildpy.plan(args, buildpy.chapters())["stability"]
    quick = buildpy.quick_values(nb)
    assert "t_end" in quick and quick["t_end"] != 20
    assert params["t_end"] == 20.0 and asked
    assert all(params[k] == v for k, v in quick.items() if k != "t_end")
    assert "| `t_end` | `20.0` (set for this build) |" in buildpy.rerun_cell_source("stability", nb, params)


# ---------------------------------------------------------------- declared ranges (issue item 10)

RANGED = HEADER + textwrap.dedent("""
    # Ranged

    ```{code-cell} ipython3
    :tags: [parameters, remove-cell]
    fidelity = "full"                # {"quick", "full"} set by the build
    k_max = 20                       # [1, 400] harmonics shown
    n_t = 100                        # [2, 100000] time samples
    t_end = 10.0                     # (0, 1000] periods
    gamma_speed = [1.0, 10.0]        # [0.001, 10000] panels
    d_range = [0.1, 1.0]             # (0, 10] len 2 increasing
    cases = [[0.3, "in-phase"]]      # [(0, 10], {"in-phase", "out-of-phase"}] (gap, signs)
    ```

    ```{code-cell} ipython3
    print("ran", k_max, n_t, t_end, gamma_speed)
    ```
    """)


@pytest.fixture(scope="module")
def range_tree(tmp_path_factory):
    # "api" is a page without a parameters cell (plain Markdown, as book/api.md)
    return make_tree(tmp_path_factory.mktemp("ranges"), {"a": RANGED, "api": "# API\n\nNo code here.\n"})


@pytest.mark.parametrize("params, expected", [
    ("k_max=-5", ["'k_max'", "-5", "[1, 400]"]),
    ("k_max=100000000", ["'k_max'", "100000000", "[1, 400]"]),
    ("n_t=0", ["'n_t'", "= 0", "[2, 100000]"]),
    ("gamma_speed=[]", ["'gamma_speed'", "[]", "empty list"]),
    ("t_end=.nan", ["'t_end'", "nan", "not a finite number"]),
    ("t_end=.inf", ["'t_end'", "inf", "not a finite number"]),
    ("k_max=-.inf", ["'k_max'", "-inf", "not a finite number"]),
    ("gamma_speed=[1, .nan]", ["'gamma_speed'", "nan", "not a finite number"]),
    ("d_range=[1.0, 0.5]", ["'d_range'", "not strictly increasing"]),
    ("cases=[[0.3, 'in-step']]", ["'cases'", "in-step", '{"in-phase", "out-of-phase"}']),
    ("k_max=5 k_max=6", ["'k_max'", "given twice"]),
])
def test_values_outside_the_declared_range_are_refused_before_anything_runs(range_tree, params, expected, capsys):
    """build.py's main in-process (the checks all run before anything starts); the first case, a real build."""
    run = build if params == "k_max=-5" else functools.partial(build_in_process, capsys)
    rc, out, started = run(range_tree, "--only", "a", "--params", params)
    assert rc == 2 and not started and "BUILD STOPPED before running anything" in out, out
    for text in expected:
        assert text in out, (text, out)
    if "twice" not in expected[-1]:
        assert "chapter 'a'" in out, out
    assert not (site(range_tree) / "a.ipynb").exists()


def test_a_parameter_given_twice_across_options_is_refused(range_tree, capsys):
    rc, out, started = build(range_tree, "--only", "a", "-p", "k_max=5", "--params", "k_max=6")
    assert rc == 2 and not started and "'k_max' is given twice" in out, out
    rc, out, started = build_in_process(capsys, range_tree, "--only", "a", "-p", "k_max=5", "-p", "k_max=6")
    assert rc == 2 and not started and "'k_max' is given twice" in out, out


def test_values_inside_the_declared_range_run(range_tree):
    rc, out, started = build(range_tree, "--only", "a", "--params", "k_max=400 n_t=2 cases=[[0.7, 'out-of-phase']]")
    assert rc == 0 and started == {"a"}, out


def test_params_with_quick_book_or_a_page_without_parameters_are_refused(range_tree, capsys):
    if not (ROOT / ".venv" / ".installed").exists():
        pytest.skip("make needs the project's .venv")
    for target in ("quick-book", "book"):
        rc, out = make(range_tree, target, "PARAMS=k_max=5")
        assert rc != 0 and "[start]" not in out, out
        assert "k_max" in out and "take no PARAMS" in out, out
    rc, out = make(range_tree, "chapter", "NAME=api", "PARAMS=k_max=5", FIDELITY="quick")
    assert rc != 0 and "[start]" not in out, out
    assert "api" in out and "no parameters cell" in out, out
    # the same without make (build.py's main, in-process)
    rc, out, started = build_in_process(capsys, range_tree, "--only", "api", "-p", "k_max=5")
    assert rc == 2 and not started and "api have no parameters cell" in out, out


def test_range_declarations_are_parsed():
    p = buildpy.parse_range
    assert p("# plain help") is None and p("") is None
    spec, text, length, inc = p("# [1, 400] harmonics shown")
    assert spec == ("interval", 1.0, 400.0, False, False) and text == "[1, 400]" and length is None and not inc
    assert p("# (0, 10] gaps")[0] == ("interval", 0.0, 10.0, True, False)
    assert p('# {"quick", "full"} set by the build')[0] == ("choice", ("quick", "full"))
    assert p("# (0, 10] len 2 increasing delay map")[2:] == ((2, 2), True)
    assert p("# [1, 9] len [2, 5] x")[2] == (2, 5)
    assert p("# {0} | [0.001, 2] delays")[0] == ("union", (("choice", (0,)), ("interval", 0.001, 2.0, False, False)))
    assert p('# [(0, 10], {1, -1}] (d, sigma)')[0][0] == "record"
    for bad in ("# [1, ", "# [5, 1] reversed", "# {x} not a literal", "# (a, b]"):
        with pytest.raises(buildpy.ParameterError):
            p(bad)


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_every_chapter_parameter_declares_a_range_holding_its_default(name):
    """Pure parsing of book/<name>.md: each parameter's comment starts with its range, and the default
    (and the quick value, if any) lies in it; fidelity is the choice {"quick", "full"}."""
    nb = buildpy.read_source(name)
    ranges = buildpy.declared_ranges(name, nb)
    params = buildpy.chapter_parameters(nb)
    assert params and set(ranges) == {n for n, _, _ in params}
    missing = [n for n, r in ranges.items() if r is None]
    assert not missing, f"book/{name}.md: parameters without a declared range: {missing}"
    for pname, text, default in params:
        assert default is not None, (name, pname, text)
        assert buildpy.range_error(ranges[pname], default, default) is None, \
            (name, pname, text, buildpy.range_error(ranges[pname], default, default))
    assert ranges["fidelity"][0] == ("choice", ("quick", "full"))
    quick = buildpy.quick_values(nb)
    assert buildpy.check_parameters(name, nb, quick, "quick_parameters").keys() == quick.keys()


def test_pdf_figure_check_names_every_saved_figure_missing_from_the_tex():
    """make pdf fails unless book.tex includes every figure a chapter saved (Sphinx writes
    \\includegraphics[...]{{label}.png}); thumbnails and data files are not figures."""
    stamps = {"a": {"outputs": ["figures/one.png", "figures/one.csv", "figures/thumbs/one.png"]},
              "b": {"outputs": ["figures/two.png", "figures/three.png"]}}
    tex = (r"\sphinxincludegraphics[width=0.9\linewidth]{{one}.png}" "\n" r"\includegraphics{{two}.png}" "\n"
           r"\includegraphics[scale=0.5]{three.png}")
    # sphinxincludegraphics is Sphinx's wrapper: it names the file too
    assert buildpy.pdf_missing_figures(tex, stamps) == []
    assert buildpy.pdf_missing_figures(tex.replace("{{two}.png}", "{{other}.png}"), stamps) == ["two"]
    assert buildpy.pdf_missing_figures("", stamps) == ["one", "three", "two"]
    renamed = tex.replace("{{two}.png}", "{{two1}.png}")        # Sphinx's renaming of a repeated name
    assert buildpy.pdf_missing_figures(renamed, stamps) == []


# ---------------------------------------------------------------- issue: the build trusts files it wrote earlier

PNG_CELL = textwrap.dedent("""
    ```{code-cell} ipython3
    import base64, os, pathlib
    out = pathlib.Path(os.environ["FLAPPING_FORMATIONS_OUTPUT"])
    (out / "afig.png").write_bytes(base64.b64decode(
        "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg=="))
    ```

    ![the figure](figures/afig.png)
    """)


class _Forged:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_forged_sphinx_state_is_discarded_and_published_images_are_verified(tmp_path, capsys):
    """Items 1 and 4: a forged _build/.doctrees/environment.pickle (or doctree) is never unpickled; a
    deleted or altered _build/html/_images file is published again by the next no-change build.

    Four HTML builds: the first; one after forging environment.pickle (the doctrees go, Sphinx reads
    every page again); one after deleting the published image (its one ``[html]`` line, about the
    image, also shows that the state recorded by the repairing build is trusted); a last no-change
    build, which re-reads nothing.  A forged ``a.doctree`` and an altered image take the same two
    branches of ``verify_sphinx_state``: they are checked in-process on a copy of the first build."""
    import pickle
    root = make_tree(tmp_path / "tree", {"a": chapter("A", extra=PNG_CELL)})
    rc, out, started = html_build(root)
    assert rc == 0 and started == {"a"}, out
    html, doctrees = root / "_build" / "html", root / "_build" / ".doctrees"
    image = html / "_images" / "afig.png"
    assert image.exists() and (doctrees / "environment.pickle").exists(), out
    assert (site(root) / buildpy.HTML_STAMP).exists()
    good = image.read_bytes()
    marker = tmp_path / "executed"

    def copy_of_the_build():
        state = tmp_path / "state"
        shutil.rmtree(state, ignore_errors=True)
        shutil.copytree(root / "_build", state, ignore=shutil.ignore_patterns("*.lock"))
        return state / "site" / buildpy.HTML_STAMP, state / ".doctrees", state / "html"

    record, doctrees_copy, html_copy = copy_of_the_build()
    (doctrees_copy / "a.doctree").write_bytes(pickle.dumps(_Forged(str(marker))))
    buildpy.verify_sphinx_state(record, doctrees_copy, html_copy)
    assert re.search(r"^\[html\] .*\.doctrees is not what this build recorded", capsys.readouterr().out, re.M)
    assert not doctrees_copy.exists() and html_copy.exists() and not record.exists() and not marker.exists()
    record, doctrees_copy, html_copy = copy_of_the_build()
    (html_copy / "_images" / "afig.png").write_bytes(b"altered")
    buildpy.verify_sphinx_state(record, doctrees_copy, html_copy)
    assert "_images/afig.png is not the file published" in capsys.readouterr().out
    assert not html_copy.exists() and not doctrees_copy.exists()     # the HTML is written again from scratch

    (doctrees / "environment.pickle").write_bytes(pickle.dumps(_Forged(str(marker))))
    rc, out, started = html_build(root)
    assert rc == 0 and not started, out
    assert not marker.exists(), "Sphinx unpickled a forged environment.pickle"
    assert re.search(r"^\[html\] .*\.doctrees is not what this build recorded", out, re.M), out
    assert (html / "a.html").exists() and image.read_bytes() == good

    image.unlink()                                   # item 4: a published image deleted
    rc, out, started = html_build(root)
    assert rc == 0 and not started and "_images/afig.png is missing" in out, out
    assert len(re.findall(r"^\[html\]", out, re.M)) == 1, out
    assert image.read_bytes() == good
    # a no-change build trusts what it recorded: nothing re-read
    rc, out, started = html_build(root)
    assert rc == 0 and not started and "[html]" not in out, out


def test_stamps_follow_a_schema_and_never_reach_outside_the_build(tmp_path, capsys):
    """Item 3: an output path that leaves the build folder (``..``, a link, an absolute path) is never
    deleted; an entry off the schema (``"seconds": "slow"``) means every chapter runs again, not a crash.

    Every forged stamp file is refused by ``read_stamps`` in-process (the only way stamps enter a
    build); one real build, on the stamps with the link (the path only ``resolve`` sees leaving),
    shows what a refused file means: both chapters run (one of them no longer makes the figure
    its stamp lists), no traceback, and the file behind the link is kept."""
    root = make_tree(tmp_path / "tree", {"a": chapter("A", label="afig"), "b": chapter("B")})
    assert build(root, "--jobs", "2")[0] == 0
    stamps_path = site(root) / "_hashes.json"
    good = json.loads(stamps_path.read_text())
    victim = tmp_path / "x" / "victim.txt"
    victim.parent.mkdir()
    victim.write_text("keep me\n")
    (site(root) / "figures" / "link").symlink_to(victim.parent)
    sha = "0" * 64
    attacks = [("outputs", {**good["a"]["outputs"], "../../../x/victim.txt": sha}),
               ("outputs", {**good["a"]["outputs"], "figures/link/victim.txt": sha}),
               ("outputs", {**good["a"]["outputs"], str(victim): sha}), ("seconds", "slow")]

    def forge(field, value):
        forged = json.loads(json.dumps(good))
        forged["a"][field] = value
        stamps_path.write_text(json.dumps(forged))

    for field, value in attacks:
        forge(field, value)
        assert buildpy.read_stamps(stamps_path) == {}, (field, value)
        why = "output path" if field == "outputs" else "is not a number of seconds"
        assert re.search(f"is not a valid stamp file .*{why}", capsys.readouterr().out), (field, value)
    (root / "book" / "a.md").write_text(chapter("A"))        # a chapter that no longer makes afig: its old outputs go
    forge(*attacks[1])
    rc, out, started = build(root, "--jobs", "2")
    assert rc == 0 and started == {"a", "b"}, out
    assert "is not a valid stamp file" in out and "Traceback" not in out, out
    assert victim.read_text() == "keep me\n"
    good = json.loads(stamps_path.read_text())
    for field, value in [("seconds", float("nan")), ("hash", "not-a-sha"), ("deps", {"files": ["../../x/victim.txt"]}),
                         ("params", [1]), ("extra", 1)]:
        assert buildpy.stamp_problem(site(root), "a", {**good["a"], field: value}), (field, value)
    assert buildpy.stamp_problem(site(root), "a", good["a"]) is None
    assert "not inside" in buildpy.stamp_problem(site(root), "a", {**good["a"], "outputs": {"../x": sha}})
    assert buildpy.stamp_problem(site(root), "../a", good["a"])


def _one_clear_line(out):
    assert not re.search(r"Traceback \(most recent call last\):\n\s+File", out), out   # none of the build's own
    lines = [ln for ln in out.splitlines() if ln.startswith("BUILD FAILED")]
    assert len(lines) == 1, out
    return lines[0]


def test_unwritable_build_folder_is_one_line(tmp_path, capsys):
    """Item 6: a build folder that cannot be written: one BUILD FAILED line, no traceback, nothing left.
    (A file where the build folder goes: build.py's main in-process; a read-only folder: a real build.)"""
    root = make_tree(tmp_path / "tree", {"a": chapter("A")})
    (root / "_build").write_text("a file where the build folder goes\n")
    rc, out, started = build_in_process(capsys, root)
    assert rc == 1 and not started and "cannot write the build folder" in _one_clear_line(out), out
    (root / "_build").unlink()
    if unavailable():       # the read-only part needs another user who can read this checkout
        return
    # a read-only _build (root's, 755) as another user, the real thing
    ro = Path(tempfile.mkdtemp(prefix="ff-ro-build-"))
    try:
        tree = make_tree(ro / "tree", {"a": chapter("A")})
        (tree / "_build").mkdir()
        for p in [ro, *ro.rglob("*")]:
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
        proc = subprocess.run(as_user(cmd(tree)), capture_output=True, text=True, timeout=300, env=env_for(tree))
        out = proc.stdout + proc.stderr
        assert proc.returncode == 1 and "Permission denied" in _one_clear_line(out), out
        assert list((tree / "_build").iterdir()) == []
    finally:
        shutil.rmtree(ro, ignore_errors=True)


ENOSPC_RUN = textwrap.dedent("""
    import errno, sys
    sys.path.insert(0, {tools!r})
    import build
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(args[-1] if args else "?"))
    build.write_stamps = full
    sys.exit(build.main(sys.argv[1:]))
""")


def test_full_disk_is_one_line_and_a_clean_tree(tmp_path):
    """Item 6: ENOSPC while writing the stamps: one BUILD FAILED line, no traceback, no staging folder,
    no partial file.  (ENOSPC while keeping a failed notebook: the next test.)"""
    root = make_tree(tmp_path / "tree", {"a": chapter("A")})
    code = ENOSPC_RUN.format(tools=str(BUILD.parent))
    proc = subprocess.run([sys.executable, "-c", code, *cmd(root)[2:]], capture_output=True, text=True, timeout=300,
                          env=env_for(root))
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out
    line = _one_clear_line(out)
    assert "No space left on device" in out and ("chapter(s) failed: a" in line), out
    assert not (root / "_build" / "site-staging").exists()
    assert not (root / "_build" / "failed" / "a.ipynb").exists()
    _no_process_left(root, out)


def test_full_disk_while_keeping_a_failed_notebook_leaves_no_partial_file(tmp_path, capsys, monkeypatch):
    """Item 6: ENOSPC while a failed chapter's notebook is kept: no partial copy, the reason in the log, and
    no exception (the build then ends as after any failed chapter: one BUILD FAILED line, no traceback,
    no staging folder, no process left, checked on a real failed build in
    test_html_step_leaves_no_process_after_success_failure_or_interrupt)."""
    import errno
    src, dest = tmp_path / "staging" / "a.ipynb", tmp_path / "failed" / "a.ipynb"
    src.parent.mkdir()
    src.write_text("{}")

    def copy(s, d, *args, **kwargs):
        with open(d, "wb") as fh:
            fh.write(b"partial")
        raise OSError(errno.ENOSPC, "No space left on device", str(d))
    monkeypatch.setattr(buildpy.shutil, "copy2", copy)
    buildpy._keep_failed(src, dest)
    assert not dest.exists()
    line = capsys.readouterr().out
    assert line.startswith("[FAILED]   a: its failed notebook could not be kept") and "No space left on device" in line


def test_make_never_expands_fidelity_or_jobs(param_tree, tmp_path):
    """Item 7: FIDELITY and JOBS reach build.py as text (which rejects them), never run by make."""
    marker = tmp_path / "made"
    for extra in ([f"FIDELITY=$(shell touch {marker})"], ["FIDELITY=quick", f"JOBS=$(shell touch {marker})"]):
        rc, out = make(param_tree, "chapter", "NAME=a", *extra)
        assert rc != 0 and not marker.exists(), out
        assert "invalid" in out and "[start]" not in out, out


def test_sigkill_of_the_build_takes_every_process_with_it(tmp_path):
    """Item 5: a build killed outright (SIGKILL: no handler runs) leaves no papermill worker, kernel or
    resource tracker holding the caller's pipe (``make ... | cat`` hung until they were killed by hand)."""
    root = make_tree(tmp_path / "tree", {"slow": chapter("Slow", sleep=120)})
    proc = subprocess.Popen(cmd(root), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env_for(root), start_new_session=True)
    deadline = time.monotonic() + 180
    while not (root / "pids.txt").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert (root / "pids.txt").exists(), "the chapter never started"
    time.sleep(0.5)
    kernel = int((root / "pids.txt").read_text().split()[0])
    assert kernel in processes_of(root) and len(processes_of(root)) >= 3     # build, worker, kernel (, tracker)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)                 # the pipe closes: nobody holds it any more
    deadline = time.monotonic() + 15
    while processes_of(root) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = processes_of(root)
    for pid in left:                             # (cleanup, so a failure does not leak a 120 s kernel)
        os.kill(pid, signal.SIGKILL)
    assert left == []
