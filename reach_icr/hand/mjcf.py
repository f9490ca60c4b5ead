"""MuJoCo MJCF hands: read by Pinocchio's MJCF parser, written out as an equivalent URDF.

Everything downstream of a hand (the workspace cache keyed by the URDF's hash, the FCL collision
model, the 3D viewer, the database's hand keys) reads a URDF. :func:`mjcf_to_urdf` therefore
converts once: Pinocchio builds the kinematic model (``buildModelFromMJCF``) and the collision and
visual geometry (``buildGeomFromMJCF``), and the same tree is written as URDF:

- one link per body (Pinocchio ``BODY`` frame) and per site (``OP_FRAME``, e.g. a fingertip site),
  named as in the MJCF; sites and joint-less bodies hang from their body by fixed joints;
- one joint per MJCF hinge / slide joint, with its axis, placement and range (``revolute`` /
  ``prismatic``; a joint without a range becomes ``continuous``, which the hand loader rejects for a
  finger, since workspaces need limits); a ``free`` or ``ball`` joint (a floating base) becomes
  ``fixed``, with a warning;
- the geometry: boxes, spheres and cylinders as URDF primitives, capsules and ellipsoids as STL
  meshes written next to the URDF, meshes by their file path and scale; other shapes are left out,
  with a warning.

The URDF goes to ``<cache>/mjcf/<sha256 of the MJCF>/<stem>.urdf`` (the workspace cache folder),
so converting the same file again reuses it. MJCF features with no URDF counterpart (tendons,
equality constraints, actuators, contact exclusions) do not matter for the kinematics and are
not carried over; ``<contact><exclude>`` pairs can be given as an SRDF instead.
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from ..errors import URDFLoadError
from .workspace import cache_root

__all__ = ["mjcf_to_urdf"]


def _origin(M: np.ndarray) -> str:
    R = M[:3, :3]
    rpy = pin.rpy.matrixToRpy(R)
    xyz = " ".join(f"{x:.9g}" for x in M[:3, 3])
    return f'<origin xyz="{xyz}" rpy="{" ".join(f"{x:.9g}" for x in rpy)}"/>'


def _shape_xml(obj, out_dir: Path, stem: str) -> str | None:
    """URDF ``<geometry>`` of one Pinocchio geometry object, or ``None`` (unsupported)."""
    import trimesh

    g = obj.geometry
    kind = type(g).__name__
    if kind == "Box":
        size = " ".join(f"{2 * x:.9g}" for x in np.asarray(g.halfSide))
        return f'<box size="{size}"/>'
    if kind == "Sphere":
        return f'<sphere radius="{g.radius:.9g}"/>'
    if kind == "Cylinder":
        return f'<cylinder radius="{g.radius:.9g}" length="{2 * g.halfLength:.9g}"/>'
    if kind in ("Capsule", "Ellipsoid"):
        if kind == "Capsule":
            m = trimesh.creation.capsule(height=2 * float(g.halfLength), radius=float(g.radius), count=[16, 16])
        else:
            m = trimesh.creation.icosphere(subdivisions=3)
            m.apply_scale(np.asarray(g.radii, dtype=float))
        path = out_dir / f"{stem}.stl"
        m.export(str(path))
        return f"<mesh filename={quoteattr(path.name)}/>"
    mesh_path = getattr(obj, "meshPath", "")
    if mesh_path and Path(mesh_path).is_file():
        scale = " ".join(f"{x:.9g}" for x in np.asarray(obj.meshScale, dtype=float))
        return f"<mesh filename={quoteattr(str(Path(mesh_path).resolve()))} scale=\"{scale}\"/>"
    warnings.warn(f"MJCF geometry '{obj.name}' ({kind}) has no URDF counterpart: left out", stacklevel=3)
    return None


def _axis_joint(short: str, jm, name: str, lo: float, hi: float) -> tuple[str, str]:
    """``(URDF type, inner xml)`` of one 1-DoF Pinocchio joint model."""
    axes = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}
    if short in ("RX", "RY", "RZ", "PX", "PY", "PZ"):
        axis = np.array(axes[short[1]], dtype=float)
        kind = "revolute" if short[0] == "R" else "prismatic"
    elif short in ("RevoluteUnaligned", "PrismaticUnaligned"):
        axis = np.asarray((jm.extract() if hasattr(jm, "extract") else jm).axis, dtype=float)
        kind = "revolute" if short.startswith("R") else "prismatic"
    else:
        warnings.warn(f"MJCF joint '{name}' ({short}) becomes a fixed joint in the URDF", stacklevel=4)
        return "fixed", ""
    ax = " ".join(f"{x:.9g}" for x in axis)
    if np.isfinite(lo) and np.isfinite(hi) and lo < hi:
        return kind, f'<axis xyz="{ax}"/><limit lower="{lo:.9g}" upper="{hi:.9g}" effort="1" velocity="1"/>'
    return ("continuous" if kind == "revolute" else kind), f'<axis xyz="{ax}"/>'


def _joint_parts(model, j: int, body_joints: dict) -> list[tuple[str, str, str, np.ndarray]]:
    """``[(name, URDF type, inner xml, origin in the previous part (4, 4))]`` of Pinocchio joint
    ``j``: one part, or one per sub-joint of a composite (an MJCF body with several joints)."""
    jm = model.joints[j]
    short = jm.shortname().replace("JointModel", "")
    lo_all, hi_all = model.lowerPositionLimit, model.upperPositionLimit
    if short != "Composite":
        kind, inner = _axis_joint(short, jm, model.names[j], lo_all[jm.idx_q], hi_all[jm.idx_q])
        return [(model.names[j], kind, inner, np.eye(4))]
    comp = jm.extract()
    first = model.names[j].removeprefix("Composite_")
    names = next((v for v in body_joints.values() if v and v[0] == first), None)
    parts = []
    base = comp.joints[0].idx_q
    for k, (sj, M) in enumerate(zip(comp.joints, comp.jointPlacements)):
        q = jm.idx_q + sj.idx_q - base
        nm = names[k] if names and k < len(names) else f"{first}_{k}"
        kind, inner = _axis_joint(sj.shortname().replace("JointModel", ""), sj, nm, lo_all[q], hi_all[q])
        parts.append((nm, kind, inner, np.asarray(M.homogeneous)))
    return parts


def _body_joints(src: Path) -> dict:
    """``{body name: [joint names in order]}`` read from the MJCF (composite joints' names)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(str(src)).getroot()
    except (OSError, ET.ParseError):
        return {}
    return {b.get("name", ""): [j.get("name", "") for j in b.findall("joint")] for b in root.iter("body")}


class _Converter:
    """The URDF links and joints of a Pinocchio model read from MJCF, built body by body."""

    def __init__(self, model, body_joints: dict):
        self.model, self.body_joints = model, body_joints
        self.frames = frames = model.frames
        self.placement = [np.asarray(f.placement.homogeneous) for f in frames]
        self.link_frames = [i for i, f in enumerate(frames) if f.type in (pin.BODY, pin.OP_FRAME) and i > 0]
        self.names = {i: frames[i].name for i in self.link_frames}
        self.links: list[str] = []
        self.joints: list[str] = []
        self.geo_xml: dict[int, list[str]] = {i: [] for i in self.link_frames}

    def owner(self, i: int) -> int | None:
        """The nearest link frame at or above frame ``i``."""
        while i > 0 and i not in self.names:
            i = int(self.frames[i].parentFrame)
        return i if i in self.names else None

    def geometry(self, geoms: dict, out: Path) -> None:
        """The collision and visual elements of every link (mesh files written under ``out``)."""
        for kind, tag in ((pin.GeometryType.COLLISION, "collision"), (pin.GeometryType.VISUAL, "visual")):
            for k, obj in enumerate(geoms[kind].geometryObjects):
                link = self.owner(int(obj.parentFrame))
                if link is None:
                    continue
                shape = _shape_xml(obj, out, f"{tag}_{k}")
                if shape is None:
                    continue
                M = np.linalg.inv(self.placement[link]) @ np.asarray(obj.placement.homogeneous)
                self.geo_xml[link].append(f"<{tag}>{_origin(M)}<geometry>{shape}</geometry></{tag}>")

    def body(self, i: int) -> None:
        """The link of frame ``i`` and the joints that attach it."""
        frames, names = self.frames, self.names
        self.links.append(f"<link name={quoteattr(names[i])}>{''.join(self.geo_xml[i])}</link>")
        f = frames[i]
        parent_frame = int(f.parentFrame)
        pf = frames[parent_frame]
        if pf.type == pin.JOINT and int(pf.parentJoint) == int(f.parentJoint):
            self._moving(i, int(f.parentJoint), parent_frame)
        else:  # a joint-less body or a site: fixed to the link above it (same Pinocchio joint)
            parent_link = self.owner(parent_frame)
            if parent_link is None or parent_link == i:
                return
            origin = np.linalg.inv(self.placement[parent_link]) @ self.placement[i]
            self.joints.append(f'<joint name={quoteattr(names[i] + "__fixed")} type="fixed"><parent link='
                               f"{quoteattr(names[parent_link])}/><child link={quoteattr(names[i])}/>"
                               f"{_origin(origin)}</joint>")

    def _moving(self, i: int, j: int, parent_frame: int) -> None:
        """A moving body: the URDF joint at the Pinocchio joint ``j``; the body offset by a fixed
        joint if needed."""
        names, placement, links, joints = self.names, self.placement, self.links, self.joints
        parent_link = self.owner(int(self.frames[parent_frame].parentFrame))
        if parent_link is None:
            return
        parent_joint_pose = placement[parent_link]  # parent link in the parent's joint frame
        origin = np.linalg.inv(parent_joint_pose) @ np.asarray(self.model.jointPlacements[j].homogeneous)
        child = names[i]
        if not np.allclose(placement[i], np.eye(4), atol=1e-12):
            child = f"{names[i]}__joint"
            links.append(f"<link name={quoteattr(child)}/>")
            joints.append(f'<joint name={quoteattr(names[i] + "__offset")} type="fixed">'
                          f"<parent link={quoteattr(child)}/><child link={quoteattr(names[i])}/>"
                          f"{_origin(placement[i])}</joint>")
        parts = _joint_parts(self.model, j, self.body_joints)
        parent = names[parent_link]
        for k, (jname, kind, inner, M) in enumerate(parts):
            link = child if k == len(parts) - 1 else f"{names[i]}__{jname}"
            if link != child:
                links.append(f"<link name={quoteattr(link)}/>")
            joints.append(f"<joint name={quoteattr(jname)} type=\"{kind}\"><parent link={quoteattr(parent)}/>"
                          f"<child link={quoteattr(link)}/>{_origin(origin @ M if k == 0 else M)}{inner}</joint>")
            parent = link


def mjcf_to_urdf(path, out_dir=None) -> Path:
    """Convert an MJCF file to an equivalent URDF (module docstring) and return its path.

    Args:
        path: the MJCF (``.xml``) file.
        out_dir: where to write; default ``<cache>/mjcf/<sha256>/``.

    Raises:
        URDFLoadError: Pinocchio cannot parse the file.
    """
    src = Path(path).resolve()
    try:
        data = src.read_bytes()
        model = pin.buildModelFromMJCF(str(src))
        geoms = {kind: pin.buildGeomFromMJCF(model, str(src), kind)
                 for kind in (pin.GeometryType.COLLISION, pin.GeometryType.VISUAL)}
    except (OSError, RuntimeError, ValueError) as exc:
        raise URDFLoadError(f"MJCF {src} fails to parse: {exc}") from None
    sha = hashlib.sha256(data).hexdigest()
    body_joints = _body_joints(src)
    out = Path(out_dir) if out_dir is not None else cache_root() / "mjcf" / sha[:16]
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{src.stem}.urdf"

    conv = _Converter(model, body_joints)
    conv.geometry(geoms, out)
    for i in conv.link_frames:
        conv.body(i)
    links, joints = conv.links, conv.joints
    text = (f'<?xml version="1.0"?>\n<!-- generated by reach-icr from {src.name} (sha256 {sha}) -->\n'
            f"<robot name={quoteattr(model.name or src.stem)}>\n" + "\n".join(links + joints) + "\n</robot>\n")
    if not target.is_file() or target.read_text() != text:
        tmp = target.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(target)
    return target
