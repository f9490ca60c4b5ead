"""Hands without a TOML file: :func:`hand_from_urdf` (``Hand.from_urdf``) and the tip geometry.

``hand_from_urdf(path, palm="palm_link", fingers={"thumb": "thumb_tip", ...})`` builds the same
:class:`~reach_icr.hand.model.Hand` a TOML description would. What the description would state and
the call leaves out is **derived from the tip link's geometry** (its URDF collision elements, else
its visual ones; the link that owns the tip frame):

- the **finger axis** ``d`` (tip frame): from the finger's last joint to the centroid of the tip
  link's geometry;
- the **pad direction** (tip frame): the way the fingertip moves
  when its last two joints turn (the finger's curl; for a prismatic finger, its stroke), with all
  joints at mid-range, signed to face the hand's grasp centre (the mean tip point): pads facing
  the grasp are what a precision grasp uses. Without a moving joint it is the direction to that
  centre;
- the **tip point** (``tip_offset``) and **tip radius**: a sphere fitted (least squares) to the
  distal part of the geometry (surface samples in the last 35% along ``d``). A rounded fingertip fits
  well (residual under 15% of the radius): its centre is the tip point, its radius the tip radius,
  and the pad cone spans the sphere's angular extent about the pad direction (clipped to
  [15, ``defaults.PAD_HALF_ANGLE_DEG``] degrees). A flat pad (a box, a parallel-jaw finger) fits
  badly: the tip point is the distal part's centroid, the tip radius its half-thickness along the
  pad direction, and the cone is 30 degrees.

Any of ``tip_frame``, ``tip_radius``, ``tip_offset``, ``pad_direction``, ``pad_half_angle_deg``
and ``rest`` given per finger (``fingers={"thumb": {"tip_frame": ..., "pad_direction": [1, 0,
0]}}``) is used as given. :func:`derive_fingers` returns the derived values, and
:func:`description_toml` the equivalent TOML text, so that a derived hand can be saved, reviewed
and used by ``reach-icr plan --hand FILE.toml`` and database builds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

from .. import defaults
from ..errors import HandDescriptionError
from .mjcf import mjcf_to_urdf
from .model import _chain, _frame_id, _resolve_urdf, example_robot_data_dir, hand_from_description

__all__ = ["derive_fingers", "description_toml", "hand_from_urdf"]

_DISTAL_FRACTION = 0.35
_SPHERE_FIT_RESIDUAL = 0.15
_FLAT_PAD_CONE_DEG = 30.0


def _link_of_frame(model, name: str) -> tuple[str, np.ndarray]:
    """The body (link) owning frame ``name`` and the frame's pose in that link ``(4, 4)``."""
    fid = int(model.getFrameId(name))
    fr = model.frames[fid]
    if fr.type == pin.BODY:
        return fr.name, np.eye(4)
    body = fr
    while body.type != pin.BODY and int(body.parentFrame) not in (0, fid):
        body = model.frames[int(body.parentFrame)]
    if body.type != pin.BODY or body.parentJoint != fr.parentJoint:
        return fr.name, np.eye(4)
    # both placements are relative to the same joint
    return body.name, np.linalg.inv(np.asarray(body.placement.homogeneous)) @ np.asarray(fr.placement.homogeneous)


def _link_vertices(robot, link: str, hand_like) -> np.ndarray:
    """Vertices ``(V, 3)`` of a URDF link's collision (else visual) geometry, link frame [m]."""
    from ..viz.hand_visuals import _geometry_mesh  # lazy: the viewer's mesh reader (trimesh)

    lk = robot.link_map.get(link)
    if lk is None:
        return np.zeros((0, 3))
    out = []
    for elements in (lk.collisions, lk.visuals):
        for el in elements:
            m = _geometry_mesh(el.geometry, hand_like)
            if m is None or len(m.vertices) == 0:
                continue
            origin = np.eye(4) if el.origin is None else np.asarray(el.origin, dtype=float)
            # surface samples, not only vertices: a box's corners alone lie on a sphere
            pts = np.vstack([m.vertices, m.sample(2000, seed=0)]) if m.area > 0 else np.asarray(m.vertices)
            out.append(pts @ origin[:3, :3].T + origin[:3, 3])
        if out:
            break
    return np.vstack(out) if out else np.zeros((0, 3))


def _fit_sphere(P: np.ndarray, rounds: int = 3) -> tuple[np.ndarray, float, float]:
    """Sphere ``(centre, radius, rms residual)`` through points ``(n, 3)``: least squares, then
    refitted on the outer shell (points within 5% of the 90th-percentile distance from the centre:
    a thinner capsule's side next to a fingertip sphere drops out) while at least 30% remain."""
    c, r, res = _fit_sphere_once(P)
    for _ in range(rounds):
        dist = np.linalg.norm(P - c, axis=1)
        outer = float(np.percentile(dist, 90))  # the rounded tip is the outer shell
        keep = np.abs(dist - outer) < 0.05 * outer
        if keep.sum() < max(8, 0.3 * len(P)) or keep.all():
            break
        c, r, res = _fit_sphere_once(P[keep])
    return c, r, res


