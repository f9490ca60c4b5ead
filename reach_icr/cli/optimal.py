"""``reach-icr optimal``: optimal ICRs of a 2D contour (largest valid grasp-space box).

``reach-icr optimal OBJECT (--grasp I,J | --random-grasp --fingers P --seed S) [--mu --edges
--alpha --criterion quality|fc] --json PATH [--png PATH]`` writes ``grasp``, ``quality``,
``criterion``, ``regions``, ``volume``, ``cells_evaluated`` and ``timing_s`` (with ``optimal``).
With ``--png``: for 2 fingers the grasp-space picture (valid cells, initial grasp, initial ICR
box and optimal box) at PATH and the contour picture at ``<PATH stem>-contour.png``; for more
fingers the contour picture at PATH.
"""

from __future__ import annotations

from pathlib import Path

from .. import defaults


def add_parser(subparsers) -> None:
    """Register the ``optimal`` subcommand."""
    from .main import add_contact_args, add_grasp_args

    p = subparsers.add_parser("optimal", help="optimal ICRs of a 2D contour (grasp-space box)")
    p.add_argument("object", help="built-in 2D object (ellipse, polar, circle)")
    add_grasp_args(p)
    add_contact_args(p, layers=False)
    p.add_argument("--alpha", type=float, default=defaults.ALPHA,
                   help=f"quality fraction (default {defaults.ALPHA})")
    p.add_argument("--criterion", choices=defaults.EXTENSION_CRITERIA, default=defaults.GRASP_SPACE_CRITERION,
                   help="cell validity: Q >= alpha*Q0 (quality, default) or Q > 0 (fc)")
    p.add_argument("--json", metavar="PATH", help="write results as JSON")
    p.add_argument("--png", metavar="PATH", help="write a picture (matplotlib)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``reach-icr optimal``."""
    from ..icr.grasp_space import optimal_icr
    from .main import load_wrenches, resolve_grasp, write_json

    ws = load_wrenches(args)
    g = resolve_grasp(args, ws)
    res = optimal_icr(ws, g, alpha=args.alpha, criterion=args.criterion)
    out = {"object": ws.obj.name, "n_points": ws.obj.n_points, "mu": ws.mu, "edges": ws.n_edges,
           "contact_model": ws.contact_model}
    out.update(res.to_dict())
    print(
        f"optimal ICRs ({res.criterion}, alpha {res.alpha}): sides {res.sides.tolist()}, "
        f"volume {res.volume}, {res.cells_evaluated} cells evaluated, "
        f"{res.timing_s['optimal'] * 1e3:.1f} ms"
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
        written.append(plot_grasp_space_2f(
            valid, path, grasp=res.grasp, boxes=regions,
            title=f"{ws.obj.name}: grasp space ({res.criterion}), volume {res.volume}",
        ))
        contour_path = path.with_name(path.stem + "-contour.png")
    else:
        contour_path = path
    written.append(plot_contour_regions(
        ws.obj.points, contour_path, grasp=res.grasp, regions=regions,
        title=f"{ws.obj.name}: {len(res.grasp)}-finger regions",
    ))
    return written
