import numpy as np
import pytest


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def fine_ellipsoid(tmp_path_factory):
    """An 8 x 6 x 5 cm ellipsoid of 21.8k faces: above sphere_probe.MIN_FACES (test_collision.py,
    test_mesh_bvh.py)."""
    import trimesh

    from reach_icr.geometry.objects import get_object

    m = trimesh.creation.uv_sphere(radius=1.0, count=[100, 110])
    m.apply_scale([0.04, 0.03, 0.025])
    path = tmp_path_factory.mktemp("fine") / "ellipsoid.stl"
    m.export(path)
    return get_object(str(path), surface="sampled")
