"""Extension of ICRs: paper method (audited, not asserted sound) and certified method (sound)."""

from __future__ import annotations

import numpy as np
import pytest

from reach_icr.errors import InvalidParameterError, ReachICRError, UncertifiedRegionsError
from reach_icr.geometry.closure import grasp_quality
from reach_icr.geometry.objects import get_object
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr.extension import ExtensionResult, extend_icr
from reach_icr.icr.extension.cones import _cone
from reach_icr.icr.extension.gauge import _gauge_simplex, _gauge_simplex_numpy, _lp_relint
from reach_icr.icr.regions import audit_regions, compute_icr, random_grasp


@pytest.fixture(scope="module")
def planar():
    return {name: primitive_wrenches(get_object(name), mu=0.45, n_edges=6) for name in ("ellipse", "polar")}


@pytest.fixture(scope="module")
def box():
    return primitive_wrenches(get_object("parallelepiped"), mu=0.2, n_edges=6, n_layers=3)


@pytest.fixture(scope="module")
def bottle():
    return primitive_wrenches(get_object("bottle"), mu=0.6, n_edges=6, n_layers=3)


def _contains(ext, icr):
    return all(np.isin(a, b).all() for a, b in zip(icr.regions, ext.regions))


def _exhaustive_min_quality(ws, regions):
    """Independent brute force: the smallest Q over every placement."""
    grid = np.indices([len(r) for r in regions]).reshape(len(regions), -1).T
    combos = np.column_stack([np.asarray(r)[grid[:, i]] for i, r in enumerate(regions)])
    return min(grasp_quality(ws.of(c)) for c in combos)


# --- cones ----------------------------------------------------------------------------------
def test_cone_kinds():
    rng = np.random.default_rng(0)
    # proper cone in 3D: positive octant generators
    c = _cone(np.eye(3))
    assert c.kind == "proper" and not c.degenerate
    inside = rng.random((50, 3)) + 0.01
    assert c.contains(inside, strict=True).all()
    assert not c.contains(-inside, strict=False).any()
    # full space: points around the origin
    f = _cone(np.vstack([np.eye(3), -np.eye(3)]))
    assert f.kind == "full" and f.contains(rng.normal(size=(20, 3)), strict=False).all()
    # degenerate: a planar sector in 3D
    d = _cone(np.array([[1.0, 0, 0], [1.0, 1.0, 0]]))
    assert d.degenerate and d.kind == "proper"
    assert d.contains(np.array([[1.0, 0.5, 0]]), strict=True).all()
    assert not d.contains(np.array([[1.0, 0.5, 0.1]]), strict=False).any()
    assert not d.contains(np.array([[1.0, -0.5, 0]]), strict=False).any()
    # empty
    e = _cone(np.zeros((3, 3)))
    assert e.kind == "empty" and not e.contains(np.ones((1, 3)), strict=True).any()


def test_cone_matches_lp_membership():
    """Qhull cone (gnomonic section, 6D) against an LP decision of membership."""
    from scipy.optimize import linprog

    rng = np.random.default_rng(3)
    G = rng.normal(size=(30, 6)) + np.array([3, 0, 0, 0, 0, 0])
    c = _cone(G)
    X = rng.normal(size=(60, 6)) + np.array([3, 0, 0, 0, 0, 0])
    got = c.contains(X, strict=False)
    for x, g in zip(X, got):
        res = linprog(np.zeros(len(G)), A_eq=G.T, b_eq=x, bounds=[(0, None)] * len(G), method="highs")
        assert (res.status == 0) == bool(g)


def test_lp_relint_against_direct():
    # S = CH of a cube around the origin; candidate wrenches far away on +x: -x combos far on -x
    V = np.array([[s1, s2, s3] for s1 in (-1, 1) for s2 in (-1, 1) for s3 in (-1, 1)], float)
    near = np.array([[[0.5, 0, 0], [0.2, 0.1, 0]]])  # -x inside the cube
    far = np.array([[[3.0, 0, 0], [2.5, 0.1, 0]]])  # every combination outside
    out = _lp_relint(np.vstack([near, far]), V, hull=True, tol=1e-9)
    assert out.tolist() == [True, False]


# --- API ------------------------------------------------------------------------------------
def test_gauge_simplex_bounds_against_highs():
    """The batched simplex's certified value and dual bound bracket HiGHS's gauge optimum: the
    one the extension calls (compiled when the kernels run) and the numpy reference, each."""
    from kernel_cases import gauge_lp_value

    rng = np.random.default_rng(3)
    w, m, k = 6, 5, 40
    V = rng.normal(size=(k, w))
    V -= V.mean(axis=0)  # the origin inside CH(V)
    Wc = rng.normal(size=(25, m, w)) * rng.uniform(0.1, 2.0, size=(25, 1, 1))
    for g, lb in (_gauge_simplex(Wc, V), _gauge_simplex_numpy(Wc, V)):
        for b in range(len(Wc)):
            f = gauge_lp_value(Wc[b], V)
            assert lb[b] <= f + 1e-9 and g[b] >= f - 1e-9
            assert np.isfinite(g[b]) and abs(g[b] - lb[b]) < 1e-7  # converged on these small problems


