"""Property-based fuzzing of every public callable (issue items 8 and 9): bad input never gives a
silently wrong result or an unclear crash.

Every public callable of every layer module (each ``__all__`` under model, numerics, solvers,
analysis, beyond, plotting, errata, symbolic, and the top level ``flapping_formations.__all__``)
has an entry: in ``CALLS`` (fuzzed), ``COVERED_BY`` (its object is what a fuzzed entry builds or
calls) or ``SKIP`` (result containers, enums, plotting functions of result objects, minutes-long
ensembles, derivations without arguments, with the reason).  For each ``CALLS`` entry and the
public methods the audit attacked (``Leader``, ``Flapping``, ``SeparationFlapping``), Hypothesis
replaces one or two arguments of a valid call by values drawn from NaN, infinities, negative,
zero, tiny and huge numbers, huge integers, wrong Python types and wrong shapes.  Every call must
either return a result whose numbers are all finite (documented NaN sentinels aside) or raise
``ValueError`` whose message names an argument (``TypeError`` only if it names the argument) --
never IndexError, MemoryError, OverflowError, ZeroDivisionError, FloatingPointError, a NumPy
broadcast error or a solver's RuntimeError.

Fixed seed (``derandomize=True``), no example database, a bounded budget per callable (expensive
callables get few examples, and their arguments are drawn from the bad values only, which the
argument checks refuse at once); a single call is cut off after ``CALL_SECONDS``.
"""

import importlib
import inspect
import pkgutil
import signal

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import flapping_formations as ff
from flapping_formations.beyond import robustness
from flapping_formations.analysis import fleet_flapping
from flapping_formations.model import signs
from flapping_formations.beyond import tradeoff
from flapping_formations.beyond import rings
from flapping_formations.beyond import passive
from flapping_formations.beyond import feedback
from flapping_formations.model.feedback import FeedbackFlapping, smooth_step
from flapping_formations.analysis import asymptotics, floquet, separation
from flapping_formations.beyond import drag_law, fleets
from flapping_formations.model import laws
from flapping_formations.model.leader import LagSpline
from flapping_formations.plotting import animation
from flapping_formations.plotting import figures
from test_range_edges import PUBLIC, SENTINEL_NAN, SKIP as TOP_SKIP, finite_everywhere, public

NAN, INF = float("nan"), float("inf")
SENTINEL_NAN = {**SENTINEL_NAN, "gap_margins": ("margin",),       # NaN: an end not root-found (documented)
                "mean_interval": ("mean", "low", "high"),         # NaN: fewer than 2 finite values (the rest missing)
                "separation_scan": ("rho",)}                      # NaN: no restoring orbit, no transfer (documented)
CALL_SECONDS = 5.0    # processor seconds: a valid call of these sizes takes well under one; a bad one that runs longer is a defect

BAD_NUMBERS = [NAN, INF, -INF, -1.0, 0.0, -0.0, 1e-308, 1e308, -1e308, 2**63, -(2**63), 10**30, -3]
BAD_TYPES = ["x", None, b"1", {}, 1j, True, (1, 2), object()]
BAD_SHAPES = [[], [[0.3]], np.zeros((2, 3)) + 0.5, np.full(3, NAN), [0.3, NAN], [0.3, -0.3], np.array([1e308, 2.0])]
BAD = BAD_NUMBERS + BAD_TYPES + BAD_SHAPES
MODERATE = [0.5, 1.0, 2, 3, 0.25, 1e-3, 100.0, [0.2, 0.4], [1, -1], 7]


@pytest.fixture(scope="module")
def L():
    return ff.solve_leader(1.0)


@pytest.fixture(scope="module")
def objs(L):
    asymptotics.R(1.0)                                # SymPy derivations (seconds each) once, outside the
    ff.equilibrium_spacings(1.0, 2.0, n_grid=400)     # per-call time limit: the solo flyer's, the equilibria's
    drag_law.R(1.0, 2.0)                              # and the drag law's
    lat = passive.separation_lattice(L, 0.3, 1.0, 3, k_max=4)
    return {"L": L, "S": ff.separation_flapping(L, 0.3, 1.0, 3), "F": ff.Flapping.cosine(), "lat": lat,
            "ring": ff.passive_ring(L, 1.0, 2, 1.2), "wave": ff.wave_transfer(lat, 2)}


# name -> (call(objs, *args, **kwargs), valid positional args, valid keyword args, examples, cheap)
# ``cheap``: the arguments are also drawn from moderate valid values (the call then really runs).
def _m(obj, meth):
    return lambda o, *a, **k: getattr(o[obj], meth)(*a, **k)


def _f(name):
    return lambda o, *a, **k: public(name)(o["L"], *a, **k)


def _obj(o, x):
    """The fixture's object for the placeholder ``"L"`` (the leader), else the drawn value itself."""
    return o["L"] if isinstance(x, str) and x == "L" else x


def _plain(name):
    return lambda o, *a, **k: public(name)(*a, **k)


