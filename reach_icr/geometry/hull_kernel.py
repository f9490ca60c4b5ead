"""Compiled facet bookkeeping of the grasp hull (numba): what :mod:`reach_icr.geometry.closure`
does in numpy after Qhull, in one call.

- :func:`verify_unmerged`: the check that makes Qhull's unmerged build (``Q0``) the hull: every
  point within ``margin`` below every facet plane, every ridge with a facet on both sides, and
  every listed vertex extreme by more than ``margin`` (``hull_builds._vertices_extreme``);
- :func:`grasp_facets`: the distinct facets (Qhull's triangulated pieces of one facet merged by
  their rounded plane equations, first occurrence kept, as ``closure._distinct_rows``), the
  wrench-facet incidence and the hull's vertices, and optionally the check above, in one call
  (the distances of the points to the planes serve both).

Same decisions as the numpy code: sums run in the same order, the rounding of the plane keys is
the same IEEE operations, and the tolerance tests leave room far beyond rounding.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["grasp_facets", "verify_unmerged"]


@numba.njit(cache=True, nogil=True)
def _vertex_flags(simplices, n):
    flag = np.zeros(n, np.bool_)
    for f in range(simplices.shape[0]):
        for c in range(simplices.shape[1]):
            flag[simplices[f, c]] = True
    return flag


@numba.njit(cache=True, nogil=True)
def verify_unmerged(pts, simplices, neighbors, equations, margin):
    """Whether an unmerged Qhull build is the hull of ``pts`` (see ``closure.convex_hull``)."""
    n, d = pts.shape
    F = equations.shape[0]
    if F == 0:
        return False
    for f in range(F):
        for c in range(neighbors.shape[1]):
            if neighbors[f, c] < 0:
                return False
    ptsT = np.ascontiguousarray(pts.T)
    acc = np.empty(n)
    for f in range(F):  # every point below every facet plane (the loop over points vectorizes)
        x = equations[f, 0]
        for i in range(n):
            acc[i] = 0.0 + ptsT[0, i] * x
        for c in range(1, d):
            x = equations[f, c]
            for i in range(n):
                acc[i] += ptsT[c, i] * x
        x = equations[f, d]
        for i in range(n):
            if acc[i] + x > margin:
                return False
    return _extreme(pts, simplices, equations, margin)


@numba.njit(cache=True, nogil=True)
def _distinct(equations, key_scale, weights):
    """Indices of the distinct facets (first occurrences, in order): planes keyed by
    ``rint(eq / key_scale / 1e3)``, hashed with ``weights`` into an open-addressing table; a
    facet is a copy when an earlier one has the same key (same hash, then key by key)."""
    F0, c1 = equations.shape
    flat = equations.ravel()
    keys = np.empty((F0, c1), np.int64)
    kflat = keys.ravel()
    for i in range(F0 * c1):  # vectorizes
        kflat[i] = np.int64(np.rint(flat[i] / key_scale / 1e3))
    size = 16
    while size < 2 * F0:
        size *= 2
    table = np.full(size, -1, np.int64)
    h = np.zeros(F0, np.int64)
    keep = np.empty(F0, np.int64)
    nkeep = 0
    for f in range(F0):
        for c in range(c1):
            h[f] += keys[f, c] * weights[c]
        s = h[f] & (size - 1)
        dup = False
        while table[s] >= 0:
            g = table[s]
            if h[g] == h[f]:
                same = True
                for c in range(c1):
                    if keys[f, c] != keys[g, c]:
                        same = False
                        break
                if same:
                    dup = True
                    break
            s = (s + 1) & (size - 1)
        if not dup:
            table[s] = f
            keep[nkeep] = f
            nkeep += 1
    return keep[:nkeep]


@numba.njit(cache=True, nogil=True)
def _extreme(pts, simplices, equations, margin):
    """Every listed vertex is the unique maximizer, by more than ``margin``, of the sum of its
    facets' normals (``hull_builds._vertices_extreme``; per vertex the facets are summed in index
    order, as ``np.bincount`` does: one pass over the facets adds each to its vertices' sums)."""
    n, d = pts.shape
    F0, s = simplices.shape
    U = np.zeros((n, d))
    listed = np.zeros(n, np.bool_)
    if d == 6:  # written out (6D wrenches): the same sums, 25% faster
        for f in range(F0):
            e0, e1, e2 = equations[f, 0], equations[f, 1], equations[f, 2]
            e3, e4, e5 = equations[f, 3], equations[f, 4], equations[f, 5]
            for c in range(s):
                v = simplices[f, c]
                listed[v] = True
                U[v, 0] += e0
                U[v, 1] += e1
                U[v, 2] += e2
                U[v, 3] += e3
                U[v, 4] += e4
                U[v, 5] += e5
    else:
        for f in range(F0):
            for c in range(s):
                v = simplices[f, c]
                listed[v] = True
                for e in range(d):
                    U[v, e] += equations[f, e]
    ptsT = np.ascontiguousarray(pts.T)
    acc = np.empty(n)
    for v in range(n):
        if not listed[v]:
            continue
        norm = 0.0
        for e in range(d):
            norm += U[v, e] * U[v, e]
        norm = np.sqrt(norm)
        y = U[v, 0] / norm
        for i in range(n):  # u . x for every point (the loops over points vectorize)
            acc[i] = 0.0 + y * ptsT[0, i]
        for e in range(1, d):
            y = U[v, e] / norm
            for i in range(n):
                acc[i] += y * ptsT[e, i]
        own = acc[v]
        acc[v] = -np.inf
        bad = 0
        for i in range(n):
            bad += not own - acc[i] > margin
        if bad:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _row_norm_max(wr):
    """``max_j |wr_j|`` (the wrench scale; NaN when an entry is NaN or infinite) and
    ``max(max_jc |wr_jc|, 1)``."""
    k, w = wr.shape
    sq = 0.0
    big = 1.0
    bad = 0
    for j in range(k):
        s = 0.0
        for c in range(w):
            x = wr[j, c]
            s += x * x
            big = max(big, abs(x))
            bad += not x - x == 0.0  # NaN for NaN and inf
        sq = max(sq, s)
    return (np.sqrt(sq) if bad == 0 else np.nan), big


