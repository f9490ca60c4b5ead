"""The extension's LPs on scipy's own HiGHS binding, without ``scipy.optimize.linprog``'s wrapper:
the same model, options and acceptance as ``linprog(method='highs')``, so the same HiGHS run and the
same answers, without its input parsing and sparse stacking (3-5 ms per call, most of a call on the
extension's small LPs).

:func:`_lp_one` solves one dense LP; :func:`solve_blocks` is
:func:`reach_icr.geometry.lp.solve_blocks` (same arguments, result and failure policy) with the
block-diagonal matrix built column-wise in numpy. Both fall back to ``linprog`` where scipy's
private ``_highspy`` module is absent.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ...geometry import lp as _lp
from ...geometry.lp import BlockSolution

try:  # scipy's own HiGHS binding (the one linprog calls); private, so optional
    from scipy.optimize._highspy import _core as _HIGHS
except ImportError:  # pragma: no cover
    _HIGHS = None

#: ``linprog``'s check of an optimal solution's residuals (``_check_result``: ``10 sqrt(tol)``).
_RESIDUAL_TOL = np.sqrt(1e-9) * 10
_OPTIONS = None


def _highs_options():
    """The HiGHS options ``linprog(method='highs')`` sets (built once)."""
    global _OPTIONS
    if _OPTIONS is None:
        h = _HIGHS
        o = h.HighsOptions()
        o.presolve = "on"
        o.highs_debug_level = h.HighsDebugLevel.kHighsDebugLevelNone
        o.log_to_console = False
        o.output_flag = False
        o.simplex_strategy = int(h.simplex_constants.SimplexStrategy.kSimplexStrategyDual)
        _OPTIONS = o
    return _OPTIONS


def _run(c, matrix, lhs, rhs, lb, ub):
    """HiGHS on ``min c . x``, ``lhs <= A x <= rhs``, ``lb <= x <= ub`` with ``A`` column-wise
    (``matrix = (shape, start, index, value)``, ``shape = (rows, cols)``): optimal ``x``, or None when HiGHS
    reports no optimum or ``linprog``'s residual check would fail."""
    h, inf = _HIGHS, _HIGHS.kHighsInf
    shape, start, index, value = matrix
    lp = h.HighsLp()
    lp.num_row_, lp.num_col_ = shape
    lp.a_matrix_.num_row_, lp.a_matrix_.num_col_ = shape
    lp.a_matrix_.format_ = h.MatrixFormat.kColwise
    lp.col_cost_ = np.asarray(c, float)
    lp.col_lower_, lp.col_upper_ = np.clip(lb, -inf, inf), np.clip(ub, -inf, inf)
    lp.row_lower_, lp.row_upper_ = np.clip(lhs, -inf, inf), np.clip(rhs, -inf, inf)
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = start, index, value
    solver = h._Highs()
    if solver.passOptions(_highs_options()) == h.HighsStatus.kError or solver.passModel(lp) == h.HighsStatus.kError:
        return None
    if solver.run() == h.HighsStatus.kError or solver.getModelStatus() != h.HighsModelStatus.kOptimal:
        return None
    sol = solver.getSolution()
    x, row = np.array(sol.col_value), np.array(sol.row_value)
    eq = lhs == rhs
    tol = _RESIDUAL_TOL
    if np.isnan(x).any() or ((x < lb - tol) | (x > ub + tol)).any():
        return None
    if (rhs[~eq] - row[~eq] < -tol).any() or (np.abs(rhs[eq] - row[eq]) > tol).any():
        return None
    return x


