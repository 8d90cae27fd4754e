r"""Separation-preserving flapping of a chain of unequal flyers (each with its own :math:`\gamma_n`):
:class:`FleetFlapping`, and :func:`gamma_bound`, the lightest follower that can move exactly like the leader."""

from __future__ import annotations

from functools import lru_cache
import numpy as np
from scipy.optimize import brentq
from ..numerics.validate import positive_int, times
from ..model.equations import GAMMA_RANGE
from ..model.signs import parse_signs
from ..model.laws import SeparationFlapping, check_chi, check_gap
from ..model.leader import Leader

__all__ = ["gamma_bound", "FleetFlapping"]


# -- existence ------------------------------------------------------------------------------
def _zeros(f, n: int = 2048):
    """Zeros of the unit-period function ``f`` in [0, 1): sign changes on a grid, refined by brentq."""
    t = np.arange(n + 1) / n
    v = f(t)
    out = [float(t[i]) for i in np.flatnonzero(v[:-1] == 0)]
    for i in np.flatnonzero(v[:-1] * v[1:] < 0):
        out.append(brentq(lambda s: float(f(np.array([s]))[0]), t[i], t[i + 1], xtol=1e-15, rtol=1e-15))
    return np.array(out)


@lru_cache(maxsize=32)
def _bound(leader: Leader) -> float:
    from ..symbolic import numeric
    g_min = numeric("fleet_gamma_min")
    t = np.concatenate([np.arange(4096) / 4096, _zeros(leader.flapping)])
    V, U = leader.flapping(t), leader.U(t)
    return float(np.max(g_min(V, leader.model.drag(U), leader.gamma)))


def gamma_bound(leader: Leader) -> float:
    r"""Smallest :math:`\gamma_n` for which a follower can move like ``leader``: :math:`\gamma_1\max_t(1-T(V_1)/D(U_1))`.

    Evaluated on a grid and at the zeros of :math:`V_1` (located to round-off), where a
    zero-mean flapping makes it :math:`\gamma_1` itself.
    """
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    return _bound(leader)


