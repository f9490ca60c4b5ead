"""Progress through :mod:`logging`: the ``reach_icr`` logger, and the command line's stderr handler.

Every progress message of the command line (``reach-icr plan``'s per-stage lines, ``reach-icr db
build``'s progress bar) is a record of a logger under ``reach_icr`` (``reach_icr.plan``,
``reach_icr.db``), at level ``INFO``. The package installs only a :class:`logging.NullHandler`, so
a program that imports reach-icr routes or silences these records with its own logging set-up::

    import logging
    logging.getLogger("reach_icr").setLevel(logging.WARNING)          # silence progress
    logging.getLogger("reach_icr").addHandler(logging.FileHandler("plan.log"))

The library's functions take a ``progress`` text stream (``sys.stderr``, a file, ``None``); pass
:func:`progress_stream` to send what they would write there to the logger instead::

    from reach_icr.logs import progress_stream
    plan("bottle", "allegro", progress=progress_stream("reach_icr.plan"))

Each complete line becomes one record. A line redrawn in place (the progress bar on a terminal
starts it with ``"\\r"``) becomes a record with ``record.redraw = True``; :class:`StderrHandler`
(the command line's handler) draws those in place on a terminal, so the bars stay bars, and
prints every other record on its own line.
"""

from __future__ import annotations

import io
import logging
import sys

__all__ = ["LOGGER_NAME", "StderrHandler", "cli_logging", "progress_stream"]

LOGGER_NAME = "reach_icr"
logging.getLogger(LOGGER_NAME).addHandler(logging.NullHandler())


class ProgressStream(io.TextIOBase):
    """A writable text stream whose lines become ``INFO`` records of a logger."""

    def __init__(self, logger: logging.Logger, tty: bool | None = None):
        super().__init__()
        self.logger = logger
        self._tty = _handler_tty(logger) if tty is None else bool(tty)
        self._buf = ""

    def writable(self) -> bool:
        return True

    def isatty(self) -> bool:
        """Whether the records end up on a terminal (so that a caller may redraw a bar in place)."""
        return self._tty

    def write(self, text: str) -> int:
        self._buf += str(text).replace("\x1b[K", "")
        while "\n" in self._buf:
            line, self._buf = self._buf.split("\n", 1)
            self._emit(line)
        return len(text)

    def flush(self) -> None:
        if self._buf.startswith("\r") or (self._buf and not self._tty):
            self._emit(self._buf)
            self._buf = ""

    def _emit(self, line: str) -> None:
        if not line:  # a bare newline ends a redrawn line
            for h in _stderr_handlers(self.logger):
                h.end_line()
            return
        redraw = line.startswith("\r")
        line = line.rsplit("\r", 1)[-1]
        if line.strip():
            self.logger.info(line, extra={"redraw": redraw})


def progress_stream(name: str = LOGGER_NAME, tty: bool | None = None) -> ProgressStream:
    """A text stream that logs each line written to it on logger ``name`` (module docstring).

    Args:
        name: logger name, ``reach_icr`` or below it.
        tty: whether redrawn lines are wanted; default: whether a :class:`StderrHandler` on the
            logger's ancestry writes to a terminal.
    """
    return ProgressStream(logging.getLogger(name), tty)


def _stderr_handlers(logger: logging.Logger) -> list:
    out, lg = [], logger
    while lg is not None:
        out += [h for h in lg.handlers if isinstance(h, StderrHandler)]
        lg = lg.parent if lg.propagate else None
    return out


def _handler_tty(logger: logging.Logger) -> bool:
    return any(hasattr(h.stream, "isatty") and h.stream.isatty() for h in _stderr_handlers(logger))


class StderrHandler(logging.StreamHandler):
    """The command line's handler: records on their own lines, ``redraw`` records in place."""

    def __init__(self, stream=None):
        super().__init__(stream if stream is not None else sys.stderr)
        self._open = False  # a redrawn line is on screen, not yet ended

    def emit(self, record: logging.LogRecord) -> None:
        try:
            msg = self.format(record)
            tty = hasattr(self.stream, "isatty") and self.stream.isatty()
            if getattr(record, "redraw", False) and tty:
                self.stream.write("\r" + msg + "\x1b[K")
                self._open = True
            else:
                if self._open:
                    self.stream.write("\n")
                    self._open = False
                self.stream.write(msg + "\n")
            self.flush()
        except Exception:  # pragma: no cover - logging's own contract
            self.handleError(record)

    def end_line(self) -> None:
        """End a redrawn line left on screen (call before printing anything else)."""
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False


def cli_logging(stream=None, level: int = logging.INFO) -> StderrHandler:
    """Install (once) the command line's :class:`StderrHandler` on the ``reach_icr`` logger.

    Args:
        stream: where records go (default ``sys.stderr`` at call time).
        level: the ``reach_icr`` logger's level.

    Returns:
        The handler (an existing one is reused, pointed at ``stream``).
    """
    logger = logging.getLogger(LOGGER_NAME)
    logger.setLevel(level)
    stream = stream if stream is not None else sys.stderr
    for h in logger.handlers:
        if isinstance(h, StderrHandler):
            h.stream = stream  # not setStream: it flushes the old stream, which may be closed (main() run again)
            return h
    h = StderrHandler(stream)
    h.setFormatter(logging.Formatter("%(message)s"))
    logger.addHandler(h)
    return h
