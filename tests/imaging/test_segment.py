"""Reading, segmentation, contours and the analysis API on small synthetic images with known answers."""

import warnings

import numpy as np
import pytest
import tifffile
from pavedem.imaging import analyze_array, analyze_path
from pavedem.imaging.io import ImageReadError, read_image, to_grey
from pavedem.imaging.segment import SegmentConfig, segment
from pavedem.imaging.synthetic import _render, make_outline
from pavedem.shape import INDEX_NAMES, compute_indices, ga_floor
from PIL import Image
from scipy.ndimage import gaussian_filter
from skimage.draw import disk


def discs(shape=(200, 300), centres=((100, 80), (100, 220)), r=40, dark=True, blur=1.0):
    img = np.full(shape, 0.9 if dark else 0.1)
    for c in centres:
        img[disk(c, r, shape=shape)] = 0.1 if dark else 0.9
    return gaussian_filter(img, blur)


def test_disc_area_position_and_ccw_contour():
    res = analyze_array(discs(), 0.1, name="d")
    assert [r["particle_id"] for r in res.rows] == [1, 2]
    for row, cx in zip(res.rows, (8.0, 22.0), strict=True):
        assert row["d_eq_mm"] == pytest.approx(8.0, rel=0.01)
        assert row["centroid_x_mm"] == pytest.approx(cx, abs=0.02)
        assert row["centroid_y_mm"] == pytest.approx(10.0, abs=0.02)
        assert row["ga"] == pytest.approx(ga_floor(180), rel=0.02)
        c = res.contours[row["contour_key"]]
        assert c.dtype == np.float64 and c.shape[1] == 2
        assert not np.array_equal(c[0], c[-1])
        x, y = c.T
        assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # CCW (y up)
        assert np.abs(c.mean(axis=0)).max() < 0.05  # centred
        step = np.hypot(*np.diff(c, axis=0).T)
        assert step.mean() == pytest.approx(0.1, rel=0.05)  # one-pixel spacing


def test_polarity_is_detected():
    a = analyze_array(discs(dark=True), 0.1).rows
    b = analyze_array(discs(dark=False), 0.1).rows
    assert len(a) == len(b) == 2
    assert a[0]["area_mm2"] == pytest.approx(b[0]["area_mm2"], rel=0.01)


def test_touching_particles_are_split_and_border_particles_counted():
    img = discs(centres=((100, 100), (100, 170), (100, 0)), r=38)
    res = analyze_array(img, 1.0)
    assert len(res.rows) == 2
    assert res.images[0]["border_excluded"] == 1
    for r in res.rows:
        assert r["d_eq_mm"] == pytest.approx(76, rel=0.05)
    res = analyze_array(img, 1.0, segment_config=SegmentConfig(split=False))
    assert len(res.rows) == 1
    res = analyze_array(img, 1.0, segment_config=SegmentConfig(exclude_border=False))
    assert len(res.rows) == 3 and res.images[0]["border_excluded"] == 0


def test_single_crushed_particle_is_not_split():
    rng = np.random.default_rng(5)
    for _ in range(10):
        c = make_outline("greywacke", 10, rng) / 0.05
        img = _render([c + 200], (400, 400), rng) / 255.0
        assert len(analyze_array(img, 0.05).rows) == 1


def test_min_area_removes_specks():
    img = discs()
    img[5:8, 150:153] = 0.1
    res = analyze_array(img, 0.1, segment_config=SegmentConfig(min_area_px=64))
    assert len(res.rows) == 2 and res.images[0]["too_small"] >= 1


@pytest.mark.parametrize("kind", ["png8", "png16", "tif16", "tif_float", "jpg_rgb", "png_rgba"])
def test_formats_give_the_same_particle(tmp_path, kind):
    img = discs()
    p = tmp_path / f"x.{kind.split('_')[0][:3]}"
    if kind == "png8":
        Image.fromarray((img * 255).astype(np.uint8)).save(p)
    elif kind == "png16":
        Image.fromarray((img * 65535).astype(np.uint16)).save(p)
    elif kind == "tif16":
        tifffile.imwrite(p, (img * 65535).astype(np.uint16))
    elif kind == "tif_float":
        tifffile.imwrite(p, img.astype(np.float32))
    elif kind == "jpg_rgb":
        p = tmp_path / "x.jpg"
        Image.fromarray(np.repeat((img * 255).astype(np.uint8)[..., None], 3, 2)).save(p, quality=95)
    else:
        rgba = np.dstack([np.repeat((img * 255).astype(np.uint8)[..., None], 3, 2), np.full(img.shape, 255, np.uint8)])
        Image.fromarray(rgba).save(p)
    grey, sha = read_image(p)
    assert grey.shape == img.shape and len(sha) == 64
    assert 0 <= grey.min() and grey.max() <= 1
    rows = analyze_path(p, mm_per_px=0.1).rows
    assert len(rows) == 2
    assert rows[0]["d_eq_mm"] == pytest.approx(8.0, rel=0.01)
    assert rows[0]["image"] == p.name and rows[0]["image_sha256"] == sha


