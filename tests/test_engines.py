"""The engine registry of the solver contract (solvers/contract.py): formulations by name."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.solvers import contract
from flapping_formations.solvers.contract import ENGINES, engine, register_engine
from flapping_formations.solvers.delay import method_of_steps


def test_simulate_offers_exactly_the_registered_engines():
    assert set(ENGINES) >= {"iterative", "delay", "collocation"}
    assert {n for n, e in ENGINES.items() if "ring" in e.formations} == {"delay"}


def test_a_registered_engine_is_run_by_simulate(monkeypatch):
    calls = []

    def traced(problem):                       # the delay formulation, counting its calls
        calls.append(problem.n_flyers)
        return method_of_steps(problem)
    monkeypatch.setattr(contract, "ENGINES", dict(ENGINES))
    register_engine("traced_delay", traced, formations=("line", "ring"), whole_formation=True, description="test")
    L = ff.solve_leader(1.0)
    S = ff.separation_flapping(L, 0.5, 1.0, 3)
    new = ff.simulate(L, S, 3, 2.0, formulation="traced_delay")
    ref = ff.simulate(L, S, 3, 2.0, formulation="delay")
    assert calls == [3] and new.formulation == "traced_delay"
    t = np.linspace(0.0, 2.0, 41)
    np.testing.assert_array_equal(new.gaps(t), ref.gaps(t))        # the same engine: the same numbers
    assert new.flyer_evaluations == ref.flyer_evaluations


@pytest.mark.parametrize("name, kw, match", [
    ("delay", {}, "already registered"),
    ("not a name", {}, "identifier"),
    ("fine", {"formations": ("line", "circle")}, "subset of"),
    ("fine", {"formations": ()}, "subset of"),
])
def test_bad_registrations_are_refused(monkeypatch, name, kw, match):
    monkeypatch.setattr(contract, "ENGINES", dict(ENGINES))
    with pytest.raises(ValueError, match=match):
        register_engine(name, method_of_steps, **kw)


def test_unknown_names_and_formations_are_refused_with_the_alternatives():
    with pytest.raises(ValueError, match=r"formulation must be one of \('iterative', 'delay', 'collocation'"):
        engine("rk4", ff.LINE)
    with pytest.raises(ValueError, match=r"one of \('delay',\) for a ring"):
        engine("collocation", ff.RING)
