"""Compiled kernels of the ``paper`` extension (numba): Eq. 1's ``M_i`` membership, cone containment
and the hull case's batched gauge simplex.

Both are "is this row on the right side of every plane" questions over thousands of rows and
hundreds to tens of thousands of planes, which numpy answers a chunk of planes at a time for all
rows still alive. Here each row stops at its first failing plane, tried first where the previous
row failed (neighbouring wrenches fail alike). The dot products are summed over the coordinates
in order; the verdicts are those of the numpy code in :mod:`.paper` and :mod:`.cones`, which
stays the reference (``tests/test_extension_kernels.py``) and runs without numba.

:func:`gauge_simplex` is :func:`.gauge._gauge_simplex_numpy` one candidate at a time (the same
pivot rules; sums in another order, so a tie may pivot differently): its bounds are rigorous
whatever the pivots did, and the answers do not depend on which candidates it settles.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["beyond_groups", "gauge_simplex", "in_cone", "warm_up"]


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


@numba.njit(cache=True, nogil=True)
def _column(Wc, b, V, q, col):
    """Column ``q`` of candidate ``b``'s gauge LP (``lam``, ``mu``, then the artificial unit columns)."""
    m, w = Wc.shape[1], Wc.shape[2]
    k = V.shape[0]
    for r in range(w + 1):
        col[r] = 0.0
    if q < m:
        for r in range(w):
            col[r] = Wc[b, q, r]
        col[w] = 1.0
    elif q < m + k:
        for r in range(w):
            col[r] = V[q - m, r]
    else:
        col[q - m - k] = 1.0


@numba.njit(cache=True, nogil=True)
def _solve_square(M, rhs, out, transpose):
    """``M x = rhs`` (or ``M^T x = rhs``) by Gaussian elimination with partial pivoting into
    ``out``; False when a pivot is zero (the caller then certifies nothing)."""
    n = M.shape[0]
    A = np.empty((n, n + 1))
    for r in range(n):
        for c in range(n):
            A[r, c] = M[c, r] if transpose else M[r, c]
        A[r, n] = rhs[r]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if A[p, c] == 0.0:
            return False
        for t in range(c, n + 1):
            A[c, t], A[p, t] = A[p, t], A[c, t]
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            for t in range(c, n + 1):
                A[r, t] -= f * A[c, t]
    for r in range(n - 1, -1, -1):
        acc = A[r, n]
        for t in range(r + 1, n):
            acc -= A[r, t] * out[t]
        out[r] = acc / A[r, r]
    return True


@numba.njit(cache=True, nogil=True)
def _price(Wc, b, V, basis, Binv, cost, pi):
    """Duals ``pi`` of the basis and Dantzig pricing: the first column of most negative reduced
    cost, or -1 when none is below ``-1e-10`` (optimal)."""
    m, w = Wc.shape[1], Wc.shape[2]
    k, nr = V.shape[0], w + 1
    for s in range(nr):
        acc = 0.0
        for r in range(nr):
            acc += cost[basis[r]] * Binv[r, s]
        pi[s] = acc
    best, q = np.inf, -1
    for j in range(m):
        acc = 0.0
        for c in range(w):
            acc += Wc[b, j, c] * pi[c]
        if -acc - pi[w] < best:
            best, q = -acc - pi[w], j
    for j in range(k):
        acc = 0.0
        for c in range(w):
            acc += pi[c] * V[j, c]
        if cost[m + j] - acc < best:
            best, q = cost[m + j] - acc, m + j
    for r in range(nr):
        if cost[m + k + r] - pi[r] < best:
            best, q = cost[m + k + r] - pi[r], m + k + r
    return q if best < -1e-10 else -1


@numba.njit(cache=True, nogil=True)
def _pivot(Wc, b, V, q, Binv, xB, basis, tmp):
    """Column ``q`` enters: ratio test (the first smallest ratio over ``d > 1e-9``) and the eta
    update of ``Binv``; False when no row limits it (round-off: the objective is bounded below)."""
    nr = Binv.shape[0]
    col, d, rowp = tmp[0], tmp[1], tmp[2]
    _column(Wc, b, V, q, col)
    for r in range(nr):
        acc = 0.0
        for s in range(nr):
            acc += Binv[r, s] * col[s]
        d[r] = acc
    lr, theta = -1, np.inf
    for r in range(nr):
        if d[r] > 1e-9 and xB[r] / d[r] < theta:
            lr, theta = r, xB[r] / d[r]
    if lr < 0:
        return False
    for r in range(nr):
        xB[r] -= theta * d[r]
    xB[lr] = theta
    for s in range(nr):
        rowp[s] = Binv[lr, s] / d[lr]
    for r in range(nr):
        for s in range(nr):
            Binv[r, s] -= d[r] * rowp[s]
    for s in range(nr):
        Binv[lr, s] = rowp[s]
    basis[lr] = q
    return True


