"""The planner's stages, each a function from typed records to typed records.

1. :func:`~reach_icr.planning.probing.filter_poses`: palm and resting fingers against the
   object (FCL), a coarse reachability filter on every few surface points to rank the poses,
   then the full filter (:func:`~reach_icr.hand.reach.candidate_mask`) on the best
   ``probe_poses``: :class:`PalmPose` -> :class:`PoseCandidate` -> :class:`FilteredPose`;
   :class:`~reach_icr.planning.probing.ProbeRounds` runs it with the probe, a round at a time
   down the ranking (stages 1 and 2 live in :mod:`reach_icr.planning.probing`).
2. :func:`~reach_icr.planning.probing.probe_attainability`: IK + collision on a few candidates
   per finger: :class:`FilteredPose` -> :class:`ProbedPose` carrying an :class:`Attainability` memo.
3. :func:`find_initial_grasp` and :func:`grow_regions`: the best search result whose contacts
   are attainable (or, when the search keeps landing on refused contacts or touching fingers,
   the best force-closure grasp among confirmed points whose fingers are pairwise free:
   :mod:`~reach_icr.planning.attained`), then :func:`~reach_icr.icr.regions.compute_icr` with
   the mask: :class:`ProbedPose` -> :class:`InitialGrasp`.
4. :func:`confirm_regions`: optional extension, then IK + collision for every region point:
   :class:`InitialGrasp` -> :class:`ConfirmedRegions`.
5. :func:`clear_finger_pairs`: every pair of points of two fingers, and every point against the
   palm and the resting fingers, made clear by the margin (:mod:`reach_icr.hand.clearance`:
   swept bounds, exact FCL distances, re-seeded IK, then greedy removal that keeps the initial
   contacts and each region's component): :class:`ConfirmedRegions` -> :class:`ClearedRegions`
   (``None`` when the initial contacts themselves conflict). Removing points keeps the regions
   sound, for the same reason as the pruning below. The initial grasp is held to the same
   certified check (:meth:`PlanRun.fingers_free`).

Three feedback loops carry what kinematics learnt back into the grasp search, each by name:

- **the probe's seeds** (:class:`Attainability`): points the probe confirmed seed half of the
  search's random starts, and points it found unattainable leave the mask;
- **mask shrinking after IK failures** (:func:`shrink_mask`, inside :func:`find_initial_grasp`):
  a contact that fails IK or collides is removed from the finger's mask and the search runs
  again on the smaller mask; the regions then grow within that mask;
- **pruning to the confirmed component** (:func:`prune_to_confirmed_component`): each final
  region is the connected component of IK-confirmed points around the initial contact, which
  keeps it sound (every placement of the smaller region is one of the larger).
"""

from __future__ import annotations

import numpy as np

from ..hand.clearance import check_clearance, clearance_model, ik_alternatives, resolve_conflicts
from ..hand.ik import ConfirmRequest, IKBatch, confirm_points
from ..icr.extension import extend_icr
from ..icr.regions import compute_icr
from .attained import search_attained
from .grasps import search_grasps
from .records import (
    Attainability,
    AttainedGrasp,
    ClearedRegions,
    ConfirmedRegions,
    FilteredPose,
    InitialGrasp,
    ProbedPose,
)
from .scene import PlanningScene, StageTimer, Tally
from .scoring import get_score

__all__ = [
    "PlanRun",
    "clear_finger_pairs",
    "confirm_regions",
    "find_initial_grasp",
    "grow_regions",
    "prune_to_confirmed_component",
    "search_attained",
    "shrink_mask",
]


# ---------------------------------------------------------------------------------------------
class PlanRun:
    """One plan's run: the scene, the stage timer and the counts."""

    def __init__(self, scene: PlanningScene, timer: StageTimer, tally: Tally, say):
        self.scene, self.timer, self.tally, self.say = scene, timer, tally, say
        self.score = get_score(scene.settings.score)
        with timer.stage("clearance"):  # built once per hand and margin (cached)
            self.clearance = clearance_model(scene.hand, scene.settings.collision.finger_clearance, scene.settings.seed)
        self.refused = dict.fromkeys(scene.hand.finger_names, 0)
        """Per finger: contacts of searched grasps (or fallback candidates) that IK/collision refused."""
        self.tried = dict.fromkeys(scene.hand.finger_names, 0)
        """Per finger: contacts of searched grasps (or fallback candidates) given to IK/collision."""
        self.fc_poses = 0
        """Searched poses where the search found a force-closure grasp among the candidates."""
        self.pair_refused = 0
        """Attained grasps refused for finger-finger or finger-palm contact."""
        self.pair_blocked = 0
        """Poses where no combination of confirmed points (one per finger) kept the fingers apart."""

    def confirm(self, T, finger, indices, cm, extra_seeds=None) -> IKBatch:
        """IK + object collision for points of one finger; time split into ``ik`` and ``collision``."""
        sc = self.scene
        c0 = self.timer.collision_clock()
        b = confirm_points(sc.hand, sc.workspace, sc.obj, T, ConfirmRequest(finger, indices, cm, extra_seeds),
                           ik=sc.settings.ik, checker=sc.collision)
        dc = self.timer.collision_clock() - c0
        self.timer.add("collision", dc)
        self.timer.add("ik", b.time_s - dc)
        self.tally.ik_calls += b.n_ik_calls
        return b

    def fingers_free(self, configurations) -> bool:
        """Certified finger-finger / finger-palm check of one placement (``n`` joint vectors):
        the same check, margin and geometry as :func:`clear_finger_pairs`."""
        with self.timer.stage("clearance"):
            chk = check_clearance(self.clearance, [np.asarray(q, dtype=float)[None] for q in configurations])
        self.tally.finger_pair_checks += chk.counts.pairs
        return chk.clear


