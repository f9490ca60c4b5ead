"""Fingertip inverse kinematics, and the confirmation of surface points by IK (and collision).

Damped least squares on the finger's own joints (the rest of the hand is held at its rest
values), clamped to the joint limits after every step. The primary task is the tip-point
position ``p + r n``; when ``align_pad`` is on, a secondary task in the null space of the
position task turns the pad normal towards ``-n`` (it never disturbs the position task to first
order). A solution is accepted when the tip point is within ``ik_tolerance`` of the target and
the pad normal is within the pad cone. Seeds are the nearest workspace samples that pass the pad
test; each seed tried counts as one IK call.

The iterations run in a compiled kernel on the finger's chain (:mod:`reach_icr.hand.ik_kernel`)
when the kernels are ready, else with Pinocchio in the loop (:mod:`reach_icr.hand.ik_reference`,
the kernel's reference); either way each run's result is measured by Pinocchio's forward
kinematics, which decides success.

Frames are those of :mod:`reach_icr.hand.reach`: targets and normals in the palm frame, palm
poses as ``transform_object_to_palm``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError
from ..jit import numba_enabled
from ..settings import IKSettings
from .ik_reference import PAD_DAMPING, PAD_GAIN, STALL_WINDOW, IKProblem, ik_run_reference, measure
from .model import Finger, Hand
from .reach import CandidateMask, _finger_query, as_transform, surface_in_palm
from .workspace import FingerWorkspace, HandWorkspace

__all__ = ["ConfirmRequest", "IKBatch", "IKSolution", "confirm_points", "solve_tip_ik"]


@dataclass(frozen=True, eq=False)
class IKSolution:
    """Result of :func:`solve_tip_ik` for one target."""

    q: np.ndarray
    """``(k,)`` float [rad or m]: best finger configuration found (within limits)."""
    success: bool
    """Tip within ``ik_tolerance`` of the target and pad normal within the pad cone."""
    position_error: float
    """Distance from the tip point to the target [m]."""
    pad_angle: float
    """Angle between the pad normal and ``-n`` [rad] (0 when no normal was given)."""
    n_calls: int
    """Seeds tried (IK runs)."""
    iterations: int
    """DLS iterations over all seeds."""


_CHAINS: dict[int, tuple] = {}


def _chain_of(hand: Hand, finger: Finger):
    """The finger's compiled-IK chain (:func:`~reach_icr.hand.ik_kernel.finger_chain`), read once per
    finger; ``None`` when the kernels do not run now or the chain is not supported."""
    if not numba_enabled():
        return None
    hit = _CHAINS.get(id(finger))
    if hit is None or hit[0] is not finger:
        from .ik_kernel import finger_chain

        chain = finger_chain(hand, finger)
        # writable copies: one kernel signature for every call
        hit = _CHAINS[id(finger)] = (finger, chain and (
            (chain.fixed, chain.kind, chain.axis, chain.q_index, chain.tip),
            np.array([finger.lower, finger.upper], dtype=float), np.array(finger.pad_direction, dtype=float)))
    return hit[1]


_ZERO3 = np.zeros(3)
_PARAMS: dict = {}  # the kernel's (fparams, iparams) per (cos_half, has normal, IKSettings)


def _problem(hand: Hand, f: Finger, target_in_palm, normal_in_palm, data, ik: IKSettings) -> IKProblem:
    """One target in Pinocchio's world frame, with the compiled kernel's arguments when it runs."""
    Tpw = hand.palm_in_world
    target_w = Tpw[:3, :3] @ np.asarray(target_in_palm, dtype=float).reshape(3) + Tpw[:3, 3]
    anti_n = None
    if normal_in_palm is not None:
        nw = Tpw[:3, :3] @ np.asarray(normal_in_palm, dtype=float).reshape(3)
        anti_n = -nw / np.linalg.norm(nw)
    cos_half = f.cos_pad_half_angle - 1e-12 if anti_n is not None else -np.inf
    chain = _chain_of(hand, f)
    compiled = None
    if chain is not None:
        key = (cos_half, anti_n is not None, ik)
        params = _PARAMS.get(key)
        if params is None:
            fparams = np.array([cos_half, ik.tolerance, ik.damping * ik.damping, ik.max_step, PAD_GAIN, PAD_DAMPING])
            iparams = [np.array([ik.max_iterations, STALL_WINDOW, anti_n is not None, align], dtype=np.int64)
                       for align in (False, True)]
            params = _PARAMS[key] = (fparams, iparams)
        compiled = (*chain, target_w, _ZERO3 if anti_n is None else anti_n, *params)
    return IKProblem(hand, f, data, target_w, anti_n, cos_half, compiled)


def _ik_run(problem: IKProblem, q0, ik: IKSettings, align_pad: bool):
    """One DLS run from ``q0``: ``(q, error [m], cos pad angle, iterations)``. The iterations run in
    the compiled kernel when there is one for the finger (the same steps), else with Pinocchio in the
    loop (:func:`~reach_icr.hand.ik_reference.ik_run_reference`); the returned error and pad angle are
    Pinocchio's in both cases."""
    if problem.compiled is None:
        return ik_run_reference(problem, q0, ik, align_pad)
    from .ik_kernel import ik_run

    chain, limits, pad, target_w, anti, fparams, iparams = problem.compiled
    qf, _, _, it = ik_run(chain, limits, pad, np.array(q0, dtype=float), target_w, anti, fparams,
                          iparams[int(align_pad)])
    err, cos_pad = measure(problem, qf)
    return qf, err, cos_pad, it


