"""Conditioning, sampling into the database through the imaging pipeline, validation report, CLI."""

from __future__ import annotations

import hashlib
import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest
import torch
from pavedem.gan.pipeline import quality_reason

torch.set_num_threads(1)


def _disc(n=32, r=8.0, c=(16, 16)):
    rows, cols = np.indices((n, n)) + 0.5
    return np.where((rows - c[0]) ** 2 + (cols - c[1]) ** 2 < r**2, 1.0, -1.0).astype(np.float32)


def test_quality_filter_reasons():
    good = _disc()
    assert quality_reason(good) is None
    assert quality_reason(-np.ones((32, 32))) == "empty"
    two = np.maximum(_disc(r=4, c=(8, 8)), _disc(r=4, c=(24, 24)))
    assert quality_reason(two) == "components"
    holed = good.copy()
    holed[15:18, 15:18] = -1
    assert quality_reason(holed) == "holes"
    assert quality_reason(_disc(r=8, c=(4, 16))) == "border"
    area = ((good + 1) / 2).sum()
    assert quality_reason(good, (area * 2, area * 3)) == "area"
    assert quality_reason(good, (area * 0.9, area * 1.1)) is None


@pytest.fixture(scope="session")
def circles_squares(tmp_path_factory, square_outline):
    """An analysis folder of circles ('after' abrasion, round) and squares ('before', angular), and a model of it.

    Trained briefly (400 steps at 16 x 16 px, constant learning rate 1e-3; with ``lr_decay`` the mean rate halves,
    too little for so short a run) so the test stays well under a minute. The sizes span 1.67x, drawn with the
    size range capped at 1.4x, so sampling and validation read each image's pixel size from its area.
    """
    from pavedem.gan.train import run_training
    from synthetic_analysis import write_analysis_dir

    square = square_outline

    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    outlines, labels = [], []
    for _ in range(64):
        r = rng.uniform(3.0, 5.0)
        outlines.append(np.stack([r * np.cos(t), r * np.sin(t)], 1))
        labels.append({"size_class": "8-11.2", "abrasion": "after"})
        outlines.append(square(rng, rng.uniform(3.0, 5.0) * 0.85))
        labels.append({"size_class": "8-11.2", "abrasion": "before"})
    root = tmp_path_factory.mktemp("cs")
    write_analysis_dir(root / "analysis", outlines, labels, tag="circles_squares")
    fig = run_training(root / "analysis", root / "run", size=16, dim=16, z_dim=32, batch=32, steps=400, lr=1e-3,
                       lr_decay=False, seed=0, checkpoint_every=150, threads=1, holdout=0.25, max_size_ratio=1.4,
                       progress=False)  # fmt: skip
    return root, fig


def test_conditioning_is_recognised_by_an_independent_classifier(circles_squares):
    from pavedem.gan.classifier import SilhouetteClassifier
    from pavedem.gan.data import model_set
    from pavedem.gan.sample import GanModel

    root, fig = circles_squares
    model = GanModel.load(root / "run" / "model.pt")
    data, train, hold = model_set(root / "analysis", model.meta, model.vocab)
    assert len(hold) == 32 and len(train) == 96
    clf = SilhouetteClassifier(2, seed=1).fit(data.images[train], data.labels["abrasion"][train], steps=150)
    assert (clf.predict(data.images[hold]) == data.labels["abrasion"][hold]).mean() >= 0.9
    acc = {}
    for ab in ("after", "before"):
        gen = model.generate(100, {"size_class": "8-11.2", "abrasion": ab}, seed=5)
        acc[ab] = (clf.predict(gen) == data.vocab["abrasion"].index(ab)).mean()
    assert min(acc.values()) >= 0.7 and np.mean(list(acc.values())) >= 0.8, acc  # chance is 0.5


