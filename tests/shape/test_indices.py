"""Shape indices on outlines with known answers, invariance, and input validation."""

import itertools

import numpy as np
import pytest
import shapely
from pavedem.shape import (
    ShapeConfig,
    classify,
    compute_indices,
    elliptic_fourier,
    form2d,
    ga_floor,
    gradient_angularity,
    gradient_angularity_pixel,
    sieve_size,
)
from pavedem.shape import indices as I


def ellipse(a, b, n=4000):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([a * np.cos(t), b * np.sin(t)])


def regular(k, r=1.0, rot=0.0):
    t = 2 * np.pi * np.arange(k) / k + rot
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def rounded_square(side=1.0, rc=0.2):
    h = side / 2 - rc
    return np.asarray(shapely.box(-h, -h, h, h).buffer(rc, quad_segs=128).exterior.coords)[:-1]


def star(k=5, ri=0.4):
    t = np.arange(2 * k) * np.pi / k
    r = np.where(np.arange(2 * k) % 2 == 0, 1.0, ri)
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def rough_circle(amp, k=40, n=4000):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 1 + amp * np.cos(k * t)
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def ramanujan(a, b):
    h = ((a - b) / (a + b)) ** 2
    return np.pi * (a + b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))


CIRCLE, SQUARE, TRIANGLE = ellipse(1, 1), regular(4, rot=np.pi / 4), regular(3)


@pytest.mark.parametrize(
    "contour, expected",
    [
        (CIRCLE, {"circularity": 1, "aspect_ratio": 1, "sphericity_area": 1, "sphericity_diameter": 1,
                  "sphericity_circle_ratio": 1, "sphericity_perimeter": 1, "sphericity_width_length": 1,
                  "solidity": 1, "convexity": 1, "d_eq_mm": 2, "feret_max_mm": 2, "feret_min_mm": 2,
                  "sieve_size_mm": 2}),
        (ellipse(2, 1), {"circularity": 4 * np.pi * 2 * np.pi / ramanujan(2, 1) ** 2, "aspect_ratio": 2,
                         "sphericity_area": 0.5, "sphericity_diameter": np.sqrt(2) / 2,
                         "sphericity_circle_ratio": 0.5, "sphericity_width_length": 0.5,
                         "sphericity_perimeter": 2 * np.pi * np.sqrt(2) / ramanujan(2, 1), "form2d": 4 * np.log(2)}),
        (ellipse(4, 1), {"aspect_ratio": 4, "sphericity_area": 0.25, "sphericity_circle_ratio": 0.25,
                         "sphericity_width_length": 0.25, "sphericity_perimeter": 2 * np.pi * 2 / ramanujan(4, 1),
                         "form2d": 4 * np.log(4)}),
        (SQUARE, {"circularity": np.pi / 4, "aspect_ratio": 1, "sphericity_area": 2 / np.pi,
                  "sphericity_circle_ratio": np.sqrt(0.5), "sphericity_perimeter": np.sqrt(np.pi) / 2,
                  "feret_min_mm": np.sqrt(2), "feret_max_mm": 2, "sieve_size_mm": np.sqrt(2)}),
        (TRIANGLE, {"circularity": np.pi * np.sqrt(3) / 9, "aspect_ratio": 2 / np.sqrt(3),
                    "sphericity_area": (3 * np.sqrt(3) / 4) / np.pi, "sphericity_circle_ratio": 0.5,
                    "feret_min_mm": 1.5, "feret_max_mm": np.sqrt(3)}),
    ],
    ids=["circle", "ellipse2", "ellipse4", "square", "triangle"],
)  # fmt: skip
def test_closed_forms_within_1_percent(contour, expected):
    got = compute_indices(contour)
    for k, v in expected.items():
        assert got[k] == pytest.approx(v, rel=0.01), k


def test_form2d_of_circle_is_near_zero():
    assert form2d(CIRCLE) < 0.01
    assert compute_indices(CIRCLE)["form2d"] < 0.02  # on the 180-point resampling


