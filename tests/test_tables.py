"""Numbered tables (plotting.tables): a MyST table directive with a name and a caption."""

import pytest

from flapping_formations.plotting.tables import table

ROWS = ["| a | b |", "|---|---|", "| 1 | 2 |"]


def test_table_is_a_named_directive_with_its_rows():
    t = table(ROWS, name="tab-x", caption="Two  numbers\n in a row.")
    md = t._repr_markdown_()
    assert md.startswith("::::{table} Two numbers in a row.\n:name: tab-x\n")
    assert all(r in md for r in ROWS) and md.rstrip().endswith("::::")
    assert table("\n".join(ROWS), name="tab-x", caption="c").rows == ROWS


@pytest.mark.parametrize("kw, match", [
    (dict(rows=["| a |"]), "rows must be the lines of a Markdown table"),
    (dict(rows=["a", "b"]), "rows must be the lines of a Markdown table"),
    (dict(name="Tab_X"), "name must be lower case"),
    (dict(name=""), "name must be lower case"),
    (dict(caption="  "), "caption must be a non-empty sentence"),
])
def test_bad_tables_are_refused(kw, match):
    args = dict(rows=ROWS, name="tab-x", caption="c") | kw
    with pytest.raises(ValueError, match=match):
        table(args.pop("rows"), **args)


def test_chapter_tables_of_robustness_and_fleets_are_numbered_with_a_row_each():
    """plotting.robustness and plotting.fleets: numbered tables from (fake) result objects, one row per item."""
    from types import SimpleNamespace as NS

    import numpy as np

    from flapping_formations.plotting import fleets as pfl, robustness as prb
    oc = NS(no_delay=[(0.3, 1, 1e-12)], convergence=(0.3, 1, 0.1), conv_steps=(50, 100), order=4.01,
            runs=[(0.3, 1, 0.25, 0.0, -0.1, -0.1001)])
    t = prb.check_table(oc, name="tab-a", caption="A.")
    assert len(t.rows) == 5 and "4.01" in t.rows[3] and "-0.1000 vs -0.1001" in t.rows[4]
    t = prb.lag_table([(0.3, 1)], {0.0: [0.8], 0.4: [1.2]}, {(0.3, 1): 0.35}, name="tab-b", caption="B.")
    assert "(unstable)" in t.rows[3] and "0.3500" in t.rows[4]
    o = NS(eta=np.array([0.1, 0.4]), kind="passive", n_flyers=2, d=0.167, p_loss=np.array([0.0, 0.75]),
           ci_loss=np.array([[0.0, 0.5], [0.3, 0.95]]), collisions=np.array([0, 3]), breakups=np.array([0, 0]),
           n_members=4)
    t = prb.noise_table([o], name="tab-c", caption="C.")
    assert len(t.rows) == 3 and "0.75 [0.30, 0.95]" in t.rows[2]
    assert prb.losses_text([o]) == "passive ($N=2$, $d=0.167$): 3 collisions and 0 break-ups among 4 members"
    E = NS(sigma=np.array([0.0, 0.4]), cohesive=np.array([[True] * 4, [True, False, False, True]]),
           collision=np.array([[False] * 4, [False, True, False, False]]), n_members=4, low=np.array([0.5, 0.1]),
           high=np.array([1.0, 0.9]), growth=np.array([np.nan, 1.5]), growth_low=np.array([np.nan, 1.2]),
           growth_high=np.array([np.nan, 1.8]))
    t = pfl.cohesion_table([E], ["$\\ln\\gamma_n$"], name="tab-d", caption="D.")
    assert len(t.rows) == 4 and "n/a" in t.rows[2] and "1 / 1" in t.rows[3]
    F = NS(n_flyers=2, gammas=[1.0, 1.3], rms=lambda: np.array([0.7, 1.5]), mean_thrust=lambda: np.array([1.0, 1.0]))
    G = NS(n_flyers=2, rms=lambda: np.array([0.7, 0.6]))
    assert len(pfl.flyer_table(F, G, name="tab-e", caption="E.").rows) == 4
    with pytest.raises(ValueError, match="same n_flyers"):
        pfl.flyer_table(F, NS(n_flyers=3), name="tab-e", caption="E.")
