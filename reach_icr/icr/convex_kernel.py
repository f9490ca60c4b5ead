"""Compiled region growth with the ``convex`` inclusion test (numba), a small exact LP per vertex.

The ``convex`` test accepts a point when, for every hull vertex ``v`` of finger ``i``, some
convex combination ``lambda`` of the point's primitive wrenches lies beyond every facet incident
to ``v``: ``G_v^T lambda >= 0`` with ``G_v[j, k] = a_k . w_j - r``. The numpy reference
(:mod:`reach_icr.icr.growth_reference`) decides it in the same stages, in the same floats:

1. a single wrench beyond all of ``F_v`` serves ``v``;
2. a facet of ``F_v`` that no wrench reaches rules the point out;
3. pairs of wrenches in closed form serve ``v``;
4. pairs of facets (Ville's alternative, among the 16 most violated) rule the point out;
5. the rest is a matrix game: ``max_lambda min_k (lambda^T G_v)_k``, whose value is ``>= 0``
   iff ``v`` is served. The reference solves it with HiGHS; here a dense tableau simplex
   (Bland's rule, so it terminates) on ``max 1.y, (G_v + c) y <= 1, y >= 0`` gives both
   strategies, and each is re-checked on ``G_v`` itself: ``lambda`` with every margin at least
   ``tau`` accepts (a certificate), a facet mixture ``q`` with every wrench at most ``-tau``
   rejects (a certificate of the alternative). A game whose value lies within ``tau`` of zero
   is *ambiguous*: its point is decided afterwards by the reference's own code (HiGHS), so the
   two implementations agree there too.

As in the reference, a point that reaches stage 5 is passed through by the search whatever its
LP's verdict (the reference defers those LPs to one batch after the search), so the same points
are tested; each region is then the connected component of its seed in the accepted points.
"""

from __future__ import annotations

import numba
import numpy as np

from . import growth_reference

__all__ = ["ACCEPTED", "AMBIGUOUS", "DEAD", "PASSED", "grow_convex", "solve_game"]

#: Per-point status codes of :func:`grow_convex` (0: not tested).
DEAD, ACCEPTED, PASSED, AMBIGUOUS = 1, 2, 3, 4
#: Facets of a vertex that the pair-of-facets rejection looks at (the reference's ``top``).
_TOP = 16


@numba.njit(cache=True, nogil=True)
def _finger_planes(normals, incT, owner, vertices, finger):
    """``(AT (w, K), vptr (V+1,), vidx)``: the facets touching ``finger`` (normals as columns)
    and, per owned hull vertex, the local indices of its incident facets (CSR)."""
    k, F = incT.shape
    w = normals.shape[1]
    local = np.full(F, -1, np.int64)
    K = 0
    for f in range(F):
        for j in range(k):
            if owner[j] == finger and incT[j, f]:
                local[f] = K
                K += 1
                break
    AT = np.empty((w, K))
    for f in range(F):
        if local[f] >= 0:
            for d in range(w):
                AT[d, local[f]] = normals[f, d]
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
    return AT, vptr, vidx


@numba.njit(cache=True, nogil=True)
def _margins(W, p, AT, S):
    """``S[j] = A w_j`` for the wrenches of point ``p``, summed over the coordinates in order."""
    m, w = W.shape[1], W.shape[2]
    K = AT.shape[1]
    for j in range(m):
        y = W[p, j, 0]
        for k in range(K):
            S[j, k] = 0.0 + AT[0, k] * y
        for c in range(1, w):
            y = W[p, j, c]
            for k in range(K):
                S[j, k] += AT[c, k] * y


@numba.njit(cache=True, nogil=True)
def _single(S, m, r, vidx, a, b, kill):
    """Stage 1: one wrench lies beyond every facet ``vidx[a:b]``. ``kill[j]``: the facet position
    that ruled wrench ``j`` out last time (neighbouring points fail alike), tried first."""
    for j in range(m):
        e0 = kill[j]
        if e0 >= a and not S[j, vidx[e0]] >= r:
            continue
        good = True
        for e in range(a, b):
            if not S[j, vidx[e]] >= r:
                good = False
                kill[j] = e
                break
        if good:
            return True
    return False


