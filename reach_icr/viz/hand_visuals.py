"""The hand's URDF visual geometry, posed and coloured, and the colours of the plan pictures.

:func:`hand_visual_meshes` reads each link's ``<visual>`` elements (meshes, boxes, cylinders,
spheres) with yourdfpy and poses them by Pinocchio forward kinematics. Only the palm link and the
links below it are drawn (an arm the hand is mounted on is left out); a link without visual
geometry falls back to its collision geometry.

Colours, first that applies: the URDF ``<material>`` colour; else the mesh file's own colours,
**per part** (a COLLADA ``.dae`` read through pycollada is a scene of parts, each with its
material: the Panda's hand is white with black pads, so it is kept as parts, not merged into one
mesh, which would keep only one material); else grey. Mesh files are read once per process.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

__all__ = ["FINGER_COLOURS", "hand_visual_meshes", "paint", "region_colour", "rgba"]

#: RGB colours of the fingers' regions, in finger order (cycled). Hues differ by >= 25 degrees so
#: that each one can be told apart in a rendered picture.
FINGER_COLOURS = (
    (0.89, 0.10, 0.11), (0.22, 0.49, 0.72), (0.30, 0.69, 0.29), (0.60, 0.31, 0.64),
    (1.00, 0.50, 0.00), (0.93, 0.85, 0.10),
)
HAND_GREY = (0.55, 0.58, 0.62)
#: Opacity of the hand in the 3D viewer: translucent, so the regions under the fingertips show.
HAND_ALPHA = 0.3


def region_colour(i: int) -> tuple[float, float, float]:
    """RGB colour [0, 1] of finger ``i``'s region."""
    return FINGER_COLOURS[i % len(FINGER_COLOURS)]


def rgba(rgb, alpha: float = 1.0) -> np.ndarray:
    """``(4,)`` uint8 colour from RGB in [0, 1] and an opacity."""
    return np.round(255 * np.r_[np.asarray(rgb, dtype=float)[:3], alpha]).astype(np.uint8)


def paint(m, colour, alpha: float = 1.0) -> None:
    """Give ``m`` one matte PBR material (``alpha < 1``: blended, so what is behind shows).

    ``colour``: ``(4,)`` uint8 (its alpha is ignored; ``alpha`` sets the opacity)."""
    import trimesh

    c = np.asarray(colour, dtype=float)[:3] / 255.0
    m.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[*c.tolist(), float(alpha)], metallicFactor=0.0, roughnessFactor=0.7,
        alphaMode="BLEND" if alpha < 1.0 else "OPAQUE", doubleSided=False))


def _palm_subtree(robot, palm: str) -> set[str]:
    """Links of the URDF at or below the palm link (every link when the palm is not a link)."""
    if palm not in robot.link_map:
        return set(robot.link_map)
    children: dict[str, list[str]] = {}
    for j in robot.joint_map.values():
        children.setdefault(j.parent, []).append(j.child)
    out, stack = set(), [palm]
    while stack:
        link = stack.pop()
        if link not in out:
            out.add(link)
            stack.extend(children.get(link, ()))
    return out


def _material_rgba(visual, robot) -> np.ndarray | None:
    """The URDF material colour of a visual element (inline or named at the robot level)."""
    mat = getattr(visual, "material", None)
    if mat is None:
        return None
    colour = getattr(mat, "color", None)
    if colour is None and getattr(mat, "name", None):
        named = {m.name: m for m in getattr(robot, "materials", []) or []}.get(mat.name)
        colour = getattr(named, "color", None)
    if colour is None or getattr(colour, "rgba", None) is None:
        return None
    return rgba(np.asarray(colour.rgba, dtype=float)[:3])


def _own_colour(m) -> np.ndarray | None:
    """A mesh part's own colour: its material's main colour, or its most common face colour."""
    material = getattr(m.visual, "material", None)
    main = getattr(material, "main_color", None)
    if main is not None:
        return np.asarray(main, dtype=np.uint8)
    if m.visual.kind in ("face", "vertex"):
        fc = np.asarray(m.visual.face_colors, dtype=np.uint8)
        if len(fc):
            vals, counts = np.unique(fc, axis=0, return_counts=True)
            return vals[np.argmax(counts)]
    return None


