"""The ``paper`` method's cone inputs without the wrenches that others at the same point generate
(``paper._InnerForces``): each dropped wrench is a positive combination of the kept ones of its
point (NNLS), the slots' tangential coordinates are those of the wrench set's forces, and the
cones' generators and the extension's regions equal those built from the whole ``M_i``."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from reach_icr.geometry.objects import get_object
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr.extension import extend_icr, paper
from reach_icr.icr.extension.cones import _cone
from reach_icr.icr.extension.planes import _finger_planes
from reach_icr.icr.regions import compute_icr, random_grasp

_SETS = {
    "box": ("parallelepiped", 0.2, 6, 3, False),
    "bottle": ("bottle", 0.6, 6, 3, False),
    "bottle-ray": ("bottle", 0.6, 5, 2, True),
}


@pytest.fixture(scope="module")
def sets():
    out = {k: primitive_wrenches(get_object(o), mu=mu, n_edges=ne, n_layers=nl, normal_ray=nr)
           for k, (o, mu, ne, nl, nr) in _SETS.items()}
    out["ellipse"] = primitive_wrenches(get_object("ellipse"), mu=0.45, n_edges=6)
    return out


@pytest.mark.parametrize("key", list(_SETS))
def test_slot_coordinates_are_the_forces(sets, key):
    ws = sets[key]
    inner = paper._InnerForces.of(ws)
    n_in = -ws.obj.normals
    t1 = ws.obj.tangents
    t2 = np.cross(ws.obj.normals, t1)
    F = ws.forces
    along = np.einsum("pmd,pd->pm", F, n_in)
    c = np.stack([np.einsum("pmd,pd->pm", F, t1), np.einsum("pmd,pd->pm", F, t2)], axis=2) / along[..., None]
    assert np.abs(c - inner.c[None]).max() < 1e-12


def test_no_layout_for_planar_sets(sets):
    assert paper._InnerForces.of(sets["ellipse"]) is None


@pytest.mark.parametrize("key", list(_SETS))
def test_dropped_wrenches_lie_in_the_kept_cone(sets, key):
    ws = sets[key]
    inner = paper._InnerForces.of(ws)
    rng = np.random.default_rng(1)
    pts = rng.choice(ws.obj.n_points, 80, replace=False)
    W = ws.wrenches[pts]
    sel = rng.random(W.shape[:2]) < 0.7
    sel[:10] = True  # whole cones
    drop = inner.redundant(sel)
    assert not (drop & ~sel).any()
    dropped = 0
    for p in range(len(pts)):
        K = W[p][sel[p] & ~drop[p]]
        for w in W[p][drop[p]]:
            _, res = nnls(K.T, w)
            assert res <= 1e-9 * np.linalg.norm(w)
            dropped += 1
    assert dropped > 100
    # every slot left is extreme among the point's selected forces: none is a combination of the rest
    kept = sel[0] & ~drop[0]
    K = W[0][kept]
    for t in range(len(K)):
        _, res = nnls(np.delete(K, t, axis=0).T, K[t])
        assert res > 1e-6


@pytest.mark.parametrize("key", ["box", "bottle"])
def test_initial_cones_same_generators(sets, key):
    ws = sets[key]
    inner = paper._InnerForces.of(ws)
    for seed in range(3):
        icr = compute_icr(ws, random_grasp(ws, 3, seed=seed), alpha=0.5, test="paper")
        for i, reg in enumerate(icr.regions):
            fp = _finger_planes(icr.hull, i)
            W = ws.wrenches[np.asarray(reg)]
            (M0, l0), (M1, l1) = paper._m_set(W, fp, icr.threshold), paper._m_set(W, fp, icr.threshold, inner=inner)
            assert l0 == l1 and len(M1) <= len(M0)
            if len(M0):
                c0, c1 = _cone(M0), _cone(M1)
                assert c0.kind == c1.kind and np.array_equal(c0.gens, c1.gens)


_CELLS = [("bottle", 3, "paper", range(4)), ("bottle", 3, "vertex", range(2)), ("box", 3, "paper", range(4)),
          ("box", 4, "paper", range(2)), ("bottle-ray", 3, "paper", range(2)), ("ellipse", 3, "paper", range(2))]


@pytest.mark.parametrize(("key", "fingers", "start", "seeds"), _CELLS)
def test_paper_regions_same_as_whole_input(sets, monkeypatch, key, fingers, start, seeds):
    ws = sets[key]
    for seed in seeds:
        icr = compute_icr(ws, random_grasp(ws, fingers, seed=seed), alpha=0.5, test=start)
        monkeypatch.setattr(paper, "_DROP_INNER", False)
        ref = extend_icr(icr, method="paper")
        monkeypatch.setattr(paper, "_DROP_INNER", True)
        ext = extend_icr(icr, method="paper")
        assert all(np.array_equal(a, b) for a, b in zip(ref.regions, ext.regions))
        assert ref.details == ext.details
