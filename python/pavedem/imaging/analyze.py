"""From images to a particle table: segmentation, contours in mm, shape indices, labels, reference IoU.

Python API
----------
``analyze_array(image, mm_per_px)`` analyses one 2D array (grey, RGB or binary -- e.g. a 64 x 64 GAN
silhouette) and ``analyze_path(path, mm_per_px=None)`` one image file or a folder of them. Both return
an :class:`AnalysisResult`: ``rows`` (one ``dict`` per particle, the columns of ``particles.csv``),
``contours`` (``contour_key -> (K, 2)`` float64 mm), ``images`` (one report per image: counts,
warnings) and ``table()`` (a ``pyarrow.Table`` of the rows). :func:`write_outputs` writes the files of
``pavedem images analyze``.

Contour convention (``contours.npz``)
-------------------------------------
Millimetres, relative to the particle's area centroid, **y up** (image rows point down, so y is
negated), counter-clockwise, first point not repeated, resampled at equal arc length with a spacing
of one pixel (``mm_per_px``). The centroid in the image is in the columns ``centroid_x_mm``
(= column * mm_per_px) and ``centroid_y_mm`` (= row * mm_per_px, downwards), origin at the centre of
the top-left pixel.

Labels and reference outlines
-----------------------------
Labels come from ``labels.csv`` beside the images (see :mod:`pavedem.imaging.io`): a row with a point
``x_px, y_px`` labels the particle whose segmented region covers that point, a row without a point
labels every particle of its image. ``true_outline_iou`` is the intersection-over-union of the
particle's contour with its reference outline: the ``true_outline_key`` outline of ``true_outlines.npz``
(generated samples) or, when an instance mask ``<stem>_mask.tif`` lies beside a photograph that is
segmented, the mask instance it overlaps most (pixel IoU). Unknown values are empty (None).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pavedem.imaging import io
from pavedem.imaging.segment import SegmentConfig, labels_from_mask, particle_contours, segment
from pavedem.shape.geometry import as_contour, centroid, resample
from pavedem.shape.indices import ShapeConfig, compute_indices, gradient_angularity_pixel

__all__ = ["AnalysisResult", "analyze_array", "analyze_path", "COLUMNS"]

# leading columns of the table, in order; the shape indices follow (pavedem.shape.INDEX_NAMES, efd_*, classes)
COLUMNS = (
    "image", "particle_id", "contour_key", "source", "mineral", "size_class", "abrasion", "mm_per_px",
    "image_sha256", "true_outline_iou", "centroid_x_mm", "centroid_y_mm",
)  # fmt: skip


@dataclass
class AnalysisResult:
    """Particles found in one or more images (see the module docstring)."""

    rows: list[dict] = field(default_factory=list)
    contours: dict[str, np.ndarray] = field(default_factory=dict)
    images: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: The ``labels.csv`` the labels were read from (:func:`analyze_path`): ``file``, ``sha256`` of the bytes
    #: read, ``rows``, ``rows_for_other_images`` (rows naming no analysed image), ``particles_labelled``.
    labels: dict | None = None

    def extend(self, other: AnalysisResult) -> None:
        self.rows += other.rows
        self.contours.update(other.contours)
        self.images += other.images
        self.warnings += other.warnings

    def table(self):
        """The rows as a ``pyarrow.Table`` (columns in the documented order, see :func:`to_arrow`)."""
        return to_arrow(self.rows)


def column_names(rows: list[dict]) -> list[str]:
    names = list(COLUMNS)
    for r in rows:
        for k in r:
            if k not in names:
                names.append(k)
    return names


def _check_scale(mm_per_px) -> float:
    try:
        s = float(mm_per_px)
    except (TypeError, ValueError):
        raise ValueError(f"mm_per_px must be a number, got {mm_per_px!r}") from None
    if not np.isfinite(s) or s <= 0:
        raise ValueError(f"mm_per_px must be a finite number > 0, got {mm_per_px!r}")
    return s


def _to_mm(c_px: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Image-frame pixel contour -> (centroid_mm in image frame, centred y-up CCW contour in mm)."""
    up = np.column_stack([c_px[:, 0], -c_px[:, 1]]) * s
    up = as_contour(up)
    up = resample(up, spacing=s)
    g = centroid(up)
    return np.array([g[0], -g[1]]), up - g


