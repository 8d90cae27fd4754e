"""Bad input to the public functions: a ValueError that names the argument and the allowed values."""

import numpy as np
import pytest

import flapping_formations as ff
from flapping_formations.analysis import equilibria, floquet, perturbed, separation, strategies
from flapping_formations.solvers.batch import simulate_batch
from flapping_formations.model.equations import ExponentialWake, Model
from flapping_formations.model.signs import parse_sigma, parse_signs


@pytest.fixture(scope="module")
def L():
    return ff.solve_leader(1.0)


@pytest.fixture(scope="module")
def sep(L):
    return ff.separation_flapping(L, 0.3, 1.0, 3)


NAN = float("nan")
CASES = [
    # model layer
    ("Model gamma", lambda L, S: Model(gamma=-1.0), r"gamma must lie in \[0.001, 10000\]"),
    ("Model gamma nan", lambda L, S: Model(gamma=NAN), r"gamma must lie in"),
    ("Model per-flyer gamma", lambda L, S: Model(gamma=[1.0, 0.0]), r"gamma\[1\] must lie in"),
    ("Model beta", lambda L, S: Model(beta=5.0), r"beta must lie in \[1, 4\]"),
    ("Model wake", lambda L, S: Model(wake=3), r"wake must be a WakeKernel subclass"),
    ("kernel chi", lambda L, S: ExponentialWake(0.0), r"chi must be finite and in \[0.01, 1e\+08\]; got 0.0"),
    ("gammas length", lambda L, S: Model(gamma=[1.0, 2.0]).gammas(3), r"n_flyers = 3 contradicts"),
    ("gamma_of", lambda L, S: Model(gamma=[1.0, 2.0]).gamma_of(3), r"n must lie in \[1, 2\]"),
    # signs
    ("sigma 1.7", lambda L, S: parse_sigma(1.7), r"sigma must be \+1, -1, '\+', '-', 'in-phase' or 'out-of-phase'"),
    ("sigma True", lambda L, S: parse_sigma(True), r"sigma must be"),
    ("sigma word", lambda L, S: parse_sigma("up"), r"sigma must be"),
    ("signs word", lambda L, S: parse_signs("sideways", 3), r"signs must be 'in-phase', 'out-of-phase'"),
    ("signs length", lambda L, S: parse_signs([1, -1], 3), r"signs must have length n_flyers = 3"),
    ("signs value", lambda L, S: parse_signs([1, 2, 1], 3), r"signs must contain only \+1 and -1"),
    ("signs leader", lambda L, S: parse_signs("-+", 2), r"signs\[0\] is the leader's sigma_1 and must be \+1"),
    # leader
    ("solve_leader gamma", lambda L, S: ff.solve_leader(0.0), r"gamma must lie in \[0.001, 10000\]"),
    ("solve_leader None", lambda L, S: ff.solve_leader(None), r"gamma must be a Model, a float in"),
    ("solve_leader beta", lambda L, S: ff.solve_leader(1.0, beta=0.5), r"beta must lie in \[1, 4\]"),
    ("solve_leader beta vs model", lambda L, S: ff.solve_leader(Model(), beta=2.0), r"beta = 2.0 contradicts"),
    ("solve_leader rtol", lambda L, S: ff.solve_leader(1.0, rtol=1.0), r"rtol must lie in \[1e-15, 0.0001\]"),
    ("solve_leader flapping", lambda L, S: ff.solve_leader(1.0, "cos"), r"flapping must be None, a Flapping"),
    ("leader_transient U0", lambda L, S: ff.leader_transient(1.0, -1.0, 1.0), r"U0 must be finite and positive"),
    ("leader_transient t_end", lambda L, S: ff.leader_transient(1.0, 1.0, 0.0), r"t_end must lie in \[1e-06, 10000\]; got 0.0"),
    ("earlier_time d", lambda L, S: L.earlier_time(0.0, -0.1), r"d must be finite and in \[0, inf\); got -0.1"),
    # separation-preserving flapping
    ("separation leader", lambda L, S: ff.separation_flapping("L", 0.3, 1.0, 3), r"leader must be a Leader"),
    ("separation d", lambda L, S: ff.separation_flapping(L, 0.0, 1.0, 3), r"d must lie in \[1e-06, 10000\]; got 0.0"),
    ("separation chi", lambda L, S: ff.separation_flapping(L, 0.3, NAN, 3), r"chi must lie in \[0.01, 1e\+08\]; got nan"),
    ("separation n_flyers", lambda L, S: ff.separation_flapping(L, 0.3, 1.0, 0), r"n_flyers must lie in \[1, 1000000\]"),
    ("separation heavier follower", lambda L, S: ff.separation_flapping(ff.solve_leader([2.0, 1.0]), 0.3, 1.0, 2),
     r"gamma\[1\] = 1 \(flyer 2\) is below 2, .* heavier than the leader has no real separation-preserving"),
    ("limit unequal gamma", lambda L, S: ff.limit_flapping(ff.solve_leader([1.0, 2.0]), 0.3, 1.0),
     r"needs one gamma for every flyer"),
    ("limit signs", lambda L, S: ff.limit_flapping(L, 0.3, 1.0, [1, 1]), r"signs 'in-phase' or 'out-of-phase'"),
    ("fourier k_max", lambda L, S: S.fourier(-1), r"k_max must lie in \[0, 65536\]"),
    ("limit_fourier_sweep d", lambda L, S: ff.limit_fourier_sweep(L, [-0.1], 1.0), r"d_values must be finite and in \[1e-06, 10000\]; got \[-0.1\]"),
    ("convergence_in_n n_max", lambda L, S: separation.convergence_in_n(L, 0.3, 1.0, n_max=2), r"n_max must lie in \[3, 1000000\]; got 2"),
    ("convergence_in_n signs", lambda L, S: separation.convergence_in_n(L, 0.3, 1.0, signs="+"), r"signs must be 'in-phase' or"),
    ("intervals endpoints", lambda L, S: separation.intervals_where([0.0, 1.0], [True, False], endpoints="ends"),
     r"endpoints must be 'midpoints' or 'samples'"),
    ("intervals shape", lambda L, S: separation.intervals_where([0.0, 1.0], [True]), r"x and mask must be 1-D"),
    # simulate
    ("simulate leader", lambda L, S: ff.simulate("L", S, 3, 1.0), r"leader must be a Leader"),
    ("simulate n_flyers", lambda L, S: ff.simulate(L, ff.Flapping.cosine(), 1, 1.0), r"n_flyers must lie in \[2, inf\]"),
    ("simulate n_flyers missing", lambda L, S: ff.simulate(L, ff.Flapping.cosine(), t_end=1.0), r"n_flyers is required"),
    ("simulate t_end missing", lambda L, S: ff.simulate(L, S), r"t_end is required"),
    ("simulate t_end", lambda L, S: ff.simulate(L, S, 3, -1.0), r"t_end must lie in \[1e-06, 10000\]; got -1.0"),
    ("simulate formulation", lambda L, S: ff.simulate(L, S, 3, 1.0, formulation="rk4"), r"formulation must be one of"),
    ("simulate formation", lambda L, S: ff.simulate(L, S, 3, 1.0, formation="star"), r"formation must be 'line' or 'ring'"),
    ("simulate chi contradicts", lambda L, S: ff.simulate(L, S, 3, 1.0, chi=2.0), r"chi = 2.0 contradicts the SeparationFlapping"),
    ("simulate gaps", lambda L, S: ff.simulate(L, S, 3, 1.0, gaps=[0.3, -0.3]), r"gaps must be finite and in \(0, 10000\]; got \[0.3, -0.3\]"),
    ("simulate flapping count", lambda L, S: ff.simulate(L, [np.cos] * 3, 3, 1.0),
     r"flapping must give one callable per follower, i.e. n_flyers - 1 = 2; got 3"),
    ("simulate flapping item", lambda L, S: ff.simulate(L, [np.cos, 2.0], 3, 1.0),
     r"flapping\[1\] \(flyer 3\) must be a callable; got 2.0"),
    ("simulate ring flapping item", lambda L, S: ff.simulate(L, [np.cos, np.cos, "x"], 3, 1.0, formation="ring"),
     r"flapping\[2\] \(flyer 3\) must be a callable; got 'x'"),
    ("batch flapping count", lambda L, S: simulate_batch(L, [ff.Flapping.cosine()] * 3, 3, 1.0),
     r"flapping must give one Flapping per follower, i.e. n_flyers - 1 = 2; got 3"),
    ("batch flapping item", lambda L, S: simulate_batch(L, [ff.Flapping.cosine(), np.cos], 3, 1.0),
     r"flapping\[1\] \(flyer 3\) must be a Flapping; got <ufunc 'cos'>"),
    ("batch flapping kind", lambda L, S: simulate_batch(L, np.cos, 3, 1.0),
     r"flapping must be a Flapping \(shared by every follower\), a sequence of n_flyers - 1 Flapping objects"),
    ("simulate work bound", lambda L, S: ff.simulate(L, ff.separation_flapping(L, 0.3, 1.0, 30), 30, 1e4), r"t_end \* n_flyers must be <= 200000 flyer-periods"),
    ("perturbed work bound", lambda L, S: perturbed.perturbed_follower(L, 0.3, 1.0, 1, 1e-3, 1e4, n_out=10**4),
     r"n_out \* t_end \* \(number of runs\) must be <= 5e\+07"),
    ("simulate tiny gap", lambda L, S: ff.simulate(L, S, 3, 1.0, gaps=[0.3, 1e-9]), r"gaps must be >= 1e-06"),
    ("simulate gaps length", lambda L, S: ff.simulate(L, S, 3, 1.0, gaps=[0.3]), r"gaps must be a scalar or have length"),
    ("simulate U0", lambda L, S: ff.simulate(L, S, 3, 1.0, U0=0.0), r"U0 must be finite and in \(0, 1000\]; got 0.0"),
    ("simulate rtol", lambda L, S: ff.simulate(L, S, 3, 1.0, rtol=1e-20), r"rtol must lie in \[1e-13, 0.001\]"),
    ("simulate d_break", lambda L, S: ff.simulate(L, S, 3, 1.0, d_break=0.1), r"d_break must exceed every initial gap"),
    ("simulate too many flyers", lambda L, S: ff.simulate(L, S, 4, 1.0), r"needs at least 4"),
    ("simulate per-flyer gamma", lambda L, S: ff.simulate(ff.solve_leader([1.0, 1.0]), ff.Flapping.cosine(), 3, 1.0),
     r"n_flyers = 3 contradicts"),
    # Floquet
    ("two_flyer leader", lambda L, S: floquet.two_flyer_stability(None, 0.3, 1.0, 1), r"leader must be a Leader"),
    ("two_flyer d", lambda L, S: floquet.two_flyer_stability(L, -0.3, 1.0, 1), r"d must lie in \[1e-06, 10000\]; got -0.3"),
    ("two_flyer sigma", lambda L, S: floquet.two_flyer_stability(L, 0.3, 1.0, 0.5), r"sigma must be \+1, -1"),
    ("two_flyer rtol", lambda L, S: floquet.two_flyer_stability(L, 0.3, 1.0, 1, rtol=0.1), r"rtol must lie in"),
    ("floquet_map d", lambda L, S: floquet.floquet_map(L, [], [1.0]), r"d_values must be a non-empty 1-D array \(or a scalar\) of values in \[1e-06, 10000\]; got shape \(0,\)"),
    ("floquet_map chi", lambda L, S: floquet.floquet_map(L, [0.3], [np.inf]), r"chi_values must be finite and in \[0.01, 1e\+08\]; got \[inf\]"),
    ("floquet_map signs", lambda L, S: floquet.floquet_map(L, [0.3], [1.0], signs=(2,)), r"signs must be \+1, -1"),
    ("floquet_map n_steps", lambda L, S: floquet.floquet_map(L, [0.3], [1.0], n_steps=2), r"n_steps must lie in \[8, 1000000\]"),
    ("chain_stability n_flyers", lambda L, S: floquet.chain_stability(L, 0.3, 1.0, 1), r"n_flyers must lie in \[2, inf\]"),
    ("chain_stability tol", lambda L, S: floquet.chain_stability(L, 0.3, 1.0, 3, tol=0.0), r"tol must lie in"),
    ("chain_stability signs", lambda L, S: floquet.chain_stability(L, 0.3, 1.0, 3, "+"), r"signs must have length"),
    ("block_sweep n", lambda L, S: floquet.block_sweep(L, [0.3], 1.0, 1), r"n must lie in \[2, inf\]"),
    ("chain_criterion chi", lambda L, S: floquet.chain_criterion(L, 0.3, -1.0, 3), r"chi must lie in \[0.01, 1e\+08\]; got -1.0"),
    ("block_coefficient sigma", lambda L, S: floquet.block_coefficient(L, 0.0, 0.3, 1.0, 3, L.flapping, L.flapping.derivative),
     r"sigma must be"),
    # perturbed runs
    ("perturbed epsilon 0", lambda L, S: perturbed.perturbed_follower(L, 0.3, 1.0, 1, 0.0, 1.0), r"epsilon must satisfy 0 < \|epsilon\| < d"),
    ("perturbed sigma", lambda L, S: perturbed.perturbed_follower(L, 0.3, 1.0, 1.7, 1e-3, 1.0), r"sigma must be"),
    ("perturbed n_out", lambda L, S: perturbed.perturbed_follower(L, 0.3, 1.0, 1, 1e-3, 1.0, n_out=0), r"n_out must lie in \[4, inf\]"),
    ("perturbed d_break", lambda L, S: perturbed.perturbed_follower(L, 0.3, 1.0, 1, 1e-3, 1.0, d_break=0.2), r"d_break must exceed"),
    # strategies
    ("goldilocks d", lambda L, S: strategies.goldilocks_zones(L, [0.0], 1.0), r"d_values must be finite and in \[1e-06, 10000\]; got \[0.0\]"),
    ("goldilocks n", lambda L, S: strategies.goldilocks_zones(L, [0.3], 1.0, 5), r"n must be 2 \(a pair\) or None"),
    ("goldilocks_map chi", lambda L, S: strategies.goldilocks_map(L, [0.3], [0.0]), r"chi_values must be finite and in \[0.01, 1e\+08\]; got \[0.0\]"),
    ("select_signs n_flyers", lambda L, S: strategies.select_signs(L, 0.3, 1.0, 1.5), r"n_flyers must be an integer"),
    # equilibria
    ("equilibrium_spacings phase", lambda L, S: equilibria.equilibrium_spacings(1.0, 2.0, "sideways"), r"phase must be 'in-phase' or"),
    ("equilibrium_spacings d_max", lambda L, S: equilibria.equilibrium_spacings(1.0, -2.0), r"d_max must be finite and positive"),
    ("equilibrium_branches chi", lambda L, S: equilibria.equilibrium_branches([], 2.0), r"chi_values must be a non-empty 1-D array \(or a scalar\) of values in \[0.01, 1e\+08\]; got shape \(0,\)"),
    ("emergent_orbit d_guess", lambda L, S: equilibria.emergent_orbit(L, 1.0, "in-phase", None), r"d_guess must be a real number in \[1e-06, 10000\], got None"),
    ("emergent_relaxation phase", lambda L, S: equilibria.emergent_relaxation(L, 1.0, 1, 1.2, 2.0), r"phase must be 'in-phase' or"),
    # parameters
    ("DimensionalParameters", lambda L, S: ff.DimensionalParameters(mass=0.0), r"mass must be finite and positive"),
]


