"""The certified pairwise check: every pair of points of two fingers' regions, and every point
against the palm and the resting fingers, decided by bounds (:mod:`.bounds`) or exactly.

Point pairs whose bounds meet are **tested exactly**: ``fcl.distance`` of the element pairs whose
spheres and boxes meet; a distance below ``margin`` is a conflict. The bounds have no false
negatives and the exact distance decides everything else, so the check is exact: on the toy hand
it matches coal brute force pair for pair. Fingers coupled by a mimic joint (sharing an actuated
joint) hold two points together only at one value of the shared joint; a pair at different
values is a conflict too (``coupling_conflicts``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ...errors import InvalidParameterError
from .bounds import active_pairs, link_bounds, near_pairs
from .model import ClearanceModel

__all__ = ["ClearanceCheck", "ClearanceCounts", "check_clearance", "element_conflicts"]


@dataclass(frozen=True)
class ClearanceCounts:
    """What one :func:`check_clearance` decided."""

    pairs: int
    """Point pairs ``(p in R_i, q in R_j)`` over all finger pairs ``i < j``."""
    cleared_by_region_bounds: int
    """Of those, cleared because the two regions' swept boxes are apart."""
    cleared_by_link_bounds: int
    """Cleared by the per-configuration bounds of the links (bounding spheres and boxes)."""
    tested_exactly: int
    """Decided by exact FCL distances."""
    colliding: int
    """Point pairs closer than the margin."""
    static_checked: int
    """Region points checked against the palm and the resting fingers."""
    static_colliding: int
    """Of those, closer than the margin."""
    exact_calls: int
    """FCL distance calls."""
    coupling_conflicts: int
    """Point pairs of coupled fingers (a shared mimic-driven joint) at different values of the
    shared joint, apart geometrically but not attainable together (counted in ``colliding``)."""
    time_s: float
    """Wall time [s]."""

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class ClearanceCheck:
    """Result of :func:`check_clearance`."""

    margin: float
    """Required distance between collision geometries [m]."""
    counts: ClearanceCounts
    """What was checked and how."""
    pair_conflicts: np.ndarray
    """``(m, 4)`` int: ``(finger a, row i, finger b, row j)``: finger ``a`` at its ``i``-th
    region configuration and finger ``b`` at its ``j``-th are closer than the margin (``a < b``,
    finger positions in the hand's order, rows of the configuration arrays)."""
    static_conflicts: np.ndarray
    """``(s, 2)`` int: ``(finger, row)`` closer than the margin to the palm or a resting finger."""

    @property
    def clear(self) -> bool:
        """Whether every placement of the regions is free of finger contact."""
        return len(self.pair_conflicts) == 0 and len(self.static_conflicts) == 0


def _coupling_conflicts(fa, qa, fb, qb) -> np.ndarray:
    """``(n_a, n_b)`` bool: fingers sharing an actuated joint (a mimic coupling) at different
    values of it: that pair of points cannot be held at once."""
    shared = [n for n in fa.joint_names if n in fb.joint_names]
    qa = np.asarray(qa, dtype=float).reshape(-1, fa.n_joints)
    qb = np.asarray(qb, dtype=float).reshape(-1, fb.n_joints)
    out = np.zeros((len(qa), len(qb)), dtype=bool)
    for name in shared:
        va = qa[:, fa.joint_names.index(name)]
        vb = qb[:, fb.joint_names.index(name)]
        out |= np.abs(va[:, None] - vb[None, :]) > COUPLED_JOINT_TOL
    return out


#: Coupled fingers hold a pair of points only if their shared joint agrees within this
#: [rad or m].
COUPLED_JOINT_TOL = 1e-6


class PairTally:
    """Counters of one check (the fields of :class:`ClearanceCounts`)."""

    def __init__(self):
        self.coupling = 0
        self.pairs = self.region = self.link = self.exact = self.colliding = 0
        self.static = self.static_colliding = self.calls = 0


