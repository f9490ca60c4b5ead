"""Export a grasp database: JSON Lines, NumPy ``.npz``, and a SQL view of the same fields.

``reach-icr db export DB --format jsonl|npz|sql --out PATH`` (:func:`export_database`) writes
**one record per run and result**: a run with ``k`` results gives ``k`` records (``rank`` 1..k), a
failed run, or a run without results, one record with ``rank`` null (jsonl) / -1 (npz). Fields:

- run: ``run_id``, ``object`` (name), ``object_hash``, ``hand`` (name), ``hand_key``,
  ``param_hash``, ``parameters`` (dict), ``status``, ``error``, ``software_version``;
- result: ``rank``, ``palm_pose`` (``position`` [m], ``quaternion_xyzw``, object frame), ``grasp``
  (point indices per finger), ``q0``, ``volume``;
- per finger (``fingers``, in the hand's finger order): ``name``, ``tip_frame``, ``tip_radius``
  [m], ``joint_names``, ``region`` (point indices), ``region_size``, ``initial_configuration``
  [rad or m], ``tolerance_mm`` (radius of the largest geodesic disc around the initial contact
  inside the region) and ``area_mm2`` (the region's area), as the planner recorded them
  (:mod:`reach_icr.planning.plan_json`; null for a database built before they were stored).

The ``.npz`` holds the same fields as columns, one row per record (strings as unicode arrays, no
pickle): ``run_id``, ``object``, ``hand``, ``status``, ``param_hash``, ``rank``, ``position (n,
3)``, ``quaternion_xyzw (n, 4)``, ``q0``, ``volume`` (float), ``finger_names (F,)`` (the first
run's), ``region_size (n, F)``, ``tip_radius (n, F)``, ``tolerance_mm (n, F)``, ``area_mm2 (n, F)``
(NaN when not recorded), ``grasp (n, F)``; ragged data as flat arrays with offsets: ``region_indices`` with
``region_offsets (n, F + 1)`` row-wise, and ``parameters`` as JSON strings. Rows whose hand has
fewer fingers than ``F`` are padded (-1 / NaN).

``--format sql`` installs the view :data:`VIEW_NAME` in the database file (an older view of that
name is replaced; a view holds no data, the tables are not touched) and writes its SQL to ``--out``::

    sqlite3 grasps.db "SELECT object, hand, rank, finger_name, region_size, tolerance_mm, area_mm2
                       FROM result_fingers WHERE status = 'done' ORDER BY object, rank, finger"
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np

from ..errors import DatabaseError, InvalidParameterError

__all__ = ["FORMATS", "VIEW_NAME", "VIEW_SQL", "export_database", "iter_records"]

FORMATS = ("jsonl", "npz", "sql")
VIEW_NAME = "result_fingers"

#: One row per (run, result, finger); runs without results appear once with NULL result columns.
VIEW_SQL = f"""CREATE VIEW IF NOT EXISTS {VIEW_NAME} AS
SELECT ru.run_id, o.name AS object, ru.object_hash, h.name AS hand, ru.hand_key, ru.param_hash,
       ru.status, ru.error, ru.software_version,
       res.rank, res.px, res.py, res.pz, res.qx, res.qy, res.qz, res.qw, res.q0, res.volume,
       g.finger, g.name AS finger_name, g.tip_frame, g.tip_radius,
       CAST(json_extract(g.indices_shape, '$[0]') AS INTEGER) AS region_size,
       json_extract(g.extra, '$.tolerance_mm') AS tolerance_mm,
       json_extract(g.extra, '$.area_mm2') AS area_mm2
