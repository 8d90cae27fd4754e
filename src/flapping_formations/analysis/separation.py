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

from dataclasses import dataclass, field

import numpy as np

from ..numerics.validate import positive_int, real_array, times
from ..numerics.neutral import below_one
from ..model.signs import parse_signs, sign_string
from ..model.leader import Leader
from ..model.laws import SeparationFlapping, SpectralLeader, check_chi, check_equal_gamma, check_gap, check_gaps, default_samples

__all__ = [ "LimitFlapping", "separation_flapping", "limit_flapping",
           "limit_fourier_sweep", "FourierSweep", "StrategyComparison", "compare_strategies",
           "ConvergenceInN", "convergence_in_n", "HarmonicsInGamma", "harmonics_in_gamma", "intervals_where"]


def _chi(chi) -> float:
    return check_chi("chi", chi)


def _check_d_chi(d, chi):
    return check_gap("d", d), _chi(chi)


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
        self._kernel = leader.model.kernel(self.chi, checked=False)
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
        t = times("t", t)
        s = self.leader.earlier_time(t, self.d)
        sgn = 1 if self.signs == "in-phase" else -1
        return self.leader.model.relative_flapping(self.V(t), sgn * self.V(s), self._kernel(t - s)) - self.leader.flapping(t)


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
        :class:`~flapping_formations.analysis.fleet_flapping.FleetFlapping` (each follower's relative flapping from
        its own :math:`\gamma_n`; it raises when a follower is heavier than the leader).
    """
    if not isinstance(leader, Leader):
        raise ValueError(f"leader must be a Leader from solve_leader(); got {type(leader).__name__}")
    if not leader.model.uniform:                  # flyers of unequal mass: their own relative flapping
        from .fleet_flapping import FleetFlapping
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
    d = check_gaps("d_values", d_values)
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


@dataclass(frozen=True, repr=False)
class HarmonicsInGamma:
    r"""Fourier coefficients of the in-phase limit :math:`V_\infty` for a range of leaders, beside their
    small-:math:`\gamma` forms.

    Attributes
    ----------
    gammas : ndarray, shape (m,)
        The leaders' :math:`\gamma`, in the order given.
    coefficients : dict
        Gap ``d`` -> complex array of shape (m, k_max + 1): :math:`\hat V_\infty^k` of each leader.
    theory : dict
        Gap ``d`` -> ``(gammas_small, first, third)``: for the leaders with :math:`\gamma\le` ``theory_below``,
        :math:`|J_\infty(\tilde d)|/2` and :math:`R\,|\hat V_\infty^{3,(1)}|` (first order in :math:`R`),
        :math:`\tilde d=d/(1+C)`.
    """

    gammas: np.ndarray
    coefficients: dict
    theory: dict

    def __repr__(self):
        return (f"HarmonicsInGamma({self.gammas.size} leaders, gamma in [{self.gammas.min():g}, {self.gammas.max():g}], "
                f"d = {list(self.coefficients)})")


def harmonics_in_gamma(leaders, d_values, chi, k_max: int = 5, *, theory_below: float = 1.0) -> HarmonicsInGamma:
    r"""The in-phase limit's Fourier coefficients :math:`\hat V_\infty^k`, k = 0..``k_max``, of each leader at
    each gap, and the small-:math:`\gamma` theory of the first and third harmonics (:class:`HarmonicsInGamma`).

    The theory is the leading order :math:`\hat V_\infty^1=J_\infty(\tilde d)/2` and the first-order third
    harmonic :math:`R\,\hat V_\infty^{3,(1)}` of ``symbolic.separation.first_order``, evaluated with the
    small-:math:`\gamma` :math:`C`, :math:`R`, :math:`\varphi` of each leader with :math:`\gamma\le` ``theory_below``.
    """
    from ..symbolic import numeric

    if isinstance(leaders, Leader) or not hasattr(leaders, "__len__") or len(leaders) == 0 \
            or not all(isinstance(L, Leader) for L in leaders):
        raise ValueError(f"leaders must be a non-empty sequence of Leader objects; got {leaders!r}")
    d = check_gaps("d_values", d_values)
    chi = _chi(chi)
    k_max = positive_int("k_max", k_max, minimum=1, maximum=4096)
    if not (isinstance(theory_below, (int, float)) and np.isfinite(theory_below) and theory_below > 0):
        raise ValueError(f"theory_below must be a finite number > 0; got {theory_below!r}")
    gammas = np.array([float(L.gamma) for L in leaders])
    coefs = {float(gap): np.array([limit_fourier_sweep(L, [gap], chi, "in-phase", k_max).coefficients[0]
                                   for L in leaders]) for gap in d}
    gs = gammas[gammas <= theory_below]
    Cg, Rg, pg = (numeric(name)(gs) for name in ("C", "R", "phi"))
    theory = {gap: (gs, np.abs(numeric("J_inf")(gap / (1 + Cg), chi)) / 2,
                    Rg * np.abs(numeric("V1_inf_coef_3")(gap / (1 + Cg), chi, pg, Cg))) for gap in coefs}
    return HarmonicsInGamma(gammas=gammas, coefficients=coefs, theory=theory)


def intervals_where(x, mask, *, endpoints: str = "midpoints"):
    r"""Maximal intervals of ``x`` (strictly increasing, finite, shape (m,); else ``ValueError``) on which
    ``mask`` (booleans, shape (m,)) holds, as a list of (lo, hi).

    ``endpoints='midpoints'``: each end is half-way between the last sample inside and the first
    outside (the ends of ``x`` stay).  ``endpoints='samples'``: the first and last samples inside.
    """
    x = real_array("x", x)
    mask = np.asarray(mask)
    if x.ndim != 1 or x.shape != mask.shape:
        raise ValueError(f"x and mask must be 1-D of equal length; got shapes {x.shape} and {mask.shape}")
    if mask.dtype != bool:
        if mask.dtype.kind not in "iuf" or not np.all((mask == 0) | (mask == 1)):
            raise ValueError(f"mask must hold booleans (or 0 and 1); got {mask!r}")
        mask = mask.astype(bool)
    if np.any(np.diff(x) <= 0):
        i = int(np.flatnonzero(np.diff(x) <= 0)[0])
        raise ValueError(f"x must be strictly increasing (sort x and mask together, e.g. with np.argsort, and drop "
                         f"repeats); got x[{i}] = {x[i]:g} >= x[{i + 1}] = {x[i + 1]:g}")
    if endpoints not in ("midpoints", "samples"):
        raise ValueError(f"endpoints must be 'midpoints' or 'samples'; got {endpoints!r}")
    if x.size == 0:
        return []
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
    try:
        d = np.unique(np.atleast_1d(np.asarray(d_values, dtype=float)))   # sorted, repeats dropped (intervals of d)
    except (TypeError, ValueError):
        raise ValueError(f"d_values must be a non-empty 1-D array of finite positive gaps; got {d_values!r}") from None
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
    n_max = positive_int("n_max", n_max, minimum=3, maximum=10**6)
    k_max = positive_int("k_max", k_max, minimum=1, maximum=4096)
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
