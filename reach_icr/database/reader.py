"""Reading a grasp database: queries in the planner's JSON shape, and statistics."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import (
    DatabaseError,
    InvalidParameterError,
    NotInDatabaseError,
)
from .codec import _loads, _unpack
from .records import DatabaseStats, HandRecord, ObjectRecord, RunRecord, StoredPlan
from .schema import SCHEMA_VERSION, _connect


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
