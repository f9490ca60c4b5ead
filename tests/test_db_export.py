"""``reach-icr db export``: one record per run and result, checked against the database's own reader."""

import json
import sqlite3
import subprocess
import sys

import numpy as np
import pytest

from reach_icr.database.export import VIEW_NAME, export_database, iter_records
from reach_icr.database.store import build, open_database
from reach_icr.errors import DatabaseError, InvalidParameterError

SMALL = {"top": 2, "pose_budget": 3, "directions": 8, "rolls": 2, "grasp_tries": 2, "restarts": 4,
         "surface": "vertices"}  # the files' own vertices: these tests are about the export, kept fast


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    import trimesh

    folder = tmp_path_factory.mktemp("meshes")
    trimesh.creation.cylinder(radius=0.025, height=0.08, sections=24).export(folder / "cyl.stl")
    (folder / "bad.stl").write_bytes(b"garbage, not a mesh")
    return folder


@pytest.fixture(scope="module")
def db(meshes, tmp_path_factory):
    out = tmp_path_factory.mktemp("db") / "grasps.db"
    build([meshes], "allegro", out, workers=1, **SMALL)
    return out


def test_records_match_the_stored_plans(db):
    recs = list(iter_records(db))
    with open_database(db) as g:
        stored = {p.run.object.name: p for p in g.iter_plans(status=None)}
    assert {r["object"] for r in recs} == set(stored) == {"cyl", "bad"}
    for name, sp in stored.items():
        mine = [r for r in recs if r["object"] == name]
        if not sp.results:  # a failed run: one record, rank null
            assert len(mine) == 1 and mine[0]["rank"] is None and mine[0]["status"] == "failed"
            assert mine[0]["error"]
            continue
        assert [r["rank"] for r in mine] == [res["rank"] for res in sp.results]
        for r, res in zip(mine, sp.results):
            assert r["grasp"] == res["grasp"]
            np.testing.assert_allclose(r["palm_pose"]["position"], res["palm_pose"]["position"])
            np.testing.assert_allclose(r["palm_pose"]["quaternion_xyzw"], res["palm_pose"]["quaternion_xyzw"])
            for f, sf in zip(r["fingers"], res["fingers"]):
                assert f["name"] == sf["name"] and f["region"] == sf["region"]
                assert f["region_size"] == len(sf["region"])
                np.testing.assert_allclose(f["initial_configuration"], sf["initial_configuration"])


def test_jsonl_npz_and_the_sql_view_agree(db, tmp_path):
    n = export_database(db, "jsonl", tmp_path / "g.jsonl")
    lines = [json.loads(x) for x in (tmp_path / "g.jsonl").read_text().splitlines()]
    assert len(lines) == n == len(list(iter_records(db)))
    assert export_database(db, "npz", tmp_path / "g.npz") == n
    z = np.load(tmp_path / "g.npz", allow_pickle=False)
    assert list(z["run_id"]) == [r["run_id"] for r in lines]
    assert list(z["rank"]) == [-1 if r["rank"] is None else r["rank"] for r in lines]
    for i, r in enumerate(lines):
        for k, f in enumerate(r["fingers"]):
            a, b = z["region_offsets"][i, k], z["region_offsets"][i, k + 1]
            assert z["region_indices"][a:b].tolist() == f["region"]
            assert z["region_size"][i, k] == f["region_size"]
    export_database(db, "sql", tmp_path / "view.sql")
    assert "CREATE VIEW" in (tmp_path / "view.sql").read_text()
    con = sqlite3.connect(db)
    rows = con.execute(f"SELECT object, rank, finger, region_size FROM {VIEW_NAME} "
                       "WHERE rank IS NOT NULL ORDER BY object, rank, finger").fetchall()
    con.close()
    expected = [(r["object"], r["rank"], k, f["region_size"]) for r in lines if r["rank"] is not None
                for k, f in enumerate(r["fingers"])]
    assert rows == sorted(expected)


def test_bad_input_is_one_clear_error(db, tmp_path):
    with pytest.raises(InvalidParameterError, match="format"):
        export_database(db, "csv", tmp_path / "x")
    with pytest.raises(DatabaseError, match="no grasp database"):
        export_database(tmp_path / "missing.db", "jsonl", tmp_path / "x")
    (tmp_path / "junk.db").write_bytes(b"not sqlite" * 100)
    with pytest.raises(DatabaseError, match="not a reach-icr grasp database"):
        export_database(tmp_path / "junk.db", "jsonl", tmp_path / "x")
    p = subprocess.run([sys.executable, "-m", "reach_icr", "db", "export", str(db), "--format", "jsonl",
                        "--out", str(tmp_path / "cli.jsonl")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "records" in p.stdout, p.stderr


def test_per_finger_tolerance_and_area_are_stored_and_exported(db, meshes, tmp_path):
    """tolerance_mm and area_mm2 reach the JSON Lines, the .npz and the SQL view, equal to a
    recomputation from the object (reloaded here) and the stored regions."""
    from reach_icr.geometry.objects import load_mesh
    from reach_icr.icr.measures import region_area, region_tolerance

    with open_database(db) as g:
        plan_doc = next(p for p in g.iter_plans(status="done") if p.run.object.name == "cyl")
    recs = [r for r in iter_records(db) if r["object"] == "cyl" and r["rank"] is not None]
    assert recs
    obj = load_mesh(meshes / "cyl.stl", name="cyl")  # as the build's worker loads it
    for rec, res in zip(recs, plan_doc.results, strict=True):
        for f, sf in zip(rec["fingers"], res["fingers"]):
            np.testing.assert_allclose(sf["contact_points"], obj.points[f["region"]])  # the same surface
            assert f["tolerance_mm"] == pytest.approx(1e3 * region_tolerance(obj, f["region"], sf["initial_contact"]))
            assert f["area_mm2"] == pytest.approx(1e6 * region_area(obj, f["region"]))
    export_database(db, "npz", tmp_path / "g.npz")
    z = np.load(tmp_path / "g.npz", allow_pickle=False)
    lines = list(iter_records(db))
    for i, r in enumerate(lines):
        for k, f in enumerate(r["fingers"]):
            assert z["tolerance_mm"][i, k] == pytest.approx(f["tolerance_mm"])
            assert z["area_mm2"][i, k] == pytest.approx(f["area_mm2"])
    export_database(db, "sql", tmp_path / "view.sql")
    con = sqlite3.connect(db)
    rows = con.execute(f"SELECT rank, finger, tolerance_mm, area_mm2 FROM {VIEW_NAME} WHERE object = 'cyl' "
                       "AND rank IS NOT NULL ORDER BY rank, finger").fetchall()
    con.close()
    expected = [(r["rank"], k, f["tolerance_mm"], f["area_mm2"]) for r in recs for k, f in enumerate(r["fingers"])]
    assert len(rows) == len(expected) and all(x is not None for row in rows for x in row)
    np.testing.assert_allclose(np.array(rows, float), np.array(expected, float))
