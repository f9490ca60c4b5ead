"""The sampled surface, mesh repair and regions in millimetres: known answers."""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

import reach_icr as ri
from reach_icr import errors
from reach_icr.geometry import objects
from reach_icr.icr.measures import region_area, region_centre, region_depths, region_tolerance

YCB = Path(__file__).resolve().parents[1].parent / "shared" / "objects" / "ycb"
needs_ycb = pytest.mark.skipif(not YCB.is_dir(), reason=f"the YCB test objects are not at {YCB} (a user's checkout "
                               "has no ../shared/objects/ycb)")


def sampled(mesh, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ReachICRWarning)
        return objects.from_trimesh(mesh, surface="sampled", **kw)


def components(obj) -> int:
    n = obj.n_points
    g = csr_matrix((np.ones(len(obj.neighbor_indices)), obj.neighbor_indices, obj.neighbor_indptr), shape=(n, n))
    return connected_components(g, directed=False)[0]


def edges(obj) -> np.ndarray:
    rows = np.repeat(np.arange(obj.n_points), np.diff(obj.neighbor_indptr))
    return np.column_stack([rows, obj.neighbor_indices])


# -- the sample ----------------------------------------------------------------------------------
def test_sphere_sample_is_even_and_its_normals_radial():
    obj = sampled(trimesh.creation.icosphere(4, radius=0.05))
    d = cKDTree(obj.points).query(obj.points, k=2)[0][:, 1]
    assert d.std() / d.mean() < 0.2
    assert d.min() >= obj.spacing * (1 - 1e-9)  # a Poisson-disk sample
    radial = obj.points / np.linalg.norm(obj.points, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.sum(radial * obj.normals, axis=1), -1, 1)))
    assert angle.max() < 1.0
    assert 3000 <= obj.n_points <= 6000  # the automatic spacing's target
    assert obj.surface == "sampled" and obj.source_index is None
    assert np.isclose(obj.point_area.sum(), obj.to_trimesh().area)


def test_cube_normals_lie_along_the_axes():
    obj = sampled(trimesh.creation.box((0.06, 0.06, 0.06)))
    assert np.allclose(np.abs(obj.normals).max(axis=1), 1.0, atol=1e-12)
    # and point outward: along the axis of the face the point lies on
    axis = np.argmax(np.abs(obj.normals), axis=1)
    assert np.allclose(obj.points[np.arange(obj.n_points), axis] * obj.normals[np.arange(obj.n_points), axis], 0.03)
    assert components(obj) == 1


def test_sample_is_deterministic_for_a_seed():
    m = trimesh.creation.capsule(height=0.06, radius=0.02)
    a, b, c = sampled(m, seed=3), sampled(m, seed=3), sampled(m, seed=4)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.neighbor_indices, b.neighbor_indices)
    assert not np.array_equal(a.points[:100], c.points[:100])


def test_explicit_spacing_and_guards():
    m = trimesh.creation.box((0.05, 0.05, 0.05))
    obj = sampled(m, spacing=0.004)
    assert obj.spacing == 0.004
    assert abs(obj.n_points - 0.58 * m.area / 0.004**2) < 0.1 * obj.n_points
    with pytest.raises(errors.InvalidParameterError, match="larger spacing"):
        sampled(m, spacing=1e-5)
    with pytest.raises(errors.InvalidParameterError, match="spacing"):
        sampled(m, spacing=-1.0)
    with pytest.raises(errors.InvalidParameterError, match="unknown surface"):
        objects.from_trimesh(m, surface="voxels")


def test_tip_radius_bounds_the_automatic_spacing():
    big = trimesh.creation.box((0.3, 0.3, 0.3))
    free, fine = sampled(big), sampled(big, tip_radius=0.012)
    assert free.spacing > 0.003 and math.isclose(fine.spacing, max(0.003, math.sqrt(0.58 * big.area / 8000)))


