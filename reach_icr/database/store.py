"""Offline grasp databases: batch planning into SQLite, resumable, parallel.

A grasp database holds, for many objects and one or more hands, the ranked results of
:func:`reach_icr.planning.planner.plan`. It is built once, offline (:func:`build`, ``reach-icr db build``),
and queried at run time (:func:`open_database`, ``reach-icr db query``).

Storage
-------
One SQLite file through the standard library, in WAL mode (readers never block the writer).
Every table is keyed by content, never by insertion order, so two builds of the same inputs give
the same rows whatever order their runs finished in:

``meta(key, value)``
    ``schema_version``.
``objects(object_hash, name, path, n_points)``
    ``object_hash``: SHA-256 of the mesh file's bytes. ``name``: the file stem; ``path``: the
    file as first given; ``n_points``: points of the surface model (``NULL`` when the mesh could
    not be loaded).
``hands(hand_key, name, description_sha256, urdf_sha256, description_path, urdf_path, description)``
    ``hand_key``: SHA-256 of ``"<description sha256>:<urdf sha256>"``; ``description``: the
    TOML text.
``runs(run_id, object_hash, hand_key, param_hash, parameters, status, error, n_results, counts,
extra, software_version, timing, started_at, finished_at, duration_s, worker)``
    One row per (object, hand, parameters). ``parameters``: canonical JSON of every
    :func:`~reach_icr.planning.planner.plan` keyword (defaults filled in); ``param_hash``: its SHA-256;
    ``run_id``: SHA-256 of ``"<object_hash>:<hand_key>:<param_hash>"``. ``status`` is ``done``
    or ``failed``; ``error`` the reason of a failed run (a broken mesh, no force-closure grasp,
    ...). ``counts``: JSON counts of the planner (candidates, IK calls, collision checks);
    ``extra``: JSON of the other top-level keys of the planner output and of the warnings the
    run raised. Timing fields (differ between two builds of the same inputs): ``timing`` (the
    planner's ``timing_s`` JSON), ``started_at``/``finished_at`` (Unix time [s]),
    ``duration_s`` [s] and ``worker`` (``host:pid``).
``results(run_id, rank, px, py, pz, qx, qy, qz, qw, grasp, q0, volume, extra)``
    One row per ranked palm pose: ``rank`` from 1 (best); palm position ``p*`` [m] and orientation
    quaternion ``q*`` (x, y, z, w) in the object frame; ``grasp``: JSON point indices; ``q0``:
    quality of the initial grasp; ``volume``: product of the region sizes; ``extra``: JSON of
    the result's other keys.
``regions(run_id, rank, finger, name, tip_frame, tip_radius, joint_names, indices,
indices_dtype, indices_shape, configurations, configurations_dtype, configurations_shape,
initial_configuration, initial_dtype, initial_shape, extra)``
    One row per finger of a result: ``indices`` the region's point indices, ``configurations``
    one joint vector per region point ``(n, k)`` [rad or m], ``initial_configuration`` ``(k,)``;
    each a raw little-endian numpy buffer with its dtype string (``<u2``, ``<f8``...) and JSON
    shape. No pickle: ``numpy.frombuffer(blob, dtype).reshape(shape)`` reads one back.

Writing
-------
Workers (a local process pool, or a Dask cluster) only compute; the calling process is the single
writer, and it writes each run (its object and hand rows, the run, its results and regions) in
one ``BEGIN IMMEDIATE ... COMMIT`` transaction. A kill at any moment loses at most the runs in
flight, which the next build of the same command recomputes; nothing is half-written. A build
holds an exclusive lock on ``<database>.lock`` for its whole duration: a second build of the same
file refuses with :class:`DatabaseBusyError` (or waits, with ``wait=True``).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import socket
import sqlite3
import tempfile
import time
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import (
    DatabaseBusyError,
    DatabaseError,
    InvalidParameterError,
    MeshLoadError,
    NotInDatabaseError,
    ReachICRError,
)
from ..settings import PlanSettings, setting_info

__all__ = [
    "MESH_SUFFIXES",
    "SCHEMA",
    "SCHEMA_VERSION",
    "BuildReport",
    "DatabaseBusyError",
    "DatabaseError",
    "DatabaseStats",
    "GraspDatabase",
    "HandRecord",
    "NotInDatabaseError",
    "ObjectRecord",
    "RunRecord",
    "StoredPlan",
    "build",
    "collect_mesh_paths",
    "content_rows",
    "open_database",
    "plan_parameters",
    "run_job",
]

SCHEMA_VERSION = 1

#: File suffixes taken as meshes when a folder is searched (case-insensitive).
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".glb", ".gltf")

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


# ---------------------------------------------------------------------------------------------
# records
@dataclass(frozen=True)
class ObjectRecord:
    """One row of ``objects``."""

    object_hash: str
    """SHA-256 of the mesh file's bytes (hex)."""
    name: str
    """Object name (the mesh file's stem)."""
    path: str
    """Mesh file as first given to a build."""
    n_points: int | None
    """Points of the surface model; ``None`` when the mesh could not be loaded."""


@dataclass(frozen=True)
class HandRecord:
    """One row of ``hands``."""

    hand_key: str
    """SHA-256 of ``"<description_sha256>:<urdf_sha256>"`` (hex)."""
    name: str
    """Hand name."""
    description_sha256: str
    """SHA-256 of the TOML description's bytes."""
    urdf_sha256: str
    """SHA-256 of the URDF's bytes."""
    description_path: str
    """The TOML description file at build time."""
    urdf_path: str
    """The URDF file at build time."""


@dataclass(frozen=True)
class RunRecord:
    """One row of ``runs`` (one object, hand and parameter set)."""

    run_id: str
    """SHA-256 of ``"<object_hash>:<hand_key>:<param_hash>"``."""
    object: ObjectRecord
    """The object."""
    hand: HandRecord
    """The hand."""
    param_hash: str
    """SHA-256 of :attr:`parameters` as canonical JSON."""
    parameters: dict
    """Every keyword of :func:`reach_icr.planning.planner.plan` the run used."""
    status: str
    """``"done"`` or ``"failed"``."""
    error: str | None
    """Why a failed run failed; ``None`` for a done run."""
    n_results: int
    """Number of stored results (ranked palm poses)."""
    software_version: str
    """reach-icr version that computed the run."""
    duration_s: float | None
    """Wall time of the run on its worker [s]."""
    finished_at: float | None
    """When the run finished (Unix time) [s]."""


