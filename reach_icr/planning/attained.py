"""Force-closure grasps among confirmed points whose fingers are free of each other.

The fallback of the initial-grasp search (:func:`~reach_icr.planning.stages.find_initial_grasp`)
when searching the filter's candidates keeps landing on contacts that IK or collision refuse, or
on attained grasps whose fingers touch. On small objects (4-6 cm across for the Allegro) the
second is the rule: the force-closure grasps of best ``Q`` among the confirmed points spread the
contacts around the object, and adjacent fingers then meet (measured: on a 4.9 cm sphere at the
poses the search tried, 0 of 500-4000 combinations of confirmed points were free of finger
contact, the index-middle pairs 0-35% free; at three other poses 9-42 were, with ``Q`` up to 0.09).

So the search here works on what the hand can actually do at the pose:

1. the confirmed points of each finger and their joint values (IK + object collision);
2. one certified pairwise check of all of them at once (:func:`~reach_icr.hand.clearance.check_clearance`:
   the same check, geometry and margin as the planner's finger-finger test), which gives the
   points that touch the palm or a resting finger (dropped) and, per pair of fingers, which
   points can be held together (:func:`pair_compatibility`);
3. the combinations of one point per finger that are pairwise compatible (:func:`compatible_tuples`,
   a join finger by finger; sampled down to ``limit`` rows when larger);
4. their support-function bound of ``Q`` (the same directions as the main search), and the exact
   ``Q`` (Qhull) best bound first until no row left can beat the best found, for at most
   ``max_exact`` rows (3 ``grasp_tries``, 36 by default) (:func:`best_compatible_grasps`);
5. of the best :data:`WIDEST_OF` by ``Q``, the one whose grown regions bound the pose's score highest.

Every grasp returned is attained and free of finger contact by construction.
"""

from __future__ import annotations

import numpy as np

from .. import defaults
from ..geometry.closure import grasp_quality
from ..hand.clearance import check_clearance
from ..hand.reach import evenly_spread
from ..icr.regions import compute_icr
from .grasps import support_bounds, support_table
from .records import AttainedGrasp

__all__ = ["PairCompatibility", "best_compatible_grasps", "compatible_tuples", "pair_compatibility", "search_attained"]

#: Combinations of confirmed points kept at most per join step (sampled beyond).
TUPLE_LIMIT = 20000
#: The fallback grows the regions of this many of its best grasps by ``Q`` and keeps the widest.
WIDEST_OF = 4


class PairCompatibility:
    """Which confirmed points of two fingers can be held together.

    Attributes:
        usable: per finger, ``(n_f,)`` bool: the point is clear of the palm and the resting fingers.
        pair: ``{(a, b): (n_a, n_b) bool}`` for ``a < b``: points ``i`` of finger ``a`` and ``j``
            of finger ``b`` are usable, distinct, and their fingers stay apart by the margin.
        checked: point pairs the check looked at.
        conflicts: point pairs closer than the margin.
    """

    def __init__(self, usable, pair, checked: int, conflicts: int):
        self.usable, self.pair, self.checked, self.conflicts = usable, pair, checked, conflicts


def pair_compatibility(model, points, configurations) -> PairCompatibility:
    """One certified check of every confirmed point of every finger against every other's.

    Args:
        model: the hand's :class:`~reach_icr.hand.clearance.ClearanceModel`.
        points: per finger, ``(n_f,)`` int surface-point indices.
        configurations: per finger, ``(n_f, k_f)`` joint values at those points [rad or m].

    Returns:
        A :class:`PairCompatibility`.
    """
    chk = check_clearance(model, [np.asarray(q, dtype=float).reshape(len(p), -1)
                                  for p, q in zip(points, configurations, strict=True)])
    n = len(points)
    usable = [np.ones(len(p), bool) for p in points]
    for f, i in chk.static_conflicts:
        usable[f][i] = False
    pair = {}
    for a in range(n):
        for b in range(a + 1, n):
            pa, pb = np.asarray(points[a]), np.asarray(points[b])
            pair[(a, b)] = (pa[:, None] != pb[None, :]) & usable[a][:, None] & usable[b][None, :]
    for a, i, b, j in chk.pair_conflicts:
        pair[(int(a), int(b))][i, j] = False
    return PairCompatibility(usable, pair, chk.counts.pairs + chk.counts.static_checked,
                             chk.counts.colliding + chk.counts.static_colliding)


def compatible_tuples(compat: PairCompatibility, limit: int = TUPLE_LIMIT, seed: int = defaults.SEED) -> np.ndarray:
    """``(m, n)`` int rows (one per finger, into its confirmed points) of the pairwise-compatible
    combinations: every one when there are at most ``limit`` at each step of the join, else a
    seeded uniform sample of ``limit`` at the steps that exceed it."""
    rng = np.random.default_rng(seed)
    n = len(compat.usable)
    rows = np.flatnonzero(compat.usable[0])[:, None]
    for f in range(1, n):
        ok = np.broadcast_to(compat.usable[f], (len(rows), len(compat.usable[f]))).copy()
        for a in range(f):
            ok &= compat.pair[(a, f)][rows[:, a]]
        r, j = np.nonzero(ok)
        rows = np.column_stack([rows[r], j])
        if len(rows) > limit:
            rows = rows[np.sort(rng.choice(len(rows), limit, replace=False))]
    return rows.astype(np.int64).reshape(-1, n)


