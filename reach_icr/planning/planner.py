"""Hand-aware planning: a palm-pose search for reachable independent contact regions.

This is where the hand half (:mod:`~reach_icr.hand.model`, :mod:`~reach_icr.hand.workspace`,
:mod:`~reach_icr.hand.reach`, :mod:`~reach_icr.hand.collision`) meets the geometry half
(:mod:`~reach_icr.icr.regions`, :mod:`~reach_icr.icr.extension`). The geometry layer only ever sees the
hand as a boolean candidate mask per finger.

Frames
------
Object points are in the **object frame**. A palm pose is reported as ``palm_in_object`` (the
palm frame's pose in the object frame, ``x_object = R x_palm + t``); the hand modules take its
inverse ``transform_object_to_palm``. Joint values are in the hand's URDF units [rad or m].

The pipeline
------------
:func:`plan` builds a :class:`~reach_icr.planning.scene.PlanningScene` (hand, workspaces, object,
wrenches, collision model: what every pose shares), generates the candidate palm poses
(:mod:`~reach_icr.planning.poses`), and runs the named stages of :mod:`~reach_icr.planning.stages`
over them: ``filter`` -> attainability probe -> ``initial_grasp`` and ``icr`` -> ``extension``,
``ik`` and ``collision`` confirmation -> finger-pair samples -> scoring
(:mod:`~reach_icr.planning.scoring`). Each stage is timed (``timing_s``) and counted (``counts``).

Skipping poses that cannot win
------------------------------
Each stage only removes points, so the product of the candidate counts bounds the ICR volume,
and the ICR volume bounds the confirmed volume (without extension). Poses are searched in order
of the first bound (at most ``pose_budget`` of them), confirmed in order of the second, and a
pose is skipped as soon as its bound cannot beat the ``top``-th best confirmed score.
With extension the second bound does not hold, and only the first is used.
"""

from __future__ import annotations

import heapq
import time
from dataclasses import replace

import numpy as np

from .. import defaults
from ..geometry.wrenches import primitive_wrenches
from ..hand.joint_state import HandJoints
from ..hand.model import Hand, load_hand
from ..settings import PlanSettings
from .jaw_model import jaw_geometry
from .parallel_jaw import JAW_DIRECTIONS, JAW_ROLLS, plan_parallel_jaw
from .plan_json import with_robot_fields
from .poses import candidate_palm_poses, hand_span, object_thickness, palm_poses
from .probing import ProbeRounds
from .records import ClearedRegions, InitialGrasp
from .results import FingerResult, PlannedGrasp, PlanResult, _ro
from .scene import PlanningScene, Progress, StageTimer, Tally, load_surface
from .stages import (
    PlanRun,
    clear_finger_pairs,
    confirm_regions,
    find_initial_grasp,
    grow_regions,
)

__all__ = [
    "FingerResult",
    "PlanResult",
    "PlannedGrasp",
    "candidate_palm_poses",
    "hand_span",
    "object_thickness",
    "plan",
]


def _why_no_pose(run: PlanRun, n_poses: int) -> str:
    if run.tally.poses_clear == 0:
        return f"the palm (or a resting finger) collides with the object at all {n_poses} palm poses"
    return (f"no palm pose puts a surface point within reach of every finger "
            f"({', '.join(run.scene.hand.finger_names)}) ({run.tally.poses_clear} collision-free poses of "
            f"{n_poses} checked); try other stand-offs or a smaller/larger object scale")


def _why_no_grasp(run: PlanRun) -> str:
    """The grasp-search stage's reason, with its numbers."""
    t = run.tally
    refused = ", ".join(f"{k} {n} of {run.tried[k]}" for k, n in run.refused.items())
    rate = {k: n / max(run.tried[k], 1) for k, n in run.refused.items()}
    worst = max(rate, key=rate.get)
    return (f"grasp search: no force-closure grasp that the hand can attain at the {t.poses_searched} palm poses "
            f"searched (of {t.poses_reachable} with reachable candidates for every finger, {t.poses_clear} clear of "
            f"the object, {t.poses} generated): force-closure grasps among the candidates at {run.fc_poses} of "
            f"them; IK or collision with the object refused contacts of {refused}; at {run.pair_blocked} poses no "
            f"combination of confirmed contacts kept the fingers apart, and finger-finger contact refused "
            f"{run.pair_refused} attained grasps. The {worst} is the most limiting finger ({100 * rate[worst]:.0f}% "
            "of its contacts refused): try other stand-offs (--standoffs), more approach directions "
            "(--directions), another finger subset (--fingers), or a longer anytime search "
            "(--setting search_time=SECONDS)")


