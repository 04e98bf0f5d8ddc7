"""Segmentation of aggregate images and sub-pixel particle contours.

Pipeline (:func:`segment`): Gaussian smoothing -> Otsu threshold with automatic polarity (the class
that holds most of the image border is the background) -> hole filling -> optional split of touching
particles (for regions of solidity below ``split_solidity`` only: watershed on the distance transform,
one marker per h-maximum deeper than ``split_h`` times the region's largest inscribed distance, pieces
joined by a neck wider than ``split_neck`` merged back) -> particles touching the border excluded and
counted -> minimum area. Large images are binned for this detection step (``detect_binning``).

Contours (:func:`particle_contours`): the Canny edge pixels (``skimage.feature.canny``, as the paper's
MATLAB step) on the particle's boundary band give the grey level at which the intensity gradient peaks;
the boundary is then the sub-pixel iso-line of the smoothed image at that level (marching squares),
restricted to the particle's own neighbourhood so that touching particles stay apart. For instance
masks the contour is the 0.5 iso-line of the lightly smoothed particle mask.

Coordinates returned here are pixels in the image frame: x = column, y = row, origin at the centre of
the top-left pixel.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from dataclasses import field as dc_field
from functools import lru_cache

import numpy as np
from scipy import ndimage as ndi

from pavedem import _core

__all__ = ["SegmentConfig", "SegmentResult", "segment", "segment_texture", "particle_contours", "labels_from_mask"]


@dataclass(frozen=True)
class SegmentConfig:
    """Segmentation parameters (pixels).

    Attributes
    ----------
    method : {"threshold", "texture"}
        "threshold" (default): Otsu on intensity, for backlit or otherwise high-contrast images.
        "texture": for packed-bed photographs, where grains are both lighter and darker than a textured
        matrix (see :func:`segment_texture`); contours then follow the segmented regions.
    sigma : float
        Gaussian smoothing before thresholding and contouring, px.
    polarity : {"auto", "dark", "light"}
        Particles darker ("dark", backlit) or lighter than the background; "auto" decides from the border.
    min_area_px : int
        Smallest particle kept, px^2.
    split : bool
        Split touching particles by a distance-transform watershed.
    split_h : float
        Depth of a distance-transform maximum, relative to the particle's maximum, needed to seed a
        separate particle (smaller values split more).
    split_solidity : float
        Only regions whose solidity (area / convex-hull area) is below this are candidates for a split:
        single crushed particles are nearly convex (solidity mostly 0.93-0.99), touching pairs are
        not (two equal discs in contact: 0.88).
    split_neck : float
        A split is kept only where the neck between two pieces is narrower than this fraction of the
        smaller piece's inscribed diameter.
    exclude_border : bool
        Drop particles touching the image border (they are counted in the report).
    canny_sigma : float
        Gaussian width of the Canny detector, px (at detection resolution).
    detect_binning : int or None
        Detection (threshold, labels, split, Canny level) runs on the image binned f x f; contours are
        always traced at full resolution. None: 2 for images above 1 Mpx, else 1 (speed; the binned
        image still resolves particles of the default ``min_area_px``).
    """

    method: str = "threshold"
    sigma: float = 1.0
    polarity: str = "auto"
    min_area_px: int = 64
    split: bool = True
    split_h: float = 0.25
    split_solidity: float = 0.93
    split_neck: float = 0.7
    exclude_border: bool = True
    canny_sigma: float = 1.0
    detect_binning: int | None = None

    def __post_init__(self) -> None:
        if self.method not in ("threshold", "texture"):
            raise ValueError(f"method must be 'threshold' or 'texture', got {self.method!r}")
        if self.polarity not in ("auto", "dark", "light"):
            raise ValueError(f"polarity must be 'auto', 'dark' or 'light', got {self.polarity!r}")
        if not self.sigma >= 0 or not self.canny_sigma > 0:
            raise ValueError("sigma must be >= 0 and canny_sigma > 0")
        if not self.min_area_px >= 1:
            raise ValueError(f"min_area_px must be >= 1, got {self.min_area_px}")
        if not 0 < self.split_h < 1:
            raise ValueError(f"split_h must be in (0, 1), got {self.split_h}")
        if self.detect_binning is not None and (
            int(self.detect_binning) != self.detect_binning or self.detect_binning < 1
        ):
            raise ValueError(f"detect_binning must be None or an integer >= 1, got {self.detect_binning}")
        if not 0 < self.split_neck <= 1:
            raise ValueError(f"split_neck must be in (0, 1], got {self.split_neck}")
        if not 0 < self.split_solidity <= 1:
            raise ValueError(f"split_solidity must be in (0, 1], got {self.split_solidity}")


@dataclass
class SegmentResult:
    """Output of :func:`segment`.

    Attributes
    ----------
    labels : ndarray of int32
        0 = background, 1..n = kept particles (raster order), at the *detection* resolution: the image
        binned by ``factor`` (see :meth:`full_labels`).
    field : ndarray of float32
        Smoothed image at detection resolution, oriented so particles are bright; empty when the
        contours follow the label regions (instance masks, texture method).
    level : float
        Otsu threshold on ``field``.
    n_border, n_small : int
        Particles dropped because they touch the border / are smaller than ``min_area_px``.
    polarity : str
        "dark" or "light" (particles relative to background), "mask" or "texture".
    image : ndarray of float32
        Full-resolution image (unsmoothed; ``sign * image`` is oriented like ``field``); empty for masks
        and texture.
    sign : float
        -1 for dark particles, +1 for light ones.
    factor : int
        Binning of the detection resolution (1 = full resolution).
    shape : tuple
        Full-resolution image shape.
    objects : list of tuple of slice, optional
        Bounding slices of labels 1..n, as ``scipy.ndimage.find_objects(labels)`` (known from the
        segmentation, so :func:`particle_contours` need not scan the label image again); None: unknown.
    """

    labels: np.ndarray
    field: np.ndarray
    level: float
    n_border: int = 0
    n_small: int = 0
    polarity: str = "dark"
    image: np.ndarray = dc_field(default_factory=lambda: np.zeros(0, np.float32))
    factor: int = 1
    shape: tuple = ()
    sign: float = 1.0
    objects: list | None = None

    def full_labels(self) -> np.ndarray:
        """Labels at the full image resolution (nearest-neighbour upsampling of :attr:`labels`)."""
        if self.factor == 1:
            return self.labels
        up = _upsample(self.labels, self.factor)
        out = np.zeros(self.shape, np.int32)
        h, w = min(up.shape[0], self.shape[0]), min(up.shape[1], self.shape[1])
        out[:h, :w] = up[:h, :w]
        return out


def _split_one(own: np.ndarray, h: float, neck: float) -> tuple[np.ndarray, int]:
    """Watershed split of one component (bool crop); returns local labels 1..k and k.

    Seeds are the h-maxima of the distance transform deeper than ``h`` x its maximum; two adjacent
    pieces are merged back unless the neck between them (twice the distance value on their common
    boundary) is narrower than ``neck`` x the inscribed diameter of the smaller piece -- a notch in
    one side of a single particle leaves a wide neck, two touching particles a narrow one.
    """
    from skimage.morphology import h_maxima
    from skimage.segmentation import watershed

    d = ndi.distance_transform_edt(np.pad(own, 1))[1:-1, 1:-1]
    hmax = h * d.max()
    if hmax < 1.0:
        return own.astype(np.int32), 1
    pk, k = ndi.label(h_maxima(d, hmax) & own)
    if k <= 1:
        return own.astype(np.int32), 1
    ws = watershed(-d, pk, mask=own).astype(np.int32)
    merged = True
    while merged:
        merged = False
        ids = np.unique(ws[ws > 0])
        dmax = dict(zip(ids, ndi.maximum(d, ws, ids), strict=True))
        for a in ids:
            ma = ws == a
            ring = ndi.binary_dilation(ma) & (ws > 0) & ~ma
            for b in np.unique(ws[ring]):
                if d[ring & (ws == b)].max() >= neck * min(dmax[a], dmax[b]):
                    ws[ws == b] = a
                    merged = True
                    break
            if merged:
                break
    ids = np.unique(ws[ws > 0])
    remap = np.zeros(ws.max() + 1, np.int32)
    remap[ids] = np.arange(1, len(ids) + 1)
    return remap[ws], len(ids)


def _finish(
    lab: np.ndarray, cfg: SegmentConfig, areas: np.ndarray | None = None
) -> tuple[np.ndarray, int, int, np.ndarray]:
    """Drop border-touching and small particles, renumber 1..n.

    Returns (labels, n_border, n_small, kept) with ``kept`` the old label of each new one (new label
    j = old label ``kept[j - 1]``). ``areas`` (pixels per label, index 0 unused) may be given when known.
    """
    n = int(lab.max())
    if n == 0:
        return lab.astype(np.int32), 0, 0, np.zeros(0, np.int64)
    if areas is None:
        areas = np.bincount(lab.ravel(), minlength=n + 1)
    keep = np.ones(n + 1, bool)
    keep[0] = False
    n_border = 0
    if cfg.exclude_border:
        edge = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
        edge = edge[edge > 0]
        keep[edge] = False
        n_border = len(edge)
    small = keep & (areas < cfg.min_area_px)
    keep &= ~small
    kept = np.flatnonzero(keep)
    if len(kept) == n:  # nothing dropped: labels are already 1..n (skip a pass over the image)
        return lab.astype(np.int32, copy=False), n_border, int(small.sum()), kept
    remap = np.zeros(n + 1, np.int32)
    remap[keep] = np.arange(1, keep.sum() + 1)
    return np.take(remap, lab), n_border, int(small.sum()), kept


def segment_texture(grey: np.ndarray, config: SegmentConfig | None = None) -> SegmentResult:
    """Marker-controlled watershed for packed-bed photographs (grains smooth, matrix textured).

    Local standard deviation (5 x 5 window, smoothed, Otsu) separates smooth grain interiors from the
    textured sand matrix; grain markers are the h-maxima (h = 2 px) of the distance transform of the
    smooth regions deeper than 3 px, matrix markers the clearly textured pixels (1.5 x the threshold);
    the watershed runs on the Sobel gradient of the smoothed image. A classical baseline: see
    ``docs/imaging.md`` for what it achieves on the ImageGrains photographs.
    """
    from skimage.filters import sobel as sobel2
    from skimage.filters import threshold_otsu
    from skimage.morphology import disk, h_maxima
    from skimage.segmentation import watershed

    cfg = config or SegmentConfig(method="texture")
    g = np.asarray(grey, dtype=np.float32)
    empty = SegmentResult(np.zeros(g.shape, np.int32), np.zeros(0), 0.5, polarity="texture")
    m = ndi.uniform_filter(g, 5)
    sd = ndi.gaussian_filter(np.sqrt(np.maximum(ndi.uniform_filter(g * g, 5) - m * m, 0)), 2)
    if float(sd.max() - sd.min()) < 1e-4:
        return empty
    t = float(threshold_otsu(sd))
    smooth_reg = ndi.binary_fill_holes(ndi.binary_opening(sd < t, structure=disk(2)))
    d = ndi.distance_transform_edt(smooth_reg)
    markers, n = ndi.label(h_maxima(d, 2.0) & (d > 3))
    markers[ndi.binary_erosion(sd > 1.5 * t, structure=disk(1)) & (markers == 0)] = n + 1
    lab = watershed(sobel2(ndi.gaussian_filter(g, 1.5)), markers)
    lab[lab == n + 1] = 0
    lab = np.where(ndi.binary_opening(lab > 0, structure=disk(1)), lab, 0)
    lab, n_border, n_small, _ = _finish(lab, cfg)
    return SegmentResult(lab, np.zeros(0), 0.5, n_border, n_small, "texture")


def segment(grey: np.ndarray, config: SegmentConfig | None = None) -> SegmentResult:
    """Segment the particles of a 2D grey image (float in [0, 1]).

    Returns a :class:`SegmentResult`; an image with no contrast or no particle gives zero labels, not an
    error.
    """
    cfg = config or SegmentConfig()
    g = np.asarray(grey)
    if g.ndim != 2:
        raise ValueError(f"segment needs a 2D image, got shape {g.shape}")
    if cfg.method == "texture":
        return segment_texture(g, cfg)
    g = g.astype(np.float32, copy=False)
    f = cfg.detect_binning or (2 if g.size > 1_000_000 else 1)
    small = g if f == 1 else _bin(g, f)
    sm = _gaussian(small, cfg.sigma / f) if cfg.sigma > 0 else small
    empty = SegmentResult(np.zeros(sm.shape, np.int32), sm, 0.5, factor=f, shape=g.shape, image=g)
    mn, mx = sm.min(), sm.max()
    if float(mx - mn) < 1e-3:
        return empty
    lo, hi = float(mn), float(mx)
    t = _otsu(sm, lo, hi)
    border = np.concatenate([sm[0], sm[-1], sm[:, 0], sm[:, -1]])
    polarity = cfg.polarity
    if polarity == "auto":
        polarity = "dark" if np.mean(border > t) >= 0.5 else "light"
    sign = -1.0 if polarity == "dark" else 1.0
    if polarity == "dark":
        sm, t = -sm, -t
    # holes filled, 4-connected labels in raster order (as ndi.label), bounding boxes and areas: compiled
    lab, boxes, counts = _core.label_regions(np.ascontiguousarray(sm > t), True)
    min_area = max(1, int(np.ceil(cfg.min_area_px / f**2)))
    objects = [(slice(r0, r1), slice(c0, c1)) for r0, r1, c0, c1 in boxes.tolist()]
    areas = np.concatenate([[0], counts]).astype(np.int64)
    # split candidates: large enough and not nearly convex (solidity of the pixel-corner hull, compiled)
    big = np.flatnonzero(areas[1:] >= 2 * min_area) + 1 if cfg.split else np.zeros(0, np.int64)
    solid = _core.solidities(lab, np.column_stack([big, boxes[big - 1]]).astype(np.int64))
    for i in big[solid < cfg.split_solidity].tolist():  # pieces split off are appended, not revisited
        sl = objects[i - 1]
        own = lab[sl] == i
        sub, k = _split_one(own, cfg.split_h, cfg.split_neck)
        if k > 1:
            view = lab[sl]
            view[sub > 1] = sub[sub > 1] + len(objects) - 1
            # label i keeps piece 1 and any pixel the watershed left unlabelled
            pieces = np.where(own & (sub <= 1), 1, sub)
            for j, ssl in enumerate(ndi.find_objects(pieces), start=1):
                (r, c), (sr, sc) = sl, ssl
                box = (slice(r.start + sr.start, r.start + sr.stop), slice(c.start + sc.start, c.start + sc.stop))
                cnt = np.count_nonzero(pieces == j)
                if j == 1:
                    objects[i - 1], areas[i] = box, cnt
                else:
                    objects.append(box)
                    areas = np.append(areas, cnt)
    lab, n_border, n_small, kept = _finish(lab, replace(cfg, min_area_px=min_area), areas)
    return SegmentResult(
        lab, sm, t, n_border, n_small, polarity, image=g, factor=f, shape=g.shape, sign=sign,
        objects=[objects[j - 1] for j in kept],
    )  # fmt: skip


def _bin(g: np.ndarray, f: int) -> np.ndarray:
    """Mean over f x f blocks; a last partial row or column of blocks is dropped (see full_labels).

    Compiled (``pavedem._core.bin_mean``): the blocks summed position by position in raster order and
    scaled by 1 / f^2 in float32, as numpy slicing would.
    """
    return _core.bin_mean(np.ascontiguousarray(g, np.float32), int(f))


def _otsu(img: np.ndarray, lo: float | None = None, hi: float | None = None) -> float:
    """Otsu threshold from a 1024-bin histogram of the image (fast for large images); lo, hi: its range."""
    from skimage.filters import threshold_otsu

    lo = float(img.min()) if lo is None else lo
    hi = float(img.max()) if hi is None else hi
    # compiled, one pass: the counts of int((v - lo) * k) in float32, as numpy's (img - lo) * k and bincount
    counts = _core.histogram(
        np.ascontiguousarray(img, np.float32), np.float32(lo), np.float32(1023.0 / (hi - lo)), 1024
    )
    centres = lo + (np.arange(1024) + 0.5) * ((hi - lo) / 1024.0)
    return float(threshold_otsu(hist=(counts, centres)))


def labels_from_mask(mask: np.ndarray, config: SegmentConfig | None = None) -> SegmentResult:
    """Use an existing instance-label mask (0 = background) as the segmentation.

    Labels are renumbered 1..n; border-touching particles are dropped as in :func:`segment` (when
    ``exclude_border``); every other instance is kept whatever its size (``min_area_px`` is not applied
    to a given mask). The contour ``field`` is left empty: :func:`particle_contours` contours each
    mask instance.
    """
    from dataclasses import replace

    cfg = replace(config or SegmentConfig(), min_area_px=1)
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"an instance mask must be 2D, got shape {m.shape}")
    if m.min() < 0:
        raise ValueError("an instance mask must hold labels >= 0")
    _, inv = np.unique(m, return_inverse=True)
    lab = inv.reshape(m.shape)
    if m.min() > 0:  # no background label 0 present
        lab = lab + 1
    lab, n_border, n_small, _ = _finish(lab, cfg)
    return SegmentResult(lab, np.zeros(0), 0.5, n_border, n_small, "mask")


def _largest_closed(contours: list[np.ndarray]) -> np.ndarray | None:
    best, best_a = None, 0.0
    for c in contours:
        if len(c) < 5 or not np.allclose(c[0], c[-1]):
            continue
        y, x = c[:-1, 0], c[:-1, 1]
        a = abs(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))
        if a > best_a:
            best, best_a = c[:-1], a
    return best


def _largest_iso_loop(f: np.ndarray, level: float) -> np.ndarray | None:
    """Largest closed iso-line of ``f`` at ``level`` as (K, 2) (row, col), first point not repeated.

    The same polygon, point for point and from the same start point, as
    ``_largest_closed(skimage.measure.find_contours(f, level))``, traced by the compiled kernel
    (``pavedem._core.largest_iso_loop``); skimage decides where a value equal to the level lies on a
    crossed edge (it then joins segments by coordinates) or a line reaches the array border (open lines).
    """
    f = np.asarray(f)
    f = np.ascontiguousarray(f if f.dtype == np.float32 else f.astype(np.float64, copy=False))
    pts, fallback = _core.largest_iso_loop(f, float(level))
    return _skimage_loop(f, level) if fallback else pts


def _skimage_loop(f: np.ndarray, level: float) -> np.ndarray | None:
    """``_largest_closed(skimage.measure.find_contours(f, level))``: the reference the fast path reproduces."""
    from skimage.measure import find_contours

    return _largest_closed(find_contours(np.asarray(f, np.float64), level))


@lru_cache(maxsize=16)
def _gauss_weights(sigma: float, truncate: float) -> np.ndarray:
    """The correlation weights of ``scipy.ndimage.gaussian_filter1d(sigma, truncate=truncate)``."""
    from scipy.ndimage._filters import _gaussian_kernel1d

    return np.ascontiguousarray(_gaussian_kernel1d(sigma, 0, int(truncate * float(sigma) + 0.5))[::-1])


def _gaussian(a: np.ndarray, sigma: float) -> np.ndarray:
    """``ndi.gaussian_filter(a, sigma)`` of a float32 image, compiled (``pavedem._core.correlate1d``, the
    same arithmetic)."""
    w = _gauss_weights(float(sigma), 4.0)
    a = np.ascontiguousarray(a, np.float32)
    return _core.correlate1d(_core.correlate1d(a, w, 0, "reflect"), w, 1, "reflect")


def particle_contours(seg: SegmentResult, config: SegmentConfig | None = None) -> dict[int, np.ndarray]:
    """Sub-pixel outline (K, 2) of every particle of a segmentation, pixels, image frame (x = col, y = row).

    Returns ``{label: contour}``; a particle whose outline cannot be closed is left out. Threshold
    segmentations are traced by the compiled kernel ``pavedem._core.particle_contours`` (the method is in
    the module docstring; the kernel does scipy's and skimage's arithmetic, so the outline is the one
    their functions give, bit for bit: ``tests/imaging/test_kernels.py``).
    """
    cfg = config or SegmentConfig()
    lab = seg.labels
    objects = seg.objects if seg.objects is not None else ndi.find_objects(lab)
    boxes = [(i, sl[0].start, sl[0].stop, sl[1].start, sl[1].stop) for i, sl in enumerate(objects, 1) if sl is not None]
    if seg.image.size == 0:
        return _mask_contours(lab, boxes)
    found = _core.particle_contours(
        np.ascontiguousarray(lab, np.int32), np.ascontiguousarray(seg.field, np.float32),
        np.ascontiguousarray(seg.image if seg.factor > 1 else seg.field, np.float32),
        np.array(boxes, np.int64).reshape(-1, 5), seg.factor, seg.sign, float(seg.level),
        _gauss_weights(float(cfg.canny_sigma), 4.0), _gauss_weights(float(cfg.sigma), 3.0),
    )  # fmt: skip
    out: dict[int, np.ndarray] = {}
    for i, pts, fallback in found:
        if fallback is not None:  # skimage traces fields with a value exactly at the level
            f, level, r0, c0 = fallback
            c = _skimage_loop(f, level)
            pts = None if c is None else np.column_stack([c[:, 1] + c0 - 1, c[:, 0] + r0 - 1])
        if pts is not None:
            out[i] = pts
    return out


def _mask_contours(lab: np.ndarray, boxes: list[tuple]) -> dict[int, np.ndarray]:
    """Outlines of instance-mask labels: the 0.5 iso-line of each lightly smoothed particle mask."""
    H, W = lab.shape
    out: dict[int, np.ndarray] = {}
    for i, r0, r1, c0, c1 in boxes:
        rs0, cs0 = max(r0 - 2, 0), max(c0 - 2, 0)
        own = lab[rs0 : min(r1 + 2, H), cs0 : min(c1 + 2, W)] == i
        c = _largest_iso_loop(ndi.gaussian_filter(np.pad(own.astype(np.float64), 2), 0.8), 0.5)
        if c is not None:
            out[i] = np.column_stack([c[:, 1] + cs0 - 2, c[:, 0] + rs0 - 2])
    return out


def _upsample(a: np.ndarray, f: int) -> np.ndarray:
    """Nearest-neighbour upsampling by ``f`` (each value becomes an f x f block).

    Columns by ``np.repeat``, rows by copying whole repeated rows (faster than repeating along both axes
    or a 4D broadcast).
    """
    h, w = a.shape
    cols = np.repeat(a, f, axis=1)
    return np.broadcast_to(cols[:, None, :], (h, f, w * f)).reshape(h * f, w * f)
