"""The block-LP helper: one HiGHS solve of many blocks equals the blocks solved alone, and one
infeasible block does not take its batch with it (the failure policy)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from reach_icr.geometry.lp import solve_blocks


def _random_blocks(rng, B=12, n=5, rows=3):
    A = rng.normal(size=(B, rows, n))
    x0 = rng.uniform(0.1, 1.0, size=(B, n))
    b = np.einsum("brn,bn->br", A, x0) + 0.5  # x0 is strictly feasible
    c = rng.normal(size=(B, n))
    return c, A, b


def test_joint_solve_equals_separate_solves():
    rng = np.random.default_rng(3)
    c, A, b = _random_blocks(rng)
    sol = solve_blocks(c, A_ub=A, b_ub=list(b), bounds=np.array([[0.0, 2.0]] * 5))
    assert sol.joint and sol.all_solved
    for j in range(len(c)):
        ref = linprog(c[j], A_ub=A[j], b_ub=b[j], bounds=[(0, 2)] * 5, method="highs")
        assert ref.status == 0
        assert np.isclose(c[j] @ sol.x[j], ref.fun, atol=1e-9)
        assert (A[j] @ sol.x[j] <= b[j] + 1e-9).all()


def test_an_infeasible_block_is_isolated():
    rng = np.random.default_rng(4)
    c, A, b = _random_blocks(rng, B=6)
    b[2] = -1e6  # block 2: A x <= -1e6 with 0 <= x <= 2 is infeasible
    sol = solve_blocks(c, A_ub=A, b_ub=list(b), bounds=np.array([[0.0, 2.0]] * 5))
    assert not sol.joint
    assert sol.solved.tolist() == [True, True, False, True, True, True]
    assert np.isnan(sol.x[2]).all() and np.isfinite(sol.x[[0, 1, 3, 4, 5]]).all()
    alone = solve_blocks(c, A_ub=A, b_ub=list(b), bounds=np.array([[0.0, 2.0]] * 5), isolate=False)
    assert not alone.solved.any()


def test_shared_rows_and_equalities_and_empty_batch():
    # max t s.t. t <= x_j, sum x = 1: t* = 1/n in every block
    n, B = 4, 3
    c = np.r_[np.zeros(n), -1.0]
    A_ub = [np.hstack([-np.eye(n), np.ones((n, 1))])] * B
    A_eq = [np.r_[np.ones(n), 0.0][None]] * B
    sol = solve_blocks(c, A_ub=A_ub, b_ub=np.zeros(n), A_eq=A_eq, b_eq=np.ones(1), bounds=(0, None))
    assert np.allclose(sol.x[:, n], 1.0 / n)
    empty = solve_blocks(c, A_eq=[], b_eq=np.ones(1))
    assert empty.x.shape == (0, n + 1) and empty.all_solved
