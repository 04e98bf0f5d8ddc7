"""Output folders of the GAN commands: atomic, never mixing runs, replaced only with --overwrite, nothing left
half-written by an interrupt; `gan sample` writes and imports nothing when no sample passes the filter."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from pavedem.errors import NothingProcessedError, OutputExistsError
from pavedem.gan.train import TrainingInterrupted, run_training
from pavedem.gan.trainer import Trainer

torch.set_num_threads(1)

TINY = dict(size=32, dim=8, z_dim=16, batch=8, threads=1, progress=False)


def _snapshot(folder):
    """Every file under ``folder`` with its bytes (to show that nothing changed)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _leftovers(parent):
    """Staging folders or temporary files of an unfinished write."""
    return [p.name for p in parent.iterdir() if p.name.startswith(".")]


def _tiny_data(tiny_set):
    return tiny_set, np.arange(48), np.arange(48, 64)


def _interrupt_at(monkeypatch, step, interrupt=KeyboardInterrupt):
    """Ctrl-C (or ``interrupt``) when the training reaches ``step`` (before that step's update)."""
    train_step = Trainer.train_step

    def step_or_interrupt(self):
        if self.step == step:
            raise interrupt
        return train_step(self)

    monkeypatch.setattr(Trainer, "train_step", step_or_interrupt)


def test_run_folder_is_replaced_only_with_overwrite_and_never_mixes_runs(tiny_set, tmp_path):
    out = tmp_path / "run"
    first = run_training(tmp_path / "src", out, data=_tiny_data(tiny_set), steps=2, checkpoint_every=1, **TINY)
    assert first["model_path"] == str(out / "model.pt") and (out / "model.pt").is_file()
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["step_000001.pt", "step_000002.pt"]
    assert json.loads((out / "manifest.json").read_text())["status"] == "complete"
    before = _snapshot(out)
    with pytest.raises(OutputExistsError, match="--overwrite") as err:
        run_training(tmp_path / "src", out, data=_tiny_data(tiny_set), steps=3, overwrite=False, **TINY)
    assert str(out) in str(err.value)
    assert _snapshot(out) == before
    run_training(tmp_path / "src", out, data=_tiny_data(tiny_set), steps=3, checkpoint_every=3, overwrite=True, **TINY)
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["step_000003.pt"]  # none of the first run's
    assert json.loads((out / "manifest.json").read_text())["figures"]["steps"] == 3
    assert _leftovers(tmp_path) == []
    # a folder pavedem did not write is never replaced
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(OutputExistsError, match="did not write"):
        run_training(tmp_path / "src", tmp_path / "mine", data=_tiny_data(tiny_set), steps=1, overwrite=True, **TINY)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep"
    with pytest.raises(ValueError, match="run_training: unknown key 'setps'"):
        run_training(tmp_path / "src", tmp_path / "new", data=_tiny_data(tiny_set), setps=3, **TINY)
    assert not (tmp_path / "new").exists()


def test_interrupted_training_keeps_its_checkpoints_and_resumes(tiny_set, tmp_path, monkeypatch):
    out = tmp_path / "run"
    _interrupt_at(monkeypatch, 3)
    with pytest.raises(TrainingInterrupted) as err:
        run_training(tmp_path / "src", out, data=_tiny_data(tiny_set), steps=4, checkpoint_every=2, **TINY)
    assert isinstance(err.value, KeyboardInterrupt)  # library callers see an interrupt
    assert err.value.step == 3 and err.value.last_checkpoint == out / "checkpoints" / "step_000002.pt"
    assert "--resume" in str(err.value) and str(err.value.last_checkpoint) in str(err.value)
    assert sorted(p.name for p in out.iterdir()) == ["checkpoints", "losses.csv", "losses.png", "manifest.json"]
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "interrupted" and man["last_checkpoint"] == str(err.value.last_checkpoint)
    assert man["figures"]["model_path"] is None and man["figures"]["steps"] == 3
    assert len((out / "losses.csv").read_text().splitlines()) == 1 + 3
    assert _leftovers(tmp_path) == []
    monkeypatch.undo()
    resume = err.value.last_checkpoint
    done = run_training(tmp_path / "src", tmp_path / "resumed", data=_tiny_data(tiny_set), resume=resume, **TINY)
    assert done["steps"] == 4 and (tmp_path / "resumed" / "model.pt").is_file()


def test_a_terminated_training_says_so_to_the_cli(tiny_set, tmp_path, monkeypatch):
    from pavedem.errors import EXIT_TERMINATED, Terminated, classify

    _interrupt_at(monkeypatch, 3, Terminated)
    with pytest.raises(TrainingInterrupted) as err:
        run_training(tmp_path / "src", tmp_path / "run", data=_tiny_data(tiny_set), steps=4, checkpoint_every=2, **TINY)
    assert err.value.terminated
    assert classify(err.value)[0] == EXIT_TERMINATED  # 143 and "terminated (SIGTERM)", not Ctrl-C's 130


