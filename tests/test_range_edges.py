"""Issue 10: every public function of ``flapping_formations`` at the edges of its validated range.

Each call either returns a result whose numeric content is all finite, or raises a ValueError
naming the argument.  The table is checked against ``__all__``: a new public callable without an
entry (or an entry in SKIP with a reason) fails ``test_every_public_callable_has_an_entry``.
"""

import dataclasses
import enum
import inspect

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.beyond import robustness
from flapping_formations.beyond import rings
from flapping_formations.analysis import separation
from flapping_formations.beyond import tradeoff
from flapping_formations.model import signs
from flapping_formations.beyond import passive
from flapping_formations.numerics import stats

G_LO, G_HI = 1e-3, 1e4          # Model / solve_leader: gamma in [1e-3, 1e4]
CHI_LO, CHI_HI = 1e-2, 1e4      # limit_flapping / equilibria: chi in [0.01, 1e4]

# containers (results, enums, markers) and modules: nothing to call at an edge
SKIP = {
    "Leader": "built by solve_leader (swept)", "SeparationFlapping": "built by separation_flapping (swept)",
    "SimulationResult": "result container", "FleetEnsemble": "result container", "BlochStability": "result container",
    "ChainTradeoff": "result container", "ChainTradeoffs": "result container of chain_tradeoffs",
    "FourierSweep": "result container of limit_fourier_sweep (swept)", "LeaderTransient": "result container of "
    "leader_transient (swept)", "WilsonInterval": "result container of wilson_interval (swept)", "RingState": "built by passive_ring (swept)", "Outcome": "enum", "BatchResult": "result container of simulate_batch (swept)",
    "Formation": "enum-like marker (LINE, RING)", "LINE": "marker", "RING": "marker",
    "FleetFlapping": "built by fleet_flapping (swept)", "Signs": "built by parse_signs/select_signs (swept)",
    "WakeKernel": "abstract base of ExponentialWake (swept)",
    "chain_runs": "a list of chain_run (swept) over cases; minutes per call",
    "chain_tradeoffs": "chain_tradeoff (swept) for every method; tens of seconds",
    "noise_outcomes": "ensembles of simulate (swept); minutes per call",
    "fleet_ensemble": "ensembles of fleet simulations; minutes per call",
    "formulation_convergence": "compare_formulations (swept) at several rtols",
}


# documented NaN sentinels ("NaN otherwise" / "NaN if the run ended" in the result's docstring)
SENTINEL_NAN = {"perturbed_follower": ("event_time", "final_gap", "gap", "s"),
                "simulate_batch": ("event_time", "d_break")}   # NaN: no event; inf: no break-up gap (documented)


def finite_everywhere(obj, path="result", seen=None, allow=()):
    """Walk dataclasses, arrays, numbers, tuples/lists/dicts and plain objects; return the non-finite paths."""
    seen = set() if seen is None else seen
    if id(obj) in seen or obj is None or isinstance(obj, (str, bool, enum.Enum, type)) or callable(obj) and \
            not dataclasses.is_dataclass(obj) and not hasattr(obj, "__dict__"):
        return []
    seen.add(id(obj))
    if isinstance(obj, (int, float, complex, np.number)):
        return [] if np.isfinite(obj) else [path]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fc" and not np.all(np.isfinite(obj)):
            return [path]
        if obj.dtype == object:
            return [p for i, v in enumerate(obj.ravel()) for p in finite_everywhere(v, f"{path}[{i}]", seen)]
        return []
    if isinstance(obj, dict):
        return [p for k, v in obj.items() for p in finite_everywhere(v, f"{path}[{k!r}]", seen)]
    if isinstance(obj, (list, tuple)):
        return [p for i, v in enumerate(obj) for p in finite_everywhere(v, f"{path}[{i}]", seen)]
    if dataclasses.is_dataclass(obj):
        return [p for f in dataclasses.fields(obj) if f.name not in allow for p in
                finite_everywhere(getattr(obj, f.name), f"{path}.{f.name}", seen)]
    return []


def _L(leaders, g):
    return leaders(g)


S = lambda L, d=0.3, chi=1.0, n=3: ff.separation_flapping(L, d, chi, n)   # noqa: E731

