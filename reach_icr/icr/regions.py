"""Independent contact regions: Algorithm 1 of the seed paper with three inclusion tests.

Given a force-closure grasp with quality ``Q0`` and ``r = alpha * Q0``, each facet ``k`` of the
wrench hull ``CH(W)`` (outward unit normal ``a_k``) gives a shifted plane; a wrench ``w`` lies
beyond it when ``a_k . w >= r``. Region ``i`` grows by breadth-first search over the neighbour
graph from the initial contact ``p_i``, through accepted points only. A point is accepted by:

``paper``
    the seed paper's Algorithm 2: for every facet touching a wrench of finger ``i``, *some*
    primitive wrench of the point lies beyond it. Not sound in general
    (``docs/soundness.md``); audit it.
``vertex``
    for every hull vertex ``v`` owned by finger ``i``, *one* primitive wrench of the point lies
    beyond all facets incident to ``v`` at once. Sound: the normal cones of the vertices cover
    every direction, so every placement's hull contains the ball of radius ``r``.
``convex``
    like ``vertex``, but a *convex combination* of the point's primitive wrenches may serve each
    vertex. Sound for the same reason (the combination lies in the placement's hull) and never
    smaller than ``vertex``. Decided exactly: single wrenches and pairs in closed form, the
    rest by a small matrix game per (point, vertex), solved in the compiled kernel
    (:mod:`~reach_icr.icr.convex_kernel`, its stages in :mod:`~reach_icr.icr.convex_stages`: dense
    simplex of :mod:`~reach_icr.icr.matrix_game`, certificates re-checked with a margin)
    and, for games too close to call or without numba, by the reference's block-diagonal HiGHS
    LP (``docs/soundness.md``).

The proofs use only that a placement's hull contains each placed point's primitive wrenches, so
they hold for any finite primitive set per point, whatever the contact model (point or soft,
``docs/contact-models.md``).

Every result can audit itself (:meth:`ICRResult.audit`): finger placements are drawn from the
regions (all of them when few enough), their quality is computed with Qhull and their force
closure re-decided by linear programming.
"""

from __future__ import annotations

import functools
import time
import weakref

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError, NoGraspFoundError, NotForceClosureError
from ..geometry.closure import GraspHull, grasp_hull, grasp_quality
from ..geometry.wrenches import WrenchSet
from ..jit import frozen, numba_enabled
from .audit import Audit, audit_regions
from .choices import INCLUSION_TESTS
from .growth_reference import finger_planes, gather_neighbors, grow_reference
from .result import ICRResult

__all__ = [
    "Audit",
    "ICRResult",
    "audit_regions",
    "check_alpha",
    "compute_icr",
    "gather_neighbors",
    "random_grasp",
]


def check_alpha(alpha) -> float:
    """Validate ``alpha`` in (0, 1].

    Raises:
        InvalidParameterError: not a number in (0, 1].
    """
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"alpha must be a number in (0, 1], got {alpha!r}") from None
    if not (np.isfinite(a) and 0 < a <= 1):
        raise InvalidParameterError(f"alpha must be in (0, 1], got {alpha}")
    return a


_KERNEL_TESTS = ("paper", "vertex", "convex")
#: Relative room the kernel's inherited vertex certificates keep for rounding (a margin's
#: float error is below 1e-14 of the wrench scale).
_CERTIFICATE_SLACK = 1e-11


def _grow_compiled(wrench_set: WrenchSet, g: np.ndarray, hull: GraspHull, r: float, test: str, mask):
    """Regions and test count from the compiled kernel (:mod:`reach_icr.icr.growth_kernel`).

    ``g`` (from ``check_indices``) and the hull's arrays (from :func:`grasp_hull`, either path)
    are passed as they are: they already have the kernel's one signature (writable C-contiguous
    int64, float and bool arrays, the owners read-only; ``tests/test_growth_kernel.py`` checks
    that no second signature is compiled), and converting them cost ~3 us per grasp."""
    from . import growth_kernel

    W, indptr, indices, big = _object_arrays(wrench_set)
    mask = _NO_MASK if mask is None else frozen(mask, bool)
    if test == "convex":  # its own kernel: stages and LPs of growth_reference's convex test
        from . import convex_kernel

        return convex_kernel.grow((W, indptr, indices), g, hull, r, mask)
    ptr, members, tests_run = growth_kernel.grow(
        W, indptr, indices, g, hull.normals, hull.incidence.T, hull.owner, hull.vertices, float(r),
        growth_kernel.TEST_CODES[test], mask, _CERTIFICATE_SLACK * big,
    )
    b = ptr.tolist()
    return tuple([members[b[i]:b[i + 1]] for i in range(len(g))]), int(tests_run)


_NO_MASK = frozen(np.zeros((0, 0), bool), bool)
_kernel_arrays: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _object_arrays(wrench_set: WrenchSet) -> tuple:
    """The object's wrenches and neighbour graph as the kernel takes them (read-only views, made
    once per wrench set), and ``max(1, |w|_max)`` over its wrenches (the scale of the rounding
    the certificates leave room for)."""
    arrays = _kernel_arrays.get(wrench_set)
    if arrays is None:
        obj = wrench_set.obj
        W = frozen(wrench_set.wrenches, float)
        arrays = (W, frozen(obj.neighbor_indptr, np.int64), frozen(obj.neighbor_indices, np.int64),
                  max(1.0, float(np.abs(W).max())) if W.size else 1.0)
        _kernel_arrays[wrench_set] = arrays
    return arrays


