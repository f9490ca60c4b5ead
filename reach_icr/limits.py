"""Size and memory budgets: refuse a request before allocating what it would need.

Arrays that grow with the friction-cone resolution (``edges`` x ``layers``), the fingers and the
surface points are bounded here, before they are allocated: when a request would need more than
the memory budget, :class:`~reach_icr.errors.ProblemTooLargeError` says how large it would be and
which parameter to lower, instead of a ``MemoryError`` minutes later or a run that never ends.

The budget is :data:`DEFAULT_FRACTION` of the machine's physical memory, overridden by the
environment variable ``REACH_ICR_MEMORY_BUDGET`` (bytes, or with a unit: ``512M``, ``8G``; or a
fraction of the machine's memory: ``0.25``).

Convex hulls of grasp wrenches are the one structure whose size is not a product of the inputs:
a 6D hull of ``n`` primitive wrenches has at most about ``HULL_FACETS_6D[0] * (n / 18) **
HULL_FACETS_6D[1]`` facets (fitted above sphere grasps of 12 to 288 wrenches: 83, 240, 1336,
7749, 49550 and 337617 facets; the bound exceeds each), and Qhull plus the growth tables cost about
:data:`BYTES_PER_FACET` per facet (measured: 379 MB peak at 337 617 facets).
"""

from __future__ import annotations

import os

from .errors import InvalidParameterError, ProblemTooLargeError

#: Default budget: this fraction of the machine's physical memory.
DEFAULT_FRACTION = 0.5
#: Facets of a 6D grasp hull of ``n`` wrenches: ``a * (n / 18) ** b`` (see the module docstring).
HULL_FACETS_6D = (300.0, 2.7)
#: Memory per hull facet, Qhull and the growth's plane tables together [bytes].
BYTES_PER_FACET = 1000

_UNITS = {"": 1, "B": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def physical_memory() -> int:
    """The machine's physical memory [bytes] (8 GiB when the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        return 8 * 2**30


def memory_budget() -> int:
    """The memory budget [bytes]: ``REACH_ICR_MEMORY_BUDGET`` or half the physical memory.

    Raises:
        InvalidParameterError: ``REACH_ICR_MEMORY_BUDGET`` is not a size.
    """
    text = os.environ.get("REACH_ICR_MEMORY_BUDGET", "").strip()
    if not text:
        return int(DEFAULT_FRACTION * physical_memory())
    unit = text[-1].upper() if text[-1].isalpha() else ""
    number = text[:-1] if unit else text
    if unit.endswith("B") and len(text) > 1 and text[-2].isalpha():  # "8GB"
        unit, number = text[-2].upper(), text[:-2]
    try:
        value = float(number)
    except ValueError:
        value = float("nan")
    if unit not in _UNITS or not value > 0 or value == float("inf"):
        raise InvalidParameterError(
            f"REACH_ICR_MEMORY_BUDGET must be a size like 8G, 512M or 2000000000, or a fraction "
            f"of the machine's memory like 0.25; got '{text}'"
        )
    if not unit and value <= 1:
        return int(value * physical_memory())
    return int(value * _UNITS[unit])


def format_bytes(n: float) -> str:
    """``1536 -> '1.5 KiB'``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def check_memory(nbytes: float, what: str, lower: str) -> None:
    """Refuse an allocation of ``nbytes`` over the budget.

    Args:
        nbytes: bytes the request would need.
        what: what would be allocated (``"the primitive wrenches (642 points x 1000 edges)"``).
        lower: the parameter(s) to lower (``"--edges or --layers"``).

    Raises:
        ProblemTooLargeError: ``nbytes`` exceeds :func:`memory_budget`.
    """
    budget = memory_budget()
    if nbytes > budget:
        raise ProblemTooLargeError(
            f"{what} would need about {format_bytes(nbytes)}, over the memory budget of "
            f"{format_bytes(budget)}; lower {lower} (or raise REACH_ICR_MEMORY_BUDGET)"
        )


def hull_facets(n_wrenches: int, wrench_dim: int) -> float:
    """Estimated facets of the convex hull of ``n_wrenches`` grasp wrenches (an overestimate)."""
    n = max(int(n_wrenches), 1)
    if int(wrench_dim) <= 3:
        return 2.0 * n  # a 3D polytope: at most 2n - 4 facets
    a, b = HULL_FACETS_6D
    return a * (n / 18.0) ** b


def check_grasp_size(n_fingers: int, per_point: int, wrench_dim: int, lower: str = "--edges or --layers") -> None:
    """Refuse grasps whose wrench hull would exceed the memory budget.

    Args:
        n_fingers: contacts of the grasp.
        per_point: primitive wrenches per contact (edges x layers, + 1 with the normal ray).
        wrench_dim: 3 (planar) or 6 (3D).
        lower: the parameters to name in the message.

    Raises:
        ProblemTooLargeError: the estimated hull does not fit the budget.
    """
    n = int(n_fingers) * int(per_point)
    facets = hull_facets(n, wrench_dim)
    check_memory(
        facets * BYTES_PER_FACET,
        f"the grasp wrench hull ({n_fingers} fingers x {per_point} primitive wrenches, about "
        f"{facets:.3g} facets)", lower,
    )
