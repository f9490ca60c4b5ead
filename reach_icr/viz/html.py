"""Pictures of a plan: the object with each finger's region coloured and the hand posed at the
initial grasp. A PNG (matplotlib, imported lazily); the offline HTML viewer and the ``.glb`` are
built from a :class:`trimesh.Scene` in :mod:`reach_icr.viz.scene3d`.

Everything is drawn in the **object frame**. The PNG draws the same hand as the 3D viewer: its URDF
**visual** meshes with their colours (:mod:`reach_icr.viz.hand_visuals`), posed by Pinocchio
forward kinematics at the initial grasp's joint values; :func:`hand_meshes` gives the collision
geometry (what the planner checks) for scripts that want that instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InvalidParameterError, MissingDependencyError
from ..hand.geometry import posed_meshes
from .hand_visuals import FINGER_COLOURS, hand_visual_meshes

__all__ = ["FINGER_COLOURS", "hand_meshes", "plan_scene", "plot_plan_png", "write_plan_html"]

_OBJECT_GREY = (0.78, 0.78, 0.76)


def hand_meshes(hand, finger_q: dict | None, palm_in_object) -> list[tuple[np.ndarray, np.ndarray]]:
    """Triangle meshes of the hand's collision geometry, posed in the object frame
    (:func:`reach_icr.hand.geometry.posed_meshes`: the URDF geometry read once per hand).

    Args:
        hand: the hand.
        finger_q: ``{finger name: (k,) joint values}``; other fingers at rest.
        palm_in_object: ``(4, 4)`` pose of the palm in the object frame.

    Returns:
        A list of ``(vertices (V, 3) [m], faces (F, 3) int)``, one per collision element.
    """
    return posed_meshes(hand, finger_q, palm_in_object)


def _lifted(obj):
    pts = np.asarray(obj.points, dtype=float)
    if obj.dim == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    return pts


def plan_scene(result, obj, hand, rank: int = 1) -> dict:
    """Everything a picture of one plan result needs, object frame.

    Args:
        result: a :class:`~reach_icr.planning.planner.PlanResult` (non-empty).
        obj: the object it was planned for (same scale).
        hand: the hand (same finger subset).
        rank: which result (1 = best).

    Returns:
        ``{"points", "faces" (or None for a contour or sampled surface), "colours" (N, 3),
        "contacts" (n, 3), "regions" (index arrays), "hand": [(vertices, faces)] (visual meshes), "hand_colours" (one
        (r, g, b) in [0, 1] per hand mesh), "title"}``.

    Raises:
        InvalidParameterError: empty result or no such rank.
    """
    if result.empty:
        raise InvalidParameterError(f"nothing to draw: the plan is empty ({result.reason})")
    if not 1 <= rank <= len(result.results):
        raise InvalidParameterError(f"rank must be in 1..{len(result.results)}, got {rank}")
    r = result.results[rank - 1]
    pts = _lifted(obj)
    if r.regions and max((int(x.max()) for x in r.regions if len(x)), default=-1) >= len(pts):
        raise InvalidParameterError("the plan's region indices do not fit this object (wrong object or scale?)")
    colours = np.tile(np.asarray(_OBJECT_GREY), (len(pts), 1))
    for i, reg in enumerate(r.regions):
        colours[np.asarray(reg, dtype=np.int64)] = FINGER_COLOURS[i % len(FINGER_COLOURS)]
    visuals = [m for _, m in hand_visual_meshes(hand, r.initial_configurations(), r.palm_in_object, alpha=1.0)]
    return {
        "points": pts,
        "faces": None if obj.faces is None else np.asarray(obj.faces, dtype=np.int64),
        "colours": colours,
        "contacts": pts[np.asarray(r.grasp, dtype=np.int64)],
        "regions": [np.asarray(reg, dtype=np.int64) for reg in r.regions],
        "hand": [(np.asarray(m.vertices), np.asarray(m.faces)) for m in visuals],
        "hand_colours": [tuple(float(c) / 255.0 for c in m.visual.material.baseColorFactor[:3]) for m in visuals],
        "title": (f"{result.object_name} / {result.hand_name}: rank {r.rank}, sizes {list(r.sizes)}, "
                  f"Q0 {r.quality:.3g}"),
    }


def plot_plan_png(result, obj, hand, path, rank: int = 1, dpi: int = 110) -> Path:
    """PNG of one plan result: regions coloured per finger, hand at the initial grasp.

    Raises:
        MissingDependencyError: matplotlib is not installed.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    except ImportError:
        raise MissingDependencyError("pictures need matplotlib: `pip install matplotlib`") from None
    sc = plan_scene(result, obj, hand, rank)
    fig = plt.figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False  # drawn in order: object, hand, then the regions and contacts on top
    pts, faces = sc["points"], sc["faces"]
    if faces is not None:
        fc = sc["colours"][faces].mean(axis=1)
        ax.add_collection3d(Poly3DCollection(pts[faces], facecolors=fc, edgecolors="none", alpha=0.9))
    else:  # a contour, or a sampled surface (points, no faces over them)
        if obj.dim == 2:
            ax.plot(*np.vstack([pts, pts[:1]]).T, color="0.5")
        ax.scatter(*pts.T, c=sc["colours"], s=8 if obj.dim == 2 else 2, depthshade=False)
    for (v, f), colour in zip(sc["hand"], sc["hand_colours"], strict=True):
        ax.add_collection3d(Poly3DCollection(v[f], facecolors=colour, edgecolors="none", alpha=0.35))
    for i, reg in enumerate(sc["regions"]):  # region points on top, large enough to see
        ax.scatter(*pts[reg].T, color=FINGER_COLOURS[i % len(FINGER_COLOURS)], s=28, depthshade=False,
                   edgecolors="k", linewidths=0.3, zorder=3)
    ax.scatter(*sc["contacts"].T, color="k", s=30, depthshade=False, zorder=4)
    allv = np.vstack([pts] + [v for v, _ in sc["hand"]])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    c, half = (lo + hi) / 2, float((hi - lo).max()) / 2
    ax.set_xlim(c[0] - half, c[0] + half)
    ax.set_ylim(c[1] - half, c[1] + half)
    ax.set_zlim(c[2] - half, c[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(sc["title"], fontsize=9)
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)
    except OSError as exc:
        raise InvalidParameterError(f"cannot write picture to '{path}': {exc.strerror}") from None
    finally:
        plt.close(fig)
    return path


def write_plan_html(result, obj, hand, path, rank: int = 1) -> Path:
    """Self-contained offline HTML 3D viewer of one plan result (three.js inline, no network).

    See :func:`reach_icr.viz.viewer.write_plan_html` (the hand's visual meshes, WebGL).
    """
    from .viewer import write_plan_html as write

    return write(result, obj, hand, path, rank)