def test_corner_sensitive_indices_order_round_to_angular():
    shapes = [CIRCLE, rounded_square(), SQUARE, TRIANGLE]
    idx = [compute_indices(s) for s in shapes]
    ang = [d["radius_angularity"] for d in idx]
    rnd = [d["roundness"] for d in idx]
    assert ang == sorted(ang) and len(set(np.round(ang, 6))) == 4, ang
    assert rnd == sorted(rnd, reverse=True) and len(set(np.round(rnd, 6))) == 4, rnd
    assert rnd[0] == pytest.approx(1.0, abs=0.02)
    # rounded square: corner radius 0.2 over inscribed radius 0.5, within the smoothing tolerance
    assert rnd[1] == pytest.approx(0.4, abs=0.06)


@pytest.mark.parametrize("shape", [CIRCLE, ellipse(4, 1), rounded_square(), SQUARE, TRIANGLE])
def test_ga_of_convex_outlines_is_the_documented_floor(shape):
    # monotonic turning telescopes: GA = 3240 / n whatever the form or the corner sharpness
    assert gradient_angularity(shape) == pytest.approx(ga_floor(180), rel=1e-6)
    assert gradient_angularity(shape, n_points=360) == pytest.approx(ga_floor(360), rel=1e-6)


def test_ga_grows_with_roughness_amplitude():
    # 16 bumps: wavelength 11 sampling points, resolved by the default sampling
    amps = [0.02, 0.04, 0.08, 0.16]
    ga = [gradient_angularity(rough_circle(a, k=16)) for a in amps]
    assert all(b > a for a, b in itertools.pairwise(ga)), ga
    assert ga[0] > 1.05 * ga_floor(180)
    # bumps too gentle to reverse the turning of the outline leave GA at the floor (eq. 1 telescopes)
    assert gradient_angularity(rough_circle(0.001, k=16)) == pytest.approx(ga_floor(180), rel=1e-6)


def test_star_has_more_ga_than_its_hull():
    s = star()
    hull = np.asarray(shapely.convex_hull(shapely.Polygon(s)).exterior.coords)[:-1]
    assert gradient_angularity(s) > 2 * gradient_angularity(hull)


def _rotate(c, ang):
    r = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    return c @ r.T


@pytest.mark.parametrize("ang", [0.3, 1.0, 2.2, 4.0])
def test_indices_invariant_to_rotation_translation_and_start_point(ang):
    rng = np.random.default_rng(3)
    from pavedem.imaging.synthetic import make_outline

    c = make_outline("basalt", 10.0, rng)
    base = compute_indices(c)
    moved = compute_indices(np.roll(_rotate(c, ang), 37, axis=0) + [123.4, -56.7])
    for k in ("ga", "form2d", "sphericity_area", "sphericity_perimeter", "circularity", "roundness"):
        assert moved[k] == pytest.approx(base[k], rel=0.03), k
    for k in ("area_mm2", "feret_max_mm", "feret_min_mm", "sieve_size_mm"):
        assert moved[k] == pytest.approx(base[k], rel=1e-3), k
    for k in ("efd_2", "efd_3", "efd_5"):  # re-sampling from another start point moves the vertices
        assert moved[k] == pytest.approx(base[k], rel=0.02), k


def test_orientation_and_repeated_point_do_not_matter():
    c = TRIANGLE
    a = compute_indices(c)
    b = compute_indices(np.vstack([c[::-1], c[-1:]]))
    assert a == pytest.approx(b)


def test_efd_circle_has_only_first_harmonic_and_symmetric_shapes_no_even_ones():
    e = elliptic_fourier(CIRCLE, order=8)
    assert np.abs(e[1:]).max() < 1e-3
    assert np.hypot(e[0, 0], e[0, 2]) == pytest.approx(1.0)  # normalised size
    # arc-length parametrisation of an ellipse has odd harmonics only (point symmetry)
    e = elliptic_fourier(ellipse(3, 1), order=8)
    assert np.abs(e[1::2]).max() < 1e-6 and np.abs(e[2]).max() > 1e-3


def test_sieve_size_of_rectangle_and_bounds():
    rect = np.array([[0, 0], [2, 0], [2, 1], [0, 1]], float)
    assert sieve_size(rect) == pytest.approx(2.0, rel=1e-6)
    d = compute_indices(star(7, 0.6))
    assert d["feret_min_mm"] - 1e-9 <= d["sieve_size_mm"] <= d["feret_max_mm"] + 1e-9


