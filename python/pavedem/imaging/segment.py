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


def _solidity(own: np.ndarray) -> float:
    """Pixel area over convex-hull area of one component (pixel-corner hull, so a square gives 1).

    The hull of all pixel corners is the hull of the corners of each row's first and last pixel (every
    other pixel lies between them), so only those 4 points per row go to Qhull.
    """
    from scipy.spatial import ConvexHull, QhullError

    r = np.flatnonzero(own.any(axis=1))
    sub = own[r]
    c_lo = sub.argmax(axis=1)
    c_hi = own.shape[1] - 1 - sub[:, ::-1].argmax(axis=1)
    rr = np.concatenate([r - 0.5, r + 0.5, r - 0.5, r + 0.5])
    cc = np.concatenate([c_lo - 0.5, c_lo - 0.5, c_hi + 0.5, c_hi + 0.5])
    try:
        return float(own.sum() / ConvexHull(np.column_stack([rr, cc])).volume)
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
    sm = ndi.gaussian_filter(small, cfg.sigma / f) if cfg.sigma > 0 else small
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
    fg = _fill_holes(sm > t)
    lab, n = ndi.label(fg)
    min_area = max(1, int(np.ceil(cfg.min_area_px / f**2)))
    # areas and bounding boxes per label from the label crops (cheaper than passes over the image)
    objects = ndi.find_objects(lab)
    areas = np.zeros(n + 1, np.int64)
    for i, sl in enumerate(objects[:n], start=1):  # pieces split off are appended, not revisited
        own = lab[sl] == i
        areas[i] = np.count_nonzero(own)
        if not cfg.split or areas[i] < 2 * min_area or _solidity(own) >= cfg.split_solidity:
            continue
        sub, k = _split_one(own, cfg.split_h, cfg.split_neck)
        if k > 1:
            view = lab[sl]
            view[sub > 1] = sub[sub > 1] + len(objects) - 1
            # label i keeps piece 1 and any pixel the watershed left unlabelled
            pieces = np.where(own & (sub <= 1), 1, sub)
            for j, ssl in enumerate(ndi.find_objects(pieces), start=1):
                box = tuple(slice(a.start + b.start, a.start + b.stop) for a, b in zip(sl, ssl))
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
    """Mean over f x f blocks; a last partial row or column of blocks is dropped (see full_labels)."""
    h, w = g.shape[0] // f, g.shape[1] // f
    out = None
    for dr in range(f):  # summed in this order (same rounding whatever f)
        for dc in range(f):
            blk = g[dr : h * f : f, dc : w * f : f]
            if out is None:
                out = blk.astype(np.float32, copy=True)
            else:
                out += blk
    out *= np.float32(1.0 / f**2)
    return out


def _otsu(img: np.ndarray, lo: float | None = None, hi: float | None = None) -> float:
    """Otsu threshold from a 1024-bin histogram of the image (fast for large images); lo, hi: its range."""
    from skimage.filters import threshold_otsu

    lo = float(img.min()) if lo is None else lo
    hi = float(img.max()) if hi is None else hi
    t = img - lo  # the same float32 arithmetic as ((img - lo) * k), one temporary fewer
    t *= 1023.0 / (hi - lo)
    idx = t.astype(np.intp)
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


# Marching-squares cases of skimage.measure.find_contours (fully_connected="low"): for each of the 16
# corner patterns (bit 1 ul, 2 ur, 4 ll, 8 lr above the level) the (from, to) edges of its segments,
# edges 0 top, 1 bottom, 2 left, 3 right, -1 = none; the saddles 6 and 9 have two segments.
_MS_SEG = np.full((16, 4), -1, np.int64)
for _k, _segs in {
    1: [(0, 2)], 2: [(3, 0)], 3: [(3, 2)], 4: [(2, 1)], 5: [(0, 1)], 6: [(3, 0), (2, 1)], 7: [(3, 1)],
    8: [(1, 3)], 9: [(0, 2), (1, 3)], 10: [(1, 0)], 11: [(1, 2)], 12: [(2, 3)], 13: [(0, 3)], 14: [(2, 0)],
}.items():  # fmt: skip
    for _j, (_a, _b) in enumerate(_segs):
        _MS_SEG[_k, 2 * _j : 2 * _j + 2] = _a, _b


