"""The scenario runner end to end: shipped files, run records, bad files, resume."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pavedem.cli import app
from pavedem.dem.world import SimulationError, World
from pavedem.scenarios import ScenarioError, load_scenario, run
from pavedem.scenarios.runner import RunRecord, resume_scenario
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
#: Small versions of the pour scenarios: few particles, short settling, coarse frames.
SMALL_POUR = ["stages[0].count=40", "stages[0].max_seconds=3.0", "outputs.frames_period=0.25"]


def small(path: Path, extra=()) -> list[str]:
    return [*SMALL_POUR, *extra] if path.stem.startswith("pour") else list(extra)


def test_every_shipped_scenario_validates():
    files = sorted(SCENARIOS.glob("*.toml"))
    assert {"pour-discs.toml", "pour-clumps.toml"} <= {f.name for f in files}
    for f in files:
        s = load_scenario(f)
        assert s.name and s.stages and len(s.hash()) == 64


def test_pour_discs_record_holds_what_the_manifest_says(tmp_path):
    r = CliRunner().invoke(
        app,
        [
            "run",
            str(SCENARIOS / "pour-discs.toml"),
            "--out",
            str(tmp_path),
            "-q",
            *sum((["--set", o] for o in SMALL_POUR), []),
        ],
    )
    assert r.exit_code == 0, r.output
    (folder,) = [p for p in tmp_path.iterdir() if not p.name.startswith(".")]
    rec = RunRecord.load(folder)
    m = rec.manifest
    assert folder.name.startswith("pour-discs-") and folder.name.endswith(m["scenario_sha256"][:8])
    assert m["seed"] == 1 and m["scenario"]["stages"][0]["count"] == 40
    assert m["libraries"]["numpy"] == np.__version__ and len(m["stages"][0]["particles_sha256"]) == 64
    assert m["scaling"]["stiffness"].startswith("E = 10 MPa")
    assert {"stage:fill", "geometry", "analyses", "outputs"} <= set(m["timings_s"])
    assert m["figures"]["bodies"] == 40 and m["stages"][0]["particles"] == 40
    # the box carries the weight of the settled discs
    assert abs(m["figures"]["load_over_weight"] - 1.0) < 0.02
    assert 0.6 < m["figures"]["solid_fraction"] < 0.95
    assert json.loads((folder / "summary.json").read_text())["figures"] == m["figures"]
    walls = rec.series("walls")
    assert set(walls["wall_name"]) == {"box"} and len(walls["t"]) == m["series_rows"]["walls"]
    assert np.all(np.diff(walls["t"]) > 0)
    energy = rec.series("energy")
    assert energy["kinetic_translational"][-1] < energy["kinetic_translational"].max()
    for f in (
        "frames/particles.pvd",
        "figures/final.png",
        "series/walls.parquet",
        "series/energy.csv",
        "snapshots/00_fill.snapshot",
    ):
        assert (folder / f).stat().st_size > 0, f
    assert len(list((folder / "frames").glob("particles_*.vtu"))) >= 3
    w = rec.world()
    assert w.n_bodies == 40 and w.step == m["figures"]["steps"]


def test_pour_clumps_have_the_discs_sizes_and_real_shapes(tmp_path):
    records = {}
    for kind in ("discs", "clumps"):
        s = load_scenario(SCENARIOS / f"pour-{kind}.toml", overrides=SMALL_POUR)
        records[kind] = run(s, out=tmp_path, progress=False)
    sizes = {k: np.load(r.path / "state.npz")["fill_sizes_mm"] for k, r in records.items()}
    assert np.array_equal(sizes["discs"], sizes["clumps"])
    assert sizes["discs"].min() >= 5.0 and sizes["discs"].max() <= 8.0
    clumps = records["clumps"]
    assert clumps.figures["elements"] > 3 * clumps.figures["bodies"]
    assert abs(clumps.figures["load_over_weight"] - 1.0) < 0.03
    # clumps pack looser than discs of the same sizes
    assert clumps.figures["solid_fraction"] < records["discs"].figures["solid_fraction"]


def _write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = (SCENARIOS / "pour-discs.toml").read_text()


@pytest.mark.parametrize(
    "overrides, expected",
    [
        (["bogus=1"], "bad.toml: bogus = 1: unknown key"),
        (["stages[0].speeed=1"], "bad.toml: stages[0].speeed = 1: unknown key"),
        (["stages[0].max_seconds=-0.1"], "bad.toml: stages[0].max_seconds = -0.1: expected > 0.0 s"),
        (["engine.dt_factor=1.5"], "bad.toml: engine.dt_factor = 1.5: expected <= 1"),
        (["stages[0].kind='pour'"], "stages[0].kind = 'pour': unknown kind"),
        (["contacts[0].law='hertz'"], "contacts[0].law = 'hertz': expected 'pfc-linear' or 'lammps-hooke'"),
        (["contacts[0].law='lammps-hooke'"], "damping_ratio belong to law 'pfc-linear'"),
        (["particles.gradation={sieves_mm=[5.0, 8.0, 11.2], passing_pct=[0.0, 60.0, 40.0]}"], "particles.gradation"),
        (["particles.cutoff_mm=9.0"], "particles.cutoff_mm = 9.0: expected below the largest sieve 8.0 mm"),
        (["particles.kind='clumps'", "particles.database='missing.sqlite'"], "particles.database = 'missing.sqlite'"),
        (["particles.kind='clumps'", "particles.where={mineral='granite'}"], "granite"),
        (["particles.kind='clumps'", "particles.gradation='16/22'"], "particles.gradation = '16/22'"),
        (["particles.kind='clumps'", "particles.gradation={sieves_mm=[16.0, 22.4], passing_pct=[0.0, 100.0]}"], "16"),
        (["stages[0].region=[0.2, 0.0, 0.0, 0.0]"], "expected xmin < xmax"),
        (["geometry[0].width=0"], "geometry[0].width = 0: expected > 0.0 m"),
        (["analyses[0].window=[0.1, 0.0]"], "analyses[0].window = [0.1, 0.0]: expected x0 < x1 [m]"),
    ],
)
def test_bad_scenarios_fail_before_running_with_the_key_path(tmp_path, overrides, expected):
    path = _write(tmp_path, BASE)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path, overrides=overrides)
    assert expected in str(exc.value), str(exc.value)
    r = CliRunner().invoke(
        app, ["run", str(path), "--out", str(tmp_path / "runs"), *sum((["--set", o] for o in overrides), [])]
    )
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and expected in r.output
    assert not (tmp_path / "runs").exists()


def test_an_empty_database_is_named(tmp_path):
    from pavedem.database import init_db

    db = tmp_path / "empty.sqlite"
    init_db(db)
    path = _write(tmp_path, BASE)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path, overrides=["particles.kind='clumps'", f"particles.database='{db}'"])
    assert "particles.database" in str(exc.value) and "empty" in str(exc.value).lower()


def test_every_problem_is_reported_at_once(tmp_path):
    path = _write(tmp_path, BASE)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path, overrides=["bogus=1", "stages[0].max_seconds=0", "engine.thickness=-1"])
    assert len(exc.value.problems) == 3


def test_a_bad_override_is_named():
    with pytest.raises(ScenarioError, match="no item \\[5\\]"):
        load_scenario(SCENARIOS / "pour-discs.toml", overrides=["stages[5].count=3"])
    with pytest.raises(ScenarioError, match="expected key.path=value"):
        load_scenario(SCENARIOS / "pour-discs.toml", overrides=["stages"])


RESUMABLE = [*SMALL_POUR, "stages[0].settle=false"]


def _two_stage(tmp_path: Path) -> Path:
    text = BASE + '\n[[stages]]\nkind = "settle"\nname = "settle"\nmax_seconds = 3.0\n'
    return _write(tmp_path, text, "two.toml")


def test_resume_continues_bitwise(tmp_path):
    path = _two_stage(tmp_path)
    scenario = load_scenario(path, overrides=RESUMABLE)
    whole = run(scenario, out=tmp_path / "whole", progress=False)
    part = run(scenario, out=tmp_path / "cut", progress=False, stop_after=0)
    assert part.path.name.endswith(".partial") and not (part.path / "manifest.json").exists()
    r = CliRunner().invoke(app, ["run", "--resume", str(part.path), "-q"])
    assert r.exit_code == 0, r.output
    (resumed_dir,) = [p for p in (tmp_path / "cut").iterdir() if not p.name.startswith(".")]
    resumed = RunRecord.load(resumed_dir)
    a, b = whole.world(), resumed.world()
    assert a.step == b.step > 0
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
    assert np.array_equal(a.angular_velocities, b.angular_velocities)
    for name in ("walls", "energy"):
        sa, sb = whole.series(name), resumed.series(name)
        for col in sa:
            assert np.array_equal(sa[col], sb[col]), (name, col)
    assert resumed.manifest["resumed"] and resumed.figures["steps"] == whole.figures["steps"]
    with pytest.raises(ValueError, match="complete"):
        resume_scenario(resumed_dir)


def test_a_stage_too_long_in_seconds_stops_before_it_runs_and_keeps_the_earlier_stages(tmp_path):
    text = BASE + '\n[[stages]]\nkind = "run"\nname = "forever"\nseconds = 1e9\n'
    scenario = load_scenario(_write(tmp_path, text, "long.toml"), overrides=RESUMABLE)
    with pytest.raises(SimulationError, match=r"forever: 1e\+09 s of simulated time is .* more than the 1e\+10"):
        run(scenario, out=tmp_path, progress=False)
    (partial,) = tmp_path.glob(".*.partial")
    assert json.loads((partial / "progress.json").read_text())["completed"] == [0]


def test_thread_count_changes_nothing(tmp_path):
    scenario = load_scenario(SCENARIOS / "pour-discs.toml", overrides=[*SMALL_POUR, "outputs.frames=false"])
    one = run(scenario, out=tmp_path / "t1", progress=False, threads=1)
    two = run(scenario, out=tmp_path / "t2", progress=False, threads=2)
    assert one.scenario_hash == two.scenario_hash
    assert np.array_equal(one.world().positions, two.world().positions)
    assert isinstance(one.world(), World)
