"""``reach-icr hand``: the hand diagnostic counts what each stage keeps, cross-checked against the planner."""

import json
import subprocess
import sys

import numpy as np
import pytest

from reach_icr.geometry.objects import get_object
from reach_icr.hand.diagnostic import POSE_STAGES, diagnose_hand
from reach_icr.hand.model import load_hand
from reach_icr.hand.workspace import build_workspace


@pytest.fixture(scope="module")
def circle_report():
    hand = load_hand("planar3")
    return diagnose_hand(hand, get_object("circle"), directions=6, pose_budget=2, seed=0), hand


def test_hand_only_report_lists_fingers_and_workspaces():
    hand = load_hand("allegro", fingers="thumb,index")
    rep = diagnose_hand(hand)
    ws = build_workspace(hand)
    assert [f.name for f in rep.fingers] == ["thumb", "index"]
    for f, w in zip(rep.fingers, ws.fingers):
        np.testing.assert_allclose(f.workspace_lo, w.tip_in_palm.min(axis=0))
        np.testing.assert_allclose(f.workspace_hi, w.tip_in_palm.max(axis=0))
        assert [j[0] for j in f.joints] == list(hand.finger(f.name).joint_names)
    # span: brute force over every pair of tip samples of the two fingers
    from scipy.spatial.distance import cdist

    a, b = ws.fingers[0].tip_in_palm, ws.fingers[1].tip_in_palm
    brute = max(float(cdist(a[i:i + 2000], b).max()) for i in range(0, len(a), 2000))
    assert rep.span == pytest.approx(brute, rel=1e-9)
    text = rep.format()
    assert "thumb" in text and "joint_15.0" in text and "span" in text


def test_the_pose_funnel_agrees_with_the_planner(circle_report):
    """'pad cone' (every finger has a candidate) is computed here independently of the planner; the
    planner's own count of such poses among those it filters fully is never larger."""
    from reach_icr.planning.planner import plan

    rep, hand = circle_report
    counts = [rep.poses[s] for s in POSE_STAGES if s in rep.poses]
    assert counts == sorted(counts, reverse=True)  # a funnel
    res = plan("circle", hand, directions=6, pose_budget=2, seed=0, top=1)
    assert rep.poses["generated"] == res.counts["poses"]
    assert rep.poses["palm clear"] == res.counts["poses_clear"]
    assert res.counts["poses_reachable"] <= rep.poses["pad cone"]
    assert rep.poses["confirmed"] == res.counts["poses_confirmed"]
    for f in rep.fingers:
        p = f.points
        assert p["surface points"] >= p["in workspace box"] >= p["within reach"] >= p["pad cone"]
        assert f.probe["sampled"] >= f.probe["ik"] >= f.probe["ik and clear"]


def test_point_counts_match_the_reach_filter(circle_report):
    """Per pose, the 'pad cone' stage is exactly the reach filter's candidate count."""
    from reach_icr.hand.collision import CollisionChecker
    from reach_icr.hand.reach import candidate_mask
    from reach_icr.planning.planner import candidate_palm_poses

    rep, hand = circle_report
    obj = get_object("circle")
    ws = build_workspace(hand)
    checker = CollisionChecker(hand, obj)
    total = np.zeros(hand.n_fingers, dtype=int)
    for T, *_ in candidate_palm_poses(hand, ws, obj, directions=6):
        inv = np.linalg.inv(T)
        if checker.static_free(inv):
            total += candidate_mask(hand, ws, obj, inv).n_candidates
    assert [f.points["pad cone"] for f in rep.fingers] == total.tolist()


def test_cli_hand_prints_json_and_png(tmp_path):
    out = tmp_path / "hand.json"
    png = tmp_path / "hand.png"
    proc = subprocess.run([sys.executable, "-m", "reach_icr", "hand", "planar3", "--object", "circle",
                           "--directions", "6", "--pose-budget", "2", "--json", str(out), "--png", str(png)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "removes the most" in proc.stdout and "left" in proc.stdout
    data = json.loads(out.read_text())
    assert data["hand"] == "planar3" and data["poses"]["generated"] % 6 == 0 and len(data["fingers"]) == 3
    assert png.stat().st_size > 5000
    bad = subprocess.run([sys.executable, "-m", "reach_icr", "hand", "no_such_hand"], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "unknown hand" in bad.stderr


def test_dex3_report_names_the_flat_fingers_ik_tolerance():
    """The Unitree Dex3 right hand (example-robot-data's G1): its index and middle fingers have two
    parallel joints. The on-plane counts are checked against the plane of the finger's joint axis
    (Pinocchio), not the workspace samples' plane the report fits."""
    from pathlib import Path

    import pinocchio as pin

    from reach_icr.errors import ReachICRError

    try:
        hand = load_hand(str(Path(__file__).resolve().parents[1] / "examples" / "hands" / "dex3_right.toml"))
    except ReachICRError as exc:  # the G1 is not among the hands shipped in robots/
        pytest.skip(f"example-robot-data with the G1 is not installed: {exc}")
    obj = get_object("sphere")
    tight = diagnose_hand(hand, obj, directions=4, rolls=2, run_plan=False)
    loose = diagnose_hand(hand, obj, directions=4, rolls=2, run_plan=False, ik_tolerance=1e-3)
    flat = {f.name for f in tight.fingers if f.flat}
    assert flat == {"index", "middle"}
    for a, b in zip(tight.fingers, loose.fingers):
        if a.name in flat:
            assert a.on_plane is not None and a.on_plane <= b.on_plane <= a.points["pad cone"]
        else:
            assert a.on_plane is None
    text = tight.format()
    if any(f.probe["ik"] == 0 for f in tight.fingers if f.name in flat):
        assert "IK tolerance" in text and "--ik-tolerance" in text
    # the plane of the index finger: through its tip samples, normal to its (parallel) joint axes
    f = hand.finger("index")
    data = hand.model.createData()
    pin.forwardKinematics(hand.model, data, hand.rest_configuration)
    jid = hand.model.getJointId(f.joint_names[0])
    axis_world = data.oMi[jid].rotation @ np.array([0.0, 0.0, 1.0])  # the URDF's <axis xyz="0 0 1">
    axis = np.linalg.inv(hand.palm_in_world)[:3, :3] @ axis_world
    ws = build_workspace(hand).of(f)
    assert np.max(np.abs((ws.tip_in_palm - ws.tip_in_palm.mean(axis=0)) @ axis)) < 1e-6
