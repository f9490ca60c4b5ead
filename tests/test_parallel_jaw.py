"""Parallel-jaw grippers (the Franka hand): jaw geometry, closing, the plan, the palm-pose tolerance."""

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from reach_icr.geometry import objects
from reach_icr.geometry.closure import grasp_quality, lp_force_closure
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.hand.collision import CollisionChecker
from reach_icr.hand.model import load_hand
from reach_icr.planning.jaw_model import (
    JAW_CONTACT_TOL,
    close_jaws,
    inverse_transforms,
    jaw_geometry,
    perturbations,
    perturbed_palms,
)
from reach_icr.planning.jaw_tolerance import candidate_contacts, certified, jaw_frame
from reach_icr.planning.planner import PlanResult, plan

YCB = Path(__file__).resolve().parents[2] / "shared" / "objects" / "ycb"


@pytest.fixture(scope="module")
def panda():
    return load_hand("panda_hand")


@pytest.fixture(scope="module")
def bottle_plan():
    return plan("bottle", "panda_hand", top=1)


def _urdf_mimic(hand):
    """``{follower: (leader, multiplier, offset)}`` read straight from the URDF."""
    out = {}
    for j in ET.parse(str(hand.urdf_path)).getroot().iter("joint"):
        m = j.find("mimic")
        if m is not None:
            out[j.get("name")] = (m.get("joint"), float(m.get("multiplier", 1)), float(m.get("offset", 0)))
    return out


def test_panda_is_a_coupled_parallel_jaw_and_the_allegro_is_not(panda):
    jaw = jaw_geometry(panda)
    assert jaw is not None and jaw.coupling is not None
    assert jaw_geometry(load_hand("allegro")) is None
    # the URDF's finger limits are 0..0.04 m each, and the pads meet at q = 0
    assert jaw.max_opening == pytest.approx(0.08, abs=1e-3)
    assert jaw.opening(jaw.lower) == pytest.approx(0.0, abs=1e-3)
    assert abs(jaw.axis @ panda.approach_direction) < 1e-9


def test_closing_on_a_sphere_touches_its_extreme_points_and_centres_the_jaws(panda):
    jaw = jaw_geometry(panda)
    ball = objects.sphere().moved(scale=0.6)  # radius 0.03 m
    R = float(np.linalg.norm(ball.points - ball.center, axis=1).max())
    for offset in (0.0, 0.006, -0.004):  # the open jaws (80 mm) clear the 60 mm ball
        palm = np.eye(4)  # palm frame = object frame, ball centre at the TCP shifted along the axis
        palm[:3, 3] = ball.center - jaw.tcp + offset * jaw.axis
        cl = close_jaws(jaw, ball.points, inverse_transforms(palm[None]))
        assert cl.valid[0]
        p1, p2 = ball.points[cl.contacts[0]]
        # brute force: the pads' rectangles see a cap of the sphere; its extreme points along a
        assert cl.opening[0] == pytest.approx(2 * R, abs=2e-3)
        assert (p2 - p1) @ jaw.axis == pytest.approx(cl.opening[0], abs=2 * JAW_CONTACT_TOL)
        assert cl.shift[0] == pytest.approx(-offset, abs=2e-3)  # the jaws centre on the ball
        assert cl.q[0, 0] == pytest.approx(cl.q[0, 1])  # mimic: both fingers equal


def _close_one_by_one(jaw, points, palm, tol=JAW_CONTACT_TOL):
    """The closing model written out for one palm pose (no batching, no gathering): pad 1 the
    smallest s inside its rectangle, pad 2 the largest; among the points within tol of it, the
    nearest to the pad's centre (lowest index on ties)."""
    X = (points - palm[:3, 3]) @ palm[:3, :3]
    s, u, v = X @ jaw.axis, X @ jaw.u, X @ jaw.v
    out = []
    for pad in range(2):
        cu, cv = jaw.face0[pad] @ jaw.u, jaw.face0[pad] @ jaw.v
        w, h = jaw.half_size
        idx = [i for i in range(len(points)) if abs(u[i] - cu) <= w and abs(v[i] - cv) <= h]
        if not idx:
            out.append(-1)
            continue
        key = s[idx] if pad == 0 else -s[idx]
        ext = min(key)
        touched = [i for i, k in zip(idx, key, strict=True) if k - ext <= tol]
        out.append(min(touched, key=lambda i: ((u[i] - cu) ** 2 + (v[i] - cv) ** 2, i)))
    return out


