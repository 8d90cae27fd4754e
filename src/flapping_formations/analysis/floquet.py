r"""Floquet analysis of separation-preserving flapping: a follower's linear block and its multipliers.

Linearisation
-------------
Follower :math:`n` flaps with its separation-preserving :math:`V_n` and is displaced by
:math:`x` from the constant-gap state :math:`X_n=X_1-(n-1)d` (upstream flyers unperturbed).
The model (:class:`~flapping_formations.model.equations.Model`) gives the block

.. math::  &\dot x=u,\qquad \dot u=\gamma\big(F_n(t)\,x-c(t)\,u\big),\qquad c=D'(U_1(t)),\\
           &F_n=-T'(\sigma_nV_1(t))\,\frac{V_{n-1}'(t_2)K(t-t_2)-V_{n-1}(t_2)K'(t-t_2)}{U_1(t_2)},

which for the paper's laws is :math:`F_n=-\frac{4\sigma_nV_1(t)}{U_1(t_2)}[V_{n-1}'(t_2)+V_{n-1}(t_2)/\chi]e^{-(t-t_2)/\chi}`,
:math:`c=\tfrac32\sqrt{U_1}` (derived in :mod:`flapping_formations.symbolic.stability`).  The
coefficients have period 1; the Floquet multipliers are the eigenvalues of the monodromy
matrix over one period and the constant-gap state is stable when both lie inside the unit
circle.  For a chain the linearisation is block lower-triangular (flyer :math:`n` feels
:math:`x_{n-1}` only through a forcing term), so the chain is stable iff every follower's own
block is.

Monodromies in bulk
-------------------
:func:`floquet_map` integrates thousands of monodromies at once with classical RK4 on a
fixed grid, after evaluating :math:`t_2` on the grid once; :func:`two_flyer_stability`
uses the adaptive Dormand-Prince engine (:func:`~flapping_formations.solvers.ode.dop853`) at tight tolerance for a single point (the tests compare the two).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics.validate import broadcast_shape, check_work, grid, in_range, positive_int, real_array, times
from ..numerics.neutral import EIGEN_BAND, NEUTRAL_BAND, below_one, verdict  # noqa: F401 (public here too)
from ..model.laws import CHI_RANGE, check_chi, check_gap, check_gaps, leader_at
from .separation import separation_flapping
from ..model.signs import parse_sigma, parse_signs, sign_string
from ..model.leader import LagSpline, Leader
from ..solvers.fixed_step import default_steps, monodromy_rk4, rk4_steps
from ..solvers.ode import dop853

__all__ = ["FloquetResult", "ChainStability", "FloquetMap", "BlockSweep", "ChainCriterion", "two_flyer_stability",
           "chain_stability", "floquet_map", "stability_criterion", "block_coefficient", "block_sweep",
           "chain_criterion", "floquet_multipliers", "check_leader", "default_steps", "last_block_max_abs", "lag_grid"]


def check_leader(leader) -> Leader:
    """``leader`` if it is a :class:`~flapping_formations.Leader`, else ``ValueError``."""
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    return leader


def _equal_flyers(leader: Leader, what: str) -> None:
    """The blocks linearise about B_n = sigma_n V_1 with the leader's gamma: refuse a fleet of unequal flyers."""
    if not leader.model.uniform:
        raise ValueError(f"{what} linearises about the separation-preserving state of equal flyers (B_n = sigma_n V_1, "
                         f"the leader's gamma in every block); the leader's model has gamma = {list(leader.model.gamma)}. "
                         f"Unequal flyers: flapping_formations.beyond.fleets (separation-preserving flapping and simulation)")


def _positive_array(name, values):
    """``d_values`` in GAP_RANGE or ``chi_values`` in CHI_RANGE: a new 1-D array (the results freeze it)."""
    return check_gaps(name, values) if name == "d_values" else grid(name, values, *CHI_RANGE)


