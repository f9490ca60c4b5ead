"""Optional compiled kernels (numba), loaded lazily, with the numpy code as the reference.

The hot loops of region growth and of the grasp hull's facet bookkeeping are written twice:
once as vectorized numpy (the reference, always available) and once as a numba kernel with an
on-disk cache (``cache=True``), which returns the same results. :func:`numba_enabled` decides
which one runs:

- the environment variable ``REACH_ICR_JIT=0`` turns the kernels off (numpy only);
- without numba installed the numpy code runs, silently.

The kernel modules (``reach_icr.geometry.hull_kernel``, ``reach_icr.icr.growth_kernel``) import
numba and are themselves imported on the first call that needs them, not when reach-icr is
imported, so commands that never build a hull do not pay for numba's import. The first call
of a kernel in a new process loads it from numba's cache (next to the module, or in the user cache directory
when the package folder is read-only); only the very first call after an install or upgrade
compiles it (``reach-icr bench icr`` reports both).
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import os

__all__ = ["numba_enabled", "reference_only"]


_override: list = []  # innermost :func:`reference_only` context wins


@functools.lru_cache(maxsize=1)
def _available() -> bool:
    if os.environ.get("REACH_ICR_JIT", "1").strip().lower() in ("0", "false", "no", "off"):
        return False
    return importlib.util.find_spec("numba") is not None


def numba_enabled() -> bool:
    """Whether the compiled kernels are used (numba importable, ``REACH_ICR_JIT`` not ``0`` and
    no :func:`reference_only` context active)."""
    if _override:
        return _override[-1]
    return _available()


@contextlib.contextmanager
def reference_only(active: bool = True):
    """Within this context the numpy reference code runs instead of the kernels (tests, benches).

    Not thread-safe: it flips a process-wide switch.
    """
    _override.append(not active and _available())
    try:
        yield
    finally:
        _override.pop()
