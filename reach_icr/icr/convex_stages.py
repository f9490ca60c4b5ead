"""The five stages of the ``convex`` inclusion test for one point (numba), in the reference's floats.

For one point with margins ``S[j, k] = a_k . w_j`` (its ``m`` primitive wrenches against the
facets of finger ``i``) and each hull vertex ``v`` of the finger with facets ``F_v``
(:func:`classify`, the order of :mod:`reach_icr.icr.growth_reference`'s convex test):

1. a single wrench beyond all of ``F_v`` serves ``v``;
2. a facet of ``F_v`` that no wrench reaches rules the point out;
3. pairs of wrenches in closed form serve ``v``;
4. pairs of facets (Ville's alternative, among the ``_TOP`` most violated) rule the point out;
5. the rest is a matrix game (:func:`~reach_icr.icr.matrix_game.solve_game`) whose strategies are
   re-checked on ``G_v = S - r`` itself: ``lambda`` with every margin at least ``tau`` accepts,
   a facet mixture with every wrench at most ``-tau`` rejects, anything closer is ``AMBIGUOUS``
   and left to the reference's HiGHS LP (:mod:`reach_icr.icr.convex_kernel`).

Most points are decided before any full margin is computed (:func:`screen`, from certificates of
the points tested before: the wrench that served each vertex, the facet that ruled each wrench out,
facets that no wrench reached): it computes only the margins those certificates need, in the same
floats, and returns exactly what stages 1-2 would. The rest get their full margins and
:func:`classify` goes on from the vertex where the screen stopped.

The status codes are the kernel's per-point record: ``DEAD`` (stage 2 or 4: not tested further,
not grown through), ``ACCEPTED``, ``PASSED`` (a game rejected it: grown through, as the reference
defers those LPs, but not in the region) and ``AMBIGUOUS``.
"""

from __future__ import annotations

import numba
import numpy as np

from .matrix_game import solve_game

__all__ = ["ACCEPTED", "AMBIGUOUS", "DEAD", "PASSED", "classify", "screen"]

#: Per-point status codes of :func:`classify` (0: not tested).
DEAD, ACCEPTED, PASSED, AMBIGUOUS = 1, 2, 3, 4
#: Facets of a vertex that the pair-of-facets rejection looks at (the reference's ``top``).
_TOP = 16


@numba.njit(cache=True, nogil=True)
def _single(S, m, r, vidx, a, b, kill):
    """Stage 1: the first wrench that lies beyond every facet ``vidx[a:b]``, or -1. ``kill[j]``:
    the facet position that ruled wrench ``j`` out last time (neighbouring points fail alike),
    tried first."""
    for j in range(m):
        e0 = kill[j]
        if e0 >= a and not S[j, vidx[e0]] >= r:
            continue
        for e in range(a, b):
            if not S[j, vidx[e]] >= r:
                kill[j] = e
                break
        else:
            return j
    return -1


@numba.njit(cache=True, nogil=True)
def _stage1(S, m, r, vptr, vidx, served, certs, start):
    """Stage 1 on the margins ``S`` for the vertices from ``start`` on (``served``, ``cert`` and
    ``kill1`` updated); True when every vertex is served."""
    cert, kill1 = certs[0], certs[1]
    every = True
    for v in range(vptr.shape[0] - 1):
        if v >= start:
            j = _single(S, m, r, vidx, vptr[v], vptr[v + 1], kill1[v])
            served[v] = j >= 0
            if j >= 0:
                cert[v] = j
        every &= served[v]
    return every


@numba.njit(cache=True, nogil=True)
def _unreachable(reach, vidx, a, b):
    """Stage 2: the first facet of ``vidx[a:b]`` that no wrench lies beyond (``reach[k] == 0``), or -1."""
    for e in range(a, b):
        if reach[vidx[e]] == 0:
            return vidx[e]
    return -1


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
def _remember(dead, k):
    """Put facet ``k`` first in the certificates ``dead`` (most recent first, no repeats)."""
    u = dead.shape[0] - 1
    for z in range(dead.shape[0]):
        if dead[z] == k:
            u = z
            break
    while u > 0:
        dead[u] = dead[u - 1]
        u -= 1
    dead[0] = k


