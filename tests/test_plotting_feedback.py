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


# -- the chapter's claims, recorded from stand-ins of the result objects whose verdicts are known ----------
from types import SimpleNamespace  # noqa: E402

import re  # noqa: E402

from flapping_formations.plotting.claims import Claims  # noqa: E402

# computer notation the book's prose must not show (the browser test's ASCII_MATH and E_NOTATION, outside $...$)
_PROGRAM = re.compile(r"(?<![\w-])(?:rho|mu|omega|epsilon|lambda|tau)(?![\w-])|\w\^\(|(?<![\w.])\d+(?:\.\d+)?e[-+]?\d+")


def _prose_of(claims):
    text = " ".join(f"{c.text} {c.evidence}" for c in claims)
    return re.sub(r"\$[^$]*\$", " ", text)


def test_map_claims_read_the_map_the_law_and_the_passive_route():
    stable = np.zeros((2, 2, 2), bool)
    stable[0] = True                                    # every cell stable without delay, none at the longest
    smap = SimpleNamespace(stable=stable, passive_rho_max=1.8668, tau_s=np.array([0.0, 0.25]))
    law = SimpleNamespace(string_stable=True, rho_max=1 - 5.22e-8, rho_max_frequency=1e-3)
    c = Claims()
    fplots.map_claims(c, smap, law, [1.85, 1.8665])
    assert [x.holds for x in c] == [True, True, True] and not _PROGRAM.search(_prose_of(c)), _prose_of(c)
    assert r"$5.22\times10^{-8}$" in c.items[1].evidence and "100 % at $\\tau_s=0$, 0 % at $\\tau_s=0.25$" in c.items[2].evidence
    c = Claims()
    fplots.map_claims(c, SimpleNamespace(stable=stable[::-1], passive_rho_max=1.9, tau_s=smap.tau_s), law, [1.8665])
    assert [x.holds for x in c] == [False, True, False]      # 1.9 is 0.03 off the passive route; the delay helps


def test_ring_and_surge_claims():
    closure = SimpleNamespace(difference=3.9e-6, q=np.linspace(0.4, np.pi, 8),
                              neutral=SimpleNamespace(mismatch=3.1e-15, q=2.1359))
    c = Claims()
    fplots.ring_claims(c, closure, 0.5)
    assert [x.holds for x in c] == [True, True] and "over 8 wavenumbers" in c.items[0].evidence
    chains = SimpleNamespace(controlled_peak=np.array([0.7, 0.5, 0.3, 0.2, 0.1]), passive_peak=np.array([0.86, 1, 2, 3, 4.0]),
                             reach=6, breaks=[5, 10, 11], sizes=(5, 10, 16), controlled=[SimpleNamespace(n_intact=16)],
                             controlled_whole=True, slope=-0.55, fit_from=3, causal_difference=0.0)
    fplots.surge_claims(c, chains, 1.8668)
    assert [x.holds for x in c][2:] == [True, True, True, True, True]
    assert not _PROGRAM.search(_prose_of(c)), _prose_of(c)
    chains.breaks, chains.slope, chains.causal_difference = [5, 9, 11], -0.2, 1e-9
    c = Claims()
    fplots.surge_claims(c, chains, 0.99)
    assert [x.holds for x in c] == [False, True, False, False, False]


def test_cohesive_claims():
    sizes = SimpleNamespace(k_d=np.array([0.0, 1.5]), tau_s=np.array([0.0, 0.25]), mean=np.array([[9.0, 12.0], [4.0, 3.0]]),
                            n_intact=np.array([[[9, 9], [12, 12]], [[4, 4], [3, 3]]]))
    verdict = SimpleNamespace(sizes=sizes, stable=[(0, 1)], unstable=[(0, 0), (1, 0), (1, 1)], stable_keep_whole=True,
                              rank=-0.5, rho_max=np.array([[1.8, 0.99], [2.0, 3.0]]))
    passive = SimpleNamespace(n_intact=np.array([[[9, 9]]]))
    c = Claims()
    fplots.cohesive_claims(c, verdict, passive, SimpleNamespace(n_intact=9), SimpleNamespace(n_intact=np.array([[[3, 3]]])),
                           (1, 1))
    assert [x.holds for x in c] == [True, True, True, True] and not _PROGRAM.search(_prose_of(c)), _prose_of(c)
    assert "$k_d=1.5$, $\\tau_s=0$: 12" in c.items[1].evidence
    c = Claims()
    fplots.cohesive_claims(c, verdict, passive, SimpleNamespace(n_intact=8), SimpleNamespace(n_intact=np.array([[[3, 4]]])),
                           (1, 1))
    assert [x.holds for x in c] == [False, True, True, False]
