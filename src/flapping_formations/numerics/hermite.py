"""Cubic Hermite interpolation on a uniform grid (values and slopes at the nodes): the one
interpolant of stored histories in the package."""

__all__ = ["hermite"]


def hermite(y0, y1, m0, m1, h, s):
    """Cubic Hermite interpolant on [0, h] at fraction s in [0, 1]."""
    s2 = s * s
    s3 = s2 * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * m0 + (3 * s2 - 2 * s3) * y1
            + (s3 - s2) * h * m1)

