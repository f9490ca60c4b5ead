"""Candidate palm poses around an object, and the up-front size check.

For an approach direction ``d`` (object frame, from the palm towards the object; a Fibonacci
sphere, or evenly spaced in the plane for a planar hand), a roll angle ``phi`` about ``d`` and a
stand-off ``s``:

- the palm's rotation maps the hand's ``approach_direction`` ``a`` onto ``d`` (shortest arc),
  then rolls by ``phi`` about ``d``;
- the palm is placed so that the object's centre lies, in the palm frame, at
  ``c_lat + (h + s) a``: ``c_lat`` is the fingertip workspace centre with its ``a`` component
  removed, ``h = max_p (c - p) . d`` the object's extent from its centre towards the palm. So
  ``s`` is the gap between the palm's ``a = 0`` plane and the object's nearest point along the
  approach axis [m]. Default stand-offs are fractions (``standoff_fractions``) of the workspace
  depth along ``a``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .. import defaults
from ..errors import InvalidParameterError, ObjectTooLargeError
from ..frames import inverse, rotation_a_to_d, rotvec
from ..limits import check_memory
from ..settings import PoseSearch

#: Bytes held per palm pose (the record and its 4x4 transform) [B].
POSE_BYTES = 1024
#: Bytes per surface point and finger of a pose's candidate filter (distance, masks) [B].
MASK_BYTES_PER_POINT = 10

__all__ = [
    "PalmPose",
    "candidate_palm_poses",
    "check_object_size",
    "default_standoffs",
    "fibonacci_sphere",
    "hand_span",
    "object_thickness",
    "palm_poses",
]


def _ro(a) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class PalmPose:
    """One candidate palm pose."""

    index: int
    """Position in the candidate list (ties are broken by it)."""
    palm_in_object: np.ndarray
    """``(4, 4)`` float [m]: pose of the palm frame in the object frame."""
    direction: np.ndarray
    """``(3,)`` float [-]: approach direction, object frame."""
    roll: float
    """Roll about the approach direction [rad]."""
    standoff: float
    """Gap between the palm plane and the object along the approach [m]."""

    @property
    def transform_object_to_palm(self) -> np.ndarray:
        """``(4, 4)``: inverse of :attr:`palm_in_object` (the hand modules' pose argument)."""
        return inverse(np.asarray(self.palm_in_object))


def fibonacci_sphere(n: int) -> np.ndarray:
    """``(n, 3)`` unit vectors spread evenly over the sphere (golden-angle spiral)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(np.clip(1 - z * z, 0, None))
    phi = math.pi * (3 - math.sqrt(5)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def default_standoffs(hand, workspace, fractions=defaults.PLAN_STANDOFF_FRACTIONS) -> tuple:
    """Default stand-offs [m]: ``fractions`` of the fingertip workspace depth along the
    approach direction (from the palm plane, or the nearest tip sample if that is further)."""
    a = hand.approach_direction
    depth = np.concatenate([w.tip_in_palm @ a for w in workspace.fingers])
    lo, hi = max(float(depth.min()), 0.0), float(depth.max())
    return tuple(float(lo + f * (hi - lo)) for f in fractions)


def _directions(directions, planar: bool) -> np.ndarray:
    """``(n, 3)`` unit approach directions from a count or checked vectors (:class:`PoseSearch`)."""
    if isinstance(directions, int | np.integer):
        if planar:
            ang = 2 * math.pi * (np.arange(directions) + 0.5) / directions
            return np.column_stack([np.cos(ang), np.sin(ang), np.zeros(directions)])
        return fibonacci_sphere(int(directions))
    dirs = np.asarray(directions, dtype=float).reshape(-1, 3)
    return dirs / np.linalg.norm(dirs, axis=1)[:, None]


def _rolls(rolls, planar: bool) -> np.ndarray:
    """Roll angles [rad] from a count or checked angles (:class:`PoseSearch`)."""
    if isinstance(rolls, int | np.integer):
        return np.zeros(1) if planar else 2 * math.pi * np.arange(rolls) / rolls
    return np.asarray(rolls, dtype=float).reshape(-1)


def _check_pose_count(search, planar: bool, n_standoffs: int, n_points: int, n_fingers: int) -> None:
    """Refuse a pose grid whose poses and per-pose candidate masks would exceed the memory budget."""
    n_dirs = search.directions if isinstance(search.directions, int | np.integer) else len(search.directions)
    n_rolls = 1 if planar else (search.rolls if isinstance(search.rolls, int | np.integer) else len(search.rolls))
    n = float(n_dirs) * float(n_rolls) * float(n_standoffs)
    per_pose = POSE_BYTES + n_points * n_fingers * MASK_BYTES_PER_POINT
    check_memory(n * per_pose, f"the palm-pose grid ({n_dirs} directions x {n_rolls} rolls x {n_standoffs} "
                 f"stand-offs = {n:.3g} poses, with candidate masks over {n_points} points)",
                 "--directions, --rolls or --standoffs")


def palm_poses(hand, workspace, obj, search) -> list[PalmPose]:
    """Candidate palm poses (module docstring) for the :class:`~reach_icr.settings.PoseSearch` ``search``."""
    planar = bool(hand.planar) or obj.dim == 2
    stand = default_standoffs(hand, workspace, search.standoff_fractions) if search.standoffs is None \
        else search.standoffs
    _check_pose_count(search, planar, len(stand), len(obj.points), len(hand.fingers))
    dirs = _directions(search.directions, planar)
    roll_arr = _rolls(search.rolls, planar)
    a = np.asarray(hand.approach_direction, dtype=float)
    c_ws = np.asarray(workspace.center_in_palm, dtype=float)
    c_lat = c_ws - (c_ws @ a) * a
    pts = np.asarray(obj.points, dtype=float)
    c = np.asarray(obj.center, dtype=float)
    if obj.dim == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
        c = np.r_[c, 0.0]
    out = []
    for d in dirs:
        near = float(np.max((c - pts) @ d))
        R0 = rotation_a_to_d(a, d)
        for roll in roll_arr:
            R = rotvec(d, float(roll)) @ R0
            for s in stand:
                P = np.eye(4)
                P[:3, :3] = R
                P[:3, 3] = c - R @ c_lat - (near + s) * d
                if planar:  # keep the hand in the object's z = 0 plane
                    P[2, 3] = 0.0
                out.append(PalmPose(len(out), _ro(P), _ro(d), float(roll), float(s)))
    return out


def candidate_palm_poses(
    hand,
    workspace,
    obj,
    directions: int | np.ndarray = defaults.PLAN_DIRECTIONS,
    standoffs=None,
    rolls: int | np.ndarray = defaults.PLAN_ROLLS,
) -> list:
    """Candidate palm poses around an object (module docstring).

    Args:
        hand: the hand.
        workspace: its workspaces.
        obj: the object (object frame).
        directions: number of approach directions (Fibonacci sphere; evenly spaced in the
            ``z = 0`` plane for a planar hand) or an ``(n, 3)`` array of them.
        standoffs: stand-offs [m]; :func:`default_standoffs` if ``None``.
        rolls: number of roll angles evenly spaced in ``[0, 2 pi)`` (1 for a planar hand) or
            an array of angles [rad].

    Returns:
        A list of ``(palm_in_object (4, 4), direction (3,), roll [rad], standoff [m])``.
    """
    search = PoseSearch(directions=directions, rolls=rolls, standoffs=standoffs)
    return [(p.palm_in_object, p.direction, p.roll, p.standoff) for p in palm_poses(hand, workspace, obj, search)]


# ---------------------------------------------------------------------------------------------
# size check
def _extreme_points(pts: np.ndarray) -> np.ndarray:
    """The points of ``pts`` that can be farthest from anything: its convex hull's vertices,
    computed in the points' affine span (a prismatic finger's tips lie on a segment, where a
    full-dimensional hull fails)."""
    centred = pts - pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    rank = int(np.sum(sv > 1e-9 * max(float(sv[0]), 1e-300))) if len(sv) else 0
    if rank == 0:
        return pts[:1]
    proj = centred @ vt[:rank].T
    if rank == 1:
        return pts[[int(np.argmin(proj[:, 0])), int(np.argmax(proj[:, 0]))]]
    try:
        return pts[ConvexHull(proj).vertices]
    except (QhullError, ValueError):  # pragma: no cover - numerically flat beyond the SVD's view
        return pts


def hand_span(hand, workspace) -> float:
    """Largest distance between the tip points of two different selected fingers [m]
    (over the workspace samples, from their extreme points; memory stays bounded)."""
    ext = [_extreme_points(w.tip_in_palm[:, :2] if hand.planar else w.tip_in_palm) for w in workspace.fingers]
    best = 0.0
    for i in range(len(ext)):
        for j in range(i + 1, len(ext)):
            for s in range(0, len(ext[i]), 512):  # blocks of 512 x |ext_j| distances
                dd = np.linalg.norm(ext[i][s : s + 512, None, :] - ext[j][None, :, :], axis=2)
                best = max(best, float(dd.max()))
    return best


def object_thickness(obj, max_sources: int = defaults.PLAN_THICKNESS_SOURCES) -> float:
    """Thickness of the object's thinnest part [m], an estimate.

    From each of up to ``max_sources`` surface points ``p`` (evenly strided), a ray goes into
    the object along ``-n``; its exit is approximated by the nearest surface point ``q`` ahead
    of ``p`` (``(q - p) . (-n) > 0``) whose normal faces away from ``n`` (``n_q . n < 0``) and
    that lies within the local point spacing of the ray. The smallest such distance over all
    rays is returned (``inf`` when no ray finds an exit).
    """
    pts = np.asarray(obj.points, dtype=float)
    nrm = np.asarray(obj.normals, dtype=float)
    N = len(pts)
    ip, ix = obj.neighbor_indptr, obj.neighbor_indices
    src = np.repeat(np.arange(N), np.diff(ip))
    spacing = float(np.median(np.linalg.norm(pts[src] - pts[ix], axis=1))) if len(ix) else 0.0
    tol = 1.5 * spacing
    step = max(1, N // max_sources)
    best = np.inf
    for s in range(0, N, 256 * step):
        ids = np.arange(s, min(N, s + 256 * step), step)
        P, n = pts[ids], nrm[ids]
        rel = pts[None, :, :] - P[:, None, :]
        along = -np.einsum("bnd,bd->bn", rel, n)
        perp2 = np.einsum("bnd,bnd->bn", rel, rel) - along**2
        ok = (along > tol) & (perp2 <= tol * tol) & ((nrm @ n.T).T < 0)
        if ok.any():
            best = min(best, float(np.where(ok, along, np.inf).min()))
    return best


def check_object_size(obj, hand, workspace, factor: float = defaults.PLAN_SIZE_FACTOR,
                      max_sources: int = defaults.PLAN_THICKNESS_SOURCES) -> None:
    """Raise :class:`ObjectTooLargeError` when even the object's thinnest part is far wider
    than the hand can open: ``thickness + 2 r > factor * span`` (``r`` the smallest tip radius,
    ``span`` from :func:`hand_span`)."""
    if hand.n_fingers < 2:
        raise InvalidParameterError(
            f"planning needs at least 2 fingers, got {hand.n_fingers} ({', '.join(hand.finger_names)})"
        )
    span = hand_span(hand, workspace)
    thick = object_thickness(obj, max_sources)
    r = min(f.tip_radius for f in hand.fingers)
    if math.isfinite(thick) and thick + 2 * r > factor * span:
        raise ObjectTooLargeError(
            f"object '{obj.name}' is too large for hand '{hand.name}': its thinnest part is about "
            f"{thick:.4g} m thick, but the fingertips of {', '.join(hand.finger_names)} span at most "
            f"{span:.4g} m apart; scale the object down (--object-scale) or use a larger hand"
        )
