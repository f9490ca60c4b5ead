"""One hand model: description vs Pinocchio model, finger subsets from the loaded hand, and the
collision model and viewer meshes derived once per hand."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy

from reach_icr.errors import UnknownFingerError
from reach_icr.geometry.objects import get_object
from reach_icr.hand import geometry as hand_geometry_module
from reach_icr.hand.collision import CollisionChecker, HandCollisionModel
from reach_icr.hand.description import read_description
from reach_icr.hand.geometry import hand_geometry, posed_meshes
from reach_icr.hand.model import load_hand, robots_dir

ROBOTS = robots_dir()


def test_description_is_read_without_the_urdf_model():
    d = read_description("allegro")
    assert d.name == "allegro" and d.palm_frame == "palm_link"
    assert [f.name for f in d.fingers] == ["thumb", "index", "middle", "ring"]
    assert np.isclose(np.linalg.norm(d.approach_direction), 1.0)
    assert len(d.sha256) == 64 and len(d.urdf_sha256) == 64


def test_select_shares_the_model_and_matches_loading_a_subset():
    hand = load_hand("allegro")
    sub = hand.select("middle,thumb")
    assert sub.finger_names == ("middle", "thumb")
    assert sub.model is hand.model and sub.key == hand.key
    fresh = load_hand("allegro", fingers=["middle", "thumb"])
    assert fresh.finger_names == sub.finger_names
    np.testing.assert_array_equal(fresh.rest_configuration, sub.rest_configuration)
    for a, b in zip(fresh.fingers, sub.fingers):
        assert a.joint_names == b.joint_names and a.frame_id == b.frame_id
        q = 0.5 * (a.lower + a.upper)
        for x, y in zip(fresh.tip_in_palm(a, q), sub.tip_in_palm(b, q)):
            np.testing.assert_allclose(x, y, atol=1e-12)
    with pytest.raises(UnknownFingerError, match="pinky"):
        hand.select(["pinky"])


def test_world_to_palm_inverts_palm_in_world():
    hand = load_hand("panda_hand")
    np.testing.assert_allclose(hand.world_to_palm @ hand.palm_in_world, np.eye(4), atol=1e-12)


def test_collision_model_is_built_once_per_hand_files(monkeypatch):
    hand = load_hand("allegro")
    model = HandCollisionModel.of(hand)
    again = load_hand("allegro", fingers="thumb,index,middle")
    assert HandCollisionModel.of(again) is model  # a second load of the same files shares it
    assert HandCollisionModel.of(hand, link_penetration_tol=0.003) is not model  # other settings: another
    # the URDF's geometry is not read again for a second checker or another object
    monkeypatch.setattr(yourdfpy.URDF, "load", lambda *a, **k: pytest.fail("URDF re-read"))
    a = CollisionChecker(again, get_object("bottle"))
    b = CollisionChecker(hand, get_object("sphere"))
    assert a.model is b.model is model
    assert a.skipped_pairs == b.skipped_pairs and len(a.skipped_pairs) > 0
    # counters stay per checker
    a.fingers_free({"thumb": again.finger("thumb").rest})
    assert a.counts.finger_pair_checks == 1 and b.counts.finger_pair_checks == 0


_SRDF = """<?xml version="1.0"?>
<robot name="panda">{pairs}
</robot>
"""


def test_changing_the_srdf_file_gives_another_collision_model(tmp_path):
    """The SRDF's content keys the cached collision model: the same TOML and URDF with an edited SRDF
    must not reuse the model built from the old SRDF (its skipped pairs came from that file)."""
    toml = (ROBOTS / "panda_hand.toml").read_text()
    toml = toml.replace('palm_frame = "panda_hand"\n', 'palm_frame = "panda_hand"\nsrdf = "hand.srdf"\n', 1)
    desc = tmp_path / "panda_srdf.toml"
    desc.write_text(toml)
    srdf = tmp_path / "hand.srdf"
    srdf.write_text(_SRDF.format(pairs=""))
    hand = load_hand(desc)
    assert hand.disabled_collision_pairs == ()
    before = HandCollisionModel.of(hand)
    assert HandCollisionModel.of(load_hand(desc)) is before  # same files: the cached model
    pair = ("panda_leftfinger", "panda_rightfinger")
    srdf.write_text(_SRDF.format(pairs=f'\n  <disable_collisions link1="{pair[1]}" link2="{pair[0]}" reason="test"/>'))
    edited = load_hand(desc)
    assert edited.description.sha256 == hand.description.sha256 and edited.urdf_sha256 == hand.urdf_sha256
    assert edited.disabled_collision_pairs == (pair,) and edited.key != hand.key
    after = HandCollisionModel.of(edited)
    assert after is not before
    links = [g.link for g in after.geometries]
    expected = {(a, b) for a in range(len(links)) for b in range(a + 1, len(links))
                if tuple(sorted((links[a], links[b]))) == pair}
    assert expected and expected <= after.skip_pairs  # the new SRDF's pair is skipped
    assert after.skip_pairs - before.skip_pairs == expected - before.skip_pairs


def test_viewer_meshes_come_from_the_same_geometry():
    hand = load_hand("allegro")
    elements = hand_geometry(hand)
    assert hand_geometry_module._GEOMETRY[hand.key] is elements
    meshes = posed_meshes(hand, None, np.eye(4))
    assert len(meshes) == len(elements)
    in_hand = [e for e in elements if e.in_hand]
    assert len(CollisionChecker(hand, get_object("bottle")).geometries) == len(in_hand)
    for v, f in meshes:
        assert v.ndim == 2 and v.shape[1] == 3 and f.max() < len(v)
        assert np.all(np.isfinite(v))