def test_bad_input(planar):
    ws = planar["ellipse"]
    icr = compute_icr(ws, random_grasp(ws, 3, seed=1), test="vertex")
    with pytest.raises(InvalidParameterError, match="unknown extension method"):
        extend_icr(icr, method="magic")
    with pytest.raises(InvalidParameterError, match="criterion"):
        extend_icr(icr, criterion="best")
    with pytest.raises(InvalidParameterError, match="shape"):
        extend_icr(icr, candidate_mask=np.ones((2, 5), bool))
    with pytest.raises(ReachICRError):
        extend_icr("not a result")
    paper_icr = compute_icr(ws, icr.grasp, test="paper")
    with pytest.raises(UncertifiedRegionsError, match="vertex"):
        extend_icr(paper_icr, method="certified")


def test_result_shape(planar):
    ws = planar["polar"]
    icr = compute_icr(ws, random_grasp(ws, 3, seed=2), test="convex")
    ext = extend_icr(icr, method="certified")
    assert isinstance(ext, ExtensionResult) and ext.initial is icr
    d = ext.to_dict()
    assert set(d) == {"method", "regions", "volume", "timing_s"}
    assert d["volume"] == ext.volume == int(np.prod(ext.sizes))
    assert "extension" in ext.timing_s
    assert all((np.diff(r) > 0).all() for r in ext.regions)
    assert ext.threshold == pytest.approx(icr.threshold)
    assert extend_icr(icr, method="certified", criterion="fc").threshold == 0.0


# --- certified: soundness -------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ellipse", "polar"])
@pytest.mark.parametrize("fingers", [2, 3])
@pytest.mark.parametrize("criterion", ["quality", "fc"])
@pytest.mark.parametrize("grasp_space", [True, False], ids=["box", "cones"])
def test_certified_planar_exhaustive(planar, name, fingers, criterion, grasp_space):
    ws = planar[name]
    for seed in range(3):
        icr = compute_icr(ws, random_grasp(ws, fingers, seed=seed), test="convex")
        ext = extend_icr(icr, method="certified", criterion=criterion, grasp_space=grasp_space)
        assert ext.details["variant"] == "grasp_space" if grasp_space else ext.details["variant"] != "grasp_space"
        assert _contains(ext, icr)
        assert ext.volume >= icr.volume
        a = ext.audit(exhaustive_limit=20000)
        assert a.exhaustive and a.sound, (seed, a.counterexamples)
        if ext.volume <= 400:  # independent brute force on small sets
            q = _exhaustive_min_quality(ws, ext.regions)
            assert q >= ext.threshold * (1 - 1e-9) and q > 0


@pytest.mark.parametrize("name", ["ellipse", "polar"])
def test_certified_planar_four_fingers(planar, name):
    ws = planar[name]
    icr = compute_icr(ws, random_grasp(ws, 4, seed=5), test="vertex")
    ext = extend_icr(icr, method="certified", criterion="fc")
    assert _contains(ext, icr) and ext.volume >= icr.volume
    a = ext.audit(samples=1500, seed=1)
    assert a.sound, a.counterexamples


@pytest.mark.parametrize("fingers", [3, 4])
def test_certified_planar_box_dominates_cone_variant(planar, fingers):
    """On a contour every certified result is a valid box containing the initial one, so the
    grasp-space variant (the largest such box) is at least as large as the cone/exhaustive one."""
    ws = planar["polar"]
    for seed in range(3):
        icr = compute_icr(ws, random_grasp(ws, fingers, seed=seed), test="vertex")
        box_ext = extend_icr(icr, method="certified")
        cone_ext = extend_icr(icr, method="certified", grasp_space=False)
        assert box_ext.volume >= cone_ext.volume
        assert _contains(box_ext, icr) and box_ext.audit(samples=400, seed=seed).sound


def test_certified_grows_in_2d(planar):
    """On the planar benchmarks the certified method gains on average (a real extension)."""
    ws = planar["polar"]
    gains = []
    for seed in range(4):
        icr = compute_icr(ws, random_grasp(ws, 3, seed=seed), test="convex")
        gains.append(extend_icr(icr, method="certified", criterion="fc").volume / icr.volume)
    assert np.mean(gains) > 1.5


