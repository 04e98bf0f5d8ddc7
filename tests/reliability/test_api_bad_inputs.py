"""Bad input to the Python API: the ``World`` (its public API only), the image readers, the database and the
GAN checkpoints. Each case asserts the exception type and that its message names the problem."""

from __future__ import annotations

import math
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from reliability_helpers import disc_image, png_bytes, png_with_header, tree_digest


def _world(n: int = 2):
    from pavedem.dem import World

    w = World(dt=1e-6)
    w.add_discs(np.linspace(0.0, 0.01 * (n - 1), n), np.zeros(n), np.full(n, 0.004), density=2650.0)
    return w


def _snapshot() -> bytes:
    return _world().snapshot()


WORLD_CASES = [
    ("dt-negative", lambda W: W(dt=-1.0), ValueError, "dt"),
    ("dt-nan", lambda W: W(dt=float("nan")), ValueError, "dt"),
    ("dt-inf", lambda W: W(dt=float("inf")), ValueError, "dt"),
    ("threads-absurd", lambda W: W(dt=1e-6, threads=10**6), ValueError, "threads"),
    ("thickness-zero", lambda W: W(dt=1e-6, thickness=0.0), ValueError, "thickness"),
    ("radius-negative", lambda W: _world().add_discs([0.5], [0.5], [-1e-3], density=2650.0), ValueError, "radius"),
    ("radius-nan", lambda W: _world().add_discs([0.5], [0.5], [float("nan")], density=2650.0), ValueError, "radius"),
    (
        "position-nan",
        lambda W: _world().add_discs([float("nan")], [0.0], [1e-3], density=2650.0),
        ValueError,
        "position",
    ),
    ("lengths-differ", lambda W: _world().add_discs([0.0, 1.0], [0.0], [1e-3], density=2650.0), ValueError, "lengths"),
    ("density-negative", lambda W: _world().add_discs([0.5], [0.5], [1e-3], density=-5.0), ValueError, "density"),
    ("wall-one-vertex", lambda W: _world().add_wall([[0.0, 0.0]]), ValueError, "vertices"),
    ("fix-unknown-body", lambda W: _world().fix([99]), ValueError, "body"),
    ("velocity-infinite", lambda W: _world().set_velocities([0], [math.inf], [0.0], [0.0]), ValueError, "finite"),
    ("steps-negative", lambda W: _world().run(steps=-1), ValueError, "steps"),
    ("steps-overflow", lambda W: _world().run(steps=2**62), ValueError, "steps"),
    ("snapshot-empty", lambda W: W.from_snapshot(b""), "SnapshotError", "snapshot"),
    ("snapshot-garbage", lambda W: W.from_snapshot(b"not a snapshot" * 10), "SnapshotError", "snapshot"),
    ("snapshot-truncated", lambda W: W.from_snapshot(_snapshot()[:-7]), "SnapshotError", "snapshot"),
    ("snapshot-bit-flip", lambda W: W.from_snapshot(_flip(_snapshot(), 200)), "SnapshotError", "snapshot"),
    ("snapshot-file-missing", lambda W: W.load("/nonexistent/world.snap"), "SnapshotError", "No such file"),
]


def _flip(data: bytes, i: int) -> bytes:
    b = bytearray(data)
    b[i % len(b)] ^= 0x10
    return bytes(b)


@pytest.mark.parametrize("case", WORLD_CASES, ids=[c[0] for c in WORLD_CASES])
def test_world_bad_input(case):
    from pavedem.dem import World
    from pavedem.dem.world import SnapshotError

    _, fn, exc_type, match = case
    exc_type = SnapshotError if exc_type == "SnapshotError" else exc_type
    with pytest.raises(exc_type) as info:
        fn(World)
    assert match.lower() in str(info.value).lower()


# --------------------------------------------------------------------------------------------------
# image readers
# --------------------------------------------------------------------------------------------------
READER_CASES = [
    ("png-header-huge", "big.png", png_with_header(2_000_000, 2_000_000), "over the limit"),
    ("png-header-huge-16bit", "big.png", png_with_header(200_000, 200_000, depth=16), "over the limit"),
    ("png-header-huge-rgb", "big.png", png_with_header(100_000, 100_000, colour=2), "over the limit"),
    ("png-header-zero-size", "z.png", png_with_header(0, 10), "cannot read"),
    ("png-signature-only", "s.png", b"\x89PNG\r\n\x1a\n", "cannot read"),
    ("jpeg-garbage", "g.jpg", b"\xff\xd8\xff\xe0" + b"\x00" * 40, "cannot read"),
    ("tiff-garbage", "g.tif", b"MM\x00*" + b"\x01" * 40, "cannot read"),
    ("empty", "e.png", b"", "empty"),
]


