"""Compiled plane checks of the ``paper`` extension (numba): Eq. 1's ``M_i`` membership and cone containment.

Both are "is this row on the right side of every plane" questions over thousands of rows and
hundreds to tens of thousands of planes, which numpy answers a chunk of planes at a time for all
rows still alive. Here each row stops at its first failing plane, tried first where the previous
row failed (neighbouring wrenches fail alike). The dot products are summed over the coordinates
in order; the verdicts are those of the numpy code in :mod:`.paper` and :mod:`.cones`, which
stays the reference (``tests/test_extension_kernels.py``) and runs without numba.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["beyond_groups", "in_cone", "warm_up"]


@numba.njit(cache=True, nogil=True)
def _dot(X, p, N, k):
    w = X.shape[1]
    x = X[p, 0] * N[k, 0]
    for c in range(1, w):
        x += X[p, c] * N[k, c]
    return x


@numba.njit(cache=True, nogil=True)
def _beyond_all(X, p, N, r, cols, a, b, kill):
    """``N[cols[e]] . X[p] >= r`` for every ``e`` in ``[a, b)``; ``kill[0]``: the last failing ``e``."""
    e0 = kill[0]
    if a <= e0 < b and not _dot(X, p, N, cols[e0]) >= r:
        return False
    for e in range(a, b):
        if not _dot(X, p, N, cols[e]) >= r:
            kill[0] = e
            return False
    return True


@numba.njit(cache=True, nogil=True)
def beyond_groups(X, N, r, cols, starts, ends):
    """Eq. 1 per row of ``X (n, w)``: ``(level 1, level 2)`` bool ``(n,)`` each.

    Level 1: ``N[k] . x >= r`` for every plane ``k`` of ``N (K, w)``; level 2: that holds for
    every plane ``cols[starts[g]:ends[g]]`` of some group ``g``."""
    n = X.shape[0]
    K = N.shape[0]
    G = starts.shape[0]
    lvl1 = np.zeros(n, np.bool_)
    lvl2 = np.zeros(n, np.bool_)
    allc = np.arange(K)
    kill1 = np.zeros(1, np.int64)
    killg = np.full((max(G, 1), 1), -1, np.int64)
    for p in range(n):
        lvl1[p] = _beyond_all(X, p, N, r, allc, 0, K, kill1)
        for g in range(G):
            if _beyond_all(X, p, N, r, cols, starts[g], ends[g], killg[g]):
                lvl2[p] = True
                break
    return lvl1, lvl2


@numba.njit(cache=True, nogil=True)
def in_cone(Y, N, lim, alive, strict):
    """Rows ``p`` of ``Y (B, d)`` with ``alive[p]`` that lie on the inner side of every plane of
    ``N (F, d)``: ``N[k] . y < -lim[p]`` (``strict``) or ``<= lim[p]``. Returns ``(B,)`` bool."""
    B = Y.shape[0]
    F = N.shape[0]
    out = np.zeros(B, np.bool_)
    kill = 0
    for p in range(B):
        if not alive[p]:
            continue
        lp = lim[p]
        if F:
            x = _dot(Y, p, N, kill)
            if (not x < -lp) if strict else (not x <= lp):
                continue
        ok = True
        for k in range(F):
            x = _dot(Y, p, N, k)
            if (not x < -lp) if strict else (not x <= lp):
                ok = False
                kill = k
                break
        out[p] = ok
    return out


def warm_up() -> None:
    """Compile both kernels for the argument types the extension passes (read-only arrays)."""
    from ...jit import frozen

    X = frozen(np.eye(3), float)
    cols = frozen(np.arange(3), np.int64)
    beyond_groups(X, X, 0.5, cols, frozen([0], np.int64), frozen([3], np.int64))
    for strict in (True, False):
        in_cone(X, X, frozen(np.zeros(3), float), frozen(np.ones(3, bool), bool), strict)
