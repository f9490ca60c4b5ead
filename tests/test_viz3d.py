"""Plan pictures: the PNG and the offline HTML viewer (screenshot in headless Chromium)."""

import shutil
import subprocess

import numpy as np
import pytest

from reach_icr.errors import InvalidParameterError
from reach_icr.geometry.objects import get_object
from reach_icr.hand.model import load_hand
from reach_icr.planning.planner import plan

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome", "chrome")
                 if shutil.which(n)), None)


@pytest.fixture(scope="module")
def scene():
    res = plan("circle", "planar3", directions=12, pose_budget=6, top=1, seed=0)
    assert not res.empty, res.reason
    return res, get_object("circle"), load_hand("planar3")


@pytest.fixture(scope="module")
def bottle_scene():
    res = plan("bottle", "allegro", fingers="thumb,index,middle", directions=4, rolls=4, pose_budget=2, top=1)
    assert not res.empty, res.reason
    return res, get_object("bottle"), load_hand("allegro", fingers="thumb,index,middle")


def _variance(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(str(path))[..., :3]
    return float(img.reshape(-1, 3).std(axis=0).max())


def _drawn_fraction(path, background=0.98):
    """Fraction of pixels clearly off the page background (the title text alone gives < 1 %)."""
    import matplotlib.image as mpimg

    img = mpimg.imread(str(path))[..., :3]
    return float((np.abs(img - background).max(axis=2) > 0.1).mean())


def test_png_is_written_and_not_blank(bottle_scene, tmp_path):
    pytest.importorskip("matplotlib")
    from reach_icr.viz.html import plot_plan_png

    p = plot_plan_png(*bottle_scene, tmp_path / "plan.png")
    assert p.stat().st_size > 5000
    assert _variance(p) > 0.05


def test_scene_colours_regions_and_poses_the_hand(bottle_scene):
    from reach_icr.viz.html import FINGER_COLOURS, plan_scene

    res, obj, hand = bottle_scene
    sc = plan_scene(res, obj, hand)
    r = res.best
    for i, reg in enumerate(r.regions):
        np.testing.assert_allclose(sc["colours"][reg], np.tile(FINGER_COLOURS[i], (len(reg), 1)))
    assert len(sc["hand"]) > 5
    # the hand's fingertip spheres sit at the contacts: some hand vertex within tip radius + 1 mm
    allv = np.vstack([v for v, _ in sc["hand"]])
    for c, f in zip(sc["contacts"], hand.fingers, strict=True):
        assert np.linalg.norm(allv - c, axis=1).min() < f.tip_radius + 1e-3


def test_empty_plan_cannot_be_drawn(tmp_path):
    from reach_icr.viz.html import write_plan_html

    res = plan("circle", "planar3", standoffs=(50.0,), directions=2)
    assert res.empty
    with pytest.raises(InvalidParameterError, match="empty"):
        write_plan_html(res, get_object("circle"), load_hand("planar3"), tmp_path / "x.html")


def _hue_pixels(path, rgb, tol=0.04):
    """Pixels of a picture whose hue is within ``tol`` (fraction of a turn) of ``rgb``'s and that are
    clearly coloured (saturation > 0.35, value > 0.15): lighting scales a colour, keeping its hue."""
    import matplotlib.image as mpimg
    from matplotlib.colors import rgb_to_hsv

    hsv = rgb_to_hsv(mpimg.imread(str(path))[..., :3].reshape(-1, 3))
    hue = rgb_to_hsv(np.asarray([rgb], dtype=float))[0, 0]
    d = np.abs((hsv[:, 0] - hue + 0.5) % 1.0 - 0.5)
    return int(((d < tol) & (hsv[:, 1] > 0.35) & (hsv[:, 2] > 0.15)).sum())


def test_scene3d_has_the_regions_contacts_and_the_hands_visual_meshes(bottle_scene):
    from reach_icr.viz.scene3d import plan_scene3d, region_colour

    res, obj, hand = bottle_scene
    r = res.best
    sc = plan_scene3d(res, obj, hand)
    geom = sc.geometry
    for i, f in enumerate(r.fingers):
        markers = geom[f"region_{f.name}"]
        # one marker sphere per region point, centred on it
        centres = np.asarray(markers.vertices).reshape(len(f.region), -1, 3).mean(axis=1)
        np.testing.assert_allclose(np.sort(centres, axis=0), np.sort(obj.points[f.region], axis=0), atol=1e-9)
        colour = np.asarray(markers.visual.material.baseColorFactor[:3], dtype=float) / 255.0
        np.testing.assert_allclose(colour, region_colour(i), atol=1 / 255)
        # the coloured object faces: those with a vertex in the region (a later finger's wins a tie)
        later = [set(x.tolist()) for x in r.regions[i + 1:]]
        mine = set(f.region.tolist())
        expected = [face for face in obj.faces.tolist()
                    if mine & set(face) and not any(o & set(face) for o in later)]
        assert len(geom[f"object_{i}"].faces) == len(expected)
        # the finger's own tip link (visual mesh) touches its contact: FK put it there
        tip = np.vstack([g.vertices for n, g in geom.items() if n.startswith(f"hand_{f.tip_frame}_")])
        c = obj.points[f.initial_contact]
        assert np.linalg.norm(tip - c, axis=1).min() < hand.finger(f.name).tip_radius
        tip_point, _ = hand.tip_in_palm(f.name, f.initial_configuration)
        tip_in_object = r.palm_in_object[:3, :3] @ tip_point + r.palm_in_object[:3, 3]
        assert np.linalg.norm(tip_in_object - c) < hand.finger(f.name).tip_radius + 3e-3
    assert sum(n.startswith("hand_") for n in geom) >= 10


def test_glb_round_trips_through_trimesh(bottle_scene, tmp_path):
    import trimesh

    from reach_icr.viz.viewer import write_plan_glb

    obj = bottle_scene[1]
    p = write_plan_glb(*bottle_scene, tmp_path / "plan.glb")
    assert p.read_bytes()[:4] == b"glTF"
    back = trimesh.load(str(p))
    names = set(back.geometry)
    assert {"object", "region_thumb", "contact_index"} <= names
    assert any(n.startswith("hand_link_15.0_tip") for n in names)
    # the scene is in the object frame [m]: its bounds contain the object's
    lo, hi = back.bounds
    assert np.all(lo <= obj.points.min(axis=0) + 1e-6) and np.all(hi >= obj.points.max(axis=0) - 1e-6)


def test_html_is_self_contained(scene, tmp_path):
    from reach_icr.viz.html import write_plan_html

    p = write_plan_html(*scene, tmp_path / "plan.html")
    text = p.read_text()
    assert "THREE.GLTFLoader" in text and "REACH_ICR_READY" in text and "data:text/plain;base64," in text
    assert "SPDX-License-Identifier: MIT" in text  # three.js's licence header is kept
    for bad in ("<script src", "<link ", 'src="http', "src='http", "import("):
        assert bad not in text


def _chromium(*args, timeout=120):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-dev-shm-usage",
           "--host-resolver-rules=MAP * ~NOTFOUND",  # no network: the page must not need one
           "--hide-scrollbars", "--window-size=800,600", "--virtual-time-budget=10000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary: CI needs `apt-get install -y chromium`")
