"""Qhull's builds of a point set, and the check that makes an unmerged build the hull.

Qhull's default in 5D and more merges facets as it builds (``Qx``), which costs 2-4x the unmerged
build (``Q0``) on grasp wrench sets. :func:`convex_hull` and the grasp hull of
:mod:`reach_icr.geometry.closure` take the unmerged build when a check proves it is the hull (every
point below every facet plane, every ridge with a facet on both sides, every listed vertex
extreme), and the merged build otherwise. Here: the builds (scipy's Qhull wrapper, timed), the
check in numpy (its compiled form is :mod:`reach_icr.geometry.hull_kernel`) and the memory
estimate that refuses a grasp hull too large to build.
"""

from __future__ import annotations

import os
import time

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .. import defaults
from ..jit import frozen, numba_enabled
from ..limits import BYTES_PER_FACET, check_memory, hull_facets

__all__ = ["UNMERGED_ROUNDOFF", "convex_hull"]


def convex_hull(points, tol: float = defaults.FACET_TOL) -> ConvexHull:
    """Qhull convex hull, computed without facet merging when that is provably correct.

    Qhull's default in 5D and more (``Qx``, exact pre-merges) costs 2-4x the unmerged build
    (``Q0``) on grasp wrench sets (6D, 54-72 points: 7.3 -> 2.2 ms, 16 -> 4.4 ms). The unmerged
    output is accepted only if it passes a check that makes it the hull: every point lies
    within ``tol * scale`` below every facet plane (so each facet supports the set), every
    ridge has a facet on both sides (a closed simplicial (d-1)-cycle made of supporting facets
    is the whole hull boundary), and every listed vertex is an extreme point (so ``vertices``
    matches the merged build, which never lists points inside a face). Otherwise, or when Qhull
    refuses the unmerged build, the default merged build is returned. Sets of more than
    ``UNMERGED_HULL_MAX_POINTS`` points (mostly interior, where the check costs more than it
    saves) go to the merged build directly.

    The grasp hull (``closure.grasp_hull``, ``closure.grasp_quality``) answers a refusal (a precision
    error: coplanar wrenches, e.g. of contacts on one box face, make Qhull stop at a "concave"
    ridge of 1e-14, its own roundoff estimate being ~3e-15) with a second unmerged build, Qhull's
    roundoff set to ``UNMERGED_ROUNDOFF`` of the points' scale (``Q0 En``: such ridges then count
    as coplanar, and the facet merge joins their pieces), under the same check, before the merged
    build. The check is what makes a build the hull, whichever options produced it. This function
    does not: on the ``paper`` extension's 5D cone sections (bottle 3f, 21 hulls of 18-3303
    points) the retry was refused again or failed the check on 7 of the 11 refused sets, costing
    1-13 ms each before the merged build.

    Measured on Table II's box 3f sets (54 wrenches, 6 edges x 3 layers; 30 grasps, thread CPU
    time, min of 3, load 9.5): ``Q0`` 2.34 ms, refused on 5 of 30 (concave ridges, one
    topology error); ``Q0 E1e-13`` (or ``E1e-12``, ``E1e-11``) refused on none of those 5, 2.5
    ms, its checked facet planes and vertices equal to the merged build's on every grasp of
    Table II's four cells and of the issue-13 cells (30 each; one box-4f grasp per cell fails
    the check, as with ``Q0``); ``Qx`` 9.0 ms, ``C-0`` 9.1 ms; ``Q0`` with ``Q12``, ``Qbb``,
    ``Q9``, ``Q14`` or ``Qs`` within noise of ``Q0`` and still refused on 3-6 of 30; ``Q0 V0``,
    ``Q0 Q15``, ``Q0 R1e-14`` refused on all; the joggled build ``QJ`` (3.3 ms) passes the check
    but its slivers over degenerate ridges give twice the facets, supporting planes that are no
    facets of the hull (harmless to the ``vertex`` and ``convex`` tests, not to ``paper``'s), so
    it is not used; ``Q0 Po`` aborts the process inside Qhull (never use it).

    Raises:
        QhullError: the default build fails too (degenerate input).
    """
    pts = np.asarray(points, dtype=float)
    # No memory check here: this serves the extension's cones, whose points are a region's wrenches
    # (mostly interior, few facets); the grasp hull's estimate (limits.hull_facets) would refuse
    # sizes that fit easily (1084 points: "17.8 GiB"). Grasp hulls are checked in _hull_facets.
    if pts.shape[1] >= 5 and len(pts) <= defaults.UNMERGED_HULL_MAX_POINTS:
        try:  # the plain unmerged build only: on the extension's cone sections the retry costs more than it saves
            hull = ConvexHull(pts, qhull_options="Q0")
        except QhullError:
            hull = None
        margin = tol * max(float(np.abs(pts).max()), 1.0)
        if hull is not None and _unmerged_is_hull(pts, hull.simplices, hull.neighbors, hull.equations, margin):
            return hull
    return ConvexHull(pts)


