"""Reading the aggregate database: queries, particle records, statistics, integrity check, draws.

Queries filter by any label (``source``, ``mineral``, ``size_class``, ``abrasion``, ``model_id``,
``image``, ``import_id``) and by a range of any shape index (or ``sieve_mm``). :func:`draw_templates`
gives scenarios seeded random clumps scaled to a gradation, in SI units.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pavedem.database.checksum import verify_checksums
from pavedem.database.schema import SCHEMA_VERSION, DatabaseError, connect
from pavedem.database.store import unblob

__all__ = ["DrawnClump", "check_db", "draw_templates", "get_particle", "query", "stats"]

LABELS = ("source", "mineral", "size_class", "abrasion", "model_id", "import_id")
#: Size definitions for scaling (template column, or the particle's sieve size).
SIZE_COLUMNS = {
    "circumscribed": "t.d_circumscribed_mm",
    "equivalent": "t.d_equivalent_mm",
    "feret_min": "t.feret_min_mm",
    "feret_max": "t.feret_max_mm",
    "sieve": "p.sieve_mm",
}


def _filters(
    con: sqlite3.Connection, where: Mapping[str, Any] | None, ranges: Mapping[str, Any] | None
) -> tuple[str, list[Any]]:
    """SQL condition on ``particles p`` (joined to ``images i``) for label filters and index ranges."""
    clauses, args = ["1"], []
    for key, value in (where or {}).items():
        col = "i.name" if key == "image" else f"p.{key}" if key in LABELS else None
        if col is None:
            raise DatabaseError(f"cannot filter by {key!r}; labels are {LABELS + ('image',)}")
        values = list(value) if isinstance(value, (list, tuple, set)) else [value]
        if any(v is None for v in values):
            values = [v for v in values if v is not None]
            clauses.append(f"({col} IS NULL OR {col} IN ({','.join('?' * len(values)) or 'NULL'}))")
        else:
            clauses.append(f"{col} IN ({','.join('?' * len(values))})")
        args.extend(values)
    if ranges:
        known = {r[0] for r in con.execute("SELECT DISTINCT name FROM indices")}
    for name, bounds in (ranges or {}).items():
        try:
            lo, hi = bounds
        except (TypeError, ValueError):
            raise DatabaseError(f"range for {name!r} must be (low, high), either may be None; got {bounds!r}") from None
        if name == "sieve_mm":
            expr, sub = "p.sieve_mm", False
        elif name in known:
            expr, sub = "x.value", True
        else:
            raise DatabaseError(f"no index named {name!r} in the database; known: {sorted(known) + ['sieve_mm']}")
        cond, cargs = [], []
        if lo is not None:
            cond.append(f"{expr} >= ?")
            cargs.append(float(lo))
        if hi is not None:
            cond.append(f"{expr} <= ?")
            cargs.append(float(hi))
        if not cond:
            continue
        if sub:
            clauses.append(
                f"EXISTS (SELECT 1 FROM indices x WHERE x.particle = p.id AND x.name = ? AND {' AND '.join(cond)})"
            )
            args.append(name)
        else:
            clauses.append(" AND ".join(cond))
        args.extend(cargs)
    return " AND ".join(clauses), args


def _particle_dict(con: sqlite3.Connection, row: sqlite3.Row, contour: bool) -> dict[str, Any]:
    rec = {
        "uuid": row["uuid"],
        "image": row["image_name"],
        "image_sha256": row["image_sha256"],
        "particle_id": row["particle_id"],
        "contour_key": row["contour_key"],
        "source": row["source"],
        "model_id": row["model_id"],
        "mineral": row["mineral"],
        "size_class": row["size_class"],
        "abrasion": row["abrasion"],
        "sieve_mm": row["sieve_mm"],
        "mm_per_px": row["mm_per_px"],
        "import_id": row["import_id"],
        "extra": json.loads(row["extra"]),
        "indices": {
            r[0]: r[1]
            for r in con.execute("SELECT name, value FROM indices WHERE particle = ? ORDER BY name", (row["id"],))
        },
    }
    if contour:
        rec["contour"] = unblob(row["contour"], 2)
    return rec


_PARTICLE_SELECT = (
    "SELECT p.*, i.name AS image_name, i.sha256 AS image_sha256 FROM particles p JOIN images i ON i.id = p.image_id"
)


def query(
    db_path: str | Path,
    where: Mapping[str, Any] | None = None,
    ranges: Mapping[str, tuple[float | None, float | None]] | None = None,
    limit: int | None = None,
    contours: bool = False,
) -> list[dict[str, Any]]:
    """Particles matching label filters and index ranges, in import order.

    Parameters
    ----------
    db_path : str or Path
    where : mapping, optional
        Label -> value or list of values, e.g. ``{"mineral": "basalt", "size_class": ["8-11.2", "11.2-16"]}``;
        labels: ``source, mineral, size_class, abrasion, model_id, import_id, image``. ``None`` matches
        an empty label.
    ranges : mapping, optional
        Index name -> ``(low, high)`` inclusive, either None for open, e.g. ``{"ga": (2000, None)}``;
        any stored index or ``sieve_mm``.
    limit : int, optional
    contours : bool
        Include each outline (``contour``, (K, 2) mm).

    Returns
    -------
    list of dict
        ``uuid, image, image_sha256, particle_id, contour_key, source, model_id, mineral, size_class,
        abrasion, sieve_mm, mm_per_px, import_id, extra, indices`` (dict name -> value).
    """
    con = connect(db_path, readonly=True)
    try:
        cond, args = _filters(con, where, ranges)
        sql = f"{_PARTICLE_SELECT} WHERE {cond} ORDER BY p.id"
        if limit is not None:
            sql += f" LIMIT {int(limit)}"
        return [_particle_dict(con, r, contours) for r in con.execute(sql, args).fetchall()]
    finally:
        con.close()


def get_particle(db_path: str | Path, uuid: str) -> dict[str, Any]:
    """One particle by UUID (or a unique UUID prefix of at least 6 characters), with contour and templates.

    Returns
    -------
    dict
        As :func:`query` with ``contour`` and ``templates`` (list of dicts with ``pebbles`` (P, 3) mm
        and every stored template column).
    """
    if len(uuid) < 6 or any(ch not in "0123456789abcdef-" for ch in uuid.lower()):
        raise DatabaseError(f"give at least 6 characters of the particle UUID (hex digits and '-'); got {uuid!r}")
    con = connect(db_path, readonly=True)
    try:
        rows = con.execute(f"{_PARTICLE_SELECT} WHERE p.uuid LIKE ? LIMIT 2", (uuid.lower() + "%",)).fetchall()
        if not rows:
            raise DatabaseError(f"no particle with UUID {uuid!r} in {db_path}")
        if len(rows) > 1:
            raise DatabaseError(f"UUID prefix {uuid!r} is ambiguous; give more characters")
        rec = _particle_dict(con, rows[0], True)
        rec["templates"] = []
        for t in con.execute("SELECT * FROM templates WHERE particle = ? ORDER BY id", (rows[0]["id"],)):
            d = {k: t[k] for k in t.keys() if k not in ("particle", "pebbles")}
            d["params"] = json.loads(t["params"])
            d["pebbles"] = unblob(t["pebbles"], 3)
            rec["templates"].append(d)
        return rec
    finally:
        con.close()


def stats(db_path: str | Path) -> dict[str, Any]:
    """Counts by label, a summary of every index and of the templates' fidelity.

    Returns
    -------
    dict
        ``n_particles``, ``n_images``, ``n_models``, ``n_imports``; ``by_label`` (label -> value ->
        count); ``indices`` (name -> n, mean, std, min, median, max); ``templates`` (method -> n,
        pebbles_mean, pebbles_max, coverage_min, coverage_median, outside_fraction_max, hausdorff_rel_median).
    """
    con = connect(db_path, readonly=True)
    try:
        out: dict[str, Any] = {
            f"n_{t}": int(con.execute(f"SELECT count(*) FROM {t}").fetchone()[0])
            for t in ("particles", "images", "models", "imports", "templates")
        }
        out["by_label"] = {
            lab: {
                str(r[0]): int(r[1])
                for r in con.execute(f"SELECT {lab}, count(*) FROM particles GROUP BY {lab} ORDER BY {lab}")
            }
            for lab in ("source", "mineral", "size_class", "abrasion")
        }
        values: dict[str, list[float]] = {}
        for name, value in con.execute("SELECT name, value FROM indices WHERE value IS NOT NULL"):
            values.setdefault(name, []).append(value)
        out["indices"] = {
            name: {
                "n": len(v),
                "mean": float(np.mean(v)),
                "std": float(np.std(v)),
                "min": float(np.min(v)),
                "median": float(np.median(v)),
                "max": float(np.max(v)),
            }
            for name, v in sorted(values.items())
        }
        out["templates"] = {}
        for method in [r[0] for r in con.execute("SELECT DISTINCT method FROM templates ORDER BY method")]:
            t = np.array(
                con.execute(
                    "SELECT n_pebbles, coverage, outside_fraction, hausdorff_rel FROM templates WHERE method = ?",
                    (method,),
                ).fetchall(),
                dtype=float,
            )
            out["templates"][method] = {
                "n": len(t),
                "pebbles_mean": float(t[:, 0].mean()),
                "pebbles_max": int(t[:, 0].max()),
                "coverage_min": float(t[:, 1].min()),
                "coverage_median": float(np.median(t[:, 1])),
                "outside_fraction_max": float(t[:, 2].max()),
                "hausdorff_rel_median": float(np.median(t[:, 3])),
            }
        return out
    finally:
        con.close()


@dataclass
class CheckReport:
    """Result of :func:`check_db`: ``ok`` is True when ``problems`` is empty."""

    path: Path
    schema_version: int
    counts: dict[str, int]
    problems: list[str]

    @property
    def ok(self) -> bool:
        return not self.problems


def check_db(db_path: str | Path) -> CheckReport:
    """Verify a database: schema version, SQLite integrity, foreign keys, blob shapes, label rules, and the
    stored content against the checksums written at import (:mod:`pavedem.database.checksum`).

    Raises
    ------
    DatabaseError
        The file cannot be opened as a pavedem database at all (missing, foreign, corrupt header,
        newer schema); every finer problem is listed in the report instead.
    """
    con = connect(db_path, readonly=True)
    problems: list[str] = []
    counts: dict[str, int] = {}
    try:
        version = int(con.execute("PRAGMA user_version").fetchone()[0])
        try:
            res = [r[0] for r in con.execute("PRAGMA integrity_check").fetchall()]
            if res != ["ok"]:
                problems.extend(f"integrity: {r}" for r in res[:20])
            fk = con.execute("PRAGMA foreign_key_check").fetchall()
            problems.extend(f"foreign key: row {r[1]} of {r[0]} points to a missing {r[2]} row" for r in fk[:20])
            for table in ("particles", "templates", "images", "models", "imports", "indices"):
                counts[table] = int(con.execute(f"SELECT count(*) FROM {table}").fetchone()[0])
            for r in con.execute(
                "SELECT uuid, n_points, length(contour) AS n FROM particles "
                "WHERE length(contour) != n_points * 16 OR n_points < 3"
            ):
                problems.append(
                    f"particle {r['uuid']}: contour blob of {r['n']} bytes does not hold {r['n_points']} points"
                )
            for r in con.execute(
                "SELECT id, n_pebbles, length(pebbles) AS n FROM templates "
                "WHERE length(pebbles) != n_pebbles * 24 OR n_pebbles < 1"
            ):
                problems.append(
                    f"template {r['id']}: pebble blob of {r['n']} bytes does not hold {r['n_pebbles']} pebbles"
                )
            for r in con.execute("SELECT id, pebbles FROM templates WHERE length(pebbles) % 24 = 0"):
                peb = unblob(r["pebbles"], 3)
                if not (np.all(np.isfinite(peb)) and np.all(peb[:, 2] > 0)):
                    problems.append(f"template {r['id']}: non-finite pebbles or radius <= 0")
            if version >= 2:
                sums, n_bad = verify_checksums(con)
                problems.extend(sums)
                if n_bad > len(sums):
                    problems.append(f"... {n_bad - len(sums)} more rows do not match their checksums")
            bad = con.execute(
                "SELECT count(*) FROM particles p LEFT JOIN templates t ON t.particle = p.id WHERE t.id IS NULL"
            ).fetchone()[0]
            if bad:
                counts["particles_without_template"] = int(bad)
        except sqlite3.DatabaseError as exc:
            problems.append(f"the file is damaged: {exc}")
        if version != SCHEMA_VERSION:
            problems.append(f"schema version {version}, expected {SCHEMA_VERSION}")
        return CheckReport(Path(db_path), version, counts, problems)
    finally:
        con.close()


@dataclass
class DrawnClump:
    """A template drawn for a scenario, scaled to its drawn size, in SI units.

    Attributes
    ----------
    uuid : str
        The particle the template belongs to.
    size_m : float
        Drawn size (m), under ``size_definition``.
    scale : float
        Factor applied to the stored template (dimensionless).
    pebbles : ndarray, shape (P, 3)
        ``x, y, r`` (m) about the centroid, principal axes along x and y (rotate as you place it).
    area : float
        Outline area (m^2); mass = ``density * area * thickness``.
    polar_inertia : float
        Outline polar moment about the centroid per unit density and thickness (m^4); moment of
        inertia = ``density * thickness * polar_inertia``.
    labels : dict
        ``source, mineral, size_class, abrasion``.
    """

    uuid: str
    size_m: float
    scale: float
    pebbles: np.ndarray
    area: float
    polar_inertia: float
    labels: dict[str, Any]

    def mass(self, density: float, thickness: float = 1.0) -> float:
        """Mass (kg) for a density (kg/m^3) and an out-of-plane thickness (m, 1 as in PFC2D)."""
        return density * self.area * thickness

    def inertia(self, density: float, thickness: float = 1.0) -> float:
        """Polar moment of inertia about the centroid (kg m^2)."""
        return density * thickness * self.polar_inertia


def draw_templates(
    db_path: str | Path,
    sizes_mm: Sequence[float] | np.ndarray,
    seed: int,
    where: Mapping[str, Any] | None = None,
    ranges: Mapping[str, tuple[float | None, float | None]] | None = None,
    method: str = "bubblepack",
    size_definition: str = "circumscribed",
    random_rotation: bool = False,
) -> list[DrawnClump]:
    """Seeded random templates for a gradation: one per drawn size, scaled to it, in SI units.

    Each size gets a template chosen uniformly at random (with replacement) among the particles that
    match ``where`` / ``ranges`` (the paper's section 3.3: "chosen each time randomly from the
    database"), scaled by ``size / template size`` so that its size under ``size_definition`` equals
    the drawn size.

    Parameters
    ----------
    db_path : str or Path
    sizes_mm : array_like, shape (N,)
        Drawn particle sizes (mm), e.g. from a gradation curve; all > 0.
    seed : int
        Seed of :func:`numpy.random.default_rng`; same seed, same database -> same draws.
    where, ranges : mapping, optional
        Filters, as in :func:`query`.
    method : str
        Template method (``"bubblepack"`` or ``"edt"``); the most recent template of that method per
        particle is used.
    size_definition : {"circumscribed", "equivalent", "feret_min", "feret_max", "sieve"}
        Which size the drawn size is: ``circumscribed`` (diameter of the smallest enclosing circle, the
        paper's "diameter of the external sphere"; default), the equal-area ``equivalent`` diameter,
        a Feret diameter, or ``sieve`` (the particle's 2D sieve size index ``sieve_size_mm``).
    random_rotation : bool
        Rotate each clump about its centroid by a uniform random angle (drawn after the choices, so
        the chosen templates are the same either way); otherwise principal axes lie along x and y.

    Returns
    -------
    list of DrawnClump
        In the order of ``sizes_mm``; lengths in metres.
    """
    sizes = np.asarray(sizes_mm, dtype=np.float64).ravel()
    if len(sizes) == 0 or not np.all(np.isfinite(sizes)) or np.any(sizes <= 0):
        raise DatabaseError("sizes_mm must be a non-empty list of finite sizes > 0 (mm)")
    if size_definition not in SIZE_COLUMNS:
        raise DatabaseError(f"size_definition must be one of {sorted(SIZE_COLUMNS)}; got {size_definition!r}")
    con = connect(db_path, readonly=True)
    try:
        cond, args = _filters(con, where, ranges)
        rows = con.execute(
            f"SELECT p.uuid, p.source, p.mineral, p.size_class, p.abrasion, t.pebbles, t.area_mm2, "
            f"t.polar_inertia_mm4, {SIZE_COLUMNS[size_definition]} AS size FROM particles p "
            f"JOIN images i ON i.id = p.image_id "
            f"JOIN templates t ON t.id = (SELECT max(id) FROM templates WHERE particle = p.id AND method = ?) "
            f"WHERE {cond} AND size > 0 ORDER BY p.id",
            [method, *args],
        ).fetchall()
    finally:
        con.close()
    if not rows:
        raise DatabaseError(
            f"no {method} templates match the filters (with a known {size_definition} size) in {db_path}; "
            "import particles with templates or relax the filters"
        )
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(rows), size=len(sizes))
    angles = rng.uniform(0.0, 2.0 * np.pi, size=len(sizes)) if random_rotation else np.zeros(len(sizes))
    out = []
    for size, k, angle in zip(sizes, picks, angles, strict=True):
        r = rows[int(k)]
        s = float(size) / float(r["size"])
        m = 1e-3 * s
        pebbles = unblob(r["pebbles"], 3) * m
        if angle:
            c, sn = np.cos(angle), np.sin(angle)
            pebbles[:, :2] = pebbles[:, :2] @ np.array([[c, sn], [-sn, c]])
        out.append(
            DrawnClump(
                uuid=r["uuid"],
                size_m=float(size) * 1e-3,
                scale=s,
                pebbles=pebbles,
                area=r["area_mm2"] * m * m,
                polar_inertia=r["polar_inertia_mm4"] * m**4,
                labels={k2: r[k2] for k2 in ("source", "mineral", "size_class", "abrasion")},
            )
        )
    return out
