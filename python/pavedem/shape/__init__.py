"""pavedem.shape: 2D shape indices of particle outlines (contour in, numbers out).

See :func:`compute_indices` for the full set and ``docs/imaging.md`` for formulas and conventions.
"""

from pavedem.shape.indices import (
    FORM2D_THRESHOLDS_UNCONFIRMED,
    GA_THRESHOLDS_UNCONFIRMED,
    INDEX_NAMES,
    ShapeConfig,
    classify,
    compute_indices,
    elliptic_fourier,
    feret,
    form2d,
    ga_floor,
    gradient_angularity,
    gradient_angularity_pixel,
    polar_radii,
    radius_angularity,
    sieve_size,
    wadell_roundness,
)

__all__ = [
    "FORM2D_THRESHOLDS_UNCONFIRMED",
    "GA_THRESHOLDS_UNCONFIRMED",
    "INDEX_NAMES",
    "ShapeConfig",
    "classify",
    "compute_indices",
    "elliptic_fourier",
    "feret",
    "form2d",
    "ga_floor",
    "gradient_angularity",
    "gradient_angularity_pixel",
    "polar_radii",
    "radius_angularity",
    "sieve_size",
    "wadell_roundness",
]
