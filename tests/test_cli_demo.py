"""The command line and the whole demo, end to end."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from pavedem import __version__
from pavedem.cli import app

runner = CliRunner()


def test_version_and_help():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and __version__ in r.output
    r = runner.invoke(app, ["--help"])
    assert r.exit_code == 0
    for group in ("demo", "images", "samples", "db", "gan"):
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
    # the box carries the weight of the settled discs
    assert abs(dem["box_load_over_weight"] - 1.0) < 0.02
    for path in ("4_dem/settled.png", "4_dem/timeseries.csv", "4_dem/frames/particles.pvd", "summary.txt"):
        assert (out / path).stat().st_size > 0
