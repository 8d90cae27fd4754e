"""The four verdicts of the refereed errata (issue 16), each decided from computed evidence and run alone.

Reference values come from other routes: the root d* by Brent's method on the printed condition, the
closed form arg J_inf = arg 1/(1 - zeta), Parseval for the two readings of a norm, a 64-point period mean
for the emergent thrust, and the referee's own numerics (quoted in the issue) for the phases and norms.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

import flapping_formations.errata as er
from flapping_formations.errata.equilibria import phase_lag_frames
from flapping_formations.errata.separation import norm_readings


@pytest.fixture(scope="module")
def frames():
    return phase_lag_frames(1.315, 40, 1.0)


def test_phase_lag_in_both_frames(frames):
    d_star = brentq(lambda x: np.cos(2 * np.pi * x) - np.exp(-x) / 2, 1.1, 1.3, xtol=1e-14)
    assert frames["d_star"] == pytest.approx(d_star, abs=1e-9)
    zeta = np.exp(-d_star * (1 + 2j * np.pi))
    assert abs(1 - zeta) == pytest.approx(1.0, abs=1e-12)           # the equilibrium condition is |1 - zeta| = 1
    assert frames["arg_J"] == pytest.approx(np.angle(1 / (1 - zeta)), abs=1e-12)
    lead, step = frames["leader"], frames["neighbour"]
    # relative to the leader (referee, gamma = 1.315): -0.279, -0.325, -0.306, -0.300, ..., -0.3015 at n = 40
    assert lead[:4] == pytest.approx([-0.279, -0.325, -0.306, -0.300], abs=1.5e-3)
    assert lead[-1] == pytest.approx(-0.3015, abs=5e-4)
    assert np.all(np.abs(lead + 0.3) < 0.03)                          # every follower lags, it does not fade
    assert abs(lead[-1] - frames["arg_J"]) < 0.02                    # by about arg J_inf
    # relative to the upstream neighbour: -0.28, -0.046, +0.018, +0.006, then below 1e-3
    assert step[1:4] == pytest.approx([-0.046, 0.018, 0.006], abs=3e-3)
    assert np.all(np.abs(step[5:]) < 1e-3) and np.abs(step[0]) > 0.25
    assert np.allclose(np.cumsum(step), lead, atol=1e-12)             # the two frames are consistent


def test_phase_lag_verdict_is_imprecise_wording():
    c = er.run("equilibrium-phase-lag")
    assert c.verdict == "imprecise wording" and c.report == "corrected"
    assert c.numbers["gone_from"] == 7
    assert "neighbour" in c.why and "leader" in c.why


def test_norm_ranges_over_n_and_readings():
    r = norm_readings()
    rms, amp = r["rms"], r["amp"]
    assert r["solo_rms"] == pytest.approx(1 / np.sqrt(2), abs=1e-9) and r["solo_amp"] == pytest.approx(1, abs=1e-9)
    # the two readings: amplitude ~ sqrt(2) RMS, up to the small higher harmonics (Parseval)
    assert np.allclose(amp, np.sqrt(2) * rms, rtol=0.02)
    # referee: values from 0.46 to 0.84; RMS 0.602 at gamma = 10, n = 2; amplitude 0.658 at gamma = 1, n = 2
    assert min(rms.min(), amp.min()) == pytest.approx(0.46, abs=0.005)
    assert max(rms.max(), amp.max()) == pytest.approx(0.84, abs=0.005)
    assert rms[1, 0] == pytest.approx(0.602, abs=1e-3) and amp[0, 0] == pytest.approx(0.658, abs=1e-3)
    # the conclusion holds under either reading; the comparison with 1 fits only the amplitude reading
    assert np.all(rms < r["solo_rms"]) and np.all(amp < 1)


def test_norm_verdict_is_imprecise_wording():
    c = er.run("norm-0.6")
    assert c.verdict == "imprecise wording"
    assert c.numbers["inside"] and c.numbers["cheaper"]
    assert "amplitude" in c.why and "1" in c.why


def test_main_text_V2_lacks_the_decay_factor():
    c = er.run("V2-main-text")
    assert c.verdict == "typo"
    assert c.numbers == dict(main_agrees=False, appendix_agrees=True, only_decay_factor=True)
    assert "e^{-(t-t_2)/\\chi}" in c.corrected


def test_B2_denotes_a_thrust():
    c = er.run("B2-thrust")
    assert c.verdict == "notation"
    assert c.numbers == dict(is_velocity=False, is_thrust=True, expansion_ok=True)
    # what follows from it is right: the period mean of 2 gamma B^2 is the solo thrust plus the printed interaction
    t = np.arange(64) / 64
    for Delta, chi, gamma in ((0.3, 1.0, 1.0), (1.2266, 0.7, 2.0)):
        B = np.cos(2 * np.pi * t) - np.cos(2 * np.pi * (t - Delta)) * np.exp(-Delta / chi)
        interaction = gamma * (np.exp(-2 * Delta / chi) - 2 * np.cos(2 * np.pi * Delta) * np.exp(-Delta / chi))
        assert np.mean(2 * gamma * B**2) == pytest.approx(gamma + interaction, rel=1e-12)
