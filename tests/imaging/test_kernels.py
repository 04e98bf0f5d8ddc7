"""The compiled imaging kernels (``pavedem._core``, crate ``imaging-kernels``) against the scipy and
scikit-image routines they reproduce, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage as ndi
from skimage.feature import canny
from skimage.measure import find_contours

from pavedem import _core
from pavedem.imaging.segment import (
    SegmentConfig,
    _gauss_weights,
    _largest_closed,
    _largest_iso_loop,
    _upsample,
    particle_contours,
    segment,
)


def _smooth_field(rng, shape, sigma=3.0):
    f = ndi.gaussian_filter(rng.random(shape), sigma)
    f = (f - f.min()) / (f.max() - f.min())
    f[:2], f[-2:], f[:, :2], f[:, -2:] = 0, 0, 0, 0  # closed lines only, as particle crops are padded
    return f


def test_correlate1d_matches_scipy():
    a = np.random.default_rng(3).random((41, 57)).astype(np.float32)
    for sigma, mode, truncate in ((1.0, "constant", 4.0), (0.5, "reflect", 4.0), (1.0, "reflect", 3.0), (2.5, "reflect", 4.0)):
        w = _gauss_weights(sigma, truncate)
        got = _core.correlate1d(_core.correlate1d(a, w, 0, mode), w, 1, mode)
        assert np.array_equal(got, ndi.gaussian_filter(a, sigma, mode=mode, truncate=truncate))
    for axis in (0, 1):
        got = _core.correlate1d(_core.correlate1d(a, np.array([-1.0, 0, 1]), axis, "reflect"), np.array([1.0, 2, 1]), 1 - axis, "reflect")
        assert np.array_equal(got, ndi.sobel(a, axis=axis))
    w = np.array([0.1, 0.5, 0.3, 0.1])  # neither symmetric nor odd: scipy's general path
    for mode in ("reflect", "constant"):
        assert np.array_equal(_core.correlate1d(a, w, 1, mode), ndi.correlate1d(a, w, 1, mode=mode, cval=0.0))
    tiny = a[:2, :3].copy()  # lines shorter than the kernel: reflected more than once
    w = _gauss_weights(1.0, 4.0)
    assert np.array_equal(_core.correlate1d(tiny, w, 0, "reflect"), ndi.correlate1d(tiny, w, 0, mode="reflect"))
    with pytest.raises(ValueError, match="mode"):
        _core.correlate1d(a, w, 0, "wrap")


@pytest.mark.parametrize("seed", range(4))
def test_canny_matches_skimage(seed):
    rng = np.random.default_rng(seed)
    img = (_smooth_field(rng, (70, 90), sigma=2.0) + 0.02 * rng.standard_normal((70, 90))).astype(np.float32)
    mask = ndi.gaussian_filter(rng.random((70, 90)), 6) > 0.48
    for m in (mask, np.ones_like(mask)):
        ref = canny(img, sigma=1.0, mask=m)
        assert ref.any()
        got = _core.canny_masked(np.where(m, img, np.float32(0)), m, _gauss_weights(1.0, 4.0))
        assert np.array_equal(got, ref)


@pytest.mark.parametrize("seed", range(6))
def test_iso_loop_matches_skimage_find_contours_point_for_point(seed):
    f = _smooth_field(np.random.default_rng(seed), (60 + 7 * seed, 80))  # several loops, saddles, holes
    for level in (0.35, 0.5, 0.62):
        ref = _largest_closed(find_contours(f, level))
        got = _largest_iso_loop(f, level)
        assert (ref is None) == (got is None)
        if ref is not None:
            assert got.shape == ref.shape
            assert np.array_equal(got, ref)  # same points, same start, same direction


def test_iso_loop_float32_exact_levels_and_border_lines_match_skimage():
    f = _smooth_field(np.random.default_rng(11), (60, 70)).astype(np.float32)
    for level in (0.3, 0.45, float(np.float32(0.55)), 0.55):
        ref = _largest_closed(find_contours(f.astype(np.float64), level))
        assert np.array_equal(_largest_iso_loop(f, level), ref)
    # a value equal to the level on the line: the kernel hands the field to skimage
    level = float(f[30, 35])
    assert _core.largest_iso_loop(f, level)[1] or f[30, 35] <= level
    assert np.array_equal(_largest_iso_loop(f, level), _largest_closed(find_contours(f.astype(np.float64), level)))
    # a value equal to the level far from the line (no neighbour above it) keeps the kernel's own path
    g = f.copy()
    g[1, 1] = 0.5
    pts, fallback = _core.largest_iso_loop(g, 0.5)
    assert not fallback and np.array_equal(pts, _largest_closed(find_contours(g.astype(np.float64), 0.5)))
    # lines reaching the border are open: skimage decides (here: no closed loop)
    h = np.ones((20, 20))
    h[5:15, :] = 0.0
    assert _core.largest_iso_loop(h, 0.5) == (None, True)
    assert _largest_iso_loop(h, 0.5) is None


def _reference_contours(seg, cfg):
    """``particle_contours`` written with the library routines the kernel reproduces (the method of
    ``pavedem.imaging.segment``), for comparison."""
    lab, fct = seg.labels, seg.factor
    H, W = lab.shape
    HF, WF = seg.shape
    ps = -(-10 // fct)
    out = {}
    for i, sl in enumerate(ndi.find_objects(lab), start=1):
        rs0, rs1 = max(sl[0].start - ps, 0), min(sl[0].stop + ps, H)
        cs0, cs1 = max(sl[1].start - ps, 0), min(sl[1].stop + ps, W)
        crop = lab[rs0:rs1, cs0:cs1]
        own = crop == i
        d = ndi.distance_transform_cdt(~own, metric="taxicab")
        near = (d <= 8 // fct) & ((crop == 0) | own)
        band = d <= 4 // fct
        fs = seg.field[rs0:rs1, cs0:cs1]
        bg = near & ~own
        low = float(fs[bg].min()) if bg.any() else float(fs.min())
        edges = canny(np.where(near, fs, np.float32(0)), sigma=cfg.canny_sigma, mask=near)
        inner = ndi.binary_erosion(own, iterations=max(1, 3 // fct))
        vals = fs[edges & band & ~inner]
        level = float(np.median(vals)) if vals.size >= 8 else seg.level
        if not low < level < float(fs.max()):
            level = seg.level
        r0, r1, c0, c1 = rs0 * fct, min(rs1 * fct, HF), cs0 * fct, min(cs1 * fct, WF)
        if fct == 1:
            fr = fs
        else:
            fr = ndi.gaussian_filter(seg.image[r0:r1, c0:c1], cfg.sigma, truncate=3.0) * np.float32(seg.sign)
            near = _upsample(near, fct)[: r1 - r0, : c1 - c0]
        f = np.full((fr.shape[0] + 2, fr.shape[1] + 2), low, np.float32)
        np.copyto(f[1:-1, 1:-1], fr, where=near)
        c = _largest_closed(find_contours(f.astype(np.float64), level))
        if c is not None:
            out[i] = np.column_stack([c[:, 1] + c0 - 1, c[:, 0] + r0 - 1])
    return out


@pytest.mark.parametrize("binning", [1, 2])
def test_particle_contours_match_the_library_routines(binning):
    from pavedem.imaging.io import to_grey
    from pavedem.imaging.samples import _render, make_outline

    rng = np.random.default_rng(binning)
    mm_per_px = 0.04
    centres = [(60, 60), (190, 70), (70, 200), (200, 210)]  # px (x, y)
    outlines = [make_outline("basalt", d, rng) / mm_per_px * [1, -1] + c for d, c in zip((3.0, 4.0, 5.0, 6.0), centres)]
    img = to_grey(_render(outlines, (300, 300), rng))  # backlit, with noise and blur, as the sample set
    cfg = SegmentConfig(detect_binning=binning)
    seg = segment(img, cfg)
    assert seg.factor == binning and seg.labels.max() >= 3
    got, ref = particle_contours(seg, cfg), _reference_contours(seg, cfg)
    assert got.keys() == ref.keys()
    for k in ref:
        assert np.array_equal(got[k], ref[k])


def test_binning_histogram_and_gaussian_of_the_detection_step_match_numpy_and_scipy():
    from pavedem.imaging.segment import _bin, _gaussian

    g = np.random.default_rng(5).random((103, 131)).astype(np.float32)
    for f in (1, 2, 3):
        h, w = g.shape[0] // f, g.shape[1] // f
        ref = g[0 : h * f : f, 0 : w * f : f].copy()
        for dr in range(f):
            for dc in range(f):
                if dr or dc:
                    ref += g[dr : h * f : f, dc : w * f : f]
        ref *= np.float32(1.0 / f**2)
        assert np.array_equal(_bin(g, f), ref)
    assert np.array_equal(_gaussian(g, 0.5), ndi.gaussian_filter(g, 0.5))
    lo, hi = float(g.min()), float(g.max())
    k = 1023.0 / (hi - lo)
    ref = np.bincount(((g - lo) * k).astype(np.intp).ravel(), minlength=1024)
    assert np.array_equal(_core.histogram(g, np.float32(lo), np.float32(k), 1024), ref)
    with pytest.raises(ValueError, match="below lo"):
        _core.histogram(g, np.float32(0.5), np.float32(k), 1024)
    with pytest.raises(ValueError, match="binning factor"):
        _core.bin_mean(g, 0)


def test_png_reader_gives_pillows_array_and_leaves_other_layouts_to_pillow(tmp_path):
    import io as _io

    from PIL import Image

    from pavedem.imaging.io import _decode_png, read_raw

    rng = np.random.default_rng(0)
    a8 = rng.integers(0, 256, (37, 53, 4), dtype=np.uint8)
    images = {
        "grey8": Image.fromarray(a8[..., 0]),
        "grey16": Image.fromarray(rng.integers(0, 65536, (37, 53)).astype(np.uint16)),
        "rgb": Image.fromarray(a8[..., :3]),
        "rgba": Image.fromarray(a8),
        "palette": Image.fromarray(a8[..., :3]).convert("P"),
        "grey_alpha": Image.fromarray(a8[..., :2].copy(), "LA"),
        "bilevel": Image.fromarray(a8[..., 0] > 127),
    }
    for name, im in images.items():
        buf = _io.BytesIO()
        im.save(buf, format="PNG")
        data = buf.getvalue()
        fast = _decode_png(data)
        if name in ("palette", "grey_alpha", "bilevel"):
            assert fast is None, name
        else:
            ref = np.asarray(Image.open(_io.BytesIO(data)))
            assert fast.dtype == ref.dtype and np.array_equal(fast, ref), name
        (tmp_path / f"{name}.png").write_bytes(data)
        assert read_raw(tmp_path / f"{name}.png").size > 0
    assert _decode_png(b"\x89PNG\r\n\x1a\n garbage") is None  # Pillow reports corrupt files
    assert _decode_png(b"GIF89a") is None


@pytest.mark.parametrize("seed", range(3))
def test_label_regions_match_scipy_labels_boxes_and_filled_holes(seed):
    fg = ndi.gaussian_filter(np.random.default_rng(seed).random((90, 120)), 2) > 0.5
    fg[30:50, 40:70] = True
    fg[38:42, 50:55] = False  # a hole
    lab, boxes, areas = _core.label_regions(fg, False)
    ref, n = ndi.label(fg)
    assert n > 3 and np.array_equal(lab, ref)
    assert [(slice(a, b), slice(c, d)) for a, b, c, d in boxes.tolist()] == ndi.find_objects(ref)
    assert np.array_equal(areas, np.bincount(ref.ravel())[1:])
    filled, _, _ = _core.label_regions(fg, True)
    assert np.array_equal(filled > 0, ndi.binary_fill_holes(fg))


def test_solidities_match_the_qhull_area_of_the_pixel_corners():
    from scipy.spatial import ConvexHull

    fg = ndi.gaussian_filter(np.random.default_rng(7).random((120, 150)), 3) > 0.52
    lab, boxes, areas = _core.label_regions(fg, False)
    ids = np.flatnonzero(areas >= 10) + 1
    got = _core.solidities(lab, np.column_stack([ids, boxes[ids - 1]]).astype(np.int64))
    assert len(ids) > 5 and got.min() < 0.9
    for i, s in zip(ids, got):
        r, c = np.nonzero(lab == i)
        corners = np.concatenate([np.column_stack([r + dr, c + dc]) for dr in (-0.5, 0.5) for dc in (-0.5, 0.5)])
        assert s == pytest.approx(areas[i - 1] / ConvexHull(corners).volume, rel=1e-12)


def test_outline_kernels_match_the_numpy_formulas():
    from pavedem.shape import indices
    from pavedem.shape.geometry import as_contour, centroid, resample, roll_next

    rng = np.random.default_rng(4)
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    r = 1 + 0.3 * np.sin(3 * t) + 0.05 * rng.standard_normal(200)
    c = resample(as_contour(np.column_stack([r * np.cos(t), 0.6 * r * np.sin(t)])), n=180)
    p = centroid(c)
    # polar radii: the farthest crossing of each ray (numpy, all rays x edges at once)
    ang, r_got = indices._polar(c, 5.0, p)
    u = np.column_stack([np.cos(ang), np.sin(ang)])
    a, e = c - p, roll_next(c) - c
    den = u[:, :1] * e[None, :, 1] - u[:, 1:] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        tt = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den
        ss = (a[None, :, 0] * u[:, 1:] - a[None, :, 1] * u[:, :1]) / den
    ok = (np.abs(den) > 1e-15) & (ss >= 0) & (ss < 1) & (tt > 0)
    assert np.array_equal(r_got, np.where(ok, tt, -np.inf).max(axis=1))
    # calipers and the sieve square of the hull
    import shapely

    h = np.asarray(shapely.convex_hull(shapely.Polygon(c)).exterior.coords)[:-1]
    d = np.hypot(h[:, None, 0] - h[None, :, 0], h[:, None, 1] - h[None, :, 1])
    ed = roll_next(h) - h
    ed /= np.hypot(*ed.T)[:, None]
    pn = h[:, None, 0] * -ed[None, :, 1] + h[:, None, 1] * ed[None, :, 0]
    width = pn.max(0) - pn.min(0)
    k = int(np.argmin(width))
    pe = h[:, 0] * ed[k, 0] + h[:, 1] * ed[k, 1]
    f = indices.feret(h)
    assert f["feret_max"] == d.max() and f["feret_min"] == width[k] and f["length"] == pe.max() - pe.min()
    phi = np.linspace(0, np.pi / 2, 90, endpoint=False)
    cs, sn = np.cos(phi), np.sin(phi)
    px, py = h[:, 0, None] * cs - h[:, 1, None] * sn, h[:, 0, None] * sn + h[:, 1, None] * cs
    ref = np.maximum(px.max(0) - px.min(0), py.max(0) - py.min(0))
    assert np.array_equal(_core.square_sides(h, cs, sn), ref)
    with pytest.raises(ValueError, match="same length"):
        _core.square_sides(h, cs, sn[:-1])


def test_integer_images_scale_to_float32_as_numpy_does():
    from pavedem.imaging.io import to_grey

    rng = np.random.default_rng(1)
    for dt in (np.uint8, np.uint16):
        a = rng.integers(0, np.iinfo(dt).max, (31, 47), endpoint=True).astype(dt)
        scale = np.float32(1.0 / np.iinfo(dt).max)
        assert np.array_equal(_core.scale_to_f32(a, scale), np.multiply(a, scale, dtype=np.float32))
        assert np.array_equal(to_grey(a), np.multiply(a, scale, dtype=np.float32))
