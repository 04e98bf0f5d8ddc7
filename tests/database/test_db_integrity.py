"""Integrity: exact JSON round trip, exports, schema version, corrupt files, a real SIGKILL mid-import."""

from __future__ import annotations

import os
import re
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pavedem
import pavedem.database as db
import pytest
from synthetic_analysis import labelled_outlines as labelled
from synthetic_analysis import write_analysis_dir

PYTHONPATH = str(Path(pavedem.__file__).resolve().parents[1])


def test_json_round_trip_is_exact(built_db, tmp_path):
    first = db.export_json(built_db, tmp_path / "a.json")
    db.import_json(tmp_path / "restored.sqlite", first)
    second = db.export_json(tmp_path / "restored.sqlite", tmp_path / "b.json")
    assert first.read_bytes() == second.read_bytes()
    # and the restored database answers the same queries, contours and pebbles bit for bit
    a = db.query(built_db, contours=True)
    b = db.query(tmp_path / "restored.sqlite", contours=True)
    assert [r["uuid"] for r in a] == [r["uuid"] for r in b]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x["contour"], y["contour"])
        assert x["indices"] == y["indices"]
    assert db.check_db(tmp_path / "restored.sqlite").ok
    with pytest.raises(db.DatabaseError, match="not empty"):
        db.import_json(tmp_path / "restored.sqlite", first)
    (tmp_path / "other.json").write_text('{"format": "something else"}')
    with pytest.raises(db.DatabaseError, match="not a pavedem database export"):
        db.import_json(tmp_path / "new.sqlite", tmp_path / "other.json")


def test_dem_exports_carry_the_stored_pebbles_in_metres(built_db, tmp_path):
    stored, uuids = [], []
    for r in db.query(built_db):
        t = [t for t in db.get_particle(built_db, r["uuid"])["templates"] if t["method"] == "bubblepack"][0]
        stored.append(t)
        uuids.append(r["uuid"])
    # Yade textClumps: x y z r clumpId
    yade = db.export(built_db, tmp_path / "t.yade", "yade")
    lines = yade.read_text().splitlines()
    assert "#format x_y_z_r_clumpId" in lines
    data = np.array([list(map(float, ln.split())) for ln in lines if not ln.startswith("#")])
    assert len(np.unique(data[:, 4])) == len(stored)
    for k, t in enumerate(stored):
        mine = data[data[:, 4] == k]
        np.testing.assert_allclose(mine[:, 3], t["pebbles"][:, 2] * 1e-3, rtol=1e-8)
        np.testing.assert_allclose(mine[:, 1], t["pebbles"][:, 1] * 1e-3, rtol=1e-8, atol=1e-14)
        np.testing.assert_allclose(np.diff(mine[:, 0]), np.diff(t["pebbles"][:, 0]) * 1e-3, rtol=1e-6, atol=1e-12)
    # PFC2D: clump template create ... pebbles n (r x y)... volume A inertia J
    text = db.export(built_db, tmp_path / "t.p2dat", "pfc2d").read_text()
    blocks = re.findall(
        r"clump template create name '(pd_\w+)' \.\.\.\n\s+pebbles (\d+) \.\.\.\n"
        r"((?:\s+\S+ \S+ \S+ \.\.\.\n)+)\s+volume (\S+) \.\.\.\n\s+inertia (\S+)",
        text,
    )
    assert len(blocks) == len(stored)
    for (name, n, body, vol, inertia), t, uuid in zip(blocks, stored, uuids, strict=True):
        assert name == "pd_" + uuid.replace("-", "")[:12]
        peb = np.array([list(map(float, ln.split()[:3])) for ln in body.strip().splitlines()])
        assert int(n) == len(peb) == t["n_pebbles"]
        np.testing.assert_allclose(peb[:, [1, 2, 0]], t["pebbles"] * 1e-3, rtol=1e-8, atol=1e-14)
        assert float(vol) == pytest.approx(t["area_mm2"] * 1e-6, rel=1e-8)
        assert float(inertia) == pytest.approx(t["polar_inertia_mm4"] * 1e-12, rel=1e-8)
    # CSV: one row per particle, every index a column
    import csv

    rows = list(csv.DictReader(open(db.export(built_db, tmp_path / "t.csv", "csv"))))
    assert len(rows) == len(stored)
    assert {"uuid", "mineral", "circularity", "template_n_pebbles", "template_coverage"} <= set(rows[0])
    ref = {r["uuid"]: r for r in db.query(built_db)}
    for r in rows:
        assert float(r["circularity"]) == ref[r["uuid"]]["indices"]["circularity"]
    with pytest.raises(db.DatabaseError, match="export format"):
        db.export(built_db, tmp_path / "x", "stl")


def test_newer_schema_is_refused_and_left_untouched(db_copy):
    con = sqlite3.connect(db_copy)
    con.execute("PRAGMA user_version = 99")
    con.close()
    before = db_copy.read_bytes()
    for call in (lambda: db.query(db_copy), lambda: db.check_db(db_copy), lambda: db.init_db(db_copy)):
        with pytest.raises(db.DatabaseError, match=r"schema version 99, written by a newer pavedem.*up to 2"):
            call()
    assert db_copy.read_bytes() == before


