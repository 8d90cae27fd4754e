"""plotting.drag and plotting.fleets: the numbers, words and evidence the drag-law and unequal-flyers chapters
quote, checked on small real results and on fakes whose answer is known without them."""

from types import SimpleNamespace as NS

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import drag_law as dl, fleets
from flapping_formations.plotting import drag as dg, fleets as pfl
from flapping_formations.symbolic import fleets as sym


def test_mean_speed_table_takes_the_corrections_as_callables_or_dicts():
    leaders = {(b, 0.5): ff.solve_leader(0.5, beta=b) for b in (1.0, 2.0)}
    by_call = dg.mean_speed_table(leaders, dl.C, dl.C4).data
    by_dict = dg.mean_speed_table(leaders, {k: dl.C(k[1], k[0]) for k in leaders},
                                  {k: dl.C4(k[1], k[0]) for k in leaders}).data
    assert by_call == by_dict
    rows = by_call.splitlines()
    assert len(rows) == 4 and rows[2].startswith("| 1 | 0.5 | 1.000000000000 | 1.000000000000 |")
    with pytest.raises(ValueError, match="leaders must be keyed by pairs"):
        dg.mean_speed_table({1.0: leaders[1.0, 0.5]}, dl.C, dl.C4)


def test_quadratic_values_quote_the_check():
    q = NS(mean_speed=0.99, riccati=0.98, in_R4=-0.03, C4=-1.25e-6, difference=0.01, excess=-2e-6)
    v = dg.quadratic_values(q)
    assert (v["orbit"], v["riccati"], v["in_R4"]) == (0.99, 0.98, -0.03)
    assert v["C4"].data == "$-1.25\\times10^{-6}$" and v["difference"].data == "0.01" and v["excess"].data == "$-2\\times10^{-6}$"


def test_map_values_and_evidence_read_the_fractions():
    diff = {(1.0, 1.0): (0.002, [0.001, 0.0]), (1.0, 2.0): (0.0, [0.0, 0.003]),
            (5.0, 1.0): (0.159, [0.017, 0.034]), (5.0, 2.0): (0.03, [0.013, 0.02])}
    neither = {(g, b): 0.1 * (g == 5.0) * (b == 1.0) for g in (1.0, 5.0) for b in (1.0, 1.5, 2.0)}
    assert dg.largest_differences(diff) == {1.0: 0.003, 5.0: 0.159}
    v = dg.map_difference_values(diff, neither)
    assert v["gamma_map_g1"] == 5.0 and v["worst_g0"] == pytest.approx(0.3) and v["neither_1_g1"] == pytest.approx(10.0)
    assert set(v) == {f"{k}_g{i}" for i in (0, 1) for k in ("gamma_map", "worst", "neither_1", "neither_1.5", "neither_2")}
    text = dg.map_evidence(diff, neither, 5.0)
    assert "at 15.9 % ($\\beta=1$) and 3.0 % ($\\beta=2$)" in text and "neither stable at 10.0 % ($\\beta=1$), 0.0 %" in text


def test_pair_and_criterion_evidence_count_the_cases():
    p = NS(agree={(0.3, 1): True, (0.3, -1): False}, pair_deviation=[1e-13, 3e-14])
    assert dg.pair_evidence({1.0: p, 2.0: NS(agree={(0.6, 1): True}, pair_deviation=[])}) == \
        "2 of 3 ($\\beta$, $d$, sign) cases agree; complex-pair modulus matches the closed form to $10^{-13}$"
    assert dg.modulus_evidence(NS(pair_deviation=[]), 1.0).startswith("largest deviation none over 0 complex pairs")
    c = NS(errors_leading=np.array([1e-3, 4e-3]), errors_first=np.array([2e-6, 3e-5]))
    assert dg.criterion_evidence(c) == "largest error: 0.004 with $S=0$, $3\\times10^{-5}$ with $q_0+\\gamma q_1=0$"


