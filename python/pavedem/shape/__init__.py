"""pavedem.shape: 2D shape indices of particle outlines (contour in, numbers out).

See :func:`compute_indices` for the full set and ``docs/imaging.md`` for formulas and conventions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pavedem._lazy import attach

if TYPE_CHECKING:  # the lazy names for type checkers (``X as X`` marks a re-export)
    from pavedem.shape.indices import FORM2D_THRESHOLDS_UNCONFIRMED as FORM2D_THRESHOLDS_UNCONFIRMED
    from pavedem.shape.indices import GA_THRESHOLDS_UNCONFIRMED as GA_THRESHOLDS_UNCONFIRMED
    from pavedem.shape.indices import INDEX_NAMES as INDEX_NAMES
    from pavedem.shape.indices import ShapeConfig as ShapeConfig
    from pavedem.shape.indices import classify as classify
    from pavedem.shape.indices import compute_indices as compute_indices
    from pavedem.shape.indices import elliptic_fourier as elliptic_fourier
    from pavedem.shape.indices import feret as feret
    from pavedem.shape.indices import form2d as form2d
    from pavedem.shape.indices import ga_floor as ga_floor
    from pavedem.shape.indices import gradient_angularity as gradient_angularity
    from pavedem.shape.indices import gradient_angularity_pixel as gradient_angularity_pixel
    from pavedem.shape.indices import polar_radii as polar_radii
    from pavedem.shape.indices import radius_angularity as radius_angularity
    from pavedem.shape.indices import sieve_size as sieve_size
    from pavedem.shape.indices import wadell_roundness as wadell_roundness

#: Public name -> the submodule that defines it (imported on first use).
_API = {
    "FORM2D_THRESHOLDS_UNCONFIRMED": "indices",
    "GA_THRESHOLDS_UNCONFIRMED": "indices",
    "INDEX_NAMES": "indices",
    "ShapeConfig": "indices",
    "classify": "indices",
    "compute_indices": "indices",
    "elliptic_fourier": "indices",
    "feret": "indices",
    "form2d": "indices",
    "ga_floor": "indices",
    "gradient_angularity": "indices",
    "gradient_angularity_pixel": "indices",
    "polar_radii": "indices",
    "radius_angularity": "indices",
    "sieve_size": "indices",
    "wadell_roundness": "indices",
}

__all__ = sorted(_API)


__getattr__, __dir__ = attach(__name__, _API, __all__)