# -- the neighbour graph ---------------------------------------------------------------------------
def test_thin_plate_graph_never_joins_its_two_faces():
    plate = trimesh.creation.box((0.08, 0.06, 0.002))  # 2 mm thick
    obj = sampled(plate)
    assert 2.2 * obj.spacing > 0.002  # candidate pairs (within 2.2 spacings) do cross the wall
    e = edges(obj)
    top, bottom = obj.normals[:, 2] > 0.99, obj.normals[:, 2] < -0.99
    assert not np.any(top[e[:, 0]] & bottom[e[:, 1]])
    close = cKDTree(obj.points[top]).query(obj.points[bottom], distance_upper_bound=2.2 * obj.spacing)[0]
    assert np.isfinite(close).sum() > 100  # many pairs were candidates, none was kept
    assert components(obj) == 1  # joined over the rim, as the plate is


def test_mug_wall_and_handle_graph_follows_the_surface():
    outer = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=64)
    inner = trimesh.creation.cylinder(radius=0.037, height=0.1, sections=64)
    inner.apply_translation([0, 0, 0.005])  # a 3 mm wall, open at the top
    cup = trimesh.boolean.difference([outer, inner], engine="manifold")
    handle = trimesh.creation.torus(major_radius=0.02, minor_radius=0.004)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([0.0625, 0, 0])  # fused into the outer wall, not into the cavity
    obj = sampled(trimesh.util.concatenate([cup, handle]))
    e = edges(obj)
    r = np.linalg.norm(obj.points[:, :2], axis=1)
    wall = np.abs(obj.points[:, 2]) < 0.03  # away from rim and base
    inside, outside = wall & (r < 0.0385), wall & (r > 0.0385) & (r < 0.041)
    assert inside.sum() > 200 and outside.sum() > 200
    assert not np.any(inside[e[:, 0]] & outside[e[:, 1]])
    assert components(obj) == 1


# -- parts and faults ----------------------------------------------------------------------------
def two_boxes():
    a = trimesh.creation.box((0.06, 0.04, 0.04))
    b = trimesh.creation.box((0.04, 0.06, 0.04))
    b.apply_translation([0.02, 0.02, 0.0])
    return a, b


def test_union_of_overlapping_boxes_has_the_union_area():
    a, b = two_boxes()
    obj = sampled(trimesh.util.concatenate([a, b]))
    # by hand: a prism 40 mm high over the union of two rectangles (area 0.0039 m^2, perimeter 0.28 m)
    expected = 2 * 0.0039 + 0.28 * 0.04
    assert abs(obj.point_area.sum() - expected) < 0.02 * expected
    assert abs(obj.to_trimesh().area - expected) < 0.02 * expected  # collisions see the whole union
    # no sample lies inside either box
    for box in (a, b):
        depth = trimesh.proximity.signed_distance(box, obj.points)
        assert depth.max() < 1e-6
    assert components(obj) == 1


def test_vertices_surface_of_parts_keeps_outer_vertices_and_the_union_mesh():
    a, b = two_boxes()
    inner = trimesh.creation.box((0.01, 0.01, 0.01))  # wholly inside a
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ReachICRWarning)
        obj = objects.from_trimesh(trimesh.util.concatenate([a, b, inner]), surface="vertices")
    assert not np.any(np.all(np.abs(obj.points) <= 0.005 + 1e-12, axis=1))  # the inner box is gone
    assert np.isclose(obj.to_trimesh().area, 2 * 0.0039 + 0.28 * 0.04)


def test_far_parts_are_an_error_and_far_debris_is_dropped():
    a, _ = two_boxes()
    far = trimesh.creation.box((0.03, 0.03, 0.03))
    far.apply_translation([0.2, 0, 0])
    with pytest.raises(errors.SeparatePartsError, match=r"mm from the rest"):
        sampled(trimesh.util.concatenate([a, far]))
    speck = trimesh.creation.box((0.002, 0.002, 0.002))
    speck.apply_translation([0.2, 0, 0])
    with pytest.warns(errors.ReachICRWarning, match="far-off"):
        obj = objects.from_trimesh(trimesh.util.concatenate([a, speck]), surface="sampled")
    assert obj.points[:, 0].max() < 0.031