def _lazy(o, key):
    """A fixture object built on first use (a fleet, a chain run, a delay map, a ring run ...): the objects only
    a few entries need are not built for the whole module."""
    if key not in o:
        L = o["L"]
        if key == "fleet":
            o[key] = ff.fleet_flapping(L, 0.3, 1.0, 3)
        elif key == "run":
            o[key] = ff.chain_run(o["lat"], 1e-3, 0.5)
        elif key == "dmap":
            o[key] = robustness.delay_map(L, [0.3], [1.0], [0.0, 0.2])
        elif key == "tol":
            o[key] = robustness.tolerable_delay(L, _lazy(o, "dmap"))
        elif key == "tradeoff":
            o[key] = tradeoff.chain_tradeoff(L, [0.3, 0.6], 1.0, 2)
        elif key == "plat":
            o[key] = passive.passive_lattice(L, 1.0, 3, steps_per_period=40)
        elif key == "parts":
            o[key] = feedback.transfer_parts(_lazy(o, "plat"), 2, [0.5, 1.0], n_harmonics=2)
        elif key == "law":
            o[key] = FeedbackFlapping(k_d=1.0)
        elif key == "coh":
            o[key] = feedback.cohesive_size(_lazy(o, "plat"), [0.0, 1.0], [0.0], n_members=2, t_end=0.5, noise=1e-3,
                                            epsilon=1e-4)
        elif key == "ringrun":
            r = o["ring"]
            H = r.as_leader()
            o[key] = ff.simulate(H, r.leader.flapping, r.n_flyers, 2.6, formation="ring", chi=r.chi, U0=H.U0,
                                 gaps=rings.bloch_gaps(r.gap, 0, r.n_flyers, 1e-6))
    return o[key]


_LAZY = ("fleet", "run", "dmap", "tol", "tradeoff", "ringrun", "ring", "lat", "L", "plat", "parts", "law", "coh")


def _o(o, x):
    """The fixture's object for a placeholder name of ``_LAZY``, else the drawn value itself."""
    return _lazy(o, x) if isinstance(x, str) and x in _LAZY else x


