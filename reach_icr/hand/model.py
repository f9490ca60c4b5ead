"""Hands: a TOML description, a URDF, and a Pinocchio model with one kinematic chain per finger.

Hand description (TOML)
-----------------------
.. code-block:: toml

    name = "allegro"                       # optional, defaults to the file stem
    description = "Allegro right hand"     # optional, free text
    urdf = "example-robot-data:robots/allegro_hand_description/urdf/allegro_right_hand.urdf"
                                           # or mjcf = "hand.xml" (MuJoCo; reach_icr.hand.mjcf)
    palm_frame = "palm_link"
    package_dirs = []                      # optional, extra roots for package:// mesh URIs
    srdf = "hand.srdf"                     # optional, its disable_collisions pairs are skipped
    approach_direction = [1.0, 0.0, 0.0]   # optional, palm frame: the side objects are grasped on
    planar = false                         # optional, true: hand works in the z = 0 plane

    [tolerances]                           # optional, per-hand overrides of reach_icr.defaults
    reach = 0.005                          # [m] workspace filter tolerance (REACH_TOLERANCE)
    link_penetration = 0.001               # [m] (LINK_PENETRATION_TOL)
    tip_penetration = 0.002                # [m] (TIP_PENETRATION_TOL)

    [[fingers]]
    name = "index"
    tip_frame = "link_3.0_tip"
    tip_radius = 0.012                     # [m] surface-to-tip-point offset
    tip_offset = [0.0, 0.0, 0.0]           # optional [m], tip point in the tip frame
    pad_direction = [1.0, 0.0, 0.0]        # pad outward direction in the tip frame
    pad_half_angle_deg = 60.0              # [deg] cone of surface normals the pad can touch
    rest = [0.0, 0.0, 0.0, 0.0]            # optional, joint values when the finger is unused

- ``urdf`` is a path relative to the TOML file (or absolute), or
  ``example-robot-data:<relative path>``, resolved under the installed example-robot-data data
  folder (``site-packages/cmeel.prefix/share/example-robot-data``), else under the copy shipped
  in ``robots/example-robot-data/`` (the files of the Allegro and Panda hands only).
- The **tip point** of a finger is the tip frame's origin moved by ``tip_offset`` (in the tip
  frame). A contact at surface point ``p`` with outward normal ``n`` puts the tip point at
  ``p + tip_radius * n`` (for a spherical fingertip: its centre). The **pad normal** is
  ``pad_direction`` expressed in the palm frame; it must oppose ``n`` within
  ``pad_half_angle_deg``.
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

import hashlib
import importlib.metadata
import math
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import defaults
from ..errors import (
    FingerWithoutJointsError,
    HandDescriptionError,
    MissingFrameError,
    UnknownFingerError,
    UnknownHandError,
    UnsupportedJointError,
    URDFLoadError,
)

__all__ = [
    "Finger",
    "Hand",
    "available_hands",
    "example_robot_data_dir",
    "load_hand",
    "robots_dir",
]

ERD_PREFIX = "example-robot-data:"


# ---------------------------------------------------------------------------------------------
# locating data
def robots_dir() -> Path:
    """Folder holding the shipped hand descriptions.

    ``reach_icr.robots_data`` (the installed package-data copy of ``robots/``) when present,
    else the repository's ``robots/`` folder next to the package.
    """
    installed = Path(__file__).resolve().parent.parent / "robots_data"  # wheel: package data
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "robots"  # source checkout / editable


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path:
    """Data folder of the installed example-robot-data wheel (holds ``robots/``).

    Raises:
        HandDescriptionError: example-robot-data is not installed or has no data folder.
    """
    candidates = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
        candidates.append(Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data"))))
    except importlib.metadata.PackageNotFoundError:
        pass
    for entry in sys.path:
        candidates.append(Path(entry) / "cmeel.prefix" / "share" / "example-robot-data")
    for c in candidates:
        if (c / "robots").is_dir():
            return c
    raise HandDescriptionError(
        "example-robot-data is not installed (or ships no robots/ folder): "
        "`pip install example-robot-data`, or point the hand's `urdf` at a file path"
    )


def available_hands() -> tuple[str, ...]:
    """Names of the shipped hand descriptions (``robots/*.toml``), sorted."""
    return tuple(sorted(p.stem for p in robots_dir().glob("*.toml")))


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
    disabled_collision_pairs: tuple = ()
    """``((link_a, link_b), ...)``: link pairs the finger-finger check skips (an SRDF's
    ``disable_collisions``), each pair sorted."""

    @classmethod
    def from_urdf(cls, path_or_model, palm: str, fingers: dict, tip_radius: float | None = None, **options):
        """A hand straight from a URDF or MJCF file, without a TOML description.

        See :func:`reach_icr.hand.builder.hand_from_urdf` (pad direction, tip point and cone
        derived from the tip links' geometry where not given).
        """
        from .builder import hand_from_urdf

        return hand_from_urdf(path_or_model, palm=palm, fingers=fingers, tip_radius=tip_radius, **options)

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
        from .joint_state import HandJoints

        return HandJoints.from_hand(self).state(finger_q)

    def tip_in_palm(self, finger: Finger | str, q_finger) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics of one finger's tip point.

        Args:
            finger: the finger (or its name).
            q_finger: ``(k,)`` joint values of that finger [rad or m].

        Returns:
            ``(tip_in_palm (3,) [m], pad_in_palm (3,) [-])``: tip point and pad normal in the
            palm frame.
        """
        import pinocchio as pin

        f = self.finger(finger) if isinstance(finger, str) else finger
        data = self.model.createData()
        q = self.configuration({f.name: q_finger})
        pin.forwardKinematics(self.model, data, q)
        pin.updateFramePlacement(self.model, data, f.frame_id)
        M = data.oMf[f.frame_id]
        world_to_palm = np.linalg.inv(self.palm_in_world)
        tip = world_to_palm[:3, :3] @ M.translation + world_to_palm[:3, 3]
        pad = world_to_palm[:3, :3] @ (M.rotation @ f.pad_direction)
        return tip, pad


# ---------------------------------------------------------------------------------------------
# loading
def _read_toml(path: Path) -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise HandDescriptionError(
                "reading hand descriptions on Python 3.10 needs the `tomli` package: "
                "`pip install tomli` (or use Python >= 3.11)"
            ) from None
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise HandDescriptionError(f"cannot read hand description {path}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise HandDescriptionError(f"hand description {path} is not valid TOML: {exc}") from None


def _resolve_description(name_or_path) -> Path:
    key = str(name_or_path)
    p = Path(key)
    if p.suffix == ".toml" or p.exists():
        if p.is_file():
            return p.resolve()
        raise UnknownHandError(f"hand description file '{key}' does not exist")
    cand = robots_dir() / f"{key}.toml"
    if cand.is_file():
        return cand
    raise UnknownHandError(
        f"unknown hand '{key}': use a shipped hand ({', '.join(available_hands())}) "
        "or the path of a hand description .toml file"
    )


def _resolve_urdf(spec: str, base: Path) -> Path:
    if spec.startswith(ERD_PREFIX):
        rel = spec[len(ERD_PREFIX) :].lstrip("/")
        shipped = robots_dir() / "example-robot-data" / rel  # the two shipped hands' files
        try:
            path = example_robot_data_dir() / rel
        except HandDescriptionError:
            if not shipped.is_file():
                raise
            path = shipped
        if not path.is_file() and shipped.is_file():
            path = shipped
    else:
        path = Path(spec)
        if not path.is_absolute():
            path = base / path
    if not path.is_file():
        raise URDFLoadError(f"URDF '{spec}' not found (looked for {path})")
    return path.resolve()


def _get(d: dict, key: str, where: str, kind, required: bool = True, default=None):
    if key not in d:
        if required:
            raise HandDescriptionError(f"{where}: missing key '{key}'")
        return default
    val = d[key]
    if kind is float:
        if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
            raise HandDescriptionError(f"{where}: '{key}' must be a finite number, got {val!r}")
        return float(val)
    if kind is str:
        if not isinstance(val, str) or not val:
            raise HandDescriptionError(f"{where}: '{key}' must be a non-empty string, got {val!r}")
        return val
    if kind == "vec3":
        arr = np.asarray(val, dtype=object)
        if arr.shape != (3,) or not all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in arr
        ):
            raise HandDescriptionError(f"{where}: '{key}' must be a list of 3 numbers, got {val!r}")
        out = np.asarray(val, dtype=float)
        if not np.all(np.isfinite(out)):
            raise HandDescriptionError(f"{where}: '{key}' must be finite, got {val!r}")
        return out
    return val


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
    import pinocchio as pin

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


def load_hand(name_or_path, fingers=None) -> Hand:
    """Load a hand description and build its Pinocchio model.

    Args:
        name_or_path: a shipped hand name (see :func:`available_hands`) or a ``.toml`` path.
        fingers: finger names to use (a list, or a comma-separated string such as
            ``"thumb,index,middle"``); all fingers if ``None``. The order given is kept.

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
    desc_path = _resolve_description(name_or_path)
    return hand_from_description(_read_toml(desc_path), desc_path, fingers)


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
    import pinocchio as pin

    desc_path = Path(desc_path)
    where = str(desc_path)
    if not isinstance(doc, dict):
        raise HandDescriptionError(f"{where}: top level must be a table")
    name = _get(doc, "name", where, str, required=False, default=desc_path.stem)
    urdf_spec = _get(doc, "mjcf" if "mjcf" in doc and "urdf" not in doc else "urdf", where, str)
    palm_frame = _get(doc, "palm_frame", where, str)
    urdf = _resolve_urdf(urdf_spec, desc_path.parent)
    if urdf.suffix.lower() in (".xml", ".mjcf"):  # MuJoCo MJCF: Pinocchio's parser, as an equivalent URDF
        from .mjcf import mjcf_to_urdf

        urdf = mjcf_to_urdf(urdf)
    urdf_bytes = urdf.read_bytes()
    sha = hashlib.sha256(urdf_bytes).hexdigest()

    extra_dirs = doc.get("package_dirs", [])
    if not isinstance(extra_dirs, list) or not all(isinstance(x, str) for x in extra_dirs):
        raise HandDescriptionError(f"{where}: 'package_dirs' must be a list of strings")
    pkg_dirs = [
        (desc_path.parent / d).resolve() if not Path(d).is_absolute() else Path(d)
        for d in extra_dirs
    ]
    pkg_dirs += [urdf.parent, *urdf.parents]
    try:
        pkg_dirs.append(example_robot_data_dir().parent)
    except HandDescriptionError:
        pass

    tol = doc.get("tolerances", {})
    if not isinstance(tol, dict):
        raise HandDescriptionError(f"{where}: [tolerances] must be a table")
    unknown_tol = set(tol) - {"reach", "link_penetration", "tip_penetration"}
    if unknown_tol:
        raise HandDescriptionError(
            f"{where}: unknown key(s) in [tolerances]: {', '.join(sorted(unknown_tol))} "
            "(known: reach, link_penetration, tip_penetration)"
        )
    reach_tol = _get(tol, "reach", where, float, False, defaults.REACH_TOLERANCE)
    link_tol = _get(tol, "link_penetration", where, float, False, defaults.LINK_PENETRATION_TOL)
    tip_tol = _get(tol, "tip_penetration", where, float, False, defaults.TIP_PENETRATION_TOL)
    if reach_tol <= 0 or link_tol < 0 or tip_tol < 0:
        raise HandDescriptionError(f"{where}: tolerances must be >= 0 (reach > 0)")

    approach = _get(doc, "approach_direction", where, "vec3", False, np.array([0.0, 0.0, 1.0]))
    if np.linalg.norm(approach) < 1e-12:
        raise HandDescriptionError(f"{where}: 'approach_direction' must be a non-zero vector")
    planar = doc.get("planar", False)
    if not isinstance(planar, bool):
        raise HandDescriptionError(f"{where}: 'planar' must be true or false, got {planar!r}")

    raw_fingers = doc.get("fingers")
    if not isinstance(raw_fingers, list) or not raw_fingers:
        raise HandDescriptionError(f"{where}: needs at least one [[fingers]] table")

    srdf_spec = srdf if srdf is not None else doc.get("srdf")
    disabled = () if srdf_spec is None else read_srdf_disabled_pairs(_resolve_urdf(str(srdf_spec), desc_path.parent))
    full = _build_model(urdf)
    palm_fid = _frame_id(full, palm_frame, "palm_frame", urdf)
    palm_joint = int(full.frames[palm_fid].parentJoint)

    specs, finger_joint_names, seen = [], [], set()
    for i, fd in enumerate(raw_fingers):
        fw = f"{where}: finger #{i + 1}"
        if not isinstance(fd, dict):
            raise HandDescriptionError(f"{fw} must be a table")
        fname = _get(fd, "name", fw, str)
        fw = f"{where}: finger '{fname}'"
        if fname in seen:
            raise HandDescriptionError(f"{fw}: duplicate finger name")
        seen.add(fname)
        tip_frame = _get(fd, "tip_frame", fw, str)
        radius = _get(fd, "tip_radius", fw, float)
        if radius < 0:
            raise HandDescriptionError(f"{fw}: 'tip_radius' must be >= 0 [m], got {radius}")
        offset = _get(fd, "tip_offset", fw, "vec3", False, np.zeros(3))
        pad = _get(fd, "pad_direction", fw, "vec3")
        if np.linalg.norm(pad) < 1e-12:
            raise HandDescriptionError(f"{fw}: 'pad_direction' must be a non-zero vector")
        half_deg = _get(fd, "pad_half_angle_deg", fw, float, False, defaults.PAD_HALF_ANGLE_DEG)
        if not 0 < half_deg <= 180:
            raise HandDescriptionError(
                f"{fw}: 'pad_half_angle_deg' must be in (0, 180] degrees, got {half_deg}"
            )
        tip_fid = _frame_id(full, tip_frame, f"finger '{fname}' tip_frame", urdf)
        chain = _chain(full, int(full.frames[tip_fid].parentJoint), palm_joint)
        if not chain:
            why = (
                "is not below the palm frame in the kinematic tree"
                if chain is None
                else "is attached to the palm by fixed joints only"
            )
            raise FingerWithoutJointsError(
                f"{fw}: tip frame '{tip_frame}' {why}, so the finger has no joints; pick a tip "
                f"frame moved by the finger's joints. Available frames: "
                f"{', '.join(_frame_names(full))}"
            )
        chain_names, jnames, mimic = _actuated(full, chain, fw)
        overlap = set(chain_names) & set(finger_joint_names)
        if overlap:
            raise HandDescriptionError(
                f"{fw}: shares joint(s) {', '.join(sorted(overlap))} with another finger"
            )
        finger_joint_names += chain_names
        rest = fd.get("rest")
        specs.append((fname, tip_frame, radius, offset, pad, half_deg, jnames, rest, chain_names, mimic))

    # reduced model: lock every joint that belongs to no finger
    keep = set(finger_joint_names) | {n for spec in specs for n in spec[6]}
    lock = [j for j in range(1, full.njoints) if full.names[j] not in keep]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    data = model.createData()
    q0 = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q0)
    palm_fid = int(model.getFrameId(palm_frame))
    palm_in_world = np.asarray(data.oMf[palm_fid].homogeneous).copy()

    built, rest_q = [], q0.copy()
    for fname, tip_frame, radius, offset, pad, half_deg, jnames, rest, chain_names, mimic in specs:
        fw = f"{where}: finger '{fname}'"
        jids = tuple(int(model.getJointId(n)) for n in chain_names)
        qidx = np.array([model.joints[model.getJointId(n)].idx_q for n in jnames], dtype=np.int64)
        lower = np.asarray(model.lowerPositionLimit)[qidx].astype(float)
        upper = np.asarray(model.upperPositionLimit)[qidx].astype(float)
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))) or np.any(upper < lower):
            raise HandDescriptionError(
                f"{fw}: joints {', '.join(jnames)} need finite URDF limits (lower <= upper)"
            )
        if rest is None:
            rest_v = np.clip(0.0, lower, upper)
        else:
            try:
                rest_v = np.asarray(rest, dtype=float).reshape(len(jnames))
            except (TypeError, ValueError):
                raise HandDescriptionError(
                    f"{fw}: 'rest' must be a list of {len(jnames)} numbers (one per joint: "
                    f"{', '.join(jnames)})"
                ) from None
            if np.any(rest_v < lower) or np.any(rest_v > upper):
                raise HandDescriptionError(f"{fw}: 'rest' values must lie within joint limits")
        rest_q[qidx] = rest_v
        tip_fid = int(model.getFrameId(tip_frame))
        tf = model.frames[tip_fid]
        point_name = f"{fname}_tip_point"
        placement = tf.placement * pin.SE3(np.eye(3), offset)
        point_fid = int(
            model.addFrame(pin.Frame(point_name, tf.parentJoint, tip_fid, placement, pin.OP_FRAME))
        )
        built.append(
            Finger(
                name=fname,
                tip_frame=tip_frame,
                tip_radius=radius,
                tip_offset=_ro(offset),
                pad_direction=_ro(pad / np.linalg.norm(pad)),
                pad_half_angle=math.radians(half_deg),
                joint_names=tuple(jnames),
                q_indices=_ro(qidx),
                lower=_ro(lower),
                upper=_ro(upper),
                rest=_ro(rest_v),
                frame_id=point_fid,
                joint_ids=jids,
                chain_joint_names=tuple(chain_names),
                mimic=mimic,
            )
        )

    if fingers is None:
        selected = tuple(built)
    else:
        if isinstance(fingers, str):
            names = [s.strip() for s in fingers.split(",") if s.strip()]
        else:
            names = list(fingers)
        by_name = {f.name: f for f in built}
        bad = [n for n in names if n not in by_name]
        if bad or not names:
            raise UnknownFingerError(
                f"hand '{name}' has no finger(s) {', '.join(map(repr, bad)) or '(none given)'}; "
                f"its fingers are: {', '.join(by_name)}"
            )
        if len(set(names)) != len(names):
            raise UnknownFingerError(f"finger subset {names} repeats a finger")
        selected = tuple(by_name[n] for n in names)

    return Hand(
        name=name,
        description_path=desc_path,
        urdf_path=urdf,
        urdf_sha256=sha,
        package_dirs=tuple(dict.fromkeys(pkg_dirs)),
        palm_frame=palm_frame,
        palm_frame_id=palm_fid,
        fingers=selected,
        all_fingers=tuple(built),
        model=model,
        rest_configuration=_ro(rest_q),
        palm_in_world=_ro(palm_in_world),
        reach_tolerance=reach_tol,
        link_penetration_tol=link_tol,
        tip_penetration_tol=tip_tol,
        approach_direction=_ro(approach / np.linalg.norm(approach)),
        planar=planar,
        disabled_collision_pairs=disabled,
    )


def read_srdf_disabled_pairs(path: Path) -> tuple:
    """The ``<disable_collisions link1=... link2=...>`` pairs of an SRDF file, each sorted.

    Raises:
        HandDescriptionError: the file cannot be read or is not XML.
    """
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(str(path)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise HandDescriptionError(f"cannot read SRDF {path}: {exc}") from None
    pairs = set()
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if a and b and a != b:
            pairs.add(tuple(sorted((a, b))))
    return tuple(sorted(pairs))


def _ro(a) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a
