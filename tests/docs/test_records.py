"""Benchmark records (bench/_record.py) and the generic --record of bench/scenarios.py."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO / "bench"


@pytest.fixture
def record():
    sys.path.insert(0, str(BENCH))
    try:
        import _record

        yield _record
    finally:
        sys.path.remove(str(BENCH))


def test_a_record_round_trips_with_its_context(record, tmp_path):
    figures = {"rate": 1.5, "missing": math.nan, "big": math.inf, "rows": [{"n": 3}]}
    path = record.write_record("demo", figures, tmp_path, notes="idle")
    again = record.write_record("demo", {"rate": 2.0}, tmp_path)
    assert path != again and path.name.startswith("demo-") and not list(tmp_path.glob("*.tmp"))
    recs = record.load_records(tmp_path, "demo")
    assert [r["figures"].get("rate") for r in recs] == [1.5, 2.0]
    first = recs[0]
    assert first["figures"] == {"rate": 1.5, "missing": None, "big": "inf", "rows": [{"n": 3}]}
    assert first["notes"] == "idle" and first["command"].startswith("python ")
    assert {"cpu_model", "cores", "usable_cores", "load_average_1min"} <= set(first["machine"])
    assert first["date"].endswith("Z") and len(first["git_revision"] or "x" * 40) == 40
    assert record.load_records(tmp_path, "other") == []


def test_a_file_that_is_not_a_record_is_refused_by_name(record, tmp_path):
    (tmp_path / "notes.json").write_text(json.dumps({"benchmark": "x"}))
    with pytest.raises(ValueError, match=r"notes\.json: record without date, figures"):
        record.load_records(tmp_path)


def test_every_committed_record_loads(record):
    recs = record.load_records()
    assert recs and all(r["path"].startswith("bench/records/") for r in recs)


FAKE_CASE = """
import sys
sys.path.insert(0, {bench!r})
import scenarios

@scenarios.case("fake", "prints two result lines", lambda p: p.add_argument("--fail", action="store_true"))
def fake(args):
    print(scenarios.load_line(), flush=True)
    print(scenarios.format_line({{"case": "fake", "n": 3, "wall_s": 1.234, "ok": True, "kind": "discs"}}))
    print("x=1 y=2.5e-3")
    return 3 if args.fail else 0

sys.exit(scenarios.main(sys.argv[1:]))
"""


def test_scenarios_record_turns_each_printed_line_into_a_row(tmp_path):
    script = tmp_path / "fake.py"
    script.write_text(FAKE_CASE.format(bench=str(BENCH)))
    run = [sys.executable, str(script), "--case", "fake", "--record-dir", str(tmp_path / "rec")]
    plain = subprocess.run(run, capture_output=True, text=True)
    assert plain.returncode == 0 and "case=fake n=3" in plain.stdout and not (tmp_path / "rec").exists()
    out = subprocess.run([*run, "--record"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "case=fake n=3 wall_s=1.23 ok=True kind=discs" in out.stdout  # still printed
    (path,) = (tmp_path / "rec").glob("scenarios-fake-*.json")
    rec = json.loads(path.read_text())
    assert rec["benchmark"] == "scenarios-fake"
    assert rec["figures"]["rows"] == [{"case": "fake", "n": 3, "wall_s": 1.23, "ok": True, "kind": "discs"},
                                      {"x": 1, "y": 0.0025}]  # fmt: skip
    assert rec["figures"]["comments"][0].startswith("# load average")
    failed = subprocess.run([*run, "--record", "--fail"], capture_output=True, text=True)
    assert failed.returncode == 3 and "no record written for case 'fake' (exit code 3)" in failed.stderr
    assert len(list((tmp_path / "rec").glob("*.json"))) == 1
