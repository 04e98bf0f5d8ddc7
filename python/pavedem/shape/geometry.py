"""Polygon and pebble geometry: outline validation, shoelace moments, principal frame, resampling, smoothing.

A *contour* (or *outline*) throughout pavedem is a float array of shape (K, 2) of (x, y) vertices of a simple
closed polygon, counter-clockwise in a y-up frame, the first vertex not repeated at the end. Units are those of
the caller (millimetres for particle outlines); every function here is unit-agnostic.

This module holds the one implementation of each of these quantities used by the package:

* outline validation: :func:`as_contour` (:func:`validate_outline` adds the check that the outline does not
  cross itself);
* polygon moments (area, centroid, second moments, principal axes), from the shoelace sums of
  :func:`_shoelace`: :func:`signed_area`, :func:`centroid`, :func:`polygon_mass_properties`,
  :func:`principal_frame`;
* the mass properties of a union of overlapping discs (a clump's pebbles): :func:`pebble_mass_properties`, the
  values :meth:`pavedem.dem.World.add_clump` gives a clump built from pebbles alone.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from pavedem import _core

__all__ = [
    "MassProperties",
    "as_contour",
    "as_pebbles",
    "centroid",
    "densify",
    "pebble_mass_properties",
    "pebble_union",
    "perimeter",
    "polygon_mass_properties",
    "principal_frame",
    "resample",
    "roll_next",
    "signed_area",
    "smooth",
    "validate_outline",
]


def roll_next(a: np.ndarray) -> np.ndarray:
    """``np.roll(a, -1, axis=0)``: row i holds row i + 1 (cyclic). The same values, without np.roll's overhead."""
    return np.concatenate((a[1:], a[:1]))