def _lp_one(c, A, lhs, rhs, lb, ub):
    """One dense LP ``min c . x`` s.t. ``lhs <= A x <= rhs`` (equal entries: equality rows),
    ``lb <= x <= ub``: its optimal ``x`` or None, as :func:`~reach_icr.geometry.lp.solve_blocks`
    gives it for one block (the matrix of its nonzeros, column-wise, rows ascending)."""
    if _HIGHS is None:
        eq = lhs == rhs
        sol = _lp.solve_blocks(c, A_ub=[A[~eq]] if (~eq).any() else None, b_ub=rhs[~eq] if (~eq).any() else None,
                               A_eq=[A[eq]] if eq.any() else None, b_eq=rhs[eq] if eq.any() else None,
                               bounds=np.stack([lb, ub], axis=1))
        return sol.x[0] if sol.solved[0] else None
    At = np.asarray(A, float).T
    nz = At != 0
    start = np.r_[0, np.cumsum(nz.sum(axis=1))].astype(np.int32)
    return _run(c, (A.shape, start, np.nonzero(nz)[1].astype(np.int32), At[nz]), lhs, rhs, lb, ub)


def _block_csc(A_ub, A_eq, n_blocks: int):
    """The block-diagonal ``[A_ub; A_eq]`` (all inequality rows first) column-wise, nonzeros only,
    rows ascending in each column (what ``linprog`` hands HiGHS): ``(shape, start, index, value)``."""
    dense = all(a is None or (isinstance(a, np.ndarray) and a.ndim == 3) for a in (A_ub, A_eq))
    if not dense:
        parts = [_lp._stack(a) for a in (A_ub, A_eq) if a is not None]
        A = sp.csc_array(sp.vstack(parts) if len(parts) > 1 else parts[0])
        A.sort_indices()
        return A.shape, A.indptr.astype(np.int32), A.indices.astype(np.int32), A.data
    mats = [np.asarray(a, float) for a in (A_ub, A_eq) if a is not None]
    rows = [a.shape[1] for a in mats]
    n = mats[0].shape[2]
    offs = np.cumsum([0] + [n_blocks * r for r in rows])[:-1]
    # per block and column: the rows of each part, shifted to the block's place in that part
    cols = np.concatenate([np.transpose(a, (0, 2, 1)) for a in mats], axis=2)  # (B, n, rows_ub + rows_eq)
    rid = np.concatenate([off + np.arange(n_blocks)[:, None] * r + np.arange(r)[None] for off, r in zip(offs, rows)],
                         axis=1)  # (B, rows)
    nz = cols != 0
    index = np.broadcast_to(rid[:, None, :], cols.shape)[nz]
    start = np.r_[0, np.cumsum(nz.sum(axis=2).ravel())]
    shape = (int(sum(n_blocks * r for r in rows)), n_blocks * n)
    return shape, start.astype(np.int32), index.astype(np.int32), cols[nz]


def _bounds(bounds, n_blocks: int, n: int):
    b = _lp._bounds(bounds, n_blocks, n)
    if isinstance(b, tuple):
        lo, hi = b
        lo = -np.inf if lo is None else float(lo)
        hi = np.inf if hi is None else float(hi)
        return np.full(n_blocks * n, lo), np.full(n_blocks * n, hi)
    return b[:, 0].copy(), b[:, 1].copy()


def _joint(cc, A_ub, b_ub, A_eq, b_eq, bounds, n_blocks: int, n: int):
    """The joint solve of :func:`reach_icr.geometry.lp.solve_blocks` on the direct HiGHS call."""
    ub_r, eq_r = _lp._rhs(b_ub, n_blocks), _lp._rhs(b_eq, n_blocks)
    rhs = np.concatenate([v for v in (ub_r, eq_r) if v is not None])
    lhs = np.concatenate([v for v in (None if ub_r is None else np.full(len(ub_r), -np.inf), eq_r) if v is not None])
    lb, ub = _bounds(bounds, n_blocks, n)
    return _run(cc, _block_csc(A_ub, A_eq, n_blocks), lhs, rhs, lb, ub)


def solve_blocks(c, A_ub=None, b_ub=None, A_eq=None, b_eq=None, bounds=(0, None),
                 isolate: bool = True) -> BlockSolution:
    """:func:`reach_icr.geometry.lp.solve_blocks` with the joint solve on the direct HiGHS call
    (same arguments, answers and failure policy; ``linprog`` where scipy lacks the module)."""
    return _lp.solve_blocks(c, A_ub, b_ub, A_eq, b_eq, bounds, isolate,
                            joint=_lp.linprog_joint if _HIGHS is None else _joint)
