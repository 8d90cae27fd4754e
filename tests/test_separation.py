import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.analysis import separation
from flapping_formations.model.laws import SpectralLeader
from flapping_formations.model.signs import parse_signs

T = np.arange(512) / 512


@pytest.mark.parametrize("gamma", [0.1, 1.0, 10.0])
@pytest.mark.parametrize("signs", ["in-phase", "out-of-phase", [1, -1, -1, 1, 1, -1, 1, 1]])
def test_recursion_and_explicit_sum_agree(gamma, signs, leaders):
    n = 8 if not isinstance(signs, str) else 20
    S = ff.separation_flapping(leaders(gamma), 0.3, 1.0, n, signs)
    assert np.max(np.abs(S.V(T) - S.V_recursive(T))) < 1e-12


@pytest.mark.parametrize("gamma", [0.1, 1.0, 10.0])
def test_uniformised_time_route_agrees_with_explicit_sum(gamma, leaders):
    L = leaders(gamma)
    S = ff.separation_flapping(L, 0.45, 0.8, 12, "out-of-phase")
    spec = SpectralLeader.get(L, 0.8)
    for n in (2, 7, 12):
        Vn = spec.evaluate(T, spec.transfer(0.45, n, "out-of-phase")[0])
        assert np.max(np.abs(Vn - S.V(T)[n - 1])) < 1e-12


@pytest.mark.parametrize("signs", ["in-phase", "out-of-phase"])
@pytest.mark.parametrize("gamma", [0.1, 10.0])
def test_limit_is_fixed_point_and_large_n_limit(gamma, signs, leaders):
    L = leaders(gamma)
    lim = ff.limit_flapping(L, 0.3, 1.0, signs)
    assert np.max(np.abs(lim.residual(T))) < 1e-12
    far = ff.separation_flapping(L, 0.3, 1.0, 300, signs).V(T, sign_modified=True)[-1]
    assert np.max(np.abs(lim.V(T) - far)) < 1e-12


def test_limit_fourier_matches_fft_of_samples(leaders):
    L = leaders(1.0)
    lim = ff.limit_flapping(L, 0.6, 1.0)
    c_fft = np.fft.rfft(lim.V(T)) / T.size
    assert np.max(np.abs(lim.fourier(6) - c_fft[:7])) < 1e-13
    sweep = ff.limit_fourier_sweep(L, [0.3, 0.6, 0.9], 1.0, "in-phase", 6)
    assert np.max(np.abs(sweep.coefficients[1] - lim.fourier(6))) < 1e-14


def test_small_gamma_limit_tends_to_J_infinity(leaders):
    """As gamma -> 0 the first Fourier coefficient tends to J_inf/2 with d~ = d/(1+C)."""
    from flapping_formations.analysis import asymptotics as asy
    d = np.linspace(0.05, 2.0, 40)
    errs = []
    gs = [0.01, 0.03, 0.1]
    for g in gs:
        c1 = ff.limit_fourier_sweep(leaders(g), d, 1.0, "in-phase", 1).harmonic(1)
        dt = d / (1 + asy.C(g))
        J = 1 / (1 - np.exp(-dt * (1 + 2j * np.pi)))
        errs.append(np.max(np.abs(2 * c1 - J)))
    slope = np.polyfit(np.log(asy.R(gs)), np.log(errs), 1)[0]
    assert slope == pytest.approx(1.0, abs=0.15)   # the first neglected term is O(R)


def test_derivative_matches_finite_difference(leaders):
    S = ff.separation_flapping(leaders(1.0), 0.3, 1.0, 6, "out-of-phase")
    h = 1e-5
    fd = (S.V(T + h) - S.V(T - h)) / (2 * h)
    assert np.max(np.abs(fd - S.derivative(T))) < 1e-7 * np.max(np.abs(fd))


def test_cosine_leader_has_only_odd_harmonics(leaders):
    c = ff.separation_flapping(leaders(10.0), 0.3, 1.0, 10).fourier(6)
    assert np.max(np.abs(c[:, 0::2])) < 1e-14
    assert np.max(np.abs(c[:, 3])) > 1e-3


def test_sign_validation():
    with pytest.raises(ValueError, match="length"):
        parse_signs([1, 1, -1], 4)
    with pytest.raises(ValueError, match=r"\+1 and -1"):
        parse_signs([1, 2, -1], 3)
    with pytest.raises(ValueError, match="leader"):
        parse_signs([-1, 1], 2)
    with pytest.raises(ValueError, match="signs must be"):
        parse_signs("sideways", 3)
    assert parse_signs("out-of-phase", 4).tolist() == [1, -1, 1, -1]