CALLS = {
    # -- plain functions of numbers
    "DimensionalParameters": (_plain("DimensionalParameters"), (), {"mass": 20.0, "chord": 4.0, "tau": 0.5}, 40, True),
    "ExponentialWake": (lambda o, c, t: ff.ExponentialWake(c)(t), (1.0, [0.0, 1.0]), {}, 40, True),
    "Model": (_plain("Model"), (), {"gamma": 1.0, "beta": 1.5}, 40, True),
    "Formation": (_plain("Formation"), ("line",), {}, 10, True),
    "Signs": (lambda o, v: signs.Signs(v), ((1, -1),), {}, 10, True),
    "parse_sigma": (_plain("parse_sigma"), ("-",), {}, 30, True),
    "parse_signs": (_plain("parse_signs"), ("out-of-phase", 3), {}, 40, True),
    "stability_criterion": (_plain("stability_criterion"), (1, 0.3, 1.0), {}, 40, True),
    "wilson_interval": (_plain("wilson_interval"), (2, 5), {"z": 1.96}, 60, True),
    "pareto_front": (_plain("pareto_front"), ([1.0, 2.0], [0.5, 0.1]), {}, 40, True),
    "equilibrium_spacings": (_plain("equilibrium_spacings"), (1.0, 2.0), {"n_grid": 400}, 25, False),
    "Flapping": (lambda o, c: ff.Flapping.from_fourier(c), ({1: 0.5},), {}, 30, True),
    "asymptotics": (lambda o, t, d, g: (asymptotics.t2_first(t, d, g), asymptotics.U_second(t, g),
                                        asymptotics.X1_inv_first(t, g), asymptotics.C(g)),
                    ([0.0, 0.5], 0.3, 1.0), {}, 40, True),
    "intervals_where": (lambda o, x, m: separation.intervals_where(x, m), ([0.1, 0.2, 0.3], [True, False, True]), {},
                        40, True),
    "save_figure": (lambda o, label: figures.check_label(label), ("modelSchem",), {}, 30, True),
    # -- methods of the objects the audit attacked
    "Leader.sample": (_m("L", "sample"), (16,), {}, 30, True),
    "Leader.earlier_time": (_m("L", "earlier_time"), ([0.1, 0.7], 0.3), {}, 40, True),
    "Leader.U_fourier": (_m("L", "U_fourier"), (4,), {}, 30, True),
    "Flapping.fourier": (_m("F", "fourier"), (3,), {}, 30, True),
    "SeparationFlapping.fourier": (_m("S", "fourier"), (3,), {}, 25, True),
    "SeparationFlapping.V": (_m("S", "V"), ([0.1, 0.6],), {}, 25, True),
    "SeparationFlapping.rms": (_m("S", "rms"), (), {"n_samples": 64}, 20, True),
    # -- functions of a leader
    "solve_leader": (_plain("solve_leader"), (1.0,), {}, 12, False),
    "leader_transient": (_plain("leader_transient"), (1.0, 1.0, 0.5), {}, 12, False),
    "separation_flapping": (lambda o, *a: ff.separation_flapping(o["L"], *a).fourier(2), (0.3, 1.0, 3), {}, 40, True),
    "SeparationFlapping": (lambda o, *a: ff.SeparationFlapping(o["L"], *a).V(0.2), (0.3, 1.0, [1, 1]), {}, 20, True),
    "FleetFlapping": (lambda o, *a: fleet_flapping.FleetFlapping(o["L"], *a), (0.3, 1.0, [1, 1]), {}, 12, False),
    "limit_flapping": (lambda o, *a: ff.limit_flapping(o["L"], *a).fourier(1), (0.3, 1.0), {}, 25, True),
    "limit_fourier_sweep": (_f("limit_fourier_sweep"), ([0.2, 0.4], 1.0), {"k_max": 2}, 30, True),
    "compare_strategies": (_f("compare_strategies"), ([0.2, 0.4, 0.6], 1.0), {}, 25, True),
    "convergence_in_n": (_f("convergence_in_n"), (0.3, 1.0), {"n_max": 4, "k_max": 1}, 15, False),
    "harmonics_in_gamma": (lambda o, *a, **k: separation.harmonics_in_gamma([o["L"]], *a, **k), ([0.3], 1.0),
                           {"k_max": 3}, 15, False),
    "margin_cap": (lambda o, x: tradeoff.margin_cap(_obj(o, x)), ("L",), {}, 8, False),
    "tree_check": (lambda o, x, *a: tradeoff.tree_check(_obj(o, x), *a), ("L", [0.3, 0.6], 1.0, 3), {}, 8, False),
    "simulate": (lambda o, *a, **k: ff.simulate(o["L"], o["S"], *a, **k), (3, 0.5), {"gaps": 0.3}, 15, False),
    "simulate_batch": (lambda o, *a, **k: ff.simulate_batch(o["L"], o["S"], *a, **k), (3, 0.5),
                       {"gaps": 0.3, "n_members": 2}, 12, False),
    "compare_formulations": (lambda o, *a, **k: ff.compare_formulations(o["L"], o["S"], *a, **k), (3, 0.5),
                             {"gaps": 0.3, "n_samples": 11}, 8, False),
    "two_flyer_stability": (_f("two_flyer_stability"), (0.3, 1.0, 1), {"rtol": 1e-8}, 12, False),
    "perturbed_follower": (_f("perturbed_follower"), (0.3, 1.0, 1, 1e-3, 0.5), {"rtol": 1e-8}, 10, False),
    "chain_stability": (_f("chain_stability"), (0.3, 1.0, 3), {}, 12, False),
    "floquet_map": (_f("floquet_map"), ([0.3], [1.0]), {"n_steps": 200}, 15, False),
    "goldilocks_zones": (_f("goldilocks_zones"), ([0.2, 0.5], 1.0), {"n_steps": 200}, 10, False),
    "analysis.strategies.goldilocks_map": (_f("goldilocks_map"), ([0.2, 0.8], [1.0]), {"n_steps": 200}, 10, False),
    "select_signs": (_f("select_signs"), (0.3, 1.0, 2), {"n_steps": 200}, 10, False),
    "emergent_orbit": (_f("emergent_orbit"), (1.0, "in-phase", 1.2), {}, 8, False),
    "passive_lattice": (_f("passive_lattice"), (1.0, 2), {}, 8, False),
    "separation_lattice": (_f("separation_lattice"), (0.3, 1.0, 2), {"k_max": 4}, 10, False),
    "chain_run": (lambda o, *a, **k: ff.chain_run(o["lat"], *a, **k), (1e-3, 0.5), {}, 8, False),
    "wave_transfer": (lambda o, *a, **k: ff.wave_transfer(o["lat"], *a, **k), (2,), {}, 10, False),
    "chain_tradeoff": (_f("chain_tradeoff"), ([0.3, 0.6], 1.0, 2), {}, 8, False),
    "beyond.fleets.fleet_flapping": (lambda o, *a: ff.fleet_flapping(o["L"], *a).V(0.2), (0.3, 1.0, 3), {}, 12, False),
    "delayed_stability": (_f("delayed_stability"), (0.3, 1.0, 1), {"thrust_delay": 0.1}, 8, False),
    "delay_map": (_f("delay_map"), ([0.3], [1.0], [0.0, 0.2]), {}, 8, False),
    "delayed_runs": (_f("delayed_runs"), (0.3, 1.0, 1, 1e-3, 2), {"thrust_delay": 0.1}, 8, False),
    "FlappingNoise": (lambda o, *a, **k: robustness.FlappingNoise(*a, **k)(np.array([[0.1]]), np.array([0]), np.array([0])),
                      (0.1, [0], 1, 1.0), {}, 30, True),
    "passive_ring": (_f("passive_ring"), (1.0, 2, 1.2), {}, 8, False),     # C = 1.0 has no symmetric state at gamma = 1
    "passive_ring_family": (_f("passive_ring_family"), (1.0, 2, [1.2]), {}, 6, False),
    "ring_stability": (lambda o, *a, **k: ff.ring_stability(o["ring"], *a, **k), (), {"keep": 2}, 6, False),
    "ring_separation_flapping": (_f("ring_separation_flapping"), (0.3, 1.0, 2), {}, 10, False),
    "ring_separation_stability": (lambda o, *a, **k: rings.ring_separation_stability(
        rings.ring_separation_flapping(o["L"], 0.3, 1.0, 2), *a, **k), (), {"keep": 2}, 6, False),
    "compare_ring_line": (_f("compare_ring_line"), (0.3, 1.0, 2), {}, 6, False),
}


def _no_parameters(obj) -> bool:
    try:
        return not inspect.signature(obj).parameters
    except (TypeError, ValueError):
        return False


def _layer_callables():
    """(key, module, object) of every public callable of the top level and of the layer modules.  The key
    is the name, or ``layer.module.name`` (the module defining the object) where modules export
    different objects under one name (``analysis.asymptotics.R`` and ``beyond.drag_law.R``)."""
    found = [(n, "flapping_formations", getattr(ff, n)) for n in ff.__all__]
    for layer in ("model", "numerics", "solvers", "analysis", "beyond", "plotting", "errata", "symbolic"):
        pkg = importlib.import_module(f"flapping_formations.{layer}")
        for mod in [pkg] + [importlib.import_module(m.name) for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".")]:
            found += [(n, mod.__name__, getattr(mod, n)) for n in getattr(mod, "__all__", ())]
    found = [(n, m, o) for n, m, o in found if callable(o) and not inspect.ismodule(o)]
    objects = {}
    for n, _, o in found:
        objects.setdefault(n, {})[id(o)] = o
    out = {}
    for n, m, o in found:
        key = n if len(objects[n]) == 1 else f"{o.__module__.split('.', 1)[1]}.{n}"
        out.setdefault(key, (key, m, o))
    return list(out.values())


