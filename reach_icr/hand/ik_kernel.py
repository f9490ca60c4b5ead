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
def _mul44(A, B, out):
    """``out = A @ B`` for rigid (4, 4) matrices (last row 0 0 0 1), ``out`` distinct from both."""
    for r in range(3):
        for c in range(4):
            out[r, c] = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]
        out[r, 3] += A[r, 3]
    out[3, 0] = out[3, 1] = out[3, 2] = 0.0
    out[3, 3] = 1.0


@numba.njit(cache=True, nogil=True)
def _fk(fixed, kind, axis, q_index, tip, q, J):
    """Tip pose (4, 4) in the world; fills ``J`` (6, k) (linear, angular; world axes at the tip point)."""
    s = kind.shape[0]
    M = np.eye(4)
    W = np.empty((4, 4))
    G = np.eye(4)
    origins = np.zeros((s, 3))
    axes_w = np.zeros((s, 3))
    for i in range(s):
        _mul44(M, fixed[i], W)
        M, W = W, M
        if kind[i] == _FIXED:
            continue
        a = axis[i]
        for r in range(3):
            axes_w[i, r] = M[r, 0] * a[0] + M[r, 1] * a[1] + M[r, 2] * a[2]
            origins[i, r] = M[r, 3]
        qi = q[q_index[i]]
        x0, x1, x2 = a[0] * qi, a[1] * qi, a[2] * qi
        for r in range(3):
            for c in range(4):
                G[r, c] = 1.0 if r == c else 0.0
        if kind[i] == _REVOLUTE:
            th = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
            if th > 0.0:  # Rodrigues: I + sin K + (1 - cos) K^2, K = [u]x
                u0, u1, u2 = x0 / th, x1 / th, x2 / th
                sn, cs = np.sin(th), 1.0 - np.cos(th)
                G[0, 0] = 1.0 - cs * (u1 * u1 + u2 * u2)
                G[1, 1] = 1.0 - cs * (u0 * u0 + u2 * u2)
                G[2, 2] = 1.0 - cs * (u0 * u0 + u1 * u1)
                G[0, 1] = -sn * u2 + cs * u0 * u1
                G[1, 0] = sn * u2 + cs * u0 * u1
                G[0, 2] = sn * u1 + cs * u0 * u2
                G[2, 0] = -sn * u1 + cs * u0 * u2
                G[1, 2] = -sn * u0 + cs * u1 * u2
                G[2, 1] = sn * u0 + cs * u1 * u2
        else:
            G[0, 3], G[1, 3], G[2, 3] = x0, x1, x2
        _mul44(M, G, W)
        M, W = W, M
    T = np.empty((4, 4))
    _mul44(M, tip, T)
    J[:, :] = 0.0
    p0, p1, p2 = T[0, 3], T[1, 3], T[2, 3]
    for i in range(s):
        if kind[i] == _FIXED:
            continue
        c = q_index[i]
        w0, w1, w2 = axes_w[i, 0], axes_w[i, 1], axes_w[i, 2]
        if kind[i] == _REVOLUTE:
            r0, r1, r2 = p0 - origins[i, 0], p1 - origins[i, 1], p2 - origins[i, 2]
            J[0, c] += w1 * r2 - w2 * r1
            J[1, c] += w2 * r0 - w0 * r2
            J[2, c] += w0 * r1 - w1 * r0
            J[3, c] += w0
            J[4, c] += w1
            J[5, c] += w2
        else:
            J[0, c] += w0
            J[1, c] += w1
            J[2, c] += w2
    return T


#: Layout of :func:`ik_run`'s ``fparams`` and ``iparams``.
FPARAMS = ("cos_half", "tolerance", "damping^2", "max_step", "pad_gain", "pad_damping")
IPARAMS = ("max_iterations", "stall_window", "has_normal", "align_pad")


@numba.njit(cache=True, nogil=True)
def _inv3(A, out):
    """``out = A^-1`` for a (3, 3) matrix (adjugate over determinant; ours are damped, SPD)."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    out[0, 0] = c00 / det
    out[1, 0] = c01 / det
    out[2, 0] = c02 / det
    out[0, 1] = (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]) / det
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) / det
    out[2, 1] = (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]) / det
    out[0, 2] = (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]) / det
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) / det
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) / det


@numba.njit(cache=True, nogil=True)
def _damped_gram3(A, damping, S):
    """``S = A[:3] A[:3]^T + damping I`` (3x3), summed over the columns in order."""
    k = A.shape[1]
    for r in range(3):
        for c in range(3):
            acc = damping if r == c else 0.0
            for j in range(k):
                acc += A[r, j] * A[c, j]
            S[r, c] = acc


@numba.njit(cache=True, nogil=True)
def _dls_step(J6, e, pad_w, anti, align, fparams):
    """``reach_icr.hand.ik_reference._dls_step`` on ``J6`` (6, k), whose columns of joints held at
    their limits are zero (the same step as dropping them: zero columns get no motion and leave
    ``J J^T`` and the null-space projector's other entries unchanged)."""
    lam2, pad_gain, pad_damping = fparams[2], fparams[4], fparams[5]
    k = J6.shape[1]
    S = np.empty((3, 3))
    Si = np.empty((3, 3))
    _damped_gram3(J6, lam2, S)
    _inv3(S, Si)
    y = Si @ e
    dq = np.zeros(k)
    for j in range(k):
        dq[j] = J6[0, j] * y[0] + J6[1, j] * y[1] + J6[2, j] * y[2]
    if not align:
        return dq
    e2 = np.cross(pad_w, anti)
    J2 = np.zeros((3, k))  # (I - pad pad^T) J_angular
    for j in range(k):
        d = pad_w[0] * J6[3, j] + pad_w[1] * J6[4, j] + pad_w[2] * J6[5, j]
        for r in range(3):
            J2[r, j] = J6[3 + r, j] - pad_w[r] * d
    W = Si @ np.ascontiguousarray(J6[:3])  # (3, k)
    N = np.eye(k)
    for a in range(k):
        for b in range(k):
            N[a, b] -= J6[0, a] * W[0, b] + J6[1, a] * W[1, b] + J6[2, a] * W[2, b]
    A = J2 @ N
    r2 = pad_gain * e2 - J2 @ dq
    _damped_gram3(A, pad_damping, S)
    _inv3(S, Si)
    z = Si @ r2
    t = A.T @ z
    return dq + N @ t


@numba.njit(cache=True, nogil=True)
def _step(J6, qf, limits, e, pad_w, anti, align, fparams):
    """One step with the two-pass active set of ``_ik_run`` (joints pushed against their limits
    ``limits`` (2, k) are dropped, then the step is recomputed once)."""
    lo, hi = limits[0], limits[1]
    k = qf.shape[0]
    free = np.ones(k, np.bool_)
    Jf = J6.copy()
    dq = np.zeros(k)
    for _ in range(2):
        dq = _dls_step(Jf, e, pad_w, anti, align, fparams)
        blocked = free & (((qf <= lo) & (dq < 0)) | ((qf >= hi) & (dq > 0)))
        if not blocked.any():
            break
        free &= ~blocked
        for j in range(k):
            if blocked[j]:
                Jf[:, j] = 0.0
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
