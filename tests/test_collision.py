"""FCL collision checks against known geometry and an independent trimesh check."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import trimesh

from reach_icr.geometry.objects import get_object
from reach_icr.hand.collision import CollisionChecker
from reach_icr.hand.ik import ConfirmRequest, confirm_points
from reach_icr.hand.model import load_hand
from reach_icr.hand.reach import candidate_mask
from reach_icr.hand.workspace import build_workspace

# palm_link collision box of the Allegro URDF: centre (-0.0093, 0, -0.0475), size
# 0.0408 x 0.1130 x 0.095, so its -x face is at x = -0.0297.
PALM_BACK_X = -0.0093 - 0.0204


def translation(c):
    T = np.eye(4)
    T[:3, 3] = c
    return T


@pytest.fixture(scope="module")
def allegro():
    return load_hand("allegro")


@pytest.fixture(scope="module")
def box_checker(allegro):
    return CollisionChecker(allegro, get_object("parallelepiped"))  # 0.2 x 0.1 x 0.06 m


@pytest.mark.parametrize(
    ("depth", "hit"), [(-0.01, False), (0.0005, False), (0.002, True), (0.03, True)]
)
def test_palm_against_box_at_known_depth(box_checker, depth, hit):
    """The object box's +x face sits ``depth`` inside the palm's back face (tol = 1 mm)."""
    T = translation([PALM_BACK_X + depth - 0.1, 0.0, -0.0475])
    assert box_checker.static_free(T) is (not hit)
    assert box_checker.link_hits(None, T)["palm_link#0"] is hit


def test_palm_inside_a_large_object(allegro):
    """A palm wholly inside the object (no surface crossing) is caught by the inside test."""
    big = get_object("sphere").moved(scale=4.0)  # radius 0.2 m
    cc = CollisionChecker(allegro, big)
    assert not cc.static_free(translation([0.0, 0.0, 0.05]))
    assert cc.static_free(translation([0.5, 0.0, 0.0]))


def test_tip_sphere_matches_signed_distance(allegro):
    """For the spherical fingertip the eroded test is exact: it hits when the centre's
    distance to the surface is below ``r - tip_tol``; checked with trimesh's signed distance."""
    obj = get_object("sphere")  # radius 0.05 m, icosphere
    cc = CollisionChecker(allegro, obj)
    mesh = obj.to_trimesh()
    f = allegro.finger("index")
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(300):
        q = rng.uniform(f.lower, f.upper)
        tip, _ = allegro.tip_in_palm(f, q)
        # place the sphere so the fingertip centre is at a random distance from its surface
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        gap = rng.uniform(0.0, 0.02)
        centre = tip - direction * (0.05 + gap)
        T = translation(centre)  # object -> palm: pure translation
        sd_inside = trimesh.proximity.signed_distance(mesh, [tip - centre])[0]
        clearance = -sd_inside - (f.tip_radius - cc.tip_tol)
        if abs(clearance) < 2e-4:  # too close to call against the faceted mesh
            continue
        hits = cc.link_hits({"index": q}, T)
        assert hits["link_3.0_tip#0"] is bool(clearance < 0)
        checked += 1
    assert checked > 200


def _core_surface_points(kind, size, step):
    """Points on the surface of a box of the given size (centred), spacing ~step."""
    pts = []
    for axis in range(3):
        o = [a for a in range(3) if a != axis]
        u = np.linspace(-size[o[0]] / 2, size[o[0]] / 2, max(2, int(size[o[0]] / step) + 1))
        v = np.linspace(-size[o[1]] / 2, size[o[1]] / 2, max(2, int(size[o[1]] / step) + 1))
        U, V = np.meshgrid(u, v, indexing="ij")
        for side in (-1, 1):
            p = np.zeros((U.size, 3))
            p[:, o[0]], p[:, o[1]], p[:, axis] = U.ravel(), V.ravel(), side * size[axis] / 2
            pts.append(p)
    return np.vstack(pts)


