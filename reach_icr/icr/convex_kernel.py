"""Compiled region growth with the ``convex`` inclusion test (numba), a small exact LP per vertex.

The ``convex`` test accepts a point when, for every hull vertex ``v`` of finger ``i``, some
convex combination ``lambda`` of the point's primitive wrenches lies beyond every facet incident
to ``v``: ``G_v^T lambda >= 0`` with ``G_v[j, k] = a_k . w_j - r``. This module runs the
breadth-first search and the finger planes; each point is decided by the five stages of
:mod:`reach_icr.icr.convex_stages` (a screen on the certificates of earlier points, which
settles most points on a few of their margins; else the full margins, closed forms, then a
matrix game by the dense simplex of :mod:`reach_icr.icr.matrix_game`, its strategies
re-checked with a margin ``tau``), the same stages in the same floats as the numpy reference
(:mod:`reach_icr.icr.growth_reference`). A game whose value lies within ``tau`` of zero is
*ambiguous*: its point is decided afterwards by the reference's own code (HiGHS), so the two
implementations agree there too.

As in the reference, a point that reaches stage 5 is passed through by the search whatever its
LP's verdict (the reference defers those LPs to one batch after the search), so the same points
are tested; each region is then the connected component of its seed in the accepted points.

The three modules' compiled functions call each other, and numba's on-disk cache keys each
function by its own file only: ``reach_icr.jit`` flushes the group's cache entries when any of
the three files changes (``jit.KERNEL_GROUPS``).
"""

from __future__ import annotations

import numba
import numpy as np

from . import growth_reference
from .convex_stages import ACCEPTED, AMBIGUOUS, DEAD, PASSED, classify, screen

__all__ = ["GAME_MARGIN", "grow", "grow_convex"]


@numba.njit(cache=True, nogil=True)
def _finger_planes(normals, incT, owner, vertices, finger):
    """``(AT (w, K), vptr (V+1,), vidx)``: the facets touching ``finger`` (normals as columns)
    and, per owned hull vertex, the local indices of its incident facets (CSR)."""
    k, F = incT.shape
    w = normals.shape[1]
    touch = np.zeros(F, np.bool_)
    for j in range(k):
        if owner[j] == finger:  # one pass over each owned row of the incidence
            for f in range(F):
                touch[f] |= incT[j, f]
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
    vptr, vidx = _vertex_facets(incT, owner, vertices, finger, local)
    return AT, vptr, vidx


@numba.njit(cache=True, nogil=True)
def _vertex_facets(incT, owner, vertices, finger, local):
    """``(vptr (V+1,), vidx)``: per hull vertex owned by ``finger``, the local indices ``local[f]``
    of its incident facets (CSR)."""
    F = incT.shape[1]
    V, total = 0, 0
    for v in vertices:
        if owner[v] == finger:
            V += 1
            for f in range(F):
                total += incT[v, f]
    vptr = np.zeros(V + 1, np.int64)
    vidx = np.empty(total, np.int64)
    c, e = 0, 0
    for v in vertices:
        if owner[v] == finger:
            for f in range(F):
                if incT[v, f]:
                    vidx[e] = local[f]
                    e += 1
            c += 1
            vptr[c] = e
    return vptr, vidx


#: Facets that no wrench of an earlier point reached, kept per finger for :func:`screen`.
_DEAD_CERTIFICATES = 4


@numba.njit(cache=True, nogil=True)
def _vertex_blocks(AT, vptr, vidx):
    """``B (V, w, L)``: per vertex ``v`` the normals of its facets ``vidx[vptr[v]:vptr[v + 1]]``
    as the columns ``B[v, :, :len]`` (padded to the longest, the padding never read), so that
    :func:`screen` checks a wrench against a vertex's facets in one vectorized pass."""
    V = vptr.shape[0] - 1
    w = AT.shape[0]
    L = 1
    for v in range(V):
        L = max(L, vptr[v + 1] - vptr[v])
    B = np.empty((V, w, L))
    for v in range(V):
        for c in range(w):
            for e in range(vptr[v], vptr[v + 1]):
                B[v, c, e - vptr[v]] = AT[c, vidx[e]]
    return B


