"""plotting.feedback: the figures and text of the feedback chapter, drawn from small real results and
checked on what they must show (the data, the lines, the labels)."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import feedback as fb
from flapping_formations.beyond import passive as pv
from flapping_formations.model.feedback import FeedbackFlapping
from flapping_formations.plotting import feedback as fplots, figures


@pytest.fixture(scope="module")
def small():
    lat = pv.passive_lattice(ff.solve_leader(1.315), 1.0, 6, steps_per_period=40)
    parts = fb.transfer_parts(lat, 5, [1e-3, 0.5, 1.5, np.pi], n_harmonics=3)
    return lat, parts


def test_surge_peaks_draws_both_laws_and_their_predictions(small):
    lat, parts = small
    sc = fb.surge_chains(lat, parts, FeedbackFlapping(k_d=1.5), 1e-4, [4, 6], 3.0, anchor=3)
    p = fplots.surge_peaks(sc)
    ax = p.figure.axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels == ["passive, chain of 4", "passive, chain of 6", "passive: linear theory",
                      "$k_d=1.5$, chain of 4", "$k_d=1.5$, chain of 6", "$k_d=1.5$: linear theory"]
    assert np.array_equal(p.data["peak_1_1"], sc.controlled_peak, equal_nan=True)
    assert np.array_equal(p.data["linear_0"], sc.linear_passive, equal_nan=True)
    assert ax.get_yscale() == "log" and ax.get_ylim()[0] == pytest.approx(1e-3)
    assert ax.get_xlabel() == "flyer $n$" and ax.get_ylabel()


def test_cohesive_size_figure_and_the_laws_text(small):
    lat, parts = small
    cs = fb.cohesive_size(lat, [0.0, 1.5], [0.0, 0.25], n_members=2, t_end=2.0, noise=1e-3, epsilon=1e-3,
                          k_p=0.5)
    v = fb.cohesive_verdict(cs, parts)
    p = fplots.cohesive_size(cs, v.rho_max)
    ax = p.figure.axes[0]
    assert np.array_equal(p.data["rho_max_tau1"], v.rho_max[1]) and np.array_equal(p.data["mean_tau0"], cs.mean[0])
    filled = [line for line in ax.get_lines() if line.get_marker() == "o" and line.get_markerfacecolor() != "white"]
    assert sum(len(line.get_xdata()) for line in filled) == int(np.sum(v.rho_max[0] < 1))
    assert ax.get_xlabel() == "rate gain $k_d$ (with $k_p=0.5$)"
    text = fplots.laws_text(v, [(1, 1)])
    assert text == f"$k_d=1.5$ at $\\tau_s=0.25$ ($\\rho_{{\\max}}={v.rho_max[1, 1]:.2f}$)"
    assert fplots.laws_text(v, []) == "none"


def test_listing_joins_values_for_prose():
    assert figures.listing([10]) == "10"
    assert figures.listing([10, 100]) == "10 and 100"
    assert figures.listing([10, 100, 1000], "{:,}") == "10, 100 and 1,000"
    with pytest.raises(ValueError, match="values must hold at least one value"):
        figures.listing([])
