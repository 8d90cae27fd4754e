r"""Flapping laws the engines run: the separation-preserving flapping of the paper and the leader
read in uniformised time.

:class:`SeparationFlapping` is the law :math:`V_n=\sum_{j<n}\sigma_{n-j}V_1(t_{j+1})K(t-t_{j+1})`; the
analysis layer builds it (:func:`~flapping_formations.analysis.separation.separation_flapping`), the
engines run it.  :class:`SpectralLeader` holds the leader in uniformised time
:math:`\xi=X_1/\bar U` for exact limits; :func:`leader_at` the memo of earlier times
:math:`t_{j+1}=X_1^{-1}(X_1(t)-jd)`.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from functools import lru_cache
import numpy as np
from ..numerics.validate import check_work, grid, in_range, positive_int, times
from .equations import CHI_RANGE, ExponentialWake
from .signs import parse_signs, strategy_name
from .leader import Leader

__all__ = ["CHI_RANGE", "GAP_RANGE", "check_gap", "check_gaps", "check_chi", "check_equal_gamma", "leader_at", "SeparationFlapping", "default_samples", "SpectralLeader"]


MAX_HARMONIC = 2**16     # largest k_max of a Fourier series of the flapping (the tables resolve |k| <= 256)
GAP_RANGE = (1e-6, 1e4)  # gap d between neighbours: below, a collision at the model's resolution (and 1 - exp(-d/chi)
                         # is round-off); above, the wake has long decayed
GAP_MIN, GAP_MAX = GAP_RANGE
GAP_PERTURBATION = 0.1   # a run of a SeparationFlapping may start its gaps this fraction away from d


def check_gap(name: str, d) -> float:
    """A gap ``d`` as a float in ``GAP_RANGE``, else ``ValueError`` naming ``name``, the value and the range."""
    return in_range(name, d, *GAP_RANGE)


def check_gaps(name: str, d_values, *, increasing: bool = False) -> np.ndarray:
    """Gaps (a scalar or 1-D, non-empty) as a new 1-D float array in ``GAP_RANGE``, else ``ValueError``."""
    return grid(name, d_values, *GAP_RANGE, increasing=increasing)


def check_chi(name: str, chi) -> float:
    """A wake persistence ``chi`` as a float in ``CHI_RANGE``, else ``ValueError``."""
    return in_range(name, chi, *CHI_RANGE)


def check_equal_gamma(leader: Leader) -> None:
    r"""Separation-preserving flapping needs one :math:`\gamma` for every flyer and the exponential wake."""
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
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
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    t, d = times("t", t), check_gap("d", d)
    n = positive_int("n", n, maximum=10**6)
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
        self.d, self.chi = check_gap("d", d), check_chi("chi", chi)
        self.kernel = leader.model.kernel(self.chi, checked=False)
        self.signs = parse_signs(signs)
        self.signs.setflags(write=False)
        self.n_flyers = len(self.signs)
        n = self.n_flyers
        # the n x n sign matrix below, and the leader's earlier times and V_1 there on a 256-sample period
        check_work(8.0 * n * (n + 4 * 256), f"separation-preserving flapping with n_flyers = {n} (an n_flyers x "
                   "n_flyers sign matrix)")
        # L[n-1, j] = sigma_{n-j} for j <= n-1 (lower-triangular Toeplitz in the sign sequence)
        idx = np.arange(n)[:, None] - np.arange(n)[None, :]
        self._L = np.where(idx >= 0, self.signs[np.clip(idx, 0, n - 1)], 0).astype(float)

    def check_run(self, gaps, chi) -> None:
        r"""Refuse initial ``gaps`` or a wake ``chi`` this flapping does not preserve (``ValueError`` naming both values).

        The velocities keep every gap equal to ``d`` in the wake of time scale ``chi`` only: a run
        may start each gap at ``d`` plus a perturbation of at most ``GAP_PERTURBATION`` (10 %) of
        ``d`` (to follow its growth or decay), and must use the same ``chi``.
        """
        g = np.asarray(gaps, dtype=float)
        dev = np.abs(g / self.d - 1.0)
        if np.any(~(dev <= GAP_PERTURBATION)):
            i = np.unravel_index(int(np.argmax(np.where(np.isnan(dev), np.inf, dev))), g.shape)
            raise ValueError(f"gaps = {g[i]:g} differs from d = {self.d:g} of the SeparationFlapping by more than "
                             f"{GAP_PERTURBATION:.0%} (its velocities preserve that gap only; a run may perturb it "
                             f"by at most {GAP_PERTURBATION:.0%}): build the flapping for this gap with "
                             f"separation_flapping(leader, d, ...), or pass gaps = {self.d:g}")
        c = np.asarray(chi, dtype=float)
        if np.any(c != self.chi):
            raise ValueError(f"chi = {c.ravel()[np.argmax(c.ravel() != self.chi)]:g} contradicts the SeparationFlapping's "
                             f"chi = {self.chi:g} (its velocities preserve the gaps only for that wake); pass the same value")

    def __repr__(self):
        return (f"SeparationFlapping(gamma={self.leader.gamma:g}, d={self.d:g}, chi={self.chi:g}, "
                f"n_flyers={self.n_flyers})")

    def _wake_terms(self, t):
        """W[j] = V1(t_{j+1}) exp(-(t - t_{j+1})/chi), shape (N,) + t.shape, and the earlier times."""
        t = times("t", t)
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
        t = times("t", t)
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
        t = times("t", t)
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
        k_max = positive_int("k_max", k_max, minimum=0, maximum=MAX_HARMONIC)
        n = default_samples(self.leader, k_max) if n_samples is None else positive_int(
            "n_samples", n_samples, minimum=2 * k_max + 1)
        check_work(32.0 * self.n_flyers * n, f"fourier with n_flyers = {self.n_flyers} and {n} samples")
        t = np.arange(n) / n
        c = np.fft.rfft(self.V(t, sign_modified=sign_modified), axis=-1) / n
        return c[:, :k_max + 1]

    def rms(self, *, n_samples: int | None = None):
        r""":math:`\|V_n\|_2=(\int_0^1V_n^2\,dt)^{1/2}` for each flyer, shape (n_flyers,)."""
        n = default_samples(self.leader, 8) if n_samples is None else positive_int("n_samples", n_samples, minimum=2)
        check_work(32.0 * self.n_flyers * n, f"rms with n_flyers = {self.n_flyers} and {n} samples")
        t = np.arange(n) / n
        return np.sqrt(np.mean(self.V(t) ** 2, axis=-1))


def default_samples(leader: Leader, k_max: int) -> int:
    """Samples per period for Fourier coefficients up to ``k_max`` (in [0, MAX_HARMONIC]) of a chain behind ``leader``."""
    k_max = positive_int("k_max", k_max, minimum=0, maximum=MAX_HARMONIC)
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
        self.chi = chi = check_chi("chi", chi)
        tol = in_range("tol", tol, 1e-16, 1e-6)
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
        return cls._cached(leader, check_chi("chi", chi))

    def transfer(self, d, n=None, signs="in-phase"):
        r"""Transfer factors :math:`G(k)`, shape d.shape + (M,), for n flyers (None: the limit)."""
        d = np.atleast_1d(np.asarray(d, dtype=float))
        a = 1 / self.chi + 2j * np.pi * self.k                  # (M,)
        z = np.exp(-(d[:, None] * self.delta_unit) * a[None, :])
        if n is None:               # the limit n -> oo is defined for the two named strategies
            return 1 / (1 - z) if strategy_name(signs) == "in-phase" else 1 / (1 + z)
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

