"""Process hygiene of a build: workers die with their parent, signals stop a build cleanly.

- :func:`die_with_parent` asks Linux (``prctl(PR_SET_PDEATHSIG, SIGKILL)`` through ctypes) to
  kill the calling process when its parent dies, even by ``kill -9``. The pool's forkserver
  calls it when it starts (it preloads :mod:`reach_icr.database._forkserver_guard`), and every
  worker calls it in its initializer, so a killed build leaves no forkserver, worker or
  resource tracker behind (the tracker exits once every holder of its pipe is gone). Elsewhere
  a worker runs a watcher thread that exits the process when the build's process is gone.
- :class:`StopSignals` turns SIGTERM and SIGINT into a request to stop: the build stores the
  runs that have finished, stops its workers and raises
  :class:`~reach_icr.errors.BuildInterruptedError`. A second signal interrupts at once.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

#: ``PR_SET_PDEATHSIG`` of ``<linux/prctl.h>``.
_PR_SET_PDEATHSIG = 1
#: Seconds between two checks of the watcher thread (platforms without ``prctl``).
WATCH_INTERVAL_S = 0.5


def die_with_parent(parent_pid: int | None = None) -> bool:
    """Make this process die (SIGKILL) when its parent dies.

    Args:
        parent_pid: the parent expected now; if it is already gone, exit at once. On platforms
            without ``prctl``, a daemon thread watches this process id instead.

    Returns:
        ``True`` when the kernel enforces it (Linux), ``False`` when a watcher thread does.
    """
    expected = os.getppid() if parent_pid is None else int(parent_pid)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                if os.getppid() != expected:  # the parent died before prctl took effect
                    os._exit(1)
                return True
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    watch_process(expected)  # pragma: no cover - not Linux
    return False  # pragma: no cover


def watch_process(pid: int) -> threading.Thread:
    """Start a daemon thread that exits this process when process ``pid`` is gone."""

    def alive() -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # pragma: no cover - exists, another user's
            return True
        return True

    def run() -> None:
        stop = threading.Event()
        while alive():
            stop.wait(WATCH_INTERVAL_S)
        os._exit(1)

    t = threading.Thread(target=run, name="reach-icr-parent-watch", daemon=True)
    t.start()
    return t


class StopSignals:
    """Context manager: SIGTERM and SIGINT set :attr:`event` instead of killing the process.

    Only the main thread can install handlers; elsewhere it does nothing (the caller's own
    handling applies). Until :attr:`deferred` is set (the build's loop, which checks the event,
    has started) and for a second signal, it raises ``KeyboardInterrupt`` at once.
    """

    def __init__(self):
        self.event = threading.Event()
        self.signum: int | None = None
        self.deferred = False
        self._saved: dict = {}

    def _handler(self, signum, frame):
        if self.event.is_set() or not self.deferred:
            self.signum = signum
            raise KeyboardInterrupt
        self.signum = signum
        self.event.set()

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._saved[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, old in self._saved.items():
            signal.signal(sig, old)
        self._saved.clear()
        return False

    @property
    def name(self) -> str:
        """The signal's name (``SIGTERM``), or ``"a stop request"``."""
        return signal.Signals(self.signum).name if self.signum else "a stop request"
