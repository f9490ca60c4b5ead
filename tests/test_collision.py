"""FCL collision checks against known geometry and an independent trimesh check."""

from __future__ import annotations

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
