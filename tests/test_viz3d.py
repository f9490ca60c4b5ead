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
    res = plan("circle", "planar3", directions=6, pose_budget=2, top=1, seed=0)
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


def test_html_is_self_contained(scene, tmp_path):
    from reach_icr.viz.html import write_plan_html

    p = write_plan_html(*scene, tmp_path / "plan.html")
    text = p.read_text()
    assert "<canvas" in text and "REACH_ICR_READY" in text
    for bad in ("http://", "https://", "<script src", "<link "):
        assert bad not in text


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary: CI needs `apt-get install -y chromium`")
def test_html_renders_in_headless_chromium(bottle_scene, tmp_path):
    from reach_icr.viz.html import write_plan_html

    page = write_plan_html(*bottle_scene, tmp_path / "plan.html")
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
           "--hide-scrollbars", f"--screenshot={shot}", "--window-size=640,480", "--virtual-time-budget=8000",
           page.resolve().as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert shot.exists(), proc.stderr[-1500:]
    pytest.importorskip("matplotlib")
    assert _variance(shot) > 0.1  # not a blank page
    assert _drawn_fraction(shot) > 0.05  # the object and the hand cover part of it
