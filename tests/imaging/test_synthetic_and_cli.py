"""The generated sample set end to end: generator, CLI, output contract, abrasion result, demo stage."""

import json
import warnings

import numpy as np
import pyarrow.parquet as pq
import pytest
from pavedem.cli import app
from pavedem.imaging import analyze_path, generate_samples
from pavedem.imaging.synthetic import abrade, make_outline
from pavedem.shape import compute_indices
from typer.testing import CliRunner

runner = CliRunner()

CONTRACT = (
    "image", "particle_id", "contour_key", "source", "mineral", "size_class", "abrasion", "mm_per_px",
    "image_sha256", "true_outline_iou", "ga", "form2d",
)  # fmt: skip


@pytest.fixture(scope="module")
def small_set(tmp_path_factory):
    d = tmp_path_factory.mktemp("samples")
    r = runner.invoke(app, ["samples", "generate", "--out", str(d), "--n", "48", "--seed", "7"])
    assert r.exit_code == 0, r.output
    return d


def test_generator_is_seeded_and_labels_everything_as_generated(small_set, tmp_path):
    info = generate_samples(tmp_path, n_particles=48, seed=7)
    assert info["particles"] == 48
    assert (tmp_path / "labels.csv").read_bytes() == (small_set / "labels.csv").read_bytes()
    img = sorted(tmp_path.glob("*.png"))[0]
    assert img.read_bytes() == (small_set / img.name).read_bytes()
    rows = (tmp_path / "labels.csv").read_text().splitlines()
    assert len(rows) == 49
    head = rows[0].split(",")
    assert all(r.split(",")[head.index("source")] == "generated" for r in rows[1:])
    other = generate_samples(tmp_path / "other", n_particles=48, seed=8)
    assert (tmp_path / "other" / "labels.csv").read_bytes() != (tmp_path / "labels.csv").read_bytes()
    assert other["particles"] == 48
    assert json.loads((small_set / "manifest.json").read_text())["seed"] == 7


def test_generator_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="even"):
        generate_samples(tmp_path, n_particles=33)
    r = runner.invoke(app, ["samples", "generate", "--out", str(tmp_path), "--n", "33"])
    assert r.exit_code == 2 and "even" in r.output


def test_abrasion_rounds_and_removes_mass_for_both_minerals():
    rng = np.random.default_rng(2)
    for mineral in ("basalt", "greywacke"):
        ga_b, ga_a, loss, rb, ra = [], [], [], [], []
        for _ in range(20):
            c = make_outline(mineral, 8.0, rng)
            a, ml = abrade(c, mineral, rng)
            ib, ia = compute_indices(c), compute_indices(a)
            ga_b.append(ib["ga"])
            ga_a.append(ia["ga"])
            rb.append(ib["roundness"])
            ra.append(ia["roundness"])
            loss.append(ml)
            assert 0 < ml < 0.3 and ia["area_mm2"] < ib["area_mm2"]
        assert np.median(ga_a) < np.median(ga_b)
        assert np.median(ra) > np.median(rb)


def test_analysis_without_references_leaves_the_iou_empty_and_the_rest_unchanged(small_set):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full, bare = analyze_path(small_set), analyze_path(small_set, references=False)
    assert len(full.rows) == len(bare.rows) > 0
    assert all(r["true_outline_iou"] is None for r in bare.rows)
    for a, b in zip(full.rows, bare.rows, strict=True):
        assert {k: v for k, v in a.items() if k != "true_outline_iou"} == {
            k: v for k, v in b.items() if k != "true_outline_iou"
        }