def test_finger_links_match_independent_check(allegro, tmp_path):
    """Box links against the bottle: the FCL verdict agrees with trimesh point containment on
    the eroded box surfaces, whenever the independent verdict is clear (erosion tol +- 0.5 mm)."""
    import pinocchio as pin
    import yourdfpy

    obj = get_object("bottle")
    mesh = obj.to_trimesh()
    cc = CollisionChecker(allegro, obj)
    robot = yourdfpy.URDF.load(
        str(allegro.urdf_path),
        load_meshes=False,
        build_scene_graph=False,
        load_collision_meshes=False,
    )
    ws = build_workspace(allegro, n_samples=2048, cache_dir=tmp_path)
    R = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.array([0.06, 0.0, 0.03]) - R @ np.array([0.0, 0.0, 0.08])
    cm = candidate_mask(allegro, ws, obj, T)
    f = allegro.finger("index")
    idx = np.flatnonzero(cm.mask[1])[::15][:12]
    batch = confirm_points(allegro, ws, obj, T, ConfirmRequest(f, idx, cm))
    rng = np.random.default_rng(0)
    qs = list(batch.configurations) + [rng.uniform(f.lower, f.upper) for _ in range(8)]
    model, data = allegro.model, allegro.model.createData()
    palm_in_object = np.linalg.inv(T)
    world_to_palm = np.linalg.inv(allegro.palm_in_world)
    tol, d = cc.link_tol, 0.0005
    agreed = 0
    for q in qs:
        hits = cc.link_hits({"index": q}, T)
        pin.framesForwardKinematics(model, data, allegro.configuration({"index": q}))
        for link in ("link_1.0", "link_2.0", "link_3.0"):
            col = robot.link_map[link].collisions[0]
            size = np.asarray(col.geometry.box.size)
            M = palm_in_object @ world_to_palm @ data.oMf[model.getFrameId(link)].homogeneous
            M = M @ np.asarray(col.origin)

            def inside(shrink, size=size, M=M):
                p = _core_surface_points("box", size - 2 * shrink, 0.0005)
                return bool(mesh.contains(p @ M[:3, :3].T + M[:3, 3]).any())

            sure_hit, maybe_hit = inside(tol + d), inside(tol - d)
            if sure_hit == maybe_hit:  # clear case
                assert hits[f"{link}#0"] is sure_hit, (link, q)
                agreed += 1
    assert agreed >= 40
    assert cc.counts.fcl_calls > 0


def test_fingers_against_each_other():
    hand = load_hand("planar3")
    cc = CollisionChecker(hand, get_object("ellipse"))
    assert cc.skipped_pairs == ()
    assert cc.fingers_free({"left": [0, 0, 0], "middle": [0, 0, 0]})
    # the left finger swung across the middle one
    assert not cc.fingers_free({"left": [-1.2, 0, 0], "middle": [0, 0, 0]})
    # bent away from each other: clear
    assert cc.fingers_free({"left": [0.5, 0.5, 0.5], "right": [-0.5, -0.5, -0.5]})
    c = cc.counts
    assert c.finger_pair_checks == 3 and c.finger_pair_rejections == 1


def test_planar_fingertip_against_contour():
    """2D: the ellipse is extruded along z; the middle fingertip at rest is centred at (0, 3),
    and the ellipse's lowest point (a vertex of the contour) is placed above it."""
    hand = load_hand("planar3")
    cc = CollisionChecker(hand, get_object("ellipse"))  # x = 2 cos t, y = sin t
    q = [0.0, 0.0, 0.0]

    def above(gap):  # ellipse bottom `gap` above the tip centre
        return translation([0.0, 3.0 + gap + 1.0, 0.0])

    assert not cc.finger_free("middle", q, above(0.10))  # sphere r = 0.15 sinks 0.05
    assert cc.finger_free("middle", q, above(0.135))  # sinks 0.015 < tip tolerance 0.02
    assert cc.finger_free("middle", q, above(0.16))  # clear
    assert not cc.finger_free("middle", q, translation([0.0, 1.5, 0.0]))  # links inside


