"""The seeded test shapes of the objects benchmark (reach_icr/bench/shapes.py)."""

import numpy as np
import trimesh

from reach_icr.bench.shapes import KINDS, MAX_SIZE, MIN_SIZE, generate_shapes


def test_at_least_40_seeded_shapes_of_every_kind_and_size():
    shapes = generate_shapes(per_kind=4, seed=0)
    assert len(shapes) >= 40
    assert {name.split("-")[0] for name, _ in shapes} == set(KINDS)
    for name, mesh in shapes:
        kind = name.split("-")[0]
        # the largest extent in the shape's own frame: of its oriented bounding box
        size = float(np.max(mesh.bounding_box_oriented.primitive.extents))
        assert MIN_SIZE * 0.99 <= size <= MAX_SIZE * 1.01, (name, size)
        if kind == "lowpoly":
            assert len(mesh.vertices) < 200
        if kind == "multipart":
            assert len(mesh.split(only_watertight=False)) > 1  # given as separate bodies
        else:
            assert mesh.is_watertight, name
    again = generate_shapes(per_kind=4, seed=0)
    assert all(np.array_equal(a.vertices, b.vertices) for (_, a), (_, b) in zip(shapes, again))
    other = generate_shapes(per_kind=1, seed=1, kinds=("box",))
    assert not np.allclose(other[0][1].extents, shapes[0][1].extents)
    assert isinstance(shapes[0][1], trimesh.Trimesh)