def _fit_sphere_once(P: np.ndarray) -> tuple[np.ndarray, float, float]:
    A = np.c_[2 * P, np.ones(len(P))]
    b = (P * P).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = sol[:3]
    r = math.sqrt(max(float(sol[3] + c @ c), 0.0))
    res = float(np.sqrt(np.mean((np.linalg.norm(P - c, axis=1) - r) ** 2)))
    return c, r, res


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v * 0.0


def derive_fingers(urdf_path, palm: str, fingers: dict, package_dirs=()) -> dict:
    """Tip geometry of each finger, derived from its tip link (module docstring).

    Args:
        urdf_path: the URDF file.
        palm: palm frame name.
        fingers: ``{name: tip_frame}``.
        package_dirs: roots for ``package://`` mesh URIs.

    Returns:
        ``{name: {"tip_frame", "tip_offset" (3,), "tip_radius", "pad_direction" (3,),
        "pad_half_angle_deg", "fit": "sphere" | "flat" | "none"}}``, tip-frame quantities [m].
    """
    urdf_path = Path(urdf_path)
    model = pin.buildModelFromUrdf(str(urdf_path))
    robot = yourdfpy.URDF.load(str(urdf_path), build_scene_graph=False, load_meshes=False,
                               load_collision_meshes=False)
    dirs = [Path(d) for d in package_dirs] + [urdf_path.parent, *urdf_path.parents]
    try:
        dirs.append(example_robot_data_dir().parent)
    except HandDescriptionError:
        pass

    class _Paths:  # what the mesh loader needs of a hand
        pass

    paths = _Paths()
    paths.urdf_path, paths.package_dirs = urdf_path, tuple(dirs)
    data = model.createData()
    q_mid = pin.neutral(model)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    finite = np.isfinite(lo) & np.isfinite(hi)
    q_mid[finite] = 0.5 * (lo[finite] + hi[finite])
    pin.framesForwardKinematics(model, data, q_mid)
    palm_id = _frame_id(model, palm, "palm", urdf_path)
    palm_joint = int(model.frames[palm_id].parentJoint)
    world_to_palm = np.linalg.inv(np.asarray(data.oMf[palm_id].homogeneous))

    geo = {}
    for name, tip in fingers.items():
        fid = _frame_id(model, tip, f"finger '{name}' tip_frame", urdf_path)
        tip_in_palm = world_to_palm @ np.asarray(data.oMf[fid].homogeneous)
        link, frame_in_link = _link_of_frame(model, tip)
        V_link = _link_vertices(robot, link, paths)
        for _ in range(3):  # a geometry-less tip link (a site): use the link it is fixed to
            if len(V_link):
                break
            up = next((j for j in robot.joint_map.values() if j.child == link and j.type == "fixed"), None)
            if up is None:
                break
            origin = np.eye(4) if up.origin is None else np.asarray(up.origin, dtype=float)
            link, frame_in_link = up.parent, origin @ frame_in_link
            V_link = _link_vertices(robot, link, paths)
        V = (V_link - frame_in_link[:3, 3]) @ frame_in_link[:3, :3]  # tip frame
        chain = _chain(model, int(model.frames[fid].parentJoint), palm_joint) or []
        if chain:  # last joint's origin, tip frame
            joint_in_world = np.asarray(data.oMi[chain[-1]].homogeneous)
            j = np.linalg.inv(np.asarray(data.oMf[fid].homogeneous)) @ joint_in_world
            joint_origin = j[:3, 3]
        else:
            joint_origin = np.zeros(3)
        # how the tip moves with its finger's last two joints (tip frame): the way the finger curls
        J = pin.computeFrameJacobian(model, data, q_mid, fid, pin.LOCAL)[:3]
        idx_v = [model.joints[j].idx_v for j in chain[-2:]]
        curl = J[:, idx_v].sum(axis=1) if idx_v else np.zeros(3)
        prismatic = bool(chain) and "P" in model.joints[chain[-1]].shortname().replace("JointModel", "")
        geo[name] = (tip, tip_in_palm, V, joint_origin, curl, prismatic)

    centre = np.mean([g[1][:3, 3] for g in geo.values()], axis=0)
    out = {}
    for name, (tip, tip_in_palm, V, joint_origin, curl, prismatic) in geo.items():
        R = tip_in_palm[:3, :3]
        if len(V) == 0:
            d = _unit(-joint_origin) if np.linalg.norm(joint_origin) > 1e-9 else np.array([0.0, 0.0, 1.0])
        else:
            d = _unit(V.mean(axis=0) - joint_origin)
            if not d.any():
                d = _unit(-joint_origin) if np.linalg.norm(joint_origin) > 1e-9 else np.array([0.0, 0.0, 1.0])
        to_centre = R.T @ (centre - tip_in_palm[:3, 3])  # tip frame
        # the tip's velocity: a jaw's stroke as it is, a curl without its part along the finger
        across = _unit(curl if prismatic else curl - (curl @ d) * d)
        if across.any():
            pad = across if across @ to_centre >= 0 else -across
        else:
            pad = _unit(to_centre - (to_centre @ d) * d)
        if not pad.any():  # one finger, or the tip at the centre: face a direction across the axis
            helper = np.eye(3)[int(np.argmin(np.abs(d)))]
            pad = _unit(np.cross(d, np.cross(helper, d)))
        fit, offset, radius, cone = "none", np.zeros(3), 0.0, _FLAT_PAD_CONE_DEG
        if len(V) >= 8:
            proj = V @ d
            span = float(proj.max() - proj.min())
            distal = V[proj >= proj.max() - _DISTAL_FRACTION * max(span, 1e-9)]
            c, r, res = _fit_sphere(distal) if len(distal) >= 8 else (None, 0.0, np.inf)
            if c is not None and r > 0 and res < _SPHERE_FIT_RESIDUAL * r and r < span:
                fit, offset, radius = "sphere", c, r
                u = _unit(distal - c)
                ang = np.degrees(np.arccos(np.clip(u @ pad, -1, 1)))
                cone = float(np.clip(np.percentile(ang, 90), 15.0, defaults.PAD_HALF_ANGLE_DEG))
            else:
                fit, offset = "flat", distal.mean(axis=0)
                radius = float(max(((distal - offset) @ pad).max(), 0.0))
        out[name] = {"tip_frame": tip, "tip_offset": offset, "tip_radius": float(radius),
                     "pad_direction": pad, "pad_half_angle_deg": float(cone), "fit": fit}
    return out


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, int | float | np.integer | np.floating):
        return repr(float(v)) if isinstance(v, float | np.floating) else str(int(v))
    return "[" + ", ".join(_toml_value(x) for x in np.asarray(v).tolist()) + "]"


