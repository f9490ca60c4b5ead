"""Optimal ICRs of a 2D contour: the largest valid grasp-space box around the initial grasp.

:func:`optimal_icr` alternates constraints from directions (:mod:`.certify`), the largest box
meeting them (:mod:`.box_search`) and the box's certification (:func:`~.certify.check_box`); the
method and its conventions are described in :mod:`reach_icr.icr.grasp_space`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ... import defaults
from ...errors import InvalidParameterError, NotForceClosureError, UncertifiedRegionsError
from ...geometry.closure import grasp_quality
from ...geometry.wrenches import WrenchSet
from ..regions import check_alpha
from .box_search import BoxSearch, keep_extents
from .certify import check_box, line_witnesses
from .directions import sphere_directions
from .space import GraspSpace, check_criterion, check_fingers, cyclic_interval

__all__ = ["OptimalICR", "optimal_icr"]

# search settings (documented, and overridable by keyword, in reach_icr.defaults)
DIRECT_CELLS: dict = defaults.GS_DIRECT_CELLS
SEED_DIRECTION_LEVELS: dict = defaults.GS_SEED_DIRECTION_LEVELS
SEED_LINES: dict = defaults.GS_SEED_LINES


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class OptimalICR:
    """The largest box of valid grasp-space cells containing the initial grasp."""

    grasp: np.ndarray
    """``(p,)`` int: initial contact point per finger."""
    quality: float
    """``Q0``: quality of the initial grasp."""
    criterion: str
    """``quality`` (``Q >= alpha*Q0``) or ``fc`` (``Q > 0``)."""
    alpha: float
    """Quality fraction of the ``quality`` criterion (kept for the record under ``fc``)."""
    regions: tuple
    """``p`` int arrays: each finger's interval of point indices, in cyclic order."""
    sides: np.ndarray
    """``(p,)`` int: interval lengths (points)."""
    volume: int
    """Product of the sides: grasp-space cells in the box."""
    cells_evaluated: int
    """Distinct grasp-space cells whose quality was computed."""
    threshold: float
    """Quality every cell of the box reaches: ``alpha*Q0`` (``quality``) or 0 (``fc``)."""
    timing_s: dict = field(default_factory=dict)
    """Seconds: ``optimal`` (all), ``quality`` (batched quality), ``search`` (box search)."""
    iterations: int = 0
    """Search rounds (box proposals)."""
    cones_tested: int = 0
    """Direction cones tested while checking proposed boxes (:func:`check_box`)."""

    @property
    def sizes(self) -> tuple:
        """Region sizes (same as ``sides``)."""
        return tuple(int(s) for s in self.sides)

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "grasp": self.grasp.tolist(),
            "quality": self.quality,
            "criterion": self.criterion,
            "alpha": self.alpha,
            "threshold": self.threshold,
            "regions": [r.tolist() for r in self.regions],
            "sides": self.sides.tolist(),
            "volume": self.volume,
            "cells_evaluated": self.cells_evaluated,
            "iterations": self.iterations,
            "cones_tested": self.cones_tested,
            "timing_s": dict(self.timing_s),
        }


def _prepare(wrench_set, grasp, alpha, criterion):
    obj = wrench_set.obj
    if obj.dim != 2:
        raise InvalidParameterError(
            f"optimal ICRs are computed for 2D contours; '{obj.name}' is 3D"
        )
    g = obj.check_indices(grasp)
    check_fingers(len(g))
    a = check_alpha(alpha)
    check_criterion(criterion)
    q0 = grasp_quality(wrench_set.of(g))
    if q0 <= defaults.FACET_TOL:
        raise NotForceClosureError(
            f"initial grasp {g.tolist()} on '{obj.name}' is not force closure (Q = {q0:.3g}); "
            "pick other points or raise mu"
        )
    thr = a * q0 if criterion == "quality" else defaults.FACET_TOL
    return g, a, q0, thr


