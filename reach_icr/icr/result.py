"""The result of :func:`~reach_icr.icr.regions.compute_icr`: independent contact regions around
one grasp, with their measures and their audit.

An :class:`ICRResult` is what the extension methods (:mod:`reach_icr.icr.extension`) and the
planner start from; :meth:`ICRResult.audit` re-checks its claim by sampling placements."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .. import defaults
from ..geometry.closure import GraspHull
from ..geometry.wrenches import WrenchSet
from .audit import Audit, audit_regions
from .choices import INCLUSION_TESTS

__all__ = ["ICRResult"]


class RegionCounts:
    """``sizes`` and ``volume`` of a result whose ``regions`` are per-finger index arrays."""

    regions: tuple

    @property
    def sizes(self) -> tuple:
        """Number of points per region."""
        return tuple(len(r) for r in self.regions)

    @property
    def volume(self) -> int:
        """Product of the region sizes (placements the regions allow)."""
        return int(np.prod([int(s) for s in self.sizes], dtype=object))


@dataclass(frozen=True, eq=False)
class ICRResult(RegionCounts):
    """Independent contact regions around one initial grasp."""

    wrench_set: WrenchSet
    """Primitive wrenches the regions were computed with (object and contact model)."""
    grasp: np.ndarray
    """``(n,)`` int: initial contact point per finger."""
    quality: float
    """``Q0``: quality of the initial grasp."""
    alpha: float
    """Regions guarantee ``Q >= alpha * Q0``."""
    test: str
    """Inclusion test used: ``paper``, ``vertex`` or ``convex``."""
    regions: tuple
    """``n`` sorted int arrays: the point indices of each finger's region."""
    hull: GraspHull = field(repr=False)
    """Hull of the initial grasp's wrenches."""
    timing_s: dict = field(default_factory=dict)
    """Seconds: ``hull`` (hull and planes), ``growth``, ``icr`` (their sum, per grasp) and
    ``qhull`` (the part of ``hull`` spent in Qhull itself)."""
    tests_run: int = 0
    """Point inclusion tests evaluated during growth."""


    @property
    def threshold(self) -> float:
        """``alpha * Q0``."""
        return self.alpha * self.quality

    @functools.cached_property
    def area_mm2(self) -> tuple:
        """Per finger: surface area its region covers [mm^2] (2D: contour length [mm]); see
        :mod:`reach_icr.icr.measures`."""
        from .measures import region_area

        obj = self.wrench_set.obj
        return tuple(1e3 ** (obj.dim - 1) * region_area(obj, r) for r in self.regions)

    @functools.cached_property
    def tolerance_mm(self) -> tuple:
        """Per finger: radius of the largest geodesic disc around its initial contact that lies in
        its region [mm]: how far the fingertip may miss; see :mod:`reach_icr.icr.measures`."""
        from .measures import region_tolerance

        obj = self.wrench_set.obj
        return tuple(1e3 * region_tolerance(obj, r, int(c)) for r, c in zip(self.regions, self.grasp))

    @property
    def sound_by_construction(self) -> bool:
        """Whether the inclusion test carries a proof (``vertex``, ``convex``)."""
        return INCLUSION_TESTS.get(self.test).sound

    def audit(self, samples: int = defaults.AUDIT_SAMPLES, seed: int = defaults.SEED, **kw) -> Audit:
        """Audit the regions against ``Q >= alpha * Q0`` (see :func:`audit_regions`)."""
        return audit_regions(self.wrench_set, self.regions, self.threshold, samples, seed, **kw)

    def to_dict(self) -> dict:
        """JSON-ready dict with ``grasp``, ``quality``, ``alpha``, ``test``, ``regions``,
        ``volume``, ``area_mm2``, ``tolerance_mm`` and ``timing_s``."""
        return {
            "grasp": self.grasp.tolist(),
            "quality": self.quality,
            "alpha": self.alpha,
            "test": self.test,
            "regions": [r.tolist() for r in self.regions],
            "volume": self.volume,
            "area_mm2": list(self.area_mm2),
            "tolerance_mm": list(self.tolerance_mm),
            "timing_s": dict(self.timing_s),
        }
