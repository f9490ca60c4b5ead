"""Stages 1 and 2 of the planner: the reachability filter down the coarse pose ranking, and the
attainability probe (IK + collision on a few candidates per finger), a round at a time.

:class:`PalmPose` -> :class:`PoseCandidate` -> :class:`FilteredPose` -> :class:`ProbedPose`
(:mod:`reach_icr.planning.stages` runs the stages after these on the same :class:`PlanRun`).
"""

from __future__ import annotations

import numpy as np

from ..hand.reach import candidate_mask, evenly_spread
from .poses import PalmPose
from .records import Attainability, FilteredPose, PoseCandidate, ProbedPose
from .stages import PlanRun

__all__ = ["PROBE_ROUNDS", "ProbeRounds", "filter_and_probe", "filter_poses", "filter_ranked", "probe_attainability"]


# ---------------------------------------------------------------------------------------------
# stage 1: clearance and reachability
def _coarse_candidates(run: PlanRun, poses: list[PalmPose]) -> list[PoseCandidate]:
    sc, s = run.scene, run.scene.settings
    stride = max(1, sc.obj.n_points // s.poses.coarse_points)
    coarse_surface = (sc.obj.points[::stride], sc.obj.normals[::stride])
    out = []
    for pose in poses:
        T = pose.transform_object_to_palm
        if not sc.collision.static_free(T):
            continue
        run.tally.poses_clear += 1
        cmc = candidate_mask(sc.hand, sc.workspace, coarse_surface, T, tolerance=s.reach.tolerance,
                             n_neighbours=s.poses.coarse_neighbours, n_seeds=1)
        if stride == 1 and np.any(cmc.n_candidates == 0):
            continue
        out.append(PoseCandidate(pose, T, run.score.estimate(cmc.n_candidates)))
    out.sort(key=lambda c: (-c.estimate, c.pose.index))
    return out


def filter_poses(run: PlanRun, poses: list[PalmPose]) -> list[FilteredPose]:
    """Stage ``filter``: poses clear of the object, best coarse estimate first, with the full
    filter on them until ``probe_poses`` have candidates for every finger."""
    with run.timer.stage("filter", split_collision=True):
        ranked = _coarse_candidates(run, poses)
    return filter_ranked(run, ranked, run.scene.settings.poses.probe_poses)


def filter_ranked(run: PlanRun, ranked, count: int) -> list[FilteredPose]:
    """The full filter on the coarse-ranked poses ``ranked`` (a list or an iterator, consumed in
    order and no further than needed), until ``count`` have candidates for every finger."""
    sc, s = run.scene, run.scene.settings
    out = []
    ranked = iter(ranked)
    with run.timer.stage("filter", split_collision=True):
        while len(out) < count:
            cand = next(ranked, None)
            if cand is None:
                break
            cm = candidate_mask(sc.hand, sc.workspace, sc.obj, cand.object_to_palm, tolerance=s.reach.tolerance,
                                n_neighbours=s.reach.neighbours, n_seeds=s.ik.seeds)
            if np.any(cm.n_candidates == 0):
                continue
            run.tally.poses_reachable += 1
            run.tally.candidates += int(cm.n_candidates.sum())
            out.append(FilteredPose(cand.pose, cand.object_to_palm, cm, run.score.bound(cm.n_candidates)))
    return out


#: The probe goes on down the coarse ranking, ``probe_poses`` at a time, until ``probe_poses``
#: poses have an attainable probed point for every finger, or this many rounds were probed.
PROBE_ROUNDS = 4


class ProbeRounds:
    """Stages ``filter`` and probe, a round at a time down the coarse ranking: the coarse ranking
    (most reachable candidates first) says little about attainability (the poses with the most
    candidates are those where the object sits deepest in the hand, and there the fingers' links
    hit it), so the full filter and the probe go on down the ranking, ``probe_poses`` poses a
    round (:meth:`next`); :meth:`first` runs the rounds every plan runs, and the anytime search
    asks for more (:func:`~reach_icr.planning.planner.plan`)."""

    def __init__(self, run: PlanRun, poses: list[PalmPose]):
        self.run = run
        with run.timer.stage("filter", split_collision=True):
            self._rest = iter(_coarse_candidates(run, poses))
        self.filtered: list[FilteredPose] = []
        """Every pose filtered so far, in the coarse ranking's order."""
        self.done = False
        """The ranking ran out."""

    def next(self) -> list[ProbedPose]:
        """One round: the next ``probe_poses`` poses with candidates for every finger, probed
        (best estimate first; empty when the ranking ran out)."""
        if self.done:
            return []
        k = self.run.scene.settings.poses.probe_poses
        chunk = filter_ranked(self.run, self._rest, k)
        self.filtered += chunk
        self.done = len(chunk) < k
        return probe_attainability(self.run, chunk)

    def first(self) -> list[ProbedPose]:
        """Rounds until ``probe_poses`` poses have a positive probe estimate (every finger with an
        attainable probed point), at most :data:`PROBE_ROUNDS`; best estimate first."""
        k, probed = self.run.scene.settings.poses.probe_poses, []
        for _ in range(PROBE_ROUNDS):
            if self.done or sum(p.estimate > 0 for p in probed) >= k:
                break
            probed += self.next()
        probed.sort(key=lambda p: (-p.estimate, p.filtered.pose.index))
        return probed


def filter_and_probe(run: PlanRun, poses: list[PalmPose]) -> tuple[list[FilteredPose], list[ProbedPose]]:
    """The rounds every plan runs (:meth:`ProbeRounds.first`): ``(filtered, probed)``, every
    filtered pose and the probed ones best estimate first."""
    rounds = ProbeRounds(run, poses)
    probed = rounds.first()
    return rounds.filtered, probed


# ---------------------------------------------------------------------------------------------
# stage 2: the attainability probe
def probe_attainability(run: PlanRun, filtered: list[FilteredPose]) -> list[ProbedPose]:
    """IK + collision on ``probe_points`` evenly spread candidates per finger; best estimate first."""
    probe_points = run.scene.settings.poses.probe_points
    out = []
    for fp in filtered:
        memo, est = Attainability(), []
        for fi, f in enumerate(run.scene.hand.fingers):
            idx = evenly_spread(fp.candidates.mask[fi], probe_points)
            b = run.confirm(fp.object_to_palm, f, idx, fp.candidates)
            for p, ok, q in zip(idx.tolist(), b.success, b.configurations, strict=True):
                memo.known[(fi, p)] = np.asarray(q) if ok else None
            est.append(len(np.flatnonzero(fp.candidates.mask[fi])) * float(b.success.mean()))
        out.append(ProbedPose(fp, run.score.estimate(est), memo))
    out.sort(key=lambda p: (-p.estimate, p.filtered.pose.index))
    return out
