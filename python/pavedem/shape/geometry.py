"""Closed-contour helpers: validation, orientation, arc-length resampling, smoothing.

A *contour* throughout pavedem is a float array of shape (K, 2) of (x, y) vertices of a simple closed
polygon, counter-clockwise in a y-up frame, the first vertex not repeated at the end. Units are those of
the caller (millimetres for particle outlines); every function here is unit-agnostic.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from pavedem import _core

__all__ = [
    "as_contour",
    "signed_area",
    "perimeter",
    "centroid",
    "resample",
    "smooth",
    "roll_next",
]


def roll_next(a: np.ndarray) -> np.ndarray:
    """``np.roll(a, -1, axis=0)``: row i holds row i + 1 (cyclic). The same values, without np.roll's overhead."""
    return np.concatenate((a[1:], a[:1]))


def as_contour(contour, min_points: int = 3, name: str = "contour") -> np.ndarray:
    """Validate a closed outline and return it as a CCW float64 (K, 2) array without a repeated end point.

    Parameters
    ----------
    contour : array_like, shape (K, 2)
        Polygon vertices (x, y). A repeated closing vertex is removed, a clockwise polygon reversed.
    min_points : int
        Smallest accepted number of distinct vertices.
    name : str
        Name used in error messages.

    Raises
    ------
    ValueError
        If the array is not (K, 2), holds non-finite values, has fewer than ``min_points`` vertices or
        encloses no area.
    """
    c = np.asarray(contour, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValueError(f"{name} must have shape (K, 2), got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError(f"{name} contains NaN or infinite coordinates")
    if len(c) > 1 and np.array_equal(c[0], c[-1]):
        c = c[:-1]
    # drop consecutive duplicates (zero-length edges)
    keep = np.any(np.diff(c, axis=0, append=c[:1]) != 0, axis=1)
    c = c[keep]
    if len(c) < min_points:
        raise ValueError(f"{name} needs at least {min_points} distinct vertices, got {len(c)}")
    a = signed_area(c)
    if not np.isfinite(a) or a == 0:
        raise ValueError(f"{name} encloses no area")
    if a < 0:
        c = c[::-1].copy()
    return c


def signed_area(c: np.ndarray) -> float:
    """Shoelace area of a closed polygon, positive when counter-clockwise (units^2)."""
    x, y = c[:, 0], c[:, 1]
    return 0.5 * float(np.dot(x, roll_next(y)) - np.dot(roll_next(x), y))


def perimeter(c: np.ndarray) -> float:
    """Length of the closed polygon (units)."""
    return float(np.sum(np.hypot(*(roll_next(c) - c).T)))


def centroid(c: np.ndarray) -> np.ndarray:
    """Area centroid (x, y) of a closed polygon (units)."""
    x, y = c[:, 0], c[:, 1]
    xn, yn = roll_next(x), roll_next(y)
    cross = x * yn - xn * y
    a = cross.sum() / 2.0
    return np.array([((x + xn) * cross).sum() / (6 * a), ((y + yn) * cross).sum() / (6 * a)])


def resample(c: np.ndarray, n: int | None = None, spacing: float | None = None) -> np.ndarray:
    """Resample a closed polygon at equal arc-length steps.

    Parameters
    ----------
    c : ndarray, shape (K, 2)
        Closed polygon (first point not repeated).
    n : int, optional
        Number of output points.
    spacing : float, optional
        Target arc length between points (units); the number of points is ``round(P / spacing)``, at least 8.
        Give exactly one of ``n`` and ``spacing``.

    Returns
    -------
    ndarray, shape (n, 2)
        Points on the polygon, starting at its first vertex, at arc lengths ``i P / n`` (linear
        interpolation along the edges; compiled, ``crates/imaging-kernels/src/polygon.rs``).
    """
    if (n is None) == (spacing is None):
        raise ValueError("give exactly one of n and spacing")
    c = np.ascontiguousarray(c, dtype=np.float64)
    if n is None:
        if not spacing > 0:
            raise ValueError(f"spacing must be > 0, got {spacing}")
        n = max(8, int(round(perimeter(c) / spacing)))
    if n < 3:
        raise ValueError(f"n must be >= 3, got {n}")
    return _core.resample_closed(c, int(n))


def smooth(c: np.ndarray, sigma_points: float) -> np.ndarray:
    """Gaussian smoothing of an equally spaced closed contour, ``sigma_points`` in points (periodic)."""
    if sigma_points <= 0:
        return c
    return gaussian_filter1d(c, sigma_points, axis=0, mode="wrap")
