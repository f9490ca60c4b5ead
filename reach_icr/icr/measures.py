"""Regions in physical units: the area a region covers and how far a fingertip may miss.

A region is a set of surface points; its size in points depends on how finely the surface is
sampled. These measures do not (up to the sampling's resolution):

``area``
    the sum of the points' areas (``SurfaceModel.point_area``: a third of the faces around a
    vertex, or a sample's restricted Voronoi cell), so the same grasp on a finer surface reports
    the same area. In 2D it is the contour length the region covers.
``tolerance``
    the radius of the largest geodesic disc around the initial contact whose surface points all
    lie in the region: how far the fingertip may miss in every direction. Geodesic distances are
    shortest paths on the neighbour graph with straight-line edge lengths (Dijkstra), which
    follow the surface and never cross a wall. Measured on the points: the farthest region point
    that is nearer to the contact than every point outside the region, so a one-point region
    has tolerance 0 and a disc of radius ``R`` sampled at spacing ``h`` gives a value in
    ``(R - h, R]`` (plus the graph's small excess over the true geodesic, a few percent). A
    region that covers its whole connected surface reports its largest distance.

    Read on the points' cells instead (each point standing for its restricted Voronoi cell, as
    ``area`` counts it), the covered set of that disc is a ragged disc whose inscribed radius is
    about ``R - 0.9 h``: the value above then reads high by ``0.7-1.2 h`` for ``R >= 3 mm`` and
    low by ``h/2`` for a one-point region (flat patches, spacings 1 and 2.5 mm, against the exact
    inscribed radius of the union of the cells). A cell reading (the smallest over the region's
    cut edges ``(p, q)`` of ``(d(c, p) + d(c, q)) / 2``) follows that radius to ``0.0-0.26 h``;
    it is not what is reported.
"""

from __future__ import annotations

import weakref

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..geometry.surface import vertex_areas
from .growth_reference import gather_neighbors

__all__ = ["geodesic_distances", "point_areas", "region_area", "region_centre", "region_depths", "region_tolerance"]


def point_areas(obj) -> np.ndarray:
    """``(N,)`` [m^2] (2D: [m]): the area each surface point stands for."""
    if obj.point_area is not None:
        return np.asarray(obj.point_area, float)
    if obj.faces is not None:

        return vertex_areas(obj.points, obj.faces)
    if obj.dim == 2:
        seg = np.linalg.norm(np.roll(obj.points, -1, axis=0) - obj.points, axis=1)
        return 0.5 * (seg + np.roll(seg, 1))
    raise ValueError(f"'{obj.name}' has no point areas and no faces to compute them from")


def region_area(obj, region) -> float:
    """Surface area covered by the points of ``region`` [m^2] (2D: contour length [m])."""
    idx = np.asarray(region, np.int64)
    return float(point_areas(obj)[idx].sum()) if idx.size else 0.0


#: Each surface model's neighbour graph, built once (models are frozen; keyed by identity).
_GRAPHS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _graph(obj) -> csr_matrix:
    g = _GRAPHS.get(obj)
    if g is None:
        ip, ix = obj.neighbor_indptr, obj.neighbor_indices
        rows = np.repeat(np.arange(obj.n_points), np.diff(ip))
        w = np.linalg.norm(obj.points[rows] - obj.points[ix], axis=1)
        w = np.maximum(w, 1e-300)  # coincident points stay connected (csgraph drops zero weights)
        g = _GRAPHS[obj] = csr_matrix((w, ix, ip), shape=(obj.n_points, obj.n_points))
    return g


def _local(obj, idx: np.ndarray):
    """The region's points and the outside points next to them (its ring), as a subgraph:
    ``(graph, sub (m,) sorted point indices, inside (m,) bool)``.

    Exact for every measure here: a shortest path from a region point to its nearest outside
    point leaves the region first at a ring point (no farther), and a shortest path to a region
    point nearer than every outside point never leaves the region.
    """
    sub = np.union1d(idx, gather_neighbors(obj.neighbor_indptr, obj.neighbor_indices, idx))
    inside = np.isin(sub, idx)
    return _graph(obj)[sub][:, sub], sub, inside