def test_cli_analyze_writes_the_output_contract(small_set, tmp_path):
    out = tmp_path / "analysis"
    r = runner.invoke(app, ["images", "analyze", str(small_set), "--out", str(out), "--ga-pixel"])
    assert r.exit_code == 0, r.output
    for f in ("particles.csv", "particles.parquet", "contours.npz", "summary.png", "manifest.json"):
        assert (out / f).is_file(), f
    pngs = sorted(small_set.glob("*.png"))
    assert sorted(p.name for p in (out / "overlays").iterdir()) == sorted(f"{p.stem}_overlay.png" for p in pngs)
    table = pq.read_table(out / "particles.parquet")
    assert table.num_rows == 48
    cols = table.column_names
    assert list(cols[: len(CONTRACT) - 2]) == list(CONTRACT[:-2])
    assert {"ga", "form2d", "ga_pixel", "roundness", "sieve_size_mm", "efd_2"} <= set(cols)
    d = table.to_pydict()
    assert len(set(d["contour_key"])) == 48
    assert set(d["source"]) == {"generated"}
    assert set(d["abrasion"]) == {"before", "after"}
    assert set(d["mineral"]) == {"basalt", "greywacke"}
    assert len(set(d["size_class"])) == 4
    assert all(v is not None and v > 0.97 for v in d["true_outline_iou"])
    assert table.schema.field("particle_id").type == "int64"
    for c in cols:
        if table.schema.field(c).type == "double":
            v = np.array([x for x in d[c] if x is not None], float)
            assert np.all(np.isfinite(v)), c
    with np.load(out / "contours.npz") as z:
        assert sorted(z.files) == sorted(d["contour_key"])
        for k in z.files:
            c = z[k]
            assert c.dtype == np.float64 and c.ndim == 2 and c.shape[1] == 2
            x, y = c.T
            assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
            assert not np.array_equal(c[0], c[-1])
    csv_head = (out / "particles.csv").read_text().splitlines()[0].split(",")
    assert csv_head == cols
    man = json.loads((out / "manifest.json").read_text())
    assert man["command"] == "pavedem images analyze" and man["particles"] == 48
    assert man["median_true_outline_iou"] > 0.97


def test_cli_bad_input_exits_2_with_a_message(tmp_path):
    (tmp_path / "empty.png").write_bytes(b"")
    r = runner.invoke(
        app, ["images", "analyze", str(tmp_path / "empty.png"), "--out", str(tmp_path / "o"), "--mm-per-px", "0.1"]
    )
    assert r.exit_code == 2 and "empty" in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["images", "analyze", str(tmp_path / "none"), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "no such file" in r.output
    r = runner.invoke(
        app, ["images", "analyze", str(tmp_path / "empty.png"), "--out", str(tmp_path / "o"), "--mm-per-px", "0"]
    )
    assert r.exit_code == 2 and "mm-per-px" in r.output
    r = runner.invoke(app, ["images", "analyze", str(tmp_path), "--out", str(tmp_path / "o"), "--polarity", "grey"])
    assert r.exit_code == 2 and "polarity" in r.output
    # a folder whose only image is unusable: nothing was processed, exit 1, nothing written
    r = runner.invoke(app, ["images", "analyze", str(tmp_path), "--out", str(tmp_path / "o2"), "--mm-per-px", "0.1"])
    assert r.exit_code == 1 and "failed to read" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o2").exists()


@pytest.mark.slow
def test_full_generated_set_segments_accurately_and_abrasion_lowers_ga(tmp_path):
    """The default 660-particle set: IoU with the true outlines, and the abrasion result."""
    info = generate_samples(tmp_path, seed=20240601)
    assert info["particles"] == 660
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = analyze_path(tmp_path)
    rows = res.rows
    assert len(rows) == 660
    ious = np.array([r["true_outline_iou"] for r in rows])
    # measured: median 0.9989, smallest 0.9957 (bench/records/imaging-20261216T215913Z.json, "generated")
    assert np.median(ious) > 0.998 and ious.min() > 0.995
    for sc in sorted({r["size_class"] for r in rows}):
        ga = {
            a: np.median([r["ga"] for r in rows if r["size_class"] == sc and r["abrasion"] == a])
            for a in ("before", "after")
        }
        assert ga["after"] < ga["before"], (sc, ga)
    # the minerals differ in shape statistics (greywacke generated more elongated)
    ar = {m: np.median([r["aspect_ratio"] for r in rows if r["mineral"] == m]) for m in ("basalt", "greywacke")}
    assert ar["greywacke"] > ar["basalt"]


def test_demo_stage_quick(tmp_path):
    from pavedem.demo.stages import images_stage

    out = images_stage(tmp_path, seed=3, quick=True)
    assert out["particles_generated"] == 80 and out["particles_analysed"] == 80
    assert out["median_true_outline_iou"] > 0.97
    assert set(out["median_ga_by_abrasion"]) == {"before", "after"}
    for k, p in out["paths"].items():
        assert p.exists(), k
    json.dumps({k: v for k, v in out.items() if k != "paths"})  # headline figures are JSON-serialisable
