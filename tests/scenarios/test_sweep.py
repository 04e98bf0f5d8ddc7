"""Sweeps: grid expansion and up-front validation, a tiny sweep on a two-worker LocalCluster with failing
points, and a rerun that reuses the completed points."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from pavedem.scenarios import ScenarioError, shipped
from pavedem.scenarios.sweeps import SweepRecord, expand_grid, parse_vary, sweep, sweep_command
from typer.testing import CliRunner

#: A 30-disc pour that settles in about a second of simulated time, without frames or pictures.
TINY = [
    "stages[0].count=30",
    "stages[0].region=[0.0, 0.2, 0.01, 0.07]",
    "outputs.frames=false",
    "outputs.picture=false",
    "outputs.snapshots=false",
]


def test_parse_vary_values():
    v = parse_vary(
        [
            "rolling_friction=0.25,0.5",
            "size=5/8,8/11",
            "engine.gravity=[0.0, -9.81],[0.0, -1.0]",
            "particles.kind=discs",
        ]
    )
    assert v == {
        "rolling_friction": [0.25, 0.5],
        "size": ["5/8", "8/11"],
        "engine.gravity": [[0.0, -9.81], [0.0, -1.0]],
        "particles.kind": ["discs"],
    }
    for bad in (["rolling_friction"], ["rolling_friction="], ["=1,2"], ["size=5/8,"], ["a=1", "a=2"]):
        with pytest.raises(ScenarioError, match="--vary"):
            parse_vary(bad)


def test_grid_expands_aliases_and_seeds():
    base, points, paths = expand_grid(
        shipped("pour-discs"), {"rolling_friction": [0.25, 0.5], "size": ["5/8", "8/11"]}, 3, TINY
    )
    # every contact of the particle material (aggregate-aggregate and aggregate-wall)
    assert paths == {
        "rolling_friction": ["contacts[0].rolling_friction", "contacts[1].rolling_friction"],
        "size": ["particles.gradation"],
    }
    assert len(points) == 2 * 2 * 3 and len({p.scenario_hash for p in points}) == 12
    assert [p.seed for p in points[:3]] == [base.seed, base.seed + 1, base.seed + 2]
    p = points[-1]
    assert p.params == {"rolling_friction": 0.5, "size": "8/11"} and p.seed == base.seed + 2
    assert [c["rolling_friction"] for c in p.data["contacts"]] == [0.5, 0.5]
    assert p.data["particles"]["gradation"] == "8/11" and p.data["stages"][0]["count"] == 30
    assert p.name.endswith(p.scenario_hash[:8]) and "rolling_friction=0.5" in p.name and "seed3" in p.name
    # the friction alias is the aggregate-aggregate contact only; kind is particles.kind
    _, pts, paths = expand_grid(shipped("pour-discs"), {"friction": [0.3], "kind": ["discs"]}, [7], TINY)
    assert paths == {"friction": ["contacts[0].friction"], "kind": ["particles.kind"]}
    assert [c["friction"] for c in pts[0].data["contacts"]] == [0.3, 0.5] and pts[0].seed == 7
    # no vary key: the seeds alone; numpy arrays of values are lists
    _, pts, _ = expand_grid(shipped("pour-discs"), {}, 2, TINY)
    assert [p.seed for p in pts] == [base.seed, base.seed + 1] and pts[0].name.startswith("seed1-")
    _, pts, _ = expand_grid(shipped("pour-discs"), {"rolling_friction": np.array([0.25, 0.5])}, 1, TINY)
    assert [p.params["rolling_friction"] for p in pts] == [0.25, 0.5]


def test_bad_grid_fails_before_anything_runs(tmp_path):
    out = tmp_path / "sw"
    with pytest.raises(ScenarioError) as err:
        sweep(shipped("pour-discs"), {"rolling_friction": [0.5, -1.0]}, 2, out, progress=False, overrides=TINY)
    assert err.value.problems == [
        "pour-discs.toml [rolling_friction=-1.0]: contacts[0].rolling_friction = -1.0: expected >= 0.0",
        "pour-discs.toml [rolling_friction=-1.0]: contacts[1].rolling_friction = -1.0: expected >= 0.0",
    ]
    assert not out.exists()  # nothing ran, nothing written
    with pytest.raises(ScenarioError, match="unknown key"):
        expand_grid(shipped("pour-discs"), {"contacts[0].rolling_frction": [0.5]}, 1, TINY)
    with pytest.raises(ScenarioError, match="no item"):
        expand_grid(shipped("pour-discs"), {"stages[4].count": [5]}, 1, TINY)
    with pytest.raises(ScenarioError, match="give the seeds with seeds="):
        expand_grid(shipped("pour-discs"), {"seed": [1, 2]}, 1, TINY)
    with pytest.raises(ScenarioError, match="seeds = 0"):
        expand_grid(shipped("pour-discs"), {"size": ["5/8"]}, 0, TINY)


def test_cli_checks_the_grid():
    from pavedem.errors import policy_typer

    app = policy_typer()  # the error policy, as under `pavedem`
    app.command()(sweep_command)
    app.command("other")(lambda: None)  # two commands, so the sweep is invoked by name as under `pavedem`
    r = CliRunner().invoke(
        app,
        [
            "sweep-command",
            str(shipped("pour-discs")),
            "--vary",
            "rolling_friction=0.25,0.5",
            "--vary",
            "size=5/8,8/11",
            "--seeds",
            "3",
            "--check",
            *sum((["--set", o] for o in TINY), []),
        ],
    )
    assert r.exit_code == 0, r.output
    assert "12 valid points (12 distinct runs)" in r.output and "size -> particles.gradation" in r.output
    r = CliRunner().invoke(app, ["sweep-command", str(shipped("pour-discs")), "--vary", "size=5/8,no-such", "--check"])
    assert r.exit_code == 2 and "gradation" in r.output and "no-such" in r.output


def test_sweep_on_two_workers_records_failures_and_reuses_points(tmp_path):
    out = tmp_path / "sweep"
    # max_seconds = 0.06 s cannot settle the pour: those points raise SimulationError while running
    vary = {"rolling_friction": [0.5, 1.0], "stages[0].max_seconds": [3.0, 0.06]}
    rec = sweep(shipped("pour-discs"), vary, 2, out, workers=2, progress=False, overrides=TINY)

    assert rec.manifest["cluster"]["workers"] == 2 and rec.manifest["points"] == 8
    rows = rec.points
    assert len(rows) == 8 and rec.table.num_rows == 8
    done = [r for r in rows if r["stages[0].max_seconds"] == 3.0]
    failed = [r for r in rows if r["stages[0].max_seconds"] == 0.06]
    assert [r["status"] for r in done] == ["done"] * 4, [r["error"] for r in done]
    assert [r["status"] for r in failed] == ["failed"] * 4
    assert len({r["worker"] for r in rows}) == 2  # the points ran in two worker processes
    for r in failed:
        assert r["error"].startswith("SimulationError") and "not settled" in r["error"]
        assert r["record"] is None and r["solid_fraction"] is None
        assert "SimulationError" in (out / "errors" / f"{r['name']}.txt").read_text()
    # every completed point is a normal run record of the base scenario with its overrides and seed
    for r in done:
        m = json.loads((Path(r["record"]) / "manifest.json").read_text())
        assert Path(r["record"]).parent == out / "points" and Path(r["record"]).name == r["name"]
        assert m["scenario_sha256"] == r["scenario_sha256"] and m["seed"] == r["seed"]
        assert [c["rolling_friction"] for c in m["scenario"]["contacts"]] == [r["rolling_friction"]] * 2
        assert r["solid_fraction"] == m["figures"]["solid_fraction"] and 0.5 < r["solid_fraction"] < 0.95
        assert r["fill.particles"] == 30 and r["bodies"] == 30
    table = pq.read_table(out / "points.parquet")
    assert table.num_rows == 8 and {"rolling_friction", "seed", "status", "error", "solid_fraction"} <= set(
        table.column_names
    )
    assert (out / "points.csv").read_text().count("\n") == 9
    summary = {
        (r["rolling_friction"], r["stages[0].max_seconds"]): r
        for r in pq.read_table(out / "summary.parquet").to_pylist()
    }
    assert summary[(0.5, 3.0)]["completed"] == 2 and summary[(0.5, 0.06)]["completed"] == 0
    sf = [r["solid_fraction"] for r in done if r["rolling_friction"] == 0.5]
    assert summary[(0.5, 3.0)]["solid_fraction.mean"] == pytest.approx(sum(sf) / 2)
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["counts"] == {"done": 4, "reused": 0, "failed": 4}
    assert manifest["vary_paths"]["rolling_friction"] == [
        "contacts[0].rolling_friction",
        "contacts[1].rolling_friction",
    ]

    assert manifest["figure"] == "figures/sweep.png" and (out / "figures" / "sweep.png").stat().st_size > 10_000

    # a rerun reuses the complete records (untouched) and runs only the failed points again, here on an
    # existing cluster named by its scheduler address
    from distributed import LocalCluster

    stamps = {r["name"]: (Path(r["record"]) / "manifest.json").stat().st_mtime_ns for r in done}
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        again = sweep(
            shipped("pour-discs"), vary, 2, out, scheduler=cluster.scheduler_address, progress=False, overrides=TINY
        )
    assert again.manifest["counts"] == {"done": 0, "reused": 4, "failed": 4}
    assert again.manifest["cluster"]["scheduler"] == cluster.scheduler_address
    assert again.manifest["cluster"]["local"] is False and again.manifest["cluster"]["workers"] == 1
    for r in again.points:
        if r["name"] in stamps:
            assert r["status"] == "reused" and r["worker"] is None
            assert (Path(r["record"]) / "manifest.json").stat().st_mtime_ns == stamps[r["name"]]
    assert {r["name"]: r["solid_fraction"] for r in again.points if r["status"] == "reused"} == {
        r["name"]: r["solid_fraction"] for r in done
    }
    assert len([p for p in (out / "points").iterdir() if not p.name.startswith(".")]) == 4
    assert SweepRecord.load(out).table.num_rows == 8


def test_the_sweep_function_is_not_shadowed_by_its_module():
    import pavedem.scenarios
    import pavedem.scenarios.sweeps  # noqa: F401 (the submodule loaded: a same-named one would replace the function)

    assert callable(pavedem.scenarios.sweep) and pavedem.scenarios.sweep is sweep