@numba.njit(cache=True, nogil=True)
def _reachable(S, m, r, vidx, a, b):
    """Stage 2: every facet ``vidx[a:b]`` has some wrench beyond it."""
    for e in range(a, b):
        k = vidx[e]
        reach = False
        for j in range(m):
            if S[j, k] >= r:
                reach = True
                break
        if not reach:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _pair_interval(S, r, i, j, k, lo, hi):
    """The interval of ``theta`` with ``theta g_i + (1 - theta) g_j >= 0`` on facet ``k``, cut
    from ``[lo, hi]``; ``lo > hi`` when empty (the reference's closed form, the same floats)."""
    g1 = S[i, k] - r
    g2 = S[j, k] - r
    d = g1 - g2
    if d > 0:
        lo = max(lo, -g2 / d)
    elif d < 0:
        hi = min(hi, -g2 / d)
    elif not g2 >= 0:
        return 1.0, 0.0
    return lo, hi


@numba.njit(cache=True, nogil=True)
def _pair_serves(S, m, r, vidx, a, b, kill):
    """Stage 3: ``theta w_i + (1 - theta) w_j`` for some wrench pair lies beyond ``vidx[a:b]``.
    ``kill[p]``: the facet position that ruled pair ``p`` out last time, tried first."""
    p = -1
    for i in range(m):
        for j in range(i + 1, m):
            p += 1
            e0 = kill[p]
            if e0 >= a:
                lo, hi = _pair_interval(S, r, i, j, vidx[e0], 0.0, 1.0)
                if lo > hi:
                    continue
            lo, hi = 0.0, 1.0
            for e in range(a, b):  # lo only grows, hi only shrinks: settled once lo > hi
                lo, hi = _pair_interval(S, r, i, j, vidx[e], lo, hi)
                if lo > hi:
                    kill[p] = e
                    break
            if lo <= hi:
                return True
    return False


@numba.njit(cache=True, nogil=True)
def _worst_facets(S, m, r, vidx, a, b, cols, key):
    """The (at most ``_TOP``) facets of ``vidx[a:b]`` with the smallest best margin, in ascending
    order of it, ties in facet order (the first ``_TOP`` of a stable sort); returns their count,
    in ``cols``."""
    t = 0
    for e in range(a, b):
        k = vidx[e]
        best = S[0, k] - r
        for j in range(1, m):
            best = max(best, S[j, k] - r)
        if t == _TOP and not best < key[t - 1]:
            continue
        u = min(t, _TOP - 1)  # insert after every kept facet with a key <= best
        while u > 0 and key[u - 1] > best:
            key[u] = key[u - 1]
            cols[u] = cols[u - 1]
            u -= 1
        key[u] = best
        cols[u] = k
        t = min(t + 1, _TOP)
    return t


@numba.njit(cache=True, nogil=True)
def _pair_rejects(S, m, r, cols, t):
    """Stage 4: some mixture of two facets ``cols[:t]`` has every wrench strictly behind it (the
    reference's closed form and midpoint re-check, the same floats)."""
    for u in range(t):
        for z in range(u + 1, t):
            k1, k2 = cols[u], cols[z]
            lo, hi = 0.0, 1.0
            flat_ok = True
            for j in range(m):
                g1 = S[j, k1] - r
                g2 = S[j, k2] - r
                d = g1 - g2
                if d > 0:
                    hi = min(hi, -g2 / d)
                elif d < 0:
                    lo = max(lo, -g2 / d)
                elif not g2 < 0:
                    flat_ok = False
                if not flat_ok or lo >= hi:  # lo only grows, hi only shrinks: settled
                    break
            if not (flat_ok and lo < hi):
                continue
            mid = 0.5 * (lo + hi)
            worst = -np.inf
            for j in range(m):
                worst = max(worst, mid * (S[j, k1] - r) + (1 - mid) * (S[j, k2] - r))
            if worst < 0:
                return True
    return False


