"""``reach-icr bench db``: grasp-database build throughput and the single writer's limit.

Generates ``--count`` (default 24, at least 20) varied shapes (boxes, cylinders, capsules,
spheres, ellipsoids, cones, prisms; 3-7 cm, STL/OBJ/PLY), builds a database of them with 1 and
with 2 local workers (fresh files, warm workspace cache), and reports objects per minute of each
and the scaling ratio. Both databases must hold the same content. Then it replays the stored runs
through the writer alone, into a fresh file, to measure its transactions per second: the ceiling
of any cluster feeding one writer. A control (the same object planned by plain ``plan()`` calls in
1 and in 2 independent processes, no database code) tells how much parallelism the machine
offered at the time: on a shared machine the scaling ratio can be no better than it.
"""

from __future__ import annotations

# Handlers import the library where they run (lazy imports, kept on purpose): `reach-icr --help` and the
# other verbs never load pinocchio, fcl, numba, trimesh or matplotlib.
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def add_parser(subparsers) -> None:
    from ..cli.args import add_output_args, int_list, nonneg_int, positive_int

    p = subparsers.add_parser("db", help="grasp-database build: objects/min with 1 and 2 workers, "
                                         "writer transactions/s")
    p.add_argument("--count", type=positive_int, default=24, help="generated objects (default 24)")
    p.add_argument("--hand", default="allegro", help="hand (default allegro)")
    p.add_argument("--workers", type=int_list(1), default=(1, 2), help="worker counts to compare (default 1,2)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of the shape generator")
    p.add_argument("--writer-runs", type=positive_int, default=2000, help="transactions in the writer test")
    p.add_argument("--keep", metavar="DIR", help="keep the meshes and databases in DIR")
    add_output_args(p)
    p.set_defaults(func=run)


def generate_shapes(folder: Path, count: int = 24, seed: int = 0) -> list[Path]:
    """Write ``count`` varied, hand-sized meshes into ``folder``; returns their paths."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    suffixes = (".stl", ".obj", ".ply")
    paths = []
    for i in range(count):
        kind = KINDS[i % len(KINDS)]
        size = float(rng.uniform(0.04, 0.07))  # [m]
        mesh = _shape(kind, size, rng)
        path = folder / f"{i:03d}-{kind}{suffixes[i % len(suffixes)]}"
        mesh.export(path)
        paths.append(path)
    return paths


KINDS = ("box", "cylinder", "capsule", "sphere", "ellipsoid", "cone", "prism")


def _shape(kind: str, s: float, rng):
    """One mesh of the given kind and overall size ``s`` [m], proportions drawn from ``rng``."""
    import trimesh

    u = rng.uniform
    if kind == "box":
        return trimesh.creation.box(extents=s * u(0.6, 1.0, 3)).subdivide().subdivide()
    if kind == "cylinder":
        m = trimesh.creation.cylinder(radius=s * u(0.3, 0.45), height=s * u(1.0, 1.6),
                                      sections=int(rng.integers(16, 33)))
        return m.subdivide()
    if kind == "capsule":
        return trimesh.creation.capsule(height=s * u(0.6, 1.2), radius=s * u(0.25, 0.4), count=[16, 16])
    if kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=s * u(0.35, 0.5))
    if kind == "ellipsoid":
        return _ellipsoid(s * u(0.3, 0.6, 3))
    if kind == "cone":
        return trimesh.creation.cone(radius=s * u(0.35, 0.5), height=s * u(0.8, 1.4), sections=24).subdivide()
    return _prism(int(rng.integers(3, 8)), s * u(0.35, 0.5), s * u(0.8, 1.4))


def _ellipsoid(radii):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=2)
    m.vertices = m.vertices * np.asarray(radii)
    return m


def _prism(n: int, radius: float, height: float):
    """A regular ``n``-gon prism, ``0 <= z <= height`` (a trimesh cylinder with ``n`` sections: no
    polygon library needed)."""
    import trimesh

    m = trimesh.creation.cylinder(radius=radius, height=height, sections=n)
    m.apply_translation([0.0, 0.0, height / 2])
    return m.subdivide().subdivide()


def _busy(path: Path) -> tuple[float, float]:
    """Mean run time on a worker [s], and the mean number of workers busy over the build."""
    import sqlite3

    con = sqlite3.connect(path)
    try:
        d = [r[0] for r in con.execute("SELECT duration_s FROM runs")]
        t0, t1 = con.execute("SELECT MIN(started_at), MAX(finished_at) FROM runs").fetchone()
    finally:
        con.close()
    return float(np.mean(d)), float(sum(d) / (t1 - t0)) if t1 > t0 else 0.0


def _plan_wall(args) -> float:
    """Wall time of one plain planner call (no database code) [s]."""
    from ..geometry.objects import load_mesh
    from ..planning.planner import plan

    path, hand = args
    t0 = time.perf_counter()
    plan(load_mesh(path), hand)
    return time.perf_counter() - t0


def machine_parallelism(path: Path, hand: str, workers: int = 2) -> float:
    """Control without reach-icr's database code: how many times one process's throughput
    ``workers`` independent processes planning the same object get here (``workers`` with that
    many free cores; less on a shared or memory-bound machine)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    job = (str(path), hand)
    with ctx.Pool(workers) as pool:
        pool.map(_plan_wall, [job] * workers, chunksize=1)  # imports, hand, workspace in each
        t1 = pool.map(_plan_wall, [job])[0]
        tw = max(pool.map(_plan_wall, [job] * workers, chunksize=1))
    return workers * t1 / tw