@dataclass(frozen=True)
class StoredPlan:
    """A stored run in the planner's output shape. One result type of :meth:`GraspDatabase.query`
    and of :meth:`GraspDatabase.iter_plans`."""

    run: RunRecord
    """Which run it is, and its status."""
    data: dict
    """The run's output in the JSON shape of ``reach-icr plan`` (``object``, ``hand``,
    ``results`` by rank, ``timing_s``, ``counts``, and ``reason`` for a failed run)."""

    @property
    def results(self) -> list:
        """The ranked results as dictionaries (``data["results"]``)."""
        return self.data["results"]

    def to_dict(self) -> dict:
        """The ``reach-icr plan`` JSON, with a ``database`` entry describing the run."""
        out = dict(self.data)
        r = self.run
        out["database"] = {
            "run_id": r.run_id, "object_hash": r.object.object_hash, "hand_key": r.hand.hand_key,
            "param_hash": r.param_hash, "parameters": r.parameters, "status": r.status,
            "software_version": r.software_version,
        }
        return out

    def to_plan_result(self):
        """The run as a :class:`reach_icr.planning.planner.PlanResult` (via ``PlanResult.from_dict``)."""
        from ..planning.planner import PlanResult

        return PlanResult.from_dict(self.data)


@dataclass(frozen=True)
class DatabaseStats:
    """Summary of a database. Result of :meth:`GraspDatabase.stats`."""

    n_objects: int
    """Objects stored."""
    n_hands: int
    """Hands stored."""
    n_results: int
    """Results (ranked palm poses) stored."""
    by_status: dict
    """``{status: runs}``."""
    by_hand: dict
    """``{hand name: {status: runs}}``."""
    duration_percentiles_s: dict
    """``{"p50": s, "p90": s, "p99": s, "max": s, "mean": s}`` of run wall times [s] (empty
    when there are no runs)."""
    duration_percentiles_by_hand_s: dict
    """The same per hand name [s]."""
    errors: dict
    """``{reason (first 80 characters): runs}`` of failed runs, most frequent first."""

    def to_dict(self) -> dict:
        """JSON-ready copy."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def format(self) -> str:
        """Human-readable text (what ``reach-icr db stats`` prints)."""
        total = sum(self.by_status.values())
        lines = [
            f"{self.n_objects} objects, {self.n_hands} hands, {total} runs, "
            f"{self.n_results} results",
            "runs by status: " + (", ".join(f"{k} {v}" for k, v in sorted(self.by_status.items()))
                                   or "none"),
        ]
        for hand, st in sorted(self.by_hand.items()):
            lines.append(f"  {hand}: " + ", ".join(f"{k} {v}" for k, v in sorted(st.items())))
        if self.duration_percentiles_s:
            lines.append("run time [s]: " + _fmt_pct(self.duration_percentiles_s))
            for hand, pct in sorted(self.duration_percentiles_by_hand_s.items()):
                lines.append(f"  {hand}: " + _fmt_pct(pct))
        if self.errors:
            lines.append("failures:")
            lines += [f"  {n} x {why}" for why, n in self.errors.items()]
        return "\n".join(lines)


def _fmt_pct(p: dict) -> str:
    return ", ".join(f"{k} {p[k]:.3g}" for k in ("p50", "p90", "p99", "max", "mean"))


@dataclass(frozen=True)
class BuildReport:
    """What a build did. Result of :func:`build`."""

    path: Path
    """The database file."""
    n_jobs: int
    """Distinct (object, hand, parameters) runs asked for."""
    n_skipped: int
    """Runs already in the database and not recomputed."""
    n_done: int
    """Runs computed now that found results."""
    n_failed: int
    """Runs computed now that failed (their reasons are in the database)."""
    elapsed_s: float
    """Wall time of the build [s]."""
    workers: int | None
    """Local pool processes; ``None`` on a Dask cluster."""
    scheduler: str | None
    """Dask scheduler address, or ``None`` for the local pool."""
    runs_per_minute: float
    """Computed runs per minute of wall time [1/min]."""
    failures: tuple = field(default_factory=tuple)
    """``(object name, hand name, reason)`` of each run that failed now."""

    def to_dict(self) -> dict:
        """JSON-ready copy."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["path"] = str(self.path)
        d["failures"] = [list(f) for f in self.failures]
        return d


# ---------------------------------------------------------------------------------------------
# small helpers
def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, Path):
        return str(v)
    return v


def _dumps(v) -> str:
    return json.dumps(_jsonable(v), sort_keys=True, separators=(",", ":"), allow_nan=True)


def _dumps_or_none(v) -> str | None:
    return None if not v else _dumps(v)


def _loads(text):
    return None if text is None else json.loads(text)


def _int_dtype(a: np.ndarray) -> np.dtype:
    if a.size == 0 or (a.min() >= 0 and a.max() < 2**16):
        return np.dtype("<u2")
    if a.min() >= 0 and a.max() < 2**32:
        return np.dtype("<u4")
    return np.dtype("<i8")


def _pack(values, dtype) -> tuple[bytes, str, str]:
    """Array -> (raw little-endian bytes, dtype string, JSON shape)."""
    a = np.ascontiguousarray(np.asarray(values, dtype=dtype))
    return a.tobytes(), a.dtype.str, json.dumps(list(a.shape))


def _pack_indices(values) -> tuple[bytes, str, str]:
    a = np.asarray(values, dtype=np.int64).reshape(-1)
    return _pack(a, _int_dtype(a))


def _unpack(blob, dtype, shape) -> np.ndarray | None:
    if blob is None:
        return None
    return np.frombuffer(blob, dtype=np.dtype(dtype)).reshape(json.loads(shape))


def _software_version() -> str:
    from .. import __version__

    return __version__


