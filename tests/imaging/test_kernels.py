"""The compiled imaging kernels (``pavedem._core``, crate ``imaging-kernels``) against the scipy and
scikit-image routines they reproduce, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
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
from scipy import ndimage as ndi
from skimage.feature import canny
from skimage.measure import find_contours


def _smooth_field(rng, shape, sigma=3.0):
    f = ndi.gaussian_filter(rng.random(shape), sigma)
    f = (f - f.min()) / (f.max() - f.min())
    f[:2], f[-2:], f[:, :2], f[:, -2:] = 0, 0, 0, 0  # closed lines only, as particle crops are padded
    return f


def test_correlate1d_matches_scipy():
    a = np.random.default_rng(3).random((41, 57)).astype(np.float32)
    for sigma, mode, truncate in (
        (1.0, "constant", 4.0),
        (0.5, "reflect", 4.0),
        (1.0, "reflect", 3.0),
        (2.5, "reflect", 4.0),
    ):
        w = _gauss_weights(sigma, truncate)
        got = _core.correlate1d(_core.correlate1d(a, w, 0, mode), w, 1, mode)
        assert np.array_equal(got, ndi.gaussian_filter(a, sigma, mode=mode, truncate=truncate))
    for axis in (0, 1):
        got = _core.correlate1d(
            _core.correlate1d(a, np.array([-1.0, 0, 1]), axis, "reflect"), np.array([1.0, 2, 1]), 1 - axis, "reflect"
        )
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
        assert ref is not None and got is not None, level  # every level of these fields has a closed loop
        assert got.shape == ref.shape
        assert np.array_equal(got, ref)  # same points, same start, same direction


def test_iso_loop_float32_exact_levels_and_border_lines_match_skimage():
    f = _smooth_field(np.random.default_rng(11), (60, 70)).astype(np.float32)
    for level in (0.3, 0.45, float(np.float32(0.55)), 0.55):
        ref = _largest_closed(find_contours(f.astype(np.float64), level))
        assert np.array_equal(_largest_iso_loop(f, level), ref)
    # a value equal to the level on the line: the kernel hands the field to skimage
    level = float(f[30, 35])
    assert _core.largest_iso_loop(f, level)[1]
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
    from pavedem.imaging.synthetic import _render, make_outline

    rng = np.random.default_rng(binning)
    mm_per_px = 0.04
    centres = [(60, 60), (190, 70), (70, 200), (200, 210)]  # px (x, y)
    outlines = [
        make_outline("basalt", d, rng) / mm_per_px * [1, -1] + c
        for d, c in zip((3.0, 4.0, 5.0, 6.0), centres, strict=True)
    ]
    img = to_grey(_render(outlines, (300, 300), rng))  # backlit, with noise and blur, as the sample set
    cfg = SegmentConfig(detect_binning=binning)
    seg = segment(img, cfg)
    assert seg.factor == binning and seg.labels.max() >= 3
    got, ref = particle_contours(seg, cfg), _reference_contours(seg, cfg)
    assert got.keys() == ref.keys() and len(ref) == seg.labels.max()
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

    from pavedem.imaging.io import _decode_png, read_raw
    from PIL import Image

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
    for i, s in zip(ids, got, strict=True):
        r, c = np.nonzero(lab == i)
        corners = np.concatenate([np.column_stack([r + dr, c + dc]) for dr in (-0.5, 0.5) for dc in (-0.5, 0.5)])
        assert s == pytest.approx(areas[i - 1] / ConvexHull(corners).volume, rel=1e-12)


def _wobbly(seed: int, n: int = 200, lobes: int = 3) -> np.ndarray:
    """A non-convex, noisy closed outline (CCW, mm-like units)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 1 + 0.3 * np.sin(lobes * t) + 0.05 * rng.standard_normal(n)
    return np.column_stack([r * np.cos(t), 0.6 * r * np.sin(t)])


