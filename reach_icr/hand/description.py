"""Hand descriptions: the TOML file that names a hand's URDF, palm frame and fingers.

:func:`read_description` reads and checks it (no URDF parsing: :mod:`reach_icr.hand.model` builds
the Pinocchio model from the result).

Hand description (TOML)
-----------------------
.. code-block:: toml

    name = "allegro"                       # optional, defaults to the file stem
    description = "Allegro right hand"     # optional, free text
    urdf = "example-robot-data:robots/allegro_hand_description/urdf/allegro_right_hand.urdf"
    palm_frame = "palm_link"
    package_dirs = []                      # optional, extra roots for package:// mesh URIs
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
- A finger's joints are the joints on the kinematic chain from the palm frame to its tip frame,
  with the URDF limits. Only 1-DoF revolute and prismatic joints are supported (a URDF
  ``mimic`` is ignored: each mimicking joint is an independent joint of its finger).
- Joints that belong to no finger (an arm the hand is mounted on, say) are locked at zero in a
  reduced Pinocchio model; the model's configuration vector holds the finger joints only.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import math
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import defaults
from ..errors import HandDescriptionError, UnknownHandError, URDFLoadError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the tomli backport, a dependency there
    try:
        import tomli as tomllib
    except ModuleNotFoundError:
        tomllib = None

__all__ = [
    "FingerSpec",
    "HandDescription",
    "available_hands",
    "description_from_doc",
    "example_robot_data_dir",
    "read_description",
    "read_srdf_disabled_pairs",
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
# the description
@dataclass(frozen=True, eq=False)
class FingerSpec:
    """One ``[[fingers]]`` table, checked."""

    name: str
    """Finger name (unique within the hand)."""
    tip_frame: str
    """URDF frame of the fingertip."""
    tip_radius: float
    """Surface-to-tip-point offset [m]."""
    tip_offset: np.ndarray
    """``(3,)`` [m]: tip point in the tip frame."""
    pad_direction: np.ndarray
    """``(3,)`` [-]: pad outward direction in the tip frame (not normalized)."""
    pad_half_angle_deg: float
    """Cone of surface normals the pad can touch [deg]."""
    rest: object
    """Joint values when the finger is unused (checked against the joints by the model), or ``None``."""


@dataclass(frozen=True, eq=False)
class HandDescription:
    """A hand description file, read and checked (everything but what needs the URDF)."""

    path: Path
    """The TOML file."""
    name: str
    """Hand name (``name``, or the file stem)."""
    urdf: Path
    """The resolved URDF file."""
    urdf_sha256: str
    """SHA-256 of the URDF file's bytes."""
    sha256: str
    """SHA-256 of the description file's bytes."""
    palm_frame: str
    """Palm frame name."""
    package_dirs: tuple[Path, ...]
    """Roots searched for ``package://`` mesh URIs."""
    reach_tolerance: float
    """Workspace filter tolerance [m]."""
    link_penetration_tol: float
    """Allowed penetration of non-tip links [m]."""
    tip_penetration_tol: float
    """Allowed penetration of the touching tip [m]."""
    approach_direction: np.ndarray
    """``(3,)`` [-]: unit approach direction, palm frame."""
    planar: bool
    """Whether the hand works in the palm's ``z = 0`` plane."""
    fingers: tuple[FingerSpec, ...]
    """The fingers, in the file's order."""
    disabled_collision_pairs: tuple = ()
    """``((link_a, link_b), ...)`` sorted: an SRDF's ``disable_collisions`` pairs (key ``srdf``)."""
    srdf_sha256: str | None = None
    """SHA-256 of the SRDF file's bytes, ``None`` without an SRDF (keys the hand's collision model)."""


def _read_toml(path: Path) -> dict:
    if tomllib is None:
        raise HandDescriptionError(
            "reading hand descriptions on Python 3.10 needs the `tomli` package: "
            "`pip install tomli` (or use Python >= 3.11)"
        )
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