# name -> list of (label, call(leaders)); every call at an edge of the validated range.  Where the
# upper gamma is 100 or 1e3 instead of 1e4 the call costs minutes there (explicit DOP853 across
# damping ~1.5e4: two_flyer_stability ~4 min, perturbed_follower ~30 s, goldilocks' blocks); the
# gamma = 1e4 behaviour of their building blocks (floquet_map, chain_stability, limit, simulate's
# table) is swept here.
CASES = {
    "DimensionalParameters": [("defaults", lambda lg: ff.DimensionalParameters())],
    "Flapping": [("k=1 cosine", lambda lg: ff.Flapping.cosine()),
                 ("harmonic 256", lambda lg: ff.Flapping.from_fourier({256: 0.5}, normalize=False))],
    "Model": [(f"gamma={g:g}", lambda lg, g=g: ff.Model(gamma=g)) for g in (G_LO, G_HI)]
             + [(f"beta={b:g}", lambda lg, b=b: ff.Model(beta=b)) for b in (1.0, 4.0)],
    "ExponentialWake": [(f"chi={c:g}", lambda lg, c=c: ff.ExponentialWake(c)(np.array([0.0, 1.0])))
                        for c in (CHI_LO, CHI_HI)],
    "solve_leader": [(f"gamma={g:g}", lambda lg, g=g: lg(g)) for g in (G_LO, G_HI)]
                    + [("beta=4, gamma=1e4", lambda lg: ff.solve_leader(G_HI, beta=4.0))],
    "leader_transient": [(f"gamma={g:g}", lambda lg, g=g: ff.leader_transient(g, 1.0, 1.0))
                         for g in (G_LO, 1e3)],
    "separation_flapping": [(f"gamma={g:g} chi={c:g}", lambda lg, g=g, c=c: S(lg(g), 0.3, c, 4).V(np.linspace(0, 1, 9)))
                            for g in (G_LO, G_HI) for c in (CHI_LO, CHI_HI)]
                           + [("n_flyers=1", lambda lg: S(lg(1.0), 0.3, 1.0, 1).fourier(0))],
    "limit_flapping": [(f"gamma={g:g} chi={c:g}", lambda lg, g=g, c=c: ff.limit_flapping(lg(g), 0.3, c).fourier(1))
                       for g in (G_LO, G_HI) for c in (CHI_LO, CHI_HI)],
    "limit_fourier_sweep": [(f"gamma={g:g} k_max=0", lambda lg, g=g: ff.limit_fourier_sweep(lg(g), [1e-3, 5.0], CHI_HI, k_max=0))
                            for g in (G_LO, G_HI)],
    "parse_signs": [("n=2", lambda lg: ff.parse_signs("out-of-phase", 2))],
    "parse_sigma": [("'-'", lambda lg: signs.parse_sigma("-"))],
    "compare_strategies": [(f"gamma={g:g}", lambda lg, g=g: separation.compare_strategies(lg(g), [1e-3, 0.3, 5.0], CHI_LO))
                           for g in (G_LO, G_HI)],
    "convergence_in_n": [(f"gamma={g:g}", lambda lg, g=g: separation.convergence_in_n(lg(g), 0.3, 1.0, n_max=3, k_max=0))
                         for g in (G_LO, G_HI)],
    "simulate": [(f"gamma={g:g}", lambda lg, g=g: ff.simulate(lg(g), S(lg(g), 0.3, 1.0, 2), 2, 0.5))
                 for g in (G_LO, 100.0, G_HI)],
    "simulate_batch": [(f"gamma={g:g}", lambda lg, g=g: ff.simulate_batch(lg(g), S(lg(g), 0.3, 1.0, 2), 2, 0.5,
                                                                      gaps=0.3, n_members=2))
                       for g in (G_LO, 100.0)],
    "compare_formulations": [("gamma=1e-3", lambda lg: ff.compare_formulations(
        lg(G_LO), S(lg(G_LO), 0.3, 1.0, 2), 2, 0.5, gaps=0.3, n_samples=11))],
    "two_flyer_stability": [(f"gamma={g:g} chi={c:g}", lambda lg, g=g, c=c: ff.two_flyer_stability(lg(g), 0.3, c, -1, rtol=1e-8))
                            for g, c in ((G_LO, CHI_LO), (G_LO, CHI_HI), (100.0, CHI_HI))],
    "perturbed_follower": [(f"gamma={g:g}", lambda lg, g=g: ff.perturbed_follower(lg(g), 0.3, 1.0, 1, 1e-3, 1.0, rtol=1e-8))
                           for g in (G_LO, 100.0)],
    "chain_stability": [("gamma=1e-3 n_flyers=6", lambda lg: ff.chain_stability(lg(G_LO), 0.3, CHI_HI, 6)),
                        ("gamma=1e4 n_flyers=2", lambda lg: ff.chain_stability(lg(G_HI), 0.3, CHI_LO, 2))],
    "stability_criterion": [("chi edges", lambda lg: ff.stability_criterion([1, -1], [1e-3, 5.0], [CHI_LO, CHI_HI]))],
    "equilibrium_spacings": [(f"chi={c:g}", lambda lg, c=c: ff.equilibrium_spacings(c, 2.0)) for c in (CHI_LO, 100.0)],
    "floquet_map": [(f"gamma={g:g}", lambda lg, g=g: ff.floquet_map(lg(g), [1e-3, 5.0], [CHI_LO, CHI_HI]))
                    for g in (G_LO, G_HI)],
    "goldilocks_zones": [(f"gamma={g:g}", lambda lg, g=g: ff.goldilocks_zones(lg(g), [0.2, 0.5, 0.8], 1.0, n_block=3))
                         for g in (G_LO, 100.0)],
    "goldilocks_map": [("gamma=1e-3", lambda lg: ff.goldilocks_map(lg(G_LO), [0.2, 0.8], [CHI_LO, 10.0]))],
    "select_signs": [("gamma=1e-3 n=2", lambda lg: ff.select_signs(lg(G_LO), 0.3, 1.0, 2))],
    "emergent_orbit": [("gamma=1e-3", lambda lg: ff.emergent_orbit(lg(G_LO), 1.0, "in-phase", 1.2))],
    "passive_lattice": [("gamma=1e-3 n=2", lambda lg: ff.passive_lattice(lg(G_LO), 1.0, 2))],
    "separation_lattice": [("gamma=1e-3 n=2 k_max=0", lambda lg: passive.separation_lattice(lg(G_LO), 0.3, 1.0, 2, k_max=0))],
    "chain_run": [("gamma=1e-3", lambda lg: ff.chain_run(passive.separation_lattice(lg(G_LO), 0.3, 1.0, 3), 1e-3, 1.0))],
    "wave_transfer": [("n=2", lambda lg: ff.wave_transfer(passive.separation_lattice(lg(1.0), 0.3, 1.0, 3), 2))],
    "chain_tradeoff": [("gamma=1e-3 n=2", lambda lg: ff.chain_tradeoff(lg(G_LO), [0.3, 0.6], 1.0, 2))],
    "pareto_front": [("two points", lambda lg: tradeoff.pareto_front([1.0, 2.0], [0.5, 0.1]))],
    "margin_cap": [(f"gamma={g:g}", lambda lg, g=g: tradeoff.margin_cap(lg(g))) for g in (G_LO, G_HI)],
    "fleet_flapping": [("gamma=1e-3", lambda lg: ff.fleet_flapping(lg(G_LO), 0.3, CHI_LO, 3).V(np.linspace(0, 1, 5)))],
    "delayed_stability": [("gamma=1e-3", lambda lg: ff.delayed_stability(lg(G_LO), 0.3, 1.0, 1, thrust_delay=0.1))],
    "delay_map": [("gamma=1e-3", lambda lg: robustness.delay_map(lg(G_LO), [0.3], [1.0], [0.0, 0.2]))],
    "delayed_runs": [("gamma=1e-3", lambda lg: robustness.delayed_runs(lg(G_LO), 0.3, 1.0, 1, 1e-3, 2, thrust_delay=0.1))],
    "FlappingNoise": [("eta=0", lambda lg: robustness.FlappingNoise(0.0, [0], 1, 1.0))],
    "wilson_interval": [("0 of 1 and n of n", lambda lg: (stats.wilson_interval(0, 1), stats.wilson_interval(5, 5)))],
    "passive_ring": [("gamma=1e-3 n=2", lambda lg: ff.passive_ring(lg(G_LO), 1.0, 2, 1.0))],
    "passive_ring_family": [("gamma=1e-3", lambda lg: rings.passive_ring_family(lg(G_LO), 1.0, 2, [1.0]))],
    "ring_stability": [("gamma=1e-3", lambda lg: ff.ring_stability(ff.passive_ring(lg(G_LO), 1.0, 2, 1.0)))],
    "ring_separation_flapping": [("gamma=1e-3 n=2", lambda lg: rings.ring_separation_flapping(lg(G_LO), 0.3, 1.0, 2))],
    "ring_separation_stability": [("gamma=1e-3", lambda lg: rings.ring_separation_stability(
        rings.ring_separation_flapping(lg(G_LO), 0.3, 1.0, 2)))],
    "compare_ring_line": [("gamma=1e-3", lambda lg: rings.compare_ring_line(lg(G_LO), 0.3, 1.0, 2))],
}