def _solve(problem: IKProblem, seeds: np.ndarray, ik: IKSettings, align_pad: bool) -> IKSolution:
    """:func:`solve_tip_ik` on a prepared problem, ``seeds`` ``(S, k)``."""
    tol, cos_half, has_normal = ik.tolerance, problem.cos_half, problem.anti_normal_w is not None
    best = None
    total_it = 0
    calls = 0
    for s in seeds:
        calls += 1
        # phase 1: position only; phase 2 (when the pad misses its cone): turn the pad in the
        # null space of the position task, from the phase-1 result
        qf, err, cos_pad, it = _ik_run(problem, s, ik, False)
        total_it += it
        if align_pad and has_normal and err < tol and cos_pad < cos_half:
            q2, err2, cos2, it2 = _ik_run(problem, qf, ik, True)
            total_it += it2
            if err2 < tol and cos2 >= cos_half:
                qf, err, cos_pad = q2, err2, cos2
        ok = err < tol and cos_pad >= cos_half
        score = (not ok, err)
        if best is None or score < best[0]:
            best = (score, qf, err, cos_pad, ok)
        if ok:
            break
    _, qf, err, cos_pad, ok = best
    qf = qf.copy()
    qf.setflags(write=False)
    return IKSolution(
        q=qf,
        success=bool(ok),
        position_error=err,
        pad_angle=float(np.arccos(np.clip(cos_pad, -1.0, 1.0))) if has_normal else 0.0,
        n_calls=calls,
        iterations=total_it,
    )


def solve_tip_ik(
    hand: Hand,
    finger: Finger | str,
    target_in_palm,
    seeds,
    normal_in_palm=None,
    ik: IKSettings | None = None,
    align_pad: bool = True,
    data=None,
) -> IKSolution:
    """Damped-least-squares position IK of one finger's tip point.

    Args:
        hand: the hand.
        finger: the finger (or its name).
        target_in_palm: ``(3,)`` [m] target of the tip point, palm frame (``p + r n``).
        seeds: ``(S, k)`` starting configurations, tried in order until one succeeds.
        normal_in_palm: ``(3,)`` outward surface normal at the contact, palm frame; enables the
            pad-cone test (and the pad alignment task). ``None``: position only.
        ik: :class:`~reach_icr.settings.IKSettings`: accepted tip position error ``tolerance``
            [m], ``max_iterations`` per seed, damping ``lambda`` [m], ``max_step`` per iteration
            [rad or m] (``seeds`` is not used here). Defaults if ``None``.
        align_pad: run the null-space pad alignment task.
        data: a ``pinocchio.Data`` of ``hand.model`` to reuse (optional).

    Returns:
        A frozen :class:`IKSolution` (the best seed's result when none succeeds).
    """
    f = hand.finger(finger) if isinstance(finger, str) else finger
    data = hand.model.createData() if data is None else data
    seeds = np.asarray(seeds, dtype=float).reshape(-1, f.n_joints)
    if len(seeds) == 0:
        raise InvalidParameterError("solve_tip_ik needs at least one seed")
    ik = IKSettings() if ik is None else ik
    return _solve(_problem(hand, f, target_in_palm, normal_in_palm, data, ik), seeds, ik, align_pad)


