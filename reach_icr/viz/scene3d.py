"""A real 3D scene of a plan: a :class:`trimesh.Scene`, written as a ``.glb`` or an offline HTML page.

The scene, in the **object frame** [m]:

- ``object`` and ``object_<i>``: the object's mesh, grey, and the faces around finger ``i``'s region
  in that finger's colour (a 2D contour becomes a thin band in the ``z = 0`` plane);
- ``region_<finger>``: one small sphere per region point, in the finger's colour, so that a region of
  a few points on a dense mesh is still visible;
- ``contact_<finger>``: a black sphere at the finger's initial contact;
- ``hand_<link>_<i>``: the hand's **visual** geometry (URDF ``<visual>``: meshes, boxes, cylinders,
  spheres, with the URDF material colour when given), posed by Pinocchio forward kinematics at the
  initial grasp's joint values. Only the palm link and the links below it are drawn (an arm the hand
  is mounted on is left out); a link without visual geometry falls back to its collision geometry.

The HTML page is trimesh's three.js viewer (``trimesh.viewer.notebook.scene_to_html``): the scene
as a base64 GLB, and three.js r140 (MIT licence, Copyright 2010-2022 Three.js Authors; the
licence header is kept in the page) with its GLTFLoader and TrackballControls, **inline**, as
shipped inside the trimesh wheel (``trimesh/resources/templates/viewer.zip``). No network is
needed. We add a title and colour legend, and a small script that records script errors in
``window.REACH_ICR_ERRORS`` and sets ``window.REACH_ICR_READY`` once the scene is on screen.
A "hand" checkbox hides the hand; the URL fragments ``#hand=off`` and ``#info=off`` (combine as
``#hand=off&info=off``) start with the hand or the title/legend hidden.
"""

from __future__ import annotations

import base64
import html as html_lib
from pathlib import Path

import numpy as np

from ..errors import InvalidParameterError, MissingDependencyError

__all__ = ["hand_visual_meshes", "plan_scene3d", "region_colour", "write_plan_glb", "write_plan_html"]

#: RGB colours of the fingers' regions, in finger order (cycled). Hues differ by >= 25 degrees so
#: that each one can be told apart in a rendered picture.
FINGER_COLOURS = (
    (0.89, 0.10, 0.11), (0.22, 0.49, 0.72), (0.30, 0.69, 0.29), (0.60, 0.31, 0.64),
    (1.00, 0.50, 0.00), (0.93, 0.85, 0.10),
)
_OBJECT_GREY = (0.62, 0.63, 0.60)
_HAND_GREY = (0.55, 0.58, 0.62)
_CONTACT_BLACK = (0.05, 0.05, 0.05)
_HAND_ALPHA = 0.3  # translucent: the regions under the fingertips stay visible


def region_colour(i: int) -> tuple[float, float, float]:
    """RGB colour [0, 1] of finger ``i``'s region."""
    return FINGER_COLOURS[i % len(FINGER_COLOURS)]


def _rgba(rgb, alpha: float = 1.0) -> np.ndarray:
    return np.round(255 * np.r_[np.asarray(rgb, dtype=float)[:3], alpha]).astype(np.uint8)


# ---------------------------------------------------------------------------------------------
# hand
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
    mat = getattr(visual, "material", None)
    if mat is None:
        return None
    colour = getattr(mat, "color", None)
    if colour is None and getattr(mat, "name", None):
        named = {m.name: m for m in getattr(robot, "materials", []) or []}.get(mat.name)
        colour = getattr(named, "color", None)
    if colour is None or getattr(colour, "rgba", None) is None:
        return None
    rgba = np.asarray(colour.rgba, dtype=float)
    return _rgba(rgba[:3], max(float(rgba[3]), 0.3))


def _main_colour(m) -> np.ndarray:
    """The most common face colour of a mesh loaded with its own colours, else grey."""
    if m.visual.kind in ("face", "vertex"):
        fc = np.asarray(m.visual.face_colors, dtype=np.uint8)
        if len(fc):
            vals, counts = np.unique(fc[:, :3], axis=0, return_counts=True)
            return _rgba(vals[np.argmax(counts)] / 255.0)
    return _rgba(_HAND_GREY)