# ---------------------------------------------------------------------------------------------
# stage 3: initial grasp and regions
def shrink_mask(mask: np.ndarray, memo: Attainability) -> np.ndarray:
    """The feedback of IK failures into the search: ``mask`` less every point known unattainable."""
    for fi, p in memo.failed():
        mask[fi, p] = False
    return mask


def _attain(run: PlanRun, fp: FilteredPose, memo: Attainability, g: np.ndarray):
    """Configurations of grasp ``g`` from the memo (IK on the unknown contacts, in finger order),
    or ``(None, (row, point))`` at the first unattainable contact."""
    qs = []
    for fi, (f, p) in enumerate(zip(run.scene.hand.fingers, g, strict=True)):
        key = (fi, int(p))
        run.tried[f.name] += 1
        if key not in memo.known:
            b = run.confirm(fp.object_to_palm, f, [int(p)], fp.candidates)
            memo.known[key] = b.configurations[0] if b.success[0] else None
        if memo.known[key] is None:
            run.refused[f.name] += 1
            return None, key
        qs.append(memo.known[key])
    return qs, None


def find_initial_grasp(run: PlanRun, probed: ProbedPose, seed: int):
    """The best grasp whose contacts are IK-confirmed, clear of the object, and free of
    finger-finger contact; at most ``grasp_tries`` grasps are tried in all, then
    :func:`search_attained` searches among confirmed points only (only it, with the
    ``attained_first`` setting).

    Returns:
        An :class:`AttainedGrasp`, or ``None``.
    """
    s, fp = run.scene.settings, probed.filtered
    memo = probed.attainability.copy()
    mask = shrink_mask(np.array(fp.candidates.mask, dtype=bool), memo)
    tried, tried_keys, fc = 0, set(), False
    if s.grasp.attained_first:
        return search_attained(run, probed, memo, mask, seed)
    good = memo.attained(run.scene.hand.n_fingers)
    for round_ in range(s.grasp.grasp_tries):
        with run.timer.stage("initial_grasp"):
            grasps = search_grasps(run.scene.wrenches, mask, seed=seed + round_, search=s.grasp,
                                   directions=run.scene.directions, starts_from=good)
        grasps = [g for _q, g in grasps if tuple(g.tolist()) not in tried_keys]
        if grasps and not fc:
            fc = True
            run.fc_poses += 1
        if not grasps or tried >= s.grasp.grasp_tries:
            break
        for g in grasps:
            if tried >= s.grasp.grasp_tries:
                break
            if any(not mask[f, p] for f, p in enumerate(g)):
                continue
            tried += 1
            tried_keys.add(tuple(g.tolist()))
            qs, failed = _attain(run, fp, memo, g)
            if failed is not None:
                mask[failed] = False  # the mask changed: search again
                break
            if run.fingers_free(qs):
                return AttainedGrasp(g, tuple(qs), mask)
            run.pair_refused += 1
        if not mask.any(axis=1).all():
            return None
    return search_attained(run, probed, memo, mask, seed, fc)


def grow_regions(run: PlanRun, probed: ProbedPose, found: AttainedGrasp) -> InitialGrasp:
    """Stage ``icr``: the initial regions of a found grasp within its shrunk mask."""
    s = run.scene.settings
    icr = found.icr
    if icr is None:
        with run.timer.stage("icr"):
            icr = compute_icr(run.scene.wrenches, found.grasp, alpha=s.icr.alpha, test=s.icr.test,
                              candidate_mask=found.mask)
    bound = run.score.icr_bound(icr, s.icr.extend is not None, probed.filtered.bound)
    return InitialGrasp(probed.filtered, found.configurations, found.mask, icr, bound)