@pytest.mark.parametrize("case", READER_CASES, ids=[c[0] for c in READER_CASES])
def test_reader_refuses(case, tmp_path):
    from pavedem.imaging.io import ImageReadError, read_image

    _, name, data, match = case
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(ImageReadError, match=match):
        read_image(p)


def test_pixel_limit_is_configurable_and_applies_to_every_reader(tmp_path, monkeypatch):
    import tifffile
    from pavedem.imaging import io
    from PIL import Image

    img = disc_image(64)
    files = {"a.png": png_bytes(img)}
    (tmp_path / "a.png").write_bytes(files["a.png"])
    Image.fromarray(img).convert("P").save(tmp_path / "p.png")  # palette: Pillow's path
    Image.fromarray(img).save(tmp_path / "j.jpg")
    tifffile.imwrite(tmp_path / "t.tif", img)
    try:
        io.set_max_image_pixels(64 * 64)
        for name in ("a.png", "p.png", "j.jpg", "t.tif"):
            assert io.read_image(tmp_path / name)[0].shape == (64, 64)
        io.set_max_image_pixels(64 * 64 - 1)
        for name in ("a.png", "p.png", "j.jpg", "t.tif"):
            with pytest.raises(io.ImageReadError, match="over the limit of 4095 pixels"):
                io.read_image(tmp_path / name)
        with pytest.raises(io.ImageReadError, match="whole number"):
            io.set_max_image_pixels(0)
    finally:
        io.set_max_image_pixels(None)
    monkeypatch.setenv("PAVEDEM_MAX_IMAGE_PIXELS", "100")
    assert io.max_image_pixels() == 100
    with pytest.raises(io.ImageReadError, match="over the limit of 100 pixels"):
        io.read_image(tmp_path / "a.png")
    monkeypatch.setenv("PAVEDEM_MAX_IMAGE_PIXELS", "lots")
    with pytest.raises(io.ImageReadError, match="PAVEDEM_MAX_IMAGE_PIXELS"):
        io.max_image_pixels()
    monkeypatch.delenv("PAVEDEM_MAX_IMAGE_PIXELS")
    assert io.max_image_pixels() == io.DEFAULT_MAX_IMAGE_PIXELS


# --------------------------------------------------------------------------------------------------
# analysis outputs: never read back, atomic, not mixed
# --------------------------------------------------------------------------------------------------
def _two_images(inputs, d: Path) -> Path:
    """A copy of the shared sample set with its first two images (8 particles each), labels and outlines."""
    d.mkdir()
    for p in sorted(inputs.images.glob("*.png"))[:2]:
        shutil.copy(p, d / p.name)
    for name in ("labels.csv", "true_outlines.npz", "manifest.json"):
        if (inputs.images / name).exists():
            shutil.copy(inputs.images / name, d / name)
    return d


def test_analysis_beside_the_images_never_reads_its_own_outputs(inputs, tmp_path):
    from pavedem.imaging.analyze import run_analysis

    d = _two_images(inputs, tmp_path / "imgs")
    samples_manifest = '{"pavedem_version": "0.1.0", "command": "pavedem samples generate"}\n'
    (d / "manifest.json").write_text(samples_manifest)  # the sample set's own manifest is kept
    first, _ = run_analysis(d, d, progress=False, overwrite=False)
    assert (d / "summary.png").is_file() and (d / "overlays").is_dir() and (d / "analysis_manifest.json").is_file()
    assert (d / "manifest.json").read_text() == samples_manifest
    second, _ = run_analysis(d, d, progress=False, overwrite=True)
    assert len(second.rows) == len(first.rows) > 0
    assert {r["image"] for r in second.rows} == {r["image"] for r in first.rows}  # no summary.png, no overlay
    assert not list(d.glob(".pavedem-tmp-*"))