def _initial_grasps(run: PlanRun, probed, rounds=None) -> list[InitialGrasp]:
    """Initial grasp and regions for the probed poses: the best ``pose_budget`` by estimate
    (skipping those whose probe found a finger with no attainable point), then, anytime, the
    other probed poses (those skipped last), and further rounds of the filter and probe down the
    coarse ranking (``rounds``, a :class:`~reach_icr.planning.probing.ProbeRounds`), while none
    has given a grasp and this search has run less than ``search_time`` seconds of CPU time (the
    process's, so that a busy machine does not cut the search short); returned best bound first."""
    budget, t_max = run.scene.settings.poses.pose_budget, run.scene.settings.poses.search_time
    first = [pp for pp in probed[:budget] if pp.estimate > 0]
    queue = [pp for pp in probed[budget:] if pp.estimate > 0] + [pp for pp in probed if pp.estimate <= 0]
    out = []
    t0 = time.process_time()
    for pp in first:
        ig = _initial_grasp_at(run, pp)
        if ig is not None:
            out.append(ig)
    while not out and time.process_time() - t0 <= t_max:
        if not queue:
            more = [] if rounds is None else rounds.next()
            if not more:
                break
            queue = [pp for pp in more if pp.estimate > 0] + [pp for pp in more if pp.estimate <= 0]
            continue
        ig = _initial_grasp_at(run, queue.pop(0))
        if ig is not None:
            out.append(ig)
    out.sort(key=lambda ig: (-ig.bound, ig.filtered.pose.index))
    return out


def _initial_grasp_at(run: PlanRun, pp) -> InitialGrasp | None:
    pose = pp.filtered.pose
    run.tally.poses_searched += 1
    found = find_initial_grasp(run, pp, run.scene.settings.seed + pose.index)
    if found is None:
        run.say(f"pose {pose.index}: no attainable force-closure grasp from the reachable sets")
        return None
    run.tally.poses_grasped += 1
    ig = grow_regions(run, pp, found)
    run.say(f"pose {pose.index}: grasp {ig.icr.grasp.tolist()} Q0 = {ig.icr.quality:.4g}, "
            f"ICR sizes {list(ig.icr.sizes)}")
    return ig


def _aimed(obj, region, configurations, seed: int, seed_configuration):
    """The finger's nominal contact, the region point of largest tolerance
    (:func:`~reach_icr.icr.measures.region_centre`), and its joint values: the seed contact when
    none is larger. Every region point holds (the regions' guarantee), so aiming at the centre
    lets the fingertip miss the most."""
    from ..icr.measures import region_centre

    c = region_centre(obj, region, seed)
    if c == int(seed):
        return c, seed_configuration
    return c, configurations[int(np.searchsorted(region, c))]


def _planned(run: PlanRun, cr: ClearedRegions) -> PlannedGrasp:
    """The result record of a confirmed, cleared pose (rank 0 until ranked)."""
    from ..icr.measures import region_area, region_tolerance

    ig, pose = cr.initial, cr.initial.filtered.pose
    obj = run.scene.obj
    fingers = []
    for f, idx, qq, seed, qs in zip(run.scene.hand.fingers, cr.regions, cr.configurations, ig.icr.grasp,
                                    cr.initial_configurations, strict=True):
        start, q0 = _aimed(obj, idx, qq, int(seed), qs)
        fingers.append(FingerResult(
            name=f.name, tip_frame=f.tip_frame, tip_radius=float(f.tip_radius), joint_names=tuple(f.joint_names),
            region=_ro(idx), configurations=_ro(qq), initial_contact=start, initial_configuration=_ro(q0),
            points=_ro(obj.points[idx]), normals=_ro(obj.normals[idx]),
            area_mm2=1e3 ** (obj.dim - 1) * region_area(obj, idx),
            tolerance_mm=1e3 * region_tolerance(obj, idx, start)))
    grasp = np.array([f.initial_contact for f in fingers], np.int64)
    return PlannedGrasp(
        rank=0, palm_in_object=pose.palm_in_object, approach_direction=pose.direction, roll=pose.roll,
        standoff=pose.standoff, grasp=_ro(grasp), quality=float(ig.icr.quality), regions=cr.regions,
        score=run.score.final(cr.sizes, ig.icr.quality, [f.tolerance_mm for f in fingers]),
        icr_volume=cr.confirmed.icr_volume, extension=run.scene.settings.icr.extend, fingers=tuple(fingers),
        finger_pair_checks=cr.report["checked"], finger_pair_collisions=cr.report["colliding"],
        joints=HandJoints.from_hand(run.scene.hand), clearance=cr.report, seed_grasp=_ro(ig.icr.grasp),
    )


