"""``reach-icr bench icr``: per-grasp ICR time of each inclusion test on the 3D benchmarks.

Per grasp, the time counts everything after the object's wrenches exist: the hull, the planes
and the growth (``ICRResult.timing_s['icr']``). The peer figures are Krug's icrcpp measured on
this kind of machine (median 6.4 ms bottle, 2.3 ms box) and the seed paper's C++ (40 ms bottle).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from .. import defaults

CASES = (
    # name, object, mu, fingers, peer median [s]
    ("bottle-4f", "bottle", 0.6, 4, 6.4e-3),
    ("box-3f", "parallelepiped", 0.2, 3, 2.3e-3),
)


def add_parser(subparsers) -> None:
    from ..cli.args import add_output_args, add_trials_arg, choice_list, fraction, nonneg_int, positive_int

    p = subparsers.add_parser("icr", help="per-grasp ICR time per inclusion test (bottle, box)")
    add_trials_arg(p, 50)
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--alpha", type=fraction, default=0.5)
    p.add_argument("--edges", type=positive_int, default=6)
    p.add_argument("--layers", type=positive_int, default=1)
    p.add_argument("--normal-ray", action="store_true", help="add the normal force (peer's convention)")
    p.add_argument("--tests", type=choice_list(defaults.TESTS), default=defaults.TESTS,
                   help="comma-separated inclusion tests (default all)")
    p.add_argument("--audit", type=nonneg_int, default=0, metavar="SAMPLES", help="also audit each result")
    add_output_args(p)


def bench_icr(trials=50, seed=0, alpha=0.5, edges=6, layers=1, normal_ray=False, tests=defaults.TESTS,
              audit=0, progress=sys.stderr) -> list[dict]:
    """Run the benchmark; returns one row per (case, test)."""
    from ..geometry.objects import get_object
    from ..geometry.wrenches import primitive_wrenches
    from ..icr.regions import compute_icr, random_grasp

    rows = []
    for label, name, mu, nf, peer in CASES:
        t0 = time.perf_counter()
        ws = primitive_wrenches(get_object(name), mu=mu, n_edges=edges, n_layers=layers, normal_ray=normal_ray)
        t_wr = time.perf_counter() - t0
        grasps = [random_grasp(ws, nf, seed=seed + k) for k in range(trials)]
        for test in tests:
            compute_icr(ws, grasps[0], alpha=alpha, test=test)  # warm-up
            times, vols, fc, qf = [], [], [], []
            for k, g in enumerate(grasps):
                res = compute_icr(ws, g, alpha=alpha, test=test)
                times.append(res.timing_s["icr"])
                vols.append(res.volume)
                if audit:
                    a = res.audit(samples=audit, seed=seed + k)
                    fc.append(a.fc_fraction)
                    qf.append(a.quality_fraction)
                if progress:
                    print(f"\r{label} {test}: {k + 1}/{trials}", end="", file=progress, flush=True)
            if progress:
                print(file=progress)
            t = np.array(times)
            rows.append({
                "case": label, "object": name, "n_points": ws.obj.n_points, "mu": mu, "fingers": nf,
                "test": test, "trials": trials, "median_s": float(np.median(t)),
                "p90_s": float(np.quantile(t, 0.9)), "mean_volume": float(np.mean(vols)),
                "peer_median_s": peer, "wrenches_s": t_wr,
                "audit_fc": float(np.mean(fc)) if fc else None,
                "audit_quality": float(np.mean(qf)) if qf else None,
            })
    return rows


def format_rows(rows) -> str:
    head = ("| case | N | test | median [ms] | p90 [ms] | peer median [ms] | ratio to peer | mean volume "
            "| audit FC | audit Q |")
    out = [head, "|---" * 10 + "|"]
    for r in rows:
        aud = (f"{r['audit_fc']:.1%}", f"{r['audit_quality']:.1%}") if r["audit_fc"] is not None else ("-", "-")
        out.append(
            f"| {r['case']} | {r['n_points']} | {r['test']} | {r['median_s'] * 1e3:.2f} | {r['p90_s'] * 1e3:.2f} | "
            f"{r['peer_median_s'] * 1e3:.1f} | {r['median_s'] / r['peer_median_s']:.2f} | {r['mean_volume']:.4g} | "
            f"{aud[0]} | {aud[1]} |"
        )
    return "\n".join(out)


def run(args) -> int:
    from ..cli.common import write_outputs

    tests = tuple(args.tests)
    rows = bench_icr(args.trials, args.seed, args.alpha, args.edges, args.layers, args.normal_ray, tests, args.audit)
    print(f"ICR time per grasp (hull + planes + growth), alpha = {args.alpha}, "
          f"{args.edges} edges x {args.layers} layers{' + normal ray' if args.normal_ray else ''}")
    print(format_rows(rows))
    write_outputs(args, {"rows": rows})
    return 0