# ---------------------------------------------------------------------------------------------
# inputs
def collect_mesh_paths(specs: Iterable) -> list[Path]:
    """Mesh files from files, folders (searched recursively) and list files.

    A path with a mesh suffix (:data:`MESH_SUFFIXES`) is a mesh; a folder contributes every
    mesh file below it (sorted); any other file is a list: one path per line, relative to the
    list's folder, blank lines and ``#`` comments ignored. Duplicates are dropped, the first
    occurrence's order is kept.

    Raises:
        MeshLoadError: a named path does not exist (the message lists the missing ones).
    """
    out: list[Path] = []
    seen: set[Path] = set()
    missing: list[str] = []

    def add(p: Path) -> None:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            out.append(p)

    def visit(p: Path, from_list: bool) -> None:
        if p.is_dir():
            for q in sorted(p.rglob("*")):
                if q.is_file() and q.suffix.lower() in MESH_SUFFIXES:
                    add(q)
        elif not p.exists():
            missing.append(str(p))
        elif p.suffix.lower() in MESH_SUFFIXES or from_list:
            add(p)
        else:
            try:
                text = p.read_text()
            except (OSError, UnicodeDecodeError) as exc:
                raise MeshLoadError(
                    f"'{p}' has no mesh suffix ({', '.join(MESH_SUFFIXES)}) and is not a "
                    f"readable text list of mesh files: {exc}"
                ) from None
            for line in text.splitlines():
                line = line.split("#", 1)[0].strip()
                if line:
                    q = Path(line)
                    visit(q if q.is_absolute() else p.parent / q, True)

    for s in specs:
        visit(Path(s), False)
    if missing:
        shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        raise MeshLoadError(f"no such mesh file or folder: {shown}; fix the --objects list")
    return out


#: Settings hashed whatever their value: the ``plan()`` keywords hashed before the settings object
#: existed. Any other setting enters the hash only when it differs from its default, so runs stored
#: before a setting existed keep their hash.
HASHED_ALWAYS = (
    "fingers", "object_scale", "mu", "edges", "layers", "normal_ray", "alpha", "test", "extend", "top", "seed",
    "score", "directions", "standoffs", "rolls", "pose_budget", "probe_poses", "probe_points", "restarts",
    "grasp_tries", "ik_seeds", "workspace_samples", "check_size",
)


def plan_parameters(**options) -> dict:
    """The planner settings of a run (:class:`~reach_icr.settings.PlanSettings`, by flat key), the given
    ``options`` over the defaults, validated, in the canonical form a run's ``param_hash`` hashes.

    The canonical form holds the settings of :data:`HASHED_ALWAYS` and every other setting that
    differs from its default; the contact model is left out for point contacts and has
    ``mu_torsion`` filled in for soft ones (so stored point runs keep their hash).

    Raises:
        InvalidParameterError: an option that is not a planner setting, or a bad value.
    """
    known = setting_info()
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise InvalidParameterError(
            f"unknown planner option(s): {', '.join(unknown)}; plan() takes: {', '.join(sorted(known))}"
        )
    settings = PlanSettings.from_dict(options)
    flat = _jsonable(settings.to_dict())
    out = {k: v for k, v in flat.items() if k in HASHED_ALWAYS or v != known[k]["default"]}
    out.pop("contact", None)
    out.pop("mu_torsion", None)
    if settings.contact.kind != "point":
        out["contact"], out["mu_torsion"] = settings.contact.kind, settings.contact.resolved_mu_torsion
    _dumps(out)
    return out


# ---------------------------------------------------------------------------------------------
# the worker side (runs in pool processes or on Dask workers)
_HANDS: dict = {}


def _worker_hand(spec: str, fingers):
    key = (spec, tuple(fingers) if fingers else None)
    if key not in _HANDS:
        from ..hand.model import load_hand

        _HANDS[key] = load_hand(spec, fingers=fingers)
    return _HANDS[key]


def run_job(job: dict) -> dict:
    """Compute one run; what a worker executes. Never raises for a bad input.

    Args:
        job: ``run_id``, ``object_hash``, ``name``, ``suffix``, ``mesh`` (the file's bytes),
            ``hand`` (name or description path), ``urdf_sha256`` (checked on the worker) and
            ``params`` (from :func:`plan_parameters`).

    Returns:
        ``run_id``, ``status``, ``error``, ``n_points``, ``output`` (``PlanResult.to_dict()``
        or ``None``), ``warnings``, ``started_at``, ``finished_at``, ``duration_s``, ``worker``.
    """
    started = time.time()
    t0 = time.perf_counter()
    out = {"run_id": job["run_id"], "status": "failed", "error": None, "n_points": None,
           "output": None, "warnings": []}
    tmp_path = ""

    def clean(text: str) -> str:  # messages name the given file, not the worker's copy
        text = " ".join(str(text).split())
        return text.replace(tmp_path, job["path"]) if tmp_path else text

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            from ..geometry.objects import load_mesh
            from ..planning.planner import plan

            with tempfile.TemporaryDirectory(prefix="reach-icr-db-") as tmp:
                path = Path(tmp) / f"mesh{job['suffix']}"
                tmp_path = str(path)
                path.write_bytes(job["mesh"])
                obj = load_mesh(path, name=job["name"])
            out["n_points"] = int(obj.n_points)
            params = dict(job["params"])
            fingers = params.pop("fingers", None)
            hand = _worker_hand(job["hand"], fingers)
            if hand.urdf_sha256 != job["urdf_sha256"]:
                raise DatabaseError(
                    f"hand '{job['hand']}' on worker {socket.gethostname()} has another URDF "
                    "than the build's; install the same hand files on every worker"
                )
            res = plan(obj, hand, **params)  # the cached hand has the finger subset
            d = _jsonable(res.to_dict())
            out["output"] = d
            if d.get("results"):
                out["status"] = "done"
            else:
                out["error"] = d.get("reason") or "no force-closure grasp found"
        except ReachICRError as exc:
            out["error"] = f"{type(exc).__name__}: {clean(exc)}"
        except Exception as exc:  # a bug: record it, keep the batch going
            out["error"] = f"internal error {type(exc).__name__}: {clean(exc)}"
    seen = []
    for w in caught:
        msg = f"{w.category.__name__}: {clean(w.message)}"
        if msg not in seen:
            seen.append(msg)
    out["warnings"] = seen
    out["started_at"] = started
    out["finished_at"] = time.time()
    out["duration_s"] = time.perf_counter() - t0
    out["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return out


# ---------------------------------------------------------------------------------------------
# connection, lock, writer
def _connect(path: Path, readonly: bool = False) -> sqlite3.Connection:
    try:
        if readonly:
            con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, isolation_level=None, timeout=30)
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


