import numpy as np
import pytest

from flapping_formations import Flapping
from flapping_formations.model.flapping import as_flapping


def test_cosine_and_two_frequency(rng):
    t = rng.uniform(-3, 3, 200)
    assert np.allclose(Flapping.cosine()(t), np.cos(2 * np.pi * t), atol=1e-15)
    v2 = Flapping.two_frequency()
    assert np.allclose(v2(t), (np.cos(2 * np.pi * t) + np.cos(4 * np.pi * t)) / np.sqrt(2), atol=1e-15)
    assert v2.mean_square == pytest.approx(0.5, abs=1e-15)
    assert Flapping.cosine().half_antiperiodic and not v2.half_antiperiodic


def test_derivative_matches_analytic(rng):
    t = rng.uniform(0, 1, 100)
    v = Flapping.from_fourier({1: 0.3 - 0.2j, 3: 0.1j, 2: np.sqrt(0.5 - 2 * (0.13 + 0.01)) / np.sqrt(2)})
    # analytic derivative of 2 Re sum c_k e^{2 pi i k t}
    ref = sum(2 * np.real(2j * np.pi * k * c * np.exp(2j * np.pi * k * t)) for k, c in
              {1: 0.3 - 0.2j, 3: 0.1j, 2: np.sqrt(0.5 - 2 * (0.13 + 0.01)) / np.sqrt(2)}.items())
    assert np.allclose(v.derivative(t), ref, atol=1e-13)


def test_callable_spectral_derivative(rng):
    f = Flapping.from_callable(lambda t: np.cos(2 * np.pi * t))
    t = rng.uniform(0, 1, 50)
    assert np.allclose(f.derivative(t), -2 * np.pi * np.sin(2 * np.pi * t), atol=1e-10)


def test_validation_messages():
    with pytest.raises(ValueError, match="c_0"):
        Flapping.from_fourier({0: 0.1, 1: 0.5})
    with pytest.raises(ValueError, match="conj"):
        Flapping.from_fourier({1: 0.5, -1: 0.4})
    with pytest.raises(ValueError, match="normalize=True"):
        Flapping.from_fourier({1: 1.0})
    with pytest.raises(ValueError, match="periodic"):
        Flapping.from_callable(lambda t: np.cos(2.5 * np.pi * t), normalize=False)
    with pytest.raises(ValueError, match="zero mean"):
        Flapping.from_callable(lambda t: 1 + np.cos(2 * np.pi * t), normalize=False)
    with pytest.raises(ValueError, match="normalize"):
        Flapping.from_fourier({1: 0.5}, normalize="yes")
    with pytest.raises(ValueError, match="flapping must be"):
        as_flapping(3.0)


def test_normalisation_enforced_or_reported():
    f = Flapping.from_fourier({1: 1.0}, normalize=True)
    assert f.mean_square == 0.5 and f.scale == pytest.approx(0.5)
    assert np.allclose(f(np.array([0.0, 0.25])), [1.0, 0.0], atol=1e-15)
    g = Flapping.from_fourier({1: 1.0}, normalize=False)
    assert g.mean_square == pytest.approx(2.0)


def test_two_sided_array_and_fourier_roundtrip():
    arr = np.array([0.25, 0.0, 0.25])  # k = -1, 0, 1 ; mean square 1/8 -> rescale
    f = Flapping.from_fourier(arr, normalize=True)
    assert np.allclose(f.fourier(2), [0, 0.5, 0])
    g = Flapping.from_callable(lambda t: np.cos(2 * np.pi * t) / np.sqrt(2) + np.sin(6 * np.pi * t) / np.sqrt(2))
    c = g.fourier(4)
    assert np.allclose(np.abs(c), [0, 1 / (2 * np.sqrt(2)), 0, 1 / (2 * np.sqrt(2)), 0], atol=1e-14)


def test_scalar_path_matches_vectorised(rng):
    """The pure-Python (V, V') used by scalar ODE right-hand sides equals the array route."""
    cases = [Flapping.cosine(), Flapping.two_frequency(),
             Flapping.from_fourier({1: 0.3 - 0.2j, 3: 0.1j, 2: np.sqrt(0.5 - 2 * (0.13 + 0.01)) / np.sqrt(2)}),
             Flapping.from_callable(lambda t: np.cos(2 * np.pi * t), derivative=lambda t: -2 * np.pi * np.sin(2 * np.pi * t))]
    for f in cases:
        for t in rng.uniform(-4, 4, 40):
            v, dv = f.scalar(t)
            assert isinstance(v, float) and isinstance(dv, float)
            assert abs(v - f(np.array([t]))[0]) < 1e-14
            assert abs(dv - f.derivative(np.array([t]))[0]) < 1e-12
