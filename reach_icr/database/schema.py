"""The SQLite schema of a grasp database, and opening a file for reading or writing."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from ..errors import (
    DatabaseError,
)

SCHEMA_VERSION = 1


SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS objects (
    object_hash TEXT PRIMARY KEY,
    name TEXT NOT NULL,
    path TEXT NOT NULL,
    n_points INTEGER
) WITHOUT ROWID;
CREATE INDEX IF NOT EXISTS objects_name ON objects (name);
CREATE TABLE IF NOT EXISTS hands (
    hand_key TEXT PRIMARY KEY,
    name TEXT NOT NULL,
    description_sha256 TEXT NOT NULL,
    urdf_sha256 TEXT NOT NULL,
    description_path TEXT NOT NULL,
    urdf_path TEXT NOT NULL,
    description TEXT NOT NULL
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY,
    object_hash TEXT NOT NULL REFERENCES objects (object_hash),
    hand_key TEXT NOT NULL REFERENCES hands (hand_key),
    param_hash TEXT NOT NULL,
    parameters TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    error TEXT,
    n_results INTEGER NOT NULL,
    counts TEXT,
    extra TEXT,
    software_version TEXT NOT NULL,
    timing TEXT,
    started_at REAL,
    finished_at REAL,
    duration_s REAL,
    worker TEXT,
    UNIQUE (object_hash, hand_key, param_hash)
) WITHOUT ROWID;
CREATE INDEX IF NOT EXISTS runs_hand ON runs (hand_key, status);
CREATE TABLE IF NOT EXISTS results (
    run_id TEXT NOT NULL REFERENCES runs (run_id) ON DELETE CASCADE,
    rank INTEGER NOT NULL,
    px REAL NOT NULL, py REAL NOT NULL, pz REAL NOT NULL,
    qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL, qw REAL NOT NULL,
    grasp TEXT NOT NULL,
    q0 REAL NOT NULL,
    volume NUMERIC NOT NULL,
    extra TEXT,
    PRIMARY KEY (run_id, rank)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS regions (
    run_id TEXT NOT NULL,
    rank INTEGER NOT NULL,
    finger INTEGER NOT NULL,
    name TEXT NOT NULL,
    tip_frame TEXT,
    tip_radius REAL,
    joint_names TEXT,
    indices BLOB NOT NULL, indices_dtype TEXT NOT NULL, indices_shape TEXT NOT NULL,
    configurations BLOB, configurations_dtype TEXT, configurations_shape TEXT,
    initial_configuration BLOB, initial_dtype TEXT, initial_shape TEXT,
    extra TEXT,
    PRIMARY KEY (run_id, rank, finger),
    FOREIGN KEY (run_id, rank) REFERENCES results (run_id, rank) ON DELETE CASCADE
) WITHOUT ROWID;
"""


#: Columns that hold timings or worker identity: they differ between two builds of the same
#: inputs. Everything else is content.
TIMING_COLUMNS = {"runs": ("timing", "started_at", "finished_at", "duration_s", "worker")}


def _uri(path: Path, query: str) -> str:
    from urllib.parse import quote

    return f"file:{quote(str(Path(path).resolve()))}?{query}"


def _connect_readonly(path: Path) -> sqlite3.Connection:
    """A read-only connection; on read-only storage (WAL needs a writable ``-shm`` beside the
    file) an immutable one, unless un-checkpointed writes sit in the ``-wal`` file."""
    con = sqlite3.connect(_uri(path, "mode=ro"), uri=True, isolation_level=None, timeout=30)
    try:
        con.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
        return con
    except sqlite3.OperationalError as exc:
        con.close()
        first = exc
    wal = Path(str(path) + "-wal")
    if wal.exists() and wal.stat().st_size > 0:
        raise DatabaseError(
            f"cannot read '{path}': it is on read-only storage ({first}) and its last writes are still "
            f"in '{wal.name}'; copy the database with its -wal file to writable storage and read it there"
        )
    con = sqlite3.connect(_uri(path, "immutable=1"), uri=True, isolation_level=None, timeout=30)
    con.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
    return con


def _connect(path: Path, readonly: bool = False) -> sqlite3.Connection:
    try:
        if readonly:
            con = _connect_readonly(path)
        else:
            con = sqlite3.connect(str(path), isolation_level=None, timeout=30)
        con.execute("PRAGMA foreign_keys = ON")
        con.execute("PRAGMA busy_timeout = 30000")
        if not readonly:
            mode = con.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise DatabaseError(f"cannot put '{path}' in WAL mode (got '{mode}')")
            con.execute("PRAGMA synchronous = NORMAL")
        return con
    except sqlite3.DatabaseError as exc:
        raise DatabaseError(f"'{path}' is not a usable SQLite database: {exc}") from None


_OUR_TABLES = ("meta", "objects", "hands", "runs", "results", "regions")


def _check_build_target(path: Path) -> None:
    """Refuse, before anything is written, a build into a file that is not ours.

    Raises:
        DatabaseError: ``path`` is a folder, not an SQLite file, an SQLite file without the
            reach-icr tables, or one that cannot be opened.
    """
    if path.is_dir():
        raise DatabaseError(f"'{path}' is a folder; give a database file path (e.g. {path / 'grasps.db'})")
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb") as fh:
        header = fh.read(16)
    if header != b"SQLite format 3\x00":
        raise DatabaseError(f"'{path}' exists and is not an SQLite database; build into a new file "
                            "(nothing was changed)")
    try:
        con = _connect_readonly(path)
        try:
            tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        raise DatabaseError(f"'{path}' cannot be opened as a database: {exc}") from None
    if not tables:
        return  # an empty SQLite file: ours to initialise
    if "meta" not in tables or not tables <= set(_OUR_TABLES):
        shown = ", ".join(sorted(tables)[:6])
        raise DatabaseError(
            f"'{path}' is an SQLite database but not a reach-icr grasp database (its tables: {shown}); "
            "build into a new file (nothing was changed)"
        )


def _init_schema(con: sqlite3.Connection, path: Path) -> None:
    try:
        con.executescript(SCHEMA)
        row = con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        if row is None:
            con.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        elif int(row[0]) != SCHEMA_VERSION:
            raise DatabaseError(
                f"'{path}' has schema version {row[0]}, this reach-icr writes {SCHEMA_VERSION}; "
                "build into a new file"
            )
    except sqlite3.DatabaseError as exc:
        raise DatabaseError(f"'{path}' is not a reach-icr grasp database: {exc}") from None


def content_rows(path, timing: bool = False) -> dict:
    """Every row of every table, sorted, for comparing two databases.

    Args:
        path: the database file.
        timing: keep the timing columns (:data:`TIMING_COLUMNS`); by default they are left out,
            so two builds of the same inputs compare equal.

    Returns:
        ``{table: sorted list of row tuples}``.
    """
    con = _connect(Path(path), readonly=True)
    try:
        out = {}
        for table in ("meta", "objects", "hands", "runs", "results", "regions"):
            cols = [r[1] for r in con.execute(f"PRAGMA table_info({table})")]
            if not timing:
                cols = [c for c in cols if c not in TIMING_COLUMNS.get(table, ())]
            rows = con.execute(f"SELECT {', '.join(cols)} FROM {table}").fetchall()
            out[table] = sorted(rows, key=repr)
        return out
    finally:
        con.close()
