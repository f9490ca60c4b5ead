"""Batched grasp quality of grasp-space cells: facet planes from wrench triples, or Qhull per cell.

:func:`batched_quality` evaluates ``Q`` for many cells at once from candidate facet planes (wrench
triples, kept when every wrench lies on one side; ``Q`` is the smallest offset), in agreement
with Qhull to round-off; from ``QHULL_FROM_FINGERS`` fingers :func:`quality_and_normal` calls
Qhull per cell instead (the triples grow as ``p^3 m^3``).
"""

from __future__ import annotations

import functools
from itertools import combinations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ... import defaults
from ...errors import InvalidParameterError
from ...limits import check_memory, memory_budget

__all__ = ["batched_quality", "quality_and_normal"]

#: From this many fingers, :func:`quality_and_normal` calls Qhull per cell (``reach_icr.defaults``).
QHULL_FROM_FINGERS: int = defaults.GS_QHULL_FROM_FINGERS


# ---------------------------------------------------------------------------------------------
# batched quality
def _n_triples(p: int, m: int) -> int:
    """``len(_triples(p, m))``, without building them."""
    fan = m - 1 + (1 if m > 2 else 0)
    return p * fan * (p - 1) * m + (p * (p - 1) * (p - 2) // 6) * m**3


@functools.lru_cache(maxsize=32)
def _triples(p: int, m: int) -> np.ndarray:
    """Candidate facet triples of ``p`` contacts with ``m`` coplanar rays each: ``(T, 3)`` int.

    Two wrenches of one contact can share a hull facet only along an edge of that contact's planar
    fan (consecutive rays, or the two boundary rays); three wrenches of one contact span a plane
    through the origin, which is never a facet of a force-closure hull and not needed otherwise.
    """
    k = p * m
    out = []
    fan = [(a, a + 1) for a in range(m - 1)] + ([(0, m - 1)] if m > 2 else [])
    for i in range(p):
        for a, b in fan:
            for j in range(k):
                if j // m != i:
                    out.append((i * m + a, i * m + b, j))
    for fi, fj, fl in combinations(range(p), 3):
        for a in range(m):
            for b in range(m):
                for c in range(m):
                    out.append((fi * m + a, fj * m + b, fl * m + c))
    arr = np.array(out, np.int64).reshape(-1, 3)
    arr.setflags(write=False)
    return arr


def batched_quality(wrenches, n_fingers: int, chunk: int = 32,
                    facet_tol: float = defaults.FACET_TOL) -> tuple[np.ndarray, np.ndarray]:
    """Quality ``Q`` of many 2D grasps at once, with the nearest facet's normal.

    Args:
        wrenches: ``(B, p * m, 3)`` float: per grasp the stacked primitive wrenches of its ``p``
            contacts, ``m`` per contact, contact by contact.
        n_fingers: ``p``.
        chunk: grasps per vectorized block (memory ``~ chunk * T * p*m`` floats).
        facet_tol: a wrench within this distance of a plane counts as on it.

    Returns:
        ``(Q (B,) float, normal (B, 3) float)``: ``Q`` as :func:`reach_icr.geometry.closure.grasp_quality`
        (distance to the nearest facet, ``<= 0`` when not force closure, 0 when degenerate) and
        the outward unit normal of the nearest facet (NaN when there is none).
    """
    W = np.asarray(wrenches, dtype=float)
    B, k, w = W.shape
    if w != 3 or k % n_fingers:
        raise InvalidParameterError(f"batched_quality needs (B, p*m, 3) wrenches, got {W.shape}")
    per_grasp = 8.0 * (k + 8) * _n_triples(int(n_fingers), k // int(n_fingers))  # S, n, e1, e2... per grasp
    check_memory(per_grasp, f"the grasp-space facet table ({n_fingers} fingers x {k // int(n_fingers)} "
                 "primitive wrenches)", "--edges")
    chunk = int(max(1, min(chunk, memory_budget() // 4 // max(per_grasp, 1))))
    tri = _triples(int(n_fingers), k // int(n_fingers))
    q = np.zeros(B)
    nrm = np.full((B, 3), np.nan)
    for s in range(0, B, chunk):
        Wc = W[s : s + chunk]
        Wt = Wc.transpose(0, 2, 1)  # (b, 3, k): reductions then run over long contiguous rows
        P0 = Wt[:, :, tri[:, 0]]
        e1 = Wt[:, :, tri[:, 1]] - P0
        e2 = Wt[:, :, tri[:, 2]] - P0
        nx = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
        ny = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
        nz = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        n = np.stack([nx, ny, nz], axis=1)  # (b, 3, T)
        nn = np.sqrt(nx * nx + ny * ny + nz * nz)
        ok = nn > 1e-12
        n /= np.where(ok, nn, 1.0)[:, None, :]
        d = (n * P0).sum(axis=1)  # (b, T)
        S = Wc @ n  # (b, k, T)
        hi = S.max(axis=1) - d
        lo = S.min(axis=1) - d
        off_pos = np.where(ok & (hi <= facet_tol), d, np.inf)  # outward normal +n
        off_neg = np.where(ok & (lo >= -facet_tol), -d, np.inf)  # outward normal -n
        flip = off_neg < off_pos
        off = np.where(flip, off_neg, off_pos)
        j = np.argmin(off, axis=1)
        rows = np.arange(len(Wc))
        best = off[rows, j]
        found = np.isfinite(best)
        sign = np.where(flip[rows, j], -1.0, 1.0)
        q[s : s + chunk] = np.where(found, best, 0.0)
        nrm[s : s + chunk] = np.where(found[:, None], n[rows, :, j] * sign[:, None], np.nan)
    return q, nrm


def _qhull_quality(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`batched_quality`'s result computed with one Qhull call per grasp."""
    B = len(W)
    q = np.zeros(B)
    nrm = np.full((B, 3), np.nan)
    for b in range(B):
        try:
            eq = ConvexHull(W[b]).equations
        except QhullError:
            continue  # degenerate (lower-dimensional) set: Q = 0, no facet
        j = int(np.argmax(eq[:, -1]))
        q[b] = -eq[j, -1]
        nrm[b] = eq[j, :3]
    return q, nrm


def quality_and_normal(wrenches, n_fingers: int, chunk: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Quality and nearest-facet normal of many 2D grasps, by the faster method for ``p``.

    :func:`batched_quality` for ``p <= QHULL_FROM_FINGERS - 1`` (its candidate facet triples
    grow as ``p^3 m^3``); one Qhull call per grasp above (about 0.1 ms each).

    Args:
        wrenches: ``(B, p * m, 3)`` float.
        n_fingers: ``p``.
        chunk: grasps per vectorized block of :func:`batched_quality`.

    Returns:
        ``(Q (B,) float, normal (B, 3) float)`` as :func:`batched_quality`.
    """
    W = np.asarray(wrenches, dtype=float)
    if int(n_fingers) >= QHULL_FROM_FINGERS:
        if W.ndim != 3 or W.shape[2] != 3:
            raise InvalidParameterError(f"quality_and_normal needs (B, p*m, 3) wrenches, got {W.shape}")
        return _qhull_quality(W)
    return batched_quality(W, n_fingers, chunk=chunk)
