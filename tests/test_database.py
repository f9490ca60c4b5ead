"""Grasp database: build, resume after kill -9, corrupt meshes, locking, queries, Dask path.

Every build here runs the real planner (allegro and panda_hand, real Pinocchio/FCL) with small
search settings so that the whole module stays around a minute on 2 cores.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from reach_icr.database import store as dbm
from reach_icr.database.store import (
    DatabaseBusyError,
    NotInDatabaseError,
    build,
    collect_mesh_paths,
    content_rows,
    open_database,
)
from reach_icr.errors import InvalidParameterError, MeshLoadError

ROOT = Path(__file__).resolve().parents[1]
HANDS = "allegro,panda_hand"
#: small search settings; check_size off because of panda_hand (see the report)
#: Small search settings on the files' own vertices: these tests are about the database, kept fast (the
#: planner's default surface for mesh files, the sampled one, is tested in test_plan_surface.py).
SMALL = {"top": 2, "pose_budget": 3, "directions": 8, "rolls": 2, "grasp_tries": 2, "restarts": 4,
         "check_size": False, "surface": "vertices"}
SMALL_CLI = ["--top", "2"] + [
    a for k, v in SMALL.items() if k != "top" for a in ("--plan-option", f"{k}={json.dumps(v)}")
]


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "reach_icr", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, **kw)


def _write_meshes(folder: Path) -> Path:
    """Two real meshes (one the planner grasps, one it cannot) and three corrupt files."""
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    trimesh.creation.cylinder(radius=0.025, height=0.08, sections=24).export(folder / "cyl.stl")
    box = trimesh.creation.box(extents=(0.04, 0.05, 0.06)).subdivide().subdivide()
    box.export(folder / "box.stl")
    (folder / "bad.stl").write_bytes(b"garbage\x00\x01\x02 not a mesh")
    (folder / "empty.obj").write_bytes(b"")
    (folder / "sub").mkdir(exist_ok=True)
    (folder / "sub" / "trunc.stl").write_bytes((folder / "cyl.stl").read_bytes()[:300])
    (folder / "README.txt").write_text("not a mesh, skipped when the folder is searched\n")
    return folder


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    return _write_meshes(tmp_path_factory.mktemp("meshes"))


@pytest.fixture(scope="module")
def built(meshes, tmp_path_factory):
    """A database built once on the local pool (2 workers), and its report."""
    out = tmp_path_factory.mktemp("db") / "grasps.db"
    rep = build([meshes], HANDS, out, workers=2, **SMALL)
    return out, rep


def _check_consistent(path: Path) -> int:
    """Integrity, and every run complete: its results and one region row per finger."""
    con = sqlite3.connect(path)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert con.execute("PRAGMA foreign_key_check").fetchall() == []
        for run_id, n_results, status in con.execute("SELECT run_id, n_results, status FROM runs"):
            n = con.execute("SELECT COUNT(*) FROM results WHERE run_id = ?", (run_id,)).fetchone()[0]
            assert n == n_results
            assert (n > 0) == (status == "done")
            for (rank,) in con.execute("SELECT rank FROM results WHERE run_id = ?", (run_id,)):
                nf = con.execute("SELECT COUNT(*) FROM regions WHERE run_id = ? AND rank = ?",
                                 (run_id, rank)).fetchone()[0]
                assert nf >= 2
        return con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    finally:
        con.close()


# ---------------------------------------------------------------------------------------------
def test_collect_paths_folders_lists_and_missing(meshes, tmp_path):
    found = collect_mesh_paths([meshes])
    assert sorted(p.name for p in found) == ["bad.stl", "box.stl", "cyl.stl", "empty.obj", "trunc.stl"]
    lst = tmp_path / "list.txt"
    lst.write_text(f"# meshes\n{meshes / 'cyl.stl'}\n\n{meshes / 'box.stl'}  # a comment\n")
    rel = tmp_path / "rel.lst"
    os.symlink(meshes, tmp_path / "m")
    rel.write_text("m/cyl.stl\nm/sub/trunc.stl\n")
    got = collect_mesh_paths([lst, meshes / "cyl.stl", rel])  # cyl given twice: kept once
    assert [p.name for p in got] == ["cyl.stl", "box.stl", "trunc.stl"]
    with pytest.raises(MeshLoadError, match=r"no-such\.stl"):
        collect_mesh_paths([meshes, tmp_path / "no-such.stl"])


def test_build_records_every_run_with_reasons(built, meshes):
    out, rep = built
    assert rep.n_jobs == 10 and rep.n_skipped == 0 and rep.n_done + rep.n_failed == 10
    assert _check_consistent(out) == 10
    with open_database(out) as db:
        runs = {(r.object.name, r.hand.name): r for r in db.runs()}
        assert len(runs) == 10
        # the grasped object: done with results; the corrupt meshes: failed with their reason
        assert runs["cyl", "allegro"].status == "done" and runs["cyl", "allegro"].n_results >= 1
        for name in ("bad", "empty", "trunc"):
            for hand in ("allegro", "panda_hand"):
                r = runs[name, hand]
                assert r.status == "failed" and r.n_results == 0
                assert r.error.startswith("MeshLoadError"), r.error
                assert r.object.n_points is None
        assert str(meshes / "empty.obj") in runs["empty", "allegro"].error  # not a worker temp path
        # the planner's "nothing found" is a failed run with the planner's reason
        for key, run in runs.items():
            if run.status == "failed" and key[0] in ("cyl", "box"):
                assert run.error and not run.error.startswith("internal error")
        objs = {o.name: o for o in db.objects()}
        import hashlib

        for name in ("cyl", "box"):
            path = meshes / f"{name}.stl"
            assert objs[name].object_hash == hashlib.sha256(path.read_bytes()).hexdigest()
            from reach_icr.geometry.objects import load_mesh

            assert objs[name].n_points == load_mesh(path).n_points  # the surface of SMALL: the vertices
        params = runs["cyl", "allegro"].parameters
        assert params["pose_budget"] == 3 and params["top"] == 2 and params["mu"] > 0
        assert "progress" not in params and "cache_dir" not in params


def test_query_matches_a_direct_plan_call(built, meshes, tmp_path):
    """The stored run, queried back, is the planner's own JSON (timings aside)."""
    from reach_icr.planning.planner import PlanResult, plan

    out, _ = built
    direct = json.loads(json.dumps(plan(str(meshes / "cyl.stl"), "allegro", **SMALL).to_dict()))
    assert direct["results"], "the test object must be graspable with these settings"
    res = _cli("db", "query", out, "--object", "cyl", "--hand", "allegro", "--json", tmp_path / "q.json")
    assert res.returncode == 0, res.stderr
    q = json.loads((tmp_path / "q.json").read_text())
    assert q.pop("database")["status"] == "done"
    for d in (direct, q):
        d.pop("timing_s")
    assert q == direct
    # Python API: same data; a PlanResult rebuilds from it; top-K keeps the best ranks
    with open_database(out) as db:
        stored = db.query("cyl", hand="allegro")
        assert {k: v for k, v in stored.data.items() if k != "timing_s"} == direct
        pr = stored.to_plan_result()
        assert isinstance(pr, PlanResult) and len(pr.results) == len(direct["results"])
        np.testing.assert_array_equal(pr.best.fingers[0].region, direct["results"][0]["fingers"][0]["region"])
        top1 = db.query(stored.run.object.object_hash[:10], hand="allegro", top=1)
        assert top1.results == direct["results"][:1]
        plans = list(db.iter_plans(hand="allegro"))
        done = sorted(r.object.name for r in db.runs() if r.hand.name == "allegro" and r.status == "done")
        assert sorted(p.run.object.name for p in plans) == done and "cyl" in done  # the real meshes only
        assert len(list(db.iter_plans(status=None))) == 10