LAYER_CALLABLES = _layer_callables()


def _key(obj):
    """The table key of a public object (see ``_layer_callables``)."""
    return next(k for k, _, o in LAYER_CALLABLES if o is obj)


def _asy(fun, names, cheap=True):
    """An entry for an asymptotic formula of ``names`` (t, d, x: arrays; gamma, beta: numbers)."""
    valid = {"t": [0.0, 0.5], "x": [0.0, 0.5], "d": 0.3, "gamma": 1.0, "beta": 2.0}
    return (lambda o, *a: fun(*a), tuple(valid[n] for n in names), {}, 25 if cheap else 12, cheap)


# the layer modules' callables; names that two modules give to different objects are keyed "layer.module.name"
CALLS.update({
    **{_key(getattr(asymptotics, n)): _asy(getattr(asymptotics, n), list(inspect.signature(getattr(asymptotics, n)).parameters))
       for n in ("R", "phi", "A0", "B", "C", "U_first", "U_first_C", "U_second", "U_composite", "U_quasi_steady",
                 "X1_first", "X1_inv_first", "t2_first", "transient_free_U0")},
    **{_key(getattr(drag_law, n)): _asy(getattr(drag_law, n), list(inspect.signature(getattr(drag_law, n)).parameters),
                                        cheap=False)
       for n in ("R", "phi", "A0", "B", "C", "C4", "U_first", "U_first_C", "U_second", "U_composite", "U_quasi_steady",
                 "t2_first")},
    "beyond.drag_law.error_orders": (_plain("error_orders"), (2.0, [0.01, 0.02]), {"n_t": 41}, 10, False),
    "riccati_mean_speed": (_plain("riccati_mean_speed"), (1.0,), {"rtol": 1e-10}, 10, False),
    "quadratic_check": (lambda o, *a: drag_law.quadratic_check(*a), (1.0,), {}, 6, False),
    "pair_multiplier_modulus": (lambda o, x, **k: drag_law.pair_multiplier_modulus(_obj(o, x), **k),
                                ("L",), {"n_samples": 256}, 10, False),
    "unit_amplitude_gaps": (_f("unit_amplitude_gaps"), (1.0, "in-phase", [0.2, 0.8]), {}, 10, False),
    "unit_amplitude_branches": (_f("unit_amplitude_branches"), ([1.0], "in-phase", [0.2, 0.8]), {}, 8, False),
    "pair_check": (_f("pair_check"), ([0.3], 1.0), {"epsilon": 1e-4}, 8, False),
    "criterion_check": (_plain("criterion_check"), ([0.1], 1.0), {"n_grid": 21, "n_steps": 100}, 6, False),
    "stability_maps_by_law": (_plain("stability_maps_by_law"), ([1.0], [1.5], [0.2, 0.4], [1.0]), {}, 6, False),
    "formation_comparison": (lambda o, *a, **k: drag_law.formation_comparison({1.5: o["L"]}, *a, **k),
                             (1.0, [0.2, 0.8], [1.0], [0.2, 0.8]), {}, 6, False),
    "equilibrium_branches": (_plain("equilibrium_branches"), ([0.5, 1.0], 2.0), {"n_grid": 200}, 10, False),
    "emergent_relaxation": (_f("emergent_relaxation"), (1.0, "in-phase", 1.2, 2.0), {"n_out": 4}, 8, False),
    "gamma_bound": (lambda o, x: ff.analysis.fleet_flapping.gamma_bound(_obj(o, x)), ("L",), {}, 10, False),
    "block_coefficient": (lambda o, *a: floquet.block_coefficient(o["L"], *a, o["F"], o["F"].derivative),
                          ([0.1, 0.5], 0.3, 1.0, 1), {}, 25, True),
    "block_sweep": (_f("block_sweep"), ([0.2, 0.4], 1.0, 2), {"n_steps": 100}, 10, False),
    "chain_criterion": (_f("chain_criterion"), (0.3, 1.0, 3), {}, 10, False),
    "floquet_multipliers": (lambda o, m: floquet.floquet_multipliers(m), (np.eye(2) * 0.5,), {}, 25, True),
    "check_leader": (lambda o, x: floquet.check_leader(_obj(o, x)), ("L",), {}, 20, True),
    "last_block_max_abs": (_f("last_block_max_abs"), (0.3, 1.0, [1, 1], 100), {}, 10, False),
    "lag_grid": (_f("lag_grid"), ([0.3], 100), {"depth": 1}, 15, False),
    "harmonic_transfer": (_plain("harmonic_transfer"), ([1.0, 1.0], [0.5, 0.5], [0.3, 0.3], 2 * np.pi),
                          {"n_harmonics": 4}, 25, True),
    "linear_peaks": (lambda o, *a, **k: ff.beyond.passive.linear_peaks(o["wave"], *a, **k), (1e-3, 3, 2.0),
                     {"dt": 0.1}, 15, False),
    "bloch_spectrum": (lambda o, *a, **k: ff.beyond.rings.bloch_spectrum(o["ring"], *a, **k), (0,), {"keep": 2, "n_steps": 40}, 8,
                       False),
    "delay_coefficients": (_f("delay_coefficients"), (0.3, 1.0, 1, 0.1, 100), {}, 10, False),
    "growth_rate": (_plain("growth_rate"), (np.linspace(0, 4, 9), np.exp(np.linspace(0, 4, 9))[None]), {}, 25, True),
    "draw": (lambda o, *a: fleets.draw(*a, np.random.default_rng(0)), ("uniform", 0.1, 3), {}, 25, True),
    "fleet_runs": (lambda o, *a, **k: fleets.fleet_runs(o["lat"], *a, **k), ([[1.0, 1.0]], 1.0), {}, 8, False),
    "as_model": (_plain("as_model"), (1.0,), {}, 25, True),
    "as_flapping": (_plain("as_flapping"), (None,), {}, 25, True),
    "as_formation": (_plain("as_formation"), ("line",), {}, 25, True),
    "strategy_name": (_plain("strategy_name"), ("in-phase",), {}, 25, True),
    "sign_string": (_plain("sign_string"), ([1, -1],), {}, 25, True),
    "check_gap": (lambda o, d: laws.check_gap("d", d), (0.3,), {}, 25, True),
    "check_gaps": (lambda o, d: laws.check_gaps("d_values", d), ([0.3],), {}, 25, True),
    "check_chi": (lambda o, c: laws.check_chi("chi", c), (1.0,), {}, 25, True),
    "check_equal_gamma": (lambda o, x: laws.check_equal_gamma(_obj(o, x)), ("L",), {}, 20, True),
    "leader_at": (_f("leader_at"), ([0.1, 0.5], 0.3, 2), {}, 25, True),
    "default_samples": (_f("default_samples"), (4,), {}, 25, True),
    "SpectralLeader": (_f("SpectralLeader"), (1.0,), {}, 15, False),
    "LagSpline": (lambda o, *a: LagSpline(o["L"], *a), ([0.3], 256), {}, 15, False),
    "default_steps": (lambda o, g: ff.solvers.fixed_step.default_steps(g), (1.0,), {}, 25, True),
    "engine": (lambda o, *a: ff.solvers.contract.engine(*a), ("delay", ff.LINE), {}, 25, True),
    "number": (lambda o, *a: figures.number(*a), (0.123456, 3), {}, 25, True),
    "formation_animation": (lambda o, *a, **k: animation.formation_animation(*a, **k),
                            ([0.0, 0.5, 1.0], [[1.0, 1.5, 2.0], [0.0, 0.4, 0.9]], [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]], 1.0),
                            {"max_frames": 3, "decades": 3}, 25, True),
    "numeric": (lambda o, n: ff.symbolic.separation.numeric(n), ("stability_S",), {}, 10, False),
    "registry": (lambda o, *a: ff.errata.registry(*a), (None,), {}, 10, False),
    "bloch_gaps": (lambda o, *a: ff.beyond.rings.bloch_gaps(*a), (0.5, 1, 4, 1e-3), {}, 25, True),
    "sequence_max_abs": (_f("sequence_max_abs"), (0.3, 1.0, [1, 1, -1]), {"n_steps": 100}, 10, False),
    "branch_means": (_f("branch_means"), (0.3, 1.0, 3), {"n_samples": 256}, 12, False),
    "mass_bound": (lambda o, x, *a, **k: fleets.mass_bound(_obj(o, x), *a, **k), ("L", 0.4, 1.0), {"rel": 1e-9}, 8,
                   False),
    "steady_parts": (lambda o, x, **k: fleets.steady_parts(_o(o, x), **k), ("fleet",), {"n_samples": 256}, 8, False),
    "zero_mean_flappings": (lambda o, x, **k: fleets.zero_mean_flappings(_o(o, x), **k), ("fleet",),
                            {"n_samples": 256}, 12, False),
    "passive_branches": (_f("passive_branches"), (1.0, 3), {"count": 1, "steps_per_period": 50}, 8, False),
    "separation_scan": (_f("separation_scan"), ([0.3], 1.0, 3), {"steps_per_period": 50}, 8, False),
    "run_gaps": (lambda o, a, b: passive.run_gaps(_o(o, a), _o(o, b)), ("lat", "run"), {}, 10, False),
    "last_period_growth": (lambda o, r, *a: rings.last_period_growth(_o(o, r), *a), ("ringrun", 0.6, 0), {}, 10,
                           False),
    "beyond.rings.symmetric_states": (lambda o, *a, **k: rings.symmetric_states(o["L"], *a, **k), (1.0, 2, 1.2), {"step": 0.3}, 6, False),
    "ring_margins": (lambda o, x, *a, **k: rings.ring_margins(_o(o, x), *a, **k), ("ring", [4]), {"n_steps": 40}, 8,
                     False),
    "tolerable_delay": (lambda o, x, **k: robustness.tolerable_delay(o["L"], _o(o, x), **k), ("dmap",),
                        {"xtol": 1e-3, "max_rounds": 2}, 8, False),
    "lag_boundary": (_f("lag_boundary"), (0.3, 1.0, 1, [0.1, 1.0]), {"n_steps": 100}, 8, False),
    "gap_margins": (lambda o, x, **k: tradeoff.gap_margins(o["L"], _o(o, x), **k), ("tradeoff",), {"xtol": 1e-3},
                    6, False),
    "mean_interval": (_plain("mean_interval"), ([1.0, 2.0, 4.0],), {"axis": -1, "confidence": 0.95}, 40, True),
    "bloch_run": (lambda o, x, *a, **k: rings.bloch_run(_o(o, x), *a, **k), ("ring", 0, 2.6, 1e-6), {}, 8, False),
    "delay_summary": (lambda o, a, b, i: robustness.delay_summary(_o(o, a), _o(o, b), i), ("dmap", "tol", 1), {}, 15,
                      False),
    "ring_family": (_f("ring_family"), (1.0, 2, [1.2], [0.0, 1.0]), {}, 6, False),
    # -- feedback flapping (the law, its runs and its linear theory)
    "FeedbackFlapping": (lambda o, *a, **k: FeedbackFlapping(*a, **k).amplitude(np.array([0.01]), np.array([0.0])),
                         (), {"k_p": 1.0, "k_d": 0.5, "k_phi": 0.0, "tau_s": 0.1, "u_max": 0.5}, 40, True),
    "smooth_step": (lambda o, *a: smooth_step(*a), ([0.0, 0.5, 2.0], 1.0), {}, 40, True),
    "feedback_runs": (lambda o, law, *a, **k: feedback.feedback_runs([(_o(o, "plat"), 1e-4)], _o(o, law), *a, **k),
                      ("law", 0.5), {"samples_per_period": 10}, 10, False),
    "feedback_lattice": (lambda o, lat, law, **k: feedback.feedback_lattice(_o(o, lat), _o(o, law), **k),
                         ("plat", "law"), {"tol": 1e-10}, 8, False),
    "transfer_parts": (lambda o, lat, *a, **k: feedback.transfer_parts(_o(o, lat), *a, **k), ("plat", 2, [0.5]),
                       {"n_harmonics": 2}, 8, False),
    "feedback_transfer": (lambda o, p, law, *a, **k: feedback.feedback_transfer(_o(o, p), _o(o, law), *a, **k),
                          ("parts", "law"), {}, 12, False),
    "beyond.feedback.stability_map": (lambda o, p, *a, **k: feedback.stability_map(_o(o, p), *a, **k),
                                      ("parts", [0.0, 0.5], [0.0, 1.0], [0.0]), {}, 12, False),
    "beyond.feedback.small_gain": (lambda o, p, law, **k: feedback.small_gain(_o(o, p), _o(o, law), **k),
                                   ("parts", "law"), {"step": 1e-4}, 10, False),
    "feedback_bloch": (lambda o, lat, law, *a, **k: rings.feedback_bloch(_o(o, lat), 3, _o(o, law), *a, **k),
                       ("plat", "law", [1.0], [0.5 + 0.5j]), {"n_harmonics": 2, "n_continuation": 1}, 8, False),
    "surge_chains": (lambda o, lat, p, law, *a, **k: feedback.surge_chains(_o(o, lat), _o(o, p), _o(o, law), *a, **k),
                     ("plat", "parts", "law", 1e-4, [3], 0.5), {"anchor": 2, "reach_fraction": 0.05, "fit_from": 2},
                     6, False),
    "cohesive_verdict": (lambda o, cs, p: feedback.cohesive_verdict(_o(o, cs), _o(o, p)), ("coh", "parts"), {}, 10,
                         False),
    "beyond.feedback.cohesive_size": (lambda o, lat, *a, **k: feedback.cohesive_size(_o(o, lat), *a, **k), ("plat", [0.0, 1.0], [0.0]),
                      {"n_members": 2, "t_end": 0.5, "noise": 1e-3, "epsilon": 1e-4}, 8, False),
})