def test_small_binary_silhouette_png(tmp_path):
    """GAN-style 64 x 64 single-particle binary images go through the same path."""
    m = np.zeros((64, 64), np.uint8)
    m[disk((32, 30), 22)] = 255
    Image.fromarray(m).save(tmp_path / "gan_0001.png")
    rows = analyze_path(tmp_path / "gan_0001.png", mm_per_px=0.25).rows
    assert len(rows) == 1
    r = rows[0]
    assert r["d_eq_mm"] == pytest.approx(44 * 0.25, rel=0.02)
    assert r["circularity"] > 0.97 and r["ga"] < 1.3 * ga_floor(180)
    # the array API, bool input
    assert len(analyze_array(m > 0, 0.25).rows) == 1


def _render_at(c_mm, px_across, ang=0.0, shift=(0.0, 0.0), seed=0):
    rng = np.random.default_rng(seed)
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    c = c_mm @ rot.T
    s = np.ptp(c_mm, axis=0).max() / px_across  # mm per px
    px = np.column_stack([c[:, 0] / s, -c[:, 1] / s])
    size = int(px_across * 1.6) + 40
    img = _render([px + size / 2 + np.asarray(shift)], (size, size), rng) / 255.0
    rows = analyze_array(img, s).rows
    assert len(rows) == 1
    return rows[0]


KEYS = ("ga", "form2d", "sphericity_area", "sphericity_perimeter", "sphericity_circle_ratio", "circularity")


@pytest.mark.parametrize("mineral", ["basalt", "greywacke"])
def test_image_rotation_and_translation_change_indices_less_than_3_percent(mineral):
    c = make_outline(mineral, 10.0, np.random.default_rng(11))
    base = _render_at(c, 250)
    for ang, shift in ((0.4, (0.3, 0.7)), (1.3, (10.5, -4.25)), (2.9, (-7.1, 3.3)), (np.pi / 4, (0, 0))):
        r = _render_at(c, 250, ang, shift, seed=1)
        for k in KEYS:
            assert r[k] == pytest.approx(base[k], rel=0.03), (k, ang)


@pytest.mark.parametrize("mineral", ["basalt", "greywacke"])
def test_resolution_100_200_400_px_changes_indices_less_than_5_percent(mineral):
    c = make_outline(mineral, 10.0, np.random.default_rng(12))
    rows = [_render_at(c, px) for px in (100, 200, 400)]
    for k in KEYS:
        v = [r[k] for r in rows]
        assert max(v) / min(v) < 1.05, (k, v)


def test_canny_level_places_boundary_at_the_edge_despite_uneven_contrast():
    """A particle lighter than the others (another mineral): its boundary stays at its own mid-edge."""
    img = np.full((200, 300), 0.9)
    img[disk((100, 80), 40)] = 0.1
    img[disk((100, 220), 40)] = 0.45  # weak contrast: the global Otsu level sits near its dark side
    img = gaussian_filter(img, 2.0)
    rows = analyze_array(img, 0.1).rows
    assert len(rows) == 2
    assert rows[0]["d_eq_mm"] == pytest.approx(8.0, rel=0.01)
    assert rows[1]["d_eq_mm"] == pytest.approx(rows[0]["d_eq_mm"], rel=0.003)


# ---- bad input ---------------------------------------------------------------------------------


def test_bad_pixel_sizes():
    for s in (0, -1, np.nan, np.inf, "x"):
        with pytest.raises(ValueError, match="mm_per_px"):
            analyze_array(discs(), s)