def _polygon_iou(a: np.ndarray, b: np.ndarray) -> float:
    import shapely

    pa, pb = shapely.make_valid(shapely.Polygon(a)), shapely.make_valid(shapely.Polygon(b))
    inter = pa.intersection(pb).area
    union = pa.area + pb.area - inter
    return float(inter / union) if union > 0 else 0.0


def _mask_ious(lab: np.ndarray, ref: np.ndarray) -> dict[int, float]:
    """Best pixel IoU of each label of ``lab`` with the instances of a reference mask ``ref``."""
    n, m = int(lab.max()), int(ref.max())
    both = (lab > 0) | (ref > 0)
    pair = np.bincount(lab[both].astype(np.int64) * (m + 1) + ref[both], minlength=(n + 1) * (m + 1))
    inter = pair.reshape(n + 1, m + 1)
    a = np.bincount(lab.ravel(), minlength=n + 1)
    b = np.bincount(ref.ravel(), minlength=m + 1)
    iou = inter / np.maximum(a[:, None] + b[None, :] - inter, 1)
    iou[:, 0] = 0
    best = iou.max(axis=1)
    return {i: float(best[i]) for i in range(1, n + 1)}


def analyze_array(
    image: np.ndarray,
    mm_per_px: float,
    *,
    name: str = "array",
    mask: np.ndarray | None = None,
    segment_config: SegmentConfig | None = None,
    shape_config: ShapeConfig | None = None,
    ga_pixel: bool = False,
    image_sha256: str | None = None,
    labels: list[dict] | None = None,
    true_outlines: Callable[[str], np.ndarray | None] | None = None,
    reference_mask: np.ndarray | None = None,
) -> AnalysisResult:
    """Find the particles of one image array and compute their contours and shape indices.

    Parameters
    ----------
    image : ndarray (H, W), (H, W, 3|4)
        Grey, colour or binary image (a binary 0/1 or 0/255 silhouette works: Otsu splits its two levels).
    mm_per_px : float
        Pixel size, mm (> 0).
    name : str
        Image name used in the table and the contour keys (``"<name>#<particle_id>"``).
    mask : ndarray (H, W) of int, optional
        Instance labels to use instead of segmenting ``image`` (0 = background).
    segment_config, shape_config : optional
        Parameters of :func:`pavedem.imaging.segment.segment` and :func:`pavedem.shape.compute_indices`.
    ga_pixel : bool
        Also compute the AIMS-style pixel GA (column ``ga_pixel``) on each particle's pixel mask.
    image_sha256 : str, optional
        Stored in the table.
    labels : list of dict, optional
        ``labels.csv`` rows of this image (see the module docstring).
    true_outlines : callable, optional
        ``key -> (K, 2)`` reference outline for ``true_outline_key`` labels.
    reference_mask : ndarray, optional
        Instance mask to compare a segmentation with (``true_outline_iou``).

    Returns
    -------
    AnalysisResult
        Empty (with a warning) when no particle is found.

    Examples
    --------
    The outline of a disc 50 px across in an instance mask, at 0.2 mm per pixel:

    >>> yy, xx = np.mgrid[:80, :100]
    >>> mask = ((xx - 50) ** 2 + (yy - 40) ** 2 < 25**2).astype(int)
    >>> res = analyze_array(None, 0.2, mask=mask)
    >>> row = res.rows[0]
    >>> len(res.rows), round(row["d_eq_mm"], 1), round(row["circularity"], 2)
    (1, 9.9, 0.99)
    >>> outline = res.contours[row["contour_key"]]  # (K, 2) mm about the centroid, counter-clockwise
    >>> bool(abs(outline.mean(axis=0)).max() < 1e-3)
    True
    """
    from pavedem.imaging.io import to_grey

    s = _check_scale(mm_per_px)
    scfg = segment_config or SegmentConfig()
    shcfg = shape_config or ShapeConfig()
    res = AnalysisResult()
    if mask is not None:
        seg = labels_from_mask(mask, scfg)
        grey_shape = np.asarray(mask).shape
    else:
        grey = to_grey(image, name=name)
        grey_shape = grey.shape
        seg = segment(grey, scfg)
    if reference_mask is not None and np.asarray(reference_mask).shape != grey_shape:
        raise ValueError(f"{name}: reference mask shape {np.asarray(reference_mask).shape} != image {grey_shape}")
    contours = particle_contours(seg, scfg)
    report: dict[str, Any] = {
        "image": name,
        "mm_per_px": s,
        "found": len(contours),
        "border_excluded": seg.n_border,
        "too_small": seg.n_small,
        "unclosed": int(seg.labels.max()) - len(contours),
        "polarity": seg.polarity,
        "failed_indices": 0,
        "labelled": 0,
    }
    # labels: point rows -> the particle covering the point; other rows -> all particles
    point_label: dict[int, dict] = {}
    image_label: dict = {}
    for r in labels or []:
        if r.get("x_px") and r.get("y_px"):
            try:
                xf, yf = float(r["x_px"]), float(r["y_px"])
                if not (np.isfinite(xf) and np.isfinite(yf)):
                    raise ValueError
            except ValueError:
                raise ValueError(
                    f"labels.csv, image {name}: x_px, y_px must be numbers (pixels); got {r['x_px']!r}, {r['y_px']!r}"
                ) from None
            x = int(round(xf)) // seg.factor
            y = int(round(yf)) // seg.factor
            if 0 <= y < seg.labels.shape[0] and 0 <= x < seg.labels.shape[1] and seg.labels[y, x] > 0:
                point_label[int(seg.labels[y, x])] = r
        else:
            image_label = r
    ref_iou = _mask_ious(seg.full_labels(), reference_mask) if reference_mask is not None else {}

    for pid, (lab_id, c_px) in enumerate(sorted(contours.items()), start=1):
        key = f"{name}#{pid}"
        try:
            cen, c_mm = _to_mm(c_px, s)
            idx = compute_indices(c_mm, shcfg)
            if ga_pixel:
                idx["ga_pixel"] = gradient_angularity_pixel(_rasterise(c_px))
        except ValueError as exc:
            report["failed_indices"] += 1
            res.warnings.append(f"{key}: skipped ({exc})")
            continue
        lab_row = point_label.get(lab_id, image_label)
        report["labelled"] += bool(lab_row)
        iou = ref_iou.get(lab_id)
        tkey = lab_row.get("true_outline_key") if lab_row else None
        if tkey and true_outlines is not None:
            ref = true_outlines(tkey)
            if ref is not None and lab_row.get("centroid_x_mm"):
                off = np.array([float(lab_row["centroid_x_mm"]), -float(lab_row["centroid_y_mm"])])
                iou = _polygon_iou(c_mm + np.array([cen[0], -cen[1]]), ref + off)
        row = {
            "image": name,
            "particle_id": pid,
            "contour_key": key,
            "source": (lab_row or {}).get("source") or "real",
            "mineral": (lab_row or {}).get("mineral") or None,
            "size_class": (lab_row or {}).get("size_class") or None,
            "abrasion": (lab_row or {}).get("abrasion") or None,
            "mm_per_px": s,
            "image_sha256": image_sha256,
            "true_outline_iou": iou,
            "centroid_x_mm": float(cen[0]),
            "centroid_y_mm": float(cen[1]),
        }
        row.update(idx)
        res.rows.append(row)
        res.contours[key] = c_mm
    report["particles"] = len(res.rows)
    if not res.rows:
        res.warnings.append(f"{name}: no particle found")
    res.images.append(report)
    for w in res.warnings:
        warnings.warn(w, stacklevel=2)
    return res


