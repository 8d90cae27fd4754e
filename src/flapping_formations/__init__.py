"""flapping-formations: an executable version of "Flapping strategies for flying formations".

Public names are re-exported here and imported lazily, so that ``import
flapping_formations`` is cheap and a chapter loads only the modules it uses.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "DimensionalParameters": "model.parameters",
    "Flapping": "model.flapping",
    "Leader": "model.leader",
    "solve_leader": "analysis.solo",
    "leader_transient": "analysis.solo",
    "LeaderTransient": "analysis.solo",
    "asymptotics": "analysis.asymptotics!module",
    "symbolic": "symbolic!module",
    "errata": "errata!module",
    "figures": "plotting.figures!module",
    "plots": "plotting.plots!module",
    "SeparationFlapping": "model.laws",
    "separation_flapping": "analysis.separation",
    "limit_flapping": "analysis.separation",
    "limit_fourier_sweep": "analysis.separation",
    "FourierSweep": "analysis.separation",
    "parse_signs": "model.signs",
    "parse_sigma": "model.signs",
    "Signs": "model.signs",
    "Model": "model.equations",
    "ExponentialWake": "model.equations",
    "WakeKernel": "model.equations",
    "Outcome": "model.formation",
    "Formation": "model.formation",
    "LINE": "model.formation",
    "RING": "model.formation",
    "model": "model.equations!module",
    "formation": "model.formation!module",
    "floquet": "analysis.floquet!module",
    "perturbed": "analysis.perturbed!module",
    "strategies": "analysis.strategies!module",
    "compare_strategies": "analysis.separation",
    "convergence_in_n": "analysis.separation",
    "simulate": "solvers.simulation",
    "simulate_batch": "solvers.batch",
    "BatchResult": "solvers.batch",
    "SimulationResult": "solvers.simulation",
    "compare_formulations": "solvers.simulation",
    "formulation_convergence": "solvers.simulation",
    "two_flyer_stability": "analysis.floquet",
    "perturbed_follower": "analysis.perturbed",
    "chain_stability": "analysis.floquet",
    "stability_criterion": "analysis.floquet",
    "equilibrium_spacings": "analysis.equilibria",
    "floquet_map": "analysis.floquet",
    "goldilocks_zones": "analysis.strategies",
    "goldilocks_map": "analysis.strategies",
    "select_signs": "analysis.strategies",
    "emergent_orbit": "analysis.equilibria",
    "passive": "beyond.passive!module",
    "passive_lattice": "beyond.passive",
    "separation_lattice": "beyond.passive",
    "chain_run": "beyond.passive",
    "chain_runs": "beyond.passive",
    "wave_transfer": "beyond.passive",
    "tradeoff": "beyond.tradeoff!module",
    "chain_tradeoff": "beyond.tradeoff",
    "chain_tradeoffs": "beyond.tradeoff",
    "ChainTradeoff": "beyond.tradeoff",
    "ChainTradeoffs": "beyond.tradeoff",
    "pareto_front": "beyond.tradeoff",
    "margin_cap": "beyond.tradeoff",
    "fleets": "beyond.fleets!module",
    "FleetFlapping": "analysis.fleet_flapping",
    "fleet_flapping": "beyond.fleets",
    "fleet_ensemble": "beyond.fleets",
    "FleetEnsemble": "beyond.fleets",
    "robustness": "beyond.robustness!module",
    "delayed_stability": "beyond.robustness",
    "delay_map": "beyond.robustness",
    "delayed_runs": "beyond.robustness",
    "FlappingNoise": "beyond.robustness",
    "noise_outcomes": "beyond.robustness",
    "stats": "numerics.stats!module",
    "wilson_interval": "numerics.stats",
    "WilsonInterval": "numerics.stats",
    "rings": "beyond.rings!module",
    "RingState": "beyond.rings",
    "passive_ring": "beyond.rings",
    "passive_ring_family": "beyond.rings",
    "ring_stability": "beyond.rings",
    "BlochStability": "beyond.rings",
    "ring_separation_flapping": "beyond.rings",
    "ring_separation_stability": "beyond.rings",
    "compare_ring_line": "beyond.rings",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'flapping_formations' has no attribute {name!r}")
    mod = _EXPORTS[name]
    if mod.endswith("!module"):
        value = importlib.import_module(f"{__name__}.{mod[:-7]}")
    else:
        value = getattr(importlib.import_module(f"{__name__}.{mod}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + list(_EXPORTS))