def test_sampled_particles_become_database_rows(circles_squares, tmp_path):
    from pavedem.database import init_db, query
    from pavedem.database.schema import connect
    from pavedem.gan.sample import sample_to_database

    root, _ = circles_squares
    db = tmp_path / "agg.sqlite"
    init_db(db)
    before = {"size_class": "8-11.2", "abrasion": "before"}
    fig = sample_to_database(root / "run" / "model.pt", db, tmp_path / "s", 12, before, seed=2, templates="bubblepack")
    assert fig["accepted"] == fig["imported"] == 12
    assert fig["generated"] >= 12 + sum(fig["rejected"].values())
    assert fig["acceptance"] == pytest.approx(1 - sum(fig["rejected"].values()) / fig["generated"])
    rows = query(db, where={"source": "gan"}, contours=True)
    assert len(rows) == 12
    for r in rows:
        assert r["model_id"] == fig["model_id"] and r["size_class"] == "8-11.2" and r["abrasion"] == "before"
        assert np.isfinite(r["indices"]["ga"])
        assert 0.7 * 5.1**2 < r["indices"]["area_mm2"] < 1.3 * 8.5**2  # the real squares' 26-72 mm^2, read back
        assert len(r["contour"]) >= 8
    con = connect(db)
    try:
        (name,) = con.execute("SELECT name FROM models WHERE id = ?", (fig["model_id"],)).fetchone()
    finally:
        con.close()
    assert name == "acwgan-gp"
    assert len(list((tmp_path / "s" / "images").glob("*.png"))) == 12
    assert json.loads((tmp_path / "s" / "manifest.json").read_text())["figures"]["accepted"] == 12
    # the same model sampled again with the same seed gives the same images: skipped as duplicates
    again = sample_to_database(root / "run" / "model.pt", db, tmp_path / "s2", 12, before, seed=2, templates=None)
    assert again["model_id"] == fig["model_id"] and again["imported"] == 0
    with pytest.raises(ValueError, match="not a class"):
        sample_to_database(
            root / "run" / "model.pt", db, tmp_path / "s3", 5, {"size_class": "2-5.6", "abrasion": "before"}
        )


def test_validation_report(circles_squares, tmp_path):
    from pavedem.gan.train import run_training
    from pavedem.gan.validate import validate

    root, _ = circles_squares
    base = run_training(root / "analysis", root / "wgan", model="wgan-gp", size=16, dim=8, z_dim=32, batch=32, steps=20,
                        lr=1e-3, seed=0, threads=1, holdout=0.25, progress=False)  # fmt: skip
    rep = validate([root / "run" / "model.pt", base["model_path"]], root / "analysis", tmp_path, n_per_class=30,
                   classifier_steps=150)  # fmt: skip
    for f in ("report.json", "manifest.json", "tsne.png", "cdf_ga.png", "losses_acwgan-gp.png", "samples.png"):
        assert (tmp_path / f).is_file(), f
    m = rep["models"]["acwgan-gp"]
    assert set(m["per_class"]) == {"size_class=8-11.2,abrasion=after", "size_class=8-11.2,abrasion=before"}
    assert m["classifier"]["ratio_to_real"] >= 0.8
    assert 0 <= m["prdc_descriptors"]["coverage"] <= 1
    assert rep["models"]["wgan-gp"]["conditional"] is False and "classifier" not in rep["models"]["wgan-gp"]
    assert rep["pass"]["classifier_ratio_ok"] is True
    assert set(rep["reference"]["ga_ks_ratio_training_images"]) == set(m["per_class"])
    assert all(0 <= v < 5 for v in rep["reference"]["ga_ks_ratio_training_images"].values())
    # circles (after) are rounder than squares (before), for real and generated silhouettes
    ab = m["abrasion_effect"]
    assert ab["real_all_classes"] is True and ab["generated_all_classes"] is True
    assert set(rep["winners"]) >= {"coverage (higher)", "frechet_classifier_features (lower)"}
    json.loads((tmp_path / "report.json").read_text())


