"""The built-in shapes: 2D contours and 3D meshes built from their definitions.

:func:`contour` builds a closed 2D contour from points; :func:`ellipse`, :func:`circle` and
:func:`polar` are the planar objects, :func:`bottle`, :func:`cylinder`, :func:`sphere` and
:func:`parallelepiped` the 3D ones; :func:`mesh_model` builds a model from a mesh whose vertices
are already clean. The shipped files of ``objects/`` were made from these generators
(:data:`~reach_icr.geometry.objects.BUILTIN_GENERATORS`), and loading a file equals its generator
exactly.

========================  ===========================================================  =======
name                      geometry                                                     points
========================  ===========================================================  =======
``ellipse``               ``x = 2 cos t, y = sin t`` (unitless), uniform in ``t``      60
``polar``                 ``r(t) = 3 / (1 + 0.3 cos 3t)`` (unitless), uniform in ``t``  129
``circle``                unit circle, uniform                                        64
``parallelepiped``        box 0.2 x 0.1 x 0.06 m, 42 x 21 x 13 surface grid           3404
``bottle``                surface of revolution 0.25 m tall: body radius 35 mm up to   6842
                          0.15 m, cosine shoulder to a 12.5 mm neck at 0.20 m, flat
                          caps; 95 profile rings x 72 sectors + 2 poles
``sphere``                icosphere of radius 0.05 m, 3 subdivisions                  642
``cylinder``              radius 0.03 m, height 0.12 m, flat caps                     1442
========================  ===========================================================  =======

The seed paper prints the polar curve as ``r = 3/(1+3 cos(theta/2))``. That curve is not closed
(``theta/2`` needs ``theta`` in [0, 4 pi) and the radius blows up where ``1 + 3 cos = 0``), so we
use the closed, non-convex curve ``r = 3/(1 + 0.3 cos 3 theta)`` instead; our Table I numbers on
``polar`` are therefore not directly comparable to the paper's.
"""

from __future__ import annotations

# trimesh is imported where a mesh is built, not here: it is a heavy import (about 0.5 s) that
# the planar contours and ``reach-icr --version`` never need.
import functools
import warnings

import numpy as np

from ..errors import (
    DegenerateMeshError,
    InvalidParameterError,
    NonFiniteInputError,
    NotWatertightError,
    ReachICRWarning,
)
from .surface import vertex_areas
from .surface_model import SurfaceModel, csr_from_edges, frozen_array, tangents_3d

__all__ = [
    "bottle",
    "circle",
    "contour",
    "cylinder",
    "ellipse",
    "mesh_model",
    "parallelepiped",
    "polar",
    "sphere",
]


