"""Exports of the aggregate database: JSON (complete, exact round trip), CSV, PFC2D and Yade templates.

* JSON holds every row of every table (contours and pebbles as lists of floats, written with Python's
  shortest round-trip float repr), so ``export_json -> import_json -> export_json`` is byte-identical.
* CSV: one row per particle, labels, every index as a column and a summary of its template.
* PFC2D: a data file of ``clump template create`` commands, one per template, pebbles ``r x y``, with the
  polygon mass properties given as ``volume`` (area per unit thickness) and ``inertia`` (polar, unit
  density), in metres, as PFC templates are unit density (Itasca PFC manual, "Clumps" and ``clump template create``).
* gallery: a PNG of the first templates, each outline with its pebbles.
* Yade: the ``#format x_y_z_r_clumpId`` text read by ``yade.ymport.textClumps`` (z = 0), in metres,
  templates laid side by side along x so that they do not overlap.
"""

from __future__ import annotations

import csv
import io
import json
import sqlite3
from pathlib import Path
from typing import Any

from pavedem.atomic import atomic_write_text
from pavedem.database.checksum import fill_checksums
from pavedem.database.schema import SCHEMA_VERSION, DatabaseError, connect, removed_if_failed, transaction
from pavedem.database.store import blob, unblob

__all__ = [
    "EXPORT_FORMATS",
    "export",
    "export_csv",
    "export_gallery",
    "export_json",
    "export_pfc2d",
    "export_yade",
    "import_json",
]

JSON_FORMAT = "pavedem-aggregate-database"
EXPORT_FORMATS = ("json", "csv", "pfc2d", "yade", "gallery")
_TABLES = ("imports", "models", "images", "particles", "indices", "templates")
_BLOBS = {("particles", "contour"): 2, ("templates", "pebbles"): 3}


def _dump(con) -> dict[str, Any]:
    doc: dict[str, Any] = {"format": JSON_FORMAT, "schema_version": SCHEMA_VERSION}
    for table in _TABLES:
        order = "particle, name" if table == "indices" else "id"
        rows = []
        for r in con.execute(f"SELECT * FROM {table} ORDER BY {order}"):
            d = dict(zip(r.keys(), tuple(r), strict=True))
            for (tab, col), ncol in _BLOBS.items():
                if tab == table:
                    d[col] = unblob(d[col], ncol).ravel().tolist()
            rows.append(d)
        doc[table] = rows
    return doc


def export_json(db_path: str | Path, out: str | Path) -> Path:
    """Write the whole database as JSON (see the module notes); returns the file."""
    con = connect(db_path, readonly=True)
    try:
        doc = _dump(con)
    finally:
        con.close()
    atomic_write_text(Path(out), json.dumps(doc, sort_keys=True, separators=(",", ":")) + "\n")
    return Path(out)


