"""Finger clearance over whole regions: the certified check against brute force with another
library (coal through Pinocchio), conflict resolution, mimic joints and whole-hand states."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from reach_icr import defaults
from reach_icr.errors import CoupledJointsError, InvalidParameterError
from reach_icr.hand.clearance import check_clearance, clearance_model, resolve_conflicts
from reach_icr.hand.joint_state import HandJoints
from reach_icr.hand.model import load_hand
from reach_icr.hand.recheck import CoalRecheck

TOY = Path(__file__).parent / "data" / "toy2.toml"
MARGIN = defaults.FINGER_CLEARANCE


@pytest.fixture(scope="module")
def toy():
    return load_hand(TOY)


def _toy_regions(n=19, reach=0.9):
    """Finger a leans right (negative angles), b leans left: tips meet past ~0.37 rad each,
    a link nears the palm past ~0.78 rad. Points 0..n-1 (a) and n..2n-1 (b) on a path graph,
    initial contacts upright (angle 0)."""
    qa = -np.linspace(0.0, reach, n)[:, None]
    qb = np.linspace(0.0, reach, n)[:, None]
    regions = [np.arange(n), np.arange(n, 2 * n)]
    nb = [[p - 1, p + 1] for p in range(2 * n)]
    nb = [[q for q in row if 0 <= q < 2 * n and (q < n) == (p < n)] for p, row in enumerate(nb)]
    indptr = np.cumsum([0] + [len(r) for r in nb])
    indices = np.array([q for row in nb for q in row])
    return regions, [qa, qb], (0, n), (indptr, indices)


def _brute_force(recheck, hand, confs):
    """Every point pair and every point against the palm, no bounds, coal distances."""
    a, b = hand.finger_names
    pairs = {
        (i, j)
        for (i, qi), (j, qj) in itertools.product(enumerate(confs[0]), enumerate(confs[1]))
        if recheck.min_distance({a: qi, b: qj}, static=False) < MARGIN
    }
    static = {
        (f, i)
        for f, name in enumerate(hand.finger_names)
        for i, q in enumerate(confs[f])
        if recheck.min_distance({name: q}) < MARGIN
    }
    return pairs, static


def test_toy_check_is_exact_against_brute_force(toy):
    model = clearance_model(toy)
    assert model.skipped_pairs == ()  # nothing touches by design in the toy
    _, confs, _, _ = _toy_regions()
    chk = check_clearance(model, confs)
    pairs, static = _brute_force(CoalRecheck(toy, skip_adjacent=False), toy, confs)
    assert pairs and static  # the regions were chosen so that some must collide
    assert {(i, j) for _, i, _, j in chk.pair_conflicts.tolist()} == pairs
    assert {tuple(x) for x in chk.static_conflicts.tolist()} == static
    c = chk.counts
    assert c.pairs == 19 * 19 and c.colliding == len(pairs)
    assert c.cleared_by_link_bounds > 0 and c.tested_exactly > 0
    assert c.cleared_by_region_bounds + c.cleared_by_link_bounds + c.tested_exactly == c.pairs


def test_toy_regions_apart_are_cleared_by_bounds_alone(toy):
    model = clearance_model(toy)
    _, confs, _, _ = _toy_regions(reach=0.2)  # both lean a little: never near each other
    chk = check_clearance(model, confs)
    assert chk.clear and chk.counts.cleared_by_region_bounds == chk.counts.pairs
    assert chk.counts.exact_calls == 0


def test_toy_resolution_leaves_every_pair_clear(toy):
    model = clearance_model(toy)
    regions, confs, initial, graph = _toy_regions()
    res = resolve_conflicts(model, regions, confs, initial, graph)
    assert res.feasible and res.after.clear and not res.before.clear
    assert sum(res.removed) > 0
    for r, p in zip(res.regions, initial):
        assert p in r
        assert np.all(np.diff(r) == 1)  # still a connected piece of the path around the contact
    pairs, static = _brute_force(CoalRecheck(toy, skip_adjacent=False), toy, res.configurations)
    assert not pairs and not static
    # known optimum: the conflicts are monotone in both angles, so the best connected regions
    # are prefixes [0, i) x [0, j); the greedy keeps at least half of the best volume
    recheck = CoalRecheck(toy, skip_adjacent=False)

    def prefix_clear(i, j):  # monotone: the last pair and the last points decide
        qa, qb = confs[0][i - 1], confs[1][j - 1]
        return min(recheck.min_distance({"a": qa, "b": qb}, static=False), recheck.min_distance({"a": qa}),
                   recheck.min_distance({"b": qb})) >= MARGIN

    best = max(i * j for i in range(1, 20) for j in range(1, 20) if prefix_clear(i, j))
    got = len(res.regions[0]) * len(res.regions[1])
    assert best / 2 <= got <= best


def test_toy_reseeding_keeps_points_another_posture_clears(toy):
    model = clearance_model(toy)
    regions, confs, initial, graph = _toy_regions()

    def lean_away(finger, point):  # a posture that clears the other finger (another IK solution)
        yield np.array([0.3 if finger == 0 else -0.3])

    res = resolve_conflicts(model, regions, confs, initial, graph, alternatives=lean_away)
    assert res.reseeded > 0 and res.feasible and res.after.clear
    assert sum(res.removed) == 0  # every conflicting point was given a clear posture
    pairs, static = _brute_force(CoalRecheck(toy, skip_adjacent=False), toy, res.configurations)
    assert not pairs and not static


def test_conflicting_initial_contacts_are_reported_infeasible(toy):
    model = clearance_model(toy)
    regions, confs, _, graph = _toy_regions()
    res = resolve_conflicts(model, regions, confs, (18, 37), graph)  # both fully leaning
    assert not res.feasible and not res.after.clear


def test_bad_input_is_a_clear_error(toy):
    model = clearance_model(toy)
    regions, confs, _, graph = _toy_regions()
    with pytest.raises(InvalidParameterError, match="one configuration array per finger"):
        check_clearance(model, confs[:1])
    with pytest.raises(InvalidParameterError, match="not in the region"):
        resolve_conflicts(model, regions, confs, (0, 0), graph)
    with pytest.raises(InvalidParameterError, match="margin"):
        clearance_model(toy, margin=-1.0)


# --- mimic joints and whole-hand joint states -----------------------------------------------
def test_franka_second_finger_is_driven_by_its_leader():
    hand = load_hand("panda_hand")
    assert hand.coupled_fingers == (("left", "right"),)
    right = hand.finger("right")
    assert right.mimic == (("panda_finger_joint2", "panda_finger_joint1", 1.0, 0.0),)
    # independent expectation: the URDF without mimic, both finger joints set by hand
    full = pin.buildModelFromUrdf(str(hand.urdf_path))
    data = full.createData()
    for v in (0.0, 0.013, 0.04):
        q = pin.neutral(full)
        for name in ("panda_finger_joint1", "panda_finger_joint2"):
            q[full.joints[full.getJointId(name)].idx_q] = v
        pin.framesForwardKinematics(full, data, q)
        palm = data.oMf[full.getFrameId("panda_hand")]
        for f in hand.fingers:
            tip = palm.inverse() * data.oMf[full.getFrameId(f.tip_frame)]
            expect = tip.translation + tip.rotation @ f.tip_offset
            got, _ = hand.tip_in_palm(f, [v])  # each finger in terms of its actuated joint
            np.testing.assert_allclose(got, expect, atol=1e-12)


def test_whole_hand_state_round_trips_through_json_with_the_coupling():
    hand = load_hand("panda_hand", fingers="left")
    joints = HandJoints.from_hand(hand)
    state = hand.joint_state({"left": [0.021]})
    assert state == {"panda_finger_joint1": 0.021, "panda_finger_joint2": 0.021}
    back = HandJoints.from_dict(json.loads(json.dumps(joints.to_dict())))
    assert back == joints
    again = json.loads(json.dumps(state))
    back.check(again)
    np.testing.assert_allclose(back.finger_q(again, "right"), [0.021])
    again["panda_finger_joint2"] = 0.03
    with pytest.raises(CoupledJointsError, match="leader"):
        back.check(again)
    with pytest.raises(CoupledJointsError, match="share joint"):
        hand.joint_state({"left": [0.01], "right": [0.02]})


def test_allegro_state_names_every_joint_resting_fingers_included():
    hand = load_hand("allegro", fingers="thumb,index,middle")
    state = hand.joint_state({"index": [0.1, 0.2, 0.3, 0.4]})
    assert len(state) == 16 and list(state) == list(hand.joint_names)
    ring = hand.finger("ring")
    assert [state[n] for n in ring.joint_names] == ring.rest.tolist()
    assert [state[f"joint_{k}.0"] for k in range(4)] == [0.1, 0.2, 0.3, 0.4]



def test_coupled_fingers_pair_only_at_one_value_of_their_shared_joint():
    hand = load_hand("panda_hand")
    model = clearance_model(hand)
    q = np.array([[0.02], [0.025], [0.03]])
    chk = check_clearance(model, [q, q])
    # independent expectation: a pair is attainable only when both fingers ask the same opening
    expected = {(i, j) for i in range(3) for j in range(3) if i != j}
    assert {(i, j) for _, i, _, j in chk.pair_conflicts.tolist()} == expected
    assert chk.counts.coupling_conflicts == 6
    graph = (np.array([0, 1, 3, 4, 5, 7, 8]), np.array([1, 0, 2, 1, 4, 3, 5, 4]))
    res = resolve_conflicts(model, [np.arange(3), np.arange(3, 6)], [q, q], (0, 3), graph)
    assert res.feasible and res.after.clear
    for qa in res.configurations[0]:
        for qb in res.configurations[1]:
            hand.joint_state({"left": qa, "right": qb})  # raises if the coupling were broken


# --- the planner: clearance as a stage, the audit ------------------------------------------
SMALL = dict(fingers="thumb,index,middle", directions=6, rolls=4, pose_budget=3, top=2, seed=3)


@pytest.fixture(scope="module")
def bottle_plan():
    from reach_icr.planning.planner import plan

    return plan("bottle", "allegro", **SMALL)


def _every_pair_distance(grasp, hand) -> float:
    """Brute force over every pair of region points of two fingers and every point against the
    palm and the resting fingers, coal through Pinocchio (not the path that pruned the regions);
    the smallest distance seen [m]."""
    recheck = CoalRecheck(hand)
    best = np.inf
    for a, fa in enumerate(grasp.fingers):
        for qa in fa.configurations:
            best = min(best, recheck.min_distance({fa.name: qa}))
        for fb in grasp.fingers[a + 1 :]:
            for qa in fa.configurations:
                for qb in fb.configurations:
                    best = min(best, recheck.min_distance({fa.name: qa, fb.name: qb}, static=False))
    return best


#: FCL (which certified) and coal (which re-checks) agree on a distance to well below this [m].
LIBRARY_SLACK = 1e-6


def test_allegro_bottle_every_pair_clear_by_brute_force_with_coal(bottle_plan):
    best = bottle_plan.best
    fc = best.to_dict()["finger_collisions"]
    sizes = best.sizes
    pairs = sum(sizes[i] * sizes[j] for i in range(len(sizes)) for j in range(i + 1, len(sizes)))
    assert fc["colliding"] == 0 and fc["checked"] == pairs
    assert fc["cleared_by_region_bounds"] + fc["cleared_by_link_bounds"] + fc["tested_exactly"] == pairs
    hand = load_hand("allegro", fingers=SMALL["fingers"])  # the ring finger rests: part of the check
    assert _every_pair_distance(best, hand) >= MARGIN - LIBRARY_SLACK


@pytest.mark.slow
def test_allegro_bottle_default_plan_top_result_every_pair_clear():
    from reach_icr.planning.planner import plan

    best = plan("bottle", "allegro").best
    assert best.to_dict()["finger_collisions"]["colliding"] == 0
    assert _every_pair_distance(best, load_hand("allegro")) >= MARGIN - LIBRARY_SLACK


def test_plan_audit_checks_all_three_promises(bottle_plan):
    audit = bottle_plan.audit(samples=40)
    assert len(audit.grasps) == len(bottle_plan.results)
    for g in audit.grasps:
        assert g.n_checked == min(40, int(np.prod(bottle_plan.results[g.rank - 1].sizes)))
        assert g.fc_fraction == 1.0 and g.quality_fraction == 1.0 and g.lp_disagreements == 0
        assert g.object_collisions == 0 and g.finger_contacts == 0 and g.min_finger_distance >= MARGIN - LIBRARY_SLACK
    assert audit.sound and json.loads(json.dumps(audit.to_dict()))["sound"] is True


def test_cli_plan_audit_prints_and_stores_the_audit(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "plan.json"
    args = ["--fingers", SMALL["fingers"], "--directions", "6", "--rolls", "4", "--pose-budget", "3",
            "--top", "1", "--seed", "3"]
    r = subprocess.run([sys.executable, "-m", "reach_icr", "plan", "bottle", "--hand", "allegro", *args,
                        "--audit", "25", "--quiet", "--json", str(out)], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert "audit rank 1: " in r.stdout and "audit: sound" in r.stdout
    d = json.loads(out.read_text())
    g = d["audit"]["grasps"][0]
    volume = int(np.prod([len(x) for x in d["results"][0]["regions"]]))
    assert g["n_checked"] == min(25, volume) and g["finger_contacts"] == 0 and g["object_collisions"] == 0
    assert g["fc_fraction"] == 1.0 and g["quality_fraction"] == 1.0 and d["audit"]["sound"] is True
    assert "audit" not in d["parameters"]  # reads the plan, does not change it
    bad = subprocess.run([sys.executable, "-m", "reach_icr", "plan", "bottle", "--hand", "allegro", "--audit", "-3",
                          "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--audit" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_plan_json_keeps_whole_hand_states(bottle_plan):
    from reach_icr.planning.planner import PlanResult

    back = PlanResult.from_dict(json.loads(json.dumps(bottle_plan.to_dict())))
    best, again = bottle_plan.best, back.best
    state = again.initial_joint_state()
    assert list(state) == list(load_hand("allegro").joint_names)  # every joint, the resting ring included
    assert state == best.initial_joint_state()
    rows = [len(f.region) - 1 for f in again.fingers]
    state = again.joint_state(rows)
    for f in again.fingers:
        assert [state[n] for n in f.joint_names] == f.configurations[-1].tolist()
    assert again.to_dict()["finger_collisions"] == best.to_dict()["finger_collisions"]


def test_extended_regions_go_through_the_same_clearance():
    from reach_icr.planning.planner import plan

    res = plan("bottle", "allegro", extend="certified", **SMALL)
    best = res.best
    assert best.extension == "certified" and best.to_dict()["finger_collisions"]["colliding"] == 0
    assert _every_pair_distance(best, load_hand("allegro", fingers=SMALL["fingers"])) >= MARGIN - LIBRARY_SLACK
