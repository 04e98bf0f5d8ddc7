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

import numpy as np
from scipy import ndimage as ndi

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
        if self.detect_binning is not None and (int(self.detect_binning) != self.detect_binning or self.detect_binning < 1):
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

    def full_labels(self) -> np.ndarray:
        """Labels at the full image resolution (nearest-neighbour upsampling of :attr:`labels`)."""
        if self.factor == 1:
            return self.labels
        up = np.repeat(np.repeat(self.labels, self.factor, 0), self.factor, 1)
        out = np.zeros(self.shape, np.int32)
        h, w = min(up.shape[0], self.shape[0]), min(up.shape[1], self.shape[1])
        out[:h, :w] = up[:h, :w]
        return out


def _solidity(own: np.ndarray) -> float:
    """Pixel area over convex-hull area of one component (pixel-corner hull, so a square gives 1)."""
    from scipy.spatial import ConvexHull, QhullError

    edge = own & ~ndi.binary_erosion(own)
    r, c = np.nonzero(edge)
    pts = np.concatenate([np.column_stack([r + dr, c + dc]) for dr in (-0.5, 0.5) for dc in (-0.5, 0.5)])
    try:
        return float(own.sum() / ConvexHull(pts).volume)
    except QhullError:
        return 1.0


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
        dmax = dict(zip(ids, ndi.maximum(d, ws, ids)))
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


def _fill_holes(fg: np.ndarray) -> np.ndarray:
    """Fill background regions not connected to the image border (faster than iterative reconstruction)."""
    bg, n = ndi.label(~fg)
    if n <= 1:
        return fg if n == 1 or fg.all() else np.ones_like(fg)
    edge = np.unique(np.concatenate([bg[0], bg[-1], bg[:, 0], bg[:, -1]]))
    outside = np.zeros(n + 1, bool)
    outside[edge] = True
    outside[0] = False
    return ~outside[bg]


def _finish(lab: np.ndarray, cfg: SegmentConfig) -> tuple[np.ndarray, int, int]:
    """Drop border-touching and small particles, renumber 1..n; returns (labels, n_border, n_small)."""
    n = int(lab.max())
    if n == 0:
        return lab.astype(np.int32), 0, 0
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
    remap = np.zeros(n + 1, np.int32)
    remap[keep] = np.arange(1, keep.sum() + 1)
    return remap[lab], n_border, int(small.sum())


def segment_texture(grey: np.ndarray, config: SegmentConfig | None = None) -> SegmentResult:
    """Marker-controlled watershed for packed-bed photographs (grains smooth, matrix textured).

    Local standard deviation (5 x 5 window, smoothed, Otsu) separates smooth grain interiors from the
    textured sand matrix; grain markers are the h-maxima (h = 2 px) of the distance transform of the
    smooth regions deeper than 3 px, matrix markers the clearly textured pixels (1.5 x the threshold);
    the watershed runs on the Sobel gradient of the smoothed image. A classical baseline: see
    ``docs/imaging.md`` for what it achieves on the ImageGrains photographs.
    """
    from skimage.filters import threshold_otsu
    from skimage.filters import sobel as sobel2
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
    lab, n_border, n_small = _finish(lab, cfg)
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
    sm = ndi.gaussian_filter(small, cfg.sigma / f) if cfg.sigma > 0 else small
    empty = SegmentResult(np.zeros(sm.shape, np.int32), sm, 0.5, factor=f, shape=g.shape, image=g)
    if float(sm.max() - sm.min()) < 1e-3:
        return empty
    t = _otsu(sm)
    border = np.concatenate([sm[0], sm[-1], sm[:, 0], sm[:, -1]])
    polarity = cfg.polarity
    if polarity == "auto":
        polarity = "dark" if np.mean(border > t) >= 0.5 else "light"
    sign = -1.0 if polarity == "dark" else 1.0
    if polarity == "dark":
        sm, t = -sm, -t
    fg = _fill_holes(sm > t)
    lab, n = ndi.label(fg)
    min_area = max(1, int(np.ceil(cfg.min_area_px / f**2)))
    if cfg.split and n:
        areas = np.bincount(lab.ravel())
        nxt = n + 1
        for i, sl in enumerate(ndi.find_objects(lab), start=1):
            if areas[i] < 2 * min_area:
                continue
            own = lab[sl] == i
            if _solidity(own) >= cfg.split_solidity:
                continue
            sub, k = _split_one(own, cfg.split_h, cfg.split_neck)
            if k > 1:
                view = lab[sl]
                view[sub > 1] = sub[sub > 1] + nxt - 2
                nxt += k - 1
    lab, n_border, n_small = _finish(lab, replace(cfg, min_area_px=min_area))
    return SegmentResult(lab, sm, t, n_border, n_small, polarity, image=g, factor=f, shape=g.shape, sign=sign)


