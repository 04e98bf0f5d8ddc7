"""The record-backed tables of ``docs/performance.md`` and ``docs/validation.md``, rendered from ``bench/records/``.

A generated table sits in its page between two marker lines::

    <!-- table:NAME -->
    ... written by this script; do not edit by hand ...
    <!-- /table -->

Each table is a function of the records (:data:`TABLES`): the newest record of its benchmark (or, for a table
with one row per case, the newest record holding each case), rendered as a Markdown table followed by the
record's file, command, machine, load average, date and git revision. Text outside the markers is hand-written.

    python bench/tables.py --check    # exit 1 and name the table and the cell where a page and its records differ
    python bench/tables.py --write    # rewrite every table between its markers from the records
    python bench/tables.py --list     # the tables, their pages and what they show

``--docs DIR`` and ``--records DIR`` point at other folders (default ``docs/`` and ``bench/records/``).
The check runs in the default test suite (``tests/docs/test_tables.py``).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _record import RECORDS, REPO, load_records  # noqa: E402

DOCS = REPO / "docs"
MARKER = re.compile(r"^<!-- (/?)table(?::([A-Za-z0-9_.-]+))? -->\s*$")


class MissingRecord(LookupError):
    """No record in the records folder matches what a table needs."""


class Records:
    """The records of a folder, oldest first (:func:`_record.load_records`)."""

    def __init__(self, directory: Path = RECORDS):
        self.directory = Path(directory)
        self.all = load_records(self.directory)

    def newest(self, benchmark: str, where: Callable[[dict], bool] | None = None, what: str = "") -> dict:
        """The newest record of ``benchmark`` for which ``where(record)`` holds; :class:`MissingRecord` if none."""
        for rec in reversed(self.all):
            if rec["benchmark"] == benchmark and (where is None or where(rec)):
                return rec
        script = benchmark.split("-", 1)[0]
        raise MissingRecord(
            f"no record of benchmark {benchmark!r}{' ' + what if what else ''} in {self.directory}: "
            f"run `python bench/{script}.py ... --record` and commit the record"
        )


# ------------------------------------------------------------------------------------------------ formatting
def num(x, digits: int = 3) -> str:
    """``x`` with ``digits`` significant digits, exponents written ``2.37e6``; ``—`` for a missing value."""
    if x is None:
        return "—"
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return str(x)
    if isinstance(x, int) and abs(x) < 10**digits:
        return str(x)
    if x != 0 and not 1e-3 <= abs(x) < 1e4:
        mant, exp = f"{x:.{digits - 1}e}".split("e")
        return f"{mant}e{int(exp)}"
    return f"{x:.{digits}g}"


def fixed(x, decimals: int) -> str:
    """``x`` with ``decimals`` decimals; ``—`` for a missing value."""
    return "—" if x is None else f"{x:.{decimals}f}"


def pct(new: float | None, ref: float | None) -> str:
    """Relative difference of ``new`` against ``ref`` in per cent, signed, two decimals."""
    if new is None or ref is None or ref == 0:
        return "—"
    return f"{(new / ref - 1) * 100:+.2f} %"


def table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def source(rec: dict) -> str:
    """One line naming a record and the conditions of its run."""
    m = rec.get("machine") or {}
    cores = f"{m.get('cores')} cores" if m.get("cores") else "cores unknown"
    if m.get("usable_cores") and m.get("usable_cores") != m.get("cores"):
        cores += f" ({m['usable_cores']} usable)"
    load = m.get("load_average_1min")
    machine = ", ".join(
        [
            m.get("cpu_model") or "CPU unknown",
            cores,
            f"load average {load}" if load is not None else "load not recorded",
        ]
    )
    rev = (rec.get("git_revision") or "unknown")[:10]
    dirty = " with uncommitted changes" if rec.get("git_dirty") else ""
    notes = f"; {rec['notes']}" if rec.get("notes") else ""
    return (
        f"Record `{rec['path']}`: `{rec.get('command', '?')}`; {machine}{notes}; {rec['date']}; revision {rev}{dirty}."
    )


def sources(recs: list[dict]) -> str:
    """The :func:`source` lines of distinct records, one paragraph each."""
    seen, out = set(), []
    for rec in recs:
        if rec["path"] not in seen:
            seen.add(rec["path"])
            out.append(source(rec))
    return "\n\n".join(out)


# ------------------------------------------------------------------------------------------------ the tables
@dataclass(frozen=True)
class Table:
    name: str
    page: str
    help: str
    render: Callable[[Records], str]


TABLES: dict[str, Table] = {}


def registered(name: str, page: str, help: str):
    """Register ``render(records) -> Markdown`` as the table ``name`` of ``docs/<page>``."""

    def deco(fn: Callable[[Records], str]):
        TABLES[name] = Table(name, page, help, fn)
        return fn

    return deco


SCENARIO_ORDER = {"settle": 0, "dense": 1}


@registered("lammps-throughput", "performance.md", "LAMMPS and pavedem particle-steps/s, newest compare_lammps record")
def lammps_throughput(records: Records) -> str:
    rec = records.newest("compare_lammps", lambda r: bool(r["figures"].get("cases")))
    rows = [
        [c["scenario"], c["N"], c["threads"], num(c["lammps_particle_steps_per_s"]),
         num(c["pavedem_particle_steps_per_s"]), fixed(c["ratio_vs_lammps"], 2),
         num(c.get("lammps_particle_steps_per_cpu_s")), num(c.get("pavedem_particle_steps_per_cpu_s")),
         fixed(c.get("cpu_ratio_vs_lammps"), 2)]
        for c in rec["figures"]["cases"]
    ]  # fmt: skip
    head = ["scenario", "N", "pavedem threads", "LAMMPS particle-steps/s", "pavedem particle-steps/s", "ratio",
            "LAMMPS per CPU-s", "pavedem per CPU-s", "CPU ratio"]  # fmt: skip
    return table(head, rows) + "\n\n" + source(rec)


@registered("settle-throughput", "performance.md", "pavedem alone on the peer scenarios, newest settle record")
def settle_throughput(records: Records) -> str:
    rec = records.newest("settle", lambda r: bool(r["figures"].get("cases")))
    rows = [
        [c["scenario"], c.get("bed", "—"), c["N"], c["threads"], c["steps"], num(c["particle_steps_per_s"]),
         num(c.get("particle_steps_per_cpu_s")), fixed(c["loop_s"], 2), fixed(c["peak_rss_mb"], 0)]
        for c in rec["figures"]["cases"]
    ]  # fmt: skip
    head = ["scenario", "bed", "N", "threads", "steps", "particle-steps/s", "per CPU-s", "loop s", "peak RSS MB"]
    return table(head, rows) + "\n\n" + source(rec)


@registered("imaging-throughput", "performance.md", "imaging chain, particles per second, newest imaging record")
def imaging_throughput(records: Records) -> str:
    rec = records.newest("imaging")
    rows = [
        [d["dataset"], d["particles"], fixed(d["seconds"], 2), fixed(d.get("particles_per_s"), 1),
         fixed(d.get("particles_per_cpu_s"), 1), d.get("median_feret_px", "—")]
        for d in rec["figures"]["datasets"]
    ]  # fmt: skip
    head = ["dataset", "particles", "seconds", "particles/s", "particles per CPU-s", "median max Feret, px"]
    return table(head, rows) + "\n\n" + source(rec)


@registered("clump-throughput", "performance.md", "clump templates per second and the import, newest clump record")
def clump_throughput(records: Records) -> str:
    rec = records.newest("clump")
    f = rec["figures"]
    rows = [[f["particles"], fixed(f["templates_per_s"], 1), fixed(f["import_660_s"], 2), f["imported"],
             f["templates"], fixed(f["sample_set_setup_s"], 1)]]  # fmt: skip
    head = ["contours", "templates/s", "import s", "imported", "templates", "sample set made in s"]
    return table(head, rows) + "\n\n" + source(rec)


@registered("lammps-trajectory", "validation.md", "positions after K steps against LAMMPS, newest compare_lammps check")
def lammps_trajectory(records: Records) -> str:
    rec = records.newest("compare_lammps", lambda r: bool(r["figures"].get("check")), "with a trajectory check")
    c = rec["figures"]["check"]
    rows = [[c["scenario"], c["N"], c["steps"], num(c["max_position_diff_m"], 4), num(c["median_position_diff_m"], 4),
             "1e-8", "yes" if c["pass"] else "**no**"]]  # fmt: skip
    head = ["scenario", "N", "steps", "largest position difference, m", "median, m", "required, m", "pass"]
    return table(head, rows) + "\n\n" + source(rec)


@registered("lammps-end-states", "validation.md", "Z and bed height of LAMMPS and pavedem, newest record per case")
def lammps_end_states(records: Records) -> str:
    newest: dict[tuple[str, int], tuple[dict, dict]] = {}
    for rec in records.all:  # oldest first: later records replace earlier ones
        if rec["benchmark"] != "compare_lammps":
            continue
        seen = set()
        for c in rec["figures"].get("cases") or []:
            key = (c["scenario"], c["N"])
            if key not in seen:  # the end state does not depend on the thread count: one row per case
                seen.add(key)
                newest[key] = (rec, c)
    if not newest:
        raise MissingRecord(f"no record of benchmark 'compare_lammps' in {records.directory}")
    rows, used = [], []
    for key in sorted(newest, key=lambda k: (SCENARIO_ORDER.get(k[0], 9), k[0], k[1])):
        rec, c = newest[key]
        used.append(rec)
        z = f"{c['lammps_Z']:.3f} / {c['pavedem_Z']:.3f} ({pct(c['pavedem_Z'], c['lammps_Z'])})"
        lb, pb = c.get("lammps_bed_height_m"), c.get("pavedem_bed_height_m")
        bed = f"{lb * 1e3:.2f} / {pb * 1e3:.2f} mm ({pct(pb, lb)})" if lb is not None and pb is not None else "—"
        rows.append([c["scenario"], c["N"], c["steps"], z, bed, f"`{Path(rec['path']).name}`"])
    head = ["scenario", "N", "steps", "Z LAMMPS / pavedem", "settled bed height LAMMPS / pavedem", "record"]
    return table(head, rows) + "\n\n" + sources(sorted(used, key=lambda r: r["path"]))


@registered("clump-fidelity", "validation.md", "coverage and area outside of the 660 templates, newest clump record")
def clump_fidelity(records: Records) -> str:
    rec = records.newest("clump")
    f = rec["figures"]
    rows = [[f["particles"], num(f["pebbles_median"]), fixed(f["coverage_min"], 4), fixed(f["coverage_median"], 4),
             num(f["outside_fraction_max"])]]  # fmt: skip
    head = ["templates", "pebbles, median", "coverage, minimum", "coverage, median", "area outside, maximum"]
    return table(head, rows) + "\n\n" + source(rec)


@registered(
    "imaging-references", "validation.md", "segmentation against true outlines and masks, newest imaging record"
)
def imaging_references(records: Records) -> str:
    rec = records.newest(
        "imaging", lambda r: "mask_agreement" in r["figures"], "with the mask agreement (bench/imaging.py)"
    )
    f = rec["figures"]
    data = {d["dataset"]: d for d in f["datasets"]}
    gen, tex, masks = data["generated"], data["real-texture"], data["real-masks"]
    rows = [
        [f"generated set (seed {f['seed']}), default segmentation, against its true outlines", gen["particles"],
         f"median IoU {fixed(gen['median_iou'], 4)}, minimum {fixed(gen['min_iou'], 4)}"],
        ["ImageGrains photographs, instance masks", masks["particles"], f"{masks['particles']} whole grains"],
    ]  # fmt: skip
    for a in f["mask_agreement"]:
        case = f"ImageGrains photographs, `{a['method']}` (smallest particle {a['min_area_px']} px), mask grains found"
        found = f"{a['found']} of {a['grains']} at IoU >= 0.5, median IoU {fixed(a['median_iou'], 4)}"
        rows.append([case, a["grains"], f"{found} ({a['segmented']} segmented)"])
    rows.append(
        ["ImageGrains photographs, `texture`, particles whose reference IoU (`true_outline_iou`) is >= 0.5",
         tex["particles"], f"{tex['iou_ge_half']} of {tex['particles']}"]
    )  # fmt: skip
    return table(["case", "particles", "measured"], rows) + "\n\n" + source(rec)


# ------------------------------------------------------------------------------------------------ pages
@dataclass
class Block:
    name: str
    start: int  # index of the line after the opening marker
    end: int  # index of the closing marker line


def blocks(lines: list[str], page: str) -> tuple[list[Block], list[str]]:
    """The marked blocks of a page and the problems of its markers (unclosed, nested, unnamed, repeated)."""
    found, problems, open_ = [], [], None
    for i, line in enumerate(lines):
        m = MARKER.match(line)
        if not m:
            continue
        closing, name = m.group(1) == "/", m.group(2)
        if not closing:
            if name is None:
                problems.append(f"{page}:{i + 1}: table marker without a name: write <!-- table:NAME -->")
            elif open_ is not None:
                problems.append(f"{page}:{i + 1}: table {name!r} opens inside table {open_[0]!r}: close it first")
            else:
                open_ = (name, i + 1)
        elif open_ is None:
            problems.append(f"{page}:{i + 1}: <!-- /table --> without an opening <!-- table:NAME -->")
        else:
            found.append(Block(open_[0], open_[1], i))
            open_ = None
    if open_ is not None:
        problems.append(f"{page}:{open_[1]}: table {open_[0]!r} is not closed: add <!-- /table -->")
    names = [b.name for b in found]
    problems += [
        f"{page}: table {n!r} appears {names.count(n)} times" for n in sorted(set(names)) if names.count(n) > 1
    ]
    return found, problems


def body(markdown: str) -> list[str]:
    """The lines between the markers for rendered ``markdown`` (a blank line on either side)."""
    return ["", *markdown.split("\n"), ""]


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def difference(name: str, page: str, have: list[str], want: list[str]) -> str:
    """The first place where a page's table (``have``) differs from its records (``want``), as one line."""
    where = f"{page}: table {name!r}"
    for i in range(max(len(have), len(want))):
        a = have[i] if i < len(have) else None
        b = want[i] if i < len(want) else None
        if a == b:
            continue
        if a is None:
            return f"{where}: the records give a further line {b!r}"
        if b is None:
            return f"{where}: the page has a line the records do not give: {a!r}"
        if a.startswith("|") and b.startswith("|"):
            head = next((want[j] for j in range(i, -1, -1) if want[j].startswith("|") and
                         (j == 0 or not want[j - 1].startswith("|"))), b)  # fmt: skip
            columns, ca, cb = _cells(head), _cells(a), _cells(b)
            for k in range(max(len(ca), len(cb))):
                va = ca[k] if k < len(ca) else "(missing)"
                vb = cb[k] if k < len(cb) else "(missing)"
                if va != vb:
                    column = columns[k] if k < len(columns) else f"#{k + 1}"
                    row = cb[0] if cb else "?"
                    return f"{where}, row {row!r}, column {column!r}: the page has {va!r}, the records give {vb!r}"
        return f"{where}, line {i + 1} of the table: the page has {a!r}, the records give {b!r}"
    return f"{where}: differs"  # pragma: no cover - equal lists never reach here


