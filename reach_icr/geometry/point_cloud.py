"""Point clouds as objects: ``(points, normals)`` arrays a depth camera or a scan gives.

:func:`from_point_cloud` turns an oriented cloud into a :class:`~reach_icr.geometry.objects.SurfaceModel`
whose points are the cloud's own points, in the caller's order (point ``i`` is row ``i``), so
regions and contacts index the cloud directly. What the rest of the library needs and a mesh
would give is made here:

Neighbour graph
    the ``k`` nearest neighbours of each point (``defaults.CLOUD_NEIGHBOURS``, SciPy's
    ``cKDTree``), made symmetric; an edge whose normals differ by more than
    ``defaults.SURFACE_MAX_NORMAL_ANGLE_DEG`` is dropped, so the two faces of a thin wall are not
    neighbours. Region growth and the geodesic tolerance walk this graph.
Collision mesh
    a closed mesh reconstructed from the cloud with **manifold3d**'s ``Manifold.level_set``
    (marching tetrahedra on a body-centred grid, always a manifold) of the oriented points'
    signed distance of Hoppe et al. (1992): at ``x``, the mean over the ``k`` nearest points of
    ``n_i . (x - p_i)``, negative inside. The grid spans the cloud's box padded by two edges,
    so an open (partial) cloud is closed by that box. The hand's collision checks
    (:mod:`reach_icr.hand.collision`) run against this mesh (``SurfaceModel.mesh_vertices``,
    ``mesh_faces``) exactly as against a file's mesh.
Areas and centre
    each reconstructed triangle's area goes to the cloud point nearest its centroid (triangles
    farther than two edges from every point, the box's closing faces, count for none); the
    torque reference is the reconstruction's centre of mass.

Why a reconstructed mesh and not an FCL octree: python-fcl's ``OcTree`` is built from an OctoMap
binary stream (no OctoMap binding is a dependency here), it marks only the occupied cells next to
the points, so a link wholly inside the object is not seen (our penetration test needs a closed
surface or a signed distance), and its cells inflate the surface by half a cell, which changes the
penetration tolerances. manifold3d is already a dependency (mesh booleans, :mod:`.repair`) and
gives a closed mesh that the existing FCL BVH path and signed-distance test use unchanged.

A partial cloud (one view) is graspable, but what is certified changes: docs/point-clouds.md.
:attr:`CloudSurface.coverage` says how much of the reconstruction lies near the data.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .. import defaults
from ..errors import DegenerateMeshError, InvalidParameterError, NonFiniteInputError, ReachICRWarning
from .surface_model import SurfaceModel, csr_from_edges, frozen_array, tangents_3d

__all__ = ["CLOUD_SUFFIXES", "CloudSurface", "from_point_cloud", "knn_graph", "read_cloud_file", "reconstruct_surface"]

#: Files read as oriented point clouds when they hold points with normals and no faces: a PLY with
#: ``nx, ny, nz`` vertex properties, or text with six columns ``x y z nx ny nz`` per line.
CLOUD_SUFFIXES = (".ply", ".xyz", ".xyzn")


@dataclass(frozen=True, eq=False)
class CloudSurface:
    """The closed mesh reconstructed from an oriented cloud (:func:`reconstruct_surface`)."""

    vertices: np.ndarray
    """``(V, 3)`` float [m]: mesh vertices, cloud frame."""
    faces: np.ndarray
    """``(F, 3)`` int: triangles (outward), a closed 2-manifold."""
    edge: float
    """Grid edge of the level set [m] (the mesh's resolution)."""
    coverage: float
    """Fraction of the mesh's area within two edges of a cloud point [-]: 1 for a cloud that
    covers the whole object, less where the grid box closed a partial cloud."""


def _check_cloud(points, normals) -> tuple[np.ndarray, np.ndarray]:
    """``(N, 3)`` points and unit normals, checked.

    Raises:
        InvalidParameterError: wrong shapes, too few points, zero normals.
        NonFiniteInputError: NaN or infinite values.
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
        raise InvalidParameterError(
            f"a point cloud is (points, normals), two (N, 3) arrays; got shapes {p.shape} and {n.shape}")
    if len(p) < 8:
        raise InvalidParameterError(f"a point cloud needs at least 8 points, got {len(p)}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
        raise NonFiniteInputError("the point cloud has NaN or infinite points or normals; drop those rows")
    length = np.linalg.norm(n, axis=1)
    if np.any(length < 1e-12):
        raise InvalidParameterError(
            f"{int(np.sum(length < 1e-12))} normals of the point cloud are zero; estimate normals first "
            "(e.g. Open3D's estimate_normals) or drop those points")
    return p, n / length[:, None]


def knn_graph(points: np.ndarray, normals: np.ndarray, k: int = defaults.CLOUD_NEIGHBOURS) -> tuple:
    """Symmetric ``k``-nearest-neighbour graph of a cloud as CSR ``(indptr, indices)``.

    Edges joining normals more than ``defaults.SURFACE_MAX_NORMAL_ANGLE_DEG`` apart are dropped.
    """
    k = min(int(k), len(points) - 1)
    _, nn = cKDTree(points).query(points, k=k + 1)
    rows = np.repeat(np.arange(len(points)), k)
    cols = nn[:, 1:].reshape(-1)
    pairs = np.unique(np.sort(np.column_stack([rows, cols]), axis=1), axis=0)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    cos_max = math.cos(math.radians(defaults.SURFACE_MAX_NORMAL_ANGLE_DEG))
    keep = np.einsum("ij,ij->i", normals[pairs[:, 0]], normals[pairs[:, 1]]) >= cos_max
    return csr_from_edges(len(points), pairs[keep])


def _auto_edge(points: np.ndarray, tree: cKDTree) -> float:
    """Level-set edge: twice the median nearest-neighbour distance, raised until the grid has at
    most ``defaults.CLOUD_MAX_GRID_NODES`` nodes."""
    d, _ = tree.query(points, k=2)
    edge = 2.0 * float(np.median(d[:, 1]))
    extent = np.ptp(points, axis=0)
    while np.prod(np.ceil(extent / edge) + 5) > defaults.CLOUD_MAX_GRID_NODES:
        edge *= 1.25
    return edge


def _signed_distance_grid(points, normals, tree, lo, shape, edge) -> np.ndarray:
    """Hoppe's signed distance (positive inside, manifold3d's sign) at the grid nodes."""
    axes = [lo[a] + edge * np.arange(shape[a]) for a in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    k = min(defaults.CLOUD_SDF_NEIGHBOURS, len(points))
    _, nn = tree.query(X, k=k)
    nn = nn.reshape(len(X), k)
    plane = np.einsum("mkj,mkj->mk", X[:, None, :] - points[nn], normals[nn])
    return (-plane.mean(axis=1)).reshape(shape)


def _trilinear(grid: np.ndarray, lo: np.ndarray, edge: float):
    """``f(x, y, z)``: trilinear interpolation of ``grid`` (pure Python: manifold3d calls it per node)."""
    values = grid.tolist()
    x0, y0, z0 = (float(c) for c in lo)
    inv = 1.0 / edge
    nx, ny, nz = (s - 2 for s in grid.shape)

    def f(x: float, y: float, z: float) -> float:
        fx, fy, fz = (x - x0) * inv, (y - y0) * inv, (z - z0) * inv
        i, j, k = min(max(int(fx), 0), nx), min(max(int(fy), 0), ny), min(max(int(fz), 0), nz)
        u, v, w = fx - i, fy - j, fz - k
        a0, a1, b0, b1 = values[i][j], values[i][j + 1], values[i + 1][j], values[i + 1][j + 1]
        c00 = a0[k] + (a0[k + 1] - a0[k]) * w
        c01 = a1[k] + (a1[k + 1] - a1[k]) * w
        c10 = b0[k] + (b0[k + 1] - b0[k]) * w
        c11 = b1[k] + (b1[k + 1] - b1[k]) * w
        return (c00 + (c01 - c00) * v) * (1 - u) + (c10 + (c11 - c10) * v) * u

    return f


def reconstruct_surface(points, normals, edge: float | None = None) -> CloudSurface:
    """A closed mesh through an oriented cloud (module notes), with manifold3d's level set.

    Args:
        points, normals: ``(N, 3)`` [m] and outward unit normals.
        edge: grid edge [m]; ``None``: automatic (twice the median point spacing).

    Raises:
        DegenerateMeshError: the level set is empty (normals pointing inwards, or a flat cloud).
    """
    import manifold3d

    p, n = _check_cloud(points, normals)
    tree = cKDTree(p)
    edge = _auto_edge(p, tree) if edge is None else float(edge)
    if not (math.isfinite(edge) and edge > 0):
        raise InvalidParameterError(f"the reconstruction edge must be a positive length [m], got {edge}")
    lo, hi = p.min(axis=0) - 2 * edge, p.max(axis=0) + 2 * edge
    shape = tuple(int(s) for s in np.ceil((hi - lo) / edge).astype(int) + 2)
    grid = _signed_distance_grid(p, n, tree, lo, shape, edge)
    solid = manifold3d.Manifold.level_set(_trilinear(grid, lo, edge), [*lo, *hi], edge)
    mesh = solid.to_mesh()
    v = np.asarray(mesh.vert_properties, dtype=float)[:, :3]
    f = np.asarray(mesh.tri_verts, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        raise DegenerateMeshError(
            "the point cloud encloses no volume: check that its normals point outwards (flip them with "
            "normals = -normals) and that it is not a single flat patch thinner than the grid")
    near = _face_owner(v, f, tree, edge)[1]
    area = _face_areas(v, f)
    return CloudSurface(vertices=v, faces=f, edge=edge, coverage=float(area[near].sum() / area.sum()))


def _face_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)


def _face_owner(v, f, tree, edge) -> tuple[np.ndarray, np.ndarray]:
    """Nearest cloud point of each face centroid, and whether it is within two edges."""
    d, owner = tree.query(v[f].mean(axis=1))
    return owner, d <= 2.0 * edge


def _inward_check(p: np.ndarray, n: np.ndarray) -> None:
    """Refuse a cloud whose normals mostly point towards its centroid (inward normals)."""
    outward = np.einsum("ij,ij->i", p - p.mean(axis=0), n)
    if np.mean(outward < 0) > 0.8:
        raise InvalidParameterError(
            f"{100 * np.mean(outward < 0):.0f}% of the cloud's normals point towards its centroid: normals "
            "must point out of the object; flip them (normals = -normals)")


def from_point_cloud(points, normals, name: str = "cloud", k: int = defaults.CLOUD_NEIGHBOURS,
                     edge: float | None = None):
    """A :class:`~reach_icr.geometry.objects.SurfaceModel` of an oriented point cloud.

    Args:
        points: ``(N, 3)`` float [m]: surface points, object frame.
        normals: ``(N, 3)`` float: outward normals (normalised here).
        name: object name.
        k: neighbours per point in the neighbour graph.
        edge: grid edge of the collision mesh [m] (``None``: automatic).

    Returns:
        A model with ``surface == "cloud"``: point ``i`` is ``points[i]``, the reconstruction in
        ``mesh_vertices``/``mesh_faces``; ``watertight`` is whether the cloud covers the
        reconstruction (coverage >= ``defaults.CLOUD_FULL_COVERAGE``), else a warning says what
        a partial cloud means.

    Raises:
        InvalidParameterError, NonFiniteInputError: a malformed cloud (message says which).
        DegenerateMeshError: no volume can be reconstructed.
    """
    p, n = _check_cloud(points, normals)
    _inward_check(p, n)
    if int(k) < 3:
        raise InvalidParameterError(f"k (neighbours per cloud point) must be at least 3, got {k}")
    rec = reconstruct_surface(p, n, edge)
    tree = cKDTree(p)
    owner, near = _face_owner(rec.vertices, rec.faces, tree, rec.edge)
    area = np.bincount(owner[near], weights=_face_areas(rec.vertices, rec.faces)[near], minlength=len(p))
    import trimesh

    center = np.asarray(trimesh.Trimesh(rec.vertices, rec.faces, process=False).center_mass, dtype=float)
    closed = rec.coverage >= defaults.CLOUD_FULL_COVERAGE
    if not closed:
        warnings.warn(
            f"point cloud '{name}' covers {100 * rec.coverage:.0f}% of its reconstructed surface: a partial "
            "cloud; the hand's collisions are checked only against what was seen and the torque centre is "
            "estimated (docs/point-clouds.md)", ReachICRWarning, stacklevel=3)
    indptr, indices = knn_graph(p, n, k)
    return SurfaceModel(
        name=str(name), points=frozen_array(p), normals=frozen_array(n), tangents=frozen_array(tangents_3d(n)),
        neighbor_indptr=indptr, neighbor_indices=indices, center=frozen_array(center),
        rho=float(np.max(np.linalg.norm(p - center, axis=1))), faces=None, watertight=bool(closed),
        source_index=None, point_area=frozen_array(area), surface="cloud", spacing=None,
        mesh_vertices=frozen_array(rec.vertices), mesh_faces=frozen_array(rec.faces),
    )


def read_cloud_file(path) -> tuple[np.ndarray, np.ndarray] | None:
    """``(points, normals)`` of a point-cloud file, or ``None`` when the file is not one (a mesh).

    A ``.ply`` counts when it has no faces; its vertices need ``nx, ny, nz`` properties. A ``.xyz``
    or ``.xyzn`` file holds ``x y z nx ny nz`` per line (whitespace or commas).

    Raises:
        InvalidParameterError: a cloud without normals (estimate them first).
    """
    from pathlib import Path

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        return None
    if suffix != ".ply":
        table = np.loadtxt(p, delimiter="," if b"," in p.read_bytes()[:4096] else None, ndmin=2)
        if table.shape[1] < 6:
            raise InvalidParameterError(f"point cloud '{p}' has {table.shape[1]} columns; give x y z nx ny nz per line")
        return table[:, :3], table[:, 3:6]
    import trimesh

    try:
        loaded = trimesh.load(str(p), process=False)
    except Exception:  # not readable as a cloud: let the mesh loader report it
        return None
    if not isinstance(loaded, trimesh.PointCloud):
        return None
    vertex = loaded.metadata.get("_ply_raw", {}).get("vertex", {}).get("data", {})
    if not all(k in vertex for k in ("nx", "ny", "nz")):
        raise InvalidParameterError(
            f"'{p}' is a point cloud without normals (no nx, ny, nz vertex properties): estimate outward "
            "normals first (e.g. Open3D's estimate_normals and orient_normals_consistent_tangent_plane)")
    normals = np.column_stack([np.asarray(vertex[k], dtype=float) for k in ("nx", "ny", "nz")])
    return np.asarray(loaded.vertices, dtype=float), normals
