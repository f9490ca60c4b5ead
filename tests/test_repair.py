"""Mesh repair's vectorised steps against numpy's own definitions."""

from __future__ import annotations

import numpy as np
import pytest

from reach_icr.geometry import repair


def _with_duplicates(seed: int, n: int = 3000) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v = rng.integers(-3, 4, size=(n, 3)).astype(float) * 0.5  # many exact repeats
    v[rng.random(n) < 0.3] = rng.normal(size=(1, 3))  # one repeated row
    v[rng.random(n) < 0.05, 0] = -0.0  # -0.0 equals 0.0 as np.unique compares rows
    v[rng.random(n) < 0.05, 1] = 0.0
    return v


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("float32", [False, True])
def test_first_duplicates_is_np_unique_first_occurrence(seed, float32):
    """Both paths: float64 rows, and float32-exact rows (an STL file's) sorted by their bits."""
    v = _with_duplicates(seed)
    if float32:
        v = v.astype(np.float32).astype(float)
    _, first, inverse = np.unique(v, axis=0, return_index=True, return_inverse=True)
    np.testing.assert_array_equal(repair.first_duplicates(v), first[inverse.reshape(-1)])


def test_face_areas2_is_the_cross_product_norm():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(200, 3))
    f = rng.integers(0, 200, size=(500, 3))
    tri = v[f]
    want = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    np.testing.assert_array_equal(repair._face_areas2(v, f), want)  # the same floats


def test_first_duplicates_of_unique_rows_is_identity():
    v = np.random.default_rng(4).normal(size=(500, 3))
    np.testing.assert_array_equal(repair.first_duplicates(v), np.arange(500))
    assert repair.first_duplicates(np.zeros((0, 3))).shape == (0,)


def test_compact_is_np_unique_of_the_faces():
    rng = np.random.default_rng(3)
    f = rng.integers(0, 400, size=(300, 3)) * 2  # every other vertex unused
    used, fc = repair._compact(f, 800)
    np.testing.assert_array_equal(used, np.unique(f))
    np.testing.assert_array_equal(used[fc], f)


def _trimesh_outward(v, f):
    """What outward_faces did with trimesh's own fix_normals (the reference)."""
    import trimesh

    mesh = trimesh.Trimesh(repair.unit_size(v), f, process=False, validate=False)
    trimesh.repair.fix_normals(mesh, multibody=False)
    return np.asarray(mesh.faces, dtype=np.int64)


@pytest.mark.parametrize("case", ["icosphere", "inverted", "box", "capsule", "shuffled", "open"])
def test_outward_faces_is_trimesh_fix_normals(case):
    import trimesh

    rng = np.random.default_rng(5)
    m = {"icosphere": trimesh.creation.icosphere(3), "box": trimesh.creation.box([0.1, 0.05, 0.02]),
         "capsule": trimesh.creation.capsule(0.05, 0.02)}.get(case, trimesh.creation.icosphere(2))
    v, f = np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)
    if case == "inverted":
        f = f[:, ::-1].copy()
    if case == "shuffled":  # some faces flipped: the winding is repaired first
        flip = rng.random(len(f)) < 0.3
        f[flip] = f[flip][:, ::-1]
    if case == "open":
        f = f[5:]
    got, watertight = repair.outward_faces(v, f)
    np.testing.assert_array_equal(got, _trimesh_outward(v, f))
    assert watertight is (case != "open")
    if watertight:
        assert repair.signed_volume(v, got) == pytest.approx(trimesh.Trimesh(v, got, process=False).volume, rel=1e-9)