# ---------------------------------------------------------------------------------------------
# stage 4: extension and confirmation
def _extend(run: PlanRun, ig: InitialGrasp) -> tuple:
    s = run.scene.settings
    if s.icr.extend is None:
        return ig.icr.regions
    e = s.extension
    with run.timer.stage("extension"):
        ext = extend_icr(ig.icr, method=s.icr.extend, candidate_mask=ig.mask, criterion=s.icr.criterion,
                         tol=e.cone_tol, rounds=e.rounds, max_depth=e.max_depth, max_cones=e.max_cones,
                         exact_limit=e.exact_limit, exact_max_tests=e.exact_max_tests, n_dirs=e.directions)
    return ext.regions


def prune_to_confirmed_component(run: PlanRun, fp: FilteredPose, finger, region, start: int, q_start):
    """Breadth-first IK/collision confirmation of ``region`` from ``start``: waves of neighbours,
    each seeded with its confirmed parent's configuration.

    Returns ``(indices (m,) sorted, configurations (m, k))`` of the connected component of
    confirmed points containing ``start``.
    """
    obj = run.scene.obj
    inreg = np.zeros(obj.n_points, bool)
    inreg[region] = True
    visited = np.zeros(obj.n_points, bool)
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
        b = run.confirm(fp.object_to_palm, finger, wave, fp.candidates, extra_seeds=extra)
        frontier = []
        for p, ok, q in zip(wave.tolist(), b.success, b.configurations, strict=True):
            if ok:
                conf[p] = np.asarray(q, dtype=float)
                frontier.append(p)
    idx = np.array(sorted(conf), dtype=np.int64)
    qs = np.stack([conf[int(i)] for i in idx]) if len(idx) else np.zeros((0, finger.n_joints))
    return idx, qs


def confirm_regions(run: PlanRun, ig: InitialGrasp) -> ConfirmedRegions:
    """Stages ``extension`` (optional), ``ik`` and ``collision``: every region point confirmed."""
    regions = _extend(run, ig)
    confirmed, confs = [], []
    for f, region, start, qs in zip(run.scene.hand.fingers, regions, ig.icr.grasp, ig.configurations, strict=True):
        idx, qq = prune_to_confirmed_component(run, ig.filtered, f, region, int(start), qs)
        confirmed.append(idx)
        confs.append(qq)
    return ConfirmedRegions(ig, tuple(confirmed), tuple(confs), tuple(len(r) for r in regions))


# ---------------------------------------------------------------------------------------------
# stage 5: finger-pair clearance
def clear_finger_pairs(run: PlanRun, cr: ConfirmedRegions) -> ClearedRegions | None:
    """Stage ``clearance``: make the confirmed regions jointly attainable (module docstring).

    Returns:
        The :class:`ClearedRegions`, or ``None`` when the initial contacts conflict.
    """
    sc, ig = run.scene, cr.initial
    T = ig.filtered.object_to_palm
    fingers = sc.hand.fingers
    n_alt = sc.settings.collision.clearance_ik_alternatives

    def alternatives(a: int, point: int):
        return ik_alternatives(sc.hand, sc.workspace, sc.obj, T, fingers[a], point, checker=sc.collision,
                               n_seeds=max(n_alt, 1))

    with run.timer.stage("clearance", split_collision=True):
        res = resolve_conflicts(run.clearance, cr.regions, cr.configurations, ig.icr.grasp,
                                (sc.obj.neighbor_indptr, sc.obj.neighbor_indices),
                                alternatives=alternatives if n_alt > 0 else None, max_alternatives=n_alt)
    run.tally.finger_pair_checks += res.before.counts.pairs + res.after.counts.pairs
    if not res.feasible:
        return None
    before, after = res.before.counts, res.after.counts
    report = {
        "checked": after.pairs, "colliding": after.colliding,
        "cleared_by_region_bounds": after.cleared_by_region_bounds,
        "cleared_by_link_bounds": after.cleared_by_link_bounds, "tested_exactly": after.tested_exactly,
        "static_checked": after.static_checked, "static_colliding": after.static_colliding,
        "margin": res.after.margin,
        "before": {"checked": before.pairs, "colliding": before.colliding,
                   "static_colliding": before.static_colliding, "sizes": [len(r) for r in cr.regions]},
        "reseeded": res.reseeded, "removed": list(res.removed),
    }
    rows = [int(np.searchsorted(r, int(p))) for r, p in zip(res.regions, ig.icr.grasp, strict=True)]
    initial = tuple(np.array(q[j]) for q, j in zip(res.configurations, rows, strict=True))
    return ClearedRegions(cr, res.regions, res.configurations, initial, report)
