"""Pose scores, written once: a registry of :class:`Score` by name.

A score ranks confirmed poses (:meth:`Score.final`). Because every stage only removes points,
the same score computed on earlier, larger sets bounds the final one from above; the planner
uses those bounds to order poses and to skip poses that cannot beat the current ``top``-th best
(:meth:`Score.bound`, :meth:`Score.icr_bound`). :meth:`Score.estimate` only orders poses.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError

__all__ = ["SCORES", "Score", "get_score", "tolerance_bound_mm"]


def _volume(sizes: Sequence[float]) -> float:
    return float(np.prod(np.asarray(sizes, dtype=float)))


def _smallest(sizes: Sequence[float]) -> float:
    return float(min(sizes))


@dataclass(frozen=True)
class Score:
    """One pose score."""

    name: str
    """Registry key (the ``score`` setting)."""
    doc: str
    """What it measures."""
    of_sizes: Callable[[Sequence[float]], float] | None
    """Score of region sizes (``None``: the score does not depend on sizes)."""
    of_tolerance: bool = False
    """The score is the smallest finger tolerance [mm] (:mod:`reach_icr.icr.measures`)."""

    def final(self, sizes: Sequence[int], quality: float, tolerances_mm: Sequence[float] | None = None) -> float:
        """The score of a confirmed pose (region ``sizes``, initial quality ``Q0``, per-finger
        tolerances [mm])."""
        if self.of_tolerance:
            return float(min(tolerances_mm))
        return float(quality) if self.of_sizes is None else self.of_sizes(sizes)

    def estimate(self, counts: Sequence[float]) -> float:
        """An estimate from per-finger counts, for ordering poses (size-free scores use the volume)."""
        return (self.of_sizes or _volume)(counts)

    def bound(self, candidate_counts: Sequence[int]) -> float:
        """Upper bound of :meth:`final` from the candidate counts of a pose (``inf``: none)."""
        return math.inf if self.of_sizes is None or self.of_tolerance else self.of_sizes(candidate_counts)

    def icr_bound(self, icr, extended: bool, bound: float) -> float:
        """Upper bound of :meth:`final` once the initial regions are known.

        Confirmation only removes points from the regions, so their score bounds it; an
        extension can add points, so with one the candidate bound ``bound`` stays.
        """
        if self.of_tolerance:  # pruning a region only shrinks its tolerances (tolerance_bound_mm)
            return bound if extended else tolerance_bound_mm(icr.wrench_set.obj, icr.regions, icr.grasp)
        if self.of_sizes is None:
            return float(icr.quality)
        if extended:
            return bound
        return float(icr.volume) if self.of_sizes is _volume else self.of_sizes(icr.sizes)


def tolerance_bound_mm(obj, regions, contacts) -> float:
    """Smallest over fingers of its region's largest tolerance [mm] (the tolerance at
    :func:`~reach_icr.icr.measures.region_centre`): bounds the tolerance of any sub-region around
    any of its points, so of the regions after confirmation and clearance around the planner's
    centre. (A sub-region has more points outside, so its distance to the nearest outside point
    is no larger, and fewer points inside.) A region covering its whole connected surface gives
    no bound (``inf``).
    """
    from ..icr.measures import region_centre, region_depths, region_tolerance

    out = math.inf
    for r, c in zip(regions, contacts, strict=True):
        if not np.all(np.isfinite(region_depths(obj, r))):
            continue
        out = min(out, 1e3 * region_tolerance(obj, r, region_centre(obj, r, int(c))))
    return float(out)


#: The pose scores by name.
SCORES: dict[str, Score] = {
    s.name: s
    for s in (
        Score("volume", "product of the region sizes", _volume),
        Score("min_region", "smallest region size", _smallest),
        Score("quality", "Q0 of the initial grasp", None),
        Score("tolerance", "smallest finger tolerance [mm]: how far every fingertip may miss", _volume, True),
    )
}
assert tuple(SCORES) == defaults.PLAN_SCORES, "defaults.PLAN_SCORES lists the registry's names"


def get_score(name: str) -> Score:
    """The :class:`Score` registered as ``name``.

    Raises:
        InvalidParameterError: no such score.
    """
    try:
        return SCORES[name]
    except KeyError:
        raise InvalidParameterError(f"unknown score '{name}': use one of {', '.join(SCORES)}") from None
