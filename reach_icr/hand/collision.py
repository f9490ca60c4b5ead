"""Collision checks of the hand against the object and between fingers (python-fcl).

Geometry
--------
Every collision element of every hand link (the palm link and the links below it in the URDF
tree; :mod:`reach_icr.hand.geometry`, read once per hand) is eroded (below): boxes, spheres and
cylinders become FCL primitives, meshes become FCL BVH models. Link poses come from **Pinocchio**
forward kinematics of the hand model (the same model as the workspaces and the IK); a geometry's
pose is ``palm -> link`` (Pinocchio) ``-> collision origin`` (URDF). The object is an FCL BVH
model of ``SurfaceModel.to_trimesh()``; a 2D contour becomes the side wall of a prism, the contour
extruded along ``z`` over ``|z| <= 10 rho``. Against a mesh of at least
:data:`~reach_icr.hand.sphere_probe.MIN_FACES` faces, spheres are tested by
:class:`~reach_icr.hand.sphere_probe.SphereProbe` instead (the same answer, at a cost that does
not grow with the face count, where FCL's grows with it); when the compiled kernels run,
spheres and boxes are tested by :class:`~reach_icr.hand.mesh_bvh.MeshBVH` instead (the same
answers; its tree builds in an eighth of the time FCL's takes, 0.4 s against 3.4 s of CPU on 498k
faces, and needs no k-d tree). FCL's BVH of the object is built only if some other geometry (a
cylinder, a mesh link) needs it.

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
:class:`~reach_icr.hand.collision_model.HandCollisionModel` (re-exported here) holds what depends
on the hand only: the eroded FCL geometry and the always-colliding pairs (64 random
configurations). It is built once per hand files, tolerances and seed, and cached for the process
(:meth:`HandCollisionModel.of`); a :class:`CollisionChecker` adds one object's BVH, its counters,
and the selected fingers.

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
from dataclasses import dataclass

import fcl
import numpy as np
import pinocchio as pin
from scipy.spatial import cKDTree

from .. import defaults
from ..jit import numba_enabled
from .collision_model import HandCollisionModel, LinkGeometry
from .collision_model import eroded_geometry as _eroded  # noqa: F401 (hand/clearance.py imports it from here)
from .geometry import resolve_mesh_uri
from .model import Finger, Hand
from .reach import as_transform
from .sphere_probe import MIN_FACES, SphereProbe

__all__ = ["CollisionChecker", "CollisionCounts", "HandCollisionModel", "LinkGeometry", "resolve_mesh_uri"]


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
        self._mesh = (verts, faces)
        self._fcl_object = None  # FCL's BVH of the object: built on the first FCL test (:attr:`_object`)
        large = not self._planar and len(faces) >= MIN_FACES
        self._bvh = self._spheres = None
        if large and numba_enabled():
            from .mesh_bvh import MeshBVH  # imports numba

            self._bvh = MeshBVH(verts, faces)
        elif large:
            self._spheres = SphereProbe(verts, faces)
        """Sphere and box tests of a large mesh: :mod:`reach_icr.hand.mesh_bvh` (compiled) when the
        kernels run, else spheres by :mod:`reach_icr.hand.sphere_probe`; ``None``: FCL."""
        self._obj_points, self._obj_normals = pts, nrm
        self._obj_tree = cKDTree(pts)
        self._obj_center = pts.mean(axis=0)
        self._obj_radius = float(np.max(np.linalg.norm(verts - self._obj_center, axis=1)))
        self._last_pose: tuple = (None, None)
        self._geom_cache: dict = {}
        self._geom_last: dict = {}  # id(list) -> (list, arrays): the per-check lookup without hashing ids
        self._n_obj = self._n_obj_rej = self._n_pair = self._n_pair_rej = self._n_fcl = 0
        self._time = 0.0

    # -- object tests --------------------------------------------------------------------------
    @property
    def _object(self):
        """``fcl.CollisionObject`` of the object's BVH, built on first use: a large mesh whose
        spheres and boxes the probes test may never need it."""
        if self._fcl_object is None:
            verts, faces = self._mesh
            bvh = fcl.BVHModel()
            bvh.beginModel(len(verts), len(faces))
            bvh.addSubModel(verts, np.asarray(faces, dtype=np.int32))
            bvh.endModel()
            self._fcl_object = fcl.CollisionObject(bvh, fcl.Transform())
        return self._fcl_object

    def _palm_in_object(self, transform_object_to_palm) -> np.ndarray:
        """``(4, 4)`` inverse of the palm pose (checked), remembered for the last pose given (a
        confirmation checks many configurations at one pose)."""
        key = None
        if isinstance(transform_object_to_palm, np.ndarray) and transform_object_to_palm.shape == (4, 4):
            key = transform_object_to_palm.tobytes()
            if key == self._last_pose[0]:
                return self._last_pose[1]
        M = np.linalg.inv(as_transform(transform_object_to_palm))
        if key is not None:
            self._last_pose = (key, M)
        return M

    def _object_poses(self, geoms, q_full, palm_in_object) -> np.ndarray:
        """``(g, 4, 4)`` object-frame poses of ``geoms`` at hand configuration ``q_full``:
        ``palm_in_object @ world_to_palm @ link_in_world @ origin_in_link`` (Pinocchio frames)."""
        model, data = self.hand.model, self.model._data
        frame_ids, frame_of, origins, _ = self._geom_arrays(geoms)
        pin.forwardKinematics(model, data, q_full)
        links = np.array([pin.updateFramePlacement(model, data, fid).homogeneous for fid in frame_ids])
        return (palm_in_object @ self.hand.world_to_palm) @ links[frame_of] @ origins

    def _geom_arrays(self, geoms) -> tuple:
        """``(frame_ids, frame_of (g,), origins (g, 4, 4), bound_radii (g,))`` of a geometry list,
        built once per list: its distinct link frames, each geometry's position in them, its
        origin in its link and its bounding radius [m]."""
        last = self._geom_last.get(id(geoms))
        if last is not None and last[0] is geoms:  # the same list object as before (by_finger, _static)
            return last[1]
        key = tuple(id(g) for g in geoms)
        arrays = self._geom_cache.get(key)
        if arrays is None:
            ids = sorted({g.frame_id for g in geoms})
            arrays = self._geom_cache[key] = (
                ids, np.array([ids.index(g.frame_id) for g in geoms], dtype=np.int64),
                np.array([g.origin_in_link for g in geoms]).reshape(-1, 4, 4),
                np.array([g.bound_radius for g in geoms], dtype=float))
        if isinstance(geoms, list | tuple) and len(self._geom_last) < 64:
            self._geom_last[id(geoms)] = (geoms, arrays)  # holds the list: its id is not reused
        return arrays

    def _against_object(self, geoms, poses_in_object) -> bool:
        """True when any geometry (at ``(g, 4, 4)`` object-frame poses) penetrates the object
        beyond its tolerance: its eroded core touches the surface (FCL; only geometries whose
        bounding sphere meets the object's are tested) or its centre lies inside the object."""
        if not len(geoms):
            return False
        c = poses_in_object[:, :3, 3]
        near = np.linalg.norm(c - self._obj_center, axis=1) <= self._obj_radius + self._geom_arrays(geoms)[3]
        if self._planar:
            near &= np.abs(c[:, 2]) <= 10.0 * self._obj_radius
        for i in np.flatnonzero(near):
            g, M = geoms[i], poses_in_object[i]
            if self._bvh is not None and g.kind in ("sphere", "box"):  # a sphere's bound_radius is its radius
                if (self._bvh.sphere_hits(M[:3, 3], g.bound_radius) if g.kind == "sphere"
                        else self._bvh.box_hits(M[:3, :3], M[:3, 3], g.half_extents)):
                    return True
                continue
            if g.kind == "sphere" and self._spheres is not None:  # bound_radius is the eroded radius
                if self._spheres.sphere_hits(M[:3, 3], g.bound_radius):
                    return True
                continue
            g.fcl_object.setTransform(fcl.Transform(M[:3, :3], M[:3, 3]))
            self._n_fcl += 1
            if fcl.collide(g.fcl_object, self._object, self._request, fcl.CollisionResult()):
                return True
        if self._planar:
            c = c.copy()
            c[:, 2] = 0.0
        _, nn = self._obj_tree.query(c)
        sd = np.einsum("ij,ij->i", c - self._obj_points[nn], self._obj_normals[nn])
        return bool(np.any(sd < 0))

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
        poses = self._object_poses(geoms, self.hand.configuration({f.name: q_finger}),
                                   self._palm_in_object(transform_object_to_palm))
        return self._count_object_check(self._against_object(geoms, poses), t0)

    def link_hits(self, finger_q: dict | None, transform_object_to_palm) -> dict[str, bool]:
        """Per collision element: does it penetrate the object beyond its tolerance?

        Args:
            finger_q: ``{finger name: (k,) joint values}``; other fingers at rest.
            transform_object_to_palm: palm pose.

        Returns:
            ``{"<link>#<element index>": hit}`` over every hand geometry (for diagnostics and
            drawing; not counted as checks).
        """
        poses = self._object_poses(self.geometries, self.hand.configuration(finger_q),
                                   self._palm_in_object(transform_object_to_palm))
        out, seen = {}, {}
        for i, g in enumerate(self.geometries):
            k = seen.get(g.link, 0)
            seen[g.link] = k + 1
            out[f"{g.link}#{k}"] = self._against_object([g], poses[i:i + 1])
        return out

    def finger_free_batch(self, finger: Finger | str, configurations, transform_object_to_palm):
        """:meth:`finger_free` for ``(n, k)`` configurations; returns ``(n,)`` bool."""
        q = np.asarray(configurations, dtype=float)
        q = q.reshape(len(q), -1) if q.size else q.reshape(0, 1)
        return np.array([self.finger_free(finger, qi, transform_object_to_palm) for qi in q], dtype=bool)

    def static_free(self, transform_object_to_palm) -> bool:
        """Whether the palm and the unselected fingers (at rest) stay clear of the object."""
        t0 = time.perf_counter()
        poses = self._object_poses(self._static, self.hand.rest_configuration.copy(),
                                   self._palm_in_object(transform_object_to_palm))
        return self._count_object_check(self._against_object(self._static, poses), t0)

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
