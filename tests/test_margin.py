"""The neutral band: a follower decoupled from the flyer ahead is neither stable nor unstable.

Far behind its leader (a wake decayed to e^-37) the follower's perturbation block has the exact
multiplier 1, because shifting the follower along the line is an exact solution of the decoupled
linear problem, and its separation-preserving flapping is the leader's (amplitude 1).  Computed
values land within rounding of 1 on either side; the package must not classify them by that rounding.
"""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.analysis import floquet, strategies


def test_below_one_and_verdict_at_the_band():
    band = floquet.NEUTRAL_BAND
    assert floquet.below_one(0.999) is True and floquet.below_one(1 - band / 2) is False
    assert floquet.below_one(np.array([0.5, 1 - 1e-15, 1 + 1e-15])).tolist() == [True, False, False]
    assert [floquet.verdict(x) for x in (0.5, 1 - 1e-15, 1.0, 1 + 1e-15, 1.01)] == \
        ["stable", "neutral", "neutral", "neutral", "unstable"]


@pytest.mark.parametrize("sigma", [1, -1])
def test_a_decoupled_follower_is_neutral(leaders, sigma):
    L = leaders(1.0)
    r = floquet.two_flyer_stability(L, 1.85, 0.05, sigma)         # wake factor exp(-37)
    assert abs(r.max_abs - 1.0) < 1e-13                              # the exact multiplier 1, to rounding
    assert r.verdict == "neutral" and not r.stable


def test_the_goldilocks_map_leaves_decoupled_cells_out_whatever_the_rounding(leaders):
    L = leaders(1.0)
    d, chi = np.array([0.3, 1.85]), np.array([0.05])
    fm = floquet.floquet_map(L, d, chi)
    assert np.all(np.abs(fm.of(1)[1] - 1.0) < 1e-12)                 # decoupled at d = 1.85
    gm = strategies.goldilocks_map(L, d, chi, floquet=fm)
    for signs in ("in-phase", "out-of-phase"):
        assert not gm.mask[signs][1, 0]
    # nudging the computed moduli by rounding-sized amounts changes nothing
    for eps in (-1e-15, 1e-15):
        fm2 = floquet.FloquetMap(sigma=fm.sigma, d=fm.d, chi=fm.chi, max_abs=fm.max_abs + eps, n_steps=fm.n_steps)
        gm2 = strategies.goldilocks_map(L, d, chi, floquet=fm2)
        for signs in gm.mask:
            assert np.array_equal(gm2.mask[signs], gm.mask[signs])
