"""``reach-icr bench icr``: per-grasp ICR time on the four 3D cells of issue 13, split by stage.

Per grasp (everything after the object's wrenches exist, ``ICRResult.timing_s``):

- ``Qhull``: the time spent in Qhull itself (``timing_s['qhull']``), the floor every ICR
  implementation pays;
- ``hull``: the hull stage (Qhull, its verification, facet merge, incidence; for the numpy
  path also the finger planes);
- ``growth``: everything after it (for the compiled path also the finger planes);
- ``total`` = hull + growth, and the per-grasp ratios growth/Qhull and total/Qhull (medians).

Each grasp is computed ``--repeat`` times and each stage's time is its minimum over the
repeats (as ``timeit`` does): on a shared machine a process is preempted for whole scheduler
slices (several ms, more than a grasp takes), and a minimum over a few repeats removes those
without favouring either stage.

Each grasp is computed with the compiled kernels and, right after, with the numpy reference
(``jit.reference_only``), so both columns share the machine's load; the regions and test counts
of the two are compared grasp by grasp (``same regions as numpy``: the equivalence run).
Beside them: Krug's icrcpp and our own vertex-test time as measured for issue 13 (a loaded
machine, 2-4x slower than a quiet one; the ratios are what carries over). ``--cold`` also
times the first call in a fresh process with and without numba's on-disk cache.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import defaults

#: The cells: label, object, mu, fingers.
CELLS = (
    ("box-3f", "parallelepiped", 0.2, 3),
    ("box-4f", "parallelepiped", 0.2, 4),
    ("bottle-3f", "bottle", 0.6, 3),
    ("bottle-4f", "bottle", 0.6, 4),
)
#: Issue 13's side-by-side table (icrcpp rebuilt from source, -O3, interleaved with ours, 47-50
#: grasps per cell, alpha 0.5, 7 wrenches per contact, a loaded machine): icrcpp's total per
#: grasp and ours (vertex test, before the compiled kernels) [s].
PEER_SOURCE = "icrcpp figures from issue 13 (2026, loaded machine)"
PEER = {
    "box-3f": (6.50e-3, 10.10e-3),
    "box-4f": (8.13e-3, 15.20e-3),
    "bottle-3f": (17.37e-3, 17.74e-3),
    "bottle-4f": (22.95e-3, 52.62e-3),
}


def add_parser(subparsers) -> None:
    from ..cli.args import add_output_args, choice_list, fraction, nonneg_int, positive_int

    p = subparsers.add_parser("icr", help="per-grasp ICR time by stage (hull, growth) on the four 3D cells")
    p.add_argument("--trials", type=positive_int, default=50, help="random grasps per cell (default 50)")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--repeat", type=positive_int, default=3,
                   help="times each grasp is computed; a stage's time is its minimum (default 3)")
    p.add_argument("--alpha", type=fraction, default=0.5)
    p.add_argument("--edges", type=positive_int, default=6)
    p.add_argument("--layers", type=positive_int, default=1)
    p.add_argument("--normal-ray", action=argparse.BooleanOptionalAction, default=True,
                   help="add the normal force (the peer's convention; default on)")
    p.add_argument("--tests", type=choice_list(defaults.TESTS), default=defaults.TESTS,
                   help="comma-separated inclusion tests (default all)")
    p.add_argument("--cells", type=choice_list(tuple(c[0] for c in CELLS)), default=tuple(c[0] for c in CELLS),
                   help="comma-separated cells (default all)")
    p.add_argument("--no-reference", action="store_true", help="skip the numpy reference column")
    p.add_argument("--cold", action="store_true", help="also time the first call in a fresh process")
    p.add_argument("--audit", type=nonneg_int, default=0, metavar="SAMPLES", help="also audit each result")
    add_output_args(p)


def _median(x) -> float:
    return float(np.median(x)) if len(x) else float("nan")


def _timed(ws, g, alpha, test, repeat):
    """``(result, {stage: min seconds over repeat runs})``."""
    from ..icr.regions import compute_icr

    best = {}
    for _ in range(repeat):
        res = compute_icr(ws, g, alpha=alpha, test=test)
        for key in ("qhull", "hull", "growth", "icr"):
            best[key] = min(best.get(key, np.inf), res.timing_s[key])
    return res, best


@dataclass(frozen=True)
class ICRBench:
    """Options of :func:`bench_icr`."""

    trials: int = 50
    """Random grasps per cell."""
    seed: int = 0
    """Seed of the first grasp (grasp ``k`` uses ``seed + k``)."""
    alpha: float = 0.5
    """Quality fraction of the regions."""
    edges: int = 6
    """Friction-cone edges."""
    layers: int = 1
    """Friction-cone layers."""
    normal_ray: bool = True
    """Add the normal force as a primitive wrench (the peer's convention)."""
    tests: tuple = defaults.TESTS
    """Inclusion tests."""
    cells: tuple | None = None
    """Cell labels of :data:`CELLS` (``None``: all)."""
    reference: bool = True
    """Also time the numpy reference."""
    audit: int = 0
    """Placements sampled per audit (0: no audit)."""
    repeat: int = 3
    """Runs per grasp; each stage's time is its minimum over them."""


def bench_icr(options: ICRBench | None = None, progress=sys.stderr, **keywords) -> list[dict]:
    """Run the benchmark; returns one row per (cell, test).

    Args:
        options: the benchmark's options (:class:`ICRBench`); ``keywords`` change single fields.
        progress: stream for progress lines (``None``: silent).
    """
    o = replace(options or ICRBench(), **keywords)
    trials, seed, alpha, edges, layers, normal_ray = o.trials, o.seed, o.alpha, o.edges, o.layers, o.normal_ray
    tests, cells, reference, audit, repeat = o.tests, o.cells, o.reference, o.audit, o.repeat
    from .. import jit
    from ..geometry.objects import get_object
    from ..geometry.wrenches import primitive_wrenches
    from ..icr.regions import compute_icr, random_grasp

    rows = []
    for label, name, mu, nf in CELLS:
        if cells and label not in cells:
            continue
        ws = primitive_wrenches(get_object(name), mu=mu, n_edges=edges, n_layers=layers, normal_ray=normal_ray)
        grasps = [random_grasp(ws, nf, seed=seed + k) for k in range(trials)]
        for test in tests:
            compute_icr(ws, grasps[0], alpha=alpha, test=test)  # warm-up (kernel load)
            t = {k: [] for k in ("qhull", "hull", "growth", "icr", "ref")}
            sizes, fc, qf, same = [], [], [], []
            for k, g in enumerate(grasps):
                res, best = _timed(ws, g, alpha, test, repeat)
                for key in ("qhull", "hull", "growth", "icr"):
                    t[key].append(best[key])
                sizes.append(res.sizes)
                if reference:
                    with jit.reference_only():
                        ref, best_ref = _timed(ws, g, alpha, test, repeat)
                    t["ref"].append(best_ref["icr"])
                    same.append(len(ref.regions) == len(res.regions) and ref.tests_run == res.tests_run
                                and all(np.array_equal(a, b) for a, b in zip(ref.regions, res.regions)))
                if audit:
                    a = res.audit(samples=audit, seed=seed + k)
                    fc.append(a.fc_fraction)
                    qf.append(a.quality_fraction)
                if progress:
                    print(f"\r{label} {test}: {k + 1}/{trials}", end="", file=progress, flush=True)
            if progress:
                print(file=progress)
            a = {key: np.array(v) for key, v in t.items()}
            sz = np.array(sizes, float)
            peer = PEER.get(label) if (edges, layers, normal_ray) == (6, 1, True) and test == "vertex" else None
            rows.append({
                "cell": label, "object": name, "n_points": ws.obj.n_points, "mu": mu, "fingers": nf,
                "wrenches_per_contact": ws.n_per_point, "test": test, "trials": trials, "repeat": repeat,
                "compiled": jit.numba_enabled(),
                "qhull_s": _median(a["qhull"]), "hull_s": _median(a["hull"]), "growth_s": _median(a["growth"]),
                "total_s": _median(a["icr"]),
                "growth_over_qhull": _median(a["growth"] / a["qhull"]),
                "total_over_qhull": _median(a["icr"] / a["qhull"]),
                "mean_region_size": float(sz.mean()), "mean_sizes": [float(x) for x in sz.mean(axis=0)],
                "mean_volume": float(np.mean([np.prod(s) for s in sz])),
                "reference_total_s": _median(a["ref"]) if reference else None,
                "same_as_reference": int(sum(same)) if reference else None,
                "peer_total_s": peer[0] if peer else None, "issue13_ours_s": peer[1] if peer else None,
                "audit_fc": float(np.mean(fc)) if fc else None,
                "audit_quality": float(np.mean(qf)) if qf else None,
            })
    return rows


def _ms(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x * 1e3:.3f}"


def format_rows(rows) -> str:
    head = ("| cell | test | Qhull [ms] | hull [ms] | growth [ms] | total [ms] | growth/Qhull | total/Qhull "
            "| mean region size (per finger) | numpy total [ms] | same regions as numpy | icrcpp total [ms] "
            "| ours in issue 13 [ms] |")
    out = [head, "|---" * 13 + "|"]
    for r in rows:
        per = ", ".join(f"{x:.1f}" for x in r["mean_sizes"])
        same = "-" if r.get("same_as_reference") is None else f"{r['same_as_reference']}/{r['trials']}"
        out.append(
            f"| {r['cell']} | {r['test']} | {_ms(r['qhull_s'])} | {_ms(r['hull_s'])} | {_ms(r['growth_s'])} "
            f"| {_ms(r['total_s'])} | {r['growth_over_qhull']:.2f} | {r['total_over_qhull']:.2f} "
            f"| {r['mean_region_size']:.1f} ({per}) | {_ms(r['reference_total_s'])} | {same} "
            f"| {_ms(r['peer_total_s'])} | {_ms(r['issue13_ours_s'])} |"
        )
    return "\n".join(out)


_COLD = """
import time
t0 = time.perf_counter()
from reach_icr.geometry.objects import get_object
from reach_icr.geometry.wrenches import primitive_wrenches
from reach_icr.icr.regions import compute_icr, random_grasp
ws = primitive_wrenches(get_object("parallelepiped"), mu=0.2, normal_ray=True)
g = random_grasp(ws, 3, seed=0)
t1 = time.perf_counter()
compute_icr(ws, g)
t2 = time.perf_counter()
compute_icr(ws, random_grasp(ws, 3, seed=1))
t3 = time.perf_counter()
from reach_icr import jit
print(t1 - t0, t2 - t1, t3 - t2, jit.numba_enabled())
"""


def _cold_run(env: dict) -> dict:
    res = subprocess.run([sys.executable, "-c", _COLD], env={**os.environ, **env}, capture_output=True, text=True,
                         check=True)
    setup, first, second = (float(x) for x in res.stdout.split()[:3])
    return {"import_setup_s": setup, "first_call_s": first, "second_call_s": second,
            "compiled": res.stdout.split()[3] == "True"}


def cold_calls(wait_s: float = 900.0) -> list[dict]:
    """First ``compute_icr`` call in fresh processes: numpy only; with empty caches (the default
    mode runs numpy and compiles in the background; the time that took); once compiled; and
    compiling in the process (``REACH_ICR_JIT=sync``, what a call would wait without the
    background compile)."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        fresh = {"NUMBA_CACHE_DIR": f"{tmp}/numba", "REACH_ICR_CACHE_DIR": f"{tmp}/reach"}
        out.append({"process": "numpy reference (REACH_ICR_JIT=0)", **_cold_run({"REACH_ICR_JIT": "0"})})
        t0 = time.perf_counter()
        out.append({"process": "empty caches (background compile starts)", **_cold_run(fresh)})
        stamp = Path(tmp) / "reach" / "jit"
        while not list(stamp.glob("*.ready")) and time.perf_counter() - t0 < wait_s:
            time.sleep(0.5)
        ready = list(stamp.glob("*.ready"))
        out.append({"process": "background compile", "import_setup_s": float("nan"),
                    "first_call_s": time.perf_counter() - t0 if ready else float("nan"), "second_call_s": float("nan"),
                    "compiled": bool(ready)})
        out.append({"process": "next process (kernels from the cache)", **_cold_run(fresh)})
        sync = {"NUMBA_CACHE_DIR": f"{tmp}/numba2", "REACH_ICR_CACHE_DIR": f"{tmp}/reach2", "REACH_ICR_JIT": "sync"}
        out.append({"process": "REACH_ICR_JIT=sync, empty cache (compiles in the call)", **_cold_run(sync)})
    return out


def run(args) -> int:
    from ..cli.common import write_outputs

    tests = tuple(args.tests)
    cells = tuple(args.cells)
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    rows = bench_icr(ICRBench(args.trials, args.seed, args.alpha, args.edges, args.layers, args.normal_ray, tests,
                              cells, not args.no_reference, args.audit, args.repeat))
    load1 = os.getloadavg()
    print(f"ICR time per grasp (medians of {args.trials} grasps, each stage the minimum of {args.repeat} runs), "
          f"alpha = {args.alpha}, {args.edges} edges x "
          f"{args.layers} layers{' + normal ray' if args.normal_ray else ''}; load average {load0[0]:.2f} -> "
          f"{load1[0]:.2f} on {os.cpu_count()} cores, {time.perf_counter() - t0:.0f} s")
    print(format_rows(rows))
    print(f"icrcpp and 'ours in issue 13': {PEER_SOURCE}; vertex test, 7 wrenches per contact only.")
    data = {"rows": rows, "load": [load0, load1]}
    if args.cold:
        cold = cold_calls()
        print("\nFirst call in a fresh process (box 3f, vertex test), seconds:")
        print("| process | import + object + wrenches | first compute_icr | second | kernels used |")
        print("|---|---|---|---|---|")
        for c in cold:
            cells_ = (f"{c[k]:.4f}" if np.isfinite(c[k]) else "-" for k in ("import_setup_s", "first_call_s",
                                                                             "second_call_s"))
            print(f"| {c['process']} | {' | '.join(cells_)} | {c['compiled']} |")
        data["cold"] = cold
    write_outputs(args, data)
    return 0
