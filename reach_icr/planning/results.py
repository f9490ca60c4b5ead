"""Planner results: frozen records of a plan, its ranked palm poses and their fingers.

:class:`PlanResult` is what :func:`~reach_icr.planning.planner.plan` returns; ``to_dict`` gives the
plan JSON and ``from_dict`` reads it back (a file or a database row).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidParameterError
from ..frames import inverse, quat_to_matrix, quat_xyzw
from ..hand.joint_state import HandJoints
from ..settings import PlanSettings
from .audit import audit_plan
from .grasp_msgs import moveit_grasp

__all__ = ["FingerResult", "PlanResult", "PlannedGrasp"]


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
    points: np.ndarray | None = None
    """``(n, 3)`` float [m] (2D: ``(n, 2)``): the region's points in the object frame (row ``j``:
    ``region[j]``), so that a plan can be rechecked without rebuilding the surface. The plan JSON
    holds them as ``contact_points``/``contact_normals`` (:func:`~reach_icr.planning.plan_json.plan_document`);
    :meth:`to_dict` leaves them out (the database stores the indices and the object's hash)."""
    normals: np.ndarray | None = None
    """``(n, 3)`` float [-]: their outward unit normals, object frame."""
    area_mm2: float | None = None
    """Surface area the region covers [mm^2] (:mod:`reach_icr.icr.measures`)."""
    tolerance_mm: float | None = None
    """Radius of the largest geodesic disc around the initial contact inside the region [mm]:
    how far the fingertip may miss in every direction."""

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
            **({} if self.area_mm2 is None else {"area_mm2": self.area_mm2, "tolerance_mm": self.tolerance_mm}),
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
            points=_points(d, "points", "contact_points"),
            normals=_points(d, "normals", "contact_normals"),
            area_mm2=None if d.get("area_mm2") is None else float(d["area_mm2"]),
            tolerance_mm=None if d.get("tolerance_mm") is None else float(d["tolerance_mm"]),
        )


