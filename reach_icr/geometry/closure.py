"""Force closure and the grasp quality ``Q`` (Ferrari-Canny, L1 over primitive wrenches).

``Q`` is the distance from the origin to the nearest facet of the convex hull of the grasp's
primitive wrenches, computed with Qhull (its builds, and the check that lets the grasp hull take
the cheaper unmerged one: :mod:`reach_icr.geometry.hull_builds`; :func:`convex_hull` is re-exported
from there). ``Q <= 0`` means not force closure. Degenerate input
(too few wrenches, wrenches in a lower-dimensional subspace) is reported as "not force closure"
with the reason, never as a crash.

A second, independent method decides force closure by linear programming (HiGHS): the origin is
interior to ``CH(W)`` iff ``W`` spans the wrench space and some strictly positive convex
combination of the wrenches is zero. :func:`lp_force_closure` solves many such problems in one
block-diagonal LP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import QhullError

from .. import defaults
from ..jit import frozen, numba_enabled, writable
from .hull_builds import _check_hull_memory, _hull_facets, _merged_build, _timed_build, _unmerged_options, convex_hull
from .lp import solve_blocks

__all__ = ["GraspHull", "convex_hull", "grasp_hull", "grasp_quality", "lp_force_closure", "qualities"]


@dataclass(frozen=True, eq=False)
class GraspHull:
    """Convex hull of a grasp's primitive wrenches, with ownership and facet incidence."""

    wrenches: np.ndarray
    """``(k, w)`` float: the primitive wrenches."""
    owner: np.ndarray
    """``(k,)`` int: the finger (grasp position) each wrench belongs to."""
    quality: float
    """``Q``: distance from the origin to the nearest facet; ``<= 0`` when not force closure."""
    force_closure: bool
    """Whether the origin is strictly inside the hull."""
    reason: str
    """Why the grasp is not force closure (empty when it is)."""
    normals: np.ndarray
    """``(F, w)`` float: outward unit facet normals ``a_k`` (duplicates merged)."""
    offsets: np.ndarray
    """``(F,)`` float: facet plane offsets ``b_k``, with ``a_k . x <= b_k`` inside."""
    incidence: np.ndarray
    """``(F, k)`` bool: wrench lies on the facet's plane (within tolerance); stored one row per
    wrench (``incidence.T`` is C-contiguous)."""
    vertices: np.ndarray
    """``(V,)`` int: indices of the wrenches that are hull vertices (extreme points)."""
    qhull_s: float = 0.0
    """Seconds spent in Qhull building this hull (the floor that the other stages are measured by)."""

    @property
    def n_facets(self) -> int:
        """Number of distinct facets ``F``."""
        return int(self.normals.shape[0])


def _empty(wr, owner, reason, quality=0.0) -> GraspHull:
    w = wr.shape[1]
    return GraspHull(
        wr, owner, float(quality), False, reason, np.zeros((0, w)), np.zeros(0),
        np.zeros((0, len(wr)), bool), np.zeros(0, np.int64),
    )


def _distinct_rows(key: np.ndarray) -> np.ndarray:
    """Indices of the first occurrence of each distinct row of ``key``, in order.

    Rows are hashed to one integer each (cheap to sort); a hash collision between different
    rows is detected and then the exact row-wise ``np.unique`` decides.
    """
    k = key.astype(np.int64)
    h = k @ _HASH_WEIGHTS[: k.shape[1]]
    _, first, inverse = np.unique(h, return_index=True, return_inverse=True)
    if not np.array_equal(k, k[first[inverse.reshape(-1)]]):
        _, first = np.unique(k, axis=0, return_index=True)
    return np.sort(first)


_HASH_WEIGHTS = np.random.default_rng(20240611).integers(1, 2**61, size=16, dtype=np.int64)
#: The kernels' hash weights per wrench dimension ``w`` (read-only, one signature): ``w + 1`` of them.
_HASH_KEYS = {w: frozen(_HASH_WEIGHTS[: w + 1], np.int64) for w in range(1, 15)}


