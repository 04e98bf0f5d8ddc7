"""The command line and the whole demo, end to end; the demo's stages run alone; its outputs are atomic."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest
from pavedem import __version__
from pavedem.cli import app
from typer.testing import CliRunner

runner = CliRunner()


def test_version_and_help():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and __version__ in r.output
    r = runner.invoke(app, ["--help"])
    assert r.exit_code == 0
    for group in ("demo", "images", "samples", "db", "gan", "run", "sweep", "calibrate", "compare", "report"):
        assert group in r.output


@pytest.fixture(scope="module")
def quick_demo(tmp_path_factory):
    """The quick demo through the command line, once for the tests of this module."""
    root = tmp_path_factory.mktemp("demo")
    r = runner.invoke(app, ["demo", "--quick", "--out", str(root / "results"), "--seed", "7"])
    assert r.exit_code == 0, r.output
    return root / "results", r.output


def _sources(db: Path) -> dict[str, int]:
    con = sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True)
    try:
        return dict(con.execute("SELECT source, count(*) FROM particles GROUP BY source").fetchall())
    finally:
        con.close()


def test_quick_demo_runs_every_stage(quick_demo):
    out, output = quick_demo
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 7 and len(manifest["config_sha256"]) == 64
    stages = manifest["stages"]
    assert list(stages) == ["images", "database", "gan", "dem", "repose", "paving", "report"]
    assert stages["images"]["particles_analysed"] > 0
    assert stages["database"]["n_templates"] == stages["database"]["n_particles"] > 0
    assert "skipped" not in stages["gan"], "the test environment installs torch"
    dem = stages["dem"]
    for kind in ("discs", "clumps"):
        # the box carries the weight of the settled particles
        assert abs(dem[kind]["load_over_weight"] - 1.0) < 0.03, dem[kind]
    assert dem["clumps"]["elements"] > 3 * dem["clumps"]["bodies"]
    rep = stages["repose"]
    assert 5.0 < rep["discs"]["angle_deg"] < 60.0 and 5.0 < rep["clumps"]["angle_deg"] < 60.0
    # the paving passes (shortened in --quick) lay clumps drawn from the GAN-expanded database
    pav = stages["paving"]
    assert pav["quick"] is True and pav["database"] == "3_gan/aggregates.sqlite"
    for g in ("sma11", "ac11"):
        record = json.loads((out / pav[g]["record"] / "manifest.json").read_text())
        assert record["scenario"]["particles"]["database"].endswith("/3_gan/aggregates.sqlite")
        assert pav[g]["bodies"] > 0 and pav[g]["tamper_work_j_per_m"] > 0
    assert pav["ratio_tamper_work"] > 0 and pav["ratio_screed_work"] > 0
    for path in (
        "4_dem/pour-clumps/figures/final.png",
        "4_dem/pour-discs/frames/particles.pvd",
        "5_repose",
        "report.html",
        "summary.txt",
    ):
        assert (out / path).exists() and ((out / path).is_dir() or (out / path).stat().st_size > 0), path
    html = (out / "report.html").read_text()
    assert "Angles of repose" in html and "data:image/png;base64," in html
    # the terminal summary: particles, templates, the GAN's pass marks, the repose angles, the paving stage
    for text in (
        "particles analysed",
        "clump templates",
        "pass marks",
        "classifier ratio",
        "deg (",
        "SMA/AC work ratio",
    ):
        assert text in output, text


def test_the_results_folder_names_its_files_relative_to_itself(quick_demo):
    out, _ = quick_demo
    manifest = json.loads((out / "manifest.json").read_text())
    stages = manifest["stages"]
    assert stages["database"]["paths"]["db"] == "2_database/aggregates.sqlite"
    assert stages["gan"]["paths"]["db"] == "3_gan/aggregates.sqlite"
    assert stages["dem"]["clumps"]["record"] == "4_dem/pour-clumps"
    for rel in (*stages["images"]["paths"].values(), *stages["database"]["paths"].values(), stages["gan"]["model"]):
        assert not Path(rel).is_absolute() and (out / rel).exists(), rel
    # built beside the target and renamed: no staging folder is left, and none is named in the stage figures
    assert manifest["staged_in"].startswith(".results.tmp-")
    assert sorted(p.name for p in out.parent.iterdir()) == ["results"]
    assert manifest["staged_in"] not in json.dumps(stages)
    assert manifest["staged_in"] not in (out / "summary.txt").read_text()


def test_the_gan_expands_a_copy_of_the_database(quick_demo):
    out, _ = quick_demo
    manifest = json.loads((out / "manifest.json").read_text())
    real = _sources(out / "2_database" / "aggregates.sqlite")
    expanded = _sources(out / "3_gan" / "aggregates.sqlite")
    assert "gan" not in real  # the database stage's database is only read by the later stages
    assert expanded.pop("gan") == manifest["stages"]["gan"]["sampled"] > 0
    assert expanded == real


def test_an_earlier_results_folder_is_kept_without_overwrite(quick_demo):
    out, _ = quick_demo
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    r = runner.invoke(app, ["demo", "--quick", "--out", str(out)])
    assert r.exit_code == 2
    assert "holds the results of an earlier run" in r.stderr and "--overwrite" in r.stderr
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


def test_a_stage_runs_alone_on_the_inputs_it_is_given(quick_demo, tmp_path):
    from pavedem.demo import run_demo
    from pavedem.errors import BadInputError

    out, _ = quick_demo
    with pytest.raises(BadInputError, match="the database stage needs an analysis folder"):
        run_demo(tmp_path / "alone", seed=7, quick=True, stages=("database",))
    with pytest.raises(BadInputError, match="database .*none.sqlite: does not exist"):
        run_demo(tmp_path / "alone", stages=("repose",), database=tmp_path / "none.sqlite")
    assert not (tmp_path / "alone").exists()

    analysis = out / "1_images" / "analysis"
    res = run_demo(tmp_path / "alone", seed=7, quick=True, stages=("database",), analysis=analysis)
    assert sorted(p.name for p in (tmp_path / "alone").iterdir()) == ["2_database", "manifest.json", "summary.txt"]
    assert (
        res["database"]["n_particles"]
        == json.loads((out / "manifest.json").read_text())["stages"]["database"]["n_particles"]
    )
    assert res["database"]["paths"]["db"] == "2_database/aggregates.sqlite"
    man = json.loads((tmp_path / "alone" / "manifest.json").read_text())
    assert man["config"]["inputs"] == {"analysis": str(analysis.resolve())}


def _interrupting(monkeypatch):
    """Make the images stage write a file into its folder, then be interrupted (Ctrl-C)."""
    import pavedem.demo as demo

    def interrupted(out, seed, quick):
        out.mkdir(parents=True)
        (out / "half.txt").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setitem(demo._FUNCTIONS, "images", interrupted)


def test_an_interrupted_demo_leaves_nothing(monkeypatch, tmp_path):
    _interrupting(monkeypatch)
    r = runner.invoke(app, ["demo", "--quick", "--out", str(tmp_path / "results")])
    assert r.exit_code == 130
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_overwrite_keeps_the_earlier_results(monkeypatch, tmp_path):
    from pavedem.manifest import write_manifest

    out = tmp_path / "results"
    out.mkdir()
    write_manifest(out, "pavedem demo", 1, {})
    (out / "summary.txt").write_text("the earlier run")
    _interrupting(monkeypatch)
    r = runner.invoke(app, ["demo", "--quick", "--overwrite", "--out", str(out)])
    assert r.exit_code == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "summary.txt"]
    assert (out / "summary.txt").read_text() == "the earlier run"
