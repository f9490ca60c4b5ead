"""The collision elements of a hand, grouped by finger, and the exact distance between two.

Every collision element ``g`` of the URDF (box, sphere, cylinder or mesh of a link; the same
reader as :mod:`reach_icr.hand.geometry`, not eroded) carries a box of half extents ``h_g`` about
its origin, in its own frame, and a bounding sphere of radius ``r_g``: the bounds of
:mod:`.bounds`. :meth:`ClearanceModel.distance` is the exact test, ``fcl.distance`` between two
elements at palm-frame poses.

Pairs of elements in contact (within ``margin``) in at least
:data:`~reach_icr.defaults.ALWAYS_COLLIDING_FRACTION` of random hand configurations are in
contact by design (a finger's base seated in the palm) and skipped, as in an SRDF; they are
listed in :attr:`ClearanceModel.skipped_pairs`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ... import defaults
from ...errors import InvalidParameterError, URDFLoadError
from ..collision import _eroded
from ..geometry import _hand_links
from ..geometry import _shape as link_shape
from ..model import Hand

__all__ = ["ClearanceModel", "clearance_model"]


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
        self.by_finger = {f.name: [e for e in self.elements if e.finger == f.name] for f in hand.fingers}
        """``{finger name: [element]}``: the moving elements of each selected finger."""
        self.static = [e for e in self.elements if e.finger not in selected]
        """Elements of the palm and the resting fingers."""
        self.static_poses = self._poses(hand.rest_configuration.copy(), self.static)
        """``(S, 4, 4)``: palm-frame poses of :attr:`static` (resting fingers at rest)."""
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
        elements = self.by_finger[f.name]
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