def grasp_hull(wrenches, owner=None, facet_tol: float = defaults.FACET_TOL) -> GraspHull:
    """Hull, quality and facet structure of a set of wrenches.

    Args:
        wrenches: ``(k, w)`` primitive wrenches.
        owner: ``(k,)`` finger index per wrench (default: all 0).
        facet_tol: distance under which a wrench counts as lying on a facet plane.

    Returns:
        A :class:`GraspHull`; for degenerate input it has no facets, ``quality`` 0 and a reason.
    """
    wr = np.asarray(wrenches, dtype=float)
    k, w = wr.shape
    own = np.zeros(k, np.int64) if owner is None else np.asarray(owner, np.int64)
    if k < w + 1:
        return _empty(wr, own, f"{k} primitive wrenches cannot enclose the origin in {w}D (need > {w})")
    key_scale = max(facet_tol, 1e-12)
    if numba_enabled():  # non-finite entries: scipy refuses NaN, Qhull inf; the kernel's scale is NaN
        try:
            (_, normals, offsets, incT, vertices, quality, scale), qhull_s = _compiled_facets(wr, facet_tol, key_scale)
        except (QhullError, ValueError) as exc:
            if not np.all(np.isfinite(wr)):
                return _empty(wr, own, _NOT_FINITE)
            if not isinstance(exc, QhullError):
                raise
            return _hull_error(wr, own, exc)
        if not math.isfinite(scale):
            return _empty(wr, own, _NOT_FINITE)
        incidence = incT.T  # (F, k), stored one row per wrench
    else:
        if not math.isfinite(float(wr.sum())) and not np.all(np.isfinite(wr)):  # a NaN or inf entry makes the sum one
            return _empty(wr, own, _NOT_FINITE)
        try:
            simplices, eq, qhull_s = _hull_facets(wr, facet_tol)
        except QhullError as exc:
            return _hull_error(wr, own, exc)
        scale = _scale(wr)
        # merge the triangulated pieces of one facet
        eq = eq[_distinct_rows(np.round(eq / key_scale / 1e3))]
        normals, offsets = np.ascontiguousarray(eq[:, :w]), -eq[:, w]
        dist = wr @ normals.T - offsets  # (k, F), <= 0 inside
        incidence = (np.abs(dist) <= facet_tol * max(scale, 1.0)).T  # (F, k), one row per wrench in memory
        vertices = np.unique(simplices)
        quality = float(offsets.min())
    fc = quality > facet_tol * max(scale, 1.0)
    if not fc:
        # a hull with the ball of radius Q > tol * scale inside has rank w (sigma_min >= Q), so
        # the rank is looked at only here
        rank_reason = _rank_reason(wr, scale)
        if rank_reason:
            return _empty(wr, own, rank_reason)
    return GraspHull(
        wr, own, quality, bool(fc), "" if fc else "the origin is not strictly inside the wrench hull",
        normals, offsets, incidence, np.asarray(vertices, np.int64), qhull_s,
    )


_NOT_FINITE = "wrenches contain NaN or infinity"


def _scale(wr: np.ndarray) -> float:
    """The largest wrench norm (NaN or inf when an entry is)."""
    return math.sqrt(float(np.einsum("ij,ij->i", wr, wr).max()))


def _hull_error(wr, own, exc: Exception) -> GraspHull:
    """The empty hull of a set Qhull refused, with the reason (rank, else Qhull's message)."""
    rank_reason = _rank_reason(wr, _scale(wr))
    if rank_reason:
        return _empty(wr, own, rank_reason)
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else "Qhull failed"
    return _empty(wr, own, f"degenerate wrench set: {msg}")