def test_foreign_corrupt_and_missing_files_give_clear_errors(tmp_path, built_db):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(os.urandom(4096))
    with pytest.raises(db.DatabaseError, match="not an SQLite file"):
        db.check_db(junk)
    foreign = tmp_path / "foreign.sqlite"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    with pytest.raises(db.DatabaseError, match="not a pavedem database"):
        db.query(foreign)
    with pytest.raises(db.DatabaseError, match="does not exist.*pavedem db init"):
        db.query(tmp_path / "missing.sqlite")
    with pytest.raises(db.DatabaseError, match="is a folder"):
        db.query(tmp_path)
    # a database whose pages are damaged past the header
    damaged = tmp_path / "damaged.sqlite"
    data = bytearray(built_db.read_bytes())
    data[4096:] = os.urandom(len(data) - 4096)
    damaged.write_bytes(bytes(data))
    try:
        report = db.check_db(damaged)
    except db.DatabaseError as exc:
        assert "corrupt" in str(exc)
    else:
        assert not report.ok and report.problems


def _start_import(db_path: Path, folder: Path) -> tuple[subprocess.Popen, list[str]]:
    env = {**os.environ, "PYTHONPATH": PYTHONPATH}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from pavedem.database.cli import db_app; db_app()",
            "import",
            str(db_path),
            str(folder),
            "--method",
            "bubblepack",
            "--method",
            "edt",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    chunks: list[str] = []

    def pump() -> None:
        while True:
            b = proc.stderr.read1(256) if hasattr(proc.stderr, "read1") else proc.stderr.read(1)
            if not b:
                return
            chunks.append(b.decode(errors="replace"))

    threading.Thread(target=pump, daemon=True).start()
    return proc, chunks


def test_sigkill_mid_import_leaves_no_partial_rows_and_readers_keep_working(db_copy, tmp_path):
    outlines, labels = labelled(120, seed=4)
    folder = write_analysis_dir(tmp_path / "big", outlines, labels, per_image=10, tag="big")
    before = {t: n for t, n in db.check_db(db_copy).counts.items()}
    proc, chunks = _start_import(db_copy, folder)
    done, deadline = 0, time.time() + 120
    readings = []
    while time.time() < deadline and proc.poll() is None:
        readings.append(len(db.query(db_copy)))  # a reader, while the writer holds its transaction
        found = re.findall(r"(\d+)/120", "".join(chunks))
        done = int(found[-1]) if found else 0
        if done >= 30:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the import finished before it could be killed: " + "".join(chunks)[-500:]
    assert 30 <= done < 120
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert readings and set(readings) == {before["particles"]}  # readers saw the committed rows, never partial ones
    after = db.check_db(db_copy)
    assert after.ok, after.problems
    assert after.counts == before  # none of the killed import's rows
    # the lock is gone: the same import now runs to the end
    rep = db.import_analysis(db_copy, folder, progress=False)
    assert rep.n_imported == 120 and db.check_db(db_copy).counts["particles"] == before["particles"] + 120


def test_a_second_writer_gets_a_clear_message_while_one_holds_the_database(db_copy, monkeypatch, analysis_dir):
    import pavedem.database.schema as schema

    holder = sqlite3.connect(db_copy, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")  # another process importing
    real_connect = schema.connect

    def impatient(path, **kw):  # the default 30 s busy timeout, shortened for the test
        con = real_connect(path, **kw)
        con.execute("PRAGMA busy_timeout = 100")
        return con

    monkeypatch.setattr(schema, "connect", impatient)
    try:
        with pytest.raises(db.DatabaseError, match="being written by another process"):
            db.register_model(db_copy, "m", "d", {}, "0" * 64)
        assert len(db.query(db_copy)) == 32  # readers are not blocked
    finally:
        holder.execute("ROLLBACK")
        holder.close()


def test_migrations_run_in_order_on_open_and_readers_ask_for_them(db_copy, monkeypatch):
    import pavedem.database.schema as schema

    monkeypatch.setattr(schema, "SCHEMA_VERSION", 3)
    monkeypatch.setitem(schema.MIGRATIONS, 3, "ALTER TABLE particles ADD COLUMN colour TEXT")
    with pytest.raises(db.DatabaseError, match="older than 3; run `pavedem db init"):
        schema.connect(db_copy, migrate=False)
    assert schema.init_db(db_copy) == 3
    con = sqlite3.connect(db_copy)
    cols = [r[1] for r in con.execute("PRAGMA table_info(particles)")]
    n = con.execute("SELECT count(*) FROM particles").fetchone()[0]
    con.close()
    assert "colour" in cols and n == 32  # migrated, nothing lost
    monkeypatch.setitem(schema.MIGRATIONS, 4, "ALTER TABLE particles ADD COLUMN broken REFERENCES")
    monkeypatch.setattr(schema, "SCHEMA_VERSION", 4)
    with pytest.raises(db.DatabaseError, match="to schema version 4 failed.*left at version 3"):
        schema.init_db(db_copy)  # a failing migration is rolled back ...
    con = sqlite3.connect(db_copy)
    assert con.execute("PRAGMA user_version").fetchone()[0] == 3  # ... and the version stays
    con.close()