def _confirm_and_rank(run: PlanRun, searched: list[InitialGrasp]) -> list[PlannedGrasp]:
    """Confirm poses best bound first, skipping those that cannot enter the top; ranked results."""
    top = run.scene.settings.top
    best: list[tuple[float, int, PlannedGrasp]] = []  # min-heap of (score, -index, result)
    for ig in searched:
        if len(best) >= top and ig.bound <= best[0][0]:
            run.tally.poses_skipped += 1
            continue
        confirmed = confirm_regions(run, ig)
        cr = clear_finger_pairs(run, confirmed)
        if cr is None:
            run.tally.poses_unclear += 1
            run.say(f"pose {ig.filtered.pose.index}: the initial contacts' fingers touch; pose dropped")
            continue
        run.tally.poses_confirmed += 1
        res = _planned(run, cr)
        rep = cr.report
        run.say(f"pose {ig.filtered.pose.index}: confirmed sizes {confirmed.sizes} (from "
                f"{list(confirmed.grown_sizes)}), pairwise clear {cr.sizes} ({rep['before']['colliding']} of "
                f"{rep['before']['checked']} point pairs in contact before, {rep['reseeded']} re-seeded), "
                f"score {res.score:.4g}")
        item = (res.score, -ig.filtered.pose.index, res)
        if len(best) < top:
            heapq.heappush(best, item)
        elif item[:2] > best[0][:2]:
            heapq.heapreplace(best, item)
    ranked = sorted(best, key=lambda t: (-t[0], -t[1]))
    return [replace(r, rank=k) for k, (_, _, r) in enumerate(ranked, start=1)]


def _search(run: PlanRun, poses) -> tuple[list[PlannedGrasp], str]:
    """The stages over the candidate poses: ``(ranked results, reason when empty)``."""
    hand, obj = run.scene.hand, run.scene.obj
    if obj.dim == 3 and hand.n_fingers < 3 and run.scene.wrenches.contact == "point":
        return [], (f"{hand.n_fingers} point contacts cannot hold a 3D object in force closure (point contacts "
                    "with friction resist no torque about the line through them); use soft contacts (--contact "
                    "soft) or a hand or finger subset with at least 3 fingers")
    rounds = ProbeRounds(run, poses)
    probed = rounds.first()
    filtered = rounds.filtered
    run.say(f"{len(poses)} palm poses: {run.tally.poses_clear} clear of the object; full filter on "
            f"{len(filtered)} with candidates for every finger")
    if not filtered:
        return [], _why_no_pose(run, len(poses))
    run.say("attainability probe: best estimates "
            + ", ".join(f"pose {p.filtered.pose.index}: {p.estimate:.3g}" for p in probed[:4]))
    searched = _initial_grasps(run, probed, rounds)
    if not searched:
        return [], _why_no_grasp(run)
    return _confirm_and_rank(run, searched), ""


def _plan_jaw(object, hand, s, settings, keywords, say, t_start):
    """A parallel-jaw gripper's plan (:mod:`~reach_icr.planning.parallel_jaw`), or ``None`` for
    other hands. Soft contacts are its default (unless settings or keywords name a contact)."""

    h = hand if isinstance(hand, Hand) else load_hand(hand)
    jaw = jaw_geometry(h)
    if jaw is None:
        return None
    obj = load_surface(object, h, s)
    if obj.dim != 3:
        return None
    c = s.contact
    kind = c.kind if (settings is not None or "contact" in keywords) else "soft"
    wset = primitive_wrenches(obj, mu=c.mu, n_edges=c.edges, n_layers=c.layers, normal_ray=c.normal_ray,
                              contact=kind, mu_torsion=c.mu_torsion)
    params = {**s.to_dict(), "contact": wset.contact, "mu_torsion": wset.mu_torsion}
    if wset.contact == "point":
        why = ("2 point contacts cannot hold a 3D object in force closure (point contacts with friction resist "
               "no torque about the line through them); use soft contacts (--contact soft)")
        say(why)
        return PlanResult(object_name=obj.name, hand_name=h.name, finger_names=h.finger_names, results=(),
                          parameters=params, reason=why)
    d, r = s.poses.directions, s.poses.rolls
    return with_robot_fields(plan_parallel_jaw(
        obj, h, jaw, wset, alpha=s.icr.alpha, test=s.icr.test, extend=s.icr.extend, top=s.top, seed=s.seed,
        score="volume" if s.score == "tolerance" else s.score, say=say, params=params, t_start=t_start,
        directions=JAW_DIRECTIONS if np.ndim(d) == 0 and d == defaults.PLAN_DIRECTIONS else d,
        rolls=JAW_ROLLS if np.ndim(r) == 0 and r == defaults.PLAN_ROLLS else (int(r) if np.ndim(r) == 0 else len(r))),
        h, obj)


