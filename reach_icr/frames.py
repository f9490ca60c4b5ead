"""Rigid transforms and rotations, written once for the hand and the planner.

Frame names go in variable names: ``palm_in_object`` is the palm frame's pose in the object
frame (``x_object = R x_palm + t``), and :func:`inverse` gives ``transform_object_to_palm``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import InvalidParameterError

__all__ = ["inverse", "quat_to_matrix", "quat_xyzw", "rotation_a_to_d", "rotvec"]


def inverse(T: np.ndarray) -> np.ndarray:
    """``(4, 4)`` inverse of a rigid transform (rotation transposed; no general matrix inverse)."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def quat_xyzw(R: np.ndarray) -> np.ndarray:
    """``(4,)`` quaternion ``(x, y, z, w)`` of rotation matrix ``R``, with ``w >= 0``."""
    q = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()
    return q if q[3] >= 0 else -q


def quat_to_matrix(q) -> np.ndarray:
    """``(3, 3)`` rotation of quaternion ``q`` = ``(x, y, z, w)`` (normalized first).

    Raises:
        InvalidParameterError: not 4 finite numbers, or all zero.
    """
    q = np.asarray(q, dtype=float).reshape(4)
    if not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-12:
        raise InvalidParameterError(f"quaternion_xyzw must be 4 finite numbers, not all zero; got {q.tolist()}")
    return Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()


def rotvec(axis: np.ndarray, angle: float) -> np.ndarray:
    """``(3, 3)`` rotation by ``angle`` [rad] about unit ``axis``."""
    return Rotation.from_rotvec(np.asarray(axis, dtype=float) * angle).as_matrix()


def rotation_a_to_d(a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Shortest-arc rotation taking unit ``a`` to unit ``d`` (a fixed half turn when opposite)."""
    v = np.cross(a, d)
    s, c = float(np.linalg.norm(v)), float(a @ d)
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        p = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
        axis = np.cross(a, p)
        return rotvec(axis / np.linalg.norm(axis), math.pi)
    return rotvec(v / s, math.atan2(s, c))
