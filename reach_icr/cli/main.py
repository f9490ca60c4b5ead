"""Command-line interface: ``reach-icr <command> ...``.

Every command writes a human-readable summary to stdout and, with ``--json PATH``, the machine
contract documented in the README. Invalid input prints one line to stderr and exits with
status 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError, ReachICRError

EXIT_INPUT = 2
EXIT_NOT_FOUND = 3


class _Parser(argparse.ArgumentParser):
    """Argument parser whose errors are one line on stderr."""

    def error(self, message):  # pragma: no cover - exercised through subprocess tests
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o)}")


def write_json(path, data) -> None:
    """Write ``data`` as JSON to ``path`` (parents created); ``-`` means stdout."""
    text = json.dumps(data, default=_json_default, indent=1)
    if str(path) == "-":
        sys.stdout.write(text + "\n")
        return
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text + "\n")
    except OSError as exc:
        raise InvalidParameterError(f"cannot write JSON to '{path}': {exc.strerror}") from None


def parse_index_list(text: str, what: str = "--grasp") -> list[int]:
    """Parse ``"1,2,3"`` into ints, with a clear error."""
    try:
        return [int(x) for x in str(text).split(",") if x.strip() != ""]
    except ValueError:
        raise InvalidParameterError(f"{what} must be comma-separated point indices, got '{text}'") from None


# ---------------------------------------------------------------------------------------------
def add_contact_args(p: argparse.ArgumentParser, layers: bool = True) -> None:
    """Friction-cone options shared by commands."""
    p.add_argument("--mu", type=float, default=defaults.MU, help=f"friction coefficient (default {defaults.MU})")
    p.add_argument("--edges", type=int, default=defaults.N_EDGES, help="cone edges (3D) / rays (2D)")
    if layers:
        p.add_argument("--layers", type=int, default=defaults.N_LAYERS, help="cone layers (3D)")
    p.add_argument("--normal-ray", action="store_true", help="add the pure normal force as a primitive")
    p.add_argument("--contact", choices=defaults.CONTACT_KINDS, default=defaults.CONTACT,
                   help="contact model: point (hard finger, default) or soft (also resists a moment about "
                        "the normal; 3D only; docs/contact-models.md)")
    p.add_argument("--mu-torsion", type=float, default=None, metavar="M",
                   help=f"soft contacts: torsional friction [m], moment per newton of normal force "
                        f"(default {defaults.MU_TORSION})")


def add_surface_args(p: argparse.ArgumentParser, scale: bool = True) -> None:
    """Surface-model options shared by ``object``, ``icr`` and ``plan``."""
    p.add_argument("--surface", choices=defaults.SURFACES,
                   help="points of a mesh: sampled (a blue-noise sample, independent of the tessellation) or "
                        f"vertices (the file's own, in file order; built-ins always); default: {defaults.MESH_SURFACE} "
                        "for mesh files")
    p.add_argument("--spacing", type=float, metavar="MM",
                   help="sample spacing [mm] of the sampled surface (default: from the object's size and the hand)")
    p.add_argument("--surface-seed", type=int, default=defaults.SEED, help="seed of the surface sample (default 0)")
    if scale:
        p.add_argument("--object-scale", type=float, default=1.0,
                       help="uniform object scale applied first, e.g. 0.001 for a file in millimetres (default 1)")


def load_object(args, tip_radius: float | None = None):
    """The surface model named by parsed ``object`` and surface options."""
    from ..geometry.objects import get_object

    spacing = getattr(args, "spacing", None)
    if spacing is not None and not (np.isfinite(spacing) and spacing > 0):
        raise InvalidParameterError(f"--spacing must be a positive length in mm, got {spacing}")
    return get_object(args.object, surface=getattr(args, "surface", None),
                      spacing=None if spacing is None else spacing / 1000.0,
                      seed=getattr(args, "surface_seed", defaults.SEED), tip_radius=tip_radius,
                      scale=getattr(args, "object_scale", 1.0))


def add_grasp_args(p: argparse.ArgumentParser) -> None:
    """``--grasp I,J,K`` or ``--random-grasp --fingers N --seed S``."""
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--grasp", help="initial grasp: comma-separated point indices")
    g.add_argument("--random-grasp", action="store_true", help="draw a random force-closure grasp")
    p.add_argument("--fingers", type=int, default=3, help="fingers of a random grasp (default 3)")
    p.add_argument("--seed", type=int, default=defaults.SEED, help="seed of the random grasp")


def resolve_grasp(args, ws) -> np.ndarray:
    """The initial grasp from parsed ``--grasp`` / ``--random-grasp`` options."""
    from ..icr.regions import random_grasp

    if args.grasp is not None:
        return ws.obj.check_indices(parse_index_list(args.grasp))
    return random_grasp(ws, args.fingers, seed=args.seed)


def load_wrenches(args):
    """Object and primitive wrenches from parsed options."""
    from ..geometry.wrenches import primitive_wrenches

    obj = load_object(args)
    return primitive_wrenches(
        obj, mu=args.mu, n_edges=args.edges, n_layers=getattr(args, "layers", 1), normal_ray=args.normal_ray,
        contact=args.contact, mu_torsion=args.mu_torsion,
    )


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
        "surface": obj.surface,
        "spacing_mm": None if obj.spacing is None else 1000.0 * obj.spacing,
        "surface_seed": obj.sample_seed,
        "mesh_sha256": obj.source_sha256,
        "point_area": obj.point_area,
    }
    centre = np.round(obj.center, 6).tolist()
    line = f"{obj.name}: {obj.dim}D, {obj.n_points} points, rho = {obj.rho:.4g}, centre = {centre}"
    if obj.surface == "sampled":
        line += f", sampled at {1000 * obj.spacing:.3g} mm"
    if args.wrenches:
        ws = load_wrenches(args)
        out["wrenches"] = ws.wrenches
        out["mu"], out["n_edges"], out["n_layers"], out["normal_ray"] = ws.mu, ws.n_edges, ws.n_layers, ws.normal_ray
        out["contact"], out["mu_torsion"] = ws.contact, ws.mu_torsion
        line += f", {ws.n_per_point} primitive wrenches per point"
    print(line)
    if args.json:
        write_json(args.json, out)
    return 0


def cmd_icr(args) -> int:
    from ..icr.regions import compute_icr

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
        f"tolerance [mm] {[round(t, 2) for t in res.tolerance_mm]}, {res.timing_s['icr'] * 1e3:.2f} ms"
    )
    if args.audit:
        a = res.audit(samples=args.audit, seed=args.seed)
        out["audit"] = a.to_dict()
        print(_audit_line("initial", a))
    if args.extend:
        from ..icr.extension import extend_icr

        ext = extend_icr(res, method=args.extend)
        e = ext.to_dict()
        print(
            f"extended ({args.extend}): region sizes {list(ext.sizes)}, volume {ext.volume}, "
            f"{ext.timing_s.get('extension', float('nan')) * 1e3:.2f} ms"
        )
        if args.audit:
            ea = ext.audit(samples=args.audit, seed=args.seed)
            e["audit"] = ea.to_dict()
            print(_audit_line("extended", ea))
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
    import importlib

    return importlib.import_module(f"..bench.{args.bench}", __package__).run(args)


# ---------------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The ``reach-icr`` argument parser."""
    from .. import __version__

    parser = _Parser(prog="reach-icr", description="Independent contact regions for grasp planning.")
    parser.add_argument("--version", action="version", version=f"reach-icr {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("object", help="describe an object; export its surface model as JSON")
    p.add_argument("object", help="built-in name or mesh file")
    add_contact_args(p)
    add_surface_args(p)
    p.add_argument("--hand", help="choose the automatic spacing for this hand's fingertips, as plan --hand does")
    p.add_argument("--wrenches", action="store_true", help="also export primitive wrenches (N, m, d)")
    p.add_argument("--json", metavar="PATH", help="write the model as JSON ('-' for stdout)")
    p.set_defaults(func=cmd_object)

    p = sub.add_parser("icr", help="compute independent contact regions around a grasp")
    p.add_argument("object", help="built-in name or mesh file")
    add_grasp_args(p)
    add_contact_args(p)
    add_surface_args(p)
    p.add_argument("--alpha", type=float, default=defaults.ALPHA, help=f"quality fraction (default {defaults.ALPHA})")
    p.add_argument("--test", choices=defaults.TESTS, default=defaults.TEST, help="inclusion test (default vertex)")
    p.add_argument("--audit", type=int, metavar="SAMPLES", default=0, help="audit with this many placements")
    p.add_argument("--extend", choices=defaults.EXTENSION_METHODS, help="extend the regions")
    p.add_argument("--json", metavar="PATH", help="write results as JSON")
    p.set_defaults(func=cmd_icr)

    from . import db as cli_db
    from . import hand as cli_hand
    from . import optimal as cli_optimal
    from . import plan as cli_plan

    cli_optimal.add_parser(sub)
    cli_plan.add_parser(sub)
    cli_db.add_parser(sub)
    cli_hand.add_parser(sub)

    p = sub.add_parser("bench", help="benchmarks that print tables")
    bsub = p.add_subparsers(dest="bench", required=True, parser_class=_Parser)
    from ..bench import add_bench_parsers

    add_bench_parsers(bsub)
    p.set_defaults(func=cmd_bench)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    return f"reach-icr: warning: {message}\n"


def main(argv=None) -> int:
    """Entry point of the ``reach-icr`` console script."""
    warnings.formatwarning = _one_line_warning
    from ..logs import cli_logging

    cli_logging()  # progress: records of the `reach_icr` logger, drawn on stderr
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ReachICRError as exc:
        msg = " ".join(str(exc).split())
        print(f"reach-icr: error: {msg}", file=sys.stderr)
        return getattr(exc, "exit_code", EXIT_INPUT)
    except KeyboardInterrupt:
        print("reach-icr: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # pragma: no cover
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
