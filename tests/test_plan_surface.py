"""The planner on mesh files: the sampled surface, millimetres and rechecking a plan from its JSON."""

import json

import numpy as np
import pytest
import trimesh

from reach_icr.geometry.objects import load_mesh
from reach_icr.hand.model import load_hand
from reach_icr.icr.measures import region_area, region_tolerance
from reach_icr.planning.plan_json import plan_document
from reach_icr.planning.planner import PlanResult, plan

SMALL = {"top": 2, "pose_budget": 3, "directions": 8, "rolls": 2, "seed": 0}


@pytest.fixture(scope="module")
def can(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "can.stl"
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=96).export(path)
    return path


@pytest.fixture(scope="module")
def planned(can):
    return plan(str(can), "allegro", **SMALL), plan(str(can), "allegro", score="volume", **SMALL)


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
    # the plan JSON (the CLI's document) carries the points and normals; a plan reads back from it
    doc = json.loads(json.dumps(plan_document(res, load_hand("allegro"), obj)))
    again = PlanResult.from_dict(doc)
    assert again.object_model == m
    for f, g in zip(res.best.fingers, again.best.fingers, strict=True):
        assert np.array_equal(g.points, f.points) and np.array_equal(g.normals, f.normals)
        assert g.tolerance_mm == f.tolerance_mm and g.area_mm2 == f.area_mm2


def test_default_score_ranks_by_the_smallest_finger_tolerance(planned):
    res, by_volume = planned
    assert res.parameters["score"] == "tolerance" and not res.empty, res.reason
    scores = [r.score for r in res.results]
    assert scores == sorted(scores, reverse=True)
    for r in res.results:
        assert r.score == min(f.tolerance_mm for f in r.fingers)
    for r in by_volume.results:  # --score volume: the product of the region sizes
        assert r.score == float(np.prod([len(x) for x in r.regions]))


def test_nominal_contacts_are_the_region_points_of_largest_tolerance(can, planned):
    """Each finger's nominal contact is its region's point of largest tolerance (brute force over
    the region; its IK solution the region point's own); the search's grasp is kept as seed_grasp
    (its Q0 is the guarantee's)."""
    res, _ = planned
    obj = load_mesh(can, surface="sampled", tip_radius=0.012)
    for r in res.results:
        assert r.seed_grasp is not None and len(r.seed_grasp) == len(r.grasp)
        for f in r.fingers:
            best = max(region_tolerance(obj, f.region, int(p)) for p in f.region)
            k = int(np.searchsorted(f.region, f.initial_contact))
            assert f.region[k] == f.initial_contact
            assert region_tolerance(obj, f.region, f.initial_contact) == pytest.approx(best, abs=1e-12)
            assert np.array_equal(f.initial_configuration, f.configurations[k])


def test_audit_of_a_mesh_plan_uses_the_planned_surface(can, planned):
    """The audit rebuilds the planner's surface of the file (not its vertices): every sampled
    placement holds."""
    res, _ = planned
    audit = res.audit(samples=10, object=str(can))
    assert audit.sound, audit.to_dict()
