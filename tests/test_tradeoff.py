"""The energy-stability trade-off: stable sets, costs, margins and Pareto fronts of chains."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.analysis import floquet
from flapping_formations.beyond import tradeoff as tr

CHI = 1.0
# 0.3465 and 0.47 lie in bands where both signs of some follower are stable (several sequences),
# 0.6 and 0.9 in the out-of-phase range, 0.2 in the in-phase range
GAPS = np.array([0.2, 0.3465, 0.47, 0.6, 0.9])


@pytest.fixture(scope="module")
def tree6(leaders):
    return tr.chain_tradeoffs(leaders(1.0), GAPS, CHI, [2, 6])


def _naive_front(cost, margin):
    """O(n^2): i is on the front iff no j is at most as costly and at least as stable, better in one."""
    keep = []
    for i in range(cost.size):
        dominated = any((cost[j] <= cost[i] and margin[j] >= margin[i] and (cost[j] < cost[i] or margin[j] > margin[i]))
                        or (cost[j] == cost[i] and margin[j] == margin[i] and j < i) for j in range(cost.size))
        if not dominated:
            keep.append(i)
    return sorted(keep)


def test_pair_agrees_with_two_flyer_stability(leaders, tree6):
    """N = 2: the stable set and margins from DOP853 (rtol 1e-10), the costs from the uniformised-time Fourier series."""
    L = leaders(1.0)
    r = tree6[2]
    for d in (0.2, 0.47, 0.9):                      # in phase, both signs, out of phase
        k = int(np.flatnonzero(GAPS == d)[0])
        ref = {s: floquet.two_flyer_stability(L, d, CHI, s, rtol=1e-10) for s in (1, -1)}
        rows = r.at(d)
        assert sorted(int(r.signs[i, 1]) for i in rows) == sorted(s for s in (1, -1) if ref[s].stable)
        assert r.n_stable[k] == len(rows)
        for i in rows:
            s = int(r.signs[i, 1])
            assert abs(r.margin[i] - (1 - ref[s].max_abs)) < 1e-7
            c = ff.limit_fourier_sweep(L, [d], CHI, "in-phase" if s == 1 else "out-of-phase", k_max=40, n=2).coefficients[0]
            c1 = ff.limit_fourier_sweep(L, [d], CHI, "in-phase", k_max=40, n=1).coefficients[0]
            parseval = lambda c: abs(c[0]) ** 2 + 2 * np.sum(np.abs(c[1:]) ** 2)   # noqa: E731
            assert abs(r.cost[i] - parseval(c) / parseval(c1)) < 1e-10
    # every stable pair either has a complex pair of multipliers at the Liouville cap or a smaller margin
    assert np.all(r.margin <= tr.margin_cap(L) + 1e-7)
    assert np.any(np.abs(r.margin - tr.margin_cap(L)) < 1e-7)


def test_tree_equals_enumeration(leaders, tree6):
    """Pruned prefix tree (shared blocks, one pass for N = 2 and 6) against all 2^5 sequences, blocks and costs."""
    L = leaders(1.0)
    brute = tr.chain_tradeoff(L, GAPS, CHI, 6, method="enumerate")
    tree = tree6[6]
    assert brute.n_blocks == GAPS.size * 5 * 2**5
    assert tree.n_blocks < brute.n_blocks / 4
    assert np.array_equal(tree.n_stable, brute.n_stable) and np.any(brute.n_stable > 1)
    assert np.array_equal(tree.signs, brute.signs) and np.array_equal(tree.d, brute.d)
    np.testing.assert_allclose(tree.block_max_abs, brute.block_max_abs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tree.block_cost, brute.block_cost, rtol=1e-13)
    assert np.array_equal(tree.front, brute.front)
    assert tree.rk4_error < 1e-6
    # a separate pass for N = 2 gives what the N = 6 pass produced on the way
    two = tr.chain_tradeoff(L, GAPS, CHI, 2)
    assert np.array_equal(two.signs, tree6[2].signs) and np.allclose(two.margin, tree6[2].margin, rtol=0, atol=1e-14)


def test_candidates_against_chain_stability_and_rms(leaders, tree6):
    """Each stable 6-flyer candidate's blocks from chain_stability (explicit sum of the full sequence, RK4 step
    doubling) and its costs from separation_flapping(...).rms()."""
    L = leaders(1.0)
    r = tree6[6]
    for i in range(0, r.cost.size, max(1, r.cost.size // 4)):
        ref = floquet.chain_stability(L, r.d[i], CHI, 6, r.signs[i], tol=1e-9)
        np.testing.assert_allclose(r.block_max_abs[i], ref.max_abs, rtol=0, atol=1e-6)
        assert abs(r.margin[i] - ref.margin) < 1e-6
        rms = ff.separation_flapping(L, r.d[i], CHI, 6, r.signs[i]).rms(n_samples=4096)
        np.testing.assert_allclose(r.block_cost[i], rms[1:] ** 2 / rms[0] ** 2, rtol=1e-10)
        assert abs(r.cost[i] - np.mean(rms[1:] ** 2) / rms[0] ** 2) < 1e-10


def test_front_is_non_dominated(rng, tree6):
    """pareto_front against the naive O(n^2) filter, on random points with ties and on a computed trade-off."""
    for _ in range(20):
        c = rng.integers(0, 6, 40).astype(float)
        m = rng.integers(0, 6, 40).astype(float)
        assert sorted(tr.pareto_front(c, m).tolist()) == _naive_front(c, m)
    r = tree6[6]
    mr = tr._rounded(r.margin)
    assert sorted(r.front.tolist()) == _naive_front(r.cost, mr)
    f = r.front
    assert np.all(np.diff(r.cost[f]) > 0) and np.all(np.diff(mr[f]) > 0)
    assert r.min_cost(0.0) == r.cost[r.cheapest()] and r.premium([0.0])[0] == 0.0
    assert r.best_margin(np.max(r.cost)) == pytest.approx(np.max(mr), abs=1e-6)


def test_cache_round_trip(leaders, tmp_path, monkeypatch):
    """With the disk cache on, a second call returns the stored result, equal to the computed one."""
    monkeypatch.setenv("FLAPPING_FORMATIONS_CACHE", str(tmp_path))
    L = leaders(1.0)
    a = tr.chain_tradeoffs(L, GAPS[:2], CHI, [3])
    b = tr.chain_tradeoffs(L, GAPS[:2], CHI, [3])
    assert any(tmp_path.rglob("objects/*"))
    for name in ("d_values", "d", "signs", "cost", "margin", "block_max_abs", "block_cost", "n_stable", "front"):
        assert np.array_equal(getattr(a[3], name), getattr(b[3], name))
    assert repr(a[3]) == repr(b[3]) and a[3].rk4_error == b[3].rk4_error


def test_refinement_merges_like_one_pass(leaders):
    """Refined gaps computed separately and merged give what one pass over the final grid gives."""
    L = leaders(1.0)
    ref = tr.chain_tradeoffs(L, [0.3, 0.4, 0.5], CHI, [2, 4], refine=2, n_fine=2)
    assert ref[4].d_values.size > 3 and set([0.3, 0.4, 0.5]) <= set(ref[4].d_values.tolist())
    one = tr.chain_tradeoffs(L, ref[4].d_values, CHI, [2, 4])
    for n in (2, 4):
        for name in ("d_values", "d", "signs", "n_stable", "front"):
            assert np.array_equal(getattr(ref[n], name), getattr(one[n], name)), name
        np.testing.assert_allclose(ref[n].block_max_abs, one[n].block_max_abs, rtol=0, atol=1e-13)
        np.testing.assert_allclose(ref[n].cost, one[n].cost, rtol=1e-14)
    assert ref[4].cost[ref[4].cheapest()] <= tr.chain_tradeoff(L, [0.3, 0.4, 0.5], CHI, 4).cost.min()


def test_bad_input(leaders, tree6):
    L = leaders(1.0)
    for bad in ([], [0.3, -0.1], [0.3, np.nan], [0.3, 0.3], [[0.3]]):
        with pytest.raises(ValueError, match="d_values"):
            tr.chain_tradeoffs(L, bad, CHI, 3)
    with pytest.raises(ValueError, match="chi"):
        tr.chain_tradeoffs(L, GAPS, 0.0, 3)
    for bad in (1, 65, "3", [], [2, 1], 2.0, True):
        with pytest.raises(ValueError, match="n_flyers"):
            tr.chain_tradeoffs(L, GAPS, CHI, bad)
    with pytest.raises(ValueError, match=r"n_flyers must lie in \[2, 14\]"):
        tr.chain_tradeoffs(L, GAPS, CHI, 15, method="enumerate")
    with pytest.raises(ValueError, match="method"):
        tr.chain_tradeoffs(L, GAPS, CHI, 3, method="greedy")
    with pytest.raises(ValueError, match="max_prefixes"):
        tr.chain_tradeoffs(L, GAPS, CHI, 3, max_prefixes=0)
    with pytest.raises(ValueError, match="n_steps"):
        tr.chain_tradeoffs(L, GAPS, CHI, 3, n_steps=4)
    with pytest.raises(ValueError, match="leader"):
        tr.chain_tradeoffs(1.0, GAPS, CHI, 3)
    with pytest.raises(RuntimeError, match="max_prefixes"):
        tr.chain_tradeoffs(L, GAPS, CHI, 3, max_prefixes=2)
    r = tree6[6]
    with pytest.raises(ValueError, match="margin must lie in"):
        r.min_cost(0.99)
    with pytest.raises(ValueError, match="margin must lie in"):
        r.premium([-0.1])
    with pytest.raises(ValueError, match="cost must lie in"):
        r.best_margin(0.0)
    with pytest.raises(ValueError, match="not on the gap grid"):
        r.at(0.31)
    with pytest.raises(ValueError, match="equal length"):
        tr.pareto_front([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="finite"):
        tr.pareto_front([1.0, np.nan], [1.0, 2.0])
    with pytest.raises(ValueError, match="refine"):
        tr.chain_tradeoffs(L, GAPS, CHI, 3, refine=-1)
    with pytest.raises(ValueError, match="n_fine"):
        tr.chain_tradeoffs(L, GAPS, CHI, 3, refine=1, n_fine=0)
    with pytest.raises(ValueError, match="leader"):
        tr.margin_cap("leader")
    assert "stable candidates" in repr(r) and "front of" in repr(r)


def test_plots_fit_the_column_and_keep_every_candidate(tree6):
    from flapping_formations.plotting import plots
    for p in (plots.tradeoff_fronts(tree6, cap=0.5), plots.tradeoff_along_gap(tree6), plots.margin_price(tree6)):
        assert p.figure.get_size_inches()[0] <= plots.PAGE_WIDTH_IN
    p = plots.tradeoff_fronts(tree6)
    assert all(np.array_equal(p.data[f"cost_N{n}"], tree6[n].cost) for n in tree6)
    assert np.array_equal(p.data["front_margin_N6"], tree6[6].margin[tree6[6].front])
    for f in (plots.tradeoff_fronts, plots.tradeoff_along_gap, plots.margin_price):
        with pytest.raises(ValueError, match="results must hold"):
            f({})
    with pytest.raises(ValueError, match="n_margins"):
        plots.margin_price(tree6, n_margins=1)


def test_chain_tradeoffs_is_a_read_only_mapping_by_chain_length(tree6, leaders):
    """One pass over N = 2 and 6 equals separate single-length calls (chain_tradeoff)."""
    import dataclasses
    assert isinstance(tree6, tr.ChainTradeoffs) and tree6.n_flyers == (2, 6)
    assert list(tree6) == [2, 6] and len(tree6) == 2 and max(tree6) == 6 and 6 in tree6 and 3 not in tree6
    assert [n for n, _ in tree6.items()] == [2, 6] and tree6.tradeoffs[1] is tree6[6]
    one = tr.chain_tradeoff(leaders(1.0), GAPS, CHI, 6)
    assert np.array_equal(one.signs, tree6[6].signs) and np.array_equal(one.cost, tree6[6].cost)
    assert repr(tree6) == "ChainTradeoffs(gamma=1, chi=1, n_flyers=[2, 6], 5 gaps)"
    with pytest.raises(KeyError, match=r"n_flyers = 3 was not computed \(chain lengths \[2, 6\]\)"):
        tree6[3]
    with pytest.raises(dataclasses.FrozenInstanceError):
        tree6.n_flyers = (2,)


def test_forged_cache_entry_is_computed_again(leaders, tmp_path, monkeypatch):
    """An entry whose checksum a forger recomputed, holding wrong shapes, non-finite values or other
    chain lengths, is never used: one warning, computed again."""
    import hashlib
    import io

    from flapping_formations.numerics.cache import CacheWarning
    monkeypatch.setenv("FLAPPING_FORMATIONS_CACHE", str(tmp_path))
    L = leaders(1.0)
    a = tr.chain_tradeoffs(L, GAPS[:2], CHI, [3])
    good = {k: v for k, v in np.load(io.BytesIO(tr._encode({3: a[3]}))).items()}

    def forged(change):
        arrays = dict(good)
        change(arrays)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        return buf.getvalue()

    attacks = [lambda z: z.update({"3:cost": np.full(z["3:cost"].shape, np.nan)}),
               lambda z: z.update({"3:signs": z["3:signs"][:, :2]}),
               lambda z: z.update({"4:" + k[2:]: v for k, v in list(z.items())}),
               lambda z: z.update({"3:scalars": np.array('{"gamma": "x"}')})]
    for change in attacks:
        (ref,) = (tmp_path / "refs" / "chain_tradeoffs").iterdir()
        obj = tmp_path / "objects" / ref.read_text()
        data = obj.read_bytes().split(b"\n", 1)[0] + b"\n" + forged(change)
        digest = hashlib.sha256(data).hexdigest()
        (tmp_path / "objects" / digest).write_bytes(data)
        ref.write_text(digest)
        with pytest.warns(CacheWarning, match="cannot be used"):
            b = tr.chain_tradeoffs(L, GAPS[:2], CHI, [3])
        assert np.array_equal(a[3].cost, b[3].cost) and repr(a[3]) == repr(b[3])


# -- issue 27: the margin in the gap -----------------------------------------------------------
def test_sequence_max_abs_against_chain_stability(leaders):
    """The tree's blocks for one sequence at any gap, against the adaptive chain analysis."""
    L = leaders(1.0)
    for d, signs in ((0.3, "+++++"), (0.47, "+-++-"), (0.9, "+-+-+")):
        ref = floquet.chain_stability(L, d, CHI, len(signs), [1 if c == "+" else -1 for c in signs], tol=1e-8)
        got = tr.sequence_max_abs(L, d, CHI, [1 if c == "+" else -1 for c in signs])
        assert abs(got - (1 - ref.margin)) < 1e-6


