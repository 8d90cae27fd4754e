r"""Statistics of seeded ensembles: the binomial confidence interval every ensemble reports.

``wilson_interval(successes, trials, z=1.96)`` -> ``(low, high)``, the Wilson score interval
of a proportion (arrays broadcast); used by :mod:`~flapping_formations.fleets` (cohesive
fraction of passive fleets) and :mod:`~flapping_formations.robustness` (probability of loss
under noise).
"""

from __future__ import annotations

import numpy as np

from ._validate import positive

__all__ = ["wilson_interval"]


def wilson_interval(successes, trials, *, z: float = 1.96):
    r"""Wilson score interval of a binomial proportion :math:`\hat p=k/n` (arrays broadcast): ``(low, high)``.

    .. math:: \frac{\hat p+z^2/2n\pm z\sqrt{\hat p(1-\hat p)/n+z^2/4n^2}}{1+z^2/n}

    The interval always contains :math:`k/n` (where round-off would put an end a few ulps
    inside, at :math:`k=0` or :math:`k=n`, the end is :math:`k/n`).
    """
    k = np.asarray(successes, dtype=float)
    n = np.asarray(trials, dtype=float)
    if np.any(n < 1) or np.any(k < 0) or np.any(k > n):
        raise ValueError(f"successes must lie in [0, trials] and trials >= 1; got {successes!r} of {trials!r}")
    z = positive("z", z)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return np.clip(np.minimum(mid - half, p), 0, 1), np.clip(np.maximum(mid + half, p), 0, 1)
