"""``reach-icr plan``: palm poses with reachable, collision-free independent contact regions.

``reach-icr plan OBJECT --hand HAND [--fingers a,b,c] [--object-scale S] [--surface sampled|vertices
--spacing MM --surface-seed N] [--mu --edges --layers --alpha --test ...] [--extend paper|certified]
[--top K] [--seed S] [--score volume|min_region|quality|tolerance] [--audit N] --json PATH [--png PATH]
[--html PATH] [--glb PATH]``

A mesh file is planned on its sampled surface by default (``docs/objects.md``); the object the
JSON, the PNG and the 3D scene show is the planner's own (:func:`~reach_icr.planning.scene.load_surface`).

``--audit N`` re-checks N placements per result (:meth:`~reach_icr.planning.results.PlanResult.audit`),
prints one line per result and stores the audit under ``audit`` in the JSON; exit status 4 when
it finds a placement that breaks a promise.

Writes the plan JSON (:meth:`reach_icr.planning.planner.PlanResult.to_dict`), a one-line summary per
result on stdout and progress on stderr. When no pose gives an attainable force-closure grasp the
JSON still holds the empty result with its ``reason``, the reason goes to stderr as one line, and
the exit status is 3.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import json
import sys

from .. import defaults
from ..errors import InvalidParameterError
from ..settings import PlanSettings
from .args import (
    EXIT_AUDIT_FAILED,
    EXIT_NOT_FOUND,
    add_audit_arg,
    add_contact_args,
    add_object_args,
    add_pose_search_flags,
    fraction,
    json_output,
    nonneg_int,
    output_path,
    positive_int,
)
from .common import atomic_output, summary_stream, write_json


def add_parser(subparsers) -> None:
    """Register the ``plan`` subcommand."""
    p = subparsers.add_parser("plan", help="plan palm poses with reachable ICRs for a hand")
    add_object_args(p, mesh_surface=defaults.PLAN_MESH_SURFACE)
    p.add_argument("--hand", required=True, help="shipped hand name (allegro, panda_hand, planar3) or .toml file")
    p.add_argument("--fingers", help="finger subset, e.g. thumb,index,middle (default: all)")
    add_contact_args(p, contact_default=None)  # decided by the hand: see _default_contact
    p.add_argument("--alpha", type=fraction, default=defaults.ALPHA,
                   help=f"quality fraction in (0, 1] (default {defaults.ALPHA})")
    p.add_argument("--test", choices=defaults.TESTS, default=defaults.TEST, help="inclusion test (default vertex)")
    p.add_argument("--extend", choices=defaults.EXTENSION_METHODS, help="extend the reachable regions")
    p.add_argument("--top", type=positive_int, default=defaults.PLAN_TOP,
                   help=f"poses returned (default {defaults.PLAN_TOP})")
    p.add_argument("--seed", type=nonneg_int, default=defaults.SEED, help="seed (the plan is deterministic given it)")
    p.add_argument("--score", choices=defaults.PLAN_SCORES, default=defaults.PLAN_SCORE,
                   help=f"pose score: volume, min_region, quality (Q0) or tolerance (smallest finger "
                        f"tolerance [mm]); default {defaults.PLAN_SCORE}")
    add_pose_search_flags(p)
    p.add_argument("--setting", action="append", default=[], metavar="KEY=VALUE",
                   help="any other planner setting (reach_icr.settings; VALUE read as JSON), e.g. ik_tolerance=1e-5")
    add_audit_arg(p)
    p.add_argument("--no-cache", action="store_true", help="rebuild the fingertip workspaces, ignore the cache")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--json", metavar="PATH", type=json_output, required=True,
                   help="write the plan as JSON ('-' for stdout)")
    p.add_argument("--png", metavar="PATH", type=output_path(".png"), help="picture of the best pose (matplotlib)")
    p.add_argument("--html", metavar="PATH", type=output_path(".html", ".htm"),
                   help="self-contained offline 3D viewer of the best pose")
    p.add_argument("--glb", metavar="PATH", type=output_path(".glb"),
                   help="binary glTF scene of the best pose (Blender, glTF viewers)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``reach-icr plan``."""
    from ..limits import check_grasp_size
    from ..logs import progress_stream
    from ..planning.planner import plan

    if args.png:
        from ..viz.png import _plt

        _plt()  # matplotlib missing: say so before the work
    say = summary_stream(args.json)
    settings = settings_from_args(args)
    obj, hand = _object_and_hand(args, settings)  # the planner says when an object is too large for the hand
    per_point = (args.edges * (args.layers if obj.dim == 3 else 1) + bool(args.normal_ray)
                 + (2 if args.contact == "soft" else 0))
    n_fingers = len([f for f in (args.fingers or "").split(",") if f.strip()]) or 4
    check_grasp_size(n_fingers, per_point, 6 if obj.dim == 3 else 3)
    res = plan(args.object, args.hand, settings,
               progress=None if args.quiet else progress_stream("reach_icr.plan"), use_cache=not args.no_cache)
    from ..planning.plan_json import plan_document

    doc = plan_document(res, hand, obj)
    audit = res.audit(samples=args.audit, object=args.object, hand=hand) if args.audit and not res.empty else None
    if audit is not None:
        doc["audit"] = audit.to_dict()
    write_json(args.json, doc)
    t = res.timing_s
    stages = ", ".join(f"{k} {t.get(k, 0.0):.2f}" for k in
                       ("workspace", "filter", "initial_grasp", "icr", "ik", "collision", "extension"))
    if res.empty:
        print(f"reach-icr: nothing found: {' '.join(res.reason.split())}", file=sys.stderr)
        return EXIT_NOT_FOUND
    if res.parameters.get("gripper") == "parallel_jaw":
        _print_jaw(res, say)
    else:
        for r in res.results:
            print(
                f"#{r.rank}: {res.object_name} with {res.hand_name} ({', '.join(res.finger_names)}): grasp "
                f"{r.grasp.tolist()} Q0 = {r.quality:.4g}, reachable region sizes {list(r.sizes)} "
                f"(volume {r.volume}, before IK {r.icr_volume}), finger contacts in "
                f"{r.finger_pair_collisions}/{r.finger_pair_checks} sampled placements", file=say,
            )
        c = res.counts
        print(f"{c['poses']} poses, {c['candidates']} candidates, {c['ik_calls']} IK calls, "
              f"{c['collision_checks']} object collision checks, {c['finger_pair_checks']} finger checks; "
              f"time [s]: {stages}, total {t.get('total', 0.0):.2f}", file=say)
    if audit is not None:
        print(audit.summary() + f"\naudit: {'sound' if audit.sound else 'NOT SOUND'} ({audit.time_s:.1f} s)", file=say)
    if args.png or args.html or args.glb:
        if args.png:
            from ..viz.html import plot_plan_png

            with atomic_output(args.png) as tmp:
                plot_plan_png(res, obj, hand, tmp)
        if args.html:
            from ..viz.html import write_plan_html

            with atomic_output(args.html) as tmp:
                write_plan_html(res, obj, hand, tmp)
        if args.glb:
            from ..viz.viewer import write_plan_glb

            with atomic_output(args.glb) as tmp:
                write_plan_glb(res, obj, hand, tmp)
    if audit is not None and not audit.sound:
        print("reach-icr: the audit found placements that break the plan's promises (JSON 'audit')", file=sys.stderr)
        return EXIT_AUDIT_FAILED
    return 0