def test_gap_margin_ends_are_stability_boundaries(leaders):
    """Each root-found end of a front interval is where the pair's DOP853 multiplier crosses 1."""
    L = leaders(1.0)
    r = tr.chain_tradeoff(L, np.linspace(0.2, 1.0, 17), CHI, 2)
    gm = tr.gap_margins(L, r, xtol=1e-9)
    assert np.all(gm.exact[gm.front]) and np.all(gm.margin[gm.front] <= gm.upper[gm.front] + 1e-12)
    # a front member and its margin: d - delta or d + delta is a boundary of its sign
    i = int(gm.front[0])
    sigma = int(r.signs[i, 1])
    ends = [r.d[i] - gm.margin[i], r.d[i] + gm.margin[i]]
    mu = [floquet.two_flyer_stability(L, e, CHI, sigma, rtol=1e-11).max_abs for e in ends]
    assert min(abs(m - 1) for m in mu) < 1e-6
    # every candidate off the front is dominated, with its exact margin or else with its upper bound
    off = np.setdiff1d(np.arange(r.cost.size), gm.front)
    fc, fm = r.cost[gm.front], gm.margin[gm.front]
    best = np.where(gm.exact, gm.margin, gm.upper)
    for j in off:
        assert np.any((fc <= r.cost[j]) & (fm >= best[j]))
    with pytest.raises(ValueError, match="result must be a ChainTradeoff"):
        tr.gap_margins(L, "r")


