"""``reach-icr bench table1``: the seed paper's Table I (ICRs on 2D objects) reproduced.

Random force-closure initial grasps (seeded) on ``ellipse`` (60 points) and ``polar`` (129
points), ``mu = 0.45`` and 6 rays, as in the paper. Per object and finger count it reports the
mean volume and the median time of the initial ICRs (each inclusion test), of the extended ICRs
(each extension method, when :mod:`reach_icr.icr.extension` is present) and of the optimal ICRs
(:func:`reach_icr.icr.grasp_space.optimal_icr`), each mode's percentage of the optimal volume (ratio
of the mean volumes, as the paper's percentages are), and each mode's audit: the mean fraction of
placements that are force closure and that reach ``alpha * Q0``.

``alpha`` defaults to 0.5 (``defaults.TABLE1_ALPHA``). The paper gives none; 0.5 is the library's
default and the value the ICR modes use, so the initial, extended and optimal regions all promise
the same thing (``Q >= alpha * Q0``) and their volumes compare like with like. The paper's optimal
ICRs are force-closure boxes; pass ``criterion="fc"`` (``--criterion fc``) for that variant.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import sys
import time
from dataclasses import dataclass, replace

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError

#: The paper's Table I: (object, fingers) -> mode -> (mean volume, time [s]); None = not given.
PAPER_TABLE1 = {
    ("ellipse", 2): {"initial": (13.2, 5e-4), "extended": (31.25, 1e-3),
                     "optimal": (34.1725, 4.6e-2)},
    ("ellipse", 3): {"initial": (329.71, 6e-4), "extended": (662.71, 1e-3),
                     "optimal": (1229.83, 151.0)},
    ("ellipse", 4): {"initial": (7979.91, 5e-4), "extended": (8486.77, 5e-4), "optimal": None},
    ("polar", 2): {"initial": (14.65, 1.75e-4), "extended": (23.94, 1.47e-3),
                   "optimal": (25.47, 0.206)},
    ("polar", 3): {"initial": (830.64, 8e-4), "extended": (973.215, 1.35e-3),
                   "optimal": (2432.16, 467.0)},
    ("polar", 4): {"initial": (32502.7, 8e-4), "extended": (37993.4, 1.86e-3), "optimal": None},
}


def _extension():
    try:
        from ..icr.extension import extend_icr
    except ImportError:
        return None, ()
    methods = defaults.EXTENSION_METHODS
    return extend_icr, tuple(methods)


def _summary(vols, times, fc, qf, extra=None) -> dict:
    out = {
        "mean_volume": float(np.mean(vols)) if vols else None,
        "median_time_s": float(np.median(times)) if times else None,
        "audit_fc_fraction": float(np.mean(fc)) if fc else None,
        "audit_quality_fraction": float(np.mean(qf)) if qf else None,
        "trials": len(vols),
    }
    if extra:
        out.update(extra)
    return out


@dataclass(frozen=True)
class Table1Options:
    """Options of :func:`run_table1`."""

    trials: int = 400
    """Random initial grasps per object and finger count."""
    seed: int = 0
    """Base seed; grasp ``k`` with ``p`` fingers uses seed ``seed + 10007 * p + k``."""
    fingers: tuple = (2, 3, 4)
    """Finger counts (2 to 4)."""
    objects: tuple = ("ellipse", "polar")
    """Built-in 2D objects."""
    alpha: float = defaults.TABLE1_ALPHA
    """Quality fraction of every mode's promise."""
    criterion: str = "quality"
    """Validity criterion of the optimal ICRs (``quality`` or ``fc``)."""
    audit_samples: int = 200
    """Placements sampled per audit (all when fewer exist); 0 skips audits."""
    optimal: bool = True
    """Also compute the optimal ICRs."""


class _Modes:
    """Per-mode accumulators of one (object, finger count) cell: volumes, times and audits."""

    def __init__(self):
        self.acc: dict = {}
        self.cells: list = []

    def add(self, mode, vol, t, audit):
        d = self.acc.setdefault(mode, {"v": [], "t": [], "fc": [], "qf": []})
        d["v"].append(vol)
        d["t"].append(t)
        if audit is not None:
            d["fc"].append(audit.fc_fraction)
            d["qf"].append(audit.quality_fraction)

    def summaries(self, methods) -> dict:
        """Each mode's summary, with its percentage of the optimal volume."""
        modes = {}
        for mode, d in self.acc.items():
            extra = None
            if mode == "optimal":
                extra = {"median_cells_evaluated": float(np.median(self.cells))}
            modes[mode] = _summary(d["v"], d["t"], d["fc"], d["qf"], extra)
        for m in methods:
            modes.setdefault(f"extended:{m}", _summary([], [], [], []))
        if not methods:
            modes["extended"] = _summary([], [], [], [])
        ov = modes.get("optimal", {}).get("mean_volume")
        for mode in modes.values():
            v = mode["mean_volume"]
            mode["percent_of_optimal"] = 100.0 * v / ov if (ov and v is not None) else None
        return modes