# --------------------------------------------------------------------------------------------
# linearisation
# --------------------------------------------------------------------------------------------
def _grid_block(leader, t, d, chi, sigma, V_up, dV_up):
    """F_n(t) on the array ``t`` for upstream values V_up(s), dV_up(s) given as callables of s = t_2(t)."""
    T, f, _, U = leader_at(leader, t, d, 2)          # [t, t_2(t)] and V_1, U_1 there, kept for the next block
    s = T[1]
    model = leader.model
    return model.block_coefficient(sigma * f[0], V_up(s), dV_up(s), t - s, U[1], model.kernel(chi, checked=False))


def block_coefficient(leader: Leader, t, d, chi, sigma, V_up, dV_up):
    r"""The coefficient :math:`F_n(t)` of a follower's block, shape of ``t``.

    ``V_up`` and ``dV_up`` evaluate the upstream neighbour's :math:`V_{n-1}` and :math:`V'_{n-1}`.
    """
    check_leader(leader)
    return _grid_block(leader, times("t", t), check_gap("d", d), check_chi("chi", chi),
                       parse_sigma(sigma), V_up, dV_up)


def stability_criterion(sigma, d, chi):
    r"""Small-:math:`\gamma` criterion :math:`S=\sigma[\cos2\pi d+2\pi\chi\sin2\pi d]`; stable iff S > 0.

    Derived (not transcribed) in :mod:`flapping_formations.symbolic.stability`; broadcasts.
    ``sigma`` holds +1 or -1, ``d`` gaps in :math:`[0, 10^6]`, ``chi`` wake persistences in :math:`(0, 10^4]` (arrays
    that broadcast against each other); anything else raises ``ValueError``.
    """
    from ..symbolic import numeric
    try:
        s = np.asarray(sigma, dtype=float)
    except (TypeError, ValueError):
        s = np.array(np.nan)
    if not np.all((s == 1) | (s == -1)):
        raise ValueError(f"sigma must be +1 or -1 (or an array of them); got {sigma!r}")
    d = real_array("d", d, lo=0.0, hi=1e6)
    chi = real_array("chi", chi, lo=0.0, hi=1e4, lo_open=True)
    shape = broadcast_shape(sigma=s, d=d, chi=chi)
    return np.asarray(numeric("stability_S")(s, d, chi), dtype=float) * np.ones(shape)


def floquet_multipliers(M):
    """Eigenvalues of 2 x 2 matrices (closed form), shape M.shape[:-2] + (2,), larger modulus first.

    ``M``: finite real or complex numbers of shape (..., 2, 2), else ``ValueError``."""
    try:
        a = np.asarray(M)
    except ValueError:                      # a ragged nesting
        a = None
    if a is None or a.ndim < 2 or a.shape[-2:] != (2, 2) or a.dtype.kind not in "fciu" or not np.all(np.isfinite(a)):
        raise ValueError(f"M must be finite 2 x 2 matrices, shape (..., 2, 2); got {M!r}")
    M = a
    tr = M[..., 0, 0] + M[..., 1, 1]
    det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
    disc = np.sqrt((tr / 2) ** 2 - det + 0j)
    mu = np.stack([tr / 2 + disc, tr / 2 - disc], axis=-1)
    order = np.argsort(-np.abs(mu), axis=-1)
    return np.take_along_axis(mu, order, axis=-1)


def finite_result(a, what):
    if not np.all(np.isfinite(a)):
        raise RuntimeError(f"{what}: a Floquet multiplier is not finite (the monodromy overflowed); pass a larger "
                           "n_steps or check the leader (gamma) and the gaps")
    return a


def _one_grid(leader, d, n_steps, depth):
    """:func:`lag_grid` for one gap: t of shape (2 n_steps + 1,), h an array (n_steps,) or None (uniform)."""
    tg, h = lag_grid(leader, d, n_steps, depth)
    return tg[0], (None if np.ndim(h) == 0 else h[0])


def _damping_grid(leader, tg):
    return leader.model.damping(leader.U(tg))


