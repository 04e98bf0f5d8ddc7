"""Real photographs: ImageGrains "FH" gravel tiles with instance masks (tests/data/imagegrains-fh, BSD-3)."""

import warnings
from pathlib import Path

import numpy as np
import pytest
from pavedem.imaging import analyze_path, mask_agreement
from pavedem.imaging.io import list_images, mask_for, read_image, read_mask
from pavedem.imaging.segment import SegmentConfig, segment
from pavedem.shape import ga_floor

FH = Path(__file__).resolve().parents[1] / "data" / "imagegrains-fh" / "FH"
FOLDERS = [FH / "train", FH / "test"]


def _all(**kw):
    rows, images = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for d in FOLDERS:
            r = analyze_path(d, **kw)
            rows += r.rows
            images += r.images
    return rows, images


def test_data_is_present_with_licence_and_source():
    root = FH.parent
    assert (root / "LICENSE.md").is_file() and (root / "SOURCE.md").is_file()
    assert len([p for d in FOLDERS for p in list_images(d)]) == 7


def test_indices_from_the_instance_masks_for_all_786_whole_grains():
    rows, images = _all(use_masks=True)
    assert len(rows) == 786  # SOURCE.md: 948 grains, 786 not touching a tile border
    assert sum(i["border_excluded"] for i in images) == 948 - 786
    assert {r["mm_per_px"] for r in rows} == {0.39}  # read from FH_resolutions.csv two folders up
    for r in rows:
        vals = {k: v for k, v in r.items() if isinstance(v, float)}
        assert all(np.isfinite(v) for v in vals.values()), r["contour_key"]
        assert 1.0 < r["d_eq_mm"] < 100.0
        assert r["feret_min_mm"] - 1e-9 <= r["sieve_size_mm"] <= r["feret_max_mm"] + 1e-9
        assert r["aspect_ratio"] >= 1.0 and 0 < r["sphericity_width_length"] <= 1.0
        assert 0 < r["circularity"] <= 1.0 and 0 < r["solidity"] <= 1.0 + 1e-9
        assert 0 < r["convexity"] <= 1.0 + 1e-9 and 0 < r["roundness"] <= 1.0
        assert r["ga"] >= ga_floor(180) - 1e-6 and r["form2d"] > 0  # no grain is a circle
        assert r["source"] == "real" and r["mineral"] is None
    # Form 2D grows with elongation (4 ln 2 for an ellipse of aspect 2); measured: median 2.11, correlation
    # with ln(aspect ratio) 0.82
    form2d = np.array([r["form2d"] for r in rows])
    assert 1.9 < np.median(form2d) < 2.3
    assert np.corrcoef(form2d, np.log([r["aspect_ratio"] for r in rows]))[0, 1] > 0.75
    # rounded river gravel: mostly convex, moderately elongated
    assert 0.95 < np.median([r["solidity"] for r in rows]) < 1.0
    assert 1.2 < np.median([r["aspect_ratio"] for r in rows]) < 1.8


def test_mask_outline_areas_match_pixel_counts():
    from pavedem.imaging.segment import labels_from_mask

    rows, _ = _all(use_masks=True)
    for f in [p for d in FOLDERS for p in list_images(d)]:
        inner = labels_from_mask(read_mask(mask_for(f))).labels
        px = np.bincount(inner.ravel())[1:] * 0.39**2
        mine = sorted(r["area_mm2"] for r in rows if r["image"] == f.name)
        assert len(mine) == len(px)
        assert sum(mine) == pytest.approx(px.sum(), rel=0.03)
        assert np.median(np.array(mine) / np.sort(px)) == pytest.approx(1.0, abs=0.05)


# measured (bench/records/imaging-20261216T215913Z.json, "mask_agreement"): threshold 86 grains found, median IoU
# 0.6229; texture 136, 0.6669. Segmentation is deterministic, so the floors sit just below: 2 % fewer grains, 0.01
# lower IoU (room for the last bits of floating point on another CPU, not for a regression).
@pytest.mark.parametrize("method, min_found, min_iou", [("threshold", 84, 0.615), ("texture", 133, 0.66)])
def test_classical_segmentation_against_the_masks(method, min_found, min_iou):
    """What classical segmentation achieves on packed river-bed photographs (reported in docs/imaging.md).

    The same computation as ``bench/imaging.py`` (``agreement``), whose record the floors come from.
    """
    cfg = SegmentConfig(method=method, min_area_px=30)
    found = in_mask = segmented = 0
    ious = []
    for d in FOLDERS:
        for f in list_images(d):
            grey, _ = read_image(f)
            a = mask_agreement(segment(grey, cfg).full_labels(), read_mask(mask_for(f)))
            found += a["found"]
            in_mask += a["in_mask"]
            segmented += a["segmented"]
            ious += a["ious"]
    assert in_mask == 786
    print(
        f"\n{method}: found {found} of {in_mask} mask grains, {segmented} segmented, median IoU {np.median(ious):.3f}"
    )
    assert found >= min_found and np.median(ious) >= min_iou


def test_segmented_photographs_get_reference_iou_from_masks():
    rows, _ = _all(segment_config=SegmentConfig(method="texture", min_area_px=30))
    ious = [r["true_outline_iou"] for r in rows]
    # measured: 617 particles, 136 of them at IoU >= 0.5 (bench/records/imaging-20261216T215913Z.json, real-texture)
    assert len(rows) >= 610 and all(v is not None and 0 <= v <= 1 for v in ious)
    assert sum(v >= 0.5 for v in ious) >= 133
