"""Clump packing: the overlapping discs ("pebbles", rows ``x, y, r``) that approximate a particle outline.

Two methods, both returning pebbles in the outline's frame and units:

``bubble_pack`` (default)
    In the manner of PFC's ``clump template create ... bubblepack`` (Taghavi 2011, parameters ``ratio``,
    ``distance``, ``radfactor``). The medial axis is approximated by the Voronoi vertices (Delaunay
    circumcentres) of densely sampled boundary points lying inside the outline; each vertex is a
    prospective pebble of radius ``R`` = its distance to the nearest boundary sample, kept when its
    exact distance to the outline exceeds ``R / radfactor`` (so at most a ``radfactor - 1``
    protrusion; at the default sampling ``R`` exceeds that distance by far less, so in practice the
    pebbles are tangent to the outline and ``radfactor`` matters only for coarse sampling). Starting with the largest,
    pebbles with ``R >= ratio * R_max`` are accepted greedily, largest first, when their overlap angle
    ``phi`` with every accepted pebble is ``<= distance`` (degrees), with ``phi`` defined by
    ``d**2 = r1**2 + r2**2 + 2 r1 r2 cos(phi)`` (``phi = 0``: touching; ``phi = 180``: internally
    tangent). Taghavi's exact definition of ``distance`` is not published; this reading matches both of
    PFC's documented end points and gives more pebbles for larger values. The defaults are
    :data:`BUBBLE_PACK_DEFAULTS` (``ratio`` 0.2, ``distance`` 150, ``radfactor`` 1.05); the coverage they reach
    is in ``docs/validation.md``.
``edt_pack``
    The Euclidean-distance-transform method of the CLUMP library (Angelidakis, Nadimi, Otsubo and Utili
    2021, SoftwareX 15:100735; GPL code, cited, not copied), in 2D: rasterise the outline, place a
    pebble at the distance-transform maximum, remove a concentric disc of ``(1 - overlap)`` times its
    radius from the image, recompute, repeat.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pavedem.shape.geometry import densify, signed_area, validate_outline

__all__ = ["BUBBLE_PACK_DEFAULTS", "EDT_PACK_DEFAULTS", "bubble_pack", "edt_pack"]

#: Default bubble-pack parameters (``boundary_spacing`` is a fraction of the equivalent diameter).
BUBBLE_PACK_DEFAULTS: dict[str, Any] = {
    "ratio": 0.2,
    "distance": 150.0,
    "radfactor": 1.05,
    "max_pebbles": None,
    "target_coverage": None,
    "boundary_spacing": 0.01,
}
#: Default EDT-packing parameters (``div`` pixels along the shorter side of the bounding box).
EDT_PACK_DEFAULTS: dict[str, Any] = {
    "div": 60,
    "overlap": 0.5,
    "max_pebbles": 40,
    "r_min_ratio": 0.1,
    "target_coverage": None,
}


def _circumcircles(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Circumcentres and circumradii of the Delaunay triangles of 2D points (degenerate ones dropped)."""
    from scipy.spatial import Delaunay

    tri = samples[Delaunay(samples).simplices]
    a = tri[:, 0]
    b, c = tri[:, 1] - a, tri[:, 2] - a
    det = 2.0 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    ok = np.abs(det) > 1e-12 * (np.abs(b).max() + np.abs(c).max()) ** 2
    b, c, det, a = b[ok], c[ok], det[ok], a[ok]
    b2, c2 = (b * b).sum(axis=1), (c * c).sum(axis=1)
    u = np.column_stack([c[:, 1] * b2 - b[:, 1] * c2, b[:, 0] * c2 - c[:, 0] * b2]) / det[:, None]
    return a + u, np.hypot(u[:, 0], u[:, 1])


def _check_fraction(value: float | None, name: str, lo_open: bool = True) -> None:
    if value is None:
        return
    if not np.isfinite(value) or not (0.0 < value <= 1.0 if lo_open else 0.0 <= value < 1.0):
        rng = "0 < {0} <= 1" if lo_open else "0 <= {0} < 1"
        raise ValueError(f"{name} must satisfy {rng.format(name)}; got {value!r}")


