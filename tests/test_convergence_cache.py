"""formulation_convergence through the package's disk cache: stored once, read back without integrating,
the kept gaps equal to a direct simulate run, a different problem not served from another's entry."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.solvers import simulation

FORMS = ("iterative", "collocation")


def _study(L, S, **kw):
    return simulation.formulation_convergence(L, S, 3, 1.0, gaps=0.3, rtols=[1e-5, 1e-8], target_gap=0.3,
                                              formulations=FORMS, **kw)


def test_a_cached_study_is_read_back_without_integrating(tmp_path, monkeypatch, leaders):
    L = leaders(1.0)
    S = ff.separation_flapping(L, 0.3, 1.0, 3)
    t = np.linspace(0.0, 1.0, 41)
    monkeypatch.setenv("FLAPPING_FORMATIONS_CACHE", str(tmp_path))
    first = _study(L, S, keep_gaps_at=t, cache=True)
    assert set(first.gaps) == {(f, r) for f in FORMS for r in (1e-5, 1e-8)}
    for (f, r), g in first.gaps.items():     # the kept gaps are those of the run the study measured
        direct = ff.simulate(L, S, 3, 1.0, gaps=0.3, rtol=r, atol=r / 100, formulation=f)
        assert np.array_equal(g, direct.gaps(t))

    def no_run(*a, **k):
        raise AssertionError("the cached study integrated again")
    monkeypatch.setattr(simulation, "simulate", no_run)
    again = _study(L, S, keep_gaps_at=t, cache=True)
    assert np.array_equal(again.rtols, first.rtols) and again.reference == first.reference
    for name in ("error", "flyer_evaluations", "nfev", "wall_time"):
        assert list(getattr(again, name)) == list(FORMS)
        for f in FORMS:
            assert np.array_equal(getattr(again, name)[f], getattr(first, name)[f])
    assert list(again.gaps) == list(first.gaps)
    assert all(np.array_equal(again.gaps[k], first.gaps[k]) for k in first.gaps)
    with pytest.raises(AssertionError, match="integrated again"):   # another gap grid is another entry
        _study(L, S, keep_gaps_at=t[:-1], cache=True)


def test_without_the_cache_folder_the_study_is_computed(monkeypatch, leaders):
    L = leaders(1.0)
    S = ff.separation_flapping(L, 0.3, 1.0, 3)
    monkeypatch.delenv("FLAPPING_FORMATIONS_CACHE", raising=False)
    cached, plain = _study(L, S, cache=True), _study(L, S)
    for f in FORMS:
        assert np.array_equal(cached.error[f], plain.error[f])
    assert cached.gaps == {} and cached.runs == {}


def test_cache_arguments_are_checked(leaders):
    L = leaders(1.0)
    S = ff.separation_flapping(L, 0.3, 1.0, 3)
    with pytest.raises(ValueError, match="keep_runs and cache exclude each other"):
        _study(L, S, keep_runs=True, cache=True)
    with pytest.raises(TypeError, match="cache must be True or False"):
        _study(L, S, cache="yes")
    with pytest.raises(ValueError, match=r"keep_gaps_at must be finite and in \[0, 1\]"):
        _study(L, S, keep_gaps_at=[0.5, 2.0])
