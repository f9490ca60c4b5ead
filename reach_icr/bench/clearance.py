"""``reach-icr bench clearance``: what the finger-clearance guarantee costs, per object.

``reach-icr bench clearance [--objects PATHS ...] [--hand allegro] [--contact point,soft]
[--top 3] [--json PATH]`` plans the bottle and every mesh of ``--objects`` (default
``../shared/objects/ycb`` beside the repository, when present) at default settings, in this
process (the workspace cache warm after the first plan), once per contact model. The stage
``clearance`` (:func:`~reach_icr.planning.stages.clear_finger_pairs`) is watched: for each
returned grasp the regions it received (IK-confirmed, before the guarantee) and the ones it
returned are compared:

- region volume (product of the sizes) and per-finger ``tolerance_mm`` (radius of the largest
  geodesic disc around the initial contact inside the region), before and after;
- the checks of the final regions: point pairs, cleared by region bounds, by link bounds,
  tested exactly, FCL distance calls, and the time per check;
- the time of the stage over the whole plan (every pose it ran on): wall and CPU.

With two contact models it ends with the volume ratio soft / point per object (issue 14's
table). Nothing is asserted: this is a script that prints tables. Give ``uptime`` with it.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

from .contact import _objects  # the same object list as bench contact: the bottle, then the YCB folder


def add_parser(subparsers) -> None:
    from ..cli.args import positive_int

    p = subparsers.add_parser("clearance", help="cost of the finger-clearance guarantee: volume, tolerance, time")
    p.add_argument("--objects", nargs="*", default=None, help="mesh files or folders (default: ../shared/objects/ycb)")
    p.add_argument("--hand", default="allegro", help="hand (default allegro)")
    p.add_argument("--contact", default="point", help="contact models, comma-separated (default point)")
    p.add_argument("--top", type=positive_int, default=3, help="grasps per plan (default 3)")
    p.add_argument("--json", metavar="PATH", help="rows as JSON")
    p.set_defaults(func=run)


@contextlib.contextmanager
def _watch_clearance(calls: list):
    """Record every call of the planner's clearance resolution: inputs, result, wall and CPU time."""
    from ..planning import stages

    real = stages.resolve_conflicts

    def watched(model, regions, configurations, initial, *a, **kw):
        w0, c0 = time.perf_counter(), time.process_time()
        res = real(model, regions, configurations, initial, *a, **kw)
        calls.append({"initial": tuple(int(p) for p in initial), "before": [list(map(int, r)) for r in regions],
                      "result": res, "wall_s": time.perf_counter() - w0, "cpu_s": time.process_time() - c0})
        return res

    stages.resolve_conflicts = watched
    try:
        yield calls
    finally:
        stages.resolve_conflicts = real


def _grasp_row(obj, grasp, call) -> dict:
    import numpy as np

    from ..icr.measures import region_tolerance

    before = [np.asarray(r) for r in call["before"]]
    after = [f.region for f in grasp.fingers]
    c = call["result"].after.counts
    checks = max(c.exact_calls, 1)
    return {
        "rank": grasp.rank,
        "volume_before": int(np.prod([len(r) for r in before], dtype=object)),
        "volume_after": int(grasp.volume),
        "sizes_before": [len(r) for r in before], "sizes_after": [len(r) for r in after],
        "tolerance_mm_before": [1e3 * region_tolerance(obj, r, p)
                                for r, p in zip(before, call["initial"], strict=True)],
        "tolerance_mm_after": [1e3 * region_tolerance(obj, f.region, f.initial_contact) for f in grasp.fingers],
        "pairs": c.pairs, "by_region_bounds": c.cleared_by_region_bounds, "by_link_bounds": c.cleared_by_link_bounds,
        "tested_exactly": c.tested_exactly, "exact_calls": c.exact_calls,
        "colliding_before": call["result"].before.counts.colliding + call["result"].before.counts.static_colliding,
        "colliding_after": c.colliding + c.static_colliding, "check_s": c.time_s,
        "per_call_us": 1e6 * c.time_s / checks,
    }


