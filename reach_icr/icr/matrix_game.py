"""Small matrix games solved exactly by a dense tableau simplex (numba), for the ``convex`` test.

The game ``max_lambda min_k (lambda^T G)_k`` over the mixed strategies ``lambda`` of the ``m``
rows (a point's primitive wrenches) against the columns (a hull vertex's facets) has value
``>= 0`` iff some convex combination of the wrenches lies beyond every facet. The compiled
``convex`` test (:mod:`reach_icr.icr.convex_stages`) asks it for the pairs its closed forms
leave open; games have at most a few tens of columns and ``m`` rows (7 with the default cone),
so a dense tableau with Dantzig's rule, then Bland's (which cannot cycle), beats a general LP
solver's call overhead by far. ``tests/test_convex_kernel.py`` checks both strategies against
HiGHS.

Only :func:`solve_game` is called from other modules; it calls nothing outside this one.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["solve_game"]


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

