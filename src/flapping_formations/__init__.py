"""flapping-formations: an executable version of "Flapping strategies for flying formations".

Public names are re-exported here and imported lazily, so that ``import
flapping_formations`` is cheap and a chapter loads only the modules it uses.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "DimensionalParameters": "parameters",
    "Flapping": "flapping",
    "Leader": "solo",
    "solve_leader": "solo",
    "leader_transient": "solo",
    "LeaderTransient": "solo",
    "asymptotics": None,
    "symbolic": None,
    "errata": None,
    "figures": None,
    "plots": None,
    "SeparationFlapping": "separation",
    "separation_flapping": "separation",
    "limit_flapping": "separation",
    "limit_fourier_sweep": "separation",
    "FourierSweep": "separation",
    "parse_signs": "signs",
    "parse_sigma": "signs",
    "Signs": "signs",
    "Model": "model",
    "ExponentialWake": "model",
    "WakeKernel": "model",
    "Outcome": "formation",
    "Formation": "formation",
    "LINE": "formation",
    "RING": "formation",
    "model": None,
    "formation": None,
    "floquet": None,
    "perturbed": None,
    "strategies": None,
    "compare_strategies": "separation",
    "convergence_in_n": "separation",
    "simulate": "simulation",
    "SimulationResult": "simulation",
    "compare_formulations": "simulation",
    "formulation_convergence": "simulation",
    "two_flyer_stability": "floquet",
    "perturbed_follower": "perturbed",
    "chain_stability": "floquet",
    "stability_criterion": "floquet",
    "equilibrium_spacings": "equilibria",
    "floquet_map": "floquet",
    "goldilocks_zones": "strategies",
    "goldilocks_map": "strategies",
    "select_signs": "strategies",
    "emergent_orbit": "equilibria",
    "passive": None,
    "passive_lattice": "passive",
    "separation_lattice": "passive",
    "chain_run": "passive",
    "chain_runs": "passive",
    "wave_transfer": "passive",
    "tradeoff": None,
    "chain_tradeoff": "tradeoff",
    "chain_tradeoffs": "tradeoff",
    "ChainTradeoff": "tradeoff",
    "ChainTradeoffs": "tradeoff",
    "pareto_front": "tradeoff",
    "margin_cap": "tradeoff",
    "fleets": None,
    "FleetFlapping": "fleets",
    "fleet_flapping": "fleets",
    "fleet_ensemble": "fleets",
    "FleetEnsemble": "fleets",
    "robustness": None,
    "delayed_stability": "robustness",
    "delay_map": "robustness",
    "delayed_runs": "robustness",
    "FlappingNoise": "robustness",
    "noise_outcomes": "robustness",
    "stats": None,
    "wilson_interval": "stats",
    "WilsonInterval": "stats",
    "rings": None,
    "RingState": "rings",
    "passive_ring": "rings",
    "passive_ring_family": "rings",
    "ring_stability": "rings",
    "BlochStability": "rings",
    "ring_separation_flapping": "rings",
    "ring_separation_stability": "rings",
    "compare_ring_line": "rings",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'flapping_formations' has no attribute {name!r}")
    mod = _EXPORTS[name]
    if mod is None:
        value = importlib.import_module(f"{__name__}.{name}")
    else:
        value = getattr(importlib.import_module(f"{__name__}.{mod}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + list(_EXPORTS))