@numba.njit(cache=True, nogil=True)
def _distances(wr, j, ET, cols, acc):
    """``acc[f] = a_f . wr_j + b'_f`` for the first ``cols`` planes ``ET[:, f]`` (equations as
    columns; summed over the coordinates in order, then the offset)."""
    w = wr.shape[1]
    if w == 6:
        y0, y1, y2, y3, y4, y5 = wr[j, 0], wr[j, 1], wr[j, 2], wr[j, 3], wr[j, 4], wr[j, 5]
        for f in range(cols):
            acc[f] = (((((0.0 + ET[0, f] * y0) + ET[1, f] * y1) + ET[2, f] * y2) + ET[3, f] * y3) + ET[4, f] * y4
                      + ET[5, f] * y5) + ET[6, f]
    else:
        y = wr[j, 0]
        for f in range(cols):
            acc[f] = 0.0 + ET[0, f] * y
        for c in range(1, w):
            y = wr[j, c]
            for f in range(cols):
                acc[f] += ET[c, f] * y
        for f in range(cols):
            acc[f] += ET[w, f]


@numba.njit(cache=True, nogil=True)
def grasp_facets(wr, simplices, neighbors, equations, verify, tol, key_scale, weights):
    """Distinct facets, incidence and vertices of a Qhull build of ``wr``, in one call; with
    ``verify``, also the check of :func:`verify_unmerged` (the points' distances to the planes
    are computed once for both).

    Args:
        wr: ``(k, w)`` points (wrenches).
        simplices, neighbors, equations: Qhull's (triangulated) facets, their neighbours and planes.
        verify: check that the build is the hull (an unmerged build); the check's margin is
            ``tol * max(|wr|_max, 1)``.
        tol: the facet tolerance; a point lies on a facet within ``tol * max(scale, 1)``.
        key_scale: the plane equations are keyed by ``rint(eq / key_scale / 1e3)``.
        weights: int64 hash weights of the keys (one per equation column).

    Returns:
        ``(ok, normals, offsets, incT, vertices, quality, scale)``: whether the build passed
        the check (always true without ``verify``; the facet outputs are empty when it failed);
        the distinct facets (first occurrences, in order) as ``(F, w)`` unit normals and
        ``(F,)`` offsets (``a . x <= b`` inside); the ``(k, F)`` bool incidence of those facets,
        one row per point; the sorted vertex indices; the smallest offset (``Q``); the largest
        wrench norm.
    """
    k, w = wr.shape
    F0 = equations.shape[0]
    scale, big = _row_norm_max(wr)
    none = (False, np.zeros((0, w)), np.zeros(0), np.zeros((k, 0), np.bool_), np.zeros(0, np.int64), 0.0, scale)
    margin = tol * big
    if verify:
        if F0 == 0:
            return none
        for f in range(F0):
            for c in range(neighbors.shape[1]):
                if neighbors[f, c] < 0:
                    return none
    inc_tol = tol * max(scale, 1.0)
    keep = _distinct(equations, key_scale, weights)
    F = keep.shape[0]
    # the distinct facets' planes as columns, then the copies' (checked by the verification only)
    ET = np.empty((w + 1, F0))
    kept = np.zeros(F0, np.bool_)
    for t in range(F):
        kept[keep[t]] = True
        for c in range(w + 1):
            ET[c, t] = equations[keep[t], c]
    t = F
    for f in range(F0):
        if not kept[f]:
            for c in range(w + 1):
                ET[c, t] = equations[f, c]
            t += 1
    incT = np.empty((k, F), np.bool_)
    acc = np.empty(F0)
    cols = F0 if verify else F
    for j in range(k):  # the loops over facets vectorize
        _distances(wr, j, ET, cols, acc)
        if verify:
            out = 0
            for f in range(F0):
                out += acc[f] > margin
            if out:
                return none
        for t in range(F):
            incT[j, t] = abs(acc[t]) <= inc_tol
    if verify and not _extreme(wr, simplices, equations, margin):
        return none
    normals = np.empty((F, w))
    offsets = np.empty(F)
    quality = np.inf
    for t in range(F):
        f = keep[t]
        for c in range(w):
            normals[t, c] = equations[f, c]
        offsets[t] = -equations[f, w]
        quality = min(quality, offsets[t])
    flag = _vertex_flags(simplices, k)
    return True, normals, offsets, incT, np.flatnonzero(flag), quality, scale