def import_json(db_path: str | Path, json_path: str | Path) -> dict[str, int]:
    """Restore a JSON export into an empty database (created if missing), in one transaction.

    Every id and value is kept, so exporting the result gives the same JSON. Returns row counts.
    """
    try:
        doc = json.loads(Path(json_path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DatabaseError(f"{json_path} cannot be read as JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != JSON_FORMAT:
        raise DatabaseError(f"{json_path} is not a pavedem database export (format {JSON_FORMAT!r})")
    try:
        version = int(doc.get("schema_version", -1))
    except (TypeError, ValueError):
        raise DatabaseError(
            f"{json_path}: schema_version must be a whole number; got {doc.get('schema_version')!r}"
        ) from None
    if version > SCHEMA_VERSION:
        raise DatabaseError(
            f"{json_path} is from schema version {doc['schema_version']}, newer than this pavedem's "
            f"{SCHEMA_VERSION}; upgrade pavedem"
        )
    for table in _TABLES:
        rows = doc.get(table, [])
        if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
            raise DatabaseError(
                f"{json_path} is not a well-formed pavedem database export ({table!r} must be a list of rows)"
            )
    counts = {}
    try:
        with removed_if_failed(db_path), transaction(db_path) as con:
            if (
                con.execute("SELECT count(*) FROM particles").fetchone()[0]
                or con.execute("SELECT count(*) FROM imports").fetchone()[0]
            ):
                raise DatabaseError(f"{db_path} is not empty; restore a JSON export into a new database file")
            for table in _TABLES:
                rows = doc.get(table, [])
                counts[table] = len(rows)
                if not rows:
                    continue
                cols = list(rows[0].keys())
                values = []
                for d in rows:
                    if list(d.keys()) != cols:
                        raise DatabaseError(f"{json_path}: rows of {table!r} do not all have the same fields")
                    vals = [d[c] for c in cols]
                    for (tab, col), _ in _BLOBS.items():
                        if tab == table:
                            vals[cols.index(col)] = blob(d[col])
                    values.append(vals)
                con.executemany(
                    f"INSERT INTO {table} ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})", values
                )
            fill_checksums(con)  # rows of an export from schema version 1 have none
    except sqlite3.Error as exc:
        raise DatabaseError(f"{json_path} does not fit the database schema ({exc}); nothing was imported") from None
    except (TypeError, KeyError, AttributeError, ValueError, OverflowError) as exc:
        if isinstance(exc, DatabaseError):
            raise
        raise DatabaseError(
            f"{json_path} is not a well-formed pavedem database export ({type(exc).__name__}: {exc}); "
            "nothing was imported"
        ) from None
    return counts


def _templates(con, method: str):
    return con.execute(
        "SELECT p.uuid, t.* FROM templates t JOIN particles p ON p.id = t.particle WHERE t.method = ? ORDER BY t.id",
        (method,),
    ).fetchall()


def export_csv(db_path: str | Path, out: str | Path, method: str = "bubblepack") -> Path:
    """One CSV row per particle: labels, sieve size, every index (a column each), template summary."""
    con = connect(db_path, readonly=True)
    try:
        names = [r[0] for r in con.execute("SELECT DISTINCT name FROM indices ORDER BY name")]
        tcols = [
            "n_pebbles",
            "coverage",
            "outside_fraction",
            "hausdorff_rel",
            "d_circumscribed_mm",
            "area_mm2",
            "polar_inertia_mm4",
        ]
        head = [
            "uuid",
            "image",
            "image_sha256",
            "particle_id",
            "source",
            "model_id",
            "mineral",
            "size_class",
            "abrasion",
            "sieve_mm",
            "mm_per_px",
        ]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(head + names + [f"template_{c}" for c in tcols])
        index_rows: dict[int, dict[str, Any]] = {}
        for pid, name, value in con.execute("SELECT particle, name, value FROM indices"):
            index_rows.setdefault(pid, {})[name] = value
        sql = (
            f"SELECT p.id, p.uuid, i.name AS image, i.sha256 AS image_sha256, p.particle_id, p.source, p.model_id, "
            f"p.mineral, p.size_class, p.abrasion, p.sieve_mm, p.mm_per_px, {', '.join('t.' + c for c in tcols)} "
            "FROM particles p JOIN images i ON i.id = p.image_id "
            "LEFT JOIN templates t ON t.id = (SELECT max(id) FROM templates WHERE particle = p.id AND method = ?) "
            "ORDER BY p.id"
        )
        for r in con.execute(sql, (method,)):
            idx = index_rows.get(r["id"], {})
            w.writerow([_cell(r[c]) for c in head] + [_cell(idx.get(n)) for n in names] + [_cell(r[c]) for c in tcols])
    finally:
        con.close()
    atomic_write_text(Path(out), buf.getvalue())
    return Path(out)


def _cell(v: Any) -> Any:
    return "" if v is None else repr(v) if isinstance(v, float) else v


def export_pfc2d(db_path: str | Path, out: str | Path, method: str = "bubblepack") -> Path:
    """PFC2D ``clump template create`` commands (metres, unit density, unit thickness), one per template.

    Template names are ``pd_`` + the first 12 hex digits of the particle UUID. Load the file in PFC2D
    with ``program call 'FILE'``; pebbles are ``r x y`` about the centroid, ``volume`` is the outline
    area per unit thickness and ``inertia`` its polar moment per unit density.
    """
    con = connect(db_path, readonly=True)
    try:
        lines = [
            "; pavedem clump templates for PFC2D (bubble pack / EDT of image outlines)",
            f"; method {method}; units: m; unit density and thickness; mass properties from the outline polygon",
        ]
        for r in _templates(con, method):
            peb = unblob(r["pebbles"], 3) * 1e-3
            name = "pd_" + r["uuid"].replace("-", "")[:12]
            lines.append(
                f"; particle {r['uuid']}  coverage {r['coverage']:.4f}  "
                f"circumscribed diameter {r['d_circumscribed_mm']:.6g} mm"
            )
            lines.append(f"clump template create name '{name}' ...")
            lines.append(f"    pebbles {len(peb)} ...")
            lines.extend(f"        {p[2]:.17g} {p[0]:.17g} {p[1]:.17g} ..." for p in peb)
            lines.append(f"    volume {r['area_mm2'] * 1e-6:.17g} ...")
            lines.append(f"    inertia {r['polar_inertia_mm4'] * 1e-12:.17g}")
    finally:
        con.close()
    atomic_write_text(Path(out), "\n".join(lines) + "\n")
    return Path(out)


def export_yade(db_path: str | Path, out: str | Path, method: str = "bubblepack") -> Path:
    """Yade ``textClumps`` file (``#format x_y_z_r_clumpId``, metres, z = 0), templates in a row along x."""
    con = connect(db_path, readonly=True)
    try:
        lines = [
            f"# pavedem clump templates ({method}), metres; load with yade.ymport.textClumps(FILE)",
            "#format x_y_z_r_clumpId",
        ]
        x0 = 0.0
        for k, r in enumerate(_templates(con, method)):
            peb = unblob(r["pebbles"], 3) * 1e-3
            half = float((abs(peb[:, 0]) + peb[:, 2]).max())
            x0 += half
            lines.extend(f"{p[0] + x0:.17g} {p[1]:.17g} 0 {p[2]:.17g} {k}" for p in peb)
            x0 += half * 1.1
    finally:
        con.close()
    atomic_write_text(Path(out), "\n".join(lines) + "\n")
    return Path(out)


def export_gallery(db_path: str | Path, out: str | Path, method: str = "bubblepack", limit: int = 24) -> Path:
    """PNG of the first ``limit`` templates of ``method``: outline (template frame) and pebbles, in mm."""
    from pavedem.shape.clump_plot import plot_templates
    from pavedem.shape.geometry import principal_frame

    con = connect(db_path, readonly=True)
    try:
        rows = con.execute(
            "SELECT p.uuid, p.contour, p.mineral, p.size_class, p.abrasion, t.pebbles, t.coverage FROM templates t "
            "JOIN particles p ON p.id = t.particle WHERE t.method = ? ORDER BY t.id LIMIT ?",
            (method, int(limit)),
        ).fetchall()
    finally:
        con.close()
    if not rows:
        raise DatabaseError(f"no {method} templates in {db_path} to draw")
    items = []
    for r in rows:
        peb = unblob(r["pebbles"], 3)
        labels = " ".join(str(r[k]) for k in ("mineral", "size_class", "abrasion") if r[k])
        title = f"{r['uuid'][:8]} {labels}\n{len(peb)} pebbles, coverage {r['coverage']:.3f}"
        items.append((principal_frame(unblob(r["contour"], 2))[0], peb, title))
    return plot_templates(items, Path(out))


def export(db_path: str | Path, out: str | Path, fmt: str, method: str = "bubblepack") -> Path:
    """Export in one of :data:`EXPORT_FORMATS` (``json`` ignores ``method``: it holds everything)."""
    if fmt not in EXPORT_FORMATS:
        raise DatabaseError(f"export format must be one of {EXPORT_FORMATS}; got {fmt!r}")
    if fmt == "json":
        return export_json(db_path, out)
    writers = {"csv": export_csv, "pfc2d": export_pfc2d, "yade": export_yade, "gallery": export_gallery}
    return writers[fmt](db_path, out, method)
