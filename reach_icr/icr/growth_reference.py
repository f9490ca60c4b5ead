"""The numpy reference of region growth: Algorithm 1 in breadth-first waves, three inclusion tests.

This is the implementation the compiled kernel (:mod:`reach_icr.icr.growth_kernel`) is checked
against point for point (``tests/test_growth_kernel.py``; the ``convex`` test's kernel,
:mod:`reach_icr.icr.convex_kernel`, in ``tests/test_convex_kernel.py``), and the fallback without
numba. The tests are those of :mod:`reach_icr.icr.regions`:

- ``paper``: for every facet touching finger ``i``, some primitive wrench lies beyond it;
- ``vertex``: for every hull vertex of finger ``i``, one wrench lies beyond all its facets;
- ``convex``: as ``vertex``, but a convex combination of the wrenches may serve each vertex:
  single wrenches and pairs in closed form, exact rejections from pairs of facets (Ville), the
  rest by one block-diagonal HiGHS LP for the whole grasp, whose solution is re-checked.

Each wave evaluates the inclusion test of its whole frontier at once (``W @ A.T``), gathers the
neighbours of the accepted points and deduplicates them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from ..geometry.closure import GraspHull
from ..geometry.lp import solve_blocks
from ..geometry.wrenches import WrenchSet

__all__ = ["finger_planes", "gather_neighbors", "grow_reference", "pair_certificates"]


def gather_neighbors(indptr: np.ndarray, indices: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """All neighbours of ``nodes`` in a CSR graph (with repeats), without a Python loop."""
    starts, ends = indptr[nodes], indptr[nodes + 1]
    lengths = ends - starts
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    offs = np.repeat(starts - np.cumsum(lengths) + lengths, lengths)
    return indices[offs + np.arange(total)]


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


def finger_planes(hull: GraspHull, finger: int) -> _FingerPlanes:
    """Facets touching ``finger`` and, per owned hull vertex, its incident facets."""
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


def pair_certificates(S, fp, r, cand_b, cand_v):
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
    ok, G, valid = pair_certificates(S, fp, r, bi, vi)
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


def grow_reference(wrench_set: WrenchSet, g: np.ndarray, planes: list, r: float, test: str, mask) -> tuple:
    """Regions and the count of inclusion tests run, grown in numpy waves.

    Args:
        wrench_set: primitive wrenches of the object.
        g: ``(n,)`` initial contacts.
        planes: per finger, :func:`finger_planes` of the grasp hull.
        r: the threshold ``alpha * Q0`` (with the audit's relative slack taken off).
        test: ``paper``, ``vertex`` or ``convex``.
        mask: ``(n, N)`` candidate mask, or ``None``.

    Returns:
        ``(regions, tests_run)``: ``n`` sorted int arrays, and the points tested.
    """
    obj = wrench_set.obj
    n, N = len(g), obj.n_points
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
    return tuple(regions), tests_run