def _largest_iso_loop(f: np.ndarray, level: float) -> np.ndarray | None:
    """Largest closed iso-line of ``f`` at ``level`` as (K, 2) (row, col), first point not repeated.

    The same polygon, point for point and from the same start point, as
    ``_largest_closed(skimage.measure.find_contours(f, level))``: the same cases and edge
    interpolation, the start at the end of the loop's last segment in raster order (where skimage's
    assembly closes it). skimage links segments through a Python dict, which is most of its time on a
    particle crop; here the segments are linked by edge index and ordered by pointer jumping. Falls back
    to skimage when a value equal to the level lies on a crossed edge (skimage then joins segments by
    coordinates; elsewhere such a value touches no segment) or when a line reaches the array border (open
    lines). A float32 ``f`` is not copied.
    """
    f = np.asarray(f)
    if f.dtype != np.float32:
        f = f.astype(np.float64, copy=False)
    H, W = f.shape
    b = _above(f, level)
    if H < 3 or W < 3 or b[0].any() or b[-1].any() or b[:, 0].any() or b[:, -1].any():
        return _skimage_loop(f, level)
    # active cells (corners not all on one side) = cells with a crossed edge; raster order = skimage's
    hx = b[:, 1:] != b[:, :-1]
    vy = b[1:] != b[:-1]
    cell = hx[:-1] | hx[1:]
    cell |= vy[:, :-1]
    cell |= vy[:, 1:]
    act = np.flatnonzero(cell)
    if act.size == 0:
        return None
    r, c = np.divmod(act, W - 1)
    node = r * W + c
    u = b.ravel().view(np.uint8)
    k = u[node] | (u[node + 1] << 1) | (u[node + W] << 2) | (u[node + W + 1] << 3)
    HW = H * W
    # edge ids: horizontal (r, c)-(r, c+1) -> r W + c, vertical (r, c)-(r+1, c) -> HW + r W + c
    E = np.stack([node, node + W, node + HW, node + HW + 1], axis=1)
    seg = _MS_SEG[k]
    rows = np.arange(len(k))
    two = np.flatnonzero(seg[:, 2] >= 0)
    fr = np.concatenate([E[rows, seg[:, 0]], E[two, seg[two, 2]]])
    to = np.concatenate([E[rows, seg[:, 1]], E[two, seg[two, 3]]])
    key = np.concatenate([2 * rows, 2 * two + 1])  # processing order of the segments
    n = len(fr)
    order = np.argsort(fr)
    ids = fr[order]
    to_c = np.searchsorted(ids, to)
    if np.any(ids[1:] == ids[:-1]) or np.any(to_c >= n) or not np.array_equal(ids[np.minimum(to_c, n - 1)], to):
        return _skimage_loop(f, level)  # not a set of closed loops (cannot happen when padded)
    # node j = edge ids[j]; nxt[j] = node reached by the segment leaving j; kk[j] = that segment's order
    inv_order = np.empty(n, np.int64)
    inv_order[order] = np.arange(n)
    nxt = np.empty(n, np.int64)
    nxt[inv_order] = to_c
    kk = np.empty(n, np.int64)
    kk[inv_order] = key
    # loop label = smallest node index on the loop (pointer jumping: log2(n) rounds)
    lab, p, span = np.arange(n), nxt.copy(), 1
    while span < n:
        lab = np.minimum(lab, lab[p])
        p = p[p]
        span *= 2
    # sub-pixel positions, interpolated as skimage (from the top/left node of each edge)
    is_h = ids < HW
    e = np.where(is_h, ids, ids - HW)
    er, ec = np.divmod(e, W)
    fl = f.ravel()
    fa = fl[e].astype(np.float64)
    fb = fl[np.where(is_h, e + 1, np.minimum(e + W, HW - 1))].astype(np.float64)
    if (fa == level).any() or (fb == level).any():
        return _skimage_loop(f, level)  # a point exactly on a grid node: skimage joins by coordinates
    frac = (level - fa) / (fb - fa)
    y = np.where(is_h, er, er + frac)
    x = np.where(is_h, ec + frac, ec)
    # per loop (indexed by its label): point count, area, first segment in processing order
    cnt = np.bincount(lab, minlength=n)
    area = np.abs(0.5 * np.bincount(lab, x * y[nxt] - x[nxt] * y, minlength=n))
    area[cnt < 4] = -1.0  # skimage's _largest_closed needs 4 distinct points (and labels without a loop)
    if area.max() <= 0:
        return None
    first = np.full(n, np.iinfo(np.int64).max)
    np.minimum.at(first, lab, kk)
    cand = np.flatnonzero(area == area.max())
    nodes = np.flatnonzero(lab == cand[np.argmin(first[cand])])  # ties: the loop skimage lists first
    L = len(nodes)
    loc = np.full(n, -1, np.int64)
    loc[nodes] = np.arange(L)
    succ = loc[nxt[nodes]]
    start = succ[np.argmax(kk[nodes])]  # end of the loop's last segment
    # list ranking: distance of every node to the one before the start, by pointer jumping
    last = int(np.flatnonzero(succ == start)[0])
    succ[last] = last
    d = np.ones(L, np.int64)
    d[last] = 0
    span = 1
    while span < L:
        d = d + d[succ]
        succ = succ[succ]
        span *= 2
    out = np.empty((L, 2))
    rank = (L - 1) - d
    out[rank, 0] = y[nodes]
    out[rank, 1] = x[nodes]
    return out