# ---------------------------------------------------------------------------------------------
# 2D contours
def contour(points, normals=None, name: str = "contour") -> SurfaceModel:
    """Build a closed 2D contour.

    Args:
        points: ``(N, 2)`` [m] vertices of a simple closed curve, in order (either direction;
            it is made counter-clockwise).
        normals: optional ``(N, 2)`` outward normals (normalized here); by default the
            normalized central-difference tangent turned by -90 degrees.
        name: object name.

    Raises:
        NonFiniteInputError: a coordinate is NaN or infinite.
        DegenerateMeshError: fewer than 3 points or zero enclosed area.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InvalidParameterError(f"contour points must have shape (N, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise NonFiniteInputError(f"contour '{name}' has non-finite coordinates")
    if len(p) < 3:
        raise DegenerateMeshError(f"contour '{name}' needs at least 3 points, got {len(p)}")
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    if abs(area) < 1e-15 * max(1.0, np.ptp(p) ** 2):
        raise DegenerateMeshError(f"contour '{name}' encloses zero area")
    nrm = None if normals is None else np.asarray(normals, dtype=float)
    if area < 0:  # make counter-clockwise
        p = p[::-1].copy()
        nrm = None if nrm is None else nrm[::-1].copy()
        x, y = p[:, 0], p[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        area = -area
    center = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)
    if nrm is None:
        tan = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
        nrm = np.column_stack([tan[:, 1], -tan[:, 0]])
    if nrm.shape != p.shape or not np.all(np.isfinite(nrm)):
        raise NonFiniteInputError(f"contour '{name}' normals must be finite with shape {p.shape}")
    nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    tng = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    n = len(p)
    idx = np.arange(n)
    indptr, indices = csr_from_edges(n, np.column_stack([idx, (idx + 1) % n]))
    seg = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)  # edge i -> i+1
    return SurfaceModel(
        name=name,
        points=frozen_array(p),
        normals=frozen_array(nrm),
        tangents=frozen_array(tng),
        neighbor_indptr=indptr,
        neighbor_indices=indices,
        center=frozen_array(center),
        rho=float(np.max(np.linalg.norm(p - center, axis=1))),
        source_index=frozen_array(np.arange(n)),
        point_area=frozen_array(0.5 * (seg + np.roll(seg, 1))),
    )


def ellipse(n_points: int = 60, a: float = 2.0, b: float = 1.0) -> SurfaceModel:
    """Ellipse ``x = a cos t, y = b sin t`` sampled uniformly in ``t``, with exact normals."""
    t = 2 * np.pi * np.arange(n_points) / n_points
    pts = np.column_stack([a * np.cos(t), b * np.sin(t)])
    nrm = np.column_stack([np.cos(t) / a, np.sin(t) / b])
    return contour(pts, nrm, name="ellipse")


def circle(n_points: int = 64, radius: float = 1.0) -> SurfaceModel:
    """Circle of the given radius, sampled uniformly, with exact normals."""
    t = 2 * np.pi * np.arange(n_points) / n_points
    u = np.column_stack([np.cos(t), np.sin(t)])
    return contour(radius * u, u, name="circle")


def polar(n_points: int = 129) -> SurfaceModel:
    """Closed non-convex polar curve ``r = 3 / (1 + 0.3 cos 3t)``, uniform in ``t``.

    This replaces the paper's ``r = 3/(1+3 cos(t/2))``, which is not a closed curve.
    """
    t = 2 * np.pi * np.arange(n_points) / n_points
    den = 1.0 + 0.3 * np.cos(3 * t)
    r = 3.0 / den
    dr = 3.0 * 0.9 * np.sin(3 * t) / den**2
    c, s = np.cos(t), np.sin(t)
    pts = np.column_stack([r * c, r * s])
    tan = np.column_stack([dr * c - r * s, dr * s + r * c])
    nrm = np.column_stack([tan[:, 1], -tan[:, 0]])
    return contour(pts, nrm, name="polar")


# ---------------------------------------------------------------------------------------------
# 3D meshes
def mesh_model(vertices, faces, name, source_index=None, strict=False) -> SurfaceModel:
    """Build a model from a mesh whose vertices are already clean (used by all 3D builders)."""
    import trimesh

    # a mesh far from metre scale gets its normals, winding and centre on a copy scaled to unit
    # size: trimesh's tolerances are absolute (1e-8), so a tiny mesh (e.g. 50 nm) would lose its
    # normals. Meshes of 1 mm to 1 km are computed as given (results identical to before)
    v_in = np.asarray(vertices, dtype=float)
    size = float(np.ptp(v_in, axis=0).max()) if len(v_in) else 1.0
    unit = size if np.isfinite(size) and size > 0 and not 1e-3 <= size <= 1e3 else 1.0
    mesh = trimesh.Trimesh(v_in / unit, faces, process=False, validate=False)
    watertight = bool(mesh.is_watertight)
    if not watertight:
        msg = (
            f"mesh '{name}' is not watertight (some edges have one face); normals may be "
            "ambiguous and the centre is the area-weighted surface centroid"
        )
        if strict:
            raise NotWatertightError(msg + "; repair it (e.g. trimesh.repair.fill_holes) or pass strict=False")
        warnings.warn(msg, ReachICRWarning, stacklevel=3)
    trimesh.repair.fix_normals(mesh, multibody=False)  # winding only, vertex order kept
    normals = np.asarray(mesh.vertex_normals, dtype=float)
    bad = ~np.isfinite(normals).all(axis=1) | (np.linalg.norm(normals, axis=1) < 0.5)
    if np.any(bad):
        raise DegenerateMeshError(f"mesh '{name}' has {int(bad.sum())} vertices without a normal")
    if watertight and mesh.volume > 0:
        center = np.asarray(mesh.center_mass, dtype=float) * unit
    else:
        areas = mesh.area_faces
        center = (mesh.triangles_center * areas[:, None]).sum(axis=0) / areas.sum() * unit
    pts = v_in
    fc = np.asarray(mesh.faces, dtype=np.int64)
    indptr, indices = csr_from_edges(len(pts), mesh.edges_unique)
    return SurfaceModel(
        name=name,
        points=frozen_array(pts),
        normals=frozen_array(normals),
        tangents=frozen_array(tangents_3d(normals)),
        neighbor_indptr=indptr,
        neighbor_indices=indices,
        center=frozen_array(center),
        rho=float(np.max(np.linalg.norm(pts - center, axis=1))),
        faces=frozen_array(fc),
        watertight=watertight,
        source_index=frozen_array(np.arange(len(pts)) if source_index is None else source_index),
        point_area=frozen_array(vertex_areas(pts, fc)),
    )


def _revolve(profile: np.ndarray, n_sectors: int, name: str) -> SurfaceModel:
    """Surface of revolution about z of a profile ``(r, z)`` that starts and ends on the axis."""
    prof = np.asarray(profile, dtype=float)
    rings = prof[1:-1]
    k = len(rings)
    th = 2 * np.pi * np.arange(n_sectors) / n_sectors
    ring_pts = np.stack(
        [rings[:, :1] * np.cos(th), rings[:, :1] * np.sin(th), np.repeat(rings[:, 1:], n_sectors, 1)],
        axis=-1,
    ).reshape(-1, 3)
    verts = np.vstack([[0.0, 0.0, prof[0, 1]], ring_pts, [0.0, 0.0, prof[-1, 1]]])
    top = len(verts) - 1
    j = np.arange(n_sectors)
    jn = (j + 1) % n_sectors
    faces = [np.column_stack([np.zeros(n_sectors, int), 1 + jn, 1 + j])]
    for r in range(k - 1):
        a, b = 1 + r * n_sectors, 1 + (r + 1) * n_sectors
        faces.append(np.column_stack([a + j, a + jn, b + jn]))
        faces.append(np.column_stack([a + j, b + jn, b + j]))
    last = 1 + (k - 1) * n_sectors
    faces.append(np.column_stack([last + j, last + jn, np.full(n_sectors, top)]))
    return mesh_model(verts, np.vstack(faces), name)


def _arclength_resample(poly: np.ndarray, n: int) -> np.ndarray:
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    q = np.linspace(0, s[-1], n)
    return np.column_stack([np.interp(q, s, poly[:, 0]), np.interp(q, s, poly[:, 1])])


@functools.cache
def bottle() -> SurfaceModel:
    """Bottle, 0.25 m tall (body, cosine shoulder, neck, flat caps); 6842 points."""
    R, rn = 0.035, 0.0125
    zs = np.linspace(0.15, 0.20, 200)
    shoulder = np.column_stack([rn + (R - rn) * 0.5 * (1 + np.cos(np.pi * (zs - 0.15) / 0.05)), zs])
    poly = np.vstack([[0, 0], [R, 0], [R, 0.15], shoulder, [rn, 0.25], [0, 0.25]])
    # keep the corners of the profile exactly by resampling piecewise
    pieces = [(poly[0:2], 13), (poly[1:3], 45), (poly[2:203], 19), (poly[202:204], 13), (poly[203:205], 4 + 2)]
    prof = [pieces[0][0][0]]
    for seg, n in pieces:
        prof.extend(_arclength_resample(seg, n + 1)[1:])
    prof = np.array(prof)
    return _revolve(prof, 72, "bottle")


@functools.cache
def cylinder(radius: float = 0.03, height: float = 0.12) -> SurfaceModel:
    """Cylinder with flat caps; 1442 points."""
    prof = np.vstack(
        [
            np.column_stack([np.linspace(0, radius, 6), np.zeros(6)]),
            np.column_stack([np.full(19, radius), np.linspace(0, height, 21)[1:-1]]),
            np.column_stack([np.linspace(radius, 0, 6), np.full(6, height)]),
        ]
    )
    return _revolve(prof, 48, "cylinder")


@functools.cache
def sphere(radius: float = 0.05, subdivisions: int = 3) -> SurfaceModel:
    """Icosphere (642 points at 3 subdivisions) with exact radial normals."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return mesh_model(np.asarray(m.vertices), np.asarray(m.faces), "sphere")


