"""SQLite schema of the aggregate database, its migrations, and safe opening.

One file (copy it, share it). ``PRAGMA user_version`` holds the schema version and
``PRAGMA application_id`` marks the file as a pavedem database. Migrations run in order, each in its own
transaction; a file written by a newer pavedem is refused with a message, never touched. The journal is
WAL, so readers keep working while one process imports.

Units: every length stored is in millimetres (the unit of the imaging stage), areas in mm^2 and polar
inertias per unit density and thickness in mm^4; column names carry the unit. :mod:`pavedem.database.draw`
converts to SI (metres) for scenarios.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pavedem.errors import PavedemError

__all__ = ["APPLICATION_ID", "SCHEMA_VERSION", "DatabaseError", "connect", "init_db", "preflight", "transaction"]

#: "PAVD" as a 32-bit integer, written to the SQLite header.
APPLICATION_ID = 0x50415644
SCHEMA_VERSION = 2
_SQLITE_MAGIC = b"SQLite format 3\x00"

_V1 = """
CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
-- provenance: one row per import (command, version, time, configuration)
CREATE TABLE imports (
    id               INTEGER PRIMARY KEY,
    command          TEXT NOT NULL,
    pavedem_version  TEXT NOT NULL,
    created_utc      TEXT NOT NULL,
    source_path      TEXT,
    source_manifest  TEXT,              -- JSON of the analysis folder's manifest.json, if any
    config           TEXT NOT NULL,     -- JSON
    n_particles      INTEGER NOT NULL DEFAULT 0,
    n_skipped        INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE models (
    id                INTEGER PRIMARY KEY,
    name              TEXT NOT NULL,
    training_data     TEXT NOT NULL,
    params            TEXT NOT NULL,    -- JSON
    checkpoint_sha256 TEXT NOT NULL,
    created_utc       TEXT NOT NULL,
    UNIQUE (name, checkpoint_sha256)
);
CREATE TABLE images (
    id         INTEGER PRIMARY KEY,
    sha256     TEXT NOT NULL UNIQUE,
    name       TEXT NOT NULL,
    mm_per_px  REAL,
    import_id  INTEGER NOT NULL REFERENCES imports(id)
);
CREATE TABLE particles (
    id           INTEGER PRIMARY KEY,
    uuid         TEXT NOT NULL UNIQUE,
    image_id     INTEGER NOT NULL REFERENCES images(id),
    import_id    INTEGER NOT NULL REFERENCES imports(id),
    particle_id  INTEGER NOT NULL,
    contour_key  TEXT NOT NULL,
    source       TEXT NOT NULL CHECK (source IN ('real', 'generated', 'gan')),
    model_id     INTEGER REFERENCES models(id),
    mineral      TEXT,
    size_class   TEXT,
    abrasion     TEXT CHECK (abrasion IS NULL OR abrasion IN ('before', 'after')),
    sieve_mm     REAL,
    mm_per_px    REAL,
    n_points     INTEGER NOT NULL,
    contour      BLOB NOT NULL,         -- float64 little-endian (n_points, 2), mm, CCW
    extra        TEXT NOT NULL DEFAULT '{}',  -- JSON of the non-numeric columns of the analysis row
    CHECK ((source = 'gan') = (model_id IS NOT NULL))
);
CREATE INDEX particles_labels ON particles (source, mineral, size_class, abrasion);
CREATE TABLE indices (
    particle  INTEGER NOT NULL REFERENCES particles(id) ON DELETE CASCADE,
    name      TEXT NOT NULL,
    value     REAL,                     -- NULL where the index is undefined
    PRIMARY KEY (particle, name)
) WITHOUT ROWID;
CREATE INDEX indices_by_value ON indices (name, value);
CREATE TABLE templates (
    id                  INTEGER PRIMARY KEY,
    particle            INTEGER NOT NULL REFERENCES particles(id) ON DELETE CASCADE,
    method              TEXT NOT NULL,
    params              TEXT NOT NULL,  -- JSON, every packing parameter
    n_pebbles           INTEGER NOT NULL,
    pebbles             BLOB NOT NULL,  -- float64 little-endian (n_pebbles, 3): x, y, r in mm, template frame
    area_mm2            REAL NOT NULL,  -- from the outline polygon
    polar_inertia_mm4   REAL NOT NULL,  -- about the centroid, per unit density and thickness
    centroid_x_mm       REAL NOT NULL,  -- centroid in the image frame
    centroid_y_mm       REAL NOT NULL,
    angle_rad           REAL NOT NULL,  -- template frame -> image frame rotation
    d_circumscribed_mm  REAL NOT NULL,
    d_equivalent_mm     REAL NOT NULL,
    feret_min_mm        REAL NOT NULL,
    feret_max_mm        REAL NOT NULL,
    coverage            REAL NOT NULL,
    outside_fraction    REAL NOT NULL,
    outside_area_mm2    REAL NOT NULL,
    hausdorff_mm        REAL NOT NULL,
    hausdorff_rel       REAL NOT NULL,
    area_ratio          REAL NOT NULL,
    inertia_ratio       REAL NOT NULL,
    UNIQUE (particle, method, params)
);
CREATE INDEX templates_by_method ON templates (method, particle);
"""

# version 2: a SHA-256 of the stored content of every particle and template (pavedem.database.checksum),
# written at import and verified by `pavedem db check`; rows of a version-1 file get theirs at migration.
_V2 = """
ALTER TABLE particles ADD COLUMN checksum TEXT;
ALTER TABLE templates ADD COLUMN checksum TEXT;
"""

#: ``MIGRATIONS[v]`` takes a database from schema ``v - 1`` to ``v``.
MIGRATIONS: dict[int, str] = {1: _V1, 2: _V2}


def _fill_v2(con: sqlite3.Connection) -> None:
    from pavedem.database.checksum import fill_checksums

    fill_checksums(con)


#: ``AFTER_MIGRATION[v]`` runs (in the same transaction) after the SQL of ``MIGRATIONS[v]``.
AFTER_MIGRATION = {2: _fill_v2}


class DatabaseError(PavedemError):
    """A database problem explained for the user (missing, corrupt, foreign, newer schema, bad input).

    The command line exits 2 for it (bad input, see :mod:`pavedem.errors`); :class:`DatabaseBusyError`
    exits 1.
    """


class DatabaseBusyError(DatabaseError):
    """Another process holds the database's write lock (a runtime condition: retry later)."""

    exit_code = 1


class DuplicateImageError(DatabaseError):
    """An import met images already in the database and was told to refuse them."""


def _sqlite_header(path: Path) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(100)


def _writable(path: Path) -> bool:
    """Whether this process may write ``path`` and create files beside it (the journal, the WAL index)."""
    import os

    folder = path.parent if str(path.parent) else Path(".")
    return os.access(folder, os.W_OK | os.X_OK) and (not path.exists() or os.access(path, os.W_OK))


def _read_only_error(path: Path) -> DatabaseError:
    return DatabaseError(
        "is read-only (the file or its folder cannot be written); reading commands (list, show, query, stats, "
        "export, check) work on it", path,
        "to change it, copy it to a writable folder or make the file and its folder writable",
    )  # fmt: skip


def _open_read_only(path: Path) -> sqlite3.Connection:
    """A connection that never writes the database.

    Where the file and its folder can be written, an ordinary connection with ``PRAGMA query_only``: SQLite
    then removes the WAL files it makes when the connection closes, so reading leaves no trace, and readers
    keep working beside a writer. Elsewhere (a read-only folder, file or file system) ``mode=ro``, or
    ``immutable=1`` when even the WAL index cannot be created there.
    """
    from urllib.parse import quote

    if _writable(path):
        con = sqlite3.connect(path, timeout=30.0, isolation_level=None)
        con.execute("PRAGMA query_only = ON")
        return con
    uri = "file:" + quote(str(path.resolve()))
    con = sqlite3.connect(uri + "?mode=ro", uri=True, timeout=30.0, isolation_level=None)
    try:
        con.execute("SELECT count(*) FROM sqlite_master").fetchone()
        return con
    except sqlite3.OperationalError as exc:
        con.close()
        if "unable to open" not in str(exc):
            raise
    return sqlite3.connect(uri + "?mode=ro&immutable=1", uri=True, timeout=30.0, isolation_level=None)


@contextmanager
def removed_if_failed(path: str | Path) -> Iterator[None]:
    """Delete the database file (and its WAL files) again if it did not exist before and the block fails,
    so a failed import leaves nothing behind."""
    path = Path(path)
    existed = path.exists()
    try:
        yield
    except BaseException:
        if not existed:
            for suffix in ("", "-wal", "-shm", "-journal"):
                Path(str(path) + suffix).unlink(missing_ok=True)
        raise


def connect(
    path: str | Path, *, create: bool = False, migrate: bool = True, readonly: bool = False
) -> sqlite3.Connection:
    """Open a pavedem database safely.

    Parameters
    ----------
    path : str or Path
        The database file.
    create : bool
        Create the file when it does not exist (otherwise that is an error).
    migrate : bool
        Bring an older schema up to date (each migration in its own transaction).
    readonly : bool
        Open for reading only (``create`` and ``migrate`` are ignored): the file is never written, and a
        database in a read-only folder or file system opens normally. Without it, a read-only database
        raises a :class:`DatabaseError` saying so.

    Returns
    -------
    sqlite3.Connection
        In autocommit mode (``isolation_level=None``; transactions are explicit), foreign keys on,
        a 30 s busy timeout, rows as :class:`sqlite3.Row`.

    Raises
    ------
    DatabaseError
        The file is missing, a folder, not SQLite, corrupt, not a pavedem database, or from a newer
        pavedem; the message says what to do.
    """
    path = Path(path)
    if path.is_dir():
        raise DatabaseError(f"{path} is a folder; give the database FILE (e.g. {path / 'aggregates.sqlite'})")
    if not path.exists():
        if not create:
            raise DatabaseError(f"{path} does not exist; create it with `pavedem db init {path}`")
        from pavedem.staging import check_output_file

        check_output_file(path, option="database")  # a folder that can be made and written
        path.parent.mkdir(parents=True, exist_ok=True)
    elif path.stat().st_size > 0 and _sqlite_header(path)[:16] != _SQLITE_MAGIC:
        raise DatabaseError(
            f"{path} is not a pavedem database (not an SQLite file); check the path, or create a new "
            "database with `pavedem db init NEWFILE`"
        )
    if readonly:
        create = migrate = False
    elif path.exists() and not _writable(path):
        raise _read_only_error(path)
    try:
        con = _open_read_only(path) if readonly else sqlite3.connect(path, timeout=30.0, isolation_level=None)
    except sqlite3.DatabaseError as exc:
        if "malformed" in str(exc) or "not a database" in str(exc):
            raise DatabaseError(
                f"{path} is corrupt or not a database ({exc}); restore it from a copy or an export "
                "(`pavedem db import NEWFILE export.json`)"
            ) from None
        raise DatabaseError(f"cannot open {path}: {exc}") from None
    try:
        con.row_factory = sqlite3.Row
        con.execute("PRAGMA foreign_keys = ON")
        version = int(con.execute("PRAGMA user_version").fetchone()[0])
        app_id = int(con.execute("PRAGMA application_id").fetchone()[0])
        n_tables = int(con.execute("SELECT count(*) FROM sqlite_master").fetchone()[0])
        if version > SCHEMA_VERSION:
            raise DatabaseError(
                f"{path} has schema version {version}, written by a newer pavedem; this pavedem reads "
                f"schema versions up to {SCHEMA_VERSION}. Upgrade pavedem (pip install -U pavedem) to use it; "
                "the file was not changed"
            )
        if app_id != APPLICATION_ID and (version > 0 or n_tables > 0):
            raise DatabaseError(
                f"{path} is an SQLite database but not a pavedem database (application id {app_id:#x}); "
                "create one with `pavedem db init NEWFILE`"
            )
        if version < SCHEMA_VERSION:
            if not migrate and version == 0 and n_tables == 0:
                raise DatabaseError(f"{path} is an empty file, not yet a database; run `pavedem db init {path}`")
            if not migrate:
                raise DatabaseError(
                    f"{path} has schema version {version}, older than {SCHEMA_VERSION}; run "
                    f"`pavedem db init {path}` to migrate it"
                )
            _migrate(con, version)
        if not readonly:
            con.execute("PRAGMA synchronous = NORMAL")
    except DatabaseError:
        con.close()
        raise
    except sqlite3.DatabaseError as exc:
        con.close()
        if not readonly and ("readonly" in str(exc) or "unable to open" in str(exc)) and not _writable(path):
            raise _read_only_error(path) from None
        raise DatabaseError(
            f"{path} is corrupt or not a database ({exc}); restore it from a copy or an export "
            "(`pavedem db import NEWFILE export.json`)"
        ) from None
    return con


@contextmanager
def transaction(path: str | Path) -> Iterator[sqlite3.Connection]:
    """A connection inside one ``BEGIN IMMEDIATE`` write transaction (the database is created if missing).

    Commits when the block ends, rolls back on any exception (including KeyboardInterrupt); a process
    killed inside the block leaves the database as it was.
    """
    con = connect(path, create=True)
    try:
        try:
            con.execute("BEGIN IMMEDIATE")
        except sqlite3.OperationalError as exc:
            if "locked" not in str(exc) and "busy" not in str(exc):
                raise
            raise DatabaseBusyError(
                f"{path} is being written by another process (an import holds it for its whole duration); "
                "wait for it to finish and retry. Readers are not blocked"
            ) from None
        yield con
        con.execute("COMMIT")
    except BaseException:
        if con.in_transaction:
            con.execute("ROLLBACK")
        raise
    finally:
        con.close()


def _migrate(con: sqlite3.Connection, version: int) -> None:
    from pavedem import __version__

    for target in range(version + 1, SCHEMA_VERSION + 1):
        con.execute("BEGIN IMMEDIATE")
        try:
            if int(con.execute("PRAGMA user_version").fetchone()[0]) >= target:  # another process did it
                con.execute("ROLLBACK")
                continue
            for statement in MIGRATIONS[target].split(";"):
                if statement.strip():
                    con.execute(statement)
            if target in AFTER_MIGRATION:
                AFTER_MIGRATION[target](con)
            if target == 1:
                con.execute(f"PRAGMA application_id = {APPLICATION_ID}")
                con.execute(
                    "INSERT INTO meta (key, value) VALUES ('created_utc', strftime('%Y-%m-%dT%H:%M:%SZ', 'now')), "
                    "('created_by', ?)",
                    (f"pavedem {__version__}",),
                )
            con.execute(f"PRAGMA user_version = {target}")
            con.execute("COMMIT")
        except BaseException as exc:
            con.execute("ROLLBACK")
            if isinstance(exc, sqlite3.Error):
                raise DatabaseError(
                    f"migrating the database to schema version {target} failed ({exc}); it was left at "
                    f"version {target - 1}, unchanged. Please report this with `pavedem db check` output"
                ) from None
            raise
    con.execute("PRAGMA journal_mode = WAL")


def preflight(path: str | Path, *, write: bool) -> None:
    """Check, before any expensive work, that ``path`` can be used as a database; changes nothing on disk.

    An existing file is opened (read-only unless ``write``) and its header, schema version and -- for
    ``write`` -- writability checked; a missing file is fine for ``write`` when its folder can be written
    (it is created later), an error otherwise. Raises :class:`DatabaseError` with the usual messages.
    """
    path = Path(path)
    if path.is_dir():
        raise DatabaseError(f"{path} is a folder; give the database FILE (e.g. {path / 'aggregates.sqlite'})")
    if not path.exists():
        if not write:
            raise DatabaseError(f"{path} does not exist; create it with `pavedem db init {path}`")
        from pavedem.staging import check_output_file

        check_output_file(path, option="database")
        return
    con = connect(path, readonly=True)
    con.close()
    if write and not _writable(path):
        raise _read_only_error(path)


def init_db(path: str | Path) -> int:
    """Create a database (or migrate an older one) and return its schema version.

    Parameters
    ----------
    path : str or Path
        The database file; its folder is created if needed.

    Returns
    -------
    int
        The schema version, :data:`SCHEMA_VERSION`.
    """
    con = connect(path, create=True)
    try:
        return int(con.execute("PRAGMA user_version").fetchone()[0])
    finally:
        con.close()
