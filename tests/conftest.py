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


@pytest.fixture(scope="session")
def quick_book():
    """One quick-fidelity build of the whole book (executed notebooks and HTML), shared by the tests.

    Built incrementally into ``_build/test-book`` (chapters whose inputs did not change
    since the last test run are not re-executed; see tests/test_build_cache.py), from
    the source tree ``$FLAPPING_BOOK_ROOT`` if set, else this repository.  Returns a
    namespace with ``root``, ``site`` (executed notebooks, ``figures/``), ``html``
    (the built pages), ``proc`` (the finished build process) and ``log``.
    """
    import fcntl
    import os
    import subprocess
    import sys
    from pathlib import Path
    from types import SimpleNamespace

    repo = Path(__file__).resolve().parents[1]
    root = Path(os.environ.get("FLAPPING_BOOK_ROOT") or repo).resolve()
    base = root / "_build" / "test-book"
    base.mkdir(parents=True, exist_ok=True)
    site = base / "site"
    with open(base / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one build at a time in this tree
        proc = subprocess.run([sys.executable, str(repo / "book" / "_tools" / "build.py"), "--root", str(root),
                               "--fidelity", "quick", "--out", str(site)], capture_output=True, text=True)
    log = proc.stdout + proc.stderr
    print(log[-6000:])
    return SimpleNamespace(root=root, site=site, html=base / "_build" / "html", proc=proc, log=log)



def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``make test`` runs ``-n 2 --dist loadgroup``), every test that reads
    the quick book runs on one worker, so the book is built once, not once per worker."""
    for item in items:
        if "quick_book" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("quick_book"))
