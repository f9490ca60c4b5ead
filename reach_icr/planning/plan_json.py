"""The plan JSON for robot stacks: schema version, units, frames, contacts, tip poses, joint states.

What a MoveIt, Drake or MuJoCo user needs to act on a plan without reading our code (docs/schema.md;
the JSON Schema is ``reach_icr/planning/plan.schema.json``). :func:`robot_fields` computes it once,
from the result, the hand and the object, as a :class:`RobotFields` record; :func:`~reach_icr.
planning.planner.plan` attaches it to its :class:`~reach_icr.planning.results.PlanResult`, so that
``PlanResult.to_dict()``, the ``--json`` file, the database and ``db query`` all carry the same
fields, built by this one function:

- top level: ``schema_version``, ``units`` (``{"length": "m", "angle": "rad"}``), ``frames``
  (``object``: the object frame's name, ``palm``: the palm link, ``urdf_root``: the URDF's root
  link, ``urdf``: the URDF's file name);
- per result: ``approach_direction`` (already there: object frame, unit), ``joint_state`` (every
  joint of the hand by name at the initial grasp, mimic joints and resting fingers included) and
  ``pre_grasp`` (:func:`reach_icr.planning.grasp_msgs.pre_grasp`: palm backed off along the
  approach, fingers opened, with its joint state);
- per finger of a result: ``contact_points`` / ``contact_normals`` (``(n, 3)``, object frame,
  outward unit normals, one per region point, in region order), ``tip_pose`` (pose of the tip
  frame at the initial contact, object frame: ``position``, ``quaternion_xyzw``), ``tip_point``
  (the tip point at the initial contact, ``p + tip_radius * n`` when IK is exact),
  ``tolerance_mm`` (radius of the largest geodesic disc around the initial contact inside the
  region, :func:`reach_icr.icr.measures.region_tolerance`) and ``area_mm2`` (the region's area,
  :func:`reach_icr.icr.measures.region_area`; a 2D object's region length in mm).

A 2D object's points and normals are lifted to ``z = 0``. Keys already present (from a newer
planner) are kept, not overwritten.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

__all__ = ["SCHEMA_PATH", "SCHEMA_VERSION", "UNITS", "FingerFields", "GraspFields", "RobotFields", "load_schema",
           "plan_document", "robot_fields", "with_robot_fields"]

SCHEMA_VERSION = "1.0"
UNITS = {"length": "m", "angle": "rad"}
SCHEMA_PATH = Path(__file__).with_name("plan.schema.json")


def load_schema() -> dict:
    """The JSON Schema (draft 2020-12) of every command's JSON output; ``$defs`` per command."""
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


@dataclass(frozen=True, eq=False)
class FingerFields:
    """The robot-stack fields of one finger of one result."""

    contact_points: np.ndarray
    """``(n, 3)`` float [m]: the region's points, object frame, region order."""
    contact_normals: np.ndarray
    """``(n, 3)`` float [-]: their outward unit normals."""
    tip_in_object: np.ndarray
    """``(4, 4)`` float [m]: the tip frame's pose at the initial contact, object frame."""
    tip_point: np.ndarray
    """``(3,)`` float [m]: the tip point at the initial contact, object frame."""
    tolerance_mm: float
    """Radius of the largest geodesic disc around the initial contact inside the region [mm]."""
    area_mm2: float
    """Area the region covers [mm^2] (2D: its length [mm])."""

    def to_dict(self) -> dict:
        """The finger's JSON keys."""
        from .grasp_msgs import _pose_dict

        return {"contact_points": self.contact_points.tolist(), "contact_normals": self.contact_normals.tolist(),
                "tip_pose": _pose_dict(self.tip_in_object), "tip_point": self.tip_point.tolist(),
                "tolerance_mm": self.tolerance_mm, "area_mm2": self.area_mm2}

    @classmethod
    def from_dict(cls, d: dict) -> FingerFields:
        """Read back from a finger of a plan JSON."""
        from ..frames import quat_to_matrix

        T = np.eye(4)
        T[:3, :3] = quat_to_matrix(d["tip_pose"]["quaternion_xyzw"])
        T[:3, 3] = d["tip_pose"]["position"]
        return cls(contact_points=np.asarray(d["contact_points"], float).reshape(-1, 3),
                   contact_normals=np.asarray(d["contact_normals"], float).reshape(-1, 3), tip_in_object=T,
                   tip_point=np.asarray(d["tip_point"], float), tolerance_mm=float(d["tolerance_mm"]),
                   area_mm2=float(d.get("area_mm2", np.nan)))


@dataclass(frozen=True, eq=False)
class GraspFields:
    """The robot-stack fields of one result (one palm pose)."""

    rank: int
    """The result's rank (what :meth:`RobotFields.apply` matches on)."""
    joint_state: dict
    """``{joint name: value [rad or m]}``: every joint of the hand at the initial grasp."""
    pre_grasp: dict
    """:meth:`PreGrasp.to_dict() <reach_icr.planning.grasp_msgs.PreGrasp.to_dict>`: palm backed off
    along the approach, fingers opened."""
    fingers: tuple
    """One :class:`FingerFields` per finger, in the result's finger order."""


