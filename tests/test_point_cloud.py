"""Point-cloud objects: kNN graph, manifold3d reconstruction, and a real plan on a sampled cloud.

Expectations are independent of the reconstruction: the analytic sphere, the generating mesh
(trimesh proximity queries), and the same object planned through other input types.
"""

import warnings

import numpy as np
import pytest
import trimesh

from reach_icr.errors import InvalidParameterError, NonFiniteInputError, ReachICRError, ReachICRWarning
from reach_icr.geometry.objects import get_object
from reach_icr.geometry.point_cloud import from_point_cloud, knn_graph, reconstruct_surface
from reach_icr.planning.planner import plan

SMALL = dict(fingers="thumb,index,middle", directions=6, rolls=4, pose_budget=3, top=2, seed=3)


def _cloud(mesh, n, seed=1):
    pts, face = trimesh.sample.sample_surface_even(mesh, n, seed=seed)
    return np.asarray(pts), np.asarray(mesh.face_normals[face])


@pytest.fixture(scope="module")
def sphere_cloud():
    return _cloud(trimesh.creation.icosphere(subdivisions=5, radius=0.05), 2500)


@pytest.fixture(scope="module")
def bottle_mesh():
    return get_object("bottle").to_trimesh()


def test_reconstruction_of_a_sphere_cloud_is_the_sphere(sphere_cloud):
    pts, nrm = sphere_cloud
    rec = reconstruct_surface(pts, nrm)
    mesh = trimesh.Trimesh(rec.vertices, rec.faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * 0.05**3, rel=0.03)
    assert np.max(np.abs(np.linalg.norm(rec.vertices, axis=1) - 0.05)) < rec.edge
    assert rec.coverage == pytest.approx(1.0, abs=1e-9)


def test_cloud_model_keeps_the_points_and_has_a_symmetric_knn_graph(sphere_cloud):
    pts, nrm = sphere_cloud
    obj = get_object((pts, 3.0 * nrm))  # normals are normalised
    assert obj.surface == "cloud" and obj.watertight and obj.faces is None
    np.testing.assert_array_equal(obj.points, pts)
    np.testing.assert_allclose(np.linalg.norm(obj.normals, axis=1), 1.0)
    np.testing.assert_allclose(obj.center, 0.0, atol=1e-3)
    assert obj.point_area.sum() == pytest.approx(4 * np.pi * 0.05**2, rel=0.03)
    ip, ix = obj.neighbor_indptr, obj.neighbor_indices
    rows = np.repeat(np.arange(obj.n_points), np.diff(ip))
    edges = set(zip(rows.tolist(), ix.tolist()))
    assert all((j, i) in edges for i, j in edges) and all(i != j for i, j in edges)
    _, nn = trimesh.points.PointCloud(pts).kdtree.query(pts, k=9)  # each point's 8 nearest are neighbours
    assert all((i, int(j)) in edges for i in range(0, len(pts), 97) for j in nn[i, 1:])


def test_knn_graph_does_not_join_the_two_faces_of_a_thin_plate():
    g = np.stack(np.meshgrid(np.linspace(0, 0.1, 20), np.linspace(0, 0.1, 20)), -1).reshape(-1, 2)
    pts = np.vstack([np.c_[g, np.full(len(g), 0.001)], np.c_[g, np.zeros(len(g))]])
    nrm = np.vstack([np.tile([0, 0, 1.0], (len(g), 1)), np.tile([0, 0, -1.0], (len(g), 1))])
    ip, ix = knn_graph(pts, nrm, k=8)
    rows = np.repeat(np.arange(len(pts)), np.diff(ip))
    assert len(ix) and np.all((rows < len(g)) == (ix < len(g)))


def test_partial_cloud_warns_and_is_not_called_closed(sphere_cloud):
    pts, nrm = sphere_cloud
    half = pts[:, 2] > 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obj = from_point_cloud(pts[half], nrm[half], name="cap")
    assert not obj.watertight
    assert any(issubclass(w.category, ReachICRWarning) and "partial" in str(w.message) for w in caught)
    # the visible cap is part of the reconstruction: every cloud point is near the mesh
    mesh = obj.to_trimesh()
    assert np.max(np.abs(trimesh.proximity.signed_distance(mesh, obj.points[::25]))) < 0.004


@pytest.mark.parametrize(
    ("points", "normals", "error"),
    [
        (np.zeros((10, 2)), np.zeros((10, 2)), InvalidParameterError),
        (np.zeros((5, 3)), np.ones((5, 3)), InvalidParameterError),
        (np.full((10, 3), np.nan), np.ones((10, 3)), NonFiniteInputError),
        (np.random.default_rng(0).normal(size=(20, 3)), np.zeros((20, 3)), InvalidParameterError),
    ],
)
def test_malformed_clouds_raise_one_error_each(points, normals, error):
    with pytest.raises(error):
        get_object((points, normals))


def test_inward_normals_are_refused_with_the_fix(sphere_cloud):
    pts, nrm = sphere_cloud
    with pytest.raises(InvalidParameterError, match="flip"):
        from_point_cloud(pts, -nrm)
    with pytest.raises(ReachICRError, match="pair"):
        get_object((pts, nrm, nrm))


