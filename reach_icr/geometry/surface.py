"""Surface models from repaired meshes: the ``sampled`` surface and the file's ``vertices``.

Two ways to turn a :class:`~reach_icr.geometry.repair.CleanMesh` into a
:class:`~reach_icr.geometry.surface_model.SurfaceModel`:

``sampled``
    a blue-noise sample of the outer surface (:mod:`reach_icr.geometry.sampling`): independent
    of the tessellation, the same object at 5k or 500k faces gives the same kind of sample.
    Points carry their face's normal and the area they stand for; the outer mesh travels with
    the model (``mesh_vertices``, ``mesh_faces``) for collision checks and pictures.
``vertices``
    the file's own vertices in file order with outward vertex normals and the mesh's edges as the
    neighbour graph (today's behaviour, the one the paper reproductions use). A multi-part file
    keeps the vertices of every part that lie on the outer surface of the union (a vertex
    inside another part cannot be touched); collision checks still use the whole union.

Either way the torque reference ``center`` is the outer surface's centre of mass (closed) or its
area-weighted centroid (open), and collision checks see the whole object.
"""

from __future__ import annotations

import warnings

import numpy as np

from .. import defaults
from ..errors import DegenerateMeshError, InvalidParameterError, NotWatertightError, ReachICRWarning
from .repair import CleanMesh, unit_size
from .sampling import auto_spacing, sample_surface
from .surface_model import SurfaceModel, csr_from_edges, frozen_array, tangents_3d

__all__ = ["build_surface", "check_surface", "mesh_center", "vertex_areas"]


def check_surface(surface) -> str:
    """Validate a surface kind (``sampled`` or ``vertices``).

    Raises:
        InvalidParameterError: any other value.
    """
    if surface not in defaults.SURFACES:
        raise InvalidParameterError(f"unknown surface '{surface}': use one of {', '.join(defaults.SURFACES)}")
    return str(surface)


def watertight_warning(name: str, watertight: bool, strict: bool, stacklevel: int = 4) -> None:
    """Warn about (or, with ``strict``, refuse) an open mesh."""
    if watertight:
        return
    msg = (f"mesh '{name}' is not watertight (some edges have one face); normals may be "
           "ambiguous and the centre is the area-weighted surface centroid")
    if strict:
        raise NotWatertightError(msg + "; repair it (e.g. trimesh.repair.fill_holes) or pass strict=False")
    warnings.warn(msg, ReachICRWarning, stacklevel=stacklevel)


