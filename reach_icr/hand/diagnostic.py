"""Hand diagnostic: what a hand is, what it reaches, and where planning loses it on an object.

A new hand that finds no grasp gives little clue from the plan alone. :func:`diagnose_hand`
reports:

- per finger: its joints (limits), tip frame, tip radius, pad direction (tip frame) and pad cone;
  its fingertip workspace (Sobol samples of the tip point, palm frame): bounding box and extent;
- the hand's span (largest distance between two different fingers' tip samples);
- with an object: the **pose funnel**, how many candidate palm poses survive each stage
  (generated, palm clear of the object, every finger with a surface point within reach, every
  finger with a candidate whose normal fits its pad cone, then the planner's own stages: searched,
  force-closure grasp found, confirmed by IK and collision checks), and per finger the **point
  funnel** summed over the palm-clear poses (surface points, in the workspace's bounding box,
  within the reach tolerance of a tip sample, and also inside the pad cone). The stage that
  removes the most is named, for the poses and for each finger.

The first four pose stages are computed here with the planner's public pieces
(:func:`~reach_icr.planning.planner.candidate_palm_poses`, the collision checker's palm test and
the reach filter's own tests); the last three are the counts of :func:`~reach_icr.planning.
planner.plan` run with the same pose settings. :func:`plot_hand_report` draws each finger's
workspace samples (tip points, pad normals) against the object at the best pose. The report's
records, its text and its findings are in :mod:`reach_icr.hand.diagnostic_report`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import defaults
from .diagnostic_report import POINT_STAGES, POSE_STAGES, FingerSummary, HandReport

__all__ = ["POINT_STAGES", "POSE_STAGES", "FingerSummary", "HandReport", "IKProbe", "diagnose_hand", "plot_hand_report"]

def _finger_summary(hand, f, w) -> FingerSummary:
    lo, hi = w.tip_in_palm.min(axis=0), w.tip_in_palm.max(axis=0)
    sv = np.linalg.svd(w.tip_in_palm - w.tip_in_palm.mean(axis=0), compute_uv=False)
    thickness = 4.0 * float(sv[-1]) / math.sqrt(max(len(w.tip_in_palm), 1))
    return FingerSummary(
        workspace_thickness=thickness,
        name=f.name, tip_frame=f.tip_frame, tip_radius=float(f.tip_radius),
        joints=tuple((n, float(a), float(b)) for n, a, b in zip(f.joint_names, f.lower, f.upper)),
        pad_direction=tuple(float(x) for x in f.pad_direction),
        pad_half_angle_deg=math.degrees(f.pad_half_angle),
        workspace_lo=tuple(float(x) for x in lo), workspace_hi=tuple(float(x) for x in hi),
        n_samples=int(w.n_samples),
    )


def _point_stages(w, f, targets, normals, tol):
    """Masks of the point funnel for one finger at one pose: (in box, within reach, pad cone)."""
    lo = w.tip_in_palm.min(axis=0) - tol
    hi = w.tip_in_palm.max(axis=0) + tol
    in_box = np.all((targets >= lo) & (targets <= hi), axis=1)
    reach = np.zeros(len(targets), dtype=bool)
    cone = np.zeros(len(targets), dtype=bool)
    idx_box = np.flatnonzero(in_box)
    if idx_box.size:
        k = min(defaults.REACH_NEIGHBOURS, w.n_samples)
        dist, idx = w.tree.query(targets[idx_box], k=k, distance_upper_bound=tol)
        dist, idx = dist.reshape(len(idx_box), k), idx.reshape(len(idx_box), k)
        valid = idx < w.n_samples
        reach[idx_box] = valid.any(axis=1)
        cos = -np.einsum("ijk,ik->ij", w.pad_in_palm[np.where(valid, idx, 0)], normals[idx_box])
        cone[idx_box] = (valid & (cos >= f.cos_pad_half_angle - 1e-12)).any(axis=1)
    return in_box, reach, cone


def _on_plane(w, targets, cone, tol: float) -> int:
    """Pad-cone candidates whose tip target lies within ``tol`` of a flat finger's plane."""
    tips = w.tip_in_palm
    c = tips.mean(axis=0)
    normal = np.linalg.svd(tips - c, full_matrices=False)[2][-1]
    return int((np.abs((targets[cone] - c) @ normal) <= tol).sum())


@dataclass(frozen=True)
class IKProbe:
    """The diagnostic's IK probe: candidates per finger (evenly spread) confirmed by IK, without and
    with the object collision check, at the poses with the most candidates."""

    poses: int = 4
    """Poses probed (those with the most candidates)."""
    points: int = 12
    """Candidates per finger and pose."""


