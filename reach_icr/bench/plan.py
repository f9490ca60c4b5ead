"""``reach-icr bench plan``: end-to-end ``plan bottle --hand allegro`` time, cold and warm cache.

The cold run builds the fingertip workspaces into an empty temporary cache folder; the warm run
loads them from it. Each run is a fresh process (``python -m reach_icr plan ...``), so imports
count too, as a user sees them. The plan's own per-stage times (workspace, filter,
initial_grasp, icr, ik, collision, extension) come from its JSON. Targets: warm
<= 15 s, cold <= 60 s on the 2-core machine; printed for comparison, never asserted.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .. import defaults

STAGES = ("workspace", "filter", "initial_grasp", "icr", "ik", "collision", "extension")
TARGETS = {"cold": 60.0, "warm": 15.0}


def add_parser(subparsers) -> None:
    from ..cli.args import add_output_args, positive_int

    p = subparsers.add_parser("plan", help="end-to-end plan time (bottle, Allegro), cold and warm cache")
    p.add_argument("--object", default="bottle", help="built-in name or mesh file (default bottle)")
    p.add_argument("--hand", default="allegro", help="hand name or description file (default allegro)")
    p.add_argument("--fingers", default=None, help="finger subset (default: all)")
    p.add_argument("--extend", choices=defaults.EXTENSION_METHODS)
    p.add_argument("--warm-runs", type=positive_int, default=2, help="warm runs (default 2, >= 1; the median is shown)")
    add_output_args(p)
    p.set_defaults(func=run)


def _one(args, cache: Path, out: Path) -> dict:
    cmd = [sys.executable, "-m", "reach_icr", "plan", args.object, "--hand", args.hand, "--quiet",
           "--json", str(out)]
    if args.fingers:
        cmd += ["--fingers", args.fingers]
    if args.extend:
        cmd += ["--extend", args.extend]
    env = dict(os.environ, REACH_ICR_CACHE_DIR=str(cache))
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    row = {"wall_s": wall, "exit": proc.returncode}
    if out.exists():
        d = json.loads(out.read_text())
        row["stages"] = {k: d["timing_s"].get(k, 0.0) for k in STAGES}
        row["plan_total_s"] = d["timing_s"].get("total")
        row["counts"] = d["counts"]
        row["volumes"] = [r["volume"] for r in d["results"]]
    else:
        row["error"] = proc.stderr.strip()[-500:]
    return row


def bench_plan(args) -> dict:
    with tempfile.TemporaryDirectory(prefix="reach-icr-bench-") as tmp:
        cache, out = Path(tmp) / "cache", Path(tmp) / "plan.json"
        cold = _one(args, cache, out)
        warm = [_one(args, cache, out) for _ in range(max(1, args.warm_runs))]
    warm.sort(key=lambda r: r["wall_s"])
    return {"object": args.object, "hand": args.hand, "fingers": args.fingers, "extend": args.extend,
            "cold": cold, "warm": warm[len(warm) // 2], "warm_runs": [w["wall_s"] for w in warm],
            "targets_s": TARGETS}


def format_result(r: dict) -> str:
    head = "| run | wall [s] | target [s] | " + " | ".join(STAGES) + " | IK calls | collision checks | volumes |"
    lines = [head, "|---" * (6 + len(STAGES)) + "|"]
    for name in ("cold", "warm"):
        row = r[name]
        st = row.get("stages", {})
        c = row.get("counts", {})
        lines.append(
            f"| {name} | {row['wall_s']:.2f} | {TARGETS[name]:.0f} | "
            + " | ".join(f"{st.get(k, float('nan')):.2f}" for k in STAGES)
            + f" | {c.get('ik_calls', '-')} | {c.get('collision_checks', '-')} | "
            f"{row.get('volumes', row.get('error'))} |"
        )
    return "\n".join(lines)


def _check_inputs(args) -> None:
    """The object and hand load (and the finger subset exists) before any timed run."""
    from ..geometry.objects import get_object
    from ..hand.model import load_hand

    get_object(args.object)
    load_hand(args.hand, fingers=args.fingers)


def run(args) -> int:
    from ..cli.common import write_outputs
    from ..errors import ReachICRError

    _check_inputs(args)
    r = bench_plan(args)
    print(format_result(r))
    write_outputs(args, r)
    failed = [name for name in ("cold", "warm") if r[name]["exit"] != 0]
    if failed:
        row = r[failed[0]]
        raise ReachICRError(f"the {' and '.join(failed)} plan run(s) failed (exit {row['exit']}): "
                            f"{' '.join(str(row.get('error', '')).split())[-300:]}")
    return 0