# public callables covered through another entry (their object is what the entry builds or calls)
COVERED_BY = {
    "neutral_bloch": "feedback_bloch (a Brent search over q of its multipliers; tests/test_feedback.py)",
    "ring_closure": "passive_ring, bloch_spectrum, feedback_bloch and neutral_bloch in turn (the entries that fuzz "
                    "them; seconds per call; tests/test_feedback.py)",
    "Leader": "Leader.sample, Leader.earlier_time, Leader.U_fourier (built by solve_leader)",
    "WakeKernel": "ExponentialWake", "Outcome": "enum (SKIP)",
    "LimitFlapping": "limit_flapping (its only constructor, same arguments)",
    "RingSeparationFlapping": "ring_separation_flapping (its only constructor, same arguments)",
    "follower_runs": "perturbed_follower (it builds the callables V2 and the starts follower_runs integrates)",
    "ensemble_point": "FlappingNoise and simulate_batch (the pieces it combines; its ensembles are minutes)",
    "dop853": "leader_transient, perturbed_follower, two_flyer_stability (its callers validate t_span and y0; "
              "dop853 itself refuses rtol/atol outside RTOL_RANGE)",
    "periodic_collocation": "solve_leader (it validates the model, the flapping and rtol)",
    # the engines and their fixed-step kernels run on the Problem and tables simulate / the analyses build
    # from validated arguments (hot paths: no checks of their own by design)
    "collocation": "simulate", "chain_collocation": "simulate", "method_of_steps": "simulate",
    "ChebTrack": "simulate (collocation's track)", "Track": "simulate (the delay formulation's history)",
    "Problem": "simulate (it builds the Problem)", "ChainStack": "chain_run", "run_chains": "chain_run",
    "ChainControl": "chain_run (the chain engine's feedback hook)",
    "monodromy_rk4": "floquet_map, chain_stability", "rk4_steps": "floquet_map", "period_rk4": "passive_lattice",
    "delay_stencils": "delayed_stability", "delay_lookback": "delayed_stability", "delay_march": "delayed_runs",
    "delay_monodromy": "delayed_stability",
    "FourierRows": "separation_lattice, chain_run (rows of the Fourier coefficients they compute)",
    "hermite": "simulate, delayed_runs (the engines' dense output between steps)",
    "PeriodicTable": "simulate (the leader's and the flapping's tables)",
    "bracketed_newton": "equilibrium_spacings, emergent_orbit (root-finder kernels of callables; tests/test_roots.py)",
    "bracketed_newton_scalar": "Leader.earlier_time (the inversion of X_1)", "bracketed_secant": "equilibrium_spacings",
    "newton": "emergent_orbit, passive_ring, feedback_bloch",
    "newton_system": "emergent_orbit, passive_ring, passive_lattice, solve_leader (tests/test_roots.py: damping, lazy Jacobian)",
    "bloch_growth": "bloch_spectrum (the growth of a ring run's Bloch modes; the run comes from simulate)",
}

