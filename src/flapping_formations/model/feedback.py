r"""Feedback flapping: followers that sense their gap, late, and correct their flapping.

Follower :math:`n` flaps

.. math::
    &V_n(t)=a_n(t)\cos\big(2\pi t+\varphi_n(t)\big),\\
    &a_n=1+\operatorname{clip}\big(k_pe_n(t-\tau_s)+k_d\dot e_n(t-\tau_s),\,-u_{\max},\,u_{\max}\big),\\
    &\dot\varphi_n=-k_\varphi\,e_n(t-\tau_s),

with :math:`e_n=g_n-d_n^\ast` the error of its own gap :math:`g_n=X_{n-1}-X_n` from its target
:math:`d_n^\ast`, sensed :math:`\tau_s\ge0` late.  :math:`k_p=k_d=k_\varphi=0` is the passive
flyer (:math:`V_n=\cos2\pi t`).  The wake a controlled flyer leaves carries this actual flapping,
so the engine (:func:`flapping_formations.solvers.chain.run_chains`) keeps each flyer's past gap,
speed and phase as part of its state.  :class:`FeedbackFlapping` holds the law and evaluates it on
arrays; it knows nothing of time stepping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics.validate import duration as _duration, in_range, times

__all__ = ["GAIN_RANGE", "SENSING_DELAY_RANGE", "FeedbackFlapping", "smooth_step"]

GAIN_RANGE = (-100.0, 100.0)        # |k| beyond 100 per unit gap: the flapping saturates on a 1e-2 error
SENSING_DELAY_RANGE = (0.0, 2.0)    # periods; the engine's history covers the wake age plus this


def smooth_step(t, duration):
    r"""A step from 0 to 1 over ``duration`` whose first three derivatives vanish at both ends,
    :math:`S=x^4(35-84x+70x^2-20x^3)`, :math:`x=t/T` clipped to [0, 1]; returns :math:`S`,
    :math:`S'` and :math:`S''` (a controller switched on, a leader's surge, without a kink).
    ``t`` in ``TIME_RANGE``, ``duration`` in ``DURATION_RANGE`` (numerics.validate)."""
    duration = _duration("duration", duration)
    x = np.clip(times("t", t) / duration, 0.0, 1.0)
    S = x ** 4 * (35 - 84 * x + 70 * x ** 2 - 20 * x ** 3)
    dS = 140 * x ** 3 * (1 - x) ** 3 / duration
    ddS = 420 * x ** 2 * (1 - x) ** 2 * (1 - 2 * x) / duration ** 2
    return S, dS, ddS


@dataclass(frozen=True)
class FeedbackFlapping:
    r"""The feedback law of a follower (immutable, validated on construction).

    Parameters
    ----------
    k_p, k_d : float
        Proportional and derivative gains on the sensed gap error, in [-100, 100] (``GAIN_RANGE``).
    k_phi : float
        Phase gain, :math:`\dot\varphi=-k_\varphi e`, in [-100, 100] (``GAIN_RANGE``).
    tau_s : float
        Sensing delay in periods, in [0, 2] (``SENSING_DELAY_RANGE``; the engine also needs
        :math:`\tau_s=0` or :math:`\tau_s\ge h`, one step).
    u_max : float
        Saturation of the amplitude correction, in (0, 1] (the amplitude stays in
        :math:`[1-u_{\max},1+u_{\max}]`, never negative).
    """

    k_p: float = 0.0
    k_d: float = 0.0
    k_phi: float = 0.0
    tau_s: float = 0.0
    u_max: float = 0.5

    def __post_init__(self):
        for name in ("k_p", "k_d", "k_phi"):
            object.__setattr__(self, name, in_range(name, getattr(self, name), *GAIN_RANGE))
        object.__setattr__(self, "tau_s", in_range("tau_s", self.tau_s, *SENSING_DELAY_RANGE))
        u = in_range("u_max", self.u_max, 0.0, 1.0)
        if u == 0.0:
            raise ValueError(f"u_max must lie in (0, 1] (a saturation of zero is no feedback: use k_p = k_d = 0); "
                             f"got {self.u_max!r}")
        object.__setattr__(self, "u_max", u)

    @property
    def passive(self) -> bool:
        """Whether the law is the passive flyer's (every gain zero)."""
        return self.k_p == 0.0 and self.k_d == 0.0 and self.k_phi == 0.0

    def check_step(self, steps_per_period: int) -> None:
        """A sensing delay must be 0 or at least one step (the engine reads it from the stored past)."""
        if 0.0 < self.tau_s < 1.0 / steps_per_period * (1 - 1e-12):
            raise ValueError(f"tau_s must be 0 or at least one step, 1/steps_per_period = {1.0 / steps_per_period:.4g}; "
                             f"got {self.tau_s!r} (raise steps_per_period or set tau_s = 0)")

    def amplitude(self, e, e_dot):
        r""":math:`a=1+\operatorname{clip}(k_pe+k_d\dot e,\pm u_{\max})` of the sensed error and its rate (arrays)."""
        return 1.0 + np.clip(self.k_p * e + self.k_d * e_dot, -self.u_max, self.u_max)

    def phase_rate(self, e):
        r""":math:`\dot\varphi=-k_\varphi e` of the sensed error."""
        return -self.k_phi * e

    @staticmethod
    def flapping(base, amplitude, phase):
        r""":math:`V=a\,\mathrm{Re}\big(\hat c\,e^{i(2\pi t+\varphi)}\big)` from ``base`` = (cos, sin) parts at
        :math:`t` (:math:`\hat c\cos2\pi t` and :math:`\hat c\sin2\pi t`): a phase of exactly 0 and an amplitude
        of exactly 1 give the passive flapping bit for bit."""
        c, s = base
        return (c * np.cos(phase) - s * np.sin(phase)) * amplitude

    def linear_gains(self, omega):
        r"""Amplitude and phase responses to a sensed error :math:`e^{i\omega t}` inside the saturation:
        :math:`\delta a=(k_p+i\omega k_d)e^{-i\omega\tau_s}`, :math:`\delta\varphi=-k_\varphi e^{-i\omega\tau_s}/(i\omega)`.

        ``omega`` (array) must be non-zero where ``k_phi`` is (the phase integrates the error)."""
        w = np.asarray(omega, dtype=complex)
        delay = np.exp(-1j * w * self.tau_s)
        amp = (self.k_p + 1j * w * self.k_d) * delay
        if self.k_phi == 0.0:
            return amp, np.zeros_like(amp)
        if np.any(w == 0):
            raise ValueError("omega must be non-zero with k_phi != 0 (the phase integrates the error)")
        return amp, -self.k_phi * delay / (1j * w)

    def __repr__(self):
        return (f"FeedbackFlapping(k_p={self.k_p:g}, k_d={self.k_d:g}, k_phi={self.k_phi:g}, tau_s={self.tau_s:g}, "
                f"u_max={self.u_max:g})")

