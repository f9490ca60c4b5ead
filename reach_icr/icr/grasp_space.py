"""The grasp space of a 2D contour and the optimal ICRs (Section II-C of the seed paper).

For a contour with ``N`` points and ``p`` fingers the grasp space is the ``p``-dimensional array
over point indices; cell ``(x_1, ..., x_p)`` is the grasp with finger ``i`` on point ``x_i``. A
cell is *valid* under the criterion

``quality`` (default)
    ``Q >= alpha * Q0`` (relative slack ``QUALITY_RTOL``, as in the audits): the guarantee ICRs
    carry;
``fc``
    ``Q > FACET_TOL`` (force closure), the paper's grasp space.

The optimal ICRs are the largest axis-aligned box of valid cells that contains the initial grasp:
one cyclic interval of the closed contour per finger, each containing the finger's initial point.
Its volume is the product of the side lengths.

Conventions
-----------
*Wrap-around.* An interval on axis ``i`` is ``s_i - a_i .. s_i + b_i`` (mod ``N``) with
``a_i, b_i >= 0`` and ``a_i + b_i + 1 <= N``. An interval of length ``N`` covers the whole
contour (that finger may go anywhere); it is reported starting at the finger's initial point.
Regions are listed in cyclic order from their first point.

*Repeated indices.* Cells where two fingers share a point belong to the grasp space (as in the
paper) and are ordinary cells: their quality is that of the distinct points (a duplicated
wrench adds nothing to the hull). A box containing such a cell must have it valid, so
overlapping regions are allowed only when even coinciding fingers keep the guarantee.

Method
------
A cell is valid iff every unit direction ``u`` of wrench space is *covered*: some finger's point
``x_i`` has support ``h_x(u) = max_j u . w_xj >= r`` (that is the ball of radius ``r`` lying in the
hull). Swapping the quantifiers, a *box* ``R_1 x ... x R_p`` is valid iff every ``u`` has an axis
whose whole interval covers it (else one uncovering point per axis is an invalid cell). So each
direction ``u`` is a constraint on boxes: some axis ``i`` must have ``a_i <= alpha_i(u)`` and
``b_i <= beta_i(u)``, where ``[s_i - alpha_i(u), s_i + beta_i(u)]`` is the run of points around
``s_i`` covering ``u``. The search alternates:

1. constraints from a fixed sample of directions (and, for ``p = 2``, from the invalid cells of
   the ``p`` lines through the initial grasp);
2. the largest box meeting every constraint found so far, exactly, by a best-first branch and
   bound kept open across rounds (:class:`_BoxSearch`; branching on the axis that covers a
   violated constraint is the reduction of the paper's method to one dimension fewer);
3. the box is decided by :func:`check_box` without visiting its cells one by one: direction
   space is covered by icosahedral cones, refined where needed; a cone is certified when one
   axis' points all have a certified lower bound ``>= r`` on it (the vertex test of
   ``docs/soundness.md`` with the cone in place of a hull vertex's normal cone),
   rejected when its centre is uncovered (then the worst cell there is evaluated exactly), and
   otherwise settled by evaluating exactly the few cells that could fail on it. If invalid, the
   uncovered directions are new constraints (go to 2); otherwise the box is optimal.

The answer is exactly the per-cell criterion: certification only replaces evaluations where it
proves ``Q >= r`` (with the unslackened threshold, far above round-off), and every invalid cell
behind a rejection is evaluated exactly. For ``p = 2`` the same search is used;
:func:`largest_box_dense` implements the paper's histogram-and-stack largest rectangle on a
fully evaluated grasp space (tests, pictures).

Quality is evaluated in batches by :func:`batched_quality`: candidate facet planes from wrench
triples (pairs from one contact restricted to its fan's edges, since the wrenches of a 2D contact
lie in one plane through the origin), kept when every wrench lies on one side; ``Q`` is the
smallest offset. It agrees with Qhull to round-off. Its triples grow as ``p^3 m^3``, so from
``QHULL_FROM_FINGERS`` fingers :func:`quality_and_normal` calls Qhull per cell instead.
"""

from __future__ import annotations

import functools
import heapq
import time
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .. import defaults
from ..errors import InvalidParameterError, NotForceClosureError, UncertifiedRegionsError
from ..geometry.closure import grasp_quality
from ..geometry.wrenches import WrenchSet
from ..limits import check_memory, memory_budget
from .choices import CRITERIA as _CRITERIA
from .regions import check_alpha

