"""The two shipped hands plan without example-robot-data: its files are copied in robots/."""

import numpy as np
import pytest

from reach_icr.errors import HandDescriptionError
from reach_icr.hand import description as hand_description
from reach_icr.hand import model as hand_model
from reach_icr.hand.model import load_hand


@pytest.fixture
def without_erd(monkeypatch):
    def missing():
        raise HandDescriptionError("example-robot-data is not installed")

    monkeypatch.setattr(hand_model, "example_robot_data_dir", missing)
    monkeypatch.setattr(hand_description, "example_robot_data_dir", missing)  # where the URDF is resolved


@pytest.mark.parametrize("name", ["allegro", "panda_hand"])
def test_shipped_copy_is_the_same_urdf_and_loads_every_mesh(name, without_erd):
    from reach_icr.geometry.objects import get_object
    from reach_icr.hand.collision import CollisionChecker
    from reach_icr.viz.scene3d import hand_visual_meshes

    shipped = load_hand(name)
    assert "example-robot-data" in str(shipped.urdf_path) and hand_model.robots_dir() in shipped.urdf_path.parents
    checker = CollisionChecker(shipped, get_object("sphere"))
    assert len(checker.geometries) > 3
    assert len(hand_visual_meshes(shipped, None, np.eye(4))) >= 3


def test_shipped_copy_hashes_like_the_installed_one():
    import hashlib

    try:
        installed = hand_model.example_robot_data_dir()
    except HandDescriptionError:
        pytest.skip("example-robot-data is not installed: nothing to compare")
    rel = "robots/allegro_hand_description/urdf/allegro_right_hand.urdf"
    shipped = hand_model.robots_dir() / "example-robot-data" / rel
    assert load_hand("allegro").urdf_path == (installed / rel).resolve()
    assert hashlib.sha256(shipped.read_bytes()).hexdigest() == load_hand("allegro").urdf_sha256
