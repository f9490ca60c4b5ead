"""Facet groups of the extension: hull vertices or cover cones as column lists into a matrix of unit
normals, the per-group margins, and the convex-combination test of a (point, group) pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...geometry.lp import solve_blocks
from ..growth_reference import finger_planes as _region_planes
from ..growth_reference import gather_neighbors
from ..growth_reference import pair_certificates as _pair_certificates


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
    (the inclusion tests' structure, :func:`reach_icr.icr.growth_reference.finger_planes`, as reduceat groups)."""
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


def _frontier(obj, inside: np.ndarray, excluded: np.ndarray) -> np.ndarray:
    """Neighbours of the points in ``inside`` that are neither inside nor excluded."""
    nb = gather_neighbors(obj.neighbor_indptr, obj.neighbor_indices, np.flatnonzero(inside))
    nb = np.unique(nb)
    return nb[~inside[nb] & ~excluded[nb]]
