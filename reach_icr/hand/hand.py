"""The loaded hand: a Pinocchio model with one kinematic chain per finger (:class:`Hand`, :class:`Finger`).

Build a hand with :func:`~reach_icr.hand.model.load_hand` (from a TOML description) or
:meth:`Hand.from_urdf`; both records are re-exported by :mod:`reach_icr.hand.model`, where users
import them from. What is built from a hand once (its collision geometry, always-colliding pairs and
viewer meshes: :mod:`reach_icr.hand.geometry`, :mod:`reach_icr.hand.collision`) is cached by
:attr:`Hand.key`, the identity of the hand's files; a finger subset (:meth:`Hand.select`) shares it.

Frames
------
Everything a hand returns is in the **palm frame** (the frame ``palm_frame``). Pinocchio's own
world frame ("universe") is only used internally; ``Hand.palm_in_world`` links the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import UnknownFingerError
from .description import HandDescription

__all__ = ["Finger", "Hand", "selected_fingers"]


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Finger:
    """One finger: a kinematic chain from the palm to a tip frame."""

    name: str
    """Finger name (unique within the hand)."""
    tip_frame: str
    """URDF frame of the fingertip."""
    tip_radius: float
    """Offset from the surface to the tip point along the outward normal [m]."""
    tip_offset: np.ndarray
    """``(3,)`` float [m]: tip point in the tip frame."""
    pad_direction: np.ndarray
    """``(3,)`` float [-]: unit outward pad direction in the tip frame."""
    pad_half_angle: float
    """Half-angle of the cone of surface normals the pad can touch [rad]."""
    joint_names: tuple[str, ...]
    """Names of the finger's joints, palm to tip."""
    q_indices: np.ndarray
    """``(k,)`` int: indices of the finger's joints in the hand configuration vector."""
    lower: np.ndarray
    """``(k,)`` float [rad or m]: lower joint limits."""
    upper: np.ndarray
    """``(k,)`` float [rad or m]: upper joint limits."""
    rest: np.ndarray
    """``(k,)`` float [rad or m]: joint values when the finger is not used (within limits)."""
    frame_id: int
    """Pinocchio frame id of the tip point (an operational frame ``<name>_tip_point`` added on
    top of ``tip_frame``)."""
    joint_ids: tuple[int, ...]
    """Pinocchio joint ids of the finger's chain (mimic joints included), palm to tip."""
    chain_joint_names: tuple[str, ...] = ()
    """Names of every joint on the chain, palm to tip (mimic joints included)."""
    mimic: tuple = ()
    """``(mimic joint, leader joint, multiplier, offset)`` per mimic joint of the chain:
    ``q_mimic = multiplier * q_leader + offset``."""

    @property
    def n_joints(self) -> int:
        """Number of joints ``k``."""
        return int(self.q_indices.size)

    @property
    def cos_pad_half_angle(self) -> float:
        """Cosine of :attr:`pad_half_angle`."""
        return math.cos(self.pad_half_angle)


