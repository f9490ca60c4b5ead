"""Pre-grasp and the moveit_msgs/Grasp-shaped dict of a planned grasp."""

import json

import numpy as np
import pytest

from reach_icr.errors import InvalidParameterError
from reach_icr.hand.model import load_hand
from reach_icr.planning.grasp_msgs import moveit_grasp, pre_grasp
from reach_icr.planning.planner import plan

MOVEIT_GRASP_FIELDS = {"id", "pre_grasp_posture", "grasp_posture", "grasp_pose", "grasp_quality",
                       "pre_grasp_approach", "post_grasp_retreat", "post_place_retreat", "max_contact_force",
                       "allowed_touch_objects"}  # moveit_msgs/msg/Grasp, ROS 2


@pytest.fixture(scope="module")
def planned():
    hand = load_hand("allegro", fingers="thumb,index,middle")
    res = plan("bottle", hand, directions=4, rolls=4, pose_budget=2, top=1)
    assert not res.empty, res.reason
    return res.best, hand


def _quat_matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_pre_grasp_backs_off_and_opens_every_finger(planned):
    g, hand = planned
    pg = pre_grasp(g, hand, backoff=0.04, opening=0.02)
    approach = g.palm_in_object[:3, :3] @ hand.approach_direction
    np.testing.assert_allclose(pg.palm_in_object[:3, 3], g.palm_in_object[:3, 3] - 0.04 * approach, atol=1e-12)
    np.testing.assert_allclose(pg.palm_in_object[:3, :3], g.palm_in_object[:3, :3])
    for f in g.fingers:
        tip0, pad0 = hand.tip_in_palm(f.name, f.initial_configuration)
        tip1, _ = hand.tip_in_palm(f.name, pg.finger_q[f.name])
        moved = tip1 - tip0
        assert moved @ -pad0 > 0.01  # backwards off the surface, most of the 2 cm asked for
        finger, q = hand.finger(f.name), pg.finger_q[f.name]
        assert np.all(q >= finger.lower - 1e-12) and np.all(q <= finger.upper + 1e-12)
    assert set(pg.joint_state) == set(hand.joint_names)
    json.dumps(pg.to_dict())


def test_moveit_grasp_has_the_message_fields_and_the_pose(planned):
    g, hand = planned
    world_from_object = np.eye(4)
    world_from_object[:3, 3] = [0.5, -0.2, 0.8]
    m = moveit_grasp(g, hand, "world", object_in_frame=world_from_object)
    assert set(m) == MOVEIT_GRASP_FIELDS
    json.dumps(m)
    p, o = m["grasp_pose"]["pose"]["position"], m["grasp_pose"]["pose"]["orientation"]
    np.testing.assert_allclose([p["x"], p["y"], p["z"]], g.palm_in_object[:3, 3] + [0.5, -0.2, 0.8], atol=1e-12)
    np.testing.assert_allclose(_quat_matrix([o["x"], o["y"], o["z"], o["w"]]), g.palm_in_object[:3, :3], atol=1e-9)
    assert m["grasp_pose"]["header"]["frame_id"] == "world"
    closed = m["grasp_posture"]["points"][0]["positions"]
    names = m["grasp_posture"]["joint_names"]
    state = dict(zip(names, closed))
    for f in g.fingers:
        np.testing.assert_allclose([state[n] for n in f.joint_names], f.initial_configuration)
    assert m["pre_grasp_posture"]["joint_names"] == names
    a = m["pre_grasp_approach"]["direction"]["vector"]
    np.testing.assert_allclose([a["x"], a["y"], a["z"]], hand.approach_direction)
    r = m["post_grasp_retreat"]["direction"]["vector"]
    np.testing.assert_allclose([r["x"], r["y"], r["z"]], -hand.approach_direction)
    assert m["grasp_quality"] == g.quality and m["max_contact_force"] <= 0
    assert g.to_moveit_grasp(hand, frame_id="world", object_in_frame=world_from_object) == m


def test_bad_arguments(planned):
    g, hand = planned
    with pytest.raises(InvalidParameterError):
        moveit_grasp(g, hand, "world", min_distance=0.2, approach_distance=0.1)
    with pytest.raises(InvalidParameterError):
        moveit_grasp(g, hand, "world", object_in_frame=np.ones((4, 4)))
    with pytest.raises(InvalidParameterError):
        pre_grasp(g, hand, backoff=-1)


def test_plan_takes_a_trimesh_the_caller_holds(tmp_path):
    """A trimesh.Trimesh plans exactly like the same mesh from a file (both on the sampled surface)."""
    import trimesh

    from reach_icr.geometry.objects import get_object

    mesh = trimesh.creation.cylinder(radius=0.025, height=0.08, sections=24)
    obj = get_object(mesh)  # outside the planner a Trimesh gives its vertices
    np.testing.assert_allclose(obj.points, mesh.vertices)
    path = tmp_path / "cyl.ply"
    mesh.export(path)
    small = {"directions": 4, "rolls": 2, "pose_budget": 2, "top": 1, "seed": 0}
    a = plan(mesh, "allegro", fingers="thumb,index,middle", **small)
    b = plan(str(path), "allegro", fingers="thumb,index,middle", **small)
    assert a.object_model["surface"] == b.object_model["surface"] == "sampled"
    assert a.object_model["n_points"] == b.object_model["n_points"]
    assert [r.grasp.tolist() for r in a.results] == [r.grasp.tolist() for r in b.results]
