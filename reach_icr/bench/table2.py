"""``reach-icr bench table2``: Table II of the seed paper (ICR extension on 3D objects).

Per cell (object x fingers): seeded random force-closure initial grasps; the initial ICRs per
inclusion test (``reach_icr.defaults.TESTS``) and the extended ICRs per (method, start) in
:data:`EXTENDED_ROWS`: the ``paper`` extension from the ``paper`` initial regions (as in the
paper) and from the sound ``vertex`` ones, the ``certified`` one from the ``convex`` initial
regions (the largest sound ones; it refuses unsound input). Reported: mean volume, median time
(``timing_s['icr']`` for the initial, split into the grasp's hull and the growth;
``timing_s['extension']`` for the extension), the ratio of mean volumes to the matching initial,
and the audit (fraction of sampled placements that are force closure and that reach
``alpha * Q0``), beside the paper's figures; then, per cell, the certified volume as a fraction
of the paper extension's (the issue's 90% goal). Progress goes to stderr.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import json
import sys
import time
from dataclasses import dataclass, replace

import numpy as np

from .. import defaults

#: The paper's Table II: (object, fingers) -> initial volume, initial time [s], extended volume,
#: extended time [s] (C++ on a desktop PC; 3422/6834 points, 6 edges x 3 layers).
_KEYS = ("initial_volume", "initial_s", "extended_volume", "extended_s")
PAPER_TABLE2 = {
    ("parallelepiped", 3): dict(zip(_KEYS, (26.8, 0.002, 543.28, 0.1804))),
    ("parallelepiped", 4): dict(zip(_KEYS, (1.51e7, 0.40, 4.14e7, 4.31))),
    ("bottle", 3): dict(zip(_KEYS, (6069.37, 0.0279, 12706.7, 0.16))),
    ("bottle", 4): dict(zip(_KEYS, (7891.56, 0.04, 14204.8, 1.81))),
}

#: Extended rows: (method, initial test it starts from).
EXTENDED_ROWS = (("paper", "paper"), ("paper", "vertex"), ("certified", "convex"))


def _ext_key(method: str, start: str) -> str:
    return f"extended/{method} (from {start})"


@dataclass(frozen=True)
class Table2Options:
    """Options of :func:`run_table2`."""

    trials: int = 400
    """Random initial grasps per cell."""
    seed: int = 0
    """Seed of the first grasp (grasp ``k`` uses ``seed + k``)."""
    objects: tuple = (("parallelepiped", 0.2), ("bottle", 0.6))
    """``(name, mu)`` pairs."""
    fingers: tuple = (3, 4)
    """Finger counts."""
    edges: int = 6
    """Friction-cone edges."""
    layers: int = 3
    """Friction-cone layers."""
    alpha: float = defaults.ALPHA
    """Quality fraction of the regions."""
    tests: tuple = defaults.TESTS
    """Initial inclusion tests."""
    methods: tuple = defaults.EXTENSION_METHODS
    """Extension methods."""
    audit_samples: int = 100
    """Placements sampled per audit (0: no audit); every placement is checked when there are at
    most that many. A 6D hull costs ~5-10 ms."""


def run_table2(options: Table2Options | None = None, progress=sys.stderr, **keywords) -> tuple[dict, str]:
    """Run the Table II reproduction.

    Args:
        options: the table's options (:class:`Table2Options`); ``keywords`` change single fields.
        progress: stream for progress lines (None: silent).

    Returns:
        ``(result dict (JSON-ready), markdown table)``.
    """
    o = replace(options or Table2Options(), **keywords)
    trials, seed, objects, fingers, edges, layers = o.trials, o.seed, o.objects, o.fingers, o.edges, o.layers
    alpha, tests, methods, audit_samples = o.alpha, o.tests, o.methods, o.audit_samples
    from ..geometry.objects import get_object
    from ..geometry.wrenches import primitive_wrenches
    from ..icr.extension import extend_icr
    from ..icr.regions import compute_icr, random_grasp

    cells = []
    t_start = time.perf_counter()
    for name, mu in objects:
        ws = primitive_wrenches(get_object(name), mu=mu, n_edges=edges, n_layers=layers)
        for nf in fingers:
            grasps = [random_grasp(ws, nf, seed=seed + k) for k in range(trials)]
            ext_rows = [(m, t) for m, t in EXTENDED_ROWS if m in methods]
            rows = {f"initial/{t}": _acc() for t in tests}
            rows.update({_ext_key(m, t): _acc() for m, t in ext_rows})
            for k, g in enumerate(grasps):
                init = {}
                for t in tests:
                    res = compute_icr(ws, g, alpha=alpha, test=t)
                    init[t] = res
                    _add(rows[f"initial/{t}"], res.volume, res.timing_s["icr"], _audit(res, audit_samples, seed + k),
                         parts=(res.timing_s["hull"], res.timing_s["growth"]))
                for m, t in ext_rows:
                    base = init.get(t) or compute_icr(ws, g, alpha=alpha, test=t)
                    ext = extend_icr(base, method=m)
                    _add(rows[_ext_key(m, t)], ext.volume, ext.timing_s["extension"],
                         _audit(ext, audit_samples, seed + k), ratio=ext.volume / max(base.volume, 1))
                if progress:
                    el = time.perf_counter() - t_start
                    print(f"\rtable2 {name} {nf}f: {k + 1}/{trials} ({el:.0f} s)", end="", file=progress, flush=True)
            if progress:
                print(file=progress)
            cell = {"object": name, "n_points": ws.obj.n_points, "mu": mu, "fingers": nf, "trials": trials,
                    "rows": {key: _summary(a) for key, a in rows.items()},
                    "paper": PAPER_TABLE2.get((name, nf))}
            for m, t in ext_rows:
                r = cell["rows"][_ext_key(m, t)]
                r["method"], r["start_test"] = m, t
                ini = cell["rows"].get(f"initial/{t}")
                r["ratio_of_means"] = r["mean_volume"] / ini["mean_volume"] if ini and ini["mean_volume"] else None
            cells.append(cell)
            if progress:  # each cell as soon as it is done (long runs keep partial results)
                print(json.dumps({"cell": f"{name}/{nf}f", **cell["rows"]}), file=progress, flush=True)
    out = {"benchmark": "table2", "trials": trials, "seed": seed, "alpha": alpha, "edges": edges, "layers": layers,
           "audit_samples": audit_samples, "cells": cells}
    return out, format_markdown(out)


def _audit(result, samples: int, seed: int):
    """Sampled audit of an initial or extended result (every placement when there are at most
    ``samples``), or None when ``samples`` is 0."""
    return result.audit(samples, seed, exhaustive_limit=samples) if samples else None


def _acc() -> dict:
    return {"volume": [], "time": [], "fc": [], "q": [], "ratio": [], "hull": [], "growth": []}


def _add(a, volume, t, audit, ratio=None, parts=None):
    a["volume"].append(float(volume))
    a["time"].append(float(t))
    if parts is not None:
        a["hull"].append(float(parts[0]))
        a["growth"].append(float(parts[1]))
    if audit is not None:
        a["fc"].append(audit.fc_fraction)
        a["q"].append(audit.quality_fraction)
    if ratio is not None:
        a["ratio"].append(float(ratio))


def _summary(a) -> dict:
    def mean(x):
        return float(np.mean(x)) if x else None

    return {
        "mean_volume": mean(a["volume"]),
        "median_s": float(np.median(a["time"])) if a["time"] else None,
        "audit_fc": mean(a["fc"]),
        "audit_quality": mean(a["q"]),
        "audit_all_sound": (bool(np.all(np.array(a["q"]) == 1.0)) if a["q"] else None),
        "median_ratio": float(np.median(a["ratio"])) if a["ratio"] else None,
        "median_hull_s": float(np.median(a["hull"])) if a["hull"] else None,
        "median_growth_s": float(np.median(a["growth"])) if a["growth"] else None,
    }


def _f(x, fmt="{:.4g}"):
    return "-" if x is None else fmt.format(x)


def format_markdown(out: dict) -> str:
    """Markdown table of a :func:`run_table2` result."""
    lines = [
        f"Table II reproduction: {out['trials']} random grasps per cell, seed {out['seed']}, alpha {out['alpha']}, "
        f"{out['edges']} edges x {out['layers']} layers, audit {out['audit_samples']} sampled placements per result.",
        "",
        "| object | fingers | ICRs | mean volume | ratio to initial (of means / median) | median time [s] "
        "| of which hull / growth [s] | audit FC | audit Q >= aQ0 | paper volume | paper time [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    goal = []
    for c in out["cells"]:
        p = c["paper"] or {}
        for key, r in c["rows"].items():
            ext = key.startswith("extended/")
            ratio = "-"
            parts = "-"
            if ext:
                ratio = f"x{_f(r.get('ratio_of_means'), '{:.2f}')} / x{_f(r.get('median_ratio'), '{:.2f}')}"
            elif r.get("median_hull_s") is not None:
                parts = f"{r['median_hull_s']:.4f} / {r['median_growth_s']:.4f}"
            label = key
            pv = p.get("extended_volume" if ext else "initial_volume")
            pt = p.get("extended_s" if ext else "initial_s")
            show_paper = key in (_ext_key("paper", "paper"), "initial/paper")
            obj = f"{c['object']} ({c['n_points']} pts, mu {c['mu']})"
            audit = f"{_f(r['audit_fc'], '{:.1%}')} | {_f(r['audit_quality'], '{:.1%}')}"
            lines.append(
                f"| {obj} | {c['fingers']} | {label} | {_f(r['mean_volume'])} | {ratio} "
                f"| {_f(r['median_s'], '{:.4f}')} | {parts} | {audit} "
                f"| {_f(pv) if show_paper else ''} | {_f(pt) if show_paper else ''} |"
            )
        cert, pap = c["rows"].get(_ext_key("certified", "convex")), c["rows"].get(_ext_key("paper", "paper"))
        if cert and pap and pap["mean_volume"]:
            goal.append(f"| {c['object']} | {c['fingers']} | {cert['mean_volume'] / pap['mean_volume']:.2%} "
                        f"| {_f(cert['audit_quality'], '{:.1%}')} | {_f(pap['audit_quality'], '{:.1%}')} |")
    if goal:
        lines += ["", "Certified extension against the paper's (goal: >= 90% of its mean volume at 100% soundness):",
                  "", "| object | fingers | certified / paper mean volume | certified audit Q >= aQ0 "
                  "| paper audit Q >= aQ0 |", "|---|---|---|---|---|", *goal]
    return "\n".join(lines) + "\n"


def add_parser(subparsers) -> None:
    """Register ``table2`` under ``reach-icr bench``."""
    from ..cli.args import add_output_args, add_trials_arg, fraction, int_list, nonneg_int

    p = subparsers.add_parser("table2", help="Table II: ICR extension on the 3D objects (box, bottle)")
    add_trials_arg(p, 400, "random grasps per cell")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--alpha", type=fraction, default=defaults.ALPHA)
    p.add_argument("--audit", type=nonneg_int, default=100, metavar="SAMPLES",
                   help="placements sampled per audit (default 100; 0 disables)")
    p.add_argument("--fingers", type=int_list(2), default=(3, 4), help="comma-separated finger counts (default 3,4)")
    add_output_args(p, markdown=True)


def run(args) -> int:
    """Entry point of ``reach-icr bench table2``."""
    from ..cli.common import write_outputs

    fingers = tuple(getattr(args, "fingers", (3, 4)))
    out, md = run_table2(trials=args.trials, seed=args.seed, alpha=args.alpha, fingers=fingers,
                         audit_samples=getattr(args, "audit", 100))
    print(md)
    write_outputs(args, out, md)
    return 0
