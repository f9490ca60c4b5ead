"""The surface model: the only thing the rest of the library knows about an object.

A :class:`SurfaceModel` holds points with outward unit normals, a tangent frame per point, a
neighbour graph, a centre and a characteristic length ``rho``. Point indices are the public
identity of contact points. Build one with :func:`~reach_icr.geometry.objects.get_object`,
:func:`~reach_icr.geometry.objects.load_mesh` or the built-in shapes of
:mod:`reach_icr.geometry.shapes`; :func:`csr_from_edges`, :func:`tangents_3d` and
:func:`frozen_array` are the builders' helpers.
"""

from __future__ import annotations

# trimesh is imported where a mesh is built, not here: it is a heavy import (about 0.5 s) that
# the planar contours and ``reach-icr --version`` never need.
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.sparse import coo_matrix

from ..errors import GraspIndexError, InvalidParameterError

__all__ = ["SurfaceModel", "csr_from_edges", "frozen_array", "tangents_3d"]


def frozen_array(a: np.ndarray) -> np.ndarray:
    """A contiguous read-only copy (or view) of ``a``."""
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

        mesh_v = None if self.mesh_vertices is None else frozen_array(scale * self.mesh_vertices @ R.T + t)
        return replace(
            self,
            points=frozen_array(scale * self.points @ R.T + t),
            normals=frozen_array(self.normals @ R.T),
            tangents=frozen_array(self.tangents @ R.T),
            center=frozen_array(scale * (R @ self.center) + t),
            rho=float(scale * self.rho),
            point_area=None if self.point_area is None else frozen_array(self.point_area * scale ** (d - 1)),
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
def csr_from_edges(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Symmetric neighbour graph of ``n`` points from ``(m, 2)`` edges, as CSR ``(indptr, indices)``."""
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    edges = edges[edges[:, 0] != edges[:, 1]]
    both = np.vstack([edges, edges[:, ::-1]])
    m = coo_matrix((np.ones(len(both), dtype=np.int8), (both[:, 0], both[:, 1])), shape=(n, n))
    m = m.tocsr()
    m.sum_duplicates()
    m.sort_indices()
    return frozen_array(m.indptr.astype(np.int64)), frozen_array(m.indices.astype(np.int64))


def tangents_3d(normals: np.ndarray) -> np.ndarray:
    """A deterministic unit tangent per normal: cross with the axis least aligned to it."""
    axis = np.zeros_like(normals)
    axis[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    t = np.cross(normals, axis)
    return t / np.linalg.norm(t, axis=1, keepdims=True)
