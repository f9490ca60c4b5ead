"""``reach-icr db``: build, query and summarize offline grasp databases.

- ``reach-icr db build --hand HAND[,HAND...] --objects PATH... --out grasps.db [--workers N]
  [--scheduler tcp://host:port] [--retry] [--wait] [--top K] [planner options]``
- ``reach-icr db query grasps.db --object NAME_OR_HASH [--hand HAND] [--top K] [--params HASH]
  --json PATH``: the stored run in the JSON shape of ``reach-icr plan``.
- ``reach-icr db stats grasps.db [--json PATH]``: runs per status and per hand, run-time
  percentiles, failure reasons.

Planner options left out take :func:`reach_icr.planning.planner.plan`'s own defaults; ``--plan-option
KEY=VALUE`` passes any other keyword of ``plan`` (VALUE is read as JSON when it parses, else as a
string).
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import json

from .. import defaults
from .args import (
    EXIT_NOT_FOUND,
    Parser,
    fraction,
    json_output,
    nonneg_float,
    nonneg_int,
    output_path,
    positive_float,
    positive_int,
)
from .common import summary_stream, write_json

_PLAN_FLAGS = (
    # flag, plan() keyword, type, choices, help
    ("--fingers", "fingers", str, None, "comma-separated finger subset (default: all)"),
    ("--object-scale", "object_scale", positive_float, None, "scale applied to every mesh"),
    ("--mu", "mu", nonneg_float, None, "friction coefficient"),
    ("--edges", "edges", positive_int, None, "friction cone edges"),
    ("--layers", "layers", positive_int, None, "friction cone layers"),
    ("--contact", "contact", str, defaults.CONTACT_KINDS, "contact model: point or soft"),
    ("--mu-torsion", "mu_torsion", float, None, "soft contacts: torsional friction [m]"),
    ("--alpha", "alpha", fraction, None, "quality fraction of the regions, in (0, 1]"),
    ("--test", "test", str, defaults.TESTS, "ICR inclusion test"),
    ("--extend", "extend", str, defaults.EXTENSION_METHODS, "extend the regions"),
    ("--top", "top", positive_int, None, "results (palm poses) kept per run"),
    ("--seed", "seed", nonneg_int, None, "planner seed"),
    ("--score", "score", str, defaults.PLAN_SCORES, "pose score"),
)


def add_parser(subparsers) -> None:
    """Register ``db`` with its ``build``, ``query`` and ``stats`` subcommands."""
    p = subparsers.add_parser("db", help="offline grasp databases: build, query, stats")
    dsub = p.add_subparsers(dest="db_command", required=True, parser_class=Parser)

    b = dsub.add_parser("build", help="plan objects x hands into a SQLite grasp database")
    b.add_argument("--hand", required=True, help="hand name(s) or description file(s), comma-separated")
    b.add_argument("--objects", required=True, nargs="+", metavar="PATH",
                   help="mesh files, folders (searched recursively) or text files listing meshes")
    b.add_argument("--out", required=True, metavar="DB", type=output_path(),
                   help="database file (created if missing)")
    b.add_argument("--workers", type=positive_int, default=None, help="local worker processes (default: all cores)")
    b.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask distributed cluster (tcp://host:port); needs reach-icr[dask]")
    b.add_argument("--retry", action="store_true", help="recompute failed runs too")
    b.add_argument("--wait", action="store_true",
                   help="wait for another build of the same file instead of refusing")
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    for flag, _, typ, choices, hlp in _PLAN_FLAGS:
        b.add_argument(flag, type=typ, choices=choices, default=None, help=hlp + " (default: the planner's)")
    b.add_argument("--plan-option", action="append", default=[], metavar="KEY=VALUE",
                   help="any other keyword of reach_icr.planning.planner.plan (repeatable)")
    b.add_argument("--json", metavar="PATH", type=json_output, help="write the build report as JSON ('-' for stdout)")
    b.set_defaults(func=run_build)

    q = dsub.add_parser("query", help="stored results of one object, as reach-icr plan JSON")
    q.add_argument("database", help="database file")
    q.add_argument("--object", required=True, help="object name or content hash (prefix)")
    q.add_argument("--hand", help="hand name (needed when the object has several)")
    q.add_argument("--top", type=positive_int, default=None, help="best K results only")
    q.add_argument("--params", metavar="HASH", help="parameter hash (prefix), when there are several")
    q.add_argument("--json", metavar="PATH", type=json_output, help="write the results as JSON ('-' for stdout)")
    q.set_defaults(func=run_query)

    s = dsub.add_parser("stats", help="runs per status and hand, run-time percentiles")
    s.add_argument("database", help="database file")
    s.add_argument("--json", metavar="PATH", type=json_output, help="write the statistics as JSON ('-' for stdout)")
    s.set_defaults(func=run_stats)

    e = dsub.add_parser("export", help="one record per run and result: JSON Lines, .npz, or a SQL view")
    e.add_argument("database", help="database file")
    e.add_argument("--format", required=True, choices=("jsonl", "npz", "sql"),
                   help="jsonl, npz, or sql (installs the view result_fingers and writes its SQL)")
    e.add_argument("--out", required=True, metavar="PATH", help="output file")
    e.set_defaults(func=run_export)


def plan_options(args) -> dict:
    """``plan()`` keywords from parsed ``db build`` options (only those given)."""
    from ..errors import InvalidParameterError

    out = {kw: getattr(args, kw) for _, kw, _, _, _ in _PLAN_FLAGS if getattr(args, kw) is not None}
    for item in args.plan_option:
        key, sep, value = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or not key:
            raise InvalidParameterError(f"--plan-option must be KEY=VALUE, got '{item}'")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def run_build(args) -> int:
    """Handler of ``reach-icr db build``."""
    from ..database.store import build
    from ..logs import progress_stream

    rep = build(
        args.objects, args.hand, args.out, workers=args.workers, scheduler=args.scheduler,
        retry=args.retry, wait=args.wait, progress=None if args.quiet else progress_stream("reach_icr.db"),
        **plan_options(args),
    )
    where = f"Dask at {rep.scheduler}" if rep.scheduler else f"{rep.workers} local workers"
    say = summary_stream(args.json)
    print(
        f"{rep.path}: {rep.n_jobs} runs, {rep.n_skipped} already stored, {rep.n_done} done, "
        f"{rep.n_failed} failed now, {rep.elapsed_s:.1f} s on {where} "
        f"({rep.runs_per_minute:.1f} runs/min)", file=say,
    )
    for name, hand, why in rep.failures[:10]:
        print(f"  failed: {name} / {hand}: {why}", file=say)
    if len(rep.failures) > 10:
        print(f"  ... and {len(rep.failures) - 10} more (reach-icr db stats {rep.path})", file=say)
    if args.json:
        write_json(args.json, rep.to_dict())
    return 0


def run_query(args) -> int:
    """Handler of ``reach-icr db query``; exits 3 for a stored failed run (like ``plan``)."""
    from ..database.store import open_database

    with open_database(args.database) as db:
        stored = db.query(args.object, hand=args.hand, top=args.top, param_hash=args.params)
    run = stored.run
    if run.status == "done":
        best = stored.results[0] if stored.results else {}
        msg = (f"{run.object.name} / {run.hand.name}: {len(stored.results)} results"
               + (f", best volume {best.get('volume')}, Q0 {best.get('quality', float('nan')):.4g}"
                  if best else ""))
    else:
        msg = f"{run.object.name} / {run.hand.name}: failed: {run.error}"
    print(msg, file=summary_stream(args.json))
    if args.json:
        write_json(args.json, stored.to_dict())
    return 0 if run.status == "done" else EXIT_NOT_FOUND


def run_stats(args) -> int:
    """Handler of ``reach-icr db stats``."""
    from ..database.store import open_database

    with open_database(args.database) as db:
        st = db.stats()
    print(st.format(), file=summary_stream(args.json))
    if args.json:
        write_json(args.json, st.to_dict())
    return 0


def run_export(args) -> int:
    """Handler of ``reach-icr db export``."""
    from ..database.export import VIEW_NAME, export_database

    n = export_database(args.database, args.format, args.out)
    what = f"view {VIEW_NAME} installed ({n} rows)" if args.format == "sql" else f"{n} records"
    print(f"{args.database}: {what}; written to {args.out}")
    return 0
