"""Compiled facet bookkeeping of the grasp hull (numba): what :mod:`reach_icr.geometry.closure`
does in numpy after Qhull, in one call.

- :func:`verify_unmerged`: the check that makes Qhull's unmerged build (``Q0``) the hull: every
  point within ``margin`` below every facet plane, every ridge with a facet on both sides, and
  every listed vertex extreme by more than ``margin`` (``closure._vertices_extreme``);
- :func:`facets`: the distinct facets (Qhull's triangulated pieces of one facet merged by their
  rounded plane equations, first occurrence kept, as ``closure._distinct_rows``), the wrench-facet
  incidence and the hull's vertices.

Same decisions as the numpy code: sums run in the same order, the rounding of the plane keys is
the same IEEE operations, and the tolerance tests leave room far beyond rounding.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["facets", "verify_unmerged"]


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
    # every listed vertex is the unique maximizer of the sum of its facets' normals
    U = np.zeros((n, d))
    for f in range(F):
        for c in range(simplices.shape[1]):
            p = simplices[f, c]
            for e in range(d):
                U[p, e] += equations[f, e]
    flag = _vertex_flags(simplices, n)
    u = np.empty(d)
    for v in range(n):
        if not flag[v]:
            continue
        norm = 0.0
        for e in range(d):
            norm += U[v, e] * U[v, e]
        norm = np.sqrt(norm)
        for e in range(d):
            u[e] = U[v, e] / norm
        own = 0.0
        for e in range(d):
            own += u[e] * pts[v, e]
        for i in range(n):
            if i == v:
                continue
            s = 0.0
            for e in range(d):
                s += u[e] * pts[i, e]
            if not own - s > margin:
                return False
    return True


@numba.njit(cache=True, nogil=True)
def facets(wr, simplices, equations, key_scale, incidence_tol, weights):
    """Distinct facets, incidence and vertices of a Qhull build of ``wr``.

    Args:
        wr: ``(k, w)`` points (wrenches).
        simplices, equations: Qhull's (triangulated) facets and their planes.
        key_scale: the plane equations are keyed by ``rint(eq / key_scale / 1e3)``.
        incidence_tol: a point lies on a facet within this distance.
        weights: int64 hash weights of the keys (one per equation column).

    Returns:
        ``(keep, incidence, vertices)``: indices of the distinct facets (first occurrences, in
        order), ``(F, k)`` bool incidence of those facets, sorted vertex indices.
    """
    k, w = wr.shape
    F0, c1 = equations.shape
    flat = equations.ravel()
    kflat = np.empty(F0 * c1)
    for i in range(F0 * c1):  # vectorizes
        kflat[i] = np.rint(flat[i] / key_scale / 1e3)
    keys = kflat.astype(np.int64).reshape((F0, c1))
    h = np.zeros(F0, np.int64)
    for f in range(F0):
        for c in range(c1):
            h[f] += keys[f, c] * weights[c]
    order = np.argsort(h, kind="mergesort")
    dup = np.zeros(F0, np.bool_)
    s = 0
    while s < F0:
        e = s + 1
        while e < F0 and h[order[e]] == h[order[s]]:
            e += 1
        for a in range(s + 1, e):  # one hash, indices ascending (stable sort): drop later copies
            fa = order[a]
            for b in range(s, a):
                fb = order[b]
                if dup[fb]:
                    continue
                same = True
                for c in range(c1):
                    if keys[fa, c] != keys[fb, c]:
                        same = False
                        break
                if same:
                    dup[fa] = True
                    break
        s = e
    nkeep = 0
    for f in range(F0):
        if not dup[f]:
            nkeep += 1
    keep = np.empty(nkeep, np.int64)
    t = 0
    for f in range(F0):
        if not dup[f]:
            keep[t] = f
            t += 1
    incidence = np.zeros((nkeep, k), np.bool_)
    wrT = np.ascontiguousarray(wr.T)
    acc = np.empty(k)
    for t in range(nkeep):  # the loop over wrenches vectorizes
        f = keep[t]
        x = equations[f, 0]
        for j in range(k):
            acc[j] = 0.0 + wrT[0, j] * x
        for c in range(1, w):
            x = equations[f, c]
            for j in range(k):
                acc[j] += wrT[c, j] * x
        x = equations[f, w]
        for j in range(k):
            incidence[t, j] = abs(acc[j] + x) <= incidence_tol
    flag = _vertex_flags(simplices, k)
    nv = 0
    for j in range(k):
        if flag[j]:
            nv += 1
    vertices = np.empty(nv, np.int64)
    t = 0
    for j in range(k):
        if flag[j]:
            vertices[t] = j
            t += 1
    return keep, incidence, vertices
