"""Audit of a plan: sampled placements re-checked for all three promises of a planned grasp.

For each returned grasp, ``samples`` placements are drawn (one region row per finger, seeded;
every placement when there are no more than ``samples``). Each placement is checked for:

1. **force closure and quality**: ``Q`` by Qhull (:func:`~reach_icr.geometry.closure.grasp_quality`)
   against ``alpha * Q0``, force closure re-decided by linear programming (HiGHS,
   :func:`~reach_icr.geometry.closure.lp_force_closure`);
2. **each finger against the object**: FCL, the planner's penetration tolerances
   (:class:`~reach_icr.hand.collision.CollisionChecker`);
3. **finger against finger** (and the palm and resting fingers): coal through Pinocchio's
   GeometryModel (:class:`~reach_icr.hand.recheck.CoalRecheck`), a collision path independent
   of the one that pruned the regions; a distance below the clearance margin is a contact,
   below zero an overlap.

A parallel-jaw grasp promises something else: any palm error within its palm-pose tolerance
closes the jaws on a pair of its regions. So its audit draws ``samples`` palm errors within the
tolerance (:func:`~reach_icr.planning.jaw_model.perturbations`, errors at the bounds included),
closes the jaws from each (:func:`~reach_icr.planning.jaw_model.close_jaws`) and checks the
same three properties of the grasp it gets, plus that its contacts lie in the regions
(``outside_regions``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .. import defaults
from ..errors import InvalidParameterError
from ..geometry.closure import grasp_quality, lp_force_closure
from ..geometry.wrenches import primitive_wrenches
from ..hand.collision import CollisionChecker, HandCollisionModel
from ..hand.model import Hand, load_hand
from ..hand.recheck import CoalRecheck
from .jaw_model import close_jaws, inverse_transforms, jaw_geometry, perturbations, perturbed_palms
from .scene import load_surface

__all__ = ["GraspAudit", "PlanAudit", "audit_plan"]


@dataclass(frozen=True)
class GraspAudit:
    """Audit of one planned grasp."""

    rank: int
    """Rank of the grasp audited."""
    n_checked: int
    """Placements checked."""
    exhaustive: bool
    """Whether those are every placement of the regions."""
    fc_fraction: float
    """Fraction that is force closure (Qhull ``Q > 0``)."""
    quality_fraction: float
    """Fraction with ``Q >= alpha * Q0``."""
    worst_quality: float
    """Lowest ``Q`` seen."""
    lp_disagreements: int
    """Placements where Qhull and the LP disagree on force closure."""
    object_collisions: int
    """Placements where a finger penetrates the object beyond its tolerance."""
    finger_contacts: int
    """Placements where two fingers, or a finger and the palm or a resting finger, are closer
    than the clearance margin (coal)."""
    finger_overlaps: int
    """Of those, placements where they overlap (distance < 0)."""
    min_finger_distance: float
    """Smallest finger-finger / finger-palm distance seen [m]."""
    outside_regions: int = 0
    """Parallel jaw: palm errors whose closing is invalid or touches a point outside the regions
    (always 0 for other hands, whose placements are drawn from the regions)."""

    @property
    def sound(self) -> bool:
        """Every checked placement kept all three promises."""
        return (
            self.fc_fraction == 1.0
            and self.quality_fraction == 1.0
            and self.object_collisions == 0
            and self.finger_contacts == 0
            and self.outside_regions == 0
        )

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {**self.__dict__, "sound": self.sound}


@dataclass(frozen=True)
class PlanAudit:
    """Result of :func:`audit_plan`."""

    grasps: tuple
    """One :class:`GraspAudit` per returned grasp, by rank."""
    samples: int
    """Placements asked for per grasp."""
    margin: float
    """Clearance margin [m]."""
    seed: int
    """Seed of the samples."""
    time_s: float
    """Wall time [s]."""

    @property
    def sound(self) -> bool:
        """Every audited grasp is sound."""
        return all(g.sound for g in self.grasps)

    def to_dict(self) -> dict:
        """JSON-ready dict (the plan JSON's ``audit``)."""
        return {
            "samples": self.samples, "margin": self.margin, "seed": self.seed, "time_s": self.time_s,
            "sound": self.sound, "grasps": [g.to_dict() for g in self.grasps],
        }

    def summary(self) -> str:
        """One line per grasp, for the CLI."""
        out = []
        for g in self.grasps:
            out.append(
                f"audit rank {g.rank}: {g.n_checked} placements{' (all)' if g.exhaustive else ''}: "
                f"FC {100 * g.fc_fraction:.1f}%, Q >= alpha*Q0 {100 * g.quality_fraction:.1f}%, "
                f"object collisions {g.object_collisions}, finger contacts {g.finger_contacts} "
                f"(overlaps {g.finger_overlaps}, min distance {1000 * g.min_finger_distance:.2f} mm)"
                + (f", contacts outside the regions {g.outside_regions}" if g.outside_regions else "")
            )
        return "\n".join(out)


def _rows(sizes, samples, rng) -> tuple[np.ndarray, bool]:
    total = int(np.prod([int(s) for s in sizes], dtype=object))
    if total <= samples:
        return np.indices(sizes).reshape(len(sizes), -1).T, True
    return np.column_stack([rng.integers(0, s, size=samples) for s in sizes]), False


def _audit_grasp(grasp, wset, checker, recheck, alpha, samples, rng, margin) -> GraspAudit:
    rows, exhaustive = _rows(grasp.sizes, samples, rng)
    contacts = np.column_stack([f.region[rows[:, i]] for i, f in enumerate(grasp.fingers)])
    q, fc, disagree, ok_q = _quality_checks(wset, contacts, alpha, grasp.quality)
    T = grasp.transform_object_to_palm
    free: dict = {}
    obj_hits = contacts_n = overlaps = 0
    dmin = np.inf
    for r in rows:
        hit = False
        for i, f in enumerate(grasp.fingers):
            key = (i, int(r[i]))
            if key not in free:
                free[key] = checker.finger_free(f.name, f.configurations[r[i]], T)
            hit |= not free[key]
        obj_hits += int(hit)
        d = recheck.min_distance({f.name: f.configurations[r[i]] for i, f in enumerate(grasp.fingers)})
        dmin = min(dmin, d)
        contacts_n += int(d < margin)
        overlaps += int(d < 0)
    n = max(len(rows), 1)
    return GraspAudit(
        rank=grasp.rank, n_checked=len(rows), exhaustive=exhaustive, fc_fraction=float(fc.sum() / n),
        quality_fraction=float(ok_q.sum() / n), worst_quality=float(q.min()) if len(q) else float("nan"),
        lp_disagreements=disagree, object_collisions=obj_hits, finger_contacts=contacts_n,
        finger_overlaps=overlaps, min_finger_distance=float(dmin),
    )


def _quality_checks(wset, contacts, alpha, q0):
    """``(Q (m,), force closure by Qhull (m,), LP disagreements, Q >= alpha * Q0 (m,))``."""
    ws = wset.wrenches[contacts].reshape(len(contacts), -1, wset.wrench_dim)
    q = np.array([grasp_quality(w) for w in ws])
    fc = q > defaults.FACET_TOL
    fc_lp = np.concatenate([lp_force_closure(ws[s : s + 256])[0] for s in range(0, len(ws), 256)]) if len(ws) else fc
    disagree = int(np.sum((fc_lp != fc) & (np.abs(q) > 1e-7)))
    return q, fc, disagree, q >= alpha * q0 * (1 - defaults.QUALITY_RTOL) - 1e-12


@dataclass(frozen=True, eq=False)
class _JawAuditTools:
    """What the jaw audit checks with (the same as the other hands' audit)."""

    wset: object
    checker: CollisionChecker
    recheck: CoalRecheck
    alpha: float
    margin: float


def _audit_jaw_grasp(grasp, hand, obj, tools: _JawAuditTools, samples: int, seed: int) -> GraspAudit:
    """Palm errors within the tolerance, the jaws closed from each (module docstring)."""
    wset, checker, recheck, alpha, margin = tools.wset, tools.checker, tools.recheck, tools.alpha, tools.margin
    jaw = jaw_geometry(hand)
    tol = grasp.parallel_jaw["palm_pose_tolerance"]
    t, r = 1e-3 * tol["translation_mm"], np.radians(tol["rotation_deg"])
    palms = perturbed_palms(grasp.palm_in_object, jaw.tcp, perturbations(samples, t, r, seed=seed))
    cl = close_jaws(jaw, obj.points, inverse_transforms(palms))
    inside = np.zeros((2, obj.n_points), bool)
    for k, f in enumerate(grasp.fingers):
        inside[k, f.region] = True
    ok = cl.valid & inside[0][np.maximum(cl.contacts[:, 0], 0)] & inside[1][np.maximum(cl.contacts[:, 1], 0)]
    contacts = cl.contacts[ok]
    q, fc, disagree, ok_q = _quality_checks(wset, contacts, alpha, grasp.quality)
    obj_hits = contacts_n = overlaps = 0
    dmin = np.inf
    for palm, qq, sh in zip(palms[ok], cl.q[ok], cl.shift[ok], strict=True):
        T = palm.copy()
        T[:3, 3] += palm[:3, :3] @ (jaw.axis * sh)  # the coupled jaws centre on the contacts
        Ti = np.linalg.inv(T)
        free = checker.static_free(Ti) and all(checker.finger_free(f, [x], Ti) for f, x in zip(hand.fingers, qq))
        obj_hits += int(not free)
        d = recheck.min_distance({f.name: np.array([x]) for f, x in zip(hand.fingers, qq, strict=True)})
        dmin = min(dmin, d)
        contacts_n += int(d < margin)
        overlaps += int(d < 0)
    n = max(len(palms), 1)
    return GraspAudit(
        rank=grasp.rank, n_checked=len(palms), exhaustive=False, fc_fraction=float(fc.sum() / n),
        quality_fraction=float(ok_q.sum() / n), worst_quality=float(q.min()) if len(q) else float("nan"),
        lp_disagreements=disagree, object_collisions=obj_hits, finger_contacts=contacts_n,
        finger_overlaps=overlaps, min_finger_distance=float(dmin), outside_regions=int((~ok).sum()),
    )


def audit_plan(result, samples: int = 200, object=None, hand=None, seed: int = defaults.SEED,
               margin: float | None = None) -> PlanAudit:
    """Re-check sampled placements of every grasp of a plan (module docstring).

    Args:
        result: a :class:`~reach_icr.planning.planner.PlanResult`.
        samples: placements per grasp (all of them when the regions allow no more).
        object: the object planned on (built-in name, path or ``SurfaceModel``); the result's
            object name if ``None`` (built-in objects). ``object_scale`` of the plan is applied.
        hand: the hand (name, ``.toml`` path or ``Hand``); the result's hand name if ``None``.
        seed: seed of the samples.
        margin: clearance margin [m] for finger contacts (default: the plan's ``finger_clearance``).

    Returns:
        A frozen :class:`PlanAudit`.
    """
    t0 = time.perf_counter()
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
        raise InvalidParameterError(f"audit samples must be an integer >= 1, got {samples!r}")
    s = result.settings  # the plan's own settings, from its recorded parameters
    margin = s.collision.finger_clearance if margin is None else float(margin)
    if not isinstance(hand, Hand):
        hand = load_hand(result.hand_name if hand is None else hand, fingers=list(result.finger_names))
    elif tuple(hand.finger_names) != tuple(result.finger_names):
        hand = hand.select(list(result.finger_names))
    # the planner's own surface (a mesh file's sampled one, the plan's scale), so indices agree
    obj = load_surface(result.object_name if object is None else object, hand, s)
    c = s.contact
    wset = primitive_wrenches(obj, mu=c.mu, n_edges=c.edges, n_layers=c.layers, normal_ray=c.normal_ray,
                              contact=c.kind, mu_torsion=c.mu_torsion)
    cs = s.collision
    checker = CollisionChecker(hand, obj, model=HandCollisionModel.of(
        hand, cs.link_penetration, cs.tip_penetration, s.seed, cs.always_colliding_samples,
        cs.always_colliding_fraction))
    recheck = CoalRecheck(hand)
    rng = np.random.default_rng(seed)
    alpha = s.icr.alpha
    if result.parameters.get("gripper") == "parallel_jaw":
        tools = _JawAuditTools(wset, checker, recheck, alpha, margin)
        grasps = tuple(_audit_jaw_grasp(g, hand, obj, tools, int(samples), int(rng.integers(1 << 31)))
                       for g in result.results)
    else:
        grasps = tuple(
            _audit_grasp(g, wset, checker, recheck, alpha, int(samples), rng, margin) for g in result.results
        )
    return PlanAudit(grasps=grasps, samples=int(samples), margin=float(margin), seed=int(seed),
                     time_s=time.perf_counter() - t0)
