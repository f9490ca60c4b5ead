"""The hand's collision model: its eroded FCL geometry and always-colliding pairs (no object).

:class:`HandCollisionModel` holds what depends on the hand only: every collision element of every
hand link (:mod:`reach_icr.hand.geometry`), eroded by its allowed penetration depth
(:func:`eroded_geometry`; the method is described in :mod:`reach_icr.hand.collision`), and the pairs
that collide by design (in most random configurations, or disabled by the hand's SRDF). It is built
once per hand files (the SRDF's content included), tolerances and seed, and cached for the process
(:meth:`HandCollisionModel.of`); a :class:`~reach_icr.hand.collision.CollisionChecker` adds one
object.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import fcl
import numpy as np

from .. import defaults
from ..errors import InvalidParameterError
from .geometry import hand_geometry
from .model import Hand

__all__ = ["HandCollisionModel", "LinkGeometry", "eroded_geometry"]


@dataclass(frozen=True, eq=False)
class LinkGeometry:
    """One collision element of a hand link, eroded by its penetration tolerance."""

    link: str
    """URDF link name (also a Pinocchio BODY frame)."""
    finger: str | None
    """Finger whose joints move the link, ``None`` for the palm and links fixed to it."""
    is_tip: bool
    """Whether the link holds the finger's tip frame (the touching fingertip)."""
    kind: str
    """``"box"``, ``"sphere"``, ``"cylinder"`` or ``"mesh"``."""
    origin_in_link: np.ndarray
    """``(4, 4)`` float [m]: pose of the geometry in the link frame (URDF collision origin)."""
    tolerance: float
    """Erosion depth [m]: the allowed penetration."""
    bound_radius: float
    """Radius of a sphere about the geometry origin holding the eroded geometry [m]."""
    frame_id: int
    """Pinocchio frame id of the link."""
    fcl_object: object = field(repr=False)
    """``fcl.CollisionObject`` of the eroded geometry (its transform is overwritten per check)."""
    half_extents: np.ndarray | None = None
    """``(3,)`` float [m]: half-extents of an eroded box (``None`` for other kinds)."""


def eroded_geometry(kind: str, params, tol: float):
    """FCL geometry eroded by ``tol`` and a bounding radius about its origin."""
    eps = 1e-6
    if kind == "box":
        size = np.maximum(np.asarray(params, dtype=float) - 2 * tol, eps)
        return fcl.Box(*size), float(np.linalg.norm(size) / 2)
    if kind == "sphere":
        r = max(float(params) - tol, eps)
        return fcl.Sphere(r), r
    if kind == "cylinder":
        r, length = params
        r2, l2 = max(r - tol, eps), max(length - 2 * tol, eps)
        return fcl.Cylinder(r2, l2), float(np.hypot(r2, l2 / 2))
    verts, faces, normals = params
    v = np.asarray(verts - tol * normals, dtype=float)
    bvh = fcl.BVHModel()
    bvh.beginModel(len(v), len(faces))
    bvh.addSubModel(v, np.asarray(faces, dtype=np.int32))
    bvh.endModel()
    return bvh, float(np.max(np.linalg.norm(v, axis=1)))


