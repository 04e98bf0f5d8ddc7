"""Writing to the aggregate database: models, analysis imports with clump templates.

The functions here are the database's write API. :func:`import_analysis` reads the folder written by
``pavedem images analyze`` (``particles.parquet`` or ``particles.csv`` plus ``contours.npz``), builds a
clump template per particle and stores everything in **one transaction**: a process killed in the middle
leaves the database exactly as it was. Images already present (same SHA-256) are skipped or refused.
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
import time
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np

from pavedem.database.checksum import fill_checksums
from pavedem.database.schema import DatabaseError, DuplicateImageError, preflight, removed_if_failed, transaction

if TYPE_CHECKING:
    from pavedem.shape.templates import TemplateMethod

__all__ = ["ImportReport", "import_analysis", "read_analysis", "register_model"]

SOURCES = ("real", "generated", "gan")
ABRASION = ("before", "after")
#: Columns of an analysis row that are labels or bookkeeping, not shape indices.
LABEL_COLUMNS = (
    "image",
    "particle_id",
    "contour_key",
    "source",
    "mineral",
    "size_class",
    "abrasion",
    "mm_per_px",
    "image_sha256",
    "model_id",
)
#: Index column giving the particle's 2D sieve size (mm), written by :mod:`pavedem.shape`.
SIEVE_COLUMN = "sieve_size_mm"
_UUID_NAMESPACE = uuid.UUID("0c7f4a5e-3b1d-5e8a-9a57-70617665646d")


def utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def blob(array: np.ndarray) -> bytes:
    """float64 little-endian bytes of an array (the storage form of contours and pebbles)."""
    return np.ascontiguousarray(array, dtype="<f8").tobytes()


def unblob(data: bytes, cols: int) -> np.ndarray:
    """Inverse of :func:`blob`: an (n, cols) float64 array."""
    return np.frombuffer(data, dtype="<f8").reshape(-1, cols).copy()


# --------------------------------------------------------------------------------------------------
# models
# --------------------------------------------------------------------------------------------------
def _inserted_id(cur: sqlite3.Cursor) -> int:
    """The row id of the row an ``INSERT`` on ``cur`` just added."""
    if cur.lastrowid is None:  # sqlite3 sets it after every INSERT; None means the statement inserted nothing
        raise DatabaseError("an INSERT added no row")
    return cur.lastrowid


def register_model(
    db_path: str | Path,
    name: str,
    training_data: str,
    params: Mapping[str, Any],
    checkpoint_sha256: str,
) -> int:
    """Register a generative model (e.g. a GAN checkpoint) and return its ``model_id``.

    Call this before importing the model's particles with
    ``import_analysis(db_path, analysis_dir, source_override="gan", model_id=model_id)``.
    Registering the same ``(name, checkpoint_sha256)`` again returns the existing id, provided the
    training data and parameters match (otherwise a :class:`DatabaseError`).

    Parameters
    ----------
    db_path : str or Path
        Database file (created if missing).
    name : str
        Model name, e.g. ``"acwgan-gp-64"``.
    training_data : str
        What it was trained on (a description, a path or a database query), stored verbatim.
    params : mapping
        Hyper-parameters, JSON-serialisable (stored as canonical JSON).
    checkpoint_sha256 : str
        SHA-256 hex digest (64 characters) of the checkpoint file.

    Returns
    -------
    int
        The model id.
    """
    if not isinstance(name, str) or not name.strip():
        raise DatabaseError("model name must be a non-empty string")
    if not isinstance(training_data, str):
        raise DatabaseError("training_data must be a string (a description or a path)")
    sha = str(checkpoint_sha256).lower()
    if len(sha) != 64 or any(ch not in "0123456789abcdef" for ch in sha):
        raise DatabaseError(f"checkpoint_sha256 must be a 64-character hex SHA-256 digest; got {checkpoint_sha256!r}")
    try:
        params_json = json.dumps(dict(params), sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise DatabaseError(f"model params must be JSON-serialisable: {exc}") from None
    with transaction(db_path) as con:
        row = con.execute(
            "SELECT id, training_data, params FROM models WHERE name = ? AND checkpoint_sha256 = ?", (name, sha)
        ).fetchone()
        if row is not None:
            if row["training_data"] != training_data or row["params"] != params_json:
                raise DatabaseError(
                    f"model {name!r} with checkpoint {sha[:12]}... is already registered (id {row['id']}) "
                    "with different training data or parameters; use a new name for a different model"
                )
            return int(row["id"])
        cur = con.execute(
            "INSERT INTO models (name, training_data, params, checkpoint_sha256, created_utc) VALUES (?, ?, ?, ?, ?)",
            (name, training_data, params_json, sha, utc_now()),
        )
        return _inserted_id(cur)


# --------------------------------------------------------------------------------------------------
# reading an analysis folder
# --------------------------------------------------------------------------------------------------
def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value)) or value == ""


def _read_table(folder: Path) -> tuple[list[dict[str, Any]], Path, bytes]:
    """The particle table of an analysis folder: its rows, the file they were parsed from and its bytes.

    ``particles.parquet`` is read when present; a ``particles.csv`` beside it must then agree with it on every
    row's labels (:func:`_check_tables_agree`), so that an edited CSV is never silently passed over.
    """
    parquet, csv_path = folder / "particles.parquet", folder / "particles.csv"
    if parquet.exists():
        import pyarrow as pa
        import pyarrow.parquet as pq

        data = parquet.read_bytes()
        try:
            table = pq.read_table(pa.BufferReader(data)).to_pylist()
        except Exception as exc:  # pyarrow raises several types for damaged files
            raise DatabaseError(f"{parquet} cannot be read ({exc}); re-run `pavedem images analyze`") from None
        if csv_path.exists():
            _check_tables_agree(csv_path, table, parquet)
        return table, parquet, data
    if csv_path.exists():
        data = csv_path.read_bytes()
        return _read_csv_table(csv_path, data), csv_path, data
    raise DatabaseError(
        f"{folder} holds neither particles.parquet nor particles.csv; give the output folder of "
        "`pavedem images analyze PATH --out DIR`"
    )


#: Label columns that the two particle tables of one analysis folder must agree on.
COMPARED_LABELS = ("image", "contour_key", "source", "mineral", "size_class", "abrasion")


def _check_tables_agree(csv_path: Path, table: list[dict[str, Any]], parquet: Path) -> None:
    """Refuse a ``particles.csv`` whose rows or labels differ from those of ``particles.parquet`` beside it."""
    fix = (f"the two tables of an analysis must agree: delete the out-of-date one ({parquet.name} to import an "
           "edited CSV), or re-run `pavedem images analyze`")  # fmt: skip
    try:
        rows = _read_csv_table(csv_path)
    except DatabaseError as exc:
        raise DatabaseError(f"cannot be read ({exc.problem}), and {parquet.name} beside it is the table read",
                            csv_path, fix) from None  # fmt: skip
    if len(rows) != len(table):
        raise DatabaseError(f"has {len(rows)} rows and {parquet.name} beside it, the table read, {len(table)}",
                            csv_path, fix)  # fmt: skip

    def text(v: Any) -> str | None:
        return None if _missing(v) else str(v)

    for i, (a, b) in enumerate(zip(rows, table, strict=True), start=1):
        for c in COMPARED_LABELS:
            if text(a.get(c)) != text(b.get(c)):
                raise DatabaseError(
                    f"row {i} (line {i + 1}), column {c!r}: {a.get(c)!r} here but {b.get(c)!r} in {parquet.name}, "
                    "the table read", csv_path, fix,
                )  # fmt: skip


#: Text columns of ``particles.csv`` (every other column is a number, or empty where undefined).
TEXT_COLUMNS = (
    "image",
    "contour_key",
    "source",
    "mineral",
    "size_class",
    "abrasion",
    "image_sha256",
    "form2d_class",
    "ga_class",
)


def _read_csv_table(csv_path: Path, data: bytes | None = None) -> list[dict[str, Any]]:
    """Rows of an analysis ``particles.csv`` with its numeric columns parsed.

    A column is numeric when it is not one of :data:`TEXT_COLUMNS` and at least one of its cells is a
    number; then every non-empty cell must be one (``nan`` and ``inf`` included), else a
    :class:`DatabaseError` names the file, the row (1-based, the header is line 1) and the column.
    A column with no number at all is text (kept in the particle's ``extra``). ``data`` are the file's bytes
    when already read.
    """
    import csv
    import io

    try:
        text = (csv_path.read_bytes() if data is None else data).decode("utf-8")
        reader = csv.DictReader(io.StringIO(text, newline=""))
        rows = list(reader)
        header = list(reader.fieldnames or [])
    except UnicodeDecodeError as exc:
        raise DatabaseError(f"is not UTF-8 text ({exc.reason} at byte {exc.start})", csv_path,
                            "re-run `pavedem images analyze` or save the table as UTF-8") from None  # fmt: skip
    except csv.Error as exc:
        raise DatabaseError(f"is not a valid CSV table ({exc})", csv_path, "re-run `pavedem images analyze`") from None
    if len(set(header)) != len(header) or any(not (h or "").strip() for h in header):
        raise DatabaseError(
            "the header has empty or repeated column names", csv_path, "re-run `pavedem images analyze`"
        )
    for i, row in enumerate(rows, start=1):
        if None in row or any(v is None for v in row.values()):
            raise DatabaseError(
                f"row {i} (line {i + 1}) has {'more' if None in row else 'fewer'} cells than the header has columns",
                csv_path, "fix the row or re-run `pavedem images analyze`",
            )  # fmt: skip

    def number(value: str) -> float | None:
        try:
            return float(value)
        except ValueError:
            return None

    for key in header:
        if key in TEXT_COLUMNS:
            continue
        cells = [row[key].strip() for row in rows]
        parsed = [None if c == "" else number(c) for c in cells]
        if not any(p is not None for p in parsed):
            continue  # a text column (or an empty one)
        for i, (c, p) in enumerate(zip(cells, parsed, strict=True), start=1):
            if c != "" and p is None:
                raise DatabaseError(
                    f"row {i} (line {i + 1}), column {key!r}: {c!r} is not a number", csv_path,
                    "fix the cell (leave it empty where the value is unknown) or re-run `pavedem images analyze`",
                )  # fmt: skip
        for row, p in zip(rows, parsed, strict=True):
            row[key] = p
    return rows


@dataclass
class AnalysisRow:
    """One particle of an analysis folder, validated."""

    image: str
    particle_id: int
    contour_key: str
    source: str
    mineral: str | None
    size_class: str | None
    abrasion: str | None
    mm_per_px: float | None
    image_sha256: str
    indices: dict[str, float | None]
    extra: dict[str, Any]
    contour: np.ndarray


def read_analysis(
    analysis_dir: str | Path,
    source_override: str | None = None,
    on_invalid: Literal["refuse", "skip"] = "refuse",
) -> tuple[list[AnalysisRow], list[str], dict[str, Any] | None]:
    """Read and validate an analysis folder.

    Parameters
    ----------
    analysis_dir : str or Path
        Output folder of ``pavedem images analyze``.
    source_override : {"real", "generated", "gan"}, optional
        Replace every row's ``source``.
    on_invalid : {"refuse", "skip"}
        A row with a bad label or outline: refuse the whole folder (listing the problems) or skip it.

    Returns
    -------
    rows : list of AnalysisRow
    problems : list of str
        One message per skipped row (empty when ``on_invalid="refuse"``).
    manifest : dict or None
        The folder's ``manifest.json``, if present.
    """
    rows, problems, manifest, _ = _read_analysis(analysis_dir, source_override, on_invalid)
    return rows, problems, manifest


def _read_analysis(
    analysis_dir: str | Path,
    source_override: str | None = None,
    on_invalid: Literal["refuse", "skip"] = "refuse",
) -> tuple[list[AnalysisRow], list[str], dict[str, Any] | None, dict[str, Any]]:
    """:func:`read_analysis`, each file read once, and what was read (the import's provenance).

    Returns
    -------
    rows, problems, manifest
        As :func:`read_analysis`.
    read : dict
        ``table`` (the particle table's file name), ``sha256`` (file name -> SHA-256 of the bytes parsed: the
        table, ``contours.npz``, the manifest) and ``manifest_matches`` (whether the manifest's ``checksums``
        of the table and the contours are those of the files read; None when it records none).
    """
    import io

    from pavedem.shape.geometry import validate_outline

    folder = Path(analysis_dir)
    if not folder.is_dir():
        raise DatabaseError(f"{folder} is not a folder; give the output folder of `pavedem images analyze`")
    if source_override is not None and source_override not in SOURCES:
        raise DatabaseError(f"source_override must be one of {SOURCES}; got {source_override!r}")
    if on_invalid not in ("refuse", "skip"):
        raise DatabaseError(f"on_invalid must be 'refuse' or 'skip'; got {on_invalid!r}")
    table, table_path, table_bytes = _read_table(folder)
    npz_path = folder / "contours.npz"
    if not npz_path.exists():
        raise DatabaseError(f"{npz_path} is missing; the analysis folder must hold the contours")
    npz_bytes = npz_path.read_bytes()
    sha = {
        table_path.name: hashlib.sha256(table_bytes).hexdigest(),
        npz_path.name: hashlib.sha256(npz_bytes).hexdigest(),
    }
    if table:
        missing_cols = [c for c in ("image", "particle_id", "contour_key") if c not in table[0]]
        if missing_cols:
            raise DatabaseError(f"{folder}: the particles table lacks column(s) {missing_cols}")
    manifest = None
    # the analysis's own manifest: analysis_manifest.json when the analysis lies beside its images
    mpath = next((folder / n for n in ("analysis_manifest.json", "manifest.json") if (folder / n).exists()), None)
    matches = None
    if mpath is not None:
        mbytes = mpath.read_bytes()
        try:
            manifest = json.loads(mbytes.decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise DatabaseError(f"{mpath} is not valid JSON ({exc})") from None
        sha[mpath.name] = hashlib.sha256(mbytes).hexdigest()
        recorded = manifest.get("checksums") if isinstance(manifest, dict) else None
        if isinstance(recorded, dict):
            matches = all(recorded.get(name) == sha[name] for name in (table_path.name, npz_path.name))
    read = {"table": table_path.name, "sha256": sha, "manifest_matches": matches}

    rows: list[AnalysisRow] = []
    problems: list[str] = []
    seen: set[str] = set()
    numeric = _numeric_columns(table)
    try:
        npz = np.load(io.BytesIO(npz_bytes), allow_pickle=False)
    except Exception as exc:
        raise DatabaseError(f"{npz_path} cannot be read ({exc}); re-run `pavedem images analyze`") from None
    with npz:
        keys = set(npz.files)
        for i, rec in enumerate(table):
            where = f"{folder.name}: row {i} (contour_key {rec.get('contour_key')!r})"
            try:
                rows.append(_validate_row(rec, npz, keys, seen, source_override, numeric, validate_outline))
            except ValueError as exc:
                problems.append(f"{where}: {exc}")
    if problems and on_invalid == "refuse":
        shown = "\n  ".join(problems[:10])
        more = f"\n  ... and {len(problems) - 10} more" if len(problems) > 10 else ""
        raise DatabaseError(
            f"{len(problems)} invalid row(s) in {folder}; nothing was imported (pass on_invalid='skip' / "
            f"--on-invalid skip to import the valid rows):\n  {shown}{more}"
        )
    return rows, problems, manifest, read


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _numeric_columns(table: list[dict[str, Any]]) -> set[str]:
    """Columns holding numbers in every row where they are not missing (and in at least one): the indices."""
    names = {k for rec in table for k in rec} - set(LABEL_COLUMNS)
    return {
        n
        for n in names
        if any(_is_number(rec.get(n)) for rec in table)
        and all(_missing(rec.get(n)) or _is_number(rec.get(n)) for rec in table)
    }


def _validate_row(rec, npz, keys, seen, source_override, numeric, validate_outline) -> AnalysisRow:
    key = rec.get("contour_key")
    if _missing(key):
        raise ValueError("contour_key is empty")
    key = str(key)
    if key in seen:
        raise ValueError("contour_key is not unique")
    seen.add(key)
    if key not in keys:
        raise ValueError("no contour with this key in contours.npz")
    pid = rec.get("particle_id")
    try:  # an integer that SQLite can store (inf or 1e19 would fail at the insert instead)
        good = not _missing(pid) and float(pid) == int(float(pid)) and -(2**63) <= int(float(pid)) < 2**63
    except (OverflowError, ValueError):
        good = False
    if not good:
        raise ValueError(f"particle_id must be an integer (64-bit); got {pid!r}")
    source = source_override or rec.get("source")
    if source not in SOURCES:
        raise ValueError(
            f"source must be one of {SOURCES}; got {source!r} (fill the column or pass source_override / --source)"
        )
    abrasion = None if _missing(rec.get("abrasion")) else str(rec.get("abrasion"))
    if abrasion is not None and abrasion not in ABRASION:
        raise ValueError(f"abrasion must be 'before', 'after' or empty; got {abrasion!r}")
    mm_per_px = rec.get("mm_per_px")
    mm_per_px = None if _missing(mm_per_px) else float(mm_per_px)
    if mm_per_px is not None and not mm_per_px > 0:
        raise ValueError(f"mm_per_px must be > 0; got {mm_per_px!r}")
    contour = validate_outline(npz[key], name="contour")
    sha = rec.get("image_sha256")
    if _missing(sha):  # documented fallback: identify the "image" by its outline
        sha = "contour:" + hashlib.sha256(blob(contour)).hexdigest()
    indices: dict[str, float | None] = {}
    extra: dict[str, Any] = {}
    for name, value in rec.items():
        if name in LABEL_COLUMNS:
            continue
        if name not in numeric:
            extra[name] = value if isinstance(value, (str, int, float, bool, type(None))) else str(value)
            continue
        v = None if _missing(value) else float(value)
        indices[name] = None if v is None or not math.isfinite(v) else v
    return AnalysisRow(
        image=str(rec["image"]),
        particle_id=int(float(pid)),
        contour_key=key,
        source=str(source),
        mineral=None if _missing(rec.get("mineral")) else str(rec["mineral"]),
        size_class=None if _missing(rec.get("size_class")) else str(rec["size_class"]),
        abrasion=abrasion,
        mm_per_px=mm_per_px,
        image_sha256=str(sha),
        indices=indices,
        extra=extra,
        contour=contour,
    )


# --------------------------------------------------------------------------------------------------
# import
# --------------------------------------------------------------------------------------------------
@dataclass
class ImportReport:
    """What :func:`import_analysis` did.

    Attributes
    ----------
    db_path : Path
    import_id : int or None
        Provenance row of this import (None when nothing was imported).
    n_imported : int
        Particles written.
    n_templates : int
        Templates written.
    skipped_images : list of str
        Images already in the database (``on_duplicate="skip"``).
    n_skipped_duplicates : int
        Particles of those images.
    invalid_rows : list of str
        Rows skipped as invalid (``on_invalid="skip"``).
    seconds : float
        Wall time of the import.
    fidelity : dict
        ``coverage_min``, ``coverage_median``, ``outside_fraction_max``, ``pebbles_median`` of the new
        templates (empty if none).
    """

    db_path: Path
    import_id: int | None
    n_imported: int
    n_templates: int
    skipped_images: list[str] = field(default_factory=list)
    n_skipped_duplicates: int = 0
    invalid_rows: list[str] = field(default_factory=list)
    seconds: float = 0.0
    fidelity: dict[str, float] = field(default_factory=dict)


def particle_uuid(image_sha256: str, contour_key: str) -> str:
    """Deterministic particle UUID (version 5) from the image hash and the contour key."""
    return str(uuid.uuid5(_UUID_NAMESPACE, f"{image_sha256}/{contour_key}"))


def _template_row(particle: int, tpl: Any) -> tuple:
    f = tpl.fidelity
    return (
        particle,
        tpl.method,
        json.dumps(tpl.params, sort_keys=True),
        len(tpl.pebbles),
        blob(tpl.pebbles),
        tpl.area,
        tpl.polar_inertia,
        float(tpl.centroid[0]),
        float(tpl.centroid[1]),
        tpl.angle,
        tpl.sizes["circumscribed"],
        tpl.sizes["equivalent"],
        tpl.sizes["feret_min"],
        tpl.sizes["feret_max"],
        f["coverage"],
        f["outside_fraction"],
        f["outside_area"],
        f["hausdorff"],
        f["hausdorff_rel"],
        f["area_ratio"],
        f["inertia_ratio"],
    )


TEMPLATE_COLUMNS = (
    "particle, method, params, n_pebbles, pebbles, area_mm2, polar_inertia_mm4, centroid_x_mm, centroid_y_mm, "
    "angle_rad, d_circumscribed_mm, d_equivalent_mm, feret_min_mm, feret_max_mm, coverage, outside_fraction, "
    "outside_area_mm2, hausdorff_mm, hausdorff_rel, area_ratio, inertia_ratio"
)


def _normalise_methods(templates: Any) -> list[tuple[TemplateMethod, dict[str, Any]]]:
    """``templates`` -> [(method, params)]: None/[] for none, a method name, or a list of names / pairs."""
    from pavedem.shape.templates import METHODS

    if templates is None:
        return []
    items: Iterable[Any] = [templates] if isinstance(templates, (str, tuple)) else templates
    out = []
    for item in items:
        method, params = (item, {}) if isinstance(item, str) else (item[0], dict(item[1]))
        if method not in METHODS:
            raise DatabaseError(f"template method must be one of {sorted(METHODS)}; got {method!r}")
        defaults = METHODS[method][1]
        unknown = set(params) - set(defaults)
        if unknown:
            raise DatabaseError(f"unknown {method} parameter(s) {sorted(unknown)}; valid: {sorted(defaults)}")
        out.append((cast("TemplateMethod", method), params))
    return out


def import_analysis(
    db_path: str | Path,
    analysis_dir: str | Path,
    source_override: str | None = None,
    model_id: int | None = None,
    on_duplicate: Literal["skip", "refuse"] = "skip",
    *,
    templates: str | Sequence[Any] | None = "bubblepack",
    on_invalid: Literal["refuse", "skip"] = "refuse",
    progress: bool = True,
    command: str = "pavedem.database.import_analysis",
) -> ImportReport:
    """Import an analysis folder into the database, with clump templates, in one transaction.

    Parameters
    ----------
    db_path : str or Path
        Database file (created if missing).
    analysis_dir : str or Path
        Output folder of ``pavedem images analyze`` (``particles.parquet`` or ``.csv``, ``contours.npz``,
        optionally ``manifest.json``, whose content is kept as provenance).
    source_override : {"real", "generated", "gan"}, optional
        Replace the ``source`` column of every row (the GAN stage passes ``"gan"``).
    model_id : int, optional
        Generating model (from :func:`register_model`); required with ``source == "gan"``, refused
        otherwise.
    on_duplicate : {"skip", "refuse"}
        An image whose SHA-256 is already in the database: skip its particles (reported), or refuse the
        whole import before writing anything (:class:`DuplicateImageError`).
    templates : str, list or None
        Templates to build per particle: ``"bubblepack"`` (default), ``"edt"``, a list of names, or
        ``(method, params)`` pairs, e.g. ``[("bubblepack", {"distance": 170})]``; None for none.
    on_invalid : {"refuse", "skip"}
        A row with a bad label or outline refuses the import (default) or is skipped (reported).
    progress : bool
        Show a tqdm progress bar on stderr (one step per particle written).
    command : str
        Recorded in the provenance row.

    Returns
    -------
    ImportReport

    Raises
    ------
    DatabaseError
        Unreadable folder, invalid rows (with ``on_invalid="refuse"``), unknown model, bad options.
    DuplicateImageError
        Duplicates with ``on_duplicate="refuse"``.
    """
    from tqdm import tqdm

    from pavedem import __version__
    from pavedem.shape.templates import make_template

    t0 = time.perf_counter()
    if on_duplicate not in ("skip", "refuse"):
        raise DatabaseError(f"on_duplicate must be 'skip' or 'refuse'; got {on_duplicate!r}")
    methods = _normalise_methods(templates)
    preflight(db_path, write=True)  # a junk, newer or read-only database is refused before the folder is read
    rows, invalid, manifest, read = _read_analysis(analysis_dir, source_override, on_invalid)
    if model_id is not None and (isinstance(model_id, bool) or int(model_id) != model_id):
        raise DatabaseError(f"model_id must be an integer from register_model(); got {model_id!r}")
    for row in rows:
        if (row.source == "gan") != (model_id is not None):
            raise DatabaseError(
                "particles with source 'gan' need a model_id (from register_model) and only they may have one; "
                f"got source {row.source!r} with model_id {model_id!r}"
            )

    if not rows:  # nothing to write: the database is not touched (nor created)
        return ImportReport(Path(db_path), None, 0, 0, [], 0, invalid, time.perf_counter() - t0)
    fids: list[dict[str, float]] = []
    with removed_if_failed(db_path), transaction(db_path) as con:
        if model_id is not None and con.execute("SELECT 1 FROM models WHERE id = ?", (model_id,)).fetchone() is None:
            raise DatabaseError(f"model_id {model_id} is not registered in {db_path}; call register_model() first")
        existing = {
            r[0]: r[1]
            for r in con.execute(
                "SELECT sha256, name FROM images WHERE sha256 IN (SELECT value FROM json_each(?))",
                (json.dumps(sorted({r.image_sha256 for r in rows})),),
            )
        }
        dup_rows = [r for r in rows if r.image_sha256 in existing]
        skipped_images = sorted({r.image for r in dup_rows})
        if dup_rows and on_duplicate == "refuse":
            raise DuplicateImageError(
                f"{len(skipped_images)} image(s) of {analysis_dir} are already in {db_path} (same SHA-256), e.g. "
                f"{skipped_images[:3]}; nothing was imported. Use on_duplicate='skip' (--on-duplicate skip) to "
                "import only the new images"
            )
        rows = [r for r in rows if r.image_sha256 not in existing]
        if not rows:
            return ImportReport(
                Path(db_path), None, 0, 0, skipped_images, len(dup_rows), invalid, time.perf_counter() - t0
            )
        config = {
            "analysis_dir": str(Path(analysis_dir).resolve()),
            "source_override": source_override,
            "model_id": model_id,
            "on_duplicate": on_duplicate,
            "on_invalid": on_invalid,
            "templates": [[m, p] for m, p in methods],
            "read": read,
        }
        import_id = _inserted_id(
            con.execute(
                "INSERT INTO imports (command, pavedem_version, created_utc, source_path, source_manifest, config, "
                "n_particles, n_skipped) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    command,
                    __version__,
                    utc_now(),
                    str(Path(analysis_dir).resolve()),
                    None if manifest is None else json.dumps(manifest, sort_keys=True),
                    json.dumps(config, sort_keys=True),
                    len(rows),
                    len(dup_rows) + len(invalid),
                ),
            )
        )
        image_ids: dict[str, int] = {}
        for row in tqdm(rows, desc="importing particles", unit="particle", disable=not progress, mininterval=0.2):
            if row.image_sha256 not in image_ids:
                image_ids[row.image_sha256] = _inserted_id(
                    con.execute(
                        "INSERT INTO images (sha256, name, mm_per_px, import_id) VALUES (?, ?, ?, ?)",
                        (row.image_sha256, row.image, row.mm_per_px, import_id),
                    )
                )
            sieve = row.indices.get(SIEVE_COLUMN)
            pid = _inserted_id(
                con.execute(
                    "INSERT INTO particles (uuid, image_id, import_id, particle_id, contour_key, source, model_id, "
                    "mineral, size_class, abrasion, sieve_mm, mm_per_px, n_points, contour, extra) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        particle_uuid(row.image_sha256, row.contour_key),
                        image_ids[row.image_sha256],
                        import_id,
                        row.particle_id,
                        row.contour_key,
                        row.source,
                        model_id,
                        row.mineral,
                        row.size_class,
                        row.abrasion,
                        sieve,
                        row.mm_per_px,
                        len(row.contour),
                        blob(row.contour),
                        json.dumps(row.extra, sort_keys=True),
                    ),
                )
            )
            con.executemany(
                "INSERT INTO indices (particle, name, value) VALUES (?, ?, ?)",
                [(pid, k, v) for k, v in row.indices.items()],
            )
            for method, params in methods:
                tpl = make_template(row.contour, method, **params)
                con.execute(
                    f"INSERT INTO templates ({TEMPLATE_COLUMNS}) VALUES ({', '.join('?' * 21)})",
                    _template_row(pid, tpl),
                )
                fids.append(tpl.fidelity)
        fill_checksums(con)  # of the rows just written (the others have theirs)
    fidelity = {}
    if fids:
        cov = [f["coverage"] for f in fids]
        fidelity = {
            "coverage_min": float(np.min(cov)),
            "coverage_median": float(np.median(cov)),
            "outside_fraction_max": float(max(f["outside_fraction"] for f in fids)),
            "pebbles_median": float(np.median([f["n_pebbles"] for f in fids])),
        }
    return ImportReport(
        db_path=Path(db_path),
        import_id=import_id,
        n_imported=len(rows),
        n_templates=len(fids),
        skipped_images=skipped_images,
        n_skipped_duplicates=len(dup_rows),
        invalid_rows=invalid,
        seconds=time.perf_counter() - t0,
        fidelity=fidelity,
    )