def _above(f: np.ndarray, level: float) -> np.ndarray:
    """``f > level`` as a float64 comparison.

    A float32 ``f`` is compared with the largest float32 not above ``level`` instead of being copied to
    float64: for float32 x, ``x > level`` exactly when x exceeds that value.
    """
    lv = np.float64(level)
    if f.dtype != np.float32:
        return f > lv
    t = np.float32(lv)
    if np.float64(t) > lv:
        t = np.nextafter(t, np.float32(-np.inf))
    return f > t


def _skimage_loop(f: np.ndarray, level: float) -> np.ndarray | None:
    """``_largest_closed(skimage.measure.find_contours(f, level))``: the reference the fast path reproduces."""
    from skimage.measure import find_contours

    return _largest_closed(find_contours(np.asarray(f, np.float64), level))

def _canny(image: np.ndarray, mask: np.ndarray, sigma: float) -> np.ndarray:
    """``skimage.feature.canny(image, sigma, mask=mask)`` with its default thresholds, for float32 images.

    The same steps and arithmetic (masked Gaussian with bleed-over correction, Sobel, skimage's bilinear
    non-maximum suppression, hysteresis 0.1 / 0.2 by 8-connected labels) without the wrapper's input
    conversions, which cost as much as the filtering on a particle crop. Other dtypes go to skimage.
    """
    if image.dtype != np.float32 or _nms_bilinear() is None:
        from skimage.feature import canny

        return canny(image, sigma=sigma, mask=mask)
    return _canny_masked(np.where(mask, image, np.float32(0)), mask, sigma)


def _nms_bilinear():
    """skimage's Cython non-maximum suppression (private in skimage; None if it moves)."""
    try:
        from skimage.feature._canny_cy import _nonmaximum_suppression_bilinear
    except ImportError:
        return None
    return _nonmaximum_suppression_bilinear


def _canny_masked(masked: np.ndarray, mask: np.ndarray, sigma: float) -> np.ndarray:
    """Body of :func:`_canny` for a float32 image already set to 0 outside ``mask``."""
    bleed = _gaussian(mask.astype(np.float32), sigma, mode="constant")
    bleed += np.finfo(np.float32).eps
    sm = _gaussian(masked, sigma, mode="constant")
    sm /= bleed
    js = _sobel(sm, 1)
    isb = _sobel(sm, 0)
    mag = isb * isb
    mag += js * js
    np.sqrt(mag, out=mag)
    low = _nms_bilinear()(isb, js, mag, _erode8(mask), 0.1)
    low_mask = low > 0
    labels, count = ndi.label(low_mask, np.ones((3, 3), bool))
    if count == 0:
        return low_mask
    good = np.zeros(count + 1, bool)
    good[labels[low_mask & (low >= 0.2)]] = True
    good[0] = False
    return good[labels]