@numba.njit(cache=True, nogil=True)
def _margins(W, p, AT, S, r, reach):
    """``S[j] = A w_j`` for the wrenches of point ``p``, summed over the coordinates in order
    (one pass per wrench in the 6D wrench space), and ``reach[k]``: how many of them are ``>= r``
    on facet ``k`` (stage 2 reads it)."""
    m, w = W.shape[1], W.shape[2]
    K = AT.shape[1]
    reach[:K] = 0
    for j in range(m):
        if w == 6:
            y0, y1, y2, y3, y4, y5 = W[p, j, 0], W[p, j, 1], W[p, j, 2], W[p, j, 3], W[p, j, 4], W[p, j, 5]
            for k in range(K):
                x = (((((0.0 + AT[0, k] * y0) + AT[1, k] * y1) + AT[2, k] * y2) + AT[3, k] * y3)
                     + AT[4, k] * y4) + AT[5, k] * y5
                S[j, k] = x
                reach[k] += x >= r
        else:
            y = W[p, j, 0]
            for k in range(K):
                S[j, k] = 0.0 + AT[0, k] * y
            for c in range(1, w):
                y = W[p, j, c]
                for k in range(K):
                    S[j, k] += AT[c, k] * y
            for k in range(K):
                reach[k] += S[j, k] >= r


@numba.njit(cache=True, nogil=True)
def _component(indptr, indices, seed, status, region, queue):
    """``region[:]`` = the connected component of ``seed`` in the ``ACCEPTED`` points."""
    region[:] = False
    region[seed] = True
    queue[0] = seed
    head, tail = 0, 1
    while head < tail:
        p = queue[head]
        head += 1
        for e in range(indptr[p], indptr[p + 1]):
            q = indices[e]
            if not region[q] and status[q] == ACCEPTED:
                region[q] = True
                queue[tail] = q
                tail += 1