def _check_budget(max_pebbles: int | None) -> None:
    if max_pebbles is not None and (int(max_pebbles) != max_pebbles or max_pebbles < 1):
        raise ValueError(f"max_pebbles must be a positive integer or None; got {max_pebbles!r}")


class _CoverageGrid:
    """Interior sample points of a polygon, for a cheap running estimate of pebble coverage."""

    def __init__(self, poly: Any, pts: np.ndarray, n: int = 2500) -> None:
        import shapely

        lo, hi = pts.min(axis=0), pts.max(axis=0)
        h = float(np.sqrt(np.prod(hi - lo) / n))
        xs = np.arange(lo[0] + h / 2, hi[0], h)
        ys = np.arange(lo[1] + h / 2, hi[1], h)
        gx, gy = np.meshgrid(xs, ys)
        inside = shapely.contains_xy(poly, gx.ravel(), gy.ravel())
        self.xy = np.column_stack([gx.ravel()[inside], gy.ravel()[inside]])
        self.covered = np.zeros(len(self.xy), dtype=bool)

    def add(self, x: float, y: float, r: float) -> float:
        d2 = (self.xy[:, 0] - x) ** 2 + (self.xy[:, 1] - y) ** 2
        self.covered |= d2 <= r * r
        return float(self.covered.mean()) if len(self.xy) else 1.0


