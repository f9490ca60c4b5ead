"""``reach-icr bench objects``: the planner on objects it has never seen, at default settings.

``reach-icr bench objects [--objects PATHS ...] [--hand allegro] [--per-kind 4] [--seed 0]
[--json PATH] [--markdown PATH]`` plans every object (mesh files, folders, list files, as
``db build`` takes them; by default the seeded shapes of :mod:`reach_icr.bench.shapes`, written
to a temporary folder) with the hand at default settings, one after the other in this process
(the workspace cache is warm after the first), and prints one row per object:

- success, and the reason of a failure (it names the stage and the numbers);
- wall time, the process's CPU time (about what an idle machine's wall time would be, for a
  shared machine) and the load average when the object finished, and the planner's time per
  stage;
- per finger of the best pose: ``tolerance_mm`` (the radius of the largest geodesic disc around
  the initial contact inside the region) and ``area_mm2``;
- ``Q0`` of the best pose.

It ends with the success rate, the median and largest time, and the median tolerance of the
smallest finger. Nothing is asserted: this is a script that prints a table.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import os
import statistics
import tempfile
import time
import warnings
from pathlib import Path

STAGES = ("workspace", "setup", "filter", "initial_grasp", "icr", "ik", "collision", "extension")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("objects", help="plan many unseen objects at default settings: success, time, mm")
    p.add_argument("--objects", nargs="+", metavar="PATH",
                   help="mesh files, folders or list files (default: the seeded generated shapes)")
    p.add_argument("--hand", default="allegro", help="hand (default allegro)")
    p.add_argument("--per-kind", type=int, default=4, help="generated shapes per kind (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the generated shapes (default 0)")
    p.add_argument("--plan-option", action="append", default=[], metavar="KEY=VALUE",
                   help="a planner setting (VALUE read as JSON), for experiments; the table is for defaults")
    p.add_argument("--tessellation", action="store_true",
                   help="instead: one ellipsoid at about 5k and 500k faces, planned alike (time ratio)")
    p.add_argument("--json", metavar="PATH", help="rows and summary as JSON")
    p.add_argument("--markdown", metavar="PATH", help="the table as Markdown")
    p.set_defaults(func=run)


def plan_one(path, hand, options: dict) -> dict:
    """Plan one object; its table row."""
    from ..errors import ReachICRError
    from ..planning.planner import plan

    row = {"object": Path(path).stem, "path": str(path)}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = plan(str(path), hand, **options)
        row["warnings"] = sorted({str(w.message) for w in caught})
    except ReachICRError as exc:
        row.update(success=False, wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0,
                   load=os.getloadavg()[0], reason=f"{type(exc).__name__}: {exc}")
        return row
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0
    row["load"] = os.getloadavg()[0]
    row["stages"] = {k: float(res.timing_s.get(k, 0.0)) for k in STAGES}
    row["counts"] = dict(res.counts)
    row["success"] = not res.empty
    row["reason"] = res.reason
    if res.empty:
        return row
    best = res.best
    row.update(q0=float(best.quality), tolerance_mm=[f.tolerance_mm for f in best.fingers],
               area_mm2=[f.area_mm2 for f in best.fingers], sizes=list(best.sizes),
               fingers=[f.name for f in best.fingers], n_points=res.object_model.get("n_points"),
               spacing_mm=res.object_model.get("spacing_mm"))
    return row


def write_tessellations(folder: Path, counts=(36, 354)) -> list[Path]:
    """The same 8 x 6 x 5 cm ellipsoid as UV spheres of ``count x count`` segments (about
    ``4 count^2`` faces: 5k and 500k by default), as STL files in ``folder``."""
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for c in counts:
        m = trimesh.creation.uv_sphere(radius=1.0, count=[c, c])
        m.apply_scale([0.04, 0.03, 0.025])
        p = folder / f"ellipsoid-{len(m.faces) // 1000}k-faces.stl"
        m.export(p)
        paths.append(p)
    return paths


def _objects(args, tmp: Path) -> list[Path]:
    if getattr(args, "tessellation", False):
        return write_tessellations(tmp / "tessellations")
    if args.objects:
        from ..database.store import collect_mesh_paths

        return list(collect_mesh_paths(args.objects))
    from .shapes import write_shapes

    return write_shapes(tmp / "shapes", per_kind=args.per_kind, seed=args.seed)


def summary(rows: list[dict]) -> dict:
    """Success rate, median and largest wall time, median smallest-finger tolerance."""
    ok = [r for r in rows if r.get("success")]
    times = [r["wall_s"] for r in rows]
    cpu = [r.get("cpu_s", float("nan")) for r in rows]
    loads = [r["load"] for r in rows if "load" in r]
    smallest = [min(r["tolerance_mm"]) for r in ok]
    nan = float("nan")
    return {
        "objects": len(rows), "planned": len(ok), "success_rate": len(ok) / max(len(rows), 1),
        "median_s": statistics.median(times) if times else nan, "max_s": max(times, default=nan),
        "median_cpu_s": statistics.median(cpu) if cpu else nan, "max_cpu_s": max(cpu, default=nan),
        "load_min": min(loads, default=nan), "load_max": max(loads, default=nan),
        "median_min_tolerance_mm": statistics.median(smallest) if smallest else nan,
    }


def format_table(rows: list[dict], summ: dict) -> str:
    head = ("| object | ok | wall [s] | CPU [s] | load | " + " | ".join(STAGES) + " | Q0 | tolerance [mm] per finger | "
            "area [mm^2] per finger | reason |")
    lines = [head, "|---" * (len(STAGES) + 9) + "|"]
    for r in rows:
        st = r.get("stages", {})
        tol = ", ".join(f"{t:.1f}" for t in r.get("tolerance_mm", []))
        area = ", ".join(f"{a:.0f}" for a in r.get("area_mm2", []))
        q0 = f"{r['q0']:.3g}" if "q0" in r else "-"
        reason = "" if r.get("success") else " ".join(str(r.get("reason", "")).split())[:160]
        lines.append(f"| {r['object']} | {'yes' if r.get('success') else 'no'} | {r['wall_s']:.1f} | "
                     f"{r.get('cpu_s', float('nan')):.1f} | {r.get('load', float('nan')):.1f} | "
                     + " | ".join(f"{st.get(k, float('nan')):.2f}" for k in STAGES)
                     + f" | {q0} | {tol} | {area} | {reason} |")
    lines.append("")
    lines.append(f"planned {summ['planned']} of {summ['objects']} ({100 * summ['success_rate']:.0f}%); "
                 f"wall time median {summ['median_s']:.1f} s, max {summ['max_s']:.1f} s; CPU time median "
                 f"{summ['median_cpu_s']:.1f} s, max {summ['max_cpu_s']:.1f} s (load average "
                 f"{summ['load_min']:.1f}-{summ['load_max']:.1f}); median tolerance of the smallest finger "
                 f"{summ['median_min_tolerance_mm']:.2f} mm")
    return "\n".join(lines)


def _write(args, rows: list[dict], done: bool) -> None:
    """The JSON (rows so far, rewritten after every object, so a long run's rows survive) and,
    when ``done``, the Markdown table."""
    from ..cli.common import write_json

    summ = summary(rows)
    if args.json:
        write_json(args.json, {"hand": args.hand, "rows": rows, "summary": summ, "complete": done})
    if done and args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(format_table(rows, summ) + "\n")


def run(args) -> int:
    import json

    from ..hand.model import load_hand

    options = {}
    for item in args.plan_option:
        key, _, value = item.partition("=")
        options[key.strip().replace("-", "_")] = json.loads(value)
    hand = load_hand(args.hand)
    with tempfile.TemporaryDirectory(prefix="reach-icr-objects-") as tmp:
        paths = _objects(args, Path(tmp))
        rows = []
        for p in paths:
            rows.append(plan_one(p, hand, options))
            r = rows[-1]
            print(f"{r['object']}: {'planned' if r.get('success') else 'FAILED'} in {r['wall_s']:.1f} s"
                  + (f", tolerance [mm] {[round(t, 1) for t in r['tolerance_mm']]}" if r.get("success") else
                     f": {' '.join(str(r.get('reason', '')).split())[:200]}"), flush=True)
            if args.json and args.json != "-":
                _write(args, rows, done=False)
    print(format_table(rows, summary(rows)))
    _write(args, rows, done=True)
    return 0
