"""Compiled region growth (numba): Algorithm 1 with the ``paper`` and ``vertex`` inclusion tests.

The same breadth-first search and the same inclusion tests as the numpy reference in
:mod:`reach_icr.icr.regions`, but point by point with early exits, which numpy's wave-at-a-time
evaluation cannot have:

- a margin ``a_k . w_j`` is computed only when a test needs it (and at most once per point);
- the ``vertex`` test stops at the first hull vertex no single wrench serves, and starts with
  the vertex that rejected the previous point (neighbouring points fail alike); per vertex it
  tries first the wrench that served it last;
- the ``paper`` test stops at the first facet no wrench reaches, starting with the last one.

The accepted set does not depend on the visiting order: a point is tested at most once, its
verdict depends on the point alone, and the region is the connected component of the seed in
the accepted (and candidate) points. So the FIFO queue here and the reference's sorted waves
give the same regions and the same count of tests (asserted in ``tests/test_growth_kernel.py``).

The finger planes (facets touching finger ``i``, and per hull vertex of ``i`` its incident
facets) are built here from the hull's incidence, as ``growth_reference.finger_planes`` does.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["TEST_CODES", "grow"]

#: Inclusion tests this kernel decides, by code.
TEST_CODES = {"paper": 0, "vertex": 1}


@numba.njit(cache=True, nogil=True)
def _finger_planes(normals, incT, owner, vertices, finger):
    """``(AT (w, K), vptr (V+1,), vidx)``: the facets touching ``finger`` (normals as columns)
    and per owned vertex the local indices of its incident facets (CSR). ``incT``: ``(k, F)``
    incidence, one row per wrench (contiguous, so the loops over facets vectorize)."""
    k, F = incT.shape
    w = normals.shape[1]
    touch = np.zeros(F, np.bool_)
    for j in range(k):
        if owner[j] == finger:
            row = incT[j]
            for f in range(F):
                touch[f] |= row[f]
    local = np.full(F, -1, np.int64)
    K = 0
    for f in range(F):
        if touch[f]:
            local[f] = K
            K += 1
    AT = np.empty((w, K))
    for f in range(F):
        if local[f] >= 0:
            for d in range(w):
                AT[d, local[f]] = normals[f, d]
    V = 0
    total = 0
    for v in vertices:
        if owner[v] == finger:
            V += 1
            row = incT[v]
            for f in range(F):
                total += row[f]
    vptr = np.zeros(V + 1, np.int64)
    vidx = np.empty(total, np.int64)
    c = 0
    e = 0
    for v in vertices:
        if owner[v] == finger:
            row = incT[v]
            for f in range(F):
                if row[f]:
                    vidx[e] = local[f]
                    e += 1
            c += 1
            vptr[c] = e
    return AT, vptr, vidx


@numba.njit(cache=True, nogil=True)
def _vertex_test(W, p, s, nbrs, nn, slot, AT, vptr, vidx, r, slack, S, rows, serial, killer, J, M, first):
    """The ``vertex`` test of point ``p`` (queue slot ``s``); ``nbrs[:nn]`` are its accepted
    neighbours (the point that discovered it first), ``slot`` their queue slots.

    ``J[s, v]`` is the wrench of ``p`` that serves vertex ``v`` and ``M[s, v]`` a lower bound of
    its margin. A vertex is settled without any facet when a neighbour's serving wrench moved
    less than that neighbour's margin (``a_k`` are unit vectors, so ``a_k . w`` moves at most
    ``|dw|``), with ``slack`` to spare for rounding. Else, when every wrench fails the facet that
    rejected it last (``killer[v, j]``), ``p`` is rejected at once; else the wrenches are tried
    in turn: the killer facet alone, then the row ``S[j] = A w`` (computed once per point) over
    the facets of ``v``. Written as one function, without calls, so that no array reference is
    counted in the loop. Returns the rejecting vertex, or -1 when ``p`` is accepted."""
    m, w = W.shape[1], W.shape[2]
    K = AT.shape[1]
    V = vptr.shape[0] - 1
    for vv in range(V):
        v = (first + vv) % V
        start = -1
        settled = False
        for t in range(nn):  # certificates of the accepted neighbours, the BFS parent first
            q = nbrs[t]
            sq = slot[q]
            j = J[sq, v]
            d = 0.0
            for c in range(w):
                x = W[p, j, c] - W[q, j, c]
                d += x * x
            d = np.sqrt(d)
            if d <= M[sq, v] - slack:
                J[s, v] = j
                M[s, v] = M[sq, v] - d
                settled = True
                break
            if start < 0:
                start = j
        if settled:
            continue
        start = max(start, 0)
        served = False
        for jj in range(m):
            j = (start + jj) % m
            kill = killer[v, j]
            if kill >= 0:  # the killer facet alone (from the row when it exists; same floats)
                k = vidx[kill]
                if rows[j] == serial:
                    x = S[j, k]
                else:
                    x = 0.0 + AT[0, k] * W[p, j, 0]
                    for c in range(1, w):
                        x += AT[c, k] * W[p, j, c]
                if x < r:
                    continue
            if rows[j] != serial:  # the row, summed over the coordinates in order
                y = W[p, j, 0]
                for k in range(K):
                    S[j, k] = 0.0 + AT[0, k] * y
                for c in range(1, w):
                    y = W[p, j, c]
                    for k in range(K):
                        S[j, k] += AT[c, k] * y
                rows[j] = serial
            low = np.inf
            for e in range(vptr[v], vptr[v + 1]):
                x = S[j, vidx[e]]
                if x < r:
                    killer[v, j] = e
                    low = -1.0
                    break
                low = min(low, x - r)
            if low >= 0.0:
                J[s, v] = j
                M[s, v] = low
                served = True
                break
        if not served:
            return v
    return -1


@numba.njit(cache=True, nogil=True)
def _paper_test(W, p, AT, r, S, first):
    """The ``paper`` test of point ``p``: every facet of the finger has some wrench beyond it.

    The facet that rejected the last point is tried first, alone; then every row ``S[j] = A w``
    (summed over the coordinates in order, the same floats). Returns the rejecting facet, or
    -1 when ``p`` is accepted."""
    m, w = W.shape[1], W.shape[2]
    K = AT.shape[1]
    if K == 0:
        return -1
    reach = False
    for j in range(m):
        x = 0.0 + AT[0, first] * W[p, j, 0]
        for c in range(1, w):
            x += AT[c, first] * W[p, j, c]
        if x >= r:
            reach = True
            break
    if not reach:
        return first
    for j in range(m):
        y = W[p, j, 0]
        for k in range(K):
            S[j, k] = 0.0 + AT[0, k] * y
        for c in range(1, w):
            y = W[p, j, c]
            for k in range(K):
                S[j, k] += AT[c, k] * y
    for k in range(K):
        reach = False
        for j in range(m):
            if S[j, k] >= r:
                reach = True
                break
        if not reach:
            return k
    return -1


@numba.njit(cache=True, nogil=True)
def _accepted_neighbours(indptr, indices, accepted, i, p, parent, nbrs):
    """Fill ``nbrs`` with the accepted neighbours of ``p``, ``parent`` first; returns their count."""
    if parent < 0:
        return 0
    nbrs[0] = parent
    nn = 1
    for e in range(indptr[p], indptr[p + 1]):
        q = indices[e]
        if q != parent and accepted[i, q] and nn < nbrs.shape[0]:
            nbrs[nn] = q
            nn += 1
    return nn


@numba.njit(cache=True, nogil=True)
def grow(W, indptr, indices, grasp, normals, incidence, owner, vertices, r, test, mask, slack):
    """Grow every finger's region.

    Args:
        W: ``(N, m, w)`` primitive wrenches of the object.
        indptr, indices: CSR neighbour graph of the ``N`` points.
        grasp: ``(n,)`` initial contacts.
        normals: ``(F, w)`` outward unit facet normals of the grasp hull.
        incidence: ``(F, n*m)`` bool: wrench lies on facet.
        owner: ``(n*m,)`` finger of each hull wrench.
        vertices: hull vertices (wrench indices).
        r: ``alpha * Q0``.
        test: ``TEST_CODES`` value.
        mask: ``(n, N)`` candidate mask, or ``(0, 0)`` for none.
        slack: margin kept for rounding by the inherited certificates (same units as ``r``).

    Returns:
        ``(accepted (n, N) bool, tests_run)``.
    """
    N, m, _ = W.shape
    n = grasp.shape[0]
    use_mask = mask.shape[0] > 0
    accepted = np.zeros((n, N), np.bool_)
    marked = np.zeros(N, np.int64)
    slot = np.empty(N, np.int64)  # queue position of each marked point (its certificates' row)
    queue = np.empty(N, np.int64)
    parent = np.empty(N, np.int64)
    nbrs = np.empty(64, np.int64)
    vmax = 1
    for i in range(n):
        c = 0
        for v in vertices:
            if owner[v] == i:
                c += 1
        vmax = max(vmax, c)
    J = np.empty((min(N, 512), vmax), np.int64)  # vertex certificates by queue slot (grown on demand)
    M = np.empty((min(N, 512), vmax))
    tests = 0
    incT = np.ascontiguousarray(incidence.T)
    for i in range(n):
        AT, vptr, vidx = _finger_planes(normals, incT, owner, vertices, i)
        K = AT.shape[1]
        V = vptr.shape[0] - 1
        S = np.empty((m, K))
        rows = np.zeros(m, np.int64)
        killer = np.full((max(V, 1), m), -1, np.int64)
        first = 0  # vertex (vertex test) or facet (paper test) that rejected the last point
        serial = 0
        head, tail = 0, 1
        queue[0] = grasp[i]
        parent[0] = -1
        marked[grasp[i]] = i + 1
        slot[grasp[i]] = 0
        while head < tail:
            s = head
            p = queue[head]
            par = parent[head]
            head += 1
            if use_mask and not mask[i, p]:
                continue
            tests += 1
            serial += 1
            ok = True
            if test == 0:
                bad = _paper_test(W, p, AT, r, S, first)
                if bad >= 0:
                    first = bad
                    ok = False
            else:
                if s >= J.shape[0]:
                    J, M = _grown(J, M, min(N, 2 * J.shape[0]))
                nn = _accepted_neighbours(indptr, indices, accepted, i, p, par, nbrs)
                bad = _vertex_test(W, p, s, nbrs, nn, slot, AT, vptr, vidx, r, slack, S, rows, serial, killer, J, M,
                                   first)
                if bad >= 0:
                    first = bad
                    ok = False
            if ok:
                accepted[i, p] = True
                for e in range(indptr[p], indptr[p + 1]):
                    q = indices[e]
                    if marked[q] != i + 1:
                        marked[q] = i + 1
                        slot[q] = tail
                        queue[tail] = q
                        parent[tail] = p
                        tail += 1
    return accepted, tests


@numba.njit(cache=True, nogil=True)
def _grown(J, M, rows):
    """``J`` and ``M`` copied into arrays of ``rows`` rows."""
    J2 = np.empty((rows, J.shape[1]), np.int64)
    M2 = np.empty((rows, M.shape[1]))
    J2[: J.shape[0]] = J
    M2[: M.shape[0]] = M
    return J2, M2