@numba.njit(cache=True, nogil=True)
def _tableau(G, cols, t, T, basis):
    """Fill ``T`` with the game's LP ``max 1.y``, ``(G + c) y <= 1``, slacks basic."""
    m = G.shape[0]
    gmin = np.inf
    for j in range(m):
        for u in range(t):
            gmin = min(gmin, G[j, cols[u]])
    c = 1.0 - gmin
    width = t + m + 1
    for j in range(m):
        for u in range(t):
            T[j, u] = G[j, cols[u]] + c
        for s in range(m):
            T[j, t + s] = 1.0 if s == j else 0.0
        T[j, width - 1] = 1.0
        basis[j] = t + j
    for u in range(width):
        T[m, u] = -1.0 if u < t else 0.0


@numba.njit(cache=True, nogil=True)
def _entering(T, m, width, bland):
    """The entering column: the most improving one (Dantzig), or the first (Bland); -1 at the optimum."""
    e, best = -1, -1e-12
    for u in range(width - 1):
        if T[m, u] < best:
            e, best = u, T[m, u]
            if bland:
                break
    return e


@numba.njit(cache=True, nogil=True)
def _simplex(T, basis, m, width):
    """Pivot ``T`` to the optimum: Dantzig's rule, then Bland's (which cannot cycle) after
    ``2 * width`` pivots. Returns False when it did not finish or lost its pivot."""
    for it in range(50 * width):
        e = _entering(T, m, width, it >= 2 * width)
        if e < 0:
            return True
        row, best = -1, np.inf
        for j in range(m):
            if T[j, e] > 1e-12:
                ratio = T[j, width - 1] / T[j, e]
                if ratio < best or (row >= 0 and ratio == best and basis[j] < basis[row]):
                    row, best = j, ratio
        if row < 0:
            return False
        piv = T[row, e]
        for u in range(width):
            T[row, u] /= piv
        for j in range(m + 1):
            f = T[j, e]
            if j != row and f != 0.0:
                for u in range(width):
                    T[j, u] -= f * T[row, u]
        basis[row] = e
    return False


@numba.njit(cache=True, nogil=True)
def solve_game(G, cols, t, T, basis, lam, q):
    """The matrix game ``max_lambda min_k (lambda^T G[:, cols[:t]])_k`` by a dense simplex.

    With ``P = G + c >= 1`` (``c = 1 - min G``), ``max 1.y`` s.t. ``P y <= 1``, ``y >= 0`` starts
    feasible at ``y = 0`` and is bounded. At the optimum ``1.y = 1 / (v + c)`` for the game's
    value ``v``; ``q = y / 1.y`` is the facets' strategy and the slacks' reduced costs,
    normalised, are the wrenches' ``lambda``.

    Args:
        G: ``(m, K)`` margins; only the columns ``cols[:t]`` are used.
        T, basis: workspaces of at least ``(m + 1, t + m + 1)`` and ``(m,)``.
        lam, q: outputs, ``(m,)`` and ``(t,)`` strategies (each sums to 1).

    Returns:
        False when the simplex did not finish (iteration cap, lost pivot); the strategies are
        then meaningless.
    """
    m = G.shape[0]
    width = t + m + 1
    _tableau(G, cols, t, T, basis)
    if not _simplex(T, basis, m, width):
        return False
    total = 0.0
    q[:t] = 0.0
    for j in range(m):
        if basis[j] < t:
            q[basis[j]] = max(T[j, width - 1], 0.0)
            total += q[basis[j]]
    dual = 0.0
    for j in range(m):
        lam[j] = max(T[m, t + j], 0.0)
        dual += lam[j]
    if not (total > 0.0 and dual > 0.0):
        return False
    q[:t] /= total
    lam[:] /= dual
    return True


