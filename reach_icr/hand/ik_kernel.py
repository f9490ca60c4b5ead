"""Compiled fingertip IK (numba): the damped-least-squares run of :mod:`reach_icr.hand.ik` on one chain.

:func:`reach_icr.hand.ik.solve_tip_ik` spends almost all its time in Python around Pinocchio's
small calls (a Jacobian, a frame placement and three 3x3 solves per iteration, about 0.3 ms). A
finger is a serial chain of a few 1-DoF joints, so its forward kinematics and tip Jacobian are a
handful of 4x4 products: :func:`finger_chain` reads the chain from the Pinocchio model once per
finger (every joint from the universe to the tip point: a fixed placement, then a rotation about
an axis or a translation along it, driven by one of the finger's joints, mimic multipliers and
offsets folded in; joints of other fingers at their rest values), and :func:`ik_run` is the same
iteration as ``reach_icr.hand.ik._ik_run`` (the same steps, stops, active set and clamping) on
it.

The chain is checked against Pinocchio when it is read (tip pose at random configurations
within 1e-9 m and rad; otherwise ``None`` and the Pinocchio code runs), and the caller re-measures
every returned configuration with Pinocchio's forward kinematics, so a success always means
Pinocchio's tip is within the tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import pinocchio as pin

__all__ = ["FingerChain", "finger_chain", "ik_run"]

#: Joint kinds of a chain segment.
_FIXED, _REVOLUTE, _PRISMATIC = 0, 1, 2


@dataclass(frozen=True, eq=False)
class FingerChain:
    """One finger's kinematics from Pinocchio's world frame to its tip point."""

    fixed: np.ndarray
    """``(s, 4, 4)`` float: per segment, the placement before its joint motion (world side)."""
    kind: np.ndarray
    """``(s,)`` int: 0 fixed, 1 revolute, 2 prismatic."""
    axis: np.ndarray
    """``(s, 3)`` float: joint axis in the segment frame, scaled by the mimic multiplier [per rad or m]."""
    q_index: np.ndarray
    """``(s,)`` int: the finger joint driving the segment (-1 when fixed)."""
    tip: np.ndarray
    """``(4, 4)`` float: tip point frame in the last segment's frame."""


def _segment(model, data, q_full, j, finger):
    """``(fixed (4, 4), kind, axis (3,), finger joint)`` of joint ``j`` at ``q_full`` (the rest
    configuration); ``None`` when its motion is neither a rotation nor a translation."""
    placement = model.jointPlacements[j]
    names = list(finger.joint_names)
    lead = model.names[j]
    for mimic, leader, _, _ in finger.mimic:
        if mimic == model.names[j]:
            lead = leader
    if model.names[j] not in finger.chain_joint_names or lead not in names:
        pin.forwardKinematics(model, data, q_full)
        return data.liMi[j].homogeneous.copy(), _FIXED, np.zeros(3), -1
    k = names.index(lead)
    h = 0.1

    def motion(value):
        q = q_full.copy()
        q[finger.q_indices[k]] = value
        pin.forwardKinematics(model, data, q)
        return placement.inverse() * data.liMi[j]

    m0 = motion(0.0)
    twist = pin.log6(m0.inverse() * motion(h)).vector / h
    lin, ang = twist[:3], twist[3:]
    scale = max(np.linalg.norm(lin), np.linalg.norm(ang), 1e-300)
    if np.linalg.norm(lin) <= 1e-9 * scale:
        kind, axis = _REVOLUTE, ang
    elif np.linalg.norm(ang) <= 1e-9 * scale:
        kind, axis = _PRISMATIC, lin
    else:
        return None
    return (placement * m0).homogeneous.copy(), kind, np.asarray(axis, dtype=float), k