def test_all_values_finite_and_classes():
    d = compute_indices(star())
    assert all(np.isfinite(v) for k, v in d.items() if not k.endswith("_class"))
    assert d["ga_class"] is None  # no calibrated AIMS scale factor by default
    assert d["form2d_class"] in ("circular", "semi-circular", "semi-elongated", "elongated")
    cfg = ShapeConfig(ga_class_factor=100.0)
    assert compute_indices(CIRCLE, cfg)["ga_class"] == "low"  # 18.0 * 100 < 2100
    th = ((1.0, 2.0), ("a", "b", "c"))
    assert [classify(v, th) for v in (0.5, 1.0, 1.5, 2.5)] == ["a", "b", "b", "c"]
    with pytest.raises(ValueError):
        classify(1.0, ((2.0, 1.0), ("a", "b", "c")))


def test_pixel_ga_carries_staircase_noise_unlike_default():
    from scipy.ndimage import gaussian_filter
    from skimage.draw import disk, polygon
    from skimage.measure import find_contours

    pix, default = [], []
    for r in (50, 100, 200):  # discs 100, 200 and 400 px across
        m = np.zeros((2 * r + 20, 2 * r + 20), bool)
        m[disk((r + 10, r + 10), r)] = True
        pix.append(gradient_angularity_pixel(m))
        # the pipeline's contour: 0.5 iso-line of the mask after a 0.8 px Gaussian
        c = find_contours(gaussian_filter(m.astype(float), 0.8), 0.5)[0][:-1]
        default.append(gradient_angularity(c[:, ::-1]))
    # pixel staircases read as angularity: far above the floor of the >= 360 points these discs have
    assert min(pix) > 2 * ga_floor(360)
    assert max(default) / min(default) < 1.05
    assert max(default) < 1.1 * ga_floor(180)
    # the same square, aligned with the grid or rotated by 22.5 degrees
    sq = []
    for rot in (0.0, np.pi / 8):
        v = regular(4, 60, rot + np.pi / 4) + 80
        m = np.zeros((160, 160), bool)
        m[polygon(v[:, 1], v[:, 0], m.shape)] = True
        sq.append(gradient_angularity_pixel(m))
    assert sq[1] > 1.5 * sq[0]


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((5, 3)), "shape"),
        (np.array([[0, 0], [1, 0], [np.nan, 1]]), "NaN"),
        (np.array([[0, 0], [1, 1]]), "at least 3"),
        (np.array([[0, 0], [1, 1], [2, 2]]), "no area"),
        (np.array([[0, 0], [1, 1], [1, 0], [0, 1]]), "self-intersect|no area"),
    ],
)
def test_bad_contours_raise_clear_errors(bad, match):
    with pytest.raises(ValueError, match=match):
        compute_indices(bad)


def test_bad_config_raises():
    with pytest.raises(ValueError, match="n_points"):
        ShapeConfig(n_points=5)
    with pytest.raises(ValueError, match="form_step_deg"):
        ShapeConfig(form_step_deg=7)
    with pytest.raises(ValueError, match="ga_class_factor"):
        ShapeConfig(ga_class_factor=0)


def test_roundness_does_not_depend_on_where_the_outline_starts():
    # two sharp and two rounded corners: a start point inside a corner must not lose that corner
    pts = []
    for k, (x, y) in enumerate([(-1, -1), (1, -1), (1, 1), (-1, 1)]):
        r = 0.4 if k % 2 else 0.0
        cx, cy = x - np.sign(x) * r, y - np.sign(y) * r
        a0 = np.arctan2(y, x) - np.pi / 4
        pts += [(cx + r * np.cos(a), cy + r * np.sin(a)) for a in np.linspace(a0, a0 + np.pi / 2, 20)]
    c = I.resample(I.as_contour(np.array(pts)), n=720)
    vals = [I.wadell_roundness(np.roll(c, -s, axis=0), 1.0) for s in range(0, 720, 9)]
    assert max(vals) - min(vals) < 0.02 * np.mean(vals), (min(vals), max(vals))
