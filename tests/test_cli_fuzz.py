"""CLI fuzz: every verb against a table of bad inputs, and hypothesis on the numeric options.

Each case must exit non-zero with exactly one line on stderr and no traceback, and leave no
output file behind (no partial JSON, PNG, HTML, markdown or database) and every input file
unchanged. The table runs in-process through ``main(argv)`` (a CLI start costs seconds); a few
cases run as real subprocesses, among them the read-only-storage ones, which need a read-only
mount (``unshare`` as root, or a folder without write permission as another user).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from reach_icr.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------------------------
# inputs
@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A folder of bad (and a few good) input files, created once."""
    d = tmp_path_factory.mktemp("inputs")
    (d / "empty.obj").write_text("")
    (d / "junk.stl").write_bytes(b"solid x\nthis is not an stl\n\x00\x01")
    (d / "two.obj").write_text("v 0 0 0\nv 1 0 0\n")
    (d / "nan.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 2 4\nf 2 3 4\n")
    (d / "folder").mkdir()
    (d / "hand.toml").write_text("this is = not [valid toml\n")
    (d / "nofingers.toml").write_text('name = "x"\nurdf = "nowhere.urdf"\npalm_frame = "p"\n')
    (d / "notdb.db").write_text("not sqlite")
    con = sqlite3.connect(d / "foreign.db")
    con.execute("CREATE TABLE people (name TEXT)")
    con.execute("INSERT INTO people VALUES ('ada')")
    con.commit()
    con.close()
    (d / "afile").write_text("a file, not a folder\n")
    return d


