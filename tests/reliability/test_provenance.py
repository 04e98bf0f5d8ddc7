"""Provenance comes from what was actually read: the labels.csv an analysis applied, the table and contours an
import parsed (their SHA-256), and an edited particles.csv is never passed over for the parquet table beside it."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
import sqlite3
from collections import Counter
from pathlib import Path

import pytest


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _imports(db: Path) -> list[dict]:
    con = sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True)
    con.row_factory = sqlite3.Row
    try:
        return [dict(r) for r in con.execute("SELECT * FROM imports ORDER BY id")]
    finally:
        con.close()


def _rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _write(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


@pytest.fixture(scope="module")
def analysed(inputs, tmp_path_factory):
    """The shared sample images (copied) and their analysis."""
    from pavedem.imaging import run_analysis

    root = tmp_path_factory.mktemp("provenance")
    images = root / "images"
    shutil.copytree(inputs.images, images)
    result, _ = run_analysis(images, root / "analysis", progress=False)
    return images, root / "analysis", result


def test_the_analysis_records_the_labels_file_it_read(analysed):
    images, analysis, result = analysed
    manifest = json.loads((analysis / "manifest.json").read_text())
    labels = manifest["labels"]
    assert labels["file"] == str(images / "labels.csv") and labels["sha256"] == _sha(images / "labels.csv")
    assert labels["rows"] == len(_rows(images / "labels.csv")) == 32
    assert labels["particles_labelled"] == len(result.rows) == 32 and labels["rows_for_other_images"] == 0
    for name in ("particles.csv", "particles.parquet", "contours.npz"):
        assert manifest["checksums"][name] == _sha(analysis / name), name
    # the rows carry the labels of that file: the same (image, mineral, size class, abrasion) counts
    key = ("image", "mineral", "size_class", "abrasion")
    assert Counter(tuple(r[k] for k in key) for r in result.rows) == Counter(
        tuple(r[k] for k in key) for r in _rows(images / "labels.csv")
    )


def test_labels_come_from_the_file_read_at_that_run(analysed, tmp_path):
    from pavedem.imaging import run_analysis

    images, analysis, first = analysed
    again = tmp_path / "images"
    shutil.copytree(images, again)
    rows = _rows(again / "labels.csv")
    changed = {r["image"] for r in rows[:8]}
    for r in rows[:8]:
        r["mineral"] = "granite"
    _write(again / "labels.csv", rows)
    result, _ = run_analysis(again, tmp_path / "analysis", progress=False)
    manifest = json.loads((tmp_path / "analysis" / "manifest.json").read_text())
    assert manifest["labels"]["sha256"] == _sha(again / "labels.csv") != _sha(images / "labels.csv")
    assert sum(r["mineral"] == "granite" for r in result.rows) == 8
    assert all(r["mineral"] != "granite" for r in first.rows)
    assert {r["image"] for r in result.rows if r["mineral"] == "granite"} == changed


def test_an_import_records_the_files_it_parsed(analysed, tmp_path):
    from pavedem.database import import_analysis, query

    _, analysis, _ = analysed
    db = tmp_path / "a.sqlite"
    import_analysis(db, analysis, templates=None, progress=False)
    (imp,) = _imports(db)
    read = json.loads(imp["config"])["read"]
    assert read["table"] == "particles.parquet"
    assert read["sha256"] == {n: _sha(analysis / n) for n in ("particles.parquet", "contours.npz", "manifest.json")}
    assert read["manifest_matches"] is True
    stored = json.loads(imp["source_manifest"])
    assert stored == json.loads((analysis / "manifest.json").read_text())  # the manifest as read, labels and all
    key = ("image", "mineral", "size_class", "abrasion")
    assert Counter(tuple(p[k] for k in key) for p in query(db)) == Counter(
        tuple(r[k] for k in key) for r in _rows(analysis / "particles.csv")
    )


def test_an_edited_csv_is_never_passed_over_for_the_parquet_table(analysed, tmp_path):
    from pavedem.database import DatabaseError, import_analysis, query

    _, analysis, _ = analysed
    d = tmp_path / "analysis"
    shutil.copytree(analysis, d)
    rows = _rows(d / "particles.csv")
    was = rows[4]["mineral"]
    rows[4]["mineral"] = "granite"
    _write(d / "particles.csv", rows)
    db = tmp_path / "a.sqlite"
    with pytest.raises(DatabaseError, match=rf"row 5 \(line 6\), column 'mineral': 'granite' here but '{was}' in "
                       r"particles.parquet, the table read.*delete the out-of-date one"):  # fmt: skip
        import_analysis(db, d, templates=None, progress=False)
    assert not db.exists()
    _write(d / "particles.csv", rows[:-1])
    with pytest.raises(DatabaseError, match="has 31 rows and particles.parquet beside it, the table read, 32"):
        import_analysis(db, d, templates=None, progress=False)
    # without the parquet table the edited CSV is what is read: its labels are stored, and the provenance says
    # that the folder's manifest does not describe it
    _write(d / "particles.csv", rows)
    (d / "particles.parquet").unlink()
    import_analysis(db, d, templates=None, progress=False)
    assert sorted(p["mineral"] for p in query(db)).count("granite") == 1
    read = json.loads(_imports(db)[0]["config"])["read"]
    assert read["table"] == "particles.csv" and read["sha256"]["particles.csv"] == _sha(d / "particles.csv")
    assert read["manifest_matches"] is False


def test_the_cli_refuses_disagreeing_tables_in_one_line(analysed, tmp_path):
    from pavedem.cli import app
    from typer.testing import CliRunner

    _, analysis, _ = analysed
    d = tmp_path / "analysis"
    shutil.copytree(analysis, d)
    rows = _rows(d / "particles.csv")
    rows[0]["abrasion"] = "before" if rows[0]["abrasion"] == "after" else "after"
    _write(d / "particles.csv", rows)
    r = CliRunner().invoke(app, ["db", "import", str(tmp_path / "a.sqlite"), str(d)])
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("pavedem: error:")]
    assert r.exit_code == 2 and len(lines) == 1 and "column 'abrasion'" in lines[0], r.output
    assert not (tmp_path / "a.sqlite").exists()