def _pages(docs: Path) -> dict[str, list[str]]:
    return {page: (docs / page).read_text().split("\n") for page in sorted({t.page for t in TABLES.values()})}


def check(docs: Path = DOCS, records_dir: Path = RECORDS) -> list[str]:
    """Every disagreement between the pages' tables and the records, one line each (empty when all agree)."""
    problems, _ = _render_pages(Path(docs), Records(records_dir))
    return problems


def write(docs: Path = DOCS, records_dir: Path = RECORDS) -> tuple[list[str], list[str]]:
    """Rewrite every table from the records; ``(tables rewritten, problems)`` (a page with a problem is not written)."""
    problems, updated = _render_pages(Path(docs), Records(records_dir), write=True)
    return updated, problems


def _render_pages(docs: Path, records: Records, write: bool = False) -> tuple[list[str], list[str]]:
    problems: list[str] = []
    changed: list[str] = []
    for page, lines in _pages(docs).items():
        found, marker_problems = blocks(lines, page)
        problems += marker_problems
        placed = {b.name for b in found}
        for t in TABLES.values():
            if t.page == page and t.name not in placed:
                problems.append(f"{page}: table {t.name!r} has no <!-- table:{t.name} --> ... <!-- /table --> block")
        out, pos, page_ok, page_changed = [], 0, not marker_problems, []
        for b in found:
            if b.name not in TABLES or TABLES[b.name].page != page:
                problems.append(f"{page}: unknown table {b.name!r} (bench/tables.py --list names the tables)")
                page_ok = False
                continue
            try:
                want = body(TABLES[b.name].render(records))
            except (MissingRecord, KeyError, TypeError, ValueError) as exc:
                problems.append(f"{page}: table {b.name!r} cannot be rendered: {exc}")
                page_ok = False
                continue
            have = lines[b.start : b.end]
            out += lines[pos : b.start] + want
            pos = b.end
            if have != want:
                page_changed.append(b.name)
                if not write:
                    problems.append(difference(b.name, page, have, want))
        out += lines[pos:]
        if write and page_ok and page_changed:
            path = docs / page
            tmp = path.with_suffix(path.suffix + ".tmp")
            tmp.write_text("\n".join(out))
            os.replace(tmp, path)
            changed += page_changed
        elif write and page_changed:
            problems.append(f"{page}: not written (fix the problems above first)")
    return problems, changed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="exit 1 when a table differs from its records")
    mode.add_argument("--write", action="store_true", help="rewrite the tables from the records")
    mode.add_argument("--list", action="store_true", help="the tables and their pages")
    ap.add_argument("--docs", type=Path, default=DOCS, help="folder of the pages (default docs/)")
    ap.add_argument("--records", type=Path, default=RECORDS, help="folder of the records (default bench/records/)")
    args = ap.parse_args(argv)
    if args.list:
        for t in TABLES.values():
            print(f"{t.name:20s} {t.page:16s} {t.help}")
        return 0
    for folder, what in ((args.docs, "--docs"), (args.records, "--records")):
        if not folder.is_dir():
            print(f"bench/tables.py: {what} {folder}: no such folder", file=sys.stderr)
            return 2
    try:
        if args.write:
            changed, problems = write(args.docs, args.records)
            for name in changed:
                print(f"updated table {name!r}")
        else:
            problems = check(args.docs, args.records)
    except ValueError as exc:  # an unreadable record
        print(f"bench/tables.py: {exc}", file=sys.stderr)
        return 1
    for p in problems:
        print(p, file=sys.stderr)
    if problems and args.check:
        print("bench/tables.py: the tables differ from their records; run `python bench/tables.py --write`",
              file=sys.stderr)  # fmt: skip
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