def _paint(m, rgba, alpha: float = 1.0) -> None:
    """Give ``m`` one PBR material (matte; ``alpha < 1``: blended, so what is behind shows)."""
    import trimesh

    c = np.asarray(rgba, dtype=float)[:3] / 255.0
    m.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[*c.tolist(), float(alpha)], metallicFactor=0.0, roughnessFactor=0.7,
        alphaMode="BLEND" if alpha < 1.0 else "OPAQUE", doubleSided=False))


def _geometry_mesh(g, hand):
    """Trimesh of one URDF geometry element (in its own frame), or ``None``."""
    import trimesh

    from ..hand.collision import resolve_mesh_uri

    if g.box is not None:
        return trimesh.creation.box(extents=g.box.size)
    if g.sphere is not None:
        return trimesh.creation.icosphere(subdivisions=2, radius=g.sphere.radius)
    if g.cylinder is not None:
        return trimesh.creation.cylinder(radius=g.cylinder.radius, height=g.cylinder.length, sections=24)
    if g.mesh is None:
        return None
    path = resolve_mesh_uri(g.mesh.filename, hand.urdf_path, hand.package_dirs)
    try:
        m = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # a viewer must not fail on one unreadable mesh: draw the rest
        import warnings

        warnings.warn(f"hand mesh {path} not drawn: {exc}", stacklevel=3)
        return None
    if g.mesh.scale is not None:
        m.apply_scale(np.asarray(g.mesh.scale, dtype=float))
    return m


