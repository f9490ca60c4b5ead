"""``reach-icr bench soundness``: audited soundness of each inclusion test on every benchmark.

For random force-closure initial grasps, compute the ICRs with each test and audit them
(exhaustively when the regions allow at most ``AUDIT_EXHAUSTIVE_LIMIT`` placements, else a seeded
sample). Reports, per (object, fingers, test): the mean fraction of placements that are force
closure, the mean fraction reaching ``alpha * Q0``, the worst fraction seen, the share of trials
whose regions were fully sound, and the worst ``Q / Q0``.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import sys

import numpy as np

from .. import defaults

CASES = (
    # label, object, mu, fingers, layers
    ("ellipse", "ellipse", 0.45, 2, 1),
    ("ellipse", "ellipse", 0.45, 3, 1),
    ("ellipse", "ellipse", 0.45, 4, 1),
    ("polar", "polar", 0.45, 2, 1),
    ("polar", "polar", 0.45, 3, 1),
    ("polar", "polar", 0.45, 4, 1),
    ("box-1500", "box1500", 0.2, 3, 1),
    ("parallelepiped", "parallelepiped", 0.2, 3, 1),
    ("parallelepiped", "parallelepiped", 0.2, 4, 1),
    ("bottle", "bottle", 0.6, 3, 1),
    ("bottle", "bottle", 0.6, 4, 1),
    ("sphere", "sphere", 0.5, 3, 1),
)


def _object(name):
    from ..geometry.objects import get_object, parallelepiped

    if name == "box1500":  # the soundness note's box with about 1500 vertices
        return parallelepiped(divisions=(28, 14, 8))
    return get_object(name)


def add_parser(subparsers) -> None:
    from ..cli.args import add_output_args, add_trials_arg, choice_list, fraction, nonneg_int, positive_int

    p = subparsers.add_parser("soundness", help="audited soundness of each inclusion test per benchmark")
    add_trials_arg(p, 20)
    p.add_argument("--samples", type=positive_int, default=400, help="placements per audit when not exhaustive")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--alpha", type=fraction, default=0.5)
    p.add_argument("--tests", type=choice_list(defaults.TESTS), default=defaults.TESTS,
                   help="comma-separated inclusion tests (default all)")
    labels = tuple(dict.fromkeys(c[0] for c in CASES))
    p.add_argument("--cases", type=choice_list(labels), default=None,
                   help=f"comma-separated case labels among {', '.join(labels)} (default: all)")
    add_output_args(p, markdown=True)


def bench_soundness(trials=20, samples=400, seed=0, alpha=0.5, tests=defaults.TESTS, cases=None,
                    progress=sys.stderr) -> list[dict]:
    """Run the benchmark; one row per (case, fingers, test)."""
    from ..geometry.wrenches import primitive_wrenches
    from ..icr.regions import compute_icr, random_grasp

    rows = []
    for label, name, mu, nf, layers in CASES:
        if cases and label not in cases:
            continue
        obj = _object(name)
        ws = primitive_wrenches(obj, mu=mu, n_layers=layers)
        grasps = [random_grasp(ws, nf, seed=seed + k) for k in range(trials)]
        for test in tests:
            fc, qf, worst, vols = [], [], [], []
            for k, g in enumerate(grasps):
                res = compute_icr(ws, g, alpha=alpha, test=test)
                a = res.audit(samples=samples, seed=seed + k)
                fc.append(a.fc_fraction)
                qf.append(a.quality_fraction)
                worst.append(a.worst_quality / res.quality)
                vols.append(res.volume)
                if progress:
                    print(f"\rsoundness {label} {nf}f {test}: {k + 1}/{trials}", end="", file=progress, flush=True)
            if progress:
                print(file=progress)
            rows.append({
                "case": label, "n_points": obj.n_points, "mu": mu, "fingers": nf, "test": test,
                "trials": trials, "mean_volume": float(np.mean(vols)),
                "fc_fraction": float(np.mean(fc)), "quality_fraction": float(np.mean(qf)),
                "min_quality_fraction": float(np.min(qf)),
                "sound_trials": float(np.mean(np.array(qf) == 1.0)),
                "worst_q_over_q0": float(np.min(worst)),
            })
    return rows


def format_rows(rows, alpha) -> str:
    out = [f"Audited soundness, alpha = {alpha} (fractions are means over trials)", "",
           "| object | N | mu | fingers | test | mean volume | FC | Q >= alpha*Q0 | worst trial | sound trials "
           "| worst Q/Q0 |",
           "|---" * 11 + "|"]
    for r in rows:
        out.append(
            f"| {r['case']} | {r['n_points']} | {r['mu']} | {r['fingers']} | {r['test']} | {r['mean_volume']:.4g} | "
            f"{r['fc_fraction']:.1%} | {r['quality_fraction']:.1%} | {r['min_quality_fraction']:.1%} | "
            f"{r['sound_trials']:.0%} | {r['worst_q_over_q0']:.3f} |"
        )
    return "\n".join(out)


def run(args) -> int:
    from ..cli.common import write_outputs

    rows = bench_soundness(args.trials, args.samples, args.seed, args.alpha, tuple(args.tests), args.cases)
    text = format_rows(rows, args.alpha)
    print(text)
    write_outputs(args, {"alpha": args.alpha, "rows": rows}, text)
    return 0
