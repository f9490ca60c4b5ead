"""Process hygiene of ``db build``: SIGKILL, SIGTERM and SIGINT of a real 2-worker build.

Each case starts ``reach-icr db build --workers 2`` in its own session, waits (bounded polling
of the database, no fixed sleeps) until at least one run is stored and both workers exist, sends
the signal, and then counts the session's live processes until none is left (bounded). SIGTERM
and SIGINT must also store the finished runs, exit with 128 + the signal number and one line on
stderr (the resume after a kill is tested in ``test_database``).
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"pose_budget": 2, "directions": 6, "rolls": 2, "grasp_tries": 2, "restarts": 3, "check_size": False}
SMALL_CLI = ["--top", "1"] + [a for k, v in SMALL.items() for a in ("--plan-option", f"{k}={json.dumps(v)}")]

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc to count processes")


def _session_processes(sid: int) -> list[int]:
    """Live (not zombie) processes of session ``sid``, from /proc."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        state, session = fields[0], int(fields[3])
        if session == sid and state not in ("Z", "X"):
            out.append(int(d.name))
    return out


def _until(cond, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.05)  # polling interval of a bounded wait, not a timing assumption
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _runs(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            return con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    import trimesh

    folder = tmp_path_factory.mktemp("hyg-meshes")
    for i in range(6):
        trimesh.creation.cylinder(radius=0.02 + 0.002 * i, height=0.08, sections=20).export(folder / f"c{i}.stl")
    return folder


def _start(meshes, db: Path):
    cmd = [sys.executable, "-m", "reach_icr", "db", "build", "--hand", "allegro", "--objects", str(meshes),
           "--out", str(db), "--workers", "2", "--quiet", *SMALL_CLI]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    sid = proc.pid  # the session leader's pid is the session id
    try:
        _until(lambda: _runs(db) >= 1 or proc.poll() is not None, 600, "a first stored run")
        assert proc.poll() is None, proc.communicate()
        # the build, the resource tracker, the forkserver and 2 workers
        _until(lambda: len(_session_processes(sid)) >= 5, 120, "the pool's processes")
    except BaseException:
        _kill_session(sid)
        raise
    return proc, sid


def _kill_session(sid: int) -> None:
    for pid in _session_processes(sid):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)
def test_signal_leaves_no_process_and_loses_no_finished_run(meshes, tmp_path, sig):
    db = tmp_path / "g.db"
    proc, sid = _start(meshes, db)
    try:
        before = _runs(db)
        proc.send_signal(sig)
        _out, err = proc.communicate(timeout=120)  # a bound against hangs, not a timing check
        _until(lambda: not _session_processes(sid), 60, "every process of the build to exit")
    finally:
        _kill_session(sid)
    stored = _runs(db)
    assert stored >= before  # finished runs are kept
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 128 + sig, err
        lines = [x for x in err.splitlines() if x.strip()]
        assert len(lines) == 1 and f"stopped by {sig.name}" in lines[0] and "again to resume" in lines[0], err
        assert f"{stored} runs stored now" in lines[0]
    con = sqlite3.connect(db)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert con.execute("SELECT COUNT(*) FROM runs WHERE status NOT IN ('done', 'failed')").fetchone()[0] == 0
    finally:
        con.close()