def _compiled_facets(pts: np.ndarray, tol: float, key_scale: float):
    """``((ok, normals, offsets, incT, vertices, quality, scale), qhull_s)``: the distinct facets of
    the hull of ``pts``, as :func:`_hull_facets` and the numpy bookkeeping of :func:`grasp_hull`
    give them, with one compiled call per Qhull build tried (:func:`hull_kernel.grasp_facets`;
    ``scale`` is NaN when an entry of ``pts`` is not finite).

    Raises:
        QhullError: the merged build fails too. ValueError: scipy refused a NaN entry.
    """
    from . import hull_kernel  # lazy: numba loads only when the compiled kernels run

    if pts.shape[1] >= 4:  # sizes that would not fit are refused up front
        _check_hull_memory(pts)
    pts = writable(pts, float)
    weights = _HASH_KEYS.get(pts.shape[1])
    if weights is None:
        weights = frozen(_HASH_WEIGHTS[: pts.shape[1] + 1], np.int64)
    qhull_s = 0.0
    if pts.shape[1] >= 5 and len(pts) <= defaults.UNMERGED_HULL_MAX_POINTS:  # _unmerged_builds, written out
        built, qhull_s = _timed_build(pts, "Q0")
        if built is None:  # Qhull refused: the second unmerged build
            built, seconds = _timed_build(pts, next(o for o in _unmerged_options(pts) if o != "Q0"))
            qhull_s += seconds
        if built is not None:
            facets = hull_kernel.grasp_facets(pts, *built, True, float(tol), float(key_scale), weights)
            if facets[0]:
                return facets, qhull_s
    merged, merged_s = _merged_build(pts)
    return hull_kernel.grasp_facets(pts, *merged, False, float(tol), float(key_scale), weights), qhull_s + merged_s


def _rank_reason(wr: np.ndarray, scale: float) -> str:
    """Why a wrench set is rank deficient (empty when it spans the wrench space)."""
    w = wr.shape[1]
    rank = int(np.linalg.matrix_rank(wr, tol=1e-10 * max(scale, 1e-300)))
    if rank < w:
        return f"wrenches span only {rank} of {w} wrench dimensions (too few or degenerate contacts)"
    return ""


def grasp_quality(wrenches) -> float:
    """``Q`` of a wrench set (see :func:`grasp_hull`): ``<= 0`` when not force closure."""
    wr = np.asarray(wrenches, dtype=float)
    k, w = wr.shape
    if k < w + 1 or not np.all(np.isfinite(wr)):
        return 0.0
    try:
        _, eq, _ = _hull_facets(wr, defaults.FACET_TOL)
    except QhullError:
        return 0.0
    return float(-eq[:, -1].max())


def qualities(wrench_sets) -> np.ndarray:
    """``Q`` of each of ``B`` wrench sets given as a ``(B, k, w)`` array."""
    ws = np.asarray(wrench_sets, dtype=float)
    return np.array([grasp_quality(x) for x in ws])


def lp_force_closure(wrench_sets, tol: float = defaults.LP_FC_TOL) -> tuple[np.ndarray, np.ndarray]:
    """Force closure of ``B`` wrench sets by linear programming, in one HiGHS solve.

    For each set, ``max t`` s.t. ``W^T lambda = 0``, ``sum(lambda) = 1``, ``lambda_j >= t``.
    The set is force closure iff ``t* > tol`` and the wrenches span the wrench space.

    Args:
        wrench_sets: ``(B, k, w)`` array, or ``(k, w)`` for one set.
        tol: margin above which ``t*`` counts as positive.

    Returns:
        ``(force_closure (B,) bool, margin (B,) float)`` where margin is ``t*``.
    """
    ws = np.asarray(wrench_sets, dtype=float)
    if ws.ndim == 2:
        ws = ws[None]
    B, k, w = ws.shape
    nv = k + 1  # lambda (k) and t per block
    # equality block: [W^T 0; 1^T 0]
    blk_eq = np.zeros((B, w + 1, nv))
    blk_eq[:, :w, :k] = np.transpose(ws, (0, 2, 1))
    blk_eq[:, w, :k] = 1.0
    blk_ub = np.hstack([-np.eye(k), np.ones((k, 1))])  # t - lambda_j <= 0
    c = np.zeros(nv)
    c[k] = -1.0
    # lambda may go negative (bounded) so that every block stays feasible; t* > 0 still
    # certifies a strictly positive combination.
    bounds = np.array([[-1e3, 1e3]] * k + [[-1.0, 1.0]])
    sol = solve_blocks(c, A_ub=[blk_ub] * B, b_ub=np.zeros(k), A_eq=blk_eq, b_eq=np.r_[np.zeros(w), 1.0],
                       bounds=bounds)
    margin = np.where(sol.solved, sol.x[:, k], -np.inf)  # a block without a solution: no certificate
    ranks = np.linalg.matrix_rank(ws) if B else np.zeros(0, int)
    fc = (margin > tol) & (ranks >= w)
    return fc, margin