def finger_chain(hand, finger, checks: int = 8, seed: int = 0) -> FingerChain | None:
    """The finger's chain for :func:`ik_run`, checked against Pinocchio; ``None`` if unsupported.

    Args:
        hand: the hand (its Pinocchio model and rest configuration).
        finger: one of its fingers.
        checks: random configurations (within the limits) at which the chain's tip pose must equal
            Pinocchio's within 1e-9.
        seed: seed of those configurations.
    """
    model = hand.model
    data = model.createData()
    q_rest = np.asarray(hand.rest_configuration, dtype=float).copy()
    frame = model.frames[finger.frame_id]
    path = []
    j = int(frame.parentJoint)
    while j != 0:
        path.append(j)
        j = int(model.parents[j])
    segments = [_segment(model, data, q_rest, j, finger) for j in path[::-1]]
    if any(s is None for s in segments):
        return None
    chain = FingerChain(
        fixed=np.ascontiguousarray([s[0] for s in segments], dtype=float).reshape(-1, 4, 4),
        kind=np.array([s[1] for s in segments], dtype=np.int64),
        axis=np.ascontiguousarray([s[2] for s in segments], dtype=float).reshape(-1, 3),
        q_index=np.array([s[3] for s in segments], dtype=np.int64),
        tip=np.ascontiguousarray(frame.placement.homogeneous, dtype=float),
    )
    rng = np.random.default_rng(seed)
    for _ in range(checks):
        qf = rng.uniform(finger.lower, finger.upper)
        q = q_rest.copy()
        q[finger.q_indices] = qf
        pin.framesForwardKinematics(model, data, q)
        ref = data.oMf[finger.frame_id].homogeneous
        if not np.allclose(chain_pose(chain, qf), ref, rtol=0.0, atol=1e-9):
            return None
    return chain


def chain_pose(chain: FingerChain, q_finger) -> np.ndarray:
    """``(4, 4)`` tip point pose in Pinocchio's world frame at finger joints ``q_finger``."""
    J = np.zeros((6, len(q_finger)))
    return _fk(chain.fixed, chain.kind, chain.axis, chain.q_index, chain.tip,
               np.asarray(q_finger, dtype=float), J)


@numba.njit(cache=True, nogil=True)
def _fk(fixed, kind, axis, q_index, tip, q, J):
    """Tip pose (4, 4) in the world; fills ``J`` (6, k) (linear, angular; world axes at the tip point)."""
    M = np.eye(4)
    s = kind.shape[0]
    origins = np.zeros((s, 3))
    axes_w = np.zeros((s, 3))
    for i in range(s):
        M = M @ fixed[i]
        if kind[i] == _FIXED:
            continue
        a = axis[i]
        aw = np.zeros(3)
        for r in range(3):
            aw[r] = M[r, 0] * a[0] + M[r, 1] * a[1] + M[r, 2] * a[2]
        origins[i] = M[:3, 3]
        axes_w[i] = aw
        x = a * q[q_index[i]]
        G = np.eye(4)
        if kind[i] == _REVOLUTE:
            th = np.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
            if th > 0.0:
                u = x / th
                K = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
                G[:3, :3] = np.eye(3) + np.sin(th) * K + (1.0 - np.cos(th)) * (K @ K)
        else:
            G[:3, 3] = x
        M = M @ G
    T = M @ tip
    J[:, :] = 0.0
    p = T[:3, 3]
    for i in range(s):
        if kind[i] == _FIXED:
            continue
        c = q_index[i]
        aw = axes_w[i]
        if kind[i] == _REVOLUTE:
            r = p - origins[i]
            J[0, c] += aw[1] * r[2] - aw[2] * r[1]
            J[1, c] += aw[2] * r[0] - aw[0] * r[2]
            J[2, c] += aw[0] * r[1] - aw[1] * r[0]
            J[3:, c] += aw
        else:
            J[:3, c] += aw
    return T


#: Layout of :func:`ik_run`'s ``fparams`` and ``iparams``.
FPARAMS = ("cos_half", "tolerance", "damping^2", "max_step", "pad_gain", "pad_damping")
IPARAMS = ("max_iterations", "stall_window", "has_normal", "align_pad")


@numba.njit(cache=True, nogil=True)
def _dls_step(J6, e, pad_w, anti, align, fparams):
    """``reach_icr.hand.ik._dls_step`` on the free columns ``J6`` (6, k)."""
    lam2, pad_gain, pad_damping = fparams[2], fparams[4], fparams[5]
    J = np.ascontiguousarray(J6[:3])
    k = J.shape[1]
    eye3 = np.eye(3)
    JJt = J @ J.T + lam2 * eye3
    dq = J.T @ np.linalg.solve(JJt, e)
    if align:
        e2 = np.cross(pad_w, anti)
        J2 = (eye3 - np.outer(pad_w, pad_w)) @ np.ascontiguousarray(J6[3:])
        N = np.eye(k) - J.T @ np.linalg.solve(JJt, J)
        A = J2 @ N
        r2 = pad_gain * e2 - J2 @ dq
        dq = dq + N @ (A.T @ np.linalg.solve(A @ A.T + pad_damping * eye3, r2))
    return dq


