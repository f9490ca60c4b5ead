"""Planning for parallel-jaw grippers: regions, the palm-pose tolerance and the jaw opening.

``docs/parallel-jaw.md`` defines what is computed; :mod:`~reach_icr.planning.jaw_model` closes
the jaws. Stages (timed as ``filter``, ``initial_grasp``, ``icr``, ``tolerance``, ``collision``):

1. Candidate palm poses: approach directions (Fibonacci sphere) x roll angles about them (half a
   turn: the pads are symmetric) x depths of the tool centre point below the object's near end.
   The jaws are closed from every pose at once (vectorized); a pose is kept when both pads touch
   a point whose normal lies in the pad's cone and the opening fits the jaws.
2. The soft-contact quality ``Q`` of each pose's contact pair (Qhull), best first.
3. Per pose, best ``Q`` first: FCL checks of the palm, and of both fingers open (approach) and
   closed (grasp); the ICRs of the pair (:func:`~reach_icr.icr.regions.compute_icr`, the pad
   cones as candidate masks), so every pair of region points has ``Q >= alpha * Q0``.
4. The palm-pose tolerance (:mod:`~reach_icr.planning.jaw_tolerance`): the largest translation
   ``t`` [m] and rotation ``theta`` [rad] (about the tool centre point) for which every palm
   error within them provably closes the jaws on contacts inside the regions (a certificate
   on the closing model, found by bisection), with FCL clearance of the closed hand sampled at
   the bound. The size check (:func:`~reach_icr.planning.poses.object_thickness`, seconds on a
   large scan) runs only when no palm pose closes, to say why.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import defaults
from ..errors import ObjectTooLargeError
from ..frames import rotation_a_to_d as _rotation_a_to_d
from ..frames import rotvec as _rotvec
from ..geometry.closure import grasp_quality
from ..hand.collision import CollisionChecker
from ..icr.extension import extend_icr
from ..icr.regions import compute_icr
from .jaw_model import close_jaws, inverse_transforms, jaw_geometry
from .jaw_tolerance import JAW_TOL_ROTATION_CAP, JAW_TOL_TRANSLATION_CAP, palm_pose_tolerance
from .poses import fibonacci_sphere, object_thickness
from .results import FingerResult, PlannedGrasp, PlanResult, _ro

__all__ = ["plan_parallel_jaw"]

#: Candidate poses: depths of the tool centre point below the object's near end, as fractions
#: of the object's extent along the approach (from the near end).
JAW_DEPTHS = (0.15, 0.35, 0.5, 0.7)
#: Roll angles over half a turn.
JAW_ROLLS = 6
#: Approach directions.
JAW_DIRECTIONS = 32
#: Coarse pass: about this many surface points (evenly strided) rank the candidate poses, and
#: the best ones are closed on every point.
JAW_COARSE_POINTS = 4000
JAW_EXACT_POSES = 96
#: Poses given the full treatment (collision, regions, tolerance) at most.
JAW_POSE_BUDGET = 6
def _candidate_palms(obj, hand, jaw, directions, rolls, depths):

    dirs = fibonacci_sphere(directions) if np.ndim(directions) == 0 else np.asarray(directions, float)
    pts = obj.points
    tcp = jaw.tcp
    out, meta = [], []
    for d in dirs:
        d = d / np.linalg.norm(d)
        along = (pts - obj.center) @ d
        near, far = float(along.min()), float(along.max())
        R0 = _rotation_a_to_d(hand.approach_direction, d)
        for k in range(rolls):
            phi = math.pi * k / rolls
            R = _rotvec(d, phi) @ R0
            for f in depths:
                centre = obj.center + (near + f * (far - near)) * d
                T = np.eye(4)
                T[:3, :3] = R
                T[:3, 3] = centre - R @ tcp
                out.append(T)
                meta.append((d, phi, float(f)))
    return np.array(out), meta


def _pad_cone_ok(jaw, obj, palms, contacts):
    """Contact normals oppose each pad within its cone (object frame)."""
    ok = np.ones(len(palms), bool)
    for pad in range(2):
        n = obj.normals[np.maximum(contacts[:, pad], 0)]
        d = jaw.axis if pad == 0 else -jaw.axis
        d_obj = np.einsum("bij,j->bi", palms[:, :3, :3], d)
        ok &= np.einsum("bi,bi->b", n, d_obj) <= -jaw.cos_half_angle[pad]
    return ok


def _cone_mask(jaw, obj, palm):
    """Candidate masks: points whose normal opposes each pad within its cone at ``palm``."""
    out = []
    for pad in range(2):
        d = palm[:3, :3] @ (jaw.axis if pad == 0 else -jaw.axis)
        out.append(obj.normals @ d <= -jaw.cos_half_angle[pad])
    return np.array(out)


def _shifted(palm, jaw, shift):
    T = palm.copy()
    T[:3, 3] = T[:3, 3] + palm[:3, :3] @ (jaw.axis * shift)
    return T


def _local_points(jaw, obj, palm, margin, grasp):
    """Points that closings from palm errors within ``margin`` can touch: near the pads'
    footprints at ``palm``, and within ``2 margin`` of the front contact along the axis (a palm
    error moves a point's ``s`` relative to another's by at most ``margin``; the rest stay
    behind the front)."""
    X = (obj.points - palm[:3, 3]) @ palm[:3, :3]
    s, u, v = X @ jaw.axis, X @ jaw.u, X @ jaw.v
    c = jaw.face0.mean(axis=0)
    near = (np.abs(u - c @ jaw.u) <= jaw.half_size[0] + margin) & (np.abs(v - c @ jaw.v) <= jaw.half_size[1] + margin)
    front = (s <= s[grasp[0]] + 2 * margin) | (s >= s[grasp[1]] - 2 * margin)
    return np.flatnonzero(near & front)


def _coarse_ranking(obj, jaw, wset, palms, meta):
    """The ``JAW_EXACT_POSES`` most promising poses, by the soft quality of the contacts made by
    closing on every ``k``-th point (about ``JAW_COARSE_POINTS`` of them)."""

    stride = max(1, obj.n_points // JAW_COARSE_POINTS)
    if stride == 1 or len(palms) <= JAW_EXACT_POSES:
        return palms, meta
    sub = np.arange(0, obj.n_points, stride)
    cl = close_jaws(jaw, obj.points[sub], inverse_transforms(palms))
    contacts = np.where(cl.contacts >= 0, sub[np.maximum(cl.contacts, 0)], -1)
    ok = cl.valid & _pad_cone_ok(jaw, obj, palms, contacts)
    q = np.full(len(palms), -np.inf)
    for b in np.flatnonzero(ok):
        q[b] = grasp_quality(wset.of(contacts[b]))
    keep = np.argsort(-q, kind="stable")[:JAW_EXACT_POSES]
    keep = keep[np.isfinite(q[keep])] if np.isfinite(q[keep]).any() else keep
    return palms[keep], [meta[i] for i in keep]


def _check_size(obj, hand, jaw):

    thick = object_thickness(obj)
    if math.isfinite(thick) and thick > jaw.max_opening:
        raise ObjectTooLargeError(
            f"object '{obj.name}' is too large for the parallel-jaw hand '{hand.name}': its thinnest part "
            f"is about {thick:.4g} m thick, but the jaws open at most {jaw.max_opening:.4g} m; scale the "
            "object down (--object-scale) or use a larger hand"
        )


def plan_parallel_jaw(obj, hand, jaw, wset, *, alpha, test, extend, top, seed, score, say, params, t_start,  # noqa: PLR0913 (one record in a follow-up)
                      directions=JAW_DIRECTIONS, rolls=JAW_ROLLS, check_size=True):
    """Plan a parallel-jaw grasp (module docstring). Called by :func:`~reach_icr.planning.planner.plan`.

    Returns:
        A :class:`~reach_icr.planning.planner.PlanResult`; each result's ``parallel_jaw`` entry
        holds the jaw opening, the joint values and the palm-pose tolerance.
    """

    timing = {k: 0.0 for k in ("filter", "initial_grasp", "icr", "tolerance", "collision", "extension")}
    counts = {"poses": 0, "poses_valid": 0, "poses_searched": 0, "poses_confirmed": 0}
    params = dict(params, gripper="parallel_jaw")

    def finish(results, reason=""):
        timing["total"] = time.perf_counter() - t_start
        return PlanResult(object_name=obj.name, hand_name=hand.name, finger_names=hand.finger_names,
                          results=tuple(results), timing_s=timing, counts=counts, parameters=params, reason=reason)

    t0 = time.perf_counter()
    palms, meta = _candidate_palms(obj, hand, jaw, directions, rolls, JAW_DEPTHS)
    counts["poses"] = len(palms)
    palms, meta = _coarse_ranking(obj, jaw, wset, palms, meta)
    cl = close_jaws(jaw, obj.points, inverse_transforms(palms))
    ok = cl.valid & _pad_cone_ok(jaw, obj, palms, cl.contacts)
    counts["poses_valid"] = int(ok.sum())
    timing["filter"] = time.perf_counter() - t0
    if not ok.any():
        if check_size:  # only now: the thickness estimate costs seconds on a large scan
            _check_size(obj, hand, jaw)
        why = (f"closing the jaws of '{hand.name}' from {len(palms)} palm poses never gave two pad contacts "
               "within the pad cones and the opening; the object may be too large, too small or too thin")
        say(why)
        return finish([], why)
    t0 = time.perf_counter()
    cand = np.flatnonzero(ok)
    pairs = cl.contacts[cand]
    uniq, first = np.unique(pairs, axis=0, return_index=True)
    q_pair = np.array([grasp_quality(wset.of(p)) for p in uniq])
    order = [cand[first[i]] for i in np.argsort(-q_pair) if q_pair[i] > defaults.FACET_TOL]
    timing["initial_grasp"] = time.perf_counter() - t0
    say(f"{len(palms)} palm poses, {counts['poses_valid']} close on two pad contacts, "
        f"{len(order)} distinct force-closure pairs")
    checker = CollisionChecker(hand, obj, seed=seed)
    results = []
    for b in order:
        if counts["poses_searched"] >= JAW_POSE_BUDGET or len(results) >= top:
            break
        counts["poses_searched"] += 1
        res = _confirm_pose(obj, hand, jaw, wset, checker, palms[b], meta[b], cl, b, alpha, test, extend,
                            seed, timing, compute_icr)
        if res is None:
            continue
        counts["poses_confirmed"] += 1
        results.append(res)
        say(f"pose {b}: grasp {res['grasp']}, Q0 {res['quality']:.4g}, regions {list(map(len, res['regions']))}, "
            f"tolerance {res['jaw']['palm_pose_tolerance']['translation_mm']:.2f} mm / "
            f"{res['jaw']['palm_pose_tolerance']['rotation_deg']:.2f} deg")
    if not results:
        why = (f"none of the {counts['poses_searched']} best jaw contact pairs of '{hand.name}' was "
               "collision-free with its regions; try more approach directions or another object scale")
        say(why)
        return finish([], why)
    return finish(_ranked(results, score, hand))


def _confirm_pose(obj, hand, jaw, wset, checker, palm0, meta, cl, b, alpha, test, extend, seed, timing,  # noqa: PLR0913
                  compute_icr):
    t0 = time.perf_counter()
    palm = _shifted(palm0, jaw, float(cl.shift[b]))
    q = cl.q[b]
    T = np.linalg.inv(palm)
    q_open = jaw.open_q()
    clear = checker.static_free(T) and all(
        checker.finger_free(f, [qq], T) and checker.finger_free(f, [qo], np.linalg.inv(palm0))
        for f, qq, qo in zip(hand.fingers, q, q_open, strict=True))
    timing["collision"] += time.perf_counter() - t0
    if not clear:
        return None
    t0 = time.perf_counter()
    grasp = cl.contacts[b]
    mask = _cone_mask(jaw, obj, palm)
    lever = jaw.max_opening / 2 + float(np.linalg.norm(jaw.half_size))
    local = _local_points(jaw, obj, palm, JAW_TOL_TRANSLATION_CAP + JAW_TOL_ROTATION_CAP * lever, grasp)
    near = np.zeros(obj.n_points, bool)
    near[local] = True
    mask &= near[None, :]
    icr = compute_icr(wset, grasp, alpha=alpha, test=test, candidate_mask=mask)
    regions = icr.regions
    timing["icr"] += time.perf_counter() - t0
    if extend is not None:

        t0 = time.perf_counter()
        regions = extend_icr(icr, method=extend, candidate_mask=mask).regions
        timing["extension"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    rmask = np.zeros((2, obj.n_points), bool)
    for k in range(2):
        rmask[k, regions[k]] = True
    tol = palm_pose_tolerance(jaw, obj, palm, rmask, checker, hand, seed=seed)
    timing["tolerance"] += time.perf_counter() - t0
    d, phi, depth = meta
    return {
        "palm": palm, "direction": d, "roll": phi, "depth": depth, "grasp": grasp.tolist(), "quality": icr.quality,
        "regions": regions, "icr": icr, "q": q, "extend": extend, "jaw": {
            "opening_m": float(cl.opening[b]),
            "joint_values": [float(x) for x in q],
            "tcp_in_palm": jaw.tcp.tolist(),
            "coupled": jaw.coupling is not None,
            "palm_pose_tolerance": tol.to_dict(),
        },
    }


def _configurations(jaw, obj, palm, finger_index, region):
    """Joint value at which the finger's face plane passes through each region point (palm fixed)."""
    X = (obj.points[region] - palm[:3, 3]) @ palm[:3, :3]
    s = X @ jaw.axis
    a0 = jaw.face0[finger_index] @ jaw.axis
    da = jaw.motion[finger_index] @ jaw.axis
    return ((s - a0) / da)[:, None]


