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


def test_bench_objects_prints_a_row_per_object_and_the_summary(tmp_path, capsys):
    """``reach-icr bench objects`` on two meshes (one planned, one not a mesh): rows, reason, summary."""
    import json

    from reach_icr.cli import main

    good = tmp_path / "can.stl"
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=32).export(good)
    bad = tmp_path / "broken.stl"
    bad.write_text("solid nothing\nendsolid nothing\n")
    small = ["top=1", "pose_budget=2", "directions=4", "rolls=2", "search_time=0"]
    out = tmp_path / "bench.json"
    rc = main(["bench", "objects", "--objects", str(good), str(bad), "--json", str(out),
               *[a for kv in small for a in ("--plan-option", kv)]])
    assert rc == 0
    text = capsys.readouterr().out
    rows = json.loads(out.read_text())["rows"]
    summ = json.loads(out.read_text())["summary"]
    by = {r["object"]: r for r in rows}
    assert set(by) == {"can", "broken"} and summ["objects"] == 2
    assert not by["broken"]["success"] and by["broken"]["reason"].startswith("MeshLoadError")
    assert summ["planned"] == sum(r["success"] for r in rows)
    if by["can"]["success"]:  # its measures are the best pose's, finger by finger
        assert len(by["can"]["tolerance_mm"]) == len(by["can"]["area_mm2"]) == 4
        assert summ["median_min_tolerance_mm"] == min(by["can"]["tolerance_mm"])
    assert "| can |" in text and "| broken |" in text and f"planned {summ['planned']} of 2" in text