class _BuildLock:
    """Exclusive advisory lock on ``<db>.lock`` for the duration of a build."""

    def __init__(self, db_path: Path, wait: bool):
        self.path = db_path.with_name(db_path.name + ".lock")
        self.wait = wait
        self.fh = None

    def __enter__(self):
        self.fh = open(self.path, "a+")
        try:
            import fcntl

            flags = fcntl.LOCK_EX | (0 if self.wait else fcntl.LOCK_NB)
            try:
                fcntl.flock(self.fh.fileno(), flags)
            except BlockingIOError:
                self.fh.seek(0)
                holder = self.fh.read().strip() or "unknown process"
                self.fh.close()
                raise DatabaseBusyError(
                    f"'{self.path.name[:-5]}' is being written by another build ({holder}); wait "
                    "for it to finish, or pass --wait (wait=True) to queue behind it"
                ) from None
        except ImportError:  # pragma: no cover - not POSIX
            import msvcrt

            while True:
                try:
                    msvcrt.locking(self.fh.fileno(), msvcrt.LK_NBLCK, 1)
                    break
                except OSError:
                    if not self.wait:
                        self.fh.close()
                        raise DatabaseBusyError(
                            f"'{self.path.name[:-5]}' is being written by another build; wait "
                            "for it to finish, or pass --wait"
                        ) from None
                    time.sleep(0.5)
        self.fh.seek(0)
        self.fh.truncate()
        self.fh.write(f"pid {os.getpid()} on {socket.gethostname()}, since "
                      f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        self.fh.flush()
        return self

    def __exit__(self, *exc):
        if self.fh is not None:
            with contextlib.suppress(OSError):
                self.fh.seek(0)
                self.fh.truncate()
            self.fh.close()  # releases the lock
        return False


def _result_rows(run_id: str, output: dict):
    """Rows of ``results`` and ``regions`` for one planner output."""
    res_rows, reg_rows = [], []
    for i_res, r in enumerate(output.get("results") or []):
        r = dict(r)
        rank = r.pop("rank", i_res + 1)
        if rank != i_res + 1:
            r["rank_given"] = rank  # keep an unusual numbering as given
            rank = i_res + 1
        pose = r.pop("palm_pose")
        pos = [float(x) for x in pose["position"]]
        quat = [float(x) for x in pose["quaternion_xyzw"]]
        pose_extra = {k: v for k, v in pose.items() if k not in ("position", "quaternion_xyzw")}
        grasp = r.pop("grasp")
        q0 = float(r.pop("quality"))
        volume = r.pop("volume")
        fingers = r.pop("fingers", None) or []
        regions = r.pop("regions", None)
        if regions is not None and [list(f.get("region", [])) for f in fingers] != [list(x) for x in regions]:
            r["regions"] = regions  # not the fingers' regions: keep as given
        elif regions is None:
            r["regions_absent"] = True
        if pose_extra:
            r["palm_pose_extra"] = pose_extra
        if isinstance(volume, float) and volume.is_integer() and abs(volume) < 2**62:
            r["volume_float"] = True
            volume = int(volume)
        if isinstance(volume, int) and abs(volume) >= 2**63:
            r["volume_big"] = str(volume)
            volume = float(volume)
        res_rows.append((run_id, rank, *pos, *quat, _dumps(grasp), q0, volume, _dumps_or_none(r)))
        for i, f in enumerate(fingers):
            f = dict(f)
            name = f.pop("name")
            tip_frame = f.pop("tip_frame", None)
            tip_radius = f.pop("tip_radius", None)
            joint_names = f.pop("joint_names", None)
            region = f.pop("region", [])
            ind = _pack_indices(region)
            conf = f.pop("configurations", None)
            init = f.pop("initial_configuration", None)
            if conf is not None:
                k = len(joint_names) if joint_names is not None else (len(conf[0]) if conf else 0)
                cb = _pack(np.asarray(conf, dtype=float).reshape(len(conf), k), "<f8")
            else:
                cb = (None, None, None)
            ib = _pack(np.asarray(init, dtype=float).reshape(-1), "<f8") if init is not None else (None, None, None)
            reg_rows.append((
                run_id, rank, i, name, tip_frame, tip_radius,
                None if joint_names is None else _dumps(joint_names),
                *ind, *cb, *ib, _dumps_or_none(f),
            ))
    return res_rows, reg_rows


_RUN_TOP_KEYS = ("object", "hand", "results", "timing_s", "counts", "reason")


class _Writer:
    """The single writer: one transaction per run."""

    def __init__(self, con: sqlite3.Connection, version: str):
        self.con = con
        self.version = version

    def write(self, job: dict, hand_row: tuple, res: dict) -> None:
        output = res.get("output") or {}
        res_rows, reg_rows = _result_rows(job["run_id"], output) if res["status"] == "done" else ([], [])
        extra = {k: v for k, v in output.items() if k not in _RUN_TOP_KEYS}
        if res["status"] != "done" and output.get("results") == []:
            extra["empty_output"] = True  # the planner answered, with an empty result
        for k, stored in (("object", job["name"]), ("hand", job["hand_name"])):
            if k in output and output[k] != stored:
                extra.setdefault("names", {})[k] = output[k]
        if res["status"] == "done" and "reason" in output:
            extra["reason"] = output["reason"]
        if res.get("warnings"):
            extra["warnings"] = res["warnings"]
        con = self.con
        con.execute("BEGIN IMMEDIATE")
        try:
            con.execute(
                "INSERT INTO objects (object_hash, name, path, n_points) VALUES (?, ?, ?, ?) "
                "ON CONFLICT (object_hash) DO UPDATE SET n_points = COALESCE(objects.n_points, "
                "excluded.n_points)",
                (job["object_hash"], job["name"], job["path"], res.get("n_points")),
            )
            con.execute("INSERT OR IGNORE INTO hands VALUES (?, ?, ?, ?, ?, ?, ?)", hand_row)
            con.execute("DELETE FROM runs WHERE run_id = ?", (job["run_id"],))
            con.execute(
                "INSERT INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    job["run_id"], job["object_hash"], job["hand_key"], job["param_hash"],
                    job["parameters_json"], res["status"], res.get("error"), len(res_rows),
                    _dumps_or_none(output.get("counts")), _dumps_or_none(extra), self.version,
                    _dumps_or_none(output.get("timing_s")), res.get("started_at"),
                    res.get("finished_at"), res.get("duration_s"), res.get("worker"),
                ),
            )
            con.executemany("INSERT INTO results VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)", res_rows)
            con.executemany(
                "INSERT INTO regions VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)", reg_rows
            )
            con.execute("COMMIT")
        except BaseException:
            with contextlib.suppress(sqlite3.Error):
                con.execute("ROLLBACK")
            raise