def _digest(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


def _run(argv, capsys) -> tuple[int, str, str]:
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse
        rc = exc.code if isinstance(exc.code, int) else 1
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _check(rc, err, needle=None):
    lines = [x for x in err.splitlines() if x.strip()]
    assert rc != 0, err
    assert "Traceback" not in err
    assert len(lines) == 1, err
    if needle:
        assert needle.lower() in lines[0].lower(), lines[0]
    return lines[0]


# (argv with {i} = input folder and {o} = output folder, needle in the error line)
CASES = [
    # the table
    (["optimal", "ellipse", "--random-grasp", "--fingers", "2", "--edges", "1000", "--json", "{o}/o.json"],
     "memory budget"),
    (["optimal", "ellipse", "--grasp", "0,30", "--mu", "0.45", "--png", "{o}/out.xyz"], "extension '.xyz'"),
    (["optimal", "ellipse", "--grasp", "0,30", "--mu", "0.45", "--png", "{i}/afile/out.png"], "not a folder"),
    (["bench", "icr", "--trials", "0"], "--trials"),
    (["bench", "icr", "--trials", "-1"], "--trials"),
    (["bench", "soundness", "--trials", "0"], "--trials"),
    (["bench", "table1", "--markdown", "{i}/afile/t.md"], "not a folder"),
    (["bench", "table2", "--fingers", "abc"], "--fingers"),
    (["db", "build", "--hand", "allegro", "--objects", "{i}/junk.stl", "--out", "{i}/afile/x.db"], "not a folder"),
    (["db", "build", "--hand", "allegro", "--objects", "{i}/junk.stl", "--out", "{o}/x.db", "--scheduler",
      "notanaddress"], "host:port"),
    (["db", "build", "--hand", "allegro", "--objects", "{i}/junk.stl", "--out", "{o}/x.db", "--scheduler",
      "tcp://127.0.0.1:notaport"], "host:port"),
    # hangs and sizes
    (["icr", "sphere", "--random-grasp", "--edges", "1000"], "memory budget"),
    (["plan", "sphere", "--hand", "allegro", "--edges", "1000", "--json", "{o}/p.json"], "memory budget"),
    # checked once the workspace (which sets the default stand-offs) is built, so quiet its progress line
    (["plan", "sphere", "--hand", "allegro", "--directions", "1000000000", "--quiet", "--json", "{o}/p.json"],
     "memory budget"),
    (["object", "sphere", "--wrenches", "--edges", "100000000", "--json", "{o}/o.json"], "memory budget"),
    # accepted where they should be refused
    (["icr", "ellipse", "--grasp", "0,30", "--audit", "-5"], "--audit"),
    (["plan", "sphere", "--hand", "allegro", "--standoffs", "-1", "--json", "{o}/p.json"], "--standoffs"),
    (["bench", "plan", "--warm-runs", "0"], "--warm-runs"),
    (["bench", "soundness", "--cases", "bogus"], "--cases"),
    (["bench", "plan", "--object", "{i}/junk.stl"], "junk"),
    (["bench", "plan", "--hand", "nohand"], "nohand"),
    (["db", "build", "--hand", "allegro", "--fingers", "thumb", "--objects", "{i}/junk.stl", "--out", "{o}/x.db"],
     "at least 2 fingers"),
    (["db", "build", "--hand", "allegro", "--objects", "{i}/junk.stl", "--out", "{o}/x.db", "--plan-option",
      'directions="many"'], "directions"),
    (["db", "build", "--hand", "allegro", "--objects", "{i}/junk.stl", "--out", "{o}/x.db", "--plan-option",
      "extend=nope"], "or leave it out"),
    # misleading messages, fixed
    (["icr", "{o}/missing.stl", "--random-grasp"], "does not exist"),
    (["icr", "{i}/folder", "--random-grasp"], "is a folder"),
    (["icr", "{i}/two.obj", "--random-grasp"], "no triangles"),
    (["optimal", "bottle", "--random-grasp", "--fingers", "2"], "2D contours only"),
    (["icr", "ellipse", "--grasp", "-1,2,3"], "out of range"),
    # meshes
    (["icr", "{i}/empty.obj", "--random-grasp"], "empty"),
    (["icr", "{i}/junk.stl", "--random-grasp"], "junk"),
    (["icr", "{i}/nan.obj", "--random-grasp"], "non-finite"),
    (["object", "teapot-nope"], "unknown object"),
    (["object", "ellipse", "--object-scale", "0"], "--object-scale"),
    (["object", "ellipse", "--object-scale", "nan"], "--object-scale"),
    (["object", "ellipse", "--json", "{o}/o.txt"], "extension"),
    (["object", "ellipse", "--json", "{i}/folder"], "is a folder"),
    # parameters
    (["icr", "ellipse", "--grasp", "0,30", "--mu", "-0.5"], "--mu"),
    (["icr", "ellipse", "--grasp", "0,30", "--alpha", "0"], "--alpha"),
    (["icr", "ellipse", "--grasp", "0,30", "--alpha", "nan"], "--alpha"),
    (["icr", "ellipse", "--grasp", "0,30", "--edges", "0"], "--edges"),
    (["icr", "ellipse", "--grasp", "0,0"], "repeats"),
    (["icr", "ellipse", "--grasp", "x,y"], "comma-separated"),
    (["icr", "ellipse", "--random-grasp", "--fingers", "1"], "--fingers"),
    (["icr", "ellipse", "--grasp", "0,30", "--test", "magic"], "invalid choice"),
    (["icr", "ellipse"], "required"),
    (["optimal", "ellipse", "--grasp", "0,1", "--mu", "0.45"], "not force closure"),
    (["plan", "bottle", "--hand", "allegro", "--top", "0", "--json", "{o}/p.json"], "--top"),
    (["plan", "bottle", "--hand", "allegro", "--directions", "-3", "--json", "{o}/p.json"], "--directions"),
    # hands
    (["plan", "bottle", "--hand", "nohand", "--json", "{o}/p.json"], "nohand"),
    (["plan", "bottle", "--hand", "{i}/hand.toml", "--json", "{o}/p.json"], "hand.toml"),
    (["plan", "bottle", "--hand", "{i}/nofingers.toml", "--json", "{o}/p.json"], "nowhere.urdf"),
    (["plan", "bottle", "--hand", "allegro", "--fingers", "pinky", "--json", "{o}/p.json"], "pinky"),
    (["plan", "ellipse", "--hand", "allegro", "--json", "{o}/p.json"], "2D"),
    # databases
    (["db", "stats", "{i}/notdb.db"], "notdb.db"),
    (["db", "stats", "{i}/foreign.db"], "foreign.db"),
    (["db", "stats", "{o}/nothere.db"], "no grasp database"),
    (["db", "query", "{i}/foreign.db", "--object", "x", "--json", "-"], "foreign.db"),
    (["db", "query", "{i}/notdb.db", "--object", "x", "--top", "0"], "--top"),
    (["db", "build", "--hand", "allegro", "--objects", "{i}/junk.stl", "--out", "{i}/foreign.db"],
     "not a reach-icr grasp database"),
    (["db", "build", "--hand", "allegro", "--objects", "{i}/junk.stl", "--out", "{i}/notdb.db"],
     "not an SQLite database"),
    (["db", "build", "--hand", "allegro", "--objects", "{o}/none.stl", "--out", "{o}/x.db"], "no such mesh"),
    (["db", "build", "--hand", "allegro", "--objects", "{i}/junk.stl", "--out", "{o}/x.db", "--workers", "0"],
     "--workers"),
    (["bench", "db", "--workers", "0"], "--workers"),
    (["bench", "table1", "--fingers", "5"], "--fingers"),
    (["bench", "icr", "--tests", "magic"], "--tests"),
]


@pytest.mark.parametrize("argv,needle", CASES, ids=[" ".join(c[0][:3]) + f" #{k}" for k, c in enumerate(CASES)])
def test_bad_input_is_one_clean_line_and_writes_nothing(argv, needle, inputs, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    before = _digest(inputs)
    args = [a.replace("{i}", str(inputs)).replace("{o}", str(out)) for a in argv]
    rc, _stdout, err = _run(args, capsys)
    _check(rc, err, needle)
    assert list(out.iterdir()) == [], "a failed command left files behind"
    assert _digest(inputs) == before, "a failed command changed an input file"


def test_a_bug_is_one_line_with_where_to_report_and_debug_shows_the_traceback(monkeypatch, capsys, tmp_path):
    import importlib

    cli_main = importlib.import_module("reach_icr.cli.main")

    def broken(args):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(cli_main, "cmd_object", broken)
    rc, _out, err = _run(["object", "ellipse"], capsys)
    line = _check(rc, err, "internal error")
    assert "ZeroDivisionError: boom" in line and "report" in line and "--debug" in line
    with pytest.raises(ZeroDivisionError):
        main(["object", "ellipse", "--debug"])
    monkeypatch.setenv("REACH_ICR_DEBUG", "1")
    with pytest.raises(ZeroDivisionError):
        main(["object", "ellipse"])


def test_json_to_stdout_is_pure_json(capsys):
    rc, out, err = _run(["object", "ellipse", "--json", "-"], capsys)
    assert rc == 0 and json.loads(out)["n_points"] == 60 and "ellipse: 2D" in err
    rc, out, err = _run(["icr", "ellipse", "--grasp", "0,30", "--mu", "0.45", "--json", "-"], capsys)
    assert rc == 0 and json.loads(out)["grasp"] == [0, 30] and "region sizes" in err


def test_object_scale_scales_the_exported_points_and_warns_when_implausible(capsys, tmp_path):
    rc, out, _ = _run(["object", "sphere", "--json", "-"], capsys)
    base = json.loads(out)
    rc, out, err = _run(["object", "sphere", "--object-scale", "2", "--json", "-"], capsys)
    scaled = json.loads(out)
    assert rc == 0 and "warning" not in err
    import numpy as np

    np.testing.assert_allclose(np.array(scaled["points"]), 2 * np.array(base["points"]), rtol=1e-12, atol=1e-15)
    from reach_icr.errors import ReachICRWarning

    with pytest.warns(ReachICRWarning, match=r"--object-scale 0\.001") as rec:  # a mesh in mm
        rc, out, err = _run(["object", "sphere", "--object-scale", "1000", "--json", "-"], capsys)
    assert rc == 0 and len(rec) == 1
    with pytest.warns(ReachICRWarning, match="far outside what a hand can hold.*--object-scale"):
        rc, out, err = _run(["icr", "sphere", "--object-scale", "4.4e5", "--random-grasp"], capsys)  # 44 km
    assert rc == 0
    with pytest.warns(ReachICRWarning, match="--object-scale"):
        rc, out, err = _run(["icr", "sphere", "--object-scale", "1e-6", "--random-grasp"], capsys)
    assert rc == 0


def test_warnings_are_one_line_on_stderr(tmp_path):
    p = subprocess.run([sys.executable, "-m", "reach_icr", "object", "sphere", "--object-scale", "1000"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0
    assert p.stderr.startswith("reach-icr: warning: object 'sphere' is") and p.stderr.count("\n") == 1


def test_nanometre_mesh_keeps_its_normals(tmp_path, capsys):
    import trimesh

    path = tmp_path / "tiny.stl"
    m = trimesh.creation.icosphere(2, radius=25e-9)
    m.export(path)
    rc, out, err = _run(["object", str(path), "--surface", "vertices", "--json", "-"], capsys)
    assert rc == 0, err
    d = json.loads(out)
    import numpy as np

    n = np.array(d["normals"])
    p = np.array(d["points"])
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    assert np.all(np.einsum("ij,ij->i", n, p - np.array(d["center"])) > 0)  # outward, as on a sphere


def test_db_build_refuses_a_foreign_sqlite_file_and_changes_nothing(inputs, tmp_path, capsys):
    foreign = tmp_path / "theirs.db"
    shutil.copy(inputs / "foreign.db", foreign)
    before = foreign.read_bytes()
    rc, _o, err = _run(["db", "build", "--hand", "allegro", "--objects", inputs / "junk.stl", "--out", foreign],
                       capsys)
    _check(rc, err, "not a reach-icr grasp database")
    assert foreign.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["theirs.db"]  # no lock, no -wal, no -shm


# ---------------------------------------------------------------------------------------------
# hypothesis on numeric options
hyp = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_numbers = st.one_of(
    st.integers(min_value=-10**12, max_value=10**12).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["", "nan", "inf", "-inf", "1e309", "0x10", "1,2", "--", "abc", "-0", "1e-320"]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(option=st.sampled_from(["--mu", "--alpha", "--edges", "--audit", "--seed", "--fingers"]), value=_numbers)
def test_icr_numeric_options_either_work_or_fail_cleanly(option, value, capsys, tmp_path):
    out = tmp_path / "h.json"
    out.unlink(missing_ok=True)
    argv = ["icr", "ellipse", "--random-grasp", "--mu", "0.45", option, value, "--json", str(out)]
    if option in ("--edges", "--audit", "--fingers") and value.strip().isdigit() and int(value) > 64:
        argv[argv.index(option) + 1] = "64"  # keep a run that works short
    rc, _stdout, err = _run(argv, capsys)
    assert "Traceback" not in err and "internal error" not in err, err
    if rc == 0:
        assert json.loads(out.read_text())["volume"] >= 1
    else:
        _check(rc, err)
        assert not out.exists()


# ---------------------------------------------------------------------------------------------
# subprocess cases: real starts, read-only storage
def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "reach_icr", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600, env=env)


def _readonly_runner(folder: Path):
    """A function running the CLI with ``folder`` read-only, or None when this machine cannot."""
    if os.geteuid() != 0:
        def run(*args):
            folder.chmod(0o555)
            try:
                return _cli(*args)
            finally:
                folder.chmod(0o755)
        return run
    unshare = shutil.which("unshare")
    if not unshare:
        return None
    probe = subprocess.run([unshare, "-m", "sh", "-c", f"mount --bind -o ro '{folder}' '{folder}'"],
                           capture_output=True)
    if probe.returncode != 0:
        return None

    def run(*args):
        cmd = " ".join(f"'{a}'" for a in [sys.executable, "-m", "reach_icr", *map(str, args)])
        return subprocess.run([unshare, "-m", "sh", "-c", f"mount --bind -o ro '{folder}' '{folder}' && exec {cmd}"],
                              cwd=ROOT, capture_output=True, text=True, timeout=600)
    return run


@pytest.fixture
def readonly(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    run = _readonly_runner(ro)
    if run is None:
        pytest.skip("cannot make a read-only folder here (needs unshare as root, or a non-root user)")
    return ro, run


def test_outputs_into_read_only_storage_are_refused_before_the_work(readonly):
    ro, run = readonly
    for args, needle in [
        (["optimal", "ellipse", "--grasp", "0,30", "--mu", "0.45", "--png", ro / "g.png"], "--png"),
        (["bench", "table1", "--trials", "1", "--markdown", ro / "t.md"], "--markdown"),
        (["db", "build", "--hand", "allegro", "--objects", ro / "m.stl", "--out", ro / "x.db"], "--out"),
        (["icr", "ellipse", "--grasp", "0,30", "--mu", "0.45", "--json", ro / "sub" / "i.json"], "--json"),
    ]:
        p = run(*args)
        _check(p.returncode, p.stderr, needle)
        assert "Read-only file system" in p.stderr or "Permission denied" in p.stderr
    assert list(ro.iterdir()) == []


def test_a_database_on_read_only_storage_is_read(readonly, tmp_path):
    ro, run = readonly
    from reach_icr.database import store as dbm

    writes = json.loads((ROOT / "tests" / "data" / "db_golden_writes.json").read_text())
    db = ro / "g.db"
    con = dbm._connect(db)
    dbm._init_schema(con, db)
    writer = dbm._Writer(con, "test")
    for w in writes:
        writer.write(w["job"], tuple(w["hand_row"]), w["res"])
    con.close()
    p = run("db", "stats", db)
    assert p.returncode == 0, p.stderr
    assert "6 runs" in p.stdout
    p = run("db", "query", db, "--object", "cyl", "--hand", "allegro", "--json", "-")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["results"][0]["volume"] >= 1
    p = run("db", "build", "--hand", "allegro", "--objects", ROOT / "tests", "--out", db)
    _check(p.returncode, p.stderr, "--out")


def test_help_and_version_do_not_load_the_libraries():
    code = ("import sys; from reach_icr.cli.main import main\n"
            "try:\n    main(['--version'])\nexcept SystemExit:\n    pass\n"
            "heavy = [m for m in ('scipy', 'trimesh', 'pinocchio', 'fcl', 'matplotlib') if m in sys.modules]\n"
            "print(','.join(heavy), file=sys.stderr)")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.startswith("reach-icr ") and p.stderr.strip() == "", p.stdout + p.stderr
    code = ("import sys; from reach_icr.cli.main import main\n"
            "main(['icr', 'ellipse', '--grasp', '0,30', '--mu', '0.45'])\n"
            "print('pinocchio' in sys.modules, file=sys.stderr)")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and p.stderr.strip().splitlines()[-1] == "False", p.stderr


def test_subprocess_table_subset_has_no_traceback(tmp_path):
    for args in (["icr", "ellipse", "--grasp", "-1,2,3"], ["bench", "icr", "--trials", "0"],
                 ["db", "build", "--hand", "allegro", "--objects", tmp_path, "--out", tmp_path / "x.db",
                  "--scheduler", "notanaddress"]):
        p = _cli(*args)
        _check(p.returncode, p.stderr)
    assert list(tmp_path.iterdir()) == []


def test_unreachable_scheduler_is_one_line_within_the_timeout(inputs, tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setenv("REACH_ICR_SCHEDULER_TIMEOUT", "3")
    out = tmp_path / "x.db"
    rc, _o, err = _run(["db", "build", "--hand", "panda_hand", "--objects", inputs / "junk.stl", "--out", out,
                        "--scheduler", "tcp://127.0.0.1:9"], capsys)
    line = _check(rc, err, "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9' within 3 s")
    assert "REACH_ICR_SCHEDULER_TIMEOUT" in line
    assert list(tmp_path.iterdir()) == []  # refused before the database was created


def test_help_of_every_verb_is_clean():
    """No verb's help refers to issues; every verb and benchmark has a help page."""
    import argparse

    from reach_icr.cli.main import build_parser

    def walk(parser, path):
        yield path, parser.format_help()
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    yield from walk(sub, [*path, name])

    pages = dict((" ".join(p), h) for p, h in walk(build_parser(), ["reach-icr"]))
    assert {"reach-icr db build", "reach-icr bench table2", "reach-icr plan"} <= set(pages)
    for name, text in pages.items():
        assert "(issue" not in text.lower(), name
