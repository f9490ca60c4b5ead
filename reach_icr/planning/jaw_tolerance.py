"""The palm-pose tolerance of a parallel-jaw grasp: a certified bound on the contacts.

A palm error is a rigid motion ``delta`` applied about the tool centre point ``c``: the palm
moves to ``palm * C * delta * C^-1`` (:func:`~reach_icr.planning.jaw_model.perturbed_palms`).
The tolerance is a pair ``(t, r)``: every error with translation ``|t_delta| <= t`` [m] and
rotation angle ``<= r`` [rad] is allowed.

The certificate
---------------
In the planned palm frame, object point ``i`` is at ``x_i``; in the moved palm's frame it is at
``x_i' = c + R^T (x_i - c) - R^T t_delta``: a motion of at most ``r |x_i - c|`` of its own (a
rotation by ``r`` moves a point by at most ``2 sin(r/2) |x_i - c|``) plus one common to every
point, of length at most ``t``. Each of the point's jaw coordinates ``u, v`` (pad width, pad
height) moves by at most ``d_i = t + r |x_i - c|``; its ``s`` (closing axis) moves by the common
offset plus at most ``ds_i = r |x_i - c|``, and only differences of ``s`` decide the contacts. The
closing model (:func:`~reach_icr.planning.jaw_model.close_jaws`) picks pad 1's contact among the
points inside its rectangle within ``JAW_CONTACT_TOL`` of the smallest ``s``. Hence, for every
error within ``(t, r)``:

- a point can be inside pad ``k``'s rectangle only if it is within ``half_size + d_i`` of the
  pad centre in ``u`` and ``v`` (*possibly inside*); it is inside for sure when within
  ``half_size - d_i`` (*surely inside*);
- up to the common offset, the smallest ``s'`` over the points inside lies in ``[L_1, S_1]``,
  ``L_1 = min(s_i - ds_i)`` over the possibly inside points and ``S_1 = min(s_i + ds_i)`` over
  the surely inside ones, so pad 1 can only touch possibly-inside points with
  ``s_i - ds_i <= S_1 + tol`` (pad 2: the mirror image, largest ``s``);
- points surely inside with ``s_j + ds_j <= L_1 + tol`` are touched for sure. The contact is the
  touched point nearest the pad's centre, whose distance to it moves by at most ``d_i`` too; so
  when such points exist, only touched points with ``dist_i - d_i <= min(dist_j + d_j)`` can be
  the contact. These are the pad's **candidate contacts** ``C_k`` (at ``t = r = 0``: the planned
  contact and any point tied with it);
- the closing is valid (both pads touch, the open jaws start outside the object, the joints
  stay in range) when those conditions hold over the intervals of the extremes (widened by
  ``t`` where the common offset matters: the open pads' start, and the joints of uncoupled jaws;
  coupled jaws' joints follow from the opening, a difference).

``(t, r)`` is **certified** when ``C_1`` lies in ``R_1``, ``C_2`` in ``R_2`` and the closing is
valid for sure. Then every error within it closes the jaws on a pair of ``R_1 x R_2``, and every
such pair is force closure with ``Q >= alpha * Q0`` (the regions' guarantee). The candidate sets
only grow with ``t`` and ``r``, so the certificate is monotone and bisection finds its boundary
(to 1/2^JAW_CERT_STEPS of the cap).

What is sampled
---------------
Clearance of the closed hand from the object is not part of the certificate: it is checked with
FCL on ``JAW_TOL_FCL`` palm errors at the bound (shrinking the bound until they pass), and by the
plan audit (:func:`~reach_icr.planning.audit.audit_plan`) on as many as it is asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .jaw_model import JAW_CONTACT_TOL, _joint_values, close_jaws, inverse_transforms, perturbations, perturbed_palms

__all__ = ["JawFrame", "PalmTolerance", "candidate_contacts", "certified", "palm_pose_tolerance"]

#: Caps of the tolerance search: translation [m] and rotation [rad].
JAW_TOL_TRANSLATION_CAP = 0.01
JAW_TOL_ROTATION_CAP = math.radians(10.0)
#: Bisection steps of the certified boundary (each halves the interval).
JAW_CERT_STEPS = 16
#: Palm errors at the certified bound checked with FCL (palm and closed fingers against the object).
JAW_TOL_FCL = 16
#: Factor the bound shrinks by when an FCL check fails (at most ``JAW_TOL_SHRINKS`` times, then 0).
JAW_TOL_SHRINK = 0.8
JAW_TOL_SHRINKS = 8


@dataclass(frozen=True, eq=False)
class JawFrame:
    """Object points in the jaw coordinates of one palm pose."""

    s: np.ndarray
    """``(n,)`` [m]: coordinate along the closing axis."""
    u: np.ndarray
    """``(n, 2)`` [m]: offset from each pad's centre along the pad width."""
    v: np.ndarray
    """``(n, 2)`` [m]: offset from each pad's centre along the pad height."""
    lever: np.ndarray
    """``(n,)`` [m]: distance to the tool centre point."""


