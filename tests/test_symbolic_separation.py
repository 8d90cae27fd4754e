"""Closed forms of the separation-preserving flapping, each against an independent route."""

import numpy as np
import pytest
import sympy as sp

import flapping_formations as ff

from flapping_formations.symbolic import separation as sym
from flapping_formations.symbolic import solo as sym_solo

T = np.linspace(0, 1, 37, endpoint=False)


def _direct_sum(t, dt, chi, n, signs, k=1):
    """sum_j sigma_{n-j} e^{2 pi i k (t - j d~)} e^{-j d~/chi} by brute force (complex)."""
    j = np.arange(n)
    sig = np.ones(n) if signs == "in" else (-1.0) ** (n - j + 1)
    return np.sum(sig[:, None] * np.exp(2j * np.pi * k * (t[None] - j[:, None] * dt) - j[:, None] * dt / chi), axis=0)


@pytest.mark.parametrize("n", [1, 2, 5, 13])
def test_leading_order_amplitudes_are_the_geometric_sums(n, rng):
    for _ in range(4):
        dt, chi = rng.uniform(0.05, 1.9), rng.uniform(0.2, 5.0)
        ref_in = _direct_sum(T, dt, chi, n, "in")
        ref_out = _direct_sum(T, dt, chi, n, "out")
        E = np.exp(2j * np.pi * T)
        assert np.allclose(sym.numeric("J_n")(dt, chi, n) * E, ref_in, atol=1e-12)
        assert np.allclose(sym.numeric("Q_n")(dt, chi, n) * E, ref_out, atol=1e-12)
        assert np.allclose(sym.numeric("V0_n")(T, dt, chi, n), ref_in.real, atol=1e-12)
        assert np.allclose(sym.numeric("V0_n_out")(T, dt, chi, n), ref_out.real, atol=1e-12)
        assert sym.numeric("abs_J_n_sq")(dt, chi, n) == pytest.approx(abs(sym.numeric("J_n")(dt, chi, n)) ** 2, rel=1e-12)


def test_limits_are_fixed_points_and_convergence_rate(rng):
    for _ in range(5):
        dt, chi = rng.uniform(0.05, 1.9), rng.uniform(0.2, 5.0)
        z = np.exp(-dt * (1 / chi + 2j * np.pi))
        J, Q = sym.numeric("J_inf")(dt, chi), sym.numeric("Q_inf")(dt, chi)
        assert J == pytest.approx(1 + z * J, abs=1e-13)        # in phase: J = 1 + z J
        assert Q == pytest.approx(1 - z * Q, abs=1e-13)        # sign-modified out of phase
        assert sym.numeric("abs_J_inf")(dt, chi) == pytest.approx(abs(J), rel=1e-13)
        assert sym.numeric("abs_Q_inf")(dt, chi) == pytest.approx(abs(Q), rel=1e-13)
        for n in (3, 10, 40):
            # |J_n - J_inf| = e^{-n d~/chi}/|1 - z|: exponential in n d~/chi
            assert abs(sym.numeric("J_n")(dt, chi, n) - J) == pytest.approx(np.exp(-n * dt / chi) / abs(1 - z), rel=1e-9)
            sm = (-1) ** (n + 1) * sym.numeric("Q_n")(dt, chi, n)
            assert abs(sm - Q) == pytest.approx(np.exp(-n * dt / chi) / abs(1 + z), rel=1e-9)
    lo = sym.leading_order()
    z = lo["z"]
    assert sp.simplify(sp.expand(lo["J_rem"] + z**sym.n / (1 - z), power_exp=True)) == 0
    assert lo["J_far"] == 1
    assert sym.geometric_identity() == 0


def test_chi_to_infinity_forms(rng):
    for _ in range(4):
        dt, n = rng.uniform(0.05, 0.95), int(rng.integers(1, 15))
        big = 1e9
        assert np.allclose(sym.numeric("V0_n_chi_inf")(T, dt, n), sym.numeric("V0_n")(T, dt, big, n), atol=1e-7)
        assert np.allclose(sym.numeric("V0_n_out_chi_inf")(T, dt, n), sym.numeric("V0_n_out")(T, dt, big, n), atol=1e-7)


@pytest.mark.parametrize("kk", [1, 2, 3, -2])
def test_transfer_factor_matches_direct_sum(kk, rng):
    dt, chi, n = rng.uniform(0.05, 1.9), rng.uniform(0.3, 3.0), 7
    E = np.exp(2j * np.pi * kk * T)
    assert np.allclose(sym.numeric("transfer_factor")(kk, dt, chi, n) * E, _direct_sum(T, dt, chi, n, "in", kk), atol=1e-12)
    assert np.allclose(sym.numeric("transfer_factor_out")(kk, dt, chi, n) * E, _direct_sum(T, dt, chi, n, "out", kk),
                       atol=1e-12)
    far = sym.numeric("transfer_factor")(kk, dt, chi, 400)
    assert sym.numeric("transfer_factor_inf")(kk, dt, chi) == pytest.approx(far, abs=1e-12)
    far_out = sym.numeric("transfer_factor_out")(kk, dt, chi, 401)      # (-1)^(n+1) = +1 at n = 401
    assert sym.numeric("transfer_factor_out_inf")(kk, dt, chi) == pytest.approx(far_out, abs=1e-12)
    if kk == 1:
        assert sym.numeric("transfer_factor")(1, dt, chi, n) == pytest.approx(sym.numeric("J_n")(dt, chi, n), abs=1e-13)


