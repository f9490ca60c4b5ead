"""Initial-grasp search: force-closure grasps with one contact per finger from the candidate mask.

``Q`` is the smallest value over directions ``u`` of the grasp's support function
``max_w u . w``. During the search it is evaluated over a fixed set of unit directions (an upper
bound of ``Q`` that is exact in the limit, and separable per finger, so all moves of a finger are
scored in one array operation). Seeded random restarts pick the starts; a local search on the
surface neighbour graph (moves to points within ``rings`` rings, candidates only) climbs from
each; the distinct end points are re-ranked by the exact ``Q`` (Qhull).

What does not change between the calls of one plan is computed once per object and kept while
the object lives: the support table ``H`` (every point's largest primitive wrench along every
direction, :func:`support_table`) and the ring neighbourhoods (:func:`ring_table`). The climb and
the start bounds run compiled (:mod:`reach_icr.planning.grasp_kernel`) when numba is enabled;
the numpy code here is the reference, and both choose the same moves.
"""

from __future__ import annotations

import hashlib
import weakref

import numpy as np
from scipy.sparse import csr_matrix, identity
from scipy.stats import norm, qmc

from .. import defaults
from ..geometry.closure import grasp_quality
from ..icr.regions import gather_neighbors
from ..jit import numba_enabled
from ..settings import GraspSearch

__all__ = ["ring_neighbours", "ring_table", "search_directions", "search_grasps", "support_bounds", "support_table"]

_SUPPORT: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # wrench set -> {directions key: H}
_RINGS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # object -> {rings: (indptr, indices)}
_CHUNK = 256  # points per product in support_table: (256, m, D) floats at a time


def search_directions(w: int, n: int, seed: int) -> np.ndarray:
    """``(n + 2 w, w)`` unit directions: ``n`` scrambled-Sobol Gaussian directions and the ``+-`` axes."""
    u = qmc.Sobol(w, scramble=True, seed=seed).random(n)
    g = norm.ppf(np.clip(u, 1e-9, 1 - 1e-9))
    g = np.vstack([g, np.eye(w), -np.eye(w)])
    return g / np.linalg.norm(g, axis=1, keepdims=True)


def ring_neighbours(obj, point: int, rings: int) -> np.ndarray:
    """Surface points within ``rings`` rings of ``point`` on the neighbour graph (``point`` excluded)."""
    seen = np.array([point])
    frontier = seen
    for _ in range(rings):
        nb = np.unique(gather_neighbors(obj.neighbor_indptr, obj.neighbor_indices, frontier))
        nb = np.setdiff1d(nb, seen, assume_unique=True)
        seen = np.union1d(seen, nb)
        frontier = nb
    return np.setdiff1d(seen, [point])


def ring_table(obj, rings: int) -> tuple[np.ndarray, np.ndarray]:
    """``(indptr (N + 1,), indices)``: CSR of every point's :func:`ring_neighbours` (sorted, the
    point excluded), built once per object and ``rings`` (the pattern of ``(I + A)^rings``)."""
    per = _RINGS.setdefault(obj, {})
    if rings not in per:
        n = obj.n_points
        ip = np.asarray(obj.neighbor_indptr, np.int64)
        A = csr_matrix((np.ones(len(obj.neighbor_indices), np.int64), np.asarray(obj.neighbor_indices), ip),
                       shape=(n, n)) + identity(n, dtype=np.int64, format="csr")
        R = A
        for _ in range(rings - 1):
            R = R @ A
        R = R.tocoo()
        off = R.row != R.col
        R = csr_matrix((R.data[off], (R.row[off], R.col[off])), shape=(n, n))
        R.sort_indices()
        per[rings] = (R.indptr.astype(np.int64), R.indices.astype(np.int64))
    return per[rings]


