"""The grasp space of a 2D contour and the optimal ICRs (Section II-C of the seed paper).

For a contour with ``N`` points and ``p`` fingers the grasp space is the ``p``-dimensional array
over point indices; cell ``(x_1, ..., x_p)`` is the grasp with finger ``i`` on point ``x_i``. A
cell is *valid* under the criterion

``quality`` (default)
    ``Q >= alpha * Q0`` (relative slack ``QUALITY_RTOL``, as in the audits): the guarantee ICRs
    carry;
``fc``
    ``Q > FACET_TOL`` (force closure), the paper's grasp space.

The optimal ICRs are the largest axis-aligned box of valid cells that contains the initial grasp:
one cyclic interval of the closed contour per finger, each containing the finger's initial point.
Its volume is the product of the side lengths.

Conventions
-----------
*Wrap-around.* An interval on axis ``i`` is ``s_i - a_i .. s_i + b_i`` (mod ``N``) with
``a_i, b_i >= 0`` and ``a_i + b_i + 1 <= N``. An interval of length ``N`` covers the whole
contour (that finger may go anywhere); it is reported starting at the finger's initial point.
Regions are listed in cyclic order from their first point.

*Repeated indices.* Cells where two fingers share a point belong to the grasp space (as in the
paper) and are ordinary cells: their quality is that of the distinct points (a duplicated
wrench adds nothing to the hull). A box containing such a cell must have it valid, so
overlapping regions are allowed only when even coinciding fingers keep the guarantee.

Method
------
A cell is valid iff every unit direction ``u`` of wrench space is *covered*: some finger's point
``x_i`` has support ``h_x(u) = max_j u . w_xj >= r`` (that is the ball of radius ``r`` lying in the
hull). Swapping the quantifiers, a *box* ``R_1 x ... x R_p`` is valid iff every ``u`` has an axis
whose whole interval covers it (else one uncovering point per axis is an invalid cell). So each
direction ``u`` is a constraint on boxes: some axis ``i`` must have ``a_i <= alpha_i(u)`` and
``b_i <= beta_i(u)``, where ``[s_i - alpha_i(u), s_i + beta_i(u)]`` is the run of points around
``s_i`` covering ``u``. The search alternates:

1. constraints from a fixed sample of directions (and, for ``p = 2``, from the invalid cells of
   the ``p`` lines through the initial grasp);
2. the largest box meeting every constraint found so far, exactly, by a best-first branch and
   bound kept open across rounds (:class:`~reach_icr.icr.grasp_space.box_search.BoxSearch`;
   branching on the axis that covers a violated constraint is the reduction of the paper's
   method to one dimension fewer);
3. the box is decided by :func:`check_box` without visiting its cells one by one: direction
   space is covered by icosahedral cones, refined where needed; a cone is certified when one
   axis' points all have a certified lower bound ``>= r`` on it (the vertex test of
   ``docs/soundness.md`` with the cone in place of a hull vertex's normal cone),
   rejected when its centre is uncovered (then the worst cell there is evaluated exactly), and
   otherwise settled by evaluating exactly the few cells that could fail on it. If invalid, the
   uncovered directions are new constraints (go to 2); otherwise the box is optimal.

The answer is exactly the per-cell criterion: certification only replaces evaluations where it
proves ``Q >= r`` (with the unslackened threshold, far above round-off), and every invalid cell
behind a rejection is evaluated exactly. For ``p = 2`` the same search is used;
:func:`largest_box_dense` implements the paper's histogram-and-stack largest rectangle on a
fully evaluated grasp space (tests, pictures).

Quality is evaluated in batches by :func:`batched_quality`: candidate facet planes from wrench
triples (pairs from one contact restricted to its fan's edges, since the wrenches of a 2D contact
lie in one plane through the origin), kept when every wrench lies on one side; ``Q`` is the
smallest offset. It agrees with Qhull to round-off. Its triples grow as ``p^3 m^3``, so from
``QHULL_FROM_FINGERS`` fingers :func:`quality_and_normal` calls Qhull per cell instead.

Modules: :mod:`.quality` (batched quality), :mod:`.space` (intervals, boxes, :class:`GraspSpace`,
the dense helpers), :mod:`.directions` (cones of directions), :mod:`.certify` (box certification),
:mod:`.box_search` (the branch and bound), :mod:`.optimal` (:func:`optimal_icr`). The public names
are re-exported here.
"""

from __future__ import annotations

from .box_search import BoxSearch
from .certify import CONE_CELL_LIMIT, CONE_MAX_DEPTH, BoxCheck, check_box
from .directions import cone_lower_bounds
from .optimal import DIRECT_CELLS, SEED_DIRECTION_LEVELS, SEED_LINES, OptimalICR, optimal_icr
from .quality import QHULL_FROM_FINGERS, batched_quality, quality_and_normal
from .space import CRITERIA, GraspSpace, box_cells, cyclic_interval, evaluate_grasp_space, largest_box_dense

__all__ = [
    "CONE_CELL_LIMIT",
    "CONE_MAX_DEPTH",
    "CRITERIA",
    "DIRECT_CELLS",
    "QHULL_FROM_FINGERS",
    "SEED_DIRECTION_LEVELS",
    "SEED_LINES",
    "BoxCheck",
    "BoxSearch",
    "GraspSpace",
    "OptimalICR",
    "batched_quality",
    "box_cells",
    "check_box",
    "cone_lower_bounds",
    "cyclic_interval",
    "evaluate_grasp_space",
    "largest_box_dense",
    "optimal_icr",
    "quality_and_normal",
]