def _print_jaw(res, say) -> None:
    for r in res.results:
        j = r.parallel_jaw
        tol = j["palm_pose_tolerance"]
        print(
            f"#{r.rank}: {res.object_name} with {res.hand_name} (parallel jaw): contacts {r.grasp.tolist()} "
            f"Q0 = {r.quality:.4g}, region sizes {list(r.sizes)}, jaw opening {1e3 * j['opening_m']:.1f} mm, "
            f"palm-pose tolerance {tol['translation_mm']:.1f} mm and {tol['rotation_deg']:.1f} deg together "
            f"({tol['translation_only_mm']:.1f} mm alone, {tol['rotation_only_deg']:.1f} deg alone)", file=say,
        )
    t, c = res.timing_s, res.counts
    print(f"{c['poses']} palm poses, {c['poses_valid']} closing on two pad contacts, {c['poses_searched']} "
          "searched; time [s]: " + ", ".join(f"{k} {t.get(k, 0.0):.2f}" for k in
                                             ("filter", "initial_grasp", "icr", "tolerance", "collision"))
          + f", total {t.get('total', 0.0):.2f}", file=say)


def _object_and_hand(args, settings: PlanSettings):
    """The object (same surface and scale as the planner's) and the hand (same fingers)."""
    from ..hand.model import load_hand
    from ..planning.scene import load_surface

    hand = load_hand(args.hand, fingers=settings.fingers)
    return load_surface(args.object, hand, settings), hand


#: Settings with a flag of their own: ``(flag, flat key)``; every other setting is ``--setting KEY=VALUE``.
SETTING_FLAGS: tuple[tuple[str, str], ...] = tuple(
    (f"--{k.replace('_', '-')}", k) for k in (
        "fingers", "object_scale", "mu", "edges", "layers", "normal_ray", "contact", "mu_torsion", "alpha", "test",
        "extend", "top", "seed", "score", "directions", "rolls", "standoffs", "pose_budget", "surface",
        "surface_seed"))


def _extra_settings(items) -> dict:
    flags = dict((key, flag) for flag, key in SETTING_FLAGS)
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InvalidParameterError(f"--setting takes KEY=VALUE, got '{item}'")
        if key in flags:
            raise InvalidParameterError(f"--setting {key}=...: use {flags[key]} for this setting")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return out


def _default_contact(hand_name, fingers) -> str:
    from ..hand.model import load_hand
    from ..planning.jaw_model import jaw_geometry

    return "soft" if jaw_geometry(load_hand(hand_name, fingers=fingers)) is not None else defaults.CONTACT


def settings_from_args(args) -> PlanSettings:
    """The :class:`~reach_icr.settings.PlanSettings` of parsed ``plan`` arguments.

    Raises:
        InvalidParameterError: a bad value or an unknown ``--setting`` key.
    """
    values = {key: getattr(args, key) for _, key in SETTING_FLAGS}
    if values["contact"] is None:  # no --contact: soft for a parallel-jaw gripper, else point
        values["contact"] = _default_contact(args.hand, args.fingers)
    if values["standoffs"] is not None:
        values["standoffs"] = list(values["standoffs"])
    if getattr(args, "spacing", None) is not None:  # --spacing MM; the setting is in metres
        values["spacing"] = args.spacing / 1000.0
    return PlanSettings.from_dict(values, **_extra_settings(getattr(args, "setting", [])))
