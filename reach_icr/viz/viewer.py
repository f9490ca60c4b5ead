"""A plan's 3D scene written for people: a ``.glb`` and a self-contained offline HTML page.

The scene is :func:`reach_icr.viz.scene3d.plan_scene3d`. The HTML page is trimesh's three.js
viewer (``trimesh.viewer.notebook.scene_to_html``): the scene as a base64 GLB, and three.js r140
(MIT licence, Copyright 2010-2022 Three.js Authors; the licence header is kept in the page) with
its GLTFLoader and TrackballControls, **inline**, as shipped inside the trimesh wheel
(``trimesh/resources/templates/viewer.zip``). No network is needed. We add a title and colour
legend, and a small script that records script errors in ``window.REACH_ICR_ERRORS`` and sets
``window.REACH_ICR_READY`` once the scene is on screen. A "hand" checkbox hides the hand; the URL
fragments ``#hand=off`` and ``#info=off`` (combine as ``#hand=off&info=off``) start with the hand
or the title/legend hidden.
"""

from __future__ import annotations

import base64
import html as html_lib
from pathlib import Path

from ..errors import InvalidParameterError, MissingDependencyError
from .scene3d import plan_scene3d

__all__ = ["scene_html", "write_plan_glb", "write_plan_html"]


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
