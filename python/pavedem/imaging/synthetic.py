"""A labelled, honestly generated sample set of crushed-aggregate silhouettes (AIMS-like backlit images).

There is no AIMS scanner here and the real photographs carry no size-class or abrasion label, so this
module *generates* a labelled set; every row it makes says ``source = generated``. (Particles drawn from
a trained GAN are :mod:`pavedem.gan.sample`'s.)

Outline model
-------------
1. **Fourier outline** after Mollon and Zhao (2012): ``R(theta) = 1 + sum_{n=2}^{64} D_n cos(n theta -
   delta_n)`` with random phases and a spectrum set by a few key descriptors -- ``D2`` (elongation),
   ``D3``, a log-log decay ``Decay1`` from n = 3 to 8 anchored at ``D3``, ``D8``, a decay ``Decay2``
   beyond -- each amplitude scattered log-normally (COV 0.25).
2. **Crushing**: ``n_facets`` planar fracture faces, each a random cut line at a relative depth of
   ``facet_depth`` of the particle's support radius in a random direction, clipped off the outline:
   straight facets meeting at sharp corners.
3. **Surface roughness**: a smooth random normal displacement (correlation length ~1.5 % of the
   perimeter, amplitude ``roughness`` x equivalent radius).
4. **Size**: the outline is scaled so that its 2D sieve size (:func:`pavedem.shape.sieve_size`) is
   log-uniform within the size class.

Simulated Los Angeles abrasion (``abrade``)
-------------------------------------------
A documented process, not a target: (a) **chipping**: the ``n_chips`` sharpest hull corners lose a cap
cut perpendicular to the corner bisector at depth ``chip_depth`` x d_eq; (b) **rounding**: curvature-
driven wear (Bloore 1977: abrasion speed grows with local curvature) approximated by a periodic Gaussian
smoothing of the outline with ``round_sigma`` x d_eq arc length, which removes asperities and rounds
corners; (c) **wear**: uniform removal of a layer ``wear`` x d_eq (a negative buffer). The mass loss
(area fraction) is recorded per particle; the change of GA and the other indices is a *result*.

Calibration (an assumption, **UNCONFIRMED**): the LA coefficient is the mass share worn to below 1.6 mm,
i.e. the mean mass loss of the particles; typical values of about 12 (basalt) and 18 (greywacke) are
assumed here, not measured. ``n_chips``, ``chip_depth``, ``round_sigma`` and ``wear`` are set so that the
median area loss of the default set (660 particles, seed 20240601) matches them (the measured losses are in
``docs/validation.md``); the change of GA they bring about is a result of the process, not a set value.

Mineral parameters (``MINERALS``) are plausible choices that give the two minerals different shape
statistics (greywacke more elongated and flakier, basalt more faceted and cubical); they are not fitted
to measurements.

Images
------
Backlit like AIMS: dark particles (grey 0.12) on a bright background (0.92), 4 x 3 particles per image on
a grid, random orientation, anti-aliased (4 x supersampling), Gaussian blur sigma 0.7 px, noise sigma
0.012, 8-bit PNG. The pixel size depends on the size class (as AIMS changes magnification) so particles
are about 250-300 px across. Beside the images: ``labels.csv`` (one row per particle: image, mm_per_px,
a point inside the particle, centroid, labels, sieve size, mass loss, pair id linking a particle before
and after abrasion, true outline key) and ``true_outlines.npz`` (key -> (K, 2) mm, centroid-relative,
y up, CCW: the convention of ``contours.npz``).
"""

from __future__ import annotations

import csv
import io as _io
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import shapely

from pavedem.atomic import atomic_write_bytes, atomic_write_text
from pavedem.shape.geometry import as_contour, centroid, perimeter, resample, smooth
from pavedem.shape.indices import sieve_size

__all__ = ["MineralParams", "MINERALS", "SIZE_CLASSES", "make_outline", "abrade", "generate_samples"]


@dataclass(frozen=True)
class MineralParams:
    """Shape and abrasion statistics of one mineral (dimensionless unless stated)."""

    d2: tuple[float, float]  # mean, sd of the elongation descriptor D2
    d3: float
    decay1: float
    d8: float
    decay2: float
    n_facets: tuple[int, int]  # inclusive range
    facet_depth: tuple[float, float]  # relative cut depth range (fraction of the support radius)
    roughness: float  # relative amplitude of the surface displacement
    n_chips: int  # abrasion: corners chipped
    chip_depth: float  # abrasion: cap depth / d_eq
    round_sigma: float  # abrasion: curvature-flow smoothing / d_eq (arc length)
    wear: float  # abrasion: uniform layer removed / d_eq


