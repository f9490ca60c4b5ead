"""Hands: a Pinocchio model with one kinematic chain per finger, built from a TOML description.

The description (:mod:`reach_icr.hand.description`) is read and checked first; :func:`load_hand`
parses the URDF once into the Pinocchio model, and everything else derived from the hand (its
collision geometry, always-colliding pairs and viewer meshes: :mod:`reach_icr.hand.collision`)
is built from that hand once (:meth:`Hand.derive`). A finger subset (:meth:`Hand.select`) shares it.

The description's keys (TOML) are documented once, in :mod:`reach_icr.hand.description` and
``docs/hand-toml.md``.

Chains and joints
-----------------
- A finger's **chain** is the joints on the kinematic chain from the palm frame to its tip
  frame. Only 1-DoF revolute and prismatic joints are supported.
- URDF ``<mimic>`` tags are honoured (Pinocchio >= 3.8 builds the joint as a
  ``JointModelMimic``, ``q_mimic = multiplier * q_leader + offset``; it has no entry of its own
  in the configuration vector). A finger's **joints** (``joint_names``, its configuration) are
  its chain's *actuated* joints: the chain's ordinary joints, and the leader of each mimic joint
  in the chain, with the leader's URDF limits. A mimic joint whose leader lies in another
  finger's chain couples the two fingers (the Franka hand's second finger follows the first):
  see :attr:`Hand.coupled_fingers`.
- Joints that belong to no finger (an arm the hand is mounted on, say) are locked at zero in a
  reduced Pinocchio model; the model's configuration vector holds the finger joints only.

Frames
------
Everything this module returns is in the **palm frame** (the frame ``palm_frame``). Pinocchio's
own world frame ("universe") is only used internally; ``Hand.palm_in_world`` links the two.
Shipped hands live in ``robots/`` (see :func:`available_hands`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import (
    FingerWithoutJointsError,
    HandDescriptionError,
    MissingFrameError,
    UnknownFingerError,
    UnsupportedJointError,
    URDFLoadError,
)
from .description import (  # noqa: F401 (re-exported: the hand's file helpers live in description)
    ERD_PREFIX,
    FingerSpec,
    HandDescription,
    _read_toml,
    _resolve_description,
    _resolve_urdf,
    available_hands,
    description_from_doc,
    example_robot_data_dir,
    read_description,
    read_srdf_disabled_pairs,
    robots_dir,
)

__all__ = [
    "ERD_PREFIX",
    "Finger",
    "Hand",
    "available_hands",
    "example_robot_data_dir",
    "load_hand",
    "robots_dir",
]


# ---------------------------------------------------------------------------------------------
# result types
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
    derived: dict = field(default_factory=dict, repr=False)
    """What is built from the hand once and shared by its finger subsets (collision geometry...),
    by name; see :meth:`derive`."""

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
        """Identity of the hand's files: ``"<description sha256>:<urdf sha256>"`` (keys what is
        derived from the hand and shared between loads of the same files)."""
        return f"{self.description.sha256}:{self.urdf_sha256}"

    def select(self, fingers=None) -> Hand:
        """The same hand with a finger subset selected (no re-reading: the model is shared).

        Args:
            fingers: finger names (a list, or ``"thumb,index,middle"``); all fingers if ``None``.
                The order given is kept.

        Raises:
            UnknownFingerError: a name the hand does not have, none given, or a repeat.
        """
        return replace(self, fingers=_selected(self.name, self.all_fingers, fingers))

    def derive(self, key, build):
        """``build()`` once per hand and key, shared with the hand's finger subsets."""
        if key not in self.derived:
            self.derived[key] = build()
        return self.derived[key]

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


# ---------------------------------------------------------------------------------------------
# loading
def _frame_names(model) -> list[str]:
    return sorted({f.name for f in model.frames if f.name != "universe"})


def _frame_id(model, name: str, what: str, urdf: Path) -> int:
    if not model.existFrame(name):
        names = _frame_names(model)
        raise MissingFrameError(
            f"{what} '{name}' is not a frame of {urdf.name}; available frames: {', '.join(names)}"
        )
    return int(model.getFrameId(name))


def _build_model(urdf: Path):
    try:
        return pin.buildModelFromUrdf(str(urdf), mimic=True)
    except (RuntimeError, ValueError, OSError) as exc:
        raise URDFLoadError(f"URDF {urdf} fails to parse: {exc}") from None


def _chain(model, tip_joint: int, palm_joint: int) -> list[int] | None:
    """Joint ids from just below ``palm_joint`` down to ``tip_joint``; None if not a descendant."""
    chain = []
    j = tip_joint
    while j != palm_joint:
        if j == 0:
            return None
        chain.append(j)
        j = int(model.parents[j])
    return chain[::-1]