def best_compatible_grasps(wrench_set, directions: np.ndarray, points, rows: np.ndarray, top: int,
                           max_exact: int | None = None) -> list[tuple[float, np.ndarray]]:
    """The ``top`` force-closure grasps of best ``Q`` among ``rows`` (:func:`compatible_tuples`).

    Best first by the support-function bound (``min_u max_f max_w u . w``, an upper bound of
    ``Q``): rows get the exact ``Q`` (Qhull) in the order of their bound until ``top`` grasps are
    found whose ``Q`` is at least the next row's bound (so no row left can beat them: the result
    is exact), or ``max_exact`` rows were evaluated (``None``: no limit).

    Returns:
        ``[(Q, grasp (n,) int surface points)]``, best ``Q`` first; only force-closure grasps.
    """
    if len(rows) == 0:
        return []
    grasps = np.column_stack([np.asarray(points[f], np.int64)[rows[:, f]] for f in range(len(points))])
    bound = support_bounds(support_table(wrench_set, np.asarray(directions, dtype=float)), grasps)
    out = []
    for k, r in enumerate(np.argsort(-bound, kind="stable")):
        if bound[r] <= defaults.FACET_TOL or (max_exact is not None and k >= max_exact):
            break
        if len(out) >= top and out[top - 1][0] >= bound[r]:
            break  # no row left can beat the top found
        g = grasps[r].copy()
        q = grasp_quality(wrench_set.of(g))
        if q > defaults.FACET_TOL:
            out.append((float(q), g))
            out.sort(key=lambda t: (-t[0], t[1].tolist()))
    return out[:top]


def _confirm_spread(run, fp, memo, mask, count: int) -> None:
    """IK + collision on ``count`` candidates per finger evenly spread over ``mask`` (those not in
    the memo yet); the results go into ``memo``, the refusals into ``run.refused``."""
    for fi, f in enumerate(run.scene.hand.fingers):
        idx = np.array([p for p in evenly_spread(mask[fi], count).tolist() if (fi, p) not in memo.known], np.int64)
        if idx.size:
            b = run.confirm(fp.object_to_palm, f, idx, fp.candidates)
            for p, ok, q in zip(idx.tolist(), b.success, b.configurations, strict=True):
                memo.known[(fi, p)] = np.asarray(q) if ok else None
            run.refused[f.name] += int((~b.success).sum())
            run.tried[f.name] += int(idx.size)


def search_attained(run, probed, memo, mask: np.ndarray, seed: int, fc_counted: bool = False):
    """The fallback of :func:`~reach_icr.planning.stages.find_initial_grasp` (module docstring):
    confirm ``attained_points`` candidates per finger at once (evenly spread over its candidates),
    then search force-closure grasps among the confirmed points whose fingers are pairwise free.

    Args:
        run: the :class:`~reach_icr.planning.stages.PlanRun` (its counts are updated: refused
            contacts per finger, poses with force closure, grasps refused for finger contact).
        probed: the :class:`~reach_icr.planning.records.ProbedPose`.
        memo: its :class:`~reach_icr.planning.records.Attainability` (extended here).
        mask: ``(n, N)`` bool candidates less the points known unattainable (shrunk here).
        seed: seed of the sampled combinations.
        fc_counted: the pose is already counted among those with force-closure grasps.

    Returns:
        An :class:`AttainedGrasp` (with ``mask``, the candidates less the refused points), or ``None``.
    """
    s, fp, hand = run.scene.settings, probed.filtered, run.scene.hand
    _confirm_spread(run, fp, memo, mask, s.grasp.attained_points)
    for fi, p in memo.failed():
        mask[fi, p] = False
    points = [p[mask[fi, p]] for fi, p in enumerate(memo.attained(hand.n_fingers))]
    if not all(len(p) for p in points):
        return None
    configurations = [np.stack([memo.known[(fi, int(p))] for p in pts]) for fi, pts in enumerate(points)]
    with run.timer.stage("clearance"):
        compat = pair_compatibility(run.clearance, points, configurations)
    run.tally.finger_pair_checks += compat.checked
    rows = compatible_tuples(compat, seed=seed)
    with run.timer.stage("initial_grasp"):
        grasps = best_compatible_grasps(run.scene.wrenches, run.scene.directions, points, rows, WIDEST_OF,
                                        max_exact=3 * s.grasp.grasp_tries)
    if not grasps:
        run.pair_blocked += int(len(rows) == 0)
        return None
    if not fc_counted:
        run.fc_poses += 1
    return _widest(run, probed, memo, mask, grasps)


def _widest(run, probed, memo, mask, grasps):
    """Of the best ``WIDEST_OF`` grasps by ``Q`` (free of finger contact), the one whose regions
    bound the pose's score highest (:meth:`~reach_icr.planning.scoring.Score.icr_bound`: for the
    tolerance score, the smallest finger's largest tolerance, ``scoring.tolerance_bound_mm``);
    ties go to the higher ``Q``."""
    s = run.scene.settings
    best = None
    for _q, g in grasps[:WIDEST_OF]:
        qs = [memo.known[(fi, int(p))] for fi, p in enumerate(g)]
        if not run.fingers_free(qs):  # the same certified check: holds by construction
            run.pair_refused += 1
            continue
        with run.timer.stage("icr"):
            icr = compute_icr(run.scene.wrenches, g, alpha=s.icr.alpha, test=s.icr.test, candidate_mask=mask)
        bound = run.score.icr_bound(icr, s.icr.extend is not None, probed.filtered.bound)
        if best is None or bound > best[0]:
            best = (bound, AttainedGrasp(g, tuple(qs), mask, icr))
    return None if best is None else best[1]
