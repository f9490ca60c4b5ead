"""The plan JSON for robot stacks: schema version, units, frames, contacts, tip poses, joint states.

:func:`plan_document` is :meth:`PlanResult.to_dict() <reach_icr.planning.planner.PlanResult.to_dict>`
plus what a MoveIt, Drake or MuJoCo user needs to act on a plan without reading our code
(docs/schema.md; the JSON Schema is ``reach_icr/planning/plan.schema.json``):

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
  (the tip point at the initial contact, ``p + tip_radius * n`` when IK is exact) and
  ``tolerance_mm`` (radius of the largest geodesic disc around the initial contact inside the
  region, :func:`reach_icr.icr.measures.region_tolerance`).

A 2D object's points and normals are lifted to ``z = 0``. Keys already present (from a newer
planner) are kept, not overwritten.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..icr.measures import region_tolerance
from .grasp_msgs import _pose_dict, pre_grasp

__all__ = ["SCHEMA_PATH", "SCHEMA_VERSION", "UNITS", "load_schema", "plan_document"]

SCHEMA_VERSION = "1.0"
UNITS = {"length": "m", "angle": "rad"}
SCHEMA_PATH = Path(__file__).with_name("plan.schema.json")


def load_schema() -> dict:
    """The JSON Schema (draft 2020-12) of every command's JSON output; ``$defs`` per command."""
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def _urdf_root(hand) -> str:
    import yourdfpy

    robot = yourdfpy.URDF.load(str(hand.urdf_path), build_scene_graph=False, load_meshes=False,
                               load_collision_meshes=False)
    children = {j.child for j in robot.joint_map.values()}
    roots = [name for name in robot.link_map if name not in children]
    return roots[0] if roots else ""


def _lift(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return np.c_[a, np.zeros(len(a))] if a.shape[1] == 2 else a


def _pose(T: np.ndarray) -> dict:

    return _pose_dict(T)


def _tip_frame_in_object(hand, finger, q, palm_in_object) -> np.ndarray:
    import pinocchio as pin

    model, data = hand.model, hand.model.createData()
    pin.framesForwardKinematics(model, data, hand.configuration({finger.name: q}))
    tip_in_world = np.asarray(data.oMf[model.getFrameId(finger.tip_frame)].homogeneous)
    return np.asarray(palm_in_object, dtype=float) @ np.linalg.inv(hand.palm_in_world) @ tip_in_world


def _finger_extras(grasp, fr, hand, obj, pts, nrm) -> dict:

    finger = hand.finger(fr.name)
    region = np.asarray(fr.region, dtype=np.int64)
    T_tip = _tip_frame_in_object(hand, finger, fr.initial_configuration, grasp.palm_in_object)
    tip_point, _ = hand.tip_in_palm(finger, fr.initial_configuration)
    P = np.asarray(grasp.palm_in_object, dtype=float)
    return {
        "contact_points": pts[region].tolist(),
        "contact_normals": nrm[region].tolist(),
        "tip_pose": _pose(T_tip),
        "tip_point": (P[:3, :3] @ tip_point + P[:3, 3]).tolist(),
        "tolerance_mm": 1e3 * float(region_tolerance(obj, region, int(fr.initial_contact))),
    }


def plan_document(result, hand, obj, object_frame: str | None = None) -> dict:
    """The plan JSON with the robot-stack fields (module docstring).

    Args:
        result: a :class:`~reach_icr.planning.planner.PlanResult`.
        hand: the hand it was planned with (same finger subset).
        obj: the object it was planned for (same scale).
        object_frame: the object frame's name (default: the object's name).

    Returns:
        A JSON-ready dict.
    """

    doc = result.to_dict()
    pts, nrm = _lift(obj.points), _lift(obj.normals)
    doc.setdefault("schema_version", SCHEMA_VERSION)
    doc.setdefault("units", dict(UNITS))
    doc.setdefault("frames", {"object": object_frame or result.object_name, "palm": hand.palm_frame,
                              "urdf_root": _urdf_root(hand), "urdf": Path(hand.urdf_path).name})
    for grasp, rd in zip(result.results, doc["results"]):
        rd.setdefault("joint_state", hand.joint_state({f.name: f.initial_configuration for f in grasp.fingers}))
        rd.setdefault("pre_grasp", pre_grasp(grasp, hand).to_dict())
        for fr, fd in zip(grasp.fingers, rd["fingers"]):
            for k, v in _finger_extras(grasp, fr, hand, obj, pts, nrm).items():
                fd.setdefault(k, v)
    return doc