def _selected(hand_name: str, built: tuple, fingers) -> tuple:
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


def _actuated(model, chain: list[int], where: str) -> tuple[list[str], list[str], tuple]:
    """Chain joint names, actuated joint names (mimic joints replaced by their leaders) and
    the mimic table ``(mimic, leader, multiplier, offset)`` of one finger's chain."""
    leader_of = dict(zip(model.mimicking_joints, model.mimicked_joints, strict=True))
    chain_names, actuated, mimic = [], [], []
    for j in chain:
        jm = model.joints[j]
        name = model.names[j]
        chain_names.append(name)
        if jm.shortname() == "JointModelMimic":
            lead = int(leader_of[j])
            m = jm.extract()
            mimic.append((name, model.names[lead], float(m.scaling), float(m.offset)))
            jm = model.joints[lead]
            name = model.names[lead]
        if jm.nq != 1 or jm.nv != 1:
            raise UnsupportedJointError(
                f"{where}: joint '{name}' ({jm.shortname()}) is not a 1-DoF revolute or prismatic joint"
            )
        if name not in actuated:
            actuated.append(name)
    return chain_names, actuated, tuple(mimic)


@dataclass(frozen=True)
class _Chain:
    """A finger's chain in the full model: every joint, the actuated ones, the mimic table."""

    names: list
    actuated: list
    mimic: tuple


def _finger_chain(full, spec: FingerSpec, palm_joint: int, where: str, urdf: Path) -> _Chain:
    """A finger's chain, checked (1-DoF joints below the palm)."""
    fw = f"{where}: finger '{spec.name}'"
    tip_fid = _frame_id(full, spec.tip_frame, f"finger '{spec.name}' tip_frame", urdf)
    chain = _chain(full, int(full.frames[tip_fid].parentJoint), palm_joint)
    if not chain:
        why = ("is not below the palm frame in the kinematic tree" if chain is None
               else "is attached to the palm by fixed joints only")
        raise FingerWithoutJointsError(
            f"{fw}: tip frame '{spec.tip_frame}' {why}, so the finger has no joints; pick a tip "
            f"frame moved by the finger's joints. Available frames: {', '.join(_frame_names(full))}"
        )
    return _Chain(*_actuated(full, chain, fw))


def _rest(spec: FingerSpec, jnames, lower, upper, fw: str) -> np.ndarray:
    if spec.rest is None:
        return np.clip(0.0, lower, upper)
    try:
        rest_v = np.asarray(spec.rest, dtype=float).reshape(len(jnames))
    except (TypeError, ValueError):
        raise HandDescriptionError(
            f"{fw}: 'rest' must be a list of {len(jnames)} numbers (one per joint: {', '.join(jnames)})"
        ) from None
    if np.any(rest_v < lower) or np.any(rest_v > upper):
        raise HandDescriptionError(f"{fw}: 'rest' values must lie within joint limits")
    return rest_v


def _finger(model, spec: FingerSpec, chain: _Chain, where: str) -> Finger:
    """Build one finger on the reduced model (adds its tip-point frame to ``model``)."""
    fw = f"{where}: finger '{spec.name}'"
    jnames = chain.actuated
    jids = tuple(int(model.getJointId(n)) for n in chain.names)
    qidx = np.array([model.joints[model.getJointId(n)].idx_q for n in jnames], dtype=np.int64)
    lower = np.asarray(model.lowerPositionLimit)[qidx].astype(float)
    upper = np.asarray(model.upperPositionLimit)[qidx].astype(float)
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))) or np.any(upper < lower):
        raise HandDescriptionError(f"{fw}: joints {', '.join(jnames)} need finite URDF limits (lower <= upper)")
    rest_v = _rest(spec, jnames, lower, upper, fw)
    tip_fid = int(model.getFrameId(spec.tip_frame))
    tf = model.frames[tip_fid]
    placement = tf.placement * pin.SE3(np.eye(3), spec.tip_offset)
    point_fid = int(model.addFrame(pin.Frame(f"{spec.name}_tip_point", tf.parentJoint, tip_fid, placement,
                                             pin.OP_FRAME)))
    pad = spec.pad_direction
    return Finger(
        name=spec.name, tip_frame=spec.tip_frame, tip_radius=spec.tip_radius, tip_offset=_ro(spec.tip_offset),
        pad_direction=_ro(pad / np.linalg.norm(pad)), pad_half_angle=math.radians(spec.pad_half_angle_deg),
        joint_names=tuple(jnames), q_indices=_ro(qidx), lower=_ro(lower), upper=_ro(upper), rest=_ro(rest_v),
        frame_id=point_fid, joint_ids=jids, chain_joint_names=tuple(chain.names), mimic=chain.mimic,
    )