def bubble_pack(
    outline: Any,
    *,
    ratio: float = BUBBLE_PACK_DEFAULTS["ratio"],
    distance: float = BUBBLE_PACK_DEFAULTS["distance"],
    radfactor: float = BUBBLE_PACK_DEFAULTS["radfactor"],
    max_pebbles: int | None = BUBBLE_PACK_DEFAULTS["max_pebbles"],
    target_coverage: float | None = BUBBLE_PACK_DEFAULTS["target_coverage"],
    boundary_spacing: float = BUBBLE_PACK_DEFAULTS["boundary_spacing"],
) -> np.ndarray:
    """Pebbles along the medial axis of an outline, in the manner of PFC's bubble pack.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
        Closed polygon (any length unit L), in any frame; pebbles come back in the same frame.
    ratio : float
        ``0 < ratio < 1``: a pebble is accepted only if its radius is at least ``ratio`` times the
        largest inscribed radius. Smaller values fill corners better and give more pebbles.
    distance : float
        Angular smoothness in degrees, ``0 < distance < 180``: the largest allowed overlap angle
        ``phi`` (``d^2 = r1^2 + r2^2 + 2 r1 r2 cos phi``) between a new pebble and any accepted one.
        Larger values allow more overlap: more pebbles and a smoother surface.
    radfactor : float
        ``> 1``: a prospective pebble of radius ``R`` is kept only if its centre lies farther than
        ``R / radfactor`` from the outline (at most ``radfactor - 1`` relative protrusion).
    max_pebbles : int, optional
        Pebble budget: stop after this many pebbles.
    target_coverage : float, optional
        Target fidelity, ``0 < target <= 1``: stop once this share of the outline's area is covered
        (estimated on a 2,500-point interior grid).
    boundary_spacing : float
        Largest gap between boundary samples as a fraction of the outline's equivalent diameter (the
        refinement of PFC's ``refinenum``). The samples are the outline simplified within
        ``0.05 * boundary_spacing`` (Douglas-Peucker, corners kept), then densified.

    Returns
    -------
    ndarray, shape (P, 3)
        Pebbles ``x, y, r`` (L), largest first. ``P >= 1``.
    """
    import shapely

    pts = validate_outline(outline)
    if not 0.0 < ratio < 1.0:
        raise ValueError(f"ratio must satisfy 0 < ratio < 1; got {ratio!r}")
    if not 0.0 < distance < 180.0:
        raise ValueError(f"distance must be an angle in degrees with 0 < distance < 180; got {distance!r}")
    if not radfactor > 1.0:
        raise ValueError(f"radfactor must be > 1 (1.05 allows a 5 % protrusion); got {radfactor!r}")
    if not 0.0 < boundary_spacing <= 0.1:
        raise ValueError(f"boundary_spacing must be in (0, 0.1] of the equivalent diameter; got {boundary_spacing!r}")
    _check_budget(max_pebbles)
    _check_fraction(target_coverage, "target_coverage")

    d_eq = np.sqrt(4.0 * signed_area(pts) / np.pi)
    poly = shapely.Polygon(pts)
    shapely.prepare(poly)
    # Boundary samples: the outline simplified (Douglas-Peucker, corners kept) within `tol`, then
    # densified so that no gap exceeds the spacing. Dense image contours shrink ~3x, thin ones keep
    # every vertex.
    tol = 0.05 * boundary_spacing * d_eq
    simple = np.asarray(shapely.simplify(poly, tol, preserve_topology=True).exterior.coords)[:-1]
    samples = densify(simple, boundary_spacing * d_eq)
    # Prospective pebbles: Voronoi vertices of the samples (= circumcentres of their Delaunay
    # triangles) inside the outline, the discrete medial axis; radius = circumradius = distance to
    # the nearest sample (empty-circle property).
    verts, radius = _circumcircles(samples)
    inside = shapely.contains_xy(poly, verts[:, 0], verts[:, 1])
    verts, radius = verts[inside], radius[inside]
    if len(verts) == 0:  # degenerate sliver: fall back to the pole of inaccessibility
        pole = shapely.polylabel(poly, tolerance=1e-3 * d_eq)
        verts = np.array([[pole.x, pole.y]])
        radius = np.array([float(shapely.distance(poly.exterior, pole))])
    # Keep a prospective pebble when its exact distance to the outline d_s exceeds radius / radfactor.
    # The nearest sample lies within sqrt(d_s'^2 + (h/2)^2) of the centre, d_s' being the distance to
    # the sampled polyline (h: its longest gap) and |d_s - d_s'| <= tol; so a candidate passes for sure
    # when sqrt(radius^2 - h^2/4) - tol > radius / radfactor, and d_s is measured only for the others.
    h = float(np.linalg.norm(np.roll(samples, -1, axis=0) - samples, axis=1).max())
    keep = np.sqrt(np.maximum(radius**2 - 0.25 * h * h, 0.0)) - tol > radius / radfactor
    unsure = np.flatnonzero(~keep)
    if len(unsure):
        d_unsure = shapely.distance(poly.exterior, shapely.points(verts[unsure]))
        keep[unsure] = d_unsure > radius[unsure] / radfactor
    if not np.any(keep):  # no prospective pebble passes: one tangent pebble at the deepest point
        d_surface = shapely.distance(poly.exterior, shapely.points(verts))
        keep = d_surface == d_surface.max()
        radius = np.where(keep, d_surface, radius)
    verts, radius = verts[keep], radius[keep]
    order = np.argsort(-radius, kind="stable")
    verts, radius = verts[order], radius[order]
    live = radius >= ratio * radius[0]
    verts, radius = verts[live], radius[live]

    # greedy acceptance, largest first: accepting pebble i removes every candidate whose overlap
    # angle with i exceeds `distance` -- identical to a sequential scan, one vectorised pass per pebble
    cos_d = np.cos(np.radians(distance))
    alive = np.ones(len(radius), dtype=bool)
    grid = _CoverageGrid(poly, pts) if target_coverage is not None else None
    accepted: list[int] = []
    i = 0
    while True:
        accepted.append(i)
        alive[i] = False
        if grid is not None and target_coverage is not None:  # the grid exists exactly when a target is set
            if grid.add(verts[i, 0], verts[i, 1], radius[i]) >= target_coverage:
                break
        if max_pebbles is not None and len(accepted) >= max_pebbles:
            break
        cand = np.flatnonzero(alive)
        if len(cand) == 0:
            break
        d2 = ((verts[cand] - verts[i]) ** 2).sum(axis=1)
        r = radius[cand]
        too_close = d2 < radius[i] ** 2 + r * r + 2.0 * radius[i] * r * cos_d
        alive[cand[too_close]] = False
        nxt = np.flatnonzero(alive)
        if len(nxt) == 0:
            break
        i = int(nxt[0])
    return np.column_stack([verts[accepted], radius[accepted]])


