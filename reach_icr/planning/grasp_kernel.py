"""Compiled initial-grasp search (numba): the local climb and the start bounds of :mod:`reach_icr.planning.grasps`.

The search scores a grasp by the support-function bound ``min_d max_f H[g_f, d]`` over a fixed
set of directions (``H``: ``(N, D)``, a point's largest primitive wrench along each direction).
In numpy every move of the climb builds per-finger arrays (the ring's candidates, the other
fingers' maximum, the ``(|ring|, D)`` maximum and its minimum): some 30 small array operations
per finger and step. These kernels do the same in loops:

- :func:`climb`: the local search of ``reach_icr.planning.grasps._climb`` (moves to candidate
  points within the ring neighbourhood, best improving single-finger move first, ties to the
  first finger and the first ring point, improvement by more than ``1e-12``). A ring point's
  bound is abandoned once it cannot beat the best so far (``max`` and ``min`` are exact, so the
  chosen moves are the numpy code's, bit for bit).
- :func:`start_bounds`: the bound of each random start.

The numpy code in :mod:`reach_icr.planning.grasps` stays the reference and the fallback
(:func:`reach_icr.jit.numba_enabled`); ``tests/test_grasps.py`` asserts the same grasps.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["climb", "start_bounds"]


@numba.njit(cache=True, nogil=True)
def start_bounds(H, pts):
    """``(S,)`` support-function bound ``min_d max_f H[pts[s, f], d]`` of each grasp row of ``pts``."""
    S, n = pts.shape
    D = H.shape[1]
    out = np.empty(S)
    for s in range(S):
        v = np.inf
        for d in range(D):
            m = H[pts[s, 0], d]
            for f in range(1, n):
                x = H[pts[s, f], d]
                if x > m:
                    m = x
            if m < v:
                v = m
        out[s] = v
    return out


@numba.njit(cache=True, nogil=True)
def _others_max(cur, f, others):
    """``others[d] = max over fingers h != f of cur[h, d]`` (``-inf`` for one finger)."""
    n, D = cur.shape
    for d in range(D):
        m = -np.inf
        for h in range(n):
            if h != f and cur[h, d] > m:
                m = cur[h, d]
        others[d] = m


@numba.njit(cache=True, nogil=True)
def _finger_move(H, mask, ring_ptr, ring_idx, g, f, others, floor):
    """``(value, point)`` of finger ``f``'s best ring move whose bound exceeds ``floor``
    (``(floor, -1)`` when none does); ties keep the first ring point."""
    D = H.shape[1]
    n = g.shape[0]
    best_v, best_p = floor, -1
    p0 = g[f]
    for k in range(ring_ptr[p0], ring_ptr[p0 + 1]):
        q = ring_idx[k]
        if not mask[f, q]:
            continue
        taken = False
        for h in range(n):
            if g[h] == q:
                taken = True
        if taken:
            continue
        v = np.inf
        for d in range(D):
            x = H[q, d]
            if others[d] > x:
                x = others[d]
            if x < v:
                v = x
                if v <= best_v:
                    break
        if v > best_v:
            best_v, best_p = v, q
    return best_v, best_p


@numba.njit(cache=True, nogil=True)
def climb(H, mask, ring_ptr, ring_idx, g, max_steps):
    """Local search from grasp ``g`` (``(n,)`` int64, changed in place and returned).

    Args:
        H: ``(N, D)`` float: support table of every surface point.
        mask: ``(n, N)`` bool candidate mask.
        ring_ptr, ring_idx: CSR of each point's ring neighbourhood (sorted, the point excluded).
        g: the start grasp.
        max_steps: at most this many moves.
    """
    n = g.shape[0]
    D = H.shape[1]
    cur = np.empty((n, D))
    for f in range(n):
        cur[f] = H[g[f]]
    best = np.inf
    for d in range(D):
        m = cur[0, d]
        for f in range(1, n):
            if cur[f, d] > m:
                m = cur[f, d]
        if m < best:
            best = m
    others = np.empty(D)
    for _ in range(max_steps):
        mv_f, mv_p = -1, -1
        floor = best + 1e-12
        for f in range(n):
            _others_max(cur, f, others)
            v, p = _finger_move(H, mask, ring_ptr, ring_idx, g, f, others, floor)
            if p >= 0:
                floor, mv_f, mv_p = v, f, p
        if mv_f < 0:
            break
        best = floor
        g[mv_f] = mv_p
        cur[mv_f] = H[mv_p]
    return g
