"""Typed records passed between the planner's stages (:mod:`reach_icr.planning.stages`).

Each stage takes and returns these frozen records instead of tuples; their attributes give shapes
and units. :class:`Attainability` is the one mutable memo: what IK and collision said per
``(finger, point)`` at one pose, which feeds the grasp search back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..hand.reach import CandidateMask
from ..icr.regions import ICRResult
from .poses import PalmPose

__all__ = [
    "Attainability",
    "AttainedGrasp",
    "ClearedRegions",
    "ConfirmedRegions",
    "FilteredPose",
    "InitialGrasp",
    "PoseCandidate",
    "ProbedPose",
]


@dataclass(frozen=True, eq=False)
class PoseCandidate:
    """A palm pose clear of the object, with its coarse candidate estimate."""

    pose: PalmPose
    """The pose."""
    object_to_palm: np.ndarray
    """``(4, 4)`` [m]: inverse of ``pose.palm_in_object``."""
    estimate: float
    """Score estimate from the coarse filter's candidate counts (orders the poses)."""


@dataclass(frozen=True, eq=False)
class FilteredPose:
    """A pose where every finger has candidates."""

    pose: PalmPose
    """The pose."""
    object_to_palm: np.ndarray
    """``(4, 4)`` [m]."""
    candidates: CandidateMask
    """The full reachability filter's result."""
    bound: float
    """Upper bound of the pose's score from the candidate counts."""


class Attainability:
    """What IK + collision said about ``(finger row, point)`` pairs at one pose: a joint vector
    ``(k,)`` [rad or m] when attained, ``None`` when not. Feeds the grasp search (the probe's
    seeds) and shrinks its mask."""

    def __init__(self, known: dict | None = None):
        self.known: dict[tuple[int, int], np.ndarray | None] = dict(known or {})

    def copy(self) -> Attainability:
        return Attainability(self.known)

    def attained(self, n_fingers: int) -> list[np.ndarray]:
        """Per finger, the sorted points known to be attainable."""
        return [np.array(sorted(p for (fi, p), q in self.known.items() if fi == f and q is not None), np.int64)
                for f in range(n_fingers)]

    def failed(self) -> list[tuple[int, int]]:
        """``(finger row, point)`` pairs known to be unattainable."""
        return [key for key, q in self.known.items() if q is None]


@dataclass(frozen=True, eq=False)
class ProbedPose:
    """A filtered pose after the attainability probe."""

    filtered: FilteredPose
    """The pose and its candidates."""
    estimate: float
    """Score estimate: candidate counts times the probe's success rate per finger."""
    attainability: Attainability
    """The probe's IK results (its seeds)."""


@dataclass(frozen=True, eq=False)
class AttainedGrasp:
    """A force-closure grasp whose contacts IK and collision confirmed, and the mask it was found in."""

    grasp: np.ndarray
    """``(n,)`` int: one contact per finger."""
    configurations: tuple
    """Per finger, ``(k,)`` joint values at the contact [rad or m]."""
    mask: np.ndarray
    """``(n, N)`` bool: the candidate mask less the contacts found unattainable (shrunk)."""
    icr: ICRResult | None = None
    """Its regions grown within :attr:`mask`, when the search that found it grew them already."""


@dataclass(frozen=True, eq=False)
class InitialGrasp:
    """An attainable force-closure grasp at a pose, and its initial regions."""

    filtered: FilteredPose
    """The pose and its candidates."""
    configurations: tuple
    """Per finger, ``(k,)`` joint values at the initial contact [rad or m]."""
    mask: np.ndarray
    """``(n, N)`` bool: the candidate mask less the contacts found unattainable (shrunk)."""
    icr: ICRResult
    """The initial regions, grown within :attr:`mask`."""
    bound: float
    """Upper bound of the pose's score once the regions are known."""


@dataclass(frozen=True, eq=False)
class ConfirmedRegions:
    """The regions of an initial grasp after extension and IK/collision confirmation."""

    initial: InitialGrasp
    """Where they come from."""
    regions: tuple
    """``n`` sorted int arrays: the confirmed regions."""
    configurations: tuple
    """``n`` arrays ``(m_i, k_i)`` [rad or m]: one joint vector per region point."""
    grown_sizes: tuple
    """Points per region before confirmation (after extension, if any)."""

    @property
    def icr_volume(self) -> int:
        """Volume of the regions before confirmation (after extension, if any)."""
        return math.prod(self.grown_sizes)

    @property
    def sizes(self) -> list[int]:
        """Points per confirmed region."""
        return [len(r) for r in self.regions]


@dataclass(frozen=True, eq=False)
class ClearedRegions:
    """Confirmed regions made jointly attainable: every pair of points of two fingers, and every
    point against the palm and the resting fingers, clear by the margin
    (:mod:`reach_icr.hand.clearance`)."""

    confirmed: ConfirmedRegions
    """Where they come from."""
    regions: tuple
    """``n`` sorted int arrays: the pairwise-clear regions (sub-regions of the confirmed ones)."""
    configurations: tuple
    """``n`` arrays ``(m_i, k_i)`` [rad or m]: one joint vector per region point (re-seeded
    points carry their new one)."""
    initial_configurations: tuple
    """Per finger, ``(k,)`` joint values at the initial contact [rad or m]."""
    report: dict
    """``finger_collisions`` of the plan JSON: ``checked`` (point pairs), ``colliding`` (0),
    how they were decided, conflicts before, re-seeded and removed points, margin (the time is
    the plan's ``timing_s["clearance"]``)."""

    @property
    def initial(self) -> InitialGrasp:
        """The initial grasp."""
        return self.confirmed.initial

    @property
    def sizes(self) -> list[int]:
        """Points per region."""
        return [len(r) for r in self.regions]