# ---------------------------------------------------------------------------------------------
# progress
class _Progress:
    """A one-line progress bar on a stream: done, failed, remaining, rate and ETA."""

    def __init__(self, stream, total: int, skipped: int):
        self.stream = stream
        self.total = total
        self.skipped = skipped
        self.done = 0
        self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = bool(stream is not None and hasattr(stream, "isatty") and stream.isatty())
        self.last = 0.0

    def update(self, status: str | None = None, label: str = "") -> None:
        if status == "done":
            self.done += 1
        elif status == "failed":
            self.failed += 1
        if self.stream is None:
            return
        n = self.done + self.failed
        left = self.total - n
        el = time.perf_counter() - self.t0
        rate = n / el * 60 if n and el > 0 else 0.0
        eta = _fmt_duration(left / (n / el)) if n and el > 0 else "--"
        width = 24
        frac = (n / self.total) if self.total else 1.0
        filled = round(width * frac)
        bar = "#" * filled + "-" * (width - filled)
        line = (f"db build [{bar}] {n}/{self.total}: done {self.done}, failed {self.failed}, "
                f"remaining {left}" + (f" (skipped {self.skipped})" if self.skipped else "")
                + f", {rate:.1f}/min, ETA {eta}")
        if self.tty:
            now = time.perf_counter()
            if status is None or left == 0 or now - self.last > 0.1:
                self.stream.write("\r" + line + "\x1b[K")
                self.stream.flush()
                self.last = now
        elif status is not None or n == 0:
            self.stream.write(line + (f"  {label}" if label else "") + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _fmt_duration(s: float) -> str:
    s = round(s)
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


# ---------------------------------------------------------------------------------------------
# executors
def _local_pool(workers: int):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    methods = mp.get_all_start_methods()
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["reach_icr.database.store", "reach_icr.planning.planner"])
    else:  # pragma: no cover - Windows
        ctx = mp.get_context("spawn")
    # one BLAS thread per worker process: the workers already fill the cores
    saved = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    for k, v in saved.items():
        if v is None:
            os.environ[k] = "1"
    try:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        # start the processes now, while the environment says one thread
        list(pool.map(_noop, range(workers)))
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
    return pool


def _noop(i):
    return i


