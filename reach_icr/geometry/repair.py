"""Mesh repair: from a triangle file to a clean, outward, single outer surface.

:func:`clean_mesh` is the one place that decides what of a user's mesh file is kept. In order:

1. **Coordinates.** Non-finite coordinates, no faces or faces that index missing vertices are
   errors (:class:`~reach_icr.errors.MeshLoadError`, ...): nothing sensible can be guessed.
2. **Duplicates.** Exact duplicate vertices (STL files repeat every vertex) are merged into their
   first occurrence.
3. **Degenerate faces** (a repeated vertex, or zero area) are dropped with a warning.
4. **Stray vertices** (vertices no face uses) are dropped with a warning.
5. **Parts.** A mesh made of several bodies (a convex decomposition, an assembly, pieces that
   overlap or touch) is replaced, for sampling and collision, by the outer surface of the union
   of its closed bodies, computed by manifold3d through trimesh. Bodies that stay separate after
   the union must lie within ``PART_GAP_FRACTION`` of the object's size of each other; a body
   farther away is an error that names the gap, unless it is debris (under
   ``DEBRIS_AREA_FRACTION`` of the area), which is dropped with a warning. Open bodies cannot be
   united; they are kept as they are, with a warning.
6. **Orientation.** Faces are wound consistently and outward. A closed body is turned outward by
   its volume sign; an open one (kept with a warning) by the sign of the area-weighted
   ``(face centre - centroid) . normal``.
7. **Scale.** A largest extent over ``SCALE_MAX`` or under ``SCALE_MIN`` is almost always a file in
   the wrong unit; it is kept with a warning that names ``--object-scale``.

The file's own vertices survive in file order (``vertices``, ``source_index``): they are the
points of the ``vertices`` surface, the one the paper reproductions use.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .. import defaults
from ..errors import DegenerateMeshError, MeshLoadError, NonFiniteInputError, ReachICRWarning, SeparatePartsError

__all__ = ["CleanMesh", "clean_mesh", "outward_faces"]


@dataclass(frozen=True, eq=False)
class CleanMesh:
    """A repaired mesh: the file's kept vertices and the outer surface of its parts."""

    vertices: np.ndarray
    """``(V, 3)`` float [m]: the file's vertices that survive, in file order."""
    faces: np.ndarray
    """``(F, 3)`` int: the file's kept faces, indexing ``vertices``, wound outward."""
    source_index: np.ndarray
    """``(V,)`` int: file index of each kept vertex."""
    outer_vertices: np.ndarray
    """``(Vo, 3)`` float [m]: vertices of the outer surface (the union of the parts)."""
    outer_faces: np.ndarray
    """``(Fo, 3)`` int: faces of the outer surface, wound outward. The same arrays as
    ``vertices``/``faces`` when the mesh is one body."""
    n_parts: int
    """Bodies (connected pieces) the file holds after cleaning."""
    united: bool
    """Whether the outer surface is a computed union (several closed bodies)."""
    watertight: bool
    """Whether the outer surface is closed."""

    @property
    def area(self) -> float:
        """Area of the outer surface [m^2]."""
        tri = self.outer_vertices[self.outer_faces]
        return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())


def _validated(vertices, faces, name: str) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces)
    if v.size == 0:
        raise MeshLoadError(
            f"mesh '{name}' has no triangles: the file is not a mesh, or holds only points or lines"
        )
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshLoadError(f"mesh '{name}' vertices must have shape (N, 3), got {v.shape}")
    if not np.all(np.isfinite(v)):
        bad = int(np.argmax(~np.isfinite(v).all(axis=1)))
        raise NonFiniteInputError(f"mesh '{name}' has non-finite coordinates (first at vertex {bad}); fix the file")
    if f.size == 0:
        raise DegenerateMeshError(f"mesh '{name}' has no faces: a point cloud cannot be grasped here")
    f = f.astype(np.int64).reshape(-1, 3)
    if f.min() < 0 or f.max() >= len(v):
        raise MeshLoadError(f"mesh '{name}' has faces that index missing vertices")
    return v, f


