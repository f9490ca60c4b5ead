"""The hand diagnostic's report: its records, the text ``reach-icr hand`` prints, and the findings.

:func:`reach_icr.hand.diagnostic.diagnose_hand` fills a :class:`HandReport` (one
:class:`FingerSummary` per finger); :meth:`HandReport.format` is the printed report and
:meth:`HandReport.findings` names the causes the counts point to, each with what to try.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from .. import defaults

__all__ = ["POINT_STAGES", "POSE_STAGES", "FingerSummary", "HandReport"]

POSE_STAGES = ("generated", "palm clear", "within reach", "pad cone", "searched", "grasped", "confirmed")
POINT_STAGES = ("surface points", "in workspace box", "within reach", "pad cone")


@dataclass(frozen=True)
class FingerSummary:
    """One finger of the report."""

    name: str
    """Finger name."""
    tip_frame: str
    """URDF frame of the fingertip."""
    tip_radius: float
    """Surface-to-tip-point offset [m]."""
    joints: tuple
    """``((name, lower, upper), ...)``, palm to tip [rad or m]."""
    pad_direction: tuple
    """``(3,)`` unit pad direction in the tip frame."""
    pad_half_angle_deg: float
    """Pad cone half-angle [deg]."""
    workspace_lo: tuple
    """``(3,)`` lower corner of the tip samples' bounding box, palm frame [m]."""
    workspace_hi: tuple
    """``(3,)`` upper corner [m]."""
    n_samples: int
    """Workspace samples."""
    workspace_thickness: float = 0.0
    """Smallest principal extent of the tip samples [m] (4 standard deviations): near zero when
    the tip moves in a plane (a finger with its joint axes parallel), so that it touches a surface
    only along a curve."""
    points: dict = field(default_factory=dict)
    """Point funnel: ``{stage: count}`` over :data:`POINT_STAGES`, summed over palm-clear poses
    (empty without an object)."""
    probe: dict = field(default_factory=dict)
    """IK probe at the most promising poses: ``{"sampled", "ik", "ik and clear"}``, candidates
    sampled, confirmed by IK (tip on target, pad in its cone), and also clear of the object."""
    on_plane: int | None = None
    """Flat fingers only (``None`` otherwise): of the pad-cone candidates over the palm-clear
    poses, how many have their tip target within the IK tolerance of the finger's plane, the only
    ones IK can reach exactly."""
    ik_tolerance: float = defaults.IK_TOLERANCE
    """The IK tolerance the report used [m]."""

    @property
    def flat(self) -> bool:
        """Whether the tip moves in a plane (thickness under 2% of the largest extent)."""
        return self.workspace_thickness < 0.02 * max(self.workspace_extent)

    @property
    def workspace_extent(self) -> tuple:
        """``(3,)`` bounding-box size [m]."""
        return tuple(float(hi - lo) for lo, hi in zip(self.workspace_lo, self.workspace_hi))


