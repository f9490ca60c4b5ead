"""Hand descriptions: loading, finger chains from the URDF, and clear errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from reach_icr.errors import (
    FingerWithoutJointsError,
    HandDescriptionError,
    MissingFrameError,
    ReachICRError,
    UnknownFingerError,
    UnknownHandError,
    URDFLoadError,
)
from reach_icr.hand.model import available_hands, example_robot_data_dir, load_hand, robots_dir

PLANAR_URDF = robots_dir() / "planar3.urdf"


def _write(tmp_path, urdf, palm="palm", tip="left_tip", extra=""):
    p = tmp_path / "h.toml"
    p.write_text(
        f'urdf = "{urdf}"\npalm_frame = "{palm}"\n{extra}\n[[fingers]]\nname = "f"\n'
        f'tip_frame = "{tip}"\ntip_radius = 0.1\npad_direction = [0, 1, 0]\n'
    )
    return p


def test_shipped_hands_load():
    assert {"allegro", "panda_hand", "planar3"} <= set(available_hands())
    allegro = load_hand("allegro")
    assert allegro.finger_names == ("thumb", "index", "middle", "ring")
    assert all(f.n_joints == 4 for f in allegro.fingers)
    panda = load_hand("panda_hand")
    # the arm joints are locked out of the model; panda_finger_joint2 mimics panda_finger_joint1
    assert panda.nq == 1
    assert [f.joint_names for f in panda.fingers] == [("panda_finger_joint1",), ("panda_finger_joint1",)]
    assert [f.chain_joint_names for f in panda.fingers] == [("panda_finger_joint1",), ("panda_finger_joint2",)]
    planar = load_hand("planar3")
    assert planar.planar and planar.n_fingers == 3


def test_allegro_chains_and_limits_match_urdf():
    hand = load_hand("allegro")
    index = hand.finger("index")
    assert index.joint_names == ("joint_0.0", "joint_1.0", "joint_2.0", "joint_3.0")
    np.testing.assert_allclose(index.lower, [-0.47, -0.196, -0.174, -0.227])
    np.testing.assert_allclose(index.upper, [0.47, 1.61, 1.709, 1.618])
    thumb = hand.finger("thumb")
    np.testing.assert_allclose(thumb.lower, [0.263, -0.105, -0.189, -0.162])


def test_fk_matches_full_urdf_model():
    """The reduced model's tip point agrees with Pinocchio on the unreduced URDF."""
    hand = load_hand("allegro")
    full = pin.buildModelFromUrdf(str(hand.urdf_path))
    data = full.createData()
    rng = np.random.default_rng(3)
    for f in hand.fingers:
        qf = rng.uniform(f.lower, f.upper)
        q = pin.neutral(full)
        for name, v in zip(f.joint_names, qf, strict=True):
            q[full.joints[full.getJointId(name)].idx_q] = v
        pin.framesForwardKinematics(full, data, q)
        palm = data.oMf[full.getFrameId("palm_link")]
        tip = data.oMf[full.getFrameId(f.tip_frame)]
        expect = (palm.inverse() * tip).translation
        got, pad = hand.tip_in_palm(f, qf)
        np.testing.assert_allclose(got, expect, atol=1e-12)
        np.testing.assert_allclose(pad, (palm.inverse() * tip).rotation @ [1, 0, 0], atol=1e-12)


def test_planar_hand_stays_in_plane():
    hand = load_hand("planar3")
    rng = np.random.default_rng(0)
    for f in hand.fingers:
        for _ in range(5):
            tip, pad = hand.tip_in_palm(f, rng.uniform(f.lower, f.upper))
            assert abs(tip[2]) < 1e-12 and abs(pad[2]) < 1e-12


def test_panda_tip_offset():
    hand = load_hand("panda_hand")
    left, right = hand.fingers
    tl, pl = hand.tip_in_palm(left, [0.03])
    tr, pr = hand.tip_in_palm(right, [0.03])
    # fingers open symmetrically along y of the hand frame; pads face each other
    np.testing.assert_allclose(tl, [0, 0.03 + 0.00758, 0.0584 + 0.04525], atol=1e-9)
    np.testing.assert_allclose(tr, [0, -0.03 - 0.00758, 0.0584 + 0.04525], atol=1e-9)
    np.testing.assert_allclose(pl, [0, -1, 0], atol=1e-9)
    np.testing.assert_allclose(pr, [0, 1, 0], atol=1e-9)


def test_finger_subset_and_order():
    hand = load_hand("allegro", fingers="index, thumb")
    assert hand.finger_names == ("index", "thumb")
    assert len(hand.all_fingers) == 4
    q = hand.configuration({"index": [0.1, 0.2, 0.3, 0.4]})
    np.testing.assert_allclose(q[hand.finger("index").q_indices], [0.1, 0.2, 0.3, 0.4])
    with pytest.raises(UnknownFingerError, match="thumb, index, middle, ring"):
        load_hand("allegro", fingers=["pinky"])


def test_unknown_hand():
    with pytest.raises(UnknownHandError, match="allegro") as ei:
        load_hand("no_such_hand")
    assert isinstance(ei.value, ReachICRError)


def test_missing_frame_lists_frames(tmp_path):
    p = _write(tmp_path, PLANAR_URDF, tip="no_such_frame")
    with pytest.raises(MissingFrameError) as ei:
        load_hand(p)
    msg = str(ei.value)
    assert "no_such_frame" in msg and "left_tip" in msg and "middle_link2" in msg


def test_missing_palm_frame(tmp_path):
    with pytest.raises(MissingFrameError, match="available frames"):
        load_hand(_write(tmp_path, PLANAR_URDF, palm="hand_base"))


def test_finger_without_joints(tmp_path):
    with pytest.raises(FingerWithoutJointsError, match="no joints"):
        load_hand(_write(tmp_path, PLANAR_URDF, tip="palm"))


def test_bad_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(URDFLoadError, match="fails to parse"):
        load_hand(_write(tmp_path, bad))
    with pytest.raises(URDFLoadError, match="not found"):
        load_hand(_write(tmp_path, tmp_path / "missing.urdf"))


def test_bad_toml(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text("urdf = [\n")
    with pytest.raises(HandDescriptionError, match="not valid TOML"):
        load_hand(p)
    p.write_text(f'urdf = "{PLANAR_URDF}"\n')
    with pytest.raises(HandDescriptionError, match="palm_frame"):
        load_hand(p)
    p = _write(tmp_path, PLANAR_URDF, extra="[tolerances]\nreech = 1.0\n")
    with pytest.raises(HandDescriptionError, match="reech"):
        load_hand(p)


def test_example_robot_data_found():
    assert (example_robot_data_dir() / "robots" / "allegro_hand_description").is_dir()