def test_stray_vertices_and_cancelling_normals_are_repaired(tmp_path):
    box = trimesh.creation.box((0.04, 0.04, 0.04))
    path = tmp_path / "stray.ply"
    trimesh.Trimesh(np.vstack([box.vertices, [[1, 1, 1]]]), box.faces, process=False).export(path)
    with pytest.warns(errors.ReachICRWarning, match="stray"):
        obj = objects.load_mesh(path)
    assert obj.n_points == 8
    assert obj.source_sha256 == __import__("hashlib").sha256(path.read_bytes()).hexdigest()
    # a fin: two faces back to back, so the normals around its tip cancel (was a hard error)
    tip = (box.vertices[0] + box.vertices[1]) / 2 + [-0.01, 0, 0]
    fin = trimesh.Trimesh(np.vstack([box.vertices, [tip]]), np.vstack([box.faces, [[0, 1, 8], [1, 0, 8]]]),
                          process=False)
    with pytest.warns(errors.ReachICRWarning, match="cancel"):
        obj = objects.from_trimesh(fin)
    assert np.isclose(np.linalg.norm(obj.normals[8]), 1.0)


def test_open_mesh_is_kept_with_outward_normals():
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    keep = box.face_normals[:, 2] < 0.5  # the lid removed
    flipped = box.faces[keep][:, ::-1]  # and every face wound inward
    with pytest.warns(errors.ReachICRWarning, match="not watertight"):
        obj = objects.from_trimesh(trimesh.Trimesh(box.vertices, flipped, process=False), surface="sampled")
    assert not obj.watertight
    assert np.all(np.sum(obj.points * obj.normals, axis=1) > 0)  # away from the centre