def _rasterise(c_px: np.ndarray) -> np.ndarray:
    """Pixel mask of an image-frame contour (pixel centres at integers), cropped with a 2 px margin."""
    from PIL import Image, ImageDraw

    lo = np.floor(c_px.min(axis=0)).astype(int) - 2
    w, h = (np.ceil(c_px.max(axis=0)).astype(int) - lo + 3).tolist()
    im = Image.new("1", (w, h), 0)
    ImageDraw.Draw(im).polygon([tuple(q) for q in (c_px - lo + 0.5).tolist()], fill=1)
    return np.asarray(im, dtype=bool)


def analyze_path(
    path: Path,
    mm_per_px: float | None = None,
    *,
    use_masks: bool = False,
    segment_config: SegmentConfig | None = None,
    shape_config: ShapeConfig | None = None,
    ga_pixel: bool = False,
    overlay_dir: Path | None = None,
    progress: bool = False,
    references: bool = True,
) -> AnalysisResult:
    """Analyse one image file or every image of a folder (see :func:`analyze_array`).

    Parameters
    ----------
    path : Path
        Image file or folder (not recursive; ``*_mask.*`` files are masks, not images).
    mm_per_px : float, optional
        Pixel size for every image, mm. When None it is read per image from the CSV files beside the
        images (``labels.csv``, ``*_resolutions.csv``, ...; see :mod:`pavedem.imaging.io`).
    use_masks : bool
        Take the particles from the instance mask beside each photograph instead of segmenting it.
        Without it, a mask beside a photograph serves as reference (``true_outline_iou``).
    overlay_dir : Path, optional
        Write ``<image stem>_overlay.png`` there for each image.
    progress : bool
        Show a tqdm progress bar.
    references : bool
        Compare each particle with the reference beside the images (``true_outlines.npz`` of a generated
        set, or an instance mask beside a photograph) in ``true_outline_iou``; False leaves it empty.

    Raises
    ------
    FileNotFoundError, ValueError, ImageReadError
        When ``path`` does not exist, a pixel size is missing or invalid, or -- for a single file -- the
        image cannot be read. In a folder, unreadable images are skipped with a warning in the result.
    """
    path = Path(path)
    files = io.list_images(path)
    folder = path if path.is_dir() else path.parent
    if mm_per_px is not None:
        _check_scale(mm_per_px)
    scales: dict[str, float] = {}
    if mm_per_px is None:  # CSVs beside the images, then in the two folders above (ImageGrains layout)
        for d in (folder, folder.parent, folder.parent.parent):
            for k, v in io.read_scale_table(d).items():
                scales.setdefault(k, v)
    labels = io.load_labels(folder)
    truth_file = folder / "true_outlines.npz"
    truth = np.load(truth_file) if references and truth_file.is_file() else None
    truth_keys = set(truth.files) if truth is not None else set()
    result = AnalysisResult()
    if not files:
        result.warnings.append(f"{path}: no image files ({', '.join(io.IMAGE_SUFFIXES)})")
        warnings.warn(result.warnings[-1], stacklevel=2)
        return result
    missing = [f.name for f in files if mm_per_px is None and f.name not in scales and f.stem not in scales]
    if missing:
        raise ValueError(
            f"no pixel size for {len(missing)} image(s) ({', '.join(missing[:3])}...): give --mm-per-px or a "
            "CSV beside the images with columns image,mm_per_px"
        )
    from tqdm import tqdm

    for f in tqdm(files, desc="images", unit="img", disable=not progress):
        if mm_per_px is not None:
            s = mm_per_px
        else:  # one of the two is there (checked above)
            s = scales[f.name] if f.name in scales else scales[f.stem]
        try:
            raw, sha = io.read_raw_sha256(f)
            mpath = io.mask_for(f)
            m = io.read_mask(mpath) if mpath is not None else None
            if m is not None and m.shape[:2] != raw.shape[:2]:
                raise io.ImageReadError(
                    f"{mpath}: mask of {m.shape[1]} x {m.shape[0]} px does not match its image {f.name} "
                    f"({raw.shape[1]} x {raw.shape[0]} px); give the mask made for this image"
                )
            r = analyze_array(
                raw,
                s,
                name=f.name,
                mask=m if use_masks else None,
                segment_config=segment_config,
                shape_config=shape_config,
                ga_pixel=ga_pixel,
                image_sha256=sha,
                labels=labels.get(f.name),
                true_outlines=(lambda k: truth[k] if k in truth_keys else None) if truth is not None else None,
                reference_mask=None if use_masks or not references else m,
            )
        except (io.ImageReadError, ValueError) as exc:
            if path.is_file():
                raise
            msg = f"{f.name}: skipped ({exc})"
            warnings.warn(msg, stacklevel=2)
            result.warnings.append(msg)
            result.images.append({"image": f.name, "error": str(exc), "particles": 0})
            continue
        if overlay_dir is not None:
            from pavedem.imaging.figures import write_overlay

            write_overlay(Path(overlay_dir) / f"{f.stem}_overlay.png", raw, r, s)
        result.extend(r)
    if labels.path is not None:
        names = {f.name for f in files}
        result.labels = {
            "file": str(labels.path),
            "sha256": labels.sha256,
            "rows": labels.rows,
            "rows_for_other_images": sum(len(v) for k, v in labels.by_image.items() if k not in names),
            "particles_labelled": sum(im.get("labelled", 0) for im in result.images),
        }
    return result


