"""The "Inputs" items of the audit (issue items 8 and 9): each input that was silently wrong or
crashed unclearly now raises a ValueError naming the argument, the value and the allowed range.

Each case reproduces the exact input of the issue; the reference for what is right comes from an
independent route (sorted input, counted intervals), never from the implementation.
"""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import robustness
from flapping_formations.numerics import stats
from flapping_formations.analysis import asymptotics, separation, strategies
from flapping_formations.plotting import figures


@pytest.fixture(scope="module")
def L():
    return ff.solve_leader(1.0)


NAN = float("nan")


# -- item 8: silently wrong ------------------------------------------------------------------
def test_intervals_where_unsorted_is_refused():
    x = [0.3, 0.1, 0.2, 0.5, 0.4]
    mask = [True, False, True, False, True]
    with pytest.raises(ValueError, match=r"x must be strictly increasing .* x\[0\] = 0.3 >= x\[1\] = 0.1"):
        separation.intervals_where(x, mask)
    with pytest.raises(ValueError, match=r"x must be strictly increasing"):
        separation.intervals_where([0.1, 0.2, 0.2], [True, True, False])
    # sorted together: 0.1 out, 0.2 0.3 0.4 in, 0.5 out -- one interval, from 0.2 to 0.4
    order = np.argsort(x)
    got = separation.intervals_where(np.array(x)[order], np.array(mask)[order], endpoints="samples")
    assert got == [(0.2, 0.4)]


def test_goldilocks_unsorted_d_is_refused(L):
    d = [0.8, 0.2, 0.5, 0.35, 0.65, 0.9, 0.1]
    with pytest.raises(ValueError, match=r"d_values must be strictly increasing .* d_values\[0\] = 0.8 >= "
                                         r"d_values\[1\] = 0.2"):
        strategies.goldilocks_zones(L, d, 1.0)
    with pytest.raises(ValueError, match=r"d_values must be strictly increasing"):
        ff.goldilocks_zones(L, [0.2, 0.3, 0.3], 1.0)


@pytest.mark.parametrize("args, match", [
    ((1, 0.3, -1.0), r"chi must be finite and in \(0, 10000\]; got -1.0"),
    ((1, NAN, 1.0), r"d must be finite and in \[0, 1e\+06\]; got nan"),
    (("x", 0.3, 1.0), r"sigma must be \+1 or -1 .*got 'x'"),
    ((0.5, 0.3, 1.0), r"sigma must be \+1 or -1"),
    (([1, -1], [0.1, 0.2, 0.3], 1.0), r"sigma, d, chi must broadcast against each other; got shapes sigma \(2,\), d \(3,\)"),
])
def test_stability_criterion_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        ff.stability_criterion(*args)


def test_stability_criterion_still_evaluates():
    # S = sigma [cos 2 pi d + 2 pi chi sin 2 pi d], by hand at d = 1/4: 2 pi chi
    assert ff.stability_criterion(1, 0.25, 1.0) == pytest.approx(2 * np.pi)
    assert ff.stability_criterion([1, -1], 0.25, 1.0) == pytest.approx([2 * np.pi, -2 * np.pi])


@pytest.mark.parametrize("args, match", [
    ((NAN, 3), r"successes must be finite"),
    ((1.5, 3), r"successes must be whole numbers \(counts\).*got 1.5"),
    ((1, 2.5), r"trials must be whole numbers"),
    ((1, np.inf), r"trials must be finite"),
    (([1, 2], [3, 4, 5]), r"successes, trials must broadcast against each other"),
])
def test_wilson_interval_bad_counts(args, match):
    with pytest.raises(ValueError, match=match):
        stats.wilson_interval(*args)


def test_wilson_interval_whole_counts():
    # 0 of n: [0, z^2/(n + z^2)] (the Wilson bound by hand)
    ci = stats.wilson_interval(0, 3)
    assert ci.low == 0 and ci.high == pytest.approx(1.96**2 / (3 + 1.96**2))


def test_leader_sample_negative(L):
    with pytest.raises(ValueError, match=r"n must lie in \[1, 67108864\]; got -5"):
        L.sample(-5)


def test_flapping_fourier_negative():
    with pytest.raises(ValueError, match=r"k_max must lie in \[0, 65536\]; got -1"):
        ff.Flapping.cosine().fourier(-1)
    with pytest.raises(ValueError, match=r"k_max must lie in \[0, 65536\]"):
        ff.Flapping.cosine().fourier(10**12)


