"""Where runs are computed: the worker function, a local process pool, or a Dask cluster."""

from __future__ import annotations

import contextlib
import os
import socket
import tempfile
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

from ..errors import (
    DatabaseError,
    InvalidParameterError,
    MissingDependencyError,
    ReachICRError,
)
from .codec import _jsonable
from .hygiene import die_with_parent

_HANDS: dict = {}


def _worker_hand(spec: str, fingers):
    key = (spec, tuple(fingers) if fingers else None)
    if key not in _HANDS:
        from ..hand.model import load_hand  # lazy: pinocchio loads in the worker that needs it

        _HANDS[key] = load_hand(spec, fingers=fingers)
    return _HANDS[key]


def run_job(job: dict) -> dict:
    """Compute one run; what a worker executes. Never raises for a bad input.

    Args:
        job: ``run_id``, ``object_hash``, ``name``, ``suffix``, ``mesh`` (the file's bytes),
            ``hand`` (name or description path), ``urdf_sha256`` (checked on the worker) and
            ``params`` (from :func:`plan_parameters`).

    Returns:
        ``run_id``, ``status``, ``error``, ``n_points``, ``output`` (``PlanResult.to_dict()``
        or ``None``), ``warnings``, ``started_at``, ``finished_at``, ``duration_s``, ``worker``.
    """
    started = time.time()
    t0 = time.perf_counter()
    out = {"run_id": job["run_id"], "status": "failed", "error": None, "n_points": None,
           "output": None, "warnings": []}
    tmp_path = ""

    def clean(text: str) -> str:  # messages name the given file, not the worker's copy
        text = " ".join(str(text).split())
        return text.replace(tmp_path, job["path"]) if tmp_path else text

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            from ..planning.planner import plan  # lazy: pinocchio and fcl load in the worker

            params = dict(job["params"])
            fingers = params.pop("fingers", None)
            hand = _worker_hand(job["hand"], fingers)
            if hand.urdf_sha256 != job["urdf_sha256"]:
                raise DatabaseError(
                    f"hand '{job['hand']}' on worker {socket.gethostname()} has another URDF "
                    "than the build's; install the same hand files on every worker"
                )
            with tempfile.TemporaryDirectory(prefix="reach-icr-db-") as tmp:
                # the file under its own name: the plan is exactly `reach-icr plan FILE` (the
                # planner's surface of a mesh file, docs/objects.md), its name the object's
                path = Path(tmp) / f"{job['name']}{job['suffix']}"
                tmp_path = str(path)
                path.write_bytes(job["mesh"])
                res = plan(str(path), hand, **params)  # the cached hand has the finger subset
            out["n_points"] = res.object_model.get("n_points")
            d = _jsonable(res.to_dict())
            out["output"] = d
            if d.get("results"):
                out["status"] = "done"
            else:
                out["error"] = d.get("reason") or "no force-closure grasp found"
        except ReachICRError as exc:
            out["error"] = f"{type(exc).__name__}: {clean(exc)}"
        except Exception as exc:  # a bug: record it, keep the batch going
            out["error"] = f"internal error {type(exc).__name__}: {clean(exc)}"
    seen = []
    for w in caught:
        msg = f"{w.category.__name__}: {clean(w.message)}"
        if msg not in seen:
            seen.append(msg)
    out["warnings"] = seen
    out["started_at"] = started
    out["finished_at"] = time.time()
    out["duration_s"] = time.perf_counter() - t0
    out["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return out


def _local_pool(workers: int):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    methods = mp.get_all_start_methods()
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        # the guard first: the forkserver dies with this process, even on kill -9
        ctx.set_forkserver_preload(["reach_icr.database._forkserver_guard", "reach_icr.database.executors",
                                    "reach_icr.planning.planner"])
    else:  # pragma: no cover - Windows
        ctx = mp.get_context("spawn")
    # one BLAS thread per worker process: the workers already fill the cores
    saved = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    for k, v in saved.items():
        if v is None:
            os.environ[k] = "1"
    try:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                   initargs=(os.getpid(),))
        # start the processes now, while the environment says one thread
        list(pool.map(_noop, range(workers)))
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
    return pool


def _noop(i):
    return i