def test_formation_values_of_a_law_compared_with_itself(leaders):
    fc = dl.formation_comparison({1.5: leaders(1.0)}, 1.0, [0.2, 0.5, 0.8], [1.0], np.linspace(0.05, 1.0, 20))
    v = dg.formation_values(fc)
    assert v["spread"].data == "0" and v["roots_1.5"] == ", ".join(f"{r:.5f}" for r in fc.roots[1.5])
    assert dg.formation_evidence(fc).endswith("amplitudes differ by at most 0, $d^*$ by 0")


def _ensemble(sigma, cohesive, low, high, event_flyer, n_flyers=5):
    cohesive = np.asarray(cohesive)
    return NS(sigma=np.asarray(sigma, dtype=float), cohesive=cohesive, fraction=cohesive.mean(axis=1),
              low=np.asarray(low, dtype=float), high=np.asarray(high, dtype=float), n_members=cohesive.shape[1],
              event_flyer=np.asarray(event_flyer), parameters={"n_flyers": n_flyers})


def test_cohesion_values_give_the_verdict_by_disjoint_intervals():
    masses = _ensemble([0.0, 0.4], [[True] * 4, [True, False, False, False]], [0.5, 0.0], [1.0, 0.45],
                       [[0, 0, 0, 0], [0, 3, 4, 5]])
    amps = _ensemble([0.4], [[False, True, False, False]], [0.05], [0.7], [[2, 0, 2, 2]])
    v = pfl.cohesion_values(masses, amps, 0, 1)
    assert v["verdict"] == "destabilises" and v["f1"] == 0.25 and v["fa"] == 0.25 and v["fg"] == 0.25
    assert v["s0"] == 0.4 and v["sigma1"] == 0.4 and v["members"] == 4
    assert "flyer 4 (median over the 3 failed chains; flyers 2 to 5)" in v["where"]
    overlap = _ensemble([0.0, 0.4], [[True] * 4] * 2, [0.5, 0.4], [1.0, 1.0], [[0] * 4] * 2)
    v = pfl.cohesion_values(overlap, amps, 0, 1)
    assert v["verdict"] == "does not measurably change" and v["where"] == ""
    rise = _ensemble([0.0, 0.4], [[False] * 4, [True] * 4], [0.0, 0.6], [0.4, 1.0], [[2] * 4, [0] * 4])
    assert pfl.cohesion_values(rise, amps, 0, 1)["verdict"] == "stabilises"
    assert pfl.cohesion_evidence(masses, 0, 1) == ("cohesive 1.000 [0.500, 1.000] at $\\sigma=0$, 0.250 [0.000, 0.450] "
                                                   "at $\\sigma=0.4$ (4 chains each)")


def test_strategy_values_pick_the_smaller_gap_change():
    class Run:
        def __init__(self, offset):
            self.t_end, self.offset = 2.0, offset

        def gaps(self, t):
            return 0.4 + self.offset * np.sin(np.pi * np.asarray(t))[None]

    changes = pfl.gap_changes({"a": Run(0.3), "b": Run(0.1)}, 0.4)
    assert changes == pytest.approx({"a": 0.3, "b": 0.1})
    assert pfl.strategy_values(changes) == {"best": "b", "best_drift": changes["b"], "worst_drift": changes["a"]}


def test_fleet_quotes_of_a_small_real_fleet():
    L = ff.solve_leader(1.0)
    b = fleets.mass_bound(L, 0.4, 1.0)
    v = pfl.bound_values(b)
    assert v["refused"] == "refused" and v["bound"] == 1.0 and v["q_min"].data.endswith("10^{-10}$")
    assert pfl.bound_evidence(b) == "bound 1 for $\\gamma_1=1$; $\\gamma_1(1-10^{-9})$ refused: True"
    F = ff.separation_flapping(ff.solve_leader([1.0, 1.3, 1.1]), 0.4, 1.0, 3)
    s = fleets.steady_parts(F, n_samples=512)
    v = pfl.steady_values(s)
    assert v["n_branch"] == 4 and v["floor"] == s.floor and 0 < v["share_lo"] <= v["share_hi"] < 100
    assert v["mean2"] == s.mean[1] and f"{s.floor:.4f}" in pfl.steady_evidence(s)
    eq = pfl.follower_equations(sym.follower(), sym.D)
    assert eq.data.startswith("\\begin{gathered}B_n^2=") and "\\gamma_n=" in eq.data