@functools.lru_cache(maxsize=64)
def _owners(n: int, m: int) -> np.ndarray:
    """``(n*m,)`` int64, read-only: the finger of each of a grasp's primitive wrenches."""
    return frozen(np.repeat(np.arange(n), m), np.int64)


# ---------------------------------------------------------------------------------------------
def random_grasp(
    wrench_set: WrenchSet,
    n_fingers: int,
    seed: int = defaults.SEED,
    tries: int = defaults.RANDOM_GRASP_TRIES,
    candidates=None,
) -> np.ndarray:
    """A random force-closure grasp: distinct points drawn uniformly until ``Q > 0``.

    Args:
        wrench_set: primitive wrenches of the object.
        n_fingers: number of contacts.
        seed: random seed (the draw is reproducible).
        tries: draws before giving up.
        candidates: optional sequence of ``n_fingers`` index arrays to draw each finger from.

    Raises:
        NoGraspFoundError: no force-closure grasp in ``tries`` draws.
    """
    n = int(n_fingers)
    N = wrench_set.obj.n_points
    if n < 2 or n > N:
        raise InvalidParameterError(f"fingers must be between 2 and {N}, got {n_fingers}")
    rng = np.random.default_rng(seed)
    for _ in range(int(tries)):
        if candidates is None:
            g = rng.choice(N, size=n, replace=False)
        else:
            g = np.array([rng.choice(np.asarray(c)) for c in candidates])
            if len(np.unique(g)) < n:
                continue
        if grasp_quality(wrench_set.of(g)) > defaults.FACET_TOL:
            return g.astype(np.int64)
    raise NoGraspFoundError(
        f"no force-closure {n}-finger grasp on '{wrench_set.obj.name}' in {tries} random draws; "
        "raise mu, or give a grasp with --grasp"
        + ("; two point contacts cannot be force closure in 3D: use soft contacts (--contact soft)"
           if n == 2 and wrench_set.wrench_dim == 6 and wrench_set.contact == "point" else "")
    )


def compute_icr(
    wrench_set: WrenchSet,
    grasp,
    alpha: float = defaults.ALPHA,
    test: str = defaults.TEST,
    candidate_mask=None,
    facet_tol: float = defaults.FACET_TOL,
) -> ICRResult:
    """Independent contact regions around a force-closure grasp (Algorithm 1).

    Args:
        wrench_set: primitive wrenches of the object (:func:`~reach_icr.primitive_wrenches`).
        grasp: ``n`` distinct point indices, one per finger.
        alpha: minimum quality of the regions as a fraction of ``Q0``, in (0, 1].
        test: inclusion test, ``paper``, ``vertex`` (default, sound) or ``convex`` (sound).
        candidate_mask: optional ``(n, N)`` bool: points each finger may use (reachability).
            Points outside the mask never enter, nor are grown through.
        facet_tol: plane-incidence tolerance of the hull.

    Returns:
        An :class:`ICRResult`.

    Raises:
        GraspIndexError: bad indices. InvalidParameterError: bad ``alpha``/``test``/mask.
        NotForceClosureError: the initial grasp is not force closure.
    """
    obj = wrench_set.obj
    g = obj.check_indices(grasp)
    a = check_alpha(alpha)
    INCLUSION_TESTS.check(test)
    n, N, m = len(g), obj.n_points, wrench_set.n_per_point
    mask = None
    if candidate_mask is not None:
        mask = np.asarray(candidate_mask, dtype=bool)
        if mask.shape != (n, N):
            raise InvalidParameterError(f"candidate_mask must have shape ({n}, {N}), got {mask.shape}")
        if not mask[np.arange(n), g].all():
            bad = int(np.flatnonzero(~mask[np.arange(n), g])[0])
            raise InvalidParameterError(f"initial contact {int(g[bad])} of finger {bad} is not in its candidate mask")
    t0 = time.perf_counter()
    hull = grasp_hull(wrench_set.of(g), _owners(n, m), facet_tol=facet_tol)
    if not hull.force_closure:
        raise NotForceClosureError(
            f"initial grasp {g.tolist()} on '{obj.name}' is not force closure (Q = {hull.quality:.3g}: "
            f"{hull.reason}); pick other points or raise mu"
        )
    # the relative slack of the audit's Q >= alpha*Q0 check: at alpha = 1 the initial contacts'
    # own wrenches lie exactly on the radius-Q0 planes, and rounding must not push them out
    r = a * hull.quality * (1 - defaults.QUALITY_RTOL)
    if test in _KERNEL_TESTS and numba_enabled():  # compiled growth, same regions (planes built inside)
        t1 = time.perf_counter()
        regions, tests_run = _grow_compiled(wrench_set, g, hull, r, test, mask)
        t2 = time.perf_counter()
        return ICRResult(wrench_set=wrench_set, grasp=g, quality=float(hull.quality), alpha=a, test=test,
                         regions=regions, hull=hull, tests_run=tests_run,
                         timing_s={"hull": t1 - t0, "growth": t2 - t1, "icr": t2 - t0, "qhull": hull.qhull_s})
    planes = [finger_planes(hull, i) for i in range(n)]
    t1 = time.perf_counter()
    regions, tests_run = grow_reference(wrench_set, g, planes, r, test, mask)
    t2 = time.perf_counter()
    return ICRResult(
        wrench_set=wrench_set,
        grasp=g,
        quality=float(hull.quality),
        alpha=a,
        test=test,
        regions=tuple(regions),
        hull=hull,
        timing_s={"hull": t1 - t0, "growth": t2 - t1, "icr": t2 - t0, "qhull": hull.qhull_s},
        tests_run=tests_run,
    )