@dataclass(frozen=True, eq=False)
class Hand:
    """A loaded hand. Build one with :func:`load_hand`."""

    name: str
    """Hand name (description ``name`` or file stem)."""
    description_path: Path
    """The TOML description file."""
    urdf_path: Path
    """The resolved URDF file."""
    urdf_sha256: str
    """SHA-256 of the URDF file's bytes (keys the workspace cache)."""
    package_dirs: tuple[Path, ...]
    """Roots searched for ``package://<pkg>/...`` mesh URIs."""
    palm_frame: str
    """Name of the palm frame; every pose and position of the hand modules is in it."""
    palm_frame_id: int
    """Pinocchio frame id of the palm frame."""
    fingers: tuple[Finger, ...]
    """The selected fingers, in the description's order (or the order asked for)."""
    all_fingers: tuple[Finger, ...]
    """Every finger of the description; unselected ones stay at their ``rest`` values."""
    model: object
    """``pinocchio.Model`` (reduced to the finger joints) of the hand."""
    rest_configuration: np.ndarray
    """``(nq,)`` float: every finger at its rest values."""
    palm_in_world: np.ndarray
    """``(4, 4)`` float [m]: pose of the palm frame in Pinocchio's world frame (constant: the
    palm is not moved by finger joints)."""
    reach_tolerance: float
    """Workspace filter tolerance for this hand [m]."""
    link_penetration_tol: float
    """Allowed penetration of non-tip links into the object [m]."""
    tip_penetration_tol: float
    """Allowed penetration of the touching fingertip into the object [m]."""
    approach_direction: np.ndarray
    """``(3,)`` float [-]: unit direction, in the palm frame, from the palm towards where it
    grasps (description key ``approach_direction``, default ``+z``)."""
    planar: bool
    """Whether the hand works in the palm's ``z = 0`` plane (for 2D contours)."""
    world_to_palm: np.ndarray
    """``(4, 4)`` float: inverse of :attr:`palm_in_world` (Pinocchio's world to the palm frame)."""
    disabled_collision_pairs: tuple
    """``((link_a, link_b), ...)``: link pairs the finger-finger check skips (an SRDF's
    ``disable_collisions``), each pair sorted."""
    description: HandDescription = field(repr=False)
    """The checked TOML description the hand was built from."""

    @classmethod
    def from_urdf(cls, path_or_model, palm: str, fingers: dict, tip_radius: float | None = None, **options):
        """A hand straight from a URDF or MJCF file, without a TOML description.

        See :func:`reach_icr.hand.builder.hand_from_urdf` (pad direction, tip point and cone
        derived from the tip links' geometry where not given).
        """
        from .builder import hand_from_urdf  # builder builds on this module

        return hand_from_urdf(path_or_model, palm=palm, fingers=fingers, tip_radius=tip_radius, **options)

    @property
    def mimic_joints(self) -> tuple:
        """``(mimic joint, leader joint, multiplier, offset)`` for every mimic joint of the hand."""
        return tuple(m for f in self.all_fingers for m in f.mimic)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every joint of the hand (every finger's chain, mimic joints included), by finger."""
        return tuple(n for f in self.all_fingers for n in f.chain_joint_names)

    @property
    def coupled_fingers(self) -> tuple[tuple[str, str], ...]:
        """Pairs of fingers that share an actuated joint (through a mimic joint): such fingers
        cannot be placed independently of each other."""
        out = []
        for a, fa in enumerate(self.all_fingers):
            for fb in self.all_fingers[a + 1 :]:
                if set(fa.joint_names) & set(fb.joint_names):
                    out.append((fa.name, fb.name))
        return tuple(out)

    def joint_state(self, finger_q: dict | None = None) -> dict[str, float]:
        """Whole-hand joint state: every joint of the hand by name, mimic joints included.

        Args:
            finger_q: ``{finger name: (k,) joint values}``; fingers not given are at rest.

        Returns:
            ``{joint name: value [rad or m]}`` over :attr:`joint_names` (see
            :class:`~reach_icr.hand.joint_state.HandJoints`).

        Raises:
            CoupledJointsError: two coupled fingers were given different shared-joint values.
        """
        from .joint_state import HandJoints  # joint_state builds on this module

        return HandJoints.from_hand(self).state(finger_q)

    @property
    def key(self) -> str:
        """Identity of the hand's files: ``"<description sha256>:<urdf sha256>"``, and
        ``":<srdf sha256>"`` when the hand has an SRDF (keys what is derived from the hand and shared
        between loads of the same files)."""
        srdf = self.description.srdf_sha256
        return f"{self.description.sha256}:{self.urdf_sha256}" + (f":{srdf}" if srdf else "")

    def select(self, fingers=None) -> Hand:
        """The same hand with a finger subset selected (no re-reading: the model is shared).

        Args:
            fingers: finger names (a list, or ``"thumb,index,middle"``); all fingers if ``None``.
                The order given is kept.

        Raises:
            UnknownFingerError: a name the hand does not have, none given, or a repeat.
        """
        return replace(self, fingers=selected_fingers(self.name, self.all_fingers, fingers))

    def frames_in_palm(self, q_full: np.ndarray, frame_ids, data=None) -> list[np.ndarray]:
        """``(4, 4)`` poses in the palm frame of Pinocchio frames ``frame_ids`` at configuration
        ``q_full`` ``(nq,)`` (the forward-kinematics loop of the hand modules, written once)."""
        data = self.model.createData() if data is None else data
        pin.framesForwardKinematics(self.model, data, q_full)
        return [self.world_to_palm @ data.oMf[fid].homogeneous for fid in frame_ids]

    @property
    def finger_names(self) -> tuple[str, ...]:
        """Names of the selected fingers."""
        return tuple(f.name for f in self.fingers)

    @property
    def n_fingers(self) -> int:
        """Number of selected fingers."""
        return len(self.fingers)

    @property
    def nq(self) -> int:
        """Size of the hand configuration vector (every finger joint)."""
        return int(self.model.nq)

    def finger(self, name: str) -> Finger:
        """The finger called ``name`` (selected or not).

        Raises:
            UnknownFingerError: no such finger.
        """
        for f in self.all_fingers:
            if f.name == name:
                return f
        raise UnknownFingerError(
            f"hand '{self.name}' has no finger '{name}'; its fingers are: "
            f"{', '.join(f.name for f in self.all_fingers)}"
        )

    def configuration(self, finger_q: dict | None = None) -> np.ndarray:
        """Full hand configuration: the rest values, with the given fingers' joints set.

        Args:
            finger_q: ``{finger name: (k,) joint values}``.

        Returns:
            ``(nq,)`` float.
        """
        q = self.rest_configuration.copy()
        for name, qf in (finger_q or {}).items():
            f = self.finger(name)
            q[f.q_indices] = np.asarray(qf, dtype=float).reshape(f.n_joints)
        return q

    def tip_in_palm(self, finger: Finger | str, q_finger) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics of one finger's tip point.

        Args:
            finger: the finger (or its name).
            q_finger: ``(k,)`` joint values of that finger [rad or m].

        Returns:
            ``(tip_in_palm (3,) [m], pad_in_palm (3,) [-])``: tip point and pad normal in the
            palm frame.
        """
        f = self.finger(finger) if isinstance(finger, str) else finger
        data = self.model.createData()
        q = self.configuration({f.name: q_finger})
        pin.forwardKinematics(self.model, data, q)
        pin.updateFramePlacement(self.model, data, f.frame_id)
        M = data.oMf[f.frame_id]
        tip = self.world_to_palm[:3, :3] @ M.translation + self.world_to_palm[:3, 3]
        pad = self.world_to_palm[:3, :3] @ (M.rotation @ f.pad_direction)
        return tip, pad


def selected_fingers(hand_name: str, built: tuple, fingers) -> tuple:
    """The fingers of ``built`` named by ``fingers`` (names, or ``"a,b,c"``), in that order; all if ``None``.

    Raises:
        UnknownFingerError: a name the hand does not have, none given, or a repeat.
    """
    if fingers is None:
        return tuple(built)
    names = [s.strip() for s in fingers.split(",") if s.strip()] if isinstance(fingers, str) else list(fingers)
    by_name = {f.name: f for f in built}
    bad = [n for n in names if n not in by_name]
    if bad or not names:
        raise UnknownFingerError(
            f"hand '{hand_name}' has no finger(s) {', '.join(map(repr, bad)) or '(none given)'}; "
            f"its fingers are: {', '.join(by_name)}"
        )
    if len(set(names)) != len(names):
        raise UnknownFingerError(f"finger subset {names} repeats a finger")
    return tuple(by_name[n] for n in names)