@dataclass(frozen=True, eq=False)
class IKBatch:
    """Result of :func:`confirm_points`: IK for a set of surface points and one finger."""

    finger: str
    """Finger name."""
    indices: np.ndarray
    """``(n,)`` int: surface point indices, as given."""
    configurations: np.ndarray
    """``(n, k)`` float [rad or m]: finger joint values per point (best effort where failed)."""
    success: np.ndarray
    """``(n,)`` bool: IK confirmed (tip at ``p + r n`` within tolerance, pad in its cone; and
    clear of the object when a collision checker was given)."""
    position_error: np.ndarray
    """``(n,)`` float [m]: tip distance to its target."""
    pad_angle: np.ndarray
    """``(n,)`` float [rad]: angle between the pad normal and ``-n``."""
    tip_targets_in_palm: np.ndarray
    """``(n, 3)`` float [m]: tip targets ``p + r n`` in the palm frame."""
    n_ik_calls: int
    """IK runs (seeds tried) in total."""
    time_s: float
    """Wall time [s]."""
    n_collision_rejections: int = 0
    """IK solutions rejected by the collision ``checker`` (0 without one)."""


def _seeds_per_point(ws: FingerWorkspace, pad_seeds: np.ndarray, near: np.ndarray, n_seeds: int, extra):
    """Per point: the extra seeds (finite rows), then the pad-test seeds, then the nearest samples."""
    out = []
    for i in range(len(pad_seeds)):
        order = [s for s in pad_seeds[i] if s >= 0]
        order += [s for s in near[i] if s not in order]
        seeds_i = ws.q[order[:n_seeds]]
        if extra is not None:
            ex = extra[i][np.all(np.isfinite(extra[i]), axis=1)]
            seeds_i = np.vstack([ex, seeds_i])
        out.append(seeds_i)
    return out


def _first_clear_solution(solve, seeds_i, checker, f, T):
    """One seed at a time (``solve(seeds) -> IKSolution``): the first IK solution clear of the object
    (a colliding solution moves on to the next seed). Returns ``(solution, ok, calls, rejected)``;
    the solution is the first seed's when none is clear."""
    first, calls, rejected = None, 0, 0
    for s in seeds_i:
        sol = solve(s[None, :])
        calls += sol.n_calls
        first = sol if first is None else first
        if sol.success:
            if checker.finger_free(f, sol.q, T):
                return sol, True, calls, rejected
            rejected += 1
    return first, False, calls, rejected


@dataclass(frozen=True, eq=False)
class ConfirmRequest:
    """What :func:`confirm_points` confirms: surface points of one finger at one palm pose."""

    finger: Finger | str
    """The finger (or its name); must be a selected finger."""
    indices: np.ndarray
    """``(n,)`` int: surface point indices."""
    candidates: CandidateMask | None = None
    """The filter result for the same pose, to reuse its seeds (optional; without it the seeds come
    from the filter's test with the hand's ``reach_tolerance``)."""
    extra_seeds: np.ndarray | None = None
    """Optional ``(n, S2, k)`` float [rad or m]: configurations tried first for each point (e.g. a
    confirmed neighbour's solution); NaN rows are ignored."""