def test_earlier_time_nan(L):
    with pytest.raises(ValueError, match=r"t must be finite and in \[-1e\+06, 1e\+06\]; got nan"):
        L.earlier_time(NAN, 0.3)
    with pytest.raises(ValueError, match=r"t, d must broadcast against each other"):
        L.earlier_time(np.zeros(2), np.full(3, 0.3))


@pytest.fixture
def out_dir(tmp_path, monkeypatch):
    out = tmp_path / "a" / "b" / "figures"
    monkeypatch.setenv("FLAPPING_FORMATIONS_OUTPUT", str(out))
    return out


@pytest.mark.parametrize("label", ["../../x", "", "a/b", "/tmp/x", "x.", "..", 3])
def test_save_figure_label_stays_inside(out_dir, tmp_path, label):
    import matplotlib.pyplot as plt
    fig, _ = plt.subplots()
    with pytest.raises(ValueError, match=r"label must be a file stem .*got " + repr(label).replace(".", r"\.")):
        figures.save_figure(fig, label, functions=["simulate"], params={})
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert written == []


def test_simulate_gaps_must_be_the_flapping_gap(L):
    sep = ff.separation_flapping(L, 0.7, 1.0, 3)
    with pytest.raises(ValueError, match=r"gaps = 0.5 differs from d = 0.7 of the SeparationFlapping by more than 10%"):
        ff.simulate(L, sep, 3, 5.0, gaps=0.5)
    with pytest.raises(ValueError, match=r"gaps = 0.5 differs from d = 0.7"):
        ff.simulate_batch(L, sep, 3, 1.0, gaps=0.5)
    with pytest.raises(ValueError, match=r"chi = 2 contradicts the SeparationFlapping's chi = 1"):
        ff.simulate_batch(L, sep, 3, 1.0, gaps=0.7, chi=2.0)


def test_simulate_perturbed_gap_still_runs(L):
    # a perturbation of the preserved state (as in the chain chapter) is what the runs are for
    sep = ff.separation_flapping(L, 0.7, 1.0, 2)
    r = ff.simulate(L, sep, 2, 0.5, gaps=0.7 + 1e-6)
    assert r.outcome is ff.Outcome.COMPLETED


# -- item 9: unclear crashes -----------------------------------------------------------------
def test_floquet_map_2d_gaps(L):
    with pytest.raises(ValueError, match=r"d_values must be a non-empty 1-D array \(or a scalar\) of values in \[1e-06, 10000\]; "
                       r"got shape \(1, 1\)"):
        ff.floquet_map(L, [[0.3]], [1.0])


def test_separation_flapping_memory_bound(L):
    with pytest.raises(ValueError, match=r"n_flyers = 1000000 .* needs about 7.28 TiB of working arrays, above the "
                                         r"limit of 4 GiB"):
        ff.separation_flapping(L, 0.3, 1, 10**6)


def test_chain_stability_memory_bound(L):
    with pytest.raises(ValueError, match=r"chain_stability with n_flyers = 100000 .* needs about \d+(\.\d+)? GiB of "
                                         r"working arrays, above the limit of 4 GiB"):
        ff.chain_stability(L, 0.3, 1.0, 100000)


def test_flapping_noise_negative_seed():
    with pytest.raises(ValueError, match=r"seeds\[0\] must be an integer in \[0, 2\*\*64\).*got -1"):
        robustness.FlappingNoise(0.1, [-1], 1, 1.0)


def test_flapping_noise_memory_bound():
    with pytest.raises(ValueError, match=r"FlappingNoise with 200 members .* above the limit of 4 GiB"):
        robustness.FlappingNoise(0.1, list(range(200)), 20, 1e4)
    with pytest.raises(ValueError, match=r"t_end must lie in \[1e-06, 10000\]; got 1000000000.0"):
        robustness.FlappingNoise(0.1, [0], 10, 1e9)


def test_t2_first_shapes():
    with pytest.raises(ValueError, match=r"t, d, gamma must broadcast against each other; got shapes t \(2,\), "
                                         r"d \(3,\), gamma \(\)"):
        asymptotics.t2_first([0, 1], [.3, .4, .5], 1)


def test_stability_criterion_string_is_quick():
    import time
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"sigma must be \+1 or -1"):
        ff.stability_criterion("x", 0.3, 1.0)
    assert time.perf_counter() - start < 1.0