def test_html_renders_in_headless_chromium(bottle_scene, tmp_path):
    import json
    import re

    from reach_icr.viz.html import write_plan_html
    from reach_icr.viz.scene3d import region_colour

    page = write_plan_html(*bottle_scene, tmp_path / "plan.html").resolve().as_uri()
    dom = _chromium(f"--user-data-dir={tmp_path / 'profile1'}", "--dump-dom", page)
    body = re.search(r"<body[^>]*>", dom.stdout)
    assert body, dom.stderr[-1500:]
    assert 'data-ready="1"' in body.group(0), body.group(0)  # the scene was loaded and drawn
    errors = re.search(r'data-errors="([^"]*)"', body.group(0))
    assert errors and json.loads(errors.group(1).replace("&quot;", '"')) == [], body.group(0)

    shot = tmp_path / "shot.png"
    proc = _chromium(f"--user-data-dir={tmp_path / 'profile2'}", f"--screenshot={shot}", page + "#info=off")
    assert shot.exists(), proc.stderr[-1500:]
    pytest.importorskip("matplotlib")
    assert _variance(shot) > 0.1  # not a blank page
    assert _drawn_fraction(shot, background=1.0) > 0.05  # the object and the hand cover part of it
    res = bottle_scene[0]
    for i, name in enumerate(res.finger_names):  # each region's colour is on screen (legend hidden)
        assert _hue_pixels(shot, region_colour(i)) >= 150, name  # >= 0.03% of 800 x 600: a visible patch


def test_plan_command_writes_png_html_and_glb(tmp_path):
    import sys

    out = {k: tmp_path / f"plan.{k}" for k in ("json", "png", "html", "glb")}
    cmd = [sys.executable, "-m", "reach_icr", "plan", "circle", "--hand", "planar3", "--directions", "12",
           "--pose-budget", "6", "--top", "1", "--quiet", *[a for k, p in out.items() for a in (f"--{k}", str(p))]]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out["glb"].read_bytes()[:4] == b"glTF"
    assert "THREE.GLTFLoader" in out["html"].read_text()
    assert out["png"].stat().st_size > 5000


def test_dae_parts_keep_their_own_colours():
    """The Panda's .dae visual meshes hold several materials (white shell, black pads): each part
    keeps its colour, read here directly with pycollada."""
    collada = pytest.importorskip("collada")
    from reach_icr.viz.hand_visuals import hand_visual_meshes

    hand = load_hand("panda_hand")
    dae = hand.urdf_path.parent.parent / "meshes" / "visual" / "hand.dae"
    expected = {tuple(np.round(255 * np.asarray(m.effect.diffuse[:3])).astype(int)) for m in
                collada.Collada(str(dae)).materials}
    assert len(expected) >= 2
    drawn = {tuple(int(c) for c in m.visual.material.baseColorFactor[:3])
             for n, m in hand_visual_meshes(hand, None, hand.palm_in_world) if n.startswith("hand_panda_hand_")}
    assert expected <= drawn


def test_scene3d_of_a_point_cloud_draws_its_reconstruction(bottle_scene):
    import trimesh

    from reach_icr.geometry.point_cloud import from_point_cloud
    from reach_icr.viz.scene3d import plan_scene3d

    mesh = get_object("bottle").to_trimesh()
    pts, face = trimesh.sample.sample_surface_even(mesh, 1500, seed=2)
    cloud = from_point_cloud(pts, mesh.face_normals[face])
    res = plan(cloud, "allegro", fingers="thumb,index,middle", directions=4, rolls=4, pose_budget=2, top=1)
    assert not res.empty, res.reason
    sc = plan_scene3d(res, cloud, bottle_scene[2])
    drawn = sum(len(sc.geometry[n].faces) for n in sc.geometry if n.startswith("object"))
    assert drawn == len(cloud.mesh_faces)
    assert all(len(sc.geometry[f"object_{i}"].faces) > 0 for i in range(3))