def test_region_blobs_are_plain_numpy_buffers(built):
    out, _ = built
    con = sqlite3.connect(out)
    rows = con.execute(
        "SELECT g.run_id, g.rank, g.finger, g.indices, g.indices_dtype, g.indices_shape, "
        "g.configurations, g.configurations_dtype, g.configurations_shape, g.joint_names "
        "FROM regions g JOIN runs r ON g.run_id = r.run_id JOIN hands h ON r.hand_key = h.hand_key "
        "JOIN objects o ON r.object_hash = o.object_hash "
        "WHERE h.name = 'allegro' AND o.name = 'cyl'").fetchall()  # compared with the allegro run below
    con.close()
    assert rows
    with open_database(out) as db:
        data = db.query("cyl", hand="allegro").data
    for _, rank, finger, ib, idt, ish, cb, cdt, csh, jn in rows:
        assert not ib.startswith(b"\x80")  # no pickle header
        ind = np.frombuffer(ib, dtype=idt).reshape(json.loads(ish))
        conf = np.frombuffer(cb, dtype=cdt).reshape(json.loads(csh))
        f = data["results"][rank - 1]["fingers"][finger]
        assert ind.tolist() == f["region"] and conf.tolist() == f["configurations"]
        assert conf.shape == (len(f["region"]), len(json.loads(jn)))
        assert idt in ("<u2", "<u4", "<i8") and cdt == "<f8"


