"""``reach-icr optimal``: optimal ICRs of a 2D contour (largest valid grasp-space box).

``reach-icr optimal OBJECT (--grasp I,J | --random-grasp --fingers P --seed S) [--mu --edges
--alpha --criterion quality|fc] --json PATH [--png PATH]`` writes ``grasp``, ``quality``,
``criterion``, ``regions``, ``volume``, ``cells_evaluated`` and ``timing_s`` (with ``optimal``).
With ``--png``: for 2 fingers the grasp-space picture (valid cells, initial grasp, initial ICR
box and optimal box) at PATH and the contour picture at ``<PATH stem>-contour.png``; for more
fingers the contour picture at PATH.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
from pathlib import Path

from .. import defaults
from ..errors import InvalidParameterError
from .args import add_contact_args, add_grasp_args, fraction, json_output, output_path
from .common import atomic_output, load_object, load_wrenches, resolve_grasp, summary_stream, write_json


def add_parser(subparsers) -> None:
    """Register the ``optimal`` subcommand."""
    p = subparsers.add_parser("optimal", help="optimal ICRs of a 2D contour (grasp-space box)")
    p.add_argument("object", help="built-in 2D object (ellipse, polar, circle)")
    add_grasp_args(p)
    add_contact_args(p, layers=False)
    p.add_argument("--alpha", type=fraction, default=defaults.ALPHA,
                   help=f"quality fraction in (0, 1] (default {defaults.ALPHA})")
    p.add_argument("--criterion", choices=defaults.EXTENSION_CRITERIA, default=defaults.GRASP_SPACE_CRITERION,
                   help="cell validity: Q >= alpha*Q0 (quality, default) or Q > 0 (fc)")
    p.add_argument("--json", metavar="PATH", type=json_output, help="write results as JSON ('-' for stdout)")
    p.add_argument("--png", metavar="PATH", type=output_path(".png"), help="write a picture (matplotlib)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``reach-icr optimal``."""
    from ..icr.grasp_space import optimal_icr

    if args.png:
        from ..viz.png import _plt

        _plt()  # matplotlib missing: say so before the work
    obj = load_object(args)
    if obj.dim != 2:
        raise InvalidParameterError(
            f"optimal ICRs are computed on 2D contours only, and '{obj.name}' is 3D; use a contour "
            "(ellipse, polar) or, for a 3D object, reach-icr icr ... --extend certified"
        )
    ws = load_wrenches(args, obj)
    g = resolve_grasp(args, ws)
    res = optimal_icr(ws, g, alpha=args.alpha, criterion=args.criterion)
    out = {"object": ws.obj.name, "n_points": ws.obj.n_points, "mu": ws.mu, "edges": ws.n_edges,
           "contact_model": ws.contact_model}
    out.update(res.to_dict())
    print(
        f"optimal ICRs ({res.criterion}, alpha {res.alpha}): sides {res.sides.tolist()}, "
        f"volume {res.volume}, {res.cells_evaluated} cells evaluated, "
        f"{res.timing_s['optimal'] * 1e3:.1f} ms", file=summary_stream(args.json)
    )
    if args.json:
        write_json(args.json, out)
    if args.png:
        write_pictures(ws, res, args.png)
    return 0


def write_pictures(ws, res, path) -> list[Path]:
    """Pictures of an :class:`~reach_icr.icr.grasp_space.OptimalICR` (see the module docstring)."""
    from ..icr.grasp_space import evaluate_grasp_space
    from ..icr.regions import compute_icr
    from ..viz.png import plot_contour_regions, plot_grasp_space_2f

    path = Path(path)
    initial = compute_icr(ws, res.grasp, alpha=res.alpha).regions
    regions = {"initial": initial, "optimal": res.regions}
    written = []
    if len(res.grasp) == 2:
        strict = res.criterion == "fc"
        _q, valid = evaluate_grasp_space(ws, 2, threshold=res.threshold if not strict else 0.0,
                                        strict=strict)
        with atomic_output(path) as tmp:
            plot_grasp_space_2f(valid, tmp, grasp=res.grasp, boxes=regions,
                                title=f"{ws.obj.name}: grasp space ({res.criterion}), volume {res.volume}")
        written.append(path)
        contour_path = path.with_name(path.stem + "-contour.png")
    else:
        contour_path = path
    with atomic_output(contour_path) as tmp:
        plot_contour_regions(ws.obj.points, tmp, grasp=res.grasp, regions=regions,
                             title=f"{ws.obj.name}: {len(res.grasp)}-finger regions")
    written.append(contour_path)
    return written
