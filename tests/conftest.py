import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _strict_floating_point():
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def leaders():
    """Solved leaders for the cosine flapping, shared across tests."""
    from flapping_formations import solve_leader
    cache = {}

    def get(gamma, flapping=None):
        key = (gamma, id(flapping) if flapping is not None else None)
        if key not in cache:
            cache[key] = solve_leader(gamma, flapping)
        return cache[key]
    return get


def _book_command():
    import os
    import sys
    from pathlib import Path
    repo = Path(__file__).resolve().parents[1]
    root = Path(os.environ.get("FLAPPING_BOOK_ROOT") or repo).resolve()
    base = root / "_build" / "test-book"
    return root, base, [sys.executable, str(repo / "book" / "_tools" / "build.py"), "--root", str(root),
                        "--fidelity", "quick", "--out", str(base / "site")]


_EARLY_BUILD = None

# One disk cache of derivations for the whole run (numerics/cache.py): the quick book's chapters
# (build.py keys theirs to _build/test-book/cache) and both test workers derive each SymPy artifact
# and the errata checks once, whoever comes first, and the others wait for it and read it, verified.
# On a fresh clone that folder is empty, so every derivation is still computed in this run; that a
# cached artifact equals a fresh one is tested on its own (tests/test_symbolic_cache.py, cold vs
# warm processes).  FLAPPING_FORMATIONS_CACHE= (empty) turns the cache off: all in-process.
os.environ.setdefault("FLAPPING_FORMATIONS_CACHE", str(_book_command()[1] / "cache"))


def pytest_configure(config):
    """Under pytest-xdist (``make test``: ``-n 2``) the controller starts the quick book's build
    at once, in the background, so that it runs while the workers go through the other tests;
    the ``quick_book`` fixture then finds it (build.py's lock makes the fixture's own build wait
    for it, and that second build re-executes nothing).

    It executes two chapters at a time, not build.py's default of cores + 1: beside the two test
    workers a third kernel only adds switching between processes (the book is done long before
    the workers reach the tests that read it)."""
    global _EARLY_BUILD
    import subprocess
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    root, base, cmd = _book_command()
    base.mkdir(parents=True, exist_ok=True)
    log = open(base / "early-build.log", "w")
    _EARLY_BUILD = subprocess.Popen(cmd + ["--jobs", "2"], stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def pytest_unconfigure(config):
    """The controller's background build never outlives the test run (Ctrl-C, a failure)."""
    import os
    import signal
    if _EARLY_BUILD is not None and _EARLY_BUILD.poll() is None:
        os.killpg(_EARLY_BUILD.pid, signal.SIGINT)     # build.py stops cleanly on an interrupt
        try:
            _EARLY_BUILD.wait(timeout=60)
        except Exception:
            os.killpg(_EARLY_BUILD.pid, signal.SIGKILL)


@pytest.fixture(scope="session")
def quick_book():
    """One quick-fidelity build of the whole book (executed notebooks and HTML), shared by the tests.

    Built incrementally into ``_build/test-book`` (chapters whose inputs did not change
    since the last test run are not re-executed; see tests/test_build_cache.py), from
    the source tree ``$FLAPPING_BOOK_ROOT`` if set, else this repository.  Under xdist the
    controller has already started that build (``pytest_configure``); the first worker's call waits
    for it and re-executes nothing, the other worker's reads that call's record (one build per run, so
    that no build rewrites pages another worker is reading).  Returns a namespace with ``root``, ``site`` (executed notebooks,
    ``figures/``), ``html`` (the built pages), ``proc`` (the finished build process) and ``log``.
    """
    import fcntl
    import json
    import os
    import subprocess
    from types import SimpleNamespace

    root, base, cmd = _book_command()
    base.mkdir(parents=True, exist_ok=True)
    site = base / "site"
    # Under xdist every worker asks for this fixture; only the first of this run builds (each build
    # rewrites the execution report, and so its page, while the other worker may be reading the HTML).
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    done = base / f"built-{run}.json" if run else None
    with open(base / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one build at a time in this tree
        if done is not None and done.exists():
            proc = subprocess.CompletedProcess(cmd, **json.loads(done.read_text()))
        else:
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if done is not None:
                for old in base.glob("built-*.json"):       # earlier runs' records
                    old.unlink()
                done.write_text(json.dumps({"returncode": proc.returncode, "stdout": proc.stdout,
                                            "stderr": proc.stderr}))
    log = proc.stdout + proc.stderr
    early = base / "early-build.log"
    if os.environ.get("PYTEST_XDIST_WORKER") and early.exists():   # this run's background build
        log = early.read_text() + "\n--- the fixture's build ---\n" + log
    print(log[-6000:])
    return SimpleNamespace(root=root, site=site, html=base / "_build" / "html", proc=proc, log=log)


def pytest_collection_modifyitems(config, items):
    """The tests that read the quick book run last (stable order otherwise): the workers go through
    the others while the controller's background build executes the chapters, instead of waiting
    for it at the first book test they are dealt."""
    items.sort(key=lambda item: "quick_book" in getattr(item, "fixturenames", ()))
