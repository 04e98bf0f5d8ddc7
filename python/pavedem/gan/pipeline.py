"""Silhouettes (generated or rendered real) -> the imaging and shape pipeline -> quality filter -> rows.

A ``size x size`` silhouette in ``[-1, 1]`` is enlarged ``upsample`` times by bilinear interpolation (the
smooth generator output carries sub-pixel boundary information), turned into an 8-bit backlit image (dark
particle on a light background) and analysed by :func:`pavedem.imaging.analyze.analyze_array` with the pixel
size ``mm_per_px / upsample``: the same segmentation, sub-pixel contour and shape indices as any photograph.
Generated images and the held-out real ones go through exactly this path, so they are compared like for like.

Quality filter (before the imaging pipeline, on the silhouette thresholded at 0):

* ``empty``: no particle pixel;
* ``components``: more than one 8-connected particle component;
* ``holes``: background enclosed by the particle;
* ``border``: the particle touches the canvas edge (it may be cut off);
* ``area``: particle area outside ``[area_lo / 1.5, 1.5 · area_hi]``, the range of the training silhouettes of
  the same class (in pixels);
* ``pipeline``: the imaging pipeline does not return exactly one particle.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Mapping, Sequence

import numpy as np

REJECT_REASONS = ("empty", "components", "holes", "border", "area", "pipeline")
AREA_TOLERANCE = 1.5


def silhouette_area_px(images: np.ndarray) -> np.ndarray:
    """Particle area of silhouettes in pixels (the anti-aliased cover summed)."""
    return ((np.asarray(images, dtype=float) + 1.0) / 2.0).sum(axis=(-2, -1))


def quality_reason(img: np.ndarray, area_range: tuple[float, float] | None = None) -> str | None:
    """Why a silhouette fails the quality filter (see the module notes), or ``None`` if it passes."""
    from scipy import ndimage

    fg = np.asarray(img) > 0.0
    if not fg.any():
        return "empty"
    _, n = ndimage.label(fg, structure=np.ones((3, 3)))
    if n != 1:
        return "components"
    if (ndimage.binary_fill_holes(fg) & ~fg).any():
        return "holes"
    if fg[0].any() or fg[-1].any() or fg[:, 0].any() or fg[:, -1].any():
        return "border"
    if area_range is not None:
        a = float(silhouette_area_px(img))
        if not area_range[0] / AREA_TOLERANCE <= a <= AREA_TOLERANCE * area_range[1]:
            return "area"
    return None


def to_backlit(img: np.ndarray, upsample: int = 4) -> np.ndarray:
    """Silhouette in ``[-1, 1]`` -> enlarged 8-bit image, dark particle on white."""
    from scipy.ndimage import zoom

    big = zoom(np.asarray(img, dtype=np.float64), upsample, order=1, mode="nearest") if upsample > 1 else img
    cover = np.clip((big + 1.0) / 2.0, 0.0, 1.0)
    return np.round((1.0 - cover) * 255.0).astype(np.uint8)


def png_bytes(grey_u8: np.ndarray) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(grey_u8).save(buf, format="PNG")
    return buf.getvalue()


def analyse_silhouettes(
    images: np.ndarray,
    mm_per_px: Sequence[float] | np.ndarray,
    labels: Sequence[Mapping[str, str | None]],
    names: Sequence[str],
    area_ranges: Sequence[tuple[float, float] | None] | None = None,
    upsample: int = 4,
    source: str = "gan",
    keep_png: bool = False,
):
    """Filter and analyse silhouettes; returns ``(result, accepted, rejected, pngs)``.

    Parameters
    ----------
    images : (N, S, S) silhouettes in [-1, 1]
    mm_per_px : pixel size of each silhouette
    labels : per image ``{"size_class": ..., "abrasion": ..., "mineral": ...}`` (values may be None)
    names : image names (they become the ``image`` column and the contour keys)
    area_ranges : per image the plausible area range in pixels (None: not checked)
    upsample : enlargement before the imaging pipeline
    source : the ``source`` column of the rows
    keep_png : also return the PNG bytes of each accepted image (for writing them out); the rows'
        ``image_sha256`` is then the PNG file's hash, otherwise that of the raw 8-bit pixels

    Returns
    -------
    result : :class:`pavedem.imaging.analyze.AnalysisResult`, one row per accepted silhouette, in input order
    accepted : indices of the accepted silhouettes
    rejected : reason -> count
    pngs : name -> PNG bytes of accepted images (empty unless ``keep_png``)
    """
    from pavedem.imaging.analyze import AnalysisResult, analyze_array

    result = AnalysisResult()
    accepted: list[int] = []
    rejected = {r: 0 for r in REJECT_REASONS}
    pngs: dict[str, bytes] = {}
    for i, img in enumerate(images):
        reason = quality_reason(img, area_ranges[i] if area_ranges is not None else None)
        if reason is None:
            grey = to_backlit(img, upsample)
            data = png_bytes(grey) if keep_png else grey.tobytes()
            row_labels = {"source": source, **{k: v for k, v in labels[i].items() if v is not None}}
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                one = analyze_array(
                    grey, float(mm_per_px[i]) / upsample, name=names[i],
                    image_sha256=hashlib.sha256(data).hexdigest(), labels=[row_labels],
                )  # fmt: skip
            if len(one.rows) == 1:
                result.extend(one)
                accepted.append(i)
                if keep_png:
                    pngs[names[i]] = data
                continue
            reason = "pipeline"
        rejected[reason] += 1
    return result, np.array(accepted, dtype=np.int64), rejected, pngs