def hand_visual_meshes(hand, finger_q: dict | None, palm_in_object) -> list[tuple[str, object]]:
    """The hand's visual geometry posed in the object frame.

    Args:
        hand: a loaded :class:`~reach_icr.hand.model.Hand`.
        finger_q: ``{finger name: (k,) joint values}`` [rad or m]; other fingers at rest.
        palm_in_object: ``(4, 4)`` pose of the palm frame in the object frame [m].

    Returns:
        ``[(name, trimesh.Trimesh)]``, vertices in the object frame [m], each mesh coloured (URDF
        material or the mesh file's own colours; grey otherwise).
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
            m = _geometry_mesh(el.geometry, hand)
            if m is None or len(m.faces) == 0:
                continue
            origin = np.eye(4) if el.origin is None else np.asarray(el.origin, dtype=float)
            m.apply_transform(link_in_object @ origin)
            rgba = _material_rgba(el, robot) if link.visuals else None
            _paint(m, rgba if rgba is not None else _main_colour(m), alpha=_HAND_ALPHA)
            out.append((f"hand_{name}_{i}", m))
    return out


# ---------------------------------------------------------------------------------------------
# object and regions
def _band(points: np.ndarray, half_height: float):
    """A closed 2D contour (in z = 0) as a thin vertical band, so that a 3D viewer can show it."""
    import trimesh

    n = len(points)
    v = np.vstack([np.c_[points[:, :2], np.full(n, -half_height)], np.c_[points[:, :2], np.full(n, half_height)]])
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.vstack([np.c_[i, j, n + j], np.c_[i, n + j, n + i]])
    faces = np.vstack([faces, faces[:, ::-1]])  # both sides face outwards
    return trimesh.Trimesh(v, faces, process=False)


def _marker_spheres(centres: np.ndarray, radius: float, rgb, subdivisions: int = 1):
    """One mesh holding a small sphere at every centre (vectorised copy of one icosphere)."""
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    c = np.asarray(centres, dtype=float).reshape(-1, 3)
    nv = len(s.vertices)
    v = (s.vertices[None, :, :] + c[:, None, :]).reshape(-1, 3)
    f = (s.faces[None, :, :] + nv * np.arange(len(c))[:, None, None]).reshape(-1, 3)
    m = trimesh.Trimesh(v, f, process=False)
    _paint(m, _rgba(rgb))
    return m


def _object_parts(obj, pts: np.ndarray, regions, size: float) -> list[tuple[str, object]]:
    """The object as ``[(name, mesh)]``: ``object`` (grey) and ``object_<i>`` (the faces with a
    vertex in finger ``i``'s region, in its colour), each with one matte material. A 3D mesh keeps
    the object's outward vertex normals (smooth shading)."""
    import trimesh

    if obj.faces is None:
        band = _band(pts, 0.02 * size)
        verts, faces, normals = np.asarray(band.vertices), np.asarray(band.faces), None
        vert_point = np.arange(len(verts)) % len(pts)
    else:
        verts, faces = pts, np.asarray(obj.faces, dtype=np.int64)
        normals, vert_point = np.asarray(obj.normals, dtype=float), np.arange(len(pts))
    owner = np.full(len(pts), -1)
    for i, reg in enumerate(regions):
        owner[np.asarray(reg, dtype=np.int64)] = i
    face_owner = owner[vert_point[faces]].max(axis=1)
    parts = []
    for i in range(-1, len(regions)):
        sel = faces[face_owner == i]
        if not len(sel):
            continue
        used, inv = np.unique(sel, return_inverse=True)
        m = trimesh.Trimesh(verts[used], inv.reshape(-1, 3), process=False,
                            vertex_normals=None if normals is None else normals[used])
        _paint(m, _rgba(_OBJECT_GREY if i < 0 else region_colour(i)))
        parts.append(("object" if i < 0 else f"object_{i}", m))
    return parts


def _lifted(obj) -> np.ndarray:
    pts = np.asarray(obj.points, dtype=float)
    if obj.dim == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    return pts


def _pick(result, obj, rank: int):
    if result.empty:
        raise InvalidParameterError(f"nothing to draw: the plan is empty ({result.reason})")
    if not 1 <= rank <= len(result.results):
        raise InvalidParameterError(f"rank must be in 1..{len(result.results)}, got {rank}")
    r = result.results[rank - 1]
    if r.regions and max((int(x.max()) for x in r.regions if len(x)), default=-1) >= obj.n_points:
        raise InvalidParameterError("the plan's region indices do not fit this object (wrong object or scale?)")
    return r


def plan_scene3d(result, obj, hand, rank: int = 1, hand_meshes: bool = True):
    """The 3D scene of one plan result (module docstring lists its nodes).

    Args:
        result: a non-empty :class:`~reach_icr.planning.planner.PlanResult`.
        obj: the object it was planned for (same scale).
        hand: the hand (same finger subset).
        rank: which result (1 = best).
        hand_meshes: draw the hand (its visual meshes at the initial grasp).

    Returns:
        A :class:`trimesh.Scene` in the object frame [m]; ``scene.metadata["legend"]`` lists
        ``(finger name, (r, g, b))`` per region and ``scene.metadata["title"]`` a one-line summary.

    Raises:
        InvalidParameterError: the result is empty, has no such rank, or does not fit the object.
    """
    import trimesh

    r = _pick(result, obj, rank)
    pts = _lifted(obj)
    size = float(np.ptp(pts, axis=0).max()) or 1.0
    scene = trimesh.Scene()
    for name, m in _object_parts(obj, pts, r.regions, size):
        scene.add_geometry(m, geom_name=name)
    spacing = _median_spacing(obj, pts)
    marker = float(np.clip(0.8 * spacing, 0.008 * size, 0.02 * size))
    names = [f.name for f in r.fingers] or [f"finger{i}" for i in range(len(r.regions))]
    for i, (reg, name) in enumerate(zip(r.regions, names)):
        reg = np.asarray(reg, dtype=np.int64)
        if len(reg):
            scene.add_geometry(_marker_spheres(pts[reg], marker, region_colour(i)), geom_name=f"region_{name}")
        c = pts[int(r.grasp[i])]
        scene.add_geometry(_marker_spheres(c, 1.3 * marker, _CONTACT_BLACK, 2), geom_name=f"contact_{name}")
    if hand_meshes:
        for name, m in hand_visual_meshes(hand, r.initial_configurations(), r.palm_in_object):
            scene.add_geometry(m, geom_name=name)
    scene.camera_transform = _view(scene, obj, r)
    scene.metadata["title"] = (f"{result.object_name} / {result.hand_name}: rank {r.rank}, region sizes "
                               f"{list(r.sizes)}, Q0 {r.quality:.3g}")
    scene.metadata["legend"] = [(n, region_colour(i)) for i, n in enumerate(names)]
    return scene


def _view(scene, obj, r) -> np.ndarray:
    """Camera pose (camera to object frame) seeing as many initial contacts face-on as it can.

    The camera sits on the side ``c`` (400 directions tried) that maximises, over the fingers, the
    worst of ``max_j n_j . c`` (``n_j``: outward normals of the finger's region points), so that
    every region has a point facing the camera where it can; a 2D contour is seen from above at
    an angle. The whole scene is framed.
    """
    from trimesh.scene.cameras import look_at

    normals = np.asarray(obj.normals, dtype=float)
    if obj.dim == 2:
        n2 = normals[np.asarray(r.grasp, dtype=np.int64)].mean(axis=0)
        c = np.r_[n2 / max(np.linalg.norm(n2), 1e-12) * 0.8, 0.0] + np.array([0.0, 0.0, 1.2])
    else:
        i = np.arange(400) + 0.5
        zc, phi = 1 - 2 * i / 400, np.pi * (3 - np.sqrt(5)) * i
        cand = np.column_stack([np.sqrt(1 - zc**2) * np.cos(phi), np.sqrt(1 - zc**2) * np.sin(phi), zc])
        # per finger: how squarely its best-facing region point faces the camera side
        facing = np.stack([(cand @ normals[np.asarray(reg, dtype=np.int64)].T).max(axis=1)
                           for reg in r.regions if len(reg)], axis=1)
        c = cand[np.argmax(facing.min(axis=1) + 0.1 * facing.mean(axis=1))]
    z = c / np.linalg.norm(c)  # camera looks along -z, so +z points from the object to the camera
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.95 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.eye(4)
    R[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    pts = _lifted(obj)[np.concatenate([np.asarray(x, dtype=np.int64) for x in r.regions] + [r.grasp])]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    margin = 0.35 * float((hi - lo).max()) + 0.02 * float(np.ptp(scene.bounds, axis=0).max())
    corners = _box_corners(np.array([lo - margin, hi + margin]))
    return look_at(corners, scene.camera.fov, rotation=R, pad=1.1)


def _box_corners(bounds) -> np.ndarray:
    """``(8, 3)`` corners of an axis-aligned box ``(2, 3)``."""
    b = np.asarray(bounds, dtype=float)
    idx = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    return np.column_stack([b[idx[:, 0], 0], b[idx[:, 1], 1], b[idx[:, 2], 2]])


def _median_spacing(obj, pts: np.ndarray) -> float:
    if obj.faces is not None:
        f = np.asarray(obj.faces, dtype=np.int64)
        e = np.linalg.norm(pts[f[:, 0]] - pts[f[:, 1]], axis=1)
    else:
        e = np.linalg.norm(pts - np.roll(pts, 1, axis=0), axis=1)
    return float(np.median(e)) if len(e) else 0.0


# ---------------------------------------------------------------------------------------------
# writing
def _write_bytes(path, data: bytes, what: str) -> Path:
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    except OSError as exc:
        raise InvalidParameterError(f"cannot write {what} to '{path}': {exc.strerror}") from None
    return path


def write_plan_glb(result, obj, hand, path, rank: int = 1) -> Path:
    """Binary glTF (``.glb``) of :func:`plan_scene3d`: opens in Blender and any glTF viewer.

    Node names are the scene's geometry names (``object``, ``region_<finger>``, ``contact_<finger>``,
    ``hand_<link>_<i>``); units are metres, object frame (glTF's +Y-up convention is not applied:
    the object's z stays z).
    """
    scene = plan_scene3d(result, obj, hand, rank)
    return _write_bytes(path, _glb_bytes(scene), "glTF")


_HEAD = """<style>#reach-icr-info{position:absolute;left:8px;top:6px;background:rgba(255,255,255,.85);
padding:4px 8px;font:13px sans-serif;border-radius:3px;z-index:10}
#reach-icr-info span{display:inline-block;width:11px;height:11px;margin:0 3px 0 9px;vertical-align:-1px}</style>
<script>window.REACH_ICR_ERRORS=[];window.addEventListener("error",function(e){window.REACH_ICR_ERRORS.push(
String(e.message||e));});(function(){var ce=console.error;console.error=function(){
window.REACH_ICR_ERRORS.push(Array.prototype.join.call(arguments," "));return ce.apply(console,arguments);};})();
</script>"""

_TAIL = """<script>(function(){
var t0=Date.now();
function showHand(on){scene.traverse(function(o){if(/^hand_/.test(o.name))o.visible=on;});render();}
function check(){
  var ok=(typeof scene!=="undefined")&&scene&&scene.children&&scene.children.length>1&&
         (typeof camera!=="undefined")&&camera;
  if(ok){
    var box=document.getElementById("reach-icr-hand");
    box.addEventListener("change",function(){showHand(box.checked);});
    if(/hand=off/.test(location.hash)){box.checked=false;}
    if(/info=off/.test(location.hash)){document.getElementById("reach-icr-info").style.display="none";}
    showHand(box.checked);
    window.REACH_ICR_READY=true;document.body.setAttribute("data-ready","1");
  }else if(Date.now()-t0<20000){setTimeout(check,50);}
  document.body.setAttribute("data-errors",JSON.stringify(window.REACH_ICR_ERRORS));
}
check();})();</script>"""


def _glb_bytes(scene) -> bytes:
    _ = scene.camera  # the viewer uses the scene's camera: make sure one is exported
    return scene.export(file_type="glb", include_normals=True)


def _viewer_template() -> str:
    """trimesh's three.js page template (three.js r140 inline, MIT), as trimesh's own
    ``scene_to_html`` reads it."""
    from trimesh import resources, util

    try:
        files = util.decompress(resources.get_bytes("templates/viewer.zip"), file_type="zip")
        return files["viewer.html.template"].read().decode("utf-8")
    except (OSError, KeyError) as exc:  # pragma: no cover - a broken trimesh install
        raise MissingDependencyError(
            f"trimesh's three.js viewer template is missing ({exc}): reinstall trimesh"
        ) from None


def scene_html(scene) -> str:
    """Offline HTML page showing ``scene`` (trimesh's inline three.js viewer, plus our legend).

    Same page as ``trimesh.viewer.notebook.scene_to_html``, with vertex normals in the GLB (smooth
    shading), a title and colour legend, a "hand" checkbox, and the readiness/error hooks.
    """
    page = _viewer_template().replace("$B64GLTF", base64.b64encode(_glb_bytes(scene)).decode("ascii"))
    title = html_lib.escape(str(scene.metadata.get("title", "reach-icr plan")))
    legend = "".join(
        f'<span style="background:rgb({",".join(str(round(255 * c)) for c in rgb)})"></span>'
        f"{html_lib.escape(str(name))}"
        for name, rgb in scene.metadata.get("legend", [])
    )
    info = (f'<div id="reach-icr-info">{title} &mdash; drag to rotate, wheel to zoom<br>{legend}'
            '<label style="margin-left:12px"><input type="checkbox" id="reach-icr-hand" checked> hand</label></div>')
    page = page.replace("<title>trimesh: threejs viewer</title>", f"<title>{title}</title>", 1)
    page = page.replace("</head>", _HEAD + "</head>", 1)
    page = page.replace('<div id="container"></div>', '<div id="container"></div>' + info, 1)
    i = page.rfind("</body>")
    page = page[:i] + _TAIL + page[i:] if i >= 0 else page + _TAIL
    return page


def write_plan_html(result, obj, hand, path, rank: int = 1) -> Path:
    """Self-contained offline HTML 3D viewer of one plan result (three.js inline, no network)."""
    page = scene_html(plan_scene3d(result, obj, hand, rank))
    return _write_bytes(path, page.encode("utf-8"), "HTML")