def _score(kind: str, sizes, quality: float) -> float:
    if kind == "volume":
        return float(np.prod([float(x) for x in sizes]))
    if kind == "min_region":
        return float(min(sizes))
    return float(quality)


def _ranked(results, score, hand):

    out = []
    for r in results:
        sizes = [len(x) for x in r["regions"]]
        r["score"] = _score(score, sizes, r["quality"])
    results.sort(key=lambda r: -r["score"])

    jaw = jaw_geometry(hand)
    for rank, r in enumerate(results, start=1):
        fres = []
        for k, f in enumerate(hand.fingers):
            reg = np.asarray(r["regions"][k], np.int64)
            fres.append(FingerResult(
                name=f.name, tip_frame=f.tip_frame, tip_radius=float(f.tip_radius),
                joint_names=tuple(f.joint_names), region=_ro(reg),
                configurations=_ro(_configurations(jaw, r["icr"].wrench_set.obj, r["palm"], k, reg)),
                initial_contact=int(r["grasp"][k]), initial_configuration=_ro([r["q"][k]]),
            ))
        out.append(PlannedGrasp(
            rank=rank, palm_in_object=_ro(r["palm"]), approach_direction=_ro(r["direction"]), roll=float(r["roll"]),
            standoff=float(r["depth"]), grasp=_ro(r["grasp"], np.int64), quality=float(r["quality"]),
            regions=tuple(_ro(x, np.int64) for x in r["regions"]), score=float(r["score"]),
            icr_volume=int(np.prod([len(x) for x in r["regions"]])), extension=r["extend"], fingers=tuple(fres),
            finger_pair_checks=0, finger_pair_collisions=0, parallel_jaw=r["jaw"],
        ))
    return out
