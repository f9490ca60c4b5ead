"""Resolving conflicts: other IK solutions of conflicting points, then greedy removal.

:func:`resolve_conflicts` first tries other IK solutions of the conflicting points (a point is
often reachable in a posture that clears its neighbour; :func:`ik_alternatives` re-seeds the IK
of :mod:`reach_icr.hand.reach`). Then it removes points greedily, never an initial contact,
in two orders: the point with the most conflicts first (ties: from the largest region), and
the most conflicts times the size of its region first (conflicts resolved per fraction of
volume lost); the order that keeps the larger volume wins. After each removal each region is
cut back to the connected component of the surface neighbour graph around its initial
contact. The result is re-checked from scratch.

Removing points keeps the force-closure guarantee: every placement of a sub-region is a
placement of the region it was cut from, so a sub-region of a sound region is sound.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ... import defaults
from ...errors import InvalidParameterError
from ..ik import solve_tip_ik
from ..reach import as_transform, surface_in_palm
from .check import ClearanceCheck, PairTally, check_clearance, element_conflicts
from .model import ClearanceModel

__all__ = ["ClearedRegions", "ik_alternatives", "resolve_conflicts"]


@dataclass(frozen=True, eq=False)
class ClearedRegions:
    """Result of :func:`resolve_conflicts`."""

    regions: tuple
    """``n`` sorted int arrays: the regions, pairwise clear (surface point indices)."""
    configurations: tuple
    """``n`` ``(m_i, k_i)`` float arrays [rad or m]: a configuration per region point (row ``j``
    for ``regions[i][j]``; re-seeded points carry their new configuration)."""
    feasible: bool
    """False when the initial contacts themselves conflict (then the regions are unchanged)."""
    reseeded: int
    """Conflicting points cleared by another IK solution."""
    removed: tuple
    """Points removed per finger (conflicts, and disconnection from the initial contact)."""
    before: ClearanceCheck
    """The check of the input regions."""
    after: ClearanceCheck
    """The re-check of the result (``after.clear`` when :attr:`feasible`)."""
    time_s: float
    """Wall time [s], checks included."""


def _row_clear(model: ClearanceModel, a: int, P_row: np.ndarray, poses: list) -> bool:
    """Whether finger ``a`` at one configuration (poses ``(1, G, 4, 4)``) clears the palm, the
    resting fingers and every configuration of the other fingers' regions."""
    hand = model.hand
    scratch = PairTally()
    ea = model.by_finger[hand.fingers[a].name]
    if model.static and element_conflicts(model, ea, P_row, model.static, model.static_poses[None], scratch).any():
        return False
    for b in range(hand.n_fingers):
        if b == a or not len(poses[b]):
            continue
        eb = model.by_finger[hand.fingers[b].name]
        if element_conflicts(model, ea, P_row, eb, poses[b], scratch).any():
            return False
    return True


def _component(indptr, indices, points: np.ndarray, keep: np.ndarray, start: int) -> np.ndarray:
    """Mask over ``points`` (sorted): the kept points connected to ``start`` on the graph."""
    row = {int(p): r for r, p in enumerate(points) if keep[r]}
    out = np.zeros(len(points), dtype=bool)
    if int(start) not in row:
        return out
    out[row[int(start)]] = True
    stack = [int(start)]
    while stack:
        p = stack.pop()
        for nb in indices[indptr[p] : indptr[p + 1]]:
            r = row.get(int(nb))
            if r is not None and not out[r]:
                out[r] = True
                stack.append(int(nb))
    return out


#: Re-seeding stops after this many conflicting points in a row kept every posture in conflict
#: (conflicts of the fingertips themselves, fixed by the contact points, no posture can clear).
RESEED_GIVE_UP = 4