def test_batched_closing_matches_the_model_written_out_pose_by_pose(panda):
    jaw = jaw_geometry(panda)
    obj = objects.get_object("bottle")
    rng = np.random.default_rng(5)
    palms = []
    for _ in range(12):
        palm = np.eye(4)
        palm[:3, :3] = perturbations(1, 0.0, 0.6, seed=int(rng.integers(1 << 30)))[0, :3, :3]
        palm[:3, 3] = obj.center - palm[:3, :3] @ jaw.tcp + rng.normal(scale=0.01, size=3)
        palms.append(palm)
    cl = close_jaws(jaw, obj.points, inverse_transforms(np.array(palms)))
    for b, palm in enumerate(palms):
        assert cl.contacts[b].tolist() == _close_one_by_one(jaw, obj.points, palm)


def test_certified_candidates_hold_every_contact_of_random_palm_errors(panda, bottle_plan):
    """The certificate's candidate sets against sampling: every palm error within (t, r), for
    bounds below, at and well above the planned tolerance, closes on candidate contacts."""
    best = bottle_plan.best
    obj = objects.get_object("bottle")
    jaw = jaw_geometry(panda)
    fr = jaw_frame(jaw, obj.points, best.palm_in_object)
    tol = best.parallel_jaw["palm_pose_tolerance"]
    t0, r0 = tol["translation_mm"] * 1e-3, np.radians(tol["rotation_deg"])
    for k, (t, r) in enumerate([(t0, r0), (0.5 * t0, 2 * r0), (3 * t0, 0.0), (0.0, 3 * r0), (0.002, 0.02)]):
        cand = candidate_contacts(jaw, fr, t, r)
        if cand is None:
            continue
        palms = perturbed_palms(best.palm_in_object, jaw.tcp, perturbations(400, t, r, seed=100 + k))
        cl = close_jaws(jaw, obj.points, inverse_transforms(palms))
        assert cl.valid.all()
        assert cand[0][cl.contacts[:, 0]].all() and cand[1][cl.contacts[:, 1]].all()
    masks = np.zeros((2, obj.n_points), bool)
    for k in range(2):
        masks[k, best.regions[k]] = True
    assert certified(jaw, fr, masks, t0, r0)
    assert tol["certified"] and tol["samples"] > 0


def test_panda_plans_the_bottle_with_mimic_coupled_configurations_and_fk_on_the_contacts(panda, bottle_plan):
    assert not bottle_plan.empty, bottle_plan.reason
    best = bottle_plan.best
    obj = objects.get_object("bottle")
    mimic = _urdf_mimic(panda)
    left, right = best.fingers
    ql, qr = float(left.initial_configuration[0]), float(right.initial_configuration[0])
    if right.joint_names == left.joint_names:  # the hand model shares the mimicked joint
        assert ql == qr
    else:
        leader, k, o = mimic[right.joint_names[0]]
        assert leader == left.joint_names[0]
        assert qr == pytest.approx(k * ql + o, abs=1e-12)
    jaw = jaw_geometry(panda)
    for f, q, p in zip(panda.fingers, (ql, qr), best.grasp, strict=True):
        tip, pad = panda.tip_in_palm(f, [q])  # independent FK (Pinocchio)
        face_in_palm = tip + f.tip_radius * pad
        face = best.palm_in_object[:3, :3] @ face_in_palm + best.palm_in_object[:3, 3]
        d = obj.points[p] - face
        axis = best.palm_in_object[:3, :3] @ jaw.axis
        assert abs(d @ axis) <= JAW_CONTACT_TOL + 1e-9  # the pad's face touches its contact
        lateral = d - (d @ axis) * axis
        assert np.all(np.abs([lateral @ (best.palm_in_object[:3, :3] @ jaw.u),
                              lateral @ (best.palm_in_object[:3, :3] @ jaw.v)]) <= jaw.half_size + 1e-9)
    j = best.parallel_jaw
    assert j["opening_m"] == pytest.approx(jaw.opening([ql, qr]), abs=1e-9)
    assert 0 < j["opening_m"] <= 0.08
    assert best.finger(left.name).region.size >= 1
    # JSON round trip keeps the jaw entry
    again = PlanResult.from_dict(json.loads(json.dumps(bottle_plan.to_dict())))
    assert again.best.parallel_jaw == j


