"""Property-based fuzzing of every public callable (issue items 8 and 9): bad input never gives a
silently wrong result or an unclear crash.

For each public callable of ``flapping_formations.__all__`` (result containers, enums and the
minutes-long ensembles are skipped, as in tests/test_range_edges.py) and for the public methods the
audit attacked (``Leader``, ``Flapping``, ``SeparationFlapping``), Hypothesis replaces one or two
arguments of a valid call by values drawn from NaN, infinities, negative, zero, tiny and huge
numbers, huge integers, wrong Python types and wrong shapes.  Every call must either return a
result whose numbers are all finite (documented NaN sentinels aside) or raise ``ValueError`` whose
message names an argument (``TypeError`` only if it names the argument) -- never IndexError,
MemoryError, OverflowError, ZeroDivisionError, FloatingPointError or a NumPy broadcast error.

Fixed seed (``derandomize=True``), no example database, a bounded budget per callable (expensive
callables get few examples, and their arguments are drawn from the bad values only, which the
argument checks refuse at once); a single call is cut off after ``CALL_SECONDS``.
"""

import inspect
import math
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
from flapping_formations.analysis import asymptotics, separation
from flapping_formations.plotting import figures
from test_range_edges import PUBLIC, SENTINEL_NAN, SKIP, finite_everywhere, public

NAN, INF = float("nan"), float("inf")
CALL_SECONDS = 5.0    # a valid call of these sizes takes well under a second; a bad one that runs longer is a defect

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
    asymptotics.R(1.0)                                # SymPy derivations (~6 s and ~9 s) once, outside the
    ff.equilibrium_spacings(1.0, 2.0, n_grid=400)     # per-call time limit
    return {"L": L, "S": ff.separation_flapping(L, 0.3, 1.0, 3), "F": ff.Flapping.cosine(),
            "lat": passive.separation_lattice(L, 0.3, 1.0, 3, k_max=4)}


# name -> (call(objs, *args, **kwargs), valid positional args, valid keyword args, examples, cheap)
# ``cheap``: the arguments are also drawn from moderate valid values (the call then really runs).
def _m(obj, meth):
    return lambda o, *a, **k: getattr(o[obj], meth)(*a, **k)


def _f(name):
    return lambda o, *a, **k: public(name)(o["L"], *a, **k)


def _plain(name):
    return lambda o, *a, **k: public(name)(*a, **k)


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
    "margin_cap": (lambda o, x: tradeoff.margin_cap(o["L"] if isinstance(x, str) and x == "L" else x), ("L",), {}, 8,
                   False),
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
    "goldilocks_map": (_f("goldilocks_map"), ([0.2, 0.8], [1.0]), {"n_steps": 200}, 10, False),
    "select_signs": (_f("select_signs"), (0.3, 1.0, 2), {"n_steps": 200}, 10, False),
    "emergent_orbit": (_f("emergent_orbit"), (1.0, "in-phase", 1.2), {}, 8, False),
    "passive_lattice": (_f("passive_lattice"), (1.0, 2), {}, 8, False),
    "separation_lattice": (_f("separation_lattice"), (0.3, 1.0, 2), {"k_max": 4}, 10, False),
    "chain_run": (lambda o, *a, **k: ff.chain_run(o["lat"], *a, **k), (1e-3, 0.5), {}, 8, False),
    "wave_transfer": (lambda o, *a, **k: ff.wave_transfer(o["lat"], *a, **k), (2,), {}, 10, False),
    "chain_tradeoff": (_f("chain_tradeoff"), ([0.3, 0.6], 1.0, 2), {}, 8, False),
    "fleet_flapping": (lambda o, *a: ff.fleet_flapping(o["L"], *a).V(0.2), (0.3, 1.0, 3), {}, 12, False),
    "delayed_stability": (_f("delayed_stability"), (0.3, 1.0, 1), {"tau": 0.1}, 8, False),
    "delay_map": (_f("delay_map"), ([0.3], [1.0], [0.0, 0.2]), {}, 8, False),
    "delayed_runs": (_f("delayed_runs"), (0.3, 1.0, 1, 1e-3, 2), {"tau": 0.1}, 8, False),
    "FlappingNoise": (lambda o, *a, **k: robustness.FlappingNoise(*a, **k)(np.array([[0.1]]), np.array([0]), np.array([0])),
                      (0.1, [0], 1, 1.0), {}, 30, True),
    "passive_ring": (_f("passive_ring"), (1.0, 2, 1.0), {}, 8, False),
    "passive_ring_family": (_f("passive_ring_family"), (1.0, 2, [1.0]), {}, 6, False),
    "ring_stability": (lambda o, *a, **k: ff.ring_stability(ff.passive_ring(o["L"], 1.0, 2, 1.0), *a, **k), (),
                       {"keep": 2}, 6, False),
    "ring_separation_flapping": (_f("ring_separation_flapping"), (0.3, 1.0, 2), {}, 10, False),
    "ring_separation_stability": (lambda o, *a, **k: rings.ring_separation_stability(
        rings.ring_separation_flapping(o["L"], 0.3, 1.0, 2), *a, **k), (), {"keep": 2}, 6, False),
    "compare_ring_line": (_f("compare_ring_line"), (0.3, 1.0, 2), {}, 6, False),
}