MINERALS = {
    "basalt": MineralParams(
        d2=(0.10, 0.04), d3=0.05, decay1=-1.6, d8=0.012, decay2=-2.0, n_facets=(6, 9),
        facet_depth=(0.72, 0.92), roughness=0.005, n_chips=5, chip_depth=0.06, round_sigma=0.05,
        wear=0.015,
    ),
    "greywacke": MineralParams(
        d2=(0.22, 0.06), d3=0.06, decay1=-1.5, d8=0.015, decay2=-2.0, n_facets=(4, 7),
        facet_depth=(0.78, 0.95), roughness=0.007, n_chips=6, chip_depth=0.07, round_sigma=0.07,
        wear=0.019,
    ),
}  # fmt: skip

# (label, lower sieve mm, upper sieve mm, mm per px)
SIZE_CLASSES = (
    ("2-5.6", 2.0, 5.6, 0.015),
    ("5.6-8", 5.6, 8.0, 0.025),
    ("8-11.2", 8.0, 11.2, 0.035),
    ("11.2-16", 11.2, 16.0, 0.05),
)

_N_MODES = 64
_N_POINTS = 720


def _fourier_outline(p: MineralParams, rng: np.random.Generator) -> np.ndarray:
    n = np.arange(2, _N_MODES + 1)
    amp = np.empty(len(n))
    d2 = max(0.0, rng.normal(*p.d2))
    amp[n == 2] = d2
    mid = (n >= 3) & (n <= 8)
    amp[mid] = p.d3 * (n[mid] / 3.0) ** p.decay1
    amp[n > 8] = p.d8 * (n[n > 8] / 8.0) ** p.decay2
    amp *= rng.lognormal(-0.5 * 0.25**2, 0.25, len(n))
    amp[0] = d2
    phase = rng.uniform(0, 2 * np.pi, len(n))
    th = np.linspace(0, 2 * np.pi, _N_POINTS, endpoint=False)
    r = 1.0 + (amp[:, None] * np.cos(n[:, None] * th[None, :] - phase[:, None])).sum(0)
    if r.min() < 0.35:  # keep the outline star-shaped and well away from the centre
        r = 1.0 + (r - 1.0) * (0.65 / (1.0 - r.min()))
    return np.column_stack([r * np.cos(th), r * np.sin(th)])


def _largest(geom) -> shapely.Polygon:
    """Largest polygon of a (multi)polygon or collection."""
    if geom.geom_type == "Polygon":
        return geom
    polys = [g for g in getattr(geom, "geoms", []) if g.geom_type == "Polygon"]
    polys += [q for g in getattr(geom, "geoms", []) if g.geom_type == "MultiPolygon" for q in g.geoms]
    return max(polys, key=lambda g: g.area) if polys else shapely.Polygon()


def _valid(c: np.ndarray) -> np.ndarray:
    """Outline of the largest part of a possibly self-intersecting polygon (first point not repeated)."""
    poly = shapely.Polygon(c)
    if not poly.is_valid:
        poly = _largest(shapely.make_valid(poly))
    return np.asarray(poly.exterior.coords)[:-1]


def _hull(c: np.ndarray) -> np.ndarray:
    """Convex-hull vertices of a polygon (first point not repeated)."""
    return np.asarray(shapely.convex_hull(shapely.Polygon(c)).exterior.coords)[:-1]