def _worker_init(build_pid: int | None = None) -> None:
    """Pool workers leave SIGINT and SIGTERM to the writer, which stops them, and die with
    their parent (the forkserver, which dies with the build)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    die_with_parent()


def _kill_pool(pool) -> None:
    """Stop a pool now: kill its workers (their runs are recomputed by the next build), reap them."""
    procs = list(getattr(pool, "_processes", None) or {})
    procs = [pool._processes[k] for k in procs] if procs else []
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.kill()
    pool.shutdown(wait=True, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.join(timeout=5)


def _iter_local(jobs: Iterator[dict], workers: int, stop=None) -> Iterator[tuple[dict, dict]]:
    """(job, result) pairs as they complete on a local process pool.

    When ``stop`` (a ``threading.Event``) is set, the runs already finished are still yielded,
    then the workers are killed and the iteration ends (checked every ``0.5`` s).
    """
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    window = 2 * workers
    pool = _local_pool(workers)
    pending: dict = {}
    attempts: dict = {}
    retry_queue: list[dict] = []
    stopping = False
    try:
        jobs = iter(jobs)
        exhausted = False
        while True:
            stopping = stop is not None and stop.is_set()
            while not stopping and len(pending) < window and not (exhausted and not retry_queue):
                job = retry_queue.pop() if retry_queue else next(jobs, None)
                if job is None:
                    exhausted = True
                    continue
                pending[pool.submit(run_job, job)] = job
            if not pending:
                break
            finished, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            if stopping:  # only what is done now
                finished = [f for f in pending if f.done()]
            broken = False
            for fut in finished:
                job = pending.pop(fut)
                try:
                    res = fut.result()
                except BrokenProcessPool:
                    broken = True
                    n = attempts[job["run_id"]] = attempts.get(job["run_id"], 0) + 1
                    if n >= 2:
                        yield job, _failed(job, "a worker process died while computing this run")
                    else:
                        retry_queue.append(job)
                    continue
                yield job, res
            if stopping:
                break
            if broken and not (stop is not None and stop.is_set()):
                retry_queue.extend(pending.values())
                pending.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                pool = _local_pool(workers)
    finally:
        if stopping or pending:
            _kill_pool(pool)
        else:
            pool.shutdown(wait=True, cancel_futures=True)


def _dask_client(address: str):
    """A ``distributed.Client`` connected to ``address`` within the scheduler timeout.

    Raises:
        MissingDependencyError: Dask distributed is not installed.
        DatabaseError: the scheduler cannot be reached in time.
    """
    try:
        from distributed import Client
    except ImportError:

        raise MissingDependencyError(
            "--scheduler needs Dask distributed: pip install 'reach-icr[dask]'"
        ) from None
    timeout = _scheduler_timeout()
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise DatabaseError(
            f"cannot reach the Dask scheduler at '{address}' within {timeout:g} s "
            f"({type(exc).__name__}: {' '.join(str(exc).split())[:160]}); check the address and that the "
            "scheduler runs (REACH_ICR_SCHEDULER_TIMEOUT sets the wait)"
        ) from None


def _iter_dask(jobs: Iterator[dict], client, stop=None) -> Iterator[tuple[dict, dict]]:
    """(job, result) pairs as they complete on a Dask distributed cluster (a connected client)."""
    from distributed import as_completed

    n_threads = max(1, sum(client.nthreads().values()))
    window = 2 * n_threads + 2
    jobs = iter(jobs)
    by_key: dict = {}

    def submit():
        job = next(jobs, None)
        if job is None:
            return None
        fut = client.submit(run_job, job, pure=False)
        by_key[fut.key] = job
        return fut

    first = [f for f in (submit() for _ in range(window)) if f is not None]
    if not first:
        return
    ac = as_completed(first)
    for fut in ac:
        job = by_key.pop(fut.key)
        try:
            res = fut.result()
        except Exception as exc:  # KilledWorker, a worker lost...
            res = _failed(job, f"Dask task failed: {type(exc).__name__}: {exc}")
        fut.release()
        yield job, res
        if stop is not None and stop.is_set():
            for other in by_key:
                client.cancel([other])
            return
        nxt = submit()
        if nxt is not None:
            ac.add(nxt)


#: Seconds to wait for a Dask scheduler (``REACH_ICR_SCHEDULER_TIMEOUT`` overrides).
SCHEDULER_TIMEOUT_S = 10.0


_SCHEMES = ("tcp", "tls", "ws", "wss", "inproc", "ucx")


def check_scheduler_address(address: str) -> str:
    """A Dask scheduler address, checked for form: ``[scheme://]host:port``.

    Raises:
        InvalidParameterError: no port, a port that is not 1-65535, or an unknown scheme.
    """
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme == "inproc":
        return text
    host, colon, port = rest.rpartition(":")
    hint = "give the scheduler's address as tcp://host:port (e.g. tcp://10.0.0.5:8786)"
    if scheme not in _SCHEMES:
        raise InvalidParameterError(f"--scheduler '{text}' has an unknown scheme '{scheme}'; {hint}")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InvalidParameterError(f"--scheduler '{text}' is not a host:port address; {hint}")
    return f"{scheme}://{host}:{int(port)}"


def _scheduler_timeout() -> float:
    text = os.environ.get("REACH_ICR_SCHEDULER_TIMEOUT", "")
    try:
        v = float(text) if text else SCHEDULER_TIMEOUT_S
    except ValueError:
        v = float("nan")
    if not v > 0:
        raise InvalidParameterError(f"REACH_ICR_SCHEDULER_TIMEOUT must be seconds > 0, got '{text}'")
    return v


def _failed(job: dict, why: str) -> dict:
    return {"run_id": job["run_id"], "status": "failed", "error": why, "n_points": None,
            "output": None, "warnings": [], "started_at": None, "finished_at": time.time(),
            "duration_s": None, "worker": None}