class HandCollisionModel:
    """The hand's eroded collision geometry and its always-colliding pairs (hand only, no object).

    Build it with :meth:`of` (cached); the arguments are those of :meth:`of`, resolved.
    """

    def __init__(self, hand: Hand, link_tol: float, tip_tol: float, seed: int, samples: int, fraction: float):
        if not (link_tol >= 0 and tip_tol >= 0):
            raise InvalidParameterError("penetration tolerances must be >= 0 [m]")
        self.hand = hand
        self.link_tol, self.tip_tol = link_tol, tip_tol
        geoms = []
        for e in hand_geometry(hand):
            if not e.in_hand:
                continue
            tol = tip_tol if e.is_tip else link_tol
            geom, bound = eroded_geometry(e.kind, e.params, tol)
            half = np.array(geom.side, dtype=float) / 2 if e.kind == "box" else None
            geoms.append(LinkGeometry(link=e.link, finger=e.finger, is_tip=e.is_tip, kind=e.kind,
                                      origin_in_link=e.origin_in_link, tolerance=tol, bound_radius=bound,
                                      frame_id=e.frame_id, fcl_object=fcl.CollisionObject(geom, fcl.Transform()),
                                      half_extents=half))
        self.geometries: tuple[LinkGeometry, ...] = tuple(geoms)
        """Every collision element of the hand, eroded."""
        self.by_finger = {f.name: [g for g in geoms if g.finger == f.name] for f in hand.all_fingers}
        self._data = hand.model.createData()
        self._request = fcl.CollisionRequest()
        self.skip_pairs: frozenset[tuple[int, int]] = frozenset()
        disabled = {tuple(p) for p in hand.disabled_collision_pairs}  # an SRDF's disable_collisions pairs
        self.skip_pairs = self._always_colliding(seed, samples, fraction) | {
            (a, b) for a in range(len(geoms)) for b in range(a + 1, len(geoms))
            if tuple(sorted((geoms[a].link, geoms[b].link))) in disabled}
        """Index pairs of :attr:`geometries` in contact by design (always colliding in random
        configurations, or disabled by an SRDF), skipped by the pair checks."""

    @classmethod
    def of(cls, hand: Hand, link_penetration_tol: float | None = None, tip_penetration_tol: float | None = None,
           seed: int = defaults.SEED, samples: int = defaults.ALWAYS_COLLIDING_SAMPLES,
           fraction: float = defaults.ALWAYS_COLLIDING_FRACTION) -> HandCollisionModel:
        """The collision model of ``hand``'s files, built once per process and arguments.

        Args:
            hand: the hand (any finger subset: the model covers every finger).
            link_penetration_tol, tip_penetration_tol: allowed depths [m]; the hand's if ``None``.
            seed: seed of the random configurations that find always-colliding pairs.
            samples: how many; pairs colliding in at least ``fraction`` of them are skipped.
        """
        link = hand.link_penetration_tol if link_penetration_tol is None else float(link_penetration_tol)
        tip = hand.tip_penetration_tol if tip_penetration_tol is None else float(tip_penetration_tol)
        key = (hand.key, link, tip, int(seed), int(samples), float(fraction))
        if key not in _MODELS:
            _MODELS[key] = cls(hand, link, tip, int(seed), int(samples), float(fraction))
        return _MODELS[key]

    def poses_in_palm(self, q_full: np.ndarray, geoms) -> list[np.ndarray]:
        """``(4, 4)`` palm-frame poses of ``geoms`` at hand configuration ``q_full``."""
        links = self.hand.frames_in_palm(q_full, [g.frame_id for g in geoms], self._data)
        return [L @ g.origin_in_link for L, g in zip(links, geoms, strict=True)]

    def pair_hits(self, q_full: np.ndarray, fingers) -> tuple[set[tuple[int, int]], int]:
        """``(colliding index pairs, FCL calls)``: links of different fingers (at least one of
        ``fingers``) and finger links against the palm, less the always-colliding pairs."""
        geoms = self.geometries
        poses = self.poses_in_palm(q_full, geoms)
        hits, calls = set(), 0
        for a, ga in enumerate(geoms):
            for b in range(a + 1, len(geoms)):
                gb = geoms[b]
                if ga.finger == gb.finger or (a, b) in self.skip_pairs:
                    continue
                if ga.finger not in fingers and gb.finger not in fingers:
                    continue  # static against static: not a finger check
                Pa, Pb = poses[a], poses[b]
                if np.linalg.norm(Pa[:3, 3] - Pb[:3, 3]) > ga.bound_radius + gb.bound_radius:
                    continue
                ga.fcl_object.setTransform(fcl.Transform(Pa[:3, :3], Pa[:3, 3]))
                gb.fcl_object.setTransform(fcl.Transform(Pb[:3, :3], Pb[:3, 3]))
                calls += 1
                if fcl.collide(ga.fcl_object, gb.fcl_object, self._request, fcl.CollisionResult()):
                    hits.add((a, b))
        return hits, calls

    def _always_colliding(self, seed: int, n: int, fraction: float) -> frozenset[tuple[int, int]]:
        rng = np.random.default_rng(seed)
        counts: dict[tuple[int, int], int] = {}
        names = {f.name for f in self.hand.all_fingers}
        for _ in range(n):
            q = self.hand.configuration({f.name: rng.uniform(f.lower, f.upper) for f in self.hand.all_fingers})
            for p in self.pair_hits(q, names)[0]:
                counts[p] = counts.get(p, 0) + 1
        return frozenset(p for p, c in counts.items() if c >= fraction * n)


_MODELS: dict[tuple, HandCollisionModel] = {}
