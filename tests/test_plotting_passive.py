"""plotting.passive: the numbers, sentences and claim families of the passive-chains chapter, read off
stand-ins of its result objects whose answers are known without the functions under test."""

from types import SimpleNamespace

import numpy as np
import pytest

from flapping_formations.model.formation import Outcome
from flapping_formations.numerics.stats import mean_interval
from flapping_formations.plotting import passive
from flapping_formations.plotting.claims import Claims


def _survey(growth, predicted, avg, linear, *, window=(3, 5), rho_max=1.8, omega=2.0):
    """A branch survey of len(growth) branches: two widenings each (1e-7: linear run, 1e-3: departs at flyer 5)."""
    lin = SimpleNamespace(peak=np.array([1e-7, 2e-7, 4e-7, 8e-7]), event=None)
    big = SimpleNamespace(peak=np.array([1e-3, 2e-3, 4e-3, 4e-3]), event=None)
    wt = SimpleNamespace(rho_max=rho_max, rho_max_frequency=omega, peak_gain_averaged=1.6)
    arr = lambda v: np.asarray(v, dtype=float)       # noqa: E731
    return SimpleNamespace(
        runs=[(lin, big)] * len(growth), epsilons=(1e-7, 1e-3), window=window, transfers=[wt] * len(growth),
        spacing=np.full(len(growth), 0.2), growth=lambda e=0: arr(growth), linear_growth=lambda: arr(linear),
        predicted=lambda averaged=False: arr(avg if averaged else predicted),
        periods_per_flyer=lambda e=0: np.full(len(growth), 0.7), longest=lambda e=-1: np.array([12, 40, 56][:len(growth)]))


def test_wave_numbers_reads_growth_theories_and_departure():
    s = _survey([1.6, 1.2, 0.9], [1.616, 1.19, 0.95], [1.536, 1.1, 0.9], [1.5, 1.201, 0.902])
    w = passive.wave_numbers(s, 0)
    assert (w["g_nl"], w["g_ex"], w["g_av"], w["g_inv"]) == (1.6, 1.616, 1.536, 1.5)
    assert w["e_ex"] == pytest.approx(1.0) and w["e_av"] == pytest.approx(-4.0) and w["e_inv"] == pytest.approx(-6.25)
    assert (w["a"], w["b"], w["eps0"], w["rho1"], w["gav1"]) == (3, 5, 1e-7, 1.8, 1.6)
    assert w["carrier"] == pytest.approx(np.pi) and w["ppf0"] == 0.7
    # the 1e-3 run's peak over epsilon leaves the linear one by 50 % at flyer 5; flyer 4 peaks at 4e-3 / 0.2
    assert w["dep"].data == "for $\\epsilon$ = 0.001 at flyer 5, where the flyer before peaks at 0.02 of the gap"
    with pytest.raises(ValueError, match="branch must be an index"):
        passive.wave_numbers(s, 3)


def test_branch_numbers_gives_every_branch():
    s = _survey([2.0, 1.25], [2.02, 1.2], [1.9, 1.1], [1.8, 1.25])
    n = passive.branch_numbers(s)
    assert sorted(n) == sorted(f"{k}{i}" for k in ("gr", "pr", "long", "ex", "inv") for i in (0, 1))
    assert n["gr1"] == 1.25 and n["pr0"] == 2.02 and n["long1"] == 40
    assert n["ex0"] == pytest.approx(1.0) and n["ex1"] == pytest.approx(-4.0) and n["inv1"] == pytest.approx(0.0)


def test_hit_text_says_how_the_cohesion_test_ended():
    t = np.linspace(0, 40, 5)
    assert passive.hit_text(SimpleNamespace(event=None, t=t)).data == "the run ends at $t=40$"
    hit = SimpleNamespace(event=(11.3627, 13, Outcome.COLLISION), t=t)
    assert passive.hit_text(hit).data == "flyer 13's gap closes at $t=11.36$"
    assert "doubles" in passive.hit_text(SimpleNamespace(event=(2.0, 4, Outcome.BREAK_UP), t=t)).data