def test_outline_kernels_match_the_numpy_formulas():
    import shapely
    from pavedem.shape import indices
    from pavedem.shape.geometry import as_contour, centroid, resample, roll_next

    c = resample(as_contour(_wobbly(4)), n=180)
    p = centroid(c)
    # polar radii: the farthest crossing of each ray (numpy, all rays x edges at once)
    ang, r_got = indices.polar_radii(c, 5.0)
    np.testing.assert_array_equal(ang, np.radians(np.arange(0.0, 360.0, 5.0)))
    u = np.column_stack([np.cos(ang), np.sin(ang)])
    a, e = c - p, roll_next(c) - c
    den = u[:, :1] * e[None, :, 1] - u[:, 1:] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        tt = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den
        ss = (a[None, :, 0] * u[:, 1:] - a[None, :, 1] * u[:, :1]) / den
    ok = (np.abs(den) > 1e-15) & (ss >= 0) & (ss < 1) & (tt > 0)
    np.testing.assert_allclose(r_got, np.where(ok, tt, -np.inf).max(axis=1), rtol=1e-14)
    # calipers and the sieve square of the hull, by brute force over pairs, edges and angles
    h = np.asarray(shapely.convex_hull(shapely.Polygon(c)).exterior.coords)[:-1]
    d = np.hypot(h[:, None, 0] - h[None, :, 0], h[:, None, 1] - h[None, :, 1])
    ed = roll_next(h) - h
    ed /= np.hypot(*ed.T)[:, None]
    pn = h[:, None, 0] * -ed[None, :, 1] + h[:, None, 1] * ed[None, :, 0]
    width = pn.max(0) - pn.min(0)
    k = int(np.argmin(width))
    pe = h[:, 0] * ed[k, 0] + h[:, 1] * ed[k, 1]
    f = indices.feret(h)
    np.testing.assert_allclose(
        [f["feret_max"], f["feret_min"], f["length"]], [d.max(), width[k], np.ptp(pe)], rtol=1e-13
    )

    def sides(phi):
        cs, sn = np.cos(phi), np.sin(phi)
        px, py = h[:, 0, None] * cs - h[:, 1, None] * sn, h[:, 0, None] * sn + h[:, 1, None] * cs
        return np.maximum(np.ptp(px, axis=0), np.ptp(py, axis=0))

    phi = np.linspace(0, np.pi / 2, 360, endpoint=False)
    best = phi[np.argmin(sides(phi))] + np.linspace(-phi[1], phi[1], 41)
    assert indices.sieve_size(h) == pytest.approx(sides(best).min(), rel=1e-13)


def _ga_reference(c: np.ndarray, sigma: float) -> float:
    """GA of a resampled CCW outline with scipy's wrap-mode Gaussian and numpy's unwrap."""
    from scipy.ndimage import gaussian_filter1d

    s = gaussian_filter1d(c, sigma, axis=0, mode="wrap") if sigma > 0 else c
    d = np.roll(s, -1, axis=0) - np.roll(s, 1, axis=0)
    th = np.degrees(np.unwrap(np.arctan2(-d[:, 0], d[:, 1])))
    return 3.0 * np.abs(np.concatenate([th, th[:3] + 360.0])[3:] - th).mean()


def _roundness_reference(c: np.ndarray, r_ins: float, sigma_frac: float) -> float:
    """Wadell roundness as documented in pavedem.shape.indices.wadell_roundness, in numpy (lstsq circles)."""
    from scipy.ndimage import gaussian_filter1d

    n = len(c)
    ds = np.hypot(*(np.roll(c, -1, axis=0) - c).T).sum() / n
    s = gaussian_filter1d(c, sigma_frac * r_ins / ds, axis=0, mode="wrap")
    cn, cp = np.roll(s, -1, axis=0), np.roll(s, 1, axis=0)
    d1, d2 = (cn - cp) / 2, cn - 2 * s + cp
    kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(*d1.T) ** 3

    def kasa(p):
        a = np.column_stack([p[:, 0], p[:, 1], np.ones(len(p))])
        sol = np.linalg.lstsq(a, (p**2).sum(1), rcond=None)[0]
        r2 = sol[2] + (sol[0] / 2) ** 2 + (sol[1] / 2) ** 2
        return np.sqrt(r2) if r2 > 0 else np.inf

    corner = kappa * r_ins > 1
    if corner.all():
        return min(1.0, kasa(s) / r_ins)
    start = int(np.argmin(corner))
    radii, run = [], []
    for i in list(range(start, n)) + list(range(start)) + [None]:
        if i is not None and corner[i]:
            run.append(i)
        elif run:
            radii.append(min(1 / kappa[run].max() if len(run) < 3 else kasa(s[run]), r_ins))
            run = []
    return float(np.mean(radii)) / r_ins if radii else 1.0


