"""The compiled fingertip IK (reach_icr.hand.ik_kernel) against Pinocchio and the Pinocchio-loop IK."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from reach_icr import jit
from reach_icr.hand import ik as ik_mod
from reach_icr.hand.model import load_hand

pytest.importorskip("numba", reason="numba not installed: the Pinocchio loop is the only IK path")

from reach_icr.hand.ik_kernel import _fk, finger_chain

HANDS = ("allegro", "panda_hand", "planar3")


@pytest.mark.parametrize("name", HANDS)
def test_chain_pose_and_jacobian_are_pinocchios(name):
    """Tip pose and LOCAL_WORLD_ALIGNED Jacobian of the chain equal Pinocchio's at random configurations."""
    hand = load_hand(name)
    data = hand.model.createData()
    rng = np.random.default_rng(3)
    for f in hand.all_fingers:
        chain = finger_chain(hand, f)
        assert chain is not None
        for _ in range(20):
            qf = rng.uniform(f.lower - 0.2, f.upper + 0.2)  # outside the limits too: FK does not care
            q = np.array(hand.rest_configuration, dtype=float)
            q[f.q_indices] = qf
            pin.computeJointJacobians(hand.model, data, q)
            pin.updateFramePlacements(hand.model, data)
            J_ref = np.asarray(pin.getFrameJacobian(hand.model, data, f.frame_id, pin.LOCAL_WORLD_ALIGNED))
            J_ref = J_ref.reshape(6, -1)[:, f.q_indices]
            J = np.zeros((6, f.n_joints))
            T = _fk(chain.fixed, chain.kind, chain.axis, chain.q_index, chain.tip, qf, J)
            assert np.allclose(T, data.oMf[f.frame_id].homogeneous, atol=1e-12)
            assert np.allclose(J, J_ref, atol=1e-12)


def _solve_both(hand, f, target, seeds, normal, data):
    jit.warm_up()
    fast = ik_mod.solve_tip_ik(hand, f, target, seeds, normal, data=data)
    assert ik_mod._chain_of(hand, f) is not None
    with jit.reference_only():
        assert ik_mod._chain_of(hand, f) is None
        ref = ik_mod.solve_tip_ik(hand, f, target, seeds, normal, data=data)
    return fast, ref


@pytest.mark.parametrize("name", HANDS)
def test_kernel_decides_as_the_pinocchio_loop(name):
    """Targets near and beyond the workspace, with and without a pad cone: the compiled runs reach
    the same verdicts, configurations and iteration counts as the Pinocchio loop."""
    hand = load_hand(name)
    data = hand.model.createData()
    rng = np.random.default_rng(5)
    n_ok = n = 0
    for f in hand.all_fingers:
        for t in range(60):
            q_true = rng.uniform(f.lower, f.upper)
            tip, pad = hand.tip_in_palm(f, q_true)
            target = tip + rng.normal(0.0, 0.004 if t % 3 else 0.0, 3)
            normal = None
            if t % 2:
                normal = -pad + rng.normal(0.0, 0.3, 3)
                normal /= np.linalg.norm(normal)
            seeds = rng.uniform(f.lower, f.upper, (3, f.n_joints))
            fast, ref = _solve_both(hand, f, target, seeds, normal, data)
            assert fast.success == ref.success
            assert abs(fast.position_error - ref.position_error) < 1e-9
            if ref.success:  # a failure keeps the best of tied seeds, which rounding may order otherwise
                assert np.allclose(fast.q, ref.q, atol=1e-8)
                assert fast.iterations == ref.iterations and fast.n_calls == ref.n_calls
            n_ok += ref.success
            n += 1
    assert 0 < n_ok < n  # both verdicts occur


def test_kernel_success_is_measured_by_pinocchio():
    """A success of the compiled path holds by Pinocchio's own forward kinematics."""
    hand = load_hand("allegro")
    data = hand.model.createData()
    rng = np.random.default_rng(9)
    jit.warm_up()
    for f in hand.fingers:
        for _ in range(20):
            tip, pad = hand.tip_in_palm(f, rng.uniform(f.lower, f.upper))
            sol = ik_mod.solve_tip_ik(hand, f, tip, rng.uniform(f.lower, f.upper, (2, f.n_joints)), -pad, data=data)
            if not sol.success:
                continue
            got, pad_got = hand.tip_in_palm(f, sol.q)
            assert np.linalg.norm(got - tip) < 1e-4
            assert pad_got @ pad >= f.cos_pad_half_angle - 1e-9


def test_confirmation_on_the_bottle_is_the_pinocchio_loops(tmp_path):
    """confirm_points with the collision checker: the same points confirmed, by the same joints."""
    from reach_icr.geometry.objects import get_object
    from reach_icr.hand.collision import CollisionChecker
    from reach_icr.hand.ik import ConfirmRequest, confirm_points
    from reach_icr.hand.reach import candidate_mask
    from reach_icr.hand.workspace import build_workspace

    T = np.eye(4)  # bottle axis along the palm's y, body in front of the palm (as in test_reach)
    T[:3, :3] = [[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]
    T[:3, 3] = np.array([0.06, 0.0, 0.03]) - T[:3, :3] @ np.array([0.0, 0.0, 0.08])
    hand, obj = load_hand("allegro"), get_object("bottle")
    ws = build_workspace(hand, n_samples=4096, cache_dir=tmp_path)
    checker = CollisionChecker(hand, obj)
    cm = candidate_mask(hand, ws, obj, T)
    rng = np.random.default_rng(2)
    jit.warm_up()
    for row, f in enumerate(hand.fingers):
        cand = np.flatnonzero(cm.mask[row])
        idx = np.concatenate([rng.choice(cand, 30, replace=False), rng.choice(obj.n_points, 10, replace=False)])
        fast = confirm_points(hand, ws, obj, T, ConfirmRequest(f, idx, cm), checker=checker)
        with jit.reference_only():
            ref = confirm_points(hand, ws, obj, T, ConfirmRequest(f, idx, cm), checker=checker)
        assert np.array_equal(fast.success, ref.success)
        assert fast.n_ik_calls == ref.n_ik_calls
        assert fast.n_collision_rejections == ref.n_collision_rejections
        assert np.allclose(fast.configurations[ref.success], ref.configurations[ref.success], atol=1e-8)