def description_toml(doc: dict) -> str:
    """TOML text of a hand description dict (the inverse of reading a hand ``.toml``)."""
    lines = []
    for k, v in doc.items():
        if k not in ("fingers", "tolerances"):
            lines.append(f"{k} = {_toml_value(v)}")
    if doc.get("tolerances"):
        lines += ["", "[tolerances]"] + [f"{k} = {_toml_value(v)}" for k, v in doc["tolerances"].items()]
    for f in doc.get("fingers", ()):
        lines += ["", "[[fingers]]"] + [f"{k} = {_toml_value(v)}" for k, v in f.items()]
    return "\n".join(lines) + "\n"


_FINGER_KEYS = ("tip_frame", "tip_radius", "tip_offset", "pad_direction", "pad_half_angle_deg", "rest")


@dataclass(frozen=True)
class URDFHandOptions:
    """The optional keywords of :func:`hand_from_urdf` (``Hand.from_urdf``)."""

    name: str | None = None
    """Hand name (default: the file stem)."""
    approach_direction: object = None
    """``(3,)`` [-], palm frame (default: from the palm towards the mean tip point with the joints at
    mid-range)."""
    srdf: object = None
    """SRDF file whose ``disable_collisions`` pairs the finger-finger check skips."""
    package_dirs: tuple = ()
    """Extra roots for ``package://`` mesh URIs."""
    planar: bool = False
    """The hand works in the palm's ``z = 0`` plane."""
    tolerances: dict | None = None
    """``{"reach", "link_penetration", "tip_penetration"}`` overrides [m]."""
    select: object = None
    """Finger subset to use (as ``load_hand``'s ``fingers``)."""
    return_description: bool = False
    """Also return the description dict (:func:`description_toml` writes it)."""


def _options(options: dict) -> URDFHandOptions:
    known = tuple(f.name for f in fields(URDFHandOptions))
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise HandDescriptionError(
            f"unknown option(s) {', '.join(unknown)} of Hand.from_urdf; known: {', '.join(known)}"
        )
    return URDFHandOptions(**options)


