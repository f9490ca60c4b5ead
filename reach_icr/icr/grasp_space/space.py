"""The grasp space of a 2D contour: cyclic intervals, boxes of cells, and :class:`GraspSpace`.

:class:`GraspSpace` evaluates cells (with a cache and witnesses), the supports of its points and
the runs of points covering a direction; :func:`evaluate_grasp_space` and
:func:`largest_box_dense` evaluate a small grasp space in full (the paper's histogram-and-stack
largest rectangle; tests and pictures).
"""

from __future__ import annotations

import time

import numpy as np

from ... import defaults
from ...errors import InvalidParameterError
from ...geometry.wrenches import WrenchSet
from ..choices import CRITERIA as _CRITERIA
from .directions import cone_lower_bounds
from .quality import batched_quality, quality_and_normal

__all__ = [
    "CRITERIA",
    "GraspSpace",
    "box_cells",
    "check_criterion",
    "check_fingers",
    "cyclic_interval",
    "evaluate_grasp_space",
    "largest_box_dense",
]

#: Validity criteria of a grasp-space cell.
CRITERIA: tuple[str, ...] = _CRITERIA.names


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


def check_criterion(criterion: str) -> str:
    return _CRITERIA.check(criterion)


def check_fingers(p) -> int:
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
        self.p = check_fingers(n_fingers)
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
    p = check_fingers(n_fingers)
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
