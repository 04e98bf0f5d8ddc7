"""`pavedem db ...`: every command on a real database, and clear errors instead of tracebacks.

The commands are invoked on ``db_app`` itself (what ``pavedem db`` mounts), so these tests do not depend
on the other stages' command groups.
"""

from __future__ import annotations

import json
import os
import sqlite3

import pytest
from pavedem.database.cli import db_app
from typer.testing import CliRunner

runner = CliRunner()


def run(*args: str, code: int = 0):
    result = runner.invoke(db_app, list(map(str, args)))
    assert "Traceback" not in result.output
    assert result.exit_code == code, result.output
    return result.output


def test_cli_commands_end_to_end(tmp_path, analysis_dir, other_analysis_dir):
    path = tmp_path / "cli.sqlite"
    assert "schema version 2" in run("init", path)
    out = run("import", path, analysis_dir, "--no-progress", "--distance", "160")
    assert "imported 32 particles, 32 templates" in out and "coverage min" in out
    assert "skipped 32 particles of 4 image(s)" in run("import", path, analysis_dir, "--no-progress")
    assert "already in" in run("import", path, analysis_dir, "--on-duplicate", "refuse", "--no-progress", code=2)
    out = run(
        "import", path, other_analysis_dir, "--no-progress", "--method", "edt", "--max-pebbles", "12", "--div", "40"
    )
    assert "imported 16 particles, 16 templates" in out
    listing = run("list", path, "--limit", "5", "--index", "circularity")
    assert len(listing.strip().splitlines()) == 6 and "circularity" in listing
    rows = json.loads(
        run("query", path, "--where", "mineral=basalt", "--range", "circularity=0.7:", "--format", "json")
    )
    assert rows and all(r["mineral"] == "basalt" and r["indices"]["circularity"] >= 0.7 for r in rows)
    csv_out = run("query", path, "--where", "size_class=5.6-8,8-11.2", "--format", "csv")
    assert len(csv_out.strip().splitlines()) == 49
    assert "error: --range takes INDEX=LOW:HIGH" in run("query", path, "--range", "ga", code=2)
    assert "no index named 'ga'" in run("query", path, "--range", "ga=1:2", code=2)
    shown = run("show", path, rows[0]["uuid"][:10], "--plot", tmp_path / "one.png")
    assert "template" in shown and (tmp_path / "one.png").stat().st_size > 1000
    stats = json.loads(run("stats", path, "--json"))
    assert stats["n_particles"] == 48 and stats["templates"]["edt"]["pebbles_max"] <= 12
    con = sqlite3.connect(path)
    params = {r[0] for r in con.execute("SELECT params FROM templates WHERE method = 'bubblepack'")}
    con.close()
    assert all(json.loads(p)["distance"] == 160 for p in params)
    con = sqlite3.connect(path)
    edt = {r[0] for r in con.execute("SELECT params FROM templates WHERE method = 'edt'")}
    con.close()
    assert [json.loads(p)["div"] for p in edt] == [40]
    assert "bubblepack" in run("stats", path)
    for fmt, name in (
        ("json", "x.json"),
        ("csv", "x.csv"),
        ("pfc2d", "x.p2dat"),
        ("yade", "x.txt"),
        ("gallery", "x.png"),
    ):
        run("export", path, tmp_path / name, "--format", fmt)
        assert (tmp_path / name).stat().st_size > 100
    assert len((tmp_path / "x.csv").read_text().splitlines()) == 1 + 48  # a header, a row per particle
    # the DEM formats carry the bubble-pack templates: the 32 particles of the first import
    assert (tmp_path / "x.p2dat").read_text().count("clump template create") == 32
    yade = [ln.split() for ln in (tmp_path / "x.txt").read_text().splitlines() if not ln.startswith("#")]
    assert len({row[4] for row in yade}) == 32 and all(len(row) == 5 for row in yade)
    assert (tmp_path / "x.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert "restored 48 particles" in run("import", tmp_path / "restored.sqlite", tmp_path / "x.json")
    assert run("check", path).strip().endswith("ok")


def test_cli_bad_files_give_one_clear_line(tmp_path, built_db):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(os.urandom(2000))
    for cmd in ("check", "stats", "list"):
        assert "not a pavedem database (not an SQLite file)" in run(cmd, junk, code=2)
    assert "does not exist" in run("check", tmp_path / "none.sqlite", code=2)
    newer = tmp_path / "newer.sqlite"
    newer.write_bytes(built_db.read_bytes())
    con = sqlite3.connect(newer)
    con.execute("PRAGMA user_version = 7")
    con.close()
    assert "newer pavedem" in run("check", newer, code=2)
    assert "is not a folder" in run("import", built_db, tmp_path / "nothing", code=2)
    assert "must be 'skip' or 'refuse'" in run(
        "import", tmp_path / "y.sqlite", tmp_path, "--on-duplicate", "maybe", code=2
    )


@pytest.mark.parametrize(
    "bad, message",
    [
        (b"", "is an empty file, not yet a database; run `pavedem db init"),
        (b"SQLite format 3\x00" + b"\x00" * 84, "is corrupt or not a database"),
    ],
)
def test_cli_check_on_empty_or_truncated_sqlite_header(tmp_path, bad, message):
    path = tmp_path / "odd.sqlite"
    path.write_bytes(bad)
    out = run("check", path, code=2)
    assert out.startswith(f"pavedem: error: {path} {message}") and out.count("\n") == 1, out
    assert path.read_bytes() == bad and sorted(p.name for p in tmp_path.iterdir()) == ["odd.sqlite"]
