"""Batches of small linear programs solved as one block-diagonal HiGHS LP, with one failure policy.

Every LP of the package (force closure, the convex inclusion test, the extension's cone, gauge and
margin LPs) is a batch of independent blocks of the same shape: block ``b`` is

    ``min c_b . x_b``  s.t.  ``A_ub_b x_b <= b_ub_b``,  ``A_eq_b x_b = b_eq_b``,  ``lo_b <= x_b <= hi_b``.

:func:`solve_blocks` stacks them into one sparse block-diagonal problem (one HiGHS call) and
returns a :class:`BlockSolution`.

**Failure policy.** HiGHS reports one status for the whole batch. When it is not optimal (some
block infeasible or unbounded, or a numerical failure) and ``isolate=True``, the blocks are
re-solved one at a time, so that one bad block does not take its batch with it; a block whose own
solve fails has no solution (``solved[b]`` False, ``x[b]`` NaN). A caller never draws a positive
conclusion (a certificate, an acceptance) from a block without a solution, so a failed solve can
only make a test more conservative. Every caller also re-checks the solutions it accepts on (the
LPs only propose certificates; see ``docs/soundness.md``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

__all__ = ["BlockSolution", "solve_blocks"]


@dataclass(frozen=True, eq=False)
class BlockSolution:
    """Solutions of a batch of LP blocks."""

    x: np.ndarray
    """``(B, n)`` float: the optimal point of each block (NaN rows where ``solved`` is False)."""
    solved: np.ndarray
    """``(B,)`` bool: the block has an optimal solution."""
    joint: bool
    """Whether the joint block-diagonal solve succeeded (no block was re-solved alone)."""

    @property
    def all_solved(self) -> bool:
        """Every block has a solution."""
        return bool(self.solved.all())


def _stack(blocks) -> sp.csr_matrix | None:
    if blocks is None:
        return None
    if isinstance(blocks, np.ndarray) and blocks.ndim == 3:
        blocks = list(blocks)
    return sp.block_diag(list(blocks), format="csr")


def _rhs(values, n_blocks: int) -> np.ndarray | None:
    """Right-hand sides: one ``(rows,)`` vector shared by every block, or per-block vectors."""
    if values is None:
        return None
    if isinstance(values, np.ndarray) and values.ndim == 1:
        return np.tile(values, n_blocks)
    return np.concatenate([np.asarray(v, float) for v in values])


def _bounds(bounds, n_blocks: int, n: int):
    """``(lo, hi)`` for every variable, ``(n, 2)`` shared, or ``(B, n, 2)`` per block."""
    if isinstance(bounds, tuple):
        return bounds
    b = np.asarray(bounds, float)
    return np.tile(b, (n_blocks, 1)) if b.ndim == 2 else b.reshape(n_blocks * n, 2)


def _take(x, b: int):
    """Block ``b`` of a per-block argument (``None`` stays ``None``; shared vectors stay shared)."""
    if x is None:
        return None
    if isinstance(x, np.ndarray) and x.ndim == 1:
        return x
    return x[b : b + 1]


def linprog_joint(cc, A_ub, b_ub, A_eq, b_eq, bounds, n_blocks: int, n: int):
    """The joint solve of :func:`solve_blocks` through ``scipy.optimize.linprog`` (HiGHS):
    ``(B * n,)`` optimum of the stacked blocks, or ``None`` when it did not solve."""
    res = linprog(cc, A_ub=_stack(A_ub), b_ub=_rhs(b_ub, n_blocks), A_eq=_stack(A_eq), b_eq=_rhs(b_eq, n_blocks),
                  bounds=_bounds(bounds, n_blocks, n), method="highs")
    return np.asarray(res.x, float) if res.status == 0 else None


def solve_blocks(
    c: np.ndarray,
    A_ub: Sequence | np.ndarray | None = None,
    b_ub: Sequence | np.ndarray | None = None,
    A_eq: Sequence | np.ndarray | None = None,
    b_eq: Sequence | np.ndarray | None = None,
    bounds=(0, None),
    isolate: bool = True,
    joint=linprog_joint,
) -> BlockSolution:
    """Solve ``B`` independent LP blocks of ``n`` variables each in one HiGHS call.

    Args:
        c: ``(B, n)`` objectives (or ``(n,)``, shared).
        A_ub, A_eq: per-block constraint matrices (a ``(B, rows, n)`` array, or a sequence of
            ``(rows_b, n)`` dense or sparse matrices), or None.
        b_ub, b_eq: right-hand sides: one ``(rows,)`` vector shared by every block, or a sequence
            of per-block vectors.
        bounds: ``(lo, hi)`` for every variable, or ``(n, 2)`` shared by the blocks, or
            ``(B, n, 2)``.
        isolate: after a failed joint solve, re-solve the blocks one by one (the failure policy
            above); False leaves every block unsolved.
        joint: the solve of the stacked blocks, ``joint(cc, A_ub, b_ub, A_eq, b_eq, bounds,
            n_blocks, n) -> (B * n,) | None`` (:func:`linprog_joint`; the extension passes its
            direct HiGHS call, :func:`reach_icr.icr.extension.highs.solve_blocks`).

    Returns:
        A :class:`BlockSolution`.
    """
    c = np.asarray(c, float)
    n_blocks = len(A_eq if A_eq is not None else A_ub) if c.ndim == 1 else c.shape[0]
    n = c.shape[-1]
    if n_blocks == 0:
        return BlockSolution(np.zeros((0, n)), np.zeros(0, bool), True)
    cc = np.tile(c, n_blocks) if c.ndim == 1 else c.reshape(-1)
    xs = joint(cc, A_ub, b_ub, A_eq, b_eq, bounds, n_blocks, n)
    if xs is not None:
        return BlockSolution(xs.reshape(n_blocks, n), np.ones(n_blocks, bool), True)
    x = np.full((n_blocks, n), np.nan)
    solved = np.zeros(n_blocks, bool)
    if isolate and n_blocks > 1:
        per_block_bounds = not isinstance(bounds, tuple) and np.asarray(bounds).ndim == 3
        for b in range(n_blocks):
            one = solve_blocks(
                c if c.ndim == 1 else c[b : b + 1], _take(A_ub, b), _take(b_ub, b), _take(A_eq, b), _take(b_eq, b),
                np.asarray(bounds)[b : b + 1] if per_block_bounds else bounds, isolate=False, joint=joint)
            x[b], solved[b] = one.x[0], one.solved[0]
    return BlockSolution(x, solved, False)
