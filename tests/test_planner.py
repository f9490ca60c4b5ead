"""Planner: real Pinocchio, FCL and the Allegro URDF; results re-checked independently."""

import json

import numpy as np
import pinocchio as pin
import pytest

from reach_icr.errors import InvalidParameterError, ObjectTooLargeError, ReachICRError
from reach_icr.geometry.objects import get_object
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.hand.model import load_hand
from reach_icr.hand.workspace import build_workspace
from reach_icr.icr.regions import audit_regions, compute_icr
from reach_icr.planning.planner import PlanResult, candidate_palm_poses, plan

FINGERS = "thumb,index,middle"
SMALL = dict(fingers=FINGERS, directions=6, rolls=4, pose_budget=3, top=2, seed=3)


@pytest.fixture(scope="module")
def bottle_plan():
    return plan("bottle", "allegro", **SMALL)


@pytest.fixture(scope="module")
def hand():
    return load_hand("allegro", fingers=FINGERS)


def _tip_in_object(hand, finger, q, palm_in_object):
    """Fresh forward kinematics (own pinocchio.Data), tip point and pad normal, object frame."""
    data = hand.model.createData()
    qf = hand.rest_configuration.copy()
    qf[finger.q_indices] = q
    pin.framesForwardKinematics(hand.model, data, qf)
    M = data.oMf[finger.frame_id]
    to_obj = palm_in_object @ np.linalg.inv(hand.palm_in_world)
    return to_obj[:3, :3] @ M.translation + to_obj[:3, 3], to_obj[:3, :3] @ (M.rotation @ finger.pad_direction)


def test_plan_returns_ranked_results(bottle_plan):
    res = bottle_plan
    assert not res.empty, res.reason
    assert res.reason == ""
    assert [r.rank for r in res.results] == list(range(1, len(res.results) + 1))
    scores = [r.score for r in res.results]
    assert scores == sorted(scores, reverse=True)
    for r in res.results:  # the default score: the smallest finger tolerance [mm]
        assert r.score == pytest.approx(min(f.tolerance_mm for f in r.fingers))
        assert r.volume <= r.icr_volume
    for key in ("workspace", "filter", "initial_grasp", "icr", "ik", "collision", "extension"):
        assert res.timing_s[key] >= 0
    assert res.counts["ik_calls"] > 0 and res.counts["collision_checks"] > 0


def test_configurations_put_tips_on_the_surface(bottle_plan, hand):
    obj = get_object("bottle")
    for r in bottle_plan.results:
        for f_res, finger in zip(r.fingers, hand.fingers, strict=True):
            assert f_res.name == finger.name
            assert r.grasp[hand.fingers.index(finger)] in set(f_res.region.tolist())
            assert f_res.configurations.shape == (len(f_res.region), finger.n_joints)
            targets = obj.points[f_res.region] + finger.tip_radius * obj.normals[f_res.region]
            for p, q, target, n in zip(f_res.region, f_res.configurations, targets, obj.normals[f_res.region],
                                       strict=True):
                assert np.all(q >= finger.lower - 1e-12) and np.all(q <= finger.upper + 1e-12)
                tip, pad = _tip_in_object(hand, finger, q, r.palm_in_object)
                assert np.linalg.norm(tip - target) < 2e-4, (finger.name, int(p))
                assert pad @ (-n) >= np.cos(finger.pad_half_angle) - 1e-6
            np.testing.assert_allclose(f_res.configuration_of(int(r.grasp[hand.fingers.index(finger)])),
                                       f_res.initial_configuration)


def test_configurations_are_collision_free_independent_check(bottle_plan, hand):
    """Re-check with trimesh signed distances (not FCL): no vertex of any hand collision element
    lies deeper inside the object than the allowed tolerance (plus the tip's radius slack)."""
    import trimesh

    from reach_icr.viz.html import hand_meshes

    obj = get_object("bottle")
    mesh = obj.to_trimesh()
    rng = np.random.default_rng(0)
    r = bottle_plan.results[0]
    for f_res in r.fingers:
        picks = rng.choice(len(f_res.region), size=min(2, len(f_res.region)), replace=False)
        for j in picks:
            qd = r.initial_configurations()
            qd[f_res.name] = f_res.configurations[j]
            verts = np.vstack([v for v, _ in hand_meshes(hand, qd, r.palm_in_object)])
            sd = trimesh.proximity.signed_distance(mesh, verts)  # > 0 inside
            assert sd.max() < hand.tip_penetration_tol + 1e-4, (f_res.name, int(f_res.region[j]), sd.max())


def test_regions_are_subsets_of_unconstrained_and_sound(bottle_plan):
    obj = get_object("bottle")
    ws = primitive_wrenches(obj)
    for r in bottle_plan.results:
        seed = r.grasp if r.seed_grasp is None else r.seed_grasp  # the grasp the regions grew from (Q0's)
        free = compute_icr(ws, seed)
        assert free.quality == pytest.approx(r.quality)
        assert all(int(g) in set(reg.tolist()) for g, reg in zip(r.grasp, r.regions, strict=True))  # nominal inside
        for reg, full in zip(r.regions, free.regions, strict=True):
            assert set(reg.tolist()) <= set(full.tolist())
        audit = audit_regions(ws, r.regions, 0.5 * r.quality, samples=150, seed=1)
        assert audit.sound, audit.counterexamples