__all__ = [
    "CRITERIA",
    "BoxCheck",
    "GraspSpace",
    "OptimalICR",
    "batched_quality",
    "box_cells",
    "check_box",
    "cone_lower_bounds",
    "cyclic_interval",
    "evaluate_grasp_space",
    "largest_box_dense",
    "optimal_icr",
    "quality_and_normal",
]

#: Validity criteria of a grasp-space cell.
CRITERIA: tuple[str, ...] = _CRITERIA.names
# search settings (documented, and overridable by keyword, in reach_icr.defaults)
CONE_CELL_LIMIT: int = defaults.GS_CONE_CELL_LIMIT
CONE_MAX_DEPTH: int = defaults.GS_CONE_MAX_DEPTH
DIRECT_CELLS: dict = defaults.GS_DIRECT_CELLS
QHULL_FROM_FINGERS: int = defaults.GS_QHULL_FROM_FINGERS
SEED_DIRECTION_LEVELS: dict = defaults.GS_SEED_DIRECTION_LEVELS
SEED_LINES: dict = defaults.GS_SEED_LINES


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


# ---------------------------------------------------------------------------------------------
# intervals and boxes
def cyclic_interval(start: int, before: int, after: int, n: int) -> np.ndarray:
    """Indices ``start - before .. start + after`` (mod ``n``) in cyclic order, at most ``n``."""
    length = min(int(before) + int(after) + 1, int(n))
    first = int(start) - int(before) if length < n else int(start)
    return (first + np.arange(length)) % n


