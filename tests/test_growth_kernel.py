"""The compiled growth kernel returns the numpy reference's regions, point for point."""

import numpy as np
import pytest
from kernel_cases import CELLS, PLANAR

from reach_icr import jit
from reach_icr.geometry.objects import get_object
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr import regions

pytest.importorskip("numba", reason="numba not installed: the numpy reference is the only path")


def _same(ws, grasp, test, alpha=0.5, mask=None):
    jit.warm_up()
    assert jit.numba_enabled()
    fast = regions.compute_icr(ws, grasp, alpha=alpha, test=test, candidate_mask=mask)
    with jit.reference_only():
        assert not jit.numba_enabled()
        ref = regions.compute_icr(ws, grasp, alpha=alpha, test=test, candidate_mask=mask)
    assert len(fast.regions) == len(ref.regions)
    for a, b in zip(fast.regions, ref.regions):
        assert np.array_equal(a, b)
    assert fast.tests_run == ref.tests_run
    return fast


def _check_cell(name, mu, n, trials, test, normal_ray=True, layers=1):
    ws = primitive_wrenches(get_object(name), mu=mu, n_layers=layers, normal_ray=normal_ray)
    sizes = []
    for seed in range(trials):
        sizes.append(sum(_same(ws, regions.random_grasp(ws, n, seed=seed), test).sizes))
    assert max(sizes) > n  # the regions grew beyond the seeds: the comparison is not vacuous


@pytest.mark.parametrize("test", ["vertex", "paper"])
@pytest.mark.parametrize("name,mu,n", CELLS)
def test_kernel_matches_reference_on_the_benchmark_cells(name, mu, n, test):
    _check_cell(name, mu, n, 20, test)


@pytest.mark.slow
@pytest.mark.parametrize("test", ["vertex", "paper"])
@pytest.mark.parametrize("name,mu,n", CELLS)
def test_kernel_matches_reference_on_200_grasps_per_cell(name, mu, n, test):
    _check_cell(name, mu, n, 200, test)


def _check_planar(name, mu, n, trials, test):
    ws = primitive_wrenches(get_object(name), mu=mu)
    sizes = [sum(_same(ws, regions.random_grasp(ws, n, seed=seed), test).sizes) for seed in range(trials)]
    assert max(sizes) > n


@pytest.mark.parametrize("test", ["vertex", "paper"])
@pytest.mark.parametrize("name,mu,n", PLANAR)
def test_kernel_matches_reference_on_planar_objects(name, mu, n, test):
    _check_planar(name, mu, n, 12, test)


@pytest.mark.slow
@pytest.mark.parametrize("test", ["vertex", "paper"])
@pytest.mark.parametrize("name,mu,n", PLANAR)
def test_kernel_matches_reference_on_200_planar_grasps(name, mu, n, test):
    _check_planar(name, mu, n, 200, test)


@pytest.mark.parametrize("test", ["vertex", "paper"])
def test_kernel_matches_reference_with_other_cones_and_alphas(test):
    ws = primitive_wrenches(get_object("parallelepiped"), mu=0.2, n_layers=3)  # 18 wrenches, coplanar sets
    for seed in range(4):
        _same(ws, regions.random_grasp(ws, 3, seed=seed), test)
    ws = primitive_wrenches(get_object("sphere"), mu=0.5)
    for seed, alpha in enumerate((0.05, 0.3, 0.9, 1.0)):
        _same(ws, regions.random_grasp(ws, 3, seed=seed), test, alpha=alpha)


@pytest.mark.parametrize("test", ["vertex", "paper"])
def test_kernel_matches_reference_with_candidate_masks(test):
    ws = primitive_wrenches(get_object("bottle"), mu=0.6)
    rng = np.random.default_rng(3)
    for seed in range(6):
        g = regions.random_grasp(ws, 3, seed=seed)
        mask = rng.random((3, ws.obj.n_points)) < 0.7
        mask[np.arange(3), g] = True
        res = _same(ws, g, test, mask=mask)
        for i, reg in enumerate(res.regions):
            assert mask[i, reg].all()


def test_one_kernel_signature_whichever_path_built_the_hull():
    """compute_icr passes the grasp and the hull's arrays to the kernel unconverted: a hull built by
    either path (numpy while the kernels compile in the background) must match the one signature
    compiled, or a call would wait for numba's compiler."""
    from reach_icr.geometry.closure import grasp_hull
    from reach_icr.icr import growth_kernel

    jit.warm_up()
    ws = primitive_wrenches(get_object("bottle"), mu=0.6, normal_ray=True)
    g = regions.random_grasp(ws, 3, seed=1)
    mask = np.ones((3, ws.obj.n_points), bool)
    for test in ("vertex", "paper"):
        fast = regions.compute_icr(ws, g, test=test)
        regions.compute_icr(ws, g, test=test, candidate_mask=mask)
        with jit.reference_only():
            hull = grasp_hull(ws.of(g), regions._owners(3, ws.n_per_point))
        r = 0.5 * hull.quality * (1 - regions.defaults.QUALITY_RTOL)
        grown, tests = regions._grow_compiled(ws, ws.obj.check_indices(g), hull, r, test, None)
        assert all(np.array_equal(a, b) for a, b in zip(grown, fast.regions)) and tests == fast.tests_run
    assert len(growth_kernel.grow.signatures) == 1


def test_reference_only_switch_restores_the_kernel():
    jit.warm_up()
    before = jit.numba_enabled()
    with jit.reference_only():
        assert not jit.numba_enabled()
        with jit.reference_only(False):
            assert jit.numba_enabled() == before
    assert jit.numba_enabled() == before


def test_bench_icr_rows_carry_the_stage_split_and_the_peer_figures():
    from reach_icr.bench.icr import PEER, bench_icr, format_rows

    jit.warm_up()
    rows = bench_icr(trials=2, cells=("box-3f",), tests=("vertex", "paper"), progress=None)
    assert [r["test"] for r in rows] == ["vertex", "paper"]
    ws = primitive_wrenches(get_object("parallelepiped"), mu=0.2, normal_ray=True)
    sizes = [regions.compute_icr(ws, regions.random_grasp(ws, 3, seed=k)).sizes for k in range(2)]
    v = rows[0]
    assert v["mean_sizes"] == [float(x) for x in np.mean(sizes, axis=0)]
    assert v["compiled"] and 0 < v["qhull_s"] <= v["hull_s"] and v["growth_s"] > 0
    assert v["peer_total_s"] == PEER["box-3f"][0] and rows[1]["peer_total_s"] is None
    assert v["reference_total_s"] > 0
    assert v["same_as_reference"] == 2 and rows[1]["same_as_reference"] == 2  # kernel == numpy, per grasp
    assert "| box-3f | vertex |" in format_rows(rows)
