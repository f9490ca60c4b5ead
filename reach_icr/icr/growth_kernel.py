"""Compiled region growth (numba): Algorithm 1 with the ``paper`` and ``vertex`` inclusion tests.

The same breadth-first search and the same inclusion tests as the numpy reference in
:mod:`reach_icr.icr.regions`, but point by point with early exits, which numpy's wave-at-a-time
evaluation cannot have:

- the ``vertex`` test checks a wrench against one hull vertex's facets at a time, as one
  vectorized pass over a contiguous block of that vertex's facet normals; it stops at the first
  hull vertex no single wrench serves, and starts with the vertex that rejected the previous
  point (neighbouring points fail alike); per vertex it tries first the facet that rejected a
  wrench last, and the wrench that served the point's parent; a vertex is settled without any
  facet when the parent's certificate covers the wrench's move;
- the ``paper`` test stops at the first facet no wrench reaches, starting with the last one;
  each facet tries first the wrench that reached it last.

The accepted set does not depend on the visiting order: a point is tested at most once, its
verdict depends on the point alone, and the region is the seed's connected component in the
accepted (and candidate) points. So the FIFO queue here and the reference's sorted waves give
the same regions and tests (``tests/test_growth_kernel.py``). The finger planes are built here
from the hull's incidence, as ``growth_reference.finger_planes`` does.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["TEST_CODES", "grow"]

#: The block minimum is taken over the margins' bits as integers: ``k ^ ((k >> 63) & _MAGNITUDE)``
#: orders the int64 bit patterns of finite doubles as the doubles (-0.0 just below +0.0, which
#: compare equal; margins are finite, as the surface model's points and normals are checked to
#: be, and a NaN would order by its sign bit), and an integer minimum vectorizes where a float
#: one cannot without fastmath; ``_TOP`` is +inf's key (the minimum of no margins, as before).
_MAGNITUDE = np.int64(0x7FFFFFFFFFFFFFFF)
_TOP = np.int64(0x7FF0000000000000)

#: Inclusion tests this kernel decides, by code.
TEST_CODES = {"paper": 0, "vertex": 1}


@numba.njit(cache=True, nogil=True)
def _finger_planes(normals, incT, owner, finger):
    """``AT (w, K)``: the facets touching ``finger``, normals as columns (``incT``: ``(k, F)``)."""
    k, F = incT.shape
    w = normals.shape[1]
    touch = np.zeros(F, np.bool_)
    for j in range(k):
        if owner[j] == finger:
            row = incT[j]
            for f in range(F):  # vectorizes
                touch[f] |= row[f]
    K = 0
    for f in range(F):
        K += touch[f]
    AT = np.empty((w, K))
    t = 0
    for f in range(F):
        if touch[f]:
            for d in range(w):
                AT[d, t] = normals[f, d]
            t += 1
    return AT


@numba.njit(cache=True, nogil=True)
def _vertex_blocks(NT, incT, owner, vertices, finger):
    """``(B (V, w, L), lens (V,))``: per hull vertex ``v`` of ``finger``, the normals of its
    ``lens[v]`` incident facets as the columns ``B[v, :, :lens[v]]`` (facets in index order,
    padded to the longest, the padding never read), so that a wrench is checked against a
    vertex's facets in one vectorized pass (the loops start at 0: no index wraparound keeps them
    scalar). ``NT``: the ``(w, F)`` facet normals as columns (each block row is gathered from one
    contiguous row)."""
    F = incT.shape[1]
    w = NT.shape[0]
    V = 0
    for v in vertices:
        V += owner[v] == finger
    idx = np.empty((V, F), np.int64)  # per vertex its facets, compacted without branches
    lens = np.zeros(V, np.int64)
    L = 1
    t = 0
    for v in vertices:
        if owner[v] == finger:
            row = incT[v]
            e = 0
            for f in range(F):
                idx[t, e] = f
                e += row[f]
            lens[t] = e
            L = max(L, e)
            t += 1
    B = np.empty((V, w, L))
    for t in range(V):
        for d in range(w):
            for e in range(lens[t]):
                B[t, d, e] = NT[d, idx[t, e]]
    return B, lens


@numba.njit(cache=True, nogil=True)
def _vertex_region(W, indptr, indices, i, seed, B, lens, r, slack, mask, accepted, marked, slot, queue, parent,
                   members, total, J, M):
    """Finger ``i``'s region by the ``vertex`` test: breadth-first from ``seed``, the test of each
    point written out in the loop (one call per finger: no array reference is counted per point).

    A point ``p`` (queue slot ``s``) is checked against the hull vertices of the finger in turn,
    starting with the one that rejected the last point. ``J[s, v]`` is the wrench of ``p`` that
    serves vertex ``v`` and ``M[s, v]`` a lower bound of its margin. A vertex is settled without
    any facet when an accepted neighbour's (the BFS parent first) serving wrench moved less than
    that neighbour's margin (``a_k`` are unit vectors, so ``a_k . w`` moves at most ``|dw|``),
    with ``slack`` to spare for rounding. Else the wrenches are tried in turn, from the one that
    served the first neighbour looked at: the facet that rejected the wrench last
    (``killer[v, j]``, a column of ``B[v]``) alone, then the whole block of ``v``'s facets at once
    (``acc``, summed over the coordinates in order, the same floats as the killer's), its minimum
    in the same pass, over the margins' bits (see ``_MAGNITUDE``).

    Returns ``(total, tests, J, M)``: the region is appended to ``members[total:]`` (unsorted),
    ``J`` and ``M`` are grown on demand."""
    N, m, w = W.shape
    V = lens.shape[0]
    use_mask = mask.shape[0] > 0
    acc = np.empty(B.shape[2])
    bits = acc.view(np.int64)
    one = np.empty(1, np.int64)
    one_f = one.view(np.float64)
    killer = np.full((max(V, 1), m), -1, np.int64)
    nbrs = np.empty(64, np.int64)
    first = 0  # the vertex that rejected the last point
    tests = 0
    head, tail = 0, 1
    queue[0] = seed
    parent[0] = -1
    marked[seed] = i + 1
    slot[seed] = 0
    while head < tail:
        s = head
        p = queue[head]
        par = parent[head]
        head += 1
        if use_mask and not mask[i, p]:
            continue
        tests += 1
        if s >= J.shape[0]:
            J, M = _grown(J, M, min(N, 2 * J.shape[0]))
        nn = 0  # the accepted neighbours, the parent (the point that discovered p) first
        if par >= 0:
            nbrs[0] = par
            nn = 1
            for e in range(indptr[p], indptr[p + 1]):
                q = indices[e]
                if q != par and accepted[i, q] and nn < 64:
                    nbrs[nn] = q
                    nn += 1
        bad = -1
        for vv in range(V):
            v = first + vv  # (first + vv) % V without the division
            if v >= V:
                v -= V
            start = -1
            settled = False
            for t in range(nn):  # certificates of the accepted neighbours
                q = nbrs[t]
                sq = slot[q]
                j = J[sq, v]
                room = M[sq, v] - slack
                if room >= 0.0:
                    if w == 6:  # written out (wrench space of 3D objects)
                        x0, x1, x2 = W[p, j, 0] - W[q, j, 0], W[p, j, 1] - W[q, j, 1], W[p, j, 2] - W[q, j, 2]
                        x3, x4, x5 = W[p, j, 3] - W[q, j, 3], W[p, j, 4] - W[q, j, 4], W[p, j, 5] - W[q, j, 5]
                        d = (((((0.0 + x0 * x0) + x1 * x1) + x2 * x2) + x3 * x3) + x4 * x4) + x5 * x5
                    else:
                        d = 0.0
                        for c in range(w):
                            x = W[p, j, c] - W[q, j, c]
                            d += x * x
                    if d <= room * room:
                        J[s, v] = j
                        M[s, v] = M[sq, v] - np.sqrt(d)
                        settled = True
                        break
                if start < 0:
                    start = j
            if settled:
                continue
            start = max(start, 0)
            L = lens[v]
            served = False
            for jj in range(m):
                j = start + jj  # (start + jj) % m
                if j >= m:
                    j -= m
                kill = killer[v, j]
                if kill >= 0:  # the killer facet alone
                    if w == 6:
                        x = (((((0.0 + B[v, 0, kill] * W[p, j, 0]) + B[v, 1, kill] * W[p, j, 1])
                               + B[v, 2, kill] * W[p, j, 2]) + B[v, 3, kill] * W[p, j, 3])
                             + B[v, 4, kill] * W[p, j, 4]) + B[v, 5, kill] * W[p, j, 5]
                    else:
                        x = 0.0 + B[v, 0, kill] * W[p, j, 0]
                        for c in range(1, w):
                            x += B[v, c, kill] * W[p, j, c]
                    if x < r:
                        continue
                if w == 6:  # one pass: the sum in the same order (wrench space of 3D objects), and its minimum
                    y0, y1, y2, y3, y4, y5 = W[p, j, 0], W[p, j, 1], W[p, j, 2], W[p, j, 3], W[p, j, 4], W[p, j, 5]
                    lo = _TOP
                    for e in range(L):
                        acc[e] = (((((0.0 + B[v, 0, e] * y0) + B[v, 1, e] * y1) + B[v, 2, e] * y2) + B[v, 3, e] * y3)
                                  + B[v, 4, e] * y4) + B[v, 5, e] * y5
                        k = bits[e]  # the float's bits, mapped to an integer of the same order
                        k ^= (k >> 63) & _MAGNITUDE
                        lo = k if k < lo else lo
                else:
                    y = W[p, j, 0]
                    for e in range(L):
                        acc[e] = 0.0 + B[v, 0, e] * y
                    for c in range(1, w):
                        y = W[p, j, c]
                        for e in range(L):
                            acc[e] += B[v, c, e] * y
                    lo = _TOP
                    for e in range(L):
                        k = bits[e]
                        k ^= (k >> 63) & _MAGNITUDE
                        lo = k if k < lo else lo
                one[0] = lo ^ ((lo >> 63) & _MAGNITUDE)
                low = one_f[0]
                if low >= r:
                    J[s, v] = j
                    M[s, v] = low - r
                    served = True
                    break
                for e in range(L):
                    if acc[e] < r:
                        killer[v, j] = e
                        break
            if not served:
                bad = v
                break
        if bad >= 0:
            first = bad
            continue
        accepted[i, p] = True
        members[total] = p
        total += 1
        for e in range(indptr[p], indptr[p + 1]):
            q = indices[e]
            if marked[q] != i + 1:
                marked[q] = i + 1
                slot[q] = tail
                queue[tail] = q
                parent[tail] = p
                tail += 1
    return total, tests, J, M


@numba.njit(cache=True, nogil=True)
def _paper_region(W, indptr, indices, i, seed, AT, r, mask, marked, queue, members, total):
    """Finger ``i``'s region by the ``paper`` test (every facet of the finger, ``AT``'s columns,
    has some wrench beyond it), breadth-first from ``seed``, the test written out in the loop.

    The facet that rejected the last point is tried first, alone; then each facet ``k`` against
    the wrench that reached it last (``serve[k]``; neighbouring points are served alike), and
    only a facet that wrench misses against the others in turn. Every margin ``a_k . w_j`` is
    summed over the coordinates in order (the reference's floats), and the rejecting facet is
    the first in facet order that no wrench reaches. Returns ``(total, tests)``: the region is
    appended to ``members[total:]`` (unsorted)."""
    m, w = W.shape[1], W.shape[2]
    K = AT.shape[1]
    use_mask = mask.shape[0] > 0
    serve = np.zeros(K, np.int64)  # per facet, the wrench that reached it last
    first = 0  # the facet that rejected the last point
    tests = 0
    head, tail = 0, 1
    queue[0] = seed
    marked[seed] = i + 1
    while head < tail:
        p = queue[head]
        head += 1
        if use_mask and not mask[i, p]:
            continue
        tests += 1
        bad = -1
        if K > 0:
            reach = False
            for j in range(m):
                x = 0.0 + AT[0, first] * W[p, j, 0]
                for c in range(1, w):
                    x += AT[c, first] * W[p, j, c]
                if x >= r:
                    reach = True
                    break
            if not reach:
                bad = first
            else:
                for k in range(K):
                    j = serve[k]
                    x = 0.0 + AT[0, k] * W[p, j, 0]
                    for c in range(1, w):
                        x += AT[c, k] * W[p, j, c]
                    if x >= r:
                        continue
                    reach = False
                    for jj in range(1, m):
                        j2 = j + jj  # (j + jj) % m
                        if j2 >= m:
                            j2 -= m
                        x = 0.0 + AT[0, k] * W[p, j2, 0]
                        for c in range(1, w):
                            x += AT[c, k] * W[p, j2, c]
                        if x >= r:
                            serve[k] = j2
                            reach = True
                            break
                    if not reach:
                        bad = k
                        break
        if bad >= 0:
            first = bad
            continue
        members[total] = p
        total += 1
        for e in range(indptr[p], indptr[p + 1]):
            q = indices[e]
            if marked[q] != i + 1:
                marked[q] = i + 1
                queue[tail] = q
                tail += 1
    return total, tests


@numba.njit(cache=True, nogil=True)
def grow(W, indptr, indices, grasp, normals, incT, owner, vertices, r, test, mask, slack):
    """Grow every finger's region.

    Args:
        W: ``(N, m, w)`` primitive wrenches of the object.
        indptr, indices: CSR neighbour graph of the ``N`` points.
        grasp: ``(n,)`` initial contacts.
        normals: ``(F, w)`` outward unit facet normals of the grasp hull.
        incT: ``(n*m, F)`` bool: wrench lies on facet (the hull's incidence, one row per wrench).
        owner: ``(n*m,)`` finger of each hull wrench.
        vertices: hull vertices (wrench indices).
        r: ``alpha * Q0``.
        test: ``TEST_CODES`` value.
        mask: ``(n, N)`` candidate mask, or ``(0, 0)`` for none.
        slack: margin kept for rounding by the inherited certificates (same units as ``r``).

    Returns:
        ``(ptr (n+1,), members, tests_run)``: region ``i`` is ``members[ptr[i]:ptr[i+1]]``
        (sorted point indices).
    """
    N = W.shape[0]
    n = grasp.shape[0]
    marked = np.zeros(N, np.int64)  # i + 1 once finger i's search has queued the point
    queue = np.empty(N, np.int64)
    members = np.empty(n * N, np.int64)  # the regions, finger after finger (CSR with ptr)
    ptr = np.zeros(n + 1, np.int64)
    total = 0
    tests = 0
    if test == 0:
        for i in range(n):
            AT = _finger_planes(normals, incT, owner, i)
            total, t = _paper_region(W, indptr, indices, i, grasp[i], AT, r, mask, marked, queue, members, total)
            tests += t
            members[ptr[i]:total].sort()
            ptr[i + 1] = total
        return ptr, members[:total], tests
    accepted = np.zeros((n, N), np.bool_)
    slot = np.empty(N, np.int64)  # queue position of each marked point (its certificates' row)
    parent = np.empty(N, np.int64)
    vmax = 1
    for i in range(n):
        c = 0
        for v in vertices:
            if owner[v] == i:
                c += 1
        vmax = max(vmax, c)
    J = np.empty((min(N, 512), vmax), np.int64)  # vertex certificates by queue slot (grown on demand)
    M = np.empty((min(N, 512), vmax))
    NT = np.ascontiguousarray(normals.T)
    for i in range(n):
        B, lens = _vertex_blocks(NT, incT, owner, vertices, i)
        total, t, J, M = _vertex_region(W, indptr, indices, i, grasp[i], B, lens, r, slack, mask, accepted, marked,
                                        slot, queue, parent, members, total, J, M)
        tests += t
        members[ptr[i]:total].sort()
        ptr[i + 1] = total
    return ptr, members[:total], tests


@numba.njit(cache=True, nogil=True)
def _grown(J, M, rows):
    """``J`` and ``M`` copied into arrays of ``rows`` rows."""
    J2 = np.empty((rows, J.shape[1]), np.int64)
    M2 = np.empty((rows, M.shape[1]))
    J2[: J.shape[0]] = J
    M2[: M.shape[0]] = M
    return J2, M2