@functools.cache
def parallelepiped(size=(0.2, 0.1, 0.06), divisions=(42, 21, 13)) -> SurfaceModel:
    """Box with the given sides [m], its faces gridded; 3404 points by default."""
    nx, ny, nz = divisions
    lattice = []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        n_u, n_v = divisions[others[0]], divisions[others[1]]
        u, v = np.meshgrid(np.arange(n_u + 1), np.arange(n_v + 1), indexing="ij")
        for side in (0, divisions[axis]):
            ijk = np.zeros((n_u + 1, n_v + 1, 3), dtype=np.int64)
            ijk[..., axis] = side
            ijk[..., others[0]] = u
            ijk[..., others[1]] = v
            lattice.append(ijk)
    allpts = np.vstack([g.reshape(-1, 3) for g in lattice])
    uniq, inv = np.unique(allpts, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    faces, off = [], 0
    for g in lattice:
        nu, nv = g.shape[0], g.shape[1]
        ids = inv[off : off + nu * nv].reshape(nu, nv)
        off += nu * nv
        a, b, c, d = ids[:-1, :-1], ids[1:, :-1], ids[1:, 1:], ids[:-1, 1:]
        faces.append(np.column_stack([a.ravel(), b.ravel(), c.ravel()]))
        faces.append(np.column_stack([a.ravel(), c.ravel(), d.ravel()]))
    step = np.asarray(size, dtype=float) / np.array([nx, ny, nz])
    verts = uniq * step - np.asarray(size) / 2
    return mesh_model(verts, np.vstack(faces), "parallelepiped")
