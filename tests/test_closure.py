from itertools import combinations

import numpy as np
import pytest

from reach_icr.geometry import closure, hull_builds, objects
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr import regions


def brute_force_quality(W):
    """Independent Q for 3D wrench sets: enumerate every triple's plane, keep supporting ones."""
    best = np.inf
    for i, j, k in combinations(range(len(W)), 3):
        n = np.cross(W[j] - W[i], W[k] - W[i])
        if np.linalg.norm(n) < 1e-12:
            continue
        n /= np.linalg.norm(n)
        s = (W - W[i]) @ n
        if (s <= 1e-12).all():
            best = min(best, W[i] @ n)
        elif (s >= -1e-12).all():
            best = min(best, -W[i] @ n)
    return best


def test_quality_matches_brute_force_facets_in_2d(rng):
    ws = primitive_wrenches(objects.polar(), mu=0.45, n_edges=4)
    checked = 0
    for _ in range(60):
        g = rng.choice(129, size=3, replace=False)
        W = ws.of(g)
        q = closure.grasp_quality(W)
        assert q == pytest.approx(brute_force_quality(W), abs=1e-9)
        checked += q > 0
    assert checked > 5  # some of them were force closure


def test_circle_two_fingers_known_answer():
    # chord between the contacts must lie strictly inside both friction cones
    obj = objects.circle(64)
    mu = 0.45
    ws = primitive_wrenches(obj, mu=mu, n_edges=6)
    for j in range(1, 64):
        chord_angle = abs(np.pi - 2 * np.pi * j / 64) / 2  # angle between chord and each normal
        fc = closure.grasp_hull(ws.of([0, j])).force_closure
        assert fc == (chord_angle < np.arctan(mu) - 1e-9), j


def test_frictionless_contacts_on_a_circle_cannot_resist_torque():
    ws = primitive_wrenches(objects.circle(60), mu=0.0)
    h = closure.grasp_hull(ws.of([0, 15, 30, 45]))
    assert not h.force_closure and "span only 2" in h.reason


def test_two_fingers_on_a_sphere_are_never_force_closure(rng):
    ws = primitive_wrenches(objects.sphere(), mu=1.0)
    qs = [closure.grasp_quality(ws.of(rng.choice(642, 2, replace=False))) for _ in range(20)]
    assert max(qs) <= 1e-9


def test_degenerate_input_is_a_reason_not_a_crash():
    h = closure.grasp_hull(np.ones((3, 6)))
    assert not h.force_closure and h.quality == 0 and "cannot enclose" in h.reason
    h = closure.grasp_hull(np.full((10, 3), np.nan))
    assert not h.force_closure and "NaN" in h.reason


@pytest.mark.parametrize("name,mu,n", [("ellipse", 0.45, 3), ("bottle", 0.6, 4), ("parallelepiped", 0.2, 3)])
def test_hull_and_lp_force_closure_agree(name, mu, n, rng):
    ws = primitive_wrenches(objects.get_object(name), mu=mu)
    G = [rng.choice(ws.obj.n_points, n, replace=False) for _ in range(150)]
    q = np.array([closure.grasp_quality(ws.of(g)) for g in G])
    fc_lp, _ = closure.lp_force_closure(np.stack([ws.of(g) for g in G]))
    clear = np.abs(q) > 1e-7
    assert np.array_equal((q > 0)[clear], fc_lp[clear])
    assert 0 < fc_lp.sum() < len(G)  # both outcomes were exercised


def test_random_grasp_is_reproducible_and_force_closure():
    ws = primitive_wrenches(objects.bottle(), mu=0.6)
    a = regions.random_grasp(ws, 4, seed=7)
    b = regions.random_grasp(ws, 4, seed=7)
    assert np.array_equal(a, b)
    assert closure.grasp_quality(ws.of(a)) > 0


def _planes(eq):
    return {tuple(r) for r in np.round(eq, 7)}


@pytest.mark.parametrize("name, mu, n_fingers", [("parallelepiped", 0.2, 3), ("parallelepiped", 0.2, 4),
                                                 ("bottle", 0.6, 4)])
def test_unmerged_hull_matches_qhull_default(name, mu, n_fingers):
    """The verified unmerged build has the default build's vertices and facet planes."""
    from scipy.spatial import ConvexHull

    ws = primitive_wrenches(objects.get_object(name), mu=mu, n_edges=6, n_layers=3)
    for k in range(12):
        W = ws.of(regions.random_grasp(ws, n_fingers, seed=k))
        fast, ref = closure.convex_hull(W), ConvexHull(W)
        assert np.array_equal(np.sort(fast.vertices), np.sort(ref.vertices))
        assert _planes(fast.equations) == _planes(ref.equations)


