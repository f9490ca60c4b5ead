"""Offline grasp databases: batch planning into SQLite, resumable, parallel (the public face).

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

Modules
-------
:mod:`~reach_icr.database.schema` (tables, opening files), :mod:`~reach_icr.database.records`
(typed results), :mod:`~reach_icr.database.codec` (rows, the writer),
:mod:`~reach_icr.database.inputs` (mesh paths, parameters, hands),
:mod:`~reach_icr.database.executors` (workers, local pool, Dask), :mod:`~reach_icr.database.build`
(lock, progress, the build loop), :mod:`~reach_icr.database.reader` (queries, statistics) and
:mod:`~reach_icr.database.hygiene` (workers die with the build; signals stop it cleanly). This
module gathers their public names.
"""

from __future__ import annotations

from ..errors import BuildInterruptedError, DatabaseBusyError, DatabaseError, NotInDatabaseError
from .build import _BuildLock, build
from .codec import _sha256_text, _Writer
from .executors import check_scheduler_address, run_job
from .inputs import MESH_SUFFIXES, collect_mesh_paths, plan_parameters
from .reader import GraspDatabase, open_database
from .records import BuildReport, DatabaseStats, HandRecord, ObjectRecord, RunRecord, StoredPlan
from .schema import SCHEMA, SCHEMA_VERSION, TIMING_COLUMNS, _connect, _init_schema, content_rows

__all__ = [
    "MESH_SUFFIXES",
    "SCHEMA",
    "SCHEMA_VERSION",
    "TIMING_COLUMNS",
    "BuildInterruptedError",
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
    "check_scheduler_address",
    "collect_mesh_paths",
    "content_rows",
    "open_database",
    "plan_parameters",
    "run_job",
]

#: Internal names the tests drive directly (the writer, the lock, connections).
_INTERNAL = (_BuildLock, _Writer, _connect, _init_schema, _sha256_text)
