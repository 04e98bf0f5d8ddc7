"""What a finished run leaves: a report names the final folder, not the staging folder it was written in, and
``make demo`` can be run again (it replaces the results folder of its previous run)."""

from __future__ import annotations

import shlex
import shutil
import subprocess
from pathlib import Path

import pytest
from reliability_helpers import disc_image, png_bytes

ROOT = Path(__file__).resolve().parents[2]


def test_a_report_written_in_a_staging_folder_names_the_final_folder(tmp_path):
    """The demo writes report.html inside its staging folder: the page names the folder the user finds."""
    from pavedem.report import write_report
    from pavedem.staging import staged_output

    out = tmp_path / "results"
    with staged_output(out) as stage:
        (stage / "figure.png").write_bytes(png_bytes(disc_image()))
        write_report(stage)
    page = (out / "report.html").read_text(encoding="utf-8")
    assert f'<div class="sub">{out.resolve()} · report written' in page
    assert ".tmp-" not in page


def test_make_demo_can_be_run_twice(tmp_path, monkeypatch):
    """The arguments of the Makefile's ``demo`` recipe, run twice into one folder: the second run replaces the
    first's results (the stages are stand-ins that write one file each, so the test takes a second)."""
    if shutil.which("make") is None:
        pytest.skip("needs make")
    import pavedem.demo as demo
    from pavedem.cli import app
    from typer.testing import CliRunner

    dry = subprocess.run(["make", "-n", "-o", "setup", "demo"], cwd=ROOT, capture_output=True, text=True, check=True)
    recipe = next(shlex.split(line) for line in dry.stdout.splitlines() if " demo" in line and "pavedem" in line)
    args = recipe[recipe.index("demo") :]

    def stage(out, seed, quick, **inputs):
        out.mkdir(parents=True, exist_ok=True)
        (out / "stage.txt").write_text(f"seed {seed}")
        made = str(out / "stage.txt")  # stands for what the later stages take (analysis, database)
        return {"html": made, "paths": {"analysis": made, "db": made}}

    for name in demo.STAGES:
        monkeypatch.setitem(demo._FUNCTIONS, name, stage)
    monkeypatch.setattr(demo, "_line", lambda name, result: "")
    results = tmp_path / "results"
    for run in (1, 2):
        r = CliRunner().invoke(app, [*args, "--quick", "--out", str(results)])
        assert r.exit_code == 0, f"run {run} of `make demo`'s command {args}: {r.output[-2000:]}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # no staging or old folder left
