"""The initial-grasp search's tables and compiled climb against their definitions and the numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from reach_icr import jit
from reach_icr.geometry.objects import get_object
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.planning import grasps
from reach_icr.settings import GraspSearch


@pytest.fixture(scope="module")
def bottle_wrenches():
    return primitive_wrenches(get_object("bottle"), mu=0.5, n_edges=6)


def _masks(n_points: int, seed: int):
    rng = np.random.default_rng(seed)
    for n, density in ((3, 0.4), (4, 0.15), (4, 1.0), (2, 0.05)):
        yield rng.random((n, n_points)) < density


@pytest.mark.parametrize("rings", [1, 2, 3])
def test_ring_table_is_ring_neighbours_of_every_point(bottle_wrenches, rings):
    obj = bottle_wrenches.obj
    ptr, idx = grasps.ring_table(obj, rings)
    for p in range(obj.n_points):
        np.testing.assert_array_equal(idx[ptr[p]:ptr[p + 1]], grasps.ring_neighbours(obj, p, rings))


def test_support_table_is_the_per_candidate_product(bottle_wrenches):
    U = grasps.search_directions(bottle_wrenches.wrench_dim, 256, seed=3)
    H = grasps.support_table(bottle_wrenches, U)
    W = bottle_wrenches.wrenches
    rng = np.random.default_rng(0)
    for size in (1, 17, 400, W.shape[0]):
        c = np.sort(rng.choice(W.shape[0], size=size, replace=False))
        np.testing.assert_array_equal(H[c], np.max(W[c] @ U.T, axis=1))  # bit for bit, as the search used it
    assert grasps.support_table(bottle_wrenches, U) is H  # once per wrench set


def test_compiled_search_finds_the_reference_grasps(bottle_wrenches):
    pytest.importorskip("numba", reason="numba not installed: the numpy search is the only one")
    search = GraspSearch(restarts=6, random_samples=256, search_directions=256)
    for i, mask in enumerate(_masks(bottle_wrenches.obj.n_points, seed=1)):
        starts = [np.flatnonzero(m)[::7] for m in mask] if i % 2 else None
        with jit.reference_only():
            ref = grasps.search_grasps(bottle_wrenches, mask, seed=i, search=search, starts_from=starts)
        with jit.reference_only(False):
            got = grasps.search_grasps(bottle_wrenches, mask, seed=i, search=search, starts_from=starts)
        assert [q for q, _ in got] == [q for q, _ in ref]
        assert [g.tolist() for _, g in got] == [g.tolist() for _, g in ref]


def test_compiled_climb_takes_the_reference_moves(bottle_wrenches):
    """Climb by climb (not only the search's distinct end points), from random starts."""
    pytest.importorskip("numba", reason="numba not installed: the numpy search is the only one")
    from reach_icr.planning.grasp_kernel import climb, start_bounds

    U = grasps.search_directions(bottle_wrenches.wrench_dim, 128, seed=0)
    H = grasps.support_table(bottle_wrenches, U)
    ptr, idx = grasps.ring_table(bottle_wrenches.obj, 2)
    rng = np.random.default_rng(5)
    for mask in _masks(bottle_wrenches.obj.n_points, seed=2):
        sup = grasps._Support(bottle_wrenches, mask, U)
        pts = np.column_stack([rng.choice(c, size=40) for c in sup.cands])
        ref_bound = np.max(np.stack([H[pts[:, f]] for f in range(mask.shape[0])], axis=1), axis=1).min(axis=1)
        np.testing.assert_array_equal(start_bounds(H, pts), ref_bound)
        for g in pts:
            if len(set(g.tolist())) < len(g):
                continue
            ref = grasps._climb(sup, lambda p: idx[ptr[p]:ptr[p + 1]], g.copy(), 60)
            got = climb(H, np.ascontiguousarray(mask), ptr, idx, g.copy(), 60)
            assert got.tolist() == ref.tolist()
