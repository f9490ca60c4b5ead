"""A real 3D scene of a plan: a :class:`trimesh.Scene` in the object frame.

The scene, in the **object frame** [m]:

- ``object`` and ``object_<i>``: the object's mesh, grey, and the faces around finger ``i``'s region
  in that finger's colour (a 2D contour becomes a thin band in the ``z = 0`` plane; a sampled
  surface or a point cloud is drawn as its outer or reconstructed mesh);
- ``region_<finger>``: one small sphere per region point, in the finger's colour, so that a region of
  a few points on a dense mesh is still visible;
- ``contact_<finger>``: a black sphere at the finger's initial contact, set out along its normal so that it
  shows on top of the region's marker;
- ``hand_<link>_<i>``: the hand's **visual** geometry at the initial grasp
  (:mod:`reach_icr.viz.hand_visuals`: URDF ``<visual>`` meshes with their colours, posed by
  Pinocchio).

:mod:`reach_icr.viz.viewer` writes it as a ``.glb`` or a self-contained offline HTML page.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidParameterError
from .hand_visuals import FINGER_COLOURS, hand_visual_meshes, paint, region_colour, rgba

__all__ = ["FINGER_COLOURS", "hand_visual_meshes", "plan_scene3d", "region_colour"]

_OBJECT_GREY = (0.62, 0.63, 0.60)
_CONTACT_BLACK = (0.05, 0.05, 0.05)
#: Smallest radius of a region point's marker sphere, as a fraction of the object's largest extent.
MARKER_MIN_FRACTION = 0.02

def _band(points: np.ndarray, half_height: float):
    """A closed 2D contour (in z = 0) as a thin vertical band, so that a 3D viewer can show it."""
    import trimesh

    n = len(points)
    v = np.vstack([np.c_[points[:, :2], np.full(n, -half_height)], np.c_[points[:, :2], np.full(n, half_height)]])
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.vstack([np.c_[i, j, n + j], np.c_[i, n + j, n + i]])
    faces = np.vstack([faces, faces[:, ::-1]])  # both sides face outwards
    return trimesh.Trimesh(v, faces, process=False)


def _marker_spheres(centres: np.ndarray, radius: float, rgb, subdivisions: int = 1):
    """One mesh holding a small sphere at every centre (vectorised copy of one icosphere)."""
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    c = np.asarray(centres, dtype=float).reshape(-1, 3)
    nv = len(s.vertices)
    v = (s.vertices[None, :, :] + c[:, None, :]).reshape(-1, 3)
    f = (s.faces[None, :, :] + nv * np.arange(len(c))[:, None, None]).reshape(-1, 3)
    m = trimesh.Trimesh(v, f, process=False)
    paint(m, rgba(rgb))
    return m


def _surface_faces(obj, pts: np.ndarray, size: float):
    """``(vertices, faces, vertex normals or None, point of each vertex)`` drawn for the object.

    A mesh over the points is drawn as is; a 2D contour as a thin band; a 3D surface whose points
    are not mesh vertices (``sampled``, ``cloud``) as its outer mesh (``mesh_vertices``), each
    vertex standing for its nearest surface point."""
    if obj.faces is not None:
        return pts, np.asarray(obj.faces, dtype=np.int64), np.asarray(obj.normals, dtype=float), np.arange(len(pts))
    if obj.dim == 2:
        band = _band(pts, 0.02 * size)
        verts = np.asarray(band.vertices)
        return verts, np.asarray(band.faces), None, np.arange(len(verts)) % len(pts)
    from scipy.spatial import cKDTree

    verts = np.asarray(obj.mesh_vertices, dtype=float)
    _, nearest = cKDTree(pts).query(verts)
    return verts, np.asarray(obj.mesh_faces, dtype=np.int64), None, nearest


def _object_parts(obj, pts: np.ndarray, regions, size: float) -> list[tuple[str, object]]:
    """The object as ``[(name, mesh)]``: ``object`` (grey) and ``object_<i>`` (the faces with a
    vertex in finger ``i``'s region, in its colour), each with one matte material. A mesh over
    the points keeps the object's outward vertex normals (smooth shading)."""
    import trimesh

    verts, faces, normals, vert_point = _surface_faces(obj, pts, size)
    owner = np.full(len(pts), -1)
    for i, reg in enumerate(regions):
        owner[np.asarray(reg, dtype=np.int64)] = i
    face_owner = owner[vert_point[faces]].max(axis=1)
    parts = []
    for i in range(-1, len(regions)):
        sel = faces[face_owner == i]
        if not len(sel):
            continue
        used, inv = np.unique(sel, return_inverse=True)
        m = trimesh.Trimesh(verts[used], inv.reshape(-1, 3), process=False,
                            vertex_normals=None if normals is None else normals[used])
        paint(m, rgba(_OBJECT_GREY if i < 0 else region_colour(i)))
        parts.append(("object" if i < 0 else f"object_{i}", m))
    return parts


def _lifted(obj) -> np.ndarray:
    pts = np.asarray(obj.points, dtype=float)
    if obj.dim == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    return pts


def _pick(result, obj, rank: int):
    if result.empty:
        raise InvalidParameterError(f"nothing to draw: the plan is empty ({result.reason})")
    if not 1 <= rank <= len(result.results):
        raise InvalidParameterError(f"rank must be in 1..{len(result.results)}, got {rank}")
    r = result.results[rank - 1]
    if r.regions and max((int(x.max()) for x in r.regions if len(x)), default=-1) >= obj.n_points:
        raise InvalidParameterError("the plan's region indices do not fit this object (wrong object or scale?)")
    return r


def plan_scene3d(result, obj, hand, rank: int = 1, hand_meshes: bool = True):
    """The 3D scene of one plan result (module docstring lists its nodes).

    Args:
        result: a non-empty :class:`~reach_icr.planning.planner.PlanResult`.
        obj: the object it was planned for (same scale).
        hand: the hand (same finger subset).
        rank: which result (1 = best).
        hand_meshes: draw the hand (its visual meshes at the initial grasp).

    Returns:
        A :class:`trimesh.Scene` in the object frame [m]; ``scene.metadata["legend"]`` lists
        ``(finger name, (r, g, b))`` per region and ``scene.metadata["title"]`` a one-line summary.

    Raises:
        InvalidParameterError: the result is empty, has no such rank, or does not fit the object.
    """
    import trimesh

    r = _pick(result, obj, rank)
    pts = _lifted(obj)
    nrm = np.asarray(obj.normals, dtype=float)
    nrm = np.column_stack([nrm, np.zeros(len(nrm))]) if obj.dim == 2 else nrm
    size = float(np.ptp(pts, axis=0).max()) or 1.0
    scene = trimesh.Scene()
    for name, m in _object_parts(obj, pts, r.regions, size):
        scene.add_geometry(m, geom_name=name)
    spacing = _median_spacing(obj, pts)
    # at least 2% of the object's size: a region of a few points on a dense mesh stays visible
    marker = float(np.clip(0.8 * spacing, MARKER_MIN_FRACTION * size, 2 * MARKER_MIN_FRACTION * size))
    names = [f.name for f in r.fingers] or [f"finger{i}" for i in range(len(r.regions))]
    for i, (reg, name) in enumerate(zip(r.regions, names)):
        reg = np.asarray(reg, dtype=np.int64)
        if len(reg):
            scene.add_geometry(_marker_spheres(pts[reg], marker, region_colour(i)), geom_name=f"region_{name}")
        # the contact: a smaller black sphere poking out of its region's marker along the normal
        g = int(r.grasp[i])
        c = pts[g] + 0.8 * marker * nrm[g]
        scene.add_geometry(_marker_spheres(c, 0.6 * marker, _CONTACT_BLACK, 2), geom_name=f"contact_{name}")
    if hand_meshes:
        for name, m in hand_visual_meshes(hand, r.initial_configurations(), r.palm_in_object):
            scene.add_geometry(m, geom_name=name)
    scene.camera_transform = _view(scene, obj, r)
    scene.metadata["title"] = (f"{result.object_name} / {result.hand_name}: rank {r.rank}, region sizes "
                               f"{list(r.sizes)}, Q0 {r.quality:.3g}")
    scene.metadata["legend"] = [(n, region_colour(i)) for i, n in enumerate(names)]
    return scene


def _view(scene, obj, r) -> np.ndarray:
    """Camera pose (camera to object frame) seeing as many initial contacts face-on as it can.

    The camera sits on the side ``c`` (400 directions tried) that maximises, over the fingers, the
    worst of ``max_j n_j . c`` (``n_j``: outward normals of the finger's region points), so that
    every region has a point facing the camera where it can; a 2D contour is seen from above at
    an angle. The whole scene is framed.
    """
    from trimesh.scene.cameras import look_at

    normals = np.asarray(obj.normals, dtype=float)
    if obj.dim == 2:
        n2 = normals[np.asarray(r.grasp, dtype=np.int64)].mean(axis=0)
        c = np.r_[n2 / max(np.linalg.norm(n2), 1e-12) * 0.8, 0.0] + np.array([0.0, 0.0, 1.2])
    else:
        i = np.arange(400) + 0.5
        zc, phi = 1 - 2 * i / 400, np.pi * (3 - np.sqrt(5)) * i
        cand = np.column_stack([np.sqrt(1 - zc**2) * np.cos(phi), np.sqrt(1 - zc**2) * np.sin(phi), zc])
        # per finger: how squarely its best-facing region point faces the camera side
        facing = np.stack([(cand @ normals[np.asarray(reg, dtype=np.int64)].T).max(axis=1)
                           for reg in r.regions if len(reg)], axis=1)
        c = cand[np.argmax(facing.min(axis=1) + 0.1 * facing.mean(axis=1))]
    z = c / np.linalg.norm(c)  # camera looks along -z, so +z points from the object to the camera
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.95 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.eye(4)
    R[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    pts = _lifted(obj)[np.concatenate([np.asarray(x, dtype=np.int64) for x in r.regions] + [r.grasp])]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    margin = 0.35 * float((hi - lo).max()) + 0.02 * float(np.ptp(scene.bounds, axis=0).max())
    corners = _box_corners(np.array([lo - margin, hi + margin]))
    return look_at(corners, scene.camera.fov, rotation=R, pad=1.1)


def _box_corners(bounds) -> np.ndarray:
    """``(8, 3)`` corners of an axis-aligned box ``(2, 3)``."""
    b = np.asarray(bounds, dtype=float)
    idx = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    return np.column_stack([b[idx[:, 0], 0], b[idx[:, 1], 1], b[idx[:, 2], 2]])


def _median_spacing(obj, pts: np.ndarray) -> float:
    """Median distance between neighbouring surface points [m] (the neighbour graph's edges)."""
    ip, ix = obj.neighbor_indptr, obj.neighbor_indices
    rows = np.repeat(np.arange(obj.n_points), np.diff(ip))
    e = np.linalg.norm(pts[rows] - pts[ix], axis=1)
    return float(np.median(e)) if len(e) else 0.0
