"""The compiled ``convex`` test returns the numpy reference's regions and test counts, point for point;
its small game solver agrees with HiGHS."""

import numpy as np
import pytest
from kernel_cases import CELLS, PLANAR
from scipy.optimize import linprog

from reach_icr import jit
from reach_icr.geometry.objects import get_object
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr import regions

pytest.importorskip("numba", reason="numba not installed: the numpy reference is the only path")
from reach_icr.icr import convex_kernel, matrix_game


def _same(ws, grasp, alpha=0.5, mask=None):
    jit.warm_up()
    assert jit.numba_enabled()
    fast = regions.compute_icr(ws, grasp, alpha=alpha, test="convex", candidate_mask=mask)
    with jit.reference_only():
        ref = regions.compute_icr(ws, grasp, alpha=alpha, test="convex", candidate_mask=mask)
    assert len(fast.regions) == len(ref.regions)
    for a, b in zip(fast.regions, ref.regions):
        assert np.array_equal(a, b)
    assert fast.tests_run == ref.tests_run
    return fast


def _check(name, mu, n, trials, normal_ray=True, layers=1, alpha=0.5):
    ws = primitive_wrenches(get_object(name), mu=mu, n_layers=layers, normal_ray=normal_ray)
    sizes = [sum(_same(ws, regions.random_grasp(ws, n, seed=seed), alpha).sizes) for seed in range(trials)]
    assert max(sizes) > n  # the regions grew beyond the seeds: the comparison is not vacuous


@pytest.mark.parametrize("name,mu,n", CELLS)
def test_convex_kernel_matches_reference_on_the_benchmark_cells(name, mu, n):
    _check(name, mu, n, 8)


@pytest.mark.slow
@pytest.mark.parametrize("name,mu,n", CELLS)
def test_convex_kernel_matches_reference_on_200_grasps_per_cell(name, mu, n):
    _check(name, mu, n, 200)


@pytest.mark.parametrize("name,mu,n", PLANAR)
def test_convex_kernel_matches_reference_on_planar_objects(name, mu, n):
    _check(name, mu, n, 12, normal_ray=False)


def test_convex_kernel_matches_reference_with_other_cones_alphas_and_masks():
    ws = primitive_wrenches(get_object("parallelepiped"), mu=0.2, n_layers=3)  # 18 wrenches, coplanar sets
    for seed in range(3):
        _same(ws, regions.random_grasp(ws, 3, seed=seed))
    ws = primitive_wrenches(get_object("bottle"), mu=0.6, normal_ray=True)
    for seed, alpha in ((0, 0.2), (1, 0.8), (2, 1.0)):
        _same(ws, regions.random_grasp(ws, 3, seed=seed), alpha)
    g = regions.random_grasp(ws, 3, seed=3)
    mask = np.random.default_rng(0).random((3, ws.obj.n_points)) < 0.7
    mask[np.arange(3), g] = True
    _same(ws, g, mask=mask)


def test_ambiguous_games_are_decided_by_the_reference(monkeypatch):
    """With a huge game margin every game is ambiguous: the reference's HiGHS LP decides them."""
    monkeypatch.setattr(convex_kernel, "GAME_MARGIN", 1e3)
    ws = primitive_wrenches(get_object("bottle"), mu=0.6, normal_ray=True)
    calls = []
    real = convex_kernel._reference_verdicts
    monkeypatch.setattr(convex_kernel, "_reference_verdicts", lambda *a: calls.append(len(a[0])) or real(*a))
    for seed in range(3):
        _same(ws, regions.random_grasp(ws, 3, seed=seed))
    assert sum(calls) > 0


def _highs_value(G):
    m, K = G.shape  # max s  s.t.  G^T lambda >= s, lambda in the simplex
    res = linprog(np.r_[np.zeros(m), -1.0], A_ub=np.hstack([-G.T, np.ones((K, 1))]), b_ub=np.zeros(K),
                  A_eq=np.r_[np.ones(m), 0.0][None, :], b_eq=[1.0], bounds=[(0, None)] * m + [(None, None)],
                  method="highs")
    assert res.status == 0
    return -res.fun


@pytest.mark.parametrize("m,K", [(7, 5), (7, 40), (3, 120), (19, 16), (1, 4)])
def test_solve_game_matches_highs(m, K):
    rng = np.random.default_rng(m * 1000 + K)
    for trial in range(30):
        G = rng.normal(size=(m, K)) + rng.normal() * 0.5
        if trial % 3 == 0:
            G = np.round(G, 1)  # ties and degenerate pivots
        cols = rng.permutation(K).astype(np.int64)
        T, basis = np.empty((m + 1, K + m + 1)), np.empty(m, np.int64)
        lam, q = np.empty(m), np.empty(K)
        assert matrix_game.solve_game(G, cols, K, T, basis, lam, q)
        v = _highs_value(G)
        Gc = G[:, cols]
        assert abs(lam.sum() - 1) < 1e-12 and abs(q.sum() - 1) < 1e-12
        assert (lam >= 0).all() and (q >= 0).all()
        # lambda guarantees at least v, q holds every wrench to at most v: both strategies are optimal
        assert (lam @ Gc).min() == pytest.approx(v, abs=1e-9)
        assert (Gc @ q).max() == pytest.approx(v, abs=1e-9)


def test_kernel_files_calling_each_other_share_a_cache_group():
    """numba's cache does not track callees in other files: every kernel file that imports another
    kernel file is in one of jit.KERNEL_GROUPS with it, so that an edit of either flushes both."""
    import ast
    from pathlib import Path

    root = Path(jit.__file__).parent
    kernels = set(jit._KERNEL_FILES)
    for name in kernels:
        tree = ast.parse((root / name).read_text())
        here = Path(name).parent
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = here
                for _ in range(node.level - 1):
                    base = base.parent
                targets = [(base / (node.module or "").replace(".", "/")).as_posix() + ".py"]
                targets += [(base / (node.module or "").replace(".", "/") / a.name).as_posix().lstrip("./") + ".py"
                            for a in node.names]
                for t in targets:
                    t = t.lstrip("./")
                    if t in kernels and t != name:
                        assert any(name in g and t in g for g in jit.KERNEL_GROUPS), (name, t)


def test_changed_group_flushes_every_cached_function_once(monkeypatch, tmp_path):
    monkeypatch.setenv("REACH_ICR_CACHE_DIR", str(tmp_path))
    group = jit.KERNEL_GROUPS[0]
    flushed = []
    dispatchers = jit._group_dispatchers(group)
    assert {d.py_func.__name__ for d in dispatchers} >= {"grow_convex", "classify", "solve_game"}
    for d in dispatchers:
        monkeypatch.setattr(d._cache, "flush", lambda name=d.py_func.__name__: flushed.append(name))
    prefix, stamp = jit._group_stamp(group)
    old = stamp.parent / f"{prefix}0000.ok"
    old.parent.mkdir(parents=True)
    old.write_text("")
    assert not jit._groups_ready()
    assert jit._flush_changed_groups() == [stamp]
    assert sorted(flushed) == sorted(d.py_func.__name__ for d in dispatchers)
    assert not old.exists()  # returning to those sources later must flush again
    stamp.write_text("")  # as warm_up writes it once compiled
    assert jit._groups_ready()
    flushed.clear()
    assert jit._flush_changed_groups() == [] and not flushed
