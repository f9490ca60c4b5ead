"""Convex cones and hulls with explicit degenerate cases (empty, full, degenerate, proper), built
with Qhull, and their memo caches. Used by the ``paper`` method's search regions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ... import defaults
from ...geometry.closure import convex_hull
from ...jit import frozen, numba_enabled
from .highs import _lp_one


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
        if numba_enabled():  # compiled, the same verdicts
            from .kernels import in_cone

            return in_cone(frozen(Y, float), frozen(self.normals, float), frozen(lim, float), frozen(inspan, bool),
                           bool(strict))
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
    """The rows of ``A (k, w)`` whose rounding (to ``1e3 tol``) differs from every earlier row's,
    in their order: what ``np.unique(rounded, axis=0, return_index=True)`` selects, found by one
    stable sort of a scalar key per row (``np.unique`` with ``axis`` sorts the rows as records,
    4-5x slower on the cones' 3000-50000 facet normals). Equal rows have equal keys; two different
    rows with the same key (checked) send the call to :func:`_unique_rows_reference`."""
    if len(A) == 0:
        return A
    R = np.round(A / max(tol * 1e3, 1e-12))
    key = R[:, 0] * _KEY_WEIGHTS[0]
    for j in range(1, R.shape[1]):  # elementwise, so equal rows give bitwise equal keys
        key = key + R[:, j] * _KEY_WEIGHTS[j % len(_KEY_WEIGHTS)]
    order = np.argsort(key, kind="stable")  # ties keep their order: the first row of a run comes first
    Rs, ks = R[order], key[order]
    same_row = (Rs[1:] == Rs[:-1]).all(axis=1)
    if (~same_row & (ks[1:] == ks[:-1])).any():
        return _unique_rows_reference(A, tol)
    first = np.ones(len(R), bool)
    first[1:] = ~same_row
    return A[np.sort(order[first])]


#: Weights of :func:`_unique_rows`'s row key (irrational-looking, so that distinct rounded rows of
#: small integers rarely share a key; a shared key is detected and handled, never wrong).
_KEY_WEIGHTS = np.array([0.7548776662466927, 0.5698402909980532, 0.4301597090019468, 0.3247179572447460,
                         0.2451223337533073, 0.1850350799378221, 0.1396773165027654])


def _unique_rows_reference(A: np.ndarray, tol: float) -> np.ndarray:
    """:func:`_unique_rows` with ``np.unique`` (the reference, and the fallback on a shared key)."""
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
    b_eq = np.r_[np.zeros(d), 1.0]
    x = _lp_one(np.r_[np.zeros(k), -1.0], A_eq, b_eq, b_eq, np.zeros(k + 1), np.r_[np.full(k, np.inf), 1.0])
    if x is None or x[k] <= 0:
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
    x = _lp_one(np.r_[np.zeros(dd), -1.0], np.hstack([-nY, np.ones((k, 1))]), np.full(k, -np.inf), np.zeros(k),
                np.r_[np.full(dd, -1.0), -np.inf], np.ones(dd + 1))
    if x is None or x[dd] <= 1e-6:
        return None
    d = x[:dd]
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


def _complement(basis: np.ndarray) -> np.ndarray:
    w = basis.shape[1]
    P = np.eye(w) - basis.T @ basis
    ev, V = np.linalg.eigh(P)
    return V[:, ev > 0.5].T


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
