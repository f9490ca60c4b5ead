import warnings

import numpy as np
import pytest
import trimesh

from reach_icr import errors
from reach_icr.geometry import objects


def test_builtin_sizes_match_the_spec():
    assert objects.ellipse().n_points == 60
    assert objects.polar().n_points == 129
    assert abs(objects.parallelepiped().n_points - 3422) <= 0.02 * 3422
    assert abs(objects.bottle().n_points - 6834) <= 0.02 * 6834


@pytest.mark.parametrize("name", list(objects.BUILTIN_OBJECTS))
def test_builtin_normals_are_unit_and_outward(name):
    obj = objects.get_object(name)
    assert np.allclose(np.linalg.norm(obj.normals, axis=1), 1.0)
    assert np.allclose(np.sum(obj.normals * obj.tangents, axis=1), 0.0, atol=1e-12)
    # outward: a small step along the normal leaves the object
    if obj.dim == 2:
        from matplotlib.path import Path as MplPath

        poly = MplPath(obj.points)
        h = 1e-3 * obj.rho
        assert not poly.contains_points(obj.points + h * obj.normals).any()
        assert poly.contains_points(obj.points - h * obj.normals).all()
    else:
        mesh = obj.to_trimesh()
        h = 1e-3 * obj.rho
        assert not mesh.contains(obj.points + h * obj.normals).any()


def test_polar_curve_is_closed_and_not_convex():
    p = objects.polar().points
    e = np.diff(np.vstack([p, p[:1]]), axis=0)
    f = np.roll(e, -1, axis=0)
    turn = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
    assert (turn < 0).any() and (turn > 0).any()


def test_centres_and_rho_known_answers():
    e = objects.ellipse()
    assert np.allclose(e.center, 0, atol=1e-12)
    assert np.isclose(e.rho, 2.0)
    b = objects.parallelepiped()
    assert np.allclose(b.center, 0, atol=1e-12)
    assert np.isclose(b.rho, np.linalg.norm([0.1, 0.05, 0.03]))
    s = objects.sphere()
    assert np.isclose(s.rho, 0.05)
    # a solid cylinder's centre of mass is at half height
    assert np.allclose(objects.cylinder().center, [0, 0, 0.06], atol=1e-9)


def test_neighbour_graph_is_symmetric_without_self_loops():
    for obj in (objects.ellipse(), objects.parallelepiped()):
        rows = np.repeat(np.arange(obj.n_points), np.diff(obj.neighbor_indptr))
        pairs = set(zip(rows.tolist(), obj.neighbor_indices.tolist()))
        assert all((j, i) in pairs for i, j in pairs)
        assert all(i != j for i, j in pairs)


def test_clean_mesh_keeps_vertex_order(tmp_path):
    src = objects.bottle()
    path = tmp_path / "bottle.ply"
    trimesh.Trimesh(src.points, src.faces, process=False).export(path)
    obj = objects.load_mesh(path)
    assert obj.n_points == src.n_points
    assert np.allclose(obj.points, src.points)
    assert np.array_equal(obj.source_index, np.arange(src.n_points))
    # the same file loads the same way twice (stable identity)
    again = objects.load_mesh(path)
    assert np.array_equal(again.points, obj.points)


def test_stl_duplicates_are_merged_to_first_occurrence(tmp_path):
    box = trimesh.creation.box((1, 2, 3))
    path = tmp_path / "box.stl"
    box.export(path)
    obj = objects.load_mesh(path)
    assert obj.n_points == 8
    assert obj.watertight
    raw = trimesh.load(path, process=False)
    assert np.allclose(obj.points, raw.vertices[obj.source_index])


def test_broken_meshes_give_clear_errors(tmp_path):
    empty = tmp_path / "empty.obj"
    empty.write_text("")
    with pytest.raises(errors.MeshLoadError, match="empty"):
        objects.load_mesh(empty)
    with pytest.raises(errors.MeshLoadError, match="does not exist"):
        objects.load_mesh(tmp_path / "missing.stl")
    nan = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0], [0, 0, 1]], [[0, 1, 2], [0, 1, 3]], process=False)
    with pytest.raises(errors.NonFiniteInputError, match="non-finite"):
        objects.from_trimesh(nan)
    with pytest.raises(errors.DegenerateMeshError, match="no faces"):
        objects.from_trimesh(trimesh.Trimesh(np.eye(3), np.zeros((0, 3), int), process=False))
    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], process=False)
    with pytest.raises(errors.DegenerateMeshError, match="zero area"):
        objects.from_trimesh(flat)
    with pytest.raises(errors.UnknownObjectError, match="unknown object"):
        objects.get_object("no-such-thing")


def test_several_bodies_keep_the_largest_with_a_warning():
    big = trimesh.creation.icosphere(2, radius=1.0)
    small = trimesh.creation.box((0.1, 0.1, 0.1))
    small.apply_translation([5, 0, 0])
    both = trimesh.util.concatenate([small, big])
    with pytest.warns(errors.ReachICRWarning, match="bodies"):
        obj = objects.from_trimesh(both)
    assert obj.n_points == len(big.vertices)
    assert np.allclose(obj.points, big.vertices)


def test_zero_area_faces_are_dropped_with_a_warning():
    m = trimesh.creation.icosphere(1)
    faces = np.vstack([m.faces, [[0, 0, 1]]])
    with pytest.warns(errors.ReachICRWarning, match="zero-area"):
        obj = objects.from_trimesh(trimesh.Trimesh(m.vertices, faces, process=False))
    assert len(obj.faces) == len(m.faces)


def test_open_mesh_warns_or_raises_when_strict():
    m = trimesh.creation.icosphere(2)
    open_mesh = trimesh.Trimesh(m.vertices, m.faces[1:], process=False)
    with pytest.warns(errors.ReachICRWarning, match="not watertight"):
        obj = objects.from_trimesh(open_mesh)
    assert not obj.watertight
    with pytest.raises(errors.NotWatertightError):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            objects.from_trimesh(open_mesh, strict=True)


def test_moved_transforms_frames_consistently():
    obj = objects.parallelepiped()
    th = 0.7
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    t = np.array([1.0, -2.0, 0.5])
    m = obj.moved(R, t, scale=3.0)
    assert np.allclose(m.points, 3 * obj.points @ R.T + t)
    assert np.allclose(m.normals, obj.normals @ R.T)
    assert np.allclose(m.tangents, obj.tangents @ R.T)
    assert np.isclose(m.rho, 3 * obj.rho)
    with pytest.raises(errors.InvalidParameterError):
        obj.moved(np.diag([1, 1, -1.0]))
    with pytest.raises(errors.InvalidParameterError):
        obj.moved(scale=0)