def test_palm_pose_tolerance_holds_on_fresh_random_palm_errors(panda, bottle_plan):
    best = bottle_plan.best
    obj = objects.get_object("bottle")
    p = bottle_plan.parameters
    wset = primitive_wrenches(obj, mu=p["mu"], n_edges=p["edges"], n_layers=p["layers"], contact="soft",
                              mu_torsion=p["mu_torsion"])
    tol = best.parallel_jaw["palm_pose_tolerance"]
    t, r = tol["translation_mm"] * 1e-3, np.radians(tol["rotation_deg"])
    jaw = jaw_geometry(panda)
    deltas = perturbations(1000, t, r, seed=987654)
    palms = perturbed_palms(best.palm_in_object, np.asarray(best.parallel_jaw["tcp_in_palm"]), deltas)
    cl = close_jaws(jaw, obj.points, inverse_transforms(palms))
    checker = CollisionChecker(panda, obj)
    regions = [set(r.tolist()) for r in best.regions]
    threshold = p["alpha"] * best.quality
    pairs = set()
    for b in range(len(palms)):
        assert cl.valid[b]
        i, k = cl.contacts[b]
        assert i in regions[0] and k in regions[1]
        pairs.add((int(i), int(k)))
        if b < 20:  # FK + collision of the closed hand at the centred palm
            T = palms[b].copy()
            T[:3, 3] += T[:3, :3] @ (jaw.axis * cl.shift[b])
            Tinv = np.linalg.inv(T)
            assert checker.static_free(Tinv)
            for f, q in zip(panda.fingers, cl.q[b], strict=True):
                assert checker.finger_free(f, [q], Tinv)
    W = np.array([wset.of(list(pr)) for pr in sorted(pairs)])
    fc, _ = lp_force_closure(W)
    assert fc.all()
    assert min(grasp_quality(w) for w in W) >= threshold * (1 - 1e-9)


def test_point_contacts_on_the_panda_explain_why_nothing_is_found():
    res = plan("bottle", "panda_hand", contact="point")
    assert res.empty and "soft" in res.reason


def test_cli_plan_panda_reports_regions_tolerance_and_opening(tmp_path):
    out = tmp_path / "p.json"
    r = subprocess.run([sys.executable, "-m", "reach_icr", "plan", "bottle", "--hand", "panda_hand",
                        "--contact", "soft", "--top", "1", "--audit", "60",
                        "--quiet", "--json", str(out)], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert "palm-pose tolerance" in r.stdout and "jaw opening" in r.stdout
    assert "audit rank 1: 60 placements" in r.stdout and "audit: sound" in r.stdout
    d = json.loads(out.read_text())
    res = d["results"][0]
    assert set(res["parallel_jaw"]["palm_pose_tolerance"]) >= {"translation_mm", "rotation_deg", "samples"}
    assert d["parameters"]["contact"] == "soft" and d["parameters"]["gripper"] == "parallel_jaw"
    assert len(res["regions"]) == 2
    audit = d["audit"]["grasps"][0]
    assert d["audit"]["sound"] and audit["n_checked"] == 60 and audit["outside_regions"] == 0


def test_jaw_audit_closes_the_jaws_from_palm_errors_within_the_tolerance(bottle_plan):
    audit = bottle_plan.audit(samples=150, seed=4)
    g = audit.grasps[0]
    assert g.n_checked == 150 and not g.exhaustive
    assert g.outside_regions == 0 and g.fc_fraction == 1.0 and g.quality_fraction == 1.0
    assert g.lp_disagreements == 0 and g.object_collisions == 0 and g.finger_contacts == 0
    assert audit.sound


@pytest.mark.slow
@pytest.mark.skipif(not YCB.is_dir(), reason="../shared/objects/ycb/ (YCB development objects) is absent")
def test_panda_plans_a_ycb_object():
    res = plan(str(YCB / "005_tomato_soup_can.obj"), "panda_hand", top=1)
    assert not res.empty, res.reason
    assert res.best.parallel_jaw["opening_m"] <= 0.08


def test_panda_extended_regions_keep_the_certified_tolerance():
    res = plan("bottle", "panda_hand", top=1, extend="certified")
    assert not res.empty, res.reason
    best = res.best
    assert best.extension == "certified"
    obj = objects.get_object("bottle")
    jaw = jaw_geometry(load_hand("panda_hand"))
    tol = best.parallel_jaw["palm_pose_tolerance"]
    masks = np.zeros((2, obj.n_points), bool)
    for k in range(2):
        masks[k, best.regions[k]] = True
    fr = jaw_frame(jaw, obj.points, best.palm_in_object)
    assert certified(jaw, fr, masks, tol["translation_mm"] * 1e-3, np.radians(tol["rotation_deg"]))
    assert res.audit(samples=60, seed=2).sound
