"""The compiled plane checks of the ``paper`` extension give the numpy reference's verdicts, and the
extension's regions are the same with and without them."""

import numpy as np
import pytest

from reach_icr import jit
from reach_icr.geometry.objects import get_object
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr.extension import cones, extend_icr, paper
from reach_icr.icr.regions import compute_icr, random_grasp

pytest.importorskip("numba", reason="numba not installed: the numpy reference is the only path")


def test_m_masks_match_numpy():
    ws = primitive_wrenches(get_object("bottle"), mu=0.6, n_layers=3)
    for seed in range(3):
        icr = compute_icr(ws, random_grasp(ws, 3, seed=seed), test="paper")
        for i in range(3):
            fp = paper._finger_planes(icr.hull, i)
            pts = np.unique(np.r_[icr.regions[i], np.arange(0, ws.obj.n_points, 7)])
            W = ws.wrenches[pts]
            for r in (icr.threshold, 0.0, -0.2):  # lower levels: more wrenches pass, every branch runs
                jit.warm_up()
                got = paper._m_masks(W, fp, r)
                want = paper._m_masks_numpy(W, fp, r)
                assert all(np.array_equal(a, b) for a, b in zip(got, want))


@pytest.mark.parametrize("strict", [True, False])
def test_cone_contains_matches_numpy(strict):
    rng = np.random.default_rng(3)
    jit.warm_up()
    mixed = 0
    for d, k in ((6, 40), (6, 300), (3, 12), (4, 2)):
        P = rng.normal(size=(k, d)) + 2.0 * np.eye(d)[0]  # a pointed cone around e0
        if k == 2:
            P = rng.normal(size=(k, d))  # degenerate: a 2D cone in 4D
        c = cones._cone(P)
        X = np.vstack([rng.normal(size=(400, d)) + 2.0 * np.eye(d)[0], P[:5], (0.5 * (P[:-1] + P[1:]))[:5],
                       np.zeros((1, d))])
        got = c.contains(X, strict)
        with jit.reference_only():
            want = c.contains(X, strict)
        assert np.array_equal(got, want)
        mixed += c.kind == "proper" and got.any() and not got.all()
    assert mixed >= 2  # the compiled facet loop decided both ways


@pytest.mark.parametrize("name,mu,fingers,start", [("bottle", 0.6, 3, "paper"), ("bottle", 0.6, 3, "vertex"),
                                                   ("parallelepiped", 0.2, 3, "paper"), ("bottle", 0.6, 4, "paper")])
def test_paper_extension_same_with_kernels(name, mu, fingers, start):
    ws = primitive_wrenches(get_object(name), mu=mu, n_layers=3)
    jit.warm_up()
    for seed in range(3 if fingers == 3 else 1):
        icr = compute_icr(ws, random_grasp(ws, fingers, seed=seed), test=start)
        fast = extend_icr(icr, method="paper")
        with jit.reference_only():
            ref = extend_icr(icr, method="paper")
        assert all(np.array_equal(a, b) for a, b in zip(fast.regions, ref.regions))
        assert fast.details == ref.details


def test_gauge_simplex_matches_numpy_and_highs():
    """The compiled gauge simplex brackets HiGHS's gauge optimum like the numpy form, and where both
    converge they agree (degenerate rows too: repeated wrenches, a candidate inside ``-CH(V)``)."""
    from kernel_cases import gauge_lp_value

    from reach_icr.icr.extension import gauge

    rng = np.random.default_rng(5)
    w, m, k = 6, 18, 120
    V = rng.normal(size=(k, w))
    V -= V.mean(axis=0)
    Wc = rng.normal(size=(40, m, w)) * rng.uniform(0.05, 2.0, size=(40, 1, 1))
    Wc[:5, 1] = Wc[:5, 0]  # repeated columns
    Wc[5] = -0.01 * V[:m]  # deep inside: gauge < 1
    jit.warm_up()
    g, lb = gauge._gauge_simplex(Wc, V)
    g0, lb0 = gauge._gauge_simplex_numpy(Wc, V)  # the reference itself, with or without the kernels
    for b in range(len(Wc)):
        f = gauge_lp_value(Wc[b], V)
        assert lb[b] <= f + 1e-9 and g[b] >= f - 1e-9
        assert lb0[b] <= f + 1e-9 and g0[b] >= f - 1e-9
        if abs(g[b] - lb[b]) < 1e-9 and abs(g0[b] - lb0[b]) < 1e-9:
            assert abs(g[b] - g0[b]) < 1e-8
    assert np.isfinite(g).sum() >= 35 and g[5] < 1.0


def test_unique_rows_match_np_unique():
    """``cones._unique_rows`` (one scalar key per row) keeps the rows ``np.unique(axis=0)`` keeps, in
    order: repeats, near-repeats within the rounding, signed zeros, tiny values, every width."""
    rng = np.random.default_rng(11)
    for trial in range(200):
        n, w = int(rng.integers(1, 2000)), int(rng.integers(1, 8))
        A = rng.normal(size=(n, w)) * 10.0 ** rng.integers(-8, 2)
        rep = rng.random(n) < 0.3
        A[rep] = A[rng.integers(0, n, size=rep.sum())] + rng.normal(size=(rep.sum(), w)) * 1e-13
        A[rng.random(A.shape) < 0.1] = 0.0
        A[rng.random(A.shape) < 0.05] = -0.0
        got, want = cones._unique_rows(A, 1e-9), cones._unique_rows_reference(A, 1e-9)
        assert got.shape == want.shape and np.array_equal(got, want), trial


def test_unique_rows_shared_keys(monkeypatch):
    """Rows that share a key but differ are told apart (the reference decides them)."""
    monkeypatch.setattr(cones, "_KEY_WEIGHTS", np.ones(7))  # (1, 0) and (0, 1) share a key
    A = np.array([[1e-6, 0.0], [0.0, 1e-6], [1e-6, 0.0], [2e-6, -1e-6]])
    assert np.array_equal(cones._unique_rows(A, 1e-9), A[[0, 1, 3]])