# -- separation-preserving flapping of an unequal chain ---------------------------------------
class FleetFlapping(SeparationFlapping):
    r"""Separation-preserving flapping of a chain whose flyers have their own :math:`\gamma_n` (immutable).

    A :class:`~flapping_formations.SeparationFlapping` (``simulate`` and ``simulate_batch``
    accept it): ``V(t)`` has shape (n_flyers,) + t.shape.  The masses are those of
    ``leader.model``.

    Attributes
    ----------
    gammas : ndarray, shape (n_flyers,)
    ratio : ndarray, shape (n_flyers,)
        :math:`r_n=\gamma_1/\gamma_n` (<= 1 for every flyer of an existing fleet).
    one_signed : ndarray of bool, shape (n_flyers,)
        True where :math:`B_n=\sigma_n\sqrt{q_n}` (lighter than the leader), False where
        :math:`B_n=\sigma_nV_1` (the leader's mass).
    q_min : ndarray, shape (n_flyers,)
        :math:`\min_tq_n` on the check grid.
    """

    def __init__(self, leader: Leader, d, chi, signs):
        from ..symbolic import numeric
        if not isinstance(leader, Leader):
            raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
        self.leader = leader
        self.d, self.chi = check_gap("d", d), check_chi("chi", chi)
        self.kernel = leader.model.kernel(self.chi, checked=False)
        self.signs = parse_signs(signs)
        self.signs.setflags(write=False)
        self.n_flyers = N = len(self.signs)
        self.gammas = leader.model.gammas(N)
        self.ratio = self.gammas[0] / self.gammas
        g_min = gamma_bound(leader)
        bad = np.flatnonzero(self.gammas < g_min)
        if bad.size:
            n = int(bad[0]) + 1
            raise ValueError(
                f"gamma[{n - 1}] = {self.gammas[n - 1]:g} (flyer {n}) is below {g_min:.12g}, the smallest gamma "
                f"for which a follower can move exactly like the leader (gamma_1 * max_t(1 - T(V_1)/D(U_1)), "
                f"= gamma_1 = {self.gammas[0]:g} for a flapping that passes through zero): a follower heavier than "
                f"the leader has no real separation-preserving flapping; allowed range [{g_min:.12g}, "
                f"{GAMMA_RANGE[1]:g}]")
        self.one_signed = self.ratio != 1.0
        self._B2 = numeric("fleet_B2")
        tq = np.concatenate([np.arange(1024) / 1024, _zeros(leader.flapping)])
        self.q_min = np.array([float(np.min(self._q(m, tq))) for m in range(N)])
        for a in (self.gammas, self.ratio, self.one_signed, self.q_min):
            a.setflags(write=False)

    def __repr__(self):
        g = ", ".join(f"{v:g}" for v in self.gammas)
        return f"FleetFlapping(gamma=[{g}], d={self.d:g}, chi={self.chi:g}, n_flyers={self.n_flyers})"

    # -- the relative flapping of each flyer ------------------------------------------------
    def _q(self, m, T):
        r""":math:`q_m(T)=B_m^2` (row m, 0-based) at times T."""
        L = self.leader
        return self._B2(L.flapping(T), L.model.drag(L.U(T)), self.gammas[0], self.gammas[m])

    def relative(self, t):
        r""":math:`B_n(t)` of every flyer, shape (n_flyers,) + t.shape (row 0 is :math:`V_1`)."""
        t = np.asarray(t, dtype=float)
        return np.stack([self._B(m, t) for m in range(self.n_flyers)])

    def _B(self, m, T):
        if not self.one_signed[m]:
            return self.signs[m] * self.leader.flapping(T)
        return self.signs[m] * np.sqrt(self._q(m, T))

    def _dB(self, m, T):
        r""":math:`dB_m/dT`: :math:`\sigma V_1'`, or :math:`\sigma(r V_1V_1'+(1-r)D'(U_1)\dot U_1/4)/\sqrt{q}`."""
        L, f = self.leader, self.leader.flapping
        if not self.one_signed[m]:
            return self.signs[m] * f.derivative(T)
        r = self.ratio[m]
        dq = 2 * r * f(T) * f.derivative(T) + (1 - r) * L.model.drag_slope(L.U(T)) * L.dU(T) / 2
        return self.signs[m] * dq / (2 * np.sqrt(self._q(m, T)))

    def _times(self, t):
        t = times("t", t)
        j = np.arange(self.n_flyers).reshape((-1,) + (1,) * t.ndim)
        T = self.leader.X_inv(self.leader.X(t)[None] - j * self.d)
        T[0] = t
        return t, T

    def V(self, t, *, sign_modified: bool = False):
        r""":math:`V_n(t)=\sum_{j<n}B_{n-j}(t_{j+1})K(t-t_{j+1})`, shape (n_flyers,) + t.shape."""
        t, T = self._times(t)
        N = self.n_flyers
        V = np.zeros((N,) + t.shape)
        for j in range(N):                   # wake laid j gaps ahead: flyers n - 1 >= j receive B_{n-j}(t_{j+1})
            K = self.kernel(t - T[j])
            for m in range(N - j):
                V[m + j] += self._B(m, T[j]) * K
        if sign_modified:
            V = V * self.signs.reshape((-1,) + (1,) * (V.ndim - 1))
        return V

    def V_recursive(self, t):
        r"""The same velocities from :math:`V_n=B_n(t)+V_{n-1}(t_2)K(t-t_2)` with iterated earlier times (for tests)."""
        t = times("t", t)
        L = self.leader

        def rec(n, times):
            if n == 1:
                return L.flapping(times)
            s = L.earlier_time(times, self.d)
            return self._B(n - 1, times) + rec(n - 1, s) * self.kernel(times - s)

        return np.stack([rec(n, t) for n in range(1, self.n_flyers + 1)])

    def derivative(self, t):
        r""":math:`\dot V_n(t)`, shape (n_flyers,) + t.shape, with :math:`dt_{j+1}/dt=U_1(t)/U_1(t_{j+1})`."""
        t, T = self._times(t)
        N = self.n_flyers
        ratio = self.leader.U(t)[None] / self.leader.U(T)
        dV = np.zeros((N,) + t.shape)
        for j in range(N):
            K, dK = self.kernel.with_derivative(t - T[j])
            for m in range(N - j):
                dV[m + j] += self._dB(m, T[j]) * ratio[j] * K + self._B(m, T[j]) * (1 - ratio[j]) * dK
        return dV

    def fourier(self, k_max: int, *, n_samples: int | None = None, sign_modified: bool = False):
        r"""Complex Fourier coefficients :math:`\hat V_n^k`, k = 0..k_max, shape (n_flyers, k_max + 1)."""
        k_max = positive_int("k_max", k_max, minimum=0)
        return super().fourier(k_max, n_samples=n_samples or max(4096, 4 * (k_max + 1)),
                               sign_modified=sign_modified)

    def rms(self, *, n_samples: int | None = None):
        r""":math:`\|V_n\|_2` of every flyer, shape (n_flyers,)."""
        return super().rms(n_samples=n_samples or 4096)

    def mean_thrust(self, *, n_samples: int = 4096):
        r"""Period mean of :math:`T(B_n)` per flyer (equal to the leader's :math:`\langle T(V_1)\rangle` for every mass)."""
        t = np.arange(n_samples) / n_samples
        return np.mean(self.leader.model.thrust(self.relative(t)), axis=-1)

