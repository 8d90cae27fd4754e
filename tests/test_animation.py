"""The in-page player (plotting.animation): its embedded data are the run's values at the sampled
times, it stays small and self-contained, and bad input is refused with the argument named."""

import json
import re

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import passive as pv
from flapping_formations.plotting import animation as an


def _data(anim):
    m = re.search(r'<script type="application/json" class="ff-data">(.*?)</script>', anim.html, re.S)
    assert m, "no embedded JSON"
    return json.loads(m.group(1))


def _arr(rows):
    return np.array([[np.nan if v is None else v for v in r] for r in rows], dtype=float).T


@pytest.fixture(scope="module")
def L():
    return ff.solve_leader(1.315)


@pytest.fixture(scope="module")
def sep_run(L):
    sep = ff.separation_flapping(L, 0.7, 1.0, 4, "out-of-phase")
    return sep, ff.simulate(L, sep, t_end=3.0)


def test_run_data_are_the_runs_values_at_the_sampled_times(L, sep_run):
    sep, run = sep_run
    a = an.run_animation(run, sep, n_frames=61, title="a separation-preserving chain")
    d = _data(a)
    t = np.array(d["t"])
    np.testing.assert_allclose(t, np.linspace(0, 3.0, 61), atol=1e-12)
    X = run.X(t)                                  # the run itself, evaluated again at the frames' times
    speed = (X[0, -1] - X[0, 0]) / (t[-1] - t[0])
    np.testing.assert_allclose(_arr(d["x"]), X - speed * t, atol=0.6e-4)
    np.testing.assert_allclose(_arr(d["v"]), sep.V(t), atol=0.6e-3)
    # separation preserved: the gaps stay at d (deviation at the run's tolerance)
    gaps = run.gaps(t)
    np.testing.assert_allclose(_arr(d["e"]), gaps - 0.7, atol=1e-9)
    assert np.max(np.abs(a.deviation)) < 1e-8
    assert a.nbytes < 60_000 and "http" not in a.html and "//" not in a.html     # nothing to fetch, no URL at all


def test_chain_data_are_the_chain_runs_deviations(L):
    lat = pv.separation_lattice(L, 0.3, 1.0, 4, k_max=4)
    run = pv.chain_run(lat, 1e-3, 2.0, samples_per_period=10)
    a = an.chain_animation(lat, run, max_frames=11)
    d = _data(a)
    idx = np.unique(np.round(np.linspace(0, run.t.size - 1, 11)).astype(int))
    np.testing.assert_allclose(d["t"], run.t[idx], atol=1e-12)
    e = _arr(d["e"])
    dev = run.deviation[:, idx]
    np.testing.assert_allclose(e, dev, rtol=6e-3, atol=1e-15)      # three significant digits
    # the leader moves on the lattice: its shown position is the lattice's, less the mean drift
    np.testing.assert_allclose(_arr(d["x"])[0], lat.X(0, run.t[idx]) - lat.mean_speed * run.t[idx], atol=0.6e-4)


def test_ring_run_closes_and_hides_nothing(L):
    ring = ff.passive_ring(L, 1.0, 3, 3 * 1.2)
    H = ring.as_leader()
    from flapping_formations.beyond import rings
    run = ff.simulate(H, L.flapping, 3, 2.0, formation="ring", chi=1.0, U0=H.U0,
                      gaps=rings.bloch_gaps(ring.gap, 1, 3, 1e-3))
    a = an.run_animation(run, L.flapping, n_frames=20)
    d = _data(a)
    assert d["ring"] and a.circumference == pytest.approx(ring.circumference)
    e = _arr(d["e"])
    assert e.shape == (3, 20)
    np.testing.assert_allclose(e, a.deviation, rtol=6e-3, atol=1e-15)   # three significant digits
    np.testing.assert_allclose(a.deviation.sum(axis=0), 0.0, atol=1e-9)  # the gaps add up to C: deviations cancel
    np.testing.assert_allclose(e[:, 0], rings.bloch_gaps(ring.gap, 1, 3, 1e-3) - ring.circumference / 3, atol=1e-6)
    x = _arr(d["x"])
    assert np.all((x >= 0) & (x <= ring.circumference + 1e-4))


