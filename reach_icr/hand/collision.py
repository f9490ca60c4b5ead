"""Collision checks of the hand against the object and between fingers (python-fcl).

Geometry
--------
Every collision element of every hand link (the palm link and the links below it in the URDF
tree; :mod:`reach_icr.hand.geometry`, read once per hand) is eroded (below): boxes, spheres and
cylinders become FCL primitives, meshes become FCL BVH models. Link poses come from **Pinocchio**
forward kinematics of the hand model (the same model as the workspaces and the IK); a geometry's
pose is ``palm -> link`` (Pinocchio) ``-> collision origin`` (URDF). The object is an FCL BVH
model of ``SurfaceModel.to_trimesh()``; a 2D contour becomes the side wall of a prism, the contour
extruded along ``z`` over ``|z| <= 10 rho``.

Penetration tolerance (signed-distance approach)
------------------------------------------------
FCL's penetration depths between a primitive and a triangle soup are per triangle, so they do not
measure how deep a link is inside the object. Instead each geometry is **eroded** by the allowed
depth ``tol``: boxes lose ``tol`` on every face, spheres and cylinders ``tol`` of radius (and of
each cap), meshes move their vertices ``tol`` inwards along the vertex normals. A geometry
penetrates the object **more than** ``tol`` exactly when its eroded core still touches the
object: either the core intersects the object surface (boolean FCL collision against the BVH),
or the core lies wholly inside (its centre has negative signed distance to the surface, sign
taken from the nearest surface point's outward normal). For a sphere this is exact: the test is
``signed distance of the centre < r - tol``. The touching fingertip (the geometries of the link
holding the tip frame) uses ``tip_penetration_tol``; every other link ``link_penetration_tol``.

What is built once
------------------
:class:`HandCollisionModel` holds what depends on the hand only: the eroded FCL geometry and the
always-colliding pairs (64 random configurations). It is built once per hand files, tolerances
and seed, and cached for the process (:meth:`HandCollisionModel.of`); a
:class:`CollisionChecker` adds one object's BVH, its counters, and the selected fingers.

Checks
------
- :meth:`CollisionChecker.finger_free`: one finger's moving links against the object.
- :meth:`CollisionChecker.static_free`: the palm and the unselected fingers (at rest) against the
  object (once per palm pose).
- :meth:`CollisionChecker.fingers_free`: links of different fingers against each other and
  against the palm, for given per-finger configurations (palm frame; the object does not enter).
  Pairs that collide in at least ``ALWAYS_COLLIDING_FRACTION`` of random hand configurations are
  in contact by design and skipped.
Every check is counted in :attr:`CollisionChecker.counts`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import fcl
import numpy as np
from scipy.spatial import cKDTree

from .. import defaults
from ..errors import InvalidParameterError
from .geometry import hand_geometry, resolve_mesh_uri
from .model import Finger, Hand
from .reach import as_transform

__all__ = ["CollisionChecker", "CollisionCounts", "HandCollisionModel", "LinkGeometry", "resolve_mesh_uri"]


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


@dataclass(frozen=True)
class CollisionCounts:
    """What a :class:`CollisionChecker` has checked so far."""

    object_checks: int
    """Configurations (finger or static links) checked against the object."""
    object_rejections: int
    """Of those, rejected."""
    finger_pair_checks: int
    """Multi-finger configurations checked for finger-finger / finger-palm contact."""
    finger_pair_rejections: int
    """Of those, rejected."""
    fcl_calls: int
    """FCL narrow-phase calls (after the bounding-sphere prefilter)."""
    time_s: float
    """Time spent in checks [s]."""


def _eroded(kind: str, params, tol: float):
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
            geom, bound = _eroded(e.kind, e.params, tol)
            geoms.append(LinkGeometry(link=e.link, finger=e.finger, is_tip=e.is_tip, kind=e.kind,
                                      origin_in_link=e.origin_in_link, tolerance=tol, bound_radius=bound,
                                      frame_id=e.frame_id, fcl_object=fcl.CollisionObject(geom, fcl.Transform())))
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


def _object_mesh(surface):
    """``(vertices, faces, points (N, 3), normals (N, 3), planar)`` of the object; a 2D contour
    becomes the side wall of a prism over ``|z| <= 10 rho``."""
    pts = np.asarray(surface.points, dtype=float)
    nrm = np.asarray(surface.normals, dtype=float)
    if pts.shape[1] != 2:
        tm = surface.to_trimesh()
        return np.asarray(tm.vertices, dtype=float), np.asarray(tm.faces), pts, nrm, False
    h = 10.0 * float(surface.rho)
    n = len(pts)
    verts = np.vstack([np.column_stack([pts, np.full(n, -h)]), np.column_stack([pts, np.full(n, h)])])
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.vstack([np.column_stack([i, j, j + n]), np.column_stack([i, j + n, i + n])])
    return verts, faces, np.column_stack([pts, np.zeros(n)]), np.column_stack([nrm, np.zeros(n)]), True


class CollisionChecker:
    """FCL collision checks of one hand against one object.

    Args:
        hand: the hand.
        surface: the object (``SurfaceModel``), in the object frame.
        link_penetration_tol: allowed depth for links other than the touching fingertip [m]
            (the hand's value if ``None``).
        tip_penetration_tol: allowed depth for the touching fingertip [m] (the hand's value if
            ``None``).
        seed: seed of the random configurations that find always-colliding pairs.
        model: a :class:`HandCollisionModel` to use (default: :meth:`HandCollisionModel.of` with
            the arguments above).
    """

    def __init__(
        self,
        hand: Hand,
        surface,
        link_penetration_tol: float | None = None,
        tip_penetration_tol: float | None = None,
        seed: int = defaults.SEED,
        model: HandCollisionModel | None = None,
    ):
        self.hand = hand
        self.model = model or HandCollisionModel.of(hand, link_penetration_tol, tip_penetration_tol, seed)
        """The hand's collision model (shared)."""
        self.link_tol, self.tip_tol = self.model.link_tol, self.model.tip_tol
        self.geometries: tuple[LinkGeometry, ...] = self.model.geometries
        """Every collision element of the hand."""
        selected = set(hand.finger_names)
        self._static = [g for g in self.geometries if g.finger is None or g.finger not in selected]
        self._request = fcl.CollisionRequest()
        verts, faces, pts, nrm, self._planar = _object_mesh(surface)
        bvh = fcl.BVHModel()
        bvh.beginModel(len(verts), len(faces))
        bvh.addSubModel(verts, np.asarray(faces, dtype=np.int32))
        bvh.endModel()
        self._object = fcl.CollisionObject(bvh, fcl.Transform())
        self._obj_points, self._obj_normals = pts, nrm
        self._obj_tree = cKDTree(pts)
        self._obj_center = pts.mean(axis=0)
        self._obj_radius = float(np.max(np.linalg.norm(verts - self._obj_center, axis=1)))
        self._n_obj = self._n_obj_rej = self._n_pair = self._n_pair_rej = self._n_fcl = 0
        self._time = 0.0

    # -- object tests --------------------------------------------------------------------------
    def _against_object(self, geoms, poses_in_palm, palm_in_object) -> bool:
        """True when any geometry penetrates the object beyond its tolerance."""
        centers = []
        for g, P in zip(geoms, poses_in_palm, strict=True):
            M = palm_in_object @ P
            c = M[:3, 3]
            centers.append(c)
            if self._planar and abs(c[2]) > 10.0 * self._obj_radius:
                continue
            if np.linalg.norm(c - self._obj_center) > self._obj_radius + g.bound_radius:
                continue
            g.fcl_object.setTransform(fcl.Transform(M[:3, :3], c))
            self._n_fcl += 1
            if fcl.collide(g.fcl_object, self._object, self._request, fcl.CollisionResult()):
                return True
        if centers:
            c = np.asarray(centers)
            if self._planar:
                c = c.copy()
                c[:, 2] = 0.0
            _, nn = self._obj_tree.query(c)
            sd = np.einsum("ij,ij->i", c - self._obj_points[nn], self._obj_normals[nn])
            if np.any(sd < 0):
                return True
        return False

    def _count_object_check(self, hit: bool, t0: float) -> bool:
        self._n_obj += 1
        self._n_obj_rej += int(hit)
        self._time += time.perf_counter() - t0
        return not hit

    def finger_free(self, finger: Finger | str, q_finger, transform_object_to_palm) -> bool:
        """Whether one finger, at ``q_finger``, stays clear of the object.

        The finger's tip link may penetrate up to ``tip_penetration_tol``, its other links up to
        ``link_penetration_tol``. The palm and the other fingers are not checked here (see
        :meth:`static_free` and :meth:`fingers_free`).

        Args:
            finger: a finger of the hand (or its name).
            q_finger: ``(k,)`` joint values [rad or m].
            transform_object_to_palm: palm pose (see :mod:`reach_icr.hand.reach`).
        """
        t0 = time.perf_counter()
        f = self.hand.finger(finger) if isinstance(finger, str) else finger
        geoms = self.model.by_finger[f.name]
        palm_in_object = np.linalg.inv(as_transform(transform_object_to_palm))
        poses = self.model.poses_in_palm(self.hand.configuration({f.name: q_finger}), geoms)
        return self._count_object_check(self._against_object(geoms, poses, palm_in_object), t0)

    def link_hits(self, finger_q: dict | None, transform_object_to_palm) -> dict[str, bool]:
        """Per collision element: does it penetrate the object beyond its tolerance?

        Args:
            finger_q: ``{finger name: (k,) joint values}``; other fingers at rest.
            transform_object_to_palm: palm pose.

        Returns:
            ``{"<link>#<element index>": hit}`` over every hand geometry (for diagnostics and
            drawing; not counted as checks).
        """
        T = as_transform(transform_object_to_palm)
        poses = self.model.poses_in_palm(self.hand.configuration(finger_q), self.geometries)
        out, seen = {}, {}
        for g, P in zip(self.geometries, poses, strict=True):
            k = seen.get(g.link, 0)
            seen[g.link] = k + 1
            out[f"{g.link}#{k}"] = self._against_object([g], [P], np.linalg.inv(T))
        return out

    def finger_free_batch(self, finger: Finger | str, configurations, transform_object_to_palm):
        """:meth:`finger_free` for ``(n, k)`` configurations; returns ``(n,)`` bool."""
        q = np.asarray(configurations, dtype=float)
        q = q.reshape(len(q), -1) if q.size else q.reshape(0, 1)
        return np.array([self.finger_free(finger, qi, transform_object_to_palm) for qi in q], dtype=bool)

    def static_free(self, transform_object_to_palm) -> bool:
        """Whether the palm and the unselected fingers (at rest) stay clear of the object."""
        t0 = time.perf_counter()
        T = as_transform(transform_object_to_palm)
        poses = self.model.poses_in_palm(self.hand.rest_configuration.copy(), self._static)
        return self._count_object_check(self._against_object(self._static, poses, np.linalg.inv(T)), t0)

    # -- finger-finger tests -------------------------------------------------------------------
    @property
    def skipped_pairs(self) -> tuple[tuple[str, str], ...]:
        """Link pairs skipped by the finger-finger check (always in contact by design)."""
        g = self.geometries
        return tuple(sorted((g[a].link, g[b].link) for a, b in self.model.skip_pairs))

    def fingers_free(self, finger_q: dict) -> bool:
        """Whether the given fingers stay clear of each other and of the palm.

        Args:
            finger_q: ``{finger name: (k,) joint values}``; fingers not given are at rest.
                Links of different fingers, and finger links against the palm (and resting
                fingers), are tested, except the always-colliding pairs.
        """
        t0 = time.perf_counter()
        for name in finger_q:
            self.hand.finger(name)
        hits, calls = self.model.pair_hits(self.hand.configuration(finger_q), set(finger_q))
        self._n_fcl += calls
        self._n_pair += 1
        self._n_pair_rej += int(bool(hits))
        self._time += time.perf_counter() - t0
        return not hits

    # -- bookkeeping ---------------------------------------------------------------------------
    @property
    def counts(self) -> CollisionCounts:
        """Checks done so far."""
        return CollisionCounts(
            object_checks=self._n_obj,
            object_rejections=self._n_obj_rej,
            finger_pair_checks=self._n_pair,
            finger_pair_rejections=self._n_pair_rej,
            fcl_calls=self._n_fcl,
            time_s=self._time,
        )