def test_rerun_skips_and_retry_recomputes_failed(built, tmp_path):
    out, first = built
    copy = tmp_path / "copy.db"
    src = sqlite3.connect(out)
    dst = sqlite3.connect(copy)
    src.backup(dst)
    src.close()
    dst.close()
    before = content_rows(copy)
    again = build([Path(p) for p in _meshes_of(out)], HANDS, copy, workers=2, **SMALL)
    assert again.n_skipped == 10 and again.n_done == again.n_failed == 0
    retried = build([Path(p) for p in _meshes_of(out)], HANDS, copy, workers=2, retry=True, **SMALL)
    assert retried.n_skipped == first.n_done and retried.n_failed == first.n_failed
    assert content_rows(copy) == before  # seeded: the same failures, the same reasons


def _meshes_of(db_path: Path) -> list[str]:
    con = sqlite3.connect(db_path)
    try:
        return [r[0] for r in con.execute("SELECT path FROM objects ORDER BY path")]
    finally:
        con.close()


def test_kill_minus_9_then_rerun_gives_the_same_content(built, meshes, tmp_path):
    out, _ = built
    target = tmp_path / "killed.db"
    cmd = [sys.executable, "-m", "reach_icr", "db", "build", "--hand", HANDS, "--objects", str(meshes),
           "--out", str(target), "--workers", "1", "--quiet", *SMALL_CLI]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    n = 0
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            if target.exists():
                try:
                    con = sqlite3.connect(f"file:{target}?mode=ro", uri=True, timeout=5)
                    n = con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
                    con.close()
                except sqlite3.OperationalError:
                    n = 0
            if n >= 3:
                break
            time.sleep(0.02)
    finally:
        os.kill(proc.pid, signal.SIGKILL)  # the writer, mid-run
        proc.wait()
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # its orphaned pool workers
        except ProcessLookupError:
            pass
    assert 3 <= n < 10, f"the build was not killed mid-run ({n} runs written)"
    assert 3 <= _check_consistent(target) < 10
    res = _cli("db", "build", "--hand", HANDS, "--objects", meshes, "--out", target, "--workers", "2",
               "--quiet", *SMALL_CLI)
    assert res.returncode == 0, res.stderr
    assert "already stored" in res.stdout
    assert content_rows(target) == content_rows(out)


_WRITER_SCRIPT = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from reach_icr.database import store as dbm
    src, dst, n = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3])
    with dbm.open_database(src) as db:
        stored = db.query("cyl", hand="allegro")
        con0 = db._con
        hand_row = con0.execute("SELECT * FROM hands WHERE name = 'allegro'").fetchone()
    con = dbm._connect(dst)
    dbm._init_schema(con, dst)
    have = {r[0] for r in con.execute("SELECT run_id FROM runs")}
    w = dbm._Writer(con, "test")
    print("ready", flush=True)
    for i in range(n):
        obj = dbm._sha256_text(f"object {i}")
        run_id = dbm._sha256_text(f"{obj}:{hand_row[0]}:p")
        if run_id in have:
            continue
        job = {"run_id": run_id, "object_hash": obj, "name": f"o{i}", "path": f"o{i}.stl",
               "hand_key": hand_row[0], "hand_name": "allegro", "param_hash": "p",
               "parameters_json": "{}"}
        res = {"status": "done", "output": stored.data, "n_points": 10}
        w.write(job, hand_row, res)
