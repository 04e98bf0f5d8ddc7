"""2D shape indices of a particle outline: AIMS-style angularity and form, sphericity, roundness, Fourier.

Every function takes a closed contour (K, 2) -- x, y in millimetres, any orientation -- and returns plain
floats. The formulas, their sources and the conventions chosen here are listed in each docstring and in
``docs/imaging.md``. :func:`compute_indices` evaluates them all on one shared resampling of the outline.

Default boundary sampling
-------------------------
Indices are computed on the outline resampled to ``n_points`` (default 180) points at equal arc length.
A fixed point count, rather than one point per pixel, makes the angular indices independent of the image
resolution (a 100 px and a 400 px drawing of the same shape give the same sampling). The gradient
direction for GA is the outward normal of the resampled outline after a light periodic Gaussian
smoothing (``ga_sigma`` points): the normal of an iso-intensity contour is the direction of the image
intensity gradient, so this is "theta of the smoothed image gradient" without re-reading the image.

The arithmetic runs in the compiled kernels of ``crates/imaging-kernels`` (``shape.rs``, ``polygon.rs``,
``outline.rs``, through ``pavedem._core``); this module validates inputs, documents the formulas and forms
the table's ratios.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely

from pavedem import _core
from pavedem.shape.geometry import as_contour, centroid, resample

__all__ = [
    "GA_THRESHOLDS_UNCONFIRMED",
    "FORM2D_THRESHOLDS_UNCONFIRMED",
    "ShapeConfig",
    "compute_indices",
    "gradient_angularity",
    "gradient_angularity_pixel",
    "ga_floor",
    "form2d",
    "radius_angularity",
    "polar_radii",
    "feret",
    "sieve_size",
    "wadell_roundness",
    "elliptic_fourier",
    "classify",
]

# AIMS class boundaries, domain.md section 1.6 -- ALL UNCONFIRMED (from memory of Al-Rousan 2004 / Masad
# 2005). GA bounds are on the AIMS 0-10 000 scale, which pavedem's GA (degrees, see gradient_angularity)
# is not on: pavedem only applies them through an explicit, user-given scale factor.
GA_THRESHOLDS_UNCONFIRMED = ((2100.0, 3975.0, 5400.0), ("low", "moderate", "high", "extreme"))
FORM2D_THRESHOLDS_UNCONFIRMED = (
    (6.5, 8.0, 10.75),
    ("circular", "semi-circular", "semi-elongated", "elongated"),
)


@dataclass(frozen=True)
class ShapeConfig:
    """Parameters of :func:`compute_indices` (defaults documented in ``docs/imaging.md``).

    Attributes
    ----------
    n_points : int
        Points of the equal-arc-length resampling every index is computed on.
    ga_sigma : float
        Gaussian smoothing of the resampled outline before the GA normals, in points.
    form_step_deg : float
        Angular step of the radius method (Form 2D, radius angularity), degrees.
    efd_order : int
        Number of elliptic Fourier harmonics reported (amplitudes ``efd_2`` .. ``efd_<order>``).
    roundness_sigma : float
        Smoothing of the outline for Wadell roundness, as a fraction of the inscribed radius.
    ga_class_factor : float or None
        Factor that maps pavedem GA (degrees) onto the AIMS 0-10 000 scale before the UNCONFIRMED class
        thresholds are applied. None (default): no GA class is assigned, because no calibration of this
        factor against an AIMS device exists here.
    ga_thresholds, form2d_thresholds : (bounds, labels)
        Class boundaries (UNCONFIRMED defaults from domain.md section 1.6).
    """

    n_points: int = 180
    ga_sigma: float = 2.0
    form_step_deg: float = 5.0
    efd_order: int = 10
    roundness_sigma: float = 0.1
    ga_class_factor: float | None = None
    ga_thresholds: tuple = field(default=GA_THRESHOLDS_UNCONFIRMED)
    form2d_thresholds: tuple = field(default=FORM2D_THRESHOLDS_UNCONFIRMED)

    def __post_init__(self) -> None:
        if int(self.n_points) != self.n_points or self.n_points < 24:
            raise ValueError(f"n_points must be an integer >= 24, got {self.n_points}")
        if not 0 <= self.ga_sigma <= self.n_points / 8:
            raise ValueError(f"ga_sigma must be in [0, n_points/8], got {self.ga_sigma}")
        if not 0 < self.form_step_deg <= 45 or (360 / self.form_step_deg) % 1:
            raise ValueError(f"form_step_deg must divide 360 and lie in (0, 45], got {self.form_step_deg}")
        if int(self.efd_order) != self.efd_order or self.efd_order < 2:
            raise ValueError(f"efd_order must be an integer >= 2, got {self.efd_order}")
        if not 0 < self.roundness_sigma < 1:
            raise ValueError(f"roundness_sigma must be in (0, 1), got {self.roundness_sigma}")
        if self.ga_class_factor is not None and not self.ga_class_factor > 0:
            raise ValueError(f"ga_class_factor must be > 0, got {self.ga_class_factor}")


# --------------------------------------------------------------------------------------------------
# Gradient angularity
# --------------------------------------------------------------------------------------------------


def ga_floor(n_points: int) -> float:
    """GA of any outline whose normal turns monotonically (every smooth convex shape): 3240 / n degrees.

    With theta turning monotonically the cyclic sum of ``|theta_i - theta_(i+3)|`` telescopes to exactly
    3 x 360 degrees, so ``GA = 3 * mean = 3 * 1080 / n``.
    """
    return 3.0 * 3.0 * 360.0 / n_points


def _ga_open(theta_deg: np.ndarray) -> float:
    """Eq. 1 literally on an open sequence of n directions: ``sum of the n - 3 terms / (n/3 - 1)``."""
    d = np.abs(theta_deg[3:] - theta_deg[:-3])
    return float(d.sum() / (len(theta_deg) / 3.0 - 1.0))


def gradient_angularity(contour, n_points: int = 180, sigma: float = 2.0) -> float:
    """Gradient angularity GA (degrees), the paper's eq. 1 on pavedem's default boundary sampling.

    ``GA = 1/(n/3 - 1) * sum_i |theta_i - theta_(i+3)|`` (Chandan et al. 2004; Masad's AIMS), with

    * the outline resampled to ``n = n_points`` points at equal arc length (resolution independent),
    * ``theta_i`` the direction of the outward normal (= intensity-gradient direction) at point i after a
      periodic Gaussian smoothing of ``sigma`` points, unwrapped, in degrees,
    * the sum taken cyclically over all n points (the outline is closed), normalised as 3 x mean, which
      is eq. 1's normalisation ``1/(n/3 - 1)`` of its ``n - 3`` terms; the cyclic form makes GA
      independent of where the outline starts.

    Property: for any outline whose normal turns monotonically (smooth convex forms: circle, ellipse,
    rounded square) GA equals the floor ``3240/n`` (18.0 degrees for n = 180) whatever the elongation or
    corner sharpness; GA rises only with non-monotonic turning -- boundary roughness at scales the
    smoothing keeps (sigma = 2 points = P/90 by default: wavelengths above ~5 % of the perimeter P
    count fully, below ~2 % hardly) and concavities. The defaults (n = 180, sigma = 2) were chosen so
    that the same outline imaged at 100, 200 and 400 px gives GA within 5 % (tests/imaging). Units:
    degrees; not the AIMS 0-10 000 scale (see ``ShapeConfig.ga_class_factor``).
    """
    return _core.gradient_angularity(resample(as_contour(contour), n=int(n_points)), float(sigma))


def gradient_angularity_pixel(mask: np.ndarray) -> float:
    """AIMS-style pixel variant of GA (degrees) on a binary particle mask.

    The boundary is every boundary crossing of the mask in order (marching squares at level 0.5 on the
    largest component, about one point per boundary pixel), theta the direction of the 3 x 3 Sobel
    gradient of the binary image at those points (bilinear), unwrapped, and eq. 1 applied literally
    (open sum of n - 3 terms, ``1/(n/3 - 1)``). As in AIMS and in public implementations the pixel
    staircase reads as angularity: a digitised disc scores about 1.5 x the default floor, and a square
    rotated on the grid far more than an aligned one. Kept for comparison with such implementations,
    not as pavedem's default.
    """
    from scipy.ndimage import map_coordinates, sobel
    from skimage.measure import find_contours

    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"mask must be 2D, got shape {m.shape}")
    f = np.pad((m > 0).astype(np.float64), 2)
    contours = find_contours(f, 0.5)
    if not contours:
        raise ValueError("mask holds no particle")
    rc = max(contours, key=len)[:-1]
    if len(rc) < 12:
        raise ValueError(f"particle boundary too short for GA ({len(rc)} points)")
    gy = map_coordinates(sobel(f, axis=0), rc.T, order=1)
    gx = map_coordinates(sobel(f, axis=1), rc.T, order=1)
    theta = np.degrees(np.unwrap(np.arctan2(gy, gx)))
    return _ga_open(theta)


# --------------------------------------------------------------------------------------------------
# Radius method (Masad et al. 2001)
# --------------------------------------------------------------------------------------------------


def polar_radii(contour, step_deg: float = 5.0, centre=None) -> tuple[np.ndarray, np.ndarray]:
    """Centroid-to-boundary radius ``R(theta)`` at ``theta = 0, step, ..., 360 - step`` degrees.

    A ray from the area centroid is intersected with every polygon edge; where a ray crosses the outline
    more than once (non-star-shaped particles) the farthest crossing is used. Returns (angles_rad, R).
    """
    c = as_contour(contour)
    p = centroid(c) if centre is None else np.asarray(centre, float)
    return _core.polar_radii(c, (float(p[0]), float(p[1])), float(step_deg))


def form2d(contour, step_deg: float = 5.0) -> float:
    """Form 2D, Masad's radius method: ``sum_theta |R_(theta+dtheta) - R_theta| / R_theta`` (dimensionless).

    Sum over ``theta = 0 .. 360 - dtheta`` (cyclic), ``dtheta = step_deg`` (5 degrees, as the public
    implementation; AIMS's own step is UNCONFIRMED). Circle: 0; for a smooth outline it tends to
    ``integral |dR|/R``, e.g. ``4 ln 2 = 2.77`` for an ellipse of aspect 2.
    """
    return _core.radius_method(as_contour(contour), float(step_deg))[0]


def radius_angularity(contour, step_deg: float = 5.0) -> float:
    """Masad's radius angularity: ``sum_theta |R_theta - R_EE,theta| / R_EE,theta`` (dimensionless).

    ``R_EE`` is the polar radius of the equivalent ellipse: same area, orientation and axis ratio as
    the outline's second moments of area. Sum over ``theta = 0 .. 360 - step_deg``. Circle and ellipse: 0;
    sensitive to corners (square < triangle).
    """
    return _core.radius_method(as_contour(contour), float(step_deg))[1]


# --------------------------------------------------------------------------------------------------
# Calipers, circles, roundness, Fourier
# --------------------------------------------------------------------------------------------------


def feret(hull: np.ndarray) -> dict[str, float]:
    """Caliper dimensions of a convex polygon (units of the input; any points: their convex hull is used).

    Returns ``feret_max`` (largest vertex-to-vertex distance), ``feret_min`` (minimum width, reached with
    a caliper flush to a hull edge), and ``length``: the extent perpendicular to the minimum-width
    direction (length and width of the minimum-width bounding rectangle, the flat-and-elongated
    convention of ASTM D4791 applied in 2D).
    """
    fmax, fmin, length = _core.feret(np.ascontiguousarray(hull, float))
    return {"feret_max": fmax, "feret_min": fmin, "length": length}


def sieve_size(hull: np.ndarray, n_angles: int = 360) -> float:
    """2D sieve size: side of the smallest square that holds the outline in some orientation (units).

    Convention: the particle lies flat in the plane of a square-mesh sieve (as on the AIMS tray) and
    passes an opening of side ``a`` when its outline fits inside the square in some orientation. Found by
    scanning orientations over 90 degrees (``n_angles`` steps, 0.25 degrees by default) and refining the
    best one. Always between ``feret_min`` and ``feret_max``; an upper bound on a 3D sieve size, since a
    real particle may also pass tilted. ``hull``: the outline's convex hull (any points: their hull is used).
    """
    return _core.sieve_size(np.ascontiguousarray(hull, float), int(n_angles))


def wadell_roundness(contour, r_inscribed: float, n_points: int = 180, sigma_frac: float = 0.1) -> float:
    """Wadell roundness: mean corner-circle radius / inscribed-circle radius, in [0, 1].

    Corner detection after Zheng and Hryciw (2015), simplified to curvature: the outline (resampled to
    ``n_points``) is smoothed with a Gaussian of ``sigma_frac * R_ins`` arc length, so the smoothing
    scale follows the particle's own inscribed radius and not the pixel size; a *corner* is each run of
    consecutive points whose curvature radius is below ``R_ins`` (convex, tighter than the inscribed
    circle). Its radius is the least-squares (Kasa) circle through the run (``1/kappa_max`` for runs of
    fewer than 3 points), capped at ``R_ins``. No corner (monotone curvature below ``1/R_ins``): 1.
    Circle 1 > rounded square > square > triangle (a sharp corner smoothed at a fixed relative scale gets
    a radius inversely proportional to its turning angle).
    """
    c = resample(as_contour(contour), n=int(n_points))
    return _core.wadell_roundness(c, float(r_inscribed), float(sigma_frac))


def elliptic_fourier(contour, order: int = 10, normalize: bool = True) -> np.ndarray:
    """Elliptic Fourier descriptors (Kuhl and Giardina 1982), shape (order, 4): a_n, b_n, c_n, d_n.

    With ``normalize`` the coefficients are made invariant to start point, rotation and size (divided by
    the semi-major axis of the first harmonic ellipse), as Kuhl and Giardina's normalisation.
    """
    coef = _core.efd_coefficients(as_contour(contour), int(order))
    if not normalize:
        return coef
    a1, b1, c1, d1 = coef[0]
    th1 = 0.5 * np.arctan2(2 * (a1 * b1 + c1 * d1), a1**2 - b1**2 + c1**2 - d1**2)
    out = np.empty_like(coef)
    for i in range(order):
        ang = (i + 1) * th1
        rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
        out[i] = (coef[i].reshape(2, 2) @ rot).ravel()
    psi = np.arctan2(out[0, 2], out[0, 0])
    scale = np.hypot(out[0, 0], out[0, 2])
    rpsi = np.array([[np.cos(psi), np.sin(psi)], [-np.sin(psi), np.cos(psi)]])
    for i in range(order):
        out[i] = (rpsi @ out[i].reshape(2, 2)).ravel() / scale
    return out


def classify(value: float, thresholds) -> str:
    """Class label of ``value`` for ``thresholds = (bounds, labels)`` with ``len(labels) = len(bounds)+1``."""
    bounds, labels = thresholds
    if len(labels) != len(bounds) + 1 or list(bounds) != sorted(bounds):
        raise ValueError("thresholds must be (increasing bounds, labels) with one more label than bounds")
    if not np.isfinite(value):
        raise ValueError(f"cannot classify a non-finite value {value}")
    return labels[int(np.searchsorted(np.asarray(bounds), value, side="right"))]


# --------------------------------------------------------------------------------------------------
# All indices
# --------------------------------------------------------------------------------------------------

INDEX_NAMES = (
    "area_mm2", "perimeter_mm", "d_eq_mm", "feret_max_mm", "feret_min_mm", "length_mm", "width_mm",
    "sieve_size_mm", "r_inscribed_mm", "r_circumscribed_mm",
    "ga", "form2d", "radius_angularity", "aspect_ratio", "circularity", "convexity", "solidity",
    "sphericity_area", "sphericity_diameter", "sphericity_circle_ratio", "sphericity_perimeter",
    "sphericity_width_length", "roundness",
)  # fmt: skip


# Tolerance of the largest inscribed circle, as a fraction of sqrt(area): r_inscribed is within this of the
# exact radius (pole-of-inaccessibility search, as GEOS's MaximumInscribedCircle).
INSCRIBED_TOLERANCE = 1e-4


def compute_indices(contour_mm, config: ShapeConfig | None = None) -> dict[str, Any]:
    """Every 2D shape index of one particle outline.

    Parameters
    ----------
    contour_mm : array_like, shape (K, 2)
        Closed outline in millimetres (any orientation, first point may be repeated).
    config : ShapeConfig, optional
        Sampling and class parameters; defaults as documented in :class:`ShapeConfig`.

    Returns
    -------
    dict
        Sizes in mm / mm^2 (``area_mm2, perimeter_mm, d_eq_mm`` (equivalent-area diameter),
        ``feret_max_mm, feret_min_mm, length_mm, width_mm`` (``width = feret_min``), ``sieve_size_mm``,
        ``r_inscribed_mm, r_circumscribed_mm``), and the dimensionless indices ``ga`` (degrees),
        ``form2d``, ``radius_angularity``, ``aspect_ratio = length/width``, ``circularity = 4 pi A/P^2``,
        ``convexity = P_hull/P``, ``solidity = A/A_hull``, the Zheng-Hryciw sphericities
        ``sphericity_area = A/(pi R_c^2)``, ``sphericity_diameter = sqrt(A/pi)/R_c``,
        ``sphericity_circle_ratio = R_ins/R_c``, ``sphericity_perimeter = 2 sqrt(pi A)/P``,
        ``sphericity_width_length = width/length``, ``roundness`` (Wadell), ``efd_2 .. efd_<order>``
        (normalised elliptic Fourier harmonic amplitudes), and the class labels ``form2d_class`` and
        ``ga_class`` (None unless ``config.ga_class_factor`` is set). All values are finite.

    Raises
    ------
    ValueError
        For a malformed outline (see :func:`pavedem.shape.geometry.as_contour`) or a self-intersecting one.

    Examples
    --------
    A circle of radius 1 mm and a square of side 2 mm:

    >>> t = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    >>> circle = compute_indices(np.column_stack([np.cos(t), np.sin(t)]))
    >>> round(circle["d_eq_mm"], 3), round(circle["circularity"], 3), round(circle["aspect_ratio"], 3)
    (2.0, 1.0, 1.0)
    >>> square = compute_indices([[0, 0], [2, 0], [2, 2], [0, 2]])
    >>> round(square["area_mm2"], 3), round(square["circularity"], 4), round(square["sphericity_area"], 4)
    (4.0, 0.7854, 0.6366)
    """
    cfg = config or ShapeConfig()
    c = resample(as_contour(contour_mm), n=cfg.n_points)
    poly = shapely.Polygon(c)
    if not poly.is_valid:
        poly = shapely.make_valid(poly)
        if poly.geom_type != "Polygon":
            raise ValueError("contour self-intersects; a simple closed outline is needed")
        # a repairable ring (say a zero-width spike): every index from the repaired outline
        c = resample(as_contour(np.asarray(poly.exterior.coords)), n=cfg.n_points)
    m = _core.shape_measures(
        c, cfg.ga_sigma, cfg.form_step_deg, cfg.efd_order, cfg.roundness_sigma, INSCRIBED_TOLERANCE, 360
    )
    area, per, r_c, r_ins = m["area"], m["perimeter"], m["r_circumscribed"], m["r_inscribed"]
    vals = {
        "area_mm2": area,
        "perimeter_mm": per,
        "d_eq_mm": np.sqrt(4 * area / np.pi),
        "feret_max_mm": m["feret_max"],
        "feret_min_mm": m["feret_min"],
        "length_mm": m["length"],
        "width_mm": m["feret_min"],
        "sieve_size_mm": m["sieve_size"],
        "r_inscribed_mm": r_ins,
        "r_circumscribed_mm": r_c,
        "ga": m["ga"],
        "form2d": m["form2d"],
        "radius_angularity": m["radius_angularity"],
        "aspect_ratio": m["length"] / m["feret_min"],
        "circularity": 4 * np.pi * area / per**2,
        "convexity": m["hull_perimeter"] / per,
        "solidity": area / m["hull_area"],
        "sphericity_area": area / (np.pi * r_c**2),
        "sphericity_diameter": np.sqrt(area / np.pi) / r_c,
        "sphericity_circle_ratio": r_ins / r_c,
        "sphericity_perimeter": 2 * np.sqrt(np.pi * area) / per,
        "sphericity_width_length": m["feret_min"] / m["length"],
        "roundness": m["roundness"],
    }
    efd = np.asarray(m["efd"])
    for i in range(1, cfg.efd_order):
        vals[f"efd_{i + 1}"] = efd[i]
    out: dict[str, Any] = {k: float(v) for k, v in vals.items()}
    bad = [k for k, v in out.items() if not np.isfinite(v)]
    if bad:
        raise ValueError(f"non-finite shape indices {bad}: degenerate outline")
    out["form2d_class"] = classify(out["form2d"], cfg.form2d_thresholds)
    out["ga_class"] = classify(out["ga"] * cfg.ga_class_factor, cfg.ga_thresholds) if cfg.ga_class_factor else None
    return out
