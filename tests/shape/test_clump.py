"""Clump templates: bubble pack and EDT packing, fidelity, sizes, scaling, the template's frame."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from pavedem.shape.fidelity import clump_fidelity
from pavedem.shape.geometry import polygon_mass_properties, validate_outline
from pavedem.shape.packing import bubble_pack, edt_pack
from pavedem.shape.templates import make_template, scale_template, template_size
from shape_helpers import rectangle, regular_polygon
from synthetic_analysis import synthetic_outlines


# ---------------------------------------------------------------- bubble pack
def test_circle_gives_one_pebble_of_the_circle_radius():
    peb = bubble_pack(regular_polygon(256, 3.0, centre=(1.0, 2.0)))
    assert peb.shape == (1, 3)
    assert peb[0, 2] == pytest.approx(3.0, rel=0.01)
    np.testing.assert_allclose(peb[0, :2], [1.0, 2.0], atol=0.03)


@pytest.mark.parametrize("aspect", [1.0, 2.0, 4.0])
def test_rectangles_reach_coverage_at_default_settings(aspect):
    fid = make_template(rectangle(aspect * 5.0, 5.0, 30)).fidelity
    assert fid["coverage"] >= 0.95
    assert fid["outside_fraction"] <= 0.05


def test_generated_aggregates_reach_coverage_at_default_settings():
    for outline in synthetic_outlines(25, seed=11):
        fid = make_template(outline).fidelity
        assert fid["coverage"] >= 0.95, fid
        assert fid["outside_fraction"] <= 0.05, fid
        assert 0.85 < fid["inertia_ratio"] <= 1.01


def test_larger_distance_gives_more_pebbles():
    shapes = [rectangle(10.0, 5.0, 30)] + synthetic_outlines(8, seed=5)
    counts = np.array([[len(bubble_pack(s, distance=d)) for s in shapes] for d in (60.0, 120.0, 150.0, 170.0)])
    assert np.all(np.diff(counts.sum(axis=1)) > 0), counts
    assert np.all(np.diff(counts[:, 0]) >= 0) and counts[-1, 0] > counts[0, 0], counts[:, 0]


def test_bubble_pack_respects_radfactor_ratio_budget_and_target():
    outline = synthetic_outlines(1, seed=2)[0]
    peb = bubble_pack(outline, radfactor=1.05, ratio=0.3)
    poly = shapely.Polygon(outline)
    d_surface = shapely.distance(poly.exterior, shapely.points(peb[:, :2]))
    assert np.all(d_surface > peb[:, 2] / 1.05)
    assert np.all(peb[:, 2] >= 0.3 * peb[0, 2] - 1e-12)
    assert np.all(np.diff(peb[:, 2]) <= 0)  # largest first
    assert len(bubble_pack(outline, max_pebbles=3)) == 3
    full = bubble_pack(outline)
    part = bubble_pack(outline, target_coverage=0.85)
    assert len(part) < len(full)
    assert clump_fidelity(outline, part)["coverage"] >= 0.84
    np.testing.assert_array_equal(part, full[: len(part)])  # the same greedy sequence, stopped earlier


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"ratio": 1.2}, "ratio"),
        ({"distance": 180}, "distance"),
        ({"radfactor": 1.0}, "radfactor"),
        ({"max_pebbles": 0}, "max_pebbles"),
        ({"target_coverage": 1.5}, "target_coverage"),
    ],
)
def test_bubble_pack_parameters_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bubble_pack(rectangle(2, 1), **kwargs)


# ---------------------------------------------------------------- EDT method
def test_edt_pack_fills_a_rectangle_and_overlap_zero_gives_disjoint_pebbles():
    outline = rectangle(8.0, 4.0, 20)
    peb = edt_pack(outline, max_pebbles=60, r_min_ratio=0.05)
    fid = clump_fidelity(outline, peb)
    assert fid["coverage"] > 0.9 and fid["outside_fraction"] < 0.02
    assert peb[0, 2] == pytest.approx(2.0, rel=0.05)  # the largest inscribed disc
    disjoint = edt_pack(outline, overlap=0.0, max_pebbles=15)
    h = 4.0 / 60  # one pixel
    d = np.linalg.norm(disjoint[:, None, :2] - disjoint[None, :, :2], axis=-1)
    rsum = disjoint[:, None, 2] + disjoint[None, :, 2]
    off = ~np.eye(len(disjoint), dtype=bool)
    assert np.all(d[off] >= rsum[off] - 1.5 * h)
    assert len(edt_pack(outline, max_pebbles=5)) == 5


# ---------------------------------------------------------------- fidelity, sizes, scaling
def test_fidelity_of_known_configurations():
    square = rectangle(2.0, 2.0, 50, centre=(1.0, 1.0))
    half_out = clump_fidelity(square, np.array([[2.0, 1.0, 1.0]]), origin=(1.0, 1.0))
    assert half_out["coverage"] == pytest.approx((np.pi / 2) / 4.0, rel=2e-3)
    assert half_out["outside_fraction"] == pytest.approx(0.5, rel=1e-3)
    circle = regular_polygon(512, 1.0)
    exact = clump_fidelity(circle, np.array([[0.0, 0.0, 1.0]]))
    assert exact["coverage"] == pytest.approx(1.0, abs=2e-3)
    assert exact["inertia_ratio"] == pytest.approx(1.0, abs=3e-3)
    assert exact["hausdorff"] < 0.01


def test_template_sizes_and_scaling():
    rect = rectangle(3.0, 4.0, 10)
    assert template_size(rect, "circumscribed") == pytest.approx(5.0, rel=1e-6)
    assert template_size(rect, "equivalent") == pytest.approx(np.sqrt(48 / np.pi), rel=1e-12)
    assert template_size(rect, "feret_min") == pytest.approx(3.0, rel=1e-12)
    assert template_size(rect, "feret_max") == pytest.approx(5.0, rel=1e-12)
    tpl = make_template(rect)
    assert tpl.sizes["circumscribed"] == pytest.approx(5.0, rel=1e-6)
    peb, area, j = scale_template(tpl.pebbles, tpl.area, tpl.polar_inertia, tpl.sizes["circumscribed"], 10.0)
    np.testing.assert_allclose(peb, 2.0 * tpl.pebbles)
    assert area == pytest.approx(4 * 12.0) and j == pytest.approx(16 * 12.0 * 25 / 12)
    with pytest.raises(ValueError, match="sizes"):
        scale_template(tpl.pebbles, 1, 1, 0.0, 1.0)


def test_template_is_in_the_centroid_principal_frame():
    outline = synthetic_outlines(1, seed=9)[0] + np.array([50.0, 20.0])
    tpl = make_template(outline)
    props = polygon_mass_properties(tpl.outline)
    np.testing.assert_allclose(props.centroid, 0.0, atol=1e-9)
    assert abs(props.second_moments[2]) < 1e-9 * props.polar_inertia
    assert tpl.area == pytest.approx(polygon_mass_properties(outline).area, rel=1e-12)
    # mapping the local outline back reproduces the input
    c, s = np.cos(tpl.angle), np.sin(tpl.angle)
    back = tpl.outline @ np.array([[c, s], [-s, c]]) + tpl.centroid
    np.testing.assert_allclose(back, validate_outline(outline), atol=1e-9)
    with pytest.raises(ValueError, match="unknown bubblepack parameter"):
        make_template(outline, spacing=3)


def test_rotated_and_shifted_copies_give_the_same_template():
    outline = synthetic_outlines(1, seed=21)[0]
    ref = make_template(outline)
    for deg in (37.0, 180.0, 251.0):
        a = np.radians(deg)
        rot = outline @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]]) + np.array([12.0, -7.0])
        tpl = make_template(rot)
        np.testing.assert_allclose(tpl.outline, ref.outline, atol=1e-9)  # same local frame, no half-turn flip
        assert tpl.polar_inertia == pytest.approx(ref.polar_inertia, rel=1e-12)
        assert abs(len(tpl.pebbles) - len(ref.pebbles)) <= 1
        assert tpl.fidelity["coverage"] == pytest.approx(ref.fidelity["coverage"], abs=0.01)
        np.testing.assert_allclose(tpl.pebbles[0], ref.pebbles[0], atol=1e-3 * tpl.sizes["equivalent"])