def _bin(g: np.ndarray, f: int) -> np.ndarray:
    """Mean over f x f blocks; a last partial row or column of blocks is dropped (see full_labels)."""
    h, w = g.shape[0] // f, g.shape[1] // f
    out = np.zeros((h, w), np.float32)
    for dr in range(f):
        for dc in range(f):
            out += g[dr : h * f : f, dc : w * f : f]
    return out * np.float32(1.0 / f**2)


def _otsu(img: np.ndarray) -> float:
    """Otsu threshold from a 1024-bin histogram of the image (fast for large images)."""
    from skimage.filters import threshold_otsu

    lo, hi = float(img.min()), float(img.max())
    idx = ((img - lo) * (1023.0 / (hi - lo))).astype(np.int32)
    counts = np.bincount(idx.ravel(), minlength=1024)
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
    lab, n_border, n_small = _finish(lab, cfg)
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


def particle_contours(seg: SegmentResult, config: SegmentConfig | None = None) -> dict[int, np.ndarray]:
    """Sub-pixel outline (K, 2) of every particle of a segmentation, pixels, image frame (x = col, y = row).

    Returns ``{label: contour}``; a particle whose outline cannot be closed is left out.
    """
    from skimage.feature import canny
    from skimage.measure import find_contours

    cfg = config or SegmentConfig()
    lab = seg.labels
    out: dict[int, np.ndarray] = {}
    use_mask = seg.image.size == 0
    fct = seg.factor
    ps = 2 if use_mask else -(-10 // fct)  # crop margin at detection resolution
    H, W = lab.shape
    HF, WF = seg.shape if seg.shape else lab.shape
    for i, sl in enumerate(ndi.find_objects(lab), start=1):
        if sl is None:
            continue
        rs0, rs1 = max(sl[0].start - ps, 0), min(sl[0].stop + ps, H)
        cs0, cs1 = max(sl[1].start - ps, 0), min(sl[1].stop + ps, W)
        crop = lab[rs0:rs1, cs0:cs1]
        own = crop == i
        if use_mask:
            f = ndi.gaussian_filter(np.pad(own.astype(np.float64), 2), 0.8)
            level, off, r0, c0 = 0.5, 2, rs0, cs0
        else:
            # the particle's neighbourhood (8 px, not into other particles); outside it the field is
            # flattened to the background so that neighbours do not join the iso-line
            d_out = ndi.distance_transform_cdt(~own, metric="taxicab")
            near = (d_out <= 8 // fct) & ((crop == 0) | own)
            # Canny (detection resolution) on the boundary band: grey level of the steepest gradient
            fs = seg.field[rs0:rs1, cs0:cs1]
            bg = near & ~own
            low = float(fs[bg].min()) if bg.any() else float(fs.min())
            edges = canny(np.where(near, fs, low), sigma=cfg.canny_sigma, mask=near)
            band = (d_out <= 4 // fct) & ~ndi.binary_erosion(own, iterations=max(1, 3 // fct))
            vals = fs[edges & band]
            level = float(np.median(vals)) if vals.size >= 8 else seg.level
            if not low < level < float(fs.max()):
                level = seg.level
            # full-resolution field of the crop
            r0, r1, c0, c1 = rs0 * fct, min(rs1 * fct, HF), cs0 * fct, min(cs1 * fct, WF)
            if fct == 1:
                f = fs
            else:
                f = seg.sign * ndi.gaussian_filter(seg.image[r0:r1, c0:c1], cfg.sigma, truncate=3.0)
                near = np.repeat(np.repeat(near, fct, 0), fct, 1)[: r1 - r0, : c1 - c0]
            f = np.pad(np.where(near, f, low), 1, constant_values=low)
            off = 1
        c = _largest_closed(find_contours(f, level))
        if c is None:
            continue
        out[i] = np.column_stack([c[:, 1] + c0 - off, c[:, 0] + r0 - off])
    return out
