"""Building a grasp database: the lock, the progress bar and the build loop (single writer)."""

from __future__ import annotations

import contextlib
import hashlib
import os
import socket
import time
from collections.abc import Iterable
from pathlib import Path

from ..errors import (
    BuildInterruptedError,
    DatabaseBusyError,
    DatabaseError,
    InvalidParameterError,
    MeshLoadError,
)
from ..limits import check_grasp_size
from .codec import _dumps, _sha256_file, _sha256_text, _software_version, _Writer
from .executors import _dask_client, _iter_dask, _iter_local, check_scheduler_address
from .hygiene import StopSignals
from .inputs import _hand_info, collect_mesh_paths, plan_parameters
from .records import BuildReport
from .schema import _check_build_target, _connect, _init_schema


class _BuildLock:
    """Exclusive advisory lock on ``<db>.lock`` for the duration of a build."""

    def __init__(self, db_path: Path, wait: bool, progress=None):
        self.path = db_path.with_name(db_path.name + ".lock")
        self.wait = wait
        self.progress = progress
        self.fh = None

    def __enter__(self):
        try:
            self.fh = open(self.path, "a+")
        except OSError as exc:
            raise DatabaseError(
                f"cannot create the lock file '{self.path}' ({exc.strerror or exc}): a build needs a "
                "writable folder; build into a writable folder, or copy the database there first"
            ) from None
        try:
            import fcntl

            try:
                fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                self.fh.seek(0)
                holder = self.fh.read().strip() or "unknown process"
                if self.wait:
                    if self.progress is not None:
                        self.progress.write(f"db build: waiting for the build holding "
                                            f"'{self.path.name[:-5]}' ({holder})\n")
                        self.progress.flush()
                    fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX)
                    return self._mark()
                self.fh.close()
                raise DatabaseBusyError(
                    f"'{self.path.name[:-5]}' is being written by another build ({holder}); wait "
                    "for it to finish, or pass --wait (wait=True) to queue behind it"
                ) from None
        except ImportError:  # pragma: no cover - not POSIX
            import msvcrt

            while True:
                try:
                    msvcrt.locking(self.fh.fileno(), msvcrt.LK_NBLCK, 1)
                    break
                except OSError:
                    if not self.wait:
                        self.fh.close()
                        raise DatabaseBusyError(
                            f"'{self.path.name[:-5]}' is being written by another build; wait "
                            "for it to finish, or pass --wait"
                        ) from None
                    time.sleep(0.5)
        return self._mark()

    def _mark(self):
        self.fh.seek(0)
        self.fh.truncate()
        self.fh.write(f"pid {os.getpid()} on {socket.gethostname()}, since "
                      f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        self.fh.flush()
        return self

    def __exit__(self, *exc):
        if self.fh is not None:
            with contextlib.suppress(OSError):
                self.fh.seek(0)
                self.fh.truncate()
            self.fh.close()  # releases the lock
        return False


class _Progress:
    """A one-line progress bar on a stream: done, failed, remaining, rate and ETA."""

    def __init__(self, stream, total: int, skipped: int):
        self.stream = stream
        self.total = total
        self.skipped = skipped
        self.done = 0
        self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = bool(stream is not None and hasattr(stream, "isatty") and stream.isatty())
        self.last = 0.0

    def update(self, status: str | None = None, label: str = "") -> None:
        if status == "done":
            self.done += 1
        elif status == "failed":
            self.failed += 1
        if self.stream is None:
            return
        n = self.done + self.failed
        left = self.total - n
        el = time.perf_counter() - self.t0
        rate = n / el * 60 if n and el > 0 else 0.0
        eta = _fmt_duration(left / (n / el)) if n and el > 0 else "--"
        width = 24
        frac = (n / self.total) if self.total else 1.0
        filled = round(width * frac)
        bar = "#" * filled + "-" * (width - filled)
        line = (f"db build [{bar}] {n}/{self.total}: done {self.done}, failed {self.failed}, "
                f"remaining {left}" + (f" (skipped {self.skipped})" if self.skipped else "")
                + f", {rate:.1f}/min, ETA {eta}")
        if self.tty:
            now = time.perf_counter()
            if status is None or left == 0 or now - self.last > 0.1:
                self.stream.write("\r" + line + "\x1b[K")
                self.stream.flush()
                self.last = now
        elif status is not None or n == 0:
            self.stream.write(line + (f"  {label}" if label else "") + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _fmt_duration(s: float) -> str:
    s = round(s)
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


def build(
    objects: Iterable,
    hands,
    out,
    *,
    workers: int | None = None,
    scheduler=None,
    retry: bool = False,
    wait: bool = False,
    progress=None,
    **plan_options,
) -> BuildReport:
    """Plan every (object, hand) pair into a grasp database; resumable.

    Each distinct (object content, hand, parameters) run is computed once by a worker and
    written by this process in one transaction; runs already in ``out`` are skipped (failed ones
    recomputed with ``retry``). The local pool starts its workers with the ``forkserver`` method
    (``spawn`` where there is none): like any such multiprocessing code, a script calling
    ``build`` must guard its entry point with ``if __name__ == "__main__":``.

    Args:
        objects: mesh files, folders and list files (see :func:`collect_mesh_paths`).
        hands: a hand name or description path, a comma-separated string of them, or a list.
        out: the database file (created if missing).
        workers: local pool processes (default: all cores). Ignored with ``scheduler``.
        scheduler: a Dask scheduler address (``tcp://host:port``) or a ``distributed.Client``.
        retry: recompute failed runs too (finished runs are always skipped).
        wait: wait for another build of the same file to finish instead of refusing.
        progress: a stream (``sys.stderr``) for the progress bar, or ``None``.
        **plan_options: keywords of :func:`reach_icr.planning.planner.plan` (``mu``, ``top``, ``seed``...).

    Returns:
        A :class:`BuildReport`.

    Raises:
        MeshLoadError: a named mesh path does not exist.
        UnknownHandError, HandDescriptionError...: a hand cannot be loaded.
        InvalidParameterError: an unknown planner option, or ``workers < 1``.
        DatabaseBusyError: another build writes ``out`` (and ``wait`` is false).
        DatabaseError: ``out`` is not a reach-icr database.
    """
    t_start = time.perf_counter()
    out = Path(out)
    if workers is None:
        workers = os.cpu_count() or 1
    if int(workers) < 1:
        raise InvalidParameterError(f"--workers must be >= 1, got {workers}")
    workers = int(workers)
    if isinstance(hands, str):
        hands = [h.strip() for h in hands.split(",") if h.strip()]
    hands = list(hands)
    if not hands:
        raise InvalidParameterError("give at least one hand (--hand allegro[,panda_hand...])")
    params = plan_parameters(**plan_options)
    params_json = _dumps(params)
    param_hash = _sha256_text(params_json)
    if isinstance(scheduler, str):
        scheduler = check_scheduler_address(scheduler)
    hand_infos = [_hand_info(h, params.get("fingers")) for h in hands]
    per_point = (int(params.get("edges") or 1) * int(params.get("layers") or 1) + bool(params.get("normal_ray"))
                 + (2 if params.get("contact") == "soft" else 0))
    for hand, _ in hand_infos:
        check_grasp_size(hand.n_fingers, per_point, 3 if hand.planar else 6)
    paths = collect_mesh_paths(objects)
    if not paths:
        raise MeshLoadError("no mesh files found in --objects; give mesh files, folders or a list")

    _check_build_target(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DatabaseError(f"cannot create the folder of '{out}': {exc.strerror or exc}") from None
    address = scheduler if isinstance(scheduler, str) else None
    client = _dask_client(address) if address else scheduler  # reached before anything is written
    try:
        return _build_locked(out, wait, client, address, hands, hand_infos, paths, params, params_json,
                             param_hash, retry, workers, progress, t_start)
    finally:
        if address and client is not None:
            client.close()


def _build_locked(out, wait, scheduler, address, hands, hand_infos, paths, params, params_json, param_hash,  # noqa: PLR0913 (build()'s locals, split off to keep it short)
                  retry, workers, progress, t_start) -> BuildReport:
    """The part of :func:`build` that holds the lock and writes."""

    with StopSignals() as signals, _BuildLock(out, wait, progress):
        stop = signals.event
        con = _connect(out)
        try:
            _init_schema(con, out)
            status = dict(con.execute("SELECT run_id, status FROM runs").fetchall())
            # distinct runs, in input order
            plan_jobs, seen = [], set()
            for p in paths:
                h_obj = _sha256_file(p)
                for spec, (_, row) in zip(hands, hand_infos):
                    run_id = _sha256_text(f"{h_obj}:{row[0]}:{param_hash}")
                    if run_id in seen:
                        continue
                    seen.add(run_id)
                    plan_jobs.append((p, spec, row, h_obj, run_id))
            todo = [j for j in plan_jobs
                    if j[4] not in status or (retry and status[j[4]] == "failed")]
            n_skipped = len(plan_jobs) - len(todo)
            rows = {}

            def jobs():
                for p, spec, row, _, _ in todo:
                    data = p.read_bytes()
                    h_now = hashlib.sha256(data).hexdigest()  # the content actually shipped
                    run_id = _sha256_text(f"{h_now}:{row[0]}:{param_hash}")
                    job = {
                        "run_id": run_id, "object_hash": h_now, "name": p.stem, "path": str(p),
                        "suffix": p.suffix.lower(), "mesh": data, "hand": spec,
                        "urdf_sha256": row[3], "hand_key": row[0], "hand_name": row[1], "params": params,
                        "param_hash": param_hash, "parameters_json": params_json,
                    }
                    rows[run_id] = row
                    yield job

            hand_names = {spec: info[0].name for spec, info in zip(hands, hand_infos)}
            writer = _Writer(con, _software_version())
            bar = _Progress(progress, len(todo), n_skipped)
            bar.update()
            n_done = n_failed = 0
            failures = []
            signals.deferred = True  # from here a signal stops the loop, which stores finished runs
            if todo:
                if scheduler is not None:
                    it = _iter_dask(jobs(), scheduler, stop)
                else:
                    it = _iter_local(jobs(), min(workers, len(todo)), stop)
                for job, res in it:
                    writer.write(job, rows.pop(job["run_id"]), res)
                    hand_name = hand_names[job["hand"]]
                    if res["status"] == "done":
                        n_done += 1
                    else:
                        n_failed += 1
                        failures.append((job["name"], hand_name, res.get("error")))
                    bar.update(res["status"], f"{job['name']} / {hand_name}: {res['status']}"
                               + (f" ({res.get('error')})" if res["status"] != "done" else ""))
            bar.close()
        finally:
            con.close()
    if stop.is_set():
        raise BuildInterruptedError(
            f"build of '{out}' stopped by {signals.name}: {n_done + n_failed} runs stored now "
            f"({n_skipped} before), {len(todo) - n_done - n_failed} left; run the same command again to resume",
            exit_code=128 + int(signals.signum or 2),
        )
    elapsed = time.perf_counter() - t_start
    computed = n_done + n_failed
    return BuildReport(
        path=out, n_jobs=len(plan_jobs), n_skipped=n_skipped, n_done=n_done, n_failed=n_failed,
        elapsed_s=elapsed, workers=None if scheduler is not None else workers,
        scheduler=None if scheduler is None else (
            address or str(getattr(getattr(scheduler, "scheduler", None), "address", "a Dask client"))),
        runs_per_minute=computed / elapsed * 60 if elapsed > 0 else 0.0, failures=tuple(failures),
    )
