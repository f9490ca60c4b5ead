"""The fingertip IK's damped-least-squares run with Pinocchio in the loop (reference and fallback).

:func:`ik_run_reference` is the iteration :func:`reach_icr.hand.ik.solve_tip_ik` runs per seed:
damped least squares on the finger's own joints, the pad alignment in the null space of the
position task, a two-pass active set at the joint limits, steps clamped to ``max_step``, a stall
stop for position-only runs. The compiled kernel (:mod:`reach_icr.hand.ik_kernel`) repeats it on
the finger's chain and is checked against it (``tests/test_ik_kernel.py``); this code runs
without numba, while the kernels compile, and for chains the kernel does not support.
:func:`measure` is the forward kinematics both paths' results are judged by.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..settings import IKSettings
from .model import Finger, Hand

__all__ = ["PAD_DAMPING", "PAD_GAIN", "STALL_WINDOW", "IKProblem", "ik_run_reference", "measure"]

#: Gain of the pad alignment task, and its damping [-].
PAD_GAIN = 0.5
PAD_DAMPING = 1e-2
#: Position-only IK stops when the error fell by less than 0.1 % of the tolerance over this
#: many iterations.
STALL_WINDOW = 8


@dataclass(frozen=True, eq=False)
class IKProblem:
    """One tip target of one finger, in Pinocchio's world frame."""

    hand: Hand
    finger: Finger
    data: object
    target_w: np.ndarray
    anti_normal_w: np.ndarray | None
    cos_half: float
    compiled: tuple | None = None
    """The compiled kernel's arguments for this problem (``reach_icr.hand.ik._ik_run``), or ``None``:
    this module's run."""


def measure(problem: IKProblem, qf):
    """``(tip error [m], cos of the pad angle)`` of finger joints ``qf``, by Pinocchio's forward kinematics."""
    hand, finger, data, anti_normal_w = problem.hand, problem.finger, problem.data, problem.anti_normal_w
    q_full = hand.rest_configuration.copy()
    q_full[finger.q_indices] = qf
    pin.forwardKinematics(hand.model, data, q_full)
    M = pin.updateFramePlacement(hand.model, data, finger.frame_id)
    e = problem.target_w - M.translation
    err = math.sqrt(e.dot(e))  # what np.linalg.norm computes for a vector, without its checks
    cos_pad = 1.0 if anti_normal_w is None else float((M.rotation @ finger.pad_direction) @ anti_normal_w)
    return err, cos_pad


def _dls_step(J, J6, e, pad_w, anti_normal_w, lam2, align):
    """One DLS step on the free joints: position first, pad alignment in its null space."""
    k = J.shape[1]
    eye3 = np.eye(3)
    JJt = J @ J.T + lam2 * eye3
    dq = J.T @ np.linalg.solve(JJt, e)
    if align:
        e2 = np.cross(pad_w, anti_normal_w)
        J2 = (eye3 - np.outer(pad_w, pad_w)) @ J6[3:]
        N = np.eye(k) - J.T @ np.linalg.solve(JJt, J)
        A = J2 @ N
        r2 = PAD_GAIN * e2 - J2 @ dq
        dq = dq + N @ (A.T @ np.linalg.solve(A @ A.T + PAD_DAMPING * eye3, r2))
    return dq


def ik_run_reference(problem: IKProblem, q0, ik: IKSettings, align_pad: bool):
    """One DLS run from ``q0`` with Pinocchio in the loop: ``(q, error [m], cos pad angle, iterations)``."""
    hand, finger, data = problem.hand, problem.finger, problem.data
    target_w, anti_normal_w, cos_half = problem.target_w, problem.anti_normal_w, problem.cos_half
    tol, max_iters, damping, max_step = ik.tolerance, ik.max_iterations, ik.damping, ik.max_step
    model = hand.model
    fid = finger.frame_id
    idx = finger.q_indices
    lo, hi = finger.lower, finger.upper
    q_full = hand.rest_configuration.copy()
    qf = np.clip(np.asarray(q0, dtype=float), lo, hi)
    lam2 = damping * damping
    # aim the pad a little inside its cone so the result is not on the cone's edge
    cos_aim = np.cos(0.8 * np.arccos(np.clip(cos_half, -1.0, 1.0)))
    history: list[float] = []
    it = 0
    for it in range(1, max_iters + 1):  # noqa: B007
        q_full[idx] = qf
        pin.computeJointJacobians(model, data, q_full)
        pin.updateFramePlacement(model, data, fid)
        M = data.oMf[fid]
        e = target_w - M.translation
        err = float(np.linalg.norm(e))
        pad_w = M.rotation @ finger.pad_direction
        cos_pad = 1.0 if anti_normal_w is None else float(pad_w @ anti_normal_w)
        if err < tol and cos_pad >= cos_half:
            break
        if not align_pad or anti_normal_w is None:
            # position only: stop when stalled (target out of reach, limits hit)
            history.append(err)
            if len(history) > STALL_WINDOW and history[-STALL_WINDOW - 1] - err < 1e-3 * tol:
                break
            if err < tol:
                break
        # (6, nv); a one-joint model (the Franka hand with its mimic) comes back as a 1-D array
        J6 = np.asarray(pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)).reshape(6, -1)[:, idx]
        align = align_pad and anti_normal_w is not None and cos_pad < cos_aim
        free = np.ones(len(idx), dtype=bool)
        for _ in range(2):  # active set: drop joints pushed against their limits
            Jf = J6[:, free]
            dq = np.zeros(len(idx))
            dq[free] = _dls_step(Jf[:3], Jf, e, pad_w, anti_normal_w, lam2, align)
            blocked = free & (((qf <= lo) & (dq < 0)) | ((qf >= hi) & (dq > 0)))
            if not blocked.any():
                break
            free &= ~blocked
            if not free.any():
                break
        step = np.max(np.abs(dq))
        if step > max_step:
            dq *= max_step / step
        qf = np.clip(qf + dq, lo, hi)
    err, cos_pad = measure(problem, qf)
    return qf, err, cos_pad, it
