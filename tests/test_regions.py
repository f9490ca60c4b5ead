import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order

from reach_icr import errors
from reach_icr.geometry import closure, objects
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr import regions

CASES = [  # object, mu, fingers, layers
    ("ellipse", 0.45, 2, 1),
    ("ellipse", 0.45, 3, 1),
    ("polar", 0.45, 3, 1),
    ("polar", 0.45, 4, 1),
    ("parallelepiped", 0.2, 3, 1),
    ("bottle", 0.6, 4, 1),
    ("sphere", 0.5, 3, 1),
    ("parallelepiped", 0.2, 3, 3),
]


def reference_regions(ws, grasp, alpha, test):
    """Independent, loop-based Algorithm 1: accept per point by plain loops, then the connected
    component of the accepted points containing the seed (scipy's BFS)."""
    obj = ws.obj
    n, m = len(grasp), ws.n_per_point
    W = ws.of(grasp)
    hull = closure.grasp_hull(W, np.repeat(np.arange(n), m))
    r = alpha * hull.quality
    tol = 1e-9 * max(1.0, np.abs(W).max())
    out = []
    for i in range(n):
        mine = range(i * m, (i + 1) * m)
        on = [[abs(hull.normals[k] @ W[j] - hull.offsets[k]) <= tol for k in range(hull.n_facets)] for j in mine]
        touching = [k for k in range(hull.n_facets) if any(on[jj][k] for jj in range(m))]
        verts = [j for j in hull.vertices if j in mine]
        ok = np.zeros(obj.n_points, bool)
        for p in range(obj.n_points):
            Wp = ws.wrenches[p]
            if test == "paper":
                ok[p] = all(any(hull.normals[k] @ w >= r for w in Wp) for k in touching)
            else:
                good = True
                for v in verts:
                    facets = [k for k in range(hull.n_facets) if on[v - i * m][k]]
                    if not any(all(hull.normals[k] @ w >= r for k in facets) for w in Wp):
                        good = False
                        break
                ok[p] = good
        rows = np.repeat(np.arange(obj.n_points), np.diff(obj.neighbor_indptr))
        keep = ok[rows] & ok[obj.neighbor_indices]
        g = csr_matrix((np.ones(keep.sum()), (rows[keep], obj.neighbor_indices[keep])), shape=(obj.n_points,) * 2)
        comp = breadth_first_order(g, int(grasp[i]), directed=False, return_predecessors=False)
        out.append(np.sort(comp))
    return out


@pytest.mark.parametrize("test", ["paper", "vertex"])
@pytest.mark.parametrize("name,mu,n", [("ellipse", 0.45, 3), ("polar", 0.45, 2), ("sphere", 0.5, 3)])
def test_growth_matches_loop_reference(name, mu, n, test):
    ws = primitive_wrenches(objects.get_object(name), mu=mu)
    for seed in range(3):
        g = regions.random_grasp(ws, n, seed=seed)
        res = regions.compute_icr(ws, g, alpha=0.5, test=test)
        ref = reference_regions(ws, g, 0.5, test)
        for a, b in zip(res.regions, ref):
            assert np.array_equal(a, b)


@pytest.mark.parametrize("test", ["vertex", "convex"])
@pytest.mark.parametrize("name,mu,n,layers", CASES)
def test_sound_tests_audit_at_100_percent(name, mu, n, layers, test):
    ws = primitive_wrenches(objects.get_object(name), mu=mu, n_layers=layers)
    trials, samples = (8, 150) if ws.obj.dim == 2 else ((4, 150) if layers == 1 else (2, 60))
    for seed in range(trials):
        res = regions.compute_icr(ws, regions.random_grasp(ws, n, seed=seed), alpha=0.5, test=test)
        a = res.audit(samples=samples, seed=seed)
        assert a.fc_fraction == 1.0 and a.quality_fraction == 1.0, (seed, a.counterexamples)
        assert a.worst_quality >= res.threshold * (1 - 1e-9)
        assert a.lp_disagreements == 0


@pytest.mark.parametrize("name,mu,n,layers", CASES)
def test_convex_regions_contain_vertex_regions(name, mu, n, layers):
    ws = primitive_wrenches(objects.get_object(name), mu=mu, n_layers=layers)
    for seed in range(3):
        g = regions.random_grasp(ws, n, seed=seed)
        v = regions.compute_icr(ws, g, test="vertex")
        c = regions.compute_icr(ws, g, test="convex")
        for gi, rv, rc in zip(g, v.regions, c.regions):
            assert np.isin(rv, rc).all()
            assert gi in rv


def test_regions_contain_the_seed_and_are_connected():
    ws = primitive_wrenches(objects.bottle(), mu=0.6)
    res = regions.compute_icr(ws, regions.random_grasp(ws, 4, seed=3))
    obj = ws.obj
    for gi, reg in zip(res.grasp, res.regions):
        assert gi in reg
        inside = np.zeros(obj.n_points, bool)
        inside[reg] = True
        rows = np.repeat(np.arange(obj.n_points), np.diff(obj.neighbor_indptr))
        keep = inside[rows] & inside[obj.neighbor_indices]
        g = csr_matrix((np.ones(keep.sum()), (rows[keep], obj.neighbor_indices[keep])), shape=(obj.n_points,) * 2)
        assert len(breadth_first_order(g, int(gi), directed=False, return_predecessors=False)) == len(reg)


