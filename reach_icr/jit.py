"""Optional compiled kernels (numba), with the numpy code as the reference and the fallback.

The hot loops of region growth (:mod:`reach_icr.icr.growth_kernel`), of the initial-grasp
search's climb (:mod:`reach_icr.planning.grasp_kernel`), of the grasp hull's facet bookkeeping
(:mod:`reach_icr.geometry.hull_kernel`) and of the fingertip IK
(:mod:`reach_icr.hand.ik_kernel`, with Pinocchio in the loop as its reference) are written twice: as vectorized
numpy (the reference, always available) and as numba kernels with an on-disk cache, which
return the same results. :func:`numba_enabled` decides which one runs.

Compiling the kernels takes seconds (tens on a loaded machine); loading them from numba's
cache takes a fraction of one. So that no call ever waits for a compilation, the first
process that needs the kernels and finds them not compiled yet starts ``python -m
reach_icr.jit`` in the background, which compiles them into the cache and then writes a ready
stamp; meanwhile (and in that process until the stamp appears) the numpy code runs. Every later
process loads the compiled kernels. ``python -m reach_icr.jit`` can also be run by hand (after
an install, in an image build) to compile them up front.

``REACH_ICR_JIT`` selects the behaviour: unset or ``1``: as above; ``sync``: compile in the
process on first use (benchmarks, tests); ``0``: numpy only. Without numba installed the numpy
code runs. The stamp lives in ``$REACH_ICR_CACHE_DIR``, ``$XDG_CACHE_HOME/reach-icr`` or
``~/.cache/reach-icr`` and is keyed by the kernels' source, numba's, numpy's and Python's
versions and ``NUMBA_CACHE_DIR``.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["frozen", "numba_enabled", "reference_only", "warm_up", "writable"]

_KERNEL_FILES = ("geometry/hull_kernel.py", "icr/growth_kernel.py", "icr/convex_kernel.py", "icr/convex_stages.py",
                 "icr/matrix_game.py", "hand/ik_kernel.py", "icr/extension/kernels.py",
                 "planning/grasp_kernel.py", "hand/mesh_bvh.py")
#: Kernel files whose compiled functions call one another's. numba's on-disk cache keys a function by its
#: own file only (callees in other files are not tracked: numba PRs #8396 and #9563 are unmerged), so a
#: caller's cached machine code would outlive an edit of its callee's file: :func:`warm_up` flushes the
#: cache entries of every function of a group whose files changed before it compiles anything.
KERNEL_GROUPS = (("icr/convex_kernel.py", "icr/convex_stages.py", "icr/matrix_game.py"),)
_override: list = []  # innermost :func:`reference_only` context wins
_state = {"ready": False, "checked": -1e9, "spawned": False}


def _mode() -> str:
    v = os.environ.get("REACH_ICR_JIT", "1").strip().lower()
    if v in ("0", "false", "no", "off"):
        return "off"
    return "sync" if v == "sync" else "auto"


@functools.lru_cache(maxsize=1)
def _numba_installed() -> bool:
    return importlib.util.find_spec("numba") is not None


def _available() -> bool:
    return _mode() != "off" and _numba_installed()


def _stamp_dir() -> Path:
    if os.environ.get("REACH_ICR_CACHE_DIR"):
        base = Path(os.environ["REACH_ICR_CACHE_DIR"])
    elif os.environ.get("XDG_CACHE_HOME"):
        base = Path(os.environ["XDG_CACHE_HOME"]) / "reach-icr"
    else:
        base = Path.home() / ".cache" / "reach-icr"
    return base / "jit"


def _sources_hash(files) -> str:
    """Hash of the kernel ``files``' sources, numba's, numpy's and Python's versions and ``NUMBA_CACHE_DIR``."""
    h = hashlib.sha256()
    root = Path(__file__).parent
    for name in files:
        h.update((root / name).read_bytes())
    from importlib.metadata import version

    h.update(f"{version('numba')} {np.__version__} {sys.version} {os.environ.get('NUMBA_CACHE_DIR', '')}".encode())
    return h.hexdigest()[:16]


def _stamp() -> Path:
    return _stamp_dir() / f"kernels-{_sources_hash(_KERNEL_FILES)}.ready"


def _group_dispatchers(group) -> list:
    """The compiled functions defined in the modules of one of :data:`KERNEL_GROUPS`."""
    import importlib

    from numba.core.dispatcher import Dispatcher

    out = []
    for name in group:
        mod = importlib.import_module(f"{__package__}.{name[:-3].replace('/', '.')}")
        out += [d for d in vars(mod).values() if isinstance(d, Dispatcher) and d.py_func.__module__ == mod.__name__]
    return out


def _group_stamp(group) -> tuple[str, Path]:
    """``(prefix, stamp)``: the stamp of a kernel group compiled from its present sources into this
    checkout's numba cache; ``prefix`` names the group and that cache (numba's cache lives beside
    the sources, or mirrors their path under ``NUMBA_CACHE_DIR``) without the sources' hash."""
    where = f"{Path(__file__).resolve().parent} {os.environ.get('NUMBA_CACHE_DIR', '')} {' '.join(group)}"
    prefix = f"group-{hashlib.sha256(where.encode()).hexdigest()[:12]}-"
    return prefix, _stamp_dir() / f"{prefix}{_sources_hash(group)}.ok"


