import json
import subprocess
import sys

import pytest


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "reach_icr", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def test_icr_json_contract(tmp_path):
    out = tmp_path / "icr.json"
    p = cli("icr", "bottle", "--random-grasp", "--fingers", "4", "--mu", "0.6", "--seed", "1",
            "--audit", "50", "--json", str(out))
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    for key in ("grasp", "quality", "alpha", "test", "regions", "volume", "audit", "timing_s"):
        assert key in d
    assert d["test"] == "vertex" and "icr" in d["timing_s"]
    sizes = [len(r) for r in d["regions"]]
    prod = 1
    for s in sizes:
        prod *= s
    assert d["volume"] == prod
    assert all(g in r for g, r in zip(d["grasp"], d["regions"]))
    assert d["audit"]["quality_fraction"] == 1.0


def test_object_json_contract(tmp_path):
    out = tmp_path / "obj.json"
    p = cli("object", "ellipse", "--wrenches", "--mu", "0.45", "--json", str(out))
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    for key in ("name", "dim", "n_points", "points", "normals", "neighbors", "center", "rho", "wrenches"):
        assert key in d
    assert d["n_points"] == 60 and len(d["wrenches"]) == 60 and len(d["wrenches"][0]) == 6
    assert len(d["wrenches"][0][0]) == 3


@pytest.mark.parametrize(
    "args,needle",
    [
        (["icr", "ellipse", "--grasp", "0,1", "--mu", "0.45"], "not force closure"),
        (["icr", "ellipse", "--grasp", "0,0"], "repeats"),
        (["icr", "ellipse", "--grasp", "0,99"], "out of range"),
        (["icr", "ellipse", "--grasp", "x,y"], "comma-separated"),
        (["icr", "teapot-nope", "--grasp", "0,1"], "unknown object"),
        (["icr", "ellipse", "--grasp", "0,30", "--mu", "-0.5"], "mu"),
        (["icr", "ellipse", "--grasp", "0,30", "--alpha", "0"], "alpha"),
        (["icr", "ellipse", "--grasp", "0,30", "--alpha", "nan"], "alpha"),
        (["icr", "ellipse", "--grasp", "0,30", "--test", "magic"], "invalid choice"),
        (["icr", "ellipse"], "required"),
    ],
)
def test_bad_input_is_one_line_and_nonzero(args, needle):
    p = cli(*args)
    assert p.returncode != 0
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert len(lines) == 1, p.stderr
    assert needle in lines[0]
    assert "Traceback" not in p.stderr


def test_unreadable_mesh_file(tmp_path):
    bad = tmp_path / "broken.stl"
    bad.write_bytes(b"solid nothing\nthis is not an stl\n")
    empty = tmp_path / "empty.obj"
    empty.write_text("")
    for f in (bad, empty):
        p = cli("icr", str(f), "--random-grasp", "--fingers", "3")
        assert p.returncode != 0
        assert len(p.stderr.strip().splitlines()) == 1, p.stderr
        assert "Traceback" not in p.stderr


def test_mesh_file_runs_end_to_end(tmp_path):
    import trimesh

    path = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2, radius=0.04).export(path)
    p = cli("icr", str(path), "--random-grasp", "--fingers", "3", "--mu", "0.5", "--json", str(tmp_path / "o.json"))
    assert p.returncode == 0, p.stderr
    assert json.loads((tmp_path / "o.json").read_text())["volume"] >= 1