@pytest.mark.parametrize("call, match", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_names_the_argument(L, sep, call, match):
    with pytest.raises(ValueError, match=match):
        call(L, sep)


def test_table_is_large():
    assert len(CASES) >= 40


def _time_methods(L):
    """Public methods that take times ``t`` on objects whose wake kernel is unchecked (their lags are
    ``t - s`` with ``s`` an earlier time): the times themselves are checked at the method's door."""
    from flapping_formations.analysis.fleet_flapping import FleetFlapping
    S = ff.separation_flapping(L, 0.3, 1.0, 3)
    F = FleetFlapping(ff.solve_leader(Model(gamma=[1.0, 1.5, 2.0])), 0.35, 1.0, [1, 1, 1])
    lim = separation.limit_flapping(L, 0.3, 1.0, "in-phase")
    ring = ff.passive_ring(L, 1.0, 6, 6 * 0.7)
    return {"SeparationFlapping.V": S.V, "SeparationFlapping.V_recursive": S.V_recursive,
            "SeparationFlapping.derivative": S.derivative, "FleetFlapping.V": F.V,
            "FleetFlapping.V_recursive": F.V_recursive, "FleetFlapping.derivative": F.derivative,
            "LimitFlapping.residual": lim.residual, "RingState.coefficients": ring.coefficients}


@pytest.mark.parametrize("t", [NAN, [0.1, float("inf")], -1e9, "a"], ids=["nan", "inf", "-1e9", "text"])
def test_times_reaching_an_unchecked_kernel_are_refused_by_name(L, t):
    for name, method in _time_methods(L).items():
        with pytest.raises(ValueError, match=r"t must be (finite and in|real numbers in) \[-1e\+06, 1e\+06\]"):
            method(t)
        assert np.all(np.isfinite(method(np.linspace(0.0, 1.0, 5)))), name   # and good times work
