"""Clump fidelity: how well a set of pebbles reproduces a particle outline.

:func:`clump_fidelity` reports the pebble count, the share of the outline's area the pebble union covers, the
share of the union lying outside the outline, the Hausdorff distance between the outline and the union's
boundary, and the area and polar inertia of the union against the outline's. The union is
:func:`pavedem.shape.geometry.pebble_union`, its moments those :func:`pavedem.shape.geometry.pebble_mass_properties`
gives (the mass properties of a clump built from its pebbles alone); the outline's are its exact polygon moments
(:func:`pavedem.shape.geometry.polygon_mass_properties`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pavedem.shape.geometry import (
    _region_moments,
    as_pebbles,
    densify,
    pebble_union,
    polygon_mass_properties,
    validate_outline,
)

__all__ = ["clump_fidelity"]


def _hausdorff(pts: np.ndarray, union: Any, spacing: float) -> float:
    """Hausdorff distance between an outline and the boundary of a geometry, both sampled at ``spacing``.

    Exact up to ``spacing / 2``; a k-d tree keeps it O(n log n) (shapely's densified version is O(n^2)).
    """
    import shapely
    from scipy.spatial import cKDTree

    a = densify(pts, spacing)
    b = shapely.get_coordinates(shapely.segmentize(union.boundary, spacing))
    return float(max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max()))


def clump_fidelity(outline: Any, pebbles: Any, origin: Any = (0.0, 0.0)) -> dict[str, float]:
    """How well a set of pebbles reproduces an outline.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
        Target polygon (L).
    pebbles : array_like, shape (P, 3)
        Pebbles ``x, y, r`` (L) in the same frame.
    origin : array_like, shape (2,)
        Point about which both polar moments are taken (the template's centroid; 0 in its frame).

    Returns
    -------
    dict
        ``n_pebbles``; ``coverage`` (share of the outline's area inside the pebble union);
        ``outside_area`` (L^2) and ``outside_fraction`` (share of the union's area outside the
        outline); ``hausdorff`` (L, between the outline and the union's boundary) and
        ``hausdorff_rel`` (divided by the equivalent diameter); ``area_ratio`` and ``inertia_ratio``
        (union over outline, the union's as :func:`~pavedem.shape.geometry.pebble_mass_properties`; inertia
        is polar, about ``origin``).
    """
    import shapely

    pts = validate_outline(outline)
    peb = as_pebbles(pebbles)
    o = np.asarray(origin, dtype=np.float64)
    props = polygon_mass_properties(pts)
    area = props.area
    j_poly = props.polar_inertia + area * float(((props.centroid - o) ** 2).sum())
    poly = shapely.Polygon(pts)
    union = pebble_union(peb)
    u_area, u_c, u_jc = _region_moments(union)
    u_j = u_jc + u_area * float(((u_c - o) ** 2).sum())
    inside = float(shapely.intersection(union, poly).area)
    outside = max(float(union.area) - inside, 0.0)
    d_eq = np.sqrt(4.0 * area / np.pi)
    haus = _hausdorff(pts, union, 4e-3 * d_eq)
    return {
        "n_pebbles": int(len(peb)),
        "coverage": inside / area,
        "outside_area": outside,
        "outside_fraction": outside / float(union.area),
        "hausdorff": haus,
        "hausdorff_rel": haus / d_eq,
        "area_ratio": u_area / area,
        "inertia_ratio": u_j / j_poly,
    }
