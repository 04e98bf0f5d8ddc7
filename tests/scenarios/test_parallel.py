"""run_many: scenarios side by side in worker processes give the records a run one after the other gives."""

import pytest
from pavedem.scenarios import ScenarioError, load_scenario, run, run_many, shipped


def _pour(seed: int):
    return load_scenario(
        shipped("pour-discs"), overrides=[f"seed={seed}", "stages[0].count=30", "outputs.frames=false"]
    )


def test_side_by_side_runs_match_runs_in_turn(tmp_path):
    scenarios = [_pour(1), _pour(2)]
    together = run_many(scenarios, tmp_path / "many", workers=2, record_names=["a", "b"])
    assert [r.path.name for r in together] == ["a", "b"]
    for sc, rec in zip(scenarios, together, strict=True):
        alone = run(sc, out=tmp_path / "alone", progress=False)
        assert rec.manifest["threads"] == 1  # two workers on this machine's cores share them out
        for key in ("bodies", "steps", "solid_fraction", "coordination_number"):
            assert rec.figures[key] == alone.figures[key], key
    assert together[0].figures["solid_fraction"] != together[1].figures["solid_fraction"]  # the seeds differ


def test_a_failing_run_raises_its_error_in_the_caller(tmp_path):
    import shutil

    from pavedem.scenarios.generate import sample_database

    db = tmp_path / "aggregates.sqlite"
    shutil.copy(sample_database(), db)
    clumps = load_scenario(shipped("pour-clumps"), overrides=["stages[0].count=30", f"particles.database='{db}'"])
    db.unlink()  # valid when loaded, gone when the worker checks it again before running
    with pytest.raises(ScenarioError, match="aggregates.sqlite"):
        run_many([clumps, _pour(1)], tmp_path / "out", workers=2)  # the other run is stopped


def test_record_names_must_match_the_scenarios(tmp_path):
    with pytest.raises(ValueError, match="2 record names for 1 scenarios"):
        run_many([_pour(1)], tmp_path, record_names=["a", "b"])


def test_an_interrupt_stops_every_worker(tmp_path, monkeypatch):
    import pavedem.scenarios.parallel as par

    started = []

    def start(job):
        started.append(real_start(job))
        return started[-1]

    def interrupted(running):
        raise KeyboardInterrupt

    real_start = par._start
    monkeypatch.setattr(par, "_start", start)
    monkeypatch.setattr(par, "_wait_any", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_many([_pour(1), _pour(2)], tmp_path, workers=2)
    assert len(started) == 2 and all(p.returncode is not None for p in started)  # stopped and reaped
    assert not [p for p in tmp_path.iterdir() if not p.name.startswith(".")]  # no record finished
