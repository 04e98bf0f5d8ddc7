"""DEM clump templates from particle outlines: bubble pack, EDT packing, mass properties, fidelity.

A *clump template* is a rigid set of overlapping discs ("pebbles", rows ``x, y, r``) that approximates a
particle outline, stored in the outline's **centroid frame along its principal axes**. The pebbles only
define the contact surface; mass, centroid and polar inertia always come from the outline polygon
(the shoelace moments of a polygon, the 2D equivalent of PFC's ``surfcalculate``), never from the
overlapping pebbles.

Units: whatever length unit the outline is in (the imaging stage writes millimetres), so areas are in
that unit squared and polar inertia *per unit density and unit thickness* in that unit to the fourth
power. :func:`scale_template` rescales; :mod:`pavedem.database` converts to SI (metres) where scenarios
draw templates.

Two packing methods:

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
    PFC's documented end points and gives more pebbles for larger values. The defaults
    (:data:`BUBBLE_PACK_DEFAULTS`: ``ratio`` 0.2, ``distance`` 150, ``radfactor`` 1.05) cover >= 95 %
    of rectangles and of generated crushed-aggregate outlines with a median of 12-14 pebbles.
``edt_pack``
    The Euclidean-distance-transform method of the CLUMP library (Angelidakis, Nadimi, Otsubo and Utili
    2021, SoftwareX 15:100735; GPL code, cited, not copied), in 2D: rasterise the outline, place a
    pebble at the distance-transform maximum, remove a concentric disc of ``(1 - overlap)`` times its
    radius from the image, recompute, repeat.

Each template carries a fidelity report (:func:`clump_fidelity`): pebble count, share of the outline's
area covered, share of the pebble area lying outside, Hausdorff distance between outline and pebble
envelope, and the inertia of the pebble union against the outline's.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

__all__ = [
    "BUBBLE_PACK_DEFAULTS",
    "EDT_PACK_DEFAULTS",
    "ClumpTemplate",
    "MassProperties",
    "bubble_pack",
    "clump_fidelity",
    "edt_pack",
    "feret_diameters",
    "make_template",
    "pebble_union",
    "polygon_mass_properties",
    "principal_frame",
    "scale_template",
    "template_size",
    "validate_outline",
]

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

SIZE_DEFINITIONS = ("circumscribed", "equivalent", "feret_min", "feret_max")


# --------------------------------------------------------------------------------------------------
# outline validation and mass properties
# --------------------------------------------------------------------------------------------------
def validate_outline(outline: Any, name: str = "outline") -> np.ndarray:
    """Check a particle outline and return it as a clean counter-clockwise float64 array.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
        Closed polygon vertices (any length unit). A repeated closing point is dropped; a clockwise
        outline is reversed.
    name : str
        Name used in error messages.

    Returns
    -------
    ndarray, shape (K, 2)
        Counter-clockwise vertices, first point not repeated.

    Raises
    ------
    ValueError
        If the array is not (K, 2) with K >= 3, holds NaN/inf, has zero area or crosses itself.
    """
    try:
        pts = np.asarray(outline, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric (K, 2) array of x, y vertices: {exc}") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{name} must have shape (K, 2) (x, y vertices); got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name} contains NaN or infinite coordinates; clean the contour first")
    if len(pts) > 3 and np.array_equal(pts[0], pts[-1]):
        pts = pts[:-1]
    if len(pts) < 3:
        raise ValueError(f"{name} needs at least 3 distinct vertices; got {len(pts)}")
    area = _signed_area(pts)
    scale = float(np.ptp(pts, axis=0).max())
    if not abs(area) > 1e-12 * max(scale, 1e-300) ** 2:
        raise ValueError(f"{name} encloses zero area (all vertices collinear or coincident)")
    if area < 0:
        pts = pts[::-1].copy()
    import shapely

    if not shapely.is_simple(shapely.linearrings(pts)):
        raise ValueError(
            f"{name} crosses itself; a particle outline must be a simple closed polygon "
            "(check the contour extraction, or take the exterior of its buffer(0))"
        )
    return np.ascontiguousarray(pts)


def _signed_area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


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
    moments are taken about the centroid by the parallel-axis theorem (physics.md section 2.2).
    Coordinates are shifted to the first vertex before summing, for accuracy far from the origin.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
        Polygon vertices (validated by :func:`validate_outline`).

    Returns
    -------
    MassProperties
        Per unit density and unit thickness, in the outline's units.
    """
    pts = validate_outline(outline)
    origin = pts[0].copy()
    p = pts - origin
    x0, y0 = p[:, 0], p[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    c = x0 * y1 - x1 * y0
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
    props = polygon_mass_properties(pts)
    ca, sa = np.cos(props.principal_angle), np.sin(props.principal_angle)
    d = pts - props.centroid
    local = np.column_stack([ca * d[:, 0] + sa * d[:, 1], -sa * d[:, 0] + ca * d[:, 1]])
    # the axes fix the frame only up to a half turn: choose the one with int x^3 dA >= 0 (the longer
    # "tail" towards +x), so a rotated copy of an outline gives the same template
    x0, y0 = local[:, 0], local[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    if float(((x0 * y1 - x1 * y0) * (x0 + x1) * (x0 * x0 + x1 * x1)).sum()) < 0.0:
        local = -local
        angle = props.principal_angle + np.pi
        props = replace(props, principal_angle=float(angle - 2 * np.pi if angle > np.pi else angle))
    return local, props


def feret_diameters(outline: Any) -> tuple[float, float]:
    """Minimum and maximum Feret (caliper) diameters of an outline, from its convex hull.

    Returns
    -------
    (float, float)
        ``(feret_min, feret_max)`` in the outline's units.
    """
    from scipy.spatial import ConvexHull
    from scipy.spatial.distance import pdist

    pts = validate_outline(outline)
    hull = pts[ConvexHull(pts).vertices]
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.column_stack([-edges[:, 1], edges[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    proj = hull @ normals.T  # (H, E)
    feret_min = float(np.min(proj.max(axis=0) - proj.min(axis=0)))
    feret_max = float(pdist(hull).max())
    return feret_min, feret_max


def template_size(outline: Any, definition: str = "circumscribed") -> float:
    """The size of an outline under a named definition, used to scale templates to a gradation.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
    definition : {"circumscribed", "equivalent", "feret_min", "feret_max"}
        ``circumscribed``: diameter of the smallest enclosing circle (the paper's "diameter of the
        external sphere", section 3.3, the default); ``equivalent``: diameter of the circle of equal
        area; ``feret_min`` / ``feret_max``: minimum / maximum caliper width (``feret_min`` is the 2D
        analogue of the sieve size: the narrowest slot the outline passes).

    Returns
    -------
    float
        Size in the outline's units.
    """
    import shapely

    if definition not in SIZE_DEFINITIONS:
        raise ValueError(f"size definition must be one of {SIZE_DEFINITIONS}; got {definition!r}")
    pts = validate_outline(outline)
    if definition == "circumscribed":
        return 2.0 * float(shapely.minimum_bounding_radius(shapely.Polygon(pts)))
    if definition == "equivalent":
        return float(np.sqrt(4.0 * _signed_area(pts) / np.pi))
    fmin, fmax = feret_diameters(pts)
    return fmin if definition == "feret_min" else fmax


# --------------------------------------------------------------------------------------------------
# packing
# --------------------------------------------------------------------------------------------------
def _densify(pts: np.ndarray, spacing: float) -> np.ndarray:
    """Insert points along each edge so no gap exceeds ``spacing``; every vertex is kept."""
    nxt = np.roll(pts, -1, axis=0)
    seg = np.linalg.norm(nxt - pts, axis=1)
    n = np.maximum(1, np.ceil(seg / spacing).astype(np.int64))
    idx = np.repeat(np.arange(len(pts)), n)
    t = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    t = t / np.repeat(n, n)
    return pts[idx] + (nxt[idx] - pts[idx]) * t[:, None]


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

    d_eq = np.sqrt(4.0 * _signed_area(pts) / np.pi)
    poly = shapely.Polygon(pts)
    shapely.prepare(poly)
    # Boundary samples: the outline simplified (Douglas-Peucker, corners kept) within `tol`, then
    # densified so that no gap exceeds the spacing. Dense image contours shrink ~3x, thin ones keep
    # every vertex.
    tol = 0.05 * boundary_spacing * d_eq
    simple = np.asarray(shapely.simplify(poly, tol, preserve_topology=True).exterior.coords)[:-1]
    samples = _densify(simple, boundary_spacing * d_eq)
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
        if grid is not None and grid.add(verts[i, 0], verts[i, 1], radius[i]) >= target_coverage:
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


# --------------------------------------------------------------------------------------------------
# fidelity and templates
# --------------------------------------------------------------------------------------------------
def _ring_moments(ring: np.ndarray) -> tuple[float, float]:
    """Signed area and polar moment about the origin of a closed ring (last point may repeat)."""
    x0, y0 = ring[:, 0], ring[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    c = x0 * y1 - x1 * y0
    j = (c * (x0 * x0 + x0 * x1 + x1 * x1 + y0 * y0 + y0 * y1 + y1 * y1)).sum() / 12.0
    return 0.5 * float(c.sum()), float(j)


def _geometry_moments(geom: Any) -> tuple[float, float]:
    """Area and polar moment about the origin of a shapely (multi)polygon, holes subtracted."""
    import shapely

    area = inertia = 0.0
    for part in shapely.get_parts(geom):
        rings = [np.asarray(part.exterior.coords)] + [np.asarray(r.coords) for r in part.interiors]
        for k, ring in enumerate(rings):
            a, j = _ring_moments(ring)
            sign = 1.0 if k == 0 else -1.0
            area += sign * abs(a)
            inertia += sign * abs(j)
    return area, inertia


def _hausdorff(pts: np.ndarray, union: Any, spacing: float) -> float:
    """Hausdorff distance between an outline and the boundary of a geometry, both sampled at ``spacing``.

    Exact up to ``spacing / 2``; a k-d tree keeps it O(n log n) (shapely's densified version is O(n^2)).
    """
    import shapely
    from scipy.spatial import cKDTree

    a = _densify(pts, spacing)
    b = shapely.get_coordinates(shapely.segmentize(union.boundary, spacing))
    return float(max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max()))


def pebble_union(pebbles: np.ndarray, quad_segs: int = 32) -> Any:
    """The union of the pebble discs as a shapely geometry (each disc a ``4 * quad_segs``-gon)."""
    import shapely

    peb = np.asarray(pebbles, dtype=np.float64)
    return shapely.union_all(shapely.buffer(shapely.points(peb[:, :2]), peb[:, 2], quad_segs=quad_segs))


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
        (union over outline; inertia is polar, about ``origin``).
    """
    import shapely

    pts = validate_outline(outline)
    peb = np.asarray(pebbles, dtype=np.float64)
    if peb.ndim != 2 or peb.shape[1] != 3 or len(peb) == 0 or not np.all(np.isfinite(peb)) or np.any(peb[:, 2] <= 0):
        raise ValueError("pebbles must be a non-empty (P, 3) array of x, y, r with finite values and r > 0")
    o = np.asarray(origin, dtype=np.float64)
    poly = shapely.Polygon(pts)
    union = pebble_union(peb)
    area = float(poly.area)
    inside = float(shapely.intersection(union, poly).area)
    outside = max(float(union.area) - inside, 0.0)
    d_eq = np.sqrt(4.0 * area / np.pi)
    haus = _hausdorff(pts, union, 4e-3 * d_eq)
    _, j_poly = _ring_moments(pts - o)
    u_area, u_j = _geometry_moments(shapely.affinity.translate(union, -o[0], -o[1]))
    return {
        "n_pebbles": int(len(peb)),
        "coverage": inside / area,
        "outside_area": outside,
        "outside_fraction": outside / float(union.area),
        "hausdorff": haus,
        "hausdorff_rel": haus / d_eq,
        "area_ratio": u_area / area,
        "inertia_ratio": u_j / abs(j_poly),
    }


@dataclass
class ClumpTemplate:
    """A clump template in its outline's centroid frame, principal axes along x and y.

    Attributes
    ----------
    method : str
        ``"bubblepack"`` or ``"edt"``.
    params : dict
        Every packing parameter used (defaults filled in).
    pebbles : ndarray, shape (P, 3)
        ``x, y, r`` (L), local frame.
    outline : ndarray, shape (K, 2)
        The outline in the local frame (L).
    area : float
        Outline area (L^2) = mass per unit density and thickness.
    polar_inertia : float
        Outline polar moment about the centroid per unit density and thickness (L^4).
    centroid : ndarray, shape (2,)
        The centroid in the original (image) frame (L).
    angle : float
        Rotation (rad) from the local to the original frame: ``p = centroid + R(angle) @ local``.
    sizes : dict
        ``circumscribed``, ``equivalent``, ``feret_min``, ``feret_max`` diameters (L).
    fidelity : dict
        :func:`clump_fidelity` of the pebbles against the outline.
    """

    method: str
    params: dict[str, Any]
    pebbles: np.ndarray
    outline: np.ndarray
    area: float
    polar_inertia: float
    centroid: np.ndarray
    angle: float
    sizes: dict[str, float] = field(default_factory=dict)
    fidelity: dict[str, float] = field(default_factory=dict)


METHODS = {"bubblepack": (bubble_pack, BUBBLE_PACK_DEFAULTS), "edt": (edt_pack, EDT_PACK_DEFAULTS)}


def make_template(outline: Any, method: Literal["bubblepack", "edt"] = "bubblepack", **params: Any) -> ClumpTemplate:
    """Build a clump template: principal frame, packing, mass properties, sizes and fidelity.

    Parameters
    ----------
    outline : array_like, shape (K, 2)
        Particle outline in any frame (L).
    method : {"bubblepack", "edt"}
        Packing method (:func:`bubble_pack` or :func:`edt_pack`).
    **params
        Keyword arguments of the packing function; unknown names are an error.

    Returns
    -------
    ClumpTemplate
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}; got {method!r}")
    func, defaults = METHODS[method]
    unknown = set(params) - set(defaults)
    if unknown:
        raise ValueError(f"unknown {method} parameter(s) {sorted(unknown)}; valid: {sorted(defaults)}")
    full = {**defaults, **params}
    local, props = principal_frame(outline)
    pebbles = func(local, **full)
    fmin, fmax = feret_diameters(local)
    import shapely

    sizes = {
        "circumscribed": 2.0 * float(shapely.minimum_bounding_radius(shapely.Polygon(local))),
        "equivalent": float(np.sqrt(4.0 * props.area / np.pi)),
        "feret_min": fmin,
        "feret_max": fmax,
    }
    return ClumpTemplate(
        method=method,
        params=full,
        pebbles=pebbles,
        outline=local,
        area=props.area,
        polar_inertia=props.polar_inertia,
        centroid=props.centroid,
        angle=props.principal_angle,
        sizes=sizes,
        fidelity=clump_fidelity(local, pebbles),
    )


def scale_template(
    pebbles: Any, area: float, polar_inertia: float, current_size: float, target_size: float
) -> tuple[np.ndarray, float, float]:
    """Scale a template (in its centroid frame) so its size equals ``target_size``.

    Lengths scale by ``s = target_size / current_size``, area by ``s^2`` and polar inertia per unit
    density and thickness by ``s^4``. Both sizes must use the same definition (see :func:`template_size`).

    Returns
    -------
    (ndarray (P, 3), float, float)
        Scaled pebbles, area and polar inertia.
    """
    if not (current_size > 0 and target_size > 0 and np.isfinite(current_size) and np.isfinite(target_size)):
        raise ValueError(f"sizes must be finite and > 0; got current={current_size!r}, target={target_size!r}")
    s = float(target_size) / float(current_size)
    return np.asarray(pebbles, dtype=np.float64) * s, float(area) * s * s, float(polar_inertia) * s**4
