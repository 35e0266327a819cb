"""End to end in a real headless Chromium (Debian's ``chromium``, WebGL in SwiftShader): the live
viewer page during a run, and the exported HTML opened from disk with networking disabled.

"The arm is drawn": in the box where the page's own camera projects the robot's meshes, many
pixels differ from the same view with hydroarm's objects hidden (the empty scene). "It moves":
two screenshots taken ~0.8 [s] apart differ there. Chromium is driven over the DevTools protocol
(``hydroarm.viz._chromium``, tornado's websocket client)."""

from __future__ import annotations

import threading

import numpy as np
import pinocchio as pin
from hydroarm.viz import LiveView, export_html
from hydroarm.viz._chromium import Chromium, save_png
from hydroarm.viz.screenshot import DEFAULT_PNG, arm_region, background, drive

from .conftest import free_port, needs_chromium

WIDTH, HEIGHT = 800, 560


def changed(a: np.ndarray, b: np.ndarray, box) -> float:
    """Fraction of the pixels in ``box`` that differ between images a and b."""
    x0, y0, x1, y1 = box
    return float(np.mean(np.any(np.abs(a[y0:y1, x0:x1].astype(int) - b[y0:y1, x0:x1]) > 8, axis=2)))


def assert_drawn_and_moving(browser: Chromium, first: np.ndarray, second: np.ndarray) -> None:
    box = arm_region(browser)
    x0, y0, x1, y1 = box
    assert x1 - x0 > 40 and y1 - y0 > 40 and x0 < WIDTH and y0 < HEIGHT, f"arm box {box} off screen"
    empty = background(browser)
    drawn = changed(first, empty, box)
    assert drawn > 0.08, f"only {drawn:.1%} of the arm's box differs from the empty scene"
    moved = changed(first, second, box)
    assert moved > 0.01, f"only {moved:.2%} of the arm's box changed between the screenshots"


@needs_chromium
def test_live_view_page_shows_the_arm_moving_during_a_run(paper_arm, tmp_path):
    view = LiveView(paper_arm, port=free_port(), realtime=True)
    stop = threading.Event()
    run = drive(view, stop)
    try:
        with Chromium(WIDTH, HEIGHT) as browser:
            browser.open(view.url, settle=1.2)
            first = browser.screenshot()
            browser.wait(0.8)
            second = browser.screenshot()
            assert_drawn_and_moving(browser, first, second)
            assert not [m for m in browser.console if m.startswith("exception")], browser.console
    finally:
        stop.set()
        run.join()
        view.close()
    save_png(first, tmp_path / "live_view.png")
    if not DEFAULT_PNG.exists():  # the README's picture; refresh with `python -m hydroarm.viz.screenshot`
        save_png(first, DEFAULT_PNG)


@needs_chromium
def test_exported_html_plays_from_disk_with_no_network(paper_arm, synthetic_run, tmp_path):
    t, q, q_d, kg = synthetic_run
    page = export_html(paper_arm, t, q, q_d, kg, tmp_path / "run.html", fps=30)
    with Chromium(WIDTH, HEIGHT, offline=True) as browser:
        browser.open(page.as_uri(), settle=1.0)
        first = browser.screenshot()
        browser.wait(0.8)
        second = browser.screenshot()
        assert browser.evaluate("viewer.animator.playing") is True
        assert_drawn_and_moving(browser, first, second)
        # scrubbing: pause, seek to a frame, and the link stands where forward kinematics puts it
        k = 75  # frame 75 at 30 [fps] = 2.5 [s]
        browser.evaluate(f"viewer.animator.pause(); viewer.animator.seek({k / 30.0}); 1")
        position = browser.evaluate(
            'viewer.scene_tree.find(["meshcat","hydroarm","robot","visuals","link3_0"]).object.position.toArray()')
        i = int(np.searchsorted(t, t[0] + k / 30.0 + 1e-12, side="right") - 1)
        model, geom = paper_arm.model, paper_arm.visual_model
        data, gdata = model.createData(), geom.createData()
        pin.forwardKinematics(model, data, q[i])
        pin.updateGeometryPlacements(model, data, geom, gdata)
        np.testing.assert_allclose(position, gdata.oMg[geom.getGeometryId("link3_0")].translation, atol=1e-5)
        # every request stayed on this machine: the file itself and data: URIs
        schemes = {url.split(":", 1)[0] for url in browser.requests}
        assert schemes <= {"file", "data"}, browser.requests
        assert not [m for m in browser.console if m.startswith("exception")], browser.console
