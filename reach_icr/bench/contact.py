"""``reach-icr bench contact``: soft contacts end to end, as tables.

1. Parallel-jaw gripper (default ``panda_hand``) on the bottle and every mesh of ``--objects``
   (default ``../shared/objects/ycb`` beside the repository, when present). Per object: whether
   it fits the opening, whether a plan was found, the time of ``plan()`` (in process, the hand
   already loaded once, so "warm"), region sizes, ``Q0``, the jaw opening and the palm-pose
   tolerance (together, and translation or rotation alone).
2. A multi-finger hand (default ``allegro``) with point and with soft contacts: volume of the best
   plan's regions each way and their ratio.

Targets (issue 14, printed, never asserted): Panda success on >= 90% of the objects that fit,
median time <= 10 s.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import statistics
import time
from pathlib import Path

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("contact", help="soft contacts: parallel-jaw plans and multi-finger regions")
    p.add_argument("--objects", nargs="*", default=None, help="mesh files or folders (default: ../shared/objects/ycb)")
    p.add_argument("--jaw-hand", default="panda_hand")
    p.add_argument("--hand", default="allegro", help="multi-finger hand compared point vs soft ('' to skip)")
    p.add_argument("--mu-torsion", type=float, default=None, help="soft contacts' torsional friction [m]")
    p.add_argument("--json", metavar="PATH")
    p.set_defaults(func=run)


def _objects(specs) -> list[str]:
    if specs is None:
        ycb = Path(__file__).resolve().parents[3] / "shared" / "objects" / "ycb"
        specs = [str(ycb)] if ycb.is_dir() else []
    out = ["bottle"]
    for s in specs:
        p = Path(s)
        out += sorted(str(q) for q in p.rglob("*") if q.suffix.lower() in MESH_SUFFIXES) if p.is_dir() else [s]
    return out


def _jaw_row(obj_spec, hand, mu_torsion) -> dict:
    from ..errors import ObjectTooLargeError, ReachICRError
    from ..planning.planner import plan

    name = Path(obj_spec).stem
    t0 = time.perf_counter()
    try:
        res = plan(obj_spec, hand, top=1, mu_torsion=mu_torsion)
    except ObjectTooLargeError:
        return {"object": name, "fits": False}
    except ReachICRError as exc:
        return {"object": name, "fits": True, "found": False, "error": str(exc)}
    dt = time.perf_counter() - t0
    row = {"object": name, "fits": True, "found": not res.empty, "time_s": dt, "reason": res.reason}
    if not res.empty:
        b = res.best
        j = b.parallel_jaw
        row.update(sizes=list(b.sizes), q0=b.quality, opening_mm=1e3 * j["opening_m"], **j["palm_pose_tolerance"])
    return row


def _multi_row(obj_spec, hand, mu_torsion) -> dict:
    from ..errors import ReachICRError
    from ..planning.planner import plan

    row = {"object": Path(obj_spec).stem}
    for kind in ("point", "soft"):
        t0 = time.perf_counter()
        try:
            res = plan(obj_spec, hand, top=1, contact=kind, mu_torsion=mu_torsion if kind == "soft" else None)
            row[kind] = {"volume": 0 if res.empty else res.best.volume,
                         "sizes": [] if res.empty else list(res.best.sizes), "time_s": time.perf_counter() - t0}
        except ReachICRError as exc:
            row[kind] = {"volume": 0, "sizes": [], "error": str(exc), "time_s": time.perf_counter() - t0}
    p, s = row["point"]["volume"], row["soft"]["volume"]
    row["ratio"] = (s / p) if p else None
    return row


def run(args) -> int:
    import os

    from ..hand.model import load_hand

    load = os.getloadavg()
    objs = _objects(args.objects)
    jaw_hand = load_hand(args.jaw_hand)
    rows = [_jaw_row(o, jaw_hand, args.mu_torsion) for o in objs]
    print(f"parallel jaw ({args.jaw_hand}), soft contacts; load average at start {load[0]:.2f}")
    print("| object | fits | found | time [s] | sizes | Q0 | opening [mm] | tolerance [mm, deg] | "
          "translation alone [mm] | rotation alone [deg] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if not r["fits"]:
            print(f"| {r['object']} | no | - | - | - | - | - | - | - | - |")
        elif not r.get("found"):
            why = r.get("reason") or r.get("error")
            print(f"| {r['object']} | yes | no | {r.get('time_s', float('nan')):.1f} | {why} | | | | | |")
        else:
            print(f"| {r['object']} | yes | yes | {r['time_s']:.1f} | {r['sizes']} | {r['q0']:.4g} | "
                  f"{r['opening_mm']:.1f} | {r['translation_mm']:.2f}, {r['rotation_deg']:.2f} | "
                  f"{r['translation_only_mm']:.2f} | {r['rotation_only_deg']:.2f} |")
    fit = [r for r in rows if r["fits"]]
    found = [r for r in fit if r.get("found")]
    times = [r["time_s"] for r in found]
    print(f"success {len(found)}/{len(fit)} of the objects that fit (target >= 90%); median time "
          f"{statistics.median(times) if times else float('nan'):.1f} s (target <= 10 s); load average now "
          f"{os.getloadavg()[0]:.2f}")
    out = {"jaw": rows}
    if args.hand:
        multi = [_multi_row(o, args.hand, args.mu_torsion) for o in objs]
        print(f"\n{args.hand}: best plan's region volume, point vs soft contacts")
        print("| object | point volume (sizes) | soft volume (sizes) | soft / point | times [s] |")
        print("|---|---|---|---|---|")
        for r in multi:
            p, s = r["point"], r["soft"]
            ratio = "-" if r["ratio"] is None else f"{r['ratio']:.3g}"
            print(f"| {r['object']} | {p['volume']} {p['sizes']} | {s['volume']} {s['sizes']} | {ratio} | "
                  f"{p['time_s']:.1f} / {s['time_s']:.1f} |")
        out["multi"] = multi
    if args.json:
        from ..cli.common import write_json

        write_json(args.json, out)
    return 0