@dataclass(frozen=True)
class HandReport:
    """Result of :func:`diagnose_hand`."""

    hand: str
    """Hand name."""
    palm_frame: str
    """Palm frame name."""
    approach_direction: tuple
    """``(3,)`` approach direction, palm frame."""
    fingers: tuple
    """One :class:`FingerSummary` per selected finger."""
    span: float
    """Largest distance between two fingers' tip samples [m]."""
    object_name: str | None = None
    """The object, or ``None`` for a hand-only report."""
    poses: dict = field(default_factory=dict)
    """Pose funnel ``{stage: count}`` over :data:`POSE_STAGES` (stages not reached are absent)."""
    plan_reason: str = ""
    """The planner's reason when it found nothing (or why it could not run)."""
    best_pose: np.ndarray | None = None
    """``(4, 4)`` palm in the object frame at the best pose: the plan's best result, else the
    pose with the most candidates for its worst finger."""
    best_pose_source: str = ""
    """``"plan"`` or ``"candidates"``."""
    reach_tolerance: float = defaults.REACH_TOLERANCE
    """The reach filter's tolerance [m]."""

    def worst_pose_stage(self) -> tuple[str, int, int] | None:
        """``(stage, before, after)`` of the pose stage that removes the most poses."""
        return _worst(self.poses, POSE_STAGES)

    def worst_point_stage(self, finger: str) -> tuple[str, int, int] | None:
        """``(stage, before, after)`` of the point stage that removes the most of ``finger``'s points."""
        f = next(x for x in self.fingers if x.name == finger)
        return _worst(f.points, POINT_STAGES)

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "hand": self.hand,
            "palm_frame": self.palm_frame,
            "approach_direction": list(self.approach_direction),
            "span": self.span,
            "fingers": [
                {"name": f.name, "tip_frame": f.tip_frame, "tip_radius": f.tip_radius,
                 "joints": [{"name": n, "lower": lo, "upper": hi} for n, lo, hi in f.joints],
                 "pad_direction": list(f.pad_direction), "pad_half_angle_deg": f.pad_half_angle_deg,
                 "workspace": {"lo": list(f.workspace_lo), "hi": list(f.workspace_hi),
                               "extent": list(f.workspace_extent), "thickness": f.workspace_thickness,
                               "samples": f.n_samples},
                 "points": dict(f.points), "probe": dict(f.probe), "flat": f.flat, "on_plane": f.on_plane,
                 "worst_point_stage": _stage_dict(self.worst_point_stage(f.name)) if f.points else None}
                for f in self.fingers
            ],
            "object": self.object_name,
            "poses": dict(self.poses),
            "worst_pose_stage": _stage_dict(self.worst_pose_stage()),
            "plan_reason": self.plan_reason,
            "findings": list(self.findings()),
            "best_pose": None if self.best_pose is None else np.asarray(self.best_pose).tolist(),
            "best_pose_source": self.best_pose_source,
        }

    def format(self) -> str:
        """Human-readable report (what ``reach-icr hand`` prints)."""
        a = ", ".join(f"{x:.3g}" for x in self.approach_direction)
        out = [f"hand {self.hand}: palm frame {self.palm_frame}, approach ({a}), {len(self.fingers)} fingers, "
               f"span {self.span:.4g} m"]
        for f in self.fingers:
            pad = ", ".join(f"{x:.3g}" for x in f.pad_direction)
            ext = " x ".join(f"{x:.4g}" for x in f.workspace_extent)
            flat = " - flat: the tip moves in a plane, so it touches a surface only along a curve" if f.flat else ""
            out.append(f"  {f.name}: tip frame {f.tip_frame}, tip radius {f.tip_radius:.4g} m, pad ({pad}) "
                       f"in the tip frame, cone {f.pad_half_angle_deg:.4g} deg; workspace {ext} m "
                       f"({f.n_samples} samples){flat}")
            for n, lo, hi in f.joints:
                out.append(f"      joint {n}: [{lo:.4g}, {hi:.4g}]")
        if self.object_name is None:
            return "\n".join(out)
        out.append(f"on {self.object_name}: palm poses surviving each stage: "
                   + " -> ".join(f"{s} {self.poses[s]}" for s in POSE_STAGES if s in self.poses))
        w = self.worst_pose_stage()
        if w:
            out.append(f"  removes the most poses: '{w[0]}' ({w[1]} -> {w[2]}){_HINTS.get(w[0], '')}")
        for f in self.fingers:
            if not f.points:
                continue
            line = " -> ".join(f"{s} {f.points[s]}" for s in POINT_STAGES if s in f.points)
            wf = self.worst_point_stage(f.name)
            tail = f"; removes the most: '{wf[0]}'" if wf else ""
            out.append(f"  {f.name}: candidate points over the palm-clear poses: {line}{tail}")
            if f.probe:
                pr = f.probe
                out.append(f"      IK probe at the {pr['poses']} most promising poses: of {pr['sampled']} sampled "
                           f"candidates, {pr['ik']} reached by IK, {pr['ik and clear']} also clear of the object")
            if f.on_plane is not None:
                out.append(f"      flat finger: {f.on_plane} of its {f.points.get('pad cone', 0)} pad-cone candidates "
                           f"lie within the IK tolerance ({1e3 * f.ik_tolerance:.3g} mm) of its plane")
        if self.plan_reason:
            out.append(f"  planner: {' '.join(self.plan_reason.split())}")
        out.extend(f"  finding: {x}" for x in self.findings())
        return "\n".join(out)

    def findings(self) -> tuple[str, ...]:
        """The causes the counts point to, each with what to try (empty when nothing stands out)."""
        out = []
        dead = [f for f in self.fingers if f.probe and f.probe.get("sampled", 0) and not f.probe.get("ik", 0)]
        flat_dead = [f for f in dead if f.on_plane is not None]
        if flat_dead:
            names = ", ".join(f.name for f in flat_dead)
            hits = ", ".join(f"{f.on_plane} of {f.points.get('pad cone', 0)}" for f in flat_dead)
            out.append(
                f"IK reaches none of the probed candidates of {names}: flat fingers (two parallel joints) reach a "
                f"surface point only when its tip target lies within the IK tolerance "
                f"({1e3 * flat_dead[0].ik_tolerance:.3g} mm) of the finger's plane ({hits} candidates do), while "
                f"the reach filter keeps points within {1e3 * self.reach_tolerance:.3g} mm; a looser IK tolerance "
                "(hand --ik-tolerance 0.001, plan --setting ik_tolerance=0.001: the tip may then sit up to 1 mm off "
                "the planned point) gives them points to reach")
        other = [f for f in dead if f.on_plane is None]
        if other:
            out.append(f"IK reaches none of the probed candidates of {', '.join(f.name for f in other)}: check the "
                       "tip frame, tip_offset and pad_direction (reach-icr hand --png shows the workspace)")
        return tuple(out)


_HINTS = {
    "palm clear": ": the palm (or an unused finger) hits the object; try larger stand-offs (--standoffs)",
    "within reach": ": the object is out of the fingertips' reach; check the object's scale and the stand-offs",
    "pad cone": ": reachable points face the wrong way for the pads; check pad_direction and pad_half_angle_deg",
    "searched": (": the planner's attainability probe found no force-closure combination of the fingers' candidates "
                 "(pads that cannot oppose each other, or too few candidates per finger), or the pose budget "
                 "(--pose-budget) ran out"),
    "grasped": ": no force-closure grasp was confirmed by IK and collision checks; raise mu or the pose budget",
    "confirmed": ": the regions did not survive IK and collision checks",
}


def _worst(counts: dict, stages) -> tuple[str, int, int] | None:
    seq = [(s, counts[s]) for s in stages if s in counts]
    best = None
    for (_, before), (s, after) in itertools.pairwise(seq):
        if before > after and (best is None or before - after > best[1] - best[2]):
            best = (s, int(before), int(after))
    return best


def _stage_dict(w):
    return None if w is None else {"stage": w[0], "before": w[1], "after": w[2]}