#: Qhull's roundoff for the second unmerged build, relative to ``max(|points|_max, 1)``: ~30x its
#: own estimate on grasp wrench sets, 1e-4 of the check's ``FACET_TOL``.
UNMERGED_ROUNDOFF = 1e-13


def _unmerged_options(pts: np.ndarray):
    """Qhull's unmerged builds, in order: plain, then with the roundoff raised (see :func:`convex_hull`;
    the second's scale is computed only when it is asked for)."""
    yield "Q0"
    yield f"Q0 E{UNMERGED_ROUNDOFF * max(float(np.abs(pts).max()), 1.0):.3g}"


_checked_sizes: dict = {}  # (points, dimension, memory budget setting) -> the estimate fitted
try:  # the budget setting read straight from os.environ's own dict (os.environ.get costs 2 us per grasp)
    _ENVIRON, _BUDGET_KEY = os.environ._data, os.environ.encodekey("REACH_ICR_MEMORY_BUDGET")
except AttributeError:  # pragma: no cover - another os.environ
    _ENVIRON, _BUDGET_KEY = os.environ, "REACH_ICR_MEMORY_BUDGET"


def _check_hull_memory(pts: np.ndarray) -> None:
    """Refuse a hull whose facets would not fit the memory budget (once per size and budget
    setting: the check reads the environment and the machine's memory)."""
    key = (len(pts), pts.shape[1], _ENVIRON.get(_BUDGET_KEY))
    if key in _checked_sizes:
        return
    check_memory(hull_facets(len(pts), pts.shape[1]) * BYTES_PER_FACET,
                 f"the convex hull of {len(pts)} grasp wrenches", "--edges or --layers, or the fingers")
    _checked_sizes[key] = True


def _unmerged_is_hull(pts, simplices, neighbors, equations, margin) -> bool:
    """The check of :func:`convex_hull` on an unmerged build (compiled when numba is there)."""
    if numba_enabled():
        from . import hull_kernel  # lazy: numba loads only when the compiled kernels run

        return bool(hull_kernel.verify_unmerged(frozen(pts, float), frozen(simplices, np.int64),
                                                frozen(neighbors, np.int64), frozen(equations, float), float(margin)))
    if not (neighbors.size and neighbors.min() >= 0):
        return False
    eq = equations
    if float((pts @ eq[:, :-1].T + eq[:, -1]).max()) > margin:
        return False
    return _vertices_extreme(pts, simplices, equations, margin)


def _vertices_extreme(pts: np.ndarray, simplices, equations, margin: float) -> bool:
    """Every listed vertex of an unmerged hull is an extreme point, by more than ``margin``.

    For vertex ``v`` the sum ``u`` of its facets' normals lies inside its normal cone when
    ``v`` is extreme, so ``v`` is then the unique maximizer of ``u . x`` over the points; a
    listed but non-extreme point (inside a face, which the unmerged build can report as a
    vertex) ties with that face's vertices."""
    eq = equations
    n, d = pts.shape
    rows = simplices.ravel()
    normals = np.repeat(eq[:, :d], simplices.shape[1], axis=0)
    U_all = np.column_stack([np.bincount(rows, weights=normals[:, c], minlength=n) for c in range(d)])
    verts = np.unique(rows)
    U = U_all[verts]
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    vals = U @ pts.T
    rows = np.arange(len(verts))
    own = vals[rows, verts].copy()
    vals[rows, verts] = -np.inf
    return bool((own - vals.max(axis=1)).min() > margin)