def _table1_grasp(ws, g, k: int, o: Table1Options, extension, modes: _Modes) -> None:
    """Every mode on one initial grasp ``g`` (the ``k``-th), added to ``modes``."""
    from ..icr.grasp_space import optimal_icr
    from ..icr.regions import audit_regions, compute_icr

    extend_icr, methods = extension
    audit_samples = o.audit_samples
    base = None
    for test in defaults.TESTS:
        res = compute_icr(ws, g, alpha=o.alpha, test=test)
        au = res.audit(samples=audit_samples, seed=k) if audit_samples else None
        modes.add(f"initial:{test}", res.volume, res.timing_s["icr"], au)
        if test == defaults.TEST:
            base = res
    for m in methods:
        try:
            ext = extend_icr(base, method=m)
        except Exception as exc:  # an extension bug must not sink the table
            print(f"table1: extension {m} failed on {g.tolist()}: {exc}",
                  file=sys.stderr)
            continue
        au = ext.audit(samples=audit_samples, seed=k) if audit_samples else None
        modes.add(f"extended:{m}", ext.volume, ext.timing_s.get("extension", np.nan), au)
    if o.optimal:
        opt = optimal_icr(ws, g, alpha=o.alpha, criterion=o.criterion)
        au = (audit_regions(ws, opt.regions, opt.threshold, audit_samples, seed=k)
              if audit_samples else None)
        modes.add("optimal", opt.volume, opt.timing_s["optimal"], au)
        modes.cells.append(opt.cells_evaluated)