_CONTAINERS = """EquilibriumSpacings EquilibriumBranches EmergentOrbit Relaxation FloquetResult ChainStability FloquetMap
    BlockSweep ChainCriterion PerturbedRuns FollowerRuns StrategyComparison ConvergenceInN Goldilocks GoldilocksMap
    SignSelection ErrorOrders Lattice ChainRun WaveTransfer RingComparison DelayedStability DelayMap DelayedRuns
    NoiseOutcomes FormulationComparison ConvergenceStudy SweepResult RawRun Engine Check Finding ZeroTest Claim Plot
    PublishedFigure FeedbackRun CohesiveSize MeanInterval FeedbackLattice BranchSurvey HeterogeneousGrowth SeparationScan
    RingMargins TolerableDelay GapMargins NumberedTable BlochRun RingFamily FeedbackTransfer StabilityMap
    SmallGain RingClosure SurgeChains CohesiveVerdict FeedbackBloch NeutralBloch OperatorChecks TransferParts CriterionCheck PairCheck FormationComparison
    QuadraticCheck MassBound SteadyParts HarmonicsInGamma TreeCheck""".split()
_NO_ARGUMENTS = """revision source_hash output_dir apply_style figure_formats schematic Claims derived linearisation transfer
    expansion quasi_steady composite kinematics averaged follower leading_order first_order geometric_identity
    dimensional hill emergent printed""".split()