@pytest.mark.parametrize("which", ["box", "bottle"])
def test_certified_3d_audit(which, box, bottle):
    ws = box if which == "box" else bottle
    for seed in range(2):
        icr = compute_icr(ws, random_grasp(ws, 3, seed=seed), test="vertex")
        ext = extend_icr(icr, method="certified")
        assert _contains(ext, icr)
        a = ext.audit(samples=60, seed=seed)
        assert a.sound, a.counterexamples


def test_certified_respects_candidate_mask(planar):
    ws = planar["ellipse"]
    N = ws.obj.n_points
    g = random_grasp(ws, 3, seed=4)
    mask = np.zeros((3, N), bool)
    rng = np.random.default_rng(0)
    for i in range(3):  # keep a random half of the points, plus the initial contact
        mask[i] = rng.random(N) < 0.6
        mask[i, g[i]] = True
    icr = compute_icr(ws, g, test="convex", candidate_mask=mask)
    for method, base in (("certified", icr), ("paper", compute_icr(ws, g, test="paper", candidate_mask=mask))):
        ext = extend_icr(base, method=method, candidate_mask=mask)
        for i, reg in enumerate(ext.regions):
            assert mask[i, reg].all(), method
    with pytest.raises(InvalidParameterError, match="candidate mask"):
        extend_icr(compute_icr(ws, g, test="convex"), candidate_mask=np.zeros((3, N), bool))
    with pytest.raises(InvalidParameterError, match="candidate mask"):
        extend_icr(icr, candidate_mask=mask, grasp_space=True)
    with pytest.raises(InvalidParameterError, match="grasp_space"):
        extend_icr(icr, grasp_space="yes")


# --- paper method: contains the initial regions, audited (not asserted sound) ---------------
@pytest.mark.parametrize("name", ["ellipse", "polar"])
def test_paper_method_planar(planar, name):
    ws = planar[name]
    fc = []
    for fingers in (2, 3, 4):
        icr = compute_icr(ws, random_grasp(ws, fingers, seed=fingers), test="paper")
        ext = extend_icr(icr, method="paper")
        assert ext.method == "paper" and _contains(ext, icr)
        assert len(ext.details["case"]) == fingers
        a = ext.audit(samples=400, seed=0)
        assert 0.0 <= a.fc_fraction <= 1.0
        fc.append(a.fc_fraction)
    # measured, not asserted sound: the method is heuristic; it must still give mostly FC grasps
    assert np.mean(fc) > 0.3


def test_paper_method_3d(box):
    icr = compute_icr(box, random_grasp(box, 3, seed=2), test="paper")
    ext = extend_icr(icr, method="paper")
    assert _contains(ext, icr)
    assert all(level in (1, 2, 3) for level in ext.details["m_level"])
    a = audit_regions(box, ext.regions, 0.0, samples=40, seed=0)
    assert 0.0 <= a.fc_fraction <= 1.0


@pytest.mark.slow
@pytest.mark.parametrize("fingers", [3, 4])
def test_certified_3d_many(box, bottle, fingers):
    for ws in (box, bottle):
        for seed in range(6):
            icr = compute_icr(ws, random_grasp(ws, fingers, seed=seed), test="convex")
            ext = extend_icr(icr, method="certified")
            assert _contains(ext, icr) and ext.audit(samples=200, seed=seed).sound


@pytest.mark.slow
def test_certified_planar_many(planar):
    for ws in planar.values():
        for fingers in (2, 3, 4):
            for seed in range(10):
                icr = compute_icr(ws, random_grasp(ws, fingers, seed=seed), test="convex")
                for crit in ("quality", "fc"):
                    ext = extend_icr(icr, method="certified", criterion=crit)
                    assert ext.audit(samples=2000, seed=seed, exhaustive_limit=5000).sound


def test_table2_bench_smoke():
    """``bench table2`` on one box grasp: every row present, extensions contain their start,
    certified audits at 100%, the goal table is printed."""
    from reach_icr.bench.table2 import run_table2

    out, md = run_table2(trials=1, seed=3, objects=(("parallelepiped", 0.2),), fingers=(3,), audit_samples=20,
                         progress=None)
    rows = out["cells"][0]["rows"]
    assert set(rows) == {"initial/paper", "initial/vertex", "initial/convex", "extended/paper (from paper)",
                         "extended/paper (from vertex)", "extended/certified (from convex)"}
    for key, r in rows.items():
        if key.startswith("extended/"):
            assert r["median_ratio"] >= 1.0
        else:
            assert r["median_hull_s"] + r["median_growth_s"] <= r["median_s"] * (1 + 1e-9)
    assert rows["extended/certified (from convex)"]["audit_quality"] == 1.0
    assert "goal: >= 90%" in md and "| parallelepiped | 3 |" in md