def run_table1(options: Table1Options | None = None, progress=sys.stderr, **keywords):
    """Run the Table I reproduction.

    Args:
        options: the table's options (:class:`Table1Options`); ``keywords`` change single fields.
        progress: stream for progress lines (``None`` for silence).

    Returns:
        ``(results dict (JSON-ready), markdown str)``.
    """
    from ..geometry.objects import get_object
    from ..geometry.wrenches import primitive_wrenches
    from ..icr.grasp_space import optimal_icr
    from ..icr.regions import check_alpha, random_grasp

    o = replace(options or Table1Options(), **keywords)
    o = replace(o, alpha=check_alpha(o.alpha))
    trials, seed, criterion = o.trials, o.seed, o.criterion
    if int(trials) < 1:
        raise InvalidParameterError(f"trials must be >= 1, got {trials}")
    extension = _extension()
    rows = []
    t_start = time.perf_counter()
    for name in o.objects:
        obj = get_object(name)
        if obj.dim != 2:
            raise InvalidParameterError(f"Table I is for 2D objects; '{name}' is 3D")
        ws = primitive_wrenches(obj, mu=defaults.TABLE1_MU, n_edges=defaults.TABLE1_EDGES)
        for p in o.fingers:
            modes = _Modes()
            if o.optimal:  # warm-up (caches, first-call costs), not timed
                optimal_icr(ws, random_grasp(ws, p, seed=seed + 10007 * p), alpha=o.alpha,
                            criterion=criterion)
            for k in range(int(trials)):
                _table1_grasp(ws, random_grasp(ws, p, seed=seed + 10007 * p + k), k, o, extension, modes)
                step = max(1, int(trials) // 10)
                if progress is not None and ((k + 1) % step == 0 or k + 1 == trials):
                    print(f"table1: {name} {p} fingers: {k + 1}/{trials} grasps "
                          f"({time.perf_counter() - t_start:.0f} s)", file=progress, flush=True)
            paper = PAPER_TABLE1.get((name, p))
            paper_d = {k: (list(v) if v else None) for k, v in (paper or {}).items()}
            rows.append({"object": name, "n_points": obj.n_points, "fingers": p, "modes": modes.summaries(extension[1]),
                         "paper": paper_d})
    result = {
        "benchmark": "table1",
        "alpha": o.alpha,
        "alpha_reason": "the paper gives no alpha; 0.5 is the library default and every mode "
                        "(initial, extended, optimal) then promises the same Q >= alpha*Q0",
        "mu": defaults.TABLE1_MU,
        "rays": defaults.TABLE1_EDGES,
        "trials": int(trials),
        "seed": int(seed),
        "optimal_criterion": criterion,
        "rows": rows,
        "note": "percent_of_optimal is the ratio of mean volumes (as in the paper); audits are "
                "mean "
                "fractions over grasps; polar is r = 3/(1+0.3 cos 3t), not the paper's curve",
        "total_time_s": time.perf_counter() - t_start,
    }
    return result, to_markdown(result)


def _fmt(x, spec="{:.4g}"):
    return "-" if x is None else spec.format(x)


def to_markdown(result: dict) -> str:
    """The results as a markdown table, with the paper's values beside ours."""
    lines = [
        f"# Table I reproduction (alpha = {result['alpha']}, mu = {result['mu']}, "
        f"{result['rays']} rays, {result['trials']} trials, seed {result['seed']}, "
        f"optimal criterion '{result['optimal_criterion']}')",
        "",
        f"alpha: {result['alpha_reason']}.",
        "",
        "| object | p | mode | mean volume | % of optimal | median time [s] | audit FC | "
        "audit Q>=aQ0 | paper volume | paper time [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in result["rows"]:
        for mode, d in row["modes"].items():
            paper = row["paper"].get(mode.split(":")[0])
            lines.append(
                f"| {row['object']} | {row['fingers']} | {mode} | {_fmt(d['mean_volume'])} | "
                f"{_fmt(d['percent_of_optimal'], '{:.0f}%')} | "
                f"{_fmt(d['median_time_s'], '{:.3g}')} | "
                f"{_fmt(d['audit_fc_fraction'], '{:.1%}')} | "
                f"{_fmt(d['audit_quality_fraction'], '{:.1%}')} | "
                f"{_fmt(paper[0] if paper else None)} | "
                f"{_fmt(paper[1] if paper else None, '{:.3g}')} |"
            )
    lines += ["", result["note"] + "."]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
def add_parser(subparsers) -> None:
    """``reach-icr bench table1 [--trials 400] [--seed 0] [--fingers 2,3,4] --json --markdown``."""
    from ..cli.args import add_output_args, add_trials_arg, choice_list, fraction, nonneg_int

    p = subparsers.add_parser("table1", help="the seed paper's Table I on 2D objects")
    add_trials_arg(p, 400)
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--fingers", type=choice_list(("2", "3", "4")), default=("2", "3", "4"),
                   help="comma-separated finger counts among 2, 3, 4 (default 2,3,4)")
    p.add_argument("--objects", type=choice_list(("ellipse", "polar", "circle")), default=("ellipse", "polar"),
                   help="comma-separated 2D objects (default ellipse,polar)")
    p.add_argument("--alpha", type=fraction, default=defaults.TABLE1_ALPHA,
                   help=f"quality fraction of every mode (default {defaults.TABLE1_ALPHA})")
    p.add_argument("--criterion", choices=defaults.EXTENSION_CRITERIA, default="quality",
                   help="validity of the optimal ICRs' cells (default quality)")
    p.add_argument("--audit", type=nonneg_int, default=200, metavar="SAMPLES",
                   help="placements per audit (0: no audit)")
    p.add_argument("--no-optimal", action="store_true", help="skip the optimal ICRs")
    add_output_args(p, markdown=True)


def _int_list(text: str, what: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(x) for x in str(text).split(",") if x.strip())
    except ValueError:
        raise InvalidParameterError(
            f"{what} must be comma-separated integers, got {text!r}"
        ) from None
    if not vals or any(v < 2 or v > 4 for v in vals):
        raise InvalidParameterError(f"{what} must be finger counts among 2, 3, 4, got {text!r}")
    return vals


def cli_table1(args) -> int:
    """Handler of ``reach-icr bench table1``."""
    from ..cli.common import write_outputs

    fingers = _int_list(",".join(args.fingers) if not isinstance(args.fingers, str) else args.fingers, "--fingers")
    names = getattr(args, "objects", ("ellipse", "polar"))
    objects = tuple(x.strip() for x in (names.split(",") if isinstance(names, str) else names) if x.strip())
    result, md = run_table1(
        trials=args.trials, seed=args.seed, fingers=fingers, objects=objects, alpha=args.alpha,
        criterion=getattr(args, "criterion", "quality"), audit_samples=getattr(args, "audit", 200),
        optimal=not getattr(args, "no_optimal", False), progress=sys.stderr,
    )
    write_outputs(args, result, md)
    print(md)
    return 0


run = cli_table1  # the ``reach-icr bench`` entry point shared by every benchmark module