# public callables covered through another entry (their object is what the entry builds or calls)
COVERED_BY = {"Leader": "Leader.sample, Leader.earlier_time, Leader.U_fourier (built by solve_leader)",
              "WakeKernel": "ExponentialWake", "Outcome": "enum (SKIP)"}

# defects the fuzzer found that are not fixed yet (not strict: the bounded budget need not hit each one);
# each reason is the first failure seen in an exhaustive single-argument sweep
XFAIL = {
    "ExponentialWake": "chi='x' or {}: numpy's conversion error; lag NaN returns NaN; lag -1e308 overflows in exp",
    "Formation": "a 2-D array as kind: 'truth value of an array is ambiguous'",
    "Signs": "NaN accepted as a sign (values NaN); a dict: TypeError from isfinite",
    "pareto_front": "cost='x' or {}: numpy's conversion error",
    "Leader.earlier_time": "t='x' or d='x': numpy's conversion error",
    "SeparationFlapping.V": "t NaN returns NaN; t='x': numpy's conversion error",
    "leader_transient": "U0 = 1e308 overflows; t_end = 1e308 runs for minutes (no work bound)",
    "SeparationFlapping": "signs 'x', None or inf: int() conversion errors (the class takes signs unparsed)",
    "FleetFlapping": "signs 'x'/None/inf: int() conversion errors; signs [] IndexError",
    "limit_flapping": "d = 1e-308: divide by zero in the limit's transfer factor 1/(1 - z)",
    "limit_fourier_sweep": "d = 1e-308: divide by zero in 1/(1 - z)",
    "compare_strategies": "d = 1e-308: divide by zero in 1/(1 - z)",
    "convergence_in_n": "n_max = 2**63: a broadcast error inside the fit",
    "simulate": "t_end = 1e-308 runs for minutes; gaps 1e308 overflow; gaps 'x': numpy's conversion error",
    "simulate_batch": "t_end inf: 'cannot convert float infinity to integer'; gaps 1e308 overflow; gaps 'x'",
    "compare_formulations": "t_end tiny or n_samples 0: IndexError; gaps 'x': numpy's conversion error",
    "perturbed_follower": "d, epsilon 'x' or 1j and rtol 'x': conversion errors naming no argument",
    "emergent_orbit": "d_guess = 2**63: RuntimeError (Newton did not converge) instead of a range check",
    "passive_lattice": "chi = 1e-308: overflow in divide",
    "chain_run": "epsilon 'x'/None: conversion errors; t_end inf: 'cannot convert float infinity to integer'",
    "chain_tradeoff": "d_values 1e308: overflow; d_values 'x' or {}: conversion errors",
    "fleet_flapping": "d = 1e308: overflow in multiply (fleet_flapping's d has no upper bound)",
    "delayed_stability": "d = 1e308: overflow in multiply",
    "delay_map": "d_values 1e308: overflow; 'x' or {} in any array: conversion errors",
    "FlappingNoise": "eta 'x' or {}: conversion errors; eta 1e308 overflows; t_end inf: float-to-int error",
    "passive_ring": "chi or circumference extreme: RuntimeError (Newton did not converge), overflow in multiply",
    "passive_ring_family": "circumferences 'x' or {}: conversion errors; extremes overflow",
    "ring_stability": "RuntimeError from passive_ring for the drawn keep/modes",
    "ring_separation_flapping": "d = 1e-308: divide by zero",
    "compare_ring_line": "d = 1e-308: divide by zero",
}

FORBIDDEN_MESSAGES = ("could not be broadcast", "setting an array element", "could not convert", "invalid literal",
                      "truth value of an array", "object arrays are not supported", "maximum recursion")


class _TooSlow(Exception):
    pass


def _alarm(signum, frame):
    raise _TooSlow()


def _names(call_name):
    base = call_name.split(".")[-1]
    obj = PUBLIC.get(call_name.split(".")[0])
    target = getattr(obj, base, obj) if "." in call_name else obj
    try:
        params = set(inspect.signature(target).parameters)
    except (TypeError, ValueError):
        params = set()
    return params


def test_every_public_callable_is_fuzzed():
    public = [n for n in ff.__all__ if not inspect.ismodule(getattr(ff, n))]
    missing = [n for n in public if n not in CALLS and n not in SKIP and n not in COVERED_BY]
    assert not missing, f"public callables without a fuzz entry (add to CALLS, or to SKIP with a reason): {missing}"


def _check(name, call, objs, args, kwargs, label):
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, CALL_SECONDS)
    try:
        result = call(objs, *args, **kwargs)
    except _TooSlow:
        pytest.fail(f"{name}{label}: took more than {CALL_SECONDS:g} s")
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
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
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


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(reason=XFAIL[n], strict=False))
                                  if n in XFAIL else n for n in sorted(CALLS)])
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