def test_argument_validation(leaders):
    L = leaders(1.0)
    with pytest.raises(ValueError, match="d must"):
        ff.separation_flapping(L, -0.1, 1.0, 3)
    with pytest.raises(ValueError, match="chi"):
        ff.separation_flapping(L, 0.3, 0.0, 3)
    with pytest.raises(ValueError, match="n_flyers"):
        ff.separation_flapping(L, 0.3, 1.0, 0)
    with pytest.raises(ValueError, match="leader must be"):
        ff.separation_flapping("leader", 0.3, 1.0, 3)
    with pytest.raises(ValueError, match="in-phase"):
        ff.limit_flapping(L, 0.3, 1.0, [1, 1])
    with pytest.raises(ValueError, match="d_values"):
        ff.limit_fourier_sweep(L, [0.1, -1], 1.0)


def test_fourier_sweep_record_against_ffts_of_the_explicit_sum(leaders):
    """FourierSweep's coefficients for flyer n: the FFT of V_n sampled by the explicit sum (another route)."""
    import dataclasses
    L = leaders(1.0)
    gaps = [0.3, 0.75, 1.2]
    for signs in ("out-of-phase", [1, -1, -1, 1]):
        sw = ff.limit_fourier_sweep(L, gaps, 0.8, signs, 5, n=4)
        assert isinstance(sw, separation.FourierSweep)
        assert sw.n == 4 and sw.k_max == 5 and sw.chi == 0.8 and sw.coefficients.shape == (3, 6)
        assert sw.signs == ("out-of-phase" if isinstance(signs, str) else (1, -1, -1, 1))
        for i, d in enumerate(gaps):
            c_fft = np.fft.rfft(ff.separation_flapping(L, d, 0.8, 4, signs).V(T)[-1]) / T.size
            assert np.max(np.abs(sw.coefficients[i] - c_fft[:6])) < 1e-12
        assert np.array_equal(sw.harmonic(2), sw.coefficients[:, 2])
        assert np.array_equal(sw.amplitude, 2 * np.abs(sw.coefficients[:, 1]))
    assert repr(sw) == "FourierSweep(n=4, chi=0.8, signs=+--+, 3 d in [0.3, 1.2], k_max=5)"
    lim = ff.limit_fourier_sweep(L, gaps, 0.8, "in-phase", 0)
    assert lim.n is None and repr(lim) == "FourierSweep(limit, chi=0.8, signs=in-phase, 3 d in [0.3, 1.2], k_max=0)"
    with pytest.raises(ValueError, match="amplitude needs the first harmonic"):
        lim.amplitude
    with pytest.raises(ValueError, match=r"k must lie in \[0, 0\]"):
        lim.harmonic(1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        lim.k_max = 3
    with pytest.raises(ValueError, match="n must lie in"):
        ff.limit_fourier_sweep(L, gaps, 0.8, "in-phase", 1, n=0)


def test_harmonics_in_gamma_against_ffts_and_the_small_gamma_orders(leaders):
    """The coefficients are those of the sampled limit (an FFT, another route), the theory covers only the leaders
    below ``theory_below``, and the theory's errors have the orders of the expansion: O(R) for the first harmonic
    (leading order), O(R^2) for the third (first order in R)."""
    from flapping_formations.analysis import asymptotics as asy
    gs = [0.01, 0.02, 0.04, 0.08]
    h = separation.harmonics_in_gamma([leaders(g) for g in gs], [0.3, 0.9], 1.0, 3)
    assert np.array_equal(h.gammas, gs) and set(h.coefficients) == set(h.theory) == {0.3, 0.9}
    c_fft = np.fft.rfft(ff.limit_flapping(leaders(0.04), 0.9, 1.0).V(T)) / T.size
    assert np.max(np.abs(h.coefficients[0.9][2] - c_fft[:4])) < 1e-13
    for d in (0.3, 0.9):
        c, (g, first, third) = h.coefficients[d], h.theory[d]
        e1, e3 = np.abs(np.abs(c[:, 1]) - first), np.abs(np.abs(c[:, 3]) - third)
        assert np.polyfit(np.log(asy.R(g)), np.log(e1), 1)[0] == pytest.approx(1.0, abs=0.1)
        assert np.polyfit(np.log(asy.R(g)), np.log(e3), 1)[0] == pytest.approx(2.0, abs=0.1)
        assert np.all(e3 < 0.01 * np.abs(c[:, 3]))
    low = separation.harmonics_in_gamma([leaders(g) for g in gs], [0.3], 1.0, 3, theory_below=0.03)
    assert list(low.theory[0.3][0]) == [0.01, 0.02]
    for bad, match in (({"leaders": []}, "leaders"), ({"leaders": leaders(1.0)}, "leaders"), ({"k_max": 0}, "k_max"),
                       ({"theory_below": -1.0}, "theory_below"), ({"chi": 0.0}, "chi"), ({"d_values": [-0.3]}, "d_values")):
        kw = {"leaders": [leaders(0.1)], "d_values": [0.3], "chi": 1.0, "k_max": 3, **bad}
        with pytest.raises(ValueError, match=match):
            separation.harmonics_in_gamma(**kw)