def face_cross(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``(F, 3)``: ``np.cross(b - a, c - a)`` of the faces ``f`` of vertices ``v``, the same floats,
    written out per component from the coordinate columns (no ``(F, 3, 3)`` corner array, none of
    ``np.cross``'s axis moves and copies). Sampling's face normals and areas use it too."""
    vx, vy, vz = (np.ascontiguousarray(v[:, k]) for k in range(3))
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    ux, uy, uz = vx[b] - vx[a], vy[b] - vy[a], vz[b] - vz[a]
    wx, wy, wz = vx[c] - vx[a], vy[c] - vy[a], vz[c] - vz[a]
    return np.stack([uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx], axis=1)


def row_norms(x: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(x, axis=1)`` of ``(F, 3)`` rows, the same floats (the squares summed in order)."""
    return np.sqrt(x[:, 0] * x[:, 0] + x[:, 1] * x[:, 1] + x[:, 2] * x[:, 2])


def _face_areas2(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Twice each face's area: ``|np.cross(b - a, c - a)|``, the same floats."""
    return row_norms(face_cross(v, f))


def _drop_degenerate(v: np.ndarray, f: np.ndarray, name: str, unique: np.ndarray | None = None) -> np.ndarray:
    """``f`` less its faces with a repeated vertex or zero area. ``unique``: a mask of ``v``'s rows
    holding every distinct row (the extent is theirs; duplicates change no minimum or maximum)."""
    area2 = _face_areas2(v, f)
    scale = max(float(np.ptp(v if unique is None else v[unique], axis=0).max()), 1e-300)
    degenerate = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2]) | (area2 <= 1e-14 * scale**2)
    if degenerate.all():
        raise DegenerateMeshError(f"every face of mesh '{name}' has zero area; the mesh is flat or collapsed")
    if degenerate.any():
        warnings.warn(f"mesh '{name}': dropped {int(degenerate.sum())} zero-area or repeated-vertex faces",
                      ReachICRWarning, stacklevel=4)
    return f[~degenerate]


def first_duplicates(v: np.ndarray) -> np.ndarray:
    """``(V,)`` int: for each vertex, the first vertex with exactly its coordinates (itself when
    unique). What ``np.unique(v, axis=0, return_index=True, return_inverse=True)`` gives as
    ``first[inverse]``, by one stable lexicographic sort (``np.unique`` on rows sorts a structured
    view: 2.8 s against 0.1 s for 250k vertices); float32 coordinates (STL) sort as two integer
    keys of their bits (0.26 s against 0.39 s for the 1.5M corners of a 498k-face STL)."""
    if len(v) == 0:
        return np.zeros(0, np.int64)
    v32 = v.astype(np.float32)
    new = np.ones(len(v), bool)
    if np.array_equal(v32, v):  # float32 coordinates (an STL file): rows as two integer keys
        bits = (v32 + np.float32(0.0)).view(np.uint32).astype(np.uint64)  # + 0.0: -0.0 is 0.0
        hi, lo = (bits[:, 0] << np.uint64(32)) | bits[:, 1], bits[:, 2]
        order = np.lexsort((lo, hi))  # stable: equal rows keep their file order
        hi, lo = hi[order], lo[order]
        new[1:] = (hi[1:] != hi[:-1]) | (lo[1:] != lo[:-1])
    else:
        order = np.lexsort(v.T[::-1])
        s = v[order]
        new[1:] = np.any(s[1:] != s[:-1], axis=1)
    rep = np.empty(len(v), np.int64)
    rep[order] = order[new][np.cumsum(new) - 1]
    return rep


def _compact(f: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(used vertex indices in order, faces re-indexed over them)``."""
    used = np.flatnonzero(np.bincount(f.ravel(), minlength=n))
    remap = -np.ones(n, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return used, remap[f]


def _face_labels(f: np.ndarray, n: int) -> np.ndarray:
    """Body label of each face (faces sharing a vertex are in one body)."""
    adj = coo_matrix((np.ones(3 * len(f)), (f.ravel(), f[:, [1, 2, 0]].ravel())), shape=(n, n))
    _, labels = connected_components(adj, directed=False)
    _, lab = np.unique(labels[f[:, 0]], return_inverse=True)
    return lab.reshape(-1)


#: Meshes smaller than this across [file units] get their winding and normals computed at unit size.
UNIT_SIZE_BELOW = 1e-3


def unit_size(v: np.ndarray) -> np.ndarray:
    """``v`` moved to its centroid and scaled to a largest extent of 1, when under :data:`UNIT_SIZE_BELOW`.

    trimesh's repairs and normals use absolute tolerances (about 1e-8), which a nanometre-sized mesh
    falls under entirely; winding and normals are invariant to a uniform scale, so compute them here.
    """
    extent = float(np.ptp(v, axis=0).max()) if len(v) else 1.0
    if extent >= UNIT_SIZE_BELOW or extent <= 0:  # plausible sizes keep their own coordinates (bit for bit)
        return v
    return (v - v.mean(axis=0)) / extent


def signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    """Volume enclosed by the faces, positive when they wind outward (the divergence theorem)."""
    tri = v[f]
    return float(np.einsum("ij,ij->", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))) / 6.0


def outward_faces(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, bool]:
    """Faces wound consistently and outward, body by body; and whether the mesh is closed."""
    import trimesh

    v = unit_size(v)
    mesh = trimesh.Trimesh(v, f, process=False, validate=False)
    watertight = bool(mesh.is_watertight)  # edges used twice: the winding does not change it
    trimesh.repair.fix_winding(mesh)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if watertight and signed_volume(v, faces) < 0.0:  # trimesh's fix_inversion, without its full
        faces = np.ascontiguousarray(faces[:, ::-1])  # mass properties (0.75 s on 498k faces)
    if not watertight:  # the volume sign means little on an open mesh: use the centroid test
        labels = _face_labels(faces, len(v))
        tri = v[faces]
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
        cen = tri.mean(axis=1)
        for lab in np.unique(labels):
            sel = labels == lab
            area = 0.5 * np.linalg.norm(nrm[sel], axis=1)
            centroid = (cen[sel] * area[:, None]).sum(axis=0) / area.sum()
            if np.einsum("ij,ij->", cen[sel] - centroid, nrm[sel]) < 0:
                faces[sel] = faces[sel][:, ::-1]
    return faces, watertight


def _gaps(parts: list) -> np.ndarray:
    """Smallest distance between every two parts [m], from dense surface samples."""
    import trimesh
    from scipy.spatial import cKDTree

    k = len(parts)
    ext = max(float(np.ptp(np.vstack([p.vertices for p in parts]), axis=0).max()), 1e-300)
    clouds = []
    for i, p in enumerate(parts):
        n = int(min(20000, max(200, p.area / (0.005 * ext) ** 2)))
        pts, _ = trimesh.sample.sample_surface(p, n, seed=i)
        clouds.append(np.vstack([p.vertices, pts]))
    trees = [cKDTree(c) for c in clouds]
    gap = np.zeros((k, k))
    for i in range(k):
        for j in range(i + 1, k):
            gap[i, j] = gap[j, i] = float(trees[j].query(clouds[i], k=1)[0].min())
    return gap


def _union(v: np.ndarray, f: np.ndarray, labels: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray, bool]:
    """Outer surface of the parts: closed bodies united by manifold3d, open ones appended."""
    import trimesh

    closed, open_ = [], []
    for lab in np.unique(labels):
        used, fl = _compact(f[labels == lab], len(v))
        part = trimesh.Trimesh(v[used], fl, process=False)
        (closed if part.is_watertight and part.is_volume else open_).append(part)
    if open_:
        warnings.warn(f"mesh '{name}': {len(open_)} of {len(open_) + len(closed)} parts are open; they cannot be "
                      "united with the others and are kept as they are", ReachICRWarning, stacklevel=4)
    pieces = list(open_)
    united = False
    if len(closed) > 1:
        try:
            u = trimesh.boolean.union(closed, engine="manifold")
        except Exception as exc:  # manifold3d missing or refused: keep the parts, say so
            raise MeshLoadError(f"mesh '{name}' has {len(closed)} overlapping parts and their union failed ({exc}); "
                                "install manifold3d (pip install manifold3d) or merge the parts") from None
        pieces.append(u)
        united = True
    else:
        pieces.extend(closed)
    mesh = trimesh.util.concatenate(pieces) if len(pieces) > 1 else pieces[0]
    mesh.merge_vertices()
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64), united


def _separate(v: np.ndarray, f: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Drop far debris; raise when substantial parts are far apart (see the module notes)."""
    import trimesh

    labels = _face_labels(f, len(v))
    if labels.max() == 0:
        return v, f
    parts = [trimesh.Trimesh(*_sub(v, f[labels == lab]), process=False) for lab in range(labels.max() + 1)]
    area = np.array([p.area for p in parts])
    ext = float(np.ptp(v, axis=0).max())
    tol = defaults.PART_GAP_FRACTION * ext
    near = _gaps(parts) <= tol
    n_groups, group = connected_components(coo_matrix(near), directed=False)
    if n_groups == 1:
        return v, f
    g_area = np.bincount(group, weights=area)
    main = int(np.argmax(g_area))
    debris = (g_area < defaults.DEBRIS_AREA_FRACTION * area.sum()) & (np.arange(n_groups) != main)
    big = [g for g in range(n_groups) if g != main and not debris[g]]
    if big:
        gap = _gaps([parts[int(np.flatnonzero(group == g)[0])] for g in (main, big[0])])[0, 1]
        raise SeparatePartsError(
            f"mesh '{name}' holds {n_groups} separate objects: a part of {100 * g_area[big[0]] / area.sum():.0f}% of "
            f"the area is {1000 * gap:.1f} mm from the rest (parts farther apart than "
            f"{100 * defaults.PART_GAP_FRACTION:.0f}% of the {1000 * ext:.0f} mm object cannot be held as one); "
            "split the file into one object per file")
    keep = np.isin(labels, np.flatnonzero(group == main))
    share = 100 * g_area[debris].sum() / area.sum()
    warnings.warn(f"mesh '{name}' splits into {len(parts)} bodies; dropped {int(debris.sum())} small far-off piece(s) "
                  f"({int((~keep).sum())} of {len(f)} faces, {share:.2f}% of the area)", ReachICRWarning, stacklevel=4)
    return _sub(v, f[keep])


def _sub(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    used, fl = _compact(f, len(v))
    return v[used], fl


def _check_scale(v: np.ndarray, name: str) -> None:
    ext = float(np.ptp(v, axis=0).max())
    if defaults.SCALE_MIN <= ext <= defaults.SCALE_MAX:
        return
    warnings.warn(
        f"mesh '{name}' is {1000 * ext:.4g} mm across, outside the {1000 * defaults.SCALE_MIN:.0f} mm to "
        f"{defaults.SCALE_MAX:.0f} m of a graspable object: if the file is not in metres, pass --object-scale "
        f"(object_scale=...) with its unit in metres, {_scale_hint(ext)}",
        ReachICRWarning, stacklevel=4)


def _scale_hint(extent: float) -> str:
    """The likely ``--object-scale`` for a mesh ``extent`` [file units] across, as advice."""
    if extent > defaults.SCALE_MAX and extent < 2000 * defaults.SCALE_MAX:
        return "e.g. 0.001 for a file in millimetres"
    return f"e.g. {0.1 / extent:.2g} makes it 10 cm across" if extent > 0 else "e.g. 1"


def clean_mesh(vertices, faces, name: str = "mesh", scale: float = 1.0) -> CleanMesh:
    """Repair a triangle mesh as described in the module notes.

    Args:
        vertices: ``(V, 3)`` vertex coordinates in the file's unit.
        faces: ``(F, 3)`` vertex indices.
        name: object name, for messages.
        scale: uniform factor applied first (e.g. 0.001 for a file in millimetres).

    Returns:
        A :class:`CleanMesh`.

    Raises:
        MeshLoadError, NonFiniteInputError, DegenerateMeshError: unusable input (see the notes).
        SeparatePartsError: substantial parts lie far apart.
    """
    v, f = _validated(vertices, faces, name)
    v = v * float(scale)
    n_file = len(v)
    referenced = np.zeros(n_file, bool)
    referenced[f.ravel()] = True
    rep = first_duplicates(v)
    f = rep[f]  # exact duplicates -> first occurrence
    f = _drop_degenerate(v, f, name, unique=rep == np.arange(len(v)))
    stray = int((~referenced).sum())
    if stray:
        warnings.warn(f"mesh '{name}': dropped {stray} stray vertices that no face uses", ReachICRWarning,
                      stacklevel=3)
    used, fc = _compact(f, n_file)
    kept = v[used]
    _check_scale(kept, name)
    labels = _face_labels(fc, len(kept))
    n_parts = int(labels.max()) + 1
    if n_parts == 1:
        fc, watertight = outward_faces(kept, fc)
        return CleanMesh(kept, fc, used, kept, fc, 1, False, watertight)
    ov, of, united = _union(kept, fc, labels, name)
    ov, of = _separate(ov, of, name)
    of, watertight = outward_faces(ov, of)
    fc, _ = outward_faces(kept, fc)
    return CleanMesh(kept, fc, used, ov, of, n_parts, united, watertight)