def test_gap_margin_plot_fits_the_column_and_keeps_the_front(leaders, tree6):
    from flapping_formations.plotting import plots
    gm = {n: tr.gap_margins(leaders(1.0), tree6[n]) for n in tree6}
    p = plots.gap_margin_fronts(tree6, gm)
    assert p.figure.get_size_inches()[0] <= plots.PAGE_WIDTH_IN
    for n in tree6:
        assert np.array_equal(p.data[f"front_gap_margin_N{n}"], gm[n].margin[gm[n].front])
        assert np.all(np.isfinite(p.data[f"front_gap_margin_N{n}"]))
    with pytest.raises(ValueError, match="share at least one chain length"):
        plots.gap_margin_fronts(tree6, {})


def test_tradeoff_tables_have_one_row_per_chain_length(leaders, tree6):
    """The chapter's tables: a numbered MyST table each, one row per N, cells the results' own numbers."""
    from flapping_formations.plotting import tradeoff as tt
    gm = {n: tr.gap_margins(leaders(1.0), tree6[n]) for n in tree6}
    tables = [tt.search_table(tree6, name="tab-a", caption="A."), tt.cheapest_table(tree6, name="tab-b", caption="B."),
              tt.price_table(tree6, [0.1, 0.99], name="tab-c", caption="C."),
              tt.gap_margin_table(tree6, gm, [0.01, 5.0], name="tab-d", caption="D."),
              tt.sign_choice_table(tree6, name="tab-e", caption="E.")]
    for t in tables:
        assert len(t.rows) == 2 + len(tree6)
        assert t.markdown().startswith("::::{table}")
    r = tree6[6]
    assert f"{r.cost[r.cheapest()]:.4f}" in tables[1].rows[-1]
    assert "unreachable" in tables[2].rows[-1] and "unreachable" in tables[3].rows[-1]   # margin 0.99, delta 5
    with pytest.raises(ValueError, match="name must be"):
        tt.search_table(tree6, name="Bad name", caption="A.")


