"""The record-backed tables of docs/performance.md and docs/validation.md agree with bench/records/."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "bench" / "tables.py"


def _load():
    spec = importlib.util.spec_from_file_location("pavedem_bench_tables", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


tables = _load()


@pytest.fixture
def docs(tmp_path):
    """A copy of the pages that hold generated tables."""
    out = tmp_path / "docs"
    out.mkdir()
    for page in {t.page for t in tables.TABLES.values()}:
        shutil.copy(REPO / "docs" / page, out / page)
    return out


def test_every_generated_table_agrees_with_its_records():
    problems = tables.check()
    assert not problems, "\n".join(problems) + "\nrun: python bench/tables.py --write"


def test_every_table_is_placed_and_shows_its_record():
    for t in tables.TABLES.values():
        text = (REPO / "docs" / t.page).read_text()
        start = text.index(f"<!-- table:{t.name} -->")
        block = text[start : text.index("<!-- /table -->", start)]
        assert "| --- |" not in block and "|---|" in block, t.name  # a Markdown table
        assert "Record `bench/records/" in block, t.name


def test_a_changed_cell_is_reported_with_its_table_row_and_column(docs):
    page = docs / "validation.md"
    text = page.read_text()
    rec = tables.Records().newest("clump")
    measured = f"{rec['figures']['coverage_min']:.4f}"
    start = text.index("<!-- table:clump-fidelity -->")
    end = text.index("<!-- /table -->", start)
    block = text[start:end]
    assert f"| {measured} |" in block
    page.write_text(text[:start] + block.replace(f"| {measured} |", "| 0.9999 |", 1) + text[end:])
    problems = tables.check(docs)
    assert len(problems) == 1
    assert "table 'clump-fidelity'" in problems[0] and "column 'coverage, minimum'" in problems[0]
    assert "'0.9999'" in problems[0] and f"'{measured}'" in problems[0]
    # --write puts the record's value back and nothing else changes
    updated, problems = tables.write(docs)
    assert updated == ["clump-fidelity"] and not problems
    assert page.read_text() == text and not tables.check(docs)


def test_a_newer_record_changes_the_table(docs, tmp_path):
    records = tmp_path / "records"
    shutil.copytree(REPO / "bench" / "records", records)
    rec = json.loads(Path(REPO / tables.Records().newest("clump")["path"]).read_text())
    rec["date"] = "2999-01-01T00:00:00Z"
    rec["figures"]["coverage_min"] = 0.5
    (records / "clump-29990101T000000Z.json").write_text(json.dumps(rec))
    problems = tables.check(docs, records)
    assert any("table 'clump-fidelity'" in p and "'0.5000'" in p for p in problems), problems
    assert any("table 'clump-throughput'" in p for p in problems), problems


def test_marker_problems_and_missing_records_are_named(docs, tmp_path):
    page = docs / "performance.md"
    page.write_text(page.read_text() + "\n<!-- table:no-such-table -->\n\n<!-- /table -->\n<!-- table:open -->\n")
    problems = tables.check(docs)
    assert any("unknown table 'no-such-table'" in p for p in problems), problems
    assert any("table 'open' is not closed" in p for p in problems), problems
    empty = tmp_path / "empty"
    empty.mkdir()
    problems = tables.check(REPO / "docs", empty)
    assert any("table 'clump-fidelity' cannot be rendered: no record of benchmark 'clump'" in p for p in problems)


def test_command_line_exit_codes(docs, tmp_path):
    run = [sys.executable, str(SCRIPT)]
    ok = subprocess.run([*run, "--check"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    page = docs / "performance.md"
    page.write_text(page.read_text().replace("\n<!-- /table -->\n", "\n", 1))  # the first closing marker line
    bad = subprocess.run([*run, "--check", "--docs", str(docs)], capture_output=True, text=True)
    assert (
        bad.returncode == 1 and "opens inside table 'lammps-throughput'" in bad.stderr and "Traceback" not in bad.stderr
    )
    missing = subprocess.run([*run, "--check", "--docs", str(tmp_path / "nope")], capture_output=True, text=True)
    assert missing.returncode == 2 and "no such folder" in missing.stderr
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "x.json").write_text("{")
    broken = subprocess.run([*run, "--check", "--records", str(tmp_path / "broken")], capture_output=True, text=True)
    assert broken.returncode == 1 and "x.json: not a readable JSON record" in broken.stderr