@functools.lru_cache(maxsize=256)
def _mesh_file_parts(path: str) -> tuple:
    """``((trimesh.Trimesh, own colour or None), ...)`` of a mesh file, its parts in the file's
    frame (a scene's node transforms applied); empty when the file cannot be read."""
    import trimesh

    try:
        loaded = trimesh.load(path)
    except Exception as exc:  # a viewer must not fail on one unreadable mesh: draw the rest
        warnings.warn(f"hand mesh {path} not drawn: {exc}", stacklevel=4)
        return ()
    parts = loaded.dump(concatenate=False) if isinstance(loaded, trimesh.Scene) else [loaded]
    return tuple((p, _own_colour(p)) for p in parts if isinstance(p, trimesh.Trimesh) and len(p.faces))


def geometry_parts(g, hand) -> list[tuple[object, np.ndarray | None]]:
    """``[(trimesh.Trimesh, own colour or None)]`` of one URDF geometry element, in its own frame
    (fresh copies: the caller may move them)."""
    import trimesh

    from ..hand.geometry import resolve_mesh_uri

    if g.box is not None:
        return [(trimesh.creation.box(extents=g.box.size), None)]
    if g.sphere is not None:
        return [(trimesh.creation.icosphere(subdivisions=2, radius=g.sphere.radius), None)]
    if g.cylinder is not None:
        return [(trimesh.creation.cylinder(radius=g.cylinder.radius, height=g.cylinder.length, sections=24), None)]
    if g.mesh is None:
        return []
    path = resolve_mesh_uri(g.mesh.filename, hand.urdf_path, hand.package_dirs)
    out = []
    for part, colour in _mesh_file_parts(str(path)):
        m = part.copy()
        if g.mesh.scale is not None:
            m.apply_scale(np.asarray(g.mesh.scale, dtype=float))
        out.append((m, colour))
    return out


def _geometry_mesh(g, hand):
    """One trimesh of a URDF geometry element (its parts joined), or ``None``."""
    import trimesh

    parts = [m for m, _ in geometry_parts(g, hand)]
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)


def hand_visual_meshes(hand, finger_q: dict | None, palm_in_object,
                       alpha: float = HAND_ALPHA) -> list[tuple[str, object]]:
    """The hand's visual geometry posed in the object frame.

    Args:
        hand: a loaded :class:`~reach_icr.hand.model.Hand`.
        finger_q: ``{finger name: (k,) joint values}`` [rad or m]; other fingers at rest.
        palm_in_object: ``(4, 4)`` pose of the palm frame in the object frame [m].
        alpha: opacity of the meshes' materials.

    Returns:
        ``[(name, trimesh.Trimesh)]`` named ``hand_<link>_<element>`` (``_<part>`` for the second
        and later parts of a mesh file), vertices in the object frame [m], each with one material
        (module notes for its colour).
    """
    import pinocchio as pin
    import yourdfpy

    robot = yourdfpy.URDF.load(str(hand.urdf_path), build_scene_graph=False, load_meshes=False,
                               load_collision_meshes=False)
    model = hand.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, hand.configuration(finger_q))
    world_to_object = np.asarray(palm_in_object, dtype=float) @ np.linalg.inv(hand.palm_in_world)
    keep = _palm_subtree(robot, hand.palm_frame)
    out = []
    for name, link in robot.link_map.items():
        if name not in keep or not model.existFrame(name, pin.BODY):
            continue
        link_in_object = world_to_object @ data.oMf[model.getFrameId(name, pin.BODY)].homogeneous
        elements = link.visuals or link.collisions
        for i, el in enumerate(elements):
            origin = np.eye(4) if el.origin is None else np.asarray(el.origin, dtype=float)
            urdf_colour = _material_rgba(el, robot) if link.visuals else None
            for k, (m, own) in enumerate(geometry_parts(el.geometry, hand)):
                m.apply_transform(link_in_object @ origin)
                colour = next((c for c in (urdf_colour, own) if c is not None), rgba(HAND_GREY))
                paint(m, colour, alpha=alpha)
                out.append((f"hand_{name}_{i}" + (f"_{k}" if k else ""), m))
    return out
