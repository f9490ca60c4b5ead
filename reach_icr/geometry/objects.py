"""Surface models: discretized 2D contours and 3D meshes.

A :class:`SurfaceModel` is the only thing the rest of the library knows about an object: points
with outward unit normals, a tangent frame per point, a neighbour graph, a centre and a
characteristic length ``rho``. Point indices are the public identity of contact points.

Vertex indexing of meshes
-------------------------
:func:`load_mesh` and :func:`from_trimesh` keep the file's vertex order. Cleaning removes, in
this order: exact duplicate vertices (each is replaced by its first occurrence), faces with a
repeated vertex or zero area, vertices no face uses, and all bodies but the largest. Surviving
vertices keep their relative order. For a clean mesh nothing is removed and point ``i`` is vertex
``i`` of the file. ``SurfaceModel.source_index[i]`` always gives the file's vertex index of point
``i``.

Built-in objects
----------------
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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix

from .. import defaults
from ..errors import (
    DegenerateMeshError,
    GraspIndexError,
    InvalidParameterError,
    MeshLoadError,
    NonFiniteInputError,
    NotWatertightError,
    ReachICRWarning,
    UnknownObjectError,
)

__all__ = [
    "BUILTIN_FILES",
    "BUILTIN_GENERATORS",
    "BUILTIN_OBJECTS",
    "SurfaceModel",
    "bottle",
    "circle",
    "contour",
    "cylinder",
    "ellipse",
    "from_trimesh",
    "get_object",
    "load_builtin",
    "load_mesh",
    "objects_dir",
    "parallelepiped",
    "polar",
    "sphere",
]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class SurfaceModel:
    """A discretized object surface.

    Build one with :func:`get_object`, :func:`load_mesh` or the built-in constructors.
    """

    name: str
    """Object name (built-in name or file stem)."""
    points: np.ndarray
    """``(N, d)`` float [m]: surface points, ``d`` = 2 or 3."""
    normals: np.ndarray
    """``(N, d)`` float [-]: outward unit normals."""
    tangents: np.ndarray
    """``(N, d)`` float [-]: a unit tangent per point, orthogonal to its normal. It fixes the
    orientation of the friction-cone edges and moves rigidly with the object."""
    neighbor_indptr: np.ndarray
    """``(N + 1,)`` int: CSR row pointers of the neighbour graph."""
    neighbor_indices: np.ndarray
    """``(E,)`` int: CSR column indices of the neighbour graph (symmetric, no self loops)."""
    center: np.ndarray
    """``(d,)`` float [m]: torque reference: area centroid (2D), centre of mass (watertight
    mesh) or area-weighted surface centroid (open mesh)."""
    rho: float
    """Largest distance from ``center`` to a surface point [m]; torques are divided by it."""
    faces: np.ndarray | None = None
    """``(F, 3)`` int triangles (3D), ``None`` for a contour."""
    watertight: bool = True
    """Whether the surface is closed (a contour always is)."""
    source_index: np.ndarray | None = field(default=None)
    """``(N,)`` int: index of each point in the source file's vertex list (identity when the
    source was clean or procedural); ``None`` for a sampled surface."""
    point_area: np.ndarray | None = None
    """``(N,)`` float [m^2]: surface area each point stands for (a third of the faces around a
    vertex; a sample's restricted Voronoi cell); in 2D the contour length [m]. Sums to the area."""
    surface: str = "vertices"
    """How the points were made: ``vertices`` (the mesh's or contour's own vertices) or
    ``sampled`` (a blue-noise sample of the surface, :mod:`reach_icr.geometry.sampling`)."""
    spacing: float | None = None
    """Sample spacing [m]: the smallest distance between two samples (``sampled`` only)."""
    sample_seed: int | None = None
    """Seed of the sample (``sampled`` only)."""
    face_index: np.ndarray | None = None
    """``(N,)`` int: face of ``mesh_faces`` each sample lies on (``sampled`` only)."""
    mesh_vertices: np.ndarray | None = None
    """``(V, 3)`` float [m]: vertices of the whole object's outer mesh, when the points are not
    its vertices (a sampled surface, or a multi-part file's union); ``None``: ``points`` and
    ``faces`` are the mesh."""
    mesh_faces: np.ndarray | None = None
    """``(F, 3)`` int: faces of the outer mesh, indexing ``mesh_vertices``."""
    source_sha256: str | None = None
    """SHA-256 of the mesh file's bytes (objects loaded from a file)."""

    # -- basic shape ---------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Spatial dimension ``d`` (2 or 3)."""
        return int(self.points.shape[1])

    @property
    def n_points(self) -> int:
        """Number of surface points ``N``."""
        return int(self.points.shape[0])

    def neighbors_of(self, i: int) -> np.ndarray:
        """Neighbour indices of point ``i``, as an int array."""
        return self.neighbor_indices[self.neighbor_indptr[i] : self.neighbor_indptr[i + 1]]

    def neighbor_lists(self) -> list[list[int]]:
        """The neighbour graph as a list of int lists (for JSON)."""
        ip, ix = self.neighbor_indptr, self.neighbor_indices
        return [ix[ip[i] : ip[i + 1]].tolist() for i in range(self.n_points)]

    def check_indices(self, indices, what: str = "grasp") -> np.ndarray:
        """Validate point indices: integers, in range, no repeats.

        Raises:
            GraspIndexError: an index is out of range, not an integer, or repeated.
        """
        arr = np.asarray(indices)
        if arr.ndim != 1 or arr.size == 0:
            raise GraspIndexError(f"{what} must be a non-empty list of point indices, got {indices!r}")
        if not np.issubdtype(arr.dtype, np.integer):
            if np.issubdtype(arr.dtype, np.floating) and np.all(np.isfinite(arr)) and np.all(
                arr == np.round(arr)
            ):
                arr = arr.astype(np.int64)
            else:
                raise GraspIndexError(f"{what} indices must be integers, got {indices!r}")
        bad = arr[(arr < 0) | (arr >= self.n_points)]
        if bad.size:
            raise GraspIndexError(
                f"{what} index {int(bad[0])} is out of range for '{self.name}' with "
                f"{self.n_points} points (valid: 0..{self.n_points - 1})"
            )
        srt = np.sort(arr)  # a sort, not np.unique: this runs once per ICR call
        dup = srt[1:] == srt[:-1]
        if dup.any():
            raise GraspIndexError(
                f"{what} repeats point {int(srt[1:][dup][0])}: each finger needs its own point"
            )
        return arr.astype(np.int64)

    # -- motion --------------------------------------------------------------------------------
    def moved(self, rotation=None, translation=None, scale: float = 1.0) -> SurfaceModel:
        """Return the object moved rigidly and scaled uniformly: ``p' = scale * R p + t``.

        Args:
            rotation: ``(d, d)`` proper rotation matrix (identity if ``None``).
            translation: ``(d,)`` [m] (zero if ``None``).
            scale: uniform scale factor > 0.

        Returns:
            A new model; normals and tangent frames rotate with it, so wrench-space results
            (regions, qualities) are unchanged.
        """
        d = self.dim
        R = np.eye(d) if rotation is None else np.asarray(rotation, dtype=float)
        t = np.zeros(d) if translation is None else np.asarray(translation, dtype=float)
        if R.shape != (d, d) or not np.allclose(R @ R.T, np.eye(d), atol=1e-9) or np.linalg.det(R) < 0:
            raise InvalidParameterError(f"rotation must be a proper {d}x{d} rotation matrix")
        if t.shape != (d,) or not np.all(np.isfinite(t)):
            raise InvalidParameterError(f"translation must be {d} finite numbers")
        if not (np.isfinite(scale) and scale > 0):
            raise InvalidParameterError(f"scale must be a positive finite number, got {scale}")
        from dataclasses import replace

        mesh_v = None if self.mesh_vertices is None else _frozen(scale * self.mesh_vertices @ R.T + t)
        return replace(
            self,
            points=_frozen(scale * self.points @ R.T + t),
            normals=_frozen(self.normals @ R.T),
            tangents=_frozen(self.tangents @ R.T),
            center=_frozen(scale * (R @ self.center) + t),
            rho=float(scale * self.rho),
            point_area=None if self.point_area is None else _frozen(self.point_area * scale ** (d - 1)),
            spacing=None if self.spacing is None else float(scale * self.spacing),
            mesh_vertices=mesh_v,
        )

    def to_trimesh(self):
        """The whole object's 3D mesh as a ``trimesh.Trimesh``: the outer mesh when the model
        has one (sampled surfaces, multi-part files), else the points in order and ``faces``."""
        import trimesh

        if self.mesh_vertices is not None:
            return trimesh.Trimesh(self.mesh_vertices, self.mesh_faces, process=False)
        if self.faces is None:
            raise InvalidParameterError(f"'{self.name}' is a 2D contour and has no mesh")
        return trimesh.Trimesh(self.points, self.faces, process=False)


# ---------------------------------------------------------------------------------------------
# graph helpers
def _csr_from_edges(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    edges = edges[edges[:, 0] != edges[:, 1]]
    both = np.vstack([edges, edges[:, ::-1]])
    m = coo_matrix((np.ones(len(both), dtype=np.int8), (both[:, 0], both[:, 1])), shape=(n, n))
    m = m.tocsr()
    m.sum_duplicates()
    m.sort_indices()
    return _frozen(m.indptr.astype(np.int64)), _frozen(m.indices.astype(np.int64))


def _tangents_3d(normals: np.ndarray) -> np.ndarray:
    """A deterministic unit tangent per normal: cross with the axis least aligned to it."""
    axis = np.zeros_like(normals)
    axis[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    t = np.cross(normals, axis)
    return t / np.linalg.norm(t, axis=1, keepdims=True)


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
    indptr, indices = _csr_from_edges(n, np.column_stack([idx, (idx + 1) % n]))
    seg = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)  # edge i -> i+1
    return SurfaceModel(
        name=name,
        points=_frozen(p),
        normals=_frozen(nrm),
        tangents=_frozen(tng),
        neighbor_indptr=indptr,
        neighbor_indices=indices,
        center=_frozen(center),
        rho=float(np.max(np.linalg.norm(p - center, axis=1))),
        source_index=_frozen(np.arange(n)),
        point_area=_frozen(0.5 * (seg + np.roll(seg, 1))),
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
def _mesh_model(vertices, faces, name, source_index=None, strict=False) -> SurfaceModel:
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
    indptr, indices = _csr_from_edges(len(pts), mesh.edges_unique)
    return SurfaceModel(
        name=name,
        points=_frozen(pts),
        normals=_frozen(normals),
        tangents=_frozen(_tangents_3d(normals)),
        neighbor_indptr=indptr,
        neighbor_indices=indices,
        center=_frozen(center),
        rho=float(np.max(np.linalg.norm(pts - center, axis=1))),
        faces=_frozen(fc),
        watertight=watertight,
        source_index=_frozen(np.arange(len(pts)) if source_index is None else source_index),
        point_area=_frozen(_vertex_areas(pts, fc)),
    )


def _vertex_areas(pts, fc):
    from .surface import vertex_areas

    return vertex_areas(pts, fc)


def from_trimesh(mesh, name: str = "mesh", strict: bool = False, surface: str = "vertices",
                 spacing: float | None = None, seed: int = defaults.SEED, tip_radius: float | None = None,
                 scale: float = 1.0, source_sha256: str | None = None) -> SurfaceModel:
    """Build a model from a ``trimesh.Trimesh``, repaired as described in :mod:`reach_icr.geometry.repair`.

    Args:
        mesh: the mesh; it is not modified.
        name: object name.
        strict: raise :class:`NotWatertightError` for an open mesh instead of warning.
        surface: ``vertices`` (the file's vertices in file order) or ``sampled`` (a blue-noise
            sample of the outer surface, independent of the tessellation; see
            :mod:`reach_icr.geometry.surface`).
        spacing: sample spacing [m] (``sampled``); ``None`` chooses it from the object's area
            and ``tip_radius``.
        seed: seed of the sample.
        tip_radius: smallest fingertip radius of the hand [m], if known.
        scale: uniform factor applied to the file's coordinates first (0.001 for millimetres).
        source_sha256: SHA-256 of the source file, recorded in the model.
    """
    from .repair import clean_mesh
    from .surface import build_surface, check_surface

    check_surface(surface)
    scale = _check_scale(scale)
    cm = clean_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), name, scale=scale)
    if len(cm.vertices) < 4:
        raise DegenerateMeshError(f"mesh '{name}' has only {len(cm.vertices)} usable vertices")
    return build_surface(cm, name, surface=surface, spacing=spacing, seed=seed, tip_radius=tip_radius,
                         strict=strict, source_sha256=source_sha256)


def _check_scale(scale) -> float:
    try:
        s = float(scale)
    except (TypeError, ValueError):
        s = float("nan")
    if not (np.isfinite(s) and s > 0):
        raise InvalidParameterError(f"object scale must be a positive number, got {scale!r}")
    return s


def load_mesh(path, name: str | None = None, strict: bool = False, **options) -> SurfaceModel:
    """Load an STL, OBJ, PLY (or any trimesh format) file as a surface model.

    With ``surface="vertices"`` the file's vertex order is kept (see the module notes on
    indexing). ``options`` are those of :func:`from_trimesh` (``surface``, ``spacing``, ``seed``,
    ``tip_radius``, ``scale``); the file's SHA-256 is recorded in ``source_sha256``.

    Raises:
        MeshLoadError: missing, unreadable or empty file, or a file holding no triangle mesh.
        NonFiniteInputError, DegenerateMeshError, NotWatertightError, SeparatePartsError: see
            :func:`from_trimesh`.
    """
    import hashlib

    import trimesh

    p = Path(path)
    label = name or p.stem
    if p.is_dir():
        raise MeshLoadError(f"'{path}' is a folder, not a mesh file")
    if not p.is_file():
        raise MeshLoadError(f"mesh file '{path}' does not exist")
    if p.stat().st_size == 0:
        raise MeshLoadError(f"mesh file '{path}' is empty")
    data = p.read_bytes()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = trimesh.load(str(p), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshLoadError(f"cannot read mesh file '{path}': {exc}") from None
    if not hasattr(mesh, "vertices") or not hasattr(mesh, "faces"):
        raise MeshLoadError(f"file '{path}' holds no triangle mesh")
    return from_trimesh(mesh, name=label, strict=strict, source_sha256=hashlib.sha256(data).hexdigest(), **options)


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
    return _mesh_model(verts, np.vstack(faces), name)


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
    return _mesh_model(np.asarray(m.vertices), np.asarray(m.faces), "sphere")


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
    return _mesh_model(verts, np.vstack(faces), "parallelepiped")


# ---------------------------------------------------------------------------------------------
# built-in objects, shipped as files (the repository's ``objects/``, ``reach_icr.objects_data`` in a wheel)
#: File of each built-in object under :func:`objects_dir`: meshes as PLY (float64 vertices [m]),
#: contours as CSV (``x,y,nx,ny``: points and outward normal directions, normalized on loading).
BUILTIN_FILES = {
    "ellipse": "ellipse.csv",
    "polar": "polar.csv",
    "circle": "circle.csv",
    "parallelepiped": "parallelepiped.ply",
    "bottle": "bottle.ply",
    "sphere": "sphere.ply",
    "cylinder": "cylinder.ply",
}


def objects_dir() -> Path:
    """Folder holding the built-in objects' files.

    ``reach_icr.objects_data`` (the installed package-data copy of ``objects/``) when present,
    else the repository's ``objects/`` folder next to the package.
    """
    installed = Path(__file__).resolve().parent.parent / "objects_data"  # wheel: package data
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "objects"  # source checkout / editable


@functools.cache
def load_builtin(name: str) -> SurfaceModel:
    """A built-in object from its file (see ``objects/README.md`` for each definition).

    The result equals the generator of the same name (:func:`bottle`, :func:`ellipse`, ...) exactly.

    Raises:
        UnknownObjectError: not a built-in name. MeshLoadError: the file is missing (a broken install).
    """
    if name not in BUILTIN_FILES:
        raise UnknownObjectError(f"unknown built-in object '{name}': use one of {', '.join(BUILTIN_FILES)}")
    path = objects_dir() / BUILTIN_FILES[name]
    if not path.is_file():
        raise MeshLoadError(f"built-in object file '{path}' is missing; reinstall reach-icr")
    if path.suffix == ".csv":
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        return contour(table[:, :2], table[:, 2:4], name=name)
    import trimesh

    mesh = trimesh.load(str(path), force="mesh", process=False)
    return _mesh_model(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64), name)


BUILTIN_OBJECTS = {name: functools.partial(load_builtin, name) for name in BUILTIN_FILES}
"""Built-in objects by name: each a no-argument loader of its file."""

#: Generators of the built-in objects (what the files were made from; ``tests/test_builtin_objects.py``).
BUILTIN_GENERATORS = {
    "ellipse": ellipse,
    "polar": polar,
    "circle": circle,
    "parallelepiped": parallelepiped,
    "bottle": bottle,
    "sphere": sphere,
    "cylinder": cylinder,
}


def get_object(name_or_path, strict: bool = False, surface: str | None = None, spacing: float | None = None,
               seed: int = defaults.SEED, tip_radius: float | None = None, scale: float = 1.0) -> SurfaceModel:
    """A built-in object by name, or a mesh loaded from a path.

    Args:
        name_or_path: built-in name, mesh file path, a ``trimesh.Trimesh`` (through
            :func:`from_trimesh`, its vertices by default), or a ``SurfaceModel`` (returned as is,
            scaled by ``scale``).
        strict: refuse an open mesh.
        surface: ``vertices`` or ``sampled``; ``None`` gives ``vertices`` for the built-ins and
            ``defaults.MESH_SURFACE`` for mesh files.
        spacing, seed, tip_radius: the sample's spacing [m] (``None``: automatic), seed, and the
            hand's smallest fingertip radius [m] for the automatic spacing.
        scale: uniform factor applied first (``--object-scale``).

    Raises:
        UnknownObjectError: neither a built-in name nor an existing file.
        InvalidParameterError: a sampled surface of a 2D contour, or bad options.
    """
    scale = _check_scale(scale)
    if isinstance(name_or_path, SurfaceModel):
        return name_or_path if scale == 1.0 else name_or_path.moved(scale=scale)
    import trimesh

    if isinstance(name_or_path, trimesh.Trimesh):  # a mesh the caller already holds
        name = str(name_or_path.metadata.get("name") or name_or_path.metadata.get("file_name") or "mesh")
        return from_trimesh(name_or_path, name=Path(name).stem, strict=strict, surface=surface or "vertices",
                            spacing=spacing, seed=seed, tip_radius=tip_radius, scale=scale)
    key = str(name_or_path)
    options = {"spacing": spacing, "seed": seed, "tip_radius": tip_radius, "scale": scale}
    if key in BUILTIN_OBJECTS:
        obj = BUILTIN_OBJECTS[key]()
        if surface in (None, "vertices"):
            if spacing is not None:
                raise InvalidParameterError("spacing applies to the sampled surface only; drop it or use "
                                            "surface='sampled'")
            return obj if scale == 1.0 else obj.moved(scale=scale)
        if obj.dim == 2:
            raise InvalidParameterError(
                f"'{key}' is a 2D contour: its surface is its vertices; drop surface='{surface}'")
        return from_trimesh(obj.to_trimesh(), name=key, strict=strict, surface=surface, **options)
    path = Path(key)
    if path.is_dir():
        raise MeshLoadError(f"'{key}' is a folder, not a mesh file; give a file in it (.stl, .obj, .ply...)")
    if not path.exists() and (path.suffix or "/" in key or "\\" in key):  # meant as a file
        raise MeshLoadError(f"mesh file '{key}' does not exist; check the path")
    if path.exists():
        return load_mesh(key, strict=strict, surface=defaults.MESH_SURFACE if surface is None else surface, **options)
    raise UnknownObjectError(
        f"unknown object '{key}': use a built-in ({', '.join(BUILTIN_OBJECTS)}) or a mesh file path"
    )
