r"""The flyer-wake model as one object: thrust, drag, inertia, wake kernel and their linearisation.

Every integrator and analysis of the package takes its equations from here; no other
module writes the drag law, the thrust law or the wake kernel.

The model
---------
Flyer :math:`n` of a formation moves with speed :math:`U_n` and flaps with a prescribed
velocity :math:`V_n(t)`.  It meets the wake laid by its upstream neighbour at the earlier
time :math:`s` (where that neighbour was where flyer n is now), a distance-free lag
:math:`t-s` ago, and

.. math::
    \dot U_n&=\gamma_n\Big(T\big(B_n\big)-D(U_n)\Big),\\
    B_n&=V_n(t)-V_{n-1}(s)\,K(t-s),\\
    T(B)&=2B^2,\qquad D(U)=|U|^{\beta-1}U,

with the wake kernel :math:`K(\text{lag})=e^{-\text{lag}/\chi}` (:class:`ExponentialWake`).  The
leader has no wake ahead: :math:`\dot U_1=\gamma_1(T(V_1(t))-D(U_1))`.  The paper is
:math:`\beta=3/2` with one :math:`\gamma` for every flyer (the defaults).

U <= 0 (a flyer pushed backwards)
    The drag :math:`D(U)=|U|^{\beta-1}U` is odd: it always opposes the motion, is continuous
    through :math:`U=0` and finite for every real :math:`U`, so no right-hand side of the model
    returns NaN for a backward-moving flyer (tested).  Whether an *analysis* stays meaningful
    there is that analysis's concern (the leader's periodic orbit requires :math:`U_1>0`;
    an earlier time :math:`s` requires the upstream flyer to advance).

Public API
----------
``WakeKernel``
    Base class of wake kernels :math:`K(\text{lag})` with parameter ``chi``: implement
    ``__call__(lag)`` (vectorised), ``derivative(lag)`` (:math:`dK/d\,\text{lag}`) and
    ``scalar(lag)`` (plain float); ``with_derivative(lag)`` and ``scalar_with_derivative(lag)``
    return both; a new kernel is one new subclass.
``ExponentialWake(chi)``
    :math:`K=e^{-\text{lag}/\chi}`; ``chi`` a positive float or array (broadcasts, for maps).
``Model(gamma=1.0, beta=1.5, wake=ExponentialWake)``
    Frozen dataclass.  ``gamma`` is a scalar (every flyer) or a sequence, one per flyer
    (leader first); ``wake`` is the kernel *class* (``chi`` is supplied per call, since
    analyses sweep it).  ``as_model(x)`` coerces a float, a sequence or a Model.

    Per flyer: ``gammas(n_flyers)`` (shape (N,)), ``gamma_of(n)`` (1-based), ``leader_gamma``,
    ``n_flyers`` (None when ``gamma`` is a scalar), ``uniform`` (one :math:`\gamma` for all),
    ``kernel(chi)``.

    Laws (vectorised, and ``*_scalar`` plain-float fast paths): ``thrust(B)``,
    ``thrust_slope(B)`` (:math:`T'`), ``drag(U)``, ``drag_slope(U)`` (:math:`D'`); SymPy forms for
    the derivations: ``thrust_expr(B)``, ``drag_expr(U)`` (U > 0) and ``ExponentialWake.expr(lag, chi)``.
    ``PAPER`` is the paper's model, ``Model()``.

    Right-hand sides: ``leader_rhs(gamma, V, U)`` = :math:`\gamma(T(V)-D(U))`;
    ``follower_rhs(gamma, U, V_n, V_up, lag, kernel)`` (vectorised; ``gamma`` broadcasts);
    ``acceleration(gamma, B, U)`` = :math:`\gamma(T(B)-D(U))` for a known relative flapping;
    ``scalar_acceleration(gamma)`` returns a fast ``f(B, U) -> float``;
    ``scalar_follower(gamma, kernel)`` returns a fast ``f(U, V_n, V_up, lag) -> float``;
    ``scalar_jacobian(gamma)`` returns ``f(B, U) -> (accel, d accel/dB, d accel/dU)``.

    Linearisation about a state in which flyer n moves exactly like its upstream flyer
    (the separation-preserving base state): ``block_coefficient(B, V_up, dV_up, lag, U_up,
    kernel)`` is :math:`F=\partial T(B)/\partial X_n
    =-T'(B)\,[V_{up}'(s)K-V_{up}(s)K'](t-s)/U_{up}(s)` (the product of ``block_gain(B, U_up)``
    and ``wake_slope(V_up, dV_up, lag, kernel)``), and ``damping(U)`` is :math:`c=D'(U)`,
    so that :math:`\dot x=u,\ \dot u=\gamma(Fx-cu)`; ``liouville(gamma, U_samples)`` is
    :math:`\exp(-\gamma\int_0^1 c\,dt)`, the determinant of the monodromy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..numerics.validate import broadcast_shape, in_range, real_array

__all__ = ["WakeKernel", "ExponentialWake", "Model", "PAPER", "as_model", "GAMMA_RANGE", "BETA_RANGE", "CHI_RANGE", "SPEED_MAX"]

GAMMA_RANGE = (1e-3, 1e4)
BETA_RANGE = (1.0, 4.0)
SPEED_MAX = 1e3           # largest initial speed U0 (the leader's mean speed is ~1; a faster start is decelerated
                          # by a drag ~U0^beta, an overflow for huge U0)
CHI_RANGE = (1e-2, 1e8)   # wake persistence; beyond: exp(+-psi/chi) overflows, or the zero mode loses ~chi * eps (2e-8 at 1e8; the chi -> inf limit is tested there)
_PAPER_BETA = 1.5


# -- wake kernels -------------------------------------------------------------------------
class WakeKernel:
    r"""A wake kernel :math:`K(\text{lag})`: the fraction of the upstream flapping still felt a time ``lag`` later.

    Subclasses implement ``__call__``, ``derivative`` and ``scalar``.  ``chi`` is
    the kernel's time scale (a float in ``CHI_RANGE``, or an array of them that broadcasts against ``lag``).
    ``checked`` (default): every call checks its lags and names what is wrong.  An engine or analysis
    whose lags are ``t - s`` with ``s`` an earlier time (so ``>= 0`` by construction, in arrays whose
    shapes it built) makes its kernel with ``checked=False``: its right-hand side evaluates the kernel
    at every stage, where the check cost a passive chain of 40 flyers about a tenth of its time.
    """

    __slots__ = ("chi", "checked")

    def __init__(self, chi, *, checked: bool = True):
        a = real_array("chi", chi, lo=CHI_RANGE[0], hi=CHI_RANGE[1])
        self.chi = float(a) if a.ndim == 0 else a
        self.checked = bool(checked)

    def __call__(self, lag):           # pragma: no cover - abstract
        raise NotImplementedError

    def derivative(self, lag):         # pragma: no cover - abstract
        raise NotImplementedError

    def scalar(self, lag: float) -> float:   # pragma: no cover - abstract
        raise NotImplementedError

    def with_derivative(self, lag):
        """``(K(lag), K'(lag))`` together (a subclass may share work between them)."""
        return self(lag), self.derivative(lag)

    def scalar_with_derivative(self, lag: float):
        """``(K(lag), K'(lag))`` at one lag as Python floats."""
        return self.scalar(lag), float(self.derivative(np.array([lag]))[0])

    def __repr__(self):
        chi = f"{self.chi:g}" if isinstance(self.chi, float) else f"array{np.shape(self.chi)}"
        return f"{type(self).__name__}(chi={chi})"


class ExponentialWake(WakeKernel):
    r"""The paper's kernel :math:`K=e^{-\text{lag}/\chi}`, :math:`K'=-K/\chi`."""

    __slots__ = ()

    def __call__(self, lag):
        a = self._lag(lag) if self.checked else np.asarray(lag, dtype=float)
        try:
            return np.exp(-a / self.chi)
        except ValueError:   # shapes that do not broadcast: the error names both (raises)
            broadcast_shape(lag=a, chi=self.chi)
            raise

    def _lag(self, lag):
        """``lag`` as floats with K <= e^700 (lag >= -700 chi, NaN refused), else ``ValueError``.

        On an engine's hot path (every right-hand side of a chain): one comparison, no copy of
        a float array; the shapes are checked by the arithmetic that uses them.
        """
        try:
            a = np.asarray(lag, dtype=float)
            ok = bool((a >= -700.0 * self.chi).all())
        except (TypeError, ValueError):
            a, ok = None, False
            if np.ndim(self.chi) and np.ndim(lag):   # a shape mismatch: name both shapes
                broadcast_shape(lag=lag, chi=self.chi)
        if not ok:
            raise ValueError(f"lag must be real times >= -700 chi (K = exp(-lag/chi) <= e^700; a wake is felt at "
                             f"lag >= 0), chi = {self.chi!r}; got {lag!r}")
        return a

    def derivative(self, lag):
        return -self(lag) / self.chi

    def scalar(self, lag: float) -> float:
        return math.exp(-lag / self.chi)

    def with_derivative(self, lag):
        K = self(lag)
        return K, -K / self.chi

    def scalar_with_derivative(self, lag: float):
        K = math.exp(-lag / self.chi)
        return K, -K / self.chi

    @staticmethod
    def expr(lag, chi):
        """The kernel as a SymPy expression (for the symbolic derivations)."""
        import sympy as sp
        return sp.exp(-lag / chi)


# -- the model ----------------------------------------------------------------------------
@dataclass(frozen=True, repr=False)
class Model:
    r"""The flyer-wake model (immutable): :math:`\dot U_n=\gamma_n(T(B_n)-D(U_n))`, see the module docstring.

    Parameters
    ----------
    gamma : float or sequence of float
        :math:`\gamma\in[10^{-3},10^4]`: one value for every flyer, or one per flyer (leader first).
    beta : float
        Drag exponent :math:`\beta` in [1, 4], :math:`D(U)=|U|^{\beta-1}U` (the paper: 3/2).
    wake : type
        A :class:`WakeKernel` subclass (default :class:`ExponentialWake`).
    """

    gamma: float | tuple = 1.0
    beta: float = _PAPER_BETA
    wake: type = ExponentialWake
    _drag_scalar: object = field(init=False, compare=False)

    def __post_init__(self):
        g = self.gamma
        if isinstance(g, (Sequence, np.ndarray)) and not isinstance(g, str):
            vals = tuple(in_range(f"gamma[{i}]", v, *GAMMA_RANGE) for i, v in enumerate(np.asarray(g).ravel()))
            if len(vals) < 1 or np.ndim(g) != 1:
                raise ValueError(f"gamma must be a scalar or a 1-D sequence with one value per flyer; got {g!r}")
            object.__setattr__(self, "gamma", vals)
        else:
            object.__setattr__(self, "gamma", in_range("gamma", g, *GAMMA_RANGE))
        beta = in_range("beta", self.beta, *BETA_RANGE)
        object.__setattr__(self, "beta", beta)
        if not (isinstance(self.wake, type) and issubclass(self.wake, WakeKernel)):
            raise ValueError(f"wake must be a WakeKernel subclass (e.g. ExponentialWake); got {self.wake!r}")
        # the drag's scalar fast path: sqrt for the paper's exponent, a power otherwise
        if beta == _PAPER_BETA:
            def drag(u, _sqrt=math.sqrt):
                return u * _sqrt(abs(u))
        elif beta == 1.0:
            def drag(u):
                return u
        else:
            e = beta - 1.0

            def drag(u):
                return u * abs(u) ** e
        object.__setattr__(self, "_drag_scalar", drag)

    def __repr__(self):
        g = f"{self.gamma:g}" if isinstance(self.gamma, float) else "[" + ", ".join(f"{v:g}" for v in self.gamma) + "]"
        w = "" if self.wake is ExponentialWake else f", wake={self.wake.__name__}"
        return f"Model(gamma={g}, beta={self.beta:g}{w})"

    # -- per-flyer parameters ---------------------------------------------------------------
    @property
    def n_flyers(self) -> int | None:
        """Number of flyers fixed by a per-flyer ``gamma`` (None for a scalar ``gamma``)."""
        return None if isinstance(self.gamma, float) else len(self.gamma)

    @property
    def uniform(self) -> bool:
        """True when every flyer has the same :math:`\\gamma`."""
        return isinstance(self.gamma, float) or len(set(self.gamma)) == 1

    @property
    def leader_gamma(self) -> float:
        r""":math:`\gamma_1`."""
        return self.gamma if isinstance(self.gamma, float) else self.gamma[0]

    def gammas(self, n_flyers: int) -> np.ndarray:
        r""":math:`\gamma_1..\gamma_N`, shape (n_flyers,); raises if a per-flyer ``gamma`` has another length."""
        if isinstance(self.gamma, float):
            return np.full(n_flyers, self.gamma)
        if len(self.gamma) != n_flyers:
            raise ValueError(f"n_flyers = {n_flyers} contradicts the model's per-flyer gamma of length "
                             f"{len(self.gamma)}; pass n_flyers = {len(self.gamma)} or a scalar gamma")
        return np.array(self.gamma)

    def gamma_of(self, n: int) -> float:
        r""":math:`\gamma_n` of flyer ``n`` (1-based)."""
        if isinstance(self.gamma, float):
            return self.gamma
        if not 1 <= n <= len(self.gamma):
            raise ValueError(f"n must lie in [1, {len(self.gamma)}] (flyers of this model); got {n!r}")
        return self.gamma[n - 1]

    def kernel(self, chi, *, checked: bool = True) -> WakeKernel:
        r"""The wake kernel with time scale ``chi`` (float or array); ``checked``: see :class:`WakeKernel`."""
        return self.wake(chi, checked=checked)

    # -- laws -----------------------------------------------------------------------------------
    @staticmethod
    def thrust(B):
        r""":math:`T(B)=2B^2` (vectorised)."""
        B = np.asarray(B, dtype=float)
        return 2 * B * B

    @staticmethod
    def thrust_scalar(B: float) -> float:
        return 2.0 * B * B

    @staticmethod
    def thrust_slope(B):
        r""":math:`T'(B)=4B`."""
        return 4 * np.asarray(B, dtype=float)

    def drag(self, U):
        r""":math:`D(U)=|U|^{\beta-1}U` (vectorised, finite and odd in U)."""
        U = np.asarray(U, dtype=float)
        if self.beta == _PAPER_BETA:
            return U * np.sqrt(np.abs(U))
        if self.beta == 1.0:
            return U.copy()
        return U * np.abs(U) ** (self.beta - 1.0)

    def drag_scalar(self, U: float) -> float:
        """:meth:`drag` at one speed, a Python float."""
        return self._drag_scalar(U)

    def drag_slope(self, U):
        r""":math:`D'(U)=\beta|U|^{\beta-1}` (vectorised)."""
        U = np.asarray(U, dtype=float)
        if self.beta == _PAPER_BETA:
            return 1.5 * np.sqrt(np.abs(U))
        if self.beta == 1.0:
            return np.ones_like(U)
        return self.beta * np.abs(U) ** (self.beta - 1.0)

    def drag_slope_scalar(self, U: float) -> float:
        if self.beta == _PAPER_BETA:
            return 1.5 * math.sqrt(abs(U))
        return self.beta * abs(U) ** (self.beta - 1.0)

    # -- SymPy forms (the symbolic derivations take the laws from here) ---------------------------
    @staticmethod
    def thrust_expr(B):
        """:math:`T(B)=2B^2` for a SymPy ``B``."""
        return 2 * B**2

    def drag_expr(self, U, *, beta=None):
        r""":math:`D(U)=U^\beta` for a SymPy ``U`` > 0 (:math:`\beta` as an exact rational, or the symbol ``beta``)."""
        import sympy as sp
        return U ** (sp.nsimplify(self.beta) if beta is None else beta)

    # -- right-hand sides ------------------------------------------------------------------------
    def acceleration(self, gamma, B, U):
        r""":math:`\gamma(T(B)-D(U))`, vectorised (``gamma`` scalar or broadcasting)."""
        return gamma * (self.thrust(B) - self.drag(U))

    def leader_rhs(self, gamma, V, U):
        r"""The leader's :math:`\dot U_1=\gamma_1(T(V_1)-D(U_1))` given :math:`V_1(t)` and :math:`U_1`."""
        return self.acceleration(gamma, V, U)

    @staticmethod
    def relative_flapping(V_n, V_up, K):
        r"""The wake coupling :math:`B_n=V_n(t)-V_{up}(s)K(t-s)`: the flapping relative to the wake met.

        The only place the package writes it (a test walks every module's syntax tree for copies).
        ``K`` is the kernel's value :math:`K(t-s)`; arrays broadcast, and SymPy expressions work as
        well as floats (the symbolic derivations build their right-hand side from it).
        """
        return V_n - V_up * K

    def follower_rhs(self, gamma, U, V_n, V_up, lag, kernel: WakeKernel):
        r""":math:`\dot U_n=\gamma(T(V_n-V_{up}K(\text{lag}))-D(U_n))`, vectorised over every argument."""
        return self.acceleration(gamma, self.relative_flapping(np.asarray(V_n, dtype=float), V_up, kernel(lag)), U)

    def follower_rhs_expr(self, gamma, U, V_n, V_up, lag, chi, *, beta=None):
        r""":meth:`follower_rhs` as a SymPy expression (:math:`U>0`; ``beta`` a symbol overrides the model's)."""
        B = self.relative_flapping(V_n, V_up, self.wake.expr(lag, chi))
        return gamma * (self.thrust_expr(B) - self.drag_expr(U, beta=beta))

    def scalar_acceleration(self, gamma: float):
        r"""A fast ``f(B, U) -> float`` computing :math:`\gamma(T(B)-D(U))` in plain Python."""
        drag, g = self._drag_scalar, float(gamma)

        def f(B, U):
            return g * (2.0 * B * B - drag(U))
        return f

    def scalar_follower(self, gamma: float, kernel: WakeKernel):
        r"""A fast ``f(U, V_n, V_up, lag) -> float``: :meth:`follower_rhs` at one point in plain Python."""
        drag, g, K = self._drag_scalar, float(gamma), kernel.scalar

        def f(U, V_n, V_up, lag):
            B = V_n - V_up * K(lag)            # relative_flapping, inlined: a plain-Python hot path
            return g * (2.0 * B * B - drag(U))
        return f

    def scalar_jacobian(self, gamma: float):
        r"""A fast ``f(B, U) -> (a, da/dB, da/dU)`` with :math:`a=\gamma(T(B)-D(U))`."""
        drag, g = self._drag_scalar, float(gamma)
        slope = self.drag_slope_scalar
        if self.beta == _PAPER_BETA:
            def f(B, U, _sqrt=math.sqrt):
                r = _sqrt(abs(U))
                return g * (2.0 * B * B - U * r), 4.0 * g * B, -1.5 * g * r
            return f

        def f(B, U):
            return g * (2.0 * B * B - drag(U)), 4.0 * g * B, -g * slope(U)
        return f

    # -- linearisation ------------------------------------------------------------------------------
    def block_coefficient(self, B, V_up, dV_up, lag, U_up, kernel: WakeKernel):
        r"""Stiffness :math:`F=\partial T(B_n)/\partial X_n` of a follower's Floquet block (vectorised).

        With :math:`B_n=V_n(t)-V_{up}(s)K(t-s)`, :math:`s=X_{up}^{-1}(X_n)` and
        :math:`\partial s/\partial X_n=1/U_{up}(s)`:
        :math:`F=-T'(B)\,[V_{up}'(s)K(t-s)-V_{up}(s)K'(t-s)]/U_{up}(s)`.  ``B`` is the base
        state's relative flapping (:math:`\sigma_nV_1(t)` for separation-preserving flapping).
        """
        return self.block_gain(B, U_up) * self.wake_slope(V_up, dV_up, lag, kernel)

    def block_gain(self, B, U_up):
        r"""The factor :math:`-T'(B)/U_{up}(s)` of :meth:`block_coefficient` (independent of the wake)."""
        return -self.thrust_slope(B) / U_up

    @staticmethod
    def wake_slope(V_up, dV_up, lag, kernel: WakeKernel):
        r""":math:`\partial W/\partial s=V_{up}'(s)K(t-s)-V_{up}(s)K'(t-s)`, the factor of :meth:`block_coefficient` that holds the wake."""
        K, dK = kernel.with_derivative(lag)
        return dV_up * K - V_up * dK

    def damping(self, U):
        r"""Damping :math:`c=D'(U)` of a follower's block (:math:`\dot u=\gamma(Fx-cu)`)."""
        return self.drag_slope(U)

    def liouville(self, gamma: float, U_samples) -> float:
        r""":math:`\det M=\exp(-\gamma\int_0^1 D'(U(t))\,dt)` from uniform midpoint samples of U over one period."""
        return float(np.exp(-gamma * np.mean(self.damping(U_samples))))


PAPER = Model()


def as_model(model) -> Model:
    """Coerce a :class:`Model`, a float :math:`\\gamma` or a per-flyer sequence of :math:`\\gamma` to a Model."""
    if isinstance(model, Model):
        return model
    if isinstance(model, bool) or model is None:
        raise ValueError(f"model must be a Model, a gamma in [{GAMMA_RANGE[0]:g}, {GAMMA_RANGE[1]:g}] or a "
                         f"sequence of gammas; got {model!r}")
    return Model(gamma=model)