def _reseed(model, regions, confs, check, alternatives, max_alternatives) -> int:
    """Give conflicting points other IK solutions that clear everything; returns how many."""
    hand = model.hand
    deg: dict = {}
    for a, i, b, j in check.pair_conflicts.tolist():
        deg[(a, i)] = deg.get((a, i), 0) + 1
        deg[(b, j)] = deg.get((b, j), 0) + 1
    for a, i in check.static_conflicts.tolist():
        deg[(a, i)] = deg.get((a, i), 0) + 1
    poses = [model.finger_poses(f.name, q) for f, q in zip(hand.fingers, confs, strict=True)]
    done = failed = 0
    # fewest conflicts first: a point in conflict with a few partners is the one a posture
    # change can clear; stop after RESEED_GIVE_UP points in a row found no clearing posture
    for (a, i), _ in sorted(deg.items(), key=lambda t: (t[1], t[0])):
        if failed >= RESEED_GIVE_UP:
            break
        if _row_clear(model, a, poses[a][i : i + 1], poses):
            continue  # cleared by an earlier re-seed of its partner
        failed += 1
        for tried, q in enumerate(alternatives(a, int(regions[a][i]))):
            if tried >= max_alternatives:
                break
            P = model.finger_poses(hand.fingers[a].name, np.asarray(q, dtype=float)[None])
            if _row_clear(model, a, P, poses):
                confs[a][i] = q
                poses[a][i] = P[0]
                done += 1
                failed = 0
                break
    return done


def _greedy_keep(model, regions, check, initial_rows, neighbours, weigh_size=False):
    """Keep masks after greedy removal, or None if an initial contact must go.

    The point removed next has the most conflicts (``weigh_size``: the most conflicts times its
    region's size, i.e. the most conflicts resolved per fraction of volume lost)."""
    hand = model.hand
    indptr, indices = neighbours
    keep = [np.ones(len(r), dtype=bool) for r in regions]
    initial = {(a, int(r)) for a, r in enumerate(initial_rows)}
    for a, i in check.static_conflicts.tolist():
        if (a, i) in initial:
            return None
        keep[a][i] = False
    edges = [tuple(e) for e in check.pair_conflicts.tolist()]
    changed = range(hand.n_fingers)
    while True:
        # a kept set is already its own component: only the finger that lost a point changes
        for a in changed:
            keep[a] = _component(indptr, indices, regions[a], keep[a], regions[a][initial_rows[a]])
        edges = [e for e in edges if keep[e[0]][e[1]] and keep[e[2]][e[3]]]
        if not edges:
            return keep
        deg: dict = {}
        for a, i, b, j in edges:
            for node in ((a, i), (b, j)):
                if node not in initial:
                    deg[node] = deg.get(node, 0) + 1
        if not deg:
            return None  # the initial contacts conflict with each other
        sizes = [int(k.sum()) for k in keep]
        if weigh_size:
            a, i = max(deg, key=lambda n: (deg[n] * sizes[n[0]], deg[n], -n[0], -n[1]))
        else:
            a, i = max(deg, key=lambda n: (deg[n], sizes[n[0]], -n[0], -n[1]))
        keep[a][i] = False
        changed = (a,)


def _log_volume(keep) -> float:
    return float(sum(np.log(max(int(k.sum()), 1)) for k in keep))