def _flush_changed_groups() -> list:
    """Empty numba's cache index of every function of each kernel group without a stamp for its
    present sources (they changed since the group was last compiled into this cache), and drop the
    group's older stamps; returns the new stamps, to be written once the kernels are compiled."""
    stale = []
    for group in KERNEL_GROUPS:
        prefix, stamp = _group_stamp(group)
        if stamp.exists():
            continue
        for d in _group_dispatchers(group):
            try:
                d._cache.flush()  # numba's FunctionCache: saves an empty index, so the next call compiles
            except (AttributeError, OSError):
                pass  # no cache (cache=False) or a read-only one: numba then compiles anyway
        with contextlib.suppress(OSError):
            for old in stamp.parent.glob(f"{prefix}*.ok"):
                old.unlink(missing_ok=True)  # a revert to those sources must flush again
        stale.append(stamp)
    return stale


def _groups_ready() -> bool:
    return all(_group_stamp(group)[1].exists() for group in KERNEL_GROUPS)


def numba_enabled() -> bool:
    """Whether the compiled kernels run now (see the module docstring).

    False inside :func:`reference_only`, with ``REACH_ICR_JIT=0``, without numba, and while the
    kernels are still being compiled in the background."""
    if _override:
        return _override[-1]
    if _state["ready"]:
        return True
    if not _available():
        return False
    if _mode() == "sync":
        warm_up()
        return True
    now = time.monotonic()
    if now - _state["checked"] < 1.0:  # look for the stamp at most once a second
        return False
    _state["checked"] = now
    try:
        if _stamp().exists() and _groups_ready():
            _state["ready"] = True
            return True
    except OSError:
        return False
    _spawn_warm_up()
    return False


