"""Layer 1, numerics: validation, Chebyshev panels, periodic tables, the neutral band, statistics,
the disk cache and progress.  Imports nothing else of the package."""
