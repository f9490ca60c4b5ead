"""Certified pairwise finger clearance over whole regions (python-fcl, with a margin).

What is certified
-----------------
A plan gives each finger ``i`` a region ``R_i`` and, for each point ``p`` of it, a joint
configuration ``q_i(p)``. Every placement ``(p_1 in R_1, ..., p_n in R_n)`` is free of
finger-finger and finger-palm contact exactly when, for every pair of fingers ``(i, j)`` and
every pair of points ``(p in R_i, q in R_j)``, finger ``i`` at ``q_i(p)`` and finger ``j`` at
``q_j(q)`` stay apart, and every finger at every ``q_i(p)`` stays apart from the palm and the
resting fingers: a finger's links move with its own joints only, so contact is a property of
pairs. That is ``sum_{i<j} |R_i| |R_j|`` pair checks (plus ``sum_i |R_i|`` static ones), not
``prod_i |R_i|``. Fingers coupled by a mimic joint (they share an actuated joint, as the
Franka hand's two fingers do) hold two points together only at one value of the shared joint:
a pair at different values is a conflict too (``coupling_conflicts``), so resolved coupled
regions are jointly attainable as well. :func:`check_clearance` decides all of them; "apart" means the FCL distance
between the URDF collision geometries (not eroded) is at least ``margin``
(:data:`~reach_icr.defaults.FINGER_CLEARANCE`, 0.5 mm).

Bounds, then exact tests
------------------------
- Every collision element ``g`` (box, sphere, cylinder or mesh of a link) lies in a box of
  half extents ``h_g`` about its origin, in its own frame, and in a sphere of radius ``r_g``.
  At a configuration with pose ``(R_g, c_g)`` in the palm frame it lies in the axis-aligned box
  ``c_g +- |R_g| h_g`` and in the sphere of radius ``r_g`` about ``c_g``. The union of those
  boxes over a region's configurations is the element's **swept box**.
- Two regions are **cleared by bounds** when no pair of their elements has swept boxes closer
  than ``margin``: none of their ``|R_i| |R_j|`` point pairs is tested.
- Otherwise, for each element pair whose swept boxes meet, the ``|R_i| x |R_j|`` matrix of
  centre distances and box gaps is computed at once; a point pair whose spheres or boxes are
  apart by ``margin`` for every such element pair is **cleared by link bounds**.
- The remaining point pairs are **tested exactly**: ``fcl.distance`` of the element pairs whose
  spheres meet, ``< margin`` is a conflict.
Pairs of elements in contact (within ``margin``) in at least
:data:`~reach_icr.defaults.ALWAYS_COLLIDING_FRACTION` of random hand configurations are in
contact by design (a finger's base seated in the palm) and skipped, as in an SRDF; they are
listed in :attr:`ClearanceModel.skipped_pairs`.

Resolving conflicts
-------------------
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
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError, URDFLoadError
from .collision import _eroded
from .geometry import _hand_links
from .geometry import _shape as link_shape
from .ik import solve_tip_ik
from .model import Hand
from .reach import as_transform, surface_in_palm

__all__ = [
    "ClearanceCheck",
    "ClearanceCounts",
    "ClearanceModel",
    "ClearedRegions",
    "check_clearance",
    "clearance_model",
    "ik_alternatives",
    "resolve_conflicts",
]


@dataclass(frozen=True, eq=False)
class _Element:
    link: str
    finger: str | None  # None: palm (and links fixed to it)
    origin_in_link: np.ndarray
    radius: float
    half_extents: np.ndarray  # (3,): the geometry lies in [-h, h] of its own frame
    frame_id: int
    fcl_object: object = field(repr=False)


def _link_finger(hand: Hand, model, fid: int) -> str | None:
    owner = {j: f.name for f in hand.all_fingers for j in f.joint_ids}
    j = int(model.frames[fid].parentJoint)
    while j > 0:
        if j in owner:
            return owner[j]
        j = int(model.parents[j])
    return None


def _half_extents(kind: str, params) -> np.ndarray:
    if kind == "box":
        return np.asarray(params, dtype=float) / 2
    if kind == "sphere":
        return np.full(3, float(params))
    if kind == "cylinder":
        r, length = params
        return np.array([r, r, length / 2], dtype=float)
    return np.abs(np.asarray(params[0], dtype=float)).max(axis=0)


def _load_elements(hand: Hand) -> list[_Element]:
    import fcl
    import pinocchio as pin
    import yourdfpy

    try:
        robot = yourdfpy.URDF.load(
            str(hand.urdf_path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as exc:
        raise URDFLoadError(f"yourdfpy cannot read {hand.urdf_path}: {exc}") from None
    model = hand.model
    out = []
    for link in _hand_links(robot, hand.palm_frame):
        if not model.existFrame(link, pin.BODY):
            continue
        fid = int(model.getFrameId(link, pin.BODY))
        finger = _link_finger(hand, model, fid)
        for col in robot.link_map[link].collisions:
            g = col.geometry
            origin = np.eye(4) if col.origin is None else np.asarray(col.origin, dtype=float)
            shape = link_shape(g, hand)  # the same reader as the collision model's geometry
            if shape is None:
                continue
            kind, params = shape
            geom, radius = _eroded(kind, params, 0.0)
            half = _half_extents(kind, params)
            out.append(_Element(link, finger, origin, radius, half, fid, fcl.CollisionObject(geom, fcl.Transform())))
    return out


# ---------------------------------------------------------------------------------------------
# result types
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


# ---------------------------------------------------------------------------------------------
class ClearanceModel:
    """Collision elements of one hand, grouped by finger, for pairwise clearance checks.

    Build one with :func:`clearance_model` (cached per hand and margin).

    Args:
        hand: the hand (its selected fingers move; the others rest).
        margin: required distance between collision geometries [m].
        seed: seed of the random configurations that find the pairs in contact by design.
    """

    def __init__(self, hand: Hand, margin: float = defaults.FINGER_CLEARANCE, seed: int = defaults.SEED):
        import pinocchio as pin

        if not (isinstance(margin, int | float) and np.isfinite(margin) and margin >= 0):
            raise InvalidParameterError(f"clearance margin must be a number >= 0 [m], got {margin!r}")
        self.hand = hand
        self.margin = float(margin)
        self.elements = tuple(_load_elements(hand))
        self._pin = pin
        self._data = hand.model.createData()
        self._world_to_palm = np.linalg.inv(hand.palm_in_world)
        selected = set(hand.finger_names)
        self._by_finger = {f.name: [e for e in self.elements if e.finger == f.name] for f in hand.fingers}
        self._static = [e for e in self.elements if e.finger not in selected]
        self._static_poses = self._poses(hand.rest_configuration.copy(), self._static)
        self._index = {id(e): k for k, e in enumerate(self.elements)}
        self._skip = self._in_contact_by_design(seed)

    # -- poses ---------------------------------------------------------------------------------
    def _poses(self, q_full: np.ndarray, elements) -> np.ndarray:
        self._pin.framesForwardKinematics(self.hand.model, self._data, q_full)
        return np.array(
            [self._world_to_palm @ self._data.oMf[e.frame_id].homogeneous @ e.origin_in_link for e in elements]
        ).reshape(len(elements), 4, 4)

    def finger_poses(self, finger: str, configurations) -> np.ndarray:
        """``(n, G, 4, 4)``: palm-frame poses of the finger's elements per configuration."""
        f = self.hand.finger(finger)
        q = np.asarray(configurations, dtype=float).reshape(-1, f.n_joints)
        elements = self._by_finger[f.name]
        out = np.empty((len(q), len(elements), 4, 4))
        for j, qj in enumerate(q):
            out[j] = self._poses(self.hand.configuration({f.name: qj}), elements)
        return out

    # -- exact test ----------------------------------------------------------------------------
    def distance(self, a: _Element, Pa: np.ndarray, b: _Element, Pb: np.ndarray) -> float:
        """FCL distance between two elements at palm-frame poses [m] (negative: overlap)."""
        import fcl

        a.fcl_object.setTransform(fcl.Transform(Pa[:3, :3], Pa[:3, 3]))
        b.fcl_object.setTransform(fcl.Transform(Pb[:3, :3], Pb[:3, 3]))
        return float(fcl.distance(a.fcl_object, b.fcl_object, fcl.DistanceRequest(), fcl.DistanceResult()))

    def _in_contact_by_design(self, seed: int) -> frozenset:
        hand = self.hand
        rng = np.random.default_rng(seed)
        n = defaults.ALWAYS_COLLIDING_SAMPLES
        counts: dict = {}
        for _ in range(n):
            q = hand.configuration({f.name: rng.uniform(f.lower, f.upper) for f in hand.all_fingers})
            P = self._poses(q, self.elements)
            for a, ea in enumerate(self.elements):
                for b in range(a + 1, len(self.elements)):
                    eb = self.elements[b]
                    if ea.finger == eb.finger:
                        continue
                    gap = np.linalg.norm(P[a, :3, 3] - P[b, :3, 3]) - ea.radius - eb.radius
                    if gap < self.margin and self.distance(ea, P[a], eb, P[b]) < self.margin:
                        counts[(a, b)] = counts.get((a, b), 0) + 1
        return frozenset(k for k, c in counts.items() if c >= defaults.ALWAYS_COLLIDING_FRACTION * n)

    def skipped(self, a: _Element, b: _Element) -> bool:
        """Whether the element pair is in contact by design (never checked)."""
        ia, ib = self._index[id(a)], self._index[id(b)]
        return (min(ia, ib), max(ia, ib)) in self._skip

    @property
    def skipped_pairs(self) -> tuple[tuple[str, str], ...]:
        """Link pairs in contact by design, skipped by every check."""
        return tuple(sorted((self.elements[a].link, self.elements[b].link) for a, b in self._skip))