def resolve_conflicts(
    model: ClearanceModel,
    regions,
    configurations,
    initial,
    neighbours,
    alternatives=None,
    max_alternatives: int = defaults.CLEARANCE_IK_ALTERNATIVES,
    check: ClearanceCheck | None = None,
) -> ClearedRegions:
    """Make regions pairwise clear: re-seed IK of conflicting points, then remove points.

    Args:
        model: the hand's :class:`ClearanceModel`.
        regions: one sorted int array of surface point indices per selected finger.
        configurations: one ``(n_i, k_i)`` array per finger, row ``j`` for ``regions[i][j]``.
        initial: the initial contact per finger (a member of its region); never removed.
        neighbours: ``(indptr, indices)`` of the surface neighbour graph (CSR), for the
            connected component around each initial contact.
        alternatives: optional callable ``(finger position, point) -> iterable of (k,)``
            configurations that put the finger on the point and are clear of the object
            (e.g. :func:`ik_alternatives`); tried, at most ``max_alternatives`` per point,
            before any removal.
        max_alternatives: alternatives tried per conflicting point.
        check: the check of the input, if already computed.

    Returns:
        A frozen :class:`ClearedRegions` whose ``after`` check is clear when ``feasible``.
    """
    t0 = time.perf_counter()
    regions = [np.asarray(r, dtype=np.int64).reshape(-1) for r in regions]
    confs = [np.array(q, dtype=float).reshape(len(r), -1) for r, q in zip(regions, configurations, strict=True)]
    initial_rows = []
    for a, (r, p) in enumerate(zip(regions, initial, strict=True)):
        j = int(np.searchsorted(r, int(p)))
        if j >= len(r) or r[j] != int(p):
            raise InvalidParameterError(f"initial contact {p} is not in the region of finger #{a}")
        initial_rows.append(j)
    before = check_clearance(model, confs) if check is None else check
    after, reseeded = before, 0
    sizes0 = [len(r) for r in regions]
    if not before.clear and alternatives is not None:
        reseeded = _reseed(model, regions, confs, before, alternatives, max_alternatives)
        after = check_clearance(model, confs)
    feasible = True
    for _round in range(4):  # removal never adds conflicts; the re-check confirms it
        if after.clear:
            break
        keep = None
        for weigh in (False, True):  # both greedy orders; keep the larger volume
            k = _greedy_keep(model, regions, after, initial_rows, neighbours, weigh_size=weigh)
            if k is not None and (keep is None or _log_volume(k) > _log_volume(keep) + 1e-12):
                keep = k
        if keep is None:
            feasible = False
            break
        regions = [r[k] for r, k in zip(regions, keep, strict=True)]
        confs = [q[k] for q, k in zip(confs, keep, strict=True)]
        initial_rows = [int(np.searchsorted(r, int(p))) for r, p in zip(regions, initial, strict=True)]
        after = check_clearance(model, confs)
    feasible = feasible and after.clear
    for a in (*regions, *confs):
        a.setflags(write=False)
    return ClearedRegions(
        regions=tuple(regions),
        configurations=tuple(confs),
        feasible=feasible,
        reseeded=reseeded,
        removed=tuple(n0 - len(r) for n0, r in zip(sizes0, regions, strict=True)),
        before=before,
        after=after,
        time_s=time.perf_counter() - t0,
    )


def ik_alternatives(hand, workspace, surface, transform_object_to_palm, finger, point, checker=None, n_seeds=None):
    """Other IK solutions of one contact, lazily: the IK of :mod:`reach_icr.hand.reach` run from
    workspace samples spread over the ``8 n_seeds`` nearest to the tip target.

    Args:
        hand, workspace, surface, transform_object_to_palm: as for
            :func:`~reach_icr.hand.ik.confirm_points`.
        finger: the finger (or its name).
        point: surface point index.
        checker: a :class:`~reach_icr.hand.collision.CollisionChecker`; solutions that hit the
            object are skipped.
        n_seeds: seeds tried (default :data:`~reach_icr.defaults.CLEARANCE_IK_ALTERNATIVES`).

    Yields:
        ``(k,)`` joint values putting the tip on the point, pad in its cone, clear of the object.
    """
    f = hand.finger(finger) if isinstance(finger, str) else finger
    n = defaults.CLEARANCE_IK_ALTERNATIVES if n_seeds is None else int(n_seeds)
    ws = workspace.of(f)
    pts, nrm = surface_in_palm(surface, transform_object_to_palm)
    target = pts[int(point)] + f.tip_radius * nrm[int(point)]
    k = min(8 * n, ws.n_samples)
    _, near = ws.tree.query(target, k=k)
    near = np.atleast_1d(near)[:: max(1, k // n)][:n]
    T = as_transform(transform_object_to_palm)
    data = hand.model.createData()
    for s in ws.q[near]:
        sol = solve_tip_ik(hand, f, target, s[None, :], nrm[int(point)], data=data)
        if sol.success and (checker is None or checker.finger_free(f, sol.q, T)):
            yield np.array(sol.q)