@numba.njit(cache=True, nogil=True)
def classify(S, m, r, vptr, vidx, tau, served, ws, certs, start, reach):
    """Status of a point that :func:`screen` left undecided at vertex ``start - 1``, whose
    margins are ``S`` (``convex_kernel._margins``): ``served[:start]`` are stage 1's verdicts
    so far, the other vertices' are found here; then stages 2-5, every vertex's cheap stages
    before any game (a point ruled out by stage 2 or 4 is not passed through, whatever its LPs). ``ws``: the
    workspaces ``(G, cols, key, T, basis, lam, q, inset)``; ``certs``: as :func:`screen` reads
    them; ``reach[k]``: how many wrenches are beyond facet ``k``."""
    cols, key = ws[1], ws[2]
    _, _, kill3, dead = certs
    V = vptr.shape[0] - 1
    if _stage1(S, m, r, vptr, vidx, served, certs, start):  # only with start == 0: screen hands over
        return ACCEPTED                                      # at an unserved vertex start - 1
    for v in range(V):
        if not served[v]:
            k = _unreachable(reach, vidx, vptr[v], vptr[v + 1])
            if k >= 0:
                _remember(dead, k)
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
def screen(W, p, AT, B, acc, r, vptr, vidx, certs, served):
    """Stages 0 and 1 from certificates of earlier points: ``DEAD`` or ``ACCEPTED`` as the
    reference's stages would decide, else ``-1 - v``: vertex ``v`` is served by no single wrench
    (``served[:v + 1]`` are stage 1's verdicts; :func:`classify` goes on from there).

    Only the margins a certificate needs are computed, each summed over the coordinates in the
    order ``((0 + a_0 w_0) + a_1 w_1) + ...`` (the floats of ``convex_kernel._margins``): a facet
    ``dead[s]`` that no wrench of ``p`` reaches makes the point ``DEAD`` (stage 2 finds that
    facet's vertex unserved and unreached, or an earlier one); every vertex served by one wrench
    makes it ``ACCEPTED`` (stage 1). Per vertex the wrench that served it last (``cert[v]``) is
    tried first, each wrench first on the facet that ruled it out last (``kill1``), then on the
    vertex's block ``B[v]`` in one pass. The per-vertex loop is written without calls for 6D
    wrenches, so that no array reference is counted there (``_dead`` runs once per point, and
    other wrench spaces take ``_block``)."""
    cert, kill1, _, dead = certs
    m, w = W.shape[1], W.shape[2]
    if _dead(W, p, AT, r, dead):
        return DEAD
    for v in range(vptr.shape[0] - 1):
        a, b = vptr[v], vptr[v + 1]
        L = b - a
        served[v] = False
        for t in range(m):
            j = (cert[v] + t) % m
            e0 = kill1[v, j]
            if e0 >= a:  # the facet that ruled j out last, alone
                k = vidx[e0]
                x = 0.0 + AT[0, k] * W[p, j, 0]
                for c in range(1, w):
                    x += AT[c, k] * W[p, j, c]
                if not x >= r:
                    continue
            good = 0  # margins >= r (a NaN is not): counted in the vectorized pass, no branch
            if w == 6:  # one pass (the wrench space of 3D objects), the same sums
                y0, y1, y2, y3, y4, y5 = W[p, j, 0], W[p, j, 1], W[p, j, 2], W[p, j, 3], W[p, j, 4], W[p, j, 5]
                for e in range(L):
                    x = (((((0.0 + B[v, 0, e] * y0) + B[v, 1, e] * y1) + B[v, 2, e] * y2) + B[v, 3, e] * y3)
                         + B[v, 4, e] * y4) + B[v, 5, e] * y5
                    acc[e] = x
                    good += x >= r
            else:
                good = _block(W, p, j, B, v, L, acc, r)
            if good == L:
                cert[v] = j
                served[v] = True
                break
            for e in range(L):
                if not acc[e] >= r:
                    kill1[v, j] = a + e
                    break
        if not served[v]:
            return -1 - v
    return ACCEPTED


@numba.njit(cache=True, nogil=True)
def _block(W, p, j, B, v, L, acc, r):
    """``acc[:L]`` = the margins of wrench ``j`` of ``p`` on vertex ``v``'s block, coordinate by
    coordinate (any wrench dimension); returns how many are ``>= r``."""
    y = W[p, j, 0]
    for e in range(L):
        acc[e] = 0.0 + B[v, 0, e] * y
    for c in range(1, W.shape[2]):
        y = W[p, j, c]
        for e in range(L):
            acc[e] += B[v, c, e] * y
    good = 0
    for e in range(L):
        good += acc[e] >= r
    return good


@numba.njit(cache=True, nogil=True)
def _dead(W, p, AT, r, dead):
    """Some facet ``dead[s]`` (-1: none) has no wrench of point ``p`` beyond it."""
    m, w = W.shape[1], W.shape[2]
    for s in range(dead.shape[0]):
        k = dead[s]
        if k < 0:
            return False
        reach = False
        for j in range(m):
            x = 0.0 + AT[0, k] * W[p, j, 0]
            for c in range(1, w):
                x += AT[c, k] * W[p, j, c]
            if x >= r:
                reach = True
                break
        if not reach:
            return True
    return False
