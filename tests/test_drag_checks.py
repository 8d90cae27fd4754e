"""The drag-law chapter's checks as package functions: the pair's verdicts against the paper's appendix and
nonlinear runs, map comparisons, the first-order criterion against Floquet boundaries, formation comparisons."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import drag_law as dl
from flapping_formations.numerics.neutral import NEUTRAL_BAND


def test_pair_check_gives_the_appendix_signs_and_the_runs_agree(leaders):
    # the paper's appendix at gamma = 1, chi = 1: in phase stable at d = 0.3, out of phase at d = 0.6
    p = dl.pair_check(leaders(1.0), [0.3, 0.6], 1.0, t_end=6.0)
    assert p.stable_signs == {0.3: (1,), 0.6: (-1,)}
    assert all(p.agree.values()) and all(len(v) == 2 for v in p.nonlinear.values())
    assert p.pair_deviation and max(p.pair_deviation) < 1e-8      # Liouville's modulus for every complex pair
    assert dl.pair_check(leaders(1.0), [0.3], 1.0).nonlinear == {(0.3, 1): [], (0.3, -1): []}
    with pytest.raises(ValueError, match="leader must be a Leader"):
        dl.pair_check("L", [0.3], 1.0)


def test_the_first_order_criterion_is_closer_to_the_floquet_boundary():
    c = dl.criterion_check([0.1], 1.0, n_grid=41, n_steps=400)
    assert len(c.rows) == 2 and abs(c.d0 - 0.475) < 0.01
    assert np.all(c.errors_first < c.errors_leading)
    with pytest.raises(ValueError, match="gammas must"):
        dl.criterion_check([2.0], 1.0)
    with pytest.raises(ValueError, match="changes no sign"):
        dl.criterion_check([0.1], 100.0)


def test_maps_compared_with_themselves_do_not_differ(leaders):
    maps = dl.stability_maps_by_law([1.0], [1.5, 2.0], np.linspace(0.2, 0.8, 7), [0.5, 1.0])
    same = {(1.0, 1.5): maps[1.0, 1.5], (1.0, 2.0): maps[1.0, 1.5]}
    diff, neither = dl.map_differences(same, reference=1.5)
    assert diff == {(1.0, 2.0): (0.0, [0.0, 0.0])} and neither[1.0, 1.5] == neither[1.0, 2.0]
    fm = maps[1.0, 1.5][0]
    band = 1.0 - NEUTRAL_BAND               # neither sign below one, counted point by point
    direct = sum(fm.of(1)[i, j] >= band and fm.of(-1)[i, j] >= band for i in range(7) for j in range(2)) / 14
    assert neither[1.0, 1.5] == pytest.approx(direct)
    with pytest.raises(ValueError, match="reference beta = 1.5"):
        dl.map_differences({(1.0, 2.0): maps[1.0, 2.0]})


def test_a_law_compared_with_itself_has_no_spread(leaders):
    L = leaders(1.0)
    fc = dl.formation_comparison({1.5: L}, 1.0, [0.2, 0.5, 0.8], [1.0], np.linspace(0.05, 1.0, 20))
    assert fc.spread == 0.0 and fc.same_branches and fc.shift == 0.0
    d, chi = fc.branches[1.5, "in-phase"]
    assert np.array_equal(d, dl.unit_amplitude_gaps(L, 1.0, "in-phase", np.linspace(0.05, 1.0, 20))) and np.all(chi == 1.0)
    with pytest.raises(ValueError, match="reference beta"):
        dl.formation_comparison({2.0: L}, 1.0, [0.2], [1.0], [0.1, 0.5])
