"""Command-line interface: ``reach-icr <command> ...``.

Every command writes a human-readable summary to stdout (to stderr when ``--json -`` puts the
JSON on stdout) and, with ``--json PATH``, the machine contract documented in the README.
Options are checked when parsed (:mod:`reach_icr.cli.args`), output paths included, before any
work. Invalid input prints one line to stderr and exits with status 2, no traceback. Any other
exception is a bug: one line saying so and where to report it; ``--debug`` (or
``REACH_ICR_DEBUG=1``) shows the traceback instead.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import importlib
import os
import sys
import time
import warnings

from .. import __version__, defaults
from ..bench import add_bench_parsers
from ..errors import ReachICRError
from . import db as cli_db
from . import hand as cli_hand
from . import optimal as cli_optimal
from . import plan as cli_plan
from .args import (
    EXIT_INPUT,
    Parser,
    add_contact_args,
    add_grasp_args,
    add_object_args,
    fraction,
    json_output,
    nonneg_int,
)
from .common import load_object, load_wrenches, resolve_grasp, summary_stream, write_json

#: Exit status of an unexpected internal error.
EXIT_INTERNAL = 70
#: Where to report bugs.
REPORT_TO = "the reach-icr issue tracker (with the command line and the output of --debug)"


# ---------------------------------------------------------------------------------------------
def cmd_object(args) -> int:
    tip = None
    if args.hand:  # the automatic spacing follows the hand's fingertips, as in a plan
        from ..hand.model import load_hand

        tip = min(f.tip_radius for f in load_hand(args.hand).fingers)
    obj = load_object(args, tip_radius=tip)
    out = {
        "name": obj.name,
        "dim": obj.dim,
        "n_points": obj.n_points,
        "points": obj.points,
        "normals": obj.normals,
        "neighbors": obj.neighbor_lists(),
        "center": obj.center,
        "rho": obj.rho,
        "object_scale": args.object_scale,
        "surface": obj.surface,
        "spacing_mm": None if obj.spacing is None else 1000.0 * obj.spacing,
        "surface_seed": obj.sample_seed,
        "mesh_sha256": obj.source_sha256,
        "point_area": obj.point_area,
    }
    centre = [round(float(c), 6) for c in obj.center]
    line = f"{obj.name}: {obj.dim}D, {obj.n_points} points, rho = {obj.rho:.4g}, centre = {centre}"
    if obj.surface == "sampled":
        line += f", sampled at {1000 * obj.spacing:.3g} mm"
    if args.wrenches:
        ws = load_wrenches(args, obj)
        out["wrenches"] = ws.wrenches
        out["mu"], out["n_edges"], out["n_layers"], out["normal_ray"] = ws.mu, ws.n_edges, ws.n_layers, ws.normal_ray
        out["contact"], out["mu_torsion"] = ws.contact, ws.mu_torsion
        line += f", {ws.n_per_point} primitive wrenches per point"
    print(line, file=summary_stream(args.json))
    if args.json:
        write_json(args.json, out)
    return 0


def cmd_icr(args) -> int:
    from ..icr.regions import compute_icr

    say = summary_stream(args.json)
    ws = load_wrenches(args)
    t0 = time.perf_counter()
    grasp = resolve_grasp(args, ws)
    t_grasp = time.perf_counter() - t0
    res = compute_icr(ws, grasp, alpha=args.alpha, test=args.test)
    out = res.to_dict()
    out["object"] = ws.obj.name
    out["contact_model"] = ws.contact_model
    out["timing_s"]["initial_grasp"] = t_grasp
    print(
        f"{ws.obj.name}: grasp {res.grasp.tolist()} Q0 = {res.quality:.4g}, alpha = {res.alpha}, "
        f"test = {res.test}: region sizes {list(res.sizes)}, volume {res.volume}, "
        f"tolerance [mm] {[round(t, 2) for t in res.tolerance_mm]}, {res.timing_s['icr'] * 1e3:.2f} ms", file=say,
    )
    if args.audit:
        a = res.audit(samples=args.audit, seed=args.seed)
        out["audit"] = a.to_dict()
        print(_audit_line("initial", a), file=say)
    if args.extend:
        from ..icr.extension import extend_icr

        ext = extend_icr(res, method=args.extend)
        e = ext.to_dict()
        print(
            f"extended ({args.extend}): region sizes {list(ext.sizes)}, volume {ext.volume}, "
            f"{ext.timing_s.get('extension', float('nan')) * 1e3:.2f} ms", file=say,
        )
        if args.audit:
            ea = ext.audit(samples=args.audit, seed=args.seed)
            e["audit"] = ea.to_dict()
            print(_audit_line("extended", ea), file=say)
        out["extension"] = e
    if args.json:
        write_json(args.json, out)
    return 0


def _audit_line(label, a) -> str:
    kind = "all" if a.exhaustive else "sampled"
    return (
        f"audit ({label}, {kind} {a.n_checked} of {a.n_combinations}): force closure {a.fc_fraction:.1%}, "
        f"Q >= alpha*Q0 {a.quality_fraction:.1%}, worst Q {a.worst_quality:.4g}, "
        f"LP disagreements {a.lp_disagreements}"
    )


def cmd_bench(args) -> int:

    return int(importlib.import_module(f"..bench.{args.bench}", __package__).run(args) or 0)


# ---------------------------------------------------------------------------------------------
def build_parser() -> Parser:
    """The ``reach-icr`` argument parser."""

    parser = Parser(prog="reach-icr", description="Independent contact regions for grasp planning.",
                    epilog="--debug (anywhere) or REACH_ICR_DEBUG=1: show the traceback of an internal error.")
    parser.add_argument("--version", action="version", version=f"reach-icr {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    p = sub.add_parser("object", help="describe an object; export its surface model as JSON")
    add_object_args(p)
    add_contact_args(p)
    p.add_argument("--hand", help="choose the automatic spacing for this hand's fingertips, as plan --hand does")
    p.add_argument("--wrenches", action="store_true", help="also export primitive wrenches (N, m, d)")
    p.add_argument("--json", metavar="PATH", type=json_output, help="write the model as JSON ('-' for stdout)")
    p.set_defaults(func=cmd_object)

    p = sub.add_parser("icr", help="compute independent contact regions around a grasp")
    add_object_args(p)
    add_grasp_args(p)
    add_contact_args(p)
    p.add_argument("--alpha", type=fraction, default=defaults.ALPHA,
                   help=f"quality fraction in (0, 1] (default {defaults.ALPHA})")
    p.add_argument("--test", choices=defaults.TESTS, default=defaults.TEST, help="inclusion test (default vertex)")
    p.add_argument("--audit", type=nonneg_int, metavar="SAMPLES", default=0, help="audit with this many placements")
    p.add_argument("--extend", choices=defaults.EXTENSION_METHODS, help="extend the regions beyond the initial ICRs")
    p.add_argument("--json", metavar="PATH", type=json_output, help="write results as JSON ('-' for stdout)")
    p.set_defaults(func=cmd_icr)

    cli_optimal.add_parser(sub)
    cli_plan.add_parser(sub)
    cli_db.add_parser(sub)
    cli_hand.add_parser(sub)

    p = sub.add_parser("bench", help="benchmarks that print tables")
    bsub = p.add_subparsers(dest="bench", required=True, parser_class=Parser)
    add_bench_parsers(bsub)
    p.set_defaults(func=cmd_bench)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    return f"reach-icr: warning: {' '.join(str(message).split())}\n"


def _debug(argv: list[str]) -> tuple[bool, list[str]]:
    env = os.environ.get("REACH_ICR_DEBUG", "").strip().lower() not in ("", "0", "false", "no")
    if "--debug" in argv:
        return True, [a for a in argv if a != "--debug"]
    return env, argv


def main(argv=None) -> int:
    """Entry point of the ``reach-icr`` console script."""
    debug, argv = _debug(list(sys.argv[1:] if argv is None else argv))
    warnings.formatwarning = _one_line_warning
    from ..logs import cli_logging

    cli_logging()  # progress: records of the `reach_icr` logger, drawn on stderr
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except ReachICRError as exc:
        if debug:
            raise
        msg = " ".join(str(exc).split())
        print(f"reach-icr: error: {msg}", file=sys.stderr)
        return getattr(exc, "exit_code", EXIT_INPUT)
    except KeyboardInterrupt:
        print("reach-icr: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # pragma: no cover - `| head`
        return 0
    except SystemExit:
        raise
    except MemoryError:
        if debug:
            raise
        print("reach-icr: error: out of memory; lower --edges, --layers or the fingers, or use a "
              "coarser mesh (REACH_ICR_MEMORY_BUDGET sets the budget that refuses such requests up front)",
              file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:
        if debug:
            raise
        msg = " ".join(str(exc).split()) or "(no message)"
        print(f"reach-icr: internal error: {type(exc).__name__}: {msg[:300]}; this is a bug, please "
              f"report it to {REPORT_TO}", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