def _points(d: dict, *keys) -> np.ndarray | None:
    """A finger's ``(n, 3)`` region points or normals from a plan JSON (the plan document's
    ``contact_points``/``contact_normals``, :mod:`reach_icr.planning.plan_json`), if there."""
    for k in keys:
        if d.get(k) is not None:
            return _ro(d[k], float).reshape(len(d[k]), -1)
    return None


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
    """``(n,)`` int: nominal contact per finger (``fingers[i].initial_contact``): the point of its
    region with the largest tolerance, where a fingertip may miss the most (the seed contact
    when none is larger; :func:`~reach_icr.icr.measures.region_centre`)."""
    quality: float
    """``Q0`` of the seed grasp the regions were grown from: every placement in the regions, the
    nominal grasp included, has ``Q >= alpha * Q0``."""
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
    """Point pairs ``(p in R_i, q in R_j)`` of the regions checked for finger-finger contact
    (every pair: :mod:`reach_icr.hand.clearance`)."""
    finger_pair_collisions: int
    """Of those, in contact (0 for the planner's results: they are made pairwise clear)."""
    joints: HandJoints | None = None
    """The hand's joints (names, rest values, mimic couplings), for whole-hand joint states."""
    clearance: dict = field(default_factory=dict)
    """How the regions were made pairwise clear (the plan JSON's ``finger_collisions``)."""
    seed_grasp: np.ndarray | None = None
    """``(n,)`` int: the initial-grasp search's grasp, whose quality is :attr:`quality`
    (``None``: the same as :attr:`grasp`)."""
    parallel_jaw: dict = field(default_factory=dict)
    """Parallel-jaw grippers only (:mod:`~reach_icr.planning.parallel_jaw`): ``opening_m``,
    ``joint_values``, ``tcp_in_palm`` and ``palm_pose_tolerance``; empty for other hands."""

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
        return quat_xyzw(self.palm_in_object[:3, :3])

    @property
    def transform_object_to_palm(self) -> np.ndarray:
        """``(4, 4)``: inverse of :attr:`palm_in_object` (the hand modules' pose argument)."""
        return inverse(self.palm_in_object)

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

    def initial_joint_state(self) -> dict[str, float]:
        """Whole-hand joint state at the initial grasp: every joint of the hand by name
        (resting fingers at rest, mimic joints on their leaders) [rad or m]."""
        return self._joints().state(self.initial_configurations())

    def joint_state(self, rows) -> dict[str, float]:
        """Whole-hand joint state of one placement.

        Args:
            rows: one index per finger into its region (``fingers[i].region[rows[i]]`` is the
                contact, ``fingers[i].configurations[rows[i]]`` its joint values).

        Returns:
            ``{joint name: value [rad or m]}`` over every joint of the hand.
        """
        rows = [int(r) for r in np.asarray(rows).reshape(-1)]
        if len(rows) != len(self.fingers) or any(not 0 <= r < len(f.region) for f, r in zip(self.fingers, rows)):
            raise InvalidParameterError(
                f"give one region index per finger within its region sizes {list(self.sizes)}, got {rows}"
            )
        return self._joints().state({f.name: f.configurations[r] for f, r in zip(self.fingers, rows)})

    def _joints(self) -> HandJoints:
        if self.joints is None:
            raise InvalidParameterError("this result carries no hand joints (a JSON from before they were stored)")
        return self.joints

    def to_moveit_grasp(self, hand, frame_id: str, **options) -> dict:
        """A plain dict shaped like ``moveit_msgs/Grasp`` (no ROS needed): see
        :func:`reach_icr.planning.grasp_msgs.moveit_grasp` (``hand``: the hand planned with)."""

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
            **({} if self.seed_grasp is None else {"seed_grasp": self.seed_grasp.tolist()}),
            "quality": self.quality,
            "regions": [r.tolist() for r in self.regions],
            "volume": self.volume,
            "score": self.score,
            "icr_volume": self.icr_volume,
            "extension": self.extension,
            "finger_collisions": {
                **self.clearance,
                "checked": self.finger_pair_checks,
                "colliding": self.finger_pair_collisions,
            },
            "fingers": [f.to_dict() for f in self.fingers],
            **(
                {"initial_joint_state": self.initial_joint_state(), "hand_joints": self.joints.to_dict()}
                if self.joints is not None
                else {}
            ),
            **({"parallel_jaw": dict(self.parallel_jaw)} if self.parallel_jaw else {}),
        }

    @classmethod
    def from_dict(cls, d: dict) -> PlannedGrasp:
        """Rebuild from :meth:`to_dict` output."""
        pose = d["palm_pose"]
        T = np.eye(4)
        T[:3, :3] = quat_to_matrix(pose["quaternion_xyzw"])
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
            joints=HandJoints.from_dict(d["hand_joints"]) if "hand_joints" in d else None,
            clearance={k: v for k, v in fc.items() if k not in ("checked", "colliding")},
            seed_grasp=None if d.get("seed_grasp") is None else _ro(d["seed_grasp"], np.int64),
            parallel_jaw=dict(d.get("parallel_jaw", {})),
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
    against the object), ``finger_pair_checks`` (point pairs the certified clearance decided),
    ``poses_unclear`` (poses dropped because the initial contacts' fingers touch)."""
    parameters: dict = field(default_factory=dict)
    """Every setting used, by flat key (:meth:`~reach_icr.settings.PlanSettings.to_dict`), and
    ``poses`` (the number of candidate palm poses). :attr:`settings` reads it back."""
    reason: str = ""
    """Why :attr:`results` is empty (``""`` when it is not)."""
    object_model: dict = field(default_factory=dict)
    """The surface the indices refer to: ``name``, ``center`` (3,) [m], ``rho`` [m], ``surface``
    (``sampled``/``vertices``), ``spacing_mm``, ``surface_seed``, ``n_points`` and ``mesh_sha256``
    (of the mesh file; ``None`` for a built-in), enough to recheck a plan from its JSON."""
    robot: object = None
    """:class:`~reach_icr.planning.plan_json.RobotFields`: schema version, units, frames, and per
    result and finger the contacts, tip poses, tolerances, joint states and pre-grasp that
    :meth:`to_dict` adds (``None``: a result without them, e.g. read from an older file)."""

    @property
    def empty(self) -> bool:
        """Whether no pose was found."""
        return len(self.results) == 0

    @property
    def settings(self) -> PlanSettings:
        """The :class:`~reach_icr.settings.PlanSettings` of this plan, from :attr:`parameters`:
        ``plan(object, hand, settings=result.settings)`` re-runs it."""
        return PlanSettings.from_dict(self.parameters)

    def audit(self, samples: int = 200, object=None, hand=None, seed: int = 0):
        """Re-check ``samples`` placements of every grasp: force closure and ``Q`` (Qhull + LP),
        each finger against the object, finger against finger on an independent collision path
        (:func:`~reach_icr.planning.audit.audit_plan`, which documents the arguments).

        Returns:
            A frozen :class:`~reach_icr.planning.audit.PlanAudit`.
        """

        return audit_plan(self, samples=samples, object=object, hand=hand, seed=seed)

    @property
    def best(self) -> PlannedGrasp | None:
        """The rank-1 result, or ``None``."""
        return self.results[0] if self.results else None

    def to_dict(self) -> dict:
        """The plan JSON: ``object``, ``hand``, ``fingers``, ``results``, ``timing_s``,
        ``counts``, ``parameters``, ``reason`` and ``object_model``, and with :attr:`robot` the
        robot-stack fields (``schema_version``, ``units``, ``frames``, ... : :mod:`reach_icr.planning.plan_json`)."""
        doc = {
            "object": self.object_name,
            "hand": self.hand_name,
            "fingers": list(self.finger_names),
            "results": [r.to_dict() for r in self.results],
            "timing_s": dict(self.timing_s),
            "counts": dict(self.counts),
            "parameters": dict(self.parameters),
            "reason": self.reason,
            "object_model": dict(self.object_model),
        }
        return doc if self.robot is None else self.robot.apply(doc)

    @classmethod
    def from_dict(cls, d: dict) -> PlanResult:
        """Rebuild from :meth:`to_dict` output (e.g. a JSON file or a database row)."""
        from .plan_json import RobotFields  # plan_json builds on this module

        return cls(
            object_name=str(d["object"]),
            hand_name=str(d["hand"]),
            finger_names=tuple(d.get("fingers", ())),
            results=tuple(PlannedGrasp.from_dict(r) for r in d.get("results", ())),
            timing_s=dict(d.get("timing_s", {})),
            counts=dict(d.get("counts", {})),
            parameters=dict(d.get("parameters", {})),
            reason=str(d.get("reason", "")),
            object_model=dict(d.get("object_model", {})),
            robot=RobotFields.from_document(d),
        )