def optimal_icr(
    wrench_set: WrenchSet,
    grasp,
    alpha: float = defaults.ALPHA,
    criterion: str = "quality",
    seed_levels: int | None = None,
    lines: bool | None = None,
    contains=None,
) -> OptimalICR:
    """Optimal ICRs of a 2D contour: the largest valid grasp-space box around ``grasp``.

    Args:
        wrench_set: primitive wrenches of a 2D contour.
        grasp: ``p`` distinct point indices, ``p`` in {2, 3, 4}.
        alpha: quality fraction of the ``quality`` criterion, in (0, 1].
        criterion: ``quality`` (``Q >= alpha*Q0``, default) or ``fc`` (``Q > 0``).
        seed_levels: the first witness directions are the vertices of the icosahedron
            subdivided this many times (12, 42, 162, 642 for 0 to 3; -1 for none; default
            ``SEED_DIRECTION_LEVELS[p]``).
        lines: also start from the witnesses of the invalid cells on the ``p`` lines through
            the grasp (default ``SEED_LINES[p]``).
        contains: optional ``p`` index arrays, each a cyclic interval containing its finger's
            initial point (e.g. initial ICRs): only boxes containing them are searched, so the
            result is the largest valid box that extends them (used by the certified
            extension). A constraint's axis that cannot keep its interval is dropped from it.

    Returns:
        An :class:`OptimalICR`.

    Raises:
        InvalidParameterError: 3D object, bad ``alpha``/criterion, or not 2 to 4 fingers.
        GraspIndexError: bad indices. NotForceClosureError: the grasp is not force closure.
    """
    t0 = time.perf_counter()
    g, a, q0, thr = _prepare(wrench_set, grasp, alpha, criterion)
    p, N = len(g), wrench_set.obj.n_points
    seed_levels = SEED_DIRECTION_LEVELS[p] if seed_levels is None else int(seed_levels)
    lines = SEED_LINES[p] if lines is None else bool(lines)
    space = GraspSpace(wrench_set, p, thr, strict=(criterion == "fc"))
    # 1. witness constraints from a fixed sample of directions (any direction bounds every
    #    valid box: some axis' whole interval must cover it)
    dirs = [sphere_directions(seed_levels)] if seed_levels >= 0 else []
    if lines:
        dirs.append(line_witnesses(space, g))
    dirs = np.concatenate(dirs) if dirs else np.zeros((0, 3))
    lo = None if contains is None else _interval_extents(contains, g, N)
    cons = space.runs(dirs, g) if len(dirs) else np.zeros((0, p, 2), np.int64)
    search = BoxSearch(np.full((p, 2), N - 1, np.int64), N, keep_extents(cons, lo))
    best_vol, best_box = 1, np.zeros((p, 2), np.int64)  # the seed cell alone is valid
    if lo is not None:  # every box proposed contains ``lo``; the first valid one is the answer
        best_vol, best_box = int(np.prod(np.minimum(lo.sum(axis=1) + 1, N), dtype=np.int64)) - 1, None
    iterations = cones = 0
    t_search = t_check = 0.0
    while True:
        iterations += 1
        ts = time.perf_counter()
        # 2. the largest box meeting every constraint found so far (an upper bound)
        vol, box = search.propose(best_vol)
        t_search += time.perf_counter() - ts
        if box is None:
            break
        # 3. decide it exactly in direction space; an invalid one yields new witnesses
        ts = time.perf_counter()
        intervals = [cyclic_interval(g[i], box[i, 0], box[i, 1], N) for i in range(p)]
        chk = check_box(space, intervals, direct_limit=DIRECT_CELLS[p])
        t_check += time.perf_counter() - ts
        cones += chk.cones
        if chk.valid:
            best_vol, best_box = vol, box
            break
        ts = time.perf_counter()
        search.add(keep_extents(space.runs(chk.witnesses, g), lo))
        t_search += time.perf_counter() - ts
    if best_box is None:
        raise UncertifiedRegionsError(
            "the given regions are not a valid box of the grasp space (some placement has Q below the "
            "threshold); extend regions of a sound inclusion test (vertex or convex)")
    intervals = tuple(cyclic_interval(g[i], best_box[i, 0], best_box[i, 1], N) for i in range(p))
    sides = np.array([len(iv) for iv in intervals], np.int64)
    t1 = time.perf_counter()
    return OptimalICR(
        grasp=g, quality=float(q0), criterion=criterion, alpha=a, regions=intervals, sides=sides,
        volume=int(np.prod(sides, dtype=object)), cells_evaluated=space.cells_evaluated,
        threshold=float(thr) if criterion == "quality" else 0.0,
        timing_s={"optimal": t1 - t0, "quality": space.time_quality_s, "search": t_search,
                  "check": t_check},
        iterations=iterations, cones_tested=cones,
    )


def _interval_extents(contains, g: np.ndarray, N: int) -> np.ndarray:
    """``(p, 2)`` reaches ``(a_i, b_i)`` of cyclic intervals containing the seeds; whole-contour
    intervals are ``(0, N - 1)``."""
    if len(contains) != len(g):
        raise InvalidParameterError(f"contains needs {len(g)} regions, got {len(contains)}")
    out = np.zeros((len(g), 2), np.int64)
    for i, (reg, s) in enumerate(zip(contains, g)):
        inside = np.zeros(N, bool)
        inside[np.asarray(reg, np.int64) % N] = True
        if not inside[s]:
            raise InvalidParameterError(f"region {i} does not contain its finger's point {int(s)}")
        k = int(inside.sum())
        if k == N:
            out[i] = (0, N - 1)
            continue
        fwd, bwd = inside[(s + np.arange(N)) % N], inside[(s - np.arange(N)) % N]
        b, a = int(np.argmin(fwd)) - 1, int(np.argmin(bwd)) - 1
        if a + b + 1 != k:
            raise InvalidParameterError(f"region {i} is not one cyclic interval of the contour")
        out[i] = (a, b)
    return out
