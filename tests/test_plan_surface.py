"""The planner on mesh files: the sampled surface, millimetres and rechecking a plan from its JSON."""

import json

import numpy as np
import pytest
import trimesh

from reach_icr.geometry.objects import load_mesh
from reach_icr.icr.measures import region_area, region_tolerance
from reach_icr.planning.planner import PlanResult, plan

SMALL = {"top": 2, "pose_budget": 3, "directions": 8, "rolls": 2, "seed": 0}


@pytest.fixture(scope="module")
def can(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "can.stl"
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=96).export(path)
    return path


@pytest.fixture(scope="module")
def planned(can):
    return plan(str(can), "allegro", **SMALL), plan(str(can), "allegro", score="tolerance", **SMALL)


def test_plan_on_a_mesh_file_uses_the_sampled_surface_and_reports_mm(can, planned):
    res, _ = planned
    assert not res.empty, res.reason
    obj = load_mesh(can, surface="sampled", tip_radius=0.012)  # what `reach-icr object --hand allegro` gives
    m = res.object_model
    assert m["surface"] == "sampled" and m["n_points"] == obj.n_points
    assert np.isclose(m["spacing_mm"], 1000 * obj.spacing) and m["mesh_sha256"] == obj.source_sha256
    assert np.allclose(m["center"], obj.center) and np.isclose(m["rho"], obj.rho)
    for f in res.best.fingers:
        assert np.array_equal(f.points, obj.points[f.region]) and np.array_equal(f.normals, obj.normals[f.region])
        assert np.isclose(f.area_mm2, 1e6 * region_area(obj, f.region))
        assert np.isclose(f.tolerance_mm, 1e3 * region_tolerance(obj, f.region, f.initial_contact))
    again = PlanResult.from_dict(json.loads(json.dumps(res.to_dict())))
    assert again.object_model == m
    assert np.allclose(again.best.fingers[0].points, res.best.fingers[0].points)
    assert again.best.fingers[0].tolerance_mm == res.best.fingers[0].tolerance_mm


def test_tolerance_score_ranks_by_the_smallest_finger_tolerance(planned):
    _, res = planned
    assert not res.empty, res.reason
    scores = [r.score for r in res.results]
    assert scores == sorted(scores, reverse=True)
    for r in res.results:
        assert r.score == min(f.tolerance_mm for f in r.fingers)