def test_tree_check_reports_the_comparison_it_makes(leaders, tree6):
    """tree_check's verdict and differences are those of comparing the two methods directly (as above); a check whose
    stable sets differ (a tree result of other gaps substituted) reports inf, never a small number."""
    L = leaders(1.0)
    chk = tr.tree_check(L, GAPS, CHI, 4)
    direct = tr.chain_tradeoff(L, GAPS, CHI, 4, method="enumerate")
    assert chk.same_set and np.array_equal(chk.enumerated.signs, direct.signs)
    assert chk.max_abs_difference == float(np.max(np.abs(chk.tree.block_max_abs - direct.block_max_abs)))
    assert chk.max_abs_difference < 1e-12 and chk.cost_difference < 1e-12
    assert chk.tree.n_blocks < chk.enumerated.n_blocks == GAPS.size * 3 * 2**3
    with pytest.raises(ValueError, match="n_flyers"):
        tr.tree_check(L, GAPS, CHI, 1.5)


def test_ceiling_premium_and_right_edge_against_the_grid(leaders, tree6):
    """ceiling_premium is the front's relative cost spread; at_right_edge reads the next grid gap: the cheapest pair
    (in phase at 0.47, where 0.6 is out of phase only) is at an edge, a candidate at the grid's last gap is not."""
    r = tree6[2]
    lo, hi = r.cheapest(), int(r.front[-1])
    assert r.ceiling_premium() == pytest.approx((r.cost[hi] - r.cost[lo]) / r.cost[lo], rel=1e-14)
    assert r.ceiling_premium() >= 0
    assert r.d[lo] == 0.47 and r.at_right_edge(lo)
    last = int(np.flatnonzero(r.d == GAPS[-1])[0])
    assert not r.at_right_edge(last)
    inside = int(np.flatnonzero((r.d == 0.2) & (r.signs[:, 1] == 1))[0])    # in phase at 0.2 and at 0.3465 too
    assert not r.at_right_edge(inside)
    for bad in (-1, r.cost.size, 0.5, True):
        with pytest.raises(ValueError, match="index"):
            r.at_right_edge(bad)