def support_bounds(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """``(S,)``: the support-function bound ``min_d max_f H[pts[s, f], d]`` of ``Q`` for each grasp
    row of ``pts`` ``(S, n)`` (surface point indices; ``H`` from :func:`support_table`); compiled
    when numba is there (max and min are exact, so both forms give the same floats)."""
    pts = np.ascontiguousarray(pts, np.int64)
    if numba_enabled() and pts.shape[1] >= 2:
        from .grasp_kernel import start_bounds

        return start_bounds(H, pts)
    return np.max(np.stack([H[pts[:, f]] for f in range(pts.shape[1])], axis=1), axis=1).min(axis=1)


def support_table(wrench_set, U: np.ndarray) -> np.ndarray:
    """``(N, D)`` float: ``H[p, d] = max_j W[p, j] . U[d]``, the support function of every point's
    primitive wrenches over the directions ``U``; computed once per wrench set and directions."""
    per = _SUPPORT.setdefault(wrench_set, {})
    key = (U.shape, hashlib.sha1(np.ascontiguousarray(U, float).tobytes()).hexdigest())
    if key not in per:
        W = wrench_set.wrenches
        per.clear()  # one table per wrench set: the plan's directions
        H = np.empty((len(W), len(U)))
        for i in range(0, len(W), _CHUNK):
            H[i:i + _CHUNK] = np.max(W[i:i + _CHUNK] @ U.T, axis=1)
        H.setflags(write=False)
        per[key] = H
    return per[key]


class _Support:
    """Per finger: its candidates, and the support table of every point."""

    def __init__(self, wrench_set, mask: np.ndarray, U: np.ndarray):
        self.mask = mask
        self.cands = [np.flatnonzero(mask[f]) for f in range(mask.shape[0])]
        self.table = support_table(wrench_set, U)  # (N, D)

    def of(self, f: int, points) -> np.ndarray:
        """Support rows of finger ``f`` at surface points ``points``."""
        return self.table[points]


def _starts(sup: _Support, rng, samples: int, restarts: int, starts_from) -> list[np.ndarray]:
    """The best ``restarts`` distinct random grasps by the support-function bound."""
    cands, n = sup.cands, len(sup.cands)
    draws = np.column_stack([rng.integers(0, len(c), size=samples) for c in cands])  # rows
    if starts_from is not None and all(len(x) for x in starts_from):
        half = samples // 2
        for f in range(n):
            ok = np.asarray(starts_from[f], np.int64)
            ok = ok[sup.mask[f, ok]]
            if len(ok) == 0:
                break
            draws[:half, f] = np.searchsorted(cands[f], ok[rng.integers(0, len(ok), size=half)])
    pts = np.column_stack([cands[f][draws[:, f]] for f in range(n)])
    distinct = np.array([len(set(p)) == n for p in pts.tolist()])
    draws, pts = draws[distinct], pts[distinct]
    if len(draws) == 0:
        return []
    order = np.argsort(-support_bounds(sup.table, pts), kind="stable")
    starts, seen = [], set()
    for j in order:
        key = tuple(sorted(pts[j].tolist()))
        if key in seen:
            continue
        seen.add(key)
        starts.append(pts[j].copy())
        if len(starts) >= restarts:
            break
    return starts


def _best_move(sup: _Support, neighbours, g: np.ndarray, cur: np.ndarray, best: float):
    """The best improving single-finger move ``(value, finger, point)``, or ``None``."""
    move = None
    for f in range(len(g)):
        nb = neighbours(int(g[f]))
        nb = nb[sup.mask[f, nb]]
        nb = nb[~np.isin(nb, g)]
        if nb.size == 0:
            continue
        others = np.delete(cur, f, axis=0).max(axis=0)
        vals = np.maximum(sup.of(f, nb), others).min(axis=1)
        j = int(np.argmax(vals))
        if vals[j] > best + 1e-12 and (move is None or vals[j] > move[0]):
            move = (float(vals[j]), f, int(nb[j]))
    return move


def _climb(sup: _Support, neighbours, g: np.ndarray, max_steps: int) -> np.ndarray:
    """Local search from grasp ``g`` (changed in place and returned)."""
    cur = np.stack([sup.of(f, g[f]) for f in range(len(g))])  # (n, D)
    best = cur.max(axis=0).min()
    for _ in range(max_steps):
        move = _best_move(sup, neighbours, g, cur, best)
        if move is None:
            break
        best, f, p = move
        g[f] = p
        cur[f] = sup.of(f, p)
    return g


def search_grasps(
    wrench_set,
    mask: np.ndarray,
    seed: int = defaults.SEED,
    search: GraspSearch | None = None,
    directions: np.ndarray | None = None,
    starts_from=None,
) -> list[tuple[float, np.ndarray]]:
    """Force-closure grasps with one point per finger from ``mask``, best ``Q`` first.

    Args:
        wrench_set: primitive wrenches of the object.
        mask: ``(n, N)`` bool candidate mask.
        seed: seed of the random restarts.
        search: :class:`~reach_icr.settings.GraspSearch`: ``restarts`` local searches from the
            best of ``random_samples`` random grasps, ``search_directions`` directions of the
            support-function bound, moves within ``local_rings`` rings, at most ``local_steps``
            moves per start. Defaults if ``None``.
        directions: ``(D, w)`` unit directions to use instead of drawing them.
        starts_from: optional ``n`` index arrays (points known to be attainable per finger):
            half of the random grasps are drawn from them, when every one is non-empty.

    Returns:
        ``[(Q, grasp (n,) int)]`` for the distinct force-closure end points, by exact ``Q``
        (Qhull), best first; empty when none is force closure.
    """
    search = GraspSearch() if search is None else search
    obj = wrench_set.obj
    mask = np.asarray(mask, dtype=bool)
    if not mask.any(axis=1).all():
        return []
    U = search_directions(wrench_set.wrench_dim, search.search_directions, seed) if directions is None else directions
    sup = _Support(wrench_set, mask, U)
    starts = _starts(sup, np.random.default_rng(seed), search.random_samples, search.restarts, starts_from)
    ring_ptr, ring_idx = ring_table(obj, search.local_rings)
    compiled = numba_enabled() and mask.shape[0] >= 2
    if compiled:
        from .grasp_kernel import climb

        mask_c = np.ascontiguousarray(mask)

    def neighbours(p: int) -> np.ndarray:
        return ring_idx[ring_ptr[p]:ring_ptr[p + 1]]

    ends = {}
    for g in starts:
        if compiled:
            g = climb(sup.table, mask_c, ring_ptr, ring_idx, np.array(g, np.int64), search.local_steps)
        else:
            g = _climb(sup, neighbours, g, search.local_steps)
        ends.setdefault(tuple(g.tolist()), g.copy())
    out = []
    for g in ends.values():
        q = grasp_quality(wrench_set.of(g))
        if q > defaults.FACET_TOL:
            out.append((float(q), g.astype(np.int64)))
    out.sort(key=lambda t: (-t[0], t[1].tolist()))
    return out
