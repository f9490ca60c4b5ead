"""``reach-icr plan``: palm poses with reachable, collision-free independent contact regions.

``reach-icr plan OBJECT --hand HAND [--fingers a,b,c] [--object-scale S] [--mu --edges --layers
--alpha --test ...] [--extend paper|certified] [--top K] [--seed S] [--score volume|min_region|
quality] --json PATH [--png PATH] [--html PATH] [--glb PATH]``

Writes the plan JSON (:meth:`reach_icr.planning.planner.PlanResult.to_dict`), a one-line summary per
result on stdout and progress on stderr. When no pose gives an attainable force-closure grasp the
JSON still holds the empty result with its ``reason``, the reason goes to stderr as one line, and
the exit status is 3.
"""

from __future__ import annotations

import sys

from .. import defaults


def add_parser(subparsers) -> None:
    """Register the ``plan`` subcommand."""
    from .main import add_contact_args

    p = subparsers.add_parser("plan", help="plan palm poses with reachable ICRs for a hand")
    p.add_argument("object", help="built-in object name or mesh file")
    p.add_argument("--hand", required=True, help="shipped hand name (allegro, panda_hand, planar3) or .toml file")
    p.add_argument("--fingers", help="finger subset, e.g. thumb,index,middle (default: all)")
    p.add_argument("--object-scale", type=float, default=1.0, help="uniform object scale (default 1)")
    add_contact_args(p)
    p.add_argument("--alpha", type=float, default=defaults.ALPHA, help=f"quality fraction (default {defaults.ALPHA})")
    p.add_argument("--test", choices=defaults.TESTS, default=defaults.TEST, help="inclusion test (default vertex)")
    p.add_argument("--extend", choices=defaults.EXTENSION_METHODS, help="extend the reachable regions")
    p.add_argument("--top", type=int, default=defaults.PLAN_TOP, help=f"poses returned (default {defaults.PLAN_TOP})")
    p.add_argument("--seed", type=int, default=defaults.SEED, help="seed (the plan is deterministic given it)")
    p.add_argument("--score", choices=defaults.PLAN_SCORES, default=defaults.PLAN_SCORE,
                   help="pose score: volume (default), min_region or quality (Q0)")
    p.add_argument("--directions", type=int, default=defaults.PLAN_DIRECTIONS,
                   help=f"approach directions (default {defaults.PLAN_DIRECTIONS})")
    p.add_argument("--rolls", type=int, default=defaults.PLAN_ROLLS,
                   help=f"roll angles (default {defaults.PLAN_ROLLS})")
    p.add_argument("--standoffs", help="comma-separated stand-offs [m] (default: scaled to the hand)")
    p.add_argument("--pose-budget", type=int, default=defaults.PLAN_POSE_BUDGET,
                   help=f"poses given the grasp search (default {defaults.PLAN_POSE_BUDGET})")
    p.add_argument("--no-cache", action="store_true", help="rebuild the fingertip workspaces, ignore the cache")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--json", metavar="PATH", required=True, help="write the plan as JSON ('-' for stdout)")
    p.add_argument("--png", metavar="PATH", help="picture of the best pose (matplotlib)")
    p.add_argument("--html", metavar="PATH", help="self-contained offline 3D viewer of the best pose")
    p.add_argument("--glb", metavar="PATH", help="binary glTF scene of the best pose (Blender, glTF viewers)")
    p.set_defaults(func=run)


def _standoffs(text):
    from ..errors import InvalidParameterError

    if text is None:
        return None
    try:
        vals = [float(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise InvalidParameterError(f"--standoffs must be comma-separated numbers [m], got '{text}'") from None
    if not vals:
        raise InvalidParameterError("--standoffs needs at least one value [m]")
    return vals


def run(args) -> int:
    """Handler of ``reach-icr plan``."""
    from ..logs import progress_stream
    from ..planning.planner import plan
    from .main import EXIT_NOT_FOUND, write_json

    res = plan(
        args.object, args.hand, fingers=args.fingers, object_scale=args.object_scale, mu=args.mu,
        edges=args.edges, layers=args.layers, normal_ray=args.normal_ray, contact=args.contact,
        mu_torsion=args.mu_torsion, alpha=args.alpha,
        test=args.test, extend=args.extend, top=args.top, seed=args.seed, score=args.score,
        progress=None if args.quiet else progress_stream("reach_icr.plan"),
        directions=args.directions, rolls=args.rolls,
        standoffs=_standoffs(args.standoffs), pose_budget=args.pose_budget,
        use_cache=not args.no_cache,
    )
    obj, hand = _object_and_hand(args)
    from ..planning.plan_json import plan_document

    write_json(args.json, plan_document(res, hand, obj))
    t = res.timing_s
    stages = ", ".join(f"{k} {t.get(k, 0.0):.2f}" for k in
                       ("workspace", "filter", "initial_grasp", "icr", "ik", "collision", "extension"))
    if res.empty:
        print(f"reach-icr: nothing found: {' '.join(res.reason.split())}", file=sys.stderr)
        return EXIT_NOT_FOUND
    for r in res.results:
        print(
            f"#{r.rank}: {res.object_name} with {res.hand_name} ({', '.join(res.finger_names)}): grasp "
            f"{r.grasp.tolist()} Q0 = {r.quality:.4g}, reachable region sizes {list(r.sizes)} "
            f"(volume {r.volume}, before IK {r.icr_volume}), finger contacts in "
            f"{r.finger_pair_collisions}/{r.finger_pair_checks} sampled placements"
        )
    c = res.counts
    print(f"{c['poses']} poses, {c['candidates']} candidates, {c['ik_calls']} IK calls, "
          f"{c['collision_checks']} object collision checks, {c['finger_pair_checks']} finger checks; "
          f"time [s]: {stages}, total {t.get('total', 0.0):.2f}")
    if args.png or args.html or args.glb:
        if args.png:
            from ..viz.html import plot_plan_png

            plot_plan_png(res, obj, hand, args.png)
        if args.html:
            from ..viz.html import write_plan_html

            write_plan_html(res, obj, hand, args.html)
        if args.glb:
            from ..viz.scene3d import write_plan_glb

            write_plan_glb(res, obj, hand, args.glb)
    return 0


def _object_and_hand(args):
    """The object (same surface and scale as the planner's) and the hand (same fingers)."""
    from ..geometry.objects import get_object
    from ..hand.model import load_hand

    obj = get_object(args.object)
    if args.object_scale != 1.0:
        obj = obj.moved(scale=args.object_scale)
    return obj, load_hand(args.hand, fingers=args.fingers)