def _tip_points(result, hand):
    out = []
    for g in result.results:
        P = np.asarray(g.palm_in_object)
        for f in g.fingers:
            tip, _ = hand.tip_in_palm(hand.finger(f.name), f.initial_configuration)
            out.append((f, P[:3, :3] @ tip + P[:3, 3]))
    return out


def test_plan_on_a_cloud_sampled_from_the_bottle(bottle_mesh):
    from reach_icr.hand.model import load_hand

    pts, nrm = _cloud(bottle_mesh, 2000)
    res = plan((pts, nrm), "allegro", **SMALL)
    assert not res.empty, res.reason
    hand = load_hand("allegro", fingers=SMALL["fingers"])
    for f, tip in _tip_points(res, hand):
        assert set(f.region.tolist()) <= set(range(len(pts)))
        contact = pts[f.initial_contact]
        # against the generating mesh, not the reconstruction: the contact is on the bottle and the
        # tip sits tip_radius outside it
        assert abs(trimesh.proximity.signed_distance(bottle_mesh, contact[None])[0]) < 1e-6
        depth = trimesh.proximity.signed_distance(bottle_mesh, tip[None])[0]  # > 0 inside (trimesh)
        assert depth < -0.5 * f.tip_radius
    cloud = from_point_cloud(pts, nrm)
    audit = res.audit(samples=20, object=cloud)
    assert all(a.fc_fraction == 1.0 and a.object_collisions == 0 for a in audit.grasps)


def test_trimesh_and_surface_model_inputs_plan_like_the_name(bottle_mesh):
    by_name = plan("bottle", "allegro", **SMALL)
    # a built-in plans on its own vertices; a Trimesh is a mesh, sampled by default: ask for its vertices
    for obj, surface in ((bottle_mesh, "vertices"), (get_object("bottle"), None)):
        other = plan(obj, "allegro", surface=surface, **SMALL)
        assert [g.grasp.tolist() for g in other.results] == [g.grasp.tolist() for g in by_name.results]
        assert [g.sizes for g in other.results] == [g.sizes for g in by_name.results]


def _write_ply(path, pts, nrm=None):
    props = "property float x\nproperty float y\nproperty float z\n"
    if nrm is not None:
        props += "property float nx\nproperty float ny\nproperty float nz\n"
    rows = pts if nrm is None else np.c_[pts, nrm]
    path.write_text(f"ply\nformat ascii 1.0\nelement vertex {len(pts)}\n{props}end_header\n"
                    + "".join(" ".join(f"{x:.9g}" for x in r) + "\n" for r in rows))


def test_cloud_files_plan_from_the_command_line(bottle_mesh, tmp_path):
    """A .ply of points with normals (and an .xyz table) is a point cloud for every command; the
    plan's JSON validates and its contact points are the file's rows."""
    import json
    import subprocess
    import sys

    jsonschema = pytest.importorskip("jsonschema")
    from reach_icr.planning.plan_json import load_schema

    pts, nrm = _cloud(bottle_mesh, 2000)
    _write_ply(tmp_path / "scan.ply", pts, nrm)
    np.savetxt(tmp_path / "scan.xyz", np.c_[pts, nrm])
    assert np.allclose(get_object(str(tmp_path / "scan.xyz")).points, pts)
    out = tmp_path / "plan.json"
    cmd = [sys.executable, "-m", "reach_icr", "plan", str(tmp_path / "scan.ply"), "--hand", "allegro",
           "--fingers", "thumb,index,middle", "--directions", "6", "--rolls", "4", "--pose-budget", "3",
           "--top", "1", "--quiet", "--json", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(out.read_text())
    schema = load_schema()
    jsonschema.Draft202012Validator({**schema["$defs"]["plan"], "$defs": schema["$defs"]}).validate(doc)
    assert doc["results"], doc["reason"]
    for f in doc["results"][0]["fingers"]:
        np.testing.assert_allclose(f["contact_points"], pts[f["region"]], atol=1e-6)  # the file's rows


def test_a_cloud_file_without_normals_is_one_clear_error(tmp_path):
    _write_ply(tmp_path / "bare.ply", np.random.default_rng(0).normal(size=(50, 3)))
    with pytest.raises(InvalidParameterError, match="normals"):
        get_object(str(tmp_path / "bare.ply"))


def test_a_one_view_cloud_plans_and_says_it_is_partial(bottle_mesh):
    """Points whose normals face a camera on +x (docs/point-clouds.md: what that guarantees)."""
    pts, nrm = _cloud(bottle_mesh, 4000)
    seen = nrm[:, 0] > -0.2
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        view = from_point_cloud(pts[seen], nrm[seen], name="view")
    assert not view.watertight and any("partial" in str(w.message) for w in caught)
    res = plan(view, "allegro", **SMALL)
    assert not res.empty, res.reason
    audit = res.audit(samples=20, object=view)
    assert all(a.fc_fraction == 1.0 and a.object_collisions == 0 for a in audit.grasps)
