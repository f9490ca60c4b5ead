"""Collision checks of the hand against the object and between fingers (python-fcl).

Geometry
--------
Every collision element of every hand link (the palm link and the links below it in the URDF
tree) is read with yourdfpy: boxes, spheres and cylinders become FCL primitives, meshes (loaded
with trimesh, URDF ``scale`` applied) become FCL BVH models. Link poses come from **Pinocchio**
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
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from .. import defaults
from ..errors import InvalidParameterError, URDFLoadError
from .model import Finger, Hand
from .reach import as_transform

__all__ = ["CollisionChecker", "CollisionCounts", "LinkGeometry", "resolve_mesh_uri"]


def resolve_mesh_uri(uri: str, urdf_path: Path, package_dirs) -> Path:
    """Resolve a URDF mesh ``filename`` (``package://pkg/rel``, ``file://``, or relative).

    Raises:
        URDFLoadError: the file cannot be found (the message lists the folders searched).
    """
    tried = []
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg, _, rel = rest.partition("/")
        for d in package_dirs:
            d = Path(d)
            for cand in (d / pkg / rel, d / rel) if d.name != pkg else (d / rel,):
                tried.append(cand)
                if cand.is_file():
                    return cand
    else:
        p = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
        cand = p if p.is_absolute() else urdf_path.parent / p
        tried.append(cand)
        if cand.is_file():
            return cand
    raise URDFLoadError(
        f"mesh '{uri}' of {urdf_path.name} not found; looked in: "
        f"{', '.join(str(t) for t in tried[:8])}. Add its root to the hand's package_dirs"
    )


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
    import fcl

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


def _hand_links(robot, palm: str) -> list[str]:
    children: dict[str, list[str]] = {}
    for j in robot.robot.joints:
        children.setdefault(j.parent, []).append(j.child)
    if palm not in robot.link_map:
        return list(robot.link_map)
    out, stack = [], [palm]
    while stack:
        name = stack.pop()
        out.append(name)
        stack.extend(children.get(name, []))
    return out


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
    """

    def __init__(
        self,
        hand: Hand,
        surface,
        link_penetration_tol: float | None = None,
        tip_penetration_tol: float | None = None,
        seed: int = defaults.SEED,
    ):
        import fcl
        import pinocchio as pin
        import trimesh
        import yourdfpy

        self.hand = hand
        self.link_tol = (
            hand.link_penetration_tol
            if link_penetration_tol is None
            else float(link_penetration_tol)
        )
        self.tip_tol = (
            hand.tip_penetration_tol if tip_penetration_tol is None else float(tip_penetration_tol)
        )
        if not (self.link_tol >= 0 and self.tip_tol >= 0):
            raise InvalidParameterError("penetration tolerances must be >= 0 [m]")
        try:
            robot = yourdfpy.URDF.load(
                str(hand.urdf_path),
                build_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
        except Exception as exc:
            raise URDFLoadError(f"yourdfpy cannot read {hand.urdf_path}: {exc}") from None
        model = hand.model
        finger_of_joint = {}
        for f in hand.all_fingers:
            for j in f.joint_ids:
                finger_of_joint[j] = f.name
        tip_link = {
            f.name: model.frames[model.getFrameId(f.tip_frame)].name for f in hand.all_fingers
        }
        # the tip frame may be a fixed-joint frame: the touching link is its parent body
        for f in hand.all_fingers:
            fr = model.frames[model.getFrameId(f.tip_frame)]
            if fr.type != pin.BODY:
                tip_link[f.name] = model.frames[fr.parentFrame].name
        for fname, link in list(tip_link.items()):  # a geometry-less tip link (a site): the link it is fixed to
            for _ in range(3):
                lk = robot.link_map.get(link)
                up = next((j for j in robot.robot.joints if j.child == link and j.type == "fixed"), None)
                if lk is None or lk.collisions or up is None:
                    break
                link = up.parent
            tip_link[fname] = link
        selected = set(hand.finger_names)
        geoms = []
        for link in _hand_links(robot, hand.palm_frame):
            if not model.existFrame(link, pin.BODY):
                continue
            fid = int(model.getFrameId(link, pin.BODY))
            fname = finger_of_joint.get(int(model.frames[fid].parentJoint))
            # a link downstream of a finger joint but attached by fixed joints
            j = int(model.frames[fid].parentJoint)
            while fname is None and j > 0:
                fname = finger_of_joint.get(j)
                j = int(model.parents[j])
            is_tip = fname is not None and tip_link.get(fname) == link
            for col in robot.link_map[link].collisions:
                g = col.geometry
                origin = np.eye(4) if col.origin is None else np.asarray(col.origin, dtype=float)
                if g.box is not None:
                    kind, params = "box", g.box.size
                elif g.sphere is not None:
                    kind, params = "sphere", g.sphere.radius
                elif g.cylinder is not None:
                    kind, params = "cylinder", (g.cylinder.radius, g.cylinder.length)
                elif g.mesh is not None:
                    path = resolve_mesh_uri(g.mesh.filename, hand.urdf_path, hand.package_dirs)
                    try:
                        mesh = trimesh.load(str(path), force="mesh")
                    except Exception as exc:
                        raise URDFLoadError(f"cannot load mesh {path}: {exc}") from None
                    if g.mesh.scale is not None:
                        mesh.apply_scale(np.asarray(g.mesh.scale, dtype=float))
                    kind = "mesh"
                    params = (
                        np.asarray(mesh.vertices),
                        np.asarray(mesh.faces),
                        np.asarray(mesh.vertex_normals),
                    )
                else:
                    continue
                tol = self.tip_tol if is_tip else self.link_tol
                geom, bound = _eroded(kind, params, tol)
                geoms.append(
                    LinkGeometry(
                        link=link,
                        finger=fname,
                        is_tip=is_tip,
                        kind=kind,
                        origin_in_link=origin,
                        tolerance=tol,
                        bound_radius=bound,
                        frame_id=fid,
                        fcl_object=fcl.CollisionObject(geom, fcl.Transform()),
                    )
                )
        self.geometries: tuple[LinkGeometry, ...] = tuple(geoms)
        """Every collision element of the hand."""
        self._by_finger = {
            f.name: [g for g in geoms if g.finger == f.name] for f in hand.all_fingers
        }
        self._static = [g for g in geoms if g.finger is None or g.finger not in selected]
        self._data = model.createData()
        self._world_to_palm = np.linalg.inv(hand.palm_in_world)
        self._request = fcl.CollisionRequest()

        # object
        pts = np.asarray(surface.points, dtype=float)
        nrm = np.asarray(surface.normals, dtype=float)
        if pts.shape[1] == 2:
            h = 10.0 * float(surface.rho)
            n = len(pts)
            verts = np.vstack(
                [np.column_stack([pts, np.full(n, -h)]), np.column_stack([pts, np.full(n, h)])]
            )
            i = np.arange(n)
            j = (i + 1) % n
            faces = np.vstack([np.column_stack([i, j, j + n]), np.column_stack([i, j + n, i + n])])
            pts = np.column_stack([pts, np.zeros(n)])
            nrm = np.column_stack([nrm, np.zeros(n)])
            self._planar = True
        else:
            tm = surface.to_trimesh()
            verts, faces = np.asarray(tm.vertices, dtype=float), np.asarray(tm.faces)
            self._planar = False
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
        self._skip_pairs: set[tuple[int, int]] = set()
        self._skip_pairs = self._always_colliding(seed)
        disabled = {tuple(p) for p in getattr(hand, "disabled_collision_pairs", ())}
        if disabled:  # an SRDF's disable_collisions pairs
            self._skip_pairs |= {(a, b) for a in range(len(geoms)) for b in range(a + 1, len(geoms))
                                 if tuple(sorted((geoms[a].link, geoms[b].link))) in disabled}

    # -- geometry poses ------------------------------------------------------------------------
    def _poses_in_palm(self, q_full: np.ndarray, geoms) -> list[np.ndarray]:
        import pinocchio as pin

        pin.framesForwardKinematics(self.hand.model, self._data, q_full)
        out = []
        for g in geoms:
            out.append(
                self._world_to_palm @ self._data.oMf[g.frame_id].homogeneous @ g.origin_in_link
            )
        return out

    def _q_full(self, finger_q: dict | None) -> np.ndarray:
        return self.hand.configuration(finger_q)

    # -- object tests --------------------------------------------------------------------------
    def _against_object(self, geoms, poses_in_palm, palm_in_object) -> bool:
        """True when any geometry penetrates the object beyond its tolerance."""
        import fcl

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
        geoms = self._by_finger[f.name]
        T = as_transform(transform_object_to_palm)
        palm_in_object = np.linalg.inv(T)
        poses = self._poses_in_palm(self._q_full({f.name: q_finger}), geoms)
        hit = self._against_object(geoms, poses, palm_in_object)
        self._n_obj += 1
        self._n_obj_rej += int(hit)
        self._time += time.perf_counter() - t0
        return not hit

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
        poses = self._poses_in_palm(self._q_full(finger_q), self.geometries)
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
        return np.array(
            [self.finger_free(finger, qi, transform_object_to_palm) for qi in q], dtype=bool
        )

    def static_free(self, transform_object_to_palm) -> bool:
        """Whether the palm and the unselected fingers (at rest) stay clear of the object."""
        t0 = time.perf_counter()
        T = as_transform(transform_object_to_palm)
        poses = self._poses_in_palm(self.hand.rest_configuration.copy(), self._static)
        hit = self._against_object(self._static, poses, np.linalg.inv(T))
        self._n_obj += 1
        self._n_obj_rej += int(hit)
        self._time += time.perf_counter() - t0
        return not hit

    # -- finger-finger tests -------------------------------------------------------------------
    def _pair_hits(self, q_full: np.ndarray, fingers) -> set[tuple[int, int]]:
        import fcl

        idx_geoms = list(enumerate(self.geometries))
        poses = self._poses_in_palm(q_full, [g for _, g in idx_geoms])
        hits = set()
        for a in range(len(idx_geoms)):
            ia, ga = idx_geoms[a]
            for b in range(a + 1, len(idx_geoms)):
                ib, gb = idx_geoms[b]
                if ga.finger == gb.finger or (ia, ib) in self._skip_pairs:
                    continue
                if ga.finger not in fingers and gb.finger not in fingers:
                    continue  # static against static: not a finger check
                Pa, Pb = poses[a], poses[b]
                if np.linalg.norm(Pa[:3, 3] - Pb[:3, 3]) > ga.bound_radius + gb.bound_radius:
                    continue
                ga.fcl_object.setTransform(fcl.Transform(Pa[:3, :3], Pa[:3, 3]))
                gb.fcl_object.setTransform(fcl.Transform(Pb[:3, :3], Pb[:3, 3]))
                self._n_fcl += 1
                if fcl.collide(ga.fcl_object, gb.fcl_object, self._request, fcl.CollisionResult()):
                    hits.add((ia, ib))
        return hits

    def _always_colliding(self, seed: int) -> set[tuple[int, int]]:
        rng = np.random.default_rng(seed)
        n = defaults.ALWAYS_COLLIDING_SAMPLES
        counts: dict[tuple[int, int], int] = {}
        names = {f.name for f in self.hand.all_fingers}
        for _ in range(n):
            q = self.hand.configuration(
                {f.name: rng.uniform(f.lower, f.upper) for f in self.hand.all_fingers}
            )
            for p in self._pair_hits(q, names):
                counts[p] = counts.get(p, 0) + 1
        self._n_fcl = 0
        return {p for p, c in counts.items() if c >= defaults.ALWAYS_COLLIDING_FRACTION * n}

    @property
    def skipped_pairs(self) -> tuple[tuple[str, str], ...]:
        """Link pairs skipped by the finger-finger check (always in contact by design)."""
        return tuple(
            sorted((self.geometries[a].link, self.geometries[b].link) for a, b in self._skip_pairs)
        )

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
        hit = bool(self._pair_hits(self.hand.configuration(finger_q), set(finger_q)))
        self._n_pair += 1
        self._n_pair_rej += int(hit)
        self._time += time.perf_counter() - t0
        return not hit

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
