"""The extension's direct HiGHS call (``cones._lp_one``) gives ``scipy.optimize.linprog(method='highs')``'s
answers (the same x, bit for bit, and the same failures), and the cone LPs built on it are unchanged."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

from reach_icr.geometry import lp
from reach_icr.icr.extension import cones, highs

# without scipy's HiGHS module every path here is linprog itself: nothing to compare
pytestmark = pytest.mark.skipif(highs._HIGHS is None, reason="scipy has no _highspy module here: no direct HiGHS path")


def _linprog(c, A, lhs, rhs, lb, ub):
    eq = lhs == rhs
    res = linprog(c, A_ub=A[~eq] if (~eq).any() else None, b_ub=rhs[~eq] if (~eq).any() else None,
                  A_eq=A[eq] if eq.any() else None, b_eq=rhs[eq] if eq.any() else None,
                  bounds=np.stack([lb, ub], axis=1), method="highs")
    return res.x if res.status == 0 else None


def _problems(rng):
    for _ in range(60):  # pointed-direction LPs: max t s.t. Y d >= t, |d| <= 1 (some sets not pointed)
        k, d = rng.integers(3, 120), rng.integers(2, 7)
        Y = rng.normal(size=(k, d)) + rng.choice([0.0, 2.0]) * np.r_[1.0, np.zeros(d - 1)]
        Y /= np.linalg.norm(Y, axis=1, keepdims=True)
        Y[rng.random(Y.shape) < 0.1] = 0.0  # zeros: left out of the column-wise matrix
        yield (np.r_[np.zeros(d), -1.0], np.hstack([-Y, np.ones((k, 1))]), np.full(k, -np.inf), np.zeros(k),
               np.r_[np.full(d, -1.0), -np.inf], np.ones(d + 1))
    for _ in range(40):  # origin-weight LPs (equality rows), some with the origin outside: infeasible
        k, d = rng.integers(2, 60), rng.integers(2, 6)
        Y = rng.normal(size=(k, d)) + rng.choice([0.0, 3.0])
        A = np.vstack([np.hstack([Y.T, Y.sum(axis=0)[:, None]]), np.r_[np.ones(k), float(k)][None]])
        b = np.r_[np.zeros(d), 1.0]
        yield np.r_[np.zeros(k), -1.0], A, b, b, np.zeros(k + 1), np.r_[np.full(k, np.inf), 1.0]
    yield np.array([-1.0, 0.0]), np.array([[1.0, 1.0]]), np.array([-np.inf]), np.array([1.0]), \
        np.array([0.0, -np.inf]), np.array([np.inf, np.inf])  # unbounded


def test_lp_one_matches_linprog():
    rng = np.random.default_rng(5)
    solved = failed = 0
    for prob in _problems(rng):
        got, want = cones._lp_one(*prob), _linprog(*prob)
        assert (got is None) == (want is None)
        if want is not None:
            assert np.array_equal(got, want)
        solved += want is not None
        failed += want is None
    assert solved > 40 and failed > 5  # both outcomes exercised


def test_lp_one_fallback_is_solve_blocks(monkeypatch):
    rng = np.random.default_rng(6)
    probs = list(_problems(rng))[::7]
    direct = [cones._lp_one(*p) for p in probs]
    monkeypatch.setattr(highs, "_HIGHS", None)
    for p, x in zip(probs, direct):
        y = cones._lp_one(*p)
        assert (x is None) == (y is None) and (x is None or np.array_equal(x, y))


@pytest.mark.parametrize("seed", range(3))
def test_cone_lps_unchanged(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    sets = [rng.normal(size=(40, 5)) + s * np.r_[1.0, 0, 0, 0, 0] for s in (0.0, 0.6, 1.2, 3.0)]
    direct = [(cones._pointed_direction(Y, 1e-9), cones._origin_weights(Y)) for Y in sets]
    monkeypatch.setattr(highs, "_HIGHS", None)
    for Y, (d, nu) in zip(sets, direct):
        d2, nu2 = cones._pointed_direction(Y, 1e-9), cones._origin_weights(Y)
        assert (d is None) == (d2 is None) and (d is None or np.array_equal(d, d2))
        assert (nu is None) == (nu2 is None) and (nu is None or np.array_equal(nu, nu2))


def _batches(rng):
    for _ in range(12):  # gauge-like: equality blocks, some infeasible (the failure policy runs)
        B, m, k, w = rng.integers(1, 9), rng.integers(2, 6), rng.integers(3, 30), rng.integers(2, 6)
        blk = np.zeros((B, w + 1, m + k))
        blk[:, :w, :m] = rng.normal(size=(B, w, m)) + rng.choice([0.0, 4.0], size=(B, 1, 1))
        blk[:, :w, m:] = rng.normal(size=(w, k))
        blk[:, w, :m] = 1.0
        yield dict(c=np.r_[np.zeros(m), np.ones(k)], A_eq=blk, b_eq=np.r_[np.zeros(w), 1.0], bounds=(0, None))
    for _ in range(6):  # sparse inequality blocks with per-variable bounds, as _lp_relint passes them
        B, n, r = rng.integers(1, 6), rng.integers(3, 8), rng.integers(2, 6)
        ub = [sp.csr_matrix(rng.normal(size=(r, n)) * (rng.random((r, n)) < 0.6)) for _ in range(B)]
        eq = rng.normal(size=(B, 1, n))
        yield dict(c=rng.normal(size=n), A_ub=ub, b_ub=np.ones(r), A_eq=eq, b_eq=np.zeros(1),
                   bounds=np.array([[-1.0, 1.0]] * n))


def test_block_solver_matches_geometry_lp():
    rng = np.random.default_rng(7)
    joint = split = 0
    for kw in _batches(rng):
        got, want = highs.solve_blocks(**kw), lp.solve_blocks(**kw)
        assert got.joint == want.joint and np.array_equal(got.solved, want.solved)
        assert np.array_equal(got.x, want.x, equal_nan=True)
        joint += want.joint
        split += not want.joint
    assert joint and split  # both the joint solve and the per-block failure policy ran