""")


def test_writer_killed_at_random_moments_never_half_writes(built, tmp_path):
    """kill -9 of the writer at arbitrary instants: each run is all there or not at all."""
    out, _ = built
    script = tmp_path / "writer.py"
    script.write_text(_WRITER_SCRIPT)
    target, reference = tmp_path / "killed.db", tmp_path / "reference.db"
    n = 1500
    rng = np.random.default_rng(7)
    counts = []
    for _ in range(6):
        p = subprocess.Popen([sys.executable, str(script), str(out), str(target), str(n)], cwd=ROOT,
                             stdout=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == "ready"
        time.sleep(float(rng.uniform(0.005, 0.1)))
        p.kill()
        p.wait()
        p.stdout.close()
        counts.append(_check_consistent(target))
    assert counts == sorted(counts) and counts[-1] < n  # progress, and really interrupted
    for path in (target, reference):  # finish the killed one; write the reference in one go
        subprocess.run([sys.executable, str(script), str(out), str(path), str(n)], cwd=ROOT,
                       check=True, capture_output=True)
    assert _check_consistent(target) == n
    assert content_rows(target) == content_rows(reference)


class _Stream:
    """A progress stream that sets an event when a line containing ``needle`` is written."""

    def __init__(self, needle: str):
        import threading

        self.needle, self.seen, self.text = needle, threading.Event(), ""

    def write(self, text):
        self.text += text
        if self.needle in self.text:
            self.seen.set()

    def flush(self):
        pass


def test_second_build_of_the_same_file_refuses_or_waits(meshes, tmp_path):
    """Event-driven: the holder keeps the lock until told to release it, whatever the load."""
    import threading

    target = tmp_path / "locked.db"
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys
            from pathlib import Path
            from reach_icr.database.store import _BuildLock
            with _BuildLock(Path({str(target)!r}), wait=False):
                print("locked", flush=True)
                sys.stdin.readline()  # hold the lock until the test says so
            print("released", flush=True)
        """)], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        res = _cli("db", "build", "--hand", "panda_hand", "--objects", meshes / "bad.stl",
                   "--out", target, *SMALL_CLI)
        assert res.returncode == 2
        assert res.stderr.count("\n") == 1 and "being written by another build" in res.stderr
        assert "--wait" in res.stderr
        with pytest.raises(DatabaseBusyError):
            build([meshes / "bad.stl"], "panda_hand", target, workers=1, **SMALL)
        stream = _Stream("waiting for the build holding")
        released = threading.Event()
        outcome = {}

        def queued():
            outcome["report"] = build([meshes / "bad.stl"], "panda_hand", target, workers=1, wait=True,
                                      progress=stream, **SMALL)
            outcome["after_release"] = released.is_set()

        t = threading.Thread(target=queued)
        t.start()
        assert stream.seen.wait(timeout=300), stream.text  # it queued behind the holder
        assert "report" not in outcome
        released.set()
        holder.stdin.write("go\n")
        holder.stdin.flush()
        assert holder.stdout.readline().strip() == "released"
        t.join(timeout=300)
        assert not t.is_alive()
        assert outcome["after_release"] and outcome["report"].n_failed == 1
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
        holder.stdin.close()
    assert _check_consistent(target) == 1


def test_two_simultaneous_builds_never_corrupt(built, meshes, tmp_path):
    out, _ = built
    target = tmp_path / "race.db"
    cmd = [sys.executable, "-m", "reach_icr", "db", "build", "--hand", HANDS, "--objects", str(meshes),
           "--out", str(target), "--workers", "1", "--quiet", *SMALL_CLI]
    a = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    b = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ra, rb = a.communicate(timeout=300), b.communicate(timeout=300)
    codes = sorted([a.returncode, b.returncode])
    assert codes in ([0, 0], [0, 2]), (ra, rb)
    if codes == [0, 2]:
        loser = ra if a.returncode == 2 else rb
        assert "being written by another build" in loser[1]
    assert content_rows(target) == content_rows(out)


def test_stats_counts_and_percentiles(built):
    out, _ = built
    con = sqlite3.connect(out)
    rows = con.execute("SELECT h.name, r.status, r.duration_s FROM runs r JOIN hands h "
                       "USING (hand_key)").fetchall()
    con.close()
    with open_database(out) as db:
        st = db.stats()
    assert st.n_objects == 5 and st.n_hands == 2
    assert sum(st.by_status.values()) == 10
    for hand in ("allegro", "panda_hand"):
        for status in ("done", "failed"):
            n = sum(1 for h, s, _ in rows if h == hand and s == status)
            assert st.by_hand.get(hand, {}).get(status, 0) == n
    d = np.array([r[2] for r in rows])
    assert st.duration_percentiles_s["p50"] == pytest.approx(np.median(d))
    assert st.duration_percentiles_s["max"] == pytest.approx(d.max())
    res = _cli("db", "stats", out)
    assert res.returncode == 0 and "runs by status" in res.stdout and "allegro" in res.stdout