@dataclass(frozen=True)
class PalmTolerance:
    """Result of :func:`palm_pose_tolerance`."""

    translation: float
    """Certified translation [m], together with :attr:`rotation`."""
    rotation: float
    """Certified rotation [rad] about the tool centre point, together with :attr:`translation`."""
    translation_only: float
    """Certified translation with no rotation [m]."""
    rotation_only: float
    """Certified rotation with no translation [rad]."""
    fcl_checked: int
    """Palm errors at the bound whose closed hand FCL found clear of the object."""
    shrinks: int
    """Times the certified bound shrank (by ``JAW_TOL_SHRINK``) for an FCL check to pass."""

    def to_dict(self) -> dict:
        """The plan JSON's ``palm_pose_tolerance``."""
        return {
            "translation_mm": 1e3 * self.translation, "rotation_deg": math.degrees(self.rotation),
            "translation_only_mm": 1e3 * self.translation_only, "rotation_only_deg": math.degrees(self.rotation_only),
            "about": "tool centre point (tcp_in_palm); translation in the palm frame",
            "certified": "contacts (closing model, docs/parallel-jaw.md); object clearance sampled by FCL",
            "samples": int(self.fcl_checked), "fcl_shrinks": int(self.shrinks),
        }


def jaw_frame(jaw, points, palm) -> JawFrame:
    """The :class:`JawFrame` of ``points`` (object frame, ``(n, 3)``) at palm pose ``palm``."""
    X = (np.asarray(points, float) - palm[:3, 3]) @ palm[:3, :3]
    centre = jaw.face0  # pad centres' u, v do not move with the joints (they move along a)
    u = (X @ jaw.u)[:, None] - (centre @ jaw.u)[None, :]
    v = (X @ jaw.v)[:, None] - (centre @ jaw.v)[None, :]
    return JawFrame(X @ jaw.axis, u, v, np.linalg.norm(X - jaw.tcp, axis=1))


def _bounds(jaw, fr: JawFrame, d: np.ndarray, ds: np.ndarray, pad: int, tol: float):
    """Candidate contacts of one pad and the interval of its extreme ``s`` less the common
    offset (``d``: bound on each point's motion, ``ds``: on its motion along ``a`` relative to
    the others): ``(mask, lo, hi)``, or ``None`` when no point is surely inside the rectangle."""
    hw, hh = jaw.half_size
    au, av = np.abs(fr.u[:, pad]), np.abs(fr.v[:, pad])
    possible = (au <= hw + d) & (av <= hh + d)
    sure = (au <= hw - d) & (av <= hh - d)
    if not sure.any():
        return None
    sign = 1.0 if pad == 0 else -1.0  # pad 1 takes the smallest s, pad 2 the largest: s -> sign * s
    s = sign * fr.s
    front_hi = float(np.min(s[sure] + ds[sure]))  # the extreme is at most this...
    front_lo = float(np.min(s[possible] - ds[possible]))  # ...and at least this
    touched = possible & (s - ds <= front_hi + tol)  # possibly within tol of the extreme
    surely = sure & (s + ds <= front_lo + tol)  # within tol of the extreme for every error
    if surely.any():  # the contact is the touched point nearest the pad's centre
        dist = np.hypot(fr.u[:, pad], fr.v[:, pad])
        touched &= dist - d <= float(np.min(dist[surely] + d[surely]))
    lo, hi = (front_lo, front_hi) if pad == 0 else (-front_hi, -front_lo)
    return touched, lo, hi


