"""The hand's link geometry, read from the URDF once per hand (yourdfpy's one job).

Every collision element of every URDF link becomes a :class:`LinkElement`: its link, the
Pinocchio BODY frame that carries it, the finger whose joints move it, whether it is the touching
fingertip, its shape (box, sphere, cylinder, or a trimesh-loaded mesh with the URDF ``scale``) and
its origin in the link frame. :mod:`reach_icr.hand.collision` erodes and checks them with FCL; the
viewers draw them (:func:`posed_meshes`). :func:`hand_geometry` builds the list once per hand
files (:attr:`~reach_icr.hand.model.Hand.key`) and process.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
import trimesh
import yourdfpy

from ..errors import URDFLoadError
from .model import Hand

__all__ = ["LinkElement", "hand_geometry", "posed_meshes", "resolve_mesh_uri"]


def resolve_mesh_uri(uri: str, urdf_path: Path, package_dirs) -> Path:
    """Resolve a URDF mesh ``filename`` (``package://pkg/rel``, ``file://``, or relative).

    Raises:
        URDFLoadError: the file cannot be found (the message lists the folders searched).
    """
    tried = []
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg, _, rel = rest.partition("/")
        for d in package_dirs:
            d = Path(d)
            for cand in (d / pkg / rel, d / rel) if d.name != pkg else (d / rel,):
                tried.append(cand)
                if cand.is_file():
                    return cand
    else:
        p = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
        cand = p if p.is_absolute() else urdf_path.parent / p
        tried.append(cand)
        if cand.is_file():
            return cand
    raise URDFLoadError(
        f"mesh '{uri}' of {urdf_path.name} not found; looked in: "
        f"{', '.join(str(t) for t in tried[:8])}. Add its root to the hand's package_dirs"
    )


@dataclass(frozen=True, eq=False)
class LinkElement:
    """One collision element of a URDF link."""

    link: str
    """URDF link name (also a Pinocchio BODY frame)."""
    frame_id: int
    """Pinocchio frame id of the link."""
    in_hand: bool
    """Whether the link is the palm or below it in the URDF tree (an arm's links are not)."""
    finger: str | None
    """Finger whose joints move the link, ``None`` for the palm and links fixed to it."""
    is_tip: bool
    """Whether the link holds the finger's tip frame (the touching fingertip)."""
    kind: str
    """``"box"``, ``"sphere"``, ``"cylinder"`` or ``"mesh"``."""
    params: object = field(repr=False)
    """Box size ``(3,)`` [m], sphere radius [m], cylinder ``(radius, length)`` [m], or a mesh's
    ``(vertices (V, 3) [m], faces (F, 3), vertex normals (V, 3))``."""
    origin_in_link: np.ndarray
    """``(4, 4)`` float [m]: pose of the element in the link frame (URDF collision origin)."""

    def triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """``(vertices (V, 3) [m], faces (F, 3) int)`` in the element's frame, for drawing."""
        if self.kind == "box":
            m = trimesh.creation.box(extents=self.params)
        elif self.kind == "sphere":
            m = trimesh.creation.icosphere(subdivisions=2, radius=self.params)
        elif self.kind == "cylinder":
            m = trimesh.creation.cylinder(radius=self.params[0], height=self.params[1], sections=16)
        else:
            return self.params[0], np.asarray(self.params[1], dtype=np.int64)
        return np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)


def _hand_links(robot, palm: str) -> list[str]:
    children: dict[str, list[str]] = {}
    for j in robot.robot.joints:
        children.setdefault(j.parent, []).append(j.child)
    if palm not in robot.link_map:
        return list(robot.link_map)
    out, stack = [], [palm]
    while stack:
        name = stack.pop()
        out.append(name)
        stack.extend(children.get(name, []))
    return out


def _shape(g, hand: Hand):
    """``(kind, params)`` of a yourdfpy geometry, or ``None`` for an unsupported one."""
    if g.box is not None:
        return "box", g.box.size
    if g.sphere is not None:
        return "sphere", g.sphere.radius
    if g.cylinder is not None:
        return "cylinder", (g.cylinder.radius, g.cylinder.length)
    if g.mesh is None:
        return None
    path = resolve_mesh_uri(g.mesh.filename, hand.urdf_path, hand.package_dirs)
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:
        raise URDFLoadError(f"cannot load mesh {path}: {exc}") from None
    if g.mesh.scale is not None:
        mesh.apply_scale(np.asarray(g.mesh.scale, dtype=float))
    return "mesh", (np.asarray(mesh.vertices), np.asarray(mesh.faces), np.asarray(mesh.vertex_normals))


def _site_parent(robot, link: str) -> str:
    """A geometry-less tip link (a site): the link it is fixed to (up to 3 fixed joints up)."""
    for _ in range(3):
        lk = robot.link_map.get(link)
        up = next((j for j in robot.robot.joints if j.child == link and j.type == "fixed"), None)
        if lk is None or lk.collisions or up is None:
            break
        link = up.parent
    return link


def _finger_of_links(hand: Hand, robot):
    """``(finger of a Pinocchio joint id, touching link per finger)``."""
    model = hand.model
    finger_of_joint = {j: f.name for f in hand.all_fingers for j in f.joint_ids}
    tip_link = {}
    for f in hand.all_fingers:
        fr = model.frames[model.getFrameId(f.tip_frame)]
        # the tip frame may be a fixed-joint frame: the touching link is its parent body
        tip_link[f.name] = _site_parent(robot, fr.name if fr.type == pin.BODY else model.frames[fr.parentFrame].name)
    return finger_of_joint, tip_link


def _link_finger(model, fid: int, finger_of_joint: dict) -> str | None:
    """The finger moving a link: that of its joint, or of the nearest finger joint above it."""
    j = int(model.frames[fid].parentJoint)
    fname = finger_of_joint.get(j)
    while fname is None and j > 0:
        fname = finger_of_joint.get(j)
        j = int(model.parents[j])
    return fname


def _read(hand: Hand) -> tuple[LinkElement, ...]:
    try:
        robot = yourdfpy.URDF.load(str(hand.urdf_path), build_scene_graph=False, load_meshes=False,
                                   load_collision_meshes=False)
    except Exception as exc:
        raise URDFLoadError(f"yourdfpy cannot read {hand.urdf_path}: {exc}") from None
    model = hand.model
    finger_of_joint, tip_link = _finger_of_links(hand, robot)
    in_hand = _hand_links(robot, hand.palm_frame)
    order = in_hand + [name for name in robot.link_map if name not in set(in_hand)]
    out = []
    for link in order:
        if not model.existFrame(link, pin.BODY):
            continue
        fid = int(model.getFrameId(link, pin.BODY))
        fname = _link_finger(model, fid, finger_of_joint)
        for col in robot.link_map[link].collisions:
            shape = _shape(col.geometry, hand)
            if shape is None:
                continue
            origin = np.eye(4) if col.origin is None else np.asarray(col.origin, dtype=float)
            out.append(LinkElement(link, fid, link in set(in_hand), fname,
                                   fname is not None and tip_link.get(fname) == link, *shape, origin))
    return tuple(out)


_GEOMETRY: dict[str, tuple[LinkElement, ...]] = {}


def hand_geometry(hand: Hand) -> tuple[LinkElement, ...]:
    """Every collision element of the hand's URDF links, read once per hand files and process:
    the palm and the links below it first (in URDF tree order), then any other link (an arm's).

    Raises:
        URDFLoadError: yourdfpy cannot read the URDF, or a mesh is missing or unreadable.
    """
    if hand.key not in _GEOMETRY:
        _GEOMETRY[hand.key] = _read(hand)
    return _GEOMETRY[hand.key]


def posed_meshes(hand: Hand, finger_q: dict | None, palm_in_object) -> list[tuple[np.ndarray, np.ndarray]]:
    """Triangle meshes of every collision element, posed in the object frame (for viewers).

    Args:
        hand: the hand.
        finger_q: ``{finger name: (k,) joint values}``; other fingers at rest.
        palm_in_object: ``(4, 4)`` pose of the palm in the object frame.

    Returns:
        A list of ``(vertices (V, 3) [m], faces (F, 3) int)``, one per collision element.
    """
    elements = hand_geometry(hand)
    link_in_palm = hand.frames_in_palm(hand.configuration(finger_q), [e.frame_id for e in elements])
    palm_in_object = np.asarray(palm_in_object, dtype=float)
    out = []
    for e, L in zip(elements, link_in_palm, strict=True):
        P = palm_in_object @ L @ e.origin_in_link
        v, f = e.triangles()
        out.append((np.asarray(v) @ P[:3, :3].T + P[:3, 3], f))
    return out
