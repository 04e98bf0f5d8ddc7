"""The 660-particle generated sample set (imaging stage) imports with templates; the demo stage runs."""

from __future__ import annotations

import csv
import json
import sqlite3

import numpy as np
import pavedem.database as db
import pytest
import typer
from pavedem.demo.stages import database_stage
from pavedem.imaging.cli import images_app, samples_app
from typer.testing import CliRunner


@pytest.fixture(scope="module")
def sample_analysis(tmp_path_factory):
    root = tmp_path_factory.mktemp("samples")
    cli = typer.Typer()  # the two groups mounted as `pavedem` mounts them
    cli.add_typer(samples_app, name="samples")
    cli.add_typer(images_app, name="images")
    for args in (
        ["samples", "generate", "--out", str(root / "images")],
        ["images", "analyze", str(root / "images"), "--out", str(root / "analysis")],
    ):
        result = CliRunner().invoke(cli, args)
        assert result.exit_code == 0, result.output
    return root / "analysis"


@pytest.mark.slow
def test_the_660_particle_sample_set_imports_with_templates(sample_analysis, tmp_path):
    path = tmp_path / "samples.sqlite"
    report = db.import_analysis(path, sample_analysis, progress=False)
    assert report.n_imported == 660 and report.n_templates == 660 and not report.invalid_rows
    s = db.stats(path)
    assert s["by_label"]["source"] == {"generated": 660}
    assert set(s["by_label"]["mineral"]) == {"basalt", "greywacke"}
    assert set(s["by_label"]["abrasion"]) == {"before", "after"}
    assert len(s["by_label"]["size_class"]) == 4
    assert {"ga", "form2d", "sieve_size_mm"} <= set(s["indices"])
    # fidelity of the templates at the default settings: the goal is coverage >= 0.95 and area outside <= 0.05;
    # measured coverage minimum 0.9682, median 0.9784, area outside at most 5.33e-05
    # (bench/records/clump-20261216T220158Z.json). Packing is deterministic: the bounds sit just past the record.
    con = sqlite3.connect(path)
    cov, out = np.array(con.execute("SELECT coverage, outside_fraction FROM templates").fetchall()).T
    n_sieve = con.execute("SELECT count(*) FROM particles WHERE sieve_mm > 0").fetchone()[0]
    con.close()
    assert cov.min() >= 0.966 and np.median(cov) >= 0.977 and out.max() <= 6e-5
    assert n_sieve == 660
    # class labels of the imaging stage are kept as extra (non-numeric) fields
    row = db.query(path, limit=1)[0]
    assert "ga_class" in row["extra"] or "form2d_class" in row["extra"]
    # scenarios: a gradation draw by sieve size within one size class
    size_class = sorted(s["by_label"]["size_class"])[0]
    draws = db.draw_templates(path, np.full(30, 5.0), seed=3, where={"size_class": size_class}, size_definition="sieve")
    assert {d.labels["size_class"] for d in draws} == {size_class}
    assert all(d.size_m == pytest.approx(5e-3) for d in draws)
    # the same images again: every one is recognised by its hash
    again = db.import_analysis(path, sample_analysis, progress=False)
    assert again.n_imported == 0 and again.n_skipped_duplicates == 660


def test_demo_stage_writes_database_gallery_and_stats(tmp_path, analysis_dir):
    result = database_stage(tmp_path / "demo", seed=5, quick=True, analysis=analysis_dir)
    paths = result["paths"]
    assert paths["db"] == tmp_path / "demo" / "aggregates.sqlite" and db.check_db(paths["db"]).ok
    assert result["n_particles"] == 32 and result["n_templates"] == 32
    assert result["coverage_min"] >= 0.95 and result["import_particles_per_s"] > 0
    assert paths["gallery"].stat().st_size > 10_000
    rows = list(csv.DictReader(open(paths["stats_table"])))
    assert sum(int(r["n_particles"]) for r in rows) == 32 and len(rows) == 8
    assert [r["size_class"] for r in rows[:4]] == ["5.6-8", "5.6-8", "8-11.2", "8-11.2"]  # numeric order
    manifest = json.loads(paths["manifest"].read_text())
    assert manifest["seed"] == 5 and manifest["results"]["n_particles"] == 32
    # rerunning replaces the database instead of skipping its images as duplicates
    again = database_stage(tmp_path / "demo", seed=5, quick=True, analysis=analysis_dir)
    assert again["n_particles"] == 32
