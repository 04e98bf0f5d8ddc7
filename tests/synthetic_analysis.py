"""Synthetic analysis folders in the format of ``pavedem images analyze``, for the tests.

:func:`write_analysis_dir` writes ``particles.csv``, ``particles.parquet``, ``contours.npz`` and
``manifest.json`` exactly as the imaging stage's interface specifies, from outlines you give;
:func:`synthetic_outlines` makes crushed-stone-like outlines (random Fourier radius plus flat fracture
facets cut by half-planes). The few indices written (area, perimeter, circularity, aspect ratio) are
computed from the outlines; they are not the imaging stage's indices. Every row is labelled
``source="generated"``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["labelled_outlines", "synthetic_outlines", "write_analysis_dir"]

MINERALS = ("basalt", "greywacke")
SIZE_CLASSES = ("5.6-8", "8-11.2")


def synthetic_outlines(
    n: int, seed: int, size_mm: tuple[float, float] = (4.0, 16.0), n_points: int = 240
) -> list[np.ndarray]:
    """Angular aggregate-like outlines (mm, CCW, first point not repeated).

    Parameters
    ----------
    n : int
        Number of outlines.
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    size_mm : (float, float)
        Range of the nominal diameter (mm).
    n_points : int
        Vertices of the Fourier outline before faceting.
    """
    import shapely

    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0 * np.pi, n_points, endpoint=False)
    out = []
    for _ in range(n):
        r = np.ones(n_points)
        for k in range(2, 16):
            r += rng.normal(0.0, 0.25 / k**1.2) * np.cos(k * t + rng.uniform(0, 2 * np.pi))
        r = np.clip(r, 0.35, None)
        poly = shapely.Polygon(np.column_stack([r * np.cos(t) * rng.uniform(1.0, 2.2), r * np.sin(t)]))
        for _ in range(rng.integers(3, 8)):  # fracture facets
            a = rng.uniform(0, 2 * np.pi)
            normal = np.array([np.cos(a), np.sin(a)])
            proj = np.asarray(poly.exterior.coords) @ normal
            d = proj.min() + rng.uniform(0.75, 0.95) * (proj.max() - proj.min())
            tangent = np.array([-normal[1], normal[0]])
            half = np.array(
                [
                    d * normal + 10 * tangent,
                    d * normal - 10 * tangent,
                    (d - 20) * normal - 10 * tangent,
                    (d - 20) * normal + 10 * tangent,
                ]
            )
            cut = poly.intersection(shapely.Polygon(half))
            if cut.geom_type == "Polygon" and cut.area > 0.5 * poly.area:
                poly = cut
        scale = rng.uniform(*size_mm) / (2.0 * np.sqrt(poly.area / np.pi))
        poly = shapely.affinity.scale(poly, scale, scale, origin=(0, 0))
        poly = shapely.segmentize(poly, 0.02 * np.sqrt(poly.area))
        pts = np.asarray(shapely.orient_polygons(poly).exterior.coords)[:-1]
        out.append(np.ascontiguousarray(pts))
    return out


def labelled_outlines(n: int, seed: int) -> tuple[list[np.ndarray], list[dict[str, Any]]]:
    """:func:`synthetic_outlines` with labels cycling through two minerals, two size classes and both
    abrasion states (for :func:`write_analysis_dir`)."""
    labels = [
        {
            "mineral": MINERALS[i % 2],
            "size_class": SIZE_CLASSES[(i // 2) % 2],
            "abrasion": ("before", "after")[(i // 4) % 2],
        }
        for i in range(n)
    ]
    return synthetic_outlines(n, seed=seed), labels


def _indices(c: np.ndarray) -> dict[str, float]:
    from pavedem.shape.geometry import polygon_mass_properties

    try:
        props = polygon_mass_properties(c)
    except ValueError:  # a deliberately broken outline (tests of bad input): no indices
        return {k: float("nan") for k in ("area_mm2", "perimeter_mm", "circularity", "aspect_ratio")}
    per = float(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1).sum())
    ev = np.linalg.eigvalsh(
        np.array(
            [[props.second_moments[0], props.second_moments[2]], [props.second_moments[2], props.second_moments[1]]]
        )
    )
    return {
        "area_mm2": props.area,
        "perimeter_mm": per,
        "circularity": 4.0 * np.pi * props.area / per**2,
        "aspect_ratio": float(np.sqrt(ev[1] / ev[0])),
    }


def write_analysis_dir(
    out: str | Path,
    outlines: Sequence[np.ndarray],
    labels: Sequence[dict[str, Any]] | None = None,
    per_image: int = 10,
    mm_per_px: float = 0.05,
    tag: str = "synthetic",
) -> Path:
    """Write an analysis folder in the imaging stage's output format.

    Parameters
    ----------
    out : str or Path
        Folder to create.
    outlines : sequence of (K, 2) arrays
        Outlines (mm).
    labels : sequence of dict, optional
        Per outline ``mineral``, ``size_class``, ``abrasion``, ``source`` (default ``"generated"``);
        any other key becomes a column.
    per_image : int
        Outlines grouped per (fictitious) image; the image hash is that of its particles' outlines and
        ``tag``, so the same outlines and tag give the same hashes (duplicate detection).
    mm_per_px : float
        Scale written in the table.
    tag : str
        Distinguishes image names and hashes of different folders.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq
    from pavedem.manifest import write_manifest

    out = Path(out)
    (out / "overlays").mkdir(parents=True, exist_ok=True)
    labels = list(labels) if labels is not None else [{} for _ in outlines]
    rows, contours = [], {}
    for start in range(0, len(outlines), per_image):
        group = range(start, min(start + per_image, len(outlines)))
        h = hashlib.sha256(tag.encode())
        for i in group:
            h.update(np.ascontiguousarray(outlines[i], dtype="<f8").tobytes())
        image = f"{tag}_{start // per_image:04d}.png"
        for pid, i in enumerate(group, start=1):
            key = f"{Path(image).stem}:{pid}"
            contours[key] = np.asarray(outlines[i], dtype=np.float64)
            lab = {"source": "generated", "mineral": None, "size_class": None, "abrasion": None, **labels[i]}
            rows.append(
                {
                    "image": image,
                    "particle_id": pid,
                    "contour_key": key,
                    "source": lab.pop("source"),
                    "mineral": lab.pop("mineral"),
                    "size_class": lab.pop("size_class"),
                    "abrasion": lab.pop("abrasion"),
                    "mm_per_px": mm_per_px,
                    "image_sha256": h.hexdigest(),
                    **_indices(contours[key]),
                    **lab,
                }
            )
    table = pa.Table.from_pylist(rows)
    pq.write_table(table, out / "particles.parquet")
    import csv

    with open(out / "particles.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()) if rows else ["image", "particle_id", "contour_key"])
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    np.savez(out / "contours.npz", **contours)
    write_manifest(
        out,
        "tests/synthetic_analysis.py:write_analysis_dir",
        None,
        {"n": len(rows), "tag": tag},
        extra={"note": json.dumps("synthetic analysis folder for tests")},
    )
    return out
