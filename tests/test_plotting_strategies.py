"""plotting.strategies: the figures and tables of the separation-preserving chapters, drawn from real (small)
result objects; each checked against a route of its own (signs applied by hand, the limit's own fixed point,
intervals read off the amplitudes)."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.analysis import separation
from flapping_formations.plotting import strategies as st


@pytest.fixture(scope="module")
def chains():
    def make(signs, flap=None, n=5):
        return {(g, d): (ff.separation_flapping(L, d, 1.0, n, signs), ff.limit_flapping(L, d, 1.0, signs))
                for g in (0.5, 2.0) for L in [ff.solve_leader(g, flap)] for d in (0.4, 0.8)}
    return make


def _labelled(plot):
    for ax in plot.figure.axes[:-1]:          # the last axes is a colour bar or a twin axis
        assert ax.get_title()
    assert any(ax.get_ylabel() for ax in plot.figure.axes)


def test_chain_profiles_draws_every_flyer_and_the_dashed_curve(chains):
    t = np.linspace(0, 1, 33)
    inph = chains("in-phase")
    p = st.chain_profiles(inph, t, n_ramp=4, dashed="last")
    _labelled(p)
    assert list(p.data)[:7] == ["t", "V1_g0.5_d0.4", "V2_g0.5_d0.4", "V3_g0.5_d0.4", "V4_g0.5_d0.4", "V5_g0.5_d0.4",
                                "V1_g0.5_d0.8"]
    S = inph[(2.0, 0.8)][0]
    assert np.allclose(p.data["V5_g2_d0.8"], S.V_recursive(t)[4], atol=1e-10)   # the recursion, not the sum
    out = chains("out-of-phase")
    p = st.chain_profiles(out, t, n_ramp=3)
    S, lim = out[(0.5, 0.4)]
    signs = (-1.0) ** np.arange(2)[:, None]
    assert np.allclose(np.array([p.data[f"P{m}_g0.5_d0.4"] for m in (1, 2)]), signs * S.V(t)[:2])
    assert np.max(np.abs(lim.residual(t))) < 1e-10 and np.array_equal(p.data["Pinf_g0.5_d0.4"], lim.V(t))


@pytest.mark.parametrize("bad, match", [({}, "non-empty dict"), ({(1.0, 0.4): None, (2.0, 0.8): None}, "every"),
                                        ({1.0: None}, "keyed by")])
def test_grids_must_be_complete(bad, match):
    with pytest.raises(ValueError, match=match):
        st.chain_profiles(bad, [0, 1], n_ramp=2)


def test_chain_profiles_refuses_bad_options(chains):
    with pytest.raises(ValueError, match="dashed must be"):
        st.chain_profiles(chains("in-phase"), [0, 1], n_ramp=2, dashed="first")
    with pytest.raises(ValueError, match=r"n_ramp must be an integer in \[2, 5\]"):
        st.chain_profiles(chains("in-phase"), [0, 1], n_ramp=6)


def test_energy_tables_read_solo_flight_from_the_amplitude(chains):
    t = np.linspace(0, 1, 65)
    for signs, cols in (("in-phase", 8), ("out-of-phase", 6)):
        c = chains(signs)
        tab = st.energy_table(c, t, name="tab-x", caption="X.")
        assert len(tab.rows) == 2 + len(c) and all(r.count("|") == cols + 1 for r in tab.rows)
        for row, (S, lim) in zip(tab.rows[2:], c.values()):
            assert ("cheaper" in row) == (2 * abs(lim.fourier(1)[1]) < 1)


def test_strategy_figure_and_table_agree_with_the_amplitudes():
    L = ff.solve_leader(0.5)
    d = np.linspace(0.05, 1.2, 60)
    comps = {0.5: separation.compare_strategies(L, d, 1.0)}
    p = st.strategy_amplitudes(comps, {0.5: (np.ones_like(d), np.ones_like(d))})
    assert list(p.data) == ["d", "amp_in_g0.5", "amp_out_g0.5", "absJinf_g0.5", "absQinf_g0.5"]
    tab = st.cheaper_table(comps, name="tab-y", caption="Y.")
    sc = comps[0.5]
    cheaper_in = sc.amplitude_in < sc.amplitude_out
    lo, hi = sc.cheaper("in-phase")[0]
    assert np.all(cheaper_in[(d > lo + 0.03) & (d < hi - 0.03)])
    assert f"({lo:.3f}, {hi:.3f})" in tab.rows[2]
    assert st.crossings_text(comps).endswith("($\\gamma=0.5$)")
    assert len(sc.crossings) == st.crossings_text(comps).count(",") + 1
    with pytest.raises(ValueError, match="theory must have its gammas"):
        st.strategy_amplitudes(comps, {})


def test_convergence_panels_and_rates():
    L = ff.solve_leader(1.0)
    conv = {(1.0, d): separation.convergence_in_n(L, d, 1.0, 8, "in-phase", k_max=4) for d in (0.4, 0.9)}
    p = st.convergence_panels(conv)
    assert np.array_equal(p.data["n"], np.arange(1, 9)) and "dist_k4_g1_d0.9" in p.data
    cv = conv[(1.0, 0.9)]
    assert np.allclose(np.sqrt(sum(p.data[f"dist_k{k}_g1_d0.9"] ** 2 for k in range(1, 5))),
                       np.sqrt(cv.error ** 2 - np.abs(cv.coefficients[:, 0] - cv.limit[0]) ** 2))
    tab = st.convergence_table(conv, {1.0: 1.0}, 1.0, name="tab-z", caption="Z.")
    assert "| 1 | 0.9 |" in tab.rows[3] and "0.9000" in tab.rows[3]   # d / (1 + C) / chi with 1 + C = 1


def test_limit_harmonics_and_ratios():
    gammas = np.geomspace(0.01, 1.0, 4)
    coefs = {d: np.array([ff.limit_fourier_sweep(ff.solve_leader(float(g)), [d], 1.0, "in-phase", 5).coefficients[0]
                          for g in gammas]) for d in (0.3, 0.9)}
    theory = {d: (gammas[:2], np.ones(2), np.ones(2)) for d in coefs}
    p = st.limit_harmonics(gammas, coefs, theory)
    assert np.allclose(np.cos(p.data["argV_k3_d0.3"]), np.cos(np.angle(coefs[0.3][:, 3])))
    r = st.harmonic_ratios(gammas, coefs)
    assert r["g_lo"] == 0.0464 and r["g_hi"] == 1.0 and r["ds"] == "0.3, 0.9"
    assert r["slope3"] == pytest.approx(1, abs=0.05) and r["slope5"] == pytest.approx(2, abs=0.1)   # orders R, R^2
    with pytest.raises(ValueError, match="one row per gamma"):
        st.harmonic_ratios(gammas[:3], coefs)


def test_two_frequency_numbers_table_and_modes(chains):
    flap = ff.Flapping.two_frequency()
    c = chains("in-phase", flap)
    rms1 = float(np.sqrt(flap.mean_square))
    nums = st.two_frequency_numbers(c, rms1)
    S, lim = c[(2.0, 0.8)]
    assert nums["rms_g2_d0.8"] == pytest.approx(np.sqrt(np.mean(lim.V(np.arange(4096) / 4096) ** 2)) / rms1, rel=1e-9)
    assert nums["mean"] > 1e-4            # the speed's odd frequencies give the limit a mean
    tab = st.two_frequency_table(c, np.linspace(0, 1, 65), rms1, name="tab-w", caption="W.")
    assert len(tab.rows) == 6
    d = np.linspace(0.1, 1.0, 20)
    sweeps = {g: ff.limit_fourier_sweep(ff.solve_leader(g, flap), d, 1.0, "in-phase", 2) for g in (0.5, 2.0)}
    theory = {g: {k: np.abs(sw.coefficients[:, k]) for k in (1, 2)} for g, sw in sweeps.items()}
    p = st.mode_amplitudes(sweeps, theory)
    assert list(p.data)[:3] == ["d", "absV1_g0.5", "theory1_g0.5"]
    assert st.mode_errors_text(sweeps, theory).data.count(": 0") == 4      # theory equal to the numerics