def _worker_init() -> None:
    """Pool workers leave Ctrl-C to the writer, which shuts them down."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _iter_local(jobs: Iterator[dict], workers: int) -> Iterator[tuple[dict, dict]]:
    """(job, result) pairs as they complete on a local process pool."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    window = 2 * workers
    pool = _local_pool(workers)
    pending: dict = {}
    attempts: dict = {}
    retry_queue: list[dict] = []
    try:
        jobs = iter(jobs)
        exhausted = False
        while True:
            while len(pending) < window and not (exhausted and not retry_queue):
                job = retry_queue.pop() if retry_queue else next(jobs, None)
                if job is None:
                    exhausted = True
                    continue
                pending[pool.submit(run_job, job)] = job
            if not pending:
                break
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken = False
            for fut in finished:
                job = pending.pop(fut)
                try:
                    res = fut.result()
                except BrokenProcessPool:
                    broken = True
                    n = attempts[job["run_id"]] = attempts.get(job["run_id"], 0) + 1
                    if n >= 2:
                        yield job, _failed(job, "a worker process died while computing this run")
                    else:
                        retry_queue.append(job)
                    continue
                yield job, res
            if broken:
                retry_queue.extend(pending.values())
                pending.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                pool = _local_pool(workers)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _iter_dask(jobs: Iterator[dict], scheduler) -> Iterator[tuple[dict, dict]]:
    """(job, result) pairs as they complete on a Dask distributed cluster."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        from ..errors import MissingDependencyError

        raise MissingDependencyError(
            "--scheduler needs Dask distributed: pip install 'reach-icr[dask]'"
        ) from None
    own = isinstance(scheduler, str)
    try:
        client = Client(scheduler, timeout=30) if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise DatabaseError(f"cannot reach the Dask scheduler at '{scheduler}': {exc}") from None
    try:
        n_threads = max(1, sum(client.nthreads().values()))
        window = 2 * n_threads + 2
        jobs = iter(jobs)
        by_key: dict = {}

        def submit():
            job = next(jobs, None)
            if job is None:
                return None
            fut = client.submit(run_job, job, pure=False)
            by_key[fut.key] = job
            return fut

        first = [f for f in (submit() for _ in range(window)) if f is not None]
        if not first:
            return
        ac = as_completed(first)
        for fut in ac:
            job = by_key.pop(fut.key)
            try:
                res = fut.result()
            except Exception as exc:  # KilledWorker, a worker lost...
                res = _failed(job, f"Dask task failed: {type(exc).__name__}: {exc}")
            fut.release()
            yield job, res
            nxt = submit()
            if nxt is not None:
                ac.add(nxt)
    finally:
        if own:
            client.close()


def _failed(job: dict, why: str) -> dict:
    return {"run_id": job["run_id"], "status": "failed", "error": why, "n_points": None,
            "output": None, "warnings": [], "started_at": None, "finished_at": time.time(),
            "duration_s": None, "worker": None}


# ---------------------------------------------------------------------------------------------
# build
def _hand_info(spec: str, fingers) -> tuple:
    """(hand name, hand row) of a hand spec, loaded in this process (checks it up front)."""
    from ..hand.model import load_hand

    hand = load_hand(spec, fingers=fingers)
    desc_bytes = Path(hand.description_path).read_bytes()
    desc_sha = hashlib.sha256(desc_bytes).hexdigest()
    key = _sha256_text(f"{desc_sha}:{hand.urdf_sha256}")
    row = (key, hand.name, desc_sha, hand.urdf_sha256, str(hand.description_path),
           str(hand.urdf_path), desc_bytes.decode("utf-8", errors="replace"))
    return hand, row


def build(
    objects: Iterable,
    hands,
    out,
    *,
    workers: int | None = None,
    scheduler=None,
    retry: bool = False,
    wait: bool = False,
    progress=None,
    **plan_options,
) -> BuildReport:
    """Plan every (object, hand) pair into a grasp database; resumable.

    Each distinct (object content, hand, parameters) run is computed once by a worker and
    written by this process in one transaction; runs already in ``out`` are skipped (failed ones
    recomputed with ``retry``). The local pool starts its workers with the ``forkserver`` method
    (``spawn`` where there is none): like any such multiprocessing code, a script calling
    ``build`` must guard its entry point with ``if __name__ == "__main__":``.

    Args:
        objects: mesh files, folders and list files (see :func:`collect_mesh_paths`).
        hands: a hand name or description path, a comma-separated string of them, or a list.
        out: the database file (created if missing).
        workers: local pool processes (default: all cores). Ignored with ``scheduler``.
        scheduler: a Dask scheduler address (``tcp://host:port``) or a ``distributed.Client``.
        retry: recompute failed runs too (finished runs are always skipped).
        wait: wait for another build of the same file to finish instead of refusing.
        progress: a stream (``sys.stderr``) for the progress bar, or ``None``.
        **plan_options: keywords of :func:`reach_icr.planning.planner.plan` (``mu``, ``top``, ``seed``...).

    Returns:
        A :class:`BuildReport`.

    Raises:
        MeshLoadError: a named mesh path does not exist.
        UnknownHandError, HandDescriptionError...: a hand cannot be loaded.
        InvalidParameterError: an unknown planner option, or ``workers < 1``.
        DatabaseBusyError: another build writes ``out`` (and ``wait`` is false).
        DatabaseError: ``out`` is not a reach-icr database.
    """
    t_start = time.perf_counter()
    out = Path(out)
    if workers is None:
        workers = os.cpu_count() or 1
    if int(workers) < 1:
        raise InvalidParameterError(f"--workers must be >= 1, got {workers}")
    workers = int(workers)
    if isinstance(hands, str):
        hands = [h.strip() for h in hands.split(",") if h.strip()]
    hands = list(hands)
    if not hands:
        raise InvalidParameterError("give at least one hand (--hand allegro[,panda_hand...])")
    params = plan_parameters(**plan_options)
    params_json = _dumps(params)
    param_hash = _sha256_text(params_json)
    hand_infos = [_hand_info(h, params.get("fingers")) for h in hands]
    paths = collect_mesh_paths(objects)
    if not paths:
        raise MeshLoadError("no mesh files found in --objects; give mesh files, folders or a list")

    out.parent.mkdir(parents=True, exist_ok=True)
    with _BuildLock(out, wait):
        con = _connect(out)
        try:
            _init_schema(con, out)
            status = dict(con.execute("SELECT run_id, status FROM runs").fetchall())
            # distinct runs, in input order
            plan_jobs, seen = [], set()
            for p in paths:
                h_obj = _sha256_file(p)
                for spec, (_, row) in zip(hands, hand_infos):
                    run_id = _sha256_text(f"{h_obj}:{row[0]}:{param_hash}")
                    if run_id in seen:
                        continue
                    seen.add(run_id)
                    plan_jobs.append((p, spec, row, h_obj, run_id))
            todo = [j for j in plan_jobs
                    if j[4] not in status or (retry and status[j[4]] == "failed")]
            n_skipped = len(plan_jobs) - len(todo)
            rows = {}

            def jobs():
                for p, spec, row, _, _ in todo:
                    data = p.read_bytes()
                    h_now = hashlib.sha256(data).hexdigest()  # the content actually shipped
                    run_id = _sha256_text(f"{h_now}:{row[0]}:{param_hash}")
                    job = {
                        "run_id": run_id, "object_hash": h_now, "name": p.stem, "path": str(p),
                        "suffix": p.suffix.lower(), "mesh": data, "hand": spec,
                        "urdf_sha256": row[3], "hand_key": row[0], "hand_name": row[1], "params": params,
                        "param_hash": param_hash, "parameters_json": params_json,
                    }
                    rows[run_id] = row
                    yield job

            hand_names = {spec: info[0].name for spec, info in zip(hands, hand_infos)}
            writer = _Writer(con, _software_version())
            bar = _Progress(progress, len(todo), n_skipped)
            bar.update()
            n_done = n_failed = 0
            failures = []
            if todo:
                if scheduler is not None:
                    it = _iter_dask(jobs(), scheduler)
                else:
                    it = _iter_local(jobs(), min(workers, len(todo)))
                for job, res in it:
                    writer.write(job, rows.pop(job["run_id"]), res)
                    hand_name = hand_names[job["hand"]]
                    if res["status"] == "done":
                        n_done += 1
                    else:
                        n_failed += 1
                        failures.append((job["name"], hand_name, res.get("error")))
                    bar.update(res["status"], f"{job['name']} / {hand_name}: {res['status']}"
                               + (f" ({res.get('error')})" if res["status"] != "done" else ""))
            bar.close()
        finally:
            con.close()
    elapsed = time.perf_counter() - t_start
    computed = n_done + n_failed
    return BuildReport(
        path=out, n_jobs=len(plan_jobs), n_skipped=n_skipped, n_done=n_done, n_failed=n_failed,
        elapsed_s=elapsed, workers=None if scheduler is not None else workers,
        scheduler=None if scheduler is None else (
            scheduler if isinstance(scheduler, str)
            else str(getattr(getattr(scheduler, "scheduler", None), "address", "a Dask client"))),
        runs_per_minute=computed / elapsed * 60 if elapsed > 0 else 0.0, failures=tuple(failures),
    )


# ---------------------------------------------------------------------------------------------
# reading
def open_database(path) -> GraspDatabase:
    """Open a grasp database for reading (see :class:`GraspDatabase`).

    Raises:
        DatabaseError: no such file, or not a reach-icr database.
    """
    return GraspDatabase(path)


class GraspDatabase:
    """A grasp database opened for reading; also a context manager.

    Example::

        with open_database("grasps.db") as db:
            best = db.query("mug", hand="allegro", top=1)
            for stored in db.iter_plans(hand="allegro"):
                print(stored.run.object.name, len(stored.results))
    """

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.is_file():
            raise DatabaseError(f"no grasp database at '{path}'; build one with reach-icr db build")
        self._con = _connect(self.path, readonly=True)
        try:
            row = self._con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        except sqlite3.DatabaseError as exc:
            self._con.close()
            raise DatabaseError(f"'{path}' is not a reach-icr grasp database: {exc}") from None
        if row is None or int(row[0]) != SCHEMA_VERSION:
            self._con.close()
            raise DatabaseError(f"'{path}' has an unknown schema version {row and row[0]}")

    def close(self) -> None:
        """Close the connection."""
        self._con.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    # --- records ---------------------------------------------------------------------------
    def objects(self) -> list[ObjectRecord]:
        """Every object, by name then hash."""
        return [ObjectRecord(*r) for r in self._con.execute(
            "SELECT object_hash, name, path, n_points FROM objects ORDER BY name, object_hash")]

    def hands(self) -> list[HandRecord]:
        """Every hand, by name then key."""
        return [HandRecord(*r) for r in self._con.execute(
            "SELECT hand_key, name, description_sha256, urdf_sha256, description_path, urdf_path "
            "FROM hands ORDER BY name, hand_key")]

    def find_object(self, name_or_hash: str) -> ObjectRecord:
        """The object with this name, or this content hash (or a unique prefix of 6+ hex digits).

        Raises:
            NotInDatabaseError: no such object, or a name several objects share.
        """
        key = str(name_or_hash)
        rows = self._con.execute(
            "SELECT object_hash, name, path, n_points FROM objects WHERE name = ? ORDER BY object_hash",
            (key,)).fetchall()
        if not rows and len(key) >= 6 and all(c in "0123456789abcdef" for c in key.lower()):
            rows = self._con.execute(
                "SELECT object_hash, name, path, n_points FROM objects WHERE object_hash LIKE ? "
                "ORDER BY object_hash", (key.lower() + "%",)).fetchall()
        if not rows:
            names = [r[0] for r in self._con.execute("SELECT name FROM objects ORDER BY name LIMIT 8")]
            raise NotInDatabaseError(
                f"no object '{key}' in {self.path.name}; give a stored name or content hash"
                + (f" (e.g. {', '.join(names)})" if names else " (the database is empty)")
            )
        if len(rows) > 1:
            raise NotInDatabaseError(
                f"{len(rows)} objects match '{key}': "
                + ", ".join(f"{r[1]} {r[0][:12]} ({r[2]})" for r in rows[:6])
                + "; give the content hash instead"
            )
        return ObjectRecord(*rows[0])

    def _runs(self, where: str = "", args: tuple = ()) -> list[RunRecord]:
        sql = (
            "SELECT r.run_id, o.object_hash, o.name, o.path, o.n_points, h.hand_key, h.name, "
            "h.description_sha256, h.urdf_sha256, h.description_path, h.urdf_path, r.param_hash, "
            "r.parameters, r.status, r.error, r.n_results, r.software_version, r.duration_s, "
            "r.finished_at FROM runs r JOIN objects o USING (object_hash) "
            "JOIN hands h USING (hand_key) " + where + " ORDER BY o.name, o.object_hash, h.name, "
            "r.param_hash"
        )
        out = []
        for r in self._con.execute(sql, args):
            out.append(RunRecord(
                run_id=r[0], object=ObjectRecord(*r[1:5]), hand=HandRecord(*r[5:11]),
                param_hash=r[11], parameters=json.loads(r[12]), status=r[13], error=r[14],
                n_results=r[15], software_version=r[16], duration_s=r[17], finished_at=r[18],
            ))
        return out

    def runs(self, object=None, hand=None, status=None) -> list[RunRecord]:
        """Runs, optionally of one object (name or hash), one hand (name) and one status."""
        where, args = [], []
        if object is not None:
            where.append("r.object_hash = ?")
            args.append(self.find_object(object).object_hash)
        if hand is not None:
            where.append("h.name = ?")
            args.append(str(hand))
        if status is not None:
            where.append("r.status = ?")
            args.append(status)
        return self._runs(("WHERE " + " AND ".join(where)) if where else "", tuple(args))

    # --- plans -----------------------------------------------------------------------------
    def _plan_dict(self, run: RunRecord, top: int | None) -> dict:
        con = self._con
        row = con.execute("SELECT counts, extra, timing FROM runs WHERE run_id = ?", (run.run_id,)).fetchone()
        counts, extra, timing = _loads(row[0]), _loads(row[1]) or {}, _loads(row[2])
        names = extra.pop("names", {})
        extra.pop("warnings", None)
        empty_output = extra.pop("empty_output", False)
        out = {"object": names.get("object", run.object.name), "hand": names.get("hand", run.hand.name)}
        limit = "" if top is None else f" LIMIT {int(top)}"
        fingers_by_rank: dict = {}
        for f in con.execute(
            "SELECT rank, name, tip_frame, tip_radius, joint_names, indices, indices_dtype, "
            "indices_shape, configurations, configurations_dtype, configurations_shape, "
            "initial_configuration, initial_dtype, initial_shape, extra FROM regions "
            "WHERE run_id = ? ORDER BY rank, finger", (run.run_id,)
        ):
            d = {"name": f[1], "tip_frame": f[2], "tip_radius": f[3],
                 "joint_names": _loads(f[4]),
                 "region": _unpack(f[5], f[6], f[7]).astype(int).tolist()}
            conf = _unpack(f[8], f[9], f[10])
            if conf is not None:
                d["configurations"] = conf.tolist()
            init = _unpack(f[11], f[12], f[13])
            if init is not None:
                d["initial_configuration"] = init.tolist()
            d.update(_loads(f[14]) or {})
            fingers_by_rank.setdefault(f[0], []).append(d)
        results = []
        for r in con.execute(
            "SELECT rank, px, py, pz, qx, qy, qz, qw, grasp, q0, volume, extra FROM results "
            "WHERE run_id = ? ORDER BY rank" + limit, (run.run_id,)
        ):
            ex = _loads(r[11]) or {}
            fingers = fingers_by_rank.get(r[0], [])
            pose = {"position": list(r[1:4]), "quaternion_xyzw": list(r[4:8])}
            pose.update(ex.pop("palm_pose_extra", {}))
            volume = r[10]
            if ex.pop("volume_float", False):
                volume = float(volume)
            if "volume_big" in ex:
                volume = int(ex.pop("volume_big"))
            d = {"rank": ex.pop("rank_given", r[0]), "palm_pose": pose, "grasp": json.loads(r[8]),
                 "quality": r[9]}
            if not ex.pop("regions_absent", False):
                d["regions"] = ex.pop("regions", None) or [f["region"] for f in fingers]
            d["volume"] = volume
            d["fingers"] = fingers
            d.update(ex)
            results.append(d)
        out["results"] = results
        if timing is not None:
            out["timing_s"] = timing
        if counts is not None:
            out["counts"] = counts
        if run.status != "done":
            out["reason"] = run.error
        out.update(extra)
        if run.status != "done" and not empty_output:
            out.setdefault("results", [])
        return out

    def query(self, object, hand=None, top: int | None = None, param_hash: str | None = None) -> StoredPlan:
        """The stored run of one object (and hand, and parameter set).

        Args:
            object: object name or content hash (or a unique prefix of 6+ hex digits).
            hand: hand name; needed when the object has runs for several hands.
            top: keep only the best ``top`` results.
            param_hash: parameter hash (or a prefix); needed when the object and hand have runs
                with several parameter sets.

        Returns:
            A :class:`StoredPlan`; a failed run has no results and its ``reason``.

        Raises:
            NotInDatabaseError: no such object or run, or several runs match.
        """
        if top is not None and int(top) < 1:
            raise InvalidParameterError(f"--top must be >= 1, got {top}")
        runs = self.runs(object=object, hand=hand)
        if param_hash is not None:
            runs = [r for r in runs if r.param_hash.startswith(str(param_hash).lower())]
        if not runs:
            obj = self.find_object(object)
            have = sorted({r.hand.name for r in self.runs(object=obj.object_hash)})
            raise NotInDatabaseError(
                f"object '{obj.name}' has no run" + (f" with hand '{hand}'" if hand else "")
                + (f" and parameters {param_hash}" if param_hash else "")
                + (f"; its hands: {', '.join(have)}" if have else "")
            )
        if len(runs) > 1:
            hands = sorted({r.hand.name for r in runs})
            if len(hands) > 1:
                raise NotInDatabaseError(
                    f"object '{runs[0].object.name}' has runs for {len(hands)} hands "
                    f"({', '.join(hands)}); pick one with --hand"
                )
            raise NotInDatabaseError(
                f"object '{runs[0].object.name}' with hand '{hands[0]}' has runs with "
                f"{len(runs)} parameter sets ({', '.join(r.param_hash[:12] for r in runs)}); "
                "pick one with --params"
            )
        run = runs[0]
        return StoredPlan(run=run, data=self._plan_dict(run, top))

    def iter_plans(self, object=None, hand=None, status: str | None = "done",
                   top: int | None = None) -> Iterator[StoredPlan]:
        """Iterate over stored runs (``status=None``: failed ones too), by object then hand."""
        for run in self.runs(object=object, hand=hand, status=status):
            yield StoredPlan(run=run, data=self._plan_dict(run, top))

    def __iter__(self) -> Iterator[StoredPlan]:
        return self.iter_plans()

    # --- stats -----------------------------------------------------------------------------
    def stats(self) -> DatabaseStats:
        """Counts per status and per hand, and run-time percentiles."""
        con = self._con
        by_status = dict(con.execute("SELECT status, COUNT(*) FROM runs GROUP BY status"))
        by_hand: dict = {}
        for hand, st, n in con.execute(
            "SELECT h.name, r.status, COUNT(*) FROM runs r JOIN hands h USING (hand_key) "
            "GROUP BY h.name, r.status"
        ):
            by_hand.setdefault(hand, {})[st] = n
        durations: dict = {}
        for hand, d in con.execute(
            "SELECT h.name, r.duration_s FROM runs r JOIN hands h USING (hand_key) "
            "WHERE r.duration_s IS NOT NULL"
        ):
            durations.setdefault(hand, []).append(d)

        def pct(values) -> dict:
            a = np.asarray(values, dtype=float)
            if a.size == 0:
                return {}
            q = np.quantile(a, [0.5, 0.9, 0.99])
            return {"p50": float(q[0]), "p90": float(q[1]), "p99": float(q[2]),
                    "max": float(a.max()), "mean": float(a.mean())}

        errors: dict = {}
        for (err,) in con.execute("SELECT error FROM runs WHERE status = 'failed'"):
            k = (err or "")[:80]
            errors[k] = errors.get(k, 0) + 1
        errors = dict(sorted(errors.items(), key=lambda kv: (-kv[1], kv[0])))
        return DatabaseStats(
            n_objects=con.execute("SELECT COUNT(*) FROM objects").fetchone()[0],
            n_hands=con.execute("SELECT COUNT(*) FROM hands").fetchone()[0],
            n_results=con.execute("SELECT COUNT(*) FROM results").fetchone()[0],
            by_status=by_status, by_hand=by_hand,
            duration_percentiles_s=pct([x for v in durations.values() for x in v]),
            duration_percentiles_by_hand_s={h: pct(v) for h, v in durations.items()},
            errors=errors,
        )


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
