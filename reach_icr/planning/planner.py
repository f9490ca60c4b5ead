"""Hand-aware planning: a palm-pose search for reachable independent contact regions.

This is where the hand half (:mod:`~reach_icr.hand.model`, :mod:`~reach_icr.hand.workspace`,
:mod:`~reach_icr.hand.reach`, :mod:`~reach_icr.hand.collision`) meets the geometry half
(:mod:`~reach_icr.icr.regions`, :mod:`~reach_icr.icr.extension`). The geometry layer only ever sees the
hand as a boolean candidate mask per finger.

Frames
------
Object points are in the **object frame**. A palm pose is reported as ``palm_in_object`` (the
palm frame's pose in the object frame, ``x_object = R x_palm + t``); the hand modules take its
inverse ``transform_object_to_palm``. Joint values are in the hand's URDF units [rad or m].

Candidate palm poses
--------------------
For an approach direction ``d`` (object frame, from the palm towards the object; a Fibonacci
sphere, or evenly spaced in the plane for a planar hand), a roll angle ``phi`` about ``d`` and a
stand-off ``s``:

- the palm's rotation maps the hand's ``approach_direction`` ``a`` onto ``d`` (shortest arc),
  then rolls by ``phi`` about ``d``;
- the palm is placed so that the object's centre lies, in the palm frame, at
  ``c_lat + (h + s) a``: ``c_lat`` is the fingertip workspace centre with its ``a`` component
  removed, ``h = max_p (c - p) . d`` the object's extent from its centre towards the palm. So
  ``s`` is the gap between the palm's ``a = 0`` plane and the object's nearest point along the
  approach axis [m]. Default stand-offs are fractions (``PLAN_STANDOFF_FRACTIONS``) of the
  workspace depth along ``a``.

Per pose (stages, timed separately)
-----------------------------------
1. ``filter``: palm and resting fingers against the object (FCL), then the reachability filter
   (:func:`~reach_icr.hand.reach.candidate_mask`). Poses where a finger has no candidate are dropped.
2. ``initial_grasp``: one point per finger from its candidates, maximising ``Q``. ``Q`` is the
   smallest value over directions ``u`` of the grasp's support function ``max_w u . w``; during
   the search it is evaluated over a fixed set of ``PLAN_SEARCH_DIRECTIONS`` unit directions
   (an upper bound of ``Q`` that is exact in the limit, and separable per finger, so all moves
   of a finger are scored in one array operation). Seeded random restarts pick the starts; a
   local search on the surface neighbour graph (moves to points within ``PLAN_LOCAL_RINGS``
   rings, candidates only) climbs from each; the distinct end points are re-ranked by the exact
   ``Q`` (Qhull). The best one whose contacts are confirmed by IK, collision-free against the
   object, and free of finger-finger contact becomes the initial grasp.
3. ``icr``: :func:`~reach_icr.icr.regions.compute_icr` with the candidate mask; ``extension``
   (optional): :func:`~reach_icr.icr.extension.extend_icr` with the same mask.
4. ``ik`` / ``collision``: every region point gets an IK solution that is collision-free
   against the object (seeds: a confirmed neighbour's configuration, then workspace samples).
   Points are confirmed by breadth-first waves from the initial contact, so each final region
   is the connected component of confirmed points containing the initial contact. Removing
   points keeps the guarantee of a sound region (every placement of the smaller region is a
   placement of the larger one).
5. ``collision``: finger-finger and finger-palm contact for sampled placements (one region point
   per finger, with configurations), within ``finger_pair_budget`` checks; counted, reported.

Skipping poses that cannot win
------------------------------
Each stage only removes points, so the product of the candidate counts bounds the ICR volume,
and the ICR volume bounds the confirmed volume (without extension). Poses are searched in order
of the first bound (at most ``pose_budget`` of them), confirmed in order of the second, and a
pose is skipped as soon as its bound cannot beat the ``top``-th best confirmed score.
With extension the second bound does not hold, and only the first is used.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError, ObjectTooLargeError

__all__ = [
    "FingerResult",
    "PlanResult",
    "PlannedGrasp",
    "candidate_palm_poses",
    "hand_span",
    "object_thickness",
    "plan",
]


# ---------------------------------------------------------------------------------------------
# result types
def _ro(a, dtype=None) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class FingerResult:
    """One finger of a planned grasp: its region and a joint configuration per region point."""

    name: str
    """Finger name."""
    tip_frame: str
    """URDF frame of the fingertip."""
    tip_radius: float
    """Offset from the surface to the tip point along the outward normal [m]."""
    joint_names: tuple[str, ...]
    """The finger's joints, palm to tip."""
    region: np.ndarray
    """``(n,)`` int: surface point indices of the finger's region (sorted)."""
    configurations: np.ndarray
    """``(n, k)`` float [rad or m]: joint values putting the tip on ``region[j]``, row ``j``."""
    initial_contact: int
    """Surface point index of the initial grasp for this finger (a member of :attr:`region`)."""
    initial_configuration: np.ndarray
    """``(k,)`` float [rad or m]: joint values at the initial contact."""

    def configuration_of(self, point: int) -> np.ndarray:
        """``(k,)`` joint values for region point ``point``.

        Raises:
            InvalidParameterError: ``point`` is not in the region.
        """
        j = np.searchsorted(self.region, int(point))
        if j >= len(self.region) or self.region[j] != int(point):
            raise InvalidParameterError(f"point {point} is not in the region of finger '{self.name}'")
        return self.configurations[j]

    def to_dict(self) -> dict:
        """JSON-ready dict (keys of the ``fingers`` list of the plan JSON)."""
        return {
            "name": self.name,
            "tip_frame": self.tip_frame,
            "tip_radius": self.tip_radius,
            "joint_names": list(self.joint_names),
            "region": self.region.tolist(),
            "configurations": self.configurations.tolist(),
            "initial_contact": self.initial_contact,
            "initial_configuration": self.initial_configuration.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> FingerResult:
        """Rebuild from :meth:`to_dict` output."""
        k = len(d["joint_names"])
        return cls(
            name=str(d["name"]),
            tip_frame=str(d["tip_frame"]),
            tip_radius=float(d["tip_radius"]),
            joint_names=tuple(d["joint_names"]),
            region=_ro(d["region"], np.int64).reshape(-1),
            configurations=_ro(d["configurations"], float).reshape(-1, k),
            initial_contact=int(d["initial_contact"]),
            initial_configuration=_ro(d["initial_configuration"], float).reshape(k),
        )


@dataclass(frozen=True, eq=False)
class PlannedGrasp:
    """One ranked palm pose with its reachable regions."""

    rank: int
    """1 for the best pose."""
    palm_in_object: np.ndarray
    """``(4, 4)`` float [m]: pose of the palm frame in the object frame."""
    approach_direction: np.ndarray
    """``(3,)`` float [-]: approach direction of the candidate pose, object frame."""
    roll: float
    """Roll of the candidate pose about the approach direction [rad]."""
    standoff: float
    """Stand-off of the candidate pose [m] (module docstring)."""
    grasp: np.ndarray
    """``(n,)`` int: initial contact per finger."""
    quality: float
    """``Q0`` of the initial grasp."""
    regions: tuple
    """``n`` sorted int arrays: the confirmed (reachable, collision-free) regions."""
    score: float
    """Ranking score (``volume``, smallest region size, or ``Q0``)."""
    icr_volume: int
    """Volume of the regions before IK/collision confirmation (after extension, if any)."""
    extension: str | None
    """Extension method applied (``paper``/``certified``) or ``None``."""
    fingers: tuple
    """One :class:`FingerResult` per finger, in the hand's finger order."""
    finger_pair_checks: int
    """Placements checked for finger-finger / finger-palm contact (sampled, within budget)."""
    finger_pair_collisions: int
    """Of those, in contact."""

    @property
    def volume(self) -> int:
        """Product of the confirmed region sizes."""
        return int(np.prod([len(r) for r in self.regions], dtype=object))

    @property
    def sizes(self) -> tuple:
        """Number of points per confirmed region."""
        return tuple(len(r) for r in self.regions)

    @property
    def position(self) -> np.ndarray:
        """``(3,)`` [m]: palm origin in the object frame."""
        return self.palm_in_object[:3, 3].copy()

    @property
    def quaternion_xyzw(self) -> np.ndarray:
        """``(4,)`` [-]: palm orientation in the object frame, ``(x, y, z, w)``, ``w >= 0``."""
        return _quat_xyzw(self.palm_in_object[:3, :3])

    @property
    def transform_object_to_palm(self) -> np.ndarray:
        """``(4, 4)``: inverse of :attr:`palm_in_object` (the hand modules' pose argument)."""
        return _inverse(self.palm_in_object)

    def finger(self, name: str) -> FingerResult:
        """The :class:`FingerResult` of finger ``name``."""
        for f in self.fingers:
            if f.name == name:
                return f
        raise InvalidParameterError(
            f"no finger '{name}' in this grasp (fingers: {', '.join(f.name for f in self.fingers)})"
        )

    def initial_configurations(self) -> dict:
        """``{finger name: (k,) joint values}`` at the initial grasp."""
        return {f.name: f.initial_configuration for f in self.fingers}

    def to_moveit_grasp(self, hand, frame_id: str, **options) -> dict:
        """A plain dict shaped like ``moveit_msgs/Grasp`` (no ROS needed): see
        :func:`reach_icr.planning.grasp_msgs.moveit_grasp` (``hand``: the hand planned with)."""
        from .grasp_msgs import moveit_grasp

        return moveit_grasp(self, hand, frame_id, **options)

    def to_dict(self) -> dict:
        """JSON-ready dict (one entry of the plan JSON's ``results``)."""
        return {
            "rank": self.rank,
            "palm_pose": {
                "position": self.position.tolist(),
                "quaternion_xyzw": self.quaternion_xyzw.tolist(),
            },
            "approach_direction": self.approach_direction.tolist(),
            "roll": self.roll,
            "standoff": self.standoff,
            "grasp": self.grasp.tolist(),
            "quality": self.quality,
            "regions": [r.tolist() for r in self.regions],
            "volume": self.volume,
            "score": self.score,
            "icr_volume": self.icr_volume,
            "extension": self.extension,
            "finger_collisions": {
                "checked": self.finger_pair_checks,
                "colliding": self.finger_pair_collisions,
            },
            "fingers": [f.to_dict() for f in self.fingers],
        }

    @classmethod
    def from_dict(cls, d: dict) -> PlannedGrasp:
        """Rebuild from :meth:`to_dict` output."""
        pose = d["palm_pose"]
        T = np.eye(4)
        T[:3, :3] = _quat_to_matrix(pose["quaternion_xyzw"])
        T[:3, 3] = np.asarray(pose["position"], dtype=float)
        fc = d.get("finger_collisions", {})
        return cls(
            rank=int(d["rank"]),
            palm_in_object=_ro(T),
            approach_direction=_ro(d.get("approach_direction", T[:3, :3] @ np.array([0.0, 0, 1])), float),
            roll=float(d.get("roll", 0.0)),
            standoff=float(d.get("standoff", 0.0)),
            grasp=_ro(d["grasp"], np.int64),
            quality=float(d["quality"]),
            regions=tuple(_ro(r, np.int64).reshape(-1) for r in d["regions"]),
            score=float(d.get("score", d.get("volume", 0))),
            icr_volume=int(d.get("icr_volume", d.get("volume", 0))),
            extension=d.get("extension"),
            fingers=tuple(FingerResult.from_dict(f) for f in d["fingers"]),
            finger_pair_checks=int(fc.get("checked", 0)),
            finger_pair_collisions=int(fc.get("colliding", 0)),
        )


@dataclass(frozen=True, eq=False)
class PlanResult:
    """Result of :func:`plan`: the top palm poses with reachable regions, best first."""

    object_name: str
    """Object name."""
    hand_name: str
    """Hand name."""
    finger_names: tuple[str, ...]
    """Fingers planned for, in order (the order of ``grasp`` and ``regions``)."""
    results: tuple
    """:class:`PlannedGrasp` entries ordered by rank (empty when nothing was found)."""
    timing_s: dict = field(default_factory=dict)
    """Seconds per stage: ``workspace``, ``filter``, ``initial_grasp``, ``icr``, ``ik``,
    ``collision``, ``extension``, ``setup`` (size check, wrenches) and ``total`` (wall time of
    :func:`plan`, including loading the hand and the object)."""
    counts: dict = field(default_factory=dict)
    """``poses`` (generated), ``poses_clear`` (palm clear of the object), ``poses_reachable``
    (every finger has a candidate), ``poses_searched``, ``poses_grasped`` (a confirmed initial
    grasp), ``poses_confirmed``, ``poses_skipped`` (bound could not win), ``candidates`` (sum of
    candidate counts over reachable poses), ``ik_calls``, ``collision_checks`` (configurations
    against the object), ``finger_pair_checks``."""
    parameters: dict = field(default_factory=dict)
    """The settings used (``mu``, ``edges``, ``layers``, ``alpha``, ``test``, ``extend``,
    ``score``, ``top``, ``seed``, ``object_scale``...)."""
    reason: str = ""
    """Why :attr:`results` is empty (``""`` when it is not)."""

    @property
    def empty(self) -> bool:
        """Whether no pose was found."""
        return len(self.results) == 0

    @property
    def best(self) -> PlannedGrasp | None:
        """The rank-1 result, or ``None``."""
        return self.results[0] if self.results else None

    def to_dict(self) -> dict:
        """The plan JSON: ``object``, ``hand``, ``fingers``, ``results``, ``timing_s``,
        ``counts``, ``parameters`` and ``reason``."""
        return {
            "object": self.object_name,
            "hand": self.hand_name,
            "fingers": list(self.finger_names),
            "results": [r.to_dict() for r in self.results],
            "timing_s": dict(self.timing_s),
            "counts": dict(self.counts),
            "parameters": dict(self.parameters),
            "reason": self.reason,
        }

    @classmethod
    def from_dict(cls, d: dict) -> PlanResult:
        """Rebuild from :meth:`to_dict` output (e.g. a JSON file or a database row)."""
        return cls(
            object_name=str(d["object"]),
            hand_name=str(d["hand"]),
            finger_names=tuple(d.get("fingers", ())),
            results=tuple(PlannedGrasp.from_dict(r) for r in d.get("results", ())),
            timing_s=dict(d.get("timing_s", {})),
            counts=dict(d.get("counts", {})),
            parameters=dict(d.get("parameters", {})),
            reason=str(d.get("reason", "")),
        )


# ---------------------------------------------------------------------------------------------
# rotations
def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()
    return q if q[3] >= 0 else -q


def _quat_to_matrix(q) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    q = np.asarray(q, dtype=float).reshape(4)
    if not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-12:
        raise InvalidParameterError(f"quaternion_xyzw must be 4 finite numbers, not all zero; got {q.tolist()}")
    return Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()


def _inverse(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _rotvec(axis: np.ndarray, angle: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(np.asarray(axis, dtype=float) * angle).as_matrix()


def _rotation_a_to_d(a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Shortest-arc rotation taking unit ``a`` to unit ``d`` (a fixed half turn when opposite)."""
    v = np.cross(a, d)
    s, c = float(np.linalg.norm(v)), float(a @ d)
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        p = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
        axis = np.cross(a, p)
        return _rotvec(axis / np.linalg.norm(axis), math.pi)
    return _rotvec(v / s, math.atan2(s, c))


def fibonacci_sphere(n: int) -> np.ndarray:
    """``(n, 3)`` unit vectors spread evenly over the sphere (golden-angle spiral)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(np.clip(1 - z * z, 0, None))
    phi = math.pi * (3 - math.sqrt(5)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


# ---------------------------------------------------------------------------------------------
# poses
@dataclass(frozen=True)
class _Pose:
    index: int
    palm_in_object: np.ndarray
    direction: np.ndarray
    roll: float
    standoff: float


def default_standoffs(hand, workspace, fractions=defaults.PLAN_STANDOFF_FRACTIONS) -> tuple:
    """Default stand-offs [m]: ``fractions`` of the fingertip workspace depth along the
    approach direction (from the palm plane, or the nearest tip sample if that is further)."""
    a = hand.approach_direction
    depth = np.concatenate([w.tip_in_palm @ a for w in workspace.fingers])
    lo, hi = max(float(depth.min()), 0.0), float(depth.max())
    return tuple(float(lo + f * (hi - lo)) for f in fractions)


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
    return [(p.palm_in_object, p.direction, p.roll, p.standoff)
            for p in _poses(hand, workspace, obj, directions, standoffs, rolls)]


def _poses(hand, workspace, obj, directions, standoffs, rolls) -> list[_Pose]:
    planar = bool(hand.planar) or obj.dim == 2
    if isinstance(directions, int | np.integer):
        if directions < 1:
            raise InvalidParameterError(f"directions must be >= 1, got {directions}")
        if planar:
            ang = 2 * math.pi * (np.arange(directions) + 0.5) / directions
            dirs = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(directions)])
        else:
            dirs = fibonacci_sphere(int(directions))
    else:
        dirs = np.asarray(directions, dtype=float).reshape(-1, 3)
        norms = np.linalg.norm(dirs, axis=1)
        if len(dirs) == 0 or not np.all(np.isfinite(dirs)) or np.any(norms < 1e-12):
            raise InvalidParameterError("approach directions must be finite non-zero 3-vectors")
        dirs = dirs / norms[:, None]
    if isinstance(rolls, int | np.integer):
        if rolls < 1:
            raise InvalidParameterError(f"rolls must be >= 1, got {rolls}")
        roll_arr = np.zeros(1) if planar else 2 * math.pi * np.arange(rolls) / rolls
    else:
        roll_arr = np.asarray(rolls, dtype=float).reshape(-1)
        if len(roll_arr) == 0 or not np.all(np.isfinite(roll_arr)):
            raise InvalidParameterError("roll angles must be finite numbers [rad]")
    if standoffs is None:
        stand = default_standoffs(hand, workspace)
    else:
        stand = tuple(float(s) for s in np.atleast_1d(np.asarray(standoffs, dtype=float)))
        if not stand or not all(math.isfinite(s) for s in stand):
            raise InvalidParameterError("stand-offs must be finite numbers [m]")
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
        R0 = _rotation_a_to_d(a, d)
        for roll in roll_arr:
            R = _rotvec(d, float(roll)) @ R0
            for s in stand:
                P = np.eye(4)
                P[:3, :3] = R
                P[:3, 3] = c - R @ c_lat - (near + s) * d
                if planar:  # keep the hand in the object's z = 0 plane
                    P[2, 3] = 0.0
                out.append(_Pose(len(out), _ro(P), _ro(d), float(roll), float(s)))
    return out


# ---------------------------------------------------------------------------------------------
# size check
def _extreme_points(pts: np.ndarray) -> np.ndarray:
    """The points of ``pts`` that can be farthest from anything: its convex hull's vertices,
    computed in the points' affine span (a prismatic finger's tips lie on a segment, where a
    full-dimensional hull fails)."""
    from scipy.spatial import ConvexHull, QhullError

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


def check_object_size(obj, hand, workspace, factor: float = defaults.PLAN_SIZE_FACTOR) -> None:
    """Raise :class:`ObjectTooLargeError` when even the object's thinnest part is far wider
    than the hand can open: ``thickness + 2 r > factor * span`` (``r`` the smallest tip radius,
    ``span`` from :func:`hand_span`)."""
    if hand.n_fingers < 2:
        raise InvalidParameterError(
            f"planning needs at least 2 fingers, got {hand.n_fingers} ({', '.join(hand.finger_names)})"
        )
    span = hand_span(hand, workspace)
    thick = object_thickness(obj)
    r = min(f.tip_radius for f in hand.fingers)
    if math.isfinite(thick) and thick + 2 * r > factor * span:
        raise ObjectTooLargeError(
            f"object '{obj.name}' is too large for hand '{hand.name}': its thinnest part is about "
            f"{thick:.4g} m thick, but the fingertips of {', '.join(hand.finger_names)} span at most "
            f"{span:.4g} m apart; scale the object down (--object-scale) or use a larger hand"
        )


# ---------------------------------------------------------------------------------------------
# initial grasp search
def _search_directions(w: int, n: int, seed: int) -> np.ndarray:
    from scipy.stats import norm, qmc

    u = qmc.Sobol(w, scramble=True, seed=seed).random(n)
    g = norm.ppf(np.clip(u, 1e-9, 1 - 1e-9))
    g = np.vstack([g, np.eye(w), -np.eye(w)])
    return g / np.linalg.norm(g, axis=1, keepdims=True)


def _ring_neighbours(obj, point: int, rings: int) -> np.ndarray:
    from ..icr.regions import gather_neighbors

    seen = np.array([point])
    frontier = seen
    for _ in range(rings):
        nb = np.unique(gather_neighbors(obj.neighbor_indptr, obj.neighbor_indices, frontier))
        nb = np.setdiff1d(nb, seen, assume_unique=True)
        seen = np.union1d(seen, nb)
        frontier = nb
    return np.setdiff1d(seen, [point])


def search_grasps(
    wrench_set,
    mask: np.ndarray,
    seed: int = defaults.SEED,
    restarts: int = defaults.PLAN_RESTARTS,
    samples: int = defaults.PLAN_RANDOM_SAMPLES,
    n_directions: int = defaults.PLAN_SEARCH_DIRECTIONS,
    rings: int = defaults.PLAN_LOCAL_RINGS,
    max_steps: int = defaults.PLAN_LOCAL_STEPS,
    directions: np.ndarray | None = None,
    starts_from=None,
) -> list[tuple[float, np.ndarray]]:
    """Force-closure grasps with one point per finger from ``mask``, best ``Q`` first.

    Args:
        wrench_set: primitive wrenches of the object.
        mask: ``(n, N)`` bool candidate mask.
        seed: seed of the random restarts.
        restarts: local searches run (from the best of ``samples`` random grasps).
        samples: random grasps drawn to pick the starts.
        n_directions: directions of the support-function approximation of ``Q``.
        rings: a local move goes to a candidate within this many neighbour-graph rings.
        max_steps: local-search moves at most per start.
        directions: ``(D, w)`` unit directions to use instead of drawing them.
        starts_from: optional ``n`` index arrays (points known to be attainable per finger):
            half of the random grasps are drawn from them, when every one is non-empty.

    Returns:
        ``[(Q, grasp (n,) int)]`` for the distinct force-closure end points, by exact ``Q``
        (Qhull), best first; empty when none is force closure.
    """
    from ..geometry.closure import grasp_quality

    obj = wrench_set.obj
    mask = np.asarray(mask, dtype=bool)
    n = mask.shape[0]
    cands = [np.flatnonzero(mask[f]) for f in range(n)]
    if any(len(c) == 0 for c in cands):
        return []
    W = wrench_set.wrenches
    U = _search_directions(wrench_set.wrench_dim, n_directions, seed) if directions is None else directions
    # per finger, per candidate: support function over the directions (C_f, D)
    H = [np.max(W[c] @ U.T, axis=1) for c in cands]
    row = np.full((n, obj.n_points), -1, np.int64)
    for f, c in enumerate(cands):
        row[f, c] = np.arange(len(c))
    rng = np.random.default_rng(seed)
    draws = np.column_stack([rng.integers(0, len(c), size=samples) for c in cands])  # rows
    if starts_from is not None and all(len(x) for x in starts_from):
        half = samples // 2
        for f in range(n):
            ok = np.asarray(starts_from[f], np.int64)
            ok = ok[mask[f, ok]]
            if len(ok) == 0:
                break
            draws[:half, f] = row[f, ok[rng.integers(0, len(ok), size=half)]]
    pts = np.column_stack([cands[f][draws[:, f]] for f in range(n)])
    distinct = np.array([len(set(p)) == n for p in pts.tolist()])
    draws, pts = draws[distinct], pts[distinct]
    if len(draws) == 0:
        return []
    sup = np.max(np.stack([H[f][draws[:, f]] for f in range(n)], axis=1), axis=1)  # (S, D)
    q_approx = sup.min(axis=1)
    order = np.argsort(-q_approx, kind="stable")
    starts, seen = [], set()
    for j in order:
        key = tuple(sorted(pts[j].tolist()))
        if key in seen:
            continue
        seen.add(key)
        starts.append(pts[j].copy())
        if len(starts) >= restarts:
            break
    neigh_cache: dict[int, np.ndarray] = {}
    ends = {}
    for g in starts:
        cur = np.stack([H[f][row[f, g[f]]] for f in range(n)])  # (n, D)
        best = cur.max(axis=0).min()
        for _ in range(max_steps):
            move = None
            for f in range(n):
                p = int(g[f])
                nb = neigh_cache.get(p)
                if nb is None:
                    nb = _ring_neighbours(obj, p, rings)
                    neigh_cache[p] = nb
                nb = nb[mask[f, nb]]
                nb = nb[~np.isin(nb, g)]
                if nb.size == 0:
                    continue
                others = np.delete(cur, f, axis=0).max(axis=0)
                vals = np.maximum(H[f][row[f, nb]], others).min(axis=1)
                j = int(np.argmax(vals))
                if vals[j] > best + 1e-12 and (move is None or vals[j] > move[0]):
                    move = (float(vals[j]), f, int(nb[j]))
            if move is None:
                break
            best, f, p = move
            g[f] = p
            cur[f] = H[f][row[f, p]]
        key = tuple(g.tolist())
        if key not in ends:
            ends[key] = g.copy()
    out = []
    for g in ends.values():
        q = grasp_quality(wrench_set.of(g))
        if q > defaults.FACET_TOL:
            out.append((float(q), g.astype(np.int64)))
    out.sort(key=lambda t: (-t[0], t[1].tolist()))
    return out


# ---------------------------------------------------------------------------------------------
# progress
class _Progress:
    def __init__(self, progress):
        self.sink = progress

    def __call__(self, msg: str) -> None:
        if self.sink is None:
            return
        if callable(self.sink) and not hasattr(self.sink, "write"):
            self.sink(msg)
            return
        print(f"reach-icr plan: {msg}", file=self.sink, flush=True)


# ---------------------------------------------------------------------------------------------
# per-pose work
class _Ctx:
    """Everything shared by the poses of one plan."""

    def __init__(self, hand, workspace, obj, wrench_set, checker, params):
        self.hand, self.ws, self.obj, self.wset, self.cc = hand, workspace, obj, wrench_set, checker
        self.p = params
        self.timing = dict.fromkeys(
            ("workspace", "filter", "initial_grasp", "icr", "ik", "collision", "extension"), 0.0
        )
        self.ik_calls = 0
        self.pair_checks = 0

    def confirm(self, T, finger, indices, cm, extra_seeds=None):
        """IK + object collision for points of one finger; timing split into ik/collision."""
        from ..hand.reach import confirm_points

        c0 = self.cc.counts.time_s
        b = confirm_points(
            self.hand, self.ws, self.obj, T, finger, indices, candidates=cm,
            n_seeds=self.p["ik_seeds"], checker=self.cc, extra_seeds=extra_seeds,
        )
        dc = self.cc.counts.time_s - c0
        self.timing["collision"] += dc
        self.timing["ik"] += b.time_s - dc
        self.ik_calls += b.n_ik_calls
        return b


def _initial_grasp(ctx, T, cm, seed, known=None):
    """Search, then confirm: the best grasp whose contacts are IK-confirmed, clear of the
    object, and free of finger-finger contact.

    A contact that fails IK or collides is removed from the finger's mask and the search is
    repeated on the smaller mask (at most ``grasp_tries`` grasps are tried in all).

    Returns:
        ``(grasp (n,), configurations list, mask (n, N))`` or ``None``; the mask is the
        candidate mask less the contacts found unattainable.
    """
    hand = ctx.hand
    mask = np.array(cm.mask, dtype=bool)
    known = dict(known or {})
    for (fi, p), q in known.items():
        if q is None:
            mask[fi, p] = False
    good = [np.array(sorted(p for (fi, p), q in known.items() if fi == f and q is not None), np.int64)
            for f in range(hand.n_fingers)]
    tried = 0
    tried_keys = set()
    for _round in range(ctx.p["grasp_tries"]):
        t0 = time.perf_counter()
        grasps = search_grasps(ctx.wset, mask, seed=seed + _round, restarts=ctx.p["restarts"],
                               directions=ctx.directions, starts_from=good)
        ctx.timing["initial_grasp"] += time.perf_counter() - t0
        grasps = [g for g in grasps if tuple(g[1].tolist()) not in tried_keys]
        if not grasps:
            return None
        progress = False
        for _q, g in grasps:
            if tried >= ctx.p["grasp_tries"]:
                return None
            if any(not mask[f, p] for f, p in enumerate(g)):
                continue
            tried += 1
            tried_keys.add(tuple(g.tolist()))
            qs = []
            for fi, (f, p) in enumerate(zip(hand.fingers, g, strict=True)):
                key = (fi, int(p))
                if key not in known:
                    b = ctx.confirm(T, f, [int(p)], cm)
                    known[key] = b.configurations[0] if b.success[0] else None
                if known[key] is None:
                    mask[fi, int(p)] = False
                    progress = True
                    break
                qs.append(known[key])
            else:
                t0 = time.perf_counter()
                ok = ctx.cc.fingers_free({f.name: q for f, q in zip(hand.fingers, qs, strict=True)})
                ctx.timing["collision"] += time.perf_counter() - t0
                ctx.pair_checks += 1
                if ok:
                    return g, qs, mask
            if progress:
                break  # the mask changed: search again
        if not mask.any(axis=1).all():
            return None
    return None


def _confirm_region(ctx, T, cm, finger, region, start, q_start):
    """Breadth-first IK/collision confirmation of ``region`` from ``start``.

    Returns ``(indices (m,) sorted, configurations (m, k))`` of the connected component of
    confirmed points containing ``start``.
    """
    obj = ctx.obj
    N = obj.n_points
    inreg = np.zeros(N, bool)
    inreg[region] = True
    visited = np.zeros(N, bool)
    visited[start] = True
    conf = {int(start): np.asarray(q_start, dtype=float)}
    frontier = [int(start)]
    ip, ix = obj.neighbor_indptr, obj.neighbor_indices
    while frontier:
        parent = {}
        for p in frontier:
            for nb in ix[ip[p] : ip[p + 1]]:
                nb = int(nb)
                if inreg[nb] and not visited[nb] and nb not in parent:
                    parent[nb] = p
        if not parent:
            break
        wave = np.array(sorted(parent), dtype=np.int64)
        visited[wave] = True
        extra = np.stack([conf[parent[int(p)]] for p in wave])[:, None, :]
        b = ctx.confirm(T, finger, wave, cm, extra_seeds=extra)
        frontier = []
        for p, ok, q in zip(wave.tolist(), b.success, b.configurations, strict=True):
            if ok:
                conf[p] = np.asarray(q, dtype=float)
                frontier.append(p)
    idx = np.array(sorted(conf), dtype=np.int64)
    qs = np.stack([conf[int(i)] for i in idx]) if len(idx) else np.zeros((0, finger.n_joints))
    return idx, qs


def _pair_samples(ctx, rng, regions, confs):
    """Sampled finger-finger checks: one random region point per finger (others initial)."""
    hand = ctx.hand
    budget = ctx.p["finger_pair_budget"]
    n = hand.n_fingers
    checked = colliding = 0
    t0 = time.perf_counter()
    if budget > 0 and n >= 2:
        for _ in range(budget):
            qd = {}
            for f in range(n):
                j = int(rng.integers(0, len(regions[f])))
                qd[hand.fingers[f].name] = confs[f][j]
            ok = ctx.cc.fingers_free(qd)
            checked += 1
            colliding += int(not ok)
    ctx.timing["collision"] += time.perf_counter() - t0
    ctx.pair_checks += checked
    return checked, colliding


def _score(kind: str, sizes, quality: float) -> float:
    if kind == "volume":
        return float(np.prod([float(s) for s in sizes]))
    if kind == "min_region":
        return float(min(sizes))
    return float(quality)


# ---------------------------------------------------------------------------------------------
def plan(
    object,
    hand,
    fingers=None,
    object_scale: float = 1.0,
    mu: float = defaults.MU,
    edges: int = defaults.N_EDGES,
    layers: int = defaults.N_LAYERS,
    normal_ray: bool = False,
    alpha: float = defaults.ALPHA,
    test: str = defaults.TEST,
    extend: str | None = None,
    top: int = defaults.PLAN_TOP,
    seed: int = defaults.SEED,
    score: str = defaults.PLAN_SCORE,
    progress=None,
    directions=defaults.PLAN_DIRECTIONS,
    standoffs=None,
    rolls=defaults.PLAN_ROLLS,
    pose_budget: int = defaults.PLAN_POSE_BUDGET,
    probe_poses: int = defaults.PLAN_PROBE_POSES,
    probe_points: int = defaults.PLAN_PROBE_POINTS,
    restarts: int = defaults.PLAN_RESTARTS,
    grasp_tries: int = defaults.PLAN_GRASP_TRIES,
    ik_seeds: int = defaults.PLAN_IK_SEEDS,
    finger_pair_budget: int = defaults.PLAN_FINGER_PAIR_BUDGET,
    workspace_samples: int = defaults.WORKSPACE_SAMPLES,
    use_cache: bool = True,
    cache_dir=None,
    check_size: bool = True,
    contact: str = defaults.CONTACT,
    mu_torsion: float | None = None,
) -> PlanResult:
    """Plan grasps: palm poses with reachable, collision-free independent contact regions.

    Mirrors ``reach-icr plan OBJECT --hand HAND ...``. See the module docstring for the method.

    Args:
        object: built-in object name, mesh path, or ``SurfaceModel`` (object frame).
        hand: shipped hand name, ``.toml`` path, or a loaded ``Hand``.
        fingers: finger subset (list or ``"thumb,index,middle"``); all fingers if ``None``.
        object_scale: uniform scale applied to the object first (> 0).
        mu, edges, layers, normal_ray: contact model (:func:`~reach_icr.primitive_wrenches`).
        alpha: regions keep ``Q >= alpha * Q0``, in (0, 1].
        test: inclusion test (``paper``, ``vertex``, ``convex``).
        extend: ``None``, ``"paper"`` or ``"certified"``: extend the regions (with the mask).
        top: number of poses returned (K >= 1).
        seed: seed of every random choice (the result is deterministic given it).
        score: ``volume`` (product of region sizes), ``min_region`` or ``quality`` (``Q0``).
        progress: ``None`` (silent), a text stream such as ``sys.stderr``, or a callable taking
            one message string.
        directions: approach directions: a count (Fibonacci sphere) or an ``(n, 3)`` array.
        standoffs: stand-offs [m]; ``None`` for the hand-scaled defaults.
        rolls: roll angles: a count (evenly spaced) or an array [rad].
        pose_budget: poses given the initial-grasp search at most (best estimate first).
        probe_poses: poses (best coarse candidate count first) given the full filter and the
            attainability probe.
        probe_points: candidates per finger confirmed (IK + collision) by the probe.
        restarts: local-search starts per pose.
        grasp_tries: force-closure grasps per pose tried for IK/collision confirmation.
        ik_seeds: workspace seeds per point for IK.
        finger_pair_budget: sampled finger-finger checks per returned pose.
        workspace_samples: joint-space samples per finger for the workspaces.
        use_cache, cache_dir: workspace disk cache (see :mod:`reach_icr.hand.workspace`).
        check_size: raise :class:`~reach_icr.errors.ObjectTooLargeError` up front for an
            object whose thinnest part is far wider than the hand opens.
        contact, mu_torsion: contact model, ``"point"`` or ``"soft"`` with its torsional
            friction [m] (:mod:`reach_icr.geometry.contact`); soft contacts let 2 fingers grasp
            a 3D object.

    Returns:
        A frozen :class:`PlanResult`; empty (with :attr:`PlanResult.reason`) when no pose gives
        a confirmed force-closure grasp.

    Raises:
        ObjectTooLargeError: the object is too large for the hand (checked first).
        InvalidParameterError: bad parameters. Errors of :func:`~reach_icr.hand.model.load_hand` and
        :func:`~reach_icr.geometry.objects.get_object` for bad hands and objects.
    """
    from ..geometry.objects import get_object
    from ..geometry.wrenches import primitive_wrenches
    from ..hand.collision import CollisionChecker
    from ..hand.model import Hand, load_hand
    from ..hand.reach import candidate_mask
    from ..hand.workspace import build_workspace
    from ..icr.regions import check_alpha, compute_icr

    t_start = time.perf_counter()
    say = _Progress(progress)
    # -- parameters ------------------------------------------------------------------------
    if score not in defaults.PLAN_SCORES:
        raise InvalidParameterError(f"unknown score '{score}': use one of {', '.join(defaults.PLAN_SCORES)}")
    if extend is not None and extend not in defaults.EXTENSION_METHODS:
        raise InvalidParameterError(
            f"unknown extension method '{extend}': use one of {', '.join(defaults.EXTENSION_METHODS)}"
        )
    if test not in defaults.TESTS:
        raise InvalidParameterError(f"unknown inclusion test '{test}': use one of {', '.join(defaults.TESTS)}")
    check_alpha(alpha)
    for name, val, lo in (("top", top, 1), ("pose_budget", pose_budget, 1),
                          ("probe_poses", probe_poses, 1), ("probe_points", probe_points, 1), ("restarts", restarts, 1),
                          ("grasp_tries", grasp_tries, 1), ("ik_seeds", ik_seeds, 1),
                          ("finger_pair_budget", finger_pair_budget, 0)):
        if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < lo:
            raise InvalidParameterError(f"{name} must be an integer >= {lo}, got {val!r}")
    try:
        scale = float(object_scale)
    except (TypeError, ValueError):
        scale = float("nan")
    if not (math.isfinite(scale) and scale > 0):
        raise InvalidParameterError(f"object_scale must be a positive number, got {object_scale!r}")

    # -- hand, object, workspace -----------------------------------------------------------
    if isinstance(hand, Hand):
        if fingers is not None:
            hand = load_hand(hand.description_path, fingers=fingers)
    else:
        hand = load_hand(hand, fingers=fingers)
    obj = get_object(object)
    if scale != 1.0:
        obj = obj.moved(scale=scale)
    if hand.planar != (obj.dim == 2):
        kind = "a planar hand" if hand.planar else "a 3D hand"
        raise InvalidParameterError(
            f"hand '{hand.name}' is {kind} but object '{obj.name}' is {obj.dim}D: plan 2D contours "
            "with a planar hand (e.g. planar3) and 3D objects with a 3D hand"
        )
    t0 = time.perf_counter()
    ws = build_workspace(hand, n_samples=workspace_samples, use_cache=use_cache, cache_dir=cache_dir)
    t_ws = time.perf_counter() - t0
    say(f"workspace of {hand.n_fingers} fingers ({hand.name}) in {t_ws:.2f} s")
    t0 = time.perf_counter()
    if check_size:
        check_object_size(obj, hand, ws)
    wset = primitive_wrenches(obj, mu=mu, n_edges=edges, n_layers=layers, normal_ray=normal_ray,
                              contact=contact, mu_torsion=mu_torsion)
    t_setup = time.perf_counter() - t0
    params = {
        "mu": float(mu), "edges": int(edges), "layers": int(layers), "normal_ray": bool(normal_ray),
        "contact": wset.contact, "mu_torsion": wset.mu_torsion,
        "alpha": float(alpha), "test": test, "extend": extend, "score": score, "top": int(top),
        "seed": int(seed), "object_scale": scale, "pose_budget": int(pose_budget),
        "restarts": int(restarts), "grasp_tries": int(grasp_tries), "ik_seeds": int(ik_seeds),
        "finger_pair_budget": int(finger_pair_budget), "workspace_samples": int(workspace_samples),
    }
    t0 = time.perf_counter()
    cc = CollisionChecker(hand, obj, seed=seed)
    ctx = _Ctx(hand, ws, obj, wset, cc, params)
    ctx.timing["workspace"] = t_ws
    ctx.timing["setup"] = t_setup
    ctx.timing["collision"] += time.perf_counter() - t0

    poses = _poses(hand, ws, obj, directions, standoffs, rolls)
    params["poses"] = len(poses)
    counts = {"poses": len(poses), "poses_clear": 0, "poses_reachable": 0, "poses_searched": 0,
              "poses_grasped": 0, "poses_confirmed": 0, "poses_skipped": 0, "candidates": 0}

    def finish(results, reason=""):
        ctx.timing["total"] = time.perf_counter() - t_start
        c = dict(counts)
        c["ik_calls"] = ctx.ik_calls
        c["collision_checks"] = cc.counts.object_checks
        c["finger_pair_checks"] = cc.counts.finger_pair_checks
        return PlanResult(
            object_name=obj.name, hand_name=hand.name, finger_names=hand.finger_names,
            results=tuple(results), timing_s=dict(ctx.timing), counts=c, parameters=params,
            reason=reason,
        )

    if obj.dim == 3 and hand.n_fingers < 3 and wset.contact == "point":
        why = (f"{hand.n_fingers} point contacts cannot hold a 3D object in force closure (point contacts "
               "with friction resist no torque about the line through them); use soft contacts (--contact "
               "soft) or a hand or finger subset with at least 3 fingers")
        say(why)
        return finish([], why)

    # -- stage 1: clearance and a coarse reachability filter (every few points) --------------
    t0 = time.perf_counter()
    c0 = cc.counts.time_s
    stride = max(1, obj.n_points // defaults.PLAN_COARSE_POINTS)
    coarse_surface = (obj.points[::stride], obj.normals[::stride])
    coarse = []  # (estimate, pose, T)
    for pose in poses:
        T = _inverse(np.asarray(pose.palm_in_object))
        if not cc.static_free(T):
            continue
        counts["poses_clear"] += 1
        cmc = candidate_mask(hand, ws, coarse_surface, T, n_neighbours=defaults.PLAN_COARSE_NEIGHBOURS,
                             n_seeds=1)
        if stride == 1 and np.any(cmc.n_candidates == 0):
            continue
        est = (float(cmc.n_candidates.min()) if score == "min_region"
               else float(np.prod(cmc.n_candidates.astype(float))))
        coarse.append((est, pose, T))
    coarse.sort(key=lambda t: (-t[0], t[1].index))
    # full filter on the most promising poses, until the search budget is filled
    reach = []  # (bound0, pose, T, cm)
    for _est, pose, T in coarse:
        if len(reach) >= probe_poses:
            break
        cm = candidate_mask(hand, ws, obj, T, n_seeds=ik_seeds)
        if np.any(cm.n_candidates == 0):
            continue
        counts["poses_reachable"] += 1
        counts["candidates"] += int(cm.n_candidates.sum())
        if score == "quality":
            b0 = math.inf
        elif score == "min_region":
            b0 = float(cm.n_candidates.min())
        else:
            b0 = float(np.prod(cm.n_candidates.astype(float)))
        reach.append((b0, pose, T, cm))
    dc = cc.counts.time_s - c0
    ctx.timing["collision"] += dc
    ctx.timing["filter"] += time.perf_counter() - t0 - dc
    say(f"{len(poses)} palm poses: {counts['poses_clear']} clear of the object; full filter on "
        f"{len(reach)} with candidates for every finger")

    if not reach:
        if counts["poses_clear"] == 0:
            why = f"the palm (or a resting finger) collides with the object at all {len(poses)} palm poses"
        else:
            why = (f"no palm pose puts a surface point within reach of every finger "
                   f"({', '.join(hand.finger_names)}) ({counts['poses_clear']} collision-free poses of "
                   f"{len(poses)} checked); try other stand-offs or a smaller/larger object scale")
        say(why)
        return finish([], why)

    # -- stage 2: probe attainability (IK + collision on a few candidates per finger) --------
    probed = []  # (estimate, b0, pose, T, cm, known)
    for b0, pose, T, cm in reach:
        known, est = {}, []
        for fi, f in enumerate(hand.fingers):
            idx = np.flatnonzero(cm.mask[fi])
            idx = idx[np.linspace(0, len(idx) - 1, min(len(idx), probe_points)).round().astype(int)]
            idx = np.unique(idx)
            b = ctx.confirm(T, f, idx, cm)
            for p, ok, q in zip(idx.tolist(), b.success, b.configurations, strict=True):
                known[(fi, p)] = np.asarray(q) if ok else None
            est.append(len(np.flatnonzero(cm.mask[fi])) * float(b.success.mean()))
        e = float(min(est)) if score == "min_region" else float(np.prod(est))
        probed.append((e, b0, pose, T, cm, known))
    probed.sort(key=lambda t: (-t[0], t[2].index))
    say("attainability probe: best estimates " + ", ".join(f"pose {t[2].index}: {t[0]:.3g}" for t in probed[:4]))

    # -- stage 3: initial grasp and ICR, best estimate first --------------------------------
    ctx.directions = _search_directions(wset.wrench_dim, defaults.PLAN_SEARCH_DIRECTIONS, seed)
    searched = []  # (bound1, pose, T, cm, mask, icr, q_init)
    for _e, b0, pose, T, cm, known in probed[:pose_budget]:
        if _e <= 0:
            continue
        counts["poses_searched"] += 1
        found = _initial_grasp(ctx, T, cm, seed + pose.index, known)
        if found is None:
            say(f"pose {pose.index}: no attainable force-closure grasp from the reachable sets")
            continue
        g, q_init, mask = found
        counts["poses_grasped"] += 1
        t0 = time.perf_counter()
        icr = compute_icr(wset, g, alpha=alpha, test=test, candidate_mask=mask)
        ctx.timing["icr"] += time.perf_counter() - t0
        if score == "quality":
            b1 = icr.quality
        elif score == "min_region" and extend is None:
            b1 = float(min(icr.sizes))
        elif extend is None:
            b1 = float(icr.volume)
        else:
            b1 = b0
        say(f"pose {pose.index}: grasp {g.tolist()} Q0 = {icr.quality:.4g}, ICR sizes {list(icr.sizes)}")
        searched.append((b1, pose, T, cm, mask, icr, q_init))
    if not searched:
        why = (f"no force-closure grasp that the hand can attain (IK, collision-free) at the "
               f"{counts['poses_searched']} most promising of {counts['poses_clear']} collision-free palm "
               "poses; raise mu, try more approach directions (--directions) or stand-offs, another "
               "finger subset, or a larger pose budget")
        say(why)
        return finish([], why)

    # -- stage 3: extension, IK/collision confirmation, best bound first ---------------------
    searched.sort(key=lambda t: (-t[0], t[1].index))
    rng = np.random.default_rng(seed)
    best: list[tuple[float, int, PlannedGrasp]] = []  # min-heap of (score, -index, result)
    for b1, pose, T, cm, mask, icr, q_init in searched:
        if len(best) >= top and b1 <= best[0][0]:
            counts["poses_skipped"] += 1
            continue
        regions = icr.regions
        if extend is not None:
            from ..icr.extension import extend_icr

            t0 = time.perf_counter()
            ext = extend_icr(icr, method=extend, candidate_mask=mask)
            ctx.timing["extension"] += time.perf_counter() - t0
            regions = ext.regions
        icr_volume = math.prod(len(r) for r in regions)
        fres, confirmed_regions, confs = [], [], []
        for f, region, start, qs in zip(hand.fingers, regions, icr.grasp, q_init, strict=True):
            idx, qq = _confirm_region(ctx, T, cm, f, region, int(start), qs)
            confirmed_regions.append(idx)
            confs.append(qq)
            fres.append(FingerResult(
                name=f.name, tip_frame=f.tip_frame, tip_radius=float(f.tip_radius),
                joint_names=tuple(f.joint_names), region=_ro(idx), configurations=_ro(qq),
                initial_contact=int(start), initial_configuration=_ro(qs),
            ))
        checked, colliding = _pair_samples(ctx, rng, confirmed_regions, confs)
        counts["poses_confirmed"] += 1
        sizes = [len(r) for r in confirmed_regions]
        sc = _score(score, sizes, icr.quality)
        say(f"pose {pose.index}: confirmed sizes {sizes} (from {[len(r) for r in regions]}), "
            f"score {sc:.4g}; finger contacts in {colliding} of {checked} sampled placements")
        res = PlannedGrasp(
            rank=0, palm_in_object=pose.palm_in_object, approach_direction=pose.direction,
            roll=pose.roll, standoff=pose.standoff, grasp=_ro(icr.grasp), quality=float(icr.quality),
            regions=tuple(confirmed_regions), score=sc, icr_volume=icr_volume, extension=extend,
            fingers=tuple(fres), finger_pair_checks=checked, finger_pair_collisions=colliding,
        )
        item = (sc, -pose.index, res)
        if len(best) < top:
            heapq.heappush(best, item)
        elif item[:2] > best[0][:2]:
            heapq.heapreplace(best, item)
    ranked = sorted(best, key=lambda t: (-t[0], -t[1]))
    results = []
    for k, (_, _, r) in enumerate(ranked, start=1):
        results.append(_with_rank(r, k))
    say(f"{len(results)} pose(s) returned in {time.perf_counter() - t_start:.2f} s")
    return finish(results)


def _with_rank(r: PlannedGrasp, rank: int) -> PlannedGrasp:
    from dataclasses import replace

    return replace(r, rank=rank)