@numba.njit(cache=True, nogil=True)
def _game_verdict(S, m, r, vidx, a, b, tau, ws):
    """Stage 5 for vertex facets ``vidx[a:b]``: 1 served (``lambda`` re-checked on every facet
    with margin ``tau``), -1 not (a facet mixture re-checked with every wrench ``-tau`` or
    further behind), 0 ambiguous.

    The game starts on the stage-4 facets (the most violated) and adds the facets its
    ``lambda`` fails until it is decided or holds them all: a rejection on some facets is a
    rejection, and an acceptance is checked on all of them."""
    G, cols, key, T, basis, lam, q, inset = ws
    n = b - a
    for e in range(a, b):
        k = vidx[e]
        inset[k] = False
        for j in range(m):
            G[j, k] = S[j, k] - r
    t = _worst_facets(S, m, r, vidx, a, b, cols, key)
    for u in range(t):
        inset[cols[u]] = True
    while True:
        if not solve_game(G, cols, t, T, basis, lam, q):
            if t == n:
                return 0
            t = _add_all(vidx, a, b, cols, t, inset)
            continue
        high = -np.inf
        for j in range(m):
            x = 0.0
            for u in range(t):
                x += q[u] * G[j, cols[u]]
            high = max(high, x)
        if high <= -tau:
            return -1
        added = t
        for e in range(a, b):  # lambda on every facet; the failed ones join the game
            k = vidx[e]
            x = 0.0
            for j in range(m):
                x += lam[j] * G[j, k]
            if x < tau and not inset[k]:
                inset[k] = True
                cols[added] = k
                added += 1
        if added == t:
            return 1 if _low(G, m, lam, vidx, a, b) >= tau else 0
        t = added


@numba.njit(cache=True, nogil=True)
def _low(G, m, lam, vidx, a, b):
    """``min_k lambda . G[:, k]`` over the facets ``vidx[a:b]``."""
    low = np.inf
    for e in range(a, b):
        x = 0.0
        for j in range(m):
            x += lam[j] * G[j, vidx[e]]
        low = min(low, x)
    return low


@numba.njit(cache=True, nogil=True)
def _add_all(vidx, a, b, cols, t, inset):
    """Every facet of ``vidx[a:b]`` joins the game's columns; returns their count."""
    for e in range(a, b):
        k = vidx[e]
        if not inset[k]:
            inset[k] = True
            cols[t] = k
            t += 1
    return t


@numba.njit(cache=True, nogil=True)
def _classify(S, m, r, vptr, vidx, tau, served, ws, kill1, kill3):
    """Status of one point whose margins are ``S``: the five stages, every vertex's cheap stages
    before any game (a point ruled out by stage 2 or 4 is not passed through, whatever its LPs).
    ``ws``: the workspaces ``(G, cols, key, T, basis, lam, q, inset)``."""
    cols, key = ws[1], ws[2]
    V = vptr.shape[0] - 1
    left = 0
    for v in range(V):
        served[v] = _single(S, m, r, vidx, vptr[v], vptr[v + 1], kill1[v])
        left += not served[v]
    if left == 0:
        return ACCEPTED
    for v in range(V):
        if not served[v] and not _reachable(S, m, r, vidx, vptr[v], vptr[v + 1]):
            return DEAD
    for v in range(V):
        if not served[v] and m >= 2 and _pair_serves(S, m, r, vidx, vptr[v], vptr[v + 1], kill3[v]):
            served[v] = True
    for v in range(V):
        if not served[v]:
            t = _worst_facets(S, m, r, vidx, vptr[v], vptr[v + 1], cols, key)
            if _pair_rejects(S, m, r, cols, t):
                return DEAD
    status = ACCEPTED
    for v in range(V):
        if not served[v]:
            verdict = _game_verdict(S, m, r, vidx, vptr[v], vptr[v + 1], tau, ws)
            if verdict < 0:
                return PASSED
            if verdict == 0:
                status = AMBIGUOUS
    return status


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
        served = np.zeros(max(V, 1), np.bool_)
        ws = (np.empty((m, K)), np.empty(K, np.int64), np.empty(K), np.empty((m + 1, K + m + 1)),
              np.empty(m, np.int64), np.empty(m), np.empty(K), np.zeros(K, np.bool_))
        kill1 = np.full((max(V, 1), m), -1, np.int64)  # per vertex: stage 1's last rejecting facets
        kill3 = np.full((max(V, 1), max(m * (m - 1) // 2, 1)), -1, np.int64)  # and stage 3's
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
            _margins(W, p, AT, S)
            st = _classify(S, m, r, vptr, vidx, tau, served, ws, kill1, kill3)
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