FROM runs AS ru
JOIN objects AS o ON o.object_hash = ru.object_hash
JOIN hands AS h ON h.hand_key = ru.hand_key
LEFT JOIN results AS res ON res.run_id = ru.run_id
LEFT JOIN regions AS g ON g.run_id = res.run_id AND g.rank = res.rank;
"""


def _connect(path: Path) -> sqlite3.Connection:
    if not path.is_file():
        raise DatabaseError(f"no grasp database at '{path}'")
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        con.execute("SELECT 1 FROM runs LIMIT 1")
    except sqlite3.DatabaseError as exc:
        raise DatabaseError(f"'{path}' is not a reach-icr grasp database ({exc})") from None
    return con


def _unpack(blob, dtype, shape):
    if blob is None:
        return None
    return np.frombuffer(blob, dtype=np.dtype(dtype)).reshape(json.loads(shape))


def _loads(text, default=None):
    return default if text is None else json.loads(text)


def iter_records(path):
    """Yield the export records (module docstring) of the database at ``path``, in a stable order
    (object name, hand name, parameter hash, rank).

    Raises:
        DatabaseError: no such file, or not a grasp database.
    """
    path = Path(path)
    con = _connect(path)
    try:
        runs = con.execute(
            "SELECT ru.run_id, o.name, ru.object_hash, h.name, ru.hand_key, ru.param_hash, ru.parameters, "
            "ru.status, ru.error, ru.software_version FROM runs ru JOIN objects o USING (object_hash) "
            "JOIN hands h USING (hand_key) ORDER BY o.name, h.name, ru.param_hash, ru.run_id").fetchall()
        for run_id, obj, obj_hash, hand, hand_key, param_hash, params, status, error, version in runs:
            base = {"run_id": run_id, "object": obj, "object_hash": obj_hash, "hand": hand, "hand_key": hand_key,
                    "param_hash": param_hash, "parameters": _loads(params, {}), "status": status, "error": error,
                    "software_version": version}
            results = con.execute("SELECT rank, px, py, pz, qx, qy, qz, qw, grasp, q0, volume FROM results "
                                  "WHERE run_id = ? ORDER BY rank", (run_id,)).fetchall()
            if not results:
                yield {**base, "rank": None, "palm_pose": None, "grasp": None, "q0": None, "volume": None,
                       "fingers": []}
                continue
            for rank, px, py, pz, qx, qy, qz, qw, grasp, q0, volume in results:
                fingers = []
                for row in con.execute(
                        "SELECT name, tip_frame, tip_radius, joint_names, indices, indices_dtype, indices_shape, "
                        "initial_configuration, initial_dtype, initial_shape, extra FROM regions "
                        "WHERE run_id = ? AND rank = ? ORDER BY finger", (run_id, rank)):
                    name, tip_frame, tip_radius, joints, ib, idt, ish, qb, qdt, qsh, extra = row
                    region = _unpack(ib, idt, ish)
                    q_init = _unpack(qb, qdt, qsh)
                    fingers.append({
                        "name": name, "tip_frame": tip_frame, "tip_radius": tip_radius,
                        "joint_names": _loads(joints, []), "region": region.astype(int).tolist(),
                        "region_size": len(region),
                        "initial_configuration": None if q_init is None else q_init.astype(float).tolist(),
                        **{k: _loads(extra, {}).get(k) for k in ("tolerance_mm", "area_mm2")},
                    })
                pose = {"position": [px, py, pz], "quaternion_xyzw": [qx, qy, qz, qw]}
                yield {**base, "rank": rank, "palm_pose": pose, "grasp": _loads(grasp, []), "q0": q0,
                       "volume": float(volume), "fingers": fingers}
    finally:
        con.close()


def _write_jsonl(records, out: Path) -> int:
    n = 0
    with open(out, "w", encoding="utf-8") as fh:
        for rec in records:
            fh.write(json.dumps(rec, separators=(",", ":"), allow_nan=False) + "\n")
            n += 1
    return n


def _write_npz(records, out: Path) -> int:
    recs = list(records)
    n = len(recs)
    F = max((len(r["fingers"]) for r in recs), default=0)
    first = next((r for r in recs if r["fingers"]), None)
    names = [f["name"] for f in first["fingers"]] if first else []
    names += [""] * (F - len(names))
    size = np.full((n, F), -1, dtype=np.int64)
    grasp = np.full((n, F), -1, dtype=np.int64)
    tip_radius = np.full((n, F), np.nan)
    tol = np.full((n, F), np.nan)
    area = np.full((n, F), np.nan)
    offsets = np.zeros((n, F + 1), dtype=np.int64)
    flat, total = [], 0
    for i, r in enumerate(recs):
        offsets[i, 0] = total
        for k in range(F):
            if k < len(r["fingers"]):
                f = r["fingers"][k]
                size[i, k] = f["region_size"]
                tip_radius[i, k] = np.nan if f["tip_radius"] is None else f["tip_radius"]
                tol[i, k] = np.nan if f["tolerance_mm"] is None else f["tolerance_mm"]
                area[i, k] = np.nan if f["area_mm2"] is None else f["area_mm2"]
                grasp[i, k] = r["grasp"][k] if r["grasp"] and k < len(r["grasp"]) else -1
                flat.append(np.asarray(f["region"], dtype=np.int64))
                total += len(f["region"])
            offsets[i, k + 1] = total
    pose = [r["palm_pose"] for r in recs]
    np.savez_compressed(
        out,
        run_id=np.array([r["run_id"] for r in recs], dtype=str),
        object=np.array([r["object"] for r in recs], dtype=str),
        hand=np.array([r["hand"] for r in recs], dtype=str),
        status=np.array([r["status"] for r in recs], dtype=str),
        param_hash=np.array([r["param_hash"] for r in recs], dtype=str),
        parameters=np.array([json.dumps(r["parameters"], sort_keys=True) for r in recs], dtype=str),
        rank=np.array([-1 if r["rank"] is None else r["rank"] for r in recs], dtype=np.int64),
        position=np.array([p["position"] if p else [np.nan] * 3 for p in pose], dtype=float).reshape(n, 3),
        quaternion_xyzw=np.array([p["quaternion_xyzw"] if p else [np.nan] * 4 for p in pose],
                                 dtype=float).reshape(n, 4),
        q0=np.array([np.nan if r["q0"] is None else r["q0"] for r in recs], dtype=float),
        volume=np.array([np.nan if r["volume"] is None else r["volume"] for r in recs], dtype=float),
        finger_names=np.array(names, dtype=str),
        region_size=size, grasp=grasp, tip_radius=tip_radius, tolerance_mm=tol, area_mm2=area,
        region_indices=np.concatenate(flat) if flat else np.zeros(0, dtype=np.int64),
        region_offsets=offsets,
    )
    return n


def install_view(path) -> str:
    """Create :data:`VIEW_NAME` in the database at ``path`` (idempotent); return its SQL."""
    path = Path(path)
    _connect(path).close()
    con = sqlite3.connect(str(path), timeout=30)
    try:
        con.execute(f"DROP VIEW IF EXISTS {VIEW_NAME}")  # a view of an older version: its columns change
        con.execute(VIEW_SQL)
        con.commit()
    except sqlite3.DatabaseError as exc:
        raise DatabaseError(f"cannot create the view in '{path}': {exc}") from None
    finally:
        con.close()
    return VIEW_SQL


def export_database(path, fmt: str, out) -> int:
    """Export the database at ``path`` to ``out`` in format ``fmt`` (module docstring).

    Returns:
        Records written (``sql``: rows of the view).

    Raises:
        InvalidParameterError: unknown format, or ``out`` cannot be written.
        DatabaseError: no such file, or not a grasp database.
    """
    if fmt not in FORMATS:
        raise InvalidParameterError(f"--format must be one of {', '.join(FORMATS)}, got '{fmt}'")
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "sql":
            out.write_text(install_view(path))
            con = _connect(Path(path))
            try:
                return int(con.execute(f"SELECT COUNT(*) FROM {VIEW_NAME}").fetchone()[0])
            finally:
                con.close()
        writer = _write_jsonl if fmt == "jsonl" else _write_npz
        return writer(iter_records(path), out)
    except OSError as exc:
        raise InvalidParameterError(f"cannot write the export to '{out}': {exc.strerror}") from None