def _first_order_by_differencing(t, dt, chi, n, C, phi, signs, weight=True, h=1e-6):
    """d/dR of sum_j sigma cos(2 pi t_{j+1}) w_j with t_{j+1} from the first-order kinematics (central difference)."""
    t2 = sp.lambdify((sym_solo.t, sym_solo.d, sym_solo.R, sym_solo.Cc, sym_solo.phi), sym_solo.kinematics()["t2"])
    j = np.arange(n)[:, None]
    sig = np.ones((n, 1)) if signs == "in" else (-1.0) ** (n - j + 1)

    def V(R):
        tj = t2(t[None], j * dt * (1 + C), R, C, phi)
        w = np.exp(-(t[None] - tj) / chi) if weight else 1.0
        return np.sum(sig * np.cos(2 * np.pi * tj) * w, axis=0)
    return (V(h) - V(-h)) / (2 * h)


@pytest.mark.parametrize("signs", ["in", "out"])
def test_first_order_correction_against_differencing(signs, rng):
    dt, chi, n, C, phi = 0.43, 0.9, 6, -0.01, -1.1
    ref = _first_order_by_differencing(T, dt, chi, n, C, phi, signs)
    name = "V1_n" if signs == "in" else "V1_n_out"
    assert np.allclose(sym.numeric(name)(T, dt, chi, n, phi, C), ref, atol=1e-8)
    if signs == "in":
        ref_inf = _first_order_by_differencing(T, dt, chi, n, C, phi, signs, weight=False)
        assert np.allclose(sym.numeric("V1_n_chi_inf")(T, dt, n, phi, C), ref_inf, atol=1e-8)
        far = sym.numeric("V1_n")(T, dt, chi, 300, phi, C)
        assert np.allclose(sym.numeric("V1_inf")(T, dt, chi, phi, C), far, atol=1e-12)
    else:
        far = sym.numeric("V1_n_out")(T, dt, chi, 301, phi, C)
        assert np.allclose(sym.numeric("V1_inf_out")(T, dt, chi, phi, C), far, atol=1e-12)


def test_first_order_holds_only_harmonics_one_and_three():
    fo = sym.first_order()
    assert fo["harmonics_finite"] == [-3, -1, 1, 3]
    assert fo["harmonics_chi_inf"] == [-3, -1, 1, 3]
    c = np.fft.rfft(sym.numeric("V1_inf")(np.arange(64) / 64, 0.37, 1.3, -0.4, -0.02)) / 64
    assert np.max(np.abs(np.delete(c, [1, 3]))) < 1e-14
    assert abs(c[1] - sym.numeric("V1_inf_coef_1")(0.37, 1.3, -0.4, -0.02)) < 1e-14
    assert abs(c[3] - sym.numeric("V1_inf_coef_3")(0.37, 1.3, -0.4, -0.02)) < 1e-14


@pytest.mark.parametrize("chi,signs", [(1.0, "in-phase"), (1.0, "out-of-phase"), (1e8, "in-phase")])
def test_expansion_against_numerics_is_second_order(chi, signs, leaders):
    """V_n - V_n^(0) - R V_n^(1) = O(R^2) for the periodic-orbit numerics (fitted slope in gamma ~ R)."""
    d, n = 0.6, 7
    t = np.linspace(0, 1, 48, endpoint=False)
    gs = np.array([0.01, 0.02, 0.04])
    e0, e1 = [], []
    for g in gs:
        V = ff.separation_flapping(leaders(g), d, chi, n, signs).V(t)[-1]
        C, R, ph = float(sym.numeric("C")(g)), float(sym.numeric("R")(g)), float(sym.numeric("phi")(g))
        dt = d / (1 + C)
        if chi > 1e6:
            V0, V1 = sym.numeric("V0_n_chi_inf")(t, dt, n), sym.numeric("V1_n_chi_inf")(t, dt, n, ph, C)
        elif signs == "in-phase":
            V0, V1 = sym.numeric("V0_n")(t, dt, chi, n), sym.numeric("V1_n")(t, dt, chi, n, ph, C)
        else:
            V0, V1 = sym.numeric("V0_n_out")(t, dt, chi, n), sym.numeric("V1_n_out")(t, dt, chi, n, ph, C)
        e0.append(np.max(np.abs(V - V0)))
        e1.append(np.max(np.abs(V - V0 - R * V1)))
    assert np.polyfit(np.log(gs), np.log(e0), 1)[0] == pytest.approx(1.0, abs=0.05)
    assert np.polyfit(np.log(gs), np.log(e1), 1)[0] == pytest.approx(2.0, abs=0.05)
