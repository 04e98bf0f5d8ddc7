"""``pavedem db``: the aggregate database from the command line. Every command takes the FILE first.

Errors (a missing, foreign, corrupt or newer database, bad input) print one clear line and exit with
status 2 (:mod:`pavedem.errors`); ``check`` exits with status 1 when it finds problems, as does a database
held by another writer.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, cast

import typer

from pavedem.errors import policy_typer

db_app = policy_typer(
    name="db",
    help="The DEM aggregate database (SQLite): init | import | list | show | query | stats | export | check.",
    no_args_is_help=True,
    add_completion=False,
)

FILE = typer.Argument(..., help="The database file (e.g. aggregates.sqlite).", dir_okay=False)


def _run(fn: Callable[[], Any]) -> Any:
    """Run a command body; an SQLite failure becomes a :class:`DatabaseError` (every other expected failure
    is already one, or a ``ValueError`` / ``OSError``, which :mod:`pavedem.errors` reports as one line)."""
    import sqlite3

    from pavedem.database.schema import DatabaseError

    try:
        return fn()
    except sqlite3.DatabaseError as exc:
        raise DatabaseError(f"the database is damaged or unreadable ({exc}); run `pavedem db check FILE`") from None


def _parse_where(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--where takes LABEL=VALUE (e.g. mineral=basalt); got {item!r}")
        values: list[str | int | None] = [None if v in ("", "none", "None") else v for v in value.split(",")]
        if key in ("model_id", "import_id"):
            values = [None if v is None else int(v) for v in values]
        out.setdefault(key, []).extend(values)
    return out


def _parse_ranges(items: list[str]) -> dict[str, tuple[float | None, float | None]]:
    out = {}
    for item in items:
        key, sep, rest = item.partition("=")
        lo, colon, hi = rest.partition(":")
        if not sep or not colon or not key:
            raise ValueError(f"--range takes INDEX=LOW:HIGH, either side may be empty (e.g. ga=2000:); got {item!r}")
        out[key] = (float(lo) if lo else None, float(hi) if hi else None)
    return out


def _table(rows: list[dict[str, Any]], columns: list[str]) -> str:
    def fmt(v: Any) -> str:
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    cells = [[fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(lines)


@db_app.command("init")
def init_cmd(file: Path = FILE) -> None:
    """Create a database FILE (or migrate an older one to the current schema)."""
    from pavedem.database.schema import init_db

    version = _run(lambda: init_db(file))
    typer.echo(f"{file}: pavedem aggregate database, schema version {version}")


@db_app.command("import")
def import_cmd(
    file: Path = FILE,
    source: Path = typer.Argument(..., help="An `pavedem images analyze` output folder, or a JSON export."),
    source_override: str | None = typer.Option(
        None, "--source", help="Override every row's source: real | generated | gan."
    ),
    model_id: int | None = typer.Option(
        None, help="Generating model id (see register_model); required for source gan."
    ),
    on_duplicate: str = typer.Option("skip", help="An image already in the database: skip | refuse."),
    on_invalid: str = typer.Option("refuse", help="A row with a bad label or outline: refuse | skip."),
    method: list[str] = typer.Option(["bubblepack"], help="Template method(s): bubblepack | edt (repeatable)."),
    ratio: float | None = typer.Option(None, help="Bubble pack: smallest pebble radius / largest (default 0.2)."),
    distance: float | None = typer.Option(None, help="Bubble pack: overlap angle limit, degrees (default 150)."),
    radfactor: float | None = typer.Option(None, help="Bubble pack: protrusion factor > 1 (default 1.05)."),
    div: int | None = typer.Option(None, help="EDT: pixels along the shorter side (default 60)."),
    overlap: float | None = typer.Option(None, help="EDT: pebble overlap fraction in [0, 1) (default 0.5)."),
    max_pebbles: int | None = typer.Option(None, help="Pebble budget per template (EDT default 40)."),
    target_coverage: float | None = typer.Option(None, help="Stop a template at this covered area share (0-1]."),
    no_templates: bool = typer.Option(False, help="Store the particles without building templates."),
    progress: bool = typer.Option(True, help="Show a progress bar."),
) -> None:
    """Import SOURCE into FILE: particles, indices and clump templates, in one transaction."""
    if source.is_file() and source.suffix.lower() == ".json":
        from pavedem.database.exchange import import_json

        counts = _run(lambda: import_json(file, source))
        typer.echo(
            f"{file}: restored {counts.get('particles', 0)} particles and {counts.get('templates', 0)} templates "
            f"from {source}"
        )
        return
    from pavedem.database.store import import_analysis

    common = {"max_pebbles": max_pebbles, "target_coverage": target_coverage}
    own = {
        "bubblepack": {"ratio": ratio, "distance": distance, "radfactor": radfactor},
        "edt": {"div": div, "overlap": overlap},
    }
    specs = []
    for m in method:
        params = {k: v for k, v in {**common, **own.get(m, {})}.items() if v is not None}
        specs.append((m, params))
    report = _run(
        lambda: import_analysis(
            file,
            source,
            source_override=source_override,
            model_id=model_id,
            # typer has no Literal options: import_analysis refuses any other value with a one-line error
            on_duplicate=cast(Literal["skip", "refuse"], on_duplicate),
            templates=None if no_templates else specs,
            on_invalid=cast(Literal["refuse", "skip"], on_invalid),
            progress=progress,
            command="pavedem db import",
        )
    )
    if report.n_imported == 0 and not report.skipped_images:  # nothing new and nothing already there
        from pavedem.errors import NothingProcessedError

        why = (
            f"all {len(report.invalid_rows)} row(s) are invalid, e.g. {report.invalid_rows[0]}"
            if report.invalid_rows
            else "the particles table is empty"
        )
        raise NothingProcessedError(
            f"nothing was imported: {why}", source, "check the analysis folder (or re-run `pavedem images analyze`)"
        )
    typer.echo(
        f"{file}: imported {report.n_imported} particles, {report.n_templates} templates in {report.seconds:.1f} s"
    )
    if report.skipped_images:
        typer.echo(
            f"skipped {report.n_skipped_duplicates} particles of {len(report.skipped_images)} image(s) "
            "already in the database"
        )
    if report.invalid_rows:
        typer.echo(f"skipped {len(report.invalid_rows)} invalid row(s):\n  " + "\n  ".join(report.invalid_rows[:10]))
    if report.fidelity:
        f = report.fidelity
        typer.echo(
            f"templates: median {f['pebbles_median']:.0f} pebbles, coverage min {f['coverage_min']:.3f} / median "
            f"{f['coverage_median']:.3f}, pebble area outside max {f['outside_fraction_max']:.4f}"
        )


_LIST_COLUMNS = ["uuid", "source", "mineral", "size_class", "abrasion", "sieve_mm", "image"]


def _print_particles(rows: list[dict[str, Any]], fmt: str, index_names: list[str] | None = None) -> None:
    names = index_names if index_names is not None else sorted({k for r in rows for k in r["indices"]})
    flat = [{**{k: v for k, v in r.items() if k not in ("indices", "extra", "contour")}, **r["indices"]} for r in rows]
    if fmt == "json":
        typer.echo(json.dumps(rows, indent=1, default=str))
    elif fmt == "csv":
        import csv
        import sys

        cols = [c for c in flat[0].keys() if c not in names] + names if flat else []
        w = csv.DictWriter(sys.stdout, fieldnames=cols, lineterminator="\n", extrasaction="ignore")
        w.writeheader()
        w.writerows(flat)
    elif fmt == "table":
        for r in flat:
            r["uuid"] = r["uuid"][:8]
        typer.echo(_table(flat, _LIST_COLUMNS + names) if flat else "(no particles)")
    else:
        raise ValueError(f"--format must be table, csv or json; got {fmt!r}")


@db_app.command("list")
def list_cmd(
    file: Path = FILE,
    limit: int = typer.Option(20, help="Rows to show (0 for all)."),
    where: list[str] = typer.Option([], help="LABEL=VALUE[,VALUE] filter (repeatable)."),
    index: list[str] = typer.Option(["ga", "form2d"], help="Index columns to show (repeatable)."),
) -> None:
    """List particles (first LIMIT rows)."""
    from pavedem.database.read import query

    rows = _run(lambda: query(file, where=_parse_where(where), limit=limit or None))
    _print_particles(rows, "table", list(index))


@db_app.command("show")
def show_cmd(
    file: Path = FILE,
    uuid: str = typer.Argument(..., help="Particle UUID (or a unique prefix of 6+ characters)."),
    plot: Path | None = typer.Option(None, help="Also draw the outline and its pebbles to this PNG."),
) -> None:
    """Show one particle: labels, indices and templates (pebbles in mm, template frame)."""
    from pavedem.database.read import get_particle

    rec = _run(lambda: get_particle(file, uuid))
    contour = rec.pop("contour")
    templates = rec.pop("templates")
    typer.echo(json.dumps(rec, indent=1, default=str))
    typer.echo(f"contour: {len(contour)} points (mm)")
    for t in templates:
        peb = t["pebbles"]
        typer.echo(
            f"template {t['id']} ({t['method']}): {len(peb)} pebbles, coverage {t['coverage']:.4f}, "
            f"outside {t['outside_fraction']:.4f}, Hausdorff {t['hausdorff_mm']:.4g} mm, "
            f"area {t['area_mm2']:.6g} mm2, polar inertia {t['polar_inertia_mm4']:.6g} mm4"
        )
        typer.echo(_table([{"x_mm": p[0], "y_mm": p[1], "r_mm": p[2]} for p in peb], ["x_mm", "y_mm", "r_mm"]))
    if plot is not None:
        from pavedem.shape.clump_plot import plot_templates
        from pavedem.shape.geometry import principal_frame

        local, _ = principal_frame(contour)
        items = [(local, t["pebbles"], f"{rec['uuid'][:8]} {t['method']}") for t in templates]
        _run(lambda: plot_templates(items, plot))
        typer.echo(f"wrote {plot}")


@db_app.command("query")
def query_cmd(
    file: Path = FILE,
    where: list[str] = typer.Option(
        [],
        help="LABEL=VALUE[,VALUE] (repeatable); labels: source, mineral, size_class, abrasion, model_id, import_id, "
        "image.",
    ),
    range_: list[str] = typer.Option([], "--range", help="INDEX=LOW:HIGH inclusive, a side may be empty (repeatable)."),
    limit: int = typer.Option(0, help="At most this many rows (0: all)."),
    fmt: str = typer.Option("table", "--format", help="table | csv | json."),
) -> None:
    """Particles matching labels and index ranges."""
    from pavedem.database.read import query

    rows = _run(lambda: query(file, where=_parse_where(where), ranges=_parse_ranges(range_), limit=limit or None))
    _run(lambda: _print_particles(rows, fmt, None if fmt != "table" else sorted(_parse_ranges(range_))))
    if fmt == "table":
        typer.echo(f"{len(rows)} particle(s)")


@db_app.command("stats")
def stats_cmd(file: Path = FILE, as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Counts by label, index summaries and template fidelity."""
    from pavedem.database.read import stats

    s = _run(lambda: stats(file))
    if as_json:
        typer.echo(json.dumps(s, indent=1))
        return
    typer.echo(", ".join(f"{k[2:]}: {v}" for k, v in s.items() if k.startswith("n_")))
    for label, counts in s["by_label"].items():
        typer.echo(f"{label}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    if s["indices"]:
        typer.echo(
            _table(
                [{"index": k, **v} for k, v in s["indices"].items()],
                ["index", "n", "mean", "std", "min", "median", "max"],
            )
        )
    if s["templates"]:
        typer.echo(
            _table(
                [{"method": k, **v} for k, v in s["templates"].items()],
                [
                    "method",
                    "n",
                    "pebbles_mean",
                    "pebbles_max",
                    "coverage_min",
                    "coverage_median",
                    "outside_fraction_max",
                    "hausdorff_rel_median",
                ],
            )
        )


@db_app.command("export")
def export_cmd(
    file: Path = FILE,
    out: Path = typer.Argument(..., help="Output file."),
    fmt: str = typer.Option("json", "--format", help="json (complete) | csv | pfc2d | yade | gallery (PNG)."),
    method: str = typer.Option("bubblepack", help="Template method for csv / pfc2d / yade."),
) -> None:
    """Export FILE as JSON, CSV, PFC2D clump templates, a Yade clump list or a template gallery PNG."""
    from pavedem.database.exchange import export

    path = _run(lambda: export(file, out, fmt, method))
    typer.echo(f"wrote {path}")


@db_app.command("check")
def check_cmd(file: Path = FILE) -> None:
    """Verify integrity and schema version; exit 1 if problems are found."""
    from pavedem.database.read import check_db

    report = _run(lambda: check_db(file))
    typer.echo(
        f"{file}: schema version {report.schema_version}; " + ", ".join(f"{k} {v}" for k, v in report.counts.items())
    )
    if report.ok:
        typer.echo("ok")
        return
    from pavedem.errors import RuntimeFailure

    for p in report.problems:
        typer.echo(f"problem: {p}", err=True)
    raise RuntimeFailure(
        f"{len(report.problems)} problem(s) found, the first: {report.problems[0]}",
        file,
        "restore the file from a copy or a JSON export (`pavedem db import NEWFILE export.json`)",
    )