def test_regions_are_connected_components_of_the_initial_contact(bottle_plan):
    obj = get_object("bottle")
    for r in bottle_plan.results:
        for reg, g in zip(r.regions, r.grasp, strict=True):
            inside = set(reg.tolist())
            seen, stack = {int(g)}, [int(g)]
            while stack:
                for nb in obj.neighbors_of(stack.pop()).tolist():
                    if nb in inside and nb not in seen:
                        seen.add(nb)
                        stack.append(nb)
            assert seen == inside


def _assert_close(a, b, path="$"):
    """Equal JSON trees, floats within 1e-12 (the quaternion is recomputed from the matrix)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), path
        for k in a:
            _assert_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, abs=1e-12), path
    else:
        assert a == b, path


def test_json_round_trip(bottle_plan):
    d = bottle_plan.to_dict()
    text = json.dumps(d)
    back = PlanResult.from_dict(json.loads(text))
    _assert_close(back.to_dict(), json.loads(text))
    assert set(d) >= {"object", "hand", "results", "timing_s", "counts", "reason"}
    r0 = d["results"][0]
    assert set(r0) >= {"palm_pose", "grasp", "quality", "regions", "volume", "fingers"}
    assert set(r0["palm_pose"]) == {"position", "quaternion_xyzw"}
    f0 = r0["fingers"][0]
    assert set(f0) >= {"name", "tip_frame", "tip_radius", "joint_names", "region", "configurations",
                       "initial_configuration"}
    assert len(f0["configurations"]) == len(f0["region"])
    np.testing.assert_allclose(back.results[0].palm_in_object, bottle_plan.results[0].palm_in_object, atol=1e-12)


def test_unreachable_gives_clear_empty_result():
    res = plan("bottle", "allegro", fingers=FINGERS, standoffs=(1.0,), directions=4, rolls=2)
    assert res.empty
    assert "reach" in res.reason
    assert res.counts["poses_reachable"] == 0


def test_object_too_large_is_a_clear_error():
    with pytest.raises(ObjectTooLargeError, match="too large"):
        plan("sphere", "allegro", object_scale=20.0)
    assert issubclass(ObjectTooLargeError, ReachICRError)


def test_bad_parameters():
    with pytest.raises(InvalidParameterError, match="score"):
        plan("bottle", "allegro", score="best")
    with pytest.raises(InvalidParameterError, match="planar"):
        plan("ellipse", "allegro")
    with pytest.raises(InvalidParameterError, match="top"):
        plan("bottle", "allegro", top=0)


def test_candidate_poses_face_the_object():
    hand = load_hand("allegro")
    ws = build_workspace(hand)
    obj = get_object("bottle")
    poses = candidate_palm_poses(hand, ws, obj, directions=5, standoffs=(0.03,), rolls=3)
    assert len(poses) == 15
    for P, d, _roll, s in poses:
        np.testing.assert_allclose(P[:3, :3] @ hand.approach_direction, d, atol=1e-9)
        # the object's nearest point along the approach lies s in front of the palm plane
        depth = (obj.points - P[:3, 3]) @ d
        assert depth.min() == pytest.approx(s, abs=1e-9)


def test_planar_hand_plan_is_deterministic():
    # (6 directions and a budget of 3 poses find no grasp whose fingertips are 0.5 mm apart)
    a = plan("circle", "planar3", directions=12, pose_budget=6, top=1, seed=5)
    b = plan("circle", "planar3", directions=12, pose_budget=6, top=1, seed=5)
    assert not a.empty, a.reason
    da, db = a.to_dict(), b.to_dict()
    da.pop("timing_s")
    db.pop("timing_s")
    assert da == db


def test_cli_plan_writes_json_and_exit_codes(tmp_path, capsys):
    from reach_icr.cli.main import main

    out = tmp_path / "plan.json"
    rc = main(["plan", "circle", "--hand", "planar3", "--directions", "12", "--pose-budget", "6", "--top", "1",
               "--quiet", "--json", str(out)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["object"] == "circle" and d["hand"] == "planar3" and len(d["results"]) == 1
    assert {"position", "quaternion_xyzw"} == set(d["results"][0]["palm_pose"])
    rc = main(["plan", "circle", "--hand", "planar3", "--standoffs", "50", "--quiet", "--json", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 3
    assert len(err) == 1 and "nothing found" in err[0]
    assert json.loads(out.read_text())["results"] == []
    rc = main(["plan", "sphere", "--hand", "allegro", "--object-scale", "20", "--quiet", "--json", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "too large" in err[0]


def test_two_finger_hand_on_a_3d_object_is_a_plain_empty_result():
    # known answer: two point contacts with friction are never force closure in 3D
    # (see test_closure.test_two_fingers_on_a_sphere_are_never_force_closure)
    from reach_icr.planning.planner import plan

    res = plan("cylinder", "panda_hand", contact="point")  # soft contacts (its default) can
    assert res.results == () and "cannot hold a 3D object in force closure" in res.reason
    assert res.to_dict()["results"] == []