def candidate_contacts(jaw, fr: JawFrame, t: float, r: float, tol: float = JAW_CONTACT_TOL):
    """``(C_1, C_2)`` bool masks of the points the pads can touch from any palm error within
    ``(t, r)``, or ``None`` when a valid closing is not certain (module docstring)."""
    d = t + r * fr.lever
    ds = r * fr.lever  # the translation moves every point alike along a: it cancels in comparisons
    b1, b2 = _bounds(jaw, fr, d, ds, 0, tol), _bounds(jaw, fr, d, ds, 1, tol)
    if b1 is None or b2 is None:
        return None
    (c1, lo1, hi1), (c2, lo2, hi2) = b1, b2
    s_open = jaw.s_face(jaw.open_q())
    if not (lo1 - t > s_open[0] and hi2 + t < s_open[1] and hi1 < lo2):
        return None  # an open pad could start inside the object, or the faces could cross
    w = 0.0 if jaw.coupling is not None else t  # coupled jaws: q follows from the opening alone
    smin, smax = np.array([lo1 - w, lo1 - w, hi1 + w, hi1 + w]), np.array([lo2 - w, hi2 + w, lo2 - w, hi2 + w])
    q, _ = _joint_values(jaw, smin, smax)
    if not np.all((q >= jaw.lower - 1e-12) & (q <= jaw.upper + 1e-12)):
        return None  # q is affine in the extremes: its range is reached at the corners
    return c1, c2


def certified(jaw, fr: JawFrame, regions_mask: np.ndarray, t: float, r: float) -> bool:
    """Whether ``(t, r)`` is certified: the candidate contacts of each pad lie in its region."""
    c = candidate_contacts(jaw, fr, t, r)
    return c is not None and not (c[0] & ~regions_mask[0]).any() and not (c[1] & ~regions_mask[1]).any()


def _bisect(ok, hi: float, steps: int = JAW_CERT_STEPS) -> float:
    """Largest ``x`` in ``[0, hi]`` with ``ok(x)`` for a monotone ``ok`` (to ``hi / 2^steps``)."""
    if ok(hi):
        return hi
    lo = 0.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def _fcl_ok(checker, hand, jaw, points, palm, t, r, seed, n) -> bool:  # noqa: PLR0913
    """Palm, and each finger closed on its contact, clear of the object at ``n`` palm errors at
    the bound (errors from :func:`~reach_icr.planning.jaw_model.perturbations`)."""
    palms = perturbed_palms(palm, jaw.tcp, perturbations(n, t, r, seed=seed))
    cl = close_jaws(jaw, points, inverse_transforms(palms))
    for P, q, sh, ok in zip(palms, cl.q, cl.shift, cl.valid, strict=True):
        if not ok:
            return False
        T = P.copy()
        T[:3, 3] += P[:3, :3] @ (jaw.axis * sh)
        Ti = np.linalg.inv(T)
        if not checker.static_free(Ti) or not all(
                checker.finger_free(f, [qf], Ti) for f, qf in zip(hand.fingers, q, strict=True)):
            return False
    return True


def palm_pose_tolerance(jaw, obj, palm, regions_mask, checker, hand, seed: int = 0) -> PalmTolerance:
    """The certified palm-pose tolerance of a planned jaw grasp (module docstring).

    Args:
        jaw: the jaws (:func:`~reach_icr.planning.jaw_model.jaw_geometry`).
        obj: the object (its ``points``).
        palm: ``(4, 4)`` planned palm pose in the object frame (centred on the contacts).
        regions_mask: ``(2, n)`` bool: the two pads' regions.
        checker: a :class:`~reach_icr.hand.collision.CollisionChecker` of the hand and object.
        hand: the hand.
        seed: seed of the FCL-checked palm errors.

    Returns:
        A frozen :class:`PalmTolerance` (all zero when the planned pose itself is not certified).
    """
    fr = jaw_frame(jaw, obj.points, palm)
    if not certified(jaw, fr, regions_mask, 0.0, 0.0):
        return PalmTolerance(0.0, 0.0, 0.0, 0.0, 0, 0)
    t_only = _bisect(lambda t: certified(jaw, fr, regions_mask, t, 0.0), JAW_TOL_TRANSLATION_CAP)
    r_only = _bisect(lambda r: certified(jaw, fr, regions_mask, 0.0, r), JAW_TOL_ROTATION_CAP)
    lam = _bisect(lambda x: certified(jaw, fr, regions_mask, x * t_only, x * r_only), 1.0)
    t, r = lam * t_only, lam * r_only
    for shrinks in range(JAW_TOL_SHRINKS + 1):
        if _fcl_ok(checker, hand, jaw, obj.points, palm, t, r, seed + shrinks, JAW_TOL_FCL):
            return PalmTolerance(t, r, t_only, r_only, JAW_TOL_FCL * (shrinks + 1), shrinks)
        t, r = JAW_TOL_SHRINK * t, JAW_TOL_SHRINK * r
    return PalmTolerance(0.0, 0.0, t_only, r_only, JAW_TOL_FCL * (JAW_TOL_SHRINKS + 1), JAW_TOL_SHRINKS + 1)