def diagnose_hand(hand, obj=None, *, directions: int = defaults.PLAN_DIRECTIONS, rolls: int = defaults.PLAN_ROLLS,
                  standoffs=None, run_plan: bool = True, use_cache: bool = True, probe: IKProbe | None = None,
                  **plan_options) -> HandReport:
    """Diagnose a hand, alone or on an object (module docstring).

    Args:
        hand: a loaded :class:`~reach_icr.hand.model.Hand` (its selected fingers are diagnosed).
        obj: a :class:`~reach_icr.geometry.objects.SurfaceModel` (object frame), or ``None``.
        directions, rolls, standoffs: the palm-pose search, as in :func:`~reach_icr.planning.planner.plan`.
        run_plan: also run the planner for its last three stages (searched, grasped, confirmed).
        probe: the IK probe (:class:`IKProbe`; default 4 poses, 12 points).
        use_cache: use the workspace cache.
        **plan_options: other :func:`~reach_icr.planning.planner.plan` keywords (``mu``, ``seed``...).

    Returns:
        A :class:`HandReport`.
    """
    from ..errors import ReachICRError
    from ..planning.planner import candidate_palm_poses, hand_span, plan
    from .collision import CollisionChecker
    from .reach import surface_in_palm
    from .workspace import build_workspace

    ws = build_workspace(hand, use_cache=use_cache)
    summaries = [_finger_summary(hand, f, ws.of(f)) for f in hand.fingers]
    report = dict(hand=hand.name, palm_frame=hand.palm_frame,
                  approach_direction=tuple(float(x) for x in hand.approach_direction),
                  span=float(hand_span(hand, ws)))
    if obj is None:
        return HandReport(fingers=tuple(summaries), **report)
    poses = candidate_palm_poses(hand, ws, obj, directions=directions, standoffs=standoffs, rolls=rolls)
    checker = CollisionChecker(hand, obj)
    counts = {s: 0 for s in POINT_STAGES}
    finger_counts = [dict(counts) for _ in hand.fingers]
    ik_tol = float(plan_options.get("ik_tolerance", defaults.IK_TOLERANCE))
    plane_hits = [0 if s.flat else None for s in summaries]
    n_clear = n_reach = n_cone = 0
    best_score, best_T = -1, None
    ranked = []  # (worst finger's candidates, pose index, T, candidate masks)
    for T, _d, _roll, _s in poses:
        object_to_palm = np.linalg.inv(T)
        if not checker.static_free(object_to_palm):
            continue
        n_clear += 1
        pts, nrm = surface_in_palm(obj, object_to_palm)
        per = []
        for fi, (f, fc) in enumerate(zip(hand.fingers, finger_counts)):
            box, reach, cone = _point_stages(ws.of(f), f, pts + f.tip_radius * nrm, nrm, hand.reach_tolerance)
            if plane_hits[fi] is not None:
                plane_hits[fi] += _on_plane(ws.of(f), pts + f.tip_radius * nrm, cone, ik_tol)
            fc["surface points"] += len(pts)
            fc["in workspace box"] += int(box.sum())
            fc["within reach"] += int(reach.sum())
            fc["pad cone"] += int(cone.sum())
            per.append((int(reach.sum()), int(cone.sum())))
        n_reach += all(r > 0 for r, _ in per)
        n_cone += all(c > 0 for _, c in per)
        score = min(c for _, c in per)
        ranked.append((score, len(ranked), T))
        if score > best_score:
            best_score, best_T = score, T
    pose_counts = {"generated": len(poses), "palm clear": n_clear, "within reach": n_reach, "pad cone": n_cone}
    probe = IKProbe() if probe is None else probe
    probes = _ik_probe(hand, ws, obj, checker, sorted(ranked, key=lambda t: (-t[0], t[1]))[:probe.poses],
                       probe.points, ik_tolerance=ik_tol)
    reason, best_source = "", "candidates" if best_T is not None else ""
    if run_plan:
        try:
            res = plan(obj, hand, directions=directions, rolls=rolls, standoffs=standoffs, top=1,
                       use_cache=use_cache, **plan_options)
        except ReachICRError as exc:
            reason = f"planner refused: {exc}"
        else:
            c = res.counts
            pose_counts.update({"searched": int(c.get("poses_searched", 0)),
                                "grasped": int(c.get("poses_grasped", 0)),
                                "confirmed": int(c.get("poses_confirmed", 0))})
            reason = res.reason
            if not res.empty:
                best_T, best_source = np.asarray(res.best.palm_in_object), "plan"
    fingers = tuple(FingerSummary(**{**s.__dict__, "points": fc, "probe": pr, "on_plane": hits, "ik_tolerance": ik_tol})
                    for s, fc, pr, hits in zip(summaries, finger_counts, probes, plane_hits))
    return HandReport(fingers=fingers, object_name=obj.name, poses=pose_counts, plan_reason=reason,
                      best_pose=best_T, best_pose_source=best_source, reach_tolerance=float(hand.reach_tolerance),
                      **report)