UNIFORM_RATIO = 4.0


def lag_grid(leader: Leader, d_values, n_steps: int, depth: int = 1):
    r"""RK4 nodes for the blocks behind ``leader``, one grid per gap: shapes (n_d, 2 n_steps + 1) and (n_d, n_steps).

    The block's coefficient depends on :math:`t` and on :math:`t_2(t)`, and
    :math:`dt_2/dt=U_1(t)/U_1(t_2)`: at large :math:`\gamma` the leader nearly stops
    (:math:`U_1` falls to about :math:`2\cdot10^{-3}` at :math:`\gamma=10^4`), and :math:`t_2` then sweeps
    through the slow stretch in a spike of :math:`F(t)` about :math:`10^{-6}` wide, which a uniform grid in
    :math:`t` misses (the error then fell only like :math:`1/n`).  The nodes are therefore the union of
    ``n_steps // 2`` uniform times and the ``n_steps - n_steps // 2`` times at which :math:`t_2` is
    uniform (:math:`t=t_2^{-1}(\tau)=X_1^{-1}(X_1(\tau)+d)`, exact), so both clocks are resolved.
    A chain's block n also involves the earlier times :math:`t_2^{(j)}` of the gaps :math:`jd`,
    j < n (through :math:`V_{n-1}(t_2)`): ``depth = n - 1`` splits the steps between the uniform
    clock and those of :math:`jd`, j = 1..depth.
    Returns ``(t, h)``: the nodes and midpoints :math:`t_k` (even k nodes, odd k midpoints) and the
    step sizes (the argument ``h`` of :func:`~flapping_formations.solvers.fixed_step.monodromy_rk4`).  Where the leader's speed varies by
    less than a factor ``UNIFORM_RATIO`` (:math:`\gamma\lesssim10`) the uniform grid is as accurate
    (measured: relative errors :math:`3\cdot10^{-8}` to :math:`1.4\cdot10^{-7}` at :math:`\gamma` = 1 to 10 with the default steps)
    and is returned instead, shared by all gaps: ``t`` of shape (1, 2 n_steps + 1), ``h`` a float.
    """
    check_leader(leader)
    d = check_gaps("d_values", d_values)
    n_steps = positive_int("n_steps", n_steps, minimum=8, maximum=10**6)
    depth = positive_int("depth", depth, minimum=1, maximum=10**6)
    U = leader.U(np.linspace(0.0, 1.0, 1025))
    if float(np.max(U) / np.min(U)) <= UNIFORM_RATIO:
        return (np.arange(2 * n_steps + 1) / (2 * n_steps))[None, :], 1.0 / n_steps
    depth = max(1, min(int(depth), n_steps // 8))
    sizes = np.full(depth + 1, n_steps // (depth + 1))
    sizes[: n_steps - sizes.sum()] += 1
    sets = [np.broadcast_to(np.arange(sizes[0]) / sizes[0], (d.size, sizes[0]))]
    for j in range(1, depth + 1):
        nb = sizes[j]
        s0 = leader.earlier_time(0.0, j * d)[:, None]
        tau = s0 + (np.arange(nb)[None, :] + 0.5) / nb
        sets.append(np.clip(leader.X_inv(leader.X(tau) + j * d[:, None]), 0.0, 1.0))
    nodes = np.concatenate([np.sort(np.concatenate(sets, axis=1), axis=1), np.ones((d.size, 1))], axis=1)
    t = np.empty((d.size, 2 * n_steps + 1))
    t[:, 0::2] = nodes
    t[:, 1::2] = 0.5 * (nodes[:, 1:] + nodes[:, :-1])
    return t, np.diff(nodes, axis=1)


@dataclass(frozen=True, repr=False)
class FloquetResult:
    r"""Floquet multipliers of one follower's block.

    Attributes
    ----------
    d, chi : float
    sigma : int
    multipliers : ndarray of complex, shape (2,)
        Eigenvalues of the monodromy over one period, larger modulus first.
    max_abs : float
        :math:`\max|\mu|`; the state is linearly stable iff it is < 1.
    stable : bool
    verdict : str
        ``'stable'`` or ``'unstable'``.
    monodromy : ndarray, shape (2, 2)
    det_error : float
        :math:`|\det M-e^{-\gamma\int_0^1D'(U_1)}|` (Liouville), an accuracy check.
    """

    d: float
    chi: float
    sigma: int
    multipliers: np.ndarray
    max_abs: float
    stable: bool
    verdict: str
    monodromy: np.ndarray
    det_error: float

    def __repr__(self):
        return (f"FloquetResult(d={self.d:g}, chi={self.chi:g}, sigma={self.sigma:+d}, max_abs={self.max_abs:.6g}, "
                f"{self.verdict})")


def _liouville(leader):
    t = (np.arange(4096) + 0.5) / 4096
    return leader.model.liouville(leader.gamma, leader.U(t))


def _result(d, chi, sigma, M, liouville):
    mu = floquet_multipliers(M)
    m = float(np.max(np.abs(mu)))
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    M = M.copy()
    M.setflags(write=False)
    mu.setflags(write=False)
    return FloquetResult(d=d, chi=chi, sigma=sigma, multipliers=mu, max_abs=m, stable=below_one(m),
                         verdict=verdict(m), monodromy=M,
                         det_error=float(abs(det - liouville)))


def two_flyer_stability(leader: Leader, d, chi, sigma, *, rtol: float = 1e-12, exact_t2: bool = False
                        ) -> FloquetResult:
    r"""Floquet multipliers of the follower of a two-flyer formation (the adaptive engine :func:`~flapping_formations.solvers.ode.dop853` at tolerance ``rtol``).

    Parameters
    ----------
    leader : Leader
    d : float
        Gap, > 0.
    chi : float
        Wake persistence, > 0.
    sigma : {+1, -1, '+', '-', 'in-phase', 'out-of-phase'}
        :math:`\sigma_2`.
    rtol : float
        Relative tolerance of the integration (absolute tolerance ``rtol * 1e-2``).
    exact_t2 : bool
        Evaluate :math:`t_2` by :meth:`Leader.earlier_time` at every right-hand-side call (slow)
        instead of a periodic cubic spline through 8192 exact values (:class:`~flapping_formations.model.leader.LagSpline`).

    Returns
    -------
    FloquetResult
    """
    check_leader(leader)
    _equal_flyers(leader, "two_flyer_stability")
    d, chi = check_gap("d", d), check_chi("chi", chi)
    sigma = parse_sigma(sigma)
    rtol = in_range("rtol", rtol, 1e-14, 1e-4)
    g, f, model = leader.gamma, leader.flapping, leader.model
    kernel = model.kernel(chi, checked=False)
    lag = None if exact_t2 else LagSpline(leader, [d])

    def rhs(t, y):            # one time: the scalar evaluations (no array overhead)
        s = float(leader.earlier_time(np.array([t]), d)[0]) if exact_t2 else t - float(lag.scalar(t)[0])
        Vs, dVs = f.scalar(s)
        F = float(model.block_coefficient(sigma * f.scalar(t)[0], Vs, dVs, t - s, leader.U_scalar(s), kernel))
        c = model.drag_slope_scalar(leader.U_scalar(t))           # model.damping at one speed
        x0, x1, u0, u1 = y
        return [u0, u1, g * (F * x0 - c * u0), g * (F * x1 - c * u1)]

    sol = dop853(rhs, (0.0, 1.0), [1.0, 0.0, 0.0, 1.0], rtol=rtol, atol=rtol * 1e-2,
                 what=f"monodromy integration (d = {d:g}, chi = {chi:g})")
    x, u = sol.y[:, -1].reshape(2, 2)
    M = np.array([[x[0], x[1]], [u[0], u[1]]])
    return _result(d, chi, sigma, M, _liouville(leader))


@dataclass(frozen=True, repr=False)
class FloquetMap:
    r"""Largest Floquet multiplier modulus of the two-flyer block on a :math:`(\sigma,d,\chi)` grid.

    Attributes
    ----------
    sigma : ndarray of int, shape (n_sigma,)
    d : ndarray, shape (n_d,)
    chi : ndarray, shape (n_chi,)
    max_abs : ndarray, shape (n_sigma, n_d, n_chi)
    n_steps : int
        RK4 steps per period.
    """

    sigma: np.ndarray
    d: np.ndarray
    chi: np.ndarray
    max_abs: np.ndarray
    n_steps: int

    def __repr__(self):
        return (f"FloquetMap(sigma={self.sigma.tolist()}, {self.d.size} d x {self.chi.size} chi, "
                f"stable fraction {float(np.mean(below_one(self.max_abs))):.3f})")

    def of(self, sigma) -> np.ndarray:
        """``max_abs`` for one sign, shape (n_d, n_chi)."""
        s = parse_sigma(sigma)
        hit = np.flatnonzero(self.sigma == s)
        if hit.size == 0:
            raise ValueError(f"sigma = {s:+d} is not in this map (signs {self.sigma.tolist()})")
        return self.max_abs[hit[0]]


def floquet_map(leader: Leader, d_values, chi_values, *, signs=(1, -1), n_steps: int | None = None) -> FloquetMap:
    r"""Largest Floquet multiplier modulus of the two-flyer block on a (sign, :math:`d`, :math:`\chi`) grid.

    All monodromies are integrated together by :func:`~flapping_formations.solvers.fixed_step.monodromy_rk4` on the nodes of
    :func:`lag_grid` (one grid per ``d``, resolving both :math:`t` and :math:`t_2`); :math:`t_2`
    is evaluated once on that grid.  ``signs`` lists the values of :math:`\sigma_2`.

    Accuracy: with the default ``n_steps`` (``rk4_steps``) the relative error of ``max_abs``
    is below :math:`10^{-6}` for :math:`\gamma\in[10^{-3},10^4]` (tested at :math:`\gamma=10^{-3}`,
    1, :math:`10^3`, :math:`10^4` and :math:`\chi` from 0.01 to 100 against the Richardson
    extrapolation from twice the steps, and against the order-free bound :math:`2|f_n-f_{2n}|`;
    the error falls as :math:`n^{-4}`, step-doubling ratios 15.5 to 16.9).

    Returns
    -------
    FloquetMap
    """
    check_leader(leader)
    _equal_flyers(leader, "floquet_map")
    d = _positive_array("d_values", d_values)
    chi = _positive_array("chi_values", chi_values)
    sig = np.array([parse_sigma(s, "signs") for s in signs], dtype=int)
    n = rk4_steps(leader, n_steps)
    model = leader.model
    tg, h = lag_grid(leader, d, n)                                     # (n_d, 2n+1), (n_d, n)
    s = leader.earlier_time(tg, d[:, None])
    f = leader.flapping
    gain = model.block_gain(sig[:, None, None] * f(tg)[None], leader.U(s)[None])   # (n_sig, n_d, 2n+1)
    V, dV, lag = f(s), f.derivative(s), tg - s
    kernel = model.kernel(chi[None, :], checked=False)

    def F_at(k):
        w = model.wake_slope(V[:, k, None], dV[:, k, None], lag[:, k, None], kernel)       # (n_d, n_chi)
        return gain[:, :, k, None] * w[None]

    if np.ndim(h) == 0:                                                # uniform grid shared by every d
        c, h = _damping_grid(leader, tg[0]), None
    else:
        c, h = _damping_grid(leader, tg).T[:, None, :, None], h.T[:, None, :, None]   # (2n+1 | n, 1, n_d, 1)
    M = monodromy_rk4(leader.gamma, c, F_at, n, (len(sig), len(d), len(chi)), h=h)
    mx = finite_result(np.max(np.abs(floquet_multipliers(M)), axis=-1), "floquet_map")
    for a in (sig, d, chi, mx):
        a.setflags(write=False)
    return FloquetMap(sigma=sig, d=d, chi=chi, max_abs=mx, n_steps=n)


@dataclass(frozen=True, repr=False)
class ChainStability:
    r"""Floquet multipliers of every follower's block in a chain.

    Attributes
    ----------
    d, chi : float
    signs : ndarray of int, shape (n_flyers,)
    multipliers : ndarray of complex, shape (n_flyers - 1, 2)
        Row n-2 belongs to flyer n (n = 2..N), larger modulus first.
    max_abs : ndarray, shape (n_flyers - 1,)
    stable : ndarray of bool, shape (n_flyers - 1,)
    chain_stable : bool
        Every block stable.
    margin : float
        :math:`1-\max_n\max|\mu_n|` (positive when the chain is stable).
    rk4_error : float
        Largest change of a multiplier between ``n_steps`` and ``2 n_steps`` (an error estimate).
    """

    d: float
    chi: float
    signs: np.ndarray
    multipliers: np.ndarray
    max_abs: np.ndarray
    stable: np.ndarray
    chain_stable: bool
    margin: float
    rk4_error: float

    def __repr__(self):
        return (f"ChainStability(d={self.d:g}, chi={self.chi:g}, n_flyers={self.signs.size}, "
                f"chain_stable={self.chain_stable}, margin={self.margin:.4g})")


def chain_stability(leader: Leader, d, chi, n_flyers, signs="in-phase", *, n_steps: int | None = None,
                    tol: float = 1e-6) -> ChainStability:
    r"""Every follower's Floquet multipliers in a chain with separation-preserving flapping.

    Block n uses the upstream neighbour's :math:`V_{n-1}` (from
    :func:`flapping_formations.separation_flapping`).  The blocks are integrated together by
    RK4 with ``n_steps`` and ``2 n_steps`` steps; if the multipliers differ by more than ``tol``
    the step count is doubled (up to 16000), else a ``RuntimeError`` says so.

    Parameters
    ----------
    leader : Leader
    d, chi : float
    n_flyers : int
        N >= 2, the leader included.
    signs : {'in-phase', 'out-of-phase'} or sequence of +1/-1 of length n_flyers
    tol : float
        In (0, 1): accepted change of the multipliers when the RK4 step is halved.

    Returns
    -------
    ChainStability
    """
    check_leader(leader)
    _equal_flyers(leader, "chain_stability")
    n_flyers = positive_int("n_flyers", n_flyers, minimum=2)
    d, chi = check_gap("d", d), check_chi("chi", chi)
    tol = in_range("tol", tol, 1e-14, 0.5)
    sig = parse_signs(signs, n_flyers)
    n = rk4_steps(leader, n_steps)
    # the upstream flapping's sign matrix, and V, V' and the leader's times (about 8 arrays) on the 2 (2n) + 1 nodes
    check_work(8.0 * n_flyers * (n_flyers + 8 * (4 * n + 1)), f"chain_stability with n_flyers = {n_flyers} "
               f"and {n} RK4 steps")
    sep = separation_flapping(leader, d, chi, n_flyers - 1, sig[:-1])

    def monodromies(n):
        tg, h = _one_grid(leader, d, n, n_flyers - 1)
        F = _grid_block(leader, tg, d, chi, sig[1:, None], sep.V, sep.derivative)   # (N-1, 2n+1)
        return monodromy_rk4(leader.gamma, _damping_grid(leader, tg), lambda k: F[:, k], n, (n_flyers - 1,), h=h)

    while True:
        mu_a = floquet_multipliers(monodromies(n))
        mu_b = floquet_multipliers(monodromies(2 * n))
        err = float(np.max(np.abs(np.abs(mu_a) - np.abs(mu_b))))
        if err <= tol:
            break
        n *= 2
        if n > 16000:
            raise RuntimeError(f"chain monodromies not converged (change {err:.2e} > tol = {tol:g} at "
                               f"{n} RK4 steps); the leader may be too close to stopping")
    m = np.max(np.abs(mu_b), axis=-1)
    finite_result(m, "chain_stability")
    for arr in (mu_b, m):
        arr.setflags(write=False)
    st = m < 1
    st.setflags(write=False)
    return ChainStability(d=d, chi=chi, signs=sig, multipliers=mu_b, max_abs=m, stable=st,
                          chain_stable=bool(np.all(st)), margin=float(1 - np.max(m)), rk4_error=err)


def last_block_max_abs(leader: Leader, d, chi, signs, n_steps: int) -> float:
    r""":math:`\max|\mu|` of the last flyer's block for the sign sequence ``signs`` (length n >= 2)."""
    check_leader(leader)
    _equal_flyers(leader, "last_block_max_abs")
    sig = parse_signs(signs)
    if sig.size < 2:
        raise ValueError(f"signs must give at least two flyers (the last one's block); got {signs!r}")
    d, chi = check_gap("d", d), check_chi("chi", chi)
    n_steps = positive_int("n_steps", n_steps, minimum=8, maximum=10**6)
    sep = separation_flapping(leader, d, chi, len(sig) - 1, sig[:-1])
    tg, h = _one_grid(leader, d, n_steps, len(sig) - 1)
    F = _grid_block(leader, tg, d, chi, sig[-1], lambda s: sep.V(s)[-1], lambda s: sep.derivative(s)[-1])
    M = monodromy_rk4(leader.gamma, _damping_grid(leader, tg), lambda k: F[k], n_steps, (), h=h)
    return float(np.max(np.abs(floquet_multipliers(M[None])[0])))


@dataclass(frozen=True, repr=False)
class BlockSweep:
    r"""Largest Floquet multiplier modulus of follower ``n``'s block over many gaps.

    Attributes
    ----------
    d : ndarray, shape (m,)
    chi : float
    n : int
        The follower (n >= 2; n = 2 is the follower of a pair).
    signs : ndarray of int, shape (n,)
        :math:`\sigma_1..\sigma_n` of the chain in front of and including follower n.
    max_abs : ndarray, shape (m,)
        :math:`\max|\mu|` of block n at each gap.
    n_steps : int
        RK4 steps per period.
    """

    d: np.ndarray
    chi: float
    n: int
    signs: np.ndarray
    max_abs: np.ndarray
    n_steps: int

    @property
    def stable(self) -> np.ndarray:
        r"""Block n linearly stable at each gap (:math:`\max|\mu|<1`, beyond the neutral band of
        :mod:`flapping_formations.numerics.neutral`), shape (m,)."""
        return below_one(self.max_abs)

    def __repr__(self):
        return (f"BlockSweep(n={self.n}, chi={self.chi:g}, signs={sign_string(self.signs)}, "
                f"{self.d.size} d in [{self.d[0]:g}, {self.d[-1]:g}], stable fraction {float(np.mean(self.stable)):.3f})")


def block_sweep(leader: Leader, d_values, chi, n: int, signs="in-phase", *, n_steps: int | None = None
                ) -> BlockSweep:
    r"""Largest Floquet multiplier modulus of follower ``n``'s block for many gaps (:class:`BlockSweep`).

    Block n involves the upstream :math:`V_{n-1}` of a chain with sign sequence ``signs``
    (``'in-phase'`` or ``'out-of-phase'``); n = 2 is the two-flyer problem, a large n approaches
    the block of a flyer deep in the chain (upstream :math:`V_\infty`).  Same grid and accuracy
    as :func:`floquet_map` (relative error below :math:`10^{-6}` with the default ``n_steps``).
    """
    check_leader(leader)
    _equal_flyers(leader, "block_sweep")
    n = positive_int("n", n, minimum=2)
    chi = check_chi("chi", chi)
    d = _positive_array("d_values", d_values)
    sig = parse_signs(signs, n)
    m = rk4_steps(leader, n_steps)
    tg, h = lag_grid(leader, d, m, depth=n - 1)
    F = np.empty((d.size, tg.shape[1]))
    for i, di in enumerate(d):
        sep = separation_flapping(leader, di, chi, n - 1, sig[:-1])
        F[i] = _grid_block(leader, tg[min(i, len(tg) - 1)], di, chi, sig[-1], lambda s: sep.V(s)[-1],
                           lambda s: sep.derivative(s)[-1])
    if np.ndim(h) == 0:
        c, h = _damping_grid(leader, tg[0]), None
    else:
        c, h = _damping_grid(leader, tg).T, h.T
    M = monodromy_rk4(leader.gamma, c, lambda k: F[:, k], m, (d.size,), h=h)
    mx = finite_result(np.max(np.abs(floquet_multipliers(M)), axis=-1), "block_sweep")
    for a in (d, sig, mx):
        a.setflags(write=False)
    return BlockSweep(d=d, chi=chi, n=n, signs=sig, max_abs=mx, n_steps=m)


@dataclass(frozen=True, repr=False)
class ChainCriterion:
    r"""Small-:math:`\gamma` criterion :math:`S_n` of every follower's block in a chain.

    Attributes
    ----------
    d, chi : float
    signs : ndarray of int, shape (n_flyers,)
    amplitude : ndarray, shape (n_flyers - 1,)
        :math:`A=2|\hat V^1_{n-1}|` of the upstream neighbour of flyer n (row n-2, n = 2..N).
    phase : ndarray, shape (n_flyers - 1,)
        :math:`\theta=\arg\hat V^1_{n-1}`.
    criterion : ndarray, shape (n_flyers - 1,)
        :math:`S_n`; block n is predicted stable iff :math:`S_n>0`.
    """

    d: float
    chi: float
    signs: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    criterion: np.ndarray

    @property
    def n_flyers(self) -> int:
        return int(self.signs.size)

    @property
    def stable(self) -> np.ndarray:
        """Predicted stable blocks (:math:`S_n>0`), shape (n_flyers - 1,)."""
        return self.criterion > 0

    def __repr__(self):
        return (f"ChainCriterion(d={self.d:g}, chi={self.chi:g}, signs={sign_string(self.signs)}, "
                f"predicted stable blocks {int(np.sum(self.stable))} of {self.criterion.size})")


def chain_criterion(leader: Leader, d, chi, n_flyers, signs="in-phase") -> ChainCriterion:
    r"""Small-:math:`\gamma` chain criterion for every follower (:class:`ChainCriterion`); block n stable iff > 0.

    With the upstream neighbour's first harmonic :math:`V_{n-1}\approx A\cos(2\pi t+\theta)`
    (:math:`A=2|\hat V^1_{n-1}|`, :math:`\theta=\arg\hat V^1_{n-1}`), the mean stiffness of block n is
    proportional to :math:`\sigma_nA[\cos(2\pi d-\theta)+2\pi\chi\sin(2\pi d-\theta)]`
    (``stability_S_chain`` in :mod:`flapping_formations.symbolic.stability`); for n = 2 it is S.
    """
    from ..symbolic import numeric
    check_leader(leader)
    _equal_flyers(leader, "chain_criterion")
    n_flyers = positive_int("n_flyers", n_flyers, minimum=2)
    d, chi = check_gap("d", d), check_chi("chi", chi)
    sig = parse_signs(signs, n_flyers)
    c1 = separation_flapping(leader, d, chi, n_flyers - 1, sig[:-1]).fourier(1)[:, 1]
    amp, theta = 2 * np.abs(c1), np.angle(c1)
    S = np.asarray(numeric("stability_S_chain")(sig[1:].astype(float), amp, theta, d, chi), dtype=float)
    for a in (sig, amp, theta, S):
        a.setflags(write=False)
    return ChainCriterion(d=d, chi=chi, signs=sig, amplitude=amp, phase=theta, criterion=S)
