"""Sphere and box tests against large meshes (:mod:`reach_icr.hand.sphere_probe`, the numpy path,
and :mod:`reach_icr.hand.mesh_bvh`, the compiled tree) against brute force over every face, FCL
away from tangency, and known answers."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import trimesh


def test_sphere_probe_matches_brute_force_and_fcl(fine_ellipsoid):
    """Every ball near the surface: the probe's verdict is the brute-force one (closest point of
    every face) always, and FCL's except within 1e-9 m of tangency; so is the compiled tree's
    (mesh_bvh) except within 1e-12 m."""
    import fcl

    from reach_icr.hand.sphere_probe import MIN_FACES, SphereProbe, closest_points

    tm = fine_ellipsoid.to_trimesh()
    v, f = np.asarray(tm.vertices), np.asarray(tm.faces)
    assert len(f) >= MIN_FACES
    probe = SphereProbe(v, f)
    model = fcl.BVHModel()
    model.beginModel(len(v), len(f))
    model.addSubModel(v, f.astype(np.int32))
    model.endModel()
    obj = fcl.CollisionObject(model, fcl.Transform())
    bvh = None
    if importlib.util.find_spec("numba") is not None:  # the compiled tree's sphere test too
        from reach_icr.hand.mesh_bvh import MeshBVH

        bvh = MeshBVH(v, f)
    rng = np.random.default_rng(7)
    tri = v[f]
    idx = rng.choice(fine_ellipsoid.n_points, 400)
    hits = 0
    for k, i in enumerate(idx):
        r = rng.uniform(0.003, 0.012)
        c = fine_ellipsoid.points[i] + fine_ellipsoid.normals[i] * (r + rng.uniform(-0.003, 0.003) * (k % 4 != 0))
        q = closest_points(c, tri)
        d = float(np.sqrt(np.min(np.einsum("ij,ij->i", q - c, q - c))))
        got = probe.sphere_hits(c, r)
        assert got is (d <= r)
        if bvh is not None and abs(d - r) > 1e-12:
            assert bvh.sphere_hits(c, r) is got
        ball = fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(c))
        if abs(d - r) > 1e-9:
            assert got is bool(fcl.collide(ball, obj, fcl.CollisionRequest(), fcl.CollisionResult()))
        hits += got
    assert 50 < hits < 350


def _random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q * np.array([1.0, 1.0, np.linalg.det(q)])  # a rotation, not a reflection (FCL reads quaternions)


def _fcl_box_hits(obj, R, c, half) -> bool:
    import fcl

    box = fcl.CollisionObject(fcl.Box(*(2 * half)), fcl.Transform(R, c))
    return bool(fcl.collide(box, obj, fcl.CollisionRequest(), fcl.CollisionResult()))


def test_mesh_bvh_box_hits_match_brute_force_and_fcl(fine_ellipsoid):
    """Boxes of link sizes at random orientations, crossing, grazing and missing the surface: the
    tree's verdict is the separating-axis test on every face, and FCL's wherever FCL gives the same
    verdict for the box grown and shrunk by 1e-7 m (away from tangency)."""
    pytest.importorskip("numba")
    import fcl

    from reach_icr.hand.mesh_bvh import MeshBVH
    from reach_icr.hand.sphere_probe import triangles_meet_box

    tm = fine_ellipsoid.to_trimesh()
    v, f = np.asarray(tm.vertices), np.asarray(tm.faces)
    bvh = MeshBVH(v, f)
    model = fcl.BVHModel()
    model.beginModel(len(v), len(f))
    model.addSubModel(v, f.astype(np.int32))
    model.endModel()
    obj = fcl.CollisionObject(model, fcl.Transform())
    tri = v[f]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    rng = np.random.default_rng(5)
    hits = compared = 0
    for k in range(300):
        i = rng.integers(fine_ellipsoid.n_points)
        half = rng.uniform([0.002, 0.002, 0.005], [0.012, 0.012, 0.03])
        R = _random_rotation(rng)
        offset = rng.uniform(-0.004, 0.004) if k % 3 else rng.uniform(0.0, 0.03)
        n = fine_ellipsoid.normals[i]
        c = fine_ellipsoid.points[i] + n * (half @ np.abs(R.T @ n) * (k % 5 != 0) + offset)  # its face at offset
        got = bvh.box_hits(R, c, half)
        ext = np.abs(R) @ half  # a face can meet the box only where its bounding box meets the box's
        near = np.all((lo <= c + ext) & (hi >= c - ext), axis=1)
        assert got is bool(triangles_meet_box((tri[near] - c) @ R, half).any())
        grown, shrunk = _fcl_box_hits(obj, R, c, half + 1e-7), _fcl_box_hits(obj, R, c, half - 1e-7)
        if grown == shrunk:
            assert got is grown
            compared += 1
        hits += got
    assert compared > 290 and 60 < hits < 240


def test_mesh_bvh_morton_codes_interleave_the_bits():
    """The magic-bits Morton code equals the bit-by-bit interleaving (x in bit 0, y in 1, z in 2)."""
    pytest.importorskip("numba")
    from reach_icr.hand import mesh_bvh

    q = np.random.default_rng(1).integers(0, 1024, size=(2000, 3))
    want = np.zeros(len(q), np.int64)
    for bit in range(10):
        for axis in range(3):
            want |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    got = mesh_bvh._spread(q[:, 0]) | (mesh_bvh._spread(q[:, 1]) << 1) | (mesh_bvh._spread(q[:, 2]) << 2)
    np.testing.assert_array_equal(got, want)


def test_triangles_meet_box_known_answers():
    """A triangle in the plane z = d against the unit box: it meets the box for |d| <= 1 when it
    covers the box's shadow, and a triangle beside the box's corner misses it by its edge axis."""
    from reach_icr.hand.sphere_probe import triangles_meet_box

    big = np.array([[-5.0, -5.0, 0.0], [5.0, -5.0, 0.0], [0.0, 5.0, 0.0]])
    tri = np.array([big + np.array([0.0, 0.0, d]) for d in (-1.01, -1.0, 0.3, 1.0, 1.01)])
    assert triangles_meet_box(tri, np.ones(3)).tolist() == [False, True, True, True, False]
    # in the plane z = 0, the edge x + y = 2.1 passes 0.1 / sqrt(2) beyond the corner (1, 1):
    # only the cross product of the z axis with that edge separates them
    corner = np.array([[[2.1, 0.0, 0.0], [0.0, 2.1, 0.0], [3.0, 3.0, 0.0]]])
    assert not triangles_meet_box(corner, np.ones(3))[0]
    assert triangles_meet_box(corner - [0.11, 0.0, 0.0], np.ones(3))[0]


def test_collinear_triangles_meet_the_boxes_their_segment_crosses():
    """A triangle with collinear corners is its longest edge: its normal is rounding noise, so
    every corner must be projected on it. Random boxes against the segment (0,0,0)-(2,2,2) with
    a middle corner at (1,1,1), against the segment's own test (dense samples along it, with the
    verdicts kept only where the samples' margin to the box is clear of their spacing); the
    compiled test (mesh_bvh) answers alike."""
    from reach_icr.hand.sphere_probe import triangles_meet_box

    tri = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    s = np.linspace(0.0, 2.0, 20001)[:, None] * np.ones(3)  # spacing 1e-4 * sqrt(3)
    rng = np.random.default_rng(4)
    kernel = None
    if importlib.util.find_spec("numba") is not None:
        from reach_icr.hand.mesh_bvh import _triangle_meets_box as kernel
    checked = hits = 0
    for _ in range(1500):
        R, c, half = _random_rotation(rng), rng.uniform(-0.5, 2.5, 3), rng.uniform(0.05, 0.6, 3)
        t = (tri - c) @ R
        gap = np.max(np.abs((s - c) @ R) - half, axis=1)  # <= 0: the sample is in the box
        if abs(gap.min()) < 1e-3:
            continue  # too near tangency for the samples to decide
        want = bool(gap.min() <= 0)
        assert bool(triangles_meet_box(t[None], half)[0]) is want
        if kernel is not None:
            assert bool(kernel(np.ascontiguousarray(t), half)) is want
        checked, hits = checked + 1, hits + want
    assert checked > 1000 and 100 < hits < checked - 100


def test_sphere_probe_vertex_bound_holds():
    """rho: no point of a face is farther than rho from the nearest vertex (random points on
    random, also obtuse and sliver, triangles)."""
    from scipy.spatial import cKDTree

    from reach_icr.hand.sphere_probe import SphereProbe

    rng = np.random.default_rng(2)
    v = rng.normal(size=(60, 3))
    f = np.array([rng.choice(60, 3, replace=False) for _ in range(200)])
    probe = SphereProbe(v, f)
    w = rng.dirichlet([0.5, 0.5, 0.5], size=(200, 50))  # (face, sample, vertex)
    p = np.einsum("fsk,fkd->fsd", w, v[f]).reshape(-1, 3)
    d, _ = cKDTree(v).query(p)
    assert d.max() <= probe.rho

def test_sphere_probe_ignores_stray_vertices_and_zero_area_faces():
    """A vertex no face uses is no surface point, and a face with collinear corners adds none:
    a ball about a stray vertex at the centre of a 4 cm box meets nothing; balls reaching a face
    do (distances to the box's faces known)."""
    from reach_icr.hand.sphere_probe import SphereProbe

    box = trimesh.creation.box((0.04, 0.04, 0.04))
    v = np.vstack([box.vertices, [[0.0, 0.0, 0.0]], [[0.02, 0.02, -0.02]]])  # stray, then a corner copy
    corner = int(np.argmin(np.linalg.norm(box.vertices - [0.02, 0.02, -0.02], axis=1)))
    other = int(np.argmin(np.linalg.norm(box.vertices - [0.02, 0.02, 0.02], axis=1)))
    f = np.vstack([box.faces, [[corner, other, len(v) - 1]]])  # collinear: two corners and a copy of one
    probe = SphereProbe(v, f)
    assert not probe.sphere_hits([0.0, 0.0, 0.0], 0.019)  # 1 mm short of every face
    assert probe.sphere_hits([0.0, 0.0, 0.0], 0.0201)
    assert probe.sphere_hits([0.015, 0.0, 0.0], 0.0051)
    assert not probe.sphere_hits([0.015, 0.0, 0.0], 0.0049)
