"""Benchmark records: one JSON file per run under ``bench/records/`` (``--record`` of every ``bench/*.py``).

A record holds what is needed to judge and reproduce a figure: the command, the git revision (and whether the
working tree had uncommitted changes to tracked files), the machine (CPU model, logical cores, cores this process
may use, load average, platform), the UTC date and the figures the benchmark printed.

    {"benchmark": "clump", "command": "python bench/clump.py --record", "git_revision": "...",
     "git_dirty": false, "machine": {...}, "date": "2026-12-16T19:02:11Z", "figures": {...}}

:func:`load_records` reads them back; ``bench/tables.py`` renders the tables of ``docs/performance.md`` and
``docs/validation.md`` from the newest matching records and checks that the docs agree with them.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RECORDS = REPO / "bench" / "records"


def add_record_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--record`` (write a record) and ``--record-dir DIR`` (default ``bench/records``) to ``parser``."""
    parser.add_argument("--record", action="store_true", help="write a JSON record of this run under --record-dir")
    parser.add_argument(
        "--record-dir", type=Path, default=RECORDS, help="folder of the records (default bench/records)"
    )


def git_revision() -> tuple[str | None, bool | None]:
    """The checked-out commit and whether tracked files differ from it (``None`` outside a git checkout)."""
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                               capture_output=True, text=True, check=True)  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None, None
    return rev.stdout.strip(), bool(dirty.stdout.strip())


def machine() -> dict:
    """CPU model, logical cores, the cores this process may run on, the 1-minute load average when the record is
    written (other jobs on the machine), platform and Python version."""
    model = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count()
    try:
        load = round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        load = None
    return {
        "cpu_model": model or platform.processor() or None,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "load_average_1min": load,
        "platform": platform.platform(),
        "python": platform.python_version(),
    }


def command(argv: list[str] | None = None) -> str:
    """The command line of this run, with the script path relative to the repository when it lies inside it."""
    argv = list(sys.argv if argv is None else argv)
    script = Path(argv[0]).resolve()
    if script.is_relative_to(REPO):
        argv[0] = str(script.relative_to(REPO))
    return "python " + shlex.join(argv)


def _clean(value):
    """JSON-safe copy: NaN becomes ``None`` and an infinite float the string ``"inf"`` / ``"-inf"``."""
    if isinstance(value, float) and value != value:
        return None
    if isinstance(value, float) and value in (float("inf"), float("-inf")):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):  # numpy scalars
        return _clean(value.item())
    return value


def write_record(benchmark: str, figures: dict, directory: Path = RECORDS, notes: str | None = None) -> Path:
    """Write ``<directory>/<benchmark>-<UTC date>.json`` with the run's context and ``figures``; return its path.

    Parameters
    ----------
    benchmark : str
        Short name of the benchmark (``"clump"``, ``"imaging"``, ``"settle"``, ``"compare_lammps"``, ``"gan"``).
    figures : dict
        The measured figures: floats, ints, strings, lists and dicts of them (NaN is written as ``null``, an
        infinite float as ``"inf"``).
    directory : Path
        Folder of the records, created if missing.
    notes : str, optional
        Conditions a reader needs (other jobs running, pinned cores, ...).
    """
    now = _dt.datetime.now(_dt.UTC).replace(microsecond=0)
    rev, dirty = git_revision()
    rec = {
        "benchmark": benchmark,
        "command": command(),
        "git_revision": rev,
        "git_dirty": dirty,
        "machine": machine(),
        "date": now.isoformat().replace("+00:00", "Z"),
        "figures": _clean(figures),
    }
    if notes:
        rec["notes"] = notes
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{benchmark}-{now.strftime('%Y%m%dT%H%M%SZ')}.json"
    k = 1
    while path.exists():
        k += 1
        path = directory / f"{benchmark}-{now.strftime('%Y%m%dT%H%M%SZ')}-{k}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(rec, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)
    print(f"# record {path.relative_to(REPO) if path.is_relative_to(REPO) else path}", flush=True)
    return path


def load_records(directory: Path = RECORDS, benchmark: str | None = None) -> list[dict]:
    """Every record in ``directory`` (of ``benchmark`` only, if given), oldest first by date then file name.

    Each record gets ``"path"``: its file, relative to the repository when it lies inside it. A file that is
    not a JSON record (no ``benchmark``, ``date`` or ``figures``) raises ``ValueError`` naming the file.
    """
    out = []
    for path in sorted(Path(directory).glob("*.json")):
        try:
            rec = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a readable JSON record ({exc}); fix or remove the file") from exc
        missing = [k for k in ("benchmark", "date", "figures") if not isinstance(rec, dict) or k not in rec]
        if missing:
            raise ValueError(f"{path}: record without {', '.join(missing)}; write records with bench/_record.py")
        if benchmark is not None and rec["benchmark"] != benchmark:
            continue
        full = path.resolve()
        rec["path"] = str(full.relative_to(REPO)) if full.is_relative_to(REPO) else str(path)
        out.append(rec)
    out.sort(key=lambda r: (r["date"], len(r["path"]), r["path"]))  # "x-DATE-2.json" after "x-DATE.json"
    return out