_PLOTS = """perturbed_gaps fleet_cohesion stability_maps delay_regions noise_curves
    tradeoff_fronts tradeoff_along_gap margin_price publish min_font_size legible_fonts""".split()

SKIP = {
    **{k: v for k, v in TOP_SKIP.items() if k not in CALLS},          # the edge-case table's containers
    **{k: "result container (fields only, nothing to refuse)" for k, _, _ in LAYER_CALLABLES
       if k.split(".")[-1] in _CONTAINERS},
    **{k: "takes no arguments (a derivation, a folder, the style, a revision hash)" for k, _, _ in LAYER_CALLABLES
       if k.split(".")[-1] in _NO_ARGUMENTS},
    **{n: "draws or measures a figure from result objects (plotting layer)" for n in _PLOTS},
    "plotting.plots.fleet_flapping": "draws the fleet-flapping figure from a FleetFlapping (plotting layer)",
    "IntegrationError": "exception class", "NotConverged": "exception class",
    "progress": "wraps an iterable in a progress bar (tqdm's own arguments)",
    "equation": "typesets a SymPy expression for the prose (the chapters pass their derivations)",
    "provenance": "writes the figure's provenance from the chapter's functions and parameters",
    "public_name": "names a package object for the API page (any object: its module and name)",
    "documented_name": "names a package object for the API page (any object: its module and name)",
    "register_engine": "adds an engine to the registry (a module-level side effect; tests/test_engines.py)",
    "sweep": "runs a user function over a grid in worker processes (tests/test_sweep.py)",
    "load_sweep": "reads a sweep's cache folder (tests/test_build_cache.py: corrupt files are recomputed)",
    "fleet_ensembles": "ensembles of fleet runs; minutes per call",
    "claim": "decorator registering an errata check",
    "run": "runs one registered errata check (seconds to minutes; keys come from registry())",
    "all_checks": "every errata check of the book; minutes",
    "is_zero": "zero test of a SymPy expression (tests/test_errata.py)",
    "sample": "random points for is_zero from a SymPy symbol set",
    "headline": "the errata page's headline from the checks' records", "tex": "typesets a SymPy expression for the errata",
    "num": "formats a check's computed number for the errata prose", "nums": "formats computed numbers for the errata prose",
    "cnum": "formats a check's computed complex number for the errata prose",
    **{n: "breaks the errata's long TeX formulas over aligned rows (tests/test_errata_page_writer.py)"
       for n in ("broken", "visible_length")},
    **{n: "ensembles of chain runs over branches, fleets or a (gamma, chi) map; minutes per call"
       for n in ("branch_survey", "beyond.passive.heterogeneous_growth")},
    "operator_checks": "three checks of the delayed monodromy operator (reference solves, convergence in the delay and in "
                       "the steps, nonlinear runs); minutes per call",
    "matched_noise": "ensembles of separation-preserving noisy runs, one per passive ensemble; minutes per call",
    "map_differences": "compares the result containers of stability_maps (FloquetMap, GoldilocksMap) with one another",
    **{n: "writes the errata and index pages' Markdown from Check records (tests/test_errata_page_writer.py)"
       for n in ("Entries", "counts", "findings", "other_errors", "anchor", "errata_link", "verdict_counts")},
    **{n: "typesets the errata's ASCII mathematics and TeX statements as Markdown (tests/test_paper.py)"
       for n in ("plain", "prose_math", "inline_or_display")},
}
# every callable of the plotting layer draws or tabulates result objects (number() excepted, fuzzed above);
# a callable without parameters has nothing to refuse
SKIP.update({k: "draws or tabulates result objects (plotting layer)" for k, m, _ in LAYER_CALLABLES
             if m.startswith("flapping_formations.plotting") and k not in CALLS and k not in SKIP})
