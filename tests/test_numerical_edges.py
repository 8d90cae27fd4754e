"""Issue 10, numerical edges: results are finite or the call says why (no silent NaN, no unbounded work)."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations import equilibria, floquet


def test_floquet_map_at_gamma_1e4_is_finite():
    """The default RK4 step keeps h gamma max D'(U) <= 1/2 (it gave NaN at gamma = 1e4); too few steps raise."""
    L = ff.solve_leader(1e4)
    fm = floquet.floquet_map(L, [0.3], [1.0])
    assert np.all(np.isfinite(fm.max_abs)) and fm.n_steps >= 2 * 1e4
    with pytest.raises(ValueError, match=r"n_steps must be >= "):
        floquet.floquet_map(L, [0.3], [1.0], n_steps=4000)


@pytest.mark.parametrize("coefficients, match", [
    ({1.5: 0.5}, r"wavenumbers must be integers"),
    ({10**6: 0.5}, r"\|k\| <= 256"),
    ({1: float("nan")}, r"c_k must be finite"),
    ({"a": 0.5}, r"integer wavenumbers to complex numbers"),
])
def test_fourier_keys_and_values(coefficients, match):
    with pytest.raises(ValueError, match=match):
        ff.Flapping.from_fourier(coefficients, normalize=False)


@pytest.mark.parametrize("call, match", [
    (lambda L: ff.limit_flapping(L, 0.3, 1e16), r"chi must lie in \[0.01, 10000\]"),
    (lambda L: ff.compare_strategies(L, [0.3, 0.6], 1e300), r"chi must lie in"),
    (lambda L: equilibria.equilibrium_spacings(1e-3, 2.0), r"chi must lie in \[0.01, 10000\]"),
    (lambda L: equilibria.equilibrium_spacings(0.01, 100.0), r"d_max / chi must be <= 600"),
    (lambda L: equilibria.equilibrium_spacings(100.0, 5e4), r"d_max \* n_grid must be <= 1e7"),
    (lambda L: equilibria.emergent_orbit(L, 1.0, "in-phase", 1.2, tol=0.0), r"tol must lie in"),
    (lambda L: ff.limit_fourier_sweep(L, [], 1.0), r"d_values must be a non-empty array"),
])
def test_edges_raise_naming_the_parameter(leaders, call, match):
    with pytest.raises(ValueError, match=match):
        call(leaders(1.0))


def test_chi_edges_of_the_limit_are_accurate(leaders):
    """At the validated edges chi = 1e-2 and 1e4 the limit is finite and its zero mode vanishes."""
    for chi in (1e-2, 1e4):
        c = ff.limit_flapping(leaders(1.0), 0.3, chi).fourier(1)
        assert np.all(np.isfinite(c)) and abs(c[0]) < 1e-11


def test_small_chi_equilibria_have_finite_alternating_slopes():
    r = equilibria.equilibrium_spacings(0.01, 2.0)
    assert np.all(np.isfinite(r.slope)) and r.d_star.size >= 4
    assert r.restoring[:4].tolist() in ([True, False, True, False], [False, True, False, True])
