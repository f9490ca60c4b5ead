"""Reachability filter: which surface points each finger can touch from a palm pose.

Frames and poses
----------------
- Surface points and normals are in the **object frame** (``SurfaceModel.points``).
- Workspaces, tip points and pad normals are in the **palm frame** (see :mod:`reach_icr.hand.model`).
- A palm pose is given as ``transform_object_to_palm``: the ``(4, 4)`` homogeneous matrix that
  maps object coordinates to palm coordinates, ``x_palm = R x_object + t``. It is the inverse of
  the palm's pose in the object frame (``palm_in_object``); :func:`palm_pose_inverse` converts
  between the two. A ``pinocchio.SE3`` or a ``(R, t)`` pair is accepted too.
- 2D objects (points ``(N, 2)``) are lifted to the object's ``z = 0`` plane; for a planar hand
  the transform should then rotate about ``z`` only and translate in ``x, y``.

Filter
------
For finger ``f`` (tip radius ``r``, pad cone half-angle ``theta``), surface point ``p`` with
outward unit normal ``n`` is a **candidate** when, in the palm frame,

1. some workspace sample's tip point lies within ``tolerance`` of the tip target ``p + r n``, and
2. among the ``n_neighbours`` nearest such samples, one has a pad normal ``u`` with
   ``u . (-n) >= cos(theta)``.

One KD-tree query per finger covers all points at once.

IK lives in :mod:`reach_icr.hand.ik`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError, NonFiniteInputError
from ..frames import inverse
from .model import Finger, Hand
from .workspace import FingerWorkspace, HandWorkspace

__all__ = [
    "CandidateMask",
    "as_transform",
    "candidate_mask",
    "evenly_spread",
    "palm_pose_inverse",
    "surface_in_palm",
]


# ---------------------------------------------------------------------------------------------
# frames
def as_transform(pose) -> np.ndarray:
    """A rigid transform as a ``(4, 4)`` float matrix.

    Args:
        pose: ``(4, 4)`` homogeneous matrix, ``(3, 3)`` 2D homogeneous matrix (rotation about
            ``z`` plus an ``x, y`` translation), ``pinocchio.SE3``, or a ``(R (3, 3), t (3,))``
            pair.

    Raises:
        InvalidParameterError: not a proper rigid transform.
    """
    if hasattr(pose, "homogeneous"):
        T = np.asarray(pose.homogeneous, dtype=float)
    elif isinstance(pose, tuple) and len(pose) == 2:
        T = np.eye(4)
        T[:3, :3] = np.asarray(pose[0], dtype=float)
        T[:3, 3] = np.asarray(pose[1], dtype=float).reshape(3)
    else:
        A = np.asarray(pose, dtype=float)
        if A.shape == (3, 3):
            T = np.eye(4)
            T[:2, :2] = A[:2, :2]
            T[:2, 3] = A[:2, 2]
        elif A.shape == (4, 4):
            T = A.copy()
        else:
            raise InvalidParameterError(f"a pose must be a 4x4 (or 2D 3x3) matrix, got {A.shape}")
    R = T[:3, :3]
    # np.allclose's tests (|a - b| <= 1e-8 + 1e-5 |b|) written out: this runs once per collision check
    if (
        not np.isfinite(T).all()
        or not (np.abs(R @ R.T - _EYE3) <= _ORTHO_TOL).all()
        or np.dot(np.cross(R[0], R[1]), R[2]) < 0
        or not (np.abs(T[3] - _LAST_ROW) <= _LAST_ROW_TOL).all()
    ):
        raise InvalidParameterError("a pose must be a finite rigid transform (proper rotation)")
    return T


_EYE3 = np.eye(3)
_ORTHO_TOL = 1e-8 + 1e-5 * _EYE3
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_LAST_ROW_TOL = 1e-8 + 1e-5 * _LAST_ROW


def palm_pose_inverse(transform) -> np.ndarray:
    """Inverse rigid transform: ``palm_in_object`` <-> ``transform_object_to_palm``."""
    return inverse(as_transform(transform))


def _surface_arrays(surface) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(surface, "points") and hasattr(surface, "normals"):
        pts, nrm = surface.points, surface.normals
    else:
        pts, nrm = surface
    pts = np.asarray(pts, dtype=float)
    nrm = np.asarray(nrm, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or nrm.shape != pts.shape:
        raise InvalidParameterError(
            f"surface points and normals must both be (N, 2) or (N, 3); got {pts.shape}, "
            f"{nrm.shape}"
        )
    if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(nrm))):
        raise NonFiniteInputError("surface points or normals contain NaN or infinity")
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
        nrm = np.column_stack([nrm, np.zeros(len(nrm))])
    return pts, nrm


def surface_in_palm(surface, transform_object_to_palm) -> tuple[np.ndarray, np.ndarray]:
    """Surface points and normals in the palm frame.

    Args:
        surface: a ``SurfaceModel`` or a ``(points (N, d), normals (N, d))`` pair, object frame.
        transform_object_to_palm: palm pose (see the module docstring).

    Returns:
        ``(points_in_palm (N, 3) [m], normals_in_palm (N, 3) [-])``.
    """
    pts, nrm = _surface_arrays(surface)
    T = as_transform(transform_object_to_palm)
    R, t = T[:3, :3], T[:3, 3]
    return pts @ R.T + t, nrm @ R.T


# ---------------------------------------------------------------------------------------------
# filter
@dataclass(frozen=True, eq=False)
class CandidateMask:
    """Result of :func:`candidate_mask` for one palm pose."""

    fingers: tuple[str, ...]
    """Finger names, one per row."""
    mask: np.ndarray
    """``(F, N)`` bool: point ``i`` is a candidate for finger ``f``."""
    seed_samples: np.ndarray
    """``(F, N, S)`` int: workspace sample indices (nearest first) that pass both tests, for
    IK seeds; ``-1`` pads rows with fewer than ``S``."""
    n_candidates: np.ndarray
    """``(F,)`` int: candidates per finger."""
    tolerance: float
    """Distance tolerance used [m]."""
    time_s: float
    """Wall time [s]."""


def evenly_spread(row: np.ndarray, count: int) -> np.ndarray:
    """``(k,)`` int64, sorted: at most ``count`` of the points where ``row`` (``(N,)`` bool) is
    true, evenly spread over them in index order (all of them when there are no more); the
    planner's probe and its confirmed-points search pick the contacts they try this way."""
    idx = np.flatnonzero(row)
    return np.unique(idx[np.linspace(0, len(idx) - 1, min(len(idx), count)).round().astype(np.int64)])


