"""A surface model that does not depend on the mesh's tessellation: blue-noise samples and a graph.

Sample
------
:func:`sample_surface` draws a uniform pool of ``SURFACE_POOL_DENSITY`` points per ``spacing^2``
of area (faces chosen by area, barycentric coordinates by the square-root rule, one seeded
generator), then keeps a *maximal Poisson-disk* subset: visiting the pool in its random order,
a point is kept unless a kept point lies closer than ``spacing`` on the same side of the surface
(same connected piece, normals within ``SURFACE_MAX_NORMAL_ANGLE_DEG``). The greedy choice is
computed in parallel rounds (a point is kept once no undecided conflicting point precedes it),
which gives exactly the sequential result. So:

- no two samples are closer than ``spacing`` (on one side of a wall), and every pool point, hence
  (up to the pool's gaps) every surface point, lies within ``spacing`` of a sample;
- the sample depends on the surface and the seed only: a finer tessellation of the same surface
  changes the sample no more than another seed does;
- each sample's normal is the normal of the face it lies on; each sample stands for the area of
  the pool points nearest to it (a Monte Carlo restricted Voronoi cell), so areas sum to the
  mesh's area.

Neighbour graph
---------------
Candidate neighbours are the sample pairs closer than ``SURFACE_GRAPH_RADIUS`` spacings (a
KD-tree). A pair is kept when both samples lie on the same connected piece of the mesh and their
normals differ by at most ``SURFACE_MAX_NORMAL_ANGLE_DEG``; a pair that is not plainly a pair of
neighbours on a gently curved patch (normals, or the chord and a tangent plane, more than
``SURFACE_PLAIN_ANGLE_DEG`` apart: edges, creases, crevices) is kept only when the surface joins
its ends by a path at most ``SURFACE_DETOUR`` times the chord. That path is a shortest path on
the dense candidate pool's own graph (pool points closer than ``SURFACE_POOL_GRAPH_RADIUS``
spacings, same side), a faithful stand-in for the surface's geodesics. Why this is enough:

- *Connected on each connected surface.* Every surface point is within about one spacing of a
  sample, so the samples' restricted Delaunay edges are shorter than about two spacings: the
  candidate graph contains them. Across a box's edge the surface path is at most 1.42 times the
  chord, within the detour. Should a piece still fall apart, the shortest removed pairs join its
  components again (a spanning forest, Kruskal order), so the graph is connected on every
  connected piece.
- *Never across a thin wall.* The two faces of a wall (a 2 mm plate, a mug's side) have opposite
  normals (180 degrees apart): no candidate pair between them survives. Where a wall meets
  another part (a handle fused to a mug's side) the normals can agree, but the surface path from
  the wall's inner side to the handle goes over the rim: far longer than the detour. The pool
  graph itself cannot cross a wall thicker than its ``SURFACE_POOL_GRAPH_RADIUS`` spacings
  (about 2 mm at the default spacing), nor a thinner one with opposite normals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .. import defaults
from ..errors import InvalidParameterError
from .repair import face_cross, row_norms
from .surface_model import csr_from_edges

__all__ = ["SurfaceSample", "auto_spacing", "face_components", "sample_surface", "smooth_normals", "surface_graph"]

#: Samples per (area / spacing^2) of the maximal Poisson-disk sample drawn from the pool
#: (measured: 0.575-0.578 on a sphere, a box and a plate; used to choose an automatic spacing).
_MPS_DENSITY = 0.58
#: Points of the area pool per point of the sampling pool (areas are pool counts; more points,
#: less noise: about 45 per sample gives a relative error of about 15% per sample).
_AREA_POOL_FACTOR = 3


@dataclass(frozen=True, eq=False)
class SurfaceSample:
    """A blue-noise sample of a triangle mesh's surface with its neighbour graph."""

    points: np.ndarray
    """``(N, 3)`` float [m]: sample positions, on the mesh's faces."""
    normals: np.ndarray
    """``(N, 3)`` float [-]: outward unit normals, interpolated over each sample's face with
    sharp edges kept (:func:`smooth_normals`)."""
    face_index: np.ndarray
    """``(N,)`` int: the mesh face each sample lies on."""
    point_area: np.ndarray
    """``(N,)`` float [m^2]: surface area each sample stands for (sums to the mesh's area)."""
    neighbor_indptr: np.ndarray
    """``(N + 1,)`` int: CSR row pointers of the neighbour graph."""
    neighbor_indices: np.ndarray
    """``(E,)`` int: CSR columns of the neighbour graph (symmetric, no self loops)."""
    spacing: float
    """Smallest distance between two samples on one side of the surface [m]."""
    seed: int
    """Seed of the pool."""

    @property
    def n_points(self) -> int:
        """Number of samples ``N``."""
        return len(self.points)