def element_conflicts(model: ClearanceModel, ea, Pa, eb, Pb, tally: PairTally) -> np.ndarray:
    """``(n_a, n_b)`` bool conflicts between element lists at per-row poses ``(n, G, 4, 4)``:
    bounds first (:mod:`.bounds`), ``fcl.distance`` on the pairs whose bounds meet."""
    m = model.margin
    na, nb = len(Pa), len(Pb)
    conflict = np.zeros((na, nb), dtype=bool)
    tally.pairs += na * nb
    ba, bb = link_bounds(Pa, ea), link_bounds(Pb, eb)
    active = active_pairs(ba, bb, m, lambda ga, gb: model.skipped(ea[ga], eb[gb]))
    if not active:
        tally.region += na * nb
        return conflict
    near = near_pairs(ba, bb, active, m)
    need = np.zeros((na, nb), dtype=bool)
    for _ga, _gb, mask in near:
        need |= mask
    tally.link += na * nb - int(need.sum())
    tally.exact += int(need.sum())
    for ga, gb, mask in near:
        for i, j in np.argwhere(mask & ~conflict):
            tally.calls += 1
            if model.distance(ea[ga], Pa[i, ga], eb[gb], Pb[j, gb]) < m:
                conflict[i, j] = True
    tally.colliding += int(conflict.sum())
    return conflict


def check_clearance(model: ClearanceModel, configurations) -> ClearanceCheck:
    """Certified pairwise check of regions' configurations (module docstring).

    Args:
        model: the hand's :class:`ClearanceModel`.
        configurations: one ``(n_i, k_i)`` array per selected finger, in the hand's finger
            order: the configuration of every point of finger ``i``'s region.

    Returns:
        A frozen :class:`ClearanceCheck`; ``clear`` when no placement has finger contact.
    """
    t0 = time.perf_counter()
    hand = model.hand
    if len(configurations) != hand.n_fingers:
        raise InvalidParameterError(
            f"give one configuration array per finger ({hand.n_fingers}), got {len(configurations)}"
        )
    poses = [model.finger_poses(f.name, q) for f, q in zip(hand.fingers, configurations, strict=True)]
    tally = PairTally()
    pair_rows, static_rows = [], []
    elems = [model.by_finger[f.name] for f in hand.fingers]
    for a in range(hand.n_fingers):
        if model.static and len(poses[a]):
            static_tally = PairTally()
            c = element_conflicts(model, elems[a], poses[a], model.static, model.static_poses[None], static_tally)
            tally.static += len(poses[a])
            tally.calls += static_tally.calls
            for i in np.flatnonzero(c.any(axis=1)):
                static_rows.append((a, int(i)))
        for b in range(a + 1, hand.n_fingers):
            if not len(poses[a]) or not len(poses[b]):
                continue
            c = element_conflicts(model, elems[a], poses[a], elems[b], poses[b], tally)
            coupled = _coupling_conflicts(hand.fingers[a], configurations[a], hand.fingers[b], configurations[b])
            tally.coupling += int((coupled & ~c).sum())
            c |= coupled
            for i, j in np.argwhere(c):
                pair_rows.append((a, int(i), b, int(j)))
    tally.static_colliding = len(static_rows)
    tally.colliding += tally.coupling
    counts = ClearanceCounts(
        pairs=tally.pairs,
        cleared_by_region_bounds=tally.region,
        cleared_by_link_bounds=tally.link,
        tested_exactly=tally.exact,
        colliding=tally.colliding,
        static_checked=tally.static,
        static_colliding=tally.static_colliding,
        exact_calls=tally.calls,
        coupling_conflicts=tally.coupling,
        time_s=time.perf_counter() - t0,
    )
    return ClearanceCheck(
        margin=model.margin,
        counts=counts,
        pair_conflicts=np.array(pair_rows, dtype=np.int64).reshape(-1, 4),
        static_conflicts=np.array(static_rows, dtype=np.int64).reshape(-1, 2),
    )