@numba.njit(cache=True, nogil=True)
def grow_convex(W, indptr, indices, grasp, normals, incT, owner, vertices, r, mask, tau):
    """Grow every finger's region with the ``convex`` test.

    Args:
        W: ``(N, m, w)`` primitive wrenches of the object.
        indptr, indices: CSR neighbour graph of the ``N`` points.
        grasp: ``(n,)`` initial contacts.
        normals: ``(F, w)`` outward unit facet normals of the grasp hull.
        incT: ``(n*m, F)`` bool: wrench lies on facet (the hull's incidence, one row per wrench).
        owner: ``(n*m,)`` finger of each hull wrench.
        vertices: hull vertices (wrench indices).
        r: the threshold ``alpha * Q0``.
        mask: ``(n, N)`` candidate mask, or ``(0, 0)`` for none.
        tau: the margin a game's strategies must show to decide it (same units as ``r``).

    Returns:
        ``(status (n, N) int8, region (n, N) bool, tests_run)``: the status codes of the tested
        points, and each finger's region when none of its points is ``AMBIGUOUS`` (else the
        caller decides those and takes the component itself).
    """
    N, m, _ = W.shape
    n = grasp.shape[0]
    use_mask = mask.shape[0] > 0
    status = np.zeros((n, N), np.int8)
    region = np.zeros((n, N), np.bool_)
    marked = np.zeros(N, np.int64)
    queue = np.empty(N, np.int64)
    tests = 0
    for i in range(n):
        AT, vptr, vidx = _finger_planes(normals, incT, owner, vertices, i)
        K = AT.shape[1]
        V = vptr.shape[0] - 1
        S = np.empty((m, K))
        reach = np.empty(K, np.int64)
        served = np.zeros(max(V, 1), np.bool_)
        ws = (np.empty((m, K)), np.empty(K, np.int64), np.empty(K), np.empty((m + 1, K + m + 1)),
              np.empty(m, np.int64), np.empty(m), np.empty(K), np.zeros(K, np.bool_))
        B = _vertex_blocks(AT, vptr, vidx)
        acc = np.empty(B.shape[2])
        certs = (np.zeros(max(V, 1), np.int64),  # per vertex: the wrench that served it last
                 np.full((max(V, 1), m), -1, np.int64),  # per vertex: stage 1's last rejecting facets
                 np.full((max(V, 1), max(m * (m - 1) // 2, 1)), -1, np.int64),  # and stage 3's
                 np.full(_DEAD_CERTIFICATES, -1, np.int64))  # facets no wrench reached, latest first
        head, tail = 0, 1
        queue[0] = grasp[i]
        marked[grasp[i]] = i + 1
        ambiguous = False
        rejected = False
        while head < tail:
            p = queue[head]
            head += 1
            if use_mask and not mask[i, p]:
                continue
            tests += 1
            st = screen(W, p, AT, B, acc, r, vptr, vidx, certs, served)
            if st < 0:
                _margins(W, p, AT, S, r, reach)
                st = classify(S, m, r, vptr, vidx, tau, served, ws, certs, -st, reach)
            status[i, p] = st
            ambiguous |= st == AMBIGUOUS
            rejected |= st == PASSED
            if st == DEAD:
                continue
            for e in range(indptr[p], indptr[p + 1]):
                q = indices[e]
                if marked[q] != i + 1:
                    marked[q] = i + 1
                    queue[tail] = q
                    tail += 1
        if ambiguous:
            continue
        if rejected:
            _component(indptr, indices, grasp[i], status[i], region[i], queue)
        else:
            for t in range(tail):
                region[i, queue[t]] = status[i, queue[t]] == ACCEPTED
    return status, region, tests


#: The game margin ``tau``, relative to the wrenches' scale: well above HiGHS's own error on these
#: 7-variable games, so that every game decided here is decided the same way by the reference.
GAME_MARGIN = 1e-6


def grow(arrays: tuple, g: np.ndarray, hull, r: float, mask: np.ndarray) -> tuple:
    """Regions and the count of inclusion tests, as ``grow_reference(..., "convex", ...)`` returns
    them: the compiled search, then the reference's own HiGHS LP for the points whose game was
    ambiguous (usually none).

    Args:
        arrays: ``(W (N, m, w), indptr, indices)``: the object's wrenches and neighbour graph as
            the kernels take them (``regions._object_arrays``, made once per wrench set).
        g: ``(n,)`` initial contacts.
        hull: the grasp's :class:`~reach_icr.geometry.closure.GraspHull`.
        r: the threshold ``alpha * Q0`` (with the audit's relative slack taken off).
        mask: ``(n, N)`` read-only bool candidate mask, or ``(0, 0)`` for none.
    """
    from ..jit import frozen

    W, ip, ix = arrays
    tau = GAME_MARGIN * max(1.0, float(np.abs(hull.wrenches).max()))
    status, region, tests = grow_convex(
        W, ip, ix, frozen(g, np.int64), frozen(hull.normals, float), frozen(hull.incidence.T, bool),
        frozen(hull.owner, np.int64), frozen(hull.vertices, np.int64), float(r), mask, float(tau))
    regions = []
    for i in range(len(g)):
        todo = np.flatnonzero(status[i] == AMBIGUOUS)
        if not len(todo):
            regions.append(np.flatnonzero(region[i]))
            continue
        allowed = status[i] == ACCEPTED
        allowed[todo] = _reference_verdicts(W[todo], hull, i, r)
        regions.append(np.flatnonzero(growth_reference._component(ip, ix, int(g[i]), allowed)))
    return tuple(regions), int(tests)


def _reference_verdicts(Wp: np.ndarray, hull, finger: int, r: float) -> np.ndarray:
    """The reference's verdict on points ``Wp (P, m, w)`` of ``finger``: its closed forms, then
    its block HiGHS LP."""
    fp = growth_reference.finger_planes(hull, finger)
    ok, wait = growth_reference._include("convex", Wp, fp, r)
    if wait is not None:
        pos, blocks = wait
        feasible = growth_reference._lp_feasible(blocks)
        good = np.ones(len(Wp), bool)
        np.logical_and.at(good, pos, feasible)
        ok = ok.copy()
        ok[pos] = good[pos]
    return ok