def face_components(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """``(F,)`` int: connected piece of each face (faces sharing a vertex are in one piece)."""
    f = np.asarray(faces, np.int64)
    adj = coo_matrix((np.ones(3 * len(f)), (f.ravel(), f[:, [1, 2, 0]].ravel())), shape=(n_vertices, n_vertices))
    _, labels = connected_components(adj, directed=False)
    _, lab = np.unique(labels[f[:, 0]], return_inverse=True)
    return lab.reshape(-1)


def auto_spacing(area: float, tip_radius: float | None = None) -> float:
    """The default spacing [m] for a surface of ``area`` [m^2].

    About ``SURFACE_TARGET_POINTS`` samples; when the fingertip radius is known, no coarser
    than ``SURFACE_TIP_SPACING_FRACTION`` of it, unless that gives more than
    ``SURFACE_MAX_AUTO_POINTS`` samples.
    """
    area = float(area)
    if not (math.isfinite(area) and area > 0):
        raise InvalidParameterError(f"surface area must be positive, got {area}")
    r = math.sqrt(_MPS_DENSITY * area / defaults.SURFACE_TARGET_POINTS)
    if tip_radius is not None and tip_radius > 0:
        r = min(r, defaults.SURFACE_TIP_SPACING_FRACTION * float(tip_radius))
        r = max(r, math.sqrt(_MPS_DENSITY * area / defaults.SURFACE_MAX_AUTO_POINTS))
    return r


def _pool(tri: np.ndarray, count: int, rng, area2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``count`` uniform points on the triangles ``tri (F, 3, 3)`` of doubled areas ``area2 (F,)``:
    ``(points, face, bary (count, 3))``."""
    cdf = np.cumsum(area2)
    face = np.minimum(np.searchsorted(cdf, rng.random(count) * cdf[-1], side="right"), len(tri) - 1)
    su = np.sqrt(rng.random(count))
    w = rng.random(count)
    bary = np.column_stack([1 - su, su * (1 - w), su * w])
    return np.einsum("pk,pkj->pj", bary, tri[face]), face, bary


def _corner_angles(tri: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """[rad]: the angle of triangle ``corner // 3`` at its corner ``corner % 3``."""
    t, k = tri[corner // 3], corner % 3
    rows = np.arange(len(corner))
    p0, p1, p2 = t[rows, k], t[rows, (k + 1) % 3], t[rows, (k + 2) % 3]
    e1, e2 = p1 - p0, p2 - p0
    cos = np.einsum("ij,ij->i", e1, e2) / np.maximum(np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1), 1e-300)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def smooth_normals(faces: np.ndarray, tri: np.ndarray, face_normals: np.ndarray, face: np.ndarray,
                   bary: np.ndarray) -> np.ndarray:
    """Normals of points on a mesh, interpolated over their faces, with sharp edges kept sharp.

    Each corner of a point's face takes the angle-weighted mean normal of the faces around that
    vertex whose normal is within ``SURFACE_CREASE_ANGLE_DEG`` of the point's face (so a cube's
    faces stay flat and a tessellated sphere's normals are radial); the point's normal is the
    barycentric mix of its three corners'.

    Args:
        faces: ``(F, 3)`` int; tri: ``(F, 3, 3)`` [m] their corners; face_normals: ``(F, 3)``.
        face: ``(P,)`` int face of each point; bary: ``(P, 3)`` its barycentric coordinates.

    Returns:
        ``(P, 3)`` unit normals.
    """
    from ..icr.regions import gather_neighbors  # lazy: icr builds on geometry (cycle)

    corners = faces.ravel()
    order = np.argsort(corners, kind="stable")  # corner ids grouped by vertex
    indptr = np.concatenate([[0], np.cumsum(np.bincount(corners, minlength=int(corners.max()) + 1))])
    cos_max = np.cos(np.radians(defaults.SURFACE_CREASE_ANGLE_DEG))
    uface, inv = np.unique(face, return_inverse=True)
    corner_n = np.zeros((len(uface), 3, 3))
    for k in range(3):
        verts = faces[uface, k]
        counts = indptr[verts + 1] - indptr[verts]
        around = order[gather_neighbors(indptr, np.arange(len(corners)), verts)]  # incident corner ids
        owner = np.repeat(np.arange(len(uface)), counts)
        g = around // 3
        smooth = np.einsum("ij,ij->i", face_normals[g], face_normals[uface[owner]]) >= cos_max
        w = _corner_angles(tri, around) * smooth
        acc = np.zeros((len(uface), 3))
        np.add.at(acc, owner, w[:, None] * face_normals[g])
        corner_n[:, k] = acc
    n = np.einsum("pk,pkj->pj", bary, corner_n[inv.reshape(-1)])
    norm = np.linalg.norm(n, axis=1)
    bad = norm < 1e-12
    n[bad] = face_normals[face[bad]]
    return n / np.where(bad, 1.0, norm)[:, None]


def _same_side(pairs: np.ndarray, normals: np.ndarray, comp: np.ndarray) -> np.ndarray:
    """Pairs on the same piece whose normals are within the wall angle."""
    cos_max = math.cos(math.radians(defaults.SURFACE_MAX_NORMAL_ANGLE_DEG))
    i, j = pairs[:, 0], pairs[:, 1]
    return (comp[i] == comp[j]) & (np.einsum("ij,ij->i", normals[i], normals[j]) >= cos_max)


def _greedy_independent(n: int, pairs: np.ndarray) -> np.ndarray:
    """Lexicographically first maximal independent set of a graph (``pairs`` with i < j).

    Parallel rounds: an undecided point with no undecided conflict before it is kept, and its
    conflicts are dropped. This is exactly the sequential greedy result in index order.
    """
    state = np.zeros(n, np.int8)  # 0 undecided, 1 kept, -1 dropped
    i, j = pairs[:, 0], pairs[:, 1]
    while True:
        undecided = state == 0
        if not undecided.any():
            return state == 1
        blocked = np.zeros(n, bool)
        blocked[j] = True  # every remaining edge has both ends undecided
        roots = undecided & ~blocked
        state[roots] = 1
        dropped = np.zeros(n, bool)
        dropped[j[roots[i]]] = True
        dropped[i[roots[j]]] = True
        state[dropped & (state == 0)] = -1
        live = (state[i] == 0) & (state[j] == 0)
        i, j = i[live], j[live]


def _questionable(pairs: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Pairs that are not plainly neighbours on a gently curved patch: their normals, or the chord
    and either normal's tangent plane, differ by more than ``SURFACE_PLAIN_ANGLE_DEG``."""
    i, j = pairs[:, 0], pairs[:, 1]
    u = points[j] - points[i]
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    c = math.cos(math.radians(defaults.SURFACE_PLAIN_ANGLE_DEG))
    s = math.sin(math.radians(defaults.SURFACE_PLAIN_ANGLE_DEG))
    tilt = np.maximum(np.abs(np.einsum("ij,ij->i", u, normals[i])), np.abs(np.einsum("ij,ij->i", u, normals[j])))
    return (np.einsum("ij,ij->i", normals[i], normals[j]) < c) | (tilt > s)


def _short_on_surface(pairs: np.ndarray, length: np.ndarray, pool, pool_graph, pool_index: np.ndarray) -> np.ndarray:
    """Whether each pair is joined on the surface by a path at most ``SURFACE_DETOUR`` times its
    chord: shortest paths on the pool's own short-range graph (Dijkstra).

    Sources are taken in spatial chunks; each chunk runs on the subgraph of the pool points
    within the search limit of its sources, which holds every path short enough to count.
    """
    from scipy.sparse.csgraph import dijkstra

    ok = np.zeros(len(pairs), bool)
    if not len(pairs):
        return ok
    src, dst = pool_index[pairs[:, 0]], pool_index[pairs[:, 1]]
    limit = defaults.SURFACE_DETOUR * length
    order = np.lexsort(np.round(pool[src] / max(float(limit.max()), 1e-300)).T[::-1])  # spatial buckets
    tree = cKDTree(pool)
    for s0 in range(0, len(order), 512):
        sel = order[s0 : s0 + 512]
        lim = float(limit[sel].max())
        near = tree.query_ball_point(pool[np.unique(src[sel])], lim, return_sorted=False)
        nodes = np.unique(np.concatenate([np.asarray(x, np.int64) for x in near]))
        local = np.full(len(pool), -1, np.int64)
        local[nodes] = np.arange(len(nodes))
        sources, row = np.unique(local[src[sel]], return_inverse=True)
        dist = dijkstra(pool_graph[nodes][:, nodes], directed=False, indices=sources, limit=lim)
        target = local[dst[sel]]
        d = np.where(target >= 0, dist[row.reshape(-1), np.maximum(target, 0)], np.inf)
        ok[sel] = d <= limit[sel]
    return ok


def surface_graph(points: np.ndarray, normals: np.ndarray, comp: np.ndarray, spacing: float,
                  pool=None, pool_graph=None, pool_index=None):
    """The neighbour graph of a sample (see the module notes): ``(indptr, indices)``.

    Args:
        points, normals: ``(N, 3)`` samples and their unit normals.
        comp: ``(N,)`` connected piece of the mesh of each sample.
        spacing: the sample's spacing [m].
        pool: optional ``(M, 3)`` dense pool of surface points, with
        pool_graph: its ``(M, M)`` sparse short-range graph (edge weights [m]), and
        pool_index: ``(N,)`` each sample's pool point; with them, pairs that are not plainly
            neighbours are kept only when the surface joins them by a short path.
    """
    n = len(points)
    pairs = cKDTree(points).query_pairs(defaults.SURFACE_GRAPH_RADIUS * spacing, output_type="ndarray")
    pairs = pairs.reshape(-1, 2).astype(np.int64)
    ok = _same_side(pairs, normals, comp)
    if pool is not None:
        check = ok & _questionable(pairs, points, normals)
        length = np.linalg.norm(points[pairs[check, 0]] - points[pairs[check, 1]], axis=1)
        ok[check] = _short_on_surface(pairs[check], length, pool, pool_graph, np.asarray(pool_index))
    edges = pairs[ok]
    spare = pairs[~ok & (comp[pairs[:, 0]] == comp[pairs[:, 1]])]
    indptr, indices = csr_from_edges(n, edges)
    if not len(edges):
        n_cc, lab = n, np.arange(n)
    else:
        adj = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        n_cc, lab = connected_components(adj, directed=False)
    if n_cc > len(np.unique(comp)) and len(spare):
        edges = np.vstack([edges, _spanning_joins(lab, spare, points)])
        indptr, indices = csr_from_edges(n, edges)
    return indptr, indices


def _spanning_joins(lab: np.ndarray, spare: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Shortest spare pairs that join graph components (Kruskal over component labels)."""
    length = np.linalg.norm(points[spare[:, 0]] - points[spare[:, 1]], axis=1)
    parent = np.arange(int(lab.max()) + 1)

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = int(parent[a])
        return a

    joins = []
    for k in np.argsort(length, kind="stable"):
        a, b = root(int(lab[spare[k, 0]])), root(int(lab[spare[k, 1]]))
        if a != b:
            parent[max(a, b)] = min(a, b)
            joins.append(spare[k])
    return np.array(joins, np.int64).reshape(-1, 2)


def sample_surface(vertices, faces, spacing: float, seed: int = defaults.SEED) -> SurfaceSample:
    """A blue-noise sample of a mesh's surface at ``spacing`` [m], and its neighbour graph.

    Args:
        vertices: ``(V, 3)`` float [m] mesh vertices.
        faces: ``(F, 3)`` int faces, wound outward (normals follow the winding).
        spacing: smallest distance between samples [m] (:func:`auto_spacing` gives a default).
        seed: seed of the pool; the sample is a deterministic function of mesh, spacing, seed.

    Raises:
        InvalidParameterError: a spacing that is not positive, or one that would give more than
            ``SURFACE_MAX_POINTS`` samples.
    """
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    tri = v[f]
    cross = face_cross(v, f)
    area2 = row_norms(cross)
    area = 0.5 * float(area2.sum())
    r = float(spacing)
    if not (math.isfinite(r) and r > 0):
        raise InvalidParameterError(f"spacing must be a positive length [m], got {spacing!r}")
    expected = _MPS_DENSITY * area / r**2
    if expected > defaults.SURFACE_MAX_POINTS:
        raise InvalidParameterError(
            f"a spacing of {1000 * r:.3g} mm gives about {expected:.0f} samples on {1e6 * area:.4g} mm^2 of surface, "
            f"more than {defaults.SURFACE_MAX_POINTS}; use a larger spacing (in mm on the command line)")
    fn = np.zeros_like(cross)
    good = area2 > 0
    fn[good] = cross[good] / area2[good, None]
    comp_f = face_components(f, len(v))
    rng = np.random.default_rng(seed)
    n_pool = max(64, math.ceil(defaults.SURFACE_POOL_DENSITY * area / r**2))
    pool, pface, pbary = _pool(tri, n_pool, rng, area2)
    pn, pc = fn[pface], comp_f[pface]
    conflicts = cKDTree(pool).query_pairs(r, output_type="ndarray").reshape(-1, 2).astype(np.int64)
    conflicts = conflicts[_same_side(conflicts, pn, pc)]
    keep = np.flatnonzero(_greedy_independent(n_pool, conflicts))
    # the pool's own short-range graph: a dense, faithful stand-in for the surface's geodesics
    plen = np.linalg.norm(pool[conflicts[:, 0]] - pool[conflicts[:, 1]], axis=1)
    short = plen <= defaults.SURFACE_POOL_GRAPH_RADIUS * r
    pool_graph = coo_matrix((np.maximum(plen[short], 1e-300), (conflicts[short, 0], conflicts[short, 1])),
                            shape=(n_pool, n_pool)).tocsr()
    pts, face = pool[keep], pface[keep]
    comp = comp_f[face]
    side = fn[face]  # face normals decide sides; the samples' normals are the smooth ones
    nrm = smooth_normals(f, tri, fn, face, pbary[keep])
    # area of each sample: the pool points nearest to it on its side of the surface
    k = min(4, len(pts))
    apool, aface, _ = _pool(tri, _AREA_POOL_FACTOR * n_pool, rng, area2)
    pn, pc = fn[aface], comp_f[aface]
    _, nn = cKDTree(pts).query(apool, k=k)
    nn = nn.reshape(len(apool), k)
    cos_max = math.cos(math.radians(defaults.SURFACE_MAX_NORMAL_ANGLE_DEG))
    agree = (np.einsum("pkj,pj->pk", side[nn], pn) >= cos_max) & (comp[nn] == pc[:, None])
    first = np.where(agree.any(axis=1), np.argmax(agree, axis=1), 0)
    owner = nn[np.arange(len(apool)), first]
    point_area = np.bincount(owner, minlength=len(pts)) * (area / len(apool))
    indptr, indices = surface_graph(pts, nrm, comp, r, pool=pool, pool_graph=pool_graph, pool_index=keep)
    return SurfaceSample(
        points=_ro(pts), normals=_ro(nrm), face_index=_ro(face), point_area=_ro(point_area),
        neighbor_indptr=indptr, neighbor_indices=indices, spacing=r, seed=int(seed),
    )


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a
