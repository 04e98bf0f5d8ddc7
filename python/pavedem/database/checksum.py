"""Checksums of the stored content: one SHA-256 per particle and per template, written at import.

``pavedem db check`` recomputes them, so a value altered after import (an index, a label, a contour point,
a pebble, a fidelity figure) is reported, not only structural damage. The checksum of a particle covers
its labels, sizes, contour and every index value; that of a template every column (its particle's row id
included). Both are computed from the values as SQLite returns them, so writing and checking read the same
numbers; floats enter with Python's round-trip ``repr``, exactly.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from typing import Any

__all__ = ["PARTICLE_FIELDS", "particle_checksum", "template_checksum", "fill_checksums", "verify_checksums"]

#: Particle columns covered (besides the contour blob and the indices).
PARTICLE_FIELDS = (
    "uuid", "image_id", "import_id", "particle_id", "contour_key", "source", "model_id", "mineral", "size_class",
    "abrasion", "sieve_mm", "mm_per_px", "n_points", "extra",
)  # fmt: skip


def _digest(parts: Any) -> str:
    text = json.dumps(parts, separators=(",", ":"), allow_nan=True, default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _blob_hash(value: Any) -> str | None:
    return (
        hashlib.sha256(bytes(value)).hexdigest() if isinstance(value, (bytes, bytearray, memoryview)) else repr(value)
    )


def particle_checksum(con: sqlite3.Connection, particle_rowid: int) -> str | None:
    """Checksum of particle ``particle_rowid`` (the ``particles.id``) as stored; None if it does not exist."""
    row = con.execute(
        f"SELECT {', '.join(PARTICLE_FIELDS)}, contour FROM particles WHERE id = ?", (particle_rowid,)
    ).fetchone()
    if row is None:
        return None
    values = [row[i] for i in range(len(PARTICLE_FIELDS))]
    indices = con.execute(
        "SELECT name, value FROM indices WHERE particle = ? ORDER BY name", (particle_rowid,)
    ).fetchall()
    return _digest(["particle", values, _blob_hash(row[len(PARTICLE_FIELDS)]), [[n, v] for n, v in indices]])


def _template_columns(con: sqlite3.Connection) -> list[str]:
    return [r[1] for r in con.execute("PRAGMA table_info(templates)") if r[1] not in ("id", "checksum")]


def template_checksum(con: sqlite3.Connection, template_rowid: int, columns: list[str] | None = None) -> str | None:
    """Checksum of template ``template_rowid`` as stored (every column but ``id`` and ``checksum``)."""
    cols = columns or _template_columns(con)
    row = con.execute(f"SELECT {', '.join(cols)} FROM templates WHERE id = ?", (template_rowid,)).fetchone()
    if row is None:
        return None
    return _digest(["template", [[c, _blob_hash(row[i]) if c == "pebbles" else row[i]] for i, c in enumerate(cols)]])


def fill_checksums(con: sqlite3.Connection, only_missing: bool = True) -> int:
    """Write the checksum of every particle and template (only those without one by default); returns the
    number written. Call inside the write transaction that stored the rows."""
    cond = " WHERE checksum IS NULL" if only_missing else ""
    n = 0
    for (pid,) in con.execute(f"SELECT id FROM particles{cond}").fetchall():
        con.execute("UPDATE particles SET checksum = ? WHERE id = ?", (particle_checksum(con, pid), pid))
        n += 1
    cols = _template_columns(con)
    for (tid,) in con.execute(f"SELECT id FROM templates{cond}").fetchall():
        con.execute("UPDATE templates SET checksum = ? WHERE id = ?", (template_checksum(con, tid, cols), tid))
        n += 1
    return n


def verify_checksums(con: sqlite3.Connection, limit: int = 20) -> tuple[list[str], int]:
    """Recompute every checksum; returns (up to ``limit`` problem messages, number of rows that failed)."""
    problems: list[str] = []
    bad = 0
    for pid, uuid, stored in con.execute("SELECT id, uuid, checksum FROM particles ORDER BY id").fetchall():
        if stored is None or particle_checksum(con, pid) != stored:
            bad += 1
            if len(problems) < limit:
                what = "has no checksum" if stored is None else "does not match its checksum"
                problems.append(
                    f"particle {uuid}: stored content (labels, contour or indices) {what}; it was altered after import"
                )
    cols = _template_columns(con)
    for tid, stored in con.execute("SELECT id, checksum FROM templates ORDER BY id").fetchall():
        if stored is None or template_checksum(con, tid, cols) != stored:
            bad += 1
            if len(problems) < limit:
                what = "has no checksum" if stored is None else "does not match its checksum"
                problems.append(
                    f"template {tid}: stored content (pebbles or mass properties) {what}; it was altered after import"
                )
    return problems, bad
