r"""Closed rings: N flyers on a loop of circumference C, each reading the wake of the one ahead.

A ring has no leader.  Flyer n reads the wake of flyer n - 1 (flyer 1 that of flyer N, one lap
ahead); the circumference :math:`C=d_1+\dots+d_N` is conserved, the mean gap is :math:`d=C/N`.
The equations are those of :class:`~flapping_formations.model.equations.Model`; the nonlinear runs are
:func:`~flapping_formations.simulate` with ``formation="ring"``.

Symmetric passive states
------------------------
Every flyer flaps :math:`V=\cos2\pi t` (the flapping of the Leader passed in).  In a
*symmetric* state every flyer moves on the same periodic orbit :math:`X(t)`, shifted in space by
the gap: :math:`X_n(t)=X(t)-(n-1)d`.  The flyer ahead then passed flyer n's position at the
earlier time :math:`s(t)` with :math:`X(s)=X(t)-d`, on the *same* orbit, so the orbit reads
itself:

.. math::  \dot U&=\gamma\big(T(B)-D(U)\big),\qquad B(t)=V(t)-V(s)K(t-s),\\
           X(s(t))&=X(t)-d.

In the uniformised time :math:`\xi=X/\bar U` (which advances by one per period) the earlier
time is a pure shift, :math:`\xi(s)=\xi(t)-\delta`, :math:`\delta=d/\bar U`.  Writing
:math:`t(\xi)=\xi+\psi(\xi)` with :math:`\psi` periodic, :math:`U=\bar U/(1+\psi')`, and the orbit
equation becomes a periodic functional equation for :math:`\psi` with a constant shift.
:func:`passive_ring` solves it by Newton's method on the values of :math:`\psi` at M (odd)
collocation points, the derivatives and the shift taken exactly in Fourier space; the mean
speed :math:`\bar U` is the extra unknown and :math:`\int\psi=0` the extra condition (it fixes the
ring's position, a neutral translation).  M is doubled until the upper half of the spectrum
of :math:`\psi` is at round-off.  This is a spectral collocation of the *single*
self-consistent orbit (the issue asked for shooting: the orbit reads its own past, so a
shooting needs a whole history segment as its unknown; the constant shift in :math:`\xi`
makes the collocation exact instead).  :meth:`RingState.as_leader` turns the orbit into a
solo flyer flapping with the ring's relative flapping :math:`B(t)` (solved independently by
:func:`~flapping_formations.solve_leader`), which :func:`~flapping_formations.simulate` takes as the
history of every flyer of a ring.

Bloch-mode Floquet theory
-------------------------
Displace flyer n by :math:`x_n(t)`.  Its thrust depends on the displacements only through the
earlier time, :math:`\delta s=(x_n(t)-x_{n-1}(s))/U(s)`, so (with :meth:`Model.block_coefficient`
:math:`F` and :math:`c=D'(U)`)

.. math::  \ddot x_n=\gamma\Big(F(t)\big[x_n(t)-x_{n-1}(s(t))\big]-c(t)\dot x_n\Big),\qquad x_0\equiv x_N.

Every flyer has the same coefficients: the linearisation is block-circulant and the Bloch
modes :math:`x_n=e^{iqn}y`, :math:`q=2\pi k/N`, decouple into

.. math::  \ddot y=\gamma\Big(F(t)\big[y(t)-e^{-iq}y(s(t))\big]-c(t)\dot y\Big),

one delay equation per mode.  Its period map acts on the history of :math:`(y,\dot y)` over the
longest wake age; :func:`ring_stability` hands the coefficients of every mode to the
fixed-step engine :func:`~flapping_formations.solvers.fixed_step.delay_monodromy`, which
discretises the map with classical RK4 on a fixed grid, the delayed values read from the stored
grid by cubic Hermite interpolation (the delay exceeds one step, so they are never in the
current step), and steps all history basis vectors of all modes at once.  The multipliers of mode k are the
eigenvalues of that matrix; k = 0 contains the rigid translation (multiplier 1 exactly).

Separation-preserving rings
---------------------------
If every flyer keeps its gap and feels the relative flapping of the solo flyer,
:math:`B_n=\sigma_nV_1(t)`, all flyers move on the solo orbit and

.. math::  V_n(t)=\sigma_nV_1(t)+V_{n-1}(t_2)\,e^{-(t-t_2)/\chi},\qquad V_0\equiv V_N,

the condition that replaces the leader: it closes on itself around the ring.  In
uniformised time (:class:`~flapping_formations.model.laws.SpectralLeader`) it is diagonal, with the
ring's transfer factor

.. math::  G_n(k)=\frac{\sum_{j=0}^{N-1}\sigma_{n-j}\,z^j}{1-z^N},\qquad z=e^{-\delta(1/\chi+2\pi ik)},

(indices mod N); since :math:`|z|<1` a solution exists and is unique for *every* sign pattern.
In phase, or alternating with N even, every flyer flaps alike (up to its sign) and the ring's
linearisation is again block-circulant.  Alternating signs with N odd cannot close: two
neighbours (flyers N and 1) flap in phase, the rotational symmetry is lost, and
:func:`ring_separation_stability` then takes the full ring (N coupled delay blocks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..numerics.validate import grid, in_range, positive, positive_int, times
from ..analysis.floquet import check_leader
from ..numerics.neutral import EIGEN_BAND, below_one
from ..numerics.roots import newton, newton_system
from ..numerics.fourier import FourierRows
from ..model.laws import CHI_RANGE, GAP_RANGE, SpectralLeader, check_equal_gamma, check_gap
from ..model.signs import parse_signs, sign_string
from ..model.leader import Leader
from ..analysis.solo import solve_leader
from ..solvers.fixed_step import delay_monodromy

__all__ = ["RingState", "passive_ring", "passive_ring_family", "BlochStability", "ring_stability",
           "RingSeparationFlapping", "ring_separation_flapping", "RingComparison",
           "ring_separation_stability", "compare_ring_line", "bloch_growth", "bloch_spectrum",
           "bloch_gaps", "last_period_growth", "RingFamily", "ring_family", "BlochRun", "bloch_run",
           "symmetric_states", "RingMargins", "ring_margins", "FeedbackBloch", "feedback_bloch", "NeutralBloch", "neutral_bloch",
           "RingClosure", "ring_closure"]

_M0 = 33                 # first collocation size (odd)
_M_MAX = 1025


# --------------------------------------------------------------------------------------------
# periodic functions on an odd uniform grid, exact in Fourier space
# --------------------------------------------------------------------------------------------
def _wavenumbers(M):
    return np.fft.fftfreq(M, 1.0 / M)


def _spectral(values):
    """Fourier coefficients (FFT order) of samples on xi_j = j/M along the last axis."""
    return np.fft.fft(values, axis=-1) / values.shape[-1]


def _evaluate(coef, x, derivative: int = 0):
    """sum_k coef_k (2 pi i k)^m e^{2 pi i k x} (real part) at the points x (any shape)."""
    k = _wavenumbers(coef.size)
    c = coef * (2j * np.pi * k) ** derivative
    x = np.asarray(x, dtype=float)
    out = np.empty(x.size)
    flat = x.ravel()
    step = max(1, 2**20 // coef.size)
    for a in range(0, flat.size, step):
        out[a:a + step] = np.real(np.exp(2j * np.pi * np.outer(flat[a:a + step], k)) @ c)
    return out.reshape(x.shape)


# --------------------------------------------------------------------------------------------
# the symmetric passive state
# --------------------------------------------------------------------------------------------
def _orbit_residual(Z, d, model, gamma, kernel, flap):
    """Collocation residuals of the self-consistent orbit for a batch of unknowns Z (B, M + 1)."""
    M = Z.shape[1] - 1
    psi, Ub = Z[:, :M], Z[:, M:]
    c = np.fft.fft(psi, axis=1)
    ik = 2j * np.pi * _wavenumbers(M)
    d1 = np.real(np.fft.ifft(c * ik, axis=1))
    d2 = np.real(np.fft.ifft(c * ik * ik, axis=1))
    delta = d / Ub
    psid = np.real(np.fft.ifft(c * np.exp(-ik[None] * delta), axis=1))
    xi = np.arange(M) / M
    t = xi + psi
    ts = xi - delta + psid
    w = 1.0 + d1
    U = Ub / w
    dU = -Ub * d2 / w ** 3                      # dU/dt = (dU/dxi) / (dt/dxi)
    B = model.relative_flapping(flap(t), flap(ts), kernel(t - ts))
    R = dU - model.acceleration(gamma, B, U)
    return np.concatenate([R, np.mean(psi, axis=1, keepdims=True)], axis=1)


def _newton(Z, d, model, gamma, kernel, flap, tol=1e-13, max_iter=40):
    r"""The orbit's collocation solved by the damped :func:`~flapping_formations.numerics.roots.newton_system`
    (a finite-difference Jacobian, steps halved inside the domain: a positive mean speed and a
    monotone :math:`t(\xi)`); returns (Z, residual, iterations)."""
    ik = 2j * np.pi * _wavenumbers(Z.size - 1)
    seen = {"r": None, "jacobians": 0}

    def admissible(Z):
        return Z[-1] > 0 and np.all(1 + np.real(np.fft.ifft(np.fft.fft(Z[:-1]) * ik)) > 0)

    def residual(Z):
        r = seen["r"] = _orbit_residual(Z[None], d, model, gamma, kernel, flap)[0]

        def jacobian():
            seen["jacobians"] += 1
            h = 1e-7 * np.maximum(1.0, np.abs(Z))
            return ((_orbit_residual(Z[None] + np.diag(h), d, model, gamma, kernel, flap) - r[None]) / h[:, None]).T
        return r, jacobian

    Z = newton_system(residual, Z, step_tol=lambda Z: tol * max(1.0, np.max(np.abs(Z))), max_iter=max_iter,
                      min_damping=1e-4, admissible=admissible, step_floor=1e-10,
                      what=f"the symmetric ring state (gap d = {d:g})",
                      hint="no symmetric state near the starting orbit")
    return Z, float(np.max(np.abs(seen["r"]))), seen["jacobians"]


def _resample(psi, M_new):
    """Periodic samples on an odd grid of M_new points (Fourier interpolation)."""
    return _evaluate(_spectral(psi), np.arange(M_new) / M_new)


@dataclass(frozen=True, repr=False)
class RingState:
    r"""Symmetric periodic state of a passive ring (immutable): every flyer on the same orbit.

    Attributes
    ----------
    leader : Leader
        The solo flyer whose flapping :math:`V` every ring flyer uses (and whose model governs them).
    chi : float
    n_flyers : int
    circumference : float
    gap : float
        :math:`d=C/N`.
    mean_speed : float
        :math:`\bar U` of every flyer.
    n_collocation : int
        M, the odd number of collocation points in uniformised time.
    psi : ndarray, shape (M,)
        :math:`\psi(\xi_j)=t(\xi_j)-\xi_j` at :math:`\xi_j=j/M`.
    residual : float
        Largest residual of the orbit equation at the points half-way between the collocation
        points (an accuracy measure independent of the collocation).
    spectral_tail : float
        Largest :math:`|\hat\psi_k|` in the upper half of the spectrum, relative to the largest.
    iterations : int
        Newton iterations on the final grid.
    """

    leader: Leader
    chi: float
    n_flyers: int
    circumference: float
    gap: float
    mean_speed: float
    n_collocation: int
    psi: np.ndarray
    residual: float
    spectral_tail: float
    iterations: int
    _coef: np.ndarray = field(repr=False)

    def __repr__(self):
        return (f"RingState(gamma={self.leader.gamma:g}, chi={self.chi:g}, n_flyers={self.n_flyers}, "
                f"circumference={self.circumference:g}, gap={self.gap:.6g}, mean_speed={self.mean_speed:.10g}, "
                f"residual={self.residual:.1e})")

    @property
    def delta(self) -> float:
        r""":math:`\delta=d/\bar U`, the wake age in uniformised time."""
        return self.gap / self.mean_speed

    # -- the orbit at arbitrary times -------------------------------------------------------
    def time_of(self, xi):
        r""":math:`t(\xi)=\xi+\psi(\xi)`."""
        xi = np.asarray(xi, dtype=float)
        return xi + _evaluate(self._coef, xi)

    def xi_of(self, t):
        r""":math:`\xi(t)=X(t)/\bar U`, inverting :math:`t(\xi)` by Newton (monotone, vectorised)."""
        t = np.asarray(t, dtype=float)

        def residual(xi):
            return xi + _evaluate(self._coef, xi) - t, 1 + _evaluate(self._coef, xi, 1)
        return newton(residual, t - _evaluate(self._coef, t), scale=np.max(np.abs(t), initial=0.0),
                      what="the ring's uniformised time xi(t)")

    def X(self, t):
        r"""Position of flyer 1, :math:`X(t)=\bar U\xi(t)` (flyer n is at :math:`X-(n-1)d`)."""
        return self.mean_speed * self.xi_of(t)

    def U(self, t):
        r"""Speed :math:`U(t)=\bar U/(1+\psi'(\xi(t)))` of every flyer."""
        return self.mean_speed / (1 + _evaluate(self._coef, self.xi_of(t), 1))

    def earlier_time(self, t):
        r""":math:`s(t)` with :math:`X(s)=X(t)-d`: when the flyer ahead passed the flyer's position."""
        return self.time_of(self.xi_of(t) - self.delta)

    def relative_flapping(self, t):
        r""":math:`B(t)=V(t)-V(s)K(t-s)`: the flapping relative to the wake met, the same for every flyer."""
        t = np.asarray(t, dtype=float)
        s = self.earlier_time(t)
        f = self.leader.flapping
        model = self.leader.model
        return model.relative_flapping(f(t), f(s), model.kernel(self.chi)(t - s))

    def coefficients(self, t):
        r"""Linearisation on the times ``t``: ``(F, c, lag)``, with :math:`F` of :meth:`Model.block_coefficient`."""
        t = times("t", t)
        xi = self.xi_of(t)
        s = self.time_of(xi - self.delta)
        Us = self.mean_speed / (1 + _evaluate(self._coef, xi - self.delta, 1))
        Ut = self.mean_speed / (1 + _evaluate(self._coef, xi, 1))
        model, f = self.leader.model, self.leader.flapping
        kernel = model.kernel(self.chi, checked=False)
        B = model.relative_flapping(f(t), f(s), kernel(t - s))
        F = model.block_coefficient(B, f(s), f.derivative(s), t - s, Us, kernel)
        return F, model.damping(Ut), t - s

    def as_leader(self, *, rtol: float = 1e-13) -> Leader:
        r"""The orbit as a solo flyer flapping with :math:`B(t)`, solved by :func:`solve_leader`.

        The solo equation :math:`\dot U=\gamma(T(B)-D(U))` is the orbit equation with the wake
        term frozen, so its periodic orbit is this state's; passed to
        :func:`~flapping_formations.simulate` with ``formation="ring"`` it is every flyer's history.
        :math:`B` enters as its Fourier series in t (modes above round-off).
        """
        from ..model.flapping import Flapping
        n = 1024
        tg = np.arange(n) / n
        c = np.fft.rfft(self.relative_flapping(tg)) / n
        keep = np.flatnonzero(np.abs(c) > 1e-16 * np.max(np.abs(c)))
        ck = c[keep] * np.where(keep > 0, 2.0, 1.0)
        w = 2 * np.pi * keep

        def B(t):
            t = np.asarray(t, dtype=float)
            return np.real(np.exp(1j * np.multiply.outer(t, w)) @ ck)

        def dB(t):
            t = np.asarray(t, dtype=float)
            return np.real(np.exp(1j * np.multiply.outer(t, w)) @ (1j * w * ck))

        # the relative flapping has a mean and is not normalised: a Flapping from a callable, as is
        flap = Flapping(func=B, dfunc=dB, label="ring relative flapping B(t)", normalize=False)
        return solve_leader(self.leader.model, flap, rtol=rtol)


