"""Geometry (pavedem.shape.geometry): outline validation, polygon moments, principal frame, pebble-union mass
properties, each one implementation used by the indices, the templates, the fidelity report and the engine."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from pavedem.shape.fidelity import clump_fidelity
from pavedem.shape.geometry import (
    as_contour,
    centroid,
    pebble_mass_properties,
    pebble_union,
    polygon_mass_properties,
    principal_frame,
    signed_area,
    validate_outline,
)
from pavedem.shape.templates import SIZE_DEFINITIONS, template_size
from shape_helpers import l_shape, lobed, rectangle, regular_polygon

SHAPES = {
    "L": l_shape(),
    "rect": rectangle(4.0, 1.0, 10, centre=(5.0, -2.0), angle=np.radians(30)),
    "lobed": lobed(),
}
#: Pebbles for the fidelity reference values (in each outline's principal frame).
PEBBLES = np.array([[0.0, 0.0, 0.8], [0.9, 0.2, 0.5], [-0.7, -0.1, 0.45]])

#: The values of the implementations these replaced (geometry.py and clump.py of revision 82987d4: their own
#: shoelace sums, validation, Feret diameters from scipy's hull and ring moments of the pebble union).
PREVIOUS = {
    "L": {
        "signed_area": 6.0,
        "centroid": [1.5, 1.0],
        "area": 6.0,
        "mass_centroid": [1.5, 1.0],
        "polar_inertia": 12.5,
        "second_moments": [8.5, 4.0, -3.0],
        "principal_angle": -0.4636476090008061,
        "sizes": {"circumscribed": 5.0, "equivalent": 2.763953195770684, "feret_min": 3.0, "feret_max": 5.0},
        "fidelity": {
            "coverage": 0.30800041325592026,
            "outside_area": 0.9926491675954845,
            "outside_fraction": 0.3494441736979745,
            "hausdorff": 1.510467928101784,
            "hausdorff_rel": 0.546488243872239,
            "area_ratio": 0.47344194118850097,
            "inertia_ratio": 0.1248966447512534,
        },
    },
    "rect": {
        "signed_area": 3.9999999999999716,
        "centroid": [4.999999999999999, -2.0],
        "area": 4.0,
        "mass_centroid": [5.0, -1.9999999999999996],
        "polar_inertia": 5.666666666666666,
        "second_moments": [4.083333333333334, 1.5833333333333321, 2.1650635094610955],
        "principal_angle": -2.6179938779914944,
        "sizes": {
            "circumscribed": 4.123105625617661,
            "equivalent": 2.256758334191017,
            "feret_min": 1.0,
            "feret_max": 4.123105625617661,
        },
        "fidelity": {
            "coverage": 0.5501705312442554,
            "outside_area": 0.6399695221539852,
            "outside_fraction": 0.22528968759697796,
            "hausdorff": 0.9818109678513575,
            "hausdorff_rel": 0.43505365770735266,
            "area_ratio": 0.7101629117827517,
            "inertia_ratio": 0.27550730459835304,
        },
    },
    "lobed": {
        "signed_area": 5.596605421086593,
        "centroid": [2.496521074185106, -1.2500000000000002],
        "area": 5.596605421086618,
        "mass_centroid": [2.4965210741851056, -1.25],
        "polar_inertia": 6.741247305471303,
        "second_moments": [5.008261433809093, 1.7329858716622102, -0.0014643174486621859],
        "principal_angle": 3.141145571495288,
        "sizes": {
            "circumscribed": 4.149326930056893,
            "equivalent": 2.6694230347411474,
            "feret_min": 2.2170880944578886,
            "feret_max": 4.149326930056893,
        },
        "fidelity": {
            "coverage": 0.4751528424288625,
            "outside_area": 0.18140867334891952,
            "outside_fraction": 0.0638616401740559,
            "hausdorff": 0.9655773277627694,
            "hausdorff_rel": 0.3617176128310435,
            "area_ratio": 0.507566896967247,
            "inertia_ratio": 0.23159038507956323,
        },
    },
}


def close(got, want, rel=1e-12):
    """Equal to ``rel`` of the largest magnitude in ``want`` (so a near-zero component is held to the same scale)."""
    want = np.asarray(want, dtype=float)
    np.testing.assert_allclose(got, want, rtol=0, atol=rel * max(np.abs(want).max(), 1e-300))


# ---------------------------------------------------------------- the same results as before
@pytest.mark.parametrize("name", sorted(SHAPES))
def test_the_results_equal_those_of_the_replaced_implementations(name):
    outline, ref = SHAPES[name], PREVIOUS[name]
    c = as_contour(outline)
    close(signed_area(c), ref["signed_area"])
    close(centroid(c), ref["centroid"])
    props = polygon_mass_properties(outline)
    close(props.area, ref["area"])
    close(props.centroid, ref["mass_centroid"])
    close(props.polar_inertia, ref["polar_inertia"])
    close(props.second_moments, ref["second_moments"])
    local, framed = principal_frame(outline)
    close(framed.principal_angle, ref["principal_angle"])
    for d in SIZE_DEFINITIONS:
        close(template_size(outline, d), ref["sizes"][d])
    fid = clump_fidelity(local, PEBBLES)
    assert fid["n_pebbles"] == 3
    for key, want in ref["fidelity"].items():
        close(fid[key], want)


def test_area_and_centroid_are_those_of_the_mass_properties():
    for outline in SHAPES.values():
        c = validate_outline(outline)
        props = polygon_mass_properties(c)
        assert signed_area(c) == props.area  # the same shoelace sums, bit for bit
        np.testing.assert_array_equal(centroid(c), props.centroid)


def test_moments_do_not_depend_on_where_the_outline_lies():
    # the sums are taken about the first vertex: far from the origin nothing cancels (a sum about the origin
    # loses about 1e-9 of the area here)
    near = lobed()
    far = near + np.array([1e3, -2e3])
    a, b = polygon_mass_properties(near), polygon_mass_properties(far)
    close(b.area, a.area)
    close(b.centroid - [1e3, -2e3], a.centroid, rel=1e-13 * 2e3 / np.abs(a.centroid).max())
    close(b.second_moments, a.second_moments)
    close(signed_area(far), signed_area(near))
    close(centroid(far) - [1e3, -2e3], centroid(near), rel=1e-13 * 2e3 / np.abs(centroid(near)).max())


# ---------------------------------------------------------------- polygon mass properties, closed forms
def test_square_and_rectangle_mass_properties_are_exact():
    sq = polygon_mass_properties(np.array([[3.0, 5.0], [5.0, 5.0], [5.0, 7.0], [3.0, 7.0]]))
    assert sq.area == pytest.approx(4.0, rel=1e-14)
    np.testing.assert_allclose(sq.centroid, [4.0, 6.0], rtol=1e-14)
    assert sq.polar_inertia == pytest.approx(2.0**4 / 6.0, rel=1e-13)
    a, b = 3.0, 1.25
    rect = polygon_mass_properties(rectangle(a, b, 7, centre=(100.0, -40.0)))
    assert rect.area == pytest.approx(a * b, rel=1e-12)
    np.testing.assert_allclose(rect.centroid, [100.0, -40.0], rtol=1e-12)
    assert rect.polar_inertia == pytest.approx(a * b * (a * a + b * b) / 12.0, rel=1e-10)
    np.testing.assert_allclose(rect.second_moments, [b * a**3 / 12, a * b**3 / 12, 0.0], atol=1e-10)


@pytest.mark.parametrize(
    "outline, area, cx, cy, j",
    [
        # a square of side 0.3 centred at (1, 2): J = a^4 / 6
        (np.array([[0.85, 1.85], [1.15, 1.85], [1.15, 2.15], [0.85, 2.15]]), 0.09, 1.0, 2.0, 0.3**4 / 6),
        # a 0.4 x 0.1 rectangle given clockwise: J = b h (b^2 + h^2) / 12
        (np.array([[0.0, 0.0], [0.0, 0.1], [0.4, 0.1], [0.4, 0.0]]), 0.04, 0.2, 0.05, 0.04 * 0.17 / 12),
        # a 2 x 2 square without its upper-right unit quarter: three unit squares
        (
            np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float),
            3.0,
            2.5 / 3,
            2.5 / 3,
            sum(1 / 6 + (x - 2.5 / 3) ** 2 + (y - 2.5 / 3) ** 2 for x, y in [(0.5, 0.5), (1.5, 0.5), (0.5, 1.5)]),
        ),
    ],
)
def test_small_polygons_match_their_closed_forms(outline, area, cx, cy, j):
    props = polygon_mass_properties(outline)
    assert props.area == pytest.approx(area, rel=1e-12)
    np.testing.assert_allclose(props.centroid, [cx, cy], rtol=1e-12)
    assert props.polar_inertia == pytest.approx(j, rel=1e-12)


def test_l_shape_mass_properties_match_composite_rectangles():
    outline = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]], dtype=float)
    parts = [(4.0, 1.0, (2.0, 0.5)), (1.0, 2.0, (0.5, 2.0))]
    area = sum(w * h for w, h, _ in parts)
    cx = sum(w * h * c[0] for w, h, c in parts) / area
    cy = sum(w * h * c[1] for w, h, c in parts) / area
    j = sum(w * h * (w * w + h * h) / 12 + w * h * ((c[0] - cx) ** 2 + (c[1] - cy) ** 2) for w, h, c in parts)
    props = polygon_mass_properties(outline)
    assert props.area == pytest.approx(area, rel=1e-14)
    np.testing.assert_allclose(props.centroid, [cx, cy], rtol=1e-14)
    assert props.polar_inertia == pytest.approx(j, rel=1e-13)
    # clockwise input is accepted and gives the same result
    assert polygon_mass_properties(outline[::-1]).polar_inertia == pytest.approx(j, rel=1e-13)


@pytest.mark.parametrize("n", [8, 64, 720])
def test_regular_polygon_mass_properties_and_circle_limit(n):
    r = 2.5
    theta = 2 * np.pi / n
    props = polygon_mass_properties(regular_polygon(n, r, centre=(7.0, 3.0)))
    assert props.area == pytest.approx(0.5 * n * r * r * np.sin(theta), rel=1e-12)
    assert props.polar_inertia == pytest.approx(n * r**4 * np.sin(theta) * (2 + np.cos(theta)) / 12, rel=1e-12)
    np.testing.assert_allclose(props.centroid, [7.0, 3.0], atol=1e-12)
    if n == 720:
        assert props.polar_inertia == pytest.approx(np.pi * r**4 / 2, rel=1e-4)


def test_principal_frame_aligns_the_major_axis_with_x():
    outline = rectangle(4.0, 1.0, 10, centre=(5.0, -2.0), angle=np.radians(30))
    local, props = principal_frame(outline)
    again = polygon_mass_properties(local)
    np.testing.assert_allclose(again.centroid, 0.0, atol=1e-12)
    ixx, iyy, ixy = again.second_moments
    assert ixx > iyy and abs(ixy) < 1e-10 * ixx
    assert np.ptp(local[:, 0]) == pytest.approx(4.0, rel=1e-9)
    assert abs(np.cos(props.principal_angle - np.radians(30))) == pytest.approx(1.0, abs=1e-12)


# ---------------------------------------------------------------- validation
BAD = [
    (np.zeros((5, 3)), r"shape \(K, 2\)"),
    (np.array([[0, 0], [1, 0], [np.nan, 1]]), "NaN"),
    (np.array([[0, 0], [1, 1], [2, 2]]), "no area"),
    (np.array([[0, 0], [1, 0]]), "at least 3"),
    (np.array([[0, 0], [1, 0], [0, 0]]), "at least 3"),  # the closing point repeated: two distinct vertices
    ("abc", "numeric"),
]


@pytest.mark.parametrize("bad, match", [*BAD, (np.array([[0, 0], [3, 2], [3, 0], [0, 1]]), "crosses itself")])
def test_bad_outlines_are_refused_with_a_precise_message(bad, match):
    with pytest.raises(ValueError, match=match):
        validate_outline(bad)


@pytest.mark.parametrize("bad, match", BAD)
def test_bad_contours_are_refused_with_the_same_message(bad, match):
    with pytest.raises(ValueError, match=match):
        as_contour(bad)


def test_a_self_crossing_contour_passes_unless_simplicity_is_asked_for():
    bow = np.array([[0, 0], [3, 2], [3, 0], [0, 1]], dtype=float)  # crosses itself, non-zero area
    assert len(as_contour(bow)) == 4
    with pytest.raises(ValueError, match="contour crosses itself"):
        as_contour(bow, simple=True)


def test_validation_cleans_orientation_closing_point_and_duplicates():
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    messy = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])  # CW, closed
    got = validate_outline(messy)
    assert got.flags["C_CONTIGUOUS"] and got.dtype == np.float64
    assert signed_area(got) == 1.0 and len(got) == 4
    assert {tuple(p) for p in got} == {tuple(p) for p in sq}
    np.testing.assert_array_equal(as_contour(messy), got)


def test_a_sliver_below_the_relative_area_floor_is_refused():
    # area 1e-13 of a unit-sized triangle: within rounding of collinear
    with pytest.raises(ValueError, match="no area"):
        as_contour(np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 2e-13]]))
    assert signed_area(as_contour(np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1e-9]]))) == pytest.approx(5e-10)


# ---------------------------------------------------------------- pebble unions
def regular_polygon_moments(n: int, r: float) -> tuple[float, float]:
    """Area and polar moment about its centre of a regular n-gon of circumradius r."""
    t = 2 * np.pi / n
    return 0.5 * n * r * r * np.sin(t), n * r**4 * np.sin(t) * (2 + np.cos(t)) / 12


def test_one_pebble_is_the_regular_polygon_inscribed_in_it():
    m, cx, cy, j = pebble_mass_properties([[0.3, -0.2, 0.7]], 2.0, quad_segs=32)
    a, jc = regular_polygon_moments(128, 0.7)
    assert m == pytest.approx(2.0 * a, rel=1e-12) and j == pytest.approx(2.0 * jc, rel=1e-12)
    assert (cx, cy) == pytest.approx((0.3, -0.2), abs=1e-12)
    # the disc itself: the inscribed polygon is short by sin(t) / t, t = pi / 64, in area
    assert m == pytest.approx(2.0 * math.pi * 0.49, rel=5e-4) and j == pytest.approx(math.pi * 0.7**4, rel=1e-3)


def test_two_tangent_pebbles_add_up_by_parallel_axes():
    r, d = 0.001, 0.001
    m, cx, cy, j = pebble_mass_properties([[-d, 0.5, r], [d, 0.5, r]], 2650.0)
    a, jc = regular_polygon_moments(128, r)
    assert m == pytest.approx(2 * 2650.0 * a, rel=1e-12)
    assert j == pytest.approx(2 * 2650.0 * (jc + a * d * d), rel=1e-12)
    assert (cx, cy) == pytest.approx((0.0, 0.5), abs=1e-15)


def test_overlaps_are_counted_once():
    r, d = 1.0, 1.2
    lens = 2 * r * r * math.acos(d / (2 * r)) - 0.5 * d * math.sqrt(4 * r * r - d * d)
    m, cx, cy, _ = pebble_mass_properties([[0.0, 0.0, r], [d, 0.0, r]], 1.0)
    assert m == pytest.approx(2 * math.pi * r * r - lens, rel=1e-3)
    assert (cx, cy) == pytest.approx((d / 2, 0.0), abs=1e-12)
    inner = pebble_mass_properties([[0.0, 0.0, r], [0.2, 0.1, 0.5]], 1.0)  # a pebble inside another adds nothing
    np.testing.assert_allclose(inner, pebble_mass_properties([[0.0, 0.0, r]], 1.0), rtol=1e-12, atol=1e-15)


def test_a_hole_inside_a_ring_of_pebbles_is_subtracted():
    t = 2 * np.pi * np.arange(16) / 16
    ring = np.column_stack([3 * np.cos(t) + 1.0, 3 * np.sin(t) - 2.0, np.full(16, 0.7)])
    union = pebble_union(ring)
    assert len(union.interiors) == 1
    m, cx, cy, j = pebble_mass_properties(ring, 1.0)
    # area and centroid against GEOS's own (an independent implementation)
    assert m == pytest.approx(union.area, rel=1e-12)
    assert (cx, cy) == pytest.approx((union.centroid.x, union.centroid.y), abs=1e-12)
    # polar moment against a midpoint raster of the same geometry
    h = 0.01
    xs, ys = np.meshgrid(np.arange(-3.0, 5.0, h) + h / 2, np.arange(-6.0, 2.0, h) + h / 2)
    inside = shapely.contains_xy(union, xs, ys)
    raster = (((xs[inside] - cx) ** 2 + (ys[inside] - cy) ** 2).sum() + inside.sum() * h * h / 6) * h * h
    assert j == pytest.approx(raster, rel=2e-3)
    filled = pebble_mass_properties(np.vstack([ring, [[1.0, -2.0, 3.0]]]), 1.0)
    assert filled[0] - m == pytest.approx(shapely.Polygon(union.interiors[0]).area, rel=1e-9)


@pytest.mark.parametrize("bad", [np.zeros((0, 3)), [[0.0, 0.0, 0.0]], [[0.0, np.nan, 1.0]], [0.0, 0.0, 1.0]])
def test_bad_pebbles_are_refused_with_a_clear_message(bad):
    with pytest.raises(ValueError, match=r"pebbles must be a non-empty \(P, 3\) array"):
        pebble_mass_properties(bad, 1.0)


def test_the_engine_gives_a_pebble_clump_these_mass_properties():
    from pavedem.dem import ContactModel, World

    peb = np.array([[-0.001, 0.5, 0.001], [0.001, 0.5, 0.0012], [0.0, 0.5015, 0.0008]])
    w = World(dt=1e-6, gravity=(0.0, 0.0), thickness=0.01)
    w.set_contact("aggregate", "aggregate", ContactModel(kn=1e5, ks=5e4))
    b = w.add_clump(0.0, 0.0, 0.0, peb, density=2650.0)
    m, cx, cy, j = pebble_mass_properties(peb, 2650.0 * 0.01)
    assert w.masses[b] == m and w.inertias[b] == j
    np.testing.assert_allclose(w.elements[:, :2], peb[:, :2] - [cx, cy], atol=1e-15)  # centred on the union


def test_fidelity_uses_the_union_mass_properties():
    circle = regular_polygon(512, 1.0)
    fid = clump_fidelity(circle, np.array([[0.0, 0.0, 1.0]]))
    a_peb, j_peb = regular_polygon_moments(128, 1.0)
    a_out, j_out = regular_polygon_moments(512, 1.0)
    assert fid["area_ratio"] == pytest.approx(a_peb / a_out, rel=1e-12)
    assert fid["inertia_ratio"] == pytest.approx(j_peb / j_out, rel=1e-12)