@lru_cache(maxsize=16)
def _gauss_weights(sigma: float, truncate: float) -> np.ndarray:
    """The correlation weights of ``scipy.ndimage.gaussian_filter1d(sigma, truncate=truncate)``."""
    from scipy.ndimage._filters import _gaussian_kernel1d

    return np.ascontiguousarray(_gaussian_kernel1d(sigma, 0, int(truncate * float(sigma) + 0.5))[::-1])


def _gaussian(a: np.ndarray, sigma: float, mode: str = "reflect", truncate: float = 4.0) -> np.ndarray:
    """``ndi.gaussian_filter(a, sigma, mode=mode, truncate=truncate)`` of a 2D array, the same two passes.

    The kernel is built once per (sigma, truncate) instead of once per call and axis; the per-call
    overhead is what counts on a particle crop.
    """
    w = _gauss_weights(float(sigma), float(truncate))
    out = np.empty_like(a)
    ndi.correlate1d(a, w, 0, out, mode, 0.0)
    ndi.correlate1d(out, w, 1, out, mode, 0.0)
    return out


_SOBEL_D, _SOBEL_S = np.array([-1.0, 0.0, 1.0]), np.array([1.0, 2.0, 1.0])


def _sobel(a: np.ndarray, axis: int) -> np.ndarray:
    """``ndi.sobel(a, axis)`` of a 2D array (reflect mode), the same two correlation passes."""
    out = np.empty_like(a)
    ndi.correlate1d(a, _SOBEL_D, axis, out, "reflect", 0.0)
    ndi.correlate1d(out, _SOBEL_S, 1 - axis, out, "reflect", 0.0)
    return out


def _erode8(a: np.ndarray) -> np.ndarray:
    """``ndi.binary_erosion(a, np.ones((3, 3)), border_value=0)`` by slicing (a 3-run along rows, then columns)."""
    out = np.zeros_like(a)
    if a.shape[0] < 3 or a.shape[1] < 3:
        return out
    run = a[:, :-2] & a[:, 1:-1]
    run &= a[:, 2:]
    mid = out[1:-1, 1:-1]
    np.logical_and(run[:-2], run[1:-1], out=mid)
    mid &= run[2:]
    return out


def _dilate4(a: np.ndarray) -> np.ndarray:
    """One step of taxicab dilation (4-neighbour cross) inside the array, by slicing."""
    out = a.copy()
    out[1:] |= a[:-1]
    out[:-1] |= a[1:]
    out[:, 1:] |= a[:, :-1]
    out[:, :-1] |= a[:, 1:]
    return out


def _erode4(a: np.ndarray) -> np.ndarray:
    """``ndi.binary_erosion(a)`` (4-neighbour cross, outside counted as background), by slicing."""
    out = a.copy()
    out[0, :] = out[-1, :] = False
    out[:, 0] = out[:, -1] = False
    out[1:-1, 1:-1] &= a[:-2, 1:-1] & a[2:, 1:-1] & a[1:-1, :-2] & a[1:-1, 2:]
    return out


