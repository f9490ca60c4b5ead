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
facets) are built here from the hull's incidence, as ``regions._finger_planes`` does.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["TEST_CODES", "grow"]

#: Inclusion tests this kernel decides, by code.
TEST_CODES = {"paper": 0, "vertex": 1}


@numba.njit(cache=True, nogil=True)
def _finger_planes(normals, incidence, owner, vertices, finger):
    """``(AT (w, K), vptr (V+1,), vidx)``: the facets touching ``finger`` (normals as columns)
    and per owned vertex the local indices of its incident facets (CSR)."""
    F, k = incidence.shape
    w = normals.shape[1]
    local = np.full(F, -1, np.int64)
    K = 0
    for f in range(F):
        for j in range(k):
            if owner[j] == finger and incidence[f, j]:
                local[f] = K
                K += 1
                break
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
            for f in range(F):
                if incidence[f, v]:
                    total += 1
    vptr = np.zeros(V + 1, np.int64)
    vidx = np.empty(total, np.int64)
    c = 0
    e = 0
    for v in vertices:
        if owner[v] == finger:
            for f in range(F):
                if incidence[f, v]:
                    vidx[e] = local[f]
                    e += 1
            c += 1
            vptr[c] = e
    return AT, vptr, vidx


@numba.njit(cache=True, nogil=True)
def _row(W, p, j, AT, S, rows, serial):
    """Row ``S[j] = A w_{p,j}`` (all facets of the finger), computed once per point.

    Summed over the wrench coordinates in order, like :func:`_margin`, so both give the same
    floats; the loop over facets vectorizes."""
    if rows[j] != serial:
        w, K = AT.shape
        out = S[j]
        x = W[p, j, 0]
        for k in range(K):
            out[k] = 0.0 + AT[0, k] * x
        for d in range(1, w):
            x = W[p, j, d]
            for k in range(K):
                out[k] += AT[d, k] * x
        rows[j] = serial


@numba.njit(cache=True, nogil=True)
def _margin(W, p, j, AT, k, S, rows, serial):
    """``a_k . w_{p,j}``: from the row when it exists, else alone (same floats as :func:`_row`)."""
    if rows[j] == serial:
        return S[j, k]
    s = 0.0 + AT[0, k] * W[p, j, 0]
    for d in range(1, AT.shape[0]):
        s += AT[d, k] * W[p, j, d]
    return s


@numba.njit(cache=True, nogil=True)
def _serve(W, p, j, AT, vptr, vidx, v, r, S, rows, serial, killer):
    """Whether wrench ``j`` of point ``p`` lies beyond every facet of vertex ``v``.

    Returns the smallest margin ``a_k . w - r`` over the facets of ``v`` when it does (exactly
    the reference's float values), else ``-1`` after recording the facet that failed in
    ``killer[v, j]``, which is tried first next time (alone, without the row)."""
    kill = killer[v, j]
    if kill >= 0 and _margin(W, p, j, AT, vidx[kill], S, rows, serial) < r:
        return -1.0
    _row(W, p, j, AT, S, rows, serial)
    low = np.inf
    row = S[j]
    for e in range(vptr[v], vptr[v + 1]):
        s = row[vidx[e]]
        if s < r:
            killer[v, j] = e
            return -1.0
        low = min(low, s - r)
    return low


@numba.njit(cache=True, nogil=True)
def _vertex_test(W, p, nbrs, nn, AT, vptr, vidx, r, slack, S, rows, serial, killer, J, M, first):
    """The ``vertex`` test of point ``p``; ``nbrs[:nn]`` are its accepted neighbours (the point
    that discovered it first).

    ``J[p, v]`` is the wrench of ``p`` that serves vertex ``v`` and ``M[p, v]`` a lower bound of
    its margin. A vertex is settled without any facet when a neighbour's serving wrench moved
    less than that neighbour's margin (``a_k`` are unit vectors, so ``a_k . w`` moves at most
    ``|dw|``), with ``slack`` to spare for rounding; else it is decided from the margins.
    Returns the rejecting vertex, or -1 when ``p`` is accepted."""
    m, w = W.shape[1], W.shape[2]
    V = vptr.shape[0] - 1
    for vv in range(V):
        v = (first + vv) % V
        start = -1
        settled = False
        for t in range(nn):  # certificates of the accepted neighbours, the BFS parent first
            q = nbrs[t]
            j = J[q, v]
            d = 0.0
            for c in range(w):
                x = W[p, j, c] - W[q, j, c]
                d += x * x
            d = np.sqrt(d)
            if d <= M[q, v] - slack:
                J[p, v] = j
                M[p, v] = M[q, v] - d
                settled = True
                break
            if start < 0:
                start = j
        if settled:
            continue
        start = max(start, 0)
        # cheap rejection first: every wrench fails its last failing facet of v
        dead = True
        for j in range(m):
            kill = killer[v, j]
            if kill < 0 or _margin(W, p, j, AT, vidx[kill], S, rows, serial) >= r:
                dead = False
                break
        if dead:
            return v
        served = False
        for jj in range(m):
            j = (start + jj) % m
            low = _serve(W, p, j, AT, vptr, vidx, v, r, S, rows, serial, killer)
            if low >= 0.0:
                J[p, v] = j
                M[p, v] = low
                served = True
                break
        if not served:
            return v
    return -1


@numba.njit(cache=True, nogil=True)
def _paper_test(W, p, AT, r, S, rows, serial, first):
    """The ``paper`` test of point ``p``: every facet of the finger has some wrench beyond it.

    The facet that rejected the last point is tried first, alone; then every row. Returns the
    rejecting facet, or -1 when ``p`` is accepted."""
    m = W.shape[1]
    K = AT.shape[1]
    if K == 0:
        return -1
    reach = False
    for j in range(m):
        if _margin(W, p, j, AT, first, S, rows, serial) >= r:
            reach = True
            break
    if not reach:
        return first
    for j in range(m):
        _row(W, p, j, AT, S, rows, serial)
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
def _accepted_neighbours(indptr, indices, accepted, p, parent, nbrs):
    """Fill ``nbrs`` with the accepted neighbours of ``p``, ``parent`` first; returns their count."""
    if parent < 0:
        return 0
    nbrs[0] = parent
    nn = 1
    for e in range(indptr[p], indptr[p + 1]):
        q = indices[e]
        if q != parent and accepted[q] and nn < nbrs.shape[0]:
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
    J = np.empty((N, vmax), np.int64)  # vertex certificates of accepted points (rows written first)
    M = np.empty((N, vmax))
    tests = 0
    for i in range(n):
        AT, vptr, vidx = _finger_planes(normals, incidence, owner, vertices, i)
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
        while head < tail:
            p = queue[head]
            par = parent[head]
            head += 1
            if use_mask and not mask[i, p]:
                continue
            tests += 1
            serial += 1
            ok = True
            if test == 0:
                bad = _paper_test(W, p, AT, r, S, rows, serial, first)
                if bad >= 0:
                    first = bad
                    ok = False
            else:
                nn = _accepted_neighbours(indptr, indices, accepted[i], p, par, nbrs)
                bad = _vertex_test(W, p, nbrs, nn, AT, vptr, vidx, r, slack, S, rows, serial, killer, J, M, first)
                if bad >= 0:
                    first = bad
                    ok = False
            if ok:
                accepted[i, p] = True
                for e in range(indptr[p], indptr[p + 1]):
                    q = indices[e]
                    if marked[q] != i + 1:
                        marked[q] = i + 1
                        queue[tail] = q
                        parent[tail] = p
                        tail += 1
    return accepted, tests