SKIP.update({k: "takes no arguments" for k, _, o in LAYER_CALLABLES if k not in CALLS and k not in SKIP
             and not inspect.isclass(o) and _no_parameters(o)})



FORBIDDEN_MESSAGES = ("could not be broadcast", "setting an array element", "could not convert", "invalid literal",
                      "truth value of an array", "object arrays are not supported", "maximum recursion")


class _TooSlow(Exception):
    pass


def _alarm(signum, frame):
    raise _TooSlow()


def _target(call_name):
    """The object an entry calls: a public name, ``Class.method`` or ``layer.module.name``."""
    keyed = {k: o for k, _, o in LAYER_CALLABLES}
    if call_name in keyed:
        return keyed[call_name]
    head, _, base = call_name.partition(".")
    obj = PUBLIC.get(head, keyed.get(head))
    return getattr(obj, base, obj) if base else obj


def _names(call_name):
    target = _target(call_name)
    try:
        params = set(inspect.signature(target).parameters)
    except (TypeError, ValueError):
        params = set()
    return params


def test_every_public_callable_is_fuzzed():
    missing = sorted({f"{k} ({m})" for k, m, _ in LAYER_CALLABLES if k not in CALLS and k not in SKIP
                      and k not in COVERED_BY})
    assert not missing, (f"public callables without a fuzz entry (add to CALLS, to COVERED_BY naming the entry that "
                         f"exercises it, or to SKIP with a reason): {missing}")
    assert not set(CALLS) & set(SKIP) and not set(CALLS) & set(COVERED_BY)
    keys = {k for k, _, _ in LAYER_CALLABLES}
    stale = [k for k in CALLS if k not in keys and k.split(".")[0] not in keys and k != "asymptotics"]
    assert not stale, f"CALLS entries naming no public callable: {stale}"


def _check(name, call, objs, args, kwargs, label):
    # the limit is on this process's processor time (ITIMER_PROF), not the wall clock: a loaded
    # machine (the book building beside two test workers) slows a call's wall time, not its work
    old = signal.signal(signal.SIGPROF, _alarm)
    signal.setitimer(signal.ITIMER_PROF, CALL_SECONDS)
    try:
        result = call(objs, *args, **kwargs)
    except _TooSlow:
        pytest.fail(f"{name}{label}: took more than {CALL_SECONDS:g} s of processor time")
    except ValueError as e:
        msg = str(e)
        assert not any(m in msg for m in FORBIDDEN_MESSAGES), f"{name}{label}: unclear ValueError: {msg}"
        words = _names(name) | set(kwargs) | {"gamma", "chi", "d", "n_flyers", "sigma", "signs", "flapping", "leader",
                                             "lattice", "state", "sep", "label", "t", "x", "mask", "k_max", "n",
                                             "seeds", "eta", "values", "coefficients", "n_samples"}
        assert any(w in msg for w in words), f"{name}{label}: ValueError names no argument: {msg}"
        return
    except TypeError as e:
        msg = str(e)
        words = _names(name) | set(kwargs)
        assert any(f"{w}" in msg for w in words) and "positional argument" not in msg, \
            f"{name}{label}: TypeError naming no argument: {msg}"
        return
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)
    bad = finite_everywhere(result, allow=SENTINEL_NAN.get(name, ()))
    assert not bad, f"{name}{label} returned non-finite values at {bad[:5]}"


def _stability_S(sigma, d, chi):
    """S = sigma [cos 2 pi d + 2 pi chi sin 2 pi d] typed from the paper (the fuzz checks the argument
    handling of stability_criterion, not SymPy's derivation, which costs ~20 s and is tested elsewhere)."""
    return sigma * (np.cos(2 * np.pi * d) + 2 * np.pi * chi * np.sin(2 * np.pi * d))


@pytest.fixture
def no_slow_derivation(monkeypatch):
    import flapping_formations.symbolic as sym
    real = sym.numeric
    monkeypatch.setattr(sym, "numeric", lambda name: _stability_S if name == "stability_S" else real(name))


@pytest.mark.parametrize("name", sorted(CALLS))
def test_bad_arguments_are_refused_clearly(objs, no_slow_derivation, name):
    call, args, kwargs, examples, cheap = CALLS[name]
    slots = [("arg", i) for i in range(len(args))] + [("kw", k) for k in kwargs]
    pool = BAD + (MODERATE if cheap else [])
    if not slots:
        return
    values = st.sampled_from(range(len(pool))).map(lambda i: pool[i])

    @settings(derandomize=True, max_examples=examples, deadline=None, database=None,
              suppress_health_check=list(HealthCheck), print_blob=False,
              phases=[Phase.explicit, Phase.generate])          # no shrinking: the first failure is reported
    @given(picks=st.lists(st.tuples(st.sampled_from(range(len(slots))), values), min_size=1, max_size=2))
    def run(picks):
        a, k = list(args), dict(kwargs)
        for slot, value in picks:
            kind, key = slots[slot]
            if kind == "arg":
                a[key] = value
            else:
                k[key] = value
        label = f"(*{a!r}, **{k!r})"
        _check(name, call, objs, a, k, label)

    run()