@dataclass(frozen=True, eq=False)
class RobotFields:
    """The robot-stack fields of a plan (module docstring): :func:`robot_fields` makes them."""

    frames: dict
    """``object``, ``palm``, ``urdf_root``, ``urdf``: frame and file names."""
    grasps: tuple
    """One :class:`GraspFields` per result, in rank order."""
    schema_version: str = SCHEMA_VERSION
    """Version of the plan JSON schema."""

    def apply(self, doc: dict) -> dict:
        """Add the fields to a plan dict (``PlanResult.to_dict()`` without them); keys present stay."""
        doc.setdefault("schema_version", self.schema_version)
        doc.setdefault("units", dict(UNITS))
        doc.setdefault("frames", dict(self.frames))
        by_rank = {g.rank: g for g in self.grasps}
        for rd in doc["results"]:
            g = by_rank.get(rd.get("rank"))
            if g is None:  # a result these fields were not made for
                continue
            rd.setdefault("joint_state", dict(g.joint_state))
            rd.setdefault("pre_grasp", json.loads(json.dumps(g.pre_grasp)))
            for ff, fd in zip(g.fingers, rd["fingers"]):
                for k, v in ff.to_dict().items():
                    fd.setdefault(k, v)
        return doc

    @classmethod
    def from_document(cls, d: dict) -> RobotFields | None:
        """Read back from a plan JSON (``None`` when it has no robot fields: an older file)."""
        if "schema_version" not in d or "frames" not in d:
            return None
        try:
            grasps = tuple(GraspFields(rank=int(r["rank"]), joint_state=dict(r["joint_state"]),
                                       pre_grasp=dict(r["pre_grasp"]),
                                       fingers=tuple(FingerFields.from_dict(f) for f in r["fingers"]))
                           for r in d.get("results", ()))
        except KeyError:
            return None
        return cls(frames=dict(d["frames"]), grasps=grasps, schema_version=str(d["schema_version"]))


@functools.lru_cache(maxsize=64)
def _urdf_root(urdf_path: str) -> str:
    import yourdfpy

    robot = yourdfpy.URDF.load(urdf_path, build_scene_graph=False, load_meshes=False, load_collision_meshes=False)
    children = {j.child for j in robot.joint_map.values()}
    roots = [name for name in robot.link_map if name not in children]
    return roots[0] if roots else ""


def _lift(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return np.c_[a, np.zeros(len(a))] if a.shape[1] == 2 else a


def _tip_frame_in_object(hand, finger, q, palm_in_object) -> np.ndarray:
    import pinocchio as pin

    model, data = hand.model, hand.model.createData()
    pin.framesForwardKinematics(model, data, hand.configuration({finger.name: q}))
    tip_in_world = np.asarray(data.oMf[model.getFrameId(finger.tip_frame)].homogeneous)
    return np.asarray(palm_in_object, dtype=float) @ np.linalg.inv(hand.palm_in_world) @ tip_in_world


def _finger_fields(grasp, fr, hand, obj, pts, nrm) -> FingerFields:
    from ..icr.measures import region_area, region_tolerance

    finger = hand.finger(fr.name)
    region = np.asarray(fr.region, dtype=np.int64)
    tip_point, _ = hand.tip_in_palm(finger, fr.initial_configuration)
    P = np.asarray(grasp.palm_in_object, dtype=float)
    return FingerFields(
        contact_points=pts[region], contact_normals=nrm[region],
        tip_in_object=_tip_frame_in_object(hand, finger, fr.initial_configuration, P),
        tip_point=P[:3, :3] @ tip_point + P[:3, 3],
        # the planner measured both already (FingerResult); compute them only for results without them
        tolerance_mm=float(fr.tolerance_mm) if fr.tolerance_mm is not None
        else 1e3 * float(region_tolerance(obj, region, int(fr.initial_contact))),
        area_mm2=float(fr.area_mm2) if fr.area_mm2 is not None
        else 1e3 ** (obj.dim - 1) * float(region_area(obj, region)),
    )


def robot_fields(result, hand, obj, object_frame: str | None = None) -> RobotFields:
    """The robot-stack fields of a plan (module docstring).

    Args:
        result: a :class:`~reach_icr.planning.results.PlanResult`.
        hand: the hand it was planned with (same finger subset).
        obj: the object it was planned for (same scale).
        object_frame: the object frame's name (default: the object's name).
    """
    from .grasp_msgs import pre_grasp

    pts, nrm = _lift(obj.points), _lift(obj.normals)
    frames = {"object": object_frame or result.object_name, "palm": hand.palm_frame,
              "urdf_root": _urdf_root(str(hand.urdf_path)), "urdf": Path(hand.urdf_path).name}
    grasps = tuple(
        GraspFields(rank=int(g.rank),
                    joint_state=hand.joint_state({f.name: f.initial_configuration for f in g.fingers}),
                    pre_grasp=pre_grasp(g, hand).to_dict(),
                    fingers=tuple(_finger_fields(g, fr, hand, obj, pts, nrm) for fr in g.fingers))
        for g in result.results)
    return RobotFields(frames=frames, grasps=grasps)


def with_robot_fields(result, hand, obj, object_frame: str | None = None):
    """``result`` with :func:`robot_fields` attached (``PlanResult.robot``)."""
    return replace(result, robot=robot_fields(result, hand, obj, object_frame))


def plan_document(result, hand, obj, object_frame: str | None = None) -> dict:
    """The plan JSON with the robot-stack fields: ``PlanResult.to_dict()`` of a result that carries
    them (:func:`~reach_icr.planning.planner.plan` attaches them), computed here when it does not
    (a result read from an older file) or when ``object_frame`` renames the object frame.

    Returns:
        A JSON-ready dict.
    """
    if result.robot is None or object_frame is not None:
        result = with_robot_fields(result, hand, obj, object_frame)
    return result.to_dict()
