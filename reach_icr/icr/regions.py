"""Independent contact regions: Algorithm 1 of the seed paper with three inclusion tests.

Given a force-closure grasp with quality ``Q0`` and ``r = alpha * Q0``, each facet ``k`` of the
wrench hull ``CH(W)`` (outward unit normal ``a_k``) gives a shifted plane; a wrench ``w`` lies
beyond it when ``a_k . w >= r``. Region ``i`` grows by breadth-first search over the neighbour
graph from the initial contact ``p_i``, through accepted points only. A point is accepted by:

``paper``
    the seed paper's Algorithm 2: for every facet touching a wrench of finger ``i``, *some*
    primitive wrench of the point lies beyond it. Not sound in general
    (``docs/soundness.md``); audit it.
``vertex``
    for every hull vertex ``v`` owned by finger ``i``, *one* primitive wrench of the point lies
    beyond all facets incident to ``v`` at once. Sound: the normal cones of the vertices cover
    every direction, so every placement's hull contains the ball of radius ``r``.
``convex``
    like ``vertex``, but a *convex combination* of the point's primitive wrenches may serve each
    vertex. Sound for the same reason (the combination lies in the placement's hull) and never
    smaller than ``vertex``. Decided exactly: single wrenches and pairs in closed form, the
    rest by one block-diagonal HiGHS LP per growth wave, whose solution is re-checked.

The proofs use only that a placement's hull contains each placed point's primitive wrenches, so
they hold for any finite primitive set per point, whatever the contact model (point or soft,
``docs/contact-models.md``).

Every result can audit itself (:meth:`ICRResult.audit`): finger placements are drawn from the
regions (all of them when few enough), their quality is computed with Qhull and their force
closure re-decided by linear programming.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError, NoGraspFoundError, NotForceClosureError
from ..geometry.closure import GraspHull, grasp_hull, grasp_quality
from ..geometry.lp import solve_blocks
from ..geometry.wrenches import WrenchSet
from ..jit import frozen, numba_enabled
from .audit import Audit, audit_regions
from .choices import INCLUSION_TESTS

__all__ = [
    "Audit",
    "ICRResult",
    "audit_regions",
    "check_alpha",
    "compute_icr",
    "gather_neighbors",
    "random_grasp",
]


def check_alpha(alpha) -> float:
    """Validate ``alpha`` in (0, 1].

    Raises:
        InvalidParameterError: not a number in (0, 1].
    """
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"alpha must be a number in (0, 1], got {alpha!r}") from None
    if not (np.isfinite(a) and 0 < a <= 1):
        raise InvalidParameterError(f"alpha must be in (0, 1], got {alpha}")
    return a


def gather_neighbors(indptr: np.ndarray, indices: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """All neighbours of ``nodes`` in a CSR graph (with repeats), without a Python loop."""
    starts, ends = indptr[nodes], indptr[nodes + 1]
    lengths = ends - starts
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    offs = np.repeat(starts - np.cumsum(lengths) + lengths, lengths)
    return indices[offs + np.arange(total)]


# ---------------------------------------------------------------------------------------------
# result
@dataclass(frozen=True, eq=False)
class ICRResult:
    """Independent contact regions around one initial grasp."""

    wrench_set: WrenchSet
    """Primitive wrenches the regions were computed with (object and contact model)."""
    grasp: np.ndarray
    """``(n,)`` int: initial contact point per finger."""
    quality: float
    """``Q0``: quality of the initial grasp."""
    alpha: float
    """Regions guarantee ``Q >= alpha * Q0``."""
    test: str
    """Inclusion test used: ``paper``, ``vertex`` or ``convex``."""
    regions: tuple
    """``n`` sorted int arrays: the point indices of each finger's region."""
    hull: GraspHull = field(repr=False)
    """Hull of the initial grasp's wrenches."""
    timing_s: dict = field(default_factory=dict)
    """Seconds: ``hull`` (hull and planes), ``growth``, ``icr`` (their sum, per grasp) and
    ``qhull`` (the part of ``hull`` spent in Qhull itself)."""
    tests_run: int = 0
    """Point inclusion tests evaluated during growth."""

    @property
    def sizes(self) -> tuple:
        """Number of points per region."""
        return tuple(len(r) for r in self.regions)

    @property
    def volume(self) -> int:
        """Product of the region sizes (placements the regions allow)."""
        return int(np.prod([int(s) for s in self.sizes], dtype=object))

    @property
    def threshold(self) -> float:
        """``alpha * Q0``."""
        return self.alpha * self.quality

    @functools.cached_property
    def area_mm2(self) -> tuple:
        """Per finger: surface area its region covers [mm^2] (2D: contour length [mm]); see
        :mod:`reach_icr.icr.measures`."""
        from .measures import region_area

        obj = self.wrench_set.obj
        return tuple(1e3 ** (obj.dim - 1) * region_area(obj, r) for r in self.regions)

    @functools.cached_property
    def tolerance_mm(self) -> tuple:
        """Per finger: radius of the largest geodesic disc around its initial contact that lies in
        its region [mm]: how far the fingertip may miss; see :mod:`reach_icr.icr.measures`."""
        from .measures import region_tolerance

        obj = self.wrench_set.obj
        return tuple(1e3 * region_tolerance(obj, r, int(c)) for r, c in zip(self.regions, self.grasp))

    @property
    def sound_by_construction(self) -> bool:
        """Whether the inclusion test carries a proof (``vertex``, ``convex``)."""
        return INCLUSION_TESTS.get(self.test).sound

    def audit(self, samples: int = defaults.AUDIT_SAMPLES, seed: int = defaults.SEED, **kw) -> Audit:
        """Audit the regions against ``Q >= alpha * Q0`` (see :func:`audit_regions`)."""
        return audit_regions(self.wrench_set, self.regions, self.threshold, samples, seed, **kw)

    def to_dict(self) -> dict:
        """JSON-ready dict with ``grasp``, ``quality``, ``alpha``, ``test``, ``regions``,
        ``volume``, ``area_mm2``, ``tolerance_mm`` and ``timing_s``."""
        return {
            "grasp": self.grasp.tolist(),
            "quality": self.quality,
            "alpha": self.alpha,
            "test": self.test,
            "regions": [r.tolist() for r in self.regions],
            "volume": self.volume,
            "area_mm2": list(self.area_mm2),
            "tolerance_mm": list(self.tolerance_mm),
            "timing_s": dict(self.timing_s),
        }


