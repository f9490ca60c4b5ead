"""Extending independent contact regions: the seed paper's Algorithms 3-5, and a certified method.

Both methods start from an :class:`~reach_icr.icr.regions.ICRResult` and return regions that contain
the initial ones (``R_i subset R_i+``). Notation: ``W`` the primitive wrenches of the initial
grasp, ``CH(W)`` their hull with facets ``a_k . x <= b_k`` (``a_k`` unit), ``Q0 = min b_k``,
``r = alpha * Q0``; ``W_p`` the ``m`` primitive wrenches of surface point ``p``; ``CC(X)`` the
convex cone of ``X`` (apex at the origin); ``h_p(u) = max_j u . w_pj`` the support function.

Method ``paper`` (Section III of Dang, Vu, Roa, Borst; *not certified*)
======================================================================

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

Method ``certified`` (ours; every placement keeps ``Q >= r``)
==========================================================

**Lemma (conic cover).** Let ``C_1..C_L`` be convex cones with ``union C_c = R^w``, each given by
unit generators ``g_c1..g_cK`` and assigned to a finger ``phi(c)``. Suppose every point ``p`` of
region ``R_i`` has, for every cone ``c`` with ``phi(c) = i``, a convex combination ``w`` of its
primitive wrenches with ``g_ck . w >= r`` for all ``k``. Then every placement ``(p_1..p_n)`` in
``R_1 x .. x R_n`` has ``Q >= r``.

*Proof.* Take a unit direction ``u``; it lies in some cone ``c``, ``u = sum_k l_k g_ck`` with
``l_k >= 0``, and ``1 = |u| <= sum_k l_k`` because the generators are unit. Let ``i = phi(c)`` and
``w`` the combination of ``p_i``. Then ``u . w = sum_k l_k (g_ck . w) >= r sum_k l_k >= r``. ``w``
is a convex combination of wrenches of the placement, so the support function of the placement's
hull is at least ``r`` in every direction: the hull contains the ball of radius ``r`` about the
origin and ``Q >= r`` (with ``r > 0`` the placement is force closure). QED.

The initial cover is the normal fan of ``CH(W)``: one cone per hull vertex ``v``, generated by the
normals of the facets through ``v``, assigned to the finger owning ``v``; the initial regions of a
sound test (``vertex``, ``convex``) satisfy it (that is the proof of those tests), so the
extension starts from a certified state; regions of the unsound ``paper`` test are rejected
(:class:`~reach_icr.errors.UncertifiedRegionsError`). Two moves keep the lemma's hypotheses and
loosen the constraints of one finger:

* **Hand-off.** A cone ``c`` of finger ``i`` may be re-assigned to finger ``j`` when every current
  point of ``R_j`` satisfies ``c``. ``R_j`` stays valid; ``R_i`` loses a constraint. It is done
  only when it admits at least one blocked frontier point of ``R_i``; the receiver is the
  largest region that can take the cone (a relative loss there costs the product least).
* **Refinement.** A cone ``C = CC(g_1..g_K)`` is replaced by ``C_k = CC(g_1..m..g_K)`` (``g_k``
  replaced by ``m = sum g / |sum g|``), ``k = 1..K``. They cover ``C``: for ``x = sum l_k g_k``,
  let ``t = min_k l_k`` (attained at ``k*``); ``x = t * sum g + sum (l_k - t) g_k`` lies in
  ``C_{k*}``. Each ``C_k`` is implied by ``C`` for every point (``m . w >= r K / |sum g| >= r``),
  so no region becomes invalid, and the subcones, being narrower, can be served by different
  combinations or handed to different fingers.

Growth is breadth-first from all points of the region, re-testing the blocked frontier after each
move; regions are taken smallest first, for ``rounds`` rounds. Per (point, cone) the certificate is
one primitive wrench, or (``convex``; by default in a 3D wrench space only, where it is cheap) a
convex combination decided in closed form for pairs and by a re-checked LP otherwise. Only cones
with at most ``EXT_SPLIT_MAX_GENERATORS`` generators are refined (a split of a ``K``-generator
cone makes ``K`` cones of ``K`` generators); vertex cones in 6D have more, so in 6D the cone phase
only hands cones off. Under ``criterion='fc'`` the same
construction runs with ``r = EXT_FC_MARGIN * Q0`` (any ``r > 0`` proves force closure).

**Planar objects: the grasp-space box (default there).** On a 2D contour the regions of every
variant below are cyclic intervals containing the initial ones, so every certified result is a
valid box of the grasp space containing the initial box. The largest such box is computed
exactly by :func:`~reach_icr.icr.grasp_space.optimal_icr` with ``contains=`` the initial regions
(branch and bound over boxes, each proposed box decided in direction space with certified cone
bounds and exact Qhull cells; see :mod:`reach_icr.icr.grasp_space`), so on planar objects with 2 to 4
fingers and no candidate mask the certified extension *is* that box (``details['variant'] =
'grasp_space'``): no other sound box containing the initial regions is larger. Its proof is the
box check's: every direction of wrench space has an axis whose whole interval covers it, which is
the worst-case formula ``min_u max_i min_{p in R_i} h_p(u) >= r`` of ``docs/soundness.md``.

**Exact phase (small products).** After the cone phase the region set is
sound. A frontier point ``p`` may then join ``R_i`` when *every* new placement (``p`` with each
combination of the other current regions) has ``Q >= r``, computed with Qhull: that is an
exhaustive proof for the enlarged set (the old placements were sound, the new ones are all
checked). A point is rejected at once when a sampled direction ``u`` has ``h_p(u) < r`` and, for
every other finger ``j``, ``min_{q in R_j} h_q(u) < r``: the worst-case formula
``min_u max_i min_{p in R_i} h_p(u)`` then exhibits a placement with ``Q < r``. It runs when the
wrench space is 3D (``exact='auto'``) and the other regions' product is at most ``exact_limit``,
one point at a time for the smallest region that can take one, within ``EXT_EXACT_TIME_BUDGET``.
It runs twice, after the cone phase and from the initial regions alone (both are proofs); the
larger product is kept (``details['variant']``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.spatial import ConvexHull, QhullError

from .. import defaults
from ..errors import InvalidParameterError, UncertifiedRegionsError
from ..geometry.closure import convex_hull, grasp_quality
from ..geometry.lp import solve_blocks
from .choices import CRITERIA, EXTENSION_METHODS
from .regions import Audit, ICRResult, _pair_certificates, audit_regions, gather_neighbors
from .regions import _finger_planes as _region_planes

__all__ = ["ExtensionResult", "extend_icr"]


# ---------------------------------------------------------------------------------------------
# result
@dataclass(frozen=True, eq=False)
class ExtensionResult:
    """Extended independent contact regions."""

    method: str
    """``paper`` (Algorithms 3-5, not certified) or ``certified``."""
    criterion: str
    """``quality`` (promise ``Q >= alpha * Q0``) or ``fc`` (promise ``Q > 0``)."""
    regions: tuple
    """``n`` sorted int arrays: point indices per finger, each a superset of the initial region."""
    initial: ICRResult = field(repr=False)
    """The initial regions the extension started from."""
    threshold: float
    """Quality the audit holds the regions to: ``alpha * Q0`` or 0 under ``fc``."""
    timing_s: dict = field(default_factory=dict)
    """Seconds: ``extension`` (total) and its parts."""
    details: dict = field(default_factory=dict)
    """JSON-ready diagnostics (search-region case per finger, cones, moves...)."""

    @property
    def sizes(self) -> tuple:
        """Number of points per region."""
        return tuple(len(r) for r in self.regions)

    @property
    def volume(self) -> int:
        """Product of the region sizes."""
        return int(np.prod([int(s) for s in self.sizes], dtype=object))

    def audit(self, samples: int = defaults.AUDIT_SAMPLES, seed: int = defaults.SEED, **kw) -> Audit:
        """Audit the regions against :attr:`threshold` (see :func:`~reach_icr.icr.regions.audit_regions`)."""
        return audit_regions(self.initial.wrench_set, self.regions, self.threshold, samples, seed, **kw)

    def to_dict(self) -> dict:
        """JSON-ready dict with ``method``, ``regions``, ``volume`` and ``timing_s``."""
        return {
            "method": self.method,
            "regions": [r.tolist() for r in self.regions],
            "volume": self.volume,
            "timing_s": dict(self.timing_s),
        }


# ---------------------------------------------------------------------------------------------
# facet sets: cones/vertices as column lists into a matrix of unit normals
@dataclass(frozen=True, eq=False)
class _FingerPlanes:
    normals: np.ndarray  # (K, w) unit normals
    v_cols: np.ndarray  # concatenated column lists
    v_starts: np.ndarray  # (V,) reduceat offsets into v_cols
    v_lists: tuple  # per group (vertex or cone): column indices


def _groups(normals: np.ndarray, lists) -> _FingerPlanes:
    lists = tuple(np.asarray(x, np.int64) for x in lists)
    lens = np.array([len(x) for x in lists], np.int64)
    starts = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64) if len(lens) else np.zeros(0, np.int64)
    cols = np.concatenate(lists) if lists else np.zeros(0, np.int64)
    return _FingerPlanes(normals, cols, starts, lists)


def _finger_planes(hull, finger: int) -> _FingerPlanes:
    """Facets touching a wrench of ``finger`` and, per hull vertex it owns, its incident facets
    (the inclusion tests' structure, :func:`reach_icr.icr.regions._finger_planes`, as reduceat groups)."""
    fp = _region_planes(hull, finger)
    return _groups(fp.normals, fp.v_lists)


def _group_min(S: np.ndarray, fp: _FingerPlanes) -> np.ndarray:
    """``min_{k in group g} S[..., k]`` per group: ``(..., V)``."""
    return np.minimum.reduceat(S[..., fp.v_cols], fp.v_starts, axis=-1)


def _convex_feasible(S: np.ndarray, fp: _FingerPlanes, r: float, cand_b, cand_v) -> np.ndarray:
    """For pairs (point ``b``, group ``v``): is there a convex combination ``lam`` of the point's
    wrenches with ``sum_j lam_j S[b, j, k] >= r`` for every ``k`` of the group? Pairs of wrenches
    in closed form, the rest by one block-diagonal HiGHS LP whose solution is re-checked."""
    m = S.shape[1]
    out, G, valid = _pair_certificates(S, fp, r, cand_b, cand_v)  # shared with the convex test
    lens = valid.sum(axis=1)
    rest = np.flatnonzero(~out)
    if len(rest) == 0 or m <= 2:
        return out
    blocks = [(G[j][:, valid[j]].T, np.zeros(int(lens[j])), np.zeros((0, m))) for j in rest]
    for s0 in range(0, len(blocks), 400):
        part = blocks[s0 : s0 + 400]
        s, lam = _lp_max_margin(part, m, 0, return_x=True)
        for t, (Gt, _, _) in enumerate(part):
            if s[t] > 0 and lam[t] is not None:
                x = np.clip(lam[t], 0, None)
                x = x / x.sum()
                out[rest[s0 + t]] = bool((Gt @ x).min() >= 0)  # re-check the certificate
    return out


# ---------------------------------------------------------------------------------------------
# convex cones and hulls with explicit degenerate cases
@dataclass(frozen=True, eq=False)
class _Cone:
    kind: str  # "empty" | "full" | "proper"  (full/proper within the span)
    basis: np.ndarray  # (d, w) orthonormal rows spanning the points
    normals: np.ndarray  # (F, d) unit, n . y <= 0 inside (subspace coordinates)
    gens: np.ndarray  # (G, w) generators (a superset of the extreme rays)
    tol: float

    @property
    def degenerate(self) -> bool:
        return self.basis.shape[0] < self.basis.shape[1]

    def contains(self, X: np.ndarray, strict: bool) -> np.ndarray:
        """Which rows of ``X (B, w)`` lie in the cone (``strict``: in its relative interior)."""
        nx = np.linalg.norm(X, axis=1)
        if self.kind == "empty":
            return np.zeros(len(X), bool) if strict else nx <= self.tol
        Y = X @ self.basis.T
        inspan = np.linalg.norm(X - Y @ self.basis, axis=1) <= self.tol * np.maximum(nx, 1.0)
        if self.kind == "full":
            return inspan & (nx > self.tol) if strict else inspan
        lim = self.tol * np.maximum(nx, 1e-300)
        alive = inspan.copy()  # facets in chunks; a row outside one facet is settled
        F, s0, step = len(self.normals), 0, _CONTAINS_FIRST
        while s0 < F:
            rows = np.flatnonzero(alive)
            if len(rows) == 0:
                break
            d = Y[rows] @ self.normals[s0 : s0 + step].T
            lr = lim[rows, None]
            ok = (d < -lr).all(axis=1) if strict else (d <= lr).all(axis=1)
            alive[rows[~ok]] = False
            s0, step = s0 + step, step * 4
        return alive


#: Facets of a cone tested against all rows first by :meth:`_Cone.contains` (then 4x more per
#: round, on the rows still inside).
_CONTAINS_FIRST = defaults.EXT_CONTAINS_FIRST


def _span(X: np.ndarray, tol: float):
    """Orthonormal basis of the span of the rows of ``X``: ``(basis (d, w), complement (w-d, w))``."""
    w = X.shape[1]
    if len(X) == 0:
        return np.zeros((0, w)), np.eye(w)
    ev, V = np.linalg.eigh(X.T @ X)
    sv = np.sqrt(np.clip(ev, 0.0, None))
    keep = sv > tol * max(float(sv.max()), 1e-300) * 1e3
    return V[:, keep].T[::-1], V[:, ~keep].T


def _unique_rows(A: np.ndarray, tol: float) -> np.ndarray:
    if len(A) == 0:
        return A
    _, idx = np.unique(np.round(A / max(tol * 1e3, 1e-12)), axis=0, return_index=True)
    return A[np.sort(idx)]


def _cone(points: np.ndarray, tol: float = defaults.EXT_CONE_TOL, vertices: bool = True) -> _Cone:
    """Convex cone of ``points (k, w)`` with Qhull: hull of the points and the origin, facets
    through the origin. Empty, full (within the span), degenerate and proper cones are handled.

    With ``vertices=False`` a cone that :func:`_surely_full` proves full skips Qhull, and its
    ``gens`` are all the (distinct) points instead of the hull vertices."""
    X = np.asarray(points, float)
    w = X.shape[1]
    X = X[np.linalg.norm(X, axis=1) > tol]
    if len(X) == 0:
        return _Cone("empty", np.zeros((0, w)), np.zeros((0, 0)), X, tol)
    X = _unique_rows(X, tol)
    B, _ = _span(X, tol)
    d = B.shape[0]
    Y = X @ B.T
    if d == 1:
        y = Y[:, 0]
        if (y > tol).any() and (y < -tol).any():
            return _Cone("full", B, np.zeros((0, 1)), X[[np.argmax(y), np.argmin(y)]], tol)
        sgn = 1.0 if (y > 0).any() else -1.0
        return _Cone("proper", B, np.array([[-sgn]]), X[[np.argmax(np.abs(y))]], tol)
    pointed = _pointed_direction(Y, tol)
    if pointed is not None and d >= 3:
        return _pointed_cone(X, Y, B, pointed, tol)
    scale = float(np.abs(Y).max())
    if not vertices and pointed is None and _surely_full(Y, tol * scale):
        return _Cone("full", B, np.zeros((0, d)), X, tol)
    P = np.vstack([Y, np.zeros((1, d))])
    try:
        hull = convex_hull(P)
    except QhullError:
        hull = ConvexHull(P, qhull_options="QJ")
    eq = hull.equations
    off = eq[:, -1]
    if (off < -tol * scale).all():  # origin strictly inside: the whole span
        verts = hull.vertices[hull.vertices < len(Y)]
        return _Cone("full", B, np.zeros((0, d)), X[verts], tol)
    through = np.abs(off) <= tol * scale
    N = _unique_rows(eq[through, :d], tol)
    N = N / np.linalg.norm(N, axis=1, keepdims=True)
    on = (np.abs(Y @ N.T) <= tol * scale * 10).any(axis=1)
    on[:] = on & np.isin(np.arange(len(Y)), hull.vertices)
    return _Cone("proper", B, N, X[on] if on.any() else X, tol)


def _origin_weights(Y: np.ndarray):
    """Weights ``nu (k,)`` with ``Y^T nu = 0``, ``sum nu = 1`` and the largest ``min nu`` (positive),
    or None when the origin is not interior to ``CH(Y)``. Solved as ``nu = t + s`` (``s >= 0``),
    ``w + 1`` equality rows and no inequality row."""
    k, d = Y.shape
    A_eq = np.vstack([np.hstack([Y.T, Y.sum(axis=0)[:, None]]), np.r_[np.ones(k), float(k)][None]])
    sol = solve_blocks(np.r_[np.zeros(k), -1.0], A_eq=[A_eq], b_eq=np.r_[np.zeros(d), 1.0],
                       bounds=np.array([[0.0, np.inf]] * k + [[0.0, 1.0]]))
    x = sol.x[0]
    if not sol.solved[0] or x[k] <= 0:
        return None
    nu = np.clip(x[:k], 0.0, None) + x[k]
    return nu / nu.sum()


def _surely_full(Y: np.ndarray, depth: float) -> bool:
    """True when the origin is provably farther than ``1000 * depth`` inside ``CH(Y)`` (``Y (k, d)``
    spanning ``R^d``), so that Qhull would find every facet offset below ``-depth``: the cone is full.

    One LP gives weights ``nu`` (``sum nu = 1``, ``min nu = t``, ``|Y^T nu| = rho``). For a unit
    ``u``, ``sum nu_k (u . y_k) = u . Y^T nu`` gives ``h(u) >= t h(-u) - rho`` (and the same with
    ``-u``), and ``max(h(u), h(-u)) >= sigma_min(Y) / sqrt(k)``; so every support value, hence the
    distance of the origin to every facet, is at least ``t sigma_min / sqrt(k) - rho``.
    """
    k, d = Y.shape
    if k <= d:
        return False
    nu = _origin_weights(Y)
    if nu is None:
        return False
    rho = float(np.linalg.norm(Y.T @ nu))
    sigma = float(np.linalg.svd(Y, compute_uv=False).min())
    return float(nu.min()) * sigma / np.sqrt(k) - rho > 1e3 * depth


def _pointed_direction(Y: np.ndarray, tol: float):
    """A unit ``d`` with ``d . y > 0`` for every row (the cone is pointed), or None."""
    nY = Y / np.linalg.norm(Y, axis=1, keepdims=True)
    d = nY.mean(axis=0)
    if np.linalg.norm(d) > tol and (nY @ d).min() > 1e-6 * np.linalg.norm(d):
        return d / np.linalg.norm(d)
    k, dd = nY.shape  # LP: max t s.t. nY d >= t, -1 <= d <= 1
    sol = solve_blocks(np.r_[np.zeros(dd), -1.0], A_ub=[np.hstack([-nY, np.ones((k, 1))])], b_ub=np.zeros(k),
                       bounds=np.array([[-1.0, 1.0]] * dd + [[-np.inf, 1.0]]))
    if not sol.solved[0] or sol.x[0, dd] <= 1e-6:
        return None
    d = sol.x[0, :dd]
    return d / np.linalg.norm(d)


def _pointed_cone(X, Y, B, dvec, tol) -> _Cone:
    """Cone of a pointed set through its gnomonic section ``{y : d . y = 1}`` (one dimension less,
    no cap facets): hull facet ``n . z + c <= 0`` maps to the cone facet ``(Q^T n + c d) . y <= 0``."""
    d = Y.shape[1]
    Q = _complement(dvec[None])  # (d-1, d)
    Z = (Y / (Y @ dvec)[:, None]) @ Q.T
    try:
        h = convex_hull(Z)
    except QhullError:
        h = ConvexHull(Z, qhull_options="QJ")
    N = h.equations[:, : d - 1] @ Q + h.equations[:, d - 1 :] * dvec[None]
    N = N / np.linalg.norm(N, axis=1, keepdims=True)
    N = _unique_rows(N, tol)
    return _Cone("proper", B, N, X[h.vertices], tol)


@dataclass(frozen=True, eq=False)
class _Hull:
    basis: np.ndarray  # (d, w)
    A: np.ndarray  # (F, d) unit
    b: np.ndarray  # (F,)  A y <= b inside


def _hull(points: np.ndarray, tol: float) -> _Hull:
    X = _unique_rows(np.asarray(points, float), tol)
    B, _ = _span(X, tol)
    Y = X @ B.T
    d = B.shape[0]
    if d == 1:
        y = Y[:, 0]
        return _Hull(B, np.array([[1.0], [-1.0]]), np.array([y.max(), -y.min()]))
    try:
        h = convex_hull(Y)
    except QhullError:
        h = ConvexHull(Y, qhull_options="QJ")
    return _Hull(B, h.equations[:, :d], -h.equations[:, d])


def _lp_max_margin(blocks, m: int, n_eq_extra: int, return_x: bool = False):
    """For each block ``(G (R, m), h (R,), E (n_eq_extra, m))``: ``max s`` s.t. ``G lam >= h + s``,
    ``E lam = 0``, ``sum lam = 1``, ``lam >= 0``, ``s <= 1``. Returns ``s*`` per block (-inf when
    infeasible), and the ``lam`` per block with ``return_x``."""
    nv = m + 1
    ub, bub, eqs = [], [], []
    for G, h, E in blocks:
        ub.append(np.hstack([-G, np.ones((G.shape[0], 1))]))
        bub.append(-h)
        eqs.append(np.vstack([np.hstack([E, np.zeros((E.shape[0], 1))]), np.r_[np.ones(m), 0.0][None]]))
    c = np.zeros(nv)
    c[m] = -1.0
    bounds = np.array([[0.0, 1.0]] * m + [[-10.0, 1.0]])
    sol = solve_blocks(c, A_ub=ub, b_ub=bub, A_eq=eqs, b_eq=np.r_[np.zeros(n_eq_extra), 1.0], bounds=bounds)
    s = np.where(sol.solved, sol.x[:, m], -np.inf)
    if return_x:
        return s, [x[:m] if ok else None for x, ok in zip(sol.x, sol.solved)]
    return s


# ---------------------------------------------------------------------------------------------
# input checks
def _check_common(icr, method, criterion, candidate_mask):
    if not isinstance(icr, ICRResult):
        raise InvalidParameterError(
            f"extend_icr needs an ICRResult from compute_icr, got {type(icr).__name__}")
    EXTENSION_METHODS.check(method)
    CRITERIA.check(criterion)
    n, N = len(icr.grasp), icr.wrench_set.obj.n_points
    if candidate_mask is None:
        return None
    mask = np.asarray(candidate_mask)
    if mask.shape != (n, N):
        raise InvalidParameterError(f"candidate_mask must have shape ({n}, {N}), got {mask.shape}")
    mask = mask.astype(bool)
    for i, reg in enumerate(icr.regions):
        if not mask[i, reg].all():
            bad = int(reg[~mask[i, reg]][0])
            raise InvalidParameterError(
                f"point {bad} of initial region {i} is outside its candidate mask; compute the "
                "initial regions with the same candidate_mask")
    return mask


def _frontier(obj, inside: np.ndarray, excluded: np.ndarray) -> np.ndarray:
    """Neighbours of the points in ``inside`` that are neither inside nor excluded."""
    nb = gather_neighbors(obj.neighbor_indptr, obj.neighbor_indices, np.flatnonzero(inside))
    nb = np.unique(nb)
    return nb[~inside[nb] & ~excluded[nb]]


# ---------------------------------------------------------------------------------------------
# paper method
def _m_masks(W_reg: np.ndarray, fp: _FingerPlanes, r: float):
    """Per wrench of ``W_reg (P, m, w)``: ``(level 1, level 2)`` membership of Eq. 1, ``(P, m)`` bool each.

    A wrench is in level 1 when ``a_k . w >= r`` for every plane ``k``, in level 2 when that holds
    for every plane of some group (hull vertex). Planes are checked a chunk at a time on the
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


def _m_set(W_reg: np.ndarray, fp: _FingerPlanes, r: float, masks=None):
    """Eq. 1 with the documented fallbacks: ``(M (k, w), level)``. ``masks``: the
    :func:`_m_masks` of ``W_reg`` when already known (they are per wrench)."""
    if len(W_reg) == 0:
        return np.zeros((0, W_reg.shape[-1])), 3
    lvl1, lvl2 = _m_masks(W_reg, fp, r) if masks is None else masks
    if lvl1.any():
        return W_reg[lvl1], 1
    if lvl2.any():
        return W_reg[lvl2], 2
    return W_reg.reshape(-1, W_reg.shape[-1]), 3


class _MasksByPoint:
    """:func:`_m_masks` of one finger, computed once per surface point (a grown region only
    evaluates its new points)."""

    def __init__(self, W: np.ndarray, fp: _FingerPlanes, r: float):
        self.W, self.fp, self.r = W, fp, r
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
        return _m_set(self.W[pts], self.fp, self.r, (self.lvl1[pts], self.lvl2[pts]))


#: Entries of the (candidates, wrenches, directions) block of the quick rejection evaluated at once.
_REJECT_CHUNK = defaults.EXT_REJECT_CHUNK
#: Planes of Eq. 1 checked at once on the wrenches still passing (see :func:`_m_masks`).
_M_SET_FIRST = defaults.EXT_M_SET_FIRST


def _memo_cone(memo: dict, points: np.ndarray, tol: float, vertices: bool = True) -> _Cone:
    """:func:`_cone`, built once per distinct input (the same array bytes give the same cone)."""
    X = np.ascontiguousarray(points, dtype=float)
    key = (X.shape, X.tobytes(), float(tol), bool(vertices))
    if key not in memo:
        memo[key] = _cone(X, tol, vertices)
    return memo[key]


def _cached_cone(cache: dict, key: frozenset, gens, tol, memo=None) -> _Cone:
    """``CC(union of M_j, j in key)``, built once per set of regions (``cache`` is cleared when
    some ``M_j`` changes) and, with ``memo``, once per distinct input array."""
    if key not in cache:  # only a single region's cone needs its generators (full cones too)
        X = np.vstack([gens[j] for j in sorted(key)])
        vertices = len(key) == 1
        cache[key] = _cone(X, tol, vertices) if memo is None else _memo_cone(memo, X, tol, vertices)
    return cache[key]


class _PaperRegion:
    """Search region of one finger: E_i, D_i (comb cones) or CH(M'_i), and its inclusion test."""

    def __init__(self, i, n, gens, cone_cache, tol, directions, memo=None):
        self.tol = tol
        others = [j for j in range(n) if j != i]
        Mp = np.vstack([gens[j] for j in others])
        owner = np.concatenate([np.full(len(gens[j]), j) for j in others])
        self.E = _cached_cone(cone_cache, frozenset(others), gens, tol, memo)
        self.D = []
        self.H = None
        self._H_pending = False
        self.Mp = _unique_rows(Mp, tol)
        self.directions = directions
        self.gauge = None
        self._hV = None
        if self.E.kind == "empty":
            self.case = "empty"
        elif self.E.kind == "full":
            self.case = "hull"  # O inside CH(M'_i): S = -CH(M'_i), kept as its points (V-rep)
            self._H_pending = True  # its inner hull: built when a candidate needs it (:meth:`_inner`)
        elif n == 2:
            self.case = "cone"  # S = -E_i
        else:
            self.case = "fingers3" if n == 3 else "fingers4+"
            Y = Mp @ self.E.basis.T
            scale = max(float(np.abs(Y).max()), 1.0)
            on = np.abs(Y @ self.E.normals.T) <= tol * scale * 10  # (k, F)
            regs = np.array(others)  # per facet, the set of regions with a point on it (as a bit mask)
            bits = np.zeros(on.shape[1], np.int64)
            for t, j in enumerate(regs):
                bits |= on[owner == j].any(axis=0).astype(np.int64) << t
            combs = {frozenset(regs[(code >> np.arange(len(regs))) & 1 == 1].tolist()) for code in np.unique(bits)}
            for cset in sorted(combs, key=sorted):
                if cset:
                    self.D.append(_cached_cone(cone_cache, cset, gens, tol, memo))
        self.n_comb = len(self.D)

    def _inner(self):
        """Inner approximation of ``CH(M'_i)`` for the exact quick acceptance: hull of the points
        of ``M'`` extreme in a few directions (a subset, so its hull lies inside), or None."""
        if self._H_pending:
            self._H_pending = False
            w = self.Mp.shape[1]
            D = np.vstack([np.eye(w), -np.eye(w), self.directions[: defaults.EXT_HREP_DIRECTIONS]])
            sub = self.Mp[np.unique((self.Mp @ D.T).argmax(axis=0))]
            try:
                self.H = _hull(sub, self.tol) if len(sub) > w else None
            except (QhullError, ValueError):
                self.H = None
        return self.H

    def _in_D(self, X):
        out = np.zeros(len(X), bool)
        for c in self.D:  # rows already in one comb cone need no other
            rest = np.flatnonzero(~out)
            if len(rest) == 0:
                break
            out[rest] = c.contains(X[rest], strict=False)
        return out

    def test(self, Wc: np.ndarray) -> np.ndarray:
        """Inclusion test of candidates with wrenches ``Wc (B, m, w)``."""
        B, m, w = Wc.shape
        if B == 0 or self.case == "empty":
            return np.zeros(B, bool)
        neg = -Wc.reshape(-1, w)
        if self.case in ("fingers3", "fingers4+"):
            inE = self.E.contains(neg, strict=True).reshape(B, m)
            # D only where it can change the answer: candidates with a wrench in E (3 fingers),
            # with all wrenches in E (4+)
            live = np.flatnonzero(inE.any(axis=1) if self.case == "fingers3" else inE.all(axis=1))
            inD = np.zeros((B, m), bool)
            if len(live):
                inD[live] = self._in_D(neg.reshape(B, m, w)[live].reshape(-1, w)).reshape(len(live), m)
            if self.case == "fingers3":
                return inE.any(axis=1) & ~inD.any(axis=1)
            return (inE & ~inD).all(axis=1)
        # no discard region: a convex combination of the wrenches inside S (relative interior)
        V = self.E.gens if self.case == "cone" else self.Mp
        hull = self.case == "hull"
        if hull and self.gauge is None:
            self.gauge = _HullGauge(V, self.tol, self.directions[-defaults.EXT_REJECT_DIRECTIONS :])
        if not (hull and self.gauge.usable):
            return self._test_combination(Wc, V, hull)
        # the gauge decides most candidates outright (batched simplex); a decided candidate gets
        # the answer every later stage would give (an accepted one has g_p < 1, so no direction
        # separates it and the LPs accept it; a rejected one has g_p > 1, so no inner point and no
        # LP accepts it), so only the open ones run through them
        out, reject = self.gauge.quick(Wc)
        rest = np.flatnonzero(~out & ~reject)
        if len(rest):
            out[rest] = self._test_combination(Wc[rest], V, hull)
        return out

    def _test_combination(self, Wc: np.ndarray, V: np.ndarray, hull: bool) -> np.ndarray:
        """Interpretation 4: exact quick rejection and acceptance, then the gauge and the LPs."""
        B, m, w = Wc.shape
        out = np.zeros(B, bool)
        # exact quick rejection: a direction u separating CH(W_p) from -S (h_p(u) + h_V(u) < 0)
        U = self.directions
        if self._hV is None:  # support of -S per direction, fixed for the region
            hV = (V @ U.T).max(axis=0)
            self._hV = hV if hull else np.where(hV > self.tol, np.inf, 0.0)
        hV = self._hV
        maybe = np.empty(B, bool)
        step = max(1, _REJECT_CHUNK // (m * len(U)))
        for s0 in range(0, B, step):  # (b, m, U) blocks that stay in cache
            hp = (Wc[s0 : s0 + step] @ U.T).max(axis=1)
            maybe[s0 : s0 + step] = ~((hp + hV[None]) < -self.tol).any(axis=1)
        # exact quick acceptance for the hull: a wrench or the centroid strictly inside -CH(V)
        if hull and self._inner() is not None:
            X = np.concatenate([Wc, Wc.mean(axis=1, keepdims=True)], axis=1)  # (B, m+1, w)
            Y = -X @ self.H.basis.T
            inside = (Y @ self.H.A.T < self.H.b - self.tol).all(axis=2).any(axis=1)
            if self.H.basis.shape[0] < w:
                inside &= False
            out |= inside & maybe
        rest = np.flatnonzero(maybe & ~out)
        if len(rest) and hull and self.gauge.usable:
            acc, undecided = self.gauge.decide(Wc[rest])
            out[rest] = acc
            rest = rest[undecided]
        if len(rest):
            out[rest] = _lp_relint(Wc[rest], V, hull=hull, tol=self.tol)
        return out


#: Hull-case decisions of :class:`_HullGauge` keep this relative distance from the boundary
#: (gauge ``1``); closer candidates go to the reference LP :func:`_lp_relint`.
_GAUGE_MARGIN = defaults.EXT_GAUGE_MARGIN
#: Certificates are accepted at ``t >= _GAUGE_DEPTH_FACTOR * tol`` (the reference LP's ``t > tol``).
_GAUGE_DEPTH_FACTOR = defaults.EXT_GAUGE_DEPTH_FACTOR
#: Bases of earlier solutions tried per candidate, and blocks per HiGHS solve.
_GAUGE_POOL = defaults.EXT_GAUGE_POOL
_GAUGE_CHUNK = defaults.EXT_GAUGE_CHUNK
#: Candidates of a wave solved first, whose bases are tried on the others before their LPs.
_GAUGE_PROBES = defaults.EXT_GAUGE_PROBES
#: Above this many points of ``V`` the gauge LPs are tried first on the points of ``V`` extreme in
#: the random rejection directions (a sub-problem whose solutions are full-problem certificates).
_GAUGE_SUB_ABOVE = defaults.EXT_GAUGE_SUB_ABOVE


class _HullGauge:
    """Fast exact decisions of the hull-case combination test ("some convex combination ``x`` of
    ``W_p`` has ``-x`` in the interior of ``CH(V)``"), for a full-dimensional ``V`` with the origin
    in its interior, with the same answers as :func:`_lp_relint` away from the boundary.

    With the gauge ``g_p = min {sum mu : W_p^T lam + V^T mu = 0, sum lam = 1, lam, mu >= 0}``:
    ``g_p < 1`` iff the test passes. A feasible ``(lam, mu)`` of value ``g`` gives the reference
    LP's margin ``t >= (1 - g) t0``, with ``t0 = max {min nu : V^T nu = 0, sum nu = 1}`` (add
    ``(1 - g) nu`` to ``mu``); ``g_p > 1`` means no ``e = 0`` point exists there. So a candidate is
    accepted when a feasible point has ``(1 - g) t0 >= _GAUGE_DEPTH_FACTOR * tol`` and ``g <= 1 -
    _GAUGE_MARGIN``, rejected when ``g_p >= 1 + _GAUGE_MARGIN``, and left to :func:`_lp_relint`
    otherwise.

    Feasible points come first from the optimal bases of earlier candidates (neighbouring surface
    points have nearly equal wrenches, so one ``(w+1)``-square solve per basis usually certifies),
    then from one block-diagonal HiGHS LP for the rest (``w + 1`` rows per candidate, against the
    ``k`` inequality rows per candidate of the reference LP). Every accepted point is re-solved from
    its basis and checked (``lam, mu >= 0``, residual), so the LP's tolerance never decides.
    """

    def __init__(self, V: np.ndarray, tol: float, directions=None):
        self.V = np.asarray(V, float)
        self.sub = None  # for a large V: its points extreme in the given directions
        if directions is not None and len(self.V) > _GAUGE_SUB_ABOVE:
            ext = np.unique((self.V @ directions.T).argmax(axis=0))
            if len(ext) < len(self.V) // 2:
                self.sub = ext
        self.tol = tol
        self.pool: list = []
        self._keys: set = set()
        k, w = self.V.shape
        self.t0 = 0.0
        if k > w and np.linalg.matrix_rank(self.V) == w:
            nu = _origin_weights(self.V)
            if nu is not None:
                self.t0 = float(nu.min())
        self.usable = self.t0 > 0
        self.accept_below = 1.0 - max(_GAUGE_MARGIN, _GAUGE_DEPTH_FACTOR * tol / self.t0) if self.usable else -1.0

    def _certify(self, Wc: np.ndarray, bases) -> np.ndarray:
        """Smallest checked gauge value over ``bases`` per candidate (inf where none is feasible);
        stops trying a candidate once it is below the acceptance level."""
        B, w = Wc.shape[0], Wc.shape[2]
        g = np.full(B, np.inf)
        rhs = np.zeros(w + 1)
        rhs[w] = 1.0
        for li, mi in bases:
            todo = np.flatnonzero(g > self.accept_below)
            if len(todo) == 0:
                break
            nl = len(li)
            M = np.zeros((len(todo), w + 1, nl + len(mi)))
            M[:, :w, :nl] = np.transpose(Wc[todo][:, li, :], (0, 2, 1))
            M[:, :w, nl:] = self.V[mi].T[None]
            M[:, w, :nl] = 1.0
            if M.shape[2] == w + 1:
                try:
                    x = np.linalg.solve(M, np.broadcast_to(rhs, (len(todo), w + 1))[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    x = np.einsum("bij,j->bi", np.linalg.pinv(M), rhs)
            else:
                x = np.einsum("bij,j->bi", np.linalg.pinv(M), rhs)
            with np.errstate(invalid="ignore"):
                resid = np.abs(np.einsum("bij,bj->bi", M, x) - rhs).max(axis=1)
                ok = np.isfinite(x).all(axis=1) & (x >= 0).all(axis=1) & (resid <= 1e-11)
            gv = x[:, nl:].sum(axis=1)
            g[todo[ok]] = np.minimum(g[todo[ok]], gv[ok])
        return g

    def _add(self, li, mi):
        key = (li.tobytes(), mi.tobytes())
        if key in self._keys:
            return
        self._keys.add(key)
        self.pool.append((li, mi))

    def _solve(self, Wc: np.ndarray, need: np.ndarray, g: np.ndarray, reject: np.ndarray, sub=None) -> None:
        """Gauge LPs of candidates ``need`` (block-diagonal HiGHS solves): sets ``reject``, adds the
        optimal bases to the pool and lowers ``g`` to the value re-solved from each basis.

        With ``sub`` (indices into ``V``) only those columns are used: every solution is still a
        feasible point of the full problem (a valid certificate), but no candidate is rejected."""
        m, w = Wc.shape[1], Wc.shape[2]
        V = self.V if sub is None else self.V[sub]
        k = len(V)
        rhs = np.zeros(w + 1)
        rhs[w] = 1.0
        for s0 in range(0, len(need), _GAUGE_CHUNK):
            idx = need[s0 : s0 + _GAUGE_CHUNK]
            R = len(idx)
            blk = np.zeros((R, w + 1, m + k))
            blk[:, :w, :m] = np.transpose(Wc[idx], (0, 2, 1))
            blk[:, :w, m:] = V.T
            blk[:, w, :m] = 1.0
            sol = solve_blocks(np.r_[np.zeros(m), np.ones(k)], A_eq=blk, b_eq=np.r_[np.zeros(w), 1.0], bounds=(0, None))
            if not sol.all_solved:  # blocks without a solution are left to the reference LP
                idx, blk = idx[sol.solved], blk[sol.solved]
            x = sol.x[sol.solved]
            if sub is None:
                reject[idx] = x[:, m:].sum(axis=1) >= 1.0 + _GAUGE_MARGIN
            supp = x > 0
            n_s = supp.sum(axis=1)
            col_of = np.r_[np.arange(m), m + (np.arange(k) if sub is None else sub)]  # columns of the full problem
            for t in np.flatnonzero(n_s <= w + 1):
                cols = col_of[np.flatnonzero(supp[t])]
                self._add(cols[cols < m], cols[cols >= m] - m)
            sq = np.flatnonzero(n_s == w + 1)  # square bases: one batched solve, then checked
            if len(sq):
                cols = np.nonzero(supp[sq])[1].reshape(len(sq), w + 1)
                M = np.take_along_axis(blk[sq], cols[:, None, :], axis=2)
                try:
                    y = np.linalg.solve(M, np.broadcast_to(rhs, (len(sq), w + 1))[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    y = np.einsum("bij,j->bi", np.linalg.pinv(M), rhs)
                with np.errstate(invalid="ignore"):
                    resid = np.abs(np.einsum("bij,bj->bi", M, y) - rhs).max(axis=1)
                    ok = np.isfinite(y).all(axis=1) & (y >= 0).all(axis=1) & (resid <= 1e-11)
                gv = np.where(cols >= m, y, 0.0).sum(axis=1)
                g[idx[sq[ok]]] = np.minimum(g[idx[sq[ok]]], gv[ok])
            for t in np.flatnonzero(n_s < w + 1):  # degenerate optimal vertices (rare)
                cols = col_of[np.flatnonzero(supp[t])]
                li, mi = cols[cols < m], cols[cols >= m] - m
                g[idx[t]] = min(g[idx[t]], self._certify(Wc[idx[t] : idx[t] + 1], [(li, mi)])[0])

    def quick(self, Wc: np.ndarray):
        """``(accepted (B,), rejected (B,))`` for candidates ``Wc (B, m, w)`` from the batched
        simplex :func:`_gauge_simplex`: accepted when a checked certificate has ``g <=``
        the acceptance level, rejected when the dual bound is ``>= 1 + _GAUGE_MARGIN`` (the same
        levels as :meth:`decide`); neither for the rest."""
        g, lb = _gauge_simplex(Wc, self.V)
        accept = g <= self.accept_below
        return accept, ~accept & (lb >= 1.0 + _GAUGE_MARGIN)

    def decide(self, Wc: np.ndarray):
        """``(accepted (B,), undecided (B,))`` for candidates ``Wc (B, m, w)``."""
        B = Wc.shape[0]
        g = self._certify(Wc, self.pool[::-1][:_GAUGE_POOL])
        reject = np.zeros(B, bool)
        need = np.flatnonzero(g > self.accept_below)
        if len(need) > 3 * _GAUGE_PROBES:  # solve a spread sample first; its bases certify most of the rest
            n_pool = len(self.pool)
            probe = need[np.unique(np.linspace(0, len(need) - 1, _GAUGE_PROBES).astype(np.int64))]
            self._solve(Wc, probe, g, reject)
            need = np.setdiff1d(need, probe)
            g[need] = np.minimum(g[need], self._certify(Wc[need], self.pool[n_pool:][::-1]))
            need = need[g[need] > self.accept_below]
        if self.sub is not None and len(need):  # few columns first: certificates only
            self._solve(Wc, need, g, reject, self.sub)
            need = need[g[need] > self.accept_below]
        self._solve(Wc, need, g, reject)
        accept = g <= self.accept_below
        reject &= ~accept
        band = np.flatnonzero(~accept & ~reject & (g < 1.0 - 1e-6))
        if len(band):  # inside, close to the boundary: the reference LP's own margin, computed directly
            accept[band] = self._depth(Wc[band]) >= _GAUGE_DEPTH_FACTOR * self.tol
        return accept, ~accept & ~reject

    def _depth(self, Wc: np.ndarray) -> np.ndarray:
        """Per candidate: ``max t`` with ``W^T lam + V^T mu = 0``, ``sum lam = sum mu = 1``,
        ``mu >= t`` (the reference LP's margin without its slack), as ``mu = t + s``, ``s >= 0``
        (``w + 2`` rows per candidate); 0 where the solve or the residual check fails. Only for
        candidates inside ``-CH(V)`` (the batch is feasible)."""
        B, m, w = Wc.shape
        k = len(self.V)
        out = np.zeros(B)
        nv = m + k + 1
        for s0 in range(0, B, _GAUGE_CHUNK):
            part = Wc[s0 : s0 + _GAUGE_CHUNK]
            R = len(part)
            blk = np.zeros((R, w + 2, nv))
            blk[:, :w, :m] = np.transpose(part, (0, 2, 1))
            blk[:, :w, m : m + k] = self.V.T
            blk[:, :w, m + k] = self.V.sum(axis=0)
            blk[:, w, :m] = 1.0
            blk[:, w + 1, m : m + k] = 1.0
            blk[:, w + 1, m + k] = float(k)
            c = np.zeros(nv)
            c[m + k] = -1.0
            bnd = np.array([[0.0, np.inf]] * (m + k) + [[0.0, 1.0]])
            sol = solve_blocks(c, A_eq=blk, b_eq=np.r_[np.zeros(w), 1.0, 1.0], bounds=bnd)
            x = np.clip(sol.x, 0.0, None)  # a block without a solution (NaN) gets depth 0 below
            rhs = np.r_[np.zeros(w), 1.0, 1.0]
            resid = np.abs(np.einsum("bij,bj->bi", blk, x) - rhs).max(axis=1)
            out[s0 : s0 + R] = np.where(resid <= 1e-9, x[:, m + k], 0.0)
        return out


def _gauge_simplex(Wc: np.ndarray, V: np.ndarray, max_iter: int = defaults.EXT_SIMPLEX_MAX_ITER,
                   chunk: int = defaults.EXT_SIMPLEX_CHUNK):
    """Bounds on the gauge ``g_p = min {sum mu : W_p^T lam + V^T mu = 0, sum lam = 1, lam, mu >= 0}``
    of each candidate ``Wc[b] (m, w)``, by a batched dense primal simplex (one ``(w+1)``-row
    tableau per candidate, big-M start from artificial columns, Dantzig pricing, at most
    ``max_iter`` pivots; warm starts from neighbours' optimal bases did not pay off).

    Returns ``(g (B,), lb (B,))``, both rigorous whatever the pivots did:

    * ``g``: ``sum mu`` of the final basis re-solved and checked (``lam, mu >= 0`` after clearing
      degenerate values above ``-1e-14``; the equations' residual without the artificial columns
      ``<= 1e-11``, as in :meth:`_HullGauge._certify`), so ``g_p <= g``; ``inf`` where it fails.
    * ``lb``: the weak-duality bound ``-h_p(y) / h_V(y)`` of the final dual ``y`` (for every
      feasible point ``0 = y . (W^T lam + V^T mu)`` gives ``-h_p(y) <= h_V(y) sum mu``), so
      ``g_p >= lb``; ``-inf`` where ``h_V(y) <= 0``.
    """
    B, m, w = Wc.shape
    k = len(V)
    g = np.full(B, np.inf)
    lb = np.full(B, -np.inf)
    nr, big = w + 1, defaults.EXT_SIMPLEX_BIG_M
    if B == 0 or k == 0:
        return g, lb
    nc = m + k + nr
    c = np.r_[np.zeros(m), np.ones(k), np.full(nr, big)]
    b = np.zeros(nr)
    b[w] = 1.0
    eye = np.eye(nr)
    chunk = max(1, min(chunk, defaults.EXT_SIMPLEX_ENTRIES // (nr * nc)))  # tableaux of bounded size
    for s0 in range(0, B, chunk):
        part = Wc[s0 : s0 + chunk]
        R = len(part)
        A = np.zeros((R, nr, nc))
        A[:, :w, :m] = np.transpose(part, (0, 2, 1))
        A[:, w, :m] = 1.0
        A[:, :w, m : m + k] = V.T
        A[:, :, m + k :] = eye
        basis = np.tile(np.arange(m + k, nc), (R, 1))
        Binv = np.tile(eye, (R, 1, 1))
        xB = np.tile(b, (R, 1))
        act = np.arange(R)
        for _ in range(max_iter):
            if len(act) == 0:
                break
            Bi = Binv[act]
            pi = np.matmul(c[basis[act]][:, None, :], Bi)[:, 0]  # duals (a, nr)
            red = np.empty((len(act), nc))  # reduced costs: lam, mu, artificial columns
            red[:, :m] = -np.matmul(part[act], pi[:, :w, None])[..., 0] - pi[:, w : w + 1]
            red[:, m : m + k] = 1.0 - pi[:, :w] @ V.T
            red[:, m + k :] = big - pi
            q = red.argmin(axis=1)
            moving = red[np.arange(len(act)), q] < -1e-10
            act, q, Bi = act[moving], q[moving], Bi[moving]
            if len(act) == 0:
                break
            d = np.matmul(Bi, A[act, :, q][..., None])[..., 0]  # entering column in the basis
            xb = xB[act]
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(d > 1e-9, xb / d, np.inf)
            lr = ratio.argmin(axis=1)
            ar = np.arange(len(act))
            theta = ratio[ar, lr]
            ok = np.isfinite(theta)  # the objective is bounded below: unbounded rays are round-off
            if not ok.all():
                act, q, Bi, d, xb, lr, theta = act[ok], q[ok], Bi[ok], d[ok], xb[ok], lr[ok], theta[ok]
                ar = np.arange(len(act))
            xb = xb - theta[:, None] * d
            xb[ar, lr] = theta
            rowp = Bi[ar, lr] / d[ar, lr][:, None]  # eta update of the basis inverse
            Bi = Bi - d[:, :, None] * rowp[:, None, :]
            Bi[ar, lr] = rowp
            Binv[act], xB[act] = Bi, xb
            basis[act, lr] = q
        Bm = np.take_along_axis(A, basis[:, None, :], axis=2)  # (R, nr, nr), re-solved from scratch
        try:
            x = np.linalg.solve(Bm, np.broadcast_to(b, (R, nr))[..., None])[..., 0]
            pi = np.linalg.solve(np.transpose(Bm, (0, 2, 1)), c[basis][..., None])[..., 0]
        except np.linalg.LinAlgError:
            P = np.linalg.pinv(Bm)
            x = np.einsum("bij,j->bi", P, b)
            pi = np.einsum("bi,bij->bj", c[basis], P)
        real = basis < m + k
        with np.errstate(invalid="ignore"):
            xr = np.where(real & (x < 0) & (x >= -1e-14), 0.0, x)
            xr = np.where(real, xr, 0.0)
            resid = np.abs(np.einsum("bij,bj->bi", Bm, xr) - b).max(axis=1)
            valid = np.isfinite(xr).all(axis=1) & (xr >= 0).all(axis=1) & (resid <= 1e-11)
            g[s0 : s0 + R] = np.where(valid, np.where(basis >= m, xr, 0.0).sum(axis=1), np.inf)
            y = pi[:, :w]
            hp = np.matmul(part, y[..., None])[..., 0].max(axis=1)
            hV = (y @ V.T).max(axis=1)
            lb[s0 : s0 + R] = np.where(np.isfinite(y).all(axis=1) & (hV > 0), -hp / np.where(hV > 0, hV, 1.0), -np.inf)
    return g, lb


def _lp_relint(Wc: np.ndarray, V: np.ndarray, hull: bool, tol: float, chunk: int = 256) -> np.ndarray:
    """Per candidate ``Wc[b] (m, w)``: is some convex combination ``x`` of its wrenches such that
    ``-x`` lies in the relative interior of ``CC(V)`` (``hull=False``) or ``CH(V)`` (``hull=True``)?

    V-representation LP, one block per candidate, all blocks in one HiGHS solve:
    ``max t - P |e|_1`` s.t. ``W^T lam + V^T mu + e = 0``, ``sum lam = 1`` (and ``sum mu = 1``
    for the hull), ``mu_k >= t``. The slack ``e`` keeps every block feasible; a candidate is
    accepted when ``t* > tol`` and ``|e| <= tol``: a combination with every ``mu_k > 0`` of a
    generating set lies in the relative interior.
    """
    B, m, w = Wc.shape
    k = len(V)
    out = np.zeros(B, bool)
    if B == 0 or k == 0:
        return out
    nv = m + k + 1 + 2 * w  # lam, mu, t, e+, e-
    ne = w + 1 + int(hull)
    It = np.eye(w)
    for s0 in range(0, B, chunk):
        part = Wc[s0 : s0 + chunk]
        R = len(part)
        blk = np.zeros((R, ne, nv))
        blk[:, :w, :m] = np.transpose(part, (0, 2, 1))
        blk[:, :w, m : m + k] = V.T
        blk[:, :w, m + k + 1 : m + k + 1 + w] = It
        blk[:, :w, m + k + 1 + w :] = -It
        blk[:, w, :m] = 1.0
        if hull:
            blk[:, w + 1, m : m + k] = 1.0
        ub = sp.hstack([sp.csr_matrix((k, m)), -sp.eye(k), sp.csr_matrix(np.ones((k, 1))), sp.csr_matrix((k, 2 * w))])
        c1 = np.zeros(nv)
        c1[m + k] = -1.0
        c1[m + k + 1 :] = 1e4
        mu_hi = 1.0 if hull else 1e3
        bnd1 = np.array([[0.0, 1.0]] * m + [[0.0, mu_hi]] * k + [[-1.0, 1.0]] + [[0.0, 10.0]] * (2 * w))
        sol = solve_blocks(c1, A_ub=[ub] * R, b_ub=np.zeros(k), A_eq=blk,
                           b_eq=np.r_[np.zeros(w), 1.0, [1.0] * int(hull)], bounds=bnd1)
        x = sol.x  # every block is feasible by construction; a block without a solution is not accepted
        out[s0 : s0 + R] = sol.solved & (x[:, m + k] > tol) & (np.abs(x[:, m + k + 1 :]).sum(axis=1) <= 1e-9)
    return out


def _complement(basis: np.ndarray) -> np.ndarray:
    w = basis.shape[1]
    P = np.eye(w) - basis.T @ basis
    ev, V = np.linalg.eigh(P)
    return V[:, ev > 0.5].T


def _extend_paper(icr, mask, tol, update_m=True):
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
    msets = [_MasksByPoint(W, planes[i], r) for i in range(n)]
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
    return regions, timing, details


# ---------------------------------------------------------------------------------------------
# certified method
class _Cover:
    """Conic cover of wrench space: cones as index arrays into a pool of unit generators, with
    the owner finger and the refinement depth of each cone."""

    def __init__(self, hull):
        self.pool = [hull.normals]
        self.n_pool = len(hull.normals)
        self.cones, self.owner, self.depth = [], [], []
        for v in hull.vertices:
            self.cones.append(np.flatnonzero(hull.incidence[:, v]))
            self.owner.append(int(hull.owner[v]))
            self.depth.append(0)

    @property
    def generators(self) -> np.ndarray:
        if len(self.pool) > 1:
            self.pool = [np.vstack(self.pool)]
        return self.pool[0]

    def of(self, i) -> np.ndarray:
        return np.flatnonzero(np.asarray(self.owner) == i)

    def planes(self, cones) -> _FingerPlanes:
        P = self.generators
        if len(cones) == 0:
            return _FingerPlanes(np.zeros((0, P.shape[1])), np.zeros(0, np.int64), np.zeros(0, np.int64), ())
        idx = [self.cones[c] for c in cones]
        used, inv = np.unique(np.concatenate(idx), return_inverse=True)
        lens = np.array([len(x) for x in idx])
        starts = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
        lists = tuple(inv[s : s + k] for s, k in zip(starts, lens))
        return _FingerPlanes(P[used], inv.astype(np.int64), starts, lists)

    def split(self, c) -> bool:
        """Stellar refinement of cone ``c`` at its normalized generator sum (see the module doc)."""
        idx = self.cones[c]
        s = self.generators[idx].sum(axis=0)
        ns = float(np.linalg.norm(s))
        if len(idx) < 2 or ns < 1e-9:
            return False
        self.pool.append((s / ns)[None])
        new = self.n_pool
        self.n_pool += 1
        for k in range(len(idx)):
            sub = idx.copy()
            sub[k] = new
            if k == 0:
                self.cones[c] = sub
                self.depth[c] += 1
            else:
                self.cones.append(sub)
                self.owner.append(self.owner[c])
                self.depth.append(self.depth[c])
        return True


def _sat(W: np.ndarray, pts: np.ndarray, cover: _Cover, cones: np.ndarray, r: float, convex: bool) -> np.ndarray:
    """``(len(pts), len(cones))`` bool: point satisfies cone (one convex combination of its
    wrenches beyond every generator by ``r``)."""
    if len(cones) == 0 or len(pts) == 0:
        return np.ones((len(pts), len(cones)), bool)
    fp = cover.planes(cones)
    S = W[pts] @ fp.normals.T  # (P, m, G)
    per = (_group_min(S, fp) >= r).any(axis=1)
    if convex and not per.all():
        reach = _group_min(S.max(axis=1), fp) >= r
        und = ~per & reach
        if und.any():
            bi, vi = np.nonzero(und)
            per[bi, vi] = _convex_feasible(S, fp, r, bi, vi)
    return per


def _fibonacci_sphere(k: int) -> np.ndarray:
    i = np.arange(k) + 0.5
    phi = np.arccos(1 - 2 * i / k)
    th = np.pi * (1 + 5**0.5) * i
    return np.column_stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)])


def _exact_phase(W, obj, inside, mask, r, limit, n_dirs, max_tests, budget_s=np.inf):
    """Grow with the exhaustive proof (every new placement checked with Qhull), one point at a
    time, always for the smallest region that can take one (balanced growth of the product).

    A candidate of finger ``i`` is checked against the current regions of the other fingers
    only (a placement holds one point per finger); regions only grow, so a rejected candidate
    stays rejected.
    """
    n, N = len(inside), obj.n_points
    w = W.shape[2]
    U = _fibonacci_sphere(n_dirs) if w == 3 else None
    g = [None] * n
    if U is not None:
        for j in range(n):
            g[j] = (W[np.flatnonzero(inside[j])] @ U.T).max(axis=1).min(axis=0)
    rejected = [np.zeros(N, bool) if mask is None else ~mask[j] for j in range(n)]
    added = tested = 0
    t_end = time.perf_counter() + budget_s
    while tested < max_tests and time.perf_counter() < t_end:
        found = False
        for i in sorted(range(n), key=lambda j: (int(inside[j].sum()), j)):
            F = _frontier(obj, inside[i], rejected[i])
            if F.size == 0:
                continue
            others = [np.flatnonzero(inside[j]) for j in range(n) if j != i]
            if int(np.prod([len(o) for o in others], dtype=object)) > limit:
                continue
            if U is not None:  # exact rejection: the worst case of the other regions at u
                block = np.all([g[j] < r for j in range(n) if j != i], axis=0)
                quick_bad = ((W[F] @ U[block].T).max(axis=1) < r).any(axis=1)
                rejected[i][F[quick_bad]] = True
                F = F[~quick_bad]
            if F.size == 0:
                continue
            grid = np.indices([len(o) for o in others]).reshape(len(others), -1).T
            combo = np.column_stack([others[k][grid[:, k]] for k in range(len(others))])
            Wo = W[combo].reshape(len(combo), -1, w)
            for p in F:
                if tested >= max_tests:
                    break
                tested += 1
                Wp = W[p]
                if all(grasp_quality(np.vstack([Wp, x])) >= r for x in Wo):
                    inside[i][p] = True
                    added += 1
                    if U is not None:
                        g[i] = np.minimum(g[i], (Wp @ U.T).max(axis=0))
                    found = True
                    break
                rejected[i][p] = True
            if found:
                break
        if not found:
            break
    return added, tested


def _extend_grasp_space(icr, criterion, t0):
    """Planar objects: the largest valid grasp-space box containing the initial regions."""
    from .grasp_space import optimal_icr

    opt = optimal_icr(icr.wrench_set, icr.grasp, alpha=icr.alpha, criterion=criterion, contains=icr.regions)
    t1 = time.perf_counter()
    regions = tuple(np.sort(r).astype(np.int64) for r in opt.regions)
    timing = {"grasp_space": t1 - t0, "extension": t1 - t0}
    details = {
        "r": opt.threshold, "n_cones": 0, "handoffs": 0, "splits": 0, "tests_run": 0, "exact_added": 0,
        "exact_tests": int(opt.cells_evaluated), "exact_used": True, "variant": "grasp_space",
        "cones_tested": int(opt.cones_tested),
    }
    return regions, timing, details


def _extend_certified(icr, mask, criterion, tol, rounds, max_depth, max_cones, convex, exact, exact_limit,
                      exact_max_tests, n_dirs, grasp_space="auto"):
    ws, obj = icr.wrench_set, icr.wrench_set.obj
    n, N = len(icr.grasp), obj.n_points
    W = ws.wrenches
    r = icr.threshold if criterion == "quality" else defaults.EXT_FC_MARGIN * icr.quality
    t0 = time.perf_counter()
    if not icr.sound_by_construction:
        raise UncertifiedRegionsError(
            f"the initial regions come from the '{icr.test}' inclusion test, which carries no proof, so no "
            "certified extension can contain them; compute them with test='vertex' or 'convex'")
    if grasp_space not in (True, False, "auto"):
        raise InvalidParameterError(f"grasp_space must be True, False or 'auto', got {grasp_space!r}")
    if grasp_space == "auto":
        grasp_space = obj.dim == 2 and mask is None and 2 <= n <= 4
    elif grasp_space and mask is not None:
        raise InvalidParameterError("the grasp-space box cannot honour a candidate mask; use grasp_space='auto'")
    if grasp_space:
        return _extend_grasp_space(icr, criterion, t0)
    cover = _Cover(icr.hull)
    inside = [np.zeros(N, bool) for _ in range(n)]
    for i, reg in enumerate(icr.regions):  # certified by the initial test's proof (vertex cover)
        inside[i][reg] = True
    if convex == "auto":
        convex = W.shape[2] <= 3
    rejected = [np.zeros(N, bool) for _ in range(n)]
    handoffs = splits = tests = 0

    def grow(i):
        nonlocal tests
        added = 0
        cones = cover.of(i)
        excl0 = ~mask[i] if mask is not None else np.zeros(N, bool)
        while True:
            F = _frontier(obj, inside[i], rejected[i] | excl0)
            if F.size == 0:
                return added
            ok = _sat(W, F, cover, cones, r, convex).all(axis=1)
            tests += len(F)
            rejected[i][F[~ok]] = True
            inside[i][F[ok]] = True
            added += int(ok.sum())
            if not ok.any():
                return added

    for _ in range(rounds):
        changed_round = False
        order = sorted(range(n), key=lambda j: (int(inside[j].sum()), j))
        for i in order:
            changed_round |= grow(i) > 0
            for _attempt in range(defaults.EXT_MAX_ATTEMPTS):
                excl0 = ~mask[i] if mask is not None else np.zeros(N, bool)
                F = _frontier(obj, inside[i], excl0)
                if F.size == 0:
                    break
                cones = cover.of(i)
                satF = _sat(W, F, cover, cones, r, convex)
                blocking = np.flatnonzero(~satF.all(axis=0))
                if len(blocking) == 0:
                    rejected[i][:] = False
                    changed_round |= grow(i) > 0
                    continue
                bc = cones[blocking]
                sizes = np.array([inside[j].sum() if j != i else -1 for j in range(n)])
                cover_by = np.zeros((n, len(bc)), bool)
                for j in range(n):
                    if j != i:
                        cover_by[j] = _sat(W, np.flatnonzero(inside[j]), cover, bc, r, convex).all(axis=0)
                coverable = cover_by.any(axis=0)
                fail = ~satF[:, blocking]
                unblocked = ~(fail & ~coverable).any(axis=1)
                moved = False
                if unblocked.any():
                    hand = np.flatnonzero(fail[unblocked].any(axis=0) & coverable)
                    for k in hand:
                        cand = np.flatnonzero(cover_by[:, k])
                        cover.owner[bc[k]] = int(cand[np.argmax(sizes[cand])])
                        handoffs += 1
                    moved = True
                else:
                    split = [c for c, cv in zip(bc, coverable) if not cv and cover.depth[c] < max_depth
                             and len(cover.cones[c]) <= defaults.EXT_SPLIT_MAX_GENERATORS]
                    for c in split:
                        if len(cover.cones) >= max_cones:
                            break
                        if cover.split(c):
                            splits += 1
                            moved = True
                if not moved:
                    break
                rejected[i][:] = False  # constraints of i loosened
                changed_round |= grow(i) > 0
        if not changed_round:
            break
    t1 = time.perf_counter()
    exact_added = exact_tests = 0
    use_exact = exact is True or (exact == "auto" and W.shape[2] == 3)
    variant = "cones"
    if use_exact:
        budget = defaults.EXT_EXACT_TIME_BUDGET / 2
        exact_added, exact_tests = _exact_phase(W, obj, inside, mask, r, exact_limit, n_dirs, exact_max_tests,
                                                budget)
        # second certified variant: the exact phase alone from the initial regions; keep the larger
        alone = [np.zeros(N, bool) for _ in range(n)]
        for i, reg in enumerate(icr.regions):
            alone[i][reg] = True
        a2, t2_ = _exact_phase(W, obj, alone, mask, r, exact_limit, n_dirs, exact_max_tests, budget)
        exact_tests += t2_
        vol = lambda regs: int(np.prod([int(x.sum()) for x in regs], dtype=object))  # noqa: E731
        if vol(alone) > vol(inside):
            inside, exact_added, variant = alone, a2, "exact"
    t2 = time.perf_counter()
    regions = tuple(np.flatnonzero(x) for x in inside)
    timing = {"cones": t1 - t0, "exact": t2 - t1, "extension": t2 - t0}
    details = {
        "r": r, "n_cones": len(cover.cones), "handoffs": handoffs, "splits": splits, "tests_run": tests,
        "exact_added": exact_added, "exact_tests": exact_tests, "exact_used": bool(use_exact),
        "variant": variant,
    }
    return regions, timing, details


# ---------------------------------------------------------------------------------------------
def extend_icr(
    icr: ICRResult,
    method: str = defaults.EXTENSION_METHOD,
    candidate_mask=None,
    criterion: str = defaults.EXTENSION_CRITERION,
    tol: float = defaults.EXT_CONE_TOL,
    update_m: bool = True,
    rounds: int = defaults.EXT_ROUNDS,
    max_depth: int = defaults.EXT_MAX_DEPTH,
    max_cones: int = defaults.EXT_MAX_CONES,
    convex="auto",
    exact="auto",
    exact_limit: int = defaults.EXT_EXACT_LIMIT,
    exact_max_tests: int = defaults.EXT_EXACT_MAX_TESTS,
    n_dirs: int = defaults.EXT_DIRECTIONS,
    grasp_space="auto",
) -> ExtensionResult:
    """Extend independent contact regions beyond the initial ones.

    Args:
        icr: initial regions (:func:`~reach_icr.icr.regions.compute_icr`).
        method: ``paper`` (Algorithms 3-5 of the seed paper, not certified: audit it) or
            ``certified`` (every placement keeps the promise; needs a sound initial test).
        candidate_mask: optional ``(n, N)`` bool: points each finger may use (reachability);
            must contain the initial regions. Points outside never enter, nor are grown through.
        criterion: ``quality`` (promise ``Q >= alpha * Q0``) or ``fc`` (promise ``Q > 0``).
        tol: cone/plane tolerance of the ``paper`` method.
        update_m: ``paper``: recompute ``M_i`` after extending region ``i``.
        rounds: ``certified``: passes over the fingers.
        max_depth: ``certified``: refinement depth of a cone.
        max_cones: ``certified``: cap on the number of cones of the cover.
        convex: ``certified``: let convex combinations serve a cone, ``True``, ``False`` (single
            wrenches only; cheaper, still sound) or ``'auto'`` (convex in a 3D wrench space).
        exact: ``certified``: exhaustive-proof phase, ``True``, ``False`` or ``'auto'`` (3D wrench space).
        exact_limit: largest product of the other regions checked per candidate in that phase.
        exact_max_tests: cap on candidates checked exhaustively.
        n_dirs: directions sampled for the quick rejection of the exact phase.
        grasp_space: ``certified``: on a planar object, return the largest valid grasp-space
            box containing the initial regions (exact, :func:`~reach_icr.icr.grasp_space.optimal_icr`),
            ``True``, ``False`` (cone and exhaustive phases instead) or ``'auto'`` (planar object,
            2 to 4 fingers, no candidate mask).

    Returns:
        An :class:`ExtensionResult`.

    Raises:
        InvalidParameterError: bad ``icr``, ``method``, ``criterion`` or mask.
        UncertifiedRegionsError: ``certified`` from regions of an unsound initial test.
    """
    mask = _check_common(icr, method, criterion, candidate_mask)
    if method == "paper":
        regions, timing, details = _extend_paper(icr, mask, tol, update_m)
    else:
        regions, timing, details = _extend_certified(
            icr, mask, criterion, tol, int(rounds), int(max_depth), int(max_cones), convex, exact,
            int(exact_limit), int(exact_max_tests), int(n_dirs), grasp_space)
    regions = tuple(np.union1d(a, b).astype(np.int64) for a, b in zip(regions, icr.regions))
    threshold = icr.threshold if criterion == "quality" else 0.0
    return ExtensionResult(method, criterion, regions, icr, float(threshold), timing, details)
