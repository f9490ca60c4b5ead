"""Encoding planner outputs as rows (canonical JSON, raw numpy buffers) and the single writer."""

from __future__ import annotations

import contextlib
import hashlib
import json
import sqlite3
from pathlib import Path

import numpy as np

from .. import __version__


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

    return __version__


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
