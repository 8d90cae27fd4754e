"""Issue 10, numerical edges: results are finite or the call says why (no silent NaN, no unbounded work)."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.analysis import separation
from flapping_formations.analysis import equilibria, floquet


# Grids of the default-step maps below: d = 0.3, chi = 1 is among them, so that the gamma = 1e4
# finiteness check and the block_sweep comparison read the map the accuracy test computes (at
# gamma = 1e4 a floquet_map costs ~10 s of CPU whatever the grid: the 37798 RK4 steps dominate).
_D, _CHI = [0.05, 0.5, 1.3], [0.01, 1.0, 100.0]
_D_LARGE, _CHI_LARGE = [0.05, 0.3, 1.3], [0.01, 1.0, 100.0]


@pytest.fixture(scope="module")
def default_map(leaders):
    """floquet_map with its default steps on the grid above, one per gamma, computed once per module."""
    cache = {}

    def get(gamma):
        if gamma not in cache:
            d, chi = (_D, _CHI) if gamma < 1e3 else (_D_LARGE, _CHI_LARGE)
            cache[gamma] = floquet.floquet_map(leaders(gamma), d, chi)
        return cache[gamma]
    return get


def _at(fm, sigma, d, chi):
    """max|mu| of one (sigma, d, chi) cell of a FloquetMap."""
    return fm.max_abs[list(fm.sigma).index(sigma), list(fm.d).index(d), list(fm.chi).index(chi)]


def test_floquet_map_at_gamma_1e4_is_finite(leaders, default_map):
    """The default RK4 step keeps h gamma max D'(U) <= 1/2 (it gave NaN at gamma = 1e4, here at
    d = 0.3, chi = 1 among the grid's gaps and ranges, both signs); too few steps raise."""
    L = leaders(1e4)
    fm = default_map(1e4)
    assert 0.3 in fm.d and 1.0 in fm.chi and sorted(fm.sigma) == [-1, 1]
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
    (lambda L: ff.limit_flapping(L, 0.3, 1e16), r"chi must lie in \[0.01, 1e\+08\]"),
    (lambda L: separation.compare_strategies(L, [0.3, 0.6], 1e300), r"chi must lie in"),
    (lambda L: equilibria.equilibrium_spacings(1e-3, 2.0), r"chi must lie in \[0.01, 10000\]"),
    (lambda L: equilibria.equilibrium_spacings(0.01, 100.0), r"d_max / chi must be <= 600"),
    (lambda L: equilibria.equilibrium_spacings(100.0, 5e4), r"d_max \* n_grid must be <= 1e7"),
    (lambda L: equilibria.emergent_orbit(L, 1.0, "in-phase", 1.2, tol=0.0), r"tol must lie in"),
    (lambda L: ff.limit_fourier_sweep(L, [], 1.0), r"d_values must be a non-empty 1-D array"),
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


@pytest.mark.parametrize("wrong", [
    lambda t: 2 * np.pi * np.sin(2 * np.pi * t),            # sign flipped
    lambda t: -np.pi * np.sin(2 * np.pi * t),                # factor 2 missing
    lambda t: -4 * np.pi * np.sin(4 * np.pi * t),            # derivative of another harmonic
    lambda t: -2 * np.pi * np.sin(2 * np.pi * t) * (1 + 1e-4),   # 0.01 % off
])
def test_a_wrong_user_derivative_is_refused(wrong):
    with pytest.raises(ValueError, match="derivative does not match func"):
        ff.Flapping.from_callable(lambda t: np.cos(2 * np.pi * t), derivative=wrong)


def test_a_right_user_derivative_is_accepted_and_used():
    """A sharp smooth flapping (harmonics up to ~30) with its exact derivative passes; the
    derivative used is the one given, and agrees with the spectral one."""
    a = 0.9
    f = lambda t: np.sin(2 * np.pi * t) / (1 - a * np.cos(2 * np.pi * t))          # noqa: E731
    df = lambda t: 2 * np.pi * (np.cos(2 * np.pi * t) - a) / (1 - a * np.cos(2 * np.pi * t)) ** 2   # noqa: E731
    calls = []
    given = ff.Flapping.from_callable(f, derivative=lambda t: (calls.append(1), df(t))[1], normalize=False)
    spectral = ff.Flapping.from_callable(f, normalize=False)
    t = np.linspace(0, 1, 97)
    calls.clear()
    assert np.allclose(given.derivative(t), spectral.derivative(t), rtol=0, atol=1e-8 * np.max(np.abs(df(t))))
    assert calls
    with pytest.raises(ValueError, match="derivative must be callable"):
        ff.Flapping.from_callable(f, derivative=3.0, normalize=False)