_STRING_COLUMNS = (
    "image", "contour_key", "source", "mineral", "size_class", "abrasion", "image_sha256",
    "form2d_class", "ga_class",
)  # fmt: skip


def to_arrow(rows: list[dict]):
    """Rows -> ``pyarrow.Table`` with a fixed schema: strings, ``particle_id`` int64, other columns float64."""
    import pyarrow as pa

    cols = column_names(rows)
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        if c in _STRING_COLUMNS:
            data[c] = pa.array([None if v is None else str(v) for v in vals], pa.string())
        elif c == "particle_id":
            data[c] = pa.array(vals, pa.int64())
        else:
            data[c] = pa.array([None if v is None else float(v) for v in vals], pa.float64())
    return pa.table(data)


def write_outputs(result: AnalysisResult, out_dir: Path) -> dict[str, Path]:
    """Write ``particles.csv``, ``particles.parquet`` and ``contours.npz`` (each atomically) into ``out_dir``."""
    import csv
    import io as _io

    import pyarrow.parquet as pq

    from pavedem.atomic import atomic_write_bytes, atomic_write_text

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cols = column_names(result.rows)
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in result.rows:
        w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    paths = {
        "csv": out_dir / "particles.csv",
        "parquet": out_dir / "particles.parquet",
        "npz": out_dir / "contours.npz",
    }
    atomic_write_text(paths["csv"], buf.getvalue())
    pbuf = _io.BytesIO()
    pq.write_table(to_arrow(result.rows), pbuf)
    atomic_write_bytes(paths["parquet"], pbuf.getvalue())
    nbuf = _io.BytesIO()
    np.savez_compressed(nbuf, **result.contours)  # type: ignore[arg-type]  # numpy types **kwds against allow_pickle
    atomic_write_bytes(paths["npz"], nbuf.getvalue())
    return paths