def test_circle_known_answer_every_pair_satisfies_the_chord_condition():
    # two fingers on a circle are force closure iff the chord is inside both friction cones
    obj = objects.circle(64)
    mu = 0.45
    ws = primitive_wrenches(obj, mu=mu)
    ang = np.arctan2(obj.points[:, 1], obj.points[:, 0])
    for test in ("vertex", "convex", "paper"):
        res = regions.compute_icr(ws, [0, 32], alpha=1e-3, test=test)
        assert res.volume > 1
        for i in res.regions[0]:
            for j in res.regions[1]:
                d = np.angle(np.exp(1j * (ang[j] - ang[i])))
                assert abs(np.pi - abs(d)) / 2 < np.arctan(mu)


def test_circle_rotational_symmetry_known_answer():
    obj = objects.circle(64)
    ws = primitive_wrenches(obj, mu=0.45)
    base = regions.compute_icr(ws, [0, 21, 43])
    for k in (5, 17, 40):
        rot = regions.compute_icr(ws, (np.array([0, 21, 43]) + k) % 64)
        for a, b in zip(base.regions, rot.regions):
            assert np.array_equal(np.sort((a + k) % 64), b)


def _rotation(dim, a, b, c):
    if dim == 2:
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("zyx", [a, b, c]).as_matrix()


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(["ellipse", "polar", "parallelepiped"]),
    angles=st.tuples(*[st.floats(-np.pi, np.pi)] * 3),
    shift=st.tuples(*[st.floats(-5, 5)] * 3),
    scale=st.floats(0.05, 20),
    test=st.sampled_from(["paper", "vertex", "convex"]),
)
def test_regions_invariant_under_rigid_motion_and_scaling(name, angles, shift, scale, test):
    obj = objects.get_object(name)
    mu = 0.2 if obj.dim == 3 else 0.45
    ws = primitive_wrenches(obj, mu=mu)
    g = regions.random_grasp(ws, 3, seed=1)
    base = regions.compute_icr(ws, g, test=test)
    moved = obj.moved(_rotation(obj.dim, *angles), np.array(shift[: obj.dim]), scale)
    res = regions.compute_icr(primitive_wrenches(moved, mu=mu), g, test=test)
    assert res.quality == pytest.approx(base.quality, rel=1e-9)
    for a, b in zip(base.regions, res.regions):
        assert np.array_equal(a, b)


def test_candidate_mask_restricts_growth():
    ws = primitive_wrenches(objects.bottle(), mu=0.6)
    g = regions.random_grasp(ws, 4, seed=2)
    free = regions.compute_icr(ws, g)
    mask = np.ones((4, ws.obj.n_points), bool)
    # forbid every other point of region 0 except the seed
    forbidden = free.regions[0][free.regions[0] != g[0]][::2]
    mask[0, forbidden] = False
    res = regions.compute_icr(ws, g, candidate_mask=mask)
    assert not np.isin(forbidden, res.regions[0]).any()
    assert np.isin(res.regions[0], free.regions[0]).all()
    for a, b in zip(res.regions[1:], free.regions[1:]):
        assert np.array_equal(a, b)
    with pytest.raises(errors.InvalidParameterError, match="shape"):
        regions.compute_icr(ws, g, candidate_mask=mask[:2])
    mask[1, g[1]] = False
    with pytest.raises(errors.InvalidParameterError, match="not in its candidate mask"):
        regions.compute_icr(ws, g, candidate_mask=mask)


def test_bad_inputs_raise_clear_errors():
    ws = primitive_wrenches(objects.ellipse(), mu=0.45)
    with pytest.raises(errors.NotForceClosureError, match="not force closure"):
        regions.compute_icr(ws, [0, 1])
    with pytest.raises(errors.GraspIndexError, match="out of range"):
        regions.compute_icr(ws, [0, 60])
    with pytest.raises(errors.GraspIndexError, match="repeats"):
        regions.compute_icr(ws, [3, 3])
    with pytest.raises(errors.GraspIndexError, match="integers"):
        regions.compute_icr(ws, [0.5, 30])
    for alpha in (0, 1.5, float("nan")):
        with pytest.raises(errors.InvalidParameterError, match="alpha"):
            regions.compute_icr(ws, [0, 30], alpha=alpha)
    with pytest.raises(errors.InvalidParameterError, match="inclusion test"):
        regions.compute_icr(ws, [0, 30], test="magic")
    with pytest.raises(errors.NoGraspFoundError):
        regions.random_grasp(primitive_wrenches(objects.ellipse(), mu=0.0), 2, tries=50)


def test_audit_finds_counterexamples_of_an_unsound_region_set():
    # regions made by hand to be far too large: the audit must find the failures
    ws = primitive_wrenches(objects.ellipse(), mu=0.45)
    bad = [np.arange(0, 20), np.arange(20, 40)]
    a = regions.audit_regions(ws, bad, threshold=0.01)
    assert a.exhaustive and a.n_checked == 400
    assert a.quality_fraction < 1 and len(a.counterexamples) == 5
    q = [closure.grasp_quality(ws.of(list(g))) for g, _ in a.counterexamples]
    assert np.allclose(q, [c[1] for c in a.counterexamples])
    assert max(q) < 0.01


def test_a_finger_owning_no_hull_vertex_is_free_and_still_sound():
    # on the box, some 4-finger grasps have a finger whose wrenches are all inside the hull of the
    # others: the normal-cone proof then puts no constraint on it, so its region is the whole
    # (connected) surface, and placements stay sound
    ws = primitive_wrenches(objects.parallelepiped(), mu=0.2)
    for seed in range(60):
        res = regions.compute_icr(ws, regions.random_grasp(ws, 4, seed=seed), test="vertex")
        owned = np.bincount(res.hull.owner[res.hull.vertices], minlength=4)
        if owned.min() == 0:
            free = int(np.argmin(owned))
            assert res.sizes[free] == ws.obj.n_points
            a = res.audit(samples=200, seed=seed)
            assert a.quality_fraction == 1.0
            return
    pytest.skip("no grasp with a redundant finger among the seeds tried")
