"""A planned grasp for a robot stack: the pre-grasp, and a ``moveit_msgs/Grasp``-shaped dict.

:func:`pre_grasp` backs the palm off along the approach direction and opens the fingers: each
finger's joints move so that its tip point leaves the surface along the reverse of its pad normal
(one damped least-squares step of ``opening`` metres through the tip Jacobian, clipped to the joint
limits), so the fingers clear the object while the palm approaches.

:func:`moveit_grasp` returns a plain dict in the shape of ``moveit_msgs/msg/Grasp`` (ROS 2 field
names; no ROS dependency), ready for ``rosidl_runtime_py.set_message_fields`` (docs/moveit.md):

- ``grasp_pose``: ``geometry_msgs/PoseStamped`` of the palm frame in ``frame_id`` (the object frame
  unless ``object_in_frame`` places the object in another frame);
- ``pre_grasp_posture`` / ``grasp_posture``: ``trajectory_msgs/JointTrajectory``, one point each,
  every joint of the hand by name (mimic joints included): the opened fingers, and the initial
  grasp's joint values;
- ``pre_grasp_approach`` / ``post_grasp_retreat``: ``moveit_msgs/GripperTranslation`` along the
  approach direction (in the palm frame, header ``frame_id`` = the palm link) and back;
- ``grasp_quality``: ``Q0`` of the initial grasp;
- ``max_contact_force``: ``-1.0`` (MoveIt: ``<= 0`` disables it): left for the user, who knows
  the object's mass and the hand's strength.

Poses are metres and radians; quaternions ``(x, y, z, w)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameterError

__all__ = ["PreGrasp", "moveit_grasp", "pre_grasp"]


@dataclass(frozen=True)
class PreGrasp:
    """Result of :func:`pre_grasp`."""

    palm_in_object: np.ndarray
    """``(4, 4)`` [m]: palm pose backed off along the approach direction, object frame."""
    backoff: float
    """Distance the palm moved back [m]."""
    joint_state: dict
    """``{joint name: value [rad or m]}``: every joint of the hand, fingers opened."""
    finger_q: dict
    """``{finger name: (k,) actuated joint values}`` of the opened fingers."""

    def to_dict(self) -> dict:
        """JSON-ready dict: ``palm_pose`` (``position``, ``quaternion_xyzw``), ``backoff``, ``joint_state``."""
        return {"palm_pose": _pose_dict(self.palm_in_object), "backoff": self.backoff,
                "joint_state": dict(self.joint_state)}


def _quat_xyzw(R: np.ndarray) -> list:
    import pinocchio as pin

    q = pin.Quaternion(np.asarray(R, dtype=float)).coeffs()  # x, y, z, w
    q = np.asarray(q, dtype=float)
    return (q if q[3] >= 0 else -q).tolist()


def _pose_dict(T: np.ndarray) -> dict:
    return {"position": np.asarray(T[:3, 3], dtype=float).tolist(), "quaternion_xyzw": _quat_xyzw(T[:3, :3])}


def _approach_in_object(grasp, hand) -> np.ndarray:
    a = np.asarray(grasp.palm_in_object, dtype=float)[:3, :3] @ np.asarray(hand.approach_direction, dtype=float)
    return a / np.linalg.norm(a)


def _opened(hand, finger, q, opening: float) -> np.ndarray:
    """Joint values moving the tip point back along the reverse pad normal by ``opening`` [m]
    (a damped least-squares step through the tip Jacobian, by central differences: mimic
    couplings included; clipped to the joint limits)."""
    q = np.asarray(q, dtype=float)
    _, pad = hand.tip_in_palm(finger, q)
    h = 1e-6
    J = np.empty((3, finger.n_joints))
    for i in range(finger.n_joints):
        e = np.zeros(finger.n_joints)
        e[i] = h
        J[:, i] = (hand.tip_in_palm(finger, q + e)[0] - hand.tip_in_palm(finger, q - e)[0]) / (2 * h)
    dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(3), -opening * pad)
    return np.clip(q + dq, finger.lower, finger.upper)


def pre_grasp(grasp, hand, backoff: float = 0.05, opening: float = 0.02) -> PreGrasp:
    """The pre-grasp of a planned grasp (module docstring).

    Args:
        grasp: a :class:`~reach_icr.planning.planner.PlannedGrasp`.
        hand: the hand it was planned with (same finger subset).
        backoff: how far the palm backs off along the approach direction [m], >= 0.
        opening: how far each fingertip moves back off the surface [m], >= 0.

    Returns:
        A :class:`PreGrasp`.

    Raises:
        InvalidParameterError: negative distances, or the hand does not have the grasp's fingers.
    """
    if not (backoff >= 0 and opening >= 0):
        raise InvalidParameterError(f"backoff and opening must be >= 0 [m], got {backoff} and {opening}")
    T = np.array(grasp.palm_in_object, dtype=float)
    T[:3, 3] -= backoff * _approach_in_object(grasp, hand)
    finger_q = {}
    for f in grasp.fingers:
        finger = hand.finger(f.name)
        finger_q[f.name] = _opened(hand, finger, f.initial_configuration, opening)
    return PreGrasp(palm_in_object=T, backoff=float(backoff), joint_state=hand.joint_state(finger_q),
                    finger_q=finger_q)


def _stamp() -> dict:
    return {"sec": 0, "nanosec": 0}


def _trajectory(state: dict, frame_id: str) -> dict:
    return {"header": {"frame_id": frame_id, "stamp": _stamp()}, "joint_names": list(state),
            "points": [{"positions": [float(v) for v in state.values()], "velocities": [], "accelerations": [],
                        "effort": [], "time_from_start": _stamp()}]}


def _translation(vector, frame_id: str, desired: float, minimum: float) -> dict:
    v = [float(x) for x in vector]
    return {"direction": {"header": {"frame_id": frame_id, "stamp": _stamp()},
                          "vector": {"x": v[0], "y": v[1], "z": v[2]}},
            "desired_distance": float(desired), "min_distance": float(minimum)}


def moveit_grasp(grasp, hand, frame_id: str, object_in_frame=None, grasp_id: str | None = None,
                 approach_distance: float = 0.05, min_distance: float = 0.02, opening: float = 0.02) -> dict:
    """A ``moveit_msgs/Grasp``-shaped dict of a planned grasp (module docstring).

    Args:
        grasp: a :class:`~reach_icr.planning.planner.PlannedGrasp`.
        hand: the hand it was planned with.
        frame_id: the frame ``grasp_pose`` is expressed in (e.g. ``"world"`` or the object's frame).
        object_in_frame: ``(4, 4)`` pose of the object in ``frame_id`` [m]; identity when ``None``
            (``frame_id`` is the object's own frame).
        grasp_id: the message's ``id`` (default ``"reach_icr_rank_<rank>"``).
        approach_distance: desired approach and retreat distance [m].
        min_distance: their minimum [m] (``<= approach_distance``).
        opening: how far the pre-grasp posture opens each fingertip [m].

    Returns:
        A plain dict with the fields of ``moveit_msgs/msg/Grasp``.

    Raises:
        InvalidParameterError: bad distances or a bad ``object_in_frame``.
    """
    if not (0 <= min_distance <= approach_distance):
        raise InvalidParameterError(
            f"need 0 <= min_distance <= approach_distance [m], got {min_distance} and {approach_distance}")
    M = np.eye(4) if object_in_frame is None else np.asarray(object_in_frame, dtype=float)
    if M.shape != (4, 4) or not np.all(np.isfinite(M)) or not np.allclose(M[:3, :3] @ M[:3, :3].T, np.eye(3),
                                                                            atol=1e-6):
        raise InvalidParameterError("object_in_frame must be a finite (4, 4) rigid transform")
    palm = M @ np.asarray(grasp.palm_in_object, dtype=float)
    pose = _pose_dict(palm)
    x, y, z = pose["position"]
    qx, qy, qz, qw = pose["quaternion_xyzw"]
    closed = hand.joint_state({f.name: f.initial_configuration for f in grasp.fingers})
    opened = pre_grasp(grasp, hand, backoff=approach_distance, opening=opening).joint_state
    a = np.asarray(hand.approach_direction, dtype=float)
    return {
        "id": grasp_id or f"reach_icr_rank_{grasp.rank}",
        "pre_grasp_posture": _trajectory(opened, hand.palm_frame),
        "grasp_posture": _trajectory(closed, hand.palm_frame),
        "grasp_pose": {"header": {"frame_id": frame_id, "stamp": _stamp()},
                       "pose": {"position": {"x": x, "y": y, "z": z},
                                "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}},
        "grasp_quality": float(grasp.quality),
        "pre_grasp_approach": _translation(a, hand.palm_frame, approach_distance, min_distance),
        "post_grasp_retreat": _translation(-a, hand.palm_frame, approach_distance, min_distance),
        "post_place_retreat": _translation(-a, hand.palm_frame, approach_distance, min_distance),
        "max_contact_force": -1.0,
        "allowed_touch_objects": [],
    }
