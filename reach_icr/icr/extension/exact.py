"""The exact phase of the ``certified`` method: growth by exhaustive proof (every new placement
checked with Qhull), with an exact quick rejection from sampled directions (3D wrench space).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ... import defaults
from ...geometry.closure import grasp_quality
from .planes import _frontier


def _fibonacci_sphere(k: int) -> np.ndarray:
    i = np.arange(k) + 0.5
    phi = np.arccos(1 - 2 * i / k)
    th = np.pi * (1 + 5**0.5) * i
    return np.column_stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)])


@dataclass(frozen=True, eq=False)
class ExactProblem:
    """What the exact phase grows against."""

    W: np.ndarray
    """``(N, m, w)`` primitive wrenches of the object's points."""
    obj: object
    """The :class:`~reach_icr.geometry.objects.SurfaceModel` (its neighbour graph)."""
    mask: np.ndarray | None
    """``(n, N)`` bool candidate mask, or None."""
    r: float
    """The promise: every placement keeps ``Q >= r``."""


@dataclass(frozen=True, eq=False)
class ExactOutcome:
    """The regions after the exact phase, and what it did."""

    inside: list
    """``n`` ``(N,)`` bool region masks."""
    added: int
    """Points added by the kept variant's exact phase."""
    tests: int
    """Candidates checked exhaustively (both variants)."""
    variant: str
    """``cones`` (cone phase, then exact) or ``exact`` (exact phase from the initial regions alone)."""


class _ExactGrowth:
    """State of one exact phase: the regions (grown in place), the rejected candidates and, in a 3D
    wrench space, the worst support ``min_{q in R_j} h_q(u)`` of each region on sampled directions."""

    def __init__(self, prob: ExactProblem, inside: list, opts):
        self.prob, self.inside, self.opts = prob, inside, opts
        W, n = prob.W, len(inside)
        self.U = _fibonacci_sphere(opts.n_dirs) if W.shape[2] == 3 else None
        self.g = [None] * n
        if self.U is not None:
            for j in range(n):
                self.g[j] = (W[np.flatnonzero(inside[j])] @ self.U.T).max(axis=1).min(axis=0)
        self.rejected = [np.zeros(prob.obj.n_points, bool) if prob.mask is None else ~prob.mask[j] for j in range(n)]
        self.added = self.tested = 0

    def _candidates(self, i: int):
        """``(frontier points, other regions)`` of finger ``i`` worth checking, or None."""
        prob, n = self.prob, len(self.inside)
        F = _frontier(prob.obj, self.inside[i], self.rejected[i])
        if F.size == 0:
            return None
        others = [np.flatnonzero(self.inside[j]) for j in range(n) if j != i]
        if int(np.prod([len(o) for o in others], dtype=object)) > self.opts.exact_limit:
            return None
        if self.U is not None:  # exact rejection: the worst case of the other regions at u
            block = np.all([self.g[j] < prob.r for j in range(n) if j != i], axis=0)
            quick_bad = ((prob.W[F] @ self.U[block].T).max(axis=1) < prob.r).any(axis=1)
            self.rejected[i][F[quick_bad]] = True
            F = F[~quick_bad]
        return (F, others) if F.size else None

    def _try(self, i: int, F: np.ndarray, others: list) -> bool:
        """Check the candidates ``F`` of finger ``i`` in order against every placement of the other
        regions; add the first that keeps them all at ``Q >= r`` (True), reject the others tried."""
        W, r = self.prob.W, self.prob.r
        grid = np.indices([len(o) for o in others]).reshape(len(others), -1).T
        combo = np.column_stack([others[k][grid[:, k]] for k in range(len(others))])
        Wo = W[combo].reshape(len(combo), -1, W.shape[2])
        for p in F:
            if self.tested >= self.opts.exact_max_tests:
                break
            self.tested += 1
            Wp = W[p]
            if all(grasp_quality(np.vstack([Wp, x])) >= r for x in Wo):
                self.inside[i][p] = True
                self.added += 1
                if self.U is not None:
                    self.g[i] = np.minimum(self.g[i], (Wp @ self.U.T).max(axis=0))
                return True
            self.rejected[i][p] = True
        return False

    def step(self) -> bool:
        """Add one point to the smallest region that can take one; whether one was added."""
        for i in sorted(range(len(self.inside)), key=lambda j: (int(self.inside[j].sum()), j)):
            cand = self._candidates(i)
            if cand is not None and self._try(i, *cand):
                return True
        return False


def _exact_phase(prob: ExactProblem, inside: list, opts, budget_s: float = np.inf) -> tuple[int, int]:
    """Grow with the exhaustive proof (every new placement checked with Qhull), one point at a
    time, always for the smallest region that can take one (balanced growth of the product).

    A candidate of finger ``i`` is checked against the current regions of the other fingers
    only (a placement holds one point per finger); regions only grow, so a rejected candidate
    stays rejected. Stops after ``opts.exact_max_tests`` candidates or ``budget_s`` seconds.
    Returns ``(added, tested)``.
    """
    growth = _ExactGrowth(prob, inside, opts)
    t_end = time.perf_counter() + budget_s
    while growth.tested < opts.exact_max_tests and time.perf_counter() < t_end:
        if not growth.step():
            break
    return growth.added, growth.tested


def exact_variants(prob: ExactProblem, inside: list, initial_regions, opts) -> ExactOutcome:
    """The exact phase twice, after the cone phase (``inside``) and from the initial regions
    alone, each within half of ``EXT_EXACT_TIME_BUDGET``; both are proofs, the larger product is kept."""
    budget = defaults.EXT_EXACT_TIME_BUDGET / 2
    added, tests = _exact_phase(prob, inside, opts, budget)
    alone = [np.zeros(prob.obj.n_points, bool) for _ in range(len(inside))]
    for i, reg in enumerate(initial_regions):
        alone[i][reg] = True
    added_alone, tests_alone = _exact_phase(prob, alone, opts, budget)
    tests += tests_alone
    if _volume(alone) > _volume(inside):
        return ExactOutcome(alone, added_alone, tests, "exact")
    return ExactOutcome(inside, added, tests, "cones")


def _volume(masks) -> int:
    return int(np.prod([int(x.sum()) for x in masks], dtype=object))
