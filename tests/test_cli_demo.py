"""The command line and the whole demo, end to end."""

from __future__ import annotations

import json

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


def test_quick_demo_runs_every_stage(tmp_path):
    r = runner.invoke(app, ["demo", "--quick", "--out", str(tmp_path / "results"), "--seed", "7"])
    assert r.exit_code == 0, r.output
    out = tmp_path / "results"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 7 and len(manifest["config_sha256"]) == 64
    stages = manifest["stages"]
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
    # a clump paving pass takes minutes: the quick demo says it leaves it out (tests/scenarios/test_paving.py runs it)
    assert "not in --quick" in stages["paving"]["skipped"]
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