def _circumferences(N: int) -> tuple:
    """The circumferences of a ring of N flyers whose mean gap C / N lies in GAP_RANGE."""
    return N * GAP_RANGE[0], N * GAP_RANGE[1]


def _check_ring_args(leader, chi, n_flyers, circumference):
    check_leader(leader)
    chi = in_range("chi", chi, *CHI_RANGE)
    N = positive_int("n_flyers", n_flyers, minimum=2, maximum=10**4)
    C = in_range("circumference", circumference, *_circumferences(N))
    model = leader.model
    if not model.uniform:
        raise ValueError(f"a symmetric ring needs one gamma for every flyer; the model has gamma = {list(model.gamma)}")
    return chi, N, C


def _initial_guess(leader, M):
    xi = np.arange(M) / M
    t = leader.X_inv(leader.mean_speed * xi)
    psi = t - xi
    return np.concatenate([psi - psi.mean(), [leader.mean_speed]])


def passive_ring(leader: Leader, chi, n_flyers, circumference, *, guess: RingState | None = None,
                 tol: float = 1e-13) -> RingState:
    r"""The symmetric periodic state of a passive ring: every flyer on one self-consistent orbit.

    Parameters
    ----------
    leader : Leader
        A solved solo flyer: its flapping is every ring flyer's, its model theirs, its orbit
        Newton's starting point.
    chi : float
        Wake persistence, in :math:`[0.01, 10^4]`.
    n_flyers : int
        N in [2, 10000].
    circumference : float
        C > 0 with the mean gap d = C / N in ``GAP_RANGE`` (:math:`[10^{-6},10^4]`), i.e. :math:`C\in[10^{-6}N,10^4N]`.
    guess : RingState, optional
        Start Newton from this state's orbit (continuation along a family).
    tol : float
        Newton stops when the update is below ``tol`` (relative), in :math:`[10^{-15}, 10^{-6}]`.

    Returns
    -------
    RingState

    Raises
    ------
    RuntimeError
        When Newton does not converge (no symmetric state near the starting orbit) or the
        spectrum is not resolved with 1025 points.
    """
    chi, N, C = _check_ring_args(leader, chi, n_flyers, circumference)
    tol = in_range("tol", tol, 1e-15, 1e-6)
    if guess is not None and not isinstance(guess, RingState):
        raise ValueError(f"guess must be a RingState or None; got {type(guess).__name__}")
    d = C / N
    model = leader.model
    gamma, kernel, flap = leader.gamma, model.kernel(chi), leader.flapping
    M = _M0
    if guess is not None:
        M = guess.n_collocation
        Z = np.concatenate([guess.psi, [guess.mean_speed]])
    else:
        Z = _initial_guess(leader, M)
    while True:
        Z, _, iters = _newton(Z, d, model, gamma, kernel, flap, tol=tol)
        c = _spectral(Z[:-1])
        a = np.abs(np.fft.fftshift(c))
        top = np.concatenate([a[:M // 4], a[-(M // 4):]])        # |k| > M/4
        tail = float(np.max(top) / max(np.max(a), 1e-300))
        if tail < 1e-13 or np.max(top) < 1e-15:
            break
        if 2 * M - 1 > _M_MAX:
            raise RuntimeError(f"symmetric ring state not resolved by {M} collocation points (spectral tail "
                               f"{tail:.1e}); the orbit is too close to stopping")
        Mn = 2 * M - 1
        Z = np.concatenate([_resample(Z[:-1], Mn), Z[-1:]])
        M = Mn
    psi, Ub = Z[:-1].copy(), float(Z[-1])
    coef = _spectral(psi)
    # independent accuracy measure: the orbit equation between the collocation points
    st = RingState(leader, chi, N, C, d, Ub, M, psi, 0.0, tail, iters, coef)
    xm = (np.arange(M) + 0.5) / M
    res = _midpoint_residual(st, xm)
    psi.setflags(write=False)
    coef.setflags(write=False)
    return RingState(leader, chi, N, C, d, Ub, M, psi, res, tail, iters, coef)


def _midpoint_residual(st: RingState, xi):
    t = st.time_of(xi)
    ts = st.time_of(xi - st.delta)
    w = 1 + _evaluate(st._coef, xi, 1)
    U = st.mean_speed / w
    dU = -st.mean_speed * _evaluate(st._coef, xi, 2) / w ** 3
    model, f = st.leader.model, st.leader.flapping
    B = model.relative_flapping(f(t), f(ts), model.kernel(st.chi)(t - ts))
    return float(np.max(np.abs(dU - model.acceleration(st.leader.gamma, B, U))))


def passive_ring_family(leader: Leader, chi, n_flyers, circumferences) -> list:
    r"""Symmetric states along increasing circumferences by continuation; None where none was found.

    Each state starts Newton from its converged neighbour; after a failure the next one starts
    again from the solo orbit.
    """
    N = positive_int("n_flyers", n_flyers, minimum=2, maximum=10**4)
    C = grid("circumferences", circumferences, *_circumferences(N))
    out, prev = [], None
    for c in C:
        try:
            st = passive_ring(leader, chi, n_flyers, float(c), guess=prev)
        except RuntimeError:
            try:
                st = passive_ring(leader, chi, n_flyers, float(c)) if prev is not None else None
            except RuntimeError:
                st = None
        out.append(st)
        prev = st
    return out


# --------------------------------------------------------------------------------------------
# the period map of the linear ring: delay blocks, Bloch twist
# --------------------------------------------------------------------------------------------


def _steps_for(lag_min, gamma, c_max, n_steps):
    need = int(max(math.ceil(2.5 / lag_min), math.ceil(2 * gamma * c_max), 60))
    if n_steps is None:
        return need
    n = positive_int("n_steps", n_steps, minimum=8, maximum=20000)
    if n < need:
        raise ValueError(f"n_steps must be >= {need} here (the wake age must span 2.5 steps and h gamma max D'(U) "
                         f"<= 1/2); got {n_steps!r}")
    return n


def _sorted_eigs(Mo, keep):
    mu = np.linalg.eigvals(Mo)
    order = np.argsort(-np.abs(mu), axis=-1)
    return np.take_along_axis(mu, order, axis=-1)[..., :keep]


@dataclass(frozen=True, repr=False)
class BlochStability:
    r"""Floquet multipliers of a ring, per Bloch mode (immutable).

    Attributes
    ----------
    n_flyers : int
    k : ndarray of int, shape (n_modes,)
        Mode numbers, :math:`q=2\pi k/N`.
    q : ndarray, shape (n_modes,)
    multipliers : ndarray of complex, shape (n_modes, n_keep)
        The largest multipliers of each mode, largest modulus first.
    max_abs : ndarray, shape (n_modes,)
        Largest modulus per mode.  For mode 0 the translation's exact multiplier 1 is excluded
        (see ``translation``); ``max_abs[0]`` is the largest of the others.
    translation : complex
        The multiplier of mode 0 nearest 1 (a rigid translation of the ring: 1 exactly).
    stable : bool
        Every ``max_abs`` < 1.
    n_steps : int
    rk4_error : float
        Largest change of ``max_abs`` between n_steps / 2 and n_steps (the fixed-step engine's RK4 error).
    """

    n_flyers: int
    k: np.ndarray
    q: np.ndarray
    multipliers: np.ndarray
    max_abs: np.ndarray
    translation: complex
    stable: bool
    n_steps: int
    rk4_error: float

    def __repr__(self):
        i = int(np.argmax(self.max_abs))
        return (f"BlochStability(n_flyers={self.n_flyers}, modes={self.k.size}, stable={self.stable}, "
                f"max |mu| = {self.max_abs[i]:.6g} at k = {int(self.k[i])}, translation {abs(self.translation):.12f})")

    def of(self, k: int):
        """Multipliers of mode ``k`` (any integer; taken mod N)."""
        kk = int(k) % self.n_flyers
        hit = np.flatnonzero(self.k == kk)
        if hit.size == 0:
            raise ValueError(f"mode k = {k} is not in this result (modes {self.k.tolist()})")
        return self.multipliers[hit[0]]


def _bloch(gamma, F, c, lag, n, N, modes, keep):
    # modes k and N - k have complex-conjugate monodromies (real coefficients): compute k <= N/2 only
    red = np.minimum(modes, N - modes) % N
    uniq, inv = np.unique(red, return_inverse=True)
    Mo = delay_monodromy(gamma, F[None], c, lag, n, np.exp(-2j * np.pi * uniq / N))
    mu = _sorted_eigs(Mo, Mo.shape[-1])[inv]          # all of them: the translation may rank low
    return np.where((modes > N - modes)[:, None], np.conj(mu), mu)


def _bloch_result(gamma, coef_fn, N, modes, n_steps, keep, c_max, lag_min):
    n = _steps_for(lag_min, gamma, c_max, n_steps)
    n_half = max(n // 2, int(math.ceil(1.05 / lag_min)) + 1)

    def run(m):
        tg = np.arange(2 * m + 1) / (2 * m)
        F, c, lag = coef_fn(tg)
        return _bloch(gamma, F, c, lag, m, N, modes, keep)

    mu = run(n)
    mu_h = run(n_half)

    def reduce(mu):
        out = np.abs(mu[:, 0]).copy()
        tr = 1.0 + 0j
        z = np.flatnonzero(modes == 0)
        if z.size:
            row = mu[z[0]]
            j = int(np.argmin(np.abs(row - 1)))
            tr = complex(row[j])
            others = np.delete(row, j)
            out[z[0]] = np.max(np.abs(others))
        return out, tr

    mx, tr = reduce(mu)
    mx_h, _ = reduce(mu_h)
    err = float(np.max(np.abs(mx - mx_h)))
    mult = np.ascontiguousarray(mu[:, :keep])
    for a in (mult, mx):
        a.setflags(write=False)
    return mult, mx, tr, n, err


def ring_stability(state: RingState, *, modes=None, n_steps: int | None = None, keep: int = 6) -> BlochStability:
    r"""Bloch-mode Floquet multipliers of a symmetric passive ring.

    Parameters
    ----------
    state : RingState
    modes : sequence of int, optional
        Mode numbers k in [0, N - 1] (default all).  Modes k and N - k have complex-conjugate
        multipliers.
    n_steps : int, optional
        RK4 steps per period of the fixed-step engine (default: enough for a wake age of 2.5 steps and RK4
        stability).
    keep : int
        Multipliers kept per mode, >= 1.

    Returns
    -------
    BlochStability
    """
    if not isinstance(state, RingState):
        raise ValueError(f"state must be a RingState from passive_ring; got {type(state).__name__}")
    N = state.n_flyers
    modes = _modes(modes, N)
    keep = positive_int("keep", keep, minimum=1, maximum=64)
    probe = np.linspace(0, 1, 257)
    F, c, lag = state.coefficients(probe)
    mult, mx, tr, n, err = _bloch_result(state.leader.gamma, state.coefficients, N, modes, n_steps, keep,
                                         float(c.max()), float(lag.min()))
    k = modes.copy()
    q = 2 * np.pi * k / N
    for a in (k, q):
        a.setflags(write=False)
    return BlochStability(N, k, q, mult, mx, tr, bool(np.all(below_one(mx, EIGEN_BAND))), n, err)


def bloch_spectrum(ring, q, *, n_steps: int | None = None, keep: int = 4):
    r"""Largest multipliers of the Bloch equation at arbitrary wavenumbers ``q`` (rad per flyer).

    A ring of N flyers samples :math:`q=2\pi k/N`; the curve over :math:`0\le q\le\pi` holds every
    ring size at once.  ``ring`` is a :class:`RingState` or a closing
    :class:`RingSeparationFlapping`.  Returns ``(multipliers, n_steps)``, multipliers of shape
    (len(q), keep), largest modulus first (at q = 0 the translation's 1 is among them).
    """
    if isinstance(ring, RingState):
        coef, gamma = ring.coefficients, ring.leader.gamma
    elif isinstance(ring, RingSeparationFlapping) and ring.closes:
        full = _separation_coefficients(ring)

        def coef(t):
            Fb, cb, lb = full(t)
            return Fb[0], cb, lb
        gamma = ring.leader.gamma
    else:
        raise ValueError("ring must be a RingState or a RingSeparationFlapping whose sign pattern closes "
                         f"(in phase, or alternating with N even); got {ring!r}")
    q = grid("q", q)                        # finite wavenumbers, any real value (taken mod 2 pi)
    keep = positive_int("keep", keep, minimum=1, maximum=64)
    F, c, lag = coef(np.linspace(0, 1, 257))
    n = _steps_for(float(lag.min()), gamma, float(c.max()), n_steps)
    tg = np.arange(2 * n + 1) / (2 * n)
    F, c, lag = coef(tg)
    mu = _sorted_eigs(delay_monodromy(gamma, F[None], c, lag, n, np.exp(-1j * q)), keep)
    mu.setflags(write=False)
    return mu, n


def symmetric_states(leader: Leader, chi, n_flyers, gap, *, step: float = 0.05) -> list:
    r"""The distinct symmetric states of a passive ring at mean gap ``gap`` that two routes find.

    One by continuation in the gap from ``step`` up to ``gap`` (each Newton solve started from the
    state at the previous gap, steps at most ``step``), one by Newton started from the solo orbit.
    Several symmetric states can share a gap; the two routes can land on different ones.
    Returns the states found, distinct in mean speed (by more than :math:`10^{-8}`), slowest first.
    """
    N = positive_int("n_flyers", n_flyers, minimum=2, maximum=10**4)
    g = positive("gap", gap)
    step = in_range("step", step, 1e-3, 1.0)
    path = np.linspace(min(step, g), g, max(1, int(math.ceil(g / step))))
    found, prev = [], None
    for x in path:
        try:
            prev = passive_ring(leader, chi, N, N * float(x), guess=prev)
        except RuntimeError:
            prev = None
    if prev is not None:
        found.append(prev)
    try:
        found.append(passive_ring(leader, chi, N, N * g))
    except RuntimeError:
        pass
    out = []
    for st in sorted(found, key=lambda st: st.mean_speed):
        if not out or abs(st.mean_speed - out[-1].mean_speed) > 1e-8:
            out.append(st)
    return out


@dataclass(frozen=True, repr=False)
class RingMargins:
    r"""Stability margin of rings of several sizes on one symmetric state.

    Attributes
    ----------
    sizes : ndarray of int, shape (S,)
    worst : ndarray, shape (S,)
        Largest :math:`|\mu|` over the ring's Bloch modes :math:`q=2\pi k/N`, k = 1..N/2, and the
        multipliers at q = 0 other than the translation's 1.
    margin : ndarray, shape (S,)
        :math:`1-` ``worst`` (positive: every mode decays).
    worst_mode : ndarray of int, shape (S,)
        The k of the worst mode (0: the second multiplier at q = 0).
    exponent, coefficient : float
        Least-squares fit :math:`\text{margin}\approx c\,N^{p}` over the sizes whose worst mode is
        k = 1 (NaN if fewer than two); for a margin that vanishes like :math:`q^2` as
        :math:`q\to0`, :math:`p=-2`.
    """

    sizes: np.ndarray
    worst: np.ndarray
    margin: np.ndarray
    worst_mode: np.ndarray
    exponent: float
    coefficient: float

    def __repr__(self):
        return (f"RingMargins(sizes={self.sizes.tolist()}, margin={np.round(self.margin, 8).tolist()}, "
                f"exponent={self.exponent:.4f})")


def ring_margins(state: RingState, sizes, *, n_steps: int | None = None) -> RingMargins:
    r"""Margins :math:`1-\max|\mu|` of rings of ``sizes`` flyers on the symmetric ``state``.

    Every ring size samples the Bloch curve of ``state`` (:func:`bloch_spectrum`) at its own
    wavenumbers; the monodromies of the unique wavenumbers of all sizes are computed together (one call
    of the fixed-step engine).
    """
    if not isinstance(state, RingState):
        raise ValueError(f"state must be a RingState from passive_ring(); got {type(state).__name__}")
    Ns = np.atleast_1d(np.asarray(sizes))
    if Ns.ndim != 1 or Ns.size == 0 or not np.all(np.isfinite(Ns.astype(float))) or np.any(Ns != np.round(Ns)) \
            or np.any(Ns < 2) or np.any(Ns > 10**4):
        raise ValueError(f"sizes must be a non-empty 1-D sequence of integers in [2, 10000]; got {sizes!r}")
    Ns = Ns.astype(int)
    ks = [np.arange(1, N // 2 + 1) for N in Ns]
    q = np.unique(np.concatenate([2 * np.pi * k / N for k, N in zip(ks, Ns)] + [[0.0]]))
    mu, _ = bloch_spectrum(state, q, n_steps=n_steps, keep=3)
    a = np.abs(mu)
    at = {float(x): i for i, x in enumerate(q)}
    m0 = mu[at[0.0]]
    rest0 = float(np.max(np.abs(np.delete(m0, np.argmin(np.abs(m0 - 1))))))    # q = 0 without the translation
    worst, mode = np.empty(Ns.size), np.empty(Ns.size, dtype=int)
    for j, (k, N) in enumerate(zip(ks, Ns)):
        vals = np.concatenate([[rest0], [a[at[float(2 * np.pi * kk / N)], 0] for kk in k]])
        worst[j], mode[j] = float(vals.max()), int(np.argmax(vals))
    margin = 1 - worst
    use = (mode == 1) & (margin > 0)
    if use.sum() >= 2:
        p, lc = np.polyfit(np.log(Ns[use]), np.log(margin[use]), 1)
        expo, coef = float(p), float(np.exp(lc))
    else:
        expo = coef = float("nan")
    for arr in (Ns, worst, margin, mode):
        arr.setflags(write=False)
    return RingMargins(sizes=Ns, worst=worst, margin=margin, worst_mode=mode, exponent=expo, coefficient=coef)


def _modes(modes, N):
    if modes is None:
        return np.arange(N)
    m = np.atleast_1d(np.asarray(modes))
    if m.ndim != 1 or m.size == 0 or not np.all([float(v).is_integer() for v in m]) or np.any(m < 0) or np.any(m >= N):
        raise ValueError(f"modes must be integers in [0, n_flyers - 1 = {N - 1}]; got {modes!r}")
    return m.astype(int)


def bloch_growth(run, gap, k: int, *, t_fit=None, n_per_period: int = 1):
    r"""Amplitude of Bloch mode ``k`` in the gaps of a ring run, and its fitted growth per period.

    :math:`A_k(t)=|\sum_n(d_n(t)-d)e^{-2\pi ikn/N}|` at times ``t_fit`` (default the whole periods
    after the first, plus one half: away from the start-up breaking points); the growth per
    period is :math:`\exp` of the least-squares slope of :math:`\log A_k` over those times.

    Returns (t, A, growth).
    """
    from ..solvers.simulation import SimulationResult
    if not isinstance(run, SimulationResult) or not run.formation.closed:
        raise ValueError("run must be a SimulationResult of a ring (simulate(..., formation='ring'))")
    gap = positive("gap", gap)
    N = run.n_flyers
    k = positive_int("k", k, minimum=0, maximum=N - 1)
    if t_fit is None:
        t_fit = np.arange(1, int(math.floor(run.t_end - 0.5)) + 1) + 0.5
    t = np.asarray(t_fit, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(t < 0) or np.any(t > run.t_end):
        raise ValueError(f"t_fit must hold at least two times in [0, t_end = {run.t_end:g}]; got {t_fit!r}")
    g = run.gaps(t)                                     # rows d_2..d_N, then d_1
    g = np.concatenate([g[-1:], g[:-1]], axis=0) - gap  # d_1..d_N
    phase = np.exp(-2j * np.pi * k * np.arange(N) / N)
    A = np.abs(phase @ g)
    if np.any(A <= 0):
        raise ValueError(f"mode {k} is absent from the run (zero amplitude); perturb it")
    growth = float(np.exp(np.polyfit(t, np.log(A), 1)[0]))
    return t, A, growth


def bloch_gaps(d, k: int, n_flyers: int, epsilon) -> np.ndarray:
    r"""Initial gaps of a ring of ``n_flyers`` at mean gap ``d`` with Bloch mode ``k`` excited, shape (N,).

    :math:`d_n=d+\epsilon\cos(2\pi kn/N)`, :math:`n=1..N`, in the order ``simulate(..., formation="ring")``
    takes them (:math:`d_2..d_N`, then :math:`d_1`); for :math:`0<k<N` they add up to the circumference
    :math:`Nd`.
    """
    d = positive("d", d)
    N = positive_int("n_flyers", n_flyers, minimum=2)
    k = positive_int("k", k, minimum=0, maximum=N - 1)
    epsilon = in_range("epsilon", epsilon, 0.0, 0.1 * d)
    g = d + epsilon * np.cos(2 * np.pi * k * np.arange(1, N + 1) / N)
    return np.concatenate([g[1:], g[:1]])


def last_period_growth(run, gap, k: int) -> float:
    r"""Growth of Bloch mode ``k`` over the last whole period of a ring run (after the fast transients).

    :func:`bloch_growth` fitted between the two last half-integer times :math:`T-1` and :math:`T`.
    """
    from ..solvers.simulation import SimulationResult
    if not isinstance(run, SimulationResult) or not run.formation.closed:
        raise ValueError("run must be a SimulationResult of a ring (simulate(..., formation='ring'))")
    T = math.floor(run.t_end - 0.5) + 0.5
    if T < 1.5:
        raise ValueError(f"run must last at least two periods to have a last whole one; got t_end = {run.t_end:g}")
    return bloch_growth(run, gap, k, t_fit=[T - 1, T])[2]


# --------------------------------------------------------------------------------------------
# separation-preserving rings
# --------------------------------------------------------------------------------------------
class RingSeparationFlapping:
    r"""Separation-preserving flapping around a ring of ``n_flyers`` (immutable).

    Every flyer moves on the solo orbit of ``leader`` (its relative flapping is
    :math:`\sigma_nV_1`) at gap ``d`` behind the one ahead.  ``V(t)`` has shape (N,) + t.shape.

    Attributes
    ----------
    leader : Leader
    d, chi : float
    signs : ndarray of int, shape (N,)
    closes : bool
        True when the pattern is rotation invariant up to one overall sign per flyer (all
        in phase, or alternating with N even): then every flyer's block is the same.
    """

    def __init__(self, leader: Leader, d, chi, signs):
        check_equal_gamma(leader)
        self.leader = leader
        self.d, self.chi = check_gap("d", d), in_range("chi", chi, *CHI_RANGE)
        self.signs = np.array(signs, dtype=int)
        self.signs.setflags(write=False)
        self.n_flyers = N = self.signs.size
        prod = self.signs * np.roll(self.signs, 1)       # sigma_n sigma_{n-1}, cyclic
        self.closes = bool(np.all(prod == prod[0]))
        spec = SpectralLeader.get(leader, self.chi)
        a = 1 / self.chi + 2j * np.pi * spec.k
        z = np.exp(-self.d * spec.delta_unit * a)
        zj = z[None] ** np.arange(N)[:, None]             # (N, M)
        G = np.empty((N, spec.M), complex)
        for n in range(N):
            sig = self.signs[(n - np.arange(N)) % N]      # sigma_{n-j}, j = 0..N-1
            G[n] = (sig[:, None] * zj).sum(axis=0) / (1 - z ** N)
        n_s = max(512, 2 * spec.M)
        tg = np.arange(n_s) / n_s
        Vg = np.array([spec.evaluate(tg, G[n]) for n in range(N)])
        c = np.fft.rfft(Vg, axis=1) / n_s
        scale = np.max(np.abs(c))
        if np.max(np.abs(c[:, n_s // 4:])) > 1e-13 * scale:
            raise RuntimeError(f"ring separation-preserving flapping not resolved by {n_s} samples per period")
        nz = np.flatnonzero(np.max(np.abs(c), axis=0) > 1e-15 * scale)
        self.k_max = max(int(nz[-1]), 1)
        self._rows = FourierRows(c[:, :self.k_max + 1])

    def __repr__(self):
        pat = sign_string(self.signs)
        return (f"RingSeparationFlapping(gamma={self.leader.gamma:g}, d={self.d:g}, chi={self.chi:g}, "
                f"n_flyers={self.n_flyers}, signs={pat!r}, closes={self.closes})")

    def V(self, t):
        r"""Flapping velocities, shape (N,) + t.shape; row n-1 is :math:`V_n(t)`."""
        t = np.asarray(t, dtype=float)
        rows = np.arange(self.n_flyers).reshape((-1,) + (1,) * t.ndim)
        return self._rows(rows, t[None])

    def derivative(self, t):
        r""":math:`\dot V_n(t)`, shape (N,) + t.shape (exact derivative of the Fourier series)."""
        t = np.asarray(t, dtype=float)
        rows = np.arange(self.n_flyers).reshape((-1,) + (1,) * t.ndim)
        return self._rows.derivative(np.broadcast_to(rows, (self.n_flyers,) + t.shape),
                                     np.broadcast_to(t[None], (self.n_flyers,) + t.shape))

    def rms(self):
        r""":math:`\|V_n\|_2=(\int_0^1V_n^2dt)^{1/2}` per flyer, shape (N,) (Parseval)."""
        c = self._rows.c                                   # one-sided with factor 2 for k >= 1
        return np.sqrt(np.abs(c[:, 0]) ** 2 + 0.5 * np.sum(np.abs(c[:, 1:]) ** 2, axis=1))

    def residual(self, t):
        r"""Closing residual :math:`V_n(t)-\sigma_nV_1(t)-V_{n-1}(t_2)e^{-(t-t_2)/\chi}` for every n (cyclic).

        Evaluated with :meth:`Leader.earlier_time` in physical time: an independent check of the
        uniformised-time construction; shape (N,) + t.shape.
        """
        t = np.asarray(t, dtype=float)
        s = self.leader.earlier_time(t, self.d)
        V, Vs = self.V(t), self.V(s)
        model = self.leader.model
        up = np.roll(Vs, 1, axis=0)
        B = model.relative_flapping(V, up, model.kernel(self.chi)((t - s)[None]))
        return B - self.signs.reshape((-1,) + (1,) * t.ndim) * self.leader.flapping(t)[None]

    def flappings(self) -> list:
        """One :class:`~flapping_formations.Flapping` per flyer, for ``simulate(..., formation='ring')``.

        Built from the Fourier series with ``normalize=False`` (these velocities have a mean and are
        not normalised), so that ``simulate`` tabulates them.
        """
        from ..model.flapping import Flapping

        def make(n):
            def f(t):
                t = np.asarray(t, dtype=float)
                return self._rows(np.full(t.shape, n), t)

            def df(t):
                t = np.asarray(t, dtype=float)
                return self._rows.derivative(np.full(t.shape, n), t)
            return Flapping(func=f, dfunc=df, label=f"ring separation-preserving V_{n + 1}", normalize=False)
        return [make(n) for n in range(self.n_flyers)]


def ring_separation_flapping(leader: Leader, d, chi, n_flyers, signs="in-phase") -> RingSeparationFlapping:
    r"""Separation-preserving flapping on a ring (see the module docstring).

    Parameters
    ----------
    leader : Leader
        The solo flyer every ring flyer reproduces (:math:`\gamma`, drag law, flapping :math:`V_1`).
    d : float
        Gap, > 0 (circumference N d).
    chi : float
        In :math:`[0.01, 10^4]`.
    n_flyers : int
        N >= 2.
    signs : {'in-phase', 'out-of-phase'} or sequence of +1/-1 of length N
        :math:`\sigma_n`; 'out-of-phase' is :math:`(-1)^{n+1}`, which for odd N puts flyers N and 1
        in phase (the pattern cannot alternate all the way round).
    """
    check_leader(leader)
    N = positive_int("n_flyers", n_flyers, minimum=2, maximum=10**4)
    return RingSeparationFlapping(leader, d, chi, parse_signs(signs, N))


def _separation_coefficients(sep: RingSeparationFlapping):
    leader, d = sep.leader, sep.d
    model = leader.model
    kernel = model.kernel(sep.chi, checked=False)

    def coef(tg):
        s = leader.earlier_time(tg, d)
        Vs, dVs = sep.V(s), sep.derivative(s)
        up = (np.arange(sep.n_flyers) - 1) % sep.n_flyers
        F = model.block_coefficient(sep.signs[:, None] * leader.flapping(tg)[None], Vs[up], dVs[up],
                                    (tg - s)[None], leader.U(s)[None], kernel)
        return F, model.damping(leader.U(tg)), tg - s
    return coef


def ring_separation_stability(sep: RingSeparationFlapping, *, n_steps: int | None = None, keep: int = 6
                              ) -> BlochStability:
    r"""Floquet multipliers of a separation-preserving ring.

    When the pattern closes (``sep.closes``) every block is the same and the result holds one
    row per Bloch mode k = 0..N-1.  Otherwise the whole ring is one unit cell: a single row
    (``k = [0]``) with the multipliers of the full N-block monodromy.
    """
    if not isinstance(sep, RingSeparationFlapping):
        raise ValueError(f"sep must be a RingSeparationFlapping; got {type(sep).__name__}")
    keep = positive_int("keep", keep, minimum=1, maximum=64)
    N = sep.n_flyers
    coef = _separation_coefficients(sep)
    probe = np.linspace(0, 1, 257)
    F, c, lag = coef(probe)
    gamma = sep.leader.gamma
    if sep.closes:
        modes = np.arange(N)
        def first_block(t):              # every block is the same: the unit cell is one flyer
            Fb, cb, lb = coef(t)
            return Fb[0], cb, lb
        mult, mx, tr, n, err = _bloch_result(gamma, first_block, N, modes, n_steps, keep, float(c.max()),
                                             float(lag.min()))
        return BlochStability(N, modes, 2 * np.pi * modes / N, mult, mx, tr, bool(np.all(below_one(mx, EIGEN_BAND))), n, err)
    n = _steps_for(float(lag.min()), gamma, float(c.max()), n_steps)
    res = []
    for m in (max(n // 2, int(math.ceil(1.05 / lag.min())) + 1), n):
        tg = np.arange(2 * m + 1) / (2 * m)
        Fm, cm, lm = coef(tg)
        Mo = delay_monodromy(gamma, Fm, cm, lm, m, 1.0)
        mu = _sorted_eigs(Mo, Mo.shape[-1])[0]
        j = int(np.argmin(np.abs(mu - 1)))
        res.append((mu, complex(mu[j]), float(np.max(np.abs(np.delete(mu, j))))))
    mu, tr, mx = res[1]
    mult = mu[None, :keep].copy()
    mxa = np.array([mx])
    err = abs(mx - res[0][2])
    k = np.array([0])
    for a in (mult, mxa, k):
        a.setflags(write=False)
    return BlochStability(N, k, np.zeros(1), mult, mxa, tr, below_one(mx, EIGEN_BAND), n, float(err))


@dataclass(frozen=True, repr=False)
class RingComparison:
    r"""A separation-preserving ring against the open line of the same N and d (immutable).

    Attributes
    ----------
    n_flyers : int
    d, chi : float
    signs : str or tuple
    ring_rms, line_rms : ndarray, shape (N,)
        :math:`\|V_n\|_2` of every flyer (the line's flyer 1 is the leader, :math:`1/\sqrt2`).
    ring_cost, line_cost : float
        Mean of :math:`\|V_n\|_2` over the flyers.
    ring_max_abs : float
        Largest Floquet multiplier modulus of the ring (translation excluded).
    line_max_abs : float
        Largest block multiplier modulus of the line (:func:`~flapping_formations.chain_stability`).
    ring_closes : bool
    """

    n_flyers: int
    d: float
    chi: float
    signs: object
    ring_rms: np.ndarray
    line_rms: np.ndarray
    ring_cost: float
    line_cost: float
    ring_max_abs: float
    line_max_abs: float
    ring_closes: bool

    @property
    def ring_stable(self) -> bool:
        """The ring's multipliers below 1 beyond the band of a large delayed monodromy (:mod:`~flapping_formations.numerics.neutral`)."""
        return below_one(self.ring_max_abs, EIGEN_BAND)

    @property
    def line_stable(self) -> bool:
        """The line's 2 x 2 blocks below 1 beyond the neutral band (:mod:`~flapping_formations.numerics.neutral`)."""
        return below_one(self.line_max_abs)

    def __repr__(self):
        return (f"RingComparison(N={self.n_flyers}, d={self.d:g}, signs={self.signs!r}: cost ring "
                f"{self.ring_cost:.5f} / line {self.line_cost:.5f}, max|mu| ring {self.ring_max_abs:.4f} / line "
                f"{self.line_max_abs:.4f})")


def compare_ring_line(leader: Leader, d, chi, n_flyers, signs="in-phase", *, n_steps: int | None = None
                      ) -> RingComparison:
    r"""Cost and stability of separation-preserving flapping on a ring and on the open line (same N, d, signs)."""
    from ..analysis.floquet import chain_stability
    from ..analysis.separation import separation_flapping
    ring = ring_separation_flapping(leader, d, chi, n_flyers, signs)
    st = ring_separation_stability(ring, n_steps=n_steps)
    line = separation_flapping(leader, d, chi, ring.n_flyers, ring.signs)
    cs = chain_stability(leader, d, chi, ring.n_flyers, ring.signs)
    rr, lr = ring.rms(), line.rms()
    for a in (rr, lr):
        a.setflags(write=False)
    return RingComparison(ring.n_flyers, ring.d, ring.chi, signs if isinstance(signs, str) else tuple(ring.signs),
                          rr, lr, float(rr.mean()), float(lr.mean()), float(np.max(st.max_abs)),
                          float(np.max(cs.max_abs)), ring.closes)


# --------------------------------------------------------------------------------------------
# families of symmetric states and nonlinear checks of their Bloch modes
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RingFamily:
    r"""Symmetric states of passive rings along the gap with their Bloch spectra (what :func:`ring_family` returns).

    Attributes
    ----------
    states : list of RingState
        The states found, by increasing gap (gaps where Newton failed are left out).
    q : ndarray, shape (n_q,)
        Bloch wavenumbers in :math:`[0,\pi]`, ``q[0] = 0``.
    spectra : dict of float -> ndarray, shape (n_q, keep)
        :math:`|\mu|` of the Bloch equation at ``q`` by gap, largest first.
    worst : ndarray, shape (len(states),)
        Largest multiplier of each state with the translation excluded: the leading one over
        :math:`q>0` and the second at :math:`q=0` (where the translation's 1 leads when nothing grows).
    """

    states: list
    q: np.ndarray
    spectra: dict
    worst: np.ndarray

    @property
    def gaps(self) -> np.ndarray:
        """The states' gaps, shape (len(states),)."""
        return np.array([st.gap for st in self.states])

    @property
    def stable(self) -> np.ndarray:
        """No Bloch mode grows, for any ring size, shape (len(states),)."""
        return self.worst < 1

    def nearest(self, d) -> int:
        """Index of the state whose gap is nearest ``d``."""
        return int(np.argmin(np.abs(self.gaps - float(d))))

    def stable_intervals(self) -> list:
        """Runs of consecutive stable states as ``(first gap, last gap)`` pairs (the sampled gaps themselves)."""
        from ..analysis.separation import intervals_where
        return intervals_where(self.gaps, self.stable, endpoints="samples")

    def state(self, d) -> RingState:
        """The family's state at the gap ``d`` (to :math:`10^{-9}`; where several states share a gap, the family's), else
        a new :func:`passive_ring` at ``d`` from the solo orbit."""
        st = self.states[self.nearest(d)]
        if abs(st.gap - float(d)) < 1e-9:
            return st
        return passive_ring(st.leader, st.chi, st.n_flyers, st.n_flyers * float(d))


def ring_family(leader: Leader, chi, n_flyers, gaps, q, *, keep: int = 2, progress=None) -> RingFamily:
    r"""Symmetric states of passive rings of ``n_flyers`` at the mean ``gaps`` and their Bloch spectra at ``q``.

    The states are continued along the gaps (:func:`passive_ring_family`); each state's spectrum is
    :func:`bloch_spectrum` with ``keep`` multipliers per wavenumber.  ``progress`` wraps the loop
    over states (a callable ``progress(iterable, label)``, e.g. ``figures.progress``).
    """
    N = positive_int("n_flyers", n_flyers, minimum=2, maximum=10**4)
    q = np.asarray(q, dtype=float)
    if q.ndim != 1 or q.size < 2 or q[0] != 0 or np.any(np.diff(q) <= 0) or q[-1] > np.pi:
        raise ValueError(f"q must be increasing wavenumbers in [0, pi] starting at 0, at least two; got {q!r}")
    keep = positive_int("keep", keep, minimum=2)
    states = [st for st in passive_ring_family(leader, chi, N, N * np.asarray(gaps, dtype=float)) if st is not None]
    loop = states if progress is None else progress(states, "Bloch spectra")
    spectra = {st.gap: np.abs(bloch_spectrum(st, q, keep=keep)[0]) for st in loop}
    worst = np.array([max(spectra[st.gap][1:, 0].max(), spectra[st.gap][0, 1]) for st in states])
    return RingFamily(states, q, spectra, worst)


@dataclass(frozen=True)
class BlochRun:
    r"""A nonlinear ring run with one Bloch mode of its gaps excited (what :func:`bloch_run` returns).

    Attributes
    ----------
    gap : float
        Mean gap :math:`d`.
    k : int
        The excited mode.
    t, amplitude : ndarray, shape (n_t,)
        Half-integer times and :math:`A_k(t)` there (:func:`bloch_growth`).
    multiplier : float
        Leading :math:`|\mu|` of mode ``k`` from the linear ring.
    growth : float
        Growth of :math:`A_k` over the last whole period (:func:`last_period_growth`).
    drift : float
        Largest change of the circumference over the run.
    mean_speed : float
        Mean speed of the ring's flyers on the unperturbed state.
    """

    gap: float
    k: int
    t: np.ndarray
    amplitude: np.ndarray
    multiplier: float
    growth: float
    drift: float
    mean_speed: float

    @property
    def difference(self) -> float:
        """Relative difference of the nonlinear growth from the multiplier."""
        return self.growth / self.multiplier - 1


def bloch_run(ring, k: int, t_end, epsilon, *, stability=None, rtol: float = 1e-11, atol: float = 1e-13) -> BlochRun:
    r"""Run ``ring`` nonlinearly with Bloch mode ``k`` of its gaps widened by ``epsilon`` and compare with its multiplier.

    Parameters
    ----------
    ring : RingState or RingSeparationFlapping
        A passive ring started on its symmetric state (every flyer's history is the state's orbit,
        :meth:`RingState.as_leader`), or a separation-preserving ring flapping as computed.
    k : int
        The mode, :math:`0\le k<N`.
    t_end : float
        Periods of the run (``simulate(..., formation="ring")``: the delay engine, the method of steps
        with DOP853 steps at ``rtol``, ``atol``).
    epsilon : float
        Size of the perturbation of the gaps (:func:`bloch_gaps`).
    stability : BlochStability, optional
        The ring's linear stability if already computed (:func:`ring_stability` or
        :func:`ring_separation_stability`).
    """
    from ..solvers.simulation import simulate
    if isinstance(ring, RingState):
        N = ring.n_flyers
        gap, H = ring.gap, ring.as_leader()
        run = simulate(H, ring.leader.flapping, N, t_end, formation="ring", gaps=bloch_gaps(gap, k, N, epsilon),
                       U0=H.U0, chi=ring.chi, rtol=rtol, atol=atol)
        stability = ring_stability(ring) if stability is None else stability
    elif isinstance(ring, RingSeparationFlapping):
        N, gap = ring.n_flyers, ring.d
        run = simulate(ring.leader, ring.flappings(), N, t_end, formation="ring", gaps=bloch_gaps(gap, k, N, epsilon),
                       chi=ring.chi, rtol=rtol, atol=atol)
        stability = ring_separation_stability(ring) if stability is None else stability
    else:
        raise ValueError(f"ring must be a RingState or a RingSeparationFlapping; got {type(ring).__name__}")
    k = int(k)
    C = ring.circumference if isinstance(ring, RingState) else N * gap
    drift = float(np.max(np.abs(run.gaps(np.linspace(0, run.t_end, 200)).sum(axis=0) - C)))
    t, A, _ = bloch_growth(run, gap, k, t_fit=np.arange(0, int(math.floor(run.t_end - 0.5)) + 1) + 0.5)
    speed = ring.mean_speed if isinstance(ring, RingState) else ring.leader.mean_speed
    return BlochRun(gap, k, t, A, float(abs(stability.of(k)[0])), float(last_period_growth(run, gap, k)), drift,
                    float(speed))


# --------------------------------------------------------------------------------------------
# a closed ring under feedback: the chain's harmonic-balance transfer with the periodic closure
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FeedbackBloch:
    r"""Bloch multipliers of a closed ring of flyers under feedback (what :func:`feedback_bloch` returns).

    Attributes
    ----------
    law : FeedbackFlapping
    q : ndarray, shape (n_q,)
        Wavenumbers (rad per flyer).
    multipliers : ndarray of complex, shape (n_q,)
        Floquet multiplier per period :math:`\mu=e^{i\omega}` of the mode followed from ``guess``.
    omega : ndarray of complex, shape (n_q,)
        Complex Floquet frequencies (:math:`\operatorname{Im}\omega<0`: the mode grows).
    residual : float
        Largest distance of the closed transfer's eigenvalue from :math:`e^{iq}` at the solution.
    n_harmonics : int
    """

    law: object
    q: np.ndarray
    multipliers: np.ndarray
    omega: np.ndarray
    residual: float
    n_harmonics: int


def feedback_bloch(lattice, n: int, law, q, guess, *, n_harmonics: int = 8, n_continuation: int = 8,
                   tol: float = 1e-11) -> FeedbackBloch:
    r"""Bloch multipliers of a ring whose flyers all move on the deep lattice orbit of follower ``n`` under ``law``.

    The chain's flyer-to-flyer map (:class:`~flapping_formations.beyond.feedback.TransferParts`),
    :math:`x_n=A(\omega)x_{n-1}+B(\omega)x_{n-2}`, closed periodically: a Bloch mode
    :math:`x_n=e^{iqn}y` with :math:`y(t+1)=e^{i\omega}y(t)` exists where :math:`e^{iq}` is an
    eigenvalue of :math:`A(\omega)+e^{-iq}B(\omega)`, for complex :math:`\omega`.  Newton's method
    in :math:`\omega` (derivative by central differences; the operators are analytic in
    :math:`\omega`), from the passive multipliers ``guess`` and continued in the gains
    (:math:`g\cdot(k_p,k_d,k_\varphi)`, :math:`g=0\to1` in ``n_continuation`` steps; the sensing delay fixed).

    Parameters
    ----------
    lattice : Lattice
        A passive lattice (:func:`~flapping_formations.beyond.passive.passive_lattice`).
    n : int
        Follower whose orbit gives the coefficients, in [2, N].
    law : FeedbackFlapping
    q : array
        Wavenumbers, finite.
    guess : array of complex
        Passive multipliers of the modes to follow, one per ``q``, non-zero (e.g. from :func:`bloch_spectrum`).
    n_harmonics : int
        Harmonics each side, in [1, (steps_per_period - 2) / 4].
    n_continuation : int
        Continuation steps in the gains, in [0, 200]; 0: ``guess`` already holds the multipliers under ``law``.
    tol : float
        Newton stops when the update of :math:`\omega` is below ``tol``, in :math:`[10^{-14},10^{-6}]`.
    """
    from . import feedback as fb
    from . import passive as pv
    from ..model.feedback import FeedbackFlapping
    if not isinstance(lattice, pv.Lattice):
        raise ValueError(f"lattice must be a Lattice; got {type(lattice).__name__}")
    n = positive_int("n", n, minimum=2, maximum=lattice.n_flyers)
    if not isinstance(law, FeedbackFlapping):
        raise ValueError(f"law must be a FeedbackFlapping; got {type(law).__name__}")
    q = grid("q", q)
    g0 = np.atleast_1d(np.asarray(guess, dtype=complex))
    if g0.shape != q.shape or not np.all(np.isfinite(g0)) or np.any(g0 == 0):
        raise ValueError(f"guess must hold one finite non-zero multiplier per wavenumber ({q.size}); got {guess!r}")
    J = positive_int("n_harmonics", n_harmonics, minimum=1, maximum=max(1, (lattice.steps_per_period - 2) // 4))
    steps = positive_int("n_continuation", n_continuation, minimum=0, maximum=200)
    tol = in_range("tol", tol, 1e-14, 1e-6)
    m = 2 * J + 1
    zq = np.exp(1j * q)

    def closed(w, lw):
        T = fb.TransferParts(lattice, n, w, J).matrices(lw)
        ev = np.linalg.eigvals(T[:, :m, :m] + np.exp(-1j * q)[:, None, None] * T[:, :m, m:])
        i = np.argmin(np.abs(ev - zq[:, None]), axis=1)
        return ev[np.arange(q.size), i] - zq

    w = -1j * np.log(g0)
    gains = [1.0] if law.passive or steps == 0 else np.linspace(0.0, 1.0, steps + 1)[1:]
    for g in gains:
        lw = FeedbackFlapping(k_p=g * law.k_p, k_d=g * law.k_d, k_phi=g * law.k_phi, tau_s=law.tau_s, u_max=law.u_max)
        def residual(w, lw=lw, h=1e-6):
            return closed(w, lw), (closed(w + h, lw) - closed(w - h, lw)) / (2 * h)
        w = newton(residual, w, rtol=tol, scale=0.0, max_iter=40, what="the ring's Bloch frequency",
                   hint="a smaller continuation step (n_continuation), or another guess")
    res = float(np.max(np.abs(closed(w, law))))
    mu = np.exp(1j * w)
    for a in (q, mu, w):
        a.setflags(write=False)
    return FeedbackBloch(law=law, q=q, multipliers=mu, omega=w, residual=res, n_harmonics=J)


@dataclass(frozen=True)
class NeutralBloch:
    r"""A neutral Bloch mode of a ring under feedback and the open chain's transfer there (what :func:`neutral_bloch` returns).

    Attributes
    ----------
    law : FeedbackFlapping
    q : float
        Wavenumber where the followed ring mode has :math:`|\mu|=1`.
    omega : float
        Its real Floquet frequency, :math:`\mu=e^{i\omega}`.
    multiplier : complex
        The ring's :math:`\mu` there.
    chain_eigenvalue : complex
        Eigenvalue of the chain's flyer-to-flyer map
        (:meth:`~flapping_formations.beyond.feedback.TransferParts.matrices`) at the real frequency
        :math:`|\omega|` nearest :math:`e^{\pm iq}` (the sign of :math:`\omega`): the two must coincide.
    chain_rho : float
        The chain's spectral radius at :math:`|\omega|`.
    """

    law: object
    q: float
    omega: float
    multiplier: complex
    chain_eigenvalue: complex
    chain_rho: float

    @property
    def mismatch(self) -> float:
        r""":math:`|\lambda_{\rm chain}-e^{\pm iq}|`."""
        return float(abs(self.chain_eigenvalue - np.exp(1j * np.sign(self.omega) * self.q)))


def neutral_bloch(lattice, n: int, law, ring, bracket, *, n_harmonics: int = 8, n_continuation: int = 8,
                  xtol: float = 1e-12) -> NeutralBloch:
    r"""Where, between the wavenumbers ``bracket``, the ring's leading Bloch mode under ``law`` is neutral.

    The mode is the largest multiplier of the passive ``ring`` (:func:`bloch_spectrum`, on the fixed-step engine),
    continued to ``law`` by :func:`feedback_bloch` at both ends of ``bracket``; :math:`|\mu(q)|=1`
    is then bracketed (Brent, each evaluation started from the last).  There the ring's mode
    oscillates at a real frequency :math:`\omega`, and the open chain's transfer at :math:`|\omega|`
    must have the eigenvalue :math:`e^{\pm iq}`: a wave passing every flyer unchanged in size.

    Parameters
    ----------
    lattice, n, law, n_harmonics, n_continuation
        As in :func:`feedback_bloch`.
    ring : RingState
        The passive ring at the lattice's deep spacing (its multipliers start the continuation).
    bracket : (float, float)
        Wavenumbers :math:`0<q_a<q_b\le\pi` with :math:`|\mu|-1` of opposite signs at the two.
    xtol : float
        Brent's tolerance in q, in :math:`[10^{-14},10^{-4}]`.
    """
    from scipy.optimize import brentq
    from . import feedback as fb
    if not isinstance(ring, RingState):
        raise ValueError(f"ring must be a RingState from passive_ring; got {type(ring).__name__}")
    try:
        a, b = (float(v) for v in bracket)
    except (TypeError, ValueError):
        raise ValueError(f"bracket must be two wavenumbers (q_a, q_b); got {bracket!r}") from None
    if not 0.0 < a < b <= np.pi + 1e-12:
        raise ValueError(f"bracket must satisfy 0 < q_a < q_b <= pi; got {bracket!r}")
    xtol = in_range("xtol", xtol, 1e-14, 1e-4)
    start = bloch_spectrum(ring, [a, b], keep=1)[0][:, 0]
    ends = feedback_bloch(lattice, n, law, [a, b], start, n_harmonics=n_harmonics, n_continuation=n_continuation)
    fa, fb_ = (float(abs(m)) - 1.0 for m in ends.multipliers)
    if fa * fb_ > 0:
        raise ValueError(f"bracket must hold a neutral mode: |mu| - 1 = {fa:.3g} and {fb_:.3g} at its ends have one sign")
    last = {"q": a, "mu": complex(ends.multipliers[0])}

    def excess(q):
        r = feedback_bloch(lattice, n, law, [q], [last["mu"]], n_harmonics=n_harmonics, n_continuation=0)
        last["q"], last["mu"] = q, complex(r.multipliers[0])
        return abs(last["mu"]) - 1.0

    qc = float(brentq(excess, a, b, xtol=xtol))
    excess(qc)
    mu = last["mu"]
    w = float(np.angle(mu))
    parts = fb.transfer_parts(lattice, n, [abs(w)], n_harmonics=n_harmonics)
    ev = np.linalg.eigvals(parts.matrices(law))[0]
    target = np.exp(1j * np.sign(w) * qc)
    lam = complex(ev[int(np.argmin(np.abs(ev - target)))])
    return NeutralBloch(law=law, q=qc, omega=w, multiplier=mu, chain_eigenvalue=lam, chain_rho=float(np.max(np.abs(ev))))


# --------------------------------------------------------------------------------------------
# the feedback chain's transfer closed into a ring (feedback_bloch), against the passive ring
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RingClosure:
    r"""The chain's flyer-to-flyer map closed periodically, checked against the passive ring (immutable).

    Attributes
    ----------
    ring : RingState
        The passive ring at the gap of the follower whose orbit gives the coefficients
        (:func:`~flapping_formations.beyond.rings.passive_ring`).
    q : ndarray, shape (n_q,)
        The wavenumbers sampled, in :math:`(0,\pi]`.
    ring_multipliers : ndarray of complex, shape (n_q,)
        The passive ring's largest Bloch multipliers (:func:`~flapping_formations.beyond.rings.bloch_spectrum`,
        on the fixed-step engine).
    passive, controlled : FeedbackBloch
        The closed chain's multipliers of those modes without gains and under ``law``.
    neutral : NeutralBloch
        Where the leading mode under ``neutral_law`` turns neutral, and the open chain's eigenvalue there.
    """

    ring: object
    q: np.ndarray
    ring_multipliers: np.ndarray
    passive: object
    controlled: object
    neutral: object

    @property
    def difference(self) -> float:
        """Largest distance between the closed chain's passive multipliers and the ring's."""
        return float(np.max(np.abs(self.passive.multipliers - self.ring_multipliers)))

    @property
    def ring_max(self) -> float:
        """Largest modulus of the passive ring's multipliers."""
        return float(np.max(np.abs(self.ring_multipliers)))

    @property
    def controlled_max(self) -> float:
        """Largest modulus of the multipliers under ``law``."""
        return float(np.max(np.abs(self.controlled.multipliers)))


def ring_closure(lattice, n: int, law, neutral_law, *, n_q: int = 8,
                 n_ring: int = 8, n_steps: int = 240, bracket=(np.pi / 2, 3 * np.pi / 4),
                 n_harmonics: int = 8) -> RingClosure:
    r"""The flyers of ``lattice`` closed into a ring on the deep orbit of follower ``n``, with and without feedback.

    The passive ring of ``n_ring`` flyers at follower ``n``'s mean gap (any size samples the same
    Bloch curve) gives the largest multipliers at ``n_q`` wavenumbers in :math:`[\pi/n_q,\pi]` (the
    fixed-step engine, ``n_steps`` RK4 steps per period); the chain's transfer closed periodically
    (:func:`~flapping_formations.beyond.rings.feedback_bloch`) must reproduce them without gains,
    and is continued from them to ``law``; :func:`~flapping_formations.beyond.rings.neutral_bloch`
    finds where the leading mode under ``neutral_law`` is neutral within ``bracket``.

    Parameters
    ----------
    lattice : Lattice
        A passive lattice.
    n : int
        Follower whose orbit gives the coefficients, in [2, N].
    law, neutral_law : FeedbackFlapping
    n_q, n_ring : int
        Wavenumbers sampled, in [1, 200]; flyers of the passive ring, in [2, 200].
    n_steps : int
        RK4 steps per period of the passive ring's Bloch equation, in [20, 10000].
    bracket : (float, float)
        Wavenumbers between which the neutral mode is sought (:func:`~flapping_formations.beyond.rings.neutral_bloch`).
    n_harmonics : int
        As in :func:`~flapping_formations.beyond.rings.feedback_bloch`.
    """
    from ..model.feedback import FeedbackFlapping
    from . import passive as pv
    if not isinstance(lattice, pv.Lattice) or lattice.kind != "passive":
        raise ValueError(f"lattice must be a passive Lattice; got {type(lattice).__name__}")
    n = positive_int("n", n, minimum=2, maximum=lattice.n_flyers)
    for name, value in (("law", law), ("neutral_law", neutral_law)):
        if not isinstance(value, FeedbackFlapping):
            raise ValueError(f"{name} must be a FeedbackFlapping; got {type(value).__name__}")
    n_q = positive_int("n_q", n_q, minimum=1, maximum=200)
    n_ring = positive_int("n_ring", n_ring, minimum=2, maximum=200)
    n_steps = positive_int("n_steps", n_steps, minimum=20, maximum=10000)
    ring = passive_ring(lattice.leader, lattice.chi, n_ring, n_ring * float(lattice.mean_gap[n - 1]))
    q = np.linspace(np.pi / n_q, np.pi, n_q)
    mu = bloch_spectrum(ring, q, keep=1, n_steps=n_steps)[0][:, 0]
    passive = feedback_bloch(lattice, n, FeedbackFlapping(), q, mu, n_harmonics=n_harmonics)
    controlled = feedback_bloch(lattice, n, law, q, mu, n_harmonics=n_harmonics)
    neutral = neutral_bloch(lattice, n, neutral_law, ring, bracket, n_harmonics=n_harmonics)
    for A in (q, mu):
        A.setflags(write=False)
    return RingClosure(ring=ring, q=q, ring_multipliers=mu, passive=passive, controlled=controlled, neutral=neutral)