# ---------------------------------------------------------------------------------------------
# inclusion tests
@dataclass(frozen=True, eq=False)
class _FingerPlanes:
    normals: np.ndarray  # (K, w) facets touching the finger
    member: np.ndarray  # (V, K) bool: facet k is incident to the finger's hull vertex v
    v_masks: np.ndarray  # (V, words) uint64: ``member`` packed into bits

    @functools.cached_property
    def v_lists(self) -> tuple:
        """Per vertex: the column indices of its incident facets (convex test only)."""
        return tuple(np.flatnonzero(row) for row in self.member)


def _pack(bits: np.ndarray) -> np.ndarray:
    """Pack a boolean last axis into little-endian uint64 words."""
    k = bits.shape[-1]
    words = max(1, -(-k // 64))
    pad = words * 64 - k
    if pad:
        bits = np.concatenate([bits, np.zeros((*bits.shape[:-1], pad), bool)], axis=-1)
    return np.packbits(bits, axis=-1, bitorder="little").view(np.uint64)


def _covers(bits: np.ndarray, fp: _FingerPlanes) -> np.ndarray:
    """``bits (..., K)`` bool -> ``(..., V)``: every facet of vertex ``v`` has its bit set."""
    packed = _pack(bits)[..., None, :]  # (..., 1, words)
    return ((packed & fp.v_masks) == fp.v_masks).all(axis=-1)


def _finger_planes(hull: GraspHull, finger: int) -> _FingerPlanes:
    own = hull.owner == finger
    touching = np.flatnonzero(hull.incidence[:, own].any(axis=1))
    verts = hull.vertices[own[hull.vertices]]
    member = np.ascontiguousarray(hull.incidence[np.ix_(touching, verts)].T)
    return _FingerPlanes(hull.normals[touching], member, _pack(member))


def _lp_feasible(Gs) -> np.ndarray:
    """Exact fallback: one block-diagonal HiGHS LP, ``max s_b`` s.t. ``G_b^T lambda_b >= s_b``,
    ``lambda_b`` in the simplex; a block is feasible when its re-checked ``lambda`` works."""
    m = Gs[0].shape[0]
    nvar = m + 1
    c = np.zeros(nvar)
    c[m] = -1.0
    bounds = np.array([[0.0, 1.0]] * m + [[-1e3, 1.0]])
    sol = solve_blocks(c, A_ub=[np.hstack([-G.T, np.ones((G.shape[1], 1))]) for G in Gs],
                       b_ub=[np.zeros(G.shape[1]) for G in Gs], A_eq=[np.r_[np.ones(m), 0.0][None, :]] * len(Gs),
                       b_eq=np.ones(1), bounds=bounds)
    out = np.zeros(len(Gs), bool)
    x = sol.x
    for j, (G, row) in enumerate(zip(Gs, x)):
        if not sol.solved[j]:  # no solution, no certificate
            continue
        lam = np.clip(row[:m], 0.0, None)
        lam = lam / lam.sum()
        out[j] = float((lam @ G).min()) >= -1e-12  # re-check the certificate itself
    return out


def _pair_certificates(S, fp, r, cand_b, cand_v):
    """Closed-form check of (point, vertex) pairs with combinations of two wrenches.

    Returns ``(ok (P,) bool, G list)``: ``G[j]`` is the ``(m, K_v)`` margin matrix of pair
    ``j`` (``a_k . w_j - r``), kept for the LP of the pairs still undecided.
    """
    m = S.shape[1]
    lens = np.array([len(fp.v_lists[v]) for v in cand_v])
    Kmax = int(lens.max())
    cols = np.zeros((len(cand_v), Kmax), np.int64)
    valid = np.arange(Kmax)[None, :] < lens[:, None]
    for v in np.unique(cand_v):
        lv = fp.v_lists[v]
        cols[cand_v == v, : len(lv)] = lv
    G = np.take_along_axis(S[cand_b], cols[:, None, :], axis=2) - r
    G = np.where(valid[:, None, :], G, 1.0)  # padding every wrench satisfies
    ok = np.zeros(len(cand_b), bool)
    if m >= 2:
        pairs = np.array(list(combinations(range(m), 2)), np.int64)
        g1, g2 = G[:, pairs[:, 0], :], G[:, pairs[:, 1], :]
        d = g1 - g2  # theta*g1 + (1-theta)*g2 >= 0  <=>  theta*d >= -g2
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = -g2 / d
        lo = np.maximum(np.where(d > 0, bound, -np.inf).max(axis=2), 0.0)
        hi = np.minimum(np.where(d < 0, bound, np.inf).min(axis=2), 1.0)
        flat_ok = np.where(d == 0, g2 >= 0, True).all(axis=2)
        ok = ((lo <= hi) & flat_ok).any(axis=1)
    return ok, G, valid


def _dual_pair_reject(G: np.ndarray, top: int = 16) -> np.ndarray:
    """Exact rejection certificates from pairs of facets (Ville's theorem of the alternative).

    No convex combination of the wrenches satisfies every facet of a block ``G (m, K)`` iff
    some ``y >= 0`` gives ``G y < 0`` for every wrench. This tries ``y`` supported on two of the
    ``top`` most violated facets, in closed form.

    Args:
        G: ``(P, m, K)`` margin matrices (padding columns must be non-negative).

    Returns:
        ``(P,)`` bool: a certificate of infeasibility was found.
    """
    P, _, K = G.shape
    t = min(top, K)
    worst = np.argsort(G.max(axis=1), axis=1)[:, :t]  # facets most violated by every wrench
    H = np.take_along_axis(G, worst[:, None, :], axis=2)  # (P, m, t)
    pairs = np.array(list(combinations(range(t), 2)), np.int64) if t >= 2 else np.zeros((0, 2), int)
    out = (H.max(axis=1) < 0).any(axis=1)
    if not len(pairs):
        return out
    for s in range(0, P, 128):
        h = H[s : s + 128]
        g1, g2 = h[:, :, pairs[:, 0]], h[:, :, pairs[:, 1]]  # (p, m, npairs)
        d = g1 - g2  # theta*g1 + (1-theta)*g2 < 0  <=>  theta*d < -g2
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = -g2 / d
        hi = np.minimum(np.where(d > 0, bound, np.inf).min(axis=1), 1.0)
        lo = np.maximum(np.where(d < 0, bound, -np.inf).max(axis=1), 0.0)
        flat_ok = np.where(d == 0, g2 < 0, True).all(axis=1)
        mid = 0.5 * (lo + hi)
        # re-check strict negativity at the interval's midpoint: an explicit certificate
        val = mid[:, None, :] * g1 + (1 - mid[:, None, :]) * g2
        cert = (lo < hi) & flat_ok & (val.max(axis=1) < 0)
        out[s : s + 128] |= cert.any(axis=1)
    return out


def _include(test: str, W: np.ndarray, fp: _FingerPlanes, r: float):
    """Inclusion test of a batch of points with primitive wrenches ``W (B, m, w)``.

    Returns:
        ``(accepted (B,) bool, pending)``. ``pending`` is ``None`` except for ``convex``, where
        it is ``(point_positions (P,), margin matrices list)`` of the (point, vertex) pairs
        that need an LP; their points are neither accepted nor rejected yet.
    """
    if len(W) == 0:
        return np.zeros(0, bool), None
    S = W @ fp.normals.T  # (B, m, K)
    if test == "paper":
        return (S >= r).any(axis=1).all(axis=1), None
    beyond = S >= r
    per_vertex = _covers(beyond, fp).any(axis=1)  # (B, V): one wrench beyond all of F_v
    if test == "vertex" or per_vertex.all():
        return per_vertex.all(axis=1), None
    # convex: a facet of F_v that no primitive wrench reaches rules vertex v out at once
    reachable = _covers(beyond.any(axis=1), fp)  # (B, V)
    alive = (per_vertex | reachable).all(axis=1)  # points not yet ruled out
    undecided = ~per_vertex & alive[:, None]
    if not undecided.any():
        return per_vertex.all(axis=1), None
    bi, vi = np.nonzero(undecided)
    ok, G, valid = _pair_certificates(S, fp, r, bi, vi)
    per_vertex = per_vertex.copy()
    per_vertex[bi[ok], vi[ok]] = True
    still = ~ok
    if still.any():  # cheap exact rejections before any LP
        rej = np.zeros(len(bi), bool)
        rej[still] = _dual_pair_reject(G[still])
        dead = np.unique(bi[rej])
        alive[dead] = False
        still &= ~rej & alive[bi]
    accepted = per_vertex.all(axis=1) & alive
    if not still.any():
        return accepted, None
    # a point with a pair that neither closed form decides waits for the LP
    return accepted, (bi[still], [G[j][:, valid[j]] for j in np.flatnonzero(still)])


def _component(indptr, indices, seed: int, allowed: np.ndarray) -> np.ndarray:
    """Boolean mask of the connected component of ``seed`` within the ``allowed`` points."""
    comp = np.zeros(len(allowed), bool)
    comp[seed] = True
    frontier = np.array([seed])
    while frontier.size:
        nb = gather_neighbors(indptr, indices, frontier)
        nb = np.unique(nb[allowed[nb] & ~comp[nb]])
        comp[nb] = True
        frontier = nb
    return comp


_KERNEL_TESTS = ("paper", "vertex")
#: Relative room the kernel's inherited vertex certificates keep for rounding (a margin's
#: float error is below 1e-14 of the wrench scale).
_CERTIFICATE_SLACK = 1e-11


def _grow_compiled(wrench_set: WrenchSet, g: np.ndarray, hull: GraspHull, r: float, test: str, mask):
    """Regions and test count from the compiled kernel (:mod:`reach_icr.icr.growth_kernel`)."""
    from . import growth_kernel

    obj = wrench_set.obj
    accepted, tests_run = growth_kernel.grow(
        frozen(wrench_set.wrenches, float), frozen(obj.neighbor_indptr, np.int64),
        frozen(obj.neighbor_indices, np.int64), frozen(g, np.int64), frozen(hull.normals, float),
        frozen(hull.incidence, bool), frozen(hull.owner, np.int64), frozen(hull.vertices, np.int64), float(r),
        growth_kernel.TEST_CODES[test], frozen(np.zeros((0, 0), bool) if mask is None else mask, bool),
        _CERTIFICATE_SLACK * max(1.0, float(np.abs(hull.wrenches).max())),
    )
    return tuple(np.flatnonzero(row) for row in accepted), int(tests_run)


# ---------------------------------------------------------------------------------------------
def random_grasp(
    wrench_set: WrenchSet,
    n_fingers: int,
    seed: int = defaults.SEED,
    tries: int = defaults.RANDOM_GRASP_TRIES,
    candidates=None,
) -> np.ndarray:
    """A random force-closure grasp: distinct points drawn uniformly until ``Q > 0``.

    Args:
        wrench_set: primitive wrenches of the object.
        n_fingers: number of contacts.
        seed: random seed (the draw is reproducible).
        tries: draws before giving up.
        candidates: optional sequence of ``n_fingers`` index arrays to draw each finger from.

    Raises:
        NoGraspFoundError: no force-closure grasp in ``tries`` draws.
    """
    n = int(n_fingers)
    N = wrench_set.obj.n_points
    if n < 2 or n > N:
        raise InvalidParameterError(f"fingers must be between 2 and {N}, got {n_fingers}")
    rng = np.random.default_rng(seed)
    for _ in range(int(tries)):
        if candidates is None:
            g = rng.choice(N, size=n, replace=False)
        else:
            g = np.array([rng.choice(np.asarray(c)) for c in candidates])
            if len(np.unique(g)) < n:
                continue
        if grasp_quality(wrench_set.of(g)) > defaults.FACET_TOL:
            return g.astype(np.int64)
    raise NoGraspFoundError(
        f"no force-closure {n}-finger grasp on '{wrench_set.obj.name}' in {tries} random draws; "
        "raise mu, or give a grasp with --grasp"
        + ("; two point contacts cannot be force closure in 3D: use soft contacts (--contact soft)"
           if n == 2 and wrench_set.wrench_dim == 6 and wrench_set.contact == "point" else "")
    )


def compute_icr(
    wrench_set: WrenchSet,
    grasp,
    alpha: float = defaults.ALPHA,
    test: str = defaults.TEST,
    candidate_mask=None,
    facet_tol: float = defaults.FACET_TOL,
) -> ICRResult:
    """Independent contact regions around a force-closure grasp (Algorithm 1).

    Args:
        wrench_set: primitive wrenches of the object (:func:`~reach_icr.primitive_wrenches`).
        grasp: ``n`` distinct point indices, one per finger.
        alpha: minimum quality of the regions as a fraction of ``Q0``, in (0, 1].
        test: inclusion test, ``paper``, ``vertex`` (default, sound) or ``convex`` (sound).
        candidate_mask: optional ``(n, N)`` bool: points each finger may use (reachability).
            Points outside the mask never enter, nor are grown through.
        facet_tol: plane-incidence tolerance of the hull.

    Returns:
        An :class:`ICRResult`.

    Raises:
        GraspIndexError: bad indices. InvalidParameterError: bad ``alpha``/``test``/mask.
        NotForceClosureError: the initial grasp is not force closure.
    """
    obj = wrench_set.obj
    g = obj.check_indices(grasp)
    a = check_alpha(alpha)
    INCLUSION_TESTS.check(test)
    n, N, m = len(g), obj.n_points, wrench_set.n_per_point
    mask = None
    if candidate_mask is not None:
        mask = np.asarray(candidate_mask, dtype=bool)
        if mask.shape != (n, N):
            raise InvalidParameterError(f"candidate_mask must have shape ({n}, {N}), got {mask.shape}")
        if not mask[np.arange(n), g].all():
            bad = int(np.flatnonzero(~mask[np.arange(n), g])[0])
            raise InvalidParameterError(f"initial contact {int(g[bad])} of finger {bad} is not in its candidate mask")
    t0 = time.perf_counter()
    hull = grasp_hull(wrench_set.of(g), np.repeat(np.arange(n), m), facet_tol=facet_tol)
    if not hull.force_closure:
        raise NotForceClosureError(
            f"initial grasp {g.tolist()} on '{obj.name}' is not force closure (Q = {hull.quality:.3g}: "
            f"{hull.reason}); pick other points or raise mu"
        )
    # the relative slack of the audit's Q >= alpha*Q0 check: at alpha = 1 the initial contacts'
    # own wrenches lie exactly on the radius-Q0 planes, and rounding must not push them out
    r = a * hull.quality * (1 - defaults.QUALITY_RTOL)
    if test in _KERNEL_TESTS and numba_enabled():  # compiled growth, same regions (planes built inside)
        t1 = time.perf_counter()
        regions, tests_run = _grow_compiled(wrench_set, g, hull, r, test, mask)
        t2 = time.perf_counter()
        return ICRResult(wrench_set=wrench_set, grasp=g, quality=float(hull.quality), alpha=a, test=test,
                         regions=regions, hull=hull, tests_run=tests_run,
                         timing_s={"hull": t1 - t0, "growth": t2 - t1, "icr": t2 - t0, "qhull": hull.qhull_s})
    planes = [_finger_planes(hull, i) for i in range(n)]
    t1 = time.perf_counter()
    regions, tests_run = [], 0
    W = wrench_set.wrenches
    ip, ix = obj.neighbor_indptr, obj.neighbor_indices
    grown, lp_points, lp_blocks = [], [], []
    for i in range(n):
        marked = np.zeros(N, bool)
        accepted = np.zeros(N, bool)
        pending = np.zeros(N, bool)
        frontier = g[i : i + 1]
        marked[frontier] = True
        while frontier.size:
            if mask is not None:
                frontier = frontier[mask[i, frontier]]
            ok, wait = _include(test, W[frontier], planes[i], r)
            tests_run += len(frontier)
            accepted[frontier[ok]] = True
            passable = ok
            if wait is not None:
                pos, blocks = wait
                pts = frontier[pos]
                pending[pts] = True
                lp_points.append(np.full(len(pts), i * N) + pts)
                lp_blocks.extend(blocks)
                passable = ok.copy()
                passable[pos] = True
            nb = gather_neighbors(ip, ix, frontier[passable])
            nb = nb[~marked[nb]]
            marked[nb] = True
            frontier = np.unique(nb)
        grown.append((accepted, pending))
    if lp_blocks:  # convex test: every undecided (point, vertex) pair of the grasp in one LP
        keys = np.concatenate(lp_points)
        feasible = _lp_feasible(lp_blocks)
        failed = np.unique(keys[~feasible])
    for i, (accepted, pending) in enumerate(grown):
        if pending.any():
            ok = accepted | pending
            ok[failed[(failed >= i * N) & (failed < (i + 1) * N)] - i * N] = False
            accepted = _component(ip, ix, int(g[i]), ok)
        regions.append(np.flatnonzero(accepted))
    t2 = time.perf_counter()
    return ICRResult(
        wrench_set=wrench_set,
        grasp=g,
        quality=float(hull.quality),
        alpha=a,
        test=test,
        regions=tuple(regions),
        hull=hull,
        timing_s={"hull": t1 - t0, "growth": t2 - t1, "icr": t2 - t0, "qhull": hull.qhull_s},
        tests_run=tests_run,
    )
