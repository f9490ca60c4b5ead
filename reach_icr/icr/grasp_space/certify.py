"""Certification of a grasp-space box in direction space, without visiting its cells one by one.

Direction space is covered by icosahedral cones, refined where needed; a cone is certified when one
axis' points all have a certified lower bound ``>= r`` on it (:func:`cone_lower_bounds`; the vertex
test of ``docs/soundness.md`` with the cone in place of a hull vertex's normal cone), rejected when
its centre is uncovered, and otherwise settled by evaluating exactly the few cells that could fail
on it (:func:`check_box`, :class:`BoxCheck`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import defaults
from .directions import icosahedron, subdivide
from .space import GraspSpace, box_cells

__all__ = ["BoxCheck", "check_box", "line_witnesses"]

#: Cells a cone may leave to exact evaluation before it is refined (``reach_icr.defaults``).
CONE_CELL_LIMIT: int = defaults.GS_CONE_CELL_LIMIT
#: Deepest refinement of a cone (``reach_icr.defaults``).
CONE_MAX_DEPTH: int = defaults.GS_CONE_MAX_DEPTH


@dataclass(frozen=True, eq=False)
class BoxCheck:
    """Validity of a grasp-space box decided in direction space (:func:`check_box`)."""

    valid: bool | None
    """``True``: every cell is valid; ``False``: some cell is not; ``None``: undecided (only
    without exact evaluation)."""
    witnesses: np.ndarray
    """``(K, 3)`` float: unit directions that the box leaves uncovered (empty when valid)."""
    cones: int
    """Direction cones tested."""
    cells: int
    """Cells whose validity this check looked up or computed exactly."""
    certified: bool
    """``True`` when the cones alone proved the box valid (no cell was needed)."""
    failing: np.ndarray | None = None
    """``(p,)`` int: an invalid cell of the box when ``valid`` is ``False``."""


def check_box(space: GraspSpace, intervals, exact: bool = True,
              cell_limit: int = CONE_CELL_LIMIT,
              max_depth: int = CONE_MAX_DEPTH, direct_limit: int = 0) -> BoxCheck:
    """Decide whether every cell of a box is valid, without visiting the cells one by one.

    A box ``R_1 x ... x R_p`` is valid iff every unit direction ``u`` has an axis ``i`` whose
    whole interval covers it (``h_x(u) >= r`` for every ``x`` in ``R_i``); otherwise picking an
    uncovering point on every axis gives an invalid cell. Direction space is covered by the 20
    icosahedral cones, refined four-fold where needed. A cone is

    * *certified* when some axis has :func:`cone_lower_bounds` ``>= r`` at all its points (every
      cell then reaches ``r`` on the cone: ``docs/soundness.md``, with the cone in place
      of a vertex's normal cone);
    * *rejected* when at its central direction every axis has a point with ``h < r``: that cell
      is evaluated exactly and, being invalid, settles the box;
    * *settled exactly* when the cells that could fail on it (the product of each axis' points
      not certified on the cone) are at most ``cell_limit``, or at depth ``max_depth``: they are
      evaluated (memoized) like any cell.

    The answer is therefore exactly the per-cell criterion of ``space``.

    Args:
        space: the grasp space (threshold, criterion, memo).
        intervals: ``p`` index arrays (the box's sides).
        exact: evaluate cells where the cones do not decide; with ``False`` only the cones and
            the rejected cones' single cells are used, and ``valid`` may be ``None``.
        cell_limit: settle a cone exactly when at most this many cells could fail on it.
        max_depth: refinement levels before settling exactly regardless.
        direct_limit: boxes of at most this many cells are decided by evaluating every cell
            (with ``exact``), which is faster for small boxes.

    Returns:
        A :class:`BoxCheck`.
    """
    ivs = [np.asarray(iv, np.int64) for iv in intervals]
    if exact and np.prod([len(iv) for iv in ivs]) <= direct_limit:
        cells = box_cells(ivs)
        ok, wit = space.evaluate(cells, need_witness=True)
        bad = None if ok.all() else cells[np.argmin(ok)]
        return BoxCheck(bool(ok.all()), wit, 0, len(cells), False, bad)
    union, inv = np.unique(np.concatenate(ivs), return_inverse=True)
    pos = np.split(inv, np.cumsum([len(iv) for iv in ivs])[:-1])
    G = icosahedron()
    ids = np.arange(len(G), dtype=np.int64)
    cones = cells_seen = 0
    used_cells = False
    empty = np.zeros((0, 3))
    for depth in range(max_depth + 1):
        cones += len(G)
        lb_all, h_all = space.cone_data(depth, ids, G)  # (T, N) each
        low = lb_all[:, union] < space.cert_level  # (T, P)
        cnt = np.stack([low[:, ps].sum(axis=1) for ps in pos], axis=1)  # (T, p)
        keep = (cnt > 0).all(axis=1)
        if not keep.any():
            return BoxCheck(True, empty, cones, cells_seen, not used_cells)
        G, ids, low, cnt, H = G[keep], ids[keep], low[keep], cnt[keep], h_all[keep][:, union]
        mins = np.stack([H[:, ps].min(axis=1) for ps in pos], axis=1)  # (T, p)
        bad = np.flatnonzero(mins.max(axis=1) < space.level)
        if bad.size:  # the cone's centre is a direction no axis covers: its worst cell fails
            arg = np.stack([ps[H[bad][:, ps].argmin(axis=1)] for ps in pos], axis=1)
            ok, wit = space.evaluate(union[arg], need_witness=True)
            cells_seen += len(arg)
            used_cells = True
            if not ok.all():
                centre = G[bad[~ok]].sum(axis=1)
                centre /= np.linalg.norm(centre, axis=1, keepdims=True)
                return BoxCheck(False, np.concatenate([wit, centre]), cones, cells_seen, False,
                                union[arg[np.argmin(ok)]])
        last = depth == max_depth
        size = np.prod(cnt.astype(float), axis=1)
        settle = np.ones(len(G), bool) if last else size <= cell_limit
        if settle.any() and exact:
            todo = [box_cells([union[ps[low[t, ps]]] for ps in pos]) for t in np.flatnonzero(settle)]
            todo = np.unique(np.concatenate(todo), axis=0)
            ok, wit = space.evaluate(todo, need_witness=True)
            cells_seen += len(todo)
            used_cells = True
            if not ok.all():
                return BoxCheck(False, wit, cones, cells_seen, False, todo[np.argmin(ok)])
            G, ids = G[~settle], ids[~settle]
        elif last:
            return BoxCheck(None, empty, cones, cells_seen, False)
        if not len(G):
            return BoxCheck(True, empty, cones, cells_seen, not used_cells)
        G = subdivide(G)
        ids = np.concatenate([ids * 4 + k for k in range(4)])  # subdivide's child order
    return BoxCheck(None, empty, cones, cells_seen, False)  # pragma: no cover


def line_witnesses(space: GraspSpace, g: np.ndarray) -> np.ndarray:
    """Witnesses of the invalid cells on the ``p`` lines through the grasp: outward from it in
    growing steps until an invalid cell bounds each side (or the whole line is valid)."""
    p, N = space.p, space.N
    out = [np.zeros((0, 3))]
    for i in range(p):
        lo_done = hi_done = False
        reach, step = 0, 8
        while not (lo_done and hi_done) and reach < N - 1:
            offs = np.arange(reach + 1, min(reach + step, N - 1) + 1)
            parts = []
            if not hi_done:
                parts.append(offs)
            if not lo_done:
                parts.append(-offs)
            o = np.concatenate(parts)
            c = np.repeat(g[None, :], len(o), axis=0)
            c[:, i] = (g[i] + o) % N
            valid, wit = space.evaluate(c)
            out.append(wit)
            hi_done = hi_done or bool((~valid[o > 0]).any())
            lo_done = lo_done or bool((~valid[o < 0]).any())
            reach, step = int(offs[-1]), step * 2
    return np.concatenate(out)
