"""The built-in objects ship as files (``objects/``); loading a file gives exactly what its
generator builds, so results on the built-ins do not depend on which one is used."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from reach_icr.errors import UnknownObjectError
from reach_icr.geometry import objects

FIELDS = ("points", "normals", "tangents", "neighbor_indptr", "neighbor_indices", "center", "source_index")


@pytest.mark.parametrize("name", list(objects.BUILTIN_FILES))
def test_file_equals_generator(name):
    loaded = objects.load_builtin(name)
    made = objects.BUILTIN_GENERATORS[name]()
    assert loaded.name == made.name == name
    for f in FIELDS:
        a, b = getattr(loaded, f), getattr(made, f)
        assert a.dtype == b.dtype and np.array_equal(a, b), f
    assert loaded.rho == made.rho and loaded.watertight == made.watertight
    if made.faces is None:
        assert loaded.faces is None
    else:
        assert np.array_equal(loaded.faces, made.faces)
    assert objects.get_object(name) is loaded


def test_files_are_plain_meshes_and_tables():
    folder = objects.objects_dir()
    assert (folder / "README.md").is_file()
    for name, file in objects.BUILTIN_FILES.items():
        path = folder / file
        if path.suffix == ".ply":  # any mesh tool reads it; float64 vertices in metres
            mesh = trimesh.load(path, force="mesh", process=False)
            assert mesh.is_watertight and len(mesh.vertices) == objects.load_builtin(name).n_points
        else:
            head = path.read_text().splitlines()[0]
            assert head == "x,y,nx,ny"
        assert name in (folder / "README.md").read_text()


def test_unknown_builtin():
    with pytest.raises(UnknownObjectError, match="unknown built-in object 'mug'"):
        objects.load_builtin("mug")