def test_qhull_refusals_of_the_unmerged_build_are_answered_by_the_raised_roundoff_build():
    """Box grasps whose wrenches Qhull's plain unmerged build refuses (coplanar contacts: a
    "concave" ridge of 1e-14) are built unmerged with a raised roundoff, and the checked result
    has the merged build's facet planes, vertices and quality."""
    from scipy.spatial import ConvexHull, QhullError

    ws = primitive_wrenches(objects.parallelepiped(), mu=0.2, n_edges=6, n_layers=3)
    refused = 0
    for k in range(8):
        W = ws.of(regions.random_grasp(ws, 3, seed=k))
        try:
            ConvexHull(W, qhull_options="Q0")
            continue
        except QhullError:
            refused += 1
        builds = list(hull_builds._unmerged_builds(W))
        assert len(builds) == 2 and builds[0][0] is None and builds[1][0] is not None
        ref = ConvexHull(W)
        assert _planes(closure.convex_hull(W).equations) == _planes(ref.equations)
        h = closure.grasp_hull(W, np.repeat(np.arange(3), ws.n_per_point))
        assert _planes(np.c_[h.normals, -h.offsets]) == _planes(ref.equations)
        assert np.array_equal(h.vertices, np.sort(ref.vertices))
        assert h.quality == pytest.approx(-ref.equations[:, -1].max(), rel=1e-9)
    assert refused >= 2  # seeds 2, 4, 5 and 7


def test_unmerged_hull_never_lists_a_point_inside_a_face():
    """On the box, the unmerged build can list non-extreme wrenches as vertices; the check
    catches it and the result matches the default build."""
    from scipy.spatial import ConvexHull

    ws = primitive_wrenches(objects.parallelepiped(), mu=0.2, n_edges=6, n_layers=3)
    trapped = 0
    for k in range(12):
        W = ws.of(regions.random_grasp(ws, 4, seed=k))
        try:
            unmerged = ConvexHull(W, qhull_options="Q0")
        except Exception:
            continue
        ref = ConvexHull(W)
        if len(unmerged.vertices) > len(ref.vertices):
            trapped += 1
            assert np.array_equal(np.sort(closure.convex_hull(W).vertices), np.sort(ref.vertices))
    assert trapped >= 1  # seed 10 is one such grasp


def _hull_sets():
    """Grasp wrench sets of every kind the hull meets: 3D (7 and 18 wrenches per contact, coplanar
    box faces), planar, random, degenerate."""
    rng = np.random.default_rng(7)
    cases = [("parallelepiped", 0.2, 3, {"normal_ray": True}), ("parallelepiped", 0.2, 4, {"n_layers": 3}),
             ("bottle", 0.6, 4, {"normal_ray": True}), ("ellipse", 0.45, 3, {}), ("polar", 0.45, 2, {})]
    for name, mu, n, kw in cases:
        ws = primitive_wrenches(objects.get_object(name), mu=mu, **kw)
        for _ in range(10):
            g = rng.choice(ws.obj.n_points, n, replace=False)
            yield ws.of(g), np.repeat(np.arange(n), ws.n_per_point)
    yield rng.normal(size=(30, 6)), None
    yield np.ones((8, 6)), None  # rank 1
    yield np.c_[rng.normal(size=(20, 5)), np.zeros(20)], None  # flat in 6D


def test_compiled_hull_bookkeeping_matches_the_numpy_reference():
    pytest.importorskip("numba")
    from reach_icr import jit

    jit.warm_up()
    for W, owner in _hull_sets():
        fast = closure.grasp_hull(W, owner)
        with jit.reference_only():
            ref = closure.grasp_hull(W, owner)
            q_ref = closure.grasp_quality(W)
        assert (fast.force_closure, fast.reason, fast.quality) == (ref.force_closure, ref.reason, ref.quality)
        assert np.array_equal(fast.normals, ref.normals) and np.array_equal(fast.offsets, ref.offsets)
        assert np.array_equal(fast.incidence, ref.incidence) and np.array_equal(fast.vertices, ref.vertices)
        assert closure.grasp_quality(W) == q_ref


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_wrench_is_a_reason_on_both_paths(bad):
    """The compiled path has no finiteness check before Qhull (scipy refuses NaN, Qhull inf, and the
    kernel's scale is NaN for either): both paths give the same reason, for every wrench dimension."""
    pytest.importorskip("numba")
    from reach_icr import jit

    jit.warm_up()
    for W, owner in _hull_sets():
        W = np.array(W, float)
        W[len(W) // 2, 1] = bad
        fast = closure.grasp_hull(W, owner)
        with jit.reference_only():
            ref = closure.grasp_hull(W, owner)
        assert not fast.force_closure and fast.reason == ref.reason == "wrenches contain NaN or infinity"


def test_qhull_facets_are_scipy_convexhull_s():
    """The direct Qhull call (no area/volume pass) returns ConvexHull's facets, both builds."""
    from scipy.spatial import ConvexHull, QhullError

    for W, _ in _hull_sets():
        W = np.asarray(W, float)
        for opt in ("Q0", "Qx" if W.shape[1] >= 5 else ""):
            try:
                ref = ConvexHull(W, qhull_options=opt or None)
            except QhullError:
                with pytest.raises(QhullError):
                    hull_builds._qhull_facets(W, opt)
                continue
            simplices, neighbors, equations = hull_builds._qhull_facets(W, opt)
            assert np.array_equal(simplices, ref.simplices) and np.array_equal(neighbors, ref.neighbors)
            assert np.array_equal(equations, ref.equations)


def test_grasp_hull_reports_its_qhull_time_and_degenerate_reasons():
    ws = primitive_wrenches(objects.parallelepiped(), mu=0.2, normal_ray=True)
    h = closure.grasp_hull(ws.of(regions.random_grasp(ws, 3, seed=0)))
    assert h.force_closure and h.qhull_s > 0
    flat = closure.grasp_hull(np.c_[np.random.default_rng(0).normal(size=(20, 5)), np.zeros(20)])
    assert not flat.force_closure and "span only 5 of 6" in flat.reason