# --- promised accuracies at the edges of the gamma range (issue 10) ----------------------------
@pytest.mark.parametrize("gamma", [1e-3, 1.0, 1e3, 1e4])
def test_floquet_map_default_steps_meet_the_promised_1e_6(leaders, default_map, gamma):
    """floquet_map promises a relative error < 1e-6 in max|mu| with its default step count n.
    Reference: Richardson extrapolation from 2n steps, f_2n + (f_2n - f_n)/15, since the error
    falls as n^-4 on lag_grid (measured on these grids: (f_n - f_2n)/(f_2n - f_4n) = 15.5 to
    16.9 at all four gamma, and the extrapolation agreed with the one from 2n and 4n steps to a
    relative 2e-10 or better).  The order-free bound also holds: for any order p >= 1 the error
    of f_n is at most 2|f_n - f_2n|.  (The former uniform grid was off by 11 % at gamma = 1e4
    and changed by 2 % more between 2x and 4x.)"""
    fm = default_map(gamma)
    f2 = floquet.floquet_map(leaders(gamma), fm.d, fm.chi, n_steps=2 * fm.n_steps)
    ref = f2.max_abs + (f2.max_abs - fm.max_abs) / 15
    assert np.all(np.abs(fm.max_abs - ref) <= 1e-6 * ref)
    assert np.all(2 * np.abs(fm.max_abs - f2.max_abs) <= 1e-6 * f2.max_abs)


@pytest.mark.parametrize("gamma", [1e3, 1e4])
def test_block_sweep_and_chain_match_floquet_map_at_large_gamma(leaders, default_map, gamma):
    """Three routes to the two-flyer block agree at large gamma: floquet_map (the in-phase cell
    d = 0.3, chi = 1 of the default-step map above), block_sweep (n = 2) and chain_stability (its
    own step doubling, to tol = 1e-6 by default).  Independent check, run once (minutes): DOP853
    with the exact t_2 (two_flyer_stability(rtol=1e-10, exact_t2=True)) agreed with floquet_map
    to 3e-8 and 7e-10 at gamma = 1e3, 3e-10 and 5e-12 at 1e4."""
    L = leaders(gamma)
    m = _at(default_map(gamma), 1, 0.3, 1.0)
    assert floquet.block_sweep(L, [0.3], 1.0, 2).max_abs[0] == pytest.approx(m, rel=1e-6)
    if gamma < 1e4:       # (at 1e4 test_range_edges runs chain_stability; its step doubling costs ~15 s)
        assert floquet.chain_stability(L, 0.3, 1.0, 2).max_abs[0] == pytest.approx(m, rel=2e-6)


def _t2_by_root_finding(L, t, d):
    """t_2(t) by brentq on the leader's position X_1(s) = X_1(t) - d (not the Newton inversion)."""
    from scipy.optimize import brentq

    def one(ti):
        target = L.X(np.array([ti]))[0] - d
        return brentq(lambda s: L.X(np.array([s]))[0] - target, ti - np.ceil(d / L.mean_speed) - 1, ti,
                      xtol=1e-15, rtol=1e-15)
    return np.array([one(ti) for ti in t])


@pytest.mark.parametrize("gamma, tol", [(1e-3, 1e-12), (1.0, 1e-12), (1e3, 1e-9), (1e4, 1e-9)])
def test_lag_spline_meets_its_promise(leaders, gamma, tol, rng):
    """LagSpline's docstring: error <= 1e-12 where the uniform table reaches it (small gamma) and
    <= 1e-9 up to gamma = 1e4 (the uniform table alone was off by 2.7e-4 at 1e3, 5e-3 at 1e4)."""
    from flapping_formations.model.leader import LagSpline
    L = leaders(gamma)
    ds = (0.05, 0.3, 2.5)
    lag = LagSpline(L, ds)
    t = np.concatenate([rng.uniform(-1, 2, 150), np.linspace(0, 1, 451)])
    for i, d in enumerate(ds):
        assert np.max(np.abs(t - lag(t)[:, i] - _t2_by_root_finding(L, t, d))) <= tol
