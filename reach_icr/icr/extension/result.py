"""What an extension returns: :class:`ExtensionResult`, and the record each method hands back."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

from ... import defaults
from ...errors import InvalidParameterError
from ..regions import Audit, ICRResult, audit_regions
from ..result import RegionCounts


@dataclass(frozen=True, eq=False)
class ExtensionResult(RegionCounts):
    """Extended independent contact regions."""

    method: str
    """``paper`` (Algorithms 3-5, not certified) or ``certified``."""
    criterion: str
    """``quality`` (promise ``Q >= alpha * Q0``) or ``fc`` (promise ``Q > 0``)."""
    regions: tuple
    """``n`` sorted int arrays: point indices per finger, each a superset of the initial region."""
    initial: ICRResult = field(repr=False)
    """The initial regions the extension started from."""
    threshold: float
    """Quality the audit holds the regions to: ``alpha * Q0`` or 0 under ``fc``."""
    timing_s: dict = field(default_factory=dict)
    """Seconds: ``extension`` (total) and its parts."""
    details: dict = field(default_factory=dict)
    """JSON-ready diagnostics (search-region case per finger, cones, moves...)."""


    def audit(self, samples: int = defaults.AUDIT_SAMPLES, seed: int = defaults.SEED, **kw) -> Audit:
        """Audit the regions against :attr:`threshold` (see :func:`~reach_icr.icr.regions.audit_regions`)."""
        return audit_regions(self.initial.wrench_set, self.regions, self.threshold, samples, seed, **kw)

    def to_dict(self) -> dict:
        """JSON-ready dict with ``method``, ``regions``, ``volume`` and ``timing_s``."""
        return {
            "method": self.method,
            "regions": [r.tolist() for r in self.regions],
            "volume": self.volume,
            "timing_s": dict(self.timing_s),
        }


@dataclass(frozen=True)
class MethodOutput:
    """What one extension method computes, before the initial regions are merged in."""

    regions: tuple
    """``n`` sorted int arrays: point indices per finger."""
    timing_s: dict
    """Seconds per part of the method, and ``extension`` (its total)."""
    details: dict
    """JSON-ready diagnostics of the method (see :attr:`ExtensionResult.details`)."""


@dataclass(frozen=True)
class ExtensionOptions:
    """Tuning of :func:`~reach_icr.icr.extension.extend_icr` (keywords of the same names)."""

    tol: float = defaults.EXT_CONE_TOL
    """``paper``: cone/plane membership tolerance, relative to the wrench scale [-]."""
    update_m: bool = True
    """``paper``: recompute ``M_i`` after extending region ``i`` (interpretation 2)."""
    rounds: int = defaults.EXT_ROUNDS
    """``certified``: passes over the fingers [count]."""
    max_depth: int = defaults.EXT_MAX_DEPTH
    """``certified``: refinement depth of a cone [count]."""
    max_cones: int = defaults.EXT_MAX_CONES
    """``certified``: cap on the number of cones of the cover [count]."""
    convex: bool | str = "auto"
    """``certified``: convex combinations may serve a cone: True, False or ``'auto'`` (3D wrench space)."""
    exact: bool | str = "auto"
    """``certified``: exhaustive-proof phase: True, False or ``'auto'`` (3D wrench space)."""
    exact_limit: int = defaults.EXT_EXACT_LIMIT
    """``certified`` exact phase: largest product of the other regions checked per candidate [count]."""
    exact_max_tests: int = defaults.EXT_EXACT_MAX_TESTS
    """``certified`` exact phase: candidates checked exhaustively at most [count]."""
    n_dirs: int = defaults.EXT_DIRECTIONS
    """``certified`` exact phase: sampled directions of the quick rejection [count]."""
    grasp_space: bool | str = "auto"
    """``certified`` on a planar object: the largest valid grasp-space box containing the initial regions:
    True, False (cone and exact phases) or ``'auto'`` (planar, 2 to 4 fingers, no candidate mask)."""

    @classmethod
    def from_keywords(cls, keywords: dict) -> ExtensionOptions:
        """The options named in ``keywords`` (integers coerced), the defaults for the others.

        Raises:
            InvalidParameterError: an unknown keyword, or a count that is not an integer.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(keywords) - known)
        if unknown:
            raise InvalidParameterError(
                f"unknown extension option(s) {', '.join(unknown)}: use {', '.join(sorted(known))}")
        opts = cls(**keywords)
        ints = {}
        for k in ("rounds", "max_depth", "max_cones", "exact_limit", "exact_max_tests", "n_dirs"):
            try:
                ints[k] = int(getattr(opts, k))
            except (TypeError, ValueError):
                raise InvalidParameterError(f"{k} must be an integer, got {getattr(opts, k)!r}") from None
        return replace(opts, **ints)