def geodesic_distances(obj, source) -> np.ndarray:
    """``(N,)`` [m]: shortest-path distance on the neighbour graph from point ``source`` (or the
    nearest of several sources) (``inf`` for points on other connected pieces)."""
    src = np.atleast_1d(np.asarray(source, np.int64))
    if src.size == 1:
        return dijkstra(_graph(obj), directed=False, indices=int(src[0]))
    return dijkstra(_graph(obj), directed=False, indices=src, min_only=True)


def region_depths(obj, region) -> np.ndarray:
    """``(len(region),)`` [m]: each region point's geodesic distance to the nearest surface point
    outside the region (``inf`` when nothing outside is connected to it). The tolerance around a
    point never exceeds its depth, and a sub-region's depths never exceed the region's."""
    idx = np.asarray(region, np.int64)
    if idx.size == 0:
        return np.zeros(0)
    graph, sub, inside = _local(obj, np.unique(idx))
    if inside.all():
        return np.full(idx.size, np.inf)
    d = dijkstra(graph, directed=False, indices=np.flatnonzero(~inside), min_only=True)
    return d[np.searchsorted(sub, idx)]


def region_centre(obj, region, contact: int) -> int:
    """The point of ``region`` with the largest tolerance around it (:func:`region_tolerance`):
    a fingertip aimed there may miss the most in every direction. Ties (equal to a relative
    1e-9, the rounding of path sums) go to the deeper point (:func:`region_depths`), then to
    ``contact`` (a region point), then to the lowest index; ``contact`` is kept when the region
    covers its whole connected surface.

    Exact, by branch and bound: the tolerance around a point is below its depth (the distance
    to the nearest point outside), so points are tried deepest first, each by a shortest-path
    search no farther than its depth, until the next depth cannot beat the best tolerance found.
    (The deepest point alone is not enough: in a region of a few points it can have no region
    point nearer than its nearest outside point, hence tolerance 0, beside a point of tolerance
    about one spacing.)
    """
    idx = np.asarray(region, np.int64)
    if idx.size <= 1:
        return int(contact)
    depth = region_depths(obj, idx)
    if not np.isfinite(depth).any():
        return int(contact)
    graph, sub, inside = _local(obj, np.unique(idx))
    not_contact = idx != int(contact)
    order = [int(k) for k in np.lexsort((idx, not_contact, -depth)) if np.isfinite(depth[k])]
    best, best_t = int(contact), -1.0
    for k in order:
        if depth[k] <= best_t:  # tolerance < depth: no later point can beat or tie the best
            break
        # the limit reaches past the depth by more than rounding, so the nearest outside point is
        # found from this point, as region_tolerance finds it (the two sums can differ by an ulp)
        t = _tolerance_at(graph, sub, inside, int(idx[k]), float(depth[k]) * (1 + 1e-6))
        if t > best_t + 1e-9 * max(best_t, 0.0):  # ties (to rounding) keep the earlier point
            best, best_t = int(idx[k]), t
    return best


def region_tolerance(obj, region, contact: int) -> float:
    """Radius of the largest geodesic disc around ``contact`` inside ``region`` [m].

    See the module notes for the definition on points. Returns 0 when ``contact`` is not in the
    region.
    """
    idx = np.unique(np.asarray(region, np.int64))
    k = int(np.searchsorted(idx, int(contact)))
    if k == idx.size or idx[k] != int(contact):
        return 0.0
    graph, sub, inside = _local(obj, idx)
    return _tolerance_at(graph, sub, inside, int(contact), np.inf)


def _tolerance_at(graph, sub, inside, point: int, limit: float) -> float:
    """The tolerance around ``point`` on the local graph of :func:`_local` [m]: the farthest
    region point nearer than every outside point, with paths searched no farther than ``limit``
    (at least the point's distance to the nearest outside point)."""
    d = dijkstra(graph, directed=False, indices=int(np.searchsorted(sub, point)), limit=limit)
    out = d[~inside]
    d_out = float(out.min()) if out.size else np.inf
    d_in = d[inside]
    ok = d_in[d_in < d_out]
    return float(ok.max()) if ok.size else 0.0
