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
