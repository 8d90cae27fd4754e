"""plotting.solo, plotting.chains, plotting.stability: the tables and summaries the solo-flyer, chains,
equilibria and stability chapters show, checked on cases whose answer is known without them."""

from types import SimpleNamespace

import numpy as np
import pytest

from flapping_formations.analysis.separation import intervals_where
from flapping_formations.plotting import chains, solo, stability


def test_error_table_reads_a_known_offset(leaders):
    L = leaders(1.0)
    t = np.linspace(0, 1, 201)
    tab = solo.approximation_errors_table([L], t, {"exact": lambda s, g: L.U(s), "off": lambda s, g: L.U(s) + 1e-3},
                                          name="tab-x", caption="Errors.")
    assert tab.rows[0] == "| $\\gamma$ | exact | off |" and tab.rows[1] == "|---|---|---|"
    assert tab.rows[2] == "| 1 | 0 | 0.001 |"


def test_speed_figure_keeps_the_periodic_orbit_and_refuses_a_fifth_approximation(leaders):
    L = leaders(1.0)
    t = np.linspace(0, 1, 50)
    p = solo.speed_approximations([L], t, {"a": lambda s, g: s})
    assert list(p.data) == ["t", "U_gamma1"] and np.array_equal(p.data["U_gamma1"], L.U(t))
    with pytest.raises(ValueError, match="approximations must hold at most 4"):
        solo.speed_approximations([L], t, {str(k): (lambda s, g: s) for k in range(5)})
    with pytest.raises(ValueError, match="approximations must map labels to callables"):
        solo.speed_approximations([L], t, {"a": 1.0})


def test_transients_need_two_runs_per_leader(leaders):
    with pytest.raises(ValueError, match="runs must hold, for each leader, two"):
        solo.transients([leaders(1.0)], [[None]], np.linspace(0, 1, 5))


def _sweep(d, n, max_abs):
    return SimpleNamespace(d=d, n=n, max_abs=np.asarray(max_abs, dtype=float))


def test_chain_vs_pair_table_finds_the_gaps_where_a_follower_disagrees():
    d = np.round(np.linspace(0.1, 1.0, 10), 10)
    pair = np.where(d <= 0.5, 0.5, 2.0)                      # pair stable up to 0.5
    third = np.where((d >= 0.3) & (d <= 0.4) | (d > 0.5) & (d < 0.9), 2.0, 0.5)
    # follower 3: unstable on [0.3, 0.4] where the pair is stable, stable from 0.9 where the pair is not
    tab = chains.chain_vs_pair_table({"in-phase": [_sweep(d, 2, pair), _sweep(d, 3, third)]}, intervals_where,
                                     name="tab-x", caption="Differences.")
    assert tab.rows[2] == "| in-phase | (0.30, 0.40) | (0.90, 1.00) |"


def test_criterion_agreement_counts_only_blocks_far_from_zero():
    tests = [(SimpleNamespace(criterion=np.array([0.5, -0.5, 0.05])), SimpleNamespace(stable=np.array([True, True, False]))),
             (SimpleNamespace(criterion=np.array([-1.0])), SimpleNamespace(stable=np.array([False])))]
    assert chains.criterion_agreement(tests) == {"agree": 2, "far": 3}


def test_sign_code_and_agreement_of_a_map_with_itself():
    assert stability.sign_code([False, True, False, True], [False, False, True, True]).tolist() == [0, 1, 2, 3]
    S = np.array([[1.0, -1.0], [-2.0, 3.0]])
    mx = np.stack([np.where(S > 0, 0.5, 2.0), np.where(S < 0, 0.5, 2.0)])    # exactly the criterion's verdict
    text = stability.agreement_text({1.0: SimpleNamespace(max_abs=mx)}, S)
    assert text["agree"].data == "100.0% of the grid at $\\gamma=1$" and text["same"].data == "0.0% at $\\gamma=1$"
