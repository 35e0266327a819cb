"""Screenshot the live view in headless Chromium: ``python -m hydroarm.viz.screenshot [PNG]``.

Drives a :class:`~hydroarm.viz.LiveView` of the paper arm with a synthetic sine motion (payload
on), opens its page in headless Chromium and saves a screenshot (default
``docs/img/live_view.png``, the README's picture). The browser test uses the same functions, and
these helpers to judge a screenshot: :func:`arm_region` projects the arm's meshes with the page's
own camera, :func:`background` renders the same view with the arm hidden.
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

import numpy as np
from hydroarm.viz._chromium import Chromium, save_png

__all__ = ["DEFAULT_PNG", "arm_region", "background", "drive", "sine_pose", "take_live_view"]

DEFAULT_PNG = Path(__file__).resolve().parents[1] / "docs" / "img" / "live_view.png"

_REGION_JS = """(() => {
  const root = viewer.scene_tree.find(["meshcat", "hydroarm", "robot", "visuals"]).object;
  root.updateMatrixWorld(true);
  viewer.camera.updateMatrixWorld(true);
  const xs = [], ys = [];
  root.traverse(o => {
    if (!o.isMesh) return;
    o.geometry.computeBoundingBox();
    const b = o.geometry.boundingBox;
    for (const x of [b.min.x, b.max.x]) for (const y of [b.min.y, b.max.y]) for (const z of [b.min.z, b.max.z]) {
      const v = b.min.clone().set(x, y, z).applyMatrix4(o.matrixWorld).project(viewer.camera);
      xs.push((v.x + 1) / 2 * innerWidth);
      ys.push((1 - v.y) / 2 * innerHeight);
    }
  });
  return xs.length ? [Math.min(...xs), Math.min(...ys), Math.max(...xs), Math.max(...ys)] : null;
})()"""


def sine_pose(t: float) -> tuple[np.ndarray, np.ndarray]:
    """(q, q_ref) [rad] of a synthetic sine motion at time ``t`` [s]; q lags q_ref by 0.15 [s]."""

    def q_of(s: float) -> np.ndarray:
        return np.array([0.8 * np.sin(0.9 * s), 0.5 + 0.4 * np.sin(1.7 * s), 0.9 + 0.4 * np.cos(1.3 * s)])

    return q_of(t - 0.15), q_of(t)


def drive(view, stop: threading.Event, payload_kg: float = 8.0, dt: float = 1e-3) -> threading.Thread:
    """A thread calling ``view.update`` every ``dt`` of simulated time until ``stop`` is set."""

    def loop() -> None:
        t = 0.0
        while not stop.is_set():
            q, q_ref = sine_pose(t)
            view.update(t, q, q_ref, payload_kg)
            t += dt

    thread = threading.Thread(target=loop, name="hydroarm-synthetic-run", daemon=True)
    thread.start()
    return thread


def arm_region(browser: Chromium, pad: int = 4) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1) holding the robot's meshes, projected by the page's camera."""
    box = browser.evaluate(_REGION_JS)
    if box is None:
        raise RuntimeError("the page holds no robot meshes under /meshcat/hydroarm/robot/visuals")
    x0, y0, x1, y1 = box
    return int(max(x0 - pad, 0)), int(max(y0 - pad, 0)), int(x1 + pad), int(y1 + pad)


def background(browser: Chromium) -> np.ndarray:
    """A screenshot of the same view with everything of hydroarm hidden (the empty scene)."""
    set_visible = 'viewer.scene_tree.find(["meshcat", "hydroarm"]).object.visible = {}; viewer.set_dirty(); 1'
    browser.evaluate(set_visible.format("false"))
    browser.wait(0.3)
    image = browser.screenshot()
    browser.evaluate(set_visible.format("true"))
    browser.wait(0.3)
    return image


def take_live_view(path: str | Path = DEFAULT_PNG, width: int = 960, height: int = 640, run_s: float = 2.5) -> Path:
    """Run the synthetic motion in a live view for ``run_s`` [s] and save a screenshot."""
    from hydroarm.viz.live import LiveView

    from hydroarm.arm import load_arm

    view = LiveView(load_arm(), realtime=True)
    stop = threading.Event()
    thread = drive(view, stop)
    try:
        with Chromium(width, height) as browser:
            browser.open(view.url, settle=run_s)
            return save_png(browser.screenshot(), path)
    finally:
        stop.set()
        thread.join()
        view.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("png", nargs="?", default=str(DEFAULT_PNG), help=f"output file [default {DEFAULT_PNG}]")
    args = ap.parse_args(argv)
    print(take_live_view(args.png))
    return 0


if __name__ == "__main__":
    sys.exit(main())