@lru_cache(maxsize=16)
def clearance_model(hand: Hand, margin: float = defaults.FINGER_CLEARANCE, seed: int = defaults.SEED) -> ClearanceModel:
    """The :class:`ClearanceModel` of a loaded hand (built once per hand object and margin)."""
    return ClearanceModel(hand, margin=margin, seed=seed)


# ---------------------------------------------------------------------------------------------
# the check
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


class _Tally:
    def __init__(self):
        self.coupling = 0
        self.pairs = self.region = self.link = self.exact = self.colliding = 0
        self.static = self.static_colliding = self.calls = 0


def _swept_boxes(poses: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(G, 3)`` lower and upper corners holding every pose of each element (the union of the
    per-configuration boxes ``c +- |R| h``)."""
    c = poses[:, :, :3, 3]  # (n, G, 3)
    return (c - half).min(axis=0), (c + half).max(axis=0)


def _boxes(poses: np.ndarray, elements) -> np.ndarray:
    """``(n, G, 3)`` half sizes of the elements' palm-frame axis-aligned boxes, ``|R| h``."""
    h = np.array([e.half_extents for e in elements]).reshape(len(elements), 3)
    return np.einsum("ngij,gj->ngi", np.abs(poses[:, :, :3, :3]), h)


def _block(model: ClearanceModel, ea, Pa, eb, Pb, tally: _Tally) -> np.ndarray:
    """``(n_a, n_b)`` bool conflicts between element lists at per-row poses ``(n, G, 4, 4)``."""
    m = model.margin
    na, nb = len(Pa), len(Pb)
    conflict = np.zeros((na, nb), dtype=bool)
    tally.pairs += na * nb
    ra = np.array([e.radius for e in ea])
    rb = np.array([e.radius for e in eb])
    ha, hb = _boxes(Pa, ea), _boxes(Pb, eb)
    lo_a, hi_a = _swept_boxes(Pa, ha)
    lo_b, hi_b = _swept_boxes(Pb, hb)
    active = []
    for ga, a in enumerate(ea):
        for gb, b in enumerate(eb):
            if model.skipped(a, b):
                continue
            gap = np.maximum(lo_a[ga] - hi_b[gb], lo_b[gb] - hi_a[ga])
            if np.all(gap < m):  # the boxes grown by the margin meet
                active.append((ga, gb))
    if not active:
        tally.region += na * nb
        return conflict
    near = []
    need = np.zeros((na, nb), dtype=bool)
    for ga, gb in active:
        delta = Pa[:, ga, None, :3, 3] - Pb[None, :, gb, :3, 3]  # (na, nb, 3)
        d = np.linalg.norm(delta, axis=2)
        mask = d < ra[ga] + rb[gb] + m
        mask &= np.all(np.abs(delta) < ha[:, ga, None, :] + hb[None, :, gb, :] + m, axis=2)
        if mask.any():
            near.append((ga, gb, mask))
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
    tally = _Tally()
    pair_rows, static_rows = [], []
    elems = [model._by_finger[f.name] for f in hand.fingers]
    for a in range(hand.n_fingers):
        if model._static and len(poses[a]):
            static_tally = _Tally()
            c = _block(model, elems[a], poses[a], model._static, model._static_poses[None], static_tally)
            tally.static += len(poses[a])
            tally.calls += static_tally.calls
            for i in np.flatnonzero(c.any(axis=1)):
                static_rows.append((a, int(i)))
        for b in range(a + 1, hand.n_fingers):
            if not len(poses[a]) or not len(poses[b]):
                continue
            c = _block(model, elems[a], poses[a], elems[b], poses[b], tally)
            coupled = _coupling_conflicts(hand.fingers[a], configurations[a], hand.fingers[b], configurations[b])
            tally.coupling += int((coupled & ~c).sum())
            c |= coupled
            for i, j in np.argwhere(c):
                pair_rows.append((a, int(i), b, int(j)))
    tally.static_colliding = len(static_rows)
    tally.colliding += tally.coupling
    counts = ClearanceCounts(
        pairs=tally.pairs, cleared_by_region_bounds=tally.region, cleared_by_link_bounds=tally.link,
        tested_exactly=tally.exact, colliding=tally.colliding, static_checked=tally.static,
        static_colliding=tally.static_colliding, exact_calls=tally.calls, coupling_conflicts=tally.coupling,
        time_s=time.perf_counter() - t0,
    )
    return ClearanceCheck(
        margin=model.margin,
        counts=counts,
        pair_conflicts=np.array(pair_rows, dtype=np.int64).reshape(-1, 4),
        static_conflicts=np.array(static_rows, dtype=np.int64).reshape(-1, 2),
    )


# ---------------------------------------------------------------------------------------------
# resolving conflicts
def _row_clear(model: ClearanceModel, a: int, P_row: np.ndarray, poses: list) -> bool:
    """Whether finger ``a`` at one configuration (poses ``(1, G, 4, 4)``) clears the palm, the
    resting fingers and every configuration of the other fingers' regions."""
    hand = model.hand
    scratch = _Tally()
    ea = model._by_finger[hand.fingers[a].name]
    if model._static and _block(model, ea, P_row, model._static, model._static_poses[None], scratch).any():
        return False
    for b in range(hand.n_fingers):
        if b == a or not len(poses[b]):
            continue
        eb = model._by_finger[hand.fingers[b].name]
        if _block(model, ea, P_row, eb, poses[b], scratch).any():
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
    while True:
        for a in range(hand.n_fingers):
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