def _ik_probe(hand, ws, obj, checker, top, probe_points: int = 12,
              ik_tolerance: float = defaults.IK_TOLERANCE) -> list[dict]:
    """Per finger: sampled candidates, IK-confirmed, and IK-confirmed and clear, over ``top`` poses."""
    from ..settings import IKSettings
    from .ik import ConfirmRequest, confirm_points
    from .reach import candidate_mask

    ik = IKSettings(seeds=defaults.IK_SEEDS, tolerance=ik_tolerance)
    out = [{"poses": len(top), "sampled": 0, "ik": 0, "ik and clear": 0} for _ in hand.fingers]
    for _score, _i, T in top:
        object_to_palm = np.linalg.inv(T)
        cm = candidate_mask(hand, ws, obj, object_to_palm)
        for fi, f in enumerate(hand.fingers):
            idx = np.flatnonzero(cm.mask[fi])
            if not len(idx):
                continue
            idx = np.unique(idx[np.linspace(0, len(idx) - 1, min(len(idx), probe_points)).round().astype(int)])
            free = confirm_points(hand, ws, obj, object_to_palm, ConfirmRequest(f, idx, cm), ik=ik)
            clear = confirm_points(hand, ws, obj, object_to_palm, ConfirmRequest(f, idx, cm), ik=ik, checker=checker)
            out[fi]["sampled"] += len(idx)
            out[fi]["ik"] += int(free.success.sum())
            out[fi]["ik and clear"] += int(clear.success.sum())
    return out


def plot_hand_report(report: HandReport, hand, obj, path, max_samples: int = 2500, max_normals: int = 150,
                     seed: int = 0):
    """PNG: each finger's workspace samples (tip points, pad normals) against the object at the
    report's best pose (object frame), or in the palm frame without an object.

    Returns:
        The written path.
    """
    from pathlib import Path

    from ..viz.png import _plt
    from ..viz.scene3d import region_colour
    from .workspace import build_workspace

    plt = _plt()
    ws = build_workspace(hand)
    T = np.eye(4) if report.best_pose is None else np.asarray(report.best_pose, dtype=float)
    rng = np.random.default_rng(seed)
    fig = plt.figure(figsize=(7, 6.4))
    ax = fig.add_subplot(projection="3d")
    allp = []
    if obj is not None and report.best_pose is not None:
        pts = np.asarray(obj.points, dtype=float)
        if obj.dim == 2:
            pts = np.c_[pts, np.zeros(len(pts))]
        sel = rng.choice(len(pts), size=min(len(pts), 4000), replace=False)
        ax.scatter(*pts[sel].T, s=1, c="0.55", alpha=0.5, label=f"{obj.name} (surface points)")
        allp.append(pts)
    scale = report.span * 0.06 or 0.01
    for i, f in enumerate(hand.fingers):
        w = ws.of(f)
        tip = w.tip_in_palm @ T[:3, :3].T + T[:3, 3]
        pad = w.pad_in_palm @ T[:3, :3].T
        sel = rng.choice(len(tip), size=min(len(tip), max_samples), replace=False)
        col = region_colour(i)
        ax.scatter(*tip[sel].T, s=2, color=col, alpha=0.5, label=f"{f.name}: tip samples")
        sn = sel[:max_normals]
        ax.quiver(*tip[sn].T, *(scale * pad[sn]).T, color=col, linewidth=0.6, alpha=0.8)
        allp.append(tip)
    allp = np.vstack(allp)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    c, half = (lo + hi) / 2, float((hi - lo).max()) / 2 or 1.0
    ax.set_xlim(c[0] - half, c[0] + half)
    ax.set_ylim(c[1] - half, c[1] + half)
    ax.set_zlim(c[2] - half, c[2] + half)
    ax.set_box_aspect((1, 1, 1))
    frame = "object frame" if report.best_pose is not None else "palm frame"
    where = f" on {report.object_name} at the best pose ({report.best_pose_source})" if report.best_pose is not None \
        else ""
    ax.set_title(f"{report.hand}: fingertip workspaces{where} [{frame}, m]", fontsize=9)
    ax.legend(loc="upper left", fontsize=7, markerscale=4)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