def test_empty_and_corrupt_files(tmp_path):
    (tmp_path / "empty.png").write_bytes(b"")
    (tmp_path / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage" * 10)
    (tmp_path / "corrupt.tif").write_bytes(b"II*\x00garbage")
    for name, msg in (("empty.png", "empty"), ("corrupt.png", "cannot read"), ("corrupt.tif", "cannot read")):
        with pytest.raises(ImageReadError, match=msg):
            analyze_path(tmp_path / name, mm_per_px=0.1)
    # in a folder, bad files are skipped with a warning and good ones analysed
    Image.fromarray((discs() * 255).astype(np.uint8)).save(tmp_path / "good.png")
    with pytest.warns(UserWarning, match="skipped"):
        res = analyze_path(tmp_path, mm_per_px=0.1)
    assert len(res.rows) == 2
    assert {r["image"] for r in res.images if "error" in r} == {"empty.png", "corrupt.png", "corrupt.tif"}


def test_stacks_are_rejected(tmp_path):
    tifffile.imwrite(tmp_path / "stack.tif", np.zeros((3, 50, 50), np.uint8), photometric="minisblack")
    with pytest.raises(ImageReadError, match="multi-page|3D"):
        analyze_path(tmp_path / "stack.tif", mm_per_px=0.1)
    with pytest.raises(ImageReadError, match="3D stack"):
        to_grey(np.zeros((5, 50, 50)))
    with pytest.raises(ImageReadError, match="3D stack"):
        to_grey(np.zeros((50, 50, 2)))


@pytest.mark.parametrize("img", [np.zeros((80, 80)), np.ones((80, 80)), np.full((80, 80), 0.5)])
def test_images_without_particles_give_empty_result_with_warning(img):
    with pytest.warns(UserWarning, match="no particle"):
        res = analyze_array(img, 0.1)
    assert res.rows == [] and res.images[0]["particles"] == 0
    assert res.table().num_rows == 0


def test_noise_only_image_gives_no_nan_row():
    """Uniform noise segments into a few specks: each one is a full row of finite indices."""
    rng = np.random.default_rng(0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = analyze_array(rng.random((120, 120)), 0.1)
    assert len(res.rows) == res.images[0]["particles"] >= 1
    for r in res.rows:
        values = [r[k] for k in (*INDEX_NAMES, "efd_2", "centroid_x_mm", "centroid_y_mm")]
        assert all(isinstance(v, float) and np.isfinite(v) for v in values), r


def test_missing_scale_is_a_clear_error(tmp_path):
    Image.fromarray((discs() * 255).astype(np.uint8)).save(tmp_path / "a.png")
    with pytest.raises(ValueError, match="no pixel size"):
        analyze_path(tmp_path)
    (tmp_path / "scale.csv").write_text("image,mm_per_px\na.png,0.1\n")
    assert len(analyze_path(tmp_path).rows) == 2


def test_segment_rejects_bad_config_and_input():
    with pytest.raises(ValueError, match="polarity"):
        SegmentConfig(polarity="grey")
    with pytest.raises(ValueError, match="method"):
        SegmentConfig(method="cellpose")
    with pytest.raises(ValueError, match="2D"):
        segment(np.zeros((4, 4, 4)))


def test_instance_mask_input():
    m = np.zeros((120, 200), np.int32)
    m[disk((60, 50), 30)] = 7
    m[disk((60, 140), 25)] = 3
    m[disk((0, 100), 10)] = 9  # on the border
    res = analyze_array(None, 0.5, mask=m)
    assert len(res.rows) == 2 and res.images[0]["border_excluded"] == 1
    d = sorted(r["d_eq_mm"] for r in res.rows)
    assert d == pytest.approx([25, 30], rel=0.02)
    assert compute_indices(res.contours[res.rows[0]["contour_key"]])["ga"] == pytest.approx(res.rows[0]["ga"])


# --- the fast paths of particle_contours / segment reproduce the library routines they replace ---------


def test_segment_objects_are_the_bounding_boxes_of_the_final_labels():
    from scipy import ndimage as ndi

    # two touching pairs (split), a speck (dropped as too small) and a border particle (dropped)
    img = discs(shape=(220, 420), centres=((100, 70), (100, 145), (110, 300), (110, 372), (215, 200)), r=38)
    img[40:43, 230:233] = 0.1
    seg = segment(img)
    assert seg.labels.max() == 4 and seg.n_border == 1
    assert seg.objects == ndi.find_objects(seg.labels)


def test_upsample_repeats_each_label_into_a_block():
    from pavedem.imaging.segment import _upsample

    lab = np.random.default_rng(0).integers(0, 5, (7, 9))
    for f in (1, 2, 3):
        assert np.array_equal(_upsample(lab, f), np.repeat(np.repeat(lab, f, 0), f, 1))
