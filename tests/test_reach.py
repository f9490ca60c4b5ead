"""Reachability filter and IK, against brute force and independent FK."""

from __future__ import annotations

import numpy as np
import pytest

from reach_icr.errors import InvalidParameterError
from reach_icr.geometry.objects import get_object
from reach_icr.hand.ik import ConfirmRequest, confirm_points, solve_tip_ik
from reach_icr.hand.model import load_hand
from reach_icr.hand.reach import (
    as_transform,
    candidate_mask,
    palm_pose_inverse,
    surface_in_palm,
)
from reach_icr.hand.workspace import build_workspace

N = 4096


def bottle_pose():
    """Bottle axis along the palm's y, body in front of the palm (+x)."""
    R = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.array([0.06, 0.0, 0.03]) - R @ np.array([0.0, 0.0, 0.08])
    return T


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    hand = load_hand("allegro")
    ws = build_workspace(hand, n_samples=N, cache_dir=tmp_path_factory.mktemp("ws"))
    return hand, ws, get_object("bottle"), bottle_pose()


def test_transform_helpers():
    T = bottle_pose()
    np.testing.assert_allclose(palm_pose_inverse(palm_pose_inverse(T)), T, atol=1e-15)
    np.testing.assert_allclose(palm_pose_inverse(T) @ T, np.eye(4), atol=1e-15)
    with pytest.raises(InvalidParameterError):
        as_transform(np.diag([1.0, 1.0, -1.0, 1.0]))
    T2 = as_transform(np.array([[0.0, -1, 2], [1, 0, 3], [0, 0, 1]]))
    np.testing.assert_allclose(T2[:3, 3], [2, 3, 0])


def test_filter_matches_brute_force(setup):
    hand, ws, obj, T = setup
    cm = candidate_mask(hand, ws, obj, T)
    assert cm.mask.shape == (4, obj.n_points) and np.all(cm.n_candidates > 0)
    pts, nrm = surface_in_palm(obj, T)
    tol = hand.reach_tolerance
    for row, f in enumerate(hand.fingers):
        w = ws.of(f)
        sub = np.random.default_rng(row).choice(obj.n_points, 600, replace=False)
        sub = np.union1d(sub, np.flatnonzero(cm.mask[row])[:200])
        for i in sub:
            target = pts[i] + f.tip_radius * nrm[i]
            d = np.linalg.norm(w.tip_in_palm - target, axis=1)
            near = np.flatnonzero(d <= tol)
            near = near[np.argsort(d[near], kind="stable")][:32]  # the filter's n_neighbours
            ok = -(w.pad_in_palm[near] @ nrm[i]) >= f.cos_pad_half_angle - 1e-12
            assert cm.mask[row, i] == bool(ok.any()), (f.name, i)
            seeds = cm.seed_samples[row, i]
            for s in seeds[seeds >= 0]:
                assert d[s] <= tol + 1e-12
                assert -(w.pad_in_palm[s] @ nrm[i]) >= f.cos_pad_half_angle - 1e-12


def test_filter_far_pose_is_empty(setup):
    hand, ws, obj, T = setup
    far = T.copy()
    far[:3, 3] += [1.0, 0, 0]
    cm = candidate_mask(hand, ws, obj, far)
    assert not cm.mask.any()


def test_ik_round_trip(setup):
    """FK of a random configuration -> IK from other seeds -> the tip is back on target."""
    hand, ws, _, _ = setup
    rng = np.random.default_rng(7)
    for f in hand.fingers:
        for _ in range(5):
            q_true = rng.uniform(f.lower, f.upper)
            target, pad = hand.tip_in_palm(f, q_true)
            w = ws.of(f)
            _, near = w.tree.query(target, k=3)
            sol = solve_tip_ik(hand, f, target, w.q[near], normal_in_palm=-pad)
            assert sol.success
            got, _ = hand.tip_in_palm(f, sol.q)
            assert np.linalg.norm(got - target) < 1e-4
            assert np.all(sol.q >= f.lower) and np.all(sol.q <= f.upper)


def test_ik_confirmations_recheck(setup):
    """Every confirmed point, re-checked with an independent FK, touches p + r n with the pad
    in its cone, and its joints respect the limits."""
    hand, ws, obj, T = setup
    cm = candidate_mask(hand, ws, obj, T)
    pts, nrm = surface_in_palm(obj, T)
    rng = np.random.default_rng(11)
    for row, f in enumerate(hand.fingers):
        idx = rng.choice(np.flatnonzero(cm.mask[row]), 25, replace=False)
        batch = confirm_points(hand, ws, obj, T, ConfirmRequest(f, idx, cm))
        assert batch.n_ik_calls >= len(idx)
        assert batch.success.mean() > 0.5  # the filter is a good predictor
        for i, q, ok in zip(batch.indices, batch.configurations, batch.success, strict=True):
            assert np.all(q >= f.lower) and np.all(q <= f.upper)
            if not ok:
                continue
            tip, pad = hand.tip_in_palm(f, q)
            assert np.linalg.norm(tip - (pts[i] + f.tip_radius * nrm[i])) < 1e-4
            assert -(pad @ nrm[i]) >= f.cos_pad_half_angle - 1e-9


def test_ik_unreachable_target_fails(setup):
    hand, ws, _, _ = setup
    f = hand.finger("index")
    sol = solve_tip_ik(hand, f, [0.5, 0.0, 0.0], ws.of(f).q[:2])
    assert not sol.success and sol.position_error > 0.2 and sol.n_calls == 2


def test_planar_hand_on_a_2d_contour(tmp_path):
    hand = load_hand("planar3")
    ws = build_workspace(hand, n_samples=N, cache_dir=tmp_path)
    obj = get_object("ellipse")
    T = np.array([[1.0, 0, 0], [0, 1, 2.2], [0, 0, 1]])  # 2D: ellipse centre at palm y = 2.2
    cm = candidate_mask(hand, ws, obj, T)
    assert np.all(cm.n_candidates > 0)
    row = 1
    idx = np.flatnonzero(cm.mask[row])[:10]
    batch = confirm_points(hand, ws, obj, T, ConfirmRequest("middle", idx, cm))
    pts, nrm = surface_in_palm(obj, T)
    for i, q, ok in zip(batch.indices, batch.configurations, batch.success, strict=True):
        if ok:
            tip, _ = hand.tip_in_palm("middle", q)
            assert np.linalg.norm(tip - (pts[i] + 0.15 * nrm[i])) < 1e-4
    assert batch.success.any()
