"""Hands: a Pinocchio model with one kinematic chain per finger, built from a TOML description.

The description (:mod:`reach_icr.hand.description`) is read and checked first; :func:`load_hand`
parses the URDF once into the Pinocchio model of a :class:`~reach_icr.hand.hand.Hand` (the record,
in :mod:`reach_icr.hand.hand`, re-exported here with :class:`~reach_icr.hand.hand.Finger`), and
everything else derived from the hand (its collision geometry, always-colliding pairs and viewer
meshes: :mod:`reach_icr.hand.collision`) is built from that hand once (cached by ``Hand.key``).
A finger subset (:meth:`Hand.select`) shares it.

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

Frames: everything a hand returns is in the **palm frame** (:mod:`reach_icr.hand.hand`).
Shipped hands live in ``robots/`` (see :func:`available_hands`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import (
    FingerWithoutJointsError,
    HandDescriptionError,
    MissingFrameError,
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
from .hand import Finger, Hand, selected_fingers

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
        fingers=selected_fingers(desc.name, built, fingers), all_fingers=built, model=model,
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
