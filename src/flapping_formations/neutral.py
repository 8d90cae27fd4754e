r"""One rule for "below 1" where 1 is the neutral value: Floquet multipliers and flapping amplitudes.

A follower far behind the flyer ahead (a wake decayed to about :math:`e^{-36}`, e.g. :math:`\chi\le0.05`
at :math:`d\approx1.8`) is decoupled from it.  Its perturbation block then has the exact multiplier 1
(a follower shifted along the line stays shifted), and its separation-preserving flapping is the
leader's (amplitude exactly 1).  Computed, these come out as :math:`1\pm10^{-15}`, so a plain ``< 1``
would call such cells stable (or cheaper than solo flight) by rounding, and an equivalent reordering
of the arithmetic flips some of them.  Values within ``NEUTRAL_BAND`` of 1 are neutral: neither
stable nor unstable, neither cheaper nor dearer.  Every stability and cost test of the package
goes through :func:`below_one` (also reachable as ``flapping_formations.floquet.below_one``).
"""

from __future__ import annotations

import numpy as np

NEUTRAL_BAND = 1e-12


def below_one(x):
    """``x < 1 - NEUTRAL_BAND`` (elementwise for arrays; a bool for a scalar)."""
    out = np.asarray(x, dtype=float) < 1.0 - NEUTRAL_BAND
    return bool(out) if out.ndim == 0 else out


def verdict(max_abs: float) -> str:
    """``"stable"``, ``"neutral"`` (within ``NEUTRAL_BAND`` of 1) or ``"unstable"`` for a largest multiplier modulus."""
    if below_one(max_abs):
        return "stable"
    return "neutral" if max_abs <= 1.0 + NEUTRAL_BAND else "unstable"
