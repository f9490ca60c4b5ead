"""Golden outputs of the planner, recorded with fixed seeds (issue 10: the restructure changes no result).

Run ``python3 tests/golden/record.py`` from the repository root to (re)record them; only do so on purpose,
when a change of results is intended and explained. ``tests/test_golden.py`` re-runs each case and compares
it with the stored JSON exactly, except timing fields and keys added since the recording.

Cases:
- ``plan_bottle_allegro.json``: ``reach-icr plan bottle --hand allegro`` (all defaults, seed 0);
- ``plan_bottle_allegro_certified.json``: the same with ``--extend certified``;
- ``database_small.json``: a database built through the planner from two tiny meshes (a cylinder the
  allegro hand grasps and a box), with small search settings, read back run by run.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: CLI arguments of the plan cases (after ``reach-icr plan``).
PLAN_CASES = {
    "plan_bottle_allegro": ["bottle", "--hand", "allegro"],
    "plan_bottle_allegro_certified": ["bottle", "--hand", "allegro", "--extend", "certified"],
}
#: Settings of the database case (on the files' own vertices, as recorded first; the planner's default
#: for mesh files is now the sampled surface, docs/objects.md).
DB_OPTIONS = {"top": 2, "pose_budget": 3, "directions": 8, "rolls": 2, "grasp_tries": 2, "restarts": 4,
              "seed": 0, "surface": "vertices"}
#: Keys whose values are timings (or hold them), never compared.
TIMING_KEYS = frozenset({"timing_s", "duration_s", "started_at", "finished_at", "worker", "timing"})


def plan_case(args: list[str], tmp: Path) -> dict:
    """The JSON written by ``reach-icr plan ARGS --json ... --quiet``."""
    from reach_icr.cli import main

    out = tmp / "plan.json"
    rc = main(["plan", *args, "--json", str(out), "--quiet"])
    if rc != 0:
        raise RuntimeError(f"reach-icr plan {' '.join(args)} exited with {rc}")
    return json.loads(out.read_text())


def write_meshes(folder: Path) -> list[Path]:
    """Two tiny meshes: a cylinder and a box."""
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    cyl = folder / "cyl.stl"
    box = folder / "box.stl"
    trimesh.creation.cylinder(radius=0.025, height=0.08, sections=24).export(cyl)
    trimesh.creation.box(extents=(0.04, 0.05, 0.06)).subdivide().subdivide().export(box)
    return [cyl, box]


def database_case(tmp: Path) -> dict:
    """A small database built through the planner, read back: per run (by object name) its status,
    reason and plan JSON (without the ``database`` entry, whose hashes depend on the recorded parameter set)."""
    from reach_icr.database.store import build, open_database

    paths = write_meshes(tmp / "meshes")
    db = tmp / "grasps.db"
    build(paths, "allegro", db, workers=1, **DB_OPTIONS)
    out = {}
    with open_database(db) as con:
        for stored in con.iter_plans(status=None):
            data = {k: v for k, v in stored.data.items() if k != "database"}
            out[stored.run.object.name] = {"status": stored.run.status, "plan": data}
    return out


def compute(name: str, tmp: Path) -> dict:
    """Re-run one golden case by name, with the compiled kernels (``reach_icr.jit``): the compiled
    fingertip IK rounds differently from its Pinocchio reference (last bits of the joint values),
    and the pre-grasp's damped step amplifies that to ~1e-9, so recording and comparison must take
    the same path whether or not the kernels were ready when the process started."""
    from reach_icr import jit

    jit.warm_up()
    if name in PLAN_CASES:
        return plan_case(PLAN_CASES[name], tmp)
    if name == "database_small":
        return database_case(tmp)
    raise KeyError(name)


CASES = (*PLAN_CASES, "database_small")


def main(names) -> None:
    for name in names or CASES:
        with tempfile.TemporaryDirectory() as tmp:
            data = compute(name, Path(tmp))
        (HERE / f"{name}.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        print(f"recorded {name}")


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parents[1]))
    main(sys.argv[1:])
