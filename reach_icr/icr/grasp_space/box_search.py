"""The largest box meeting every witness constraint: a best-first branch and bound kept open across rounds.

:class:`BoxSearch` holds the search tree; :func:`keep_extents` restricts constraints to boxes
containing given reaches, and the other helpers keep the constraint set free of dominated rows.
"""

from __future__ import annotations

import heapq

import numpy as np

__all__ = ["BoxSearch", "keep_extents"]


class BoxSearch:
    """Best-first branch and bound for the largest box meeting every witness constraint,
    kept open across rounds so that new constraints refine the same search tree.

    A node is an upper corner ``(a, b)`` (``a_i, b_i`` reaches before and after the seed) and
    stands for every box inside it; its volume bounds them. Expanding a node that violates a
    constraint replaces it by one child per axis that could cover the constraint (that axis'
    reaches cut to the constraint's run): every box of the node that meets the constraint lies
    in a child, and one that does not is never valid, so the open nodes always cover every
    candidate box, whatever constraints are added later. The largest open node that meets every
    constraint is therefore the largest box meeting them.

    Args:
        bounds: ``(p, 2)`` starting upper bounds on ``(a_i, b_i)``.
        N: points per axis.
        cons: ``(K, p, 2)`` constraints (see :meth:`GraspSpace.runs`).
    """

    def __init__(self, bounds: np.ndarray, N: int, cons: np.ndarray):
        self.N = int(N)
        self.cons = _prune_dominated(np.asarray(cons, np.int64))
        a0 = bounds[:, 0].astype(np.int64).copy()
        b0 = bounds[:, 1].astype(np.int64).copy()
        v0 = int(np.prod(np.minimum(a0 + b0 + 1, N), dtype=np.int64))
        self._heap = [(-v0, 0, a0, b0)]
        self._seen = {a0.tobytes() + b0.tobytes()}
        self._count = 1
        self.nodes = 0

    def add(self, new: np.ndarray) -> None:
        """Add constraints ``(K, p, 2)``."""
        self.cons = _add_constraints(self.cons, np.asarray(new, np.int64))

    def propose(self, incumbent: int):
        """The largest box meeting every constraint with volume above ``incumbent``.

        Returns:
            ``(volume, (p, 2) box)`` or ``(incumbent, None)``.
        """
        heap, N = self._heap, self.N
        ca_all = np.ascontiguousarray(self.cons[:, :, 0])
        cb_all = np.ascontiguousarray(self.cons[:, :, 1])
        while heap and -heap[0][0] > incumbent:
            entry = heapq.heappop(heap)
            v, a, b = -entry[0], entry[2], entry[3]
            self.nodes += 1
            na = np.minimum(a, ca_all)
            nb = np.minimum(b, cb_all)
            # constraints some axis already covers with its whole current interval are met
            covered = ((na == a) & (nb == b)).any(axis=1)
            if covered.all():
                heapq.heappush(heap, entry)  # new constraints may still cut it
                return v, np.stack([a, b], axis=1)
            keep = ~covered
            na, nb = na[keep], nb[keep]
            side_now = np.minimum(a + b + 1, N)
            side_new = np.where((na >= 0) & (nb >= 0), np.minimum(na + nb + 1, N), 0)
            child = (v // side_now) * side_new  # (K, p) exact volumes of the covering branches
            # branch on the constraint whose best branch keeps the least volume
            j = int(np.argmin(child.max(axis=1)))
            for i in np.flatnonzero(child[j] > incumbent).tolist():
                a2, b2 = a.copy(), b.copy()
                a2[i], b2[i] = na[j, i], nb[j, i]
                key = a2.tobytes() + b2.tobytes()
                if key in self._seen:
                    continue
                self._seen.add(key)
                self._count += 1
                heapq.heappush(heap, (-int(child[j, i]), self._count, a2, b2))
        return incumbent, None


def keep_extents(cons: np.ndarray, lo) -> np.ndarray:
    """Constraints restricted to boxes containing the reaches ``lo``: an axis whose run is
    shorter than ``lo`` on either side cannot cover the constraint's direction."""
    if lo is None or not len(cons):
        return cons
    short = (cons[:, :, 0] < lo[None, :, 0]) | (cons[:, :, 1] < lo[None, :, 1])
    out = cons.copy()
    out[short] = -1
    return out


def _dominated(flat_a: np.ndarray, flat_b: np.ndarray) -> np.ndarray:
    """``(len(a),)`` bool: row of ``a`` is implied by some row of ``b`` (``<=`` everywhere)."""
    out = np.zeros(len(flat_a), bool)
    for s in range(0, len(flat_a), 256):
        blk = flat_a[s : s + 256]
        out[s : s + 256] = (flat_b[None, :, :] <= blk[:, None, :]).all(axis=2).any(axis=1)
    return out


def _prune_dominated(cons: np.ndarray) -> np.ndarray:
    """Drop witness constraints implied by a stricter one (smaller reach on every axis)."""
    if len(cons) <= 1:
        return cons
    flat = cons.reshape(len(cons), -1)
    _, idx = np.unique(flat, axis=0, return_index=True)
    cons = cons[np.sort(idx)]
    flat = cons.reshape(len(cons), -1)
    # j dominates i when flat[j] <= flat[i] everywhere and j != i (rows are distinct now)
    keep = np.ones(len(cons), bool)
    for s in range(0, len(cons), 256):
        blk = flat[s : s + 256]
        le = (flat[None, :, :] <= blk[:, None, :]).all(axis=2)  # le[i, j]: j <= i
        le[np.arange(len(blk)), s + np.arange(len(blk))] = False
        keep[s : s + 256] = ~le.any(axis=1)
    return cons[keep]


def _add_constraints(cons: np.ndarray, new: np.ndarray) -> np.ndarray:
    """``cons`` (already pruned) with the ``new`` constraints that it does not imply added and
    the old ones the new imply dropped."""
    new = _prune_dominated(new)
    if not len(cons) or not len(new):
        return new if not len(cons) else cons
    fo, fn = cons.reshape(len(cons), -1), new.reshape(len(new), -1)
    new = new[~_dominated(fn, fo)]
    if not len(new):
        return cons
    cons = cons[~_dominated(fo, new.reshape(len(new), -1))]
    return np.concatenate([cons, new])