def test_collision_numbers_follow_the_flyer_the_coarse_run_loses():
    coarse, fine = SimpleNamespace(n_intact=12), SimpleNamespace(n_intact=13)
    gmin = [np.linspace(0.1, 0.02, 15), np.linspace(0.2, 0.05, 15)]
    n = passive.collision_numbers([coarse, fine], gmin)
    assert n == {"who": 13, "who_min": float(gmin[1][11]), "intact_c": 12, "intact_f": 13}
    with pytest.raises(ValueError, match="loses no flyer"):
        passive.collision_numbers([SimpleNamespace(n_intact=16), fine], gmin)
    with pytest.raises(ValueError, match="coarse and a fine run"):
        passive.collision_numbers([coarse], gmin[:1])


def test_separation_numbers_count_the_stable_pairs():
    scan = SimpleNamespace(d=np.array([0.3, 0.9]), signs=("in-phase", "out-of-phase"),
                           block=np.array([[0.5, 2.0], [3.0, 0.4]]), rho=np.array([[1.2, np.nan], [np.nan, 0.999]]),
                           amplifies=np.array([[True, False], [False, False]]),
                           decays=np.array([[False, False], [False, True]]))
    runs = [SimpleNamespace(event=None), SimpleNamespace(event=None)]
    n = passive.separation_numbers(scan, [[0.3, "in-phase"], [0.9, "out-of-phase"]],
                                   [(0.3, "in-phase", 1.08), (0.9, "out-of-phase", 0.74)], runs)
    assert (n["sep_stable"], n["sep_amp"], n["sep_dec"]) == (2, 1, 1)
    assert "in-phase, amplifying at $d$ = 0.3" in n["sep_where"].data
    assert n["sep_runs"].data == "in-phase at $d=0.3$ grows by 1.080 per flyer; out-of-phase at $d=0.9$ decays by 0.740 per flyer"


def _het(growth):
    g = np.asarray(growth, dtype=float)
    return SimpleNamespace(sigma=np.array([0.0, 0.2]), growth=g, interval=mean_interval(g, axis=1), lost=np.zeros(2))


def test_heterogeneous_verdict_needs_the_whole_interval_below_the_equal_chain():
    same = _het([[1.5, 1.5, 1.5], [1.45, 1.55, 1.5]])          # the interval at 0.2 straddles 1.5
    lower = _het([[1.5, 1.5, 1.5], [1.2, 1.21, 1.19]])         # wholly below
    assert "does not suppress" in passive.heterogeneous_numbers({"gamma": same, "amplitude": same})["het_verdict"].data
    v = passive.heterogeneous_numbers({"gamma": lower, "amplitude": same})
    assert "unequal masses lower the growth per flyer" in v["het_verdict"].data
    assert v["het"].data.startswith("With unequal masses ($\\gamma_n$) the mean growth per flyer is 1.500")


def test_theory_claims_check_each_form_where_the_text_applies_it():
    # L1 grows (n^-1/2 law to 1 %), L2 grows (both forms), L3 decays (inverse transform only, n^-1/2 law misses)
    s = _survey([1.8, 1.18, 0.78], [1.805, 1.19, 0.966], [1.73, 1.1, 0.9], [1.72, 1.186, 0.781])
    c = Claims()
    passive.theory_claims(c, s, ["L1", "L2", "L3"])
    assert [x.text[:3] for x in c][:4] == ["L1:", "L2:", "L2:", "L3:"] and len(c) == 5
    assert c.all_hold
    bad = Claims()
    passive.theory_claims(bad, _survey([1.8, 1.18, 0.78], [1.9, 1.19, 0.966], [1.7, 1.1, 0.9], [1.8, 1.186, 0.781]),
                          ["L1", "L2", "L3"])
    # L1's n^-1/2 law off by 5.6 %, and the averaged inverse transform on L1 now agrees (no miss): two failures
    assert [x.holds for x in bad] == [False, True, True, True, False]
    with pytest.raises(ValueError, match="names must name every branch"):
        passive.theory_claims(Claims(), s, ["L1"])