@numba.njit(cache=True, nogil=True)
def _step(J6, qf, limits, e, pad_w, anti, align, fparams):
    """One step with the two-pass active set of ``_ik_run`` (joints pushed against their limits
    ``limits`` (2, k) are dropped, then the step is recomputed once)."""
    lo, hi = limits[0], limits[1]
    k = qf.shape[0]
    free = np.ones(k, np.bool_)
    dq = np.zeros(k)
    for _ in range(2):
        cols = np.nonzero(free)[0]
        Jf = np.empty((6, cols.shape[0]))
        for c in range(cols.shape[0]):
            Jf[:, c] = J6[:, cols[c]]
        dq = np.zeros(k)
        dqf = _dls_step(Jf, e, pad_w, anti, align, fparams)
        for c in range(cols.shape[0]):
            dq[cols[c]] = dqf[c]
        blocked = free & (((qf <= lo) & (dq < 0)) | ((qf >= hi) & (dq > 0)))
        if not blocked.any():
            break
        free &= ~blocked
        if not free.any():
            break
    return dq


@numba.njit(cache=True, nogil=True)
def _tip_state(chain, pad_dir, qf, target, anti, has_normal, J6):
    """``(e (3,), |e|, pad direction in the world (3,), cos of the pad angle)`` at ``qf``; fills ``J6``."""
    fixed, kind, axis, q_index, tip = chain
    T = _fk(fixed, kind, axis, q_index, tip, qf, J6)
    e = target - T[:3, 3]
    err = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    pad_w = np.ascontiguousarray(T[:3, :3]) @ pad_dir
    cos_pad = 1.0
    if has_normal:
        cos_pad = pad_w[0] * anti[0] + pad_w[1] * anti[1] + pad_w[2] * anti[2]
    return e, err, pad_w, cos_pad


@numba.njit(cache=True, nogil=True)
def ik_run(chain, limits, pad_dir, q0, target, anti, fparams, iparams):
    """One DLS run from ``q0``: ``(q (k,), tip error [m], cos of the pad angle, iterations)``.

    As ``reach_icr.hand.ik._ik_run``: ``chain`` the tuple of :class:`FingerChain`'s arrays,
    ``limits`` (2, k) lower and upper joint limits, ``target`` and ``anti`` (the unit ``-n``) in
    the world frame, the settings in ``fparams`` and ``iparams`` (:data:`FPARAMS`, :data:`IPARAMS`).
    """
    cos_half, tol, max_step = fparams[0], fparams[1], fparams[3]
    max_iters, stall_window = iparams[0], iparams[1]
    has_normal, align_pad = iparams[2] != 0, iparams[3] != 0
    k = q0.shape[0]
    J6 = np.zeros((6, k))
    qf = np.minimum(np.maximum(q0, limits[0]), limits[1])
    cos_aim = np.cos(0.8 * np.arccos(min(max(cos_half, -1.0), 1.0)))
    history = np.empty(max_iters + 1)
    nh = 0
    it = 0
    for it in range(1, max_iters + 1):  # noqa: B007
        e, err, pad_w, cos_pad = _tip_state(chain, pad_dir, qf, target, anti, has_normal, J6)
        if err < tol and cos_pad >= cos_half:
            break
        if not align_pad or not has_normal:
            history[nh] = err
            nh += 1
            if nh > stall_window and history[nh - 1 - stall_window] - err < 1e-3 * tol:
                break
            if err < tol:
                break
        align = align_pad and has_normal and cos_pad < cos_aim
        dq = _step(J6, qf, limits, e, pad_w, anti, align, fparams)
        step = np.max(np.abs(dq))
        if step > max_step:
            dq *= max_step / step
        qf = np.minimum(np.maximum(qf + dq, limits[0]), limits[1])
    _, err, _, cos_pad = _tip_state(chain, pad_dir, qf, target, anti, has_normal, J6)
    return qf, err, cos_pad, it
