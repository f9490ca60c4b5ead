"""``reach-icr plan``: palm poses with reachable, collision-free independent contact regions.

``reach-icr plan OBJECT --hand HAND [--fingers a,b,c] [--object-scale S] [--mu --edges --layers
--alpha --test ...] [--extend paper|certified] [--top K] [--seed S] [--score volume|min_region|
quality] --json PATH [--png PATH] [--html PATH]``

Writes the plan JSON (:meth:`reach_icr.planning.planner.PlanResult.to_dict`), a one-line summary per
result on stdout and progress on stderr. When no pose gives an attainable force-closure grasp the
JSON still holds the empty result with its ``reason``, the reason goes to stderr as one line, and
the exit status is 3.
"""

from __future__ import annotations

import json
import sys

from .. import defaults
from ..errors import InvalidParameterError
from ..geometry.objects import get_object
from ..hand.model import load_hand
from ..planning.planner import plan
from ..settings import PlanSettings, setting_info
from .main import EXIT_NOT_FOUND, write_json

#: Settings with a flag of their own: ``(flag, flat key, type)``; help text, unit and default come from
#: :func:`reach_icr.settings.setting_info`. Every other setting is reachable as ``--setting KEY=VALUE``.
SETTING_FLAGS: tuple[tuple[str, str, object], ...] = (
    ("--fingers", "fingers", str),
    ("--object-scale", "object_scale", float),
    ("--mu", "mu", float),
    ("--edges", "edges", int),
    ("--layers", "layers", int),
    ("--normal-ray", "normal_ray", bool),
    ("--contact", "contact", str),
    ("--mu-torsion", "mu_torsion", float),
    ("--alpha", "alpha", float),
    ("--test", "test", str),
    ("--extend", "extend", str),
    ("--top", "top", int),
    ("--seed", "seed", int),
    ("--score", "score", str),
    ("--directions", "directions", int),
    ("--rolls", "rolls", int),
    ("--standoffs", "standoffs", "list"),
    ("--pose-budget", "pose_budget", int),
)
#: Choices of the flags that take one of a few names.
_CHOICES = {"contact": defaults.CONTACT_KINDS, "test": defaults.TESTS, "extend": defaults.EXTENSION_METHODS,
            "score": defaults.PLAN_SCORES}


def _add_setting_flag(p, flag: str, key: str, kind) -> None:
    info = setting_info()[key]
    unit = "" if info["unit"] in ("-", "count") else f" [{info['unit']}]"
    default = info["default"]
    shown = "all" if key == "fingers" else ("scaled to the hand" if key == "standoffs" else default)
    help_ = f"{info['doc']}{unit} (default {shown})"
    if kind is bool:
        p.add_argument(flag, dest=key, action="store_true", default=default, help=info["doc"])
    elif kind == "list":
        p.add_argument(flag, dest=key, default=default, help=f"comma-separated {help_}")
    else:
        p.add_argument(flag, dest=key, type=kind, default=default, choices=_CHOICES.get(key), help=help_)


def add_parser(subparsers) -> None:
    """Register the ``plan`` subcommand."""
    p = subparsers.add_parser("plan", help="plan palm poses with reachable ICRs for a hand")
    p.add_argument("object", help="built-in object name or mesh file")
    p.add_argument("--hand", required=True, help="shipped hand name (allegro, panda_hand, planar3) or .toml file")
    for flag, key, kind in SETTING_FLAGS:
        _add_setting_flag(p, flag, key, kind)
    p.add_argument("--setting", action="append", default=[], metavar="KEY=VALUE",
                   help="any other planner setting (reach_icr.settings; VALUE read as JSON), e.g. ik_tolerance=1e-5")
    p.add_argument("--no-cache", action="store_true", help="rebuild the fingertip workspaces, ignore the cache")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--audit", type=int, default=0, metavar="N",
                   help="re-check N sampled placements per grasp (force closure and Q, object, finger contacts on "
                        "an independent collision path); printed and stored in the JSON as 'audit'")
    p.add_argument("--json", metavar="PATH", required=True, help="write the plan as JSON ('-' for stdout)")
    p.add_argument("--png", metavar="PATH", help="picture of the best pose (matplotlib)")
    p.add_argument("--html", metavar="PATH", help="self-contained offline 3D viewer of the best pose")
    p.set_defaults(func=run)


def _standoffs(text):
    if text is None:
        return None
    try:
        vals = [float(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise InvalidParameterError(f"--standoffs must be comma-separated numbers [m], got '{text}'") from None
    if not vals:
        raise InvalidParameterError("--standoffs needs at least one value [m]")
    return vals


def _extra_settings(items) -> dict:
    flags = {key: flag for flag, key, _ in SETTING_FLAGS}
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


def settings_from_args(args) -> PlanSettings:
    """The :class:`~reach_icr.settings.PlanSettings` of parsed ``plan`` arguments.

    Raises:
        InvalidParameterError: a bad value or an unknown ``--setting`` key.
    """
    values = {key: getattr(args, key) for _, key, _ in SETTING_FLAGS}
    values["standoffs"] = _standoffs(values["standoffs"])
    return PlanSettings.from_dict(values, **_extra_settings(args.setting))


def run(args) -> int:
    """Handler of ``reach-icr plan``."""
    settings = settings_from_args(args)
    res = plan(args.object, args.hand, settings, progress=None if args.quiet else sys.stderr,
               use_cache=not args.no_cache)
    out = res.to_dict()
    audit = None
    if args.audit and not res.empty:
        audit = res.audit(samples=args.audit, object=args.object, hand=args.hand)
        out["audit"] = audit.to_dict()
    write_json(args.json, out)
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
            f"{r.finger_pair_collisions} of {r.finger_pair_checks} point pairs"
        )
    if audit is not None:
        print(audit.summary())
    c = res.counts
    print(f"{c['poses']} poses, {c['candidates']} candidates, {c['ik_calls']} IK calls, "
          f"{c['collision_checks']} object collision checks, {c['finger_pair_checks']} finger checks; "
          f"time [s]: {stages}, total {t.get('total', 0.0):.2f}")
    if args.png or args.html:
        obj = get_object(args.object)
        if settings.object_scale != 1.0:
            obj = obj.moved(scale=settings.object_scale)
        hand = load_hand(args.hand, fingers=settings.fingers)
        if args.png:
            from ..viz.html import plot_plan_png

            plot_plan_png(res, obj, hand, args.png)
        if args.html:
            from ..viz.html import write_plan_html

            write_plan_html(res, obj, hand, args.html)
    return 0