# --------------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------------
def as_contour(contour: Any, min_points: int = 3, name: str = "contour", *, simple: bool = False) -> np.ndarray:
    """Validate a closed outline and return it as a CCW float64 (K, 2) array without a repeated end point.

    Parameters
    ----------
    contour : array_like, shape (K, 2)
        Polygon vertices (x, y). A repeated closing vertex and consecutive duplicate vertices (zero-length
        edges) are removed, a clockwise polygon is reversed.
    min_points : int
        Smallest accepted number of distinct vertices.
    name : str
        Name used in error messages.
    simple : bool
        Also refuse an outline that crosses or touches itself (shapely's ``is_simple`` of the ring).

    Raises
    ------
    ValueError
        If the array is not numeric of shape (K, 2), holds non-finite values, has fewer than ``min_points``
        distinct vertices, encloses no area (``|A| <= 1e-12 s^2``, ``s`` the larger side of the bounding box)
        or, with ``simple``, crosses itself.
    """
    try:
        c = np.asarray(contour, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric (K, 2) array of x, y vertices: {exc}") from None
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValueError(f"{name} must have shape (K, 2) (x, y vertices); got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError(f"{name} contains NaN or infinite coordinates; clean the contour first")
    if len(c) > 1 and np.array_equal(c[0], c[-1]):
        c = c[:-1]
    if len(c) > 1:  # drop consecutive duplicates (zero-length edges)
        c = c[np.any(np.diff(c, axis=0, append=c[:1]) != 0, axis=1)]
    if len(c) < min_points:
        raise ValueError(f"{name} needs at least {min_points} distinct vertices; got {len(c)}")
    a = signed_area(c)
    scale = float(np.ptp(c, axis=0).max())
    if not abs(a) > 1e-12 * max(scale, 1e-300) ** 2:
        raise ValueError(f"{name} encloses no area (its vertices are collinear or coincident)")
    if a < 0:
        c = c[::-1].copy()
    if simple:
        import shapely

        if not shapely.is_simple(shapely.linearrings(c)):
            raise ValueError(
                f"{name} crosses itself; a particle outline must be a simple closed polygon "
                "(check the contour extraction, or take the exterior of its buffer(0))"
            )
    return np.ascontiguousarray(c)


def validate_outline(outline: Any, name: str = "outline") -> np.ndarray:
    """A particle outline checked as :func:`as_contour` with ``simple=True``: a clean CCW float64 (K, 2) array.

    Raises
    ------
    ValueError
        If the array is not (K, 2) with at least 3 distinct vertices, holds NaN/inf, has zero area or crosses
        itself.
    """
    return as_contour(outline, name=name, simple=True)


# --------------------------------------------------------------------------------------------------
# polygon moments
# --------------------------------------------------------------------------------------------------
def _shoelace(c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The terms of the shoelace sums of a closed polygon, taken about its first vertex for accuracy far from 0.

    Returns ``origin`` (the first vertex), ``x0, y0`` (the vertices relative to it), ``x1, y1`` (the next
    vertices) and the cross products ``c_i = x_i y_(i+1) - x_(i+1) y_i``.
    """
    origin = c[0].copy()
    p = c - origin
    x0, y0 = p[:, 0], p[:, 1]
    x1, y1 = roll_next(x0), roll_next(y0)
    return origin, x0, y0, x1, y1, x0 * y1 - x1 * y0


def signed_area(c: np.ndarray) -> float:
    """Shoelace area ``A = 1/2 sum c_i`` of a closed polygon, positive when counter-clockwise (units^2)."""
    return 0.5 * float(_shoelace(np.asarray(c, dtype=np.float64))[5].sum())


def perimeter(c: np.ndarray) -> float:
    """Length of the closed polygon (units)."""
    return float(np.sum(np.hypot(*(roll_next(c) - c).T)))


def centroid(c: np.ndarray) -> np.ndarray:
    """Area centroid ``C = 1/(6A) sum (p_i + p_(i+1)) c_i`` (x, y) of a closed polygon (units)."""
    origin, x0, y0, x1, y1, cr = _shoelace(np.asarray(c, dtype=np.float64))
    a = 0.5 * cr.sum()
    return np.array([((x0 + x1) * cr).sum() / (6.0 * a), ((y0 + y1) * cr).sum() / (6.0 * a)]) + origin


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of a polygon per unit density and unit thickness.

    Attributes
    ----------
    area : float
        Area (L^2); equals the mass per unit density and thickness.
    centroid : ndarray, shape (2,)
        Centroid (L).
    polar_inertia : float
        Polar moment about the centroid, ``J_C = int (x^2 + y^2) dA`` (L^4).
    second_moments : ndarray, shape (3,)
        ``int x^2 dA, int y^2 dA, int x y dA`` about the centroid (L^4).
    principal_angle : float
        Angle (rad, in (-pi/2, pi/2]) of the major principal axis from the x axis.
    """

    area: float
    centroid: np.ndarray
    polar_inertia: float
    second_moments: np.ndarray
    principal_angle: float


def polygon_mass_properties(outline: Any) -> MassProperties:
    """Area, centroid, polar inertia and principal axes of a polygon (exact, shoelace formulas).

    For CCW vertices with ``c_i = x_i y_(i+1) - x_(i+1) y_i``: ``A = 1/2 sum c_i``,
    ``C = 1/(6A) sum (p_i + p_(i+1)) c_i``, ``int x^2 dA = 1/12 sum c_i (x_i^2 + x_i x_(i+1) + x_(i+1)^2)``
    (likewise y), ``int x y dA = 1/24 sum c_i (x_i y_(i+1) + 2 x_i y_i + 2 x_(i+1) y_(i+1) + x_(i+1) y_i)``;
    moments are taken about the centroid by the parallel-axis theorem. The sums are taken about the first
    vertex (:func:`_shoelace`). This is the 2D equivalent of PFC's ``surfcalculate``:
    the mass and inertia every clump template carries.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
        Polygon vertices (validated by :func:`validate_outline`).

    Returns
    -------
    MassProperties
        Per unit density and unit thickness, in the outline's units.
    """
    return _mass_properties(validate_outline(outline))


def _mass_properties(pts: np.ndarray) -> MassProperties:
    """:func:`polygon_mass_properties` of an outline already validated."""
    origin, x0, y0, x1, y1, c = _shoelace(pts)
    area = 0.5 * c.sum()
    cx = ((x0 + x1) * c).sum() / (6.0 * area)
    cy = ((y0 + y1) * c).sum() / (6.0 * area)
    ixx = (c * (x0 * x0 + x0 * x1 + x1 * x1)).sum() / 12.0 - area * cx * cx
    iyy = (c * (y0 * y0 + y0 * y1 + y1 * y1)).sum() / 12.0 - area * cy * cy
    ixy = (c * (x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0)).sum() / 24.0 - area * cx * cy
    angle = 0.5 * np.arctan2(2.0 * ixy, ixx - iyy)
    return MassProperties(
        area=float(area),
        centroid=np.array([cx, cy]) + origin,
        polar_inertia=float(ixx + iyy),
        second_moments=np.array([ixx, iyy, ixy]),
        principal_angle=float(angle),
    )


def principal_frame(outline: Any) -> tuple[np.ndarray, MassProperties]:
    """Express an outline in its centroid frame with the major principal axis along x.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
        Polygon vertices.

    Returns
    -------
    local : ndarray, shape (K, 2)
        ``R(-angle) @ (p - centroid)``; the inverse map is ``p = centroid + R(angle) @ local``.
    props : MassProperties
        Mass properties in the original frame; ``principal_angle`` is the rotation used, in (-pi, pi]:
        of the two directions of the major axis, the one towards which ``int x^3 dA >= 0``.
    """
    pts = validate_outline(outline)
    props = _mass_properties(pts)
    ca, sa = np.cos(props.principal_angle), np.sin(props.principal_angle)
    d = pts - props.centroid
    local = np.column_stack([ca * d[:, 0] + sa * d[:, 1], -sa * d[:, 0] + ca * d[:, 1]])
    # the axes fix the frame only up to a half turn: choose the one with int x^3 dA >= 0 (the longer
    # "tail" towards +x), so a rotated copy of an outline gives the same template
    x0, y0 = local[:, 0], local[:, 1]
    x1, y1 = roll_next(x0), roll_next(y0)
    if float(((x0 * y1 - x1 * y0) * (x0 + x1) * (x0 * x0 + x1 * x1)).sum()) < 0.0:
        local = -local
        angle = props.principal_angle + np.pi
        props = replace(props, principal_angle=float(angle - 2 * np.pi if angle > np.pi else angle))
    return local, props


# --------------------------------------------------------------------------------------------------
# pebbles (a union of discs)
# --------------------------------------------------------------------------------------------------
def as_pebbles(pebbles: Any) -> np.ndarray:
    """Check pebbles and return them as a float64 (P, 3) array of ``x, y, r``.

    Raises
    ------
    ValueError
        If they are not a non-empty (P, 3) array of finite values with ``r > 0``.
    """
    peb = np.asarray(pebbles, dtype=np.float64)
    if peb.ndim != 2 or peb.shape[1] != 3 or len(peb) == 0 or not np.all(np.isfinite(peb)) or np.any(peb[:, 2] <= 0):
        raise ValueError(
            f"pebbles must be a non-empty (P, 3) array of x, y, r with finite values and r > 0; got shape {peb.shape}"
        )
    return peb


def pebble_union(pebbles: Any, quad_segs: int = 32) -> Any:
    """The union of the pebble discs (rows ``x, y, r``) as a shapely geometry, each disc a ``4 * quad_segs``-gon."""
    import shapely

    peb = np.asarray(pebbles, dtype=np.float64).reshape(-1, 3)
    return shapely.union_all(shapely.buffer(shapely.points(peb[:, :2]), peb[:, 2], quad_segs=quad_segs))


def _region_moments(geom: Any) -> tuple[float, np.ndarray, float]:
    """Area, centroid and polar moment about the centroid of a shapely (multi)polygon, holes subtracted.

    Every ring's exact polygon moments (:func:`_mass_properties`), combined by the parallel-axis theorem.
    """
    import shapely

    rings = []
    for part in shapely.get_parts(geom):
        for k, ring in enumerate([part.exterior, *part.interiors]):
            pts = np.asarray(ring.coords)[:-1]
            if signed_area(pts) < 0:
                pts = pts[::-1]
            rings.append((-1.0 if k else 1.0, _mass_properties(pts)))
    area = sum(sign * m.area for sign, m in rings)
    c = sum(sign * m.area * m.centroid for sign, m in rings) / area
    j = sum(sign * (m.polar_inertia + m.area * float(((m.centroid - c) ** 2).sum())) for sign, m in rings)
    return float(area), np.asarray(c, dtype=np.float64), float(j)


def pebble_mass_properties(
    pebbles: Any, areal_density: float, quad_segs: int = 32
) -> tuple[float, float, float, float]:
    """Mass, centroid (x, y) and polar inertia about the centroid of a union of discs (overlaps counted once).

    The exact polygon moments of :func:`pebble_union` (each disc a regular ``4 * quad_segs``-gon inscribed in
    it, so a lone disc's area is ``sin(t) / t`` times the disc's, ``t = pi / (2 quad_segs)``: 4e-4 short at the
    default). ``areal_density`` = density x thickness (mass per unit area).

    Returns
    -------
    (float, float, float, float)
        ``mass, cx, cy, polar_inertia`` (mass per unit area times L^2, L, L, mass times L^2).

    Raises
    ------
    ValueError
        If the pebbles are not a non-empty (P, 3) array of finite ``x, y, r`` with ``r > 0``.
    """
    area, c, j = _region_moments(pebble_union(as_pebbles(pebbles), quad_segs))
    return areal_density * area, float(c[0]), float(c[1]), areal_density * j


# --------------------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------------------
def densify(c: np.ndarray, spacing: float) -> np.ndarray:
    """Insert points along each edge of a closed polygon so no gap exceeds ``spacing``; every vertex is kept."""
    nxt = roll_next(c)
    seg = np.linalg.norm(nxt - c, axis=1)
    n = np.maximum(1, np.ceil(seg / spacing).astype(np.int64))
    idx = np.repeat(np.arange(len(c)), n)
    t = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    t = t / np.repeat(n, n)
    return c[idx] + (nxt[idx] - c[idx]) * t[:, None]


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
        if spacing is None or not spacing > 0:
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