def plan(
    object,
    hand,
    settings: PlanSettings | None = None,
    *,
    progress=None,
    use_cache: bool = True,
    cache_dir=None,
    **keywords,
) -> PlanResult:
    """Plan grasps: palm poses with reachable, collision-free independent contact regions.

    Mirrors ``reach-icr plan OBJECT --hand HAND ...``. See the module docstring for the method.

    Args:
        object: built-in object name, mesh path, or ``SurfaceModel`` (object frame).
        hand: shipped hand name, ``.toml`` path, or a loaded ``Hand``.
        settings: a :class:`~reach_icr.settings.PlanSettings` (defaults if ``None``).
        progress: ``None`` (silent), a text stream such as ``sys.stderr``, or a callable taking
            one message string.
        use_cache, cache_dir: workspace disk cache (see :mod:`reach_icr.hand.workspace`).
        **keywords: settings by flat key, applied over ``settings`` (``mu``, ``alpha``, ``top``,
            ``seed``, ``fingers``, ``extend``, ``ik_tolerance``...: every key of
            :meth:`PlanSettings.to_dict <reach_icr.settings.PlanSettings.to_dict>`, with its unit
            and check in :mod:`reach_icr.settings`).

    Returns:
        A frozen :class:`PlanResult`; empty (with :attr:`PlanResult.reason`) when no pose gives
        a confirmed force-closure grasp. Its ``parameters`` hold every setting, so
        ``plan(object, hand, result.settings)`` re-runs it.

    Raises:
        ObjectTooLargeError: the object is too large for the hand (checked first).
        InvalidParameterError: bad settings. Errors of :func:`~reach_icr.hand.model.load_hand` and
        :func:`~reach_icr.geometry.objects.get_object` for bad hands and objects.
    """
    t_start = time.perf_counter()
    s = (settings or PlanSettings()).replace(**keywords)
    say = Progress(progress)
    timer = StageTimer()
    jaw_result = _plan_jaw(object, hand, s, settings, keywords, say, t_start)
    if jaw_result is not None:
        return jaw_result
    scene = PlanningScene.build(object, hand, s, timer, {"use_cache": use_cache, "cache_dir": cache_dir})
    say(f"workspace of {scene.hand.n_fingers} fingers ({scene.hand.name}) in {timer.seconds['workspace']:.2f} s")
    run = PlanRun(scene, timer, Tally(), say)
    poses = palm_poses(scene.hand, scene.workspace, scene.obj, s.poses)
    run.tally.poses = len(poses)
    results, reason = _search(run, poses)
    if reason:
        say(reason)
    else:
        say(f"{len(results)} pose(s) returned in {time.perf_counter() - t_start:.2f} s")
    timer.seconds["total"] = time.perf_counter() - t_start
    result = PlanResult(
        object_name=scene.obj.name, hand_name=scene.hand.name, finger_names=scene.hand.finger_names,
        results=tuple(results), timing_s=dict(timer.seconds), counts=run.tally.as_dict(scene.collision.counts),
        parameters={**s.to_dict(), "mu_torsion": scene.wrenches.mu_torsion, "poses": len(poses)}, reason=reason,
        object_model=object_model(scene.obj),
    )
    return with_robot_fields(result, scene.hand, scene.obj)  # the plan JSON's robot-stack fields


def object_model(obj) -> dict:
    """The plan JSON's ``object_model``: what a plan's indices refer to (:class:`PlanResult`)."""
    return {"name": obj.name, "center": [float(x) for x in obj.center], "rho": float(obj.rho),
            "surface": obj.surface, "spacing_mm": None if obj.spacing is None else 1000.0 * obj.spacing,
            "surface_seed": obj.sample_seed, "n_points": obj.n_points, "mesh_sha256": obj.source_sha256}