def _check_positive(name, val, integer=False):
    ok = isinstance(val, int | float | np.integer | np.floating) and not isinstance(val, bool)
    if not ok or not np.isfinite(val) or val <= 0 or (integer and int(val) != val):
        kind = "a positive integer" if integer else "a positive number"
        raise InvalidParameterError(f"{name} must be {kind}, got {val!r}")


def _finger_query(
    ws: FingerWorkspace,
    finger: Finger,
    targets: np.ndarray,
    normals: np.ndarray,
    tolerance: float,
    n_neighbours: int,
    n_seeds: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Mask ``(N,)`` and seeds ``(N, S)`` of one finger (vectorized over the points)."""
    n = len(targets)
    mask = np.zeros(n, dtype=bool)
    seeds = np.full((n, n_seeds), -1, dtype=np.int64)
    lo, hi = ws.tip_bounds
    lo, hi = lo - tolerance, hi + tolerance
    inside = np.flatnonzero(np.all((targets >= lo) & (targets <= hi), axis=1))
    if inside.size == 0:
        return mask, seeds
    k = min(n_neighbours, ws.n_samples)
    dist, idx = ws.tree.query(targets[inside], k=k, distance_upper_bound=tolerance)
    dist, idx = dist.reshape(len(inside), k), idx.reshape(len(inside), k)
    valid = idx < ws.n_samples
    safe = np.where(valid, idx, 0)
    cos = -np.einsum("ijk,ik->ij", ws.pad_in_palm[safe], normals[inside])
    ok = valid & (cos >= finger.cos_pad_half_angle - 1e-12)
    mask[inside] = ok.any(axis=1)
    # first n_seeds passing samples per row, nearest first (query results are sorted)
    order = np.argsort(~ok, axis=1, kind="stable")[:, :n_seeds]
    chosen = np.take_along_axis(np.where(ok, idx, -1), order, axis=1)
    seeds[inside, : chosen.shape[1]] = chosen
    return mask, seeds


def candidate_mask(
    hand: Hand,
    workspace: HandWorkspace,
    surface,
    transform_object_to_palm,
    tolerance: float | None = None,
    n_neighbours: int = defaults.REACH_NEIGHBOURS,
    n_seeds: int = defaults.IK_SEEDS,
) -> CandidateMask:
    """Reachability filter: which surface points each selected finger can touch.

    Args:
        hand: the hand.
        workspace: its workspaces (from :func:`reach_icr.hand.workspace.build_workspace`).
        surface: ``SurfaceModel`` or ``(points (N, d), normals (N, d))``, object frame.
        transform_object_to_palm: palm pose (module docstring).
        tolerance: distance from a tip target to the nearest usable sample [m]; the hand's
            ``reach_tolerance`` if ``None``.
        n_neighbours: samples examined around each target for the pad test.
        n_seeds: IK seeds kept per point.

    Returns:
        A frozen :class:`CandidateMask` (rows in the hand's finger order).
    """
    t0 = time.perf_counter()
    tol = hand.reach_tolerance if tolerance is None else tolerance
    _check_positive("tolerance", tol)
    _check_positive("n_neighbours", n_neighbours, integer=True)
    _check_positive("n_seeds", n_seeds, integer=True)
    pts, nrm = surface_in_palm(surface, transform_object_to_palm)
    masks, seeds = [], []
    for f in hand.fingers:
        m, s = _finger_query(
            workspace.of(f), f, pts + f.tip_radius * nrm, nrm, tol, int(n_neighbours), n_seeds
        )
        masks.append(m)
        seeds.append(s)
    mask = np.array(masks).reshape(hand.n_fingers, len(pts))
    seed_arr = np.array(seeds).reshape(hand.n_fingers, len(pts), int(n_seeds))
    for a in (mask, seed_arr):
        a.setflags(write=False)
    counts = mask.sum(axis=1)
    counts.setflags(write=False)
    return CandidateMask(
        fingers=hand.finger_names,
        mask=mask,
        seed_samples=seed_arr,
        n_candidates=counts,
        tolerance=float(tol),
        time_s=time.perf_counter() - t0,
    )


# ---------------------------------------------------------------------------------------------
# IK