def box_cells(intervals) -> np.ndarray:
    """All cells of the box given as one index array per axis: ``(prod sizes, p)`` int."""
    grids = np.meshgrid(*[np.asarray(iv, np.int64) for iv in intervals], indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def _check_criterion(criterion: str) -> str:
    return _CRITERIA.check(criterion)


def _check_fingers(p) -> int:
    if isinstance(p, bool) or int(p) != p or not 2 <= int(p) <= 4:
        raise InvalidParameterError(f"the grasp space supports 2, 3 or 4 fingers, got {p!r}")
    return int(p)


# ---------------------------------------------------------------------------------------------
class GraspSpace:
    """Lazily evaluated grasp space of a 2D contour: cell validity, memoized, in batches.

    Args:
        wrench_set: primitive wrenches of a 2D contour.
        n_fingers: ``p`` in {2, 3, 4}.
        threshold: a cell is valid when its ``Q >= threshold`` (with the slack below).
        strict: compare with ``Q > threshold`` instead (the ``fc`` criterion).
        rtol: relative slack on the threshold (``QUALITY_RTOL``).
    """

    def __init__(self, wrench_set: WrenchSet, n_fingers: int, threshold: float,
                 strict: bool = False, rtol: float = defaults.QUALITY_RTOL, chunk: int = 32):
        if wrench_set.obj.dim != 2:
            raise InvalidParameterError(
                f"the grasp space is built for 2D contours; '{wrench_set.obj.name}' is 3D"
            )
        self.ws = wrench_set
        self.p = _check_fingers(n_fingers)
        self.N = wrench_set.obj.n_points
        self.threshold = float(threshold)
        self.strict = bool(strict)
        self.level = self.threshold if strict else self.threshold * (1 - rtol) - 1e-12
        self.chunk = int(chunk)
        # certify with the unslackened threshold: certified cells clear ``level`` by far more
        # than round-off
        self.cert_level = self.threshold + defaults.FACET_TOL if strict else self.threshold
        self._memo: dict[int, bool] = {}
        self._witness: dict[int, np.ndarray] = {}
        # direction cones of check_box: (depth, id) -> row of the lower bounds / centre supports
        self._cone_rows: dict[int, int] = {}
        self._cone_lb = np.zeros((0, self.N))
        self._cone_h = np.zeros((0, self.N))
        self._cone_n = 0
        self.cells_evaluated = 0
        self.time_quality_s = 0.0

    def _covers(self, h: np.ndarray) -> np.ndarray:
        return h > self.level if self.strict else h >= self.level

    def _keys(self, cells: np.ndarray) -> np.ndarray:
        srt = np.sort(cells, axis=1)  # the quality does not depend on the finger order
        key = np.zeros(len(cells), np.int64)
        for i in range(self.p):
            key = key * self.N + srt[:, i]
        return key

    def evaluate(self, cells, need_witness: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Validity of cells ``(B, p)`` and witness directions of the invalid ones.

        Args:
            cells: ``(B, p)`` int.
            need_witness: also return the witnesses of invalid cells evaluated before (else
                only those of newly found invalid cells).

        Returns:
            ``(valid (B,) bool, witnesses (K, 3) float)``: unit directions that no finger of
            an invalid cell covers.
        """
        cells = np.asarray(cells, np.int64).reshape(-1, self.p)
        keys = self._keys(cells)
        memo = self._memo
        known = np.fromiter((kk in memo for kk in keys.tolist()), bool, len(keys))
        valid = np.zeros(len(cells), bool)
        old_bad = []
        if known.any():
            valid[known] = [memo[kk] for kk in keys[known].tolist()]
            if need_witness:
                old_bad = [self._witness[kk] for kk in keys[known & ~valid].tolist()]
        witnesses = np.zeros((0, 3))
        todo = np.flatnonzero(~known)
        if todo.size:
            ukeys, first, inv = np.unique(keys[todo], return_index=True, return_inverse=True)
            new = cells[todo[first]]
            t0 = time.perf_counter()
            W = self.ws.wrenches[new].reshape(len(new), -1, 3)
            q, nrm = quality_and_normal(W, self.p, chunk=self.chunk)
            ok = q > self.level if self.strict else q >= self.level
            bad = np.flatnonzero(~ok)
            if bad.size:
                u = nrm[bad]
                miss = ~np.isfinite(u).all(axis=1)
                for j in np.flatnonzero(miss):  # degenerate set: normal of its span
                    vt = np.linalg.svd(W[bad[j]])[2]
                    u[j] = vt[-1]
                # a witness must leave every finger of its cell uncovered (round-off guard)
                h = np.einsum("bkc,bc->bk", W[bad], u).max(axis=1)
                h2 = np.einsum("bkc,bc->bk", W[bad], -u).max(axis=1)
                use_neg = h2 < h
                u = np.where(use_neg[:, None], -u, u)
                effective = ~self._covers(np.minimum(h, h2))
                ok[bad[~effective]] = True  # a borderline cell at round-off counts as valid
                witnesses = u[effective]
                self._witness.update(zip(ukeys[bad[effective]].tolist(), witnesses, strict=True))
            self.time_quality_s += time.perf_counter() - t0
            self.cells_evaluated += len(new)
            memo.update(zip(ukeys.tolist(), ok.tolist(), strict=True))
            valid[todo] = ok[inv]
        if old_bad:
            witnesses = np.concatenate([witnesses, np.array(old_bad)])
        return valid, witnesses

    def cone_data(self, depth: int, ids: np.ndarray, generators: np.ndarray):
        """Memoized per-point data of direction cones (see :func:`check_box`).

        Args:
            depth: refinement level of the cones.
            ids: ``(T,)`` int: their ids at that level (children of ``c`` are ``4c + k``).
            generators: ``(T, 3, 3)`` unit generators.

        Returns:
            ``(lower (T, N), centre (T, N))``: :func:`cone_lower_bounds` of every point, and
            every point's support at the cone's normalized centre direction.
        """
        keys = (ids * 64 + int(depth)).tolist()
        rows = np.fromiter((self._cone_rows.get(k, -1) for k in keys), np.int64, len(keys))
        miss = np.flatnonzero(rows < 0)
        if miss.size:
            G = generators[miss]
            centre = G.sum(axis=1)
            centre /= np.linalg.norm(centre, axis=1, keepdims=True)
            lb = cone_lower_bounds(self.ws.wrenches, G).T
            h = (self.ws.wrenches @ centre.T).max(axis=1).T
            n0, n1 = self._cone_n, self._cone_n + len(miss)
            if n1 > len(self._cone_lb):
                cap = max(2 * len(self._cone_lb), n1, 256)
                self._cone_lb = np.resize(self._cone_lb, (cap, self.N))
                self._cone_h = np.resize(self._cone_h, (cap, self.N))
            self._cone_lb[n0:n1], self._cone_h[n0:n1] = lb, h
            new_rows = np.arange(n0, n1)
            self._cone_rows.update(zip([keys[j] for j in miss.tolist()], new_rows.tolist(),
                                       strict=True))
            rows[miss] = new_rows
            self._cone_n = n1
        return self._cone_lb[rows], self._cone_h[rows]

    def support(self, u: np.ndarray) -> np.ndarray:
        """``h_x(u)`` of every point for directions ``u (K, 3)``: ``(K, N)``."""
        U = np.atleast_2d(np.asarray(u, float))
        N, m, _ = self.ws.wrenches.shape
        return (self.ws.wrenches.reshape(N * m, 3) @ U.T).reshape(N, m, -1).max(axis=1).T

    def runs(self, u: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """Per witness and axis, how far the covering run around the seed reaches.

        Returns:
            ``(K, p, 2)`` int: ``(alpha, beta)``: points ``s - alpha .. s + beta`` cover ``u``;
            ``-1`` when the seed point itself does not; ``N - 1`` both when all points do.
        """
        N = self.N
        cov = self._covers(self.support(u))  # (K, N)
        out = np.empty((len(cov), self.p, 2), np.int64)
        ar = np.arange(N)
        for i, s in enumerate(seed):
            fwd = cov[:, (s + ar) % N]  # fwd[:, 0] is the seed point
            bwd = cov[:, (s - ar) % N]
            full = fwd.all(axis=1)
            beta = np.where(fwd[:, 1:].all(axis=1), N - 1, np.argmin(fwd[:, 1:], axis=1))
            alpha = np.where(bwd[:, 1:].all(axis=1), N - 1, np.argmin(bwd[:, 1:], axis=1))
            alpha = np.where(fwd[:, 0], alpha, -1)
            beta = np.where(fwd[:, 0], beta, -1)
            alpha = np.where(full, N - 1, alpha)
            beta = np.where(full, N - 1, beta)
            out[:, i, 0], out[:, i, 1] = alpha, beta
        return out


# ---------------------------------------------------------------------------------------------
# box certification in direction space
_PHI = (1.0 + 5.0**0.5) / 2.0


@functools.lru_cache(maxsize=1)
def _icosahedron() -> np.ndarray:
    """The 20 faces of the icosahedron as unit generator triples ``(20, 3, 3)``: their cones
    cover every direction of wrench space."""
    v = np.array([[-1, _PHI, 0], [1, _PHI, 0], [-1, -_PHI, 0], [1, -_PHI, 0],
                  [0, -1, _PHI], [0, 1, _PHI], [0, -1, -_PHI], [0, 1, -_PHI],
                  [_PHI, 0, -1], [_PHI, 0, 1], [-_PHI, 0, -1], [-_PHI, 0, 1]], float)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    out = v[np.array(f)]
    out.setflags(write=False)
    return out


def _subdivide(G: np.ndarray) -> np.ndarray:
    """Split each cone ``(T, 3, 3)`` in four at its normalized edge midpoints: ``(4T, 3, 3)``.

    The children's cones cover the parent's (the midpoints lie in it)."""
    a, b, c = G[:, 0], G[:, 1], G[:, 2]

    def mid(x, y):
        s = x + y
        return s / np.linalg.norm(s, axis=1, keepdims=True)

    ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
    return np.concatenate([np.stack(t, axis=1)
                           for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])


@functools.lru_cache(maxsize=8)
def _sphere_directions(levels: int) -> np.ndarray:
    """Unit directions: the vertices of the icosahedron subdivided ``levels`` times."""
    G = _icosahedron()
    for _ in range(levels):
        G = _subdivide(G)
    d = np.unique(np.round(G.reshape(-1, 3), 12), axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d.setflags(write=False)
    return d


def cone_lower_bounds(wrenches: np.ndarray, generators: np.ndarray, block: int = 512) -> np.ndarray:
    """Certified lower bounds of the support functions of points over direction cones.

    For a cone spanned by unit generators ``g_1, g_2, g_3`` and a point with primitive wrenches
    ``w_j``, ``L = max_j min_k g_k . w_j``. When ``L >= 0``, every ``u = sum_k l_k g_k`` of the
    cone (``l_k >= 0``) has ``h(u) >= u . w_j = sum_k l_k g_k . w_j >= L sum_k l_k >= L |u|``.

    Args:
        wrenches: ``(P, m, 3)`` primitive wrenches of ``P`` points.
        generators: ``(T, 3, 3)`` unit generators of ``T`` cones.
        block: cones per vectorized block.

    Returns:
        ``(P, T)`` float: ``L`` per point and cone.
    """
    P, m, _ = wrenches.shape
    out = np.empty((P, len(generators)))
    flat = wrenches.reshape(P * m, 3)
    for s in range(0, len(generators), block):
        g = generators[s : s + block]
        t = len(g)
        d = (flat @ g.transpose(1, 0, 2).reshape(-1, 3).T).reshape(P, m, 3, t)
        lo = np.minimum(np.minimum(d[:, :, 0], d[:, :, 1]), d[:, :, 2])  # (P, m, t)
        out[:, s : s + t] = lo.max(axis=1)
    return out


@dataclass(frozen=True, eq=False)
class BoxCheck:
    """Validity of a grasp-space box decided in direction space (:func:`check_box`)."""

    valid: bool | None
    """``True``: every cell is valid; ``False``: some cell is not; ``None``: undecided (only
    without exact evaluation)."""
    witnesses: np.ndarray
    """``(K, 3)`` float: unit directions that the box leaves uncovered (empty when valid)."""
    cones: int
    """Direction cones tested."""
    cells: int
    """Cells whose validity this check looked up or computed exactly."""
    certified: bool
    """``True`` when the cones alone proved the box valid (no cell was needed)."""
    failing: np.ndarray | None = None
    """``(p,)`` int: an invalid cell of the box when ``valid`` is ``False``."""


def check_box(space: GraspSpace, intervals, exact: bool = True,
              cell_limit: int = CONE_CELL_LIMIT,
              max_depth: int = CONE_MAX_DEPTH, direct_limit: int = 0) -> BoxCheck:
    """Decide whether every cell of a box is valid, without visiting the cells one by one.

    A box ``R_1 x ... x R_p`` is valid iff every unit direction ``u`` has an axis ``i`` whose
    whole interval covers it (``h_x(u) >= r`` for every ``x`` in ``R_i``); otherwise picking an
    uncovering point on every axis gives an invalid cell. Direction space is covered by the 20
    icosahedral cones, refined four-fold where needed. A cone is

    * *certified* when some axis has :func:`cone_lower_bounds` ``>= r`` at all its points (every
      cell then reaches ``r`` on the cone: ``docs/soundness.md``, with the cone in place
      of a vertex's normal cone);
    * *rejected* when at its central direction every axis has a point with ``h < r``: that cell
      is evaluated exactly and, being invalid, settles the box;
    * *settled exactly* when the cells that could fail on it (the product of each axis' points
      not certified on the cone) are at most ``cell_limit``, or at depth ``max_depth``: they are
      evaluated (memoized) like any cell.

    The answer is therefore exactly the per-cell criterion of ``space``.

    Args:
        space: the grasp space (threshold, criterion, memo).
        intervals: ``p`` index arrays (the box's sides).
        exact: evaluate cells where the cones do not decide; with ``False`` only the cones and
            the rejected cones' single cells are used, and ``valid`` may be ``None``.
        cell_limit: settle a cone exactly when at most this many cells could fail on it.
        max_depth: refinement levels before settling exactly regardless.
        direct_limit: boxes of at most this many cells are decided by evaluating every cell
            (with ``exact``), which is faster for small boxes.

    Returns:
        A :class:`BoxCheck`.
    """
    ivs = [np.asarray(iv, np.int64) for iv in intervals]
    if exact and np.prod([len(iv) for iv in ivs]) <= direct_limit:
        cells = box_cells(ivs)
        ok, wit = space.evaluate(cells, need_witness=True)
        bad = None if ok.all() else cells[np.argmin(ok)]
        return BoxCheck(bool(ok.all()), wit, 0, len(cells), False, bad)
    union, inv = np.unique(np.concatenate(ivs), return_inverse=True)
    pos = np.split(inv, np.cumsum([len(iv) for iv in ivs])[:-1])
    G = _icosahedron()
    ids = np.arange(len(G), dtype=np.int64)
    cones = cells_seen = 0
    used_cells = False
    empty = np.zeros((0, 3))
    for depth in range(max_depth + 1):
        cones += len(G)
        lb_all, h_all = space.cone_data(depth, ids, G)  # (T, N) each
        low = lb_all[:, union] < space.cert_level  # (T, P)
        cnt = np.stack([low[:, ps].sum(axis=1) for ps in pos], axis=1)  # (T, p)
        keep = (cnt > 0).all(axis=1)
        if not keep.any():
            return BoxCheck(True, empty, cones, cells_seen, not used_cells)
        G, ids, low, cnt, H = G[keep], ids[keep], low[keep], cnt[keep], h_all[keep][:, union]
        mins = np.stack([H[:, ps].min(axis=1) for ps in pos], axis=1)  # (T, p)
        bad = np.flatnonzero(mins.max(axis=1) < space.level)
        if bad.size:  # the cone's centre is a direction no axis covers: its worst cell fails
            arg = np.stack([ps[H[bad][:, ps].argmin(axis=1)] for ps in pos], axis=1)
            ok, wit = space.evaluate(union[arg], need_witness=True)
            cells_seen += len(arg)
            used_cells = True
            if not ok.all():
                centre = G[bad[~ok]].sum(axis=1)
                centre /= np.linalg.norm(centre, axis=1, keepdims=True)
                return BoxCheck(False, np.concatenate([wit, centre]), cones, cells_seen, False,
                                union[arg[np.argmin(ok)]])
        last = depth == max_depth
        size = np.prod(cnt.astype(float), axis=1)
        settle = np.ones(len(G), bool) if last else size <= cell_limit
        if settle.any() and exact:
            todo = [box_cells([union[ps[low[t, ps]]] for ps in pos]) for t in np.flatnonzero(settle)]
            todo = np.unique(np.concatenate(todo), axis=0)
            ok, wit = space.evaluate(todo, need_witness=True)
            cells_seen += len(todo)
            used_cells = True
            if not ok.all():
                return BoxCheck(False, wit, cones, cells_seen, False, todo[np.argmin(ok)])
            G, ids = G[~settle], ids[~settle]
        elif last:
            return BoxCheck(None, empty, cones, cells_seen, False)
        if not len(G):
            return BoxCheck(True, empty, cones, cells_seen, not used_cells)
        G = _subdivide(G)
        ids = np.concatenate([ids * 4 + k for k in range(4)])  # _subdivide's child order
    return BoxCheck(None, empty, cones, cells_seen, False)  # pragma: no cover


def _line_witnesses(space: GraspSpace, g: np.ndarray) -> np.ndarray:
    """Witnesses of the invalid cells on the ``p`` lines through the grasp: outward from it in
    growing steps until an invalid cell bounds each side (or the whole line is valid)."""
    p, N = space.p, space.N
    out = [np.zeros((0, 3))]
    for i in range(p):
        lo_done = hi_done = False
        reach, step = 0, 8
        while not (lo_done and hi_done) and reach < N - 1:
            offs = np.arange(reach + 1, min(reach + step, N - 1) + 1)
            parts = []
            if not hi_done:
                parts.append(offs)
            if not lo_done:
                parts.append(-offs)
            o = np.concatenate(parts)
            c = np.repeat(g[None, :], len(o), axis=0)
            c[:, i] = (g[i] + o) % N
            valid, wit = space.evaluate(c)
            out.append(wit)
            hi_done = hi_done or bool((~valid[o > 0]).any())
            lo_done = lo_done or bool((~valid[o < 0]).any())
            reach, step = int(offs[-1]), step * 2
    return np.concatenate(out)


class _BoxSearch:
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


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class OptimalICR:
    """The largest box of valid grasp-space cells containing the initial grasp."""

    grasp: np.ndarray
    """``(p,)`` int: initial contact point per finger."""
    quality: float
    """``Q0``: quality of the initial grasp."""
    criterion: str
    """``quality`` (``Q >= alpha*Q0``) or ``fc`` (``Q > 0``)."""
    alpha: float
    """Quality fraction of the ``quality`` criterion (kept for the record under ``fc``)."""
    regions: tuple
    """``p`` int arrays: each finger's interval of point indices, in cyclic order."""
    sides: np.ndarray
    """``(p,)`` int: interval lengths (points)."""
    volume: int
    """Product of the sides: grasp-space cells in the box."""
    cells_evaluated: int
    """Distinct grasp-space cells whose quality was computed."""
    threshold: float
    """Quality every cell of the box reaches: ``alpha*Q0`` (``quality``) or 0 (``fc``)."""
    timing_s: dict = field(default_factory=dict)
    """Seconds: ``optimal`` (all), ``quality`` (batched quality), ``search`` (box search)."""
    iterations: int = 0
    """Search rounds (box proposals)."""
    cones_tested: int = 0
    """Direction cones tested while checking proposed boxes (:func:`check_box`)."""

    @property
    def sizes(self) -> tuple:
        """Region sizes (same as ``sides``)."""
        return tuple(int(s) for s in self.sides)

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "grasp": self.grasp.tolist(),
            "quality": self.quality,
            "criterion": self.criterion,
            "alpha": self.alpha,
            "threshold": self.threshold,
            "regions": [r.tolist() for r in self.regions],
            "sides": self.sides.tolist(),
            "volume": self.volume,
            "cells_evaluated": self.cells_evaluated,
            "iterations": self.iterations,
            "cones_tested": self.cones_tested,
            "timing_s": dict(self.timing_s),
        }


def _prepare(wrench_set, grasp, alpha, criterion):
    obj = wrench_set.obj
    if obj.dim != 2:
        raise InvalidParameterError(
            f"optimal ICRs are computed for 2D contours; '{obj.name}' is 3D"
        )
    g = obj.check_indices(grasp)
    _check_fingers(len(g))
    a = check_alpha(alpha)
    _check_criterion(criterion)
    q0 = grasp_quality(wrench_set.of(g))
    if q0 <= defaults.FACET_TOL:
        raise NotForceClosureError(
            f"initial grasp {g.tolist()} on '{obj.name}' is not force closure (Q = {q0:.3g}); "
            "pick other points or raise mu"
        )
    thr = a * q0 if criterion == "quality" else defaults.FACET_TOL
    return g, a, q0, thr


def optimal_icr(
    wrench_set: WrenchSet,
    grasp,
    alpha: float = defaults.ALPHA,
    criterion: str = "quality",
    seed_levels: int | None = None,
    lines: bool | None = None,
    contains=None,
) -> OptimalICR:
    """Optimal ICRs of a 2D contour: the largest valid grasp-space box around ``grasp``.

    Args:
        wrench_set: primitive wrenches of a 2D contour.
        grasp: ``p`` distinct point indices, ``p`` in {2, 3, 4}.
        alpha: quality fraction of the ``quality`` criterion, in (0, 1].
        criterion: ``quality`` (``Q >= alpha*Q0``, default) or ``fc`` (``Q > 0``).
        seed_levels: the first witness directions are the vertices of the icosahedron
            subdivided this many times (12, 42, 162, 642 for 0 to 3; -1 for none; default
            ``SEED_DIRECTION_LEVELS[p]``).
        lines: also start from the witnesses of the invalid cells on the ``p`` lines through
            the grasp (default ``SEED_LINES[p]``).
        contains: optional ``p`` index arrays, each a cyclic interval containing its finger's
            initial point (e.g. initial ICRs): only boxes containing them are searched, so the
            result is the largest valid box that extends them (used by the certified
            extension). A constraint's axis that cannot keep its interval is dropped from it.

    Returns:
        An :class:`OptimalICR`.

    Raises:
        InvalidParameterError: 3D object, bad ``alpha``/criterion, or not 2 to 4 fingers.
        GraspIndexError: bad indices. NotForceClosureError: the grasp is not force closure.
    """
    t0 = time.perf_counter()
    g, a, q0, thr = _prepare(wrench_set, grasp, alpha, criterion)
    p, N = len(g), wrench_set.obj.n_points
    seed_levels = SEED_DIRECTION_LEVELS[p] if seed_levels is None else int(seed_levels)
    lines = SEED_LINES[p] if lines is None else bool(lines)
    space = GraspSpace(wrench_set, p, thr, strict=(criterion == "fc"))
    # 1. witness constraints from a fixed sample of directions (any direction bounds every
    #    valid box: some axis' whole interval must cover it)
    dirs = [_sphere_directions(seed_levels)] if seed_levels >= 0 else []
    if lines:
        dirs.append(_line_witnesses(space, g))
    dirs = np.concatenate(dirs) if dirs else np.zeros((0, 3))
    lo = None if contains is None else _interval_extents(contains, g, N)
    cons = space.runs(dirs, g) if len(dirs) else np.zeros((0, p, 2), np.int64)
    search = _BoxSearch(np.full((p, 2), N - 1, np.int64), N, _keep_extents(cons, lo))
    best_vol, best_box = 1, np.zeros((p, 2), np.int64)  # the seed cell alone is valid
    if lo is not None:  # every box proposed contains ``lo``; the first valid one is the answer
        best_vol, best_box = int(np.prod(np.minimum(lo.sum(axis=1) + 1, N), dtype=np.int64)) - 1, None
    iterations = cones = 0
    t_search = t_check = 0.0
    while True:
        iterations += 1
        ts = time.perf_counter()
        # 2. the largest box meeting every constraint found so far (an upper bound)
        vol, box = search.propose(best_vol)
        t_search += time.perf_counter() - ts
        if box is None:
            break
        # 3. decide it exactly in direction space; an invalid one yields new witnesses
        ts = time.perf_counter()
        intervals = [cyclic_interval(g[i], box[i, 0], box[i, 1], N) for i in range(p)]
        chk = check_box(space, intervals, direct_limit=DIRECT_CELLS[p])
        t_check += time.perf_counter() - ts
        cones += chk.cones
        if chk.valid:
            best_vol, best_box = vol, box
            break
        ts = time.perf_counter()
        search.add(_keep_extents(space.runs(chk.witnesses, g), lo))
        t_search += time.perf_counter() - ts
    if best_box is None:
        raise UncertifiedRegionsError(
            "the given regions are not a valid box of the grasp space (some placement has Q below the "
            "threshold); extend regions of a sound inclusion test (vertex or convex)")
    intervals = tuple(cyclic_interval(g[i], best_box[i, 0], best_box[i, 1], N) for i in range(p))
    sides = np.array([len(iv) for iv in intervals], np.int64)
    t1 = time.perf_counter()
    return OptimalICR(
        grasp=g, quality=float(q0), criterion=criterion, alpha=a, regions=intervals, sides=sides,
        volume=int(np.prod(sides, dtype=object)), cells_evaluated=space.cells_evaluated,
        threshold=float(thr) if criterion == "quality" else 0.0,
        timing_s={"optimal": t1 - t0, "quality": space.time_quality_s, "search": t_search,
                  "check": t_check},
        iterations=iterations, cones_tested=cones,
    )


def _interval_extents(contains, g: np.ndarray, N: int) -> np.ndarray:
    """``(p, 2)`` reaches ``(a_i, b_i)`` of cyclic intervals containing the seeds; whole-contour
    intervals are ``(0, N - 1)``."""
    if len(contains) != len(g):
        raise InvalidParameterError(f"contains needs {len(g)} regions, got {len(contains)}")
    out = np.zeros((len(g), 2), np.int64)
    for i, (reg, s) in enumerate(zip(contains, g)):
        inside = np.zeros(N, bool)
        inside[np.asarray(reg, np.int64) % N] = True
        if not inside[s]:
            raise InvalidParameterError(f"region {i} does not contain its finger's point {int(s)}")
        k = int(inside.sum())
        if k == N:
            out[i] = (0, N - 1)
            continue
        fwd, bwd = inside[(s + np.arange(N)) % N], inside[(s - np.arange(N)) % N]
        b, a = int(np.argmin(fwd)) - 1, int(np.argmin(bwd)) - 1
        if a + b + 1 != k:
            raise InvalidParameterError(f"region {i} is not one cyclic interval of the contour")
        out[i] = (a, b)
    return out


def _keep_extents(cons: np.ndarray, lo) -> np.ndarray:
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


# ---------------------------------------------------------------------------------------------
# dense helpers (tests, pictures)
def evaluate_grasp_space(wrench_set: WrenchSet, n_fingers: int, threshold: float = 0.0,
                         strict: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Evaluate the whole grasp space of a small contour (``N**p`` cells: keep it small).

    Args:
        wrench_set: primitive wrenches of a 2D contour.
        n_fingers: ``p`` in {2, 3, 4}.
        threshold: validity threshold on ``Q``.
        strict: ``Q > threshold`` (``True``) or ``Q >= threshold`` (with ``QUALITY_RTOL`` slack).

    Returns:
        ``(quality (N,)*p float, valid (N,)*p bool)``.
    """
    p = _check_fingers(n_fingers)
    N = wrench_set.obj.n_points
    if N**p > 5_000_000:
        raise InvalidParameterError(
            f"{N}^{p} cells is too many to evaluate densely; use optimal_icr"
        )
    cells = np.indices((N,) * p).reshape(p, -1).T
    q, _ = batched_quality(wrench_set.wrenches[cells].reshape(len(cells), -1, 3), p)
    level = threshold if strict else threshold * (1 - defaults.QUALITY_RTOL) - 1e-12
    valid = q > level if strict else q >= level
    return q.reshape((N,) * p), valid.reshape((N,) * p)


def _largest_rectangle_histogram(heights: np.ndarray) -> tuple[int, int, int]:
    """Largest rectangle under a histogram with one stack scan: ``(area, left, right)``."""
    stack: list[int] = []
    best = (0, 0, -1)
    h = [*list(heights), 0]
    for j, hj in enumerate(h):
        start = j
        while stack and h[stack[-1]] >= hj:
            top = stack.pop()
            left = stack[-1] + 1 if stack else 0
            area = h[top] * (j - left)
            if area > best[0]:
                best = (int(area), left, j - 1)
            start = left
        del start
        stack.append(j)
    return best


def largest_box_dense(valid: np.ndarray) -> tuple[int, tuple]:
    """The paper's largest all-valid rectangle of a 2D binary grasp space (no wrap, no seed).

    Builds the histogram of consecutive valid cells row by row and scans it with a stack
    (linear time in the cells). Used for pictures like the paper's Fig. 3.

    Returns:
        ``(area, ((row0, row1), (col0, col1)))`` inclusive bounds.
    """
    v = np.asarray(valid, bool)
    if v.ndim != 2:
        raise InvalidParameterError("largest_box_dense takes a 2D boolean array")
    heights = np.zeros(v.shape[1], np.int64)
    best = (0, ((0, -1), (0, -1)))
    for r in range(v.shape[0]):
        heights = np.where(v[r], heights + 1, 0)
        area, left, right = _largest_rectangle_histogram(heights)
        if area > best[0]:
            hgt = int(heights[left : right + 1].min())
            best = (area, ((r - hgt + 1, r), (left, right)))
    return best