@numba.njit(cache=True, nogil=True)
def _checked_gauge(Wc, b, V, basis, Bm, x):
    """``sum mu`` of the basis re-solved from scratch (into ``Bm``, ``x``), if it passes the check
    of :func:`.gauge._gauge_simplex_numpy` (``lam, mu >= 0`` after clearing values in
    ``[-1e-14, 0)``, residual ``<= 1e-11``), else inf."""
    m, nr = Wc.shape[1], Bm.shape[0]
    k = V.shape[0]
    rhs = np.zeros(nr)
    rhs[nr - 1] = 1.0
    for r in range(nr):
        _column(Wc, b, V, basis[r], Bm[:, r])
    if not _solve_square(Bm, rhs, x, False):
        return np.inf
    for r in range(nr):
        if basis[r] >= m + k or (x[r] < 0.0 and x[r] >= -1e-14):
            x[r] = 0.0
        if not (np.isfinite(x[r]) and x[r] >= 0.0):
            return np.inf
    gv = 0.0
    for r in range(nr):
        acc = 0.0
        for s in range(nr):
            acc += Bm[r, s] * x[s]
        if not abs(acc - rhs[r]) <= 1e-11:
            return np.inf
        if basis[r] >= m:
            gv += x[r]
    return gv


@numba.njit(cache=True, nogil=True)
def _dual_bound(Wc, b, V, basis, cost, Bm, pi):
    """Weak-duality bound ``-h_p(y) / h_V(y)`` of the basis's duals ``y`` (re-solved from ``Bm``,
    the basis matrix), or -inf when ``h_V(y) <= 0``."""
    m, w = Wc.shape[1], Wc.shape[2]
    cb = np.empty(w + 1)
    for r in range(w + 1):
        cb[r] = cost[basis[r]]
    if not _solve_square(Bm, cb, pi, True):
        return -np.inf
    hp, hV, finite = -np.inf, -np.inf, True
    for c in range(w):
        finite &= np.isfinite(pi[c])
    for j in range(m):
        acc = 0.0
        for c in range(w):
            acc += Wc[b, j, c] * pi[c]
        hp = max(hp, acc)
    for j in range(V.shape[0]):
        acc = 0.0
        for c in range(w):
            acc += V[j, c] * pi[c]
        hV = max(hV, acc)
    return -hp / hV if finite and hV > 0.0 else -np.inf


@numba.njit(cache=True, nogil=True)
def gauge_simplex(Wc, V, max_iter, big):
    """:func:`.gauge._gauge_simplex_numpy` compiled: ``(g (B,), lb (B,))`` for ``Wc (B, m, w)``
    and ``V (k, w)`` (the checked gauge of the final basis, inf where the check fails; the dual
    bound, -inf where it does not hold)."""
    B, m, w = Wc.shape
    k, nr = V.shape[0], w + 1
    g = np.full(B, np.inf)
    lb = np.full(B, -np.inf)
    if k == 0:
        return g, lb
    cost = np.zeros(m + k + nr)
    cost[m : m + k] = 1.0
    cost[m + k :] = big
    basis = np.empty(nr, np.int64)
    Binv = np.empty((nr, nr))
    xB = np.empty(nr)
    pi = np.empty(nr)
    tmp = np.empty((3, nr))
    Bm = np.empty((nr, nr))
    for b in range(B):
        for r in range(nr):  # big-M start: the artificial columns
            basis[r] = m + k + r
            xB[r] = 1.0 if r == w else 0.0
            for s in range(nr):
                Binv[r, s] = 1.0 if r == s else 0.0
        for _ in range(max_iter):
            q = _price(Wc, b, V, basis, Binv, cost, pi)
            if q < 0 or not _pivot(Wc, b, V, q, Binv, xB, basis, tmp):
                break
        g[b] = _checked_gauge(Wc, b, V, basis, Bm, tmp[0])
        lb[b] = _dual_bound(Wc, b, V, basis, cost, Bm, pi)
    return g, lb


def warm_up() -> None:
    """Compile the kernels for the argument types the extension passes (read-only arrays)."""
    from ...jit import frozen

    X = frozen(np.eye(3), float)
    cols = frozen(np.arange(3), np.int64)
    beyond_groups(X, X, 0.5, cols, frozen([0], np.int64), frozen([3], np.int64))
    for strict in (True, False):
        in_cone(X, X, frozen(np.zeros(3), float), frozen(np.ones(3, bool), bool), strict)
    gauge_simplex(frozen(np.ones((1, 2, 3)), float), X, 2, 1e3)