def _brute_force_hit(cc, geoms, q_full, T):
    """Every geometry through FCL (no bounding-sphere skip) plus the centre-inside test, from
    Pinocchio's frames: what the checker must decide."""
    import fcl
    import pinocchio as pin

    hand = cc.hand
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q_full)
    palm_in_object = np.linalg.inv(T)
    obj_tm = cc._object
    pts, nrm = cc._obj_points, cc._obj_normals
    hit = False
    for g in geoms:
        M = palm_in_object @ hand.world_to_palm @ data.oMf[g.frame_id].homogeneous @ g.origin_in_link
        g.fcl_object.setTransform(fcl.Transform(M[:3, :3], M[:3, 3]))
        hit |= bool(fcl.collide(g.fcl_object, obj_tm, fcl.CollisionRequest(), fcl.CollisionResult()))
        c = M[:3, 3]
        j = int(np.argmin(np.linalg.norm(pts - c, axis=1)))
        hit |= bool((c - pts[j]) @ nrm[j] < 0)
    return hit


def _palm_poses_along_x(x0: float, z: float, depth: float) -> list[np.ndarray]:
    """Four palm poses (object to palm), palm facing down the object's y axis, its origin ``depth``
    [m] behind the point ``(x0 + 0.01 k, 0, z)``, k = 0..3."""
    R = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    out = []
    for k in range(4):
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = np.array([x0 + 0.01 * k, 0.0, z]) - R @ np.array([0.0, 0.0, depth])
        out.append(T)
    return out


def _finger_checks_match_brute_force(cc, hand, rng, T, count: int) -> tuple[int, int]:
    """``count`` random configurations per finger at palm pose ``T``: the checker's verdict
    against every geometry through FCL; returns ``(hits, checks)``."""
    n_hit = n = 0
    for f in hand.fingers:
        for _ in range(count):
            q = rng.uniform(f.lower, f.upper)
            want = not _brute_force_hit(cc, cc.model.by_finger[f.name], hand.configuration({f.name: q}), T)
            assert cc.finger_free(f, q, T) == want
            n_hit += not want
            n += 1
    return n_hit, n


def test_finger_free_matches_brute_force(allegro):
    """finger_free and static_free (bounding-sphere prefilter, remembered pose inverse) decide as
    every geometry tested by FCL would, over random configurations at poses near the bottle."""
    obj = get_object("bottle")
    cc = CollisionChecker(allegro, obj)
    rng = np.random.default_rng(4)
    n_hit = n = 0
    for T in _palm_poses_along_x(0.06, 0.03, 0.08):
        static = [g for g in cc.geometries if g.finger is None or g.finger not in allegro.finger_names]
        assert cc.static_free(T) == (not _brute_force_hit(cc, static, allegro.rest_configuration.copy(), T))
        h, c = _finger_checks_match_brute_force(cc, allegro, rng, T, 15)
        n_hit, n = n_hit + h, n + c
    assert 0 < n_hit < n


@pytest.fixture(scope="module")
def fine_ellipsoid(tmp_path_factory):
    """An 8 x 6 x 5 cm ellipsoid of 21.8k faces: above sphere_probe.MIN_FACES."""
    m = trimesh.creation.uv_sphere(radius=1.0, count=[100, 110])
    m.apply_scale([0.04, 0.03, 0.025])
    path = tmp_path_factory.mktemp("fine") / "ellipsoid.stl"
    m.export(path)
    return get_object(str(path), surface="sampled")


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


def test_finger_free_on_a_fine_mesh_matches_brute_force(allegro, fine_ellipsoid):
    """With the probe in place of FCL's sphere test, finger_free still decides as every geometry
    through FCL would (random configurations, fingertips touching and missing the surface)."""
    from reach_icr.jit import numba_enabled

    cc = CollisionChecker(allegro, fine_ellipsoid)
    assert (cc._bvh is not None) == numba_enabled() != (cc._spheres is not None)  # the tree when compiled
    rng = np.random.default_rng(11)
    n_hit = n = 0
    for T in _palm_poses_along_x(0.02, 0.0, 0.09):
        h, c = _finger_checks_match_brute_force(cc, allegro, rng, T, 12)
        n_hit, n = n_hit + h, n + c
    assert 0 < n_hit < n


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