def _package_dirs(doc: dict, where: str, desc_path: Path, urdf: Path) -> tuple[Path, ...]:
    extra_dirs = doc.get("package_dirs", [])
    if not isinstance(extra_dirs, list) or not all(isinstance(x, str) for x in extra_dirs):
        raise HandDescriptionError(f"{where}: 'package_dirs' must be a list of strings")
    pkg_dirs = [(desc_path.parent / d).resolve() if not Path(d).is_absolute() else Path(d) for d in extra_dirs]
    pkg_dirs += [urdf.parent, *urdf.parents]
    try:
        pkg_dirs.append(example_robot_data_dir().parent)
    except HandDescriptionError:
        pass
    return tuple(dict.fromkeys(pkg_dirs))


def _tolerances(doc: dict, where: str) -> tuple[float, float, float]:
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
    return reach_tol, link_tol, tip_tol


def _finger_spec(fd, i: int, where: str, seen: set) -> FingerSpec:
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
        raise HandDescriptionError(f"{fw}: 'pad_half_angle_deg' must be in (0, 180] degrees, got {half_deg}")
    return FingerSpec(fname, tip_frame, radius, offset, pad, half_deg, fd.get("rest"))


def read_srdf_disabled_pairs(path: Path) -> tuple:
    """The ``<disable_collisions link1=... link2=...>`` pairs of an SRDF file, each sorted.

    Raises:
        HandDescriptionError: the file cannot be read or is not XML.
    """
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


def read_description(name_or_path) -> HandDescription:
    """Read and check a hand description file (module docstring).

    Raises:
        UnknownHandError: not a shipped hand name nor an existing file.
        HandDescriptionError: bad TOML, missing or malformed keys, duplicate finger names.
        URDFLoadError: the URDF file is missing.
    """
    desc_path = _resolve_description(name_or_path)
    return description_from_doc(_read_toml(desc_path), desc_path)


def _robot_file(doc: dict, where: str, base: Path) -> Path:
    """The URDF (or MuJoCo MJCF, converted to an equivalent URDF) a description names."""
    spec = _get(doc, "mjcf" if "mjcf" in doc and "urdf" not in doc else "urdf", where, str)
    urdf = _resolve_urdf(spec, base)
    if urdf.suffix.lower() in (".xml", ".mjcf"):  # MuJoCo MJCF: Pinocchio's parser, as an equivalent URDF
        from .mjcf import mjcf_to_urdf  # mjcf builds on this module

        urdf = mjcf_to_urdf(urdf)
    return urdf


def description_from_doc(doc: dict, desc_path, srdf=None) -> HandDescription:
    """Check a parsed description (the TOML's tables) that comes from ``desc_path``.

    Args:
        doc: the description, as read from TOML (module docstring).
        desc_path: where it comes from (relative paths resolve against its folder; hands are keyed
            by this file's hash). For a hand built without a TOML file, the URDF/MJCF file.
        srdf: an SRDF file whose ``disable_collisions`` pairs the finger-finger check skips; the
            description key ``srdf`` (relative to ``desc_path``) when ``None``.

    Raises:
        HandDescriptionError, URDFLoadError: as :func:`read_description`.
    """
    desc_path = Path(desc_path)
    where = str(desc_path)
    if not isinstance(doc, dict):
        raise HandDescriptionError(f"{where}: top level must be a table")
    name = _get(doc, "name", where, str, required=False, default=desc_path.stem)
    palm_frame = _get(doc, "palm_frame", where, str)
    urdf = _robot_file(doc, where, desc_path.parent)
    sha = hashlib.sha256(urdf.read_bytes()).hexdigest()
    pkg_dirs = _package_dirs(doc, where, desc_path, urdf)
    reach_tol, link_tol, tip_tol = _tolerances(doc, where)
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
    srdf_path = None if srdf_spec is None else _resolve_urdf(str(srdf_spec), desc_path.parent)
    disabled = () if srdf_path is None else read_srdf_disabled_pairs(srdf_path)
    srdf_sha = None if srdf_path is None else hashlib.sha256(srdf_path.read_bytes()).hexdigest()
    seen: set = set()
    specs = tuple(_finger_spec(fd, i, where, seen) for i, fd in enumerate(raw_fingers))
    desc_sha = hashlib.sha256(desc_path.read_bytes()).hexdigest()
    return HandDescription(desc_path, name, urdf, sha, desc_sha, palm_frame, pkg_dirs, reach_tol, link_tol, tip_tol,
                           approach / np.linalg.norm(approach), planar, specs, disabled, srdf_sha)