def test_interrupt_before_the_first_checkpoint_leaves_everything_as_it_was(tiny_set, tmp_path, monkeypatch):
    _interrupt_at(monkeypatch, 1)
    with pytest.raises(KeyboardInterrupt) as err:
        run_training(tmp_path / "src", tmp_path / "new", data=_tiny_data(tiny_set), steps=4, checkpoint_every=2, **TINY)
    assert not isinstance(err.value, TrainingInterrupted)
    assert not (tmp_path / "new").exists() and _leftovers(tmp_path) == []
    monkeypatch.undo()
    old = tmp_path / "old"
    run_training(tmp_path / "src", old, data=_tiny_data(tiny_set), steps=1, **TINY)
    before = _snapshot(old)
    _interrupt_at(monkeypatch, 1)
    with pytest.raises(KeyboardInterrupt):
        run_training(tmp_path / "src", old, data=_tiny_data(tiny_set), steps=4, checkpoint_every=2, overwrite=True,
                     **TINY)  # fmt: skip
    assert _snapshot(old) == before and _leftovers(tmp_path) == []


def test_the_model_is_recorded_once_the_run_folder_is_in_place(tiny_set, tmp_path):
    from pavedem.database import init_db

    db = tmp_path / "agg.sqlite"
    init_db(db)
    fig = run_training(tmp_path / "src", tmp_path / "run", data=_tiny_data(tiny_set), steps=1, db=db, **TINY)
    assert isinstance(fig["model_id"], int)
    assert json.loads((tmp_path / "run" / "manifest.json").read_text())["figures"]["model_id"] == fig["model_id"]
    # a database that fails after the training does not cost the run folder
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not a database" * 100)
    with pytest.raises(Exception, match="junk.sqlite"):
        run_training(tmp_path / "src", tmp_path / "run2", data=_tiny_data(tiny_set), steps=1, db=junk, **TINY)
    assert (tmp_path / "run2" / "model.pt").is_file()
    assert json.loads((tmp_path / "run2" / "manifest.json").read_text())["figures"]["model_id"] is None


def test_sample_writes_and_imports_nothing_when_no_sample_passes(tiny_checkpoints, tmp_path):
    from pavedem.database import init_db, query
    from pavedem.gan.sample import sample_to_database

    _, empty = tiny_checkpoints
    db = tmp_path / "agg.sqlite"
    init_db(db)
    before = db.read_bytes()
    with pytest.raises(NothingProcessedError, match="none of the .* generated silhouettes passed") as err:
        sample_to_database(empty, db, tmp_path / "s", 3, {"size_class": "small", "abrasion": "after"})
    assert "empty " in str(err.value) and err.value.exit_code == 1  # the reason: every image blank
    assert not (tmp_path / "s").exists() and _leftovers(tmp_path) == []
    assert db.read_bytes() == before and query(db) == []


def test_cli_refuses_existing_results_without_overwrite(tiny_checkpoints, labelled_outlines, tmp_path):
    from pavedem.gan.cli import gan_app
    from synthetic_analysis import write_analysis_dir
    from typer.testing import CliRunner

    good, empty = tiny_checkpoints
    contours, labels = labelled_outlines
    rows = [{"size_class": s, "abrasion": a} for s, a in zip(labels["size_class"], labels["abrasion"], strict=True)]
    src = write_analysis_dir(tmp_path / "analysis", contours, rows, tag="cli_outputs")
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "manifest.json").write_text(json.dumps({"pavedem_version": "0.1.0", "command": "pavedem gan train"}))
    before = _snapshot(earlier)
    commands = {
        "train": ["train", str(src), "--steps", "1", "--size", "32", "--dim", "8", "--out", str(earlier)],
        "sample": ["sample", str(good), "--db", str(tmp_path / "x.sqlite"), "-n", "2", "--size-class", "small",
                   "--abrasion", "after", "--out", str(earlier)],
        "validate": ["validate", str(good), "--source", str(src), "--out", str(earlier)],
    }  # fmt: skip
    for name, args in commands.items():
        r = CliRunner().invoke(gan_app, args)
        assert r.exit_code == 2, (name, r.output)
        lines = r.output.strip().splitlines()
        assert len(lines) == 1 and "earlier run" in lines[0] and "--overwrite" in lines[0], (name, r.output)
        assert _snapshot(earlier) == before
    assert not (tmp_path / "x.sqlite").exists()
    # no sample passes: exit 1, one line, nothing written
    args = ["sample", str(empty), "--db", str(tmp_path / "y.sqlite"), "-n", "2", "--size-class", "small",
            "--abrasion", "after", "--out", str(tmp_path / "s")]  # fmt: skip
    r = CliRunner().invoke(gan_app, args)
    assert r.exit_code == 1 and "passed the quality filter" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "s").exists()


def test_cli_train_interrupted_exits_130_and_names_the_checkpoint(labelled_outlines, tmp_path, monkeypatch):
    from pavedem.gan.cli import gan_app
    from synthetic_analysis import write_analysis_dir
    from typer.testing import CliRunner

    contours, labels = labelled_outlines
    rows = [{"size_class": s, "abrasion": a} for s, a in zip(labels["size_class"], labels["abrasion"], strict=True)]
    src = write_analysis_dir(tmp_path / "analysis", contours, rows, tag="cli_interrupt")
    _interrupt_at(monkeypatch, 3)
    out = tmp_path / "run"
    args = ["train", str(src), "--steps", "4", "--checkpoint-every", "2", "--size", "32", "--dim", "8", "--batch", "8",
            "--threads", "1", "--no-progress", "--out", str(out)]  # fmt: skip
    r = CliRunner().invoke(gan_app, args)
    assert r.exit_code == 130, r.output
    assert "interrupted at step 3" in r.output and "--resume" in r.output and "step_000002.pt" in r.output
    assert (out / "checkpoints" / "step_000002.pt").is_file() and not (out / "model.pt").exists()
