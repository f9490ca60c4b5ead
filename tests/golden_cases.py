"""Golden outputs: fixed-seed ICR, extension and benchmark-table results, recorded before the
issue-10 restructuring, so that any later change of results shows up as a test failure.

The cases are defined here once; ``tests/test_golden_icr.py`` recomputes them and compares them
exactly with the JSON files under ``tests/golden/`` (timing fields excluded). Regenerate the
files only when a result is *meant* to change, and say so in the commit::

    python3 tests/golden_cases.py            # rewrites tests/golden/*.json

Regions are stored as sorted runs ``[start, stop)`` of point indices (compact and exact).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"

#: ICR cases: (object, mu, fingers, seeds). Box = the parallelepiped (mu 0.2), bottle (mu 0.6);
#: 6 edges x 1 layer (the ``bench icr`` contact model). 30 grasps per object and test.
ICR_OBJECTS = (("parallelepiped", 0.2), ("bottle", 0.6))
ICR_FINGERS = ((3, range(0, 24)), (4, range(100, 106)))
ICR_EDGES, ICR_LAYERS, ICR_ALPHA = 6, 1, 0.5
#: Seeds of the default (fast) subset; the rest run under ``-m slow``.
ICR_FAST_SEEDS = {0, 1, 2, 100}

_STARTS = (("paper", "paper", ()), ("paper", "vertex", ()), ("certified", "convex", ()))
#: Audits (Qhull quality and LP force closure of sampled placements) of these ICR seeds, every test.
AUDIT_SEEDS, AUDIT_SAMPLES, AUDIT_FAST_SEEDS = (0, 1, 2, 100), 60, {0}

#: Extension cases: (object, mu, edges, layers, fingers, seed, method, initial test, extend_icr options).
#: The ICR contact model on the box and the bottle; the bottle with 3 layers (Table II's model, where
#: the certified cone phase hands cones off); the ellipse (Table I's model) with the planar cone and
#: exact phases (``grasp_space=False``) as well as the default grasp-space box.
EXTENSION_CASES = (
    *((name, mu, ICR_EDGES, ICR_LAYERS, 3, seed, m, t, o) for name, mu in ICR_OBJECTS for seed in (0, 1, 2)
      for m, t, o in _STARTS),
    *(("bottle", 0.6, 6, 3, 3, seed, m, t, o) for seed in (0, 1) for m, t, o in _STARTS),
    *(("ellipse", 0.45, 6, 1, nf, seed, m, t, o) for nf, seed in ((2, 0), (3, 1))
      for m, t, o in (*_STARTS, ("certified", "convex", (("grasp_space", False),)),
                      ("certified", "vertex", (("grasp_space", False), ("criterion", "fc"))))),
    *(("ellipse", 0.45, 6, 1, 4, 2, m, t, o) for m, t, o in _STARTS),
    ("ellipse", 0.45, 6, 1, 4, 2, "certified", "convex", (("grasp_space", False), ("exact_max_tests", 40))),
)
#: Extension cases of the default subset (the others under ``-m slow``): indices into EXTENSION_CASES.
EXTENSION_FAST = (1, 2, 9, 10, 11, 18, 19, 20, 24, 26, 27, 28, 31, 32, 36)

#: Cases whose regions depend on the CPU's floating-point path, not on our code: the bottle's
#: centre is a sum whose last bits follow numpy's SIMD width (x = 3.5e-18 on an AVX2 AMD EPYC,
#: numpy X86_V3; recorded elsewhere), and this seed's hull has 6D facets through 9 exactly
#: coplanar wrenches (the bottle's symmetry), so which pieces Qhull makes of them moves one point
#: of finger 1's region (1479 became 1428 on that machine, 2026-12-22). For these keys the
#: goldens compare everything but region membership, and the volume within ``SENSITIVE_VOLUME``.
ROUNDING_SENSITIVE = {"bottle/mu0.6/3f/seed2/paper", "bottle/mu0.6/6x1/3f/seed2/paper-from-paper"}
SENSITIVE_FIELDS = frozenset({"regions", "sizes", "volume", "initial_volume", "n_combinations", "tests_run"})
SENSITIVE_VOLUME = 0.05


#: Benchmark tables: Table I and II rows, 3 trials (slow); a small variant of each in the default suite.
TABLE1_FULL = {"trials": 3, "seed": 0}
TABLE1_FAST = {"trials": 2, "seed": 0, "fingers": (2, 3)}
TABLE2_FULL = {"trials": 3, "seed": 0}
TABLE2_FAST = {"trials": 1, "seed": 0, "objects": (("bottle", 0.6),), "fingers": (3,), "audit_samples": 30}

#: Timing keys, left out of the goldens (they differ on every run).
TIMING_KEYS = {"median_time_s", "total_time_s", "median_s", "median_hull_s", "median_growth_s", "timing_s"}


def runs(indices) -> list:
    """Sorted int indices -> ``[[start, stop), ...]`` runs."""
    a = np.asarray(indices, np.int64)
    if a.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(a) != 1)
    starts = np.r_[a[0], a[breaks + 1]]
    stops = np.r_[a[breaks], a[-1]] + 1
    return [[int(s), int(e)] for s, e in zip(starts, stops)]


#: Floats agree when within this relative (and absolute) tolerance. The goldens were recorded with
#: other builds of numpy, scipy (Qhull) and Pinocchio; a fresh install of the same versions' successors
#: changes the last bits of sums, hull planes and IK solutions (e.g. Q 0.03641624277946394 became
#: 0.036416242779463946 with numpy 2.4 / scipy 1.17), never an index, a count or a region.
REL_TOL, ABS_TOL = 1e-9, 1e-12


def differences(old, new, path: str = "$", ignore=frozenset()) -> list[str]:
    """Where ``new`` differs from ``old``: keys only in ``new`` and keys in ``ignore`` are skipped;
    ints, strings, bools and structure must be equal, floats within :data:`REL_TOL`."""
    if isinstance(old, dict):
        if not isinstance(new, dict):
            return [f"{path}: was a dict, now {type(new).__name__}"]
        out = []
        for k, v in old.items():
            if k in ignore:
                continue
            out.extend(differences(v, new[k], f"{path}.{k}", ignore) if k in new else [f"{path}.{k}: missing"])
        return out
    if isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            size = len(new) if isinstance(new, list) else "-"
            return [f"{path}: list of {len(old)} became {type(new).__name__} of {size}"]
        return [d for j, (a, b) in enumerate(zip(old, new)) for d in differences(a, b, f"{path}[{j}]", ignore)]
    if type(old) is float and type(new) is float:
        same = old == new or math.isclose(old, new, rel_tol=REL_TOL, abs_tol=ABS_TOL)
        return [] if same else [f"{path}: {old!r} became {new!r}"]
    return [] if old == new and type(old) is type(new) else [f"{path}: {old!r} became {new!r}"]


def golden_differences(key: str, old, new) -> list[str]:
    """:func:`differences` of a golden case, with :data:`ROUNDING_SENSITIVE` keys compared
    without region membership (sizes may move a point) but with their volume within
    :data:`SENSITIVE_VOLUME` of the recorded one."""
    if key not in ROUNDING_SENSITIVE:
        return differences(old, new)
    out = differences(old, new, ignore=SENSITIVE_FIELDS)
    for field in ("volume", "initial_volume", "n_combinations"):
        if field in old and not abs(new[field] - old[field]) <= SENSITIVE_VOLUME * old[field]:
            out.append(f"$.{field}: {old[field]} became {new[field]} (more than {SENSITIVE_VOLUME:.0%})")
    return out


def strip_timing(x):
    """``x`` with every timing key removed (recursively); tuples become lists (as in JSON)."""
    if isinstance(x, dict):
        return {k: strip_timing(v) for k, v in x.items() if k not in TIMING_KEYS}
    if isinstance(x, list | tuple):
        return [strip_timing(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def _wrenches(name: str, mu: float, edges: int = ICR_EDGES, layers: int = ICR_LAYERS, cache: dict = {}):  # noqa: B006
    from reach_icr.geometry.objects import get_object
    from reach_icr.geometry.wrenches import primitive_wrenches

    key = (name, mu, edges, layers)  # the default dict is a per-process memo on purpose
    if key not in cache:
        cache[key] = primitive_wrenches(get_object(name), mu=mu, n_edges=edges, n_layers=layers)
    return cache[key]


def icr_keys(fast_only: bool = False) -> list:
    """Keys ``(object, mu, fingers, seed, test)`` of the ICR cases."""
    from reach_icr import defaults

    out = []
    for name, mu in ICR_OBJECTS:
        for nf, seeds in ICR_FINGERS:
            for seed in seeds:
                if fast_only and seed not in ICR_FAST_SEEDS:
                    continue
                out.extend((name, mu, nf, seed, test) for test in defaults.TESTS)
    return out


def icr_case(name: str, mu: float, nf: int, seed: int, test: str) -> dict:
    """One ICR result: grasp, Q0, threshold, regions (runs), sizes, volume."""
    from reach_icr.icr.regions import compute_icr, random_grasp

    ws = _wrenches(name, mu)
    g = random_grasp(ws, nf, seed=seed)
    res = compute_icr(ws, g, alpha=ICR_ALPHA, test=test)
    return {
        "grasp": res.grasp.tolist(),
        "quality": res.quality,
        "threshold": res.threshold,
        "sizes": list(res.sizes),
        "volume": res.volume,
        "regions": [runs(r) for r in res.regions],
    }


def audit_keys() -> list:
    """Keys of the audited ICR cases."""
    return [k for k in icr_keys() if k[3] in AUDIT_SEEDS]


def audit_case(name: str, mu: float, nf: int, seed: int, test: str) -> dict:
    """The audit of one ICR result (``AUDIT_SAMPLES`` placements, LP cross-check on)."""
    from reach_icr.icr.regions import compute_icr, random_grasp

    ws = _wrenches(name, mu)
    res = compute_icr(ws, random_grasp(ws, nf, seed=seed), alpha=ICR_ALPHA, test=test)
    return strip_timing(res.audit(samples=AUDIT_SAMPLES, seed=seed, exhaustive_limit=AUDIT_SAMPLES).to_dict())


def icr_key_str(key) -> str:
    name, mu, nf, seed, test = key
    return f"{name}/mu{mu}/{nf}f/seed{seed}/{test}"


def extension_case(case: tuple) -> dict:
    """One extension result (a case of :data:`EXTENSION_CASES`): regions (runs), volume, details."""
    name, mu, edges, layers, nf, seed, method, start, options = case
    from reach_icr import defaults
    from reach_icr.icr.extension import extend_icr
    from reach_icr.icr.regions import compute_icr, random_grasp

    ws = _wrenches(name, mu, edges, layers)
    g = random_grasp(ws, nf, seed=seed)
    base = compute_icr(ws, g, alpha=ICR_ALPHA, test=start)
    # the certified exact phase stops at a wall-clock budget; lifted here so that the result is
    # bounded by EXT_EXACT_MAX_TESTS alone and does not depend on the machine's load
    budget = defaults.EXT_EXACT_TIME_BUDGET
    defaults.EXT_EXACT_TIME_BUDGET = float("inf")
    try:
        ext = extend_icr(base, method=method, **dict(options))
    finally:
        defaults.EXT_EXACT_TIME_BUDGET = budget
    return {
        "initial_volume": base.volume,
        "method": ext.method,
        "criterion": ext.criterion,
        "threshold": ext.threshold,
        "sizes": list(ext.sizes),
        "volume": ext.volume,
        "regions": [runs(r) for r in ext.regions],
        "details": strip_timing(ext.details),
    }


def extension_key_str(case) -> str:
    name, mu, edges, layers, nf, seed, method, start, options = case
    opts = "".join(f"/{k}={v}" for k, v in options)
    return f"{name}/mu{mu}/{edges}x{layers}/{nf}f/seed{seed}/{method}-from-{start}{opts}"


def table1(params: dict) -> dict:
    """Table I rows without timings (no progress output)."""
    from reach_icr.bench.table1 import run_table1

    result, _ = run_table1(progress=None, **params)
    return strip_timing(result)


def table2(params: dict) -> dict:
    """Table II cells without timings (no progress output)."""
    from reach_icr.bench.table2 import run_table2

    result, _ = run_table2(progress=None, **params)
    return strip_timing(result)


def load(name: str) -> dict:
    return json.loads((GOLDEN_DIR / f"{name}.json").read_text())


def _dump(name: str, data) -> None:
    GOLDEN_DIR.mkdir(exist_ok=True)
    (GOLDEN_DIR / f"{name}.json").write_text(json.dumps(data, separators=(",", ":"), sort_keys=True) + "\n")
    print(f"wrote {name}.json ({(GOLDEN_DIR / f'{name}.json').stat().st_size} bytes)", flush=True)


def write_all(which=("icr", "audit", "extension", "table1", "table2")) -> None:
    """Recompute every case and rewrite the golden files."""
    if "icr" in which:
        _dump("icr", {icr_key_str(k): icr_case(*k) for k in icr_keys()})
    if "audit" in which:
        _dump("audit", {icr_key_str(k): audit_case(*k) for k in audit_keys()})
    if "extension" in which:
        out = {}
        for i, c in enumerate(EXTENSION_CASES):
            t0 = time.perf_counter()
            out[extension_key_str(c)] = extension_case(c)
            print(f"{i} {extension_key_str(c)}: {time.perf_counter() - t0:.2f} s", flush=True)
        _dump("extension", out)
    if "table1" in which:
        _dump("table1", {"full": table1(TABLE1_FULL), "fast": table1(TABLE1_FAST)})
    if "table2" in which:
        _dump("table2", {"full": table2(TABLE2_FULL), "fast": table2(TABLE2_FAST)})


if __name__ == "__main__":
    write_all(tuple(sys.argv[1:]) or ("icr", "audit", "extension", "table1", "table2"))