try:  # scipy's own Qhull wrapper, without ConvexHull's area and volume pass (15-20% of its time)
    from scipy.spatial._qhull import _Qhull
except ImportError:  # pragma: no cover - a scipy without it: the public class does the same
    _Qhull = None


def _qhull_facets(pts: np.ndarray, options: str):
    """``(simplices, neighbors, equations)`` of Qhull (``i Qt`` + ``options``), as ``ConvexHull``.

    Raises:
        QhullError: Qhull failed (precision error or degenerate input).
    """
    global _Qhull
    if _Qhull is not None:
        try:
            q = _Qhull(b"i", pts, options.encode(), required_options=b"Qt")
        except (TypeError, AttributeError):  # pragma: no cover - the private signature changed
            _Qhull = None
        else:
            try:
                q.triangulate()
                simplices, neighbors, equations, _, _ = q.get_simplex_facet_array()
            finally:
                q.close()
            return simplices, neighbors, equations
    h = ConvexHull(pts, qhull_options=options or None)
    return h.simplices, h.neighbors, h.equations


def _hull_facets(pts: np.ndarray, tol: float):
    """``(simplices, equations, qhull_s)`` of the hull of ``pts``: the verified unmerged build when
    it is the hull (see :func:`convex_hull`), else the merged one; ``qhull_s`` is the time spent
    in Qhull, every build tried included.

    Raises:
        QhullError: the merged build fails too.
    """
    if pts.ndim == 2 and pts.shape[1] >= 4:  # sizes that would not fit are refused up front
        _check_hull_memory(pts)
    qhull_s = 0.0
    for facets, seconds in _unmerged_builds(pts):
        qhull_s += seconds
        if facets is not None:
            simplices, neighbors, equations = facets
            margin = tol * max(float(np.abs(pts).max()), 1.0)
            if _unmerged_is_hull(pts, simplices, neighbors, equations, margin):
                return simplices, equations, qhull_s
            break  # checked and not the hull: the retry only answers Qhull's refusals
    (simplices, _, equations), merged_s = _merged_build(pts)
    return simplices, equations, qhull_s + merged_s


def _unmerged_builds(pts: np.ndarray):
    """Qhull's unmerged builds of ``pts`` (:func:`_unmerged_options`) where they are tried (5D and
    up, at most ``UNMERGED_HULL_MAX_POINTS`` points), one at a time, the second only after Qhull
    refused the first (the caller stops at a build that fails its check, or passes it):
    ``((simplices, neighbors, equations) or None, seconds in Qhull)``; ``None``: Qhull refused."""
    if pts.shape[1] < 5 or len(pts) > defaults.UNMERGED_HULL_MAX_POINTS:
        return
    for options in _unmerged_options(pts):
        facets, seconds = _timed_build(pts, options)
        yield facets, seconds
        if facets is not None:
            return


def _timed_build(pts: np.ndarray, options: str):
    """``((simplices, neighbors, equations) or None, seconds in Qhull)`` of one unmerged build;
    ``None``: Qhull refused it."""
    t = time.perf_counter()
    try:
        facets = _qhull_facets(pts, options)
    except QhullError:
        facets = None
    return facets, time.perf_counter() - t


def _merged_build(pts: np.ndarray):
    """Qhull's merged build of ``pts`` (``Qx`` from 5D): ``((simplices, neighbors, equations),
    seconds in Qhull)``.

    Raises:
        QhullError: degenerate input.
    """
    t = time.perf_counter()
    facets = _qhull_facets(pts, "Qx" if pts.shape[1] >= 5 else "")
    return facets, time.perf_counter() - t
