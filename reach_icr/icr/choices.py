"""The named choices of ICR computation, each a registry of frozen records (one source of names).

- :data:`INCLUSION_TESTS`: how region growth accepts a point (:func:`~reach_icr.icr.regions.compute_icr`).
- :data:`EXTENSION_METHODS`: how regions are extended (:func:`~reach_icr.icr.extension.extend_icr`).
- :data:`CRITERIA`: what a region set promises, ``Q >= alpha * Q0`` or plain force closure.

This module imports nothing of the package but :mod:`reach_icr.registry`, so that settings,
defaults and every front end can read the names without import cycles. The proofs behind the
``sound``/``certified`` flags are in ``docs/soundness.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..registry import Registry

__all__ = ["CRITERIA", "EXTENSION_METHODS", "INCLUSION_TESTS", "Criterion", "ExtensionMethod", "InclusionTest"]


@dataclass(frozen=True)
class InclusionTest:
    """An inclusion test of region growth."""

    name: str
    """Name used by the API, the CLI and the JSON."""
    sound: bool
    """Whether every placement of its regions provably keeps ``Q >= alpha * Q0``."""
    summary: str
    """One line: the acceptance rule."""


@dataclass(frozen=True)
class ExtensionMethod:
    """A method extending the initial regions."""

    name: str
    """Name used by the API, the CLI and the JSON."""
    certified: bool
    """Whether every placement of the extended regions provably keeps the promise."""
    summary: str
    """One line: what it does."""


@dataclass(frozen=True)
class Criterion:
    """What a region set promises of every placement."""

    name: str
    """Name used by the API, the CLI and the JSON."""
    relative: bool
    """True: the promise is ``Q >= alpha * Q0``; False: ``Q > 0`` (force closure)."""
    summary: str
    """One line: the promise."""


INCLUSION_TESTS: Registry[InclusionTest] = Registry("inclusion test")
INCLUSION_TESTS.add(InclusionTest(
    "paper", False, "the seed paper's Algorithm 2: each facet of the finger has some wrench beyond it (not sound)"))
INCLUSION_TESTS.add(InclusionTest(
    "vertex", True, "per hull vertex of the finger, one wrench beyond all its facets (sound)"))
INCLUSION_TESTS.add(InclusionTest(
    "convex", True, "per hull vertex, a convex combination of wrenches beyond all its facets (sound)"))

EXTENSION_METHODS: Registry[ExtensionMethod] = Registry("extension method")
EXTENSION_METHODS.add(ExtensionMethod(
    "paper", False, "the seed paper's Algorithms 3-5: search and discard regions of wrench cones (not sound)"))
EXTENSION_METHODS.add(ExtensionMethod(
    "certified", True, "conic cover / grasp-space box: every placement keeps the promise"))

CRITERIA: Registry[Criterion] = Registry("criterion")
CRITERIA.add(Criterion("quality", True, "every placement has Q >= alpha * Q0"))
CRITERIA.add(Criterion("fc", False, "every placement is force closure (Q > 0)"))
