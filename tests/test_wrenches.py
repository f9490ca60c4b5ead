import numpy as np
import pytest

from reach_icr import errors
from reach_icr.geometry import objects
from reach_icr.geometry.wrenches import primitive_wrenches


@pytest.mark.parametrize("layers", [1, 3])
def test_3d_cone_forces_are_unit_inward_and_inside_the_cone(layers):
    obj = objects.sphere()
    mu = 0.6
    ws = primitive_wrenches(obj, mu=mu, n_edges=6, n_layers=layers)
    assert ws.wrenches.shape == (obj.n_points, 6 * layers, 6)
    f = ws.forces
    assert np.allclose(np.linalg.norm(f, axis=2), 1)
    cos_to_inward = np.einsum("nmd,nd->nm", f, -obj.normals)
    half = np.arctan(mu)
    assert (cos_to_inward >= np.cos(half) - 1e-12).all()
    # the outermost layer is on the cone boundary: tangential magnitude mu (Fig. 7)
    outer = f[:, -6:, :]
    assert np.allclose(np.einsum("nmd,nd->nm", outer, -obj.normals), np.cos(half))
    if layers == 3:
        inner = f[:, :6, :]
        assert np.allclose(np.einsum("nmd,nd->nm", inner, -obj.normals), 1 / np.sqrt(1 + (mu / 3) ** 2))


def test_2d_rays_include_both_boundary_rays():
    obj = objects.circle()
    mu = 0.45
    ws = primitive_wrenches(obj, mu=mu, n_edges=6)
    inward, f = -obj.normals[:, None, :], ws.forces
    sin = inward[..., 0] * f[..., 1] - inward[..., 1] * f[..., 0]
    ang = np.sort(np.arctan2(sin, np.einsum("nmd,nmd->nm", f, np.broadcast_to(inward, f.shape))), axis=1)
    assert np.allclose(ang[:, 0], -np.arctan(mu)) and np.allclose(ang[:, -1], np.arctan(mu))
    assert np.allclose(np.diff(ang, axis=1), 2 * np.arctan(mu) / 5)


def test_torque_matches_explicit_cross_product():
    obj = objects.bottle()
    ws = primitive_wrenches(obj, mu=0.6)
    i = 1234
    for j in range(ws.n_per_point):
        f = ws.forces[i, j]
        tau = np.cross(obj.points[i] - obj.center, f) / obj.rho
        assert np.allclose(ws.wrenches[i, j], np.r_[f, tau])


def test_frictionless_is_one_normal_ray_and_normal_ray_option():
    obj = objects.parallelepiped()
    assert primitive_wrenches(obj, mu=0).n_per_point == 1
    ws = primitive_wrenches(obj, mu=0.2, n_edges=6, normal_ray=True)
    assert ws.n_per_point == 7
    assert np.allclose(ws.forces[:, -1], -obj.normals)


@pytest.mark.parametrize(
    "bad", [dict(mu=-1), dict(mu=float("nan")), dict(n_edges=0), dict(n_layers=1.5), dict(n_edges=2)]
)
def test_bad_cone_parameters(bad):
    with pytest.raises(errors.InvalidParameterError):
        primitive_wrenches(objects.sphere(), **bad)