def particle_contours(seg: SegmentResult, config: SegmentConfig | None = None) -> dict[int, np.ndarray]:
    """Sub-pixel outline (K, 2) of every particle of a segmentation, pixels, image frame (x = col, y = row).

    Returns ``{label: contour}``; a particle whose outline cannot be closed is left out.
    """
    cfg = config or SegmentConfig()
    lab = seg.labels
    out: dict[int, np.ndarray] = {}
    use_mask = seg.image.size == 0
    fct = seg.factor
    ps = 2 if use_mask else -(-10 // fct)  # crop margin at detection resolution
    H, W = lab.shape
    HF, WF = seg.shape if seg.shape else lab.shape
    n_band = max(1, 3 // fct)
    objects = seg.objects if seg.objects is not None else ndi.find_objects(lab)
    for i, sl in enumerate(objects, start=1):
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
            near, band = _neighbourhood(own, crop, fct)
            fs = seg.field[rs0:rs1, cs0:cs1]
            level, low = _canny_level(fs, own, near, band, n_band, cfg.canny_sigma, seg.level)
            r0, r1, c0, c1 = rs0 * fct, min(rs1 * fct, HF), cs0 * fct, min(cs1 * fct, WF)
            f = _contour_field(seg, fs, near, (r0, r1, c0, c1), low, cfg.sigma)
            off = 1
        c = _largest_iso_loop(f, level)
        if c is None:
            continue
        out[i] = np.column_stack([c[:, 1] + c0 - off, c[:, 0] + r0 - off])
    return out


def _neighbourhood(own: np.ndarray, crop: np.ndarray, fct: int) -> tuple[np.ndarray, np.ndarray]:
    """The particle's neighbourhood ``near`` and boundary band ``band`` in its label crop.

    ``near``: pixels within 8 // fct taxicab steps of the particle and not in another particle (outside
    it the contour field is flattened, so that neighbours do not join the iso-line); ``band``: pixels
    within 4 // fct steps (where the Canny edges are read). Taxicab distance <= k is the k-fold
    4-neighbour dilation, cheaper than a distance transform for these few steps.
    """
    k_near, k_band = 8 // fct, 4 // fct
    grow, band = own, own
    for k in range(1, k_near + 1):
        grow = _dilate4(grow)
        if k == k_band:
            band = grow
    return grow & ((crop == 0) | own), band


def _canny_level(
    fs: np.ndarray, own: np.ndarray, near: np.ndarray, band: np.ndarray, n_band: int, sigma: float, fallback: float
) -> tuple[float, float]:
    """Grey level of the steepest gradient on the particle's boundary, and the background level ``low``.

    The level is the median of the field at the Canny edge pixels (detection resolution, detector limited
    to ``near``) that lie in ``band`` but not ``n_band`` pixels inside the particle; ``fallback`` (the
    Otsu level) when fewer than 8 such pixels exist or the median leaves (low, max).
    """
    bg = near & ~own
    low = float(fs[bg].min()) if bg.any() else float(fs.min())
    if fs.dtype == np.float32 and _nms_bilinear() is not None:
        edges = _canny_masked(np.where(near, fs, np.float32(0)), near, sigma)
    else:
        edges = _canny(np.where(near, fs, fs.dtype.type(low)), near, sigma)
    inner = own
    for _ in range(n_band):
        inner = _erode4(inner)
    vals = fs[edges & band & ~inner]
    level = float(np.median(vals)) if vals.size >= 8 else fallback
    if not low < level < float(fs.max()):
        level = fallback
    return level, low


def _upsample(a: np.ndarray, f: int) -> np.ndarray:
    """Nearest-neighbour upsampling by ``f`` (each value becomes an f x f block).

    Columns by ``np.repeat``, rows by copying whole repeated rows (faster than repeating along both axes
    or a 4D broadcast).
    """
    h, w = a.shape
    cols = np.repeat(a, f, axis=1)
    return np.broadcast_to(cols[:, None, :], (h, f, w * f)).reshape(h * f, w * f)


def _contour_field(seg: SegmentResult, fs: np.ndarray, near: np.ndarray, box: tuple, low: float, sigma: float) -> np.ndarray:
    """Full-resolution field of a crop ``box = (r0, r1, c0, c1)``, flattened to ``low`` outside ``near``, padded by 1.

    ``fs`` is the crop of the detection field (used as it is at full resolution); for binned detection
    the crop of the image is smoothed again (radius 3 sigma) and ``near`` upsampled.
    """
    r0, r1, c0, c1 = box
    fct = seg.factor
    if fct == 1:
        fr = fs
    else:
        fr = _gaussian(seg.image[r0:r1, c0:c1], sigma, truncate=3.0)
        fr *= fr.dtype.type(seg.sign)  # exact: sign is +-1
        near = _upsample(near, fct)[: r1 - r0, : c1 - c0]
    f = np.full((fr.shape[0] + 2, fr.shape[1] + 2), low, fr.dtype)
    np.copyto(f[1:-1, 1:-1], fr, where=near)
    return f