def test_query_errors_are_clear(built, tmp_path):
    out, _ = built
    with open_database(out) as db:
        with pytest.raises(NotInDatabaseError, match="no object 'mug'"):
            db.query("mug")
        with pytest.raises(NotInDatabaseError, match="2 hands"):
            db.query("cyl")
        with pytest.raises(NotInDatabaseError, match="no run with hand 'planar3'"):
            db.query("cyl", hand="planar3")
        failed = db.query("bad", hand="allegro")
        assert failed.results == [] and failed.data["reason"].startswith("MeshLoadError")
    res = _cli("db", "query", out, "--object", "bad", "--hand", "allegro", "--json", tmp_path / "f.json")
    assert res.returncode == 3  # like `reach-icr plan` with no grasp
    assert json.loads((tmp_path / "f.json").read_text())["results"] == []
    res = _cli("db", "query", out, "--object", "mug", "--json", "-")
    assert res.returncode == 2 and res.stderr.startswith("reach-icr: error: no object 'mug'")
    not_db = tmp_path / "x.db"
    not_db.write_text("not sqlite")
    res = _cli("db", "stats", not_db)
    assert res.returncode == 2 and res.stderr.count("\n") == 1
    with pytest.raises(InvalidParameterError, match="unknown planner option"):
        build([tmp_path], "allegro", tmp_path / "y.db", bogus=1)
    # settings every run would fail on are refused before anything starts
    res = _cli("db", "build", "--hand", "allegro", "--objects", tmp_path, "--out", tmp_path / "z.db",
               "--score", "bogus")
    assert res.returncode == 2 and "--score" in res.stderr and "'bogus'" in res.stderr
    assert not (tmp_path / "z.db").exists()
    res = _cli("db", "build", "--hand", "allegro", "--objects", tmp_path, "--out", tmp_path / "z.db",
               "--plan-option", 'score="bogus"')
    assert res.returncode == 2 and "unknown score 'bogus'" in res.stderr
    assert not (tmp_path / "z.db").exists()


def test_dask_cluster_gives_the_same_database(built, meshes, tmp_path):
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    out, _ = built
    target = tmp_path / "dask.db"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        res = _cli("db", "build", "--hand", HANDS, "--objects", meshes, "--out", target,
                   "--scheduler", cluster.scheduler_address, "--quiet", *SMALL_CLI)
    assert res.returncode == 0, res.stderr
    assert "Dask at" in res.stdout
    assert _check_consistent(target) == 10
    assert content_rows(target) == content_rows(out)
    with_timing = content_rows(target, timing=True)["runs"]
    assert all(r[-1] and r[-1] != "None" for r in with_timing)  # worker recorded


def test_missing_dask_is_a_clear_error(meshes, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    from reach_icr.errors import MissingDependencyError

    with pytest.raises(MissingDependencyError, match=r"reach-icr\[dask\]"):
        build([meshes / "bad.stl"], "panda_hand", tmp_path / "d.db", scheduler="tcp://127.0.0.1:1",
              **SMALL)


def test_module_has_no_pickle():
    for path in Path(dbm.__file__).parent.glob("*.py"):
        src = path.read_text()
        assert "import pickle" not in src and "pickle.loads" not in src, path


def test_benchmark_shapes_are_varied_and_loadable(tmp_path):
    from reach_icr.bench.db import KINDS, generate_shapes
    from reach_icr.geometry.objects import load_mesh

    paths = generate_shapes(tmp_path, 21, seed=3)
    assert len(paths) == 21 and {p.name.split("-", 1)[1].split(".")[0] for p in paths} == set(KINDS)
    models = [load_mesh(p) for p in paths]
    assert all(m.n_points >= 20 for m in models)
    sizes = [float(np.ptp(m.points, axis=0).max()) for m in models]
    assert 0.02 < min(sizes) and max(sizes) < 0.12  # hand-sized [m]
    assert len({round(s, 7) for s in sizes}) == 21  # no two alike
