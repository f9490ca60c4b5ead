"""Pictures of a plan: the object with each finger's region coloured and the hand posed at the
initial grasp. A PNG (matplotlib, imported lazily) and a self-contained offline HTML viewer
(inline JavaScript drawing on a 2D canvas, no network, mouse rotation and wheel zoom).

Everything is drawn in the **object frame**; the hand's links are its URDF collision geometry
posed by Pinocchio forward kinematics at the initial grasp's joint values.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InvalidParameterError, MissingDependencyError
from ..hand.geometry import posed_meshes

__all__ = ["FINGER_COLOURS", "hand_meshes", "plan_scene", "plot_plan_png", "write_plan_html"]

#: RGB colours of the fingers' regions, in finger order (cycled).
FINGER_COLOURS = (
    (0.89, 0.10, 0.11), (0.22, 0.49, 0.72), (0.30, 0.69, 0.29), (0.60, 0.31, 0.64),
    (1.00, 0.50, 0.00), (0.65, 0.34, 0.16),
)
_OBJECT_GREY = (0.78, 0.78, 0.76)
_HAND_COLOUR = (0.55, 0.58, 0.62)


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
        ``{"points", "faces" (or None for a contour), "colours" (N, 3), "contacts" (n, 3),
        "hand": [(vertices, faces)], "title"}``.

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
    meshes = hand_meshes(hand, r.initial_configurations(), r.palm_in_object)
    return {
        "points": pts,
        "faces": None if obj.faces is None else np.asarray(obj.faces, dtype=np.int64),
        "colours": colours,
        "contacts": pts[np.asarray(r.grasp, dtype=np.int64)],
        "hand": meshes,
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
    pts, faces = sc["points"], sc["faces"]
    if faces is not None:
        fc = sc["colours"][faces].mean(axis=1)
        ax.add_collection3d(Poly3DCollection(pts[faces], facecolors=fc, edgecolors="none", alpha=0.9))
    else:
        ax.plot(*np.vstack([pts, pts[:1]]).T, color="0.5")
        ax.scatter(*pts.T, c=sc["colours"], s=8)
    for v, f in sc["hand"]:
        ax.add_collection3d(Poly3DCollection(v[f], facecolors=_HAND_COLOUR, edgecolors="none", alpha=0.35))
    ax.scatter(*sc["contacts"].T, color="k", s=30, depthshade=False)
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


# ---------------------------------------------------------------------------------------------
_HTML = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>html,body{margin:0;height:100%;background:#fafafa;font:13px sans-serif}
#c{display:block;width:100%;height:100%;cursor:grab}
#info{position:absolute;left:8px;top:6px;background:rgba(255,255,255,.8);padding:4px 6px}</style>
</head><body><canvas id="c"></canvas><div id="info"></div>
<script id="scene" type="application/json">__SCENE__</script>
<script>
"use strict";
const S = JSON.parse(document.getElementById("scene").textContent);
document.getElementById("info").textContent = S.title + " \\u2014 drag to rotate, wheel to zoom";
const cv = document.getElementById("c"), ctx = cv.getContext("2d");
// triangles: [ax,ay,az,bx,by,bz,cx,cy,cz,r,g,b,alpha]
const T = [];
function addMesh(V, F, colourOf, alpha) {
  for (const f of F) {
    const a = V[f[0]], b = V[f[1]], c = V[f[2]], col = colourOf(f);
    T.push([a[0],a[1],a[2],b[0],b[1],b[2],c[0],c[1],c[2],col[0],col[1],col[2],alpha]);
  }
}
if (S.faces) {
  addMesh(S.points, S.faces, f => [0,1,2].map(k => (S.colours[f[0]][k]+S.colours[f[1]][k]+S.colours[f[2]][k])/3), 1.0);
}
for (const h of S.hand) addMesh(h.v, h.f, () => S.hand_colour, 0.55);
let lo = [1e9,1e9,1e9], hi = [-1e9,-1e9,-1e9];
for (const p of S.points.concat(...S.hand.map(h => h.v)))
  for (let k=0;k<3;k++) { lo[k]=Math.min(lo[k],p[k]); hi[k]=Math.max(hi[k],p[k]); }
const C = [0,1,2].map(k => (lo[k]+hi[k])/2), R = Math.max(...[0,1,2].map(k => hi[k]-lo[k]))/2 || 1;
let yaw = 0.6, pitch = -0.4, zoom = 1.0;
function rot(p) {
  const x=p[0]-C[0], y=p[1]-C[1], z=p[2]-C[2];
  const cy=Math.cos(yaw), sy=Math.sin(yaw), cp=Math.cos(pitch), sp=Math.sin(pitch);
  const x1 = cy*x - sy*y, y1 = sy*x + cy*y;          // about z (object up)
  return [x1, cp*z - sp*y1, sp*z + cp*y1];           // screen x, screen y (up), depth
}
function draw() {
  const w = cv.clientWidth, h = cv.clientHeight, dpr = window.devicePixelRatio || 1;
  if (cv.width !== w*dpr || cv.height !== h*dpr) { cv.width = w*dpr; cv.height = h*dpr; }
  ctx.setTransform(dpr,0,0,dpr,0,0);
  ctx.fillStyle = "#fafafa"; ctx.fillRect(0,0,w,h);
  const s = 0.45*Math.min(w,h)*zoom/R, L = [0.35,0.5,0.79];
  const P = [];
  for (const t of T) {
    const a = rot(t.slice(0,3)), b = rot(t.slice(3,6)), c = rot(t.slice(6,9));
    const u=[b[0]-a[0],b[1]-a[1],b[2]-a[2]], v=[c[0]-a[0],c[1]-a[1],c[2]-a[2]];
    const n=[u[1]*v[2]-u[2]*v[1], u[2]*v[0]-u[0]*v[2], u[0]*v[1]-u[1]*v[0]];
    const nl = Math.hypot(n[0],n[1],n[2]) || 1;
    const lam = 0.35 + 0.65*Math.abs((n[0]*L[0]+n[1]*L[1]+n[2]*L[2])/nl);
    P.push([a,b,c,(a[2]+b[2]+c[2])/3,lam,t]);
  }
  P.sort((p,q) => q[3]-p[3]);
  for (const [a,b,c,,lam,t] of P) {
    const col = "rgba(" + [9,10,11].map(k => Math.round(255*Math.min(1,t[k]*lam))).join(",") + "," + t[12] + ")";
    ctx.fillStyle = col; ctx.strokeStyle = col; ctx.lineWidth = 0.5;
    ctx.beginPath();
    ctx.moveTo(w/2+s*a[0], h/2-s*a[1]); ctx.lineTo(w/2+s*b[0], h/2-s*b[1]); ctx.lineTo(w/2+s*c[0], h/2-s*c[1]);
    ctx.closePath(); ctx.fill(); ctx.stroke();
  }
  if (!S.faces) {  // contour: points coloured by region
    for (let i=0;i<S.points.length;i++) {
      const p = rot(S.points[i]), c = S.colours[i];
      ctx.fillStyle = "rgb(" + c.map(x => Math.round(255*x)).join(",") + ")";
      ctx.beginPath(); ctx.arc(w/2+s*p[0], h/2-s*p[1], 3, 0, 2*Math.PI); ctx.fill();
    }
  }
  ctx.fillStyle = "#000";
  for (const q of S.contacts) {
    const p = rot(q); ctx.beginPath(); ctx.arc(w/2+s*p[0], h/2-s*p[1], 4, 0, 2*Math.PI); ctx.fill();
  }
}
let drag = null;
cv.addEventListener("mousedown", e => { drag = [e.clientX, e.clientY]; cv.style.cursor = "grabbing"; });
window.addEventListener("mouseup", () => { drag = null; cv.style.cursor = "grab"; });
window.addEventListener("mousemove", e => {
  if (!drag) return;
  yaw += 0.01*(e.clientX-drag[0]); pitch += 0.01*(e.clientY-drag[1]);
  pitch = Math.max(-1.55, Math.min(1.55, pitch)); drag = [e.clientX, e.clientY]; draw();
});
cv.addEventListener("wheel", e => { e.preventDefault(); zoom *= Math.exp(-0.001*e.deltaY); draw(); }, {passive:false});
window.addEventListener("resize", draw);
draw();
document.title = S.title;
window.REACH_ICR_READY = true;
</script></body></html>
"""


def write_plan_html(result, obj, hand, path, rank: int = 1) -> Path:
    """Self-contained offline HTML 3D viewer of one plan result (no network, inline script)."""
    sc = plan_scene(result, obj, hand, rank)

    def r6(a):
        return np.round(np.asarray(a, dtype=float), 6).tolist()

    data = {
        "title": sc["title"],
        "points": r6(sc["points"]),
        "faces": None if sc["faces"] is None else sc["faces"].tolist(),
        "colours": np.round(sc["colours"], 3).tolist(),
        "contacts": r6(sc["contacts"]),
        "hand": [{"v": r6(v), "f": f.tolist()} for v, f in sc["hand"]],
        "hand_colour": list(_HAND_COLOUR),
    }
    text = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    html = _HTML.replace("__TITLE__", sc["title"].replace("<", "&lt;")).replace("__SCENE__", text)
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(html, encoding="utf-8")
    except OSError as exc:
        raise InvalidParameterError(f"cannot write HTML to '{path}': {exc.strerror}") from None
    return path
