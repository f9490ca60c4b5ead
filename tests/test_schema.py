"""Every command's JSON validates against reach_icr/planning/plan.schema.json (jsonschema)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

jsonschema = pytest.importorskip("jsonschema")

from reach_icr.planning.plan_json import SCHEMA_VERSION, load_schema  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _validator(name):
    schema = load_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator({**schema["$defs"][name], "$defs": schema["$defs"]})


def _run(*args, ok=(0,)):
    p = subprocess.run([sys.executable, "-m", "reach_icr", *map(str, args)], cwd=ROOT, capture_output=True,
                       text=True, timeout=900)
    assert p.returncode in ok, p.stderr[-2000:]
    return p


@pytest.fixture(scope="module")
def plan_json(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    _run("plan", "circle", "--hand", "planar3", "--directions", "12", "--pose-budget", "6", "--top", "2",
         "--quiet", "--json", out)
    return json.loads(out.read_text())


def test_plan_json_validates_and_its_robot_fields_are_right(plan_json):
    from reach_icr import defaults
    from reach_icr.geometry.objects import get_object
    from reach_icr.hand.model import load_hand

    _validator("plan").validate(plan_json)
    assert plan_json["schema_version"] == SCHEMA_VERSION and plan_json["units"] == {"length": "m", "angle": "rad"}
    assert plan_json["frames"]["palm"] == "palm" and plan_json["frames"]["urdf_root"] == "palm"
    obj, hand = get_object("circle"), load_hand("planar3")
    pts = np.c_[obj.points, np.zeros(obj.n_points)]
    for r in plan_json["results"]:
        assert set(r["joint_state"]) == set(hand.joint_names)
        for f in r["fingers"]:
            np.testing.assert_allclose(f["contact_points"], pts[f["region"]])
            np.testing.assert_allclose(np.linalg.norm(f["contact_normals"], axis=1), 1.0, atol=1e-9)
            # the tip point sits tip_radius off the initial contact, along its normal (IK tolerance)
            i = f["region"].index(f["initial_contact"])
            expected = np.asarray(f["contact_points"][i]) + f["tip_radius"] * np.asarray(f["contact_normals"][i])
            assert np.linalg.norm(np.asarray(f["tip_point"]) - expected) <= defaults.IK_TOLERANCE * (1 + 1e-6)
            assert f["tolerance_mm"] >= 0
            for name, q in zip(f["joint_names"], f["initial_configuration"]):
                assert r["joint_state"][name] == pytest.approx(q)


def test_the_other_commands_json_validates(tmp_path):
    _run("object", "circle", "--json", tmp_path / "object.json")
    _validator("object").validate(json.loads((tmp_path / "object.json").read_text()))
    _run("icr", "circle", "--random-grasp", "--fingers", "3", "--json", tmp_path / "icr.json")
    _validator("icr").validate(json.loads((tmp_path / "icr.json").read_text()))
    _run("optimal", "ellipse", "--random-grasp", "--fingers", "2", "--json", tmp_path / "optimal.json")
    _validator("optimal").validate(json.loads((tmp_path / "optimal.json").read_text()))
    _run("hand", "planar3", "--object", "circle", "--directions", "4", "--no-plan", "--json", tmp_path / "hand.json")
    _validator("hand").validate(json.loads((tmp_path / "hand.json").read_text()))


def test_database_commands_json_validates(tmp_path):
    import trimesh

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.cylinder(radius=0.025, height=0.08, sections=24).export(meshes / "cyl.stl")
    db = tmp_path / "g.db"
    small = ["--plan-option", "directions=8", "--plan-option", "rolls=2", "--plan-option", "pose_budget=3",
             "--plan-option", 'surface="vertices"']  # the file's vertices: fast (a schema test)
    _run("db", "build", "--hand", "allegro", "--objects", meshes, "--out", db, "--workers", "1", "--quiet",
         "--json", tmp_path / "build.json", *small)
    _validator("db_build").validate(json.loads((tmp_path / "build.json").read_text()))
    _run("db", "query", db, "--object", "cyl", "--json", tmp_path / "query.json", ok=(0, 3))
    _validator("db_query").validate(json.loads((tmp_path / "query.json").read_text()))
    _run("db", "stats", db, "--json", tmp_path / "stats.json")
    _validator("db_stats").validate(json.loads((tmp_path / "stats.json").read_text()))
    _run("db", "export", db, "--format", "jsonl", "--out", tmp_path / "export.jsonl")
    v = _validator("db_export_record")
    for line in (tmp_path / "export.jsonl").read_text().splitlines():
        v.validate(json.loads(line))


#: Every command whose JSON the tests above validate, with its schema definition. Benchmarks
#: (``bench ...``) write tables of measurements, not a machine contract, and are left out.
VALIDATED = {"plan": "plan", "object": "object", "icr": "icr", "optimal": "optimal", "hand": "hand",
             "db build": "db_build", "db query": "db_query", "db stats": "db_stats"}


def _json_commands(parser, prefix=()):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _json_commands(sub, (*prefix, name))
    if any("--json" in a.option_strings for a in parser._actions):
        yield " ".join(prefix)


def test_every_command_with_json_output_is_validated():
    from reach_icr.cli.main import build_parser

    commands = {c for c in _json_commands(build_parser()) if not c.startswith("bench")}
    assert commands == set(VALIDATED), commands ^ set(VALIDATED)
    defs = load_schema()["$defs"]
    assert all(d in defs for d in VALIDATED.values())
    # and db export's records (it writes JSON Lines with --out, not --json) have theirs
    assert "db_export_record" in defs


def test_plan_result_to_dict_carries_the_robot_fields_of_the_plan_json():
    """``PlanResult.to_dict()`` is the plan JSON (one builder: plan_json.robot_fields), with the
    tolerance and area recomputed here from the object, and it survives a JSON round trip."""
    from reach_icr.geometry.objects import get_object
    from reach_icr.hand.model import load_hand
    from reach_icr.icr.measures import region_area, region_tolerance
    from reach_icr.planning.plan_json import plan_document
    from reach_icr.planning.planner import PlanResult, plan

    res = plan("circle", "planar3", directions=12, pose_budget=6, top=2, seed=0)
    assert not res.empty, res.reason
    doc = res.to_dict()
    _validator("plan").validate(doc)
    obj, hand = get_object("circle"), load_hand("planar3")
    assert json.dumps(plan_document(res, hand, obj), sort_keys=True) == json.dumps(doc, sort_keys=True)
    for g, r in zip(res.results, doc["results"]):
        assert r["joint_state"] == g.initial_joint_state()
        for f, fd in zip(g.fingers, r["fingers"]):
            assert fd["tolerance_mm"] == pytest.approx(1e3 * region_tolerance(obj, f.region, f.initial_contact))
            assert fd["area_mm2"] == pytest.approx(1e3 * region_area(obj, f.region))  # 2D: a length [mm]
    back = PlanResult.from_dict(json.loads(json.dumps(doc)))
    assert _rounded(back.to_dict()) == _rounded(doc)  # the tip pose goes through a quaternion


def _rounded(x):
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v) for v in x]
    return round(x, 9) + 0.0 if isinstance(x, float) else x
