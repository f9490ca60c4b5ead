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