def test_an_interrupted_analysis_leaves_the_old_results_untouched(inputs, tmp_path, monkeypatch):
    from pavedem.imaging import analyze
    from pavedem.imaging.analyze import run_analysis

    out = tmp_path / "analysis"
    images = _two_images(inputs, tmp_path / "imgs")
    run_analysis(images, out, progress=False, overlays=False)
    before = tree_digest(out)

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(analyze, "write_summary", interrupted, raising=False)
    import pavedem.imaging.figures as figures

    monkeypatch.setattr(figures, "write_summary", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_analysis(images, out, progress=False, overwrite=True, overlays=False)
    assert tree_digest(out) == before  # the earlier run's folder, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["analysis", "imgs"]  # no staging folder left


# --------------------------------------------------------------------------------------------------
# database
# --------------------------------------------------------------------------------------------------
def test_csv_cell_that_is_not_a_number_names_file_row_and_column(inputs, tmp_path):
    import csv

    from pavedem.database import DatabaseError, import_analysis

    d = tmp_path / "a"
    shutil.copytree(inputs.analysis, d)
    (d / "particles.parquet").unlink()

    def write(rows):
        with open(d / "particles.csv", "w", newline="") as fh:
            csv.writer(fh, lineterminator="\n").writerows(rows)

    with open(d / "particles.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    col = rows[0].index("aspect_ratio")
    rows[5][col] = "n/a"
    write(rows)
    with pytest.raises(
        DatabaseError, match=r"particles.csv: row 5 \(line 6\), column 'aspect_ratio': 'n/a' is not a number"
    ):
        import_analysis(tmp_path / "x.sqlite", d, progress=False)
    assert not (tmp_path / "x.sqlite").exists()
    rows[5][col] = ""  # an empty cell is an unknown value, not an error, and the index is kept for the others
    write(rows)
    import_analysis(tmp_path / "x.sqlite", d, progress=False)
    from pavedem.database import query

    values = [r["indices"].get("aspect_ratio") for r in query(tmp_path / "x.sqlite")]
    assert sum(v is None for v in values) == 1 and sum(v is not None for v in values) == len(values) - 1


def test_read_only_database_reads_and_refuses_writes_plainly(inputs, tmp_path, monkeypatch):
    """A database the process may not write: reading commands work (nothing written), writing ones say why.

    As root every file is writable, so the check the library makes (``schema._writable``) is made to answer
    as it does for a read-only file; the connection then uses SQLite's ``mode=ro``."""
    import pavedem.database.schema as schema
    from pavedem.database import DatabaseError, check_db, import_analysis, query, stats

    p = tmp_path / "ro.sqlite"
    shutil.copy(inputs.db, p)
    before = tree_digest(p)  # the file itself (SQLite may add its WAL index beside it here, where it can)
    monkeypatch.setattr(schema, "_writable", lambda path: False)
    assert len(query(p)) == 8 and stats(p)["n_particles"] == 8 and check_db(p).ok
    with pytest.raises(DatabaseError, match="is read-only.*reading commands"):
        import_analysis(p, inputs.analysis, progress=False)
    with pytest.raises(DatabaseError, match="is read-only"):
        schema.init_db(p)
    assert tree_digest(p) == before


def test_db_check_finds_every_kind_of_altered_value(inputs, tmp_path):
    from pavedem.database import check_db

    edits = [
        "UPDATE particles SET sieve_mm = 1.0 WHERE id = 1",
        "UPDATE particles SET size_class = '2-5.6' WHERE id = 2",
        "UPDATE templates SET polar_inertia_mm4 = polar_inertia_mm4 * 1.0000001 WHERE id = 3",
        "UPDATE templates SET hausdorff_rel = 0 WHERE id = 4",
    ]
    for k, sql in enumerate(edits):
        p = tmp_path / f"e{k}.sqlite"
        shutil.copy(inputs.db, p)
        assert check_db(p).ok
        con = sqlite3.connect(p)
        con.execute(sql)
        con.commit()
        con.close()
        report = check_db(p)
        assert not report.ok and any("checksum" in q for q in report.problems), (sql, report.problems)


def test_a_version_1_database_gets_checksums_when_migrated(inputs, tmp_path):
    from pavedem.database import check_db, init_db

    p = tmp_path / "v1.sqlite"
    shutil.copy(inputs.db, p)
    con = sqlite3.connect(p)  # make it what a version-1 file was: no checksum columns
    for table in ("particles", "templates"):
        con.execute(f"ALTER TABLE {table} DROP COLUMN checksum")
    con.execute("PRAGMA user_version = 1")
    con.commit()
    con.close()
    assert init_db(p) == 2
    assert check_db(p).ok


# --------------------------------------------------------------------------------------------------
# GAN checkpoints
# --------------------------------------------------------------------------------------------------
def test_checkpoint_checksum_and_finite_weights(gan_inputs, tmp_path):
    import torch
    from pavedem.gan import CheckpointError, read_checkpoint, weights_digest
    from pavedem.gan.sample import GanModel

    ck = read_checkpoint(gan_inputs.checkpoint)
    assert ck["weights_sha256"] == weights_digest(ck)
    GanModel.load(gan_inputs.checkpoint)
    name = next(n for n, v in ck["generator"].items() if v.is_floating_point())
    ck["generator"][name].view(-1)[0] += 1.0
    torch.save(ck, tmp_path / "altered.pt")
    with pytest.raises(CheckpointError, match="do not match the checksum"):
        GanModel.load(tmp_path / "altered.pt")
    ck["generator"][name].view(-1)[0] = float("inf")
    ck["weights_sha256"] = weights_digest(ck)
    torch.save(ck, tmp_path / "inf.pt")
    with pytest.raises(CheckpointError, match="NaN or infinite"):
        read_checkpoint(tmp_path / "inf.pt")
    old = read_checkpoint(gan_inputs.checkpoint)
    old["version"] = 1
    del old["weights_sha256"]
    torch.save(old, tmp_path / "v1.pt")
    with pytest.raises(CheckpointError, match="version 1 is not supported"):  # only the current format is read
        read_checkpoint(tmp_path / "v1.pt")


def test_errors_are_classified_with_their_exit_codes():
    from pavedem.errors import EXIT_RUNTIME, EXIT_USAGE, NothingProcessedError, classify

    assert classify(ValueError("bad value"), "pavedem x") == (EXIT_USAGE, "bad value; see `pavedem x --help`")
    assert classify(FileNotFoundError(2, "No such file or directory", "/a/b"))[0] == EXIT_USAGE
    assert classify(PermissionError(13, "Permission denied", "/a"))[1].startswith("/a: permission denied")
    assert classify(OSError(28, "No space left on device", "/d"))[0] == EXIT_RUNTIME
    assert classify(NothingProcessedError("nothing", "dir", "fix"))[0] == EXIT_RUNTIME
    assert classify(sqlite3.OperationalError("database is locked"))[0] == EXIT_USAGE
    assert classify(MemoryError())[0] == EXIT_RUNTIME
    code, msg = classify(TypeError("oops"))
    assert code == EXIT_RUNTIME and "internal error" in msg and "--debug" in msg
    assert classify(KeyboardInterrupt())[0] == 130


def test_a_scenario_error_is_one_line_and_survives_pickling():
    """Several problems give one line (the first, then the others); a worker process can send it back whole."""
    import pickle

    from pavedem.errors import EXIT_USAGE, classify
    from pavedem.scenarios import ScenarioError

    err = ScenarioError(["s.toml: name: missing", "s.toml: stages: missing"])
    assert str(err) == "s.toml: name: missing (and 1 more: s.toml: stages: missing)"
    assert classify(err) == (EXIT_USAGE, str(err)) and isinstance(err, ValueError)
    again = pickle.loads(pickle.dumps(err))
    assert again.problems == err.problems and str(again) == str(err)
    assert ScenarioError("s.toml: one problem").problems == ["s.toml: one problem"]


def test_debug_shows_the_traceback(tmp_path):
    from pavedem.cli import app
    from typer.testing import CliRunner

    r = CliRunner().invoke(app, ["--debug", "db", "check", str(tmp_path / "none.sqlite")])
    assert r.exit_code != 0 and r.exception is not None and not isinstance(r.exception, SystemExit)
    r = CliRunner().invoke(app, ["db", "check", str(tmp_path / "none.sqlite")])
    assert r.exit_code == 2 and isinstance(r.exception, SystemExit)