def test_shape_kernels_match_numpy_scipy_and_shapely():
    import shapely
    from pavedem.shape import compute_indices, elliptic_fourier, gradient_angularity, wadell_roundness
    from pavedem.shape.geometry import as_contour, resample

    for seed, lobes in [(5, 3), (6, 5), (7, 2)]:
        raw = as_contour(_wobbly(seed, lobes=lobes))
        # resampling: np.interp along the arc length
        closed = np.vstack([raw, raw[:1]])
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
        t = np.arange(180) * (s[-1] / 180)
        c = resample(raw, n=180)
        np.testing.assert_allclose(
            c, np.column_stack([np.interp(t, s, closed[:, i]) for i in (0, 1)]), rtol=0, atol=1e-14
        )
        for sigma in (0.0, 2.0, 7.5):
            assert gradient_angularity(raw, sigma=sigma) == pytest.approx(_ga_reference(c, sigma), rel=1e-12)
        for r_ins, frac in [(0.3, 0.1), (0.3, 0.5), (2.0, 0.9)]:  # the last smooths over more than the outline
            assert wadell_roundness(raw, r_ins, sigma_frac=frac) == pytest.approx(
                _roundness_reference(c, r_ins, frac), rel=1e-9
            )
        # Fourier: the coefficients by their defining sums, the amplitudes from the normalised descriptors
        d = np.diff(np.vstack([c, c[:1]]), axis=0)
        dt = np.hypot(*d.T)
        tt = np.concatenate([[0.0], np.cumsum(dt)])
        n = np.arange(1, 11)[:, None]
        phi = 2 * np.pi * n * tt / tt[-1]
        k = tt[-1] / (2 * n**2 * np.pi**2)
        dcos, dsin = np.diff(np.cos(phi), axis=1), np.diff(np.sin(phi), axis=1)
        ref = np.column_stack([k[:, 0] * (dcos @ (d[:, 0] / dt)), k[:, 0] * (dsin @ (d[:, 0] / dt)),
                               k[:, 0] * (dcos @ (d[:, 1] / dt)), k[:, 0] * (dsin @ (d[:, 1] / dt))])  # fmt: skip
        np.testing.assert_allclose(elliptic_fourier(c, 10, normalize=False), ref, rtol=0, atol=1e-13)
        got = compute_indices(raw)
        amp = np.sqrt((elliptic_fourier(c, 10) ** 2).sum(axis=1))
        np.testing.assert_allclose([got[f"efd_{i}"] for i in range(2, 11)], amp[1:], rtol=1e-11)
        # polygon measures against shapely (GEOS)
        poly = shapely.Polygon(c)
        hull = shapely.convex_hull(poly)
        assert got["area_mm2"] == pytest.approx(poly.area, rel=1e-13)
        assert got["solidity"] == pytest.approx(poly.area / hull.area, rel=1e-13)
        assert got["convexity"] == pytest.approx(hull.length / poly.length, rel=1e-13)
        assert got["r_circumscribed_mm"] == pytest.approx(shapely.minimum_bounding_radius(hull), rel=1e-12)
        tol = 1e-5 * np.sqrt(poly.area)
        r_geos = shapely.maximum_inscribed_circle(poly, tolerance=tol).length
        # both are within their tolerance below the true radius
        assert abs(got["r_inscribed_mm"] - r_geos) <= 1e-4 * np.sqrt(poly.area) + tol


def test_shape_kernels_refuse_bad_input():
    c = _wobbly(8)
    for call, match in [
        (lambda: _core.resample_closed(c, 2), "n must be >= 3"),
        (lambda: _core.resample_closed(c[:2], 10), ">= 3 finite"),
        (lambda: _core.gradient_angularity(np.where(np.arange(len(c))[:, None] == 3, np.nan, c), 2.0), ">= 3 finite"),
        (lambda: _core.wadell_roundness(c, 0.0, 0.1), "r_inscribed must be > 0"),
        (lambda: _core.polar_radii(c, (0.0, 0.0), 0.0), "step_deg"),
        (lambda: _core.efd_coefficients(c, 0), "order"),
        (lambda: _core.sieve_size(c, 0), "n_angles"),
        (lambda: _core.shape_measures(c, 2.0, 5.0, 10, 0.1, 0.0, 360), "inscribed_tol"),
    ]:
        with pytest.raises(ValueError, match=match):
            call()


def test_integer_images_scale_to_float32_as_numpy_does():
    from pavedem.imaging.io import to_grey

    rng = np.random.default_rng(1)
    for dt in (np.uint8, np.uint16):
        a = rng.integers(0, np.iinfo(dt).max, (31, 47), endpoint=True).astype(dt)
        scale = np.float32(1.0 / np.iinfo(dt).max)
        assert np.array_equal(_core.scale_to_f32(a, scale), np.multiply(a, scale, dtype=np.float32))
        assert np.array_equal(to_grey(a), np.multiply(a, scale, dtype=np.float32))