def writer_throughput(source_db: Path, target: Path, n: int) -> dict:
    """Replay the stored done runs of ``source_db`` ``n`` times into ``target`` through the
    single writer, under fresh run ids; transactions per second and bytes per run."""
    from .. import database as dbm

    with dbm.open_database(source_db) as db:
        stored = list(db.iter_plans())
        hand_rows = {r[0]: r for r in db._con.execute("SELECT * FROM hands")}
    if not stored:
        return {}
    con = dbm._connect(target)
    dbm._init_schema(con, target)
    w = dbm._Writer(con, "bench")
    t0 = time.perf_counter()
    for i in range(n):
        s = stored[i % len(stored)]
        obj = dbm._sha256_text(f"bench object {i}")
        run_id = dbm._sha256_text(f"{obj}:{s.run.hand.hand_key}:{s.run.param_hash}")
        job = {"run_id": run_id, "object_hash": obj, "name": f"o{i}", "path": f"o{i}.stl",
               "hand_key": s.run.hand.hand_key, "hand_name": s.run.hand.name,
               "param_hash": s.run.param_hash, "parameters_json": dbm._dumps(s.run.parameters)}
        w.write(job, hand_rows[s.run.hand.hand_key], {"status": "done", "output": s.data, "n_points": 1})
    el = time.perf_counter() - t0
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.close()
    size = target.stat().st_size
    mean_results = float(np.mean([len(s.results) for s in stored]))
    mean_points = float(np.mean([sum(len(f["region"]) for f in r["fingers"]) for s in stored for r in s.results]))
    return {"transactions": n, "seconds": el, "transactions_per_s": n / el, "bytes_per_run": size / n,
            "mean_results_per_run": mean_results, "mean_region_points_per_result": mean_points}


def bench_db(count=24, hand="allegro", workers=(1, 2), seed=0, writer_runs=2000, keep=None,
             progress=sys.stderr) -> dict:
    """Run the benchmark (see the module docstring); returns the figures."""
    from ..database.store import build, content_rows
    from ..errors import InvalidParameterError

    if count < 20:
        raise InvalidParameterError(f"--count must be >= 20 (the benchmark's minimum), got {count}")
    with tempfile.TemporaryDirectory(prefix="reach-icr-bench-db-") as tmp:
        base = Path(keep) if keep else Path(tmp)
        base.mkdir(parents=True, exist_ok=True)
        paths = generate_shapes(base / "meshes", count, seed)
        # warm the workspace cache (and the OS file cache) with one object
        build([paths[0]], hand, base / "warmup.db", workers=1)
        rows = []
        dbs = {}
        for w in workers:
            out = base / f"grasps-{w}w.db"
            for suffix in ("", "-wal", "-shm"):
                Path(str(out) + suffix).unlink(missing_ok=True)
            rep = build(paths, hand, out, workers=w, progress=progress)
            dbs[w] = out
            busy = _busy(out)
            rows.append({"workers": w, "objects": len(paths), "seconds": rep.elapsed_s,
                         "objects_per_minute": len(paths) / rep.elapsed_s * 60,
                         "done": rep.n_done, "failed": rep.n_failed,
                         "mean_run_s": busy[0], "busy_workers": busy[1]})
        capacity = machine_parallelism(paths[1], hand, max(workers))
        same = len({repr(content_rows(p)) for p in dbs.values()}) == 1
        base_rate = rows[0]["objects_per_minute"]
        for r in rows:
            r["ratio"] = r["objects_per_minute"] / base_rate
        wt = writer_throughput(dbs[workers[-1]], base / "writer.db", writer_runs)
        return {"hand": hand, "count": count, "rows": rows, "identical_content": same, "writer": wt,
                "machine_parallelism": capacity}


def format_result(res: dict) -> str:
    out = [f"grasp database build, hand {res['hand']}, {res['count']} generated objects",
           "| workers | seconds | objects/min | ratio | done | failed | mean run [s] | busy workers |",
           "|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        out.append(f"| {r['workers']} | {r['seconds']:.1f} | {r['objects_per_minute']:.1f} | "
                   f"{r['ratio']:.2f} | {r['done']} | {r['failed']} | {r['mean_run_s']:.2f} | "
                   f"{r['busy_workers']:.2f} |")
    out.append("(busy workers: summed run times / build wall time; a mean run time that grows with "
               "the worker count means the cores are shared with other work)")
    w_max = max(r["workers"] for r in res["rows"])
    out.append(f"control (plain plan() calls, no database code): {w_max} independent processes get "
               f"{res['machine_parallelism']:.2f}x one process's throughput on this machine now")
    out.append(f"databases identical across worker counts (timings aside): {res['identical_content']}")
    w = res["writer"]
    if w:
        out.append(
            f"single writer: {w['transactions_per_s']:.0f} transactions/s ({w['transactions']} runs, "
            f"{w['mean_results_per_run']:.1f} results/run, {w['mean_region_points_per_result']:.0f} region "
            f"points/result, {w['bytes_per_run'] / 1024:.1f} KiB/run on disk)"
        )
    return "\n".join(out)


def run(args) -> int:
    """Handler of ``reach-icr bench db``."""
    from ..cli.common import write_outputs

    workers = tuple(args.workers)
    res = bench_db(args.count, args.hand, workers, args.seed, args.writer_runs, args.keep)
    print(format_result(res))
    write_outputs(args, res)
    return 0
