"""Method ``paper``: the seed paper's Algorithms 3-5 (Section III of Dang, Vu, Roa, Borst; *not
certified*: audit it). Notation in :mod:`reach_icr.icr.extension`.

Algorithm 3 (``M_i``), the order, ``E_i``, ``comb(f)``, ``D_i``, Eq. 4 and breadth-first growth
follow the text. Convex cones are computed with Qhull as the hull of the points together with the
origin, keeping the facets through the origin (``_cone``); a cone is classified explicitly as
*empty*, *full* (the origin is interior to the hull, so the cone is the whole space or the whole
span), *degenerate* (the points span a subspace: the cone is computed in that subspace, and
membership means "in the span and inside there") or *proper*. Before two regions' sets are
combined, each set is reduced to the generators of its own cone (the points on its facets through
the origin, or the hull vertices of a full cone), and the cones of the ``comb`` sets are cached by
the set of regions they combine, so a cone shared by several facets is built once; every cone is
also memoized by its input array (an ``M_i`` recomputed unchanged, or equal sets of two regions,
cost one build). A cone of several regions that an LP proves full skips Qhull (only its kind is
used, :func:`_surely_full`). The Eq. 1 test of a wrench is computed once per surface point and
finger, so recomputing ``M_i`` after a growth only evaluates the new points.

Interpretations, each with its reason:

1. **``M_i`` (Eq. 1).** A primitive wrench of a region point enters ``M_i`` when it lies beyond
   *all* shifted planes of finger ``i`` at once (``a_k . w >= r`` for every facet ``k`` touching a
   wrench of finger ``i``), as Eq. 1 and Algorithm 3 state. In 6D wrench space no wrench passes
   that test on the 3D benchmarks (finger ``i`` touches hundreds of facets with widely spread
   normals), so ``M_i`` would be empty and ``E_j`` would ignore finger ``i`` altogether. Fallbacks,
   recorded per finger in ``details['m_level']``: level 1 is Eq. 1 literally; level 2, used only
   when level 1 is empty, takes the wrenches beyond all planes of *one hull vertex* owned by
   finger ``i`` (the per-vertex search zones, the nearest reading that is non-empty for every
   point accepted by a sound initial test); level 3, when that is empty too, takes every
   primitive wrench of the region (the overestimate the paper warns about, but never empty).
2. **``M_i`` is recomputed after region ``i`` is extended** (Eq. 1 applied to the region as it
   stands). Algorithm 4 builds ``M`` once, before the loop; but then the smallest-first order
   would not matter, and later regions would ignore the earlier extensions completely.
3. **Eq. 4, which case.** When the origin is interior to ``CH(M'_i)`` (equivalently ``E_i`` is the
   whole space or span) the second case, ``S_i+ = -CH(M'_i)``, is used for every ``n``, also for
   ``n = 2``: the first case would give ``S_i+ = -E_i`` = everything, an empty constraint.
   Otherwise ``n = 2`` uses ``S_i+ = -E_i`` and ``n >= 3`` uses ``-(E_i - D_i)``.
4. **Inclusion test, no discard region** ("if only the linear combination of its primitive
   wrenches is inside ``S_i+``, while none of its primitive wrenches are inside ``S_i+``"). Read as
   *"it suffices that a convex combination of its primitive wrenches lies inside ``S_i+``, even
   when no single primitive wrench does"*: a point is accepted when some convex combination of
   ``W_p`` lies in the (relative) interior of ``S_i+``. The literal reading (a combination inside
   and no single wrench inside) would reject the points whose wrenches lie deepest inside the
   search region, which contradicts the geometry of Fig. 9a. Decided exactly by one
   block-diagonal HiGHS LP per growth wave (single wrenches first, in closed form). For the cone
   ``-E_i`` the scale of the combination is immaterial; for the bounded ``-CH(M'_i)`` a convex
   combination (weights summing to one) is meant, since with arbitrary scaling every point would
   pass.
5. **Three fingers** ("at least one primitive wrench is inside ``S_i+`` and none is inside
   ``-D_i``"): taken literally: some ``w`` with ``-w`` in the interior of ``E_i`` and not in
   ``D_i``, and no ``w`` with ``-w`` in (closed) ``D_i``.
6. **Four or more fingers** ("all the primitive wrenches are inside ``S_i+``"): taken literally:
   every ``w`` of the point has ``-w`` in the interior of ``E_i`` and outside (closed) ``D_i``.
7. **Interior vs closure.** ``E_i`` and ``CH(M'_i)`` are tested with their open (relative)
   interior, ``D_i`` with its closure, both at tolerance ``EXT_CONE_TOL``: a wrench on the
   boundary of the discard region is discarded. A degenerate ``E_i`` has an empty interior in
   wrench space, so cases 5 and 6 accept nothing (a single wrench lies in a lower-dimensional
   cone only by accident); case 4 uses the relative interior (the LP keeps the combination in the
   span), which is what a two-finger planar grasp needs.
8. **Growth.** Every point of the initial region is kept without a test (Algorithm 4 line 2
   initializes ``ICR+`` with ``ICR``) and its neighbours are enqueued; only new points are tested,
   and only accepted points are grown through. Points outside the candidate mask are never tested
   nor grown through, as in :func:`~reach_icr.icr.regions.compute_icr`.
9. **``CH(M'_i)`` in the hull case** is the hull of the points kept by the per-region cone
   reduction (the points on the facets of ``CC(M_j)``), a subset of ``M'_i``; its hull lies inside
   the exact ``CH(M'_i)``, so the search region is, if anything, smaller. Reason: the exact 6D hull
   of ``M'_i`` is out of reach (805 wrenches of one bottle region: 102 282 facets, 5.6 s). The
   combination test is a V-representation LP, with an exact quick rejection first (a direction
   ``u`` with ``h_p(u) + h_V(u) < 0`` separates ``CH(W_p)`` from ``-CH(V)``). When ``V`` is
   full-dimensional with the origin inside, the LP's answer is obtained faster and identically
   away from the boundary through the gauge of ``CH(V)`` (:class:`_HullGauge`: exact re-solved
   basis certificates shared between neighbouring points, small LPs for the rest, the reference
   LP only within ``_GAUGE_MARGIN`` of the boundary). Before all of these, a batched dense simplex
   on the gauge LP (:func:`_gauge_simplex`, one small tableau per candidate of the wave) settles
   almost every candidate at the same levels: accepted on a re-solved, checked certificate with
   gauge ``<=`` the acceptance level, rejected on a weak-duality bound ``>= 1 + _GAUGE_MARGIN``
   (a separating direction); only the others go through the steps above.
10. **The quality level.** The paper's test only aims at force closure; ``alpha`` enters through
   the shifted planes of Eq. 1. Under ``criterion='quality'`` the result is audited against
   ``alpha * Q0``, under ``'fc'`` against ``Q > 0``. Neither is guaranteed: audit it.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ... import defaults
from ...jit import frozen, numba_enabled
from ..regions import gather_neighbors
from .cones import _memo_cone
from .planes import _finger_planes, _FingerPlanes, _frontier
from .result import MethodOutput
from .search_region import _PaperRegion

#: Planes of Eq. 1 checked at once on the wrenches still passing (see :func:`_m_masks`).
_M_SET_FIRST = defaults.EXT_M_SET_FIRST
#: Leave out of ``M_i`` the wrenches that others at the same point generate (:class:`_InnerForces`);
#: ``False`` gives the whole input (the tests compare the two).
_DROP_INNER = True


def _m_masks(W_reg: np.ndarray, fp: _FingerPlanes, r: float):
    """Per wrench of ``W_reg (P, m, w)``: ``(level 1, level 2)`` membership of Eq. 1, ``(P, m)`` bool each.

    A wrench is in level 1 when ``a_k . w >= r`` for every plane ``k``, in level 2 when that holds
    for every plane of some group (hull vertex). Compiled (:func:`.kernels.beyond_groups`) when
    numba runs, else :func:`_m_masks_numpy`."""
    if not numba_enabled():
        return _m_masks_numpy(W_reg, fp, r)
    from .kernels import beyond_groups

    P, m, w = W_reg.shape
    lens = np.array([len(c) for c in fp.v_lists], np.int64)
    lvl1, lvl2 = beyond_groups(frozen(W_reg.reshape(-1, w), float), frozen(fp.normals, float), float(r),
                               frozen(fp.v_cols, np.int64), frozen(fp.v_starts, np.int64),
                               frozen(fp.v_starts + lens, np.int64))
    return lvl1.reshape(P, m), lvl2.reshape(P, m)


def _m_masks_numpy(W_reg: np.ndarray, fp: _FingerPlanes, r: float):
    """:func:`_m_masks` in numpy (the reference): planes are checked a chunk at a time on the
    wrenches that passed all earlier ones (most fail within the first chunk)."""
    P, m, w = W_reg.shape
    X = W_reg.reshape(-1, w)

    def passing(cols) -> np.ndarray:
        alive = np.arange(len(X))
        step = _M_SET_FIRST
        for s0 in range(0, len(cols), step):
            if len(alive) == 0:
                break
            c = cols[s0 : s0 + step]
            alive = alive[(X[alive] @ fp.normals[c].T >= r).all(axis=1)]
        out = np.zeros(len(X), bool)
        out[alive] = True
        return out

    lvl1 = passing(np.arange(fp.normals.shape[0])).reshape(P, m)
    lvl2 = np.zeros(P * m, bool)
    for cols in fp.v_lists:  # one pass per group (hull vertex of the finger), not per wrench
        lvl2 |= passing(np.asarray(cols, np.int64))
    return lvl1, lvl2.reshape(P, m)


def _m_set(W_reg: np.ndarray, fp: _FingerPlanes, r: float, masks=None, inner=None):
    """Eq. 1 with the documented fallbacks: ``(M (k, w), level)``. ``masks``: the
    :func:`_m_masks` of ``W_reg`` when already known (they are per wrench). ``inner``: an
    :class:`_InnerForces` of the wrench set; with it, ``M`` leaves out the wrenches that are
    positive combinations of others of ``M`` at the same point (the same cone ``CC(M)``)."""
    if len(W_reg) == 0:
        return np.zeros((0, W_reg.shape[-1])), 3
    lvl1, lvl2 = _m_masks(W_reg, fp, r) if masks is None else masks
    level = 1 if lvl1.any() else 2 if lvl2.any() else 3
    sel = lvl1 if level == 1 else lvl2 if level == 2 else np.ones(W_reg.shape[:2], bool)
    if inner is not None and sel.any(axis=1).sum() > 1:  # one point's cone is 3D: its 2D section's hull
        sel = sel & ~inner.redundant(sel)  # lists the vertices in another order (not by input row)
    return W_reg[sel], level


class _InnerForces:
    """Which selected primitive wrenches of a contact point are positive combinations of the
    others selected at that point, so that ``CC(M_i)`` is the cone of the rest.

    At a point ``p`` the primitive force of slot ``s = l * n_edges + j`` is ``n + c_s`` normalized,
    with ``c_s = a_l (cos phi_j t1 + sin phi_j t2)`` (``a_l = mu (l + 1) / n_layers``,
    ``phi_j = 2 pi j / n_edges``; the normal ray, if any, has ``c = 0``), as
    :func:`~reach_icr.geometry.wrenches.primitive_forces` builds them, and the wrench
    ``(f, (p - c) x f / rho)`` is linear in ``f``. So when ``c_s`` is a convex combination of the
    other selected slots' ``c_t``, the wrench of ``s`` is a positive combination of theirs (the same
    weights on the unnormalized forces). A slot is dropped when its ``c_s`` lies strictly inside
    (by ``1e-9 mu``) the 2D convex hull of the selected slots' ``c``: it is then no extreme ray of
    ``CC(M_i)`` either. The answer depends only on the point's selection, a bit mask; masks are
    decided once each. On bottle 3f's ``M_i`` sets this drops about half of the wrenches (mostly
    inner layers under a cap of outer ones), and Qhull, whose time on these 5D sections grows with
    the points near the boundary, is that much faster."""

    def __init__(self, ws):
        ne, nl = int(ws.n_edges), int(ws.n_layers)
        phi = 2 * np.pi * np.arange(ne) / ne
        a = ws.mu * np.arange(1, nl + 1) / nl
        c = np.stack([(a[:, None] * np.cos(phi)[None]).ravel(), (a[:, None] * np.sin(phi)[None]).ravel()], axis=1)
        self.c = np.vstack([c, np.zeros((int(ws.normal_ray), 2))])
        self.margin = 1e-9 * ws.mu
        self.bits = np.left_shift(np.int64(1), np.arange(len(self.c), dtype=np.int64))
        key = (float(ws.mu), ne, nl, bool(ws.normal_ray))
        self._drop = _INNER_DROPS.setdefault(key, {})  # shared by the wrench sets of one cone layout

    @classmethod
    def of(cls, ws):
        """For a 3D point-contact wrench set with friction and at least 3 edges (its slots as above), else None."""
        m = ws.wrenches.shape[1]
        if ws.obj.dim != 3 or ws.contact != "point" or not ws.mu > 0 or ws.n_edges < 3:
            return None
        if m != ws.n_edges * ws.n_layers + int(ws.normal_ray) or m > 62:
            return None
        return cls(ws)

    def _mask(self, code: int) -> int:
        """Bit mask of the dropped slots of the selection ``code``."""
        if code not in self._drop:
            idx = np.flatnonzero((code >> np.arange(len(self.c))) & 1)
            drop = 0
            if len(idx) >= 4:
                try:
                    eq = ConvexHull(self.c[idx]).equations
                except QhullError:  # collinear: nothing strictly inside
                    eq = None
                if eq is not None:
                    inside = (self.c[idx] @ eq[:, :2].T + eq[:, 2] < -self.margin).all(axis=1)
                    drop = int(self.bits[idx[inside]].sum())
            self._drop[code] = drop
        return self._drop[code]

    def redundant(self, sel: np.ndarray) -> np.ndarray:
        """``(P, m)`` bool: the selected slots of ``sel (P, m)`` to leave out."""
        codes, inv = np.unique(sel.astype(np.int64) @ self.bits, return_inverse=True)
        drop = np.array([self._mask(int(code)) for code in codes], np.int64)[inv.ravel()]
        return (drop[:, None] & self.bits[None]) != 0


#: :class:`_InnerForces`'s decided masks per cone layout ``(mu, edges, layers, normal ray)``, kept
#: for the process (a few hundred small ints per layout; each costs a 2D hull once).
_INNER_DROPS: dict = {}


class _MasksByPoint:
    """:func:`_m_masks` of one finger, computed once per surface point (a grown region only
    evaluates its new points)."""

    def __init__(self, W: np.ndarray, fp: _FingerPlanes, r: float, inner=None):
        self.W, self.fp, self.r, self.inner = W, fp, r, inner
        N, m, _ = W.shape
        self.known = np.zeros(N, bool)
        self.lvl1 = np.zeros((N, m), bool)
        self.lvl2 = np.zeros((N, m), bool)

    def m_set(self, pts: np.ndarray):
        """:func:`_m_set` of the points ``pts`` (sorted indices)."""
        new = pts[~self.known[pts]]
        if len(new):
            self.lvl1[new], self.lvl2[new] = _m_masks(self.W[new], self.fp, self.r)
            self.known[new] = True
        return _m_set(self.W[pts], self.fp, self.r, (self.lvl1[pts], self.lvl2[pts]), self.inner)


def extend_paper(icr, mask, criterion: str, opts) -> MethodOutput:
    """Method ``paper`` (see the module doc); ``criterion`` only sets the audit's threshold."""
    tol, update_m = opts.tol, opts.update_m
    ws, obj = icr.wrench_set, icr.wrench_set.obj
    n, N = len(icr.grasp), obj.n_points
    W = ws.wrenches
    r = icr.threshold
    t0 = time.perf_counter()
    planes = [_finger_planes(icr.hull, i) for i in range(n)]
    inside = [np.zeros(N, bool) for _ in range(n)]
    for i, reg in enumerate(icr.regions):
        inside[i][reg] = True
    levels, gens = [], []
    cone_cache: dict = {}
    memo: dict = {}  # cones by input array: equal inputs (a region whose M_i did not change) built once
    inner = _InnerForces.of(ws) if _DROP_INNER else None
    msets = [_MasksByPoint(W, planes[i], r, inner) for i in range(n)]
    for i in range(n):
        M, lvl = msets[i].m_set(np.asarray(icr.regions[i], np.int64))
        levels.append(lvl)
        cone_cache[frozenset([i])] = c = _memo_cone(memo, M, tol) if len(M) else None
        gens.append(c.gens if c is not None else M)
    t1 = time.perf_counter()
    order = sorted(range(n), key=lambda j: (len(icr.regions[j]), j))
    rng = np.random.default_rng(0)
    dirs = rng.normal(size=(defaults.EXT_REJECT_DIRECTIONS, W.shape[2]))
    dirs = np.vstack([icr.hull.normals, -icr.hull.normals, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)])
    cases, n_comb, t_cones, tests = [None] * n, [0] * n, 0.0, 0
    excluded_all = np.zeros(N, bool) if mask is None else None
    for step, i in enumerate(order):
        tc = time.perf_counter()
        region = _PaperRegion(i, n, gens, cone_cache, tol, dirs, memo)
        t_cones += time.perf_counter() - tc
        cases[i], n_comb[i] = region.case, region.n_comb
        excluded = excluded_all if mask is None else ~mask[i]
        marked = inside[i] | excluded
        frontier = _frontier(obj, inside[i], marked)
        grown = False
        while frontier.size:
            marked[frontier] = True
            ok = region.test(W[frontier])
            tests += len(frontier)
            acc = frontier[ok]
            grown |= bool(len(acc))
            inside[i][acc] = True
            nb = np.unique(gather_neighbors(obj.neighbor_indptr, obj.neighbor_indices, acc))
            frontier = nb[~marked[nb]]
        if update_m and grown and step < n - 1:  # M_i of the region as it stands, for the later fingers
            tc = time.perf_counter()
            M, lvl = msets[i].m_set(np.flatnonzero(inside[i]))
            levels[i] = lvl
            c = _memo_cone(memo, M, tol) if len(M) else None
            gens[i] = c.gens if c is not None else M
            cone_cache = {k: v for k, v in cone_cache.items() if i not in k}
            cone_cache[frozenset([i])] = c
            t_cones += time.perf_counter() - tc
    t2 = time.perf_counter()
    regions = tuple(np.flatnonzero(x) for x in inside)
    timing = {"m_sets": t1 - t0, "cones": t_cones, "growth": t2 - t1 - t_cones, "extension": t2 - t0}
    details = {"m_level": levels, "case": cases, "comb_cones": n_comb, "order": order, "tests_run": tests}
    return MethodOutput(regions, timing, details)
