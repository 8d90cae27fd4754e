r"""Separation-preserving flapping: the velocities :math:`V_n(t)` that keep every gap equal to ``d``.

If every follower moves exactly like the leader, :math:`X_n(t)=X_1(t)-(n-1)d`, each one
meets the wake laid at :math:`t_2(t)=X_1^{-1}(X_1(t)-d)` and must flap with

.. math::  V_n(t)=\sigma_nV_1(t)+V_{n-1}(t_2(t))\,e^{-(t-t_2(t))/\chi},\qquad \sigma_n=\pm1,

or explicitly :math:`V_n(t)=\sum_{j=0}^{n-1}\sigma_{n-j}V_1(t_{j+1})e^{-(t-t_{j+1})/\chi}`
with :math:`t_{j+1}(t)=X_1^{-1}(X_1(t)-jd)`.

Uniformised time
----------------
With :math:`\xi=X_1(t)/\bar U` (a reparametrisation of time that advances by one per
period) the earlier times are pure shifts, :math:`\xi(t_{j+1})=\xi(t)-j\delta`,
:math:`\delta=d/\bar U`, and writing :math:`t(\xi)=\xi+\psi(\xi)` with :math:`\psi` periodic,

.. math::  V_n(t)=e^{-\psi(\xi)/\chi}\sum_k \hat h_k\,G_n(k)\,e^{2\pi ik\xi},\qquad
           G_n(k)=\sum_{j=0}^{n-1}\sigma_{n-j}e^{-j\delta(1/\chi+2\pi ik)},

where :math:`\hat h_k` are the Fourier coefficients of :math:`h(\xi)=e^{\psi(\xi)/\chi}V_1(t(\xi))`.
This is exact for every :math:`\gamma`: the paper's small-:math:`\gamma` transfer factors are
:math:`G_n` with :math:`\psi\to0` and :math:`\delta\to\tilde d=d/(1+C)`.  The limit
:math:`n\to\infty` is the fixed point of a linear recursion, here diagonal:
:math:`G_\infty(k)=1/(1-e^{-\delta(1/\chi+2\pi ik)})` in phase and
:math:`1/(1+e^{-\delta(1/\chi+2\pi ik)})` for the sign-modified out-of-phase limit
:math:`\lim(-1)^{n+1}V_n`.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ._validate import in_range, positive, positive_int
from .neutral import below_one
from .model import ExponentialWake
from .signs import parse_signs, sign_string
from .solo import Leader

__all__ = ["SeparationFlapping", "LimitFlapping", "separation_flapping", "limit_flapping",
           "limit_fourier_sweep", "FourierSweep", "SpectralLeader", "StrategyComparison", "compare_strategies",
           "ConvergenceInN", "convergence_in_n", "intervals_where", "leader_at"]


CHI_RANGE = (1e-2, 1e4)   # beyond: exp(+-psi/chi) overflows, or the zero mode loses ~chi * eps of accuracy


def _chi(chi) -> float:
    return in_range("chi", chi, *CHI_RANGE)


def _check_d_chi(d, chi):
    return positive("d", d), _chi(chi)


def check_equal_gamma(leader: Leader) -> None:
    """Separation-preserving flapping needs one gamma for every flyer and the exponential wake."""
    model = leader.model
    if not model.uniform:
        raise ValueError(f"separation-preserving flapping V_n = sigma_n V_1 + wake (and its limit n -> oo) needs one "
                         f"gamma for every flyer; the leader's model has gamma = {list(model.gamma)} (for unequal "
                         f"flyers use separation_flapping / fleets.fleet_flapping, finite chains only)")
    if model.wake is not ExponentialWake:
        raise ValueError(f"separation-preserving flapping is computed in uniformised time for the exponential wake "
                         f"kernel only; the leader's model has wake = {model.wake.__name__}")


_TIMES_BUDGET = 128 * 2**20           # bytes kept by leader_at (least recently used entries go first)
_times_cache: OrderedDict = OrderedDict()
_times_bytes = 0


def leader_at(leader: Leader, t, d, n: int, *, derivative: bool = True):
    r"""The earlier times :math:`t_{j+1}=X_1^{-1}(X_1(t)-jd)` and the leader there, j = 0..n-1.

    Returns ``(T, V, dV, U)``, each of shape (n,) + t.shape and read-only: the times, and
    :math:`V_1`, :math:`V_1'` and :math:`U_1` at them (``dV`` and ``U`` None with
    ``derivative=False``); row 0 is ``t`` itself.  They depend on the leader, ``d`` and the
    times only (not on :math:`\chi` or the signs), and sweeps ask for the same ones many times
    (every sign sequence, every chain length and every :math:`\chi` of a block sweep at one gap,
    and :math:`V_n` and :math:`\dot V_n` at the same times), so what was computed is kept, keyed
    by the leader, ``d`` and the exact bytes of ``t`` (least recently used out first, within
    128 MB); a request for more rows computes only the missing ones.  Every value is computed as
    without the memo, so results do not depend on it beyond round-off (the Newton inversion of
    :math:`X_1` stops on the batch it is given).
    """
    global _times_bytes
    t = np.asarray(t, dtype=float)
    key = (leader, float(d), t.shape, hashlib.blake2b(np.ascontiguousarray(t).tobytes(), digest_size=16).digest())
    entry = _times_cache.pop(key, None) or {}
    _times_bytes -= sum(a.nbytes for a in entry.values())
    f = leader.flapping
    T = entry.get("T", t[None].copy())
    if T.shape[0] < n:
        j = np.arange(T.shape[0], n).reshape((-1,) + (1,) * t.ndim)
        T = np.concatenate([T, leader.X_inv(leader.X(t)[None] - j * float(d))])
    entry["T"] = T
    for name, fun in (("V", f), ("dV", f.derivative), ("U", leader.U))[:3 if derivative else 1]:
        A = entry.get(name)
        m = 0 if A is None else A.shape[0]
        if m < n:
            new = fun(T[m:n])
            entry[name] = new if A is None else np.concatenate([A, new])
    for a in entry.values():
        a.setflags(write=False)
    size = sum(a.nbytes for a in entry.values())
    if size <= _TIMES_BUDGET // 4:
        _times_cache[key] = entry
        _times_bytes += size
        while _times_bytes > _TIMES_BUDGET:
            _times_bytes -= sum(a.nbytes for a in _times_cache.popitem(last=False)[1].values())
    out = tuple(entry[k][:n] for k in ("T", "V"))
    return out + (tuple(entry[k][:n] for k in ("dV", "U")) if derivative else (None, None))


class SeparationFlapping:
    r"""Separation-preserving flapping of a chain of ``n_flyers`` (leader included), immutable.

    Attributes
    ----------
    leader : Leader
    d, chi : float
    signs : ndarray of int, shape (n_flyers,)
    """

    def __init__(self, leader: Leader, d, chi, signs):
        check_equal_gamma(leader)
        self.leader = leader
        # the explicit sum holds for every chi > 0 (the spectral limits need CHI_RANGE)
        self.d, self.chi = positive("d", d), positive("chi", chi)
        self.kernel = leader.model.kernel(self.chi)
        self.signs = np.array(signs, dtype=int)
        self.signs.setflags(write=False)
        self.n_flyers = len(self.signs)
        n = self.n_flyers
        # L[n-1, j] = sigma_{n-j} for j <= n-1 (lower-triangular Toeplitz in the sign sequence)
        idx = np.arange(n)[:, None] - np.arange(n)[None, :]
        self._L = np.where(idx >= 0, self.signs[np.clip(idx, 0, n - 1)], 0).astype(float)

    def __repr__(self):
        return (f"SeparationFlapping(gamma={self.leader.gamma:g}, d={self.d:g}, chi={self.chi:g}, "
                f"n_flyers={self.n_flyers})")

    def _wake_terms(self, t):
        """W[j] = V1(t_{j+1}) exp(-(t - t_{j+1})/chi), shape (N,) + t.shape, and the earlier times."""
        t = np.asarray(t, dtype=float)
        T, fT = leader_at(self.leader, t, self.d, self.n_flyers, derivative=False)[:2]
        return fT * self.kernel(t[None] - T), T

    def V(self, t, *, sign_modified: bool = False):
        r"""Flapping velocities, shape (n_flyers,) + t.shape, row n-1 is :math:`V_n(t)`.

        With ``sign_modified`` row n-1 is multiplied by :math:`\sigma_n` (for out-of-phase
        signs this is the convergent :math:`(-1)^{n+1}V_n`).
        """
        W, _ = self._wake_terms(t)
        V = np.tensordot(self._L, W, axes=(1, 0))
        if sign_modified:
            V = V * self.signs.reshape((-1,) + (1,) * (V.ndim - 1))
        return V

    def V_recursive(self, t):
        r"""The same velocities from the recursion :math:`V_n=\sigma_nV_1+V_{n-1}(t_2)e^{-(t-t_2)/\chi}`.

        An independent route (iterated :func:`Leader.earlier_time` instead of
        :math:`X_1^{-1}(X_1(t)-jd)`), for tests; cost grows like ``n_flyers**2``.
        """
        t = np.asarray(t, dtype=float)
        L, V1 = self.leader, self.leader.flapping

        def rec(n, times):
            if n == 1:
                return V1(times)
            s = L.earlier_time(times, self.d)
            return self.signs[n - 1] * V1(times) + rec(n - 1, s) * self.kernel(times - s)

        return np.stack([rec(n, t) for n in range(1, self.n_flyers + 1)])

    def wake_terms(self, t, *, derivative: bool = True):
        r"""The sign-free terms of the explicit sum and their time derivatives, each shape (n_flyers,) + t.shape.

        Row j is :math:`W_j(t)=V_1(t_{j+1})e^{-(t-t_{j+1})/\chi}` (j = 0..n_flyers-1), so that
        :math:`V_n=\sum_{j<n}\sigma_{n-j}W_j` for *every* sign sequence: the terms depend on the
        leader, ``d`` and ``chi`` only (this object's ``signs`` are not used).  The derivative uses
        :math:`\mathrm{d}t_{j+1}/\mathrm{d}t=U_1(t)/U_1(t_{j+1})`.

        Returns
        -------
        W, dW : ndarray, shape (n_flyers,) + t.shape
            ``dW`` is None with ``derivative=False``.
        """
        t = np.asarray(t, dtype=float)
        T, fT, dfT, UT = leader_at(self.leader, t, self.d, self.n_flyers)
        if not derivative:
            return fT * self.kernel(t[None] - T), None
        K, dK = self.kernel.with_derivative(t[None] - T)     # d/dt of V1(T) K(t - T), dT/dt = ratio
        ratio = UT[:1] / UT                                  # row 0 is U_1(t)
        return fT * K, dfT * ratio * K + fT * (1 - ratio) * dK

    def derivative(self, t):
        r""":math:`\dot V_n(t)`, shape (n_flyers,) + t.shape (exact differentiation of the explicit sum).

        Uses :math:`\mathrm{d}t_{j+1}/\mathrm{d}t=U_1(t)/U_1(t_{j+1})`.
        """
        _, dW = self.wake_terms(t)
        return np.tensordot(self._L, dW, axes=(1, 0))

    def fourier(self, k_max: int, *, n_samples: int | None = None, sign_modified: bool = False):
        r"""Complex Fourier coefficients :math:`\hat V_n^k`, k = 0..k_max, shape (n_flyers, k_max + 1).

        :math:`V_n(t)=\sum_k\hat V_n^ke^{2\pi ikt}` (so a cosine of amplitude a has
        :math:`|\hat V^1|=a/2`).  ``n_samples`` defaults to a resolution adapted to
        :math:`\gamma` (checked: the top quarter of the spectrum must be at round-off).
        """
        k_max = positive_int("k_max", k_max, minimum=0)
        n = n_samples or default_samples(self.leader, k_max)
        t = np.arange(n) / n
        c = np.fft.rfft(self.V(t, sign_modified=sign_modified), axis=-1) / n
        return c[:, :k_max + 1]

    def rms(self, *, n_samples: int | None = None):
        r""":math:`\|V_n\|_2=(\int_0^1V_n^2\,dt)^{1/2}` for each flyer, shape (n_flyers,)."""
        n = n_samples or default_samples(self.leader, 8)
        t = np.arange(n) / n
        return np.sqrt(np.mean(self.V(t) ** 2, axis=-1))


def default_samples(leader: Leader, k_max: int) -> int:
    base = SpectralLeader.get(leader, 1.0).M
    return int(max(256, 4 * (k_max + 1), 2 * base))


class SpectralLeader:
    r"""The leader in uniformised time :math:`\xi=X_1/\bar U`, sampled on a uniform :math:`\xi` grid.

    Holds, for one leader and one :math:`\chi`, the FFT of
    :math:`h(\xi)=e^{\psi/\chi}V_1(t(\xi))` and the data needed for exact limits and
    Fourier coefficients.  ``M`` is doubled until the top half of every spectrum used is at
    round-off (at most :math:`2^{18}`).
    """

    _MAX_M = 2**18

    def __init__(self, leader: Leader, chi: float, tol: float = 1e-15):
        check_equal_gamma(leader)
        self.leader = leader
        self.chi = chi
        self.kernel = kernel = ExponentialWake(chi)
        M = 64
        xi = np.arange(M) / M
        t = leader.X_inv(leader.mean_speed * xi)
        v, u = leader.flapping(t), leader.U(t)
        while True:
            psi = t - xi
            h = np.exp(psi / chi) * v
            hh = np.fft.fft(h) / M
            jac = leader.mean_speed / u                    # dt/dxi
            q = kernel(psi) * jac
            qq = np.fft.fft(q) / M
            if (_tail(hh, tol) and _tail(qq, tol)) or M >= self._MAX_M:
                break
            # doubling M keeps every sample (k/M = 2k/2M exactly): only the new midpoints are computed
            M *= 2
            xi = np.arange(M) / M
            t_odd = leader.X_inv(leader.mean_speed * xi[1::2])
            t, v, u = (np.stack([a, b], axis=-1).ravel()
                       for a, b in ((t, t_odd), (v, leader.flapping(t_odd)), (u, leader.U(t_odd))))
        if M >= self._MAX_M and not (_tail(hh, 1e-10) and _tail(qq, 1e-10)):
            raise ValueError(f"gamma = {leader.gamma:g} is beyond the limit's resolvable range (tested up to gamma = 1e3): "
                             f"the leader nearly stops (min U_1 = {float(np.min(leader.U(t))):.2g}) and the "
                             f"uniformised-time representation is not resolved with M = {M} samples")
        self.M = M
        self.xi, self.t, self.psi, self.jac = xi, t, psi, jac
        self.h_hat = hh
        self.k = np.fft.fftfreq(M, 1 / M)                    # integer wavenumbers in FFT order
        self.delta_unit = 1 / leader.mean_speed
        self._fourier = None

    @staticmethod
    @lru_cache(maxsize=64)
    def _cached(leader, chi):
        return SpectralLeader(leader, chi)

    @classmethod
    def get(cls, leader: Leader, chi: float) -> "SpectralLeader":
        return cls._cached(leader, float(chi))

    def transfer(self, d, n=None, signs="in-phase"):
        r"""Transfer factors :math:`G(k)`, shape d.shape + (M,), for n flyers (None: the limit)."""
        d = np.atleast_1d(np.asarray(d, dtype=float))
        a = 1 / self.chi + 2j * np.pi * self.k                  # (M,)
        z = np.exp(-(d[:, None] * self.delta_unit) * a[None, :])
        if n is None:
            if signs == "in-phase":
                return 1 / (1 - z)
            if signs == "out-of-phase":
                return 1 / (1 + z)
            raise ValueError("the limit n -> oo is defined for signs 'in-phase' or 'out-of-phase'")
        sig = parse_signs(signs, n)
        G = np.zeros_like(z)
        zj = np.ones_like(z)
        for j in range(n):
            G += sig[n - 1 - j] * zj
            zj = zj * z
        return G

    def evaluate(self, t, G):
        r""":math:`e^{-\psi/\chi}\sum_k\hat h_kG(k)e^{2\pi ik\xi(t)}` at times ``t``; G of shape (M,).

        Only the real part is wanted, and :math:`\mathrm{Re}(c_ke^{ik\theta})+\mathrm{Re}(c_{-k}e^{-ik\theta})
        =\mathrm{Re}((c_k+\bar c_{-k})e^{ik\theta})` exactly, so each pair of modes is summed
        once, with real cosines and sines (half the work of the two-sided complex sum).
        """
        t = np.asarray(t, dtype=float)
        xi = self.leader.X(t) / self.leader.mean_speed
        coef = self.h_hat * G
        M = self.M
        kpos = np.arange(1, (M + 1) // 2)                     # k = 1 .. ceil(M/2) - 1, paired with -k
        b = coef[1:kpos.size + 1] + np.conj(coef[M - kpos])
        flat_xi, flat_t = xi.ravel(), t.ravel()
        res = np.empty(flat_xi.size)
        step = max(1, 2**22 // M)
        for s in range(0, flat_xi.size, step):
            x = flat_xi[s:s + step]
            th = (2 * np.pi) * np.outer(x, kpos)
            r = coef[0].real + np.cos(th) @ b.real - np.sin(th) @ b.imag
            if M % 2 == 0:                                    # the unpaired mode k = -M/2
                r += np.real(coef[M // 2] * np.exp(-1j * np.pi * M * x))
            res[s:s + step] = r
        return (res * self.kernel(flat_t - flat_xi)).reshape(t.shape)

    def fourier_matrix(self, k_max: int):
        r"""B[m, k] with :math:`\hat V^m=\sum_k B_{mk}G(k)` for m = 0..k_max (time-Fourier coefficients).

        Read-only; the last one computed is kept (sweeps ask for the same ``k_max`` again).
        """
        if self._fourier is None or self._fourier.shape[0] != k_max + 1:
            B = self._fourier_matrix(k_max)
            B.setflags(write=False)
            self._fourier = B
        return self._fourier

    def _fourier_matrix(self, k_max: int):
        M = self.M
        rows = []
        for m in range(k_max + 1):
            w = self.kernel(self.psi) * np.exp(-2j * np.pi * m * self.psi) * self.jac
            ww = np.fft.fft(w) / M
            # integral of H w e^{-2 pi i m xi} = sum_k H_k ww[(m - k) mod M]
            rows.append(self.h_hat * ww[(m - self.k.astype(int)) % M])
        return np.array(rows)


def _tail(c, tol):
    M = c.size
    top = np.abs(c[M // 4: 3 * M // 4 + 1])
    return np.max(top) <= tol * max(np.max(np.abs(c)), 1e-300)


class LimitFlapping:
    r"""The limit :math:`V_\infty(t)` (in phase) or :math:`\lim(-1)^{n+1}V_n(t)` (out of phase), immutable.

    Computed exactly as the fixed point of the (linear) recursion, diagonal in uniformised time.
    """

    def __init__(self, leader: Leader, d, chi, signs):
        self.leader = leader
        self.d, self.chi = _check_d_chi(d, chi)
        if signs not in ("in-phase", "out-of-phase"):
            raise ValueError(f"limit_flapping needs signs 'in-phase' or 'out-of-phase'; got {signs!r}")
        self.signs = signs
        check_equal_gamma(leader)
        self._kernel = leader.model.kernel(self.chi)
        self._spec = SpectralLeader.get(leader, self.chi)
        self._G = self._spec.transfer(self.d, None, signs)[0]

    def __repr__(self):
        return f"LimitFlapping(gamma={self.leader.gamma:g}, d={self.d:g}, chi={self.chi:g}, signs={self.signs!r})"

    def V(self, t):
        r"""The limiting profile at times ``t`` (same shape as ``t``)."""
        return self._spec.evaluate(t, self._G)

    def fourier(self, k_max: int):
        r"""Complex Fourier coefficients :math:`\hat V_\infty^k`, k = 0..k_max, shape (k_max + 1,)."""
        k_max = positive_int("k_max", k_max, minimum=0)
        return self._spec.fourier_matrix(k_max) @ self._G

    def rms(self, *, n_samples: int | None = None) -> float:
        r""":math:`\|V_\infty\|_2=(\int_0^1V_\infty^2\,dt)^{1/2}` (the leader's cosine has :math:`1/\sqrt2`)."""
        n = n_samples or default_samples(self.leader, 8)
        return float(np.sqrt(np.mean(self.V(np.arange(n) / n) ** 2)))

    def residual(self, t):
        r"""Fixed-point residual :math:`W(t)-V_1(t)\mp W(t_2)e^{-(t-t_2)/\chi}` (a check; ~round-off)."""
        t = np.asarray(t, dtype=float)
        s = self.leader.earlier_time(t, self.d)
        sgn = 1 if self.signs == "in-phase" else -1
        return self.V(t) - self.leader.flapping(t) - sgn * self.V(s) * self._kernel(t - s)


def separation_flapping(leader: Leader, d, chi, n_flyers, signs="in-phase") -> SeparationFlapping:
    r"""Separation-preserving flapping :math:`V_1,\dots,V_N` for a chain led by ``leader``.

    Parameters
    ----------
    leader : Leader
        From :func:`flapping_formations.solve_leader`.
    d : float
        Gap to keep between neighbours, > 0.
    chi : float
        Wake persistence :math:`\chi=\tau f`, > 0.
    n_flyers : int
        Number of flyers N including the leader, >= 1.
    signs : {'in-phase', 'out-of-phase'} or sequence of +1/-1
        :math:`\sigma_n`; see :func:`parse_signs`.

    Returns
    -------
    SeparationFlapping
        With ``V(t)`` of shape (n_flyers, len(t)) and ``fourier(k_max)`` of shape (n_flyers, k_max+1).
        When the leader's model gives the flyers unequal :math:`\gamma_n`, a
        :class:`~flapping_formations.fleets.FleetFlapping` (each follower's relative flapping from
        its own :math:`\gamma_n`; it raises when a follower is heavier than the leader).
    """
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    if not leader.model.uniform:                  # flyers of unequal mass: their own relative flapping
        from .fleets import FleetFlapping
        return FleetFlapping(leader, d, chi, parse_signs(signs, n_flyers))
    return SeparationFlapping(leader, d, chi, parse_signs(signs, n_flyers))


def limit_flapping(leader: Leader, d, chi, signs="in-phase") -> LimitFlapping:
    r"""The limit of the separation-preserving flapping as :math:`n\to\infty` (see :class:`LimitFlapping`)."""
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    return LimitFlapping(leader, d, chi, signs)


@dataclass(frozen=True, repr=False)
class FourierSweep:
    r"""Fourier coefficients :math:`\hat V^k(d)` of the limit (or of flyer ``n``) over many gaps.

    Attributes
    ----------
    d : ndarray, shape (m,)
    chi : float
    signs : str or tuple of int
        ``'in-phase'`` / ``'out-of-phase'``, or the explicit :math:`\sigma_1..\sigma_n` (with ``n``).
    n : int or None
        The flyer; None for the limit :math:`n\to\infty` (sign-modified out of phase).
    k_max : int
    coefficients : ndarray of complex, shape (m, k_max + 1)
        Row i holds :math:`\hat V^k(d_i)`, k = 0..k_max.
    """

    d: np.ndarray
    chi: float
    signs: object
    n: int | None
    k_max: int
    coefficients: np.ndarray

    def harmonic(self, k: int) -> np.ndarray:
        r""":math:`\hat V^k(d)`, shape (m,)."""
        k = positive_int("k", k, minimum=0, maximum=self.k_max)
        return self.coefficients[:, k]

    @property
    def amplitude(self) -> np.ndarray:
        r"""First-harmonic amplitude :math:`2|\hat V^1(d)|`, shape (m,) (needs k_max >= 1)."""
        if self.k_max < 1:
            raise ValueError(f"amplitude needs the first harmonic: this sweep has k_max = {self.k_max}")
        return 2 * np.abs(self.coefficients[:, 1])

    def __repr__(self):
        who = "limit" if self.n is None else f"n={self.n}"
        sg = self.signs if isinstance(self.signs, str) else sign_string(self.signs)
        return (f"FourierSweep({who}, chi={self.chi:g}, signs={sg}, {self.d.size} d in "
                f"[{self.d.min():g}, {self.d.max():g}], k_max={self.k_max})")


def limit_fourier_sweep(leader: Leader, d_values, chi, signs="in-phase", k_max: int = 1, n=None) -> FourierSweep:
    r"""Fourier coefficients of the limit (or of flyer ``n``) for many gaps at once (:class:`FourierSweep`).

    ``coefficients`` has shape (len(d_values), k_max + 1) with :math:`\hat V^k(d)`.  All the
    work that does not depend on ``d`` is done once; each gap costs one small matrix product.
    """
    d = np.array(d_values, dtype=float, ndmin=1)
    if d.size == 0 or np.any(~np.isfinite(d)) or np.any(d <= 0):
        raise ValueError(f"d_values must be a non-empty array of finite positive gaps, allowed range (0, inf); "
                         f"got {d_values!r}")
    chi = _chi(chi)
    k_max = positive_int("k_max", k_max, minimum=0, maximum=4096)
    if n is not None:
        n = positive_int("n", n, minimum=1)
    spec = SpectralLeader.get(leader, chi)
    G = spec.transfer(d, n, signs)
    c = G @ spec.fourier_matrix(k_max).T
    named = isinstance(signs, str) and signs in ("in-phase", "out-of-phase")
    for a in (d, c):
        a.setflags(write=False)
    return FourierSweep(d=d, chi=chi, signs=signs if named else tuple(int(v) for v in parse_signs(signs, n)),
                        n=n, k_max=k_max, coefficients=c)


def intervals_where(x, mask, *, endpoints: str = "midpoints"):
    r"""Maximal intervals of ``x`` (sorted, shape (m,)) on which ``mask`` holds, as a list of (lo, hi).

    ``endpoints='midpoints'``: each end is half-way between the last sample inside and the first
    outside (the ends of ``x`` stay).  ``endpoints='samples'``: the first and last samples inside.
    """
    x = np.asarray(x, dtype=float)
    mask = np.asarray(mask, dtype=bool)
    if x.ndim != 1 or x.shape != mask.shape:
        raise ValueError(f"x and mask must be 1-D of equal length; got shapes {x.shape} and {mask.shape}")
    if endpoints not in ("midpoints", "samples"):
        raise ValueError(f"endpoints must be 'midpoints' or 'samples'; got {endpoints!r}")
    edges = np.diff(mask.astype(int))
    starts = list(np.nonzero(edges == 1)[0] + 1)
    stops = list(np.nonzero(edges == -1)[0] + 1)
    if mask[0]:
        starts.insert(0, 0)
    if mask[-1]:
        stops.append(x.size)
    if endpoints == "samples":
        return [(float(x[a]), float(x[b - 1])) for a, b in zip(starts, stops)]
    mid = lambda i: x[0] if i == 0 else (x[-1] if i == x.size else 0.5 * (x[i - 1] + x[i]))  # noqa: E731
    return [(float(mid(a)), float(mid(b))) for a, b in zip(starts, stops)]


@dataclass(frozen=True, repr=False)
class StrategyComparison:
    r"""First-harmonic amplitudes :math:`2|\hat V_\infty^1|` of the two strategies over a range of gaps.

    Attributes
    ----------
    d : ndarray, shape (m,)
    amplitude_in, amplitude_out : ndarray, shape (m,)
        In phase, and sign-modified out of phase.
    crossings : ndarray
        Gaps where the two amplitudes are equal (linear interpolation between samples).
    """

    d: np.ndarray
    amplitude_in: np.ndarray
    amplitude_out: np.ndarray
    crossings: np.ndarray = field(init=False)

    def __post_init__(self):
        d, diff = self.d, self.amplitude_in - self.amplitude_out
        i = np.nonzero(np.sign(diff[:-1]) * np.sign(diff[1:]) < 0)[0]
        object.__setattr__(self, "crossings", d[i] - diff[i] * (d[i + 1] - d[i]) / (diff[i + 1] - diff[i]))
        for a in (self.d, self.amplitude_in, self.amplitude_out, self.crossings):
            a.setflags(write=False)

    def __repr__(self):
        return (f"StrategyComparison(d in [{self.d[0]:g}, {self.d[-1]:g}], crossings "
                f"[{', '.join(f'{c:.4g}' for c in self.crossings)}])")

    def cheaper(self, signs: str):
        r"""Intervals of d where ``signs`` ('in-phase' or 'out-of-phase') has the smaller amplitude."""
        if signs not in ("in-phase", "out-of-phase"):
            raise ValueError(f"signs must be 'in-phase' or 'out-of-phase'; got {signs!r}")
        mask = self.amplitude_in < self.amplitude_out
        return intervals_where(self.d, mask if signs == "in-phase" else ~mask)

    def below_one(self, signs: str):
        r"""Intervals of d where the amplitude of ``signs`` is below the solo value 1."""
        if signs not in ("in-phase", "out-of-phase"):
            raise ValueError(f"signs must be 'in-phase' or 'out-of-phase'; got {signs!r}")
        amp = self.amplitude_in if signs == "in-phase" else self.amplitude_out
        return intervals_where(self.d, below_one(amp))


def compare_strategies(leader: Leader, d_values, chi) -> StrategyComparison:
    r"""Amplitudes :math:`2|\hat V_\infty^1(d)|` in phase and out of phase (one d-sweep each)."""
    d = np.sort(np.atleast_1d(np.asarray(d_values, dtype=float)))
    amp_in = limit_fourier_sweep(leader, d, chi, "in-phase", 1).amplitude
    amp_out = limit_fourier_sweep(leader, d, chi, "out-of-phase", 1).amplitude
    return StrategyComparison(d, amp_in, amp_out)


@dataclass(frozen=True, repr=False)
class ConvergenceInN:
    r"""Distance of flyer n from the limit, :math:`e_n=(\sum_{k\le k_{max}}|\hat V_n^k-\hat V_\infty^k|^2)^{1/2}`.

    Attributes
    ----------
    n : ndarray of int, shape (m,)
    coefficients : ndarray, shape (m, k_max + 1)
        :math:`\hat V_n^k` (sign-modified for out of phase).
    limit : ndarray, shape (k_max + 1,)
    error : ndarray, shape (m,)
    rate : float
        Fitted :math:`r` in :math:`e_n\propto e^{-rn}` (least squares on :math:`\log e_n`).
    predicted_rate : float
        :math:`\delta/\chi` with :math:`\delta=d/\bar U` (exact per mode in uniformised time).
    """

    n: np.ndarray
    coefficients: np.ndarray
    limit: np.ndarray
    error: np.ndarray
    rate: float
    predicted_rate: float

    def __repr__(self):
        return f"ConvergenceInN(n = 1..{self.n[-1]}, rate={self.rate:.6g}, predicted_rate={self.predicted_rate:.6g})"


def convergence_in_n(leader: Leader, d, chi, n_max: int = 20, signs="in-phase", k_max: int = 5,
                     fit_from: int = 2) -> ConvergenceInN:
    r"""Fourier coefficients of flyers n = 1..n_max and the fitted convergence rate towards the limit.

    The fit uses :math:`n\ge` ``fit_from`` and only errors above :math:`10^{-13}` (round-off).
    """
    d, chi = _check_d_chi(d, chi)
    n_max = positive_int("n_max", n_max, minimum=3)
    k_max = positive_int("k_max", k_max, minimum=1)
    if signs not in ("in-phase", "out-of-phase"):
        raise ValueError(f"signs must be 'in-phase' or 'out-of-phase'; got {signs!r}")
    ns = np.arange(1, n_max + 1)
    c = np.array([limit_fourier_sweep(leader, [d], chi, signs, k_max, n=int(m)).coefficients[0] for m in ns])
    if signs == "out-of-phase":
        c = c * ((-1.0) ** (ns + 1))[:, None]
    lim = limit_fourier_sweep(leader, [d], chi, signs, k_max).coefficients[0]
    err = np.sqrt(np.sum(np.abs(c - lim[None]) ** 2, axis=1))
    use = (ns >= fit_from) & (err > 1e-13 * max(np.max(np.abs(lim)), 1e-300))
    if use.sum() < 3:
        raise ValueError(f"too few flyers above round-off to fit a rate (d = {d:g}, chi = {chi:g}); "
                         f"lower n_max or fit_from")
    rate = -np.polyfit(ns[use], np.log(err[use]), 1)[0]
    return ConvergenceInN(n=ns, coefficients=c, limit=lim, error=err, rate=float(rate),
                          predicted_rate=float(d / (leader.mean_speed * chi)))
