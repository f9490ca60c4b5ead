"""Progress through logging: the `reach_icr` logger gets the lines a stream would, bars stay bars."""

import io
import logging
import subprocess
import sys

from reach_icr.logs import StderrHandler, progress_stream
from reach_icr.planning.planner import plan


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_plan_progress_goes_to_the_logger_line_for_line(caplog):
    stream = io.StringIO()
    plan("circle", "planar3", directions=4, pose_budget=1, top=1, seed=0, progress=stream)
    with caplog.at_level(logging.INFO, logger="reach_icr"):
        plan("circle", "planar3", directions=4, pose_budget=1, top=1, seed=0,
             progress=progress_stream("reach_icr.plan"))
    records = [r for r in caplog.records if r.name == "reach_icr.plan"]
    # same messages, one record per line (timings inside a message may differ between runs)
    lines = [x for x in stream.getvalue().splitlines() if x.strip()]
    assert len(records) == len(lines) > 0
    for rec, line in zip(records, lines, strict=True):
        assert rec.levelno == logging.INFO
        assert rec.getMessage().split(":")[0] == line.split(":")[0]


def test_redrawn_bar_stays_in_place_on_a_terminal():
    tty = _Tty()
    logger = logging.getLogger("reach_icr.test_bar")
    h = StderrHandler(tty)
    logger.addHandler(h)
    logger.propagate = False
    logger.setLevel(logging.INFO)
    try:
        s = progress_stream("reach_icr.test_bar")
        assert s.isatty()
        for text in ("\r[#--] 1/3\x1b[K", "\r[##-] 2/3\x1b[K", "\r[###] 3/3\x1b[K"):
            s.write(text)
            s.flush()
        s.write("\n")
        s.write("done\n")
    finally:
        logger.removeHandler(h)
    assert tty.getvalue() == "\r[#--] 1/3\x1b[K\r[##-] 2/3\x1b[K\r[###] 3/3\x1b[K\ndone\n"


def test_bar_records_are_lines_off_a_terminal():
    out = io.StringIO()
    logger = logging.getLogger("reach_icr.test_lines")
    h = StderrHandler(out)
    logger.addHandler(h)
    logger.propagate = False
    logger.setLevel(logging.INFO)
    try:
        s = progress_stream("reach_icr.test_lines")
        assert not s.isatty()
        s.write("a 1/2\nb 2/2\n")
    finally:
        logger.removeHandler(h)
    assert out.getvalue() == "a 1/2\nb 2/2\n"


def test_cli_progress_on_stderr_and_quiet_silences_it(tmp_path):
    base = [sys.executable, "-m", "reach_icr", "plan", "circle", "--hand", "planar3", "--directions", "12",
            "--pose-budget", "6", "--top", "1", "--json", str(tmp_path / "p.json")]
    loud = subprocess.run(base, capture_output=True, text=True, timeout=300)
    quiet = subprocess.run([*base, "--quiet"], capture_output=True, text=True, timeout=300)
    assert loud.returncode == quiet.returncode == 0, loud.stderr
    assert "reach-icr plan:" in loud.stderr
    assert quiet.stderr.strip() == ""