def load_hand(name_or_path, fingers=None) -> Hand:
    """Load a hand description and build its Pinocchio model.

    Args:
        name_or_path: a shipped hand name (see :func:`available_hands`) or a ``.toml`` path.
        fingers: finger names to use (a list, or a comma-separated string such as
            ``"thumb,index,middle"``); all fingers if ``None``. The order given is kept
            (:meth:`Hand.select`).

    Returns:
        A frozen :class:`Hand`.

    Raises:
        UnknownHandError: not a shipped hand name nor an existing file.
        HandDescriptionError: bad TOML, missing or malformed keys, duplicate finger names.
        URDFLoadError: the URDF is missing or fails to parse.
        MissingFrameError: the palm or a tip frame is not in the URDF (the message lists the
            available frames).
        FingerWithoutJointsError: a tip frame is not moved by any joint below the palm.
        UnsupportedJointError: a finger joint is not 1-DoF revolute or prismatic.
        UnknownFingerError: ``fingers`` names a finger the hand does not have.
    """
    return _build_hand(read_description(name_or_path), fingers)


def hand_from_description(doc: dict, desc_path: Path, fingers=None, srdf=None) -> Hand:
    """Build a hand from a parsed description (the TOML's tables; :func:`load_hand`'s core).

    Args:
        doc: the description, as read from TOML (module docstring).
        desc_path: where it comes from (relative ``urdf`` and ``package_dirs`` resolve against its
            folder; the database keys hands by this file's hash). For a hand built without a TOML
            file (:func:`reach_icr.hand.builder.hand_from_urdf`) this is the URDF/MJCF file.
        fingers: finger subset, as in :func:`load_hand`.
        srdf: an SRDF file whose ``disable_collisions`` pairs the finger-finger check skips; the
            description key ``srdf`` (relative to ``desc_path``) when ``None``.

    Raises:
        Everything :func:`load_hand` raises.
    """
    return _build_hand(description_from_doc(doc, desc_path, srdf), fingers)


def _build_hand(desc: HandDescription, fingers) -> Hand:
    """The Pinocchio model of a checked description, with a finger subset selected."""
    where, urdf = str(desc.path), desc.urdf
    full = _build_model(urdf)
    palm_fid = _frame_id(full, desc.palm_frame, "palm_frame", urdf)
    palm_joint = int(full.frames[palm_fid].parentJoint)
    chains, owned = [], set()
    for spec in desc.fingers:
        chain = _finger_chain(full, spec, palm_joint, where, urdf)
        overlap = set(chain.names) & owned
        if overlap:
            raise HandDescriptionError(
                f"{where}: finger '{spec.name}': shares joint(s) {', '.join(sorted(overlap))} with another finger"
            )
        owned |= set(chain.names)
        chains.append(chain)
    # reduced model: lock every joint that belongs to no finger (a mimic joint's leader belongs to it)
    keep = owned | {n for c in chains for n in c.actuated}
    lock = [j for j in range(1, full.njoints) if full.names[j] not in keep]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    data = model.createData()
    q0 = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q0)
    palm_fid = int(model.getFrameId(desc.palm_frame))
    palm_in_world = np.asarray(data.oMf[palm_fid].homogeneous).copy()
    built = tuple(_finger(model, spec, c, where) for spec, c in zip(desc.fingers, chains, strict=True))
    rest_q = q0.copy()
    for f in built:
        rest_q[f.q_indices] = f.rest
    return Hand(
        name=desc.name, description_path=desc.path, urdf_path=urdf, urdf_sha256=desc.urdf_sha256,
        package_dirs=desc.package_dirs, palm_frame=desc.palm_frame, palm_frame_id=palm_fid,
        fingers=_selected(desc.name, built, fingers), all_fingers=built, model=model,
        rest_configuration=_ro(rest_q), palm_in_world=_ro(palm_in_world),
        reach_tolerance=desc.reach_tolerance, link_penetration_tol=desc.link_penetration_tol,
        tip_penetration_tol=desc.tip_penetration_tol, approach_direction=_ro(desc.approach_direction),
        planar=desc.planar, world_to_palm=_ro(np.linalg.inv(palm_in_world)),
        disabled_collision_pairs=desc.disabled_collision_pairs, description=desc,
    )


def _ro(a) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a
