"""flapping-formations: an executable version of "Flapping strategies for flying formations".

The names most runs need (about forty, listed in ``__all__`` and on the API page) are
re-exported here and imported lazily, so that ``import flapping_formations`` is cheap (it loads
neither SciPy's integrators nor SymPy, Matplotlib or Dask) and a chapter loads only the modules it
uses.  Everything else lives in its layer: ``numerics``, ``model``, ``solvers``, ``analysis``,
``beyond``, ``plotting``, ``symbolic``, ``errata``.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Model": "model.equations",
    "ExponentialWake": "model.equations",
    "Flapping": "model.flapping",
    "Leader": "model.leader",
    "Outcome": "model.formation",
    "LINE": "model.formation",
    "RING": "model.formation",
    "DimensionalParameters": "model.parameters",
    "solve_leader": "analysis.solo",
    "leader_transient": "analysis.solo",
    "separation_flapping": "analysis.separation",
    "limit_flapping": "analysis.separation",
    "limit_fourier_sweep": "analysis.separation",
    "SeparationFlapping": "model.laws",
    "parse_signs": "model.signs",
    "simulate": "solvers.simulation",
    "simulate_batch": "solvers.batch",
    "SimulationResult": "solvers.simulation",
    "compare_formulations": "solvers.simulation",
    "two_flyer_stability": "analysis.floquet",
    "chain_stability": "analysis.floquet",
    "floquet_map": "analysis.floquet",
    "stability_criterion": "analysis.floquet",
    "goldilocks_zones": "analysis.strategies",
    "goldilocks_map": "analysis.strategies",
    "select_signs": "analysis.strategies",
    "perturbed_follower": "analysis.perturbed",
    "equilibrium_spacings": "analysis.equilibria",
    "emergent_orbit": "analysis.equilibria",
    "passive_lattice": "beyond.passive",
    "chain_run": "beyond.passive",
    "wave_transfer": "beyond.passive",
    "passive_ring": "beyond.rings",
    "ring_stability": "beyond.rings",
    "fleet_flapping": "beyond.fleets",
    "delayed_stability": "beyond.robustness",
    "noise_outcomes": "beyond.robustness",
    "chain_tradeoff": "beyond.tradeoff",
    "symbolic": "symbolic!module",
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
