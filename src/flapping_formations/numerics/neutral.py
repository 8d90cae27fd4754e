r"""One rule for "below 1" where 1 is the neutral value: Floquet multipliers and flapping amplitudes.

A follower far behind the flyer ahead (a wake decayed below about :math:`e^{-32}`, e.g. :math:`\chi=0.05`
at :math:`d\gtrsim1.6`) is decoupled from it.  Its perturbation block then has the exact multiplier 1
(a follower shifted along the line stays shifted), and its separation-preserving flapping is the
leader's (amplitude exactly 1).  Computed, these come out as :math:`1\pm10^{-15}` (a few units in the
last place of 1), so a plain ``< 1`` would call such cells stable (or cheaper than solo flight) by
rounding, and an equivalent reordering of the arithmetic flips some of them.  Values within a band
of 1 are *neutral*: neither stable nor unstable, neither cheaper nor dearer.

The band is ``NEUTRAL_BAND``, :math:`10^{-14}` (about 45 units in the last place), for the moduli of 2 x 2
Floquet blocks and for flapping amplitudes: wide enough for their rounding, narrow enough that a
genuine margin of :math:`e^{-d/\chi}\gtrsim10^{-14}` still counts.  Eigenvalues of the large delayed
monodromies (sensing delay, rings; hundreds of rows) carry more rounding, and use
``EIGEN_BAND``, :math:`10^{-12}`.  Every stability and cost test of the package goes through
:func:`below_one` (also reachable as ``flapping_formations.analysis.floquet.below_one``).
"""

from __future__ import annotations

import numpy as np

NEUTRAL_BAND = 1e-14
EIGEN_BAND = 1e-12


def below_one(x, band: float = NEUTRAL_BAND):
    """``x < 1 - band`` (elementwise for arrays; a bool for a scalar)."""
    out = np.asarray(x, dtype=float) < 1.0 - band
    return bool(out) if out.ndim == 0 else out


def verdict(max_abs: float, band: float = NEUTRAL_BAND) -> str:
    """``"stable"``, ``"neutral"`` (within ``band`` of 1) or ``"unstable"`` for a largest multiplier modulus."""
    if below_one(max_abs, band):
        return "stable"
    return "neutral" if max_abs <= 1.0 + band else "unstable"
