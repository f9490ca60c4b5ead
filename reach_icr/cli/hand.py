"""``reach-icr hand HAND [--fingers a,b] [--object OBJ] [--png PATH] [--json PATH]``: hand diagnostic.

Prints the hand's fingers, joints, tip frames, pad directions and cones, each finger's workspace
extent and the hand's span; with ``--object``, how many palm poses and candidate points survive
each stage, per finger, naming the stage that removes the most
(:func:`reach_icr.hand.diagnostic.diagnose_hand`). ``--png`` draws each finger's workspace samples
against the object at the best pose.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
from .. import defaults
from .args import add_pose_search_flags, add_setting_flags


def add_parser(subparsers) -> None:
    """Register the ``hand`` subcommand."""
    p = subparsers.add_parser("hand", help="diagnose a hand: fingers, workspaces, and what survives on an object")
    p.add_argument("hand", help="shipped hand name or hand description .toml")
    p.add_argument("--fingers", help="finger subset, e.g. thumb,index,middle (default: all)")
    p.add_argument("--object", help="built-in object name or mesh file: count what survives each stage")
    p.add_argument("--object-scale", type=float, default=1.0, help="uniform object scale (default 1)")
    add_pose_search_flags(p)
    p.add_argument("--mu", type=float, default=defaults.MU, help=f"friction coefficient (default {defaults.MU})")
    p.add_argument("--seed", type=int, default=defaults.SEED, help="seed of the planner's search")
    add_setting_flags(p, ["ik_tolerance"])  # flat fingers need a looser one (docs/hands.md)
    p.add_argument("--no-plan", action="store_true", help="skip the planner's stages (searched, grasped, confirmed)")
    p.add_argument("--png", metavar="PATH", help="picture of the fingertip workspaces (at the best pose)")
    p.add_argument("--json", metavar="PATH", help="write the report as JSON ('-' for stdout)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``reach-icr hand``."""
    from ..errors import InvalidParameterError
    from ..hand.diagnostic import diagnose_hand, plot_hand_report
    from ..hand.model import load_hand
    from .common import write_json

    hand = load_hand(args.hand, fingers=args.fingers)
    obj = None
    if args.object:
        from ..geometry.objects import get_object

        if not args.object_scale > 0:
            raise InvalidParameterError(f"--object-scale must be > 0, got {args.object_scale}")
        obj = get_object(args.object)
        if args.object_scale != 1.0:
            obj = obj.moved(scale=args.object_scale)
    report = diagnose_hand(hand, obj, directions=args.directions, rolls=args.rolls,
                           standoffs=list(args.standoffs) if args.standoffs else None,
                           run_plan=not args.no_plan, mu=args.mu,
                           seed=args.seed, pose_budget=args.pose_budget, ik_tolerance=args.ik_tolerance)
    print(report.format())
    if args.json:
        write_json(args.json, report.to_dict())
    if args.png:
        plot_hand_report(report, hand, obj, args.png)
    return 0
