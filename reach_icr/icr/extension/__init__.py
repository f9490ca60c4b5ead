"""Extending independent contact regions: the seed paper's Algorithms 3-5, and a certified method.

Both methods start from an :class:`~reach_icr.icr.regions.ICRResult` and return regions that contain
the initial ones (``R_i subset R_i+``). Notation: ``W`` the primitive wrenches of the initial
grasp, ``CH(W)`` their hull with facets ``a_k . x <= b_k`` (``a_k`` unit), ``Q0 = min b_k``,
``r = alpha * Q0``; ``W_p`` the ``m`` primitive wrenches of surface point ``p``; ``CC(X)`` the
convex cone of ``X`` (apex at the origin); ``h_p(u) = max_j u . w_pj`` the support function.

The methods are named in :data:`reach_icr.icr.choices.EXTENSION_METHODS`. Modules:

- :mod:`.paper`: method ``paper`` (Algorithms 3-5, every interpretation with its reason; not sound);
- :mod:`.search_region`: one finger's search region of ``paper`` and its inclusion test;
- :mod:`.gauge`: the exact, fast hull-case combination test of ``paper`` (gauge, batched simplex, LP);
- :mod:`.cones`: convex cones and hulls with explicit degenerate cases;
- :mod:`.certified`: method ``certified`` (conic cover lemma, hand-offs, refinement; planar box);
- :mod:`.exact`: the certified exhaustive-proof phase;
- :mod:`.planes`: facet groups and per-group margins shared by both methods;
- :mod:`.result`: :class:`ExtensionResult`, :class:`ExtensionOptions` and each method's output record.

The proofs are in ``docs/soundness.md`` and ``docs/extension.md``.
"""

from __future__ import annotations

import numpy as np

from ... import defaults
from ...errors import InvalidParameterError
from ..choices import CRITERIA, EXTENSION_METHODS
from ..regions import ICRResult
from .certified import extend_certified
from .paper import extend_paper
from .result import ExtensionOptions, ExtensionResult, MethodOutput

__all__ = ["ExtensionOptions", "ExtensionResult", "extend_icr"]

#: The implementation of each registered method (``EXTENSION_METHODS`` holds the names).
_RUN = {"paper": extend_paper, "certified": extend_certified}
assert tuple(_RUN) == EXTENSION_METHODS.names, "every registered extension method has an implementation"


def _check_common(icr, method, criterion, candidate_mask):
    """Validate the inputs; returns the candidate mask as ``(n, N)`` bool, or None."""
    if not isinstance(icr, ICRResult):
        raise InvalidParameterError(
            f"extend_icr needs an ICRResult from compute_icr, got {type(icr).__name__}")
    EXTENSION_METHODS.check(method)
    CRITERIA.check(criterion)
    n, N = len(icr.grasp), icr.wrench_set.obj.n_points
    if candidate_mask is None:
        return None
    mask = np.asarray(candidate_mask)
    if mask.shape != (n, N):
        raise InvalidParameterError(f"candidate_mask must have shape ({n}, {N}), got {mask.shape}")
    mask = mask.astype(bool)
    for i, reg in enumerate(icr.regions):
        if not mask[i, reg].all():
            bad = int(reg[~mask[i, reg]][0])
            raise InvalidParameterError(
                f"point {bad} of initial region {i} is outside its candidate mask; compute the "
                "initial regions with the same candidate_mask")
    return mask


def extend_icr(
    icr: ICRResult,
    method: str = defaults.EXTENSION_METHOD,
    candidate_mask=None,
    criterion: str = defaults.EXTENSION_CRITERION,
    **options,
) -> ExtensionResult:
    """Extend independent contact regions beyond the initial ones.

    Args:
        icr: initial regions (:func:`~reach_icr.icr.regions.compute_icr`).
        method: ``paper`` (Algorithms 3-5 of the seed paper, not certified: audit it) or
            ``certified`` (every placement keeps the promise; needs a sound initial test).
        candidate_mask: optional ``(n, N)`` bool: points each finger may use (reachability);
            must contain the initial regions. Points outside never enter, nor are grown through.
        criterion: ``quality`` (promise ``Q >= alpha * Q0``) or ``fc`` (promise ``Q > 0``).
        **options: the tuning of :class:`ExtensionOptions`, by name:
            tol: cone/plane tolerance of the ``paper`` method.
            update_m: ``paper``: recompute ``M_i`` after extending region ``i``.
            rounds: ``certified``: passes over the fingers.
            max_depth: ``certified``: refinement depth of a cone.
            max_cones: ``certified``: cap on the number of cones of the cover.
            convex: ``certified``: let convex combinations serve a cone, ``True``, ``False`` (single
                wrenches only; cheaper, still sound) or ``'auto'`` (convex in a 3D wrench space).
            exact: ``certified``: exhaustive-proof phase, ``True``, ``False`` or ``'auto'`` (3D wrench space).
            exact_limit: largest product of the other regions checked per candidate in that phase.
            exact_max_tests: cap on candidates checked exhaustively.
            n_dirs: directions sampled for the quick rejection of the exact phase.
            grasp_space: ``certified``: on a planar object, return the largest valid grasp-space
                box containing the initial regions (exact, :func:`~reach_icr.icr.grasp_space.optimal_icr`),
                ``True``, ``False`` (cone and exhaustive phases instead) or ``'auto'`` (planar object,
                2 to 4 fingers, no candidate mask).

    Returns:
        An :class:`ExtensionResult`.

    Raises:
        InvalidParameterError: bad ``icr``, ``method``, ``criterion``, mask or option.
        UncertifiedRegionsError: ``certified`` from regions of an unsound initial test.
    """
    mask = _check_common(icr, method, criterion, candidate_mask)
    opts = ExtensionOptions.from_keywords(options)
    out: MethodOutput = _RUN[method](icr, mask, criterion, opts)
    regions = tuple(np.union1d(a, b).astype(np.int64) for a, b in zip(out.regions, icr.regions))
    threshold = icr.threshold if criterion == "quality" else 0.0
    return ExtensionResult(method, criterion, regions, icr, float(threshold), out.timing_s, out.details)