def edt_pack(
    outline: Any,
    *,
    div: int = EDT_PACK_DEFAULTS["div"],
    overlap: float = EDT_PACK_DEFAULTS["overlap"],
    max_pebbles: int | None = EDT_PACK_DEFAULTS["max_pebbles"],
    r_min_ratio: float = EDT_PACK_DEFAULTS["r_min_ratio"],
    target_coverage: float | None = EDT_PACK_DEFAULTS["target_coverage"],
) -> np.ndarray:
    """Pebbles by the Euclidean-distance-transform method of the CLUMP library, in 2D.

    The outline is rasterised with ``div`` pixels along the shorter side of its bounding box. Repeat:
    the distance-transform maximum gives the largest inscribed disc (radius = distance to the nearest
    outside pixel centre minus half a pixel); a concentric disc of ``(1 - overlap)`` times its radius is
    removed from the image and the transform recomputed. Stops at ``max_pebbles`` pebbles, when the
    radius falls below ``r_min_ratio`` times the first, when every interior pixel is covered, or when
    ``target_coverage`` of the interior pixels is covered. Like the original, the method places a
    large central pebble and rings of smaller ones, with many more pebbles than the bubble pack for
    the same coverage.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
        Closed polygon (L).
    div : int
        Raster resolution, ``>= 10``.
    overlap : float
        ``0 <= overlap < 1``: 0 gives touching pebbles, larger values more overlap.
    max_pebbles : int, optional
        Pebble budget.
    r_min_ratio : float
        ``0 < r_min_ratio <= 1``: smallest pebble radius relative to the first.
    target_coverage : float, optional
        ``0 < target <= 1``: stop once this share of the interior pixels is covered.

    Returns
    -------
    ndarray, shape (P, 3)
        Pebbles ``x, y, r`` (L) in the outline's frame.
    """
    import shapely
    from scipy.ndimage import distance_transform_edt

    pts = validate_outline(outline)
    if int(div) != div or div < 10:
        raise ValueError(f"div must be an integer >= 10 (pixels along the shorter side); got {div!r}")
    _check_fraction(overlap, "overlap", lo_open=False)
    _check_fraction(r_min_ratio, "r_min_ratio")
    _check_budget(max_pebbles)
    _check_fraction(target_coverage, "target_coverage")

    lo, hi = pts.min(axis=0), pts.max(axis=0)
    h = float((hi - lo).min()) / div
    xs = np.arange(lo[0] - h, hi[0] + 1.5 * h, h)
    ys = np.arange(lo[1] - h, hi[1] + 1.5 * h, h)
    gx, gy = np.meshgrid(xs, ys)
    image = shapely.contains_xy(shapely.Polygon(pts), gx, gy)
    interior = image.copy()
    n_interior = max(int(interior.sum()), 1)
    covered = np.zeros_like(image)
    pebbles: list[tuple[float, float, float]] = []
    while image.any():
        dist = distance_transform_edt(image) * h
        k = int(np.argmax(dist))
        r = float(dist.flat[k]) - 0.5 * h
        if r <= 0 or (pebbles and r < r_min_ratio * pebbles[0][2]):
            break
        cx, cy = float(gx.flat[k]), float(gy.flat[k])
        pebbles.append((cx, cy, r))
        d2 = (gx - cx) ** 2 + (gy - cy) ** 2
        image &= d2 > (r * (1.0 - overlap)) ** 2
        covered |= d2 <= r * r
        frac = float((covered & interior).sum()) / n_interior
        if frac >= (target_coverage if target_coverage is not None else 1.0):
            break
        if max_pebbles is not None and len(pebbles) >= max_pebbles:
            break
    if not pebbles:  # thinner than a pixel everywhere: one disc at the pole of inaccessibility
        poly = shapely.Polygon(pts)
        pole = shapely.polylabel(poly, tolerance=1e-3 * h)
        pebbles.append((pole.x, pole.y, float(shapely.distance(poly.exterior, pole))))
    return np.array(pebbles, dtype=np.float64)