def test_frames_thinned_and_size_bounded():
    t = np.linspace(0, 10, 5001)
    N = 40
    x = -np.arange(N)[:, None] * 0.5 + 1.2 * t[None]
    v = np.cos(2 * np.pi * t)[None] * np.ones((N, 1))
    a = an.formation_animation(t, x, v, 0.5, max_frames=200)
    assert a.n_frames == 200 and a.t[0] == 0 and a.t[-1] == 10
    assert a.frame_speed == pytest.approx(1.2)
    np.testing.assert_allclose(a.deviation, 0, atol=1e-12)
    assert a.nbytes < 200_000
    with pytest.raises(ValueError, match="max_bytes"):
        an.formation_animation(t, x, v, 0.5, max_frames=2000, max_bytes=100_000)
    bundle = a._repr_mimebundle_()
    assert set(bundle) == {"text/html", "image/png", "text/plain"} and bundle["image/png"][:8] == b"\x89PNG\r\n\x1a\n"


def test_ended_flyers_are_null_and_colours_scale():
    t = np.arange(5.0)
    x = np.array([[0.0, 1, 2, 3, 4], [-1, 0, 1, 2, np.nan], [-2, -1, 0.1, np.nan, np.nan]])
    v = np.where(np.isfinite(x), 0.5, np.nan)
    a = an.formation_animation(t, x, v, 1.0, frame_speed=1.0, decades=3, color_scale=0.1)
    d = _data(a)
    assert d["x"][3] == [0.0, -1.0, None] and d["x"][4] == [0.0, None, None]
    assert d["e"][2] == [0.0, pytest.approx(-0.1)] and d["decades"] == 3 and d["scale"] == 0.1


@pytest.mark.parametrize("kwargs, match", [
    ({"t": [0.0, 0.0, 1.0]}, "t must be"),
    ({"t": [0.0, np.nan, 1.0]}, "t must be"),
    ({"x": np.zeros((1, 3))}, "x must hold at least two"),
    ({"x": np.zeros((2, 4))}, r"x must have shape"),
    ({"x": [["a", "b", "c"], ["a", "b", "c"]]}, "x must"),
    ({"x": np.array([[0, np.inf, 1], [0, 0, 0]])}, "x must be finite"),
    ({"v": np.zeros((3, 3))}, "v must have the shape"),
    ({"gap": -1.0}, "gap must be"),
    ({"gap": [1.0, 2.0]}, "gap must be a number or have shape"),
    ({"circumference": 0.0}, "circumference"),
    ({"max_frames": 1}, "max_frames"),
    ({"decades": 0}, "decades"),
    ({"color_scale": np.nan}, "color_scale"),
    ({"play_seconds": 0.5}, "play_seconds"),
    ({"title": 3}, "title"),
])
def test_bad_input_names_the_argument(kwargs, match):
    args = {"t": [0.0, 0.5, 1.0], "x": [[1.0, 1.5, 2.0], [0.0, 0.5, 1.0]], "v": np.zeros((2, 3)), "gap": 1.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        an.formation_animation(args.pop("t"), args.pop("x"), args.pop("v"), args.pop("gap"), **args)


def test_adapters_refuse_what_they_cannot_animate(L, sep_run):
    sep, run = sep_run
    with pytest.raises(ValueError, match="run must be a SimulationResult"):
        an.run_animation(object(), sep)
    with pytest.raises(ValueError, match="flapping must be given"):
        an.run_animation(run, None)
    with pytest.raises(ValueError, match="one callable per flyer"):
        an.run_animation(run, [np.cos, np.cos])
    with pytest.raises(ValueError, match="t_end"):
        an.run_animation(run, sep, t_end=5.0)
    with pytest.raises(ValueError, match="t_start"):
        an.run_animation(run, sep, t_start=3.0)
    with pytest.raises(ValueError, match="lattice must be a Lattice"):
        an.chain_animation(run, run)
    lat = pv.separation_lattice(L, 0.3, 1.0, 3, k_max=4)
    with pytest.raises(ValueError, match="run must be a ChainRun"):
        an.chain_animation(lat, run)


def test_still_frames_draw_quietly_in_the_book_style():
    """The PDF's stand-in (image/png) draws without warnings under the book's style (constrained layout):
    a warning would print in the page under the player."""
    import warnings

    from flapping_formations.plotting import figures
    figures.apply_style()
    t = np.linspace(0, 2, 21)
    x = 1.3 * t[None] - 0.6 * np.arange(4)[:, None]
    v = np.cos(2 * np.pi * t)[None] * np.ones((4, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for C in (None, 2.4):
            png = an.formation_animation(t, x, v, 0.6, circumference=C).still_png(frames=3)
            assert png[:4] == b"\x89PNG"
    with pytest.raises(ValueError, match="frames"):
        an.formation_animation(t, x, v, 0.6).still_png(frames=0)