def _cut(c: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
    """Keep the part of polygon c with ``p . u <= h`` (u unit vector)."""
    poly = shapely.Polygon(_valid(c))
    big = 10 * (np.abs(c).max() + abs(h))
    v = np.array([-u[1], u[0]])
    hp = shapely.Polygon([h * u + big * v, h * u - big * v, h * u - big * v - big * u, h * u + big * v - big * u])
    part = _largest(poly.intersection(hp))
    if part.is_empty:
        return c
    return np.asarray(part.exterior.coords)[:-1]


def _roughen(c: np.ndarray, amp: float, rng: np.random.Generator) -> np.ndarray:
    c = resample(as_contour(c), n=_N_POINTS)
    n = len(c)
    noise = smooth(rng.normal(size=(n, 1)), 0.015 * n / 2.0)[:, 0]
    noise *= amp / max(noise.std(), 1e-12)
    d = np.roll(c, -1, axis=0) - np.roll(c, 1, axis=0)
    nrm = np.column_stack([d[:, 1], -d[:, 0]]) / np.hypot(*d.T)[:, None]
    r_eq = np.sqrt(abs(shapely.Polygon(c).area) / np.pi)
    return c + nrm * (noise * r_eq)[:, None]


def make_outline(mineral: str, sieve_mm: float, rng: np.random.Generator) -> np.ndarray:
    """One crushed-aggregate outline of the given mineral whose 2D sieve size is ``sieve_mm`` (mm).

    Returns a (K, 2) CCW contour in mm centred on its area centroid (see the module docstring).
    """
    p = MINERALS[mineral]
    c = _fourier_outline(p, rng)
    for _ in range(int(rng.integers(p.n_facets[0], p.n_facets[1] + 1))):
        ang = rng.uniform(0, 2 * np.pi)
        u = np.array([np.cos(ang), np.sin(ang)])
        c = _cut(c, u, rng.uniform(*p.facet_depth) * (c @ u).max())
    c = as_contour(_valid(_roughen(c, p.roughness, rng)))
    c = c - centroid(c)
    return c * (sieve_mm / sieve_size(_hull(c)))


def abrade(c: np.ndarray, mineral: str, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Simulated Los Angeles abrasion of one outline (mm): chipping, curvature wear, uniform wear.

    Returns the abraded outline (centred on its own centroid, CCW) and the area (mass) loss fraction.
    """
    p = MINERALS[mineral]
    c = as_contour(c)
    a0 = shapely.Polygon(c).area
    d_eq = np.sqrt(4 * a0 / np.pi)
    hull = _hull(c)
    e_in = hull - np.roll(hull, 1, axis=0)
    e_out = np.roll(hull, -1, axis=0) - hull
    turn = np.abs(np.arctan2(e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0], (e_in * e_out).sum(1)))
    g = centroid(c)
    for k in np.argsort(turn)[::-1][: p.n_chips]:
        bis = e_in[k] / np.hypot(*e_in[k]) - e_out[k] / np.hypot(*e_out[k])
        if not np.any(bis):
            continue
        u = bis / np.hypot(*bis)
        u = -u if (hull[k] - g) @ u < 0 else u
        c = _cut(c, u, hull[k] @ u - rng.uniform(0.5, 1.5) * p.chip_depth * d_eq)
    c = resample(as_contour(c), n=_N_POINTS)
    c = smooth(c, p.round_sigma * d_eq / (perimeter(c) / len(c)))
    worn = _largest(shapely.Polygon(_valid(c)).buffer(-p.wear * d_eq, quad_segs=16))
    c = as_contour(np.asarray(worn.exterior.coords)[:-1])
    c = c - centroid(c)
    return c, float(1.0 - shapely.Polygon(c).area / a0)


def _render(outlines_px: list[np.ndarray], shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """Backlit 8-bit image of polygons given in image-frame pixels (x = col, y = row)."""
    from PIL import Image, ImageDraw
    from scipy.ndimage import gaussian_filter

    bg, fg, ss = 0.92, 0.12, 4
    img = np.full(shape, bg)
    for c in outlines_px:
        x0, y0 = np.floor(c.min(0)).astype(int) - 2
        x1, y1 = np.ceil(c.max(0)).astype(int) + 3
        w, h = x1 - x0, y1 - y0
        im = Image.new("L", (w * ss, h * ss), 0)
        pts = ((c - [x0, y0]) + 0.5) * ss
        ImageDraw.Draw(im).polygon([tuple(q) for q in pts.tolist()], fill=255)
        cov = np.asarray(im.resize((w, h), Image.Resampling.BOX), dtype=np.float64) / 255.0
        img[y0:y1, x0:x1] = img[y0:y1, x0:x1] * (1 - cov) + fg * cov
    img = gaussian_filter(img, 0.7)
    img += rng.normal(0, 0.012, shape)
    return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)


def _png(a: np.ndarray) -> bytes:
    from PIL import Image

    buf = _io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


LABEL_COLUMNS = (
    "image", "mm_per_px", "x_px", "y_px", "centroid_x_mm", "centroid_y_mm", "source", "mineral",
    "size_class", "abrasion", "sieve_size_mm", "mass_loss", "pair_id", "true_outline_key",
)  # fmt: skip


def generate_samples(
    out_dir: Path,
    n_particles: int = 660,
    seed: int = 20240601,
    per_image: int = 12,
    progress: bool = False,
) -> dict:
    """Generate the labelled sample set into ``out_dir`` (images, ``labels.csv``, ``true_outlines.npz``).

    Parameters
    ----------
    out_dir : Path
        Output folder (created).
    n_particles : int
        Total particles, an even number >= 32: half before and half after abrasion, as the same
        particles (pairs), spread evenly over 2 minerals x 4 size classes.
    seed : int
        Seed of every random choice; the same seed gives byte-identical images.
    per_image : int
        Particles per image (a grid of up to 4 columns).
    progress : bool
        tqdm progress bar.

    Returns
    -------
    dict
        ``images``, ``particles``, ``labels`` (path), ``true_outlines`` (path), ``median_mass_loss`` (per
        mineral), ``config``.
    """
    from tqdm import tqdm

    if int(n_particles) != n_particles or n_particles < 32 or n_particles % 2:
        raise ValueError(f"n_particles must be an even integer >= 32, got {n_particles}")
    if int(per_image) != per_image or not 1 <= per_image <= 48:
        raise ValueError(f"per_image must be an integer in [1, 48], got {per_image}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)  # shapes, sizes, abrasion, placement
    noise_rng = np.random.default_rng([seed, 1])  # image noise: separate, so layout never changes shapes
    groups = [(m, sc) for m in MINERALS for sc in SIZE_CLASSES]
    n_base = n_particles // 2
    counts = [n_base // len(groups) + (i < n_base % len(groups)) for i in range(len(groups))]
    ncol = min(per_image, 4)
    rows_out: list[dict] = []
    truth: dict[str, np.ndarray] = {}
    loss: dict[str, list[float]] = {m: [] for m in MINERALS}
    pair = 0
    jobs = []
    for (mineral, (label, lo, hi, s)), count in zip(groups, counts, strict=True):
        for start in range(0, count, per_image):
            jobs.append((mineral, label, lo, hi, s, min(per_image, count - start)))
    n_img = 0
    for mineral, label, lo, hi, s, k in tqdm(jobs, desc="samples", unit="img", disable=not progress):
        before = [make_outline(mineral, float(np.exp(rng.uniform(np.log(lo), np.log(hi)))), rng) for _ in range(k)]
        after = []
        for c in before:
            a, ml = abrade(c, mineral, rng)
            after.append(a)
            loss[mineral].append(ml)
        rot = rng.uniform(0, 2 * np.pi, k)
        cell = 2 * max(np.hypot(*c.T).max() for c in before) * 1.05 / s + 16  # any rotation fits
        nrow = int(np.ceil(k / ncol))
        shape = (int(nrow * cell), int(min(k, ncol) * cell))
        jitter = rng.uniform(-0.03, 0.03, (k, 2)) * cell
        pair_ids = np.arange(pair, pair + k)
        pair += k
        for state, outlines in (("before", before), ("after", after)):
            name = f"{mineral}_{label}_{state}_{n_img:03d}.png"
            px_list = []
            for j, c in enumerate(outlines):
                cr, sr = np.cos(rot[j]), np.sin(rot[j])
                cm = c @ np.array([[cr, sr], [-sr, cr]])  # rotated, mm, y up
                centre = np.array([(j % ncol + 0.5) * cell, (j // ncol + 0.5) * cell]) + jitter[j]
                px = np.column_stack([cm[:, 0] / s + centre[0], -cm[:, 1] / s + centre[1]])
                px_list.append(px)
                key = f"{name}#{j + 1}"
                truth[key] = cm
                inside = shapely.Polygon(px).point_on_surface()
                rows_out.append(
                    {
                        "image": name, "mm_per_px": s, "x_px": round(inside.x, 2), "y_px": round(inside.y, 2),
                        "centroid_x_mm": centre[0] * s, "centroid_y_mm": centre[1] * s, "source": "generated",
                        "mineral": mineral, "size_class": label, "abrasion": state,
                        "sieve_size_mm": round(sieve_size(_hull(cm)), 4),
                        "mass_loss": round(loss[mineral][-k + j], 5) if state == "after" else 0.0,
                        "pair_id": int(pair_ids[j]), "true_outline_key": key,
                    }
                )  # fmt: skip
            atomic_write_bytes(out_dir / name, _png(_render(px_list, shape, noise_rng)))
        n_img += 1
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=LABEL_COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows_out)
    atomic_write_text(out_dir / "labels.csv", buf.getvalue())
    nbuf = _io.BytesIO()
    np.savez_compressed(nbuf, **truth)  # type: ignore[arg-type]  # numpy types **kwds against allow_pickle (a bool)
    atomic_write_bytes(out_dir / "true_outlines.npz", nbuf.getvalue())
    return {
        "images": 2 * n_img,
        "particles": len(rows_out),
        "labels": out_dir / "labels.csv",
        "true_outlines": out_dir / "true_outlines.npz",
        "median_mass_loss": {m: float(np.median(v)) for m, v in loss.items() if v},
        "config": {
            "n_particles": n_particles,
            "seed": seed,
            "per_image": per_image,
            "minerals": {m: asdict(p) for m, p in MINERALS.items()},
            "size_classes": [list(x) for x in SIZE_CLASSES],
        },
    }