def hand_from_urdf(path_or_model, palm: str, fingers: dict, tip_radius: float | None = None, **options):
    """A :class:`~reach_icr.hand.model.Hand` from a URDF (or MJCF) file and its frame names.

    Args:
        path_or_model: the URDF file (``.urdf``), ``example-robot-data:<relative path>``, or an
            MJCF file (``.xml``, read by Pinocchio's MJCF parser: see :mod:`reach_icr.hand.mjcf`).
        palm: palm frame name.
        fingers: ``{finger name: tip frame}`` or ``{finger name: {"tip_frame": ..., <any finger key
            of the TOML description>}}``, in finger order.
        tip_radius: tip radius for every finger that does not give one [m]; derived from the
            geometry when ``None``.
        **options: ``name``, ``approach_direction``, ``srdf``, ``package_dirs``, ``planar``,
            ``tolerances``, ``select``, ``return_description`` (:class:`URDFHandOptions`).

    Returns:
        The hand, or ``(hand, description)`` with ``return_description``.

    Raises:
        HandDescriptionError: bad arguments; and everything :func:`~reach_icr.hand.model.load_hand`
            raises (unknown frames list the available ones).
    """
    o = _options(options)
    name, approach_direction, srdf, package_dirs = o.name, o.approach_direction, o.srdf, o.package_dirs
    planar, tolerances, select, return_description = o.planar, o.tolerances, o.select, o.return_description
    if not isinstance(path_or_model, str | Path):
        raise HandDescriptionError(
            "Hand.from_urdf needs the URDF or MJCF file (a path): a pinocchio.Model alone carries no "
            "collision or visual geometry, which the collision checks and the viewer need"
        )
    if not isinstance(fingers, dict) or not fingers:
        raise HandDescriptionError("fingers must be a non-empty dict {finger name: tip frame or table}")
    src = _resolve_urdf(str(path_or_model), Path.cwd())
    urdf = src
    if src.suffix.lower() in (".xml", ".mjcf"):  # derive from the equivalent URDF
        urdf = mjcf_to_urdf(src)
    given = {}
    for fname, spec in fingers.items():
        spec = {"tip_frame": spec} if isinstance(spec, str) else dict(spec)
        unknown = set(spec) - set(_FINGER_KEYS)
        if unknown or "tip_frame" not in spec:
            raise HandDescriptionError(
                f"finger '{fname}': give its tip frame, and optionally {', '.join(_FINGER_KEYS[1:])}"
                + (f" (unknown: {', '.join(sorted(unknown))})" if unknown else "")
            )
        given[str(fname)] = spec
    derived = derive_fingers(urdf, palm, {n: s["tip_frame"] for n, s in given.items()}, package_dirs)
    finger_docs = []
    for fname, spec in given.items():
        d = derived[fname]
        fd = {"name": fname, "tip_frame": spec["tip_frame"]}
        radius = spec.get("tip_radius", tip_radius if tip_radius is not None else d["tip_radius"])
        fd["tip_radius"] = float(radius)
        fd["tip_offset"] = [float(x) for x in spec.get("tip_offset", np.round(d["tip_offset"], 6))]
        fd["pad_direction"] = [float(x) for x in spec.get("pad_direction", np.round(d["pad_direction"], 6))]
        fd["pad_half_angle_deg"] = float(spec.get("pad_half_angle_deg", round(d["pad_half_angle_deg"], 2)))
        if "rest" in spec:
            fd["rest"] = [float(x) for x in spec["rest"]]
        finger_docs.append(fd)
    doc = {"name": name or src.stem, "urdf": str(urdf), "palm_frame": palm}
    if package_dirs:
        doc["package_dirs"] = [str(Path(p).resolve()) for p in package_dirs]
    if srdf is not None:
        doc["srdf"] = str(Path(srdf).resolve())
    doc["approach_direction"] = [float(x) for x in (
        approach_direction if approach_direction is not None else _default_approach(urdf, palm, given))]
    if planar:
        doc["planar"] = True
    if tolerances:
        doc["tolerances"] = dict(tolerances)
    doc["fingers"] = finger_docs
    hand = hand_from_description(doc, src, fingers=select)
    return (hand, doc) if return_description else hand


def _default_approach(urdf: Path, palm: str, given: dict) -> np.ndarray:
    """From the palm origin towards the mean tip point (joints at mid-range), palm frame."""
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    q = pin.neutral(model)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    ok = np.isfinite(lo) & np.isfinite(hi)
    q[ok] = 0.5 * (lo[ok] + hi[ok])
    pin.framesForwardKinematics(model, data, q)
    palm_inv = np.linalg.inv(np.asarray(data.oMf[model.getFrameId(palm)].homogeneous))
    tips = [palm_inv @ np.asarray(data.oMf[model.getFrameId(s["tip_frame"])].homogeneous) for s in given.values()]
    a = _unit(np.mean([t[:3, 3] for t in tips], axis=0))
    return a if a.any() else np.array([0.0, 0.0, 1.0])