def _plan_row(spec, hand, contact, top) -> dict:
    from ..errors import ReachICRError
    from ..geometry.objects import get_object
    from ..planning.planner import plan

    name = Path(spec).stem
    calls: list = []
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        with _watch_clearance(calls):
            res = plan(spec, hand, top=top, contact=contact)
    except ReachICRError as exc:
        return {"object": name, "contact": contact, "found": False, "reason": str(exc)}
    row = {"object": name, "contact": contact, "found": not res.empty, "reason": res.reason,
           "plan_wall_s": time.perf_counter() - t0, "plan_cpu_s": time.process_time() - c0,
           "clearance_wall_s": sum(c["wall_s"] for c in calls), "clearance_cpu_s": sum(c["cpu_s"] for c in calls),
           "clearance_calls": len(calls), "stage_clearance_s": res.timing_s.get("clearance", 0.0), "grasps": []}
    obj = get_object(spec)
    by_initial = {c["initial"]: c for c in calls}
    for g in res.results:
        call = by_initial.get(tuple(int(p) for p in g.grasp))
        if call is not None:
            row["grasps"].append(_grasp_row(obj, g, call))
    return row


def _fmt_tol(xs) -> str:
    return "/".join(f"{x:.1f}" for x in xs)


HEADER = ("| object | contact | rank | volume before -> after | tolerance_mm before -> after (per finger) | "
          "colliding pairs before -> after | pairs: region bounds / link bounds / exact (FCL calls) | "
          "check [s] (us per FCL call) | plan wall / CPU [s] | clearance stage wall / CPU [s] (calls) |\n"
          "|---|---|---|---|---|---|---|---|---|---|")


def _print_row(r) -> None:
    """The table lines of one plan, printed as soon as it is done."""
    if not r.get("found"):
        print(f"| {r['object']} | {r['contact']} | - | not found: {r.get('reason')} | | | | | | |", flush=True)
        return
    for g in r["grasps"]:
        times = (f"{r['plan_wall_s']:.1f} / {r['plan_cpu_s']:.1f} | {r['clearance_wall_s']:.2f} / "
                 f"{r['clearance_cpu_s']:.2f} ({r['clearance_calls']})") if g["rank"] == 1 else " | "
        print(f"| {r['object']} | {r['contact']} | {g['rank']} | {g['volume_before']} -> {g['volume_after']} | "
              f"{_fmt_tol(g['tolerance_mm_before'])} -> {_fmt_tol(g['tolerance_mm_after'])} | "
              f"{g['colliding_before']} -> {g['colliding_after']} | {g['by_region_bounds']} / "
              f"{g['by_link_bounds']} / {g['tested_exactly']} ({g['exact_calls']}) | "
              f"{g['check_s']:.3f} ({g['per_call_us']:.0f}) | {times} |", flush=True)


def _print_ratio(rows, kinds) -> None:
    print(f"\nbest plan's region volume, {kinds[1]} / {kinds[0]} contacts")
    print(f"| object | {kinds[0]} volume (sizes) | {kinds[1]} volume (sizes) | ratio |")
    print("|---|---|---|---|")
    by = {(r["object"], r["contact"]): r for r in rows}
    for name in dict.fromkeys(r["object"] for r in rows):
        cells = []
        for k in kinds:
            r = by.get((name, k), {})
            g = r.get("grasps") or [None]
            cells.append((0, []) if g[0] is None else (g[0]["volume_after"], g[0]["sizes_after"]))
        ratio = f"{cells[1][0] / cells[0][0]:.3g}" if cells[0][0] else "-"
        print(f"| {name} | {cells[0][0]} {cells[0][1]} | {cells[1][0]} {cells[1][1]} | {ratio} |")


def run(args) -> int:
    from ..hand.model import load_hand

    kinds = [k.strip() for k in args.contact.split(",") if k.strip()]
    load0 = os.getloadavg()
    hand = load_hand(args.hand)
    print(f"{args.hand}, default settings, top {args.top}; load average at start {load0[0]:.2f}")
    print(HEADER, flush=True)
    rows = []
    for k in kinds:  # every object with the first model, then the next
        for o in _objects(args.objects):
            rows.append(_plan_row(o, hand, k, args.top))
            _print_row(rows[-1])
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    if len(kinds) == 2:
        _print_ratio(rows, kinds)
    if args.json:
        from ..cli.main import write_json

        write_json(args.json, rows)
    return 0