def _spawn_warm_up() -> None:
    """Start ``python -m reach_icr.jit`` once per process (and not while another one runs)."""
    if _state["spawned"]:
        return
    _state["spawned"] = True
    try:
        lock = _stamp().with_suffix(".compiling")
        lock.parent.mkdir(parents=True, exist_ok=True)
        if lock.exists() and time.time() - lock.stat().st_mtime < 600:
            return  # another process is compiling them
        lock.write_text(str(os.getpid()))
        env = {**os.environ, "REACH_ICR_JIT": "sync", "PYTHONPATH": os.pathsep.join(
            [str(Path(__file__).parent.parent), *filter(None, [os.environ.get("PYTHONPATH")])])}
        subprocess.Popen([sys.executable, "-m", "reach_icr.jit", "--quiet"], env=env, stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:
        pass  # no cache folder or no process: stay with numpy


def warm_up() -> float:
    """Compile (or load from numba's cache) every kernel in this process, write the ready stamp.

    Returns the seconds it took. Raises whatever the compilation raises."""
    if _state["ready"]:
        return 0.0
    t0 = time.perf_counter()
    _state["ready"] = True  # the calls below must take the compiled path
    try:
        stale = _flush_changed_groups()
        from .geometry.closure import grasp_hull, grasp_quality  # lazy: these modules import jit (cycle)
        from .geometry.objects import get_object
        from .geometry.wrenches import primitive_wrenches
        from .icr.regions import compute_icr, random_grasp

        ws = primitive_wrenches(get_object("parallelepiped"), mu=0.2, normal_ray=True)
        g = random_grasp(ws, 3, seed=0)
        grasp_hull(ws.of(g))
        grasp_quality(ws.of(g))
        mask = np.ones((3, ws.obj.n_points), bool)
        for test in ("vertex", "paper", "convex"):
            compute_icr(ws, g, test=test)
            compute_icr(ws, g, test=test, candidate_mask=mask)
        from .icr.extension.kernels import warm_up as warm_extension

        warm_extension()
        from .planning.grasps import search_grasps

        search_grasps(ws, mask)
        from .hand.ik import solve_tip_ik
        from .hand.model import load_hand

        hand = load_hand("planar3")
        f = hand.fingers[0]
        seeds = np.array([f.rest])
        for normal in (None, np.array([1.0, 0.0, 0.0])):
            solve_tip_ik(hand, f, np.array([0.05, 0.0, 0.0]), seeds, normal)
        from .hand.mesh_bvh import warm_up as warm_bvh

        warm_bvh()
    except BaseException:
        _state["ready"] = False
        raise
    try:
        stamp = _stamp()
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(f"compiled in {time.perf_counter() - t0:.1f} s\n")
        for group_stamp in stale:
            group_stamp.parent.mkdir(parents=True, exist_ok=True)
            group_stamp.write_text("compiled\n")
        stamp.with_suffix(".compiling").unlink(missing_ok=True)
    except OSError:
        pass
    return time.perf_counter() - t0


def frozen(a, dtype) -> np.ndarray:
    """``a`` as a C-contiguous read-only ``dtype`` array (one kernel signature for every caller)."""
    a = np.ascontiguousarray(a, dtype)
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


def writable(a, dtype) -> np.ndarray:
    """``a`` as a C-contiguous writable ``dtype`` array: ``a`` itself when it is one (the arrays a
    grasp's pipeline makes already are), else a copy. Cheaper than :func:`frozen` for arrays
    made per call; a kernel argument takes one of the two, always the same."""
    if type(a) is np.ndarray and a.dtype == dtype:
        flags = a.flags
        if flags.c_contiguous and flags.writeable:
            return a
    return np.array(a, dtype=dtype, order="C")


@contextlib.contextmanager
def reference_only(active: bool = True):
    """Within this context the numpy reference code runs instead of the kernels (tests, benches).

    Not thread-safe: it flips a process-wide switch.
    """
    _override.append(not active and _available())
    try:
        if not active and _available():
            warm_up()
        yield
    finally:
        _override.pop()


def main(argv=None) -> int:
    """``python -m reach_icr.jit [--quiet]``: compile the kernels into numba's cache now."""
    argv = sys.argv[1:] if argv is None else argv
    if not _numba_installed():
        print("numba is not installed: reach-icr runs its numpy code", file=sys.stderr)
        return 1
    os.environ["REACH_ICR_JIT"] = "sync"
    dt = warm_up()
    if "--quiet" not in argv:
        print(f"reach-icr kernels ready in {dt:.1f} s (stamp {_stamp()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
