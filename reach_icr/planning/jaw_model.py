"""Parallel-jaw grippers: the jaw geometry, closing the jaws on an object, palm perturbations.

A hand is a **parallel-jaw gripper** when it has two fingers, each driven by one joint that
translates its pad along the pad's own direction, and the two pads face each other
(:func:`jaw_geometry`; the Franka hand is one). Its pads are flat rectangles
(``[parallel_jaw] pad_width, pad_height`` [m] in the hand description, default ``2 tip_radius``).

Closing model (``docs/parallel-jaw.md``). In the palm frame, ``a`` is the closing axis (from the
first pad towards the second), ``s = a . x``. As the jaws close, pad 1 meets the object point of
smallest ``s`` whose projection lies in its rectangle, pad 2 the point of largest ``s`` in its
rectangle. When several points lie within ``JAW_CONTACT_TOL`` of that extreme (a flat pad on a
flat or ruled face touches a patch), the contact is the touched point nearest the pad's centre.
That pair is *the* contact pair of a palm pose. When the fingers are coupled (a URDF
mimic joint or one shared joint), the jaws close symmetrically and the object (or the compliant
arm) slides along ``a`` until both pads touch: the palm ends up shifted along ``a`` by
:attr:`Closing.shift`, and both fingers at :attr:`Closing.q`. So an error of the palm along ``a``
changes nothing, and the palm-pose tolerance is limited by the other five directions.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..errors import HandDescriptionError
from ..hand.description import _read_toml

__all__ = ["Closing", "JawGeometry", "close_jaws", "jaw_geometry", "perturbations"]


#: A pad touches the points of its rectangle within this distance of the extreme one [m]; the
#: contact is the touched point nearest the pad's centre (a flat pad on a flat face touches a
#: patch, whose pressure resultant acts near its centre).
JAW_CONTACT_TOL: float = 0.0005


@dataclass(frozen=True, eq=False)
class JawGeometry:
    """The jaws of a parallel-jaw gripper, in the palm frame."""

    finger_names: tuple[str, str]
    """The two fingers (pad 1, pad 2)."""
    axis: np.ndarray
    """``(3,)`` [-]: closing axis ``a``, from pad 1 towards pad 2 (pad 1's direction)."""
    u: np.ndarray
    """``(3,)`` [-]: pad width direction (``a x v``)."""
    v: np.ndarray
    """``(3,)`` [-]: pad height direction (the approach direction, orthogonal to ``a``)."""
    face0: np.ndarray
    """``(2, 3)`` [m]: pad face centres at joint value 0."""
    motion: np.ndarray
    """``(2, 3)`` [m per joint unit]: motion of each face centre per unit of its joint."""
    lower: np.ndarray
    """``(2,)``: joint lower limits [m]."""
    upper: np.ndarray
    """``(2,)``: joint upper limits [m]."""
    half_size: np.ndarray
    """``(2,)`` [m]: half width (along ``u``) and half height (along ``v``) of a pad."""
    cos_half_angle: np.ndarray
    """``(2,)``: cosine of each pad's cone of touchable normals."""
    coupling: tuple[float, float] | None
    """``(multiplier, offset)``: finger 2's joint ``= multiplier * finger 1's + offset`` when the
    fingers are coupled (mimic or shared joint); ``None`` when they move independently."""

    def s_face(self, q) -> np.ndarray:
        """``(2,)`` [m]: ``s`` of each face for joint values ``q`` (2,)."""
        q = np.asarray(q, dtype=float)
        return self.face0 @ self.axis + q * (self.motion @ self.axis)

    @property
    def tcp(self) -> np.ndarray:
        """``(3,)`` [m]: the tool centre point, midway between the face centres (joints at mid-range)."""
        q = 0.5 * (self.lower + self.upper)
        return 0.5 * ((self.face0[0] + q[0] * self.motion[0]) + (self.face0[1] + q[1] * self.motion[1]))

    @property
    def max_opening(self) -> float:
        """Largest distance between the faces [m]."""
        return float(max(self.opening(self.lower), self.opening(self.upper)))

    def opening(self, q) -> float:
        """Distance between the faces along ``a`` at joint values ``q`` [m]."""
        s = self.s_face(q)
        return float(s[1] - s[0])

    def open_q(self) -> np.ndarray:
        """``(2,)``: joint values of the widest opening."""
        return self.upper.copy() if self.opening(self.upper) >= self.opening(self.lower) else self.lower.copy()


def _mimic(urdf_path, leader: str, follower: str):
    """``(multiplier, offset)`` of a URDF mimic tag making ``follower`` follow ``leader``."""
    try:
        root = ET.parse(str(urdf_path)).getroot()
    except (ET.ParseError, OSError):
        return None
    for j in root.iter("joint"):
        m = j.find("mimic")
        if j.get("name") == follower and m is not None and m.get("joint") == leader:
            return float(m.get("multiplier", 1.0)), float(m.get("offset", 0.0))
    return None


def _pad_size(hand) -> np.ndarray | None:
    pj = _read_toml(hand.description_path).get("parallel_jaw")
    if pj is None:
        return None
    try:
        w, h = float(pj["pad_width"]), float(pj["pad_height"])
    except (KeyError, TypeError, ValueError):
        raise HandDescriptionError(
            f"{hand.description_path}: [parallel_jaw] needs pad_width and pad_height [m] as numbers"
        ) from None
    if not (np.isfinite(w) and np.isfinite(h) and w > 0 and h > 0):
        raise HandDescriptionError(f"{hand.description_path}: [parallel_jaw] pad sizes must be > 0 [m]")
    return np.array([w / 2, h / 2])


def jaw_geometry(hand, tol: float = 0.02) -> JawGeometry | None:
    """The hand's jaws, or ``None`` when it is not a parallel-jaw gripper (see module docstring).

    Args:
        hand: a loaded :class:`~reach_icr.hand.model.Hand`.
        tol: tolerance on the parallelism of motions and pads (1 - |cos|).
    """
    if hand.planar or hand.n_fingers != 2 or any(f.n_joints != 1 for f in hand.fingers):
        return None
    face0, motion, pads = [], [], []
    for f in hand.fingers:
        lo, hi = float(f.lower[0]), float(f.upper[0])
        if not hi > lo:
            return None
        t_lo, p_lo = hand.tip_in_palm(f, [lo])
        t_hi, p_hi = hand.tip_in_palm(f, [hi])
        if float(p_lo @ p_hi) < 1 - 1e-9:  # the pad turns: a revolute finger
            return None
        m = (t_hi - t_lo) / (hi - lo)
        if np.linalg.norm(m) < 1e-9 or abs(float(m @ p_lo)) / np.linalg.norm(m) < 1 - tol:
            return None
        face = t_lo + f.tip_radius * p_lo
        face0.append(face - lo * m)
        motion.append(m)
        pads.append(p_lo)
    a = pads[0] / np.linalg.norm(pads[0])
    if float(pads[1] @ a) > -(1 - tol):
        return None
    v = hand.approach_direction - (hand.approach_direction @ a) * a
    if np.linalg.norm(v) < 1e-6:
        return None
    v /= np.linalg.norm(v)
    u = np.cross(a, v)
    f1, f2 = hand.fingers
    if tuple(f1.joint_names) == tuple(f2.joint_names):
        coupling = (1.0, 0.0)
    else:
        coupling = _mimic(hand.urdf_path, f1.joint_names[0], f2.joint_names[0])
    half = _pad_size(hand)
    if half is None:
        half = np.array([f1.tip_radius, f1.tip_radius])
    return JawGeometry(
        finger_names=(f1.name, f2.name), axis=a, u=u, v=v, face0=np.array(face0), motion=np.array(motion),
        lower=np.array([f1.lower[0], f2.lower[0]]), upper=np.array([f1.upper[0], f2.upper[0]]),
        half_size=half, cos_half_angle=np.array([f1.cos_pad_half_angle, f2.cos_pad_half_angle]),
        coupling=coupling,
    )


@dataclass(frozen=True, eq=False)
class Closing:
    """Contacts made by closing the jaws from ``B`` palm poses."""

    contacts: np.ndarray
    """``(B, 2)`` int: surface point touched by pad 1 and pad 2 (-1 when a pad touches nothing)."""
    valid: np.ndarray
    """``(B,)`` bool: both pads touch, the open jaws clear the object, and the joints stay in range."""
    q: np.ndarray
    """``(B, 2)`` [m]: joint values of the two fingers when both pads touch."""
    shift: np.ndarray
    """``(B,)`` [m]: palm shift along ``a`` (palm frame) that centres coupled jaws (0 otherwise)."""
    opening: np.ndarray
    """``(B,)`` [m]: distance between the faces at contact."""


def close_jaws(jaw: JawGeometry, points, transforms, chunk: int = 64,
               contact_tol: float = JAW_CONTACT_TOL) -> Closing:
    """Close the jaws on ``points`` from each of ``B`` palm poses.

    Args:
        jaw: the jaws.
        points: ``(n, 3)`` [m] surface points, object frame.
        transforms: ``(B, 4, 4)`` object-to-palm transforms (inverse palm poses).
        chunk: poses handled per array operation.
        contact_tol: a pad touches every point of its rectangle within this distance [m] of the
            extreme one (the pad's compression); the contact is the touched point nearest the
            pad's centre (where the resultant of a patch's pressure acts). 0: the extreme point.

    Returns:
        A :class:`Closing` whose contacts index ``points``.
    """
    P = np.asarray(points, dtype=float)
    T = np.asarray(transforms, dtype=float).reshape(-1, 4, 4)
    B = len(T)
    basis = np.stack([jaw.axis, jaw.u, jaw.v])  # (3, 3): s, u, v
    centre = jaw.face0 @ basis.T  # (2, 3): s, u, v of the face centres
    s_open = jaw.s_face(jaw.open_q())
    contacts = np.full((B, 2), -1, np.int64)
    smin = np.full(B, np.inf)
    smax = np.full(B, -np.inf)
    for b0 in range(0, B, chunk):
        Tb = T[b0 : b0 + chunk]
        nb = len(Tb)
        M = np.einsum("kd,bde->bke", basis, Tb[:, :3, :3]).reshape(3 * nb, 3)  # rows: s, u, v per pose
        off = np.einsum("kd,bd->bk", basis, Tb[:, :3, 3]).reshape(3 * nb, 1)
        Y = (M @ P.T + off).reshape(nb, 3, len(P))  # one BLAS product: per pose, s, u, v of every point
        for pad in range(2):
            c, ext = _pad_contacts(Y, centre[pad], jaw.half_size, pad == 1, contact_tol)
            contacts[b0 : b0 + nb, pad] = c
            (smin if pad == 0 else smax)[b0 : b0 + nb] = ext
    hit = (contacts >= 0).all(axis=1)
    ok = hit & (smin > s_open[0]) & (smax < s_open[1])  # the open pads start outside the object
    with np.errstate(invalid="ignore"):
        opening = smax - smin
        q, shift = _joint_values(jaw, smin, smax)
        in_range = np.all((q >= jaw.lower - 1e-12) & (q <= jaw.upper + 1e-12), axis=1)
    valid = ok & np.isfinite(opening) & (opening > 0) & in_range
    return Closing(contacts, valid, q, shift, opening)


def _pad_contacts(Y: np.ndarray, centre: np.ndarray, half: np.ndarray, largest: bool, tol: float):
    """One pad's contact per pose: ``(nb,)`` point index (-1: nothing inside the rectangle) and the
    extreme ``s`` (``inf``, or ``-inf`` for the pad taking the ``largest`` s, when nothing is inside).

    ``Y`` is ``(nb, 3, n)``: ``s, u, v`` of every point per pose. Only the points inside the pad's
    rectangle are gathered (sorted by pose, then point), so the per-pose minimum, the touched
    points and the nearest one to the centre are reductions over those alone; ties go to the
    lowest point index."""
    nb = Y.shape[0]
    inside = (np.abs(Y[:, 1] - centre[1]) <= half[0]) & (np.abs(Y[:, 2] - centre[2]) <= half[1])
    pose, point = np.nonzero(inside)
    out = np.full(nb, -1, np.int64)
    ext = np.full(nb, np.inf)
    if len(pose):
        s = Y[pose, 0, point]
        s = -s if largest else s
        counts = np.bincount(pose, minlength=nb)
        has = counts > 0
        starts = (np.cumsum(counts) - counts)[has]
        ext[has] = np.minimum.reduceat(s, starts)
        if tol > 0:  # the touched points: the contact is the one nearest the pad's centre
            d2 = (Y[pose, 1, point] - centre[1]) ** 2 + (Y[pose, 2, point] - centre[2]) ** 2
            key = np.where(s - ext[pose] <= tol, d2, np.inf)
        else:
            key = np.where(s == ext[pose], 0.0, np.inf)
        best = np.full(nb, np.inf)
        best[has] = np.minimum.reduceat(key, starts)
        first = np.flatnonzero(key == best[pose])
        firsts = first[np.unique(pose[first], return_index=True)[1]]
        out[pose[firsts]] = point[firsts]
    return out, (-ext if largest else ext)


def _joint_values(jaw: JawGeometry, smin, smax):
    """Joint values putting face 1 at ``smin`` and face 2 at ``smax`` (after a palm shift along
    ``a`` for coupled jaws)."""
    a0 = jaw.face0 @ jaw.axis
    da = jaw.motion @ jaw.axis
    smin, smax = np.asarray(smin, float), np.asarray(smax, float)
    if jaw.coupling is None:
        q1 = (smin - a0[0]) / da[0]
        q2 = (smax - a0[1]) / da[1]
        return np.column_stack([q1, q2]), np.zeros_like(smin)
    k, o = jaw.coupling
    # face2 - face1 = (a0[1] + (k q + o) da[1]) - (a0[0] + q da[0]) = smax - smin
    q1 = ((smax - smin) - a0[1] - o * da[1] + a0[0]) / (k * da[1] - da[0])
    q2 = k * q1 + o
    shift = smin - (a0[0] + q1 * da[0])
    return np.column_stack([q1, q2]), shift


def perturbations(n: int, translation: float, rotation: float, seed: int = 0) -> np.ndarray:
    """``(n, 4, 4)`` random rigid motions: translation uniform in the ball of radius
    ``translation`` [m], rotation by an angle uniform in ``[0, rotation]`` [rad] about a uniform
    random axis. The first ones put each bound on its own (largest translation alone along
    random directions, largest rotation alone)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = translation * rng.random(n) ** (1 / 3)
    ax = rng.normal(size=(n, 3))
    ax /= np.linalg.norm(ax, axis=1, keepdims=True)
    ang = rotation * rng.random(n)
    k = max(1, n // 8)
    r[:k] = translation
    ang[:k] = 0.0
    r[k : 2 * k] = 0.0
    ang[k : 2 * k] = rotation
    r[2 * k : 3 * k] = translation
    ang[2 * k : 3 * k] = rotation
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = Rotation.from_rotvec(ax * ang[:, None]).as_matrix()
    out[:, :3, 3] = d * r[:, None]
    return out


def perturbed_palms(palm_in_object: np.ndarray, tcp_in_palm: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """``(n, 4, 4)`` palm poses ``palm * C * delta * C^-1``: each ``delta`` (in the palm's
    orientation) rotates about the tool centre point ``C`` and translates."""
    C = np.eye(4)
    C[:3, 3] = tcp_in_palm
    Ci = np.eye(4)
    Ci[:3, 3] = -np.asarray(tcp_in_palm)
    return np.einsum("ij,njk,kl->nil", palm_in_object @ C, deltas, Ci)


def inverse_transforms(T: np.ndarray) -> np.ndarray:
    """Batched rigid inverse of ``(n, 4, 4)`` transforms."""
    R = np.transpose(T[:, :3, :3], (0, 2, 1))
    out = np.tile(np.eye(4), (len(T), 1, 1))
    out[:, :3, :3] = R
    out[:, :3, 3] = -np.einsum("nij,nj->ni", R, T[:, :3, 3])
    return out