def _rows(md):
    """The cells of each body row of a Markdown table."""
    return [[c.strip() for c in r.strip().strip("|").split("|")] for r in md.splitlines()[2:]]


def test_branch_table_has_a_column_per_branch_and_the_theories_differences():
    from flapping_formations.plotting import plots
    s = _survey([2.0, 1.25, 0.9], [2.02, 1.2, 0.95], [1.9, 1.1, 0.9], [1.8, 1.25, 0.99])
    md = plots.branch_table(s, ["L1", "L2", "L3"]).data
    assert md.splitlines()[0] == "| lattice | L1 | L2 | L3 |"
    rows = {r[0]: r[1:] for r in _rows(md)}
    assert all(len(v) == 3 for v in rows.values()) and len(rows) == 7
    assert rows["growth per flyer, measured"] == ["**2.0000**", "**1.2500**", "**0.9000**"]
    # 2.02 / 2.0 - 1 = +1 %, 1.1 / 1.25 - 1 = -12 %, 0.99 / 0.9 - 1 = +10 %
    assert rows["exact $\\rho_{\\max}$ + spreading"][0] == "2.0200 (+1.0 %)"
    assert rows["averaged + spreading"][1] == "1.1000 (-12.0 %)"
    assert rows["averaged, inverse transform"][2] == "0.9900 (+10.0 %)"
    assert rows["longest cohesive chain"] == ["12", "40", "56"]


def test_chain_outcomes_writes_epsilon_and_peaks_as_the_book_writes_numbers():
    import re
    from flapping_formations.plotting import plots
    s = _survey([1.6], [1.6], [1.6], [1.6])
    for r in s.runs[0]:
        r.t_end = 25.0
    md = plots.chain_outcomes(s, 0).data
    assert not re.search(r"\d[eE][-+]?\d", md), md
    (eps1, out1, peak1), (eps2, _, peak2) = _rows(md)
    assert (eps1, eps2) == ("$10^{-7}$", "0.001")
    assert out1 == "all 5 flyers intact after 25 periods"
    assert (peak1, peak2) == ("8", "4")     # largest peak over epsilon: 8e-7 / 1e-7 and 4e-3 / 1e-3


def test_separation_claims_compare_each_run_with_the_scan():
    scan = SimpleNamespace(d=np.array([0.3, 0.9]), signs=("in-phase", "out-of-phase"),
                           block=np.array([[0.5, 2.0], [3.0, 0.4]]), rho=np.array([[1.2, np.nan], [np.nan, 0.999]]))
    c = Claims()
    passive.separation_claims(c, scan, [(0.3, "in-phase", 1.08), (0.9, "out-of-phase", 0.74)])
    assert [x.holds for x in c] == [True, True]
    assert c.items[1].evidence == "in-phase $d=0.3$: 1.080 (linear 1.200); out-of-phase $d=0.9$: 0.740 (linear 0.999)"
    c = Claims()             # the out-of-phase run grows where the scan says it decays; no stable gap damps
    passive.separation_claims(c, SimpleNamespace(**{**vars(scan), "rho": np.array([[1.2, np.nan], [np.nan, 1.1]])}),
                              [(0.3, "in-phase", 1.08), (0.9, "out-of-phase", 0.74)])
    assert [x.holds for x in c] == [False, False]


def test_heterogeneous_claims_read_each_ensembles_interval():
    same = _het([[1.5, 1.5, 1.5], [1.45, 1.55, 1.5]])          # straddles the equal growth, wholly above 1
    lower = _het([[1.5, 1.5, 1.5], [0.9, 0.91, 0.89]])         # wholly below it, and below 1
    c = Claims()
    passive.heterogeneous_claims(c, {"gamma": same, "amplitude": same})
    assert [x.holds for x in c] == [True, True, True] and c.items[0].text.startswith("Unequal masses")
    assert "$\\sigma=0.2$" in c.items[1].evidence
    c = Claims()
    passive.heterogeneous_claims(c, {"gamma": same, "amplitude": lower})
    assert [x.holds for x in c] == [True, False, False] and "amplitudes: lowest lower bound 0.8" in c.items[2].evidence
