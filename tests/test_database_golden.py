"""Golden database: fixed planner outputs written through the writer give the recorded rows.

``data/db_golden_writes.json`` holds what a real build (cyl, bad, box x allegro, panda_hand,
small settings) handed to the writer; ``data/db_golden_content.json`` the rows of every table
that the writer produced from them before the database module was split. The on-disk schema and
content must not change (a database built by one version is read by the next).
"""

from __future__ import annotations

import json
from pathlib import Path

from reach_icr.database import store as dbm

DATA = Path(__file__).parent / "data"


def _dump(rows: dict) -> dict:
    def cell(v):
        return {"hex": v.hex()} if isinstance(v, bytes) else v

    return {t: [[cell(v) for v in r] for r in rs] for t, rs in rows.items()}


def _replay(target: Path) -> list:
    writes = json.loads((DATA / "db_golden_writes.json").read_text())
    con = dbm._connect(target)
    try:
        dbm._init_schema(con, target)
        writer = dbm._Writer(con, "golden")
        for w in writes:
            writer.write(w["job"], tuple(w["hand_row"]), w["res"])
    finally:
        con.close()
    return writes


def test_writer_gives_the_golden_rows(tmp_path):
    target = tmp_path / "g.db"
    _replay(target)
    got = json.loads(json.dumps(_dump(dbm.content_rows(target))))
    want = json.loads((DATA / "db_golden_content.json").read_text())
    assert got == want


def test_golden_runs_read_back_as_written(tmp_path):
    target = tmp_path / "g.db"
    writes = _replay(target)
    with dbm.open_database(target) as db:
        for w in writes:
            job, res = w["job"], w["res"]
            stored = db.query(job["object_hash"], hand=job["hand_name"])
            assert stored.run.status == res["status"]
            out = res["output"] or {}
            if res["status"] == "done":
                assert stored.results == out["results"]
                assert stored.data["counts"] == out["counts"]
            else:
                assert stored.results == [] and stored.data["reason"] == res["error"]