def confirm_points(
    hand: Hand,
    workspace: HandWorkspace,
    surface,
    transform_object_to_palm,
    request: ConfirmRequest,
    ik: IKSettings | None = None,
    checker=None,
) -> IKBatch:
    """Confirm surface points for one finger with IK, seeded from its workspace samples.

    Args:
        hand, workspace, surface, transform_object_to_palm: as for :func:`candidate_mask`.
        request: the finger, its points, and optionally the filter result and extra seeds
            (:class:`ConfirmRequest`).
        ik: :class:`~reach_icr.settings.IKSettings` (:func:`solve_tip_ik`); its ``seeds`` are tried
            per point (nearest samples passing the pad test first, then the nearest samples by
            tip position). ``None``: the defaults with ``IK_SEEDS`` seeds.
        checker: a :class:`~reach_icr.hand.collision.CollisionChecker` of the hand and this object
            (optional). With it, a point is confirmed only by an IK solution whose finger is
            clear of the object (:meth:`~reach_icr.hand.collision.CollisionChecker.finger_free`); an
            IK solution that collides moves on to the next seed.

    Returns:
        A frozen :class:`IKBatch`.
    """
    t0 = time.perf_counter()
    ik = IKSettings(seeds=defaults.IK_SEEDS) if ik is None else ik
    n_seeds = ik.seeds
    finger, candidates, extra_seeds = request.finger, request.candidates, request.extra_seeds
    f = hand.finger(finger) if isinstance(finger, str) else finger
    ws = workspace.of(f)
    idx = np.array(request.indices, dtype=np.int64).reshape(-1)
    all_pts, all_nrm = (surface.points, surface.normals) if hasattr(surface, "points") else surface
    n_all = len(all_pts)
    if idx.size and (idx.min() < 0 or idx.max() >= n_all):
        raise InvalidParameterError(f"point indices must lie in 0..{n_all - 1}")
    # only the requested points move to the palm frame (a confirmation asks for a few of thousands)
    pts, normals = surface_in_palm((np.asarray(all_pts)[idx], np.asarray(all_nrm)[idx]), transform_object_to_palm)
    targets = pts + f.tip_radius * normals
    if candidates is not None and f.name in candidates.fingers:
        row = candidates.fingers.index(f.name)
        pad_seeds = candidates.seed_samples[row, idx, :n_seeds]
    else:
        _, pad_seeds = _finger_query(
            ws, f, targets, normals, hand.reach_tolerance, defaults.REACH_NEIGHBOURS, n_seeds
        )
    k_near = min(n_seeds, ws.n_samples)
    _, near = ws.tree.query(targets, k=k_near)
    near = np.asarray(near).reshape(len(idx), k_near)
    data = hand.model.createData()
    n = len(idx)
    q_out = np.zeros((n, f.n_joints))
    ok = np.zeros(n, dtype=bool)
    err = np.zeros(n)
    ang = np.zeros(n)
    calls = rejected = 0
    extra = None if extra_seeds is None else np.asarray(extra_seeds, dtype=float).reshape(n, -1, f.n_joints)
    T = as_transform(transform_object_to_palm) if checker is not None else None
    for i, seeds_i in enumerate(_seeds_per_point(ws, pad_seeds, near, n_seeds, extra)):
        problem = _problem(hand, f, targets[i], normals[i], data, ik)

        def solve(seeds, problem=problem):
            return _solve(problem, seeds, ik, True)

        if checker is None:
            sol = solve(seeds_i)
            ok[i], c, r = sol.success, sol.n_calls, 0
        else:
            sol, ok[i], c, r = _first_clear_solution(solve, seeds_i, checker, f, T)
        q_out[i], err[i], ang[i] = sol.q, sol.position_error, sol.pad_angle
        calls += c
        rejected += r
    for a in (idx, q_out, ok, err, ang, targets):
        a.setflags(write=False)
    return IKBatch(
        finger=f.name,
        indices=idx,
        configurations=q_out,
        success=ok,
        position_error=err,
        pad_angle=ang,
        tip_targets_in_palm=targets,
        n_ik_calls=calls,
        time_s=time.perf_counter() - t0,
        n_collision_rejections=rejected,
    )
