"""The fast paths behind the sweeps: X_1^{-1} from an interpolated first guess, the column-wise
Clenshaw sum, the memo of earlier times (model.laws.leader_at), the shared cosine leader and
the column-wise CSV writer.  Each is checked against an independent route."""

import csv
import io

import numpy as np
import pytest
from numpy.polynomial import chebyshev as C
from scipy.optimize import brentq

import flapping_formations as ff
from flapping_formations.plotting import figures
from flapping_formations.analysis import separation
from flapping_formations.numerics.chebyshev import clenshaw
from flapping_formations.model import laws
from flapping_formations.model.laws import leader_at


@pytest.mark.parametrize("gamma", [0.01, 1.0, 1000.0, 1e4])
def test_x_inverse_matches_a_bracketing_root_finder(gamma):
    L = ff.solve_leader(gamma)
    rep = L._rep
    rng = np.random.default_rng(3)
    # random positions, every panel edge (where the guess is an end of the interpolant), 0 and one period
    x = np.concatenate([rng.uniform(-2.0, 3.0, 400) * L.mean_speed, rep.cum, [0.0, L.mean_speed]])
    t = L.X_inv(x)
    assert np.max(np.abs(L.X(t) - x)) <= 4e-16 * max(1.0, np.max(np.abs(x)))
    for xi, ti in zip(x[:12], t[:12]):                          # brentq on X itself: another route
        n = np.floor(xi / L.mean_speed)
        ref = n + brentq(lambda s: float(L.X(np.array([s]))[0]) - (xi - n * L.mean_speed), 0.0, 1.0,
                         xtol=1e-16, rtol=4 * np.finfo(float).eps)
        assert abs(ti - ref) < 1e-13 / min(1.0, float(np.min(L.U(np.linspace(0, 1, 4097)))))


def test_clenshaw_equals_chebval_on_each_panel():
    rep = ff.solve_leader(100.0)._rep
    rng = np.random.default_rng(5)
    idx = rng.integers(0, len(rep.h), 3000)
    x = rng.uniform(-1, 1, 3000)
    ref = np.array([C.chebval(xi, rep.icoef[i]) for i, xi in zip(idx, x)])
    assert np.max(np.abs(clenshaw(rep.icoef, idx, x) - ref)) < 1e-14 * np.max(np.abs(ref))
    got = clenshaw(rep.coef, idx.reshape(50, 60), x.reshape(50, 60))          # any shape
    assert got.shape == (50, 60)


def test_leader_at_equals_iterated_earlier_time_and_is_memoised_safely():
    L = ff.solve_leader(10.0)
    d = 0.37
    t = np.linspace(-0.3, 1.7, 257)
    T, V, dV, U = leader_at(L, t, d, 3, derivative=True)
    ref = [t]
    for _ in range(5):
        ref.append(L.earlier_time(ref[-1], d))                  # t_{j+1} = t_2(t_j): the recursion, not X_1(t) - j d
    assert np.max(np.abs(T - np.array(ref[:3]))) < 1e-13
    assert np.allclose(V, L.flapping(T), rtol=0, atol=1e-15)
    assert np.allclose(dV, L.flapping.derivative(T), rtol=0, atol=1e-13)
    assert np.allclose(U, L.U(T), rtol=0, atol=1e-15)
    # more rows later: the first rows are unchanged, the new ones right
    T6 = leader_at(L, t, d, 6, derivative=False)[0]
    assert np.array_equal(T6[:3], T) and np.max(np.abs(T6 - np.array(ref))) < 1e-13
    assert leader_at(L, t, d, 6, derivative=False)[2] is None
    # read-only, and changing the caller's array afterwards changes neither the memo nor a new answer
    with pytest.raises(ValueError):
        T6[0, 0] = 1.0
    t2 = t.copy()
    T_a = leader_at(L, t2, d, 2)[0]
    t2 += 0.25
    T_b = leader_at(L, t2, d, 2)[0]
    assert np.array_equal(T_a[0], t) and np.array_equal(T_b[0], t + 0.25)
    assert np.max(np.abs(T_b[1] - L.earlier_time(t + 0.25, d))) < 1e-13
    # another gap or leader is another entry
    assert np.max(np.abs(leader_at(L, t, 0.5, 2)[0][1] - L.earlier_time(t, 0.5))) < 1e-13
    L1 = ff.solve_leader(1.0)
    assert np.max(np.abs(leader_at(L1, t, d, 2)[0][1] - L1.earlier_time(t, d))) < 1e-13


def test_leader_at_memo_stays_within_its_budget(monkeypatch):
    monkeypatch.setattr(laws, "_TIMES_BUDGET", 4 * 2**20)
    L = ff.solve_leader(1.0)
    t = np.linspace(0, 1, 2001)
    for d in np.linspace(0.1, 2.0, 40):          # 40 entries of ~0.5 MB
        leader_at(L, t, float(d), 8)
    held = sum(a.nbytes for e in laws._times_cache.values() for a in e.values())
    assert held == laws._times_bytes <= 4 * 2**20


def test_block_sweep_independent_of_the_memo():
    """Blocks computed after other signs, chain lengths and chi at the same gaps equal a fresh computation."""
    from flapping_formations.analysis import floquet
    L = ff.solve_leader(1.0)
    d = np.linspace(0.1, 1.2, 7)
    for n in (2, 4):
        for s in ("in-phase", "out-of-phase"):
            floquet.block_sweep(L, d, 0.7, n, s)
    warm = floquet.block_sweep(L, d, 1.0, 5, "out-of-phase").max_abs
    laws._times_cache.clear()
    laws._times_bytes = 0
    cold = floquet.block_sweep(L, d, 1.0, 5, "out-of-phase").max_abs
    assert np.max(np.abs(warm - cold)) < 1e-13
    # and block 2 is the pair's DOP853 monodromy (another integrator)
    pair = floquet.block_sweep(L, d, 1.0, 2, "in-phase").max_abs
    ref = [floquet.two_flyer_stability(L, float(di), 1.0, 1).max_abs for di in d]
    assert np.max(np.abs(pair - ref) / np.array(ref)) < 2e-7


def test_cosine_leader_is_solved_once_per_model_and_rtol():
    a = ff.solve_leader(3.0)
    assert ff.solve_leader(3.0) is a and ff.solve_leader(ff.Model(gamma=3.0)) is a
    assert ff.solve_leader(3.0, rtol=1e-11) is not a
    assert ff.solve_leader(3.0, beta=2.0) is not a
    b = ff.solve_leader(3.0, ff.Flapping.cosine())          # an explicit flapping is solved afresh
    assert b is not a and abs(b.mean_speed - a.mean_speed) < 1e-13


def test_csv_columns_as_the_row_by_row_writer(tmp_path, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    monkeypatch.setenv("FLAPPING_FORMATIONS_OUTPUT", str(tmp_path))
    rng = np.random.default_rng(0)
    data = {"a": rng.normal(size=50), "b": rng.normal(size=50) > 0, "c": np.arange(7),
            "d": np.array([1e-300, np.nan, np.inf, -0.0, 5.0]), "e": rng.normal(size=3) + 1j}
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    figures.save_figure(fig, "csvcheck", functions=["x"], params={}, data=data, formats=("png",))
    plt.close(fig)
    lines = (tmp_path / "csvcheck.csv").read_text().split("\n", 1)[1]
    rows = list(csv.reader(io.StringIO(lines)))
    assert rows[0] == list(data)
    for i, row in enumerate(rows[1:]):
        assert row == [repr(float(np.real(v[i]))) if i < len(v) else "" for v in data.values()]
    assert len(rows) == 51