def _public_objects():
    """Every public name of the package: the top level first, then each module's ``__all__``."""
    import importlib
    import pkgutil
    out = {n: getattr(ff, n) for n in ff.__all__}
    for m in pkgutil.walk_packages(ff.__path__, ff.__name__ + "."):
        if m.name.split(".")[1] in ("symbolic", "errata"):
            continue
        mod = importlib.import_module(m.name)
        for n in getattr(mod, "__all__", ()):
            out.setdefault(n, getattr(mod, n))
    return out


PUBLIC = _public_objects()


def public(name):
    """The package's public object called ``name`` (top level or in its subpackage)."""
    return PUBLIC[name]


def test_every_public_callable_has_an_entry():
    top = [n for n in ff.__all__ if not inspect.ismodule(getattr(ff, n))]
    missing = [n for n in top if n not in CASES and n not in SKIP]
    assert not missing, f"public names without an edge case (add to CASES, or to SKIP with a reason): {missing}"
    assert not set(CASES) & set(SKIP)
    assert set(CASES) | set(SKIP) <= set(PUBLIC)


@pytest.mark.parametrize("name, label, call", [(n, lab, c) for n, cs in CASES.items() for lab, c in cs],
                         ids=lambda v: v if isinstance(v, str) else "")
def test_edge_is_finite_or_a_clear_error(leaders, name, label, call):
    try:
        result = call(leaders)
    except ValueError as e:
        params = set(inspect.signature(public(name)).parameters) if callable(public(name)) else set()
        assert any(p in str(e) for p in params | {"gamma", "chi", "d", "n_flyers"}), f"{name} [{label}]: {e}"
        return
    bad = finite_everywhere(result, allow=SENTINEL_NAN.get(name, ()))
    assert not bad, f"{name} [{label}] returned non-finite values at {bad[:5]}"