def test_sample_output_is_replaced_only_with_overwrite(circles_squares, tmp_path):
    from pavedem.database import init_db, query
    from pavedem.errors import OutputExistsError
    from pavedem.gan.sample import sample_to_database

    root, _ = circles_squares
    db, out = tmp_path / "agg.sqlite", tmp_path / "s"
    init_db(db)
    labels = {"size_class": "8-11.2", "abrasion": "after"}
    first = sample_to_database(root / "run" / "model.pt", db, out, 3, labels, seed=1, templates=None)
    assert first["imported"] == 3 and len(list((out / "images").glob("*.png"))) == 3
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "imported" and man["figures"]["model_id"] == first["model_id"]
    assert man["outputs"]["csv"] == str(out / "analysis" / "particles.csv")
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(OutputExistsError, match="--overwrite"):
        sample_to_database(root / "run" / "model.pt", db, out, 2, labels, seed=2, templates=None, overwrite=False)
    assert {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert len(query(db, where={"source": "gan"})) == 3  # nothing generated or imported
    again = sample_to_database(root / "run" / "model.pt", db, out, 2, labels, seed=2, templates=None, overwrite=True)
    assert again["imported"] == 2 and len(list((out / "images").glob("*.png"))) == 2  # the first run's are gone
    assert len(query(db, where={"source": "gan"})) == 5
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_interrupted_validation_leaves_nothing(circles_squares, tmp_path, monkeypatch):
    import pavedem.gan.validate as gv

    root, _ = circles_squares

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(gv, "_gallery", interrupt)  # the last figure, after the others were written
    with pytest.raises(KeyboardInterrupt):
        gv.validate([root / "run" / "model.pt"], root / "analysis", tmp_path / "v", n_per_class=10,
                    classifier_steps=10, tsne=False)  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_run_training_resume_keeps_the_checkpoints_end_unless_steps_given(circles_squares, tmp_path):
    from pavedem.gan.sample import GanModel
    from pavedem.gan.train import run_training

    root, _ = circles_squares
    ck = root / "run" / "checkpoints" / "step_000300.pt"  # of a 400-step training
    kw = dict(resume=ck, threads=1, holdout=0.25, progress=False)
    own = run_training(root / "analysis", tmp_path / "own_end", **kw)
    assert own["steps"] == 400
    law = GanModel.load(root / "run" / "model.pt").meta["size_law"]
    assert law["8-11.2"]["gamma"] < 1 and GanModel.load(own["model_path"]).meta["size_law"] == law  # kept on resume
    assert run_training(root / "analysis", tmp_path / "new_end", steps=305, **kw)["steps"] == 305


def test_cli_train_sample_validate_errors(tmp_path):
    from pavedem.gan.cli import gan_app
    from typer.testing import CliRunner

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00" * 100)
    r = CliRunner().invoke(gan_app, ["sample", str(bad), "--db", str(tmp_path / "x.sqlite"), "-n", "3"])
    assert r.exit_code == 2 and "corrupt" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(gan_app, ["train", str(tmp_path / "nothing"), "--steps", "1"])
    assert r.exit_code == 2 and "neither" in r.output


def test_demo_stage_quick(labelled_outlines, tmp_path):
    from pavedem.database import import_analysis, query
    from pavedem.demo.stages import gan_stage
    from pavedem.gan.sample import GanModel
    from synthetic_analysis import write_analysis_dir

    contours, labels = labelled_outlines
    rows = [{"size_class": s, "abrasion": a} for s, a in zip(labels["size_class"], labels["abrasion"], strict=True)]
    write_analysis_dir(tmp_path / "analysis", contours, rows, tag="demo_test")
    db = tmp_path / "agg.sqlite"
    import_analysis(db, tmp_path / "analysis", templates=None, progress=False)
    res = gan_stage(tmp_path / "gan", seed=1, quick=True, database=db)
    assert res["steps"] == 100
    # the model is the one row of the expanded database's models table: this checkpoint, trained on that database
    with sqlite3.connect(res["paths"]["db"]) as con:
        con.row_factory = sqlite3.Row
        models = [dict(r) for r in con.execute("SELECT * FROM models")]
    (row,) = models
    assert row["id"] == res["model_id"] and row["name"] == "acwgan-gp"
    assert row["checkpoint_sha256"] == hashlib.sha256(Path(res["model"]).read_bytes()).hexdigest()
    assert Path(row["training_data"]).resolve() == Path(res["paths"]["db"]).resolve()
    params = json.loads(row["params"])
    assert params["step"] == 100 and params["vocab"] == GanModel.load(Path(res["model"])).vocab
    # the samples go into the stage's copy of the database (the GAN-expanded one), made by that model; the input
    # is only read
    gan_rows = query(res["paths"]["db"], where={"source": "gan"})
    assert res["sampled"] == len(gan_rows) > 0 and {r["model_id"] for r in gan_rows} == {res["model_id"]}
    assert query(db, where={"source": "gan"}) == []
    assert res["sample_labels"] == {"size_class": "small", "abrasion": "after"}
    for f in ("train/model.pt", "train/losses.png", "samples/manifest.json", "validation/report.json", "manifest.json"):
        assert (tmp_path / "gan" / f).is_file(), f
    assert isinstance(res["passed"], bool) and res["classifier_ratio"] > 0
