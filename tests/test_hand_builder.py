"""Hands without a TOML file: Hand.from_urdf (derived tip geometry), MJCF through Pinocchio, SRDF pairs."""

import re
from pathlib import Path

import numpy as np
import pytest

from reach_icr.errors import HandDescriptionError, MissingFrameError
from reach_icr.hand.builder import description_toml, hand_from_urdf
from reach_icr.hand.model import Hand, example_robot_data_dir, load_hand, read_srdf_disabled_pairs

ROOT = Path(__file__).resolve().parents[1]
MJCF = ROOT / "examples" / "hands" / "three_finger.xml"
ALLEGRO = "example-robot-data:robots/allegro_hand_description/urdf/allegro_right_hand.urdf"
PANDA = "example-robot-data:robots/panda_description/urdf/panda.urdf"


def _angle_deg(a, b):
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


@pytest.mark.parametrize("name, urdf, palm, offset_tol, radius_tol", [
    ("allegro", ALLEGRO, "palm_link", 1e-3, 1e-3), ("panda_hand", PANDA, "panda_hand", 5e-3, 5e-3)])
def test_derived_tip_geometry_matches_the_hand_written_descriptions(name, urdf, palm, offset_tol, radius_tol):
    """The shipped TOMLs were written from the products' geometry by hand: the derivation finds the
    same pads (within a few degrees), tip points and radii."""
    ref = load_hand(name)
    hand = Hand.from_urdf(urdf, palm=palm, fingers={f.name: f.tip_frame for f in ref.all_fingers})
    assert hand.finger_names == ref.finger_names
    for f, g in zip(ref.all_fingers, hand.all_fingers):
        assert g.joint_names == f.joint_names
        np.testing.assert_allclose(g.lower, f.lower)
        np.testing.assert_allclose(g.upper, f.upper)
        assert _angle_deg(g.pad_direction, f.pad_direction) < 5.0, (f.name, g.pad_direction)
        # the tip point as a position in the tip frame
        assert np.linalg.norm(g.tip_offset - f.tip_offset) < offset_tol, (f.name, g.tip_offset, f.tip_offset)
        assert abs(g.tip_radius - f.tip_radius) < radius_tol, (f.name, g.tip_radius)


def test_given_values_are_kept_and_the_description_round_trips(tmp_path):
    hand, doc = hand_from_urdf(ALLEGRO, palm="palm_link", tip_radius=0.011, return_description=True, fingers={
        "thumb": {"tip_frame": "link_15.0_tip", "pad_direction": [1.0, 0.0, 0.0], "pad_half_angle_deg": 45.0},
        "index": "link_3.0_tip", "middle": "link_7.0_tip"})
    thumb = hand.finger("thumb")
    np.testing.assert_allclose(thumb.pad_direction, [1, 0, 0])
    assert thumb.pad_half_angle == pytest.approx(np.radians(45.0))
    assert all(f.tip_radius == 0.011 for f in hand.fingers)
    path = tmp_path / "derived.toml"
    path.write_text(description_toml(doc))
    back = load_hand(path)
    for f, g in zip(hand.fingers, back.fingers):
        assert (f.name, f.tip_frame, f.joint_names) == (g.name, g.tip_frame, g.joint_names)
        np.testing.assert_allclose(f.tip_offset, g.tip_offset)
        np.testing.assert_allclose(f.pad_direction, g.pad_direction)


def test_bad_input_is_explained():
    with pytest.raises(MissingFrameError, match="available frames"):
        Hand.from_urdf(ALLEGRO, palm="palm_link", fingers={"thumb": "no_such_frame"})
    with pytest.raises(HandDescriptionError, match="path"):
        Hand.from_urdf(object(), palm="palm_link", fingers={"thumb": "link_15.0_tip"})
    with pytest.raises(HandDescriptionError, match="unknown: colour"):
        Hand.from_urdf(ALLEGRO, palm="palm_link", fingers={"thumb": {"tip_frame": "link_15.0_tip", "colour": 1}})


def test_mjcf_hand_has_the_kinematics_of_pinocchios_mjcf_model(tmp_path):
    """The URDF written from an MJCF gives the same tip poses as Pinocchio's own MJCF model."""
    import pinocchio as pin

    from reach_icr.hand.mjcf import mjcf_to_urdf

    urdf = mjcf_to_urdf(MJCF, out_dir=tmp_path)
    a, b = pin.buildModelFromMJCF(str(MJCF)), pin.buildModelFromUrdf(str(urdf))
    assert a.nq == b.nq == 9 and list(a.names) != list(b.names)  # composite joints split by name
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(a.lowerPositionLimit, a.upperPositionLimit)
        da, db = a.createData(), b.createData()
        pin.framesForwardKinematics(a, da, q)
        pin.framesForwardKinematics(b, db, q)
        for i in range(3):
            name = f"f{i}_tip_site"
            np.testing.assert_allclose(db.oMf[b.getFrameId(name)].homogeneous,
                                       da.oMf[a.getFrameId(name)].homogeneous, atol=1e-9)


def test_mjcf_hand_plans_and_draws(tmp_path):
    from reach_icr.geometry.objects import get_object
    from reach_icr.hand.collision import CollisionChecker
    from reach_icr.viz.scene3d import hand_visual_meshes

    hand = Hand.from_urdf(MJCF, palm="palm", fingers={f"f{i}": f"f{i}_tip_site" for i in range(3)})
    assert [f.n_joints for f in hand.fingers] == [3, 3, 3]
    for f in hand.fingers:  # 12 mm fingertip spheres around the sites
        assert abs(f.tip_radius - 0.012) < 1e-3 and np.linalg.norm(f.tip_offset) < 1e-3
    checker = CollisionChecker(hand, get_object("sphere"))
    assert {g.link for g in checker.geometries} >= {"palm", "f0_distal"}
    assert len(hand_visual_meshes(hand, None, np.eye(4))) >= 7


def test_srdf_disabled_pairs_are_read_and_skipped():
    from reach_icr.geometry.objects import get_object
    from reach_icr.hand.collision import CollisionChecker

    srdf = example_robot_data_dir() / "robots/panda_description/srdf/panda.srdf"
    text = srdf.read_text()
    expected = {tuple(sorted(m)) for m in re.findall(r'<disable_collisions\s+link1="([^"]+)"\s+link2="([^"]+)"', text)}
    pairs = read_srdf_disabled_pairs(srdf)
    assert set(pairs) == expected and len(pairs) > 5
    hand = Hand.from_urdf(PANDA, palm="panda_hand", srdf=srdf,
                          fingers={"left": "panda_leftfinger", "right": "panda_rightfinger"})
    assert set(hand.disabled_collision_pairs) == expected
    skipped = {tuple(sorted(p)) for p in CollisionChecker(hand, get_object("sphere")).skipped_pairs}
    hand_links = {"panda_hand", "panda_leftfinger", "panda_rightfinger"}
    for a, b in expected:
        if a in hand_links and b in hand_links:
            assert (a, b) in skipped