@pytest.mark.parametrize("size, word", [(50.0, "0.001 for a file in millimetres"), (0.002, "--object-scale")])
def test_implausible_scale_warns_and_names_object_scale(size, word):
    with pytest.warns(errors.ReachICRWarning, match=word):
        objects.from_trimesh(trimesh.creation.box((size, size, size)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", errors.ReachICRWarning)
        obj = objects.from_trimesh(trimesh.creation.box((50.0, 50.0, 50.0)), scale=0.001, surface="sampled")
    assert np.isclose(np.ptp(obj.points, axis=0).max(), 0.05, rtol=0.05)


def test_written_out_cross_and_norm_are_numpys_floats():
    """The sample's face normals and areas (hence its pool and points) do not change with the
    written-out cross product and norm."""
    from reach_icr.geometry import repair

    v = np.random.default_rng(8).normal(size=(1200, 3))
    f = np.arange(1200).reshape(400, 3)
    tri = v[f]
    c = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    np.testing.assert_array_equal(repair.face_cross(v, f), c)
    np.testing.assert_array_equal(repair.row_norms(c), np.linalg.norm(c, axis=1))


def test_mesh_center_is_trimeshs_center_of_mass_bit_for_bit():
    """The written-out centre of mass gives trimesh's floats exactly (the bottle's goldens depend on
    its last bits): built-in meshes, a moved ellipsoid far from the origin, a box, a torus."""
    from reach_icr.geometry.surface import mesh_center

    e = trimesh.creation.icosphere(4)
    e.apply_scale([0.04, 0.03, 0.02])
    e.apply_translation([3.1, -2.7, 0.9])
    meshes = [objects.get_object(n).to_trimesh() for n in ("bottle", "sphere", "cylinder", "parallelepiped")]
    meshes += [e, trimesh.creation.box((0.02, 0.05, 0.01)), trimesh.creation.torus(0.04, 0.01)]
    for m in meshes:
        want = trimesh.Trimesh(m.vertices, m.faces, process=False, validate=False).center_mass
        np.testing.assert_array_equal(mesh_center(np.asarray(m.vertices), np.asarray(m.faces), True), want)


def test_builtins_keep_their_vertices_and_can_be_sampled():
    b = objects.get_object("bottle")
    assert b.surface == "vertices" and b.n_points == 6842
    assert np.isclose(b.point_area.sum(), b.to_trimesh().area)
    s = objects.get_object("bottle", surface="sampled", spacing=0.004)
    assert s.surface == "sampled" and np.isclose(s.rho, b.rho) and np.allclose(s.center, b.center)
    with pytest.raises(errors.InvalidParameterError, match="2D contour"):
        objects.get_object("ellipse", surface="sampled")
    moved = s.moved(scale=2.0)
    assert np.isclose(moved.point_area.sum(), 4 * s.point_area.sum()) and moved.spacing == 2 * s.spacing
    assert np.isclose(moved.to_trimesh().area, 4 * s.to_trimesh().area)


@needs_ycb
@pytest.mark.parametrize("path", sorted(YCB.glob("*.obj")) if YCB.is_dir() else [], ids=lambda p: p.stem)
def test_ycb_scans_sample_connected_and_outward(path):
    obj = objects.load_mesh(path, surface="sampled", tip_radius=0.012)
    assert 3000 <= obj.n_points <= 6000
    assert components(obj) == 1
    mesh = obj.to_trimesh()
    assert not mesh.contains(obj.points + 1e-3 * obj.normals).any()


# -- regions in millimetres ---------------------------------------------------------------------
def flat_patch(**kw):
    square = trimesh.Trimesh([[-0.05, -0.05, 0], [0.05, -0.05, 0], [0.05, 0.05, 0], [-0.05, 0.05, 0]],
                             [[0, 1, 2], [0, 2, 3]], process=False)
    return sampled(square, **kw)


def test_tolerance_of_a_known_disc_on_a_flat_patch():
    obj = flat_patch(spacing=0.001)
    c = int(np.argmin(np.linalg.norm(obj.points, axis=1)))
    R = 0.015
    region = np.flatnonzero(np.linalg.norm(obj.points - obj.points[c], axis=1) <= R)
    t = region_tolerance(obj, region, c)
    assert R - obj.spacing < t <= 1.05 * R  # one spacing of resolution, and the graph's excess
    assert region_tolerance(obj, [c], c) == 0.0  # a one-point region allows no miss
    assert abs(region_area(obj, region) - np.pi * R**2) < 0.05 * np.pi * R**2
    # the same on a vertex grid
    grid = trimesh.creation.box((0.1, 0.1, 0.01))
    grid = grid.subdivide_to_size(0.001)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ReachICRWarning)
        v = objects.from_trimesh(grid)
    top = np.flatnonzero(v.points[:, 2] > 0.0049)
    c = top[np.argmin(np.linalg.norm(v.points[top, :2], axis=1))]
    region = top[np.linalg.norm(v.points[top] - v.points[c], axis=1) <= R]
    assert R - 0.0015 < region_tolerance(v, region, c) <= 1.1 * R


def test_region_centre_of_a_known_disc_from_a_seed_on_its_edge():
    obj = flat_patch(spacing=0.001)
    centre = np.array([0.01, -0.005, 0.0])
    R = 0.012
    region = np.flatnonzero(np.linalg.norm(obj.points - centre, axis=1) <= R)
    d = np.linalg.norm(obj.points[region] - centre, axis=1)
    edge = int(region[np.argmax(d)])  # the seed sits on the disc's rim: almost no tolerance there
    assert region_tolerance(obj, region, edge) < 2 * obj.spacing
    c = region_centre(obj, region, edge)
    assert np.linalg.norm(obj.points[c] - centre) < 2 * obj.spacing  # the disc's centre, to the sampling
    assert R - 2 * obj.spacing < region_tolerance(obj, region, c) <= 1.05 * R
    depth = region_depths(obj, region)  # distance to the nearest point outside: R - r, to the sampling
    assert np.all(np.abs(depth - (R - d)) < 2 * obj.spacing)
    assert region_tolerance(obj, region, c) <= depth.max()  # the bound the tolerance score relies on
    deepest = int(region[np.argmax(depth)])
    assert region_centre(obj, region, deepest) == deepest  # a seed already deepest is kept


def test_icr_result_reports_millimetres():
    b = objects.get_object("bottle")
    icr = ri.compute_icr(ri.primitive_wrenches(b, mu=0.6), ri.random_grasp(ri.primitive_wrenches(b, mu=0.6), 4))
    d = icr.to_dict()
    for i, reg in enumerate(icr.regions):
        assert np.isclose(d["area_mm2"][i], 1e6 * region_area(b, reg))
        assert np.isclose(d["tolerance_mm"][i], 1e3 * region_tolerance(b, reg, icr.grasp[i]))
        assert d["tolerance_mm"][i] >= 0 and (len(reg) > 1 or d["tolerance_mm"][i] == 0)


def test_same_object_at_two_tessellations_gives_regions_of_the_same_area():
    targets = np.array([[0.05, 0, 0], [-0.025, 0.035 * 0.866, 0], [-0.025, -0.035 * 0.866, 0], [0, 0, 0.025]])
    mean_area = []
    for subdivisions in (4, 6):  # 5120 and 81920 faces of one ellipsoid
        m = trimesh.creation.icosphere(subdivisions, radius=1.0)
        m = trimesh.Trimesh(m.vertices * [0.05, 0.035, 0.025], m.faces, process=False)
        areas = []
        for seed in range(12):
            obj = sampled(m, seed=seed, spacing=0.0025)
            w = ri.primitive_wrenches(obj, mu=0.5)
            icr = ri.compute_icr(w, cKDTree(obj.points).query(targets)[1], alpha=0.5)
            areas.append(sum(icr.area_mm2))
        mean_area.append(np.mean(areas))
    assert abs(mean_area[1] - mean_area[0]) < 0.15 * mean_area[0]


# -- command line ----------------------------------------------------------------------------------
def test_object_command_reproduces_the_sampled_points(tmp_path):
    import json
    import subprocess
    import sys

    path = tmp_path / "capsule.stl"
    trimesh.creation.capsule(height=0.06, radius=0.02).export(path)
    out = tmp_path / "o.json"
    cmd = [sys.executable, "-m", "reach_icr", "object", str(path), "--surface", "sampled", "--hand", "allegro",
           "--json", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    direct = objects.load_mesh(path, surface="sampled", tip_radius=0.012)
    assert np.array_equal(np.array(d["points"]), direct.points)
    assert d["surface"] == "sampled" and np.isclose(d["spacing_mm"], 1000 * direct.spacing)
    assert d["mesh_sha256"] == direct.source_sha256 and d["n_points"] == direct.n_points
    bad = subprocess.run([*cmd[:-2], "--spacing", "-2"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--spacing" in bad.stderr


def test_a_file_loaded_twice_is_the_same_model_until_it_changes(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box((0.06, 0.05, 0.04)).export(path)
    first = objects.load_mesh(path, surface="sampled", spacing=0.004)
    assert objects.load_mesh(path, surface="sampled", spacing=0.004) is first
    other = objects.load_mesh(path, surface="sampled", spacing=0.005)  # other options: another model
    assert other is not first and other.n_points < first.n_points
    trimesh.creation.box((0.08, 0.05, 0.04)).export(path)  # the file changed: loaded anew
    changed = objects.load_mesh(path, surface="sampled", spacing=0.004)
    assert changed.source_sha256 != first.source_sha256
    assert np.isclose(np.ptp(changed.points[:, 0]), 0.08, rtol=0.02)


def test_plan_names_the_scale_once_for_a_millimetre_file(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "mm.stl"
    trimesh.creation.box((60.0, 50.0, 40.0)).export(path)  # a 6 cm box written in millimetres
    p = subprocess.run([sys.executable, "-m", "reach_icr", "plan", str(path), "--hand", "allegro", "--quiet",
                        "--json", str(tmp_path / "p.json")], capture_output=True, text=True, timeout=600)
    assert p.returncode != 0 and not (tmp_path / "p.json").exists()
    assert p.stderr.count("--object-scale") == 2, p.stderr  # the warning once, and the size error
    assert "too large" in p.stderr.splitlines()[-1]