def run_analysis(
    path: Path,
    out_dir: Path,
    mm_per_px: float | None = None,
    *,
    use_masks: bool = False,
    segment_config: SegmentConfig | None = None,
    shape_config: ShapeConfig | None = None,
    ga_pixel: bool = False,
    overlays: bool = True,
    progress: bool = True,
    command: str = "pavedem images analyze",
    overwrite: bool = True,
) -> tuple[AnalysisResult, dict[str, Path]]:
    """:func:`analyze_path` plus every output file of ``pavedem images analyze`` and the run manifest.

    The outputs are written into a staging folder beside ``out_dir`` and renamed into place at the end
    (:func:`pavedem.staging.staged_output`): an interrupted or failed run leaves ``out_dir`` as it was.
    ``out_dir`` may be the image folder itself; its outputs then lie beside the images and are never read
    back as images (:func:`pavedem.imaging.io.list_images`).

    Parameters
    ----------
    overwrite : bool
        Replace the results of an earlier run in ``out_dir`` (the command line's ``--overwrite``; a folder
        holding files pavedem did not write is never replaced).

    Raises
    ------
    BadInputError
        ``out_dir`` is a file, not writable, or holds other results without ``overwrite``; ``path`` holds
        no image files (checked before any image is read).
    NothingProcessedError
        No particle was found in any image (every image unreadable, or none with a particle); nothing is
        written.
    """
    import hashlib
    from dataclasses import asdict

    from pavedem.errors import BadInputError, NothingProcessedError
    from pavedem.imaging.figures import write_summary
    from pavedem.manifest import Timings, write_manifest
    from pavedem.staging import check_output_dir, staged_output

    path, out_dir = Path(path), Path(out_dir)
    folder = path if path.is_dir() else path.parent
    in_place = out_dir.exists() and folder.exists() and out_dir.resolve() == folder.resolve()
    manifest_name = "manifest.json"
    replaces = list(io.ANALYSIS_OUTPUTS)
    if in_place:  # beside the images: never replace the manifest of another run (e.g. the sample set's)
        replaces = [n for n in replaces if n != "manifest.json"] + [io.ANALYSIS_MANIFEST_IN_PLACE]
        if (out_dir / "manifest.json").exists() and not io.is_analysis_manifest(out_dir / "manifest.json"):
            manifest_name = io.ANALYSIS_MANIFEST_IN_PLACE
        else:
            replaces.append("manifest.json")
    check_output_dir(out_dir, overwrite=overwrite, in_place=in_place, replaces=replaces)  # before any image is read
    if not io.list_images(path):
        raise BadInputError(
            f"no image files ({', '.join(io.IMAGE_SUFFIXES)})", path, "give an image file or a folder of images"
        )
    timings = Timings()
    scfg, shcfg = segment_config or SegmentConfig(), shape_config or ShapeConfig()
    with staged_output(out_dir, overwrite=overwrite, in_place=in_place, replaces=replaces) as stage:
        with timings("analyze"):
            result = analyze_path(
                path, mm_per_px, use_masks=use_masks, segment_config=scfg, shape_config=shcfg,
                ga_pixel=ga_pixel, overlay_dir=stage / "overlays" if overlays else None, progress=progress,
            )  # fmt: skip
        if not result.rows:
            failed = [r for r in result.images if "error" in r]
            if len(failed) == len(result.images):
                what = f"all {len(failed)} image(s) failed to read or analyse (first: {failed[0]['error']})"
            else:
                what = f"no particle found in {len(result.images)} image(s)"
            raise NothingProcessedError(
                what, path, "check the images, --polarity, --min-area-px and --method; nothing was written"
            )
        with timings("write"):
            paths = write_outputs(result, stage)
            write_summary(stage / "summary.png", result.rows)
            paths["summary"] = stage / "summary.png"
        config = {
            "path": str(path),
            "mm_per_px": mm_per_px,
            "use_masks": use_masks,
            "ga_pixel": ga_pixel,
            "segment": asdict(scfg),
            "shape": asdict(shcfg),
        }
        ious = [r["true_outline_iou"] for r in result.rows if r.get("true_outline_iou") is not None]
        extra = {
            "particles": len(result.rows),
            "images": result.images,
            "warnings": result.warnings,
            "median_true_outline_iou": float(np.median(ious)) if ious else None,
            "labels": result.labels,
            "outputs": {k: v.name for k, v in paths.items()},
            "checksums": {
                p.name: hashlib.sha256(p.read_bytes()).hexdigest() for k, p in paths.items() if k != "summary"
            },
            "notes": [
                "GA in degrees on pavedem's default sampling (floor 3240/n_points for convex outlines); "
                "not on the AIMS 0-10000 scale",
                "form2d_class uses the UNCONFIRMED AIMS thresholds of domain.md 1.6; ga_class is empty unless "
                "shape.ga_class_factor is set (UNCONFIRMED thresholds)",
            ],
        }
        paths["manifest"] = write_manifest(stage, command, None, config, timings, extra=extra, name=manifest_name)
    paths = {k: out_dir / v.name for k, v in paths.items()}
    return result, paths


def mask_agreement(
    labels: np.ndarray, reference: np.ndarray, exclude_border: bool = True, min_iou: float = 0.5
) -> dict:
    """Compare a segmentation with a reference instance mask (e.g. hand-made grain masks).

    A reference grain is *found* when some segmented particle overlaps it with pixel IoU >= ``min_iou``
    (at most one such match exists per grain for IoU > 0.5). Reference grains touching the border are
    left out when ``exclude_border``.

    Returns
    -------
    dict
        ``in_mask`` (reference grains considered), ``segmented`` (particles in ``labels``), ``found``,
        ``ious`` (IoU of each found grain), ``median_iou`` (None when nothing is found).
    """
    from pavedem.imaging.segment import labels_from_mask

    ref = labels_from_mask(reference, SegmentConfig(exclude_border=exclude_border)).labels
    best = _mask_ious(ref, np.asarray(labels))
    ious = [v for v in best.values() if v >= min_iou]
    return {
        "in_mask": int(ref.max()),
        "segmented": int(np.asarray(labels).max()),
        "found": len(ious),
        "ious": ious,
        "median_iou": float(np.median(ious)) if ious else None,
    }