def _volume_and_center(vertices: np.ndarray, faces: np.ndarray) -> tuple[float, np.ndarray]:
    """``(volume, centre of mass)`` of a closed mesh: what ``trimesh.Trimesh(vertices, faces).volume``
    and ``.center_mass`` give, the same floats (the same steps of ``trimesh.triangles.mass_properties``:
    its offset, cross products and integral rows), without the inertia's terms and trimesh's array
    hashing (0.36 -> 0.1 s of CPU on 498k faces). ``tests/test_surface.py`` checks the
    equality bit for bit."""
    from trimesh.triangles import cross

    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    crosses = cross(tri)  # trimesh crosses the triangles before it offsets them
    sample = tri[:: len(tri) // 10 + 1].reshape((-1, 3))
    offset = (sample.min(axis=0) + sample.max(axis=0)) / 2.0
    t = tri - offset
    f1 = t[:, 0, :] + t[:, 1, :] + t[:, 2, :]
    squares = t[:, 0, :] ** 2 + t[:, 1, :] ** 2
    f2 = squares + t[:, 0, :] * t[:, 1, :] + t[:, 2, :] * f1
    integral = np.zeros((4, len(f1)))
    integral[0] = crosses[:, 0] * f1[:, 0]
    integral[1:4] = (crosses * f2).T
    integrated = integral.sum(axis=1) / np.array([6, 24, 24, 24], dtype=np.float64)
    volume = integrated[0]
    return float(volume), integrated[1:4] / volume + offset


def mesh_center(vertices: np.ndarray, faces: np.ndarray, watertight: bool) -> np.ndarray:
    """Centre of mass of a closed mesh, else its area-weighted surface centroid ``(3,)`` [m]."""
    import trimesh

    if watertight and len(faces):
        volume, center = _volume_and_center(vertices, faces)
        if volume > 0:
            return np.asarray(center, dtype=float)
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    areas = mesh.area_faces
    return (mesh.triangles_center * areas[:, None]).sum(axis=0) / areas.sum()


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(V,)`` [m^2]: a third of the area of every face around each vertex (sums to the area)."""
    tri = np.asarray(vertices, float)[np.asarray(faces, np.int64)]
    a = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return np.bincount(np.asarray(faces, np.int64).ravel(), weights=np.repeat(a / 3.0, 3), minlength=len(vertices))


def _on_outer(cm: CleanMesh) -> np.ndarray:
    """``(V,)`` bool: kept vertices that lie on the outer surface (multi-part files)."""
    import trimesh

    outer = trimesh.Trimesh(cm.outer_vertices, cm.outer_faces, process=False)
    _, dist, _ = trimesh.proximity.closest_point(outer, cm.vertices)
    ext = float(np.ptp(cm.outer_vertices, axis=0).max())
    return dist <= 1e-6 * ext


def _vertex_surface(cm: CleanMesh, name: str):
    """``(points, normals, faces, source_index, point_area)`` of the ``vertices`` surface."""
    import trimesh

    v, f, src = cm.vertices, cm.faces, cm.source_index
    if cm.n_parts > 1:
        keep = _on_outer(cm)
        if not keep.all():
            warnings.warn(f"mesh '{name}': {int((~keep).sum())} of {len(v)} vertices are not on the outer surface "
                          "(inside another part, or on dropped debris) and are not surface points", ReachICRWarning,
                          stacklevel=5)
            f = f[keep[f].all(axis=1)]
            remap = -np.ones(len(v), np.int64)
            remap[np.flatnonzero(keep)] = np.arange(int(keep.sum()))
            v, src, f = v[keep], src[keep], remap[f]
            used = np.zeros(len(v), bool)
            used[f.ravel()] = True
            if not used.all():  # vertices left without a face: keep the faces' vertices only
                remap = -np.ones(len(v), np.int64)
                remap[np.flatnonzero(used)] = np.arange(int(used.sum()))
                v, src, f = v[used], src[used], remap[f]
    mesh = trimesh.Trimesh(unit_size(v), f, process=False, validate=False)  # normals are scale-invariant
    normals = np.array(mesh.vertex_normals, dtype=float)
    bad = ~np.isfinite(normals).all(axis=1) | (np.linalg.norm(normals, axis=1) < 0.5)
    if bad.any():  # faces around the vertex cancel out (a fin): take its largest face's normal
        fa = mesh.area_faces
        order = np.argsort(fa, kind="stable")
        best = np.full(len(v), -1, np.int64)
        for k in range(3):
            best[f[order, k]] = order  # the largest face is written last
        fix = np.flatnonzero(bad)
        if np.any(best[fix] < 0):
            raise DegenerateMeshError(f"mesh '{name}' has {int(bad.sum())} vertices without a normal")
        normals[fix] = mesh.face_normals[best[fix]]
        warnings.warn(f"mesh '{name}': {len(fix)} vertices have faces whose normals cancel; each takes the "
                      "normal of its largest face", ReachICRWarning, stacklevel=5)
    return v, normals, f, src, vertex_areas(v, f)


def build_surface(cm: CleanMesh, name: str, surface: str = "vertices", spacing: float | None = None,
                  seed: int = defaults.SEED, tip_radius: float | None = None, strict: bool = False,
                  source_sha256: str | None = None):
    """A :class:`~reach_icr.geometry.surface_model.SurfaceModel` from a repaired mesh.

    Args:
        cm: the repaired mesh (:func:`~reach_icr.geometry.repair.clean_mesh`).
        name: object name.
        surface: ``sampled`` or ``vertices`` (see the module notes).
        spacing: sample spacing [m] (``sampled``); ``None`` for :func:`~reach_icr.geometry.sampling.auto_spacing`.
        seed: seed of the sample.
        tip_radius: smallest fingertip radius of the hand [m], if known (automatic spacing).
        strict: refuse an open mesh.
        source_sha256: SHA-256 of the mesh file, recorded in the model.

    Raises:
        InvalidParameterError: unknown surface or bad spacing. NotWatertightError: open and strict.
    """
    check_surface(surface)
    watertight_warning(name, cm.watertight, strict, stacklevel=5)
    center = mesh_center(cm.outer_vertices, cm.outer_faces, cm.watertight)
    outer = {}
    if cm.n_parts > 1:
        outer = {"mesh_vertices": frozen_array(cm.outer_vertices), "mesh_faces": frozen_array(cm.outer_faces)}
    if surface == "vertices":
        if spacing is not None:
            raise InvalidParameterError("spacing applies to the sampled surface only; drop it or use surface='sampled'")
        pts, nrm, fc, src, area = _vertex_surface(cm, name)
        import trimesh

        indptr, indices = csr_from_edges(len(pts), trimesh.Trimesh(pts, fc, process=False).edges_unique)
        return SurfaceModel(
            name=name, points=frozen_array(pts), normals=frozen_array(nrm), tangents=frozen_array(tangents_3d(nrm)),
            neighbor_indptr=indptr, neighbor_indices=indices, center=frozen_array(center),
            rho=float(np.max(np.linalg.norm(pts - center, axis=1))), faces=frozen_array(fc), watertight=cm.watertight,
            source_index=frozen_array(src), point_area=frozen_array(area), surface="vertices",
            source_sha256=source_sha256, **outer,
        )
    r = auto_spacing(cm.area, tip_radius) if spacing is None else float(spacing)
    s = sample_surface(cm.outer_vertices, cm.outer_faces, r, seed=seed)
    if s.n_points < 4:
        raise DegenerateMeshError(f"mesh '{name}' gives only {s.n_points} samples at a {1000 * r:.3g} mm spacing; "
                                  "use a smaller spacing")
    return SurfaceModel(
        name=name, points=s.points, normals=s.normals, tangents=frozen_array(tangents_3d(s.normals)),
        neighbor_indptr=s.neighbor_indptr, neighbor_indices=s.neighbor_indices, center=frozen_array(center),
        rho=float(np.max(np.linalg.norm(cm.outer_vertices - center, axis=1))), faces=None,
        watertight=cm.watertight, source_index=None, point_area=s.point_area, surface="sampled",
        spacing=s.spacing, sample_seed=s.seed, face_index=s.face_index, source_sha256=source_sha256,
        mesh_vertices=frozen_array(cm.outer_vertices), mesh_faces=frozen_array(cm.outer_faces),
    )
