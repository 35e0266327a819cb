"""Rendering of the environments.

- ``"human"``: the MeshCat live view (:class:`hydroarm.viz.LiveView`, paced at real time), the
  URL printed once; the run goes on without it if no server can start.
- ``"rgb_array"``: with Chromium installed (``/usr/bin/chromium``), a MeshCat live view that is
  not paced, screenshot by headless Chromium (:mod:`hydroarm.viz._chromium`) after the frame is
  drawn: the same scene as ``"human"``, at about a second per frame (software WebGL). Without
  Chromium, or with ``HYDROARM_GYM_RENDERER=matplotlib``, a side view drawn with matplotlib's
  Agg backend: the links as a polyline through the joint origins and the end effector, the
  reference pose in grey, the payload as a square scaled with its mass. Both give an
  (H, W, 3) uint8 array.
"""

from __future__ import annotations

import os
import sys

import numpy as np

__all__ = ["FRAME_SIZE", "close", "renderer", "rgb_frame", "start_view"]

FRAME_SIZE = (480, 360)  # (width, height) [px] of an rgb_array frame


def renderer() -> str:
    """``"meshcat"`` where headless Chromium is installed, else ``"matplotlib"``."""
    choice = os.environ.get("HYDROARM_GYM_RENDERER", "")
    if choice in ("meshcat", "matplotlib"):
        return choice
    from hydroarm.viz._chromium import chromium_path

    return "meshcat" if chromium_path() else "matplotlib"


def start_view(arm, realtime: bool):
    from hydroarm.viz import LiveView

    view = LiveView.try_start(arm, realtime=realtime)
    if view is not None and realtime:
        print(f"live view: {view.url}", file=sys.stderr, flush=True)
    return view


def _chain_points(arm, q) -> np.ndarray:
    """Joint origins and the end effector [m], shape (5, 3): base, joints 1–3, end effector."""
    import pinocchio as pin

    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, np.asarray(q, float))
    pin.updateFramePlacements(arm.model, data)
    pts = [np.zeros(3)] + [data.oMi[i].translation.copy() for i in range(1, arm.model.njoints)]
    pts.append(data.oMf[arm.ee_frame_id].translation.copy())
    return np.array(pts)


def rgb_frame(env, q, q_d) -> np.ndarray:
    if renderer() == "meshcat":
        return _meshcat_frame(env, q, q_d)
    return _matplotlib_frame(env, q, q_d)


def _meshcat_frame(env, q, q_d) -> np.ndarray:
    from hydroarm.viz._chromium import Chromium

    if env._view is None:
        env._view = start_view(env.arm, realtime=False)
        if env._view is None:
            return _matplotlib_frame(env, q, q_d)
        env._browser = Chromium(*FRAME_SIZE)
        env._browser.open(env._view.url, settle=1.0)
    env._view.update(env.t, q, q_d, env.arm.payload_kg, force=True)
    env._view.flush()
    env._browser.wait(0.2)
    return env._browser.screenshot()


def _matplotlib_frame(env, q, q_d) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if env._figure is None:
        w, h = FRAME_SIZE
        fig = Figure(figsize=(w / 100, h / 100), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0.1, 0.13, 0.87, 0.79))
        ref_line, = ax.plot([], [], "-o", color="0.7", lw=4)
        arm_line, = ax.plot([], [], "-o", color="tab:orange", lw=5)
        load = ax.scatter([], [], marker="s", color="0.3")
        title = ax.set_title("")
        ax.set_xlim(-1.2, 1.2)
        ax.set_ylim(-0.1, 1.5)
        ax.set_aspect("equal")
        ax.set_xlabel("r [m] (horizontal, in the arm's plane)")
        ax.set_ylabel("z [m]")
        ax.text(0.02, 0.97, "arm (orange), reference (grey)", transform=ax.transAxes, va="top", fontsize=8)
        env._figure = (fig, arm_line, ref_line, load, title)
    fig, arm_line, ref_line, load, title = env._figure

    def side(p):
        # the arm's plane: signed horizontal reach (sign of the x-axis after yaw) and height
        yaw = np.arctan2(p[-1, 1], p[-1, 0]) if np.hypot(p[-1, 0], p[-1, 1]) > 1e-9 else 0.0
        r = p[:, 0] * np.cos(yaw) + p[:, 1] * np.sin(yaw)
        return r, p[:, 2]

    r, z = side(_chain_points(env.arm, q))
    arm_line.set_data(r, z)
    rr, zz = side(_chain_points(env.arm, q_d))
    ref_line.set_data(rr, zz)
    kg = env.arm.payload_kg
    load.set_offsets([[r[-1], z[-1]]] if kg > 0 else np.empty((0, 2)))
    load.set_sizes([40 + 8 * kg])
    title.set_text(f"{env.spec.id if env.spec else type(env).__name__}  t = {env.t:.3f} s  payload {kg:.1f} kg")
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()


def close(env) -> None:
    if getattr(env, "_browser", None) is not None:
        env._browser.close()
        env._browser = None
    if getattr(env, "_view", None) is not None:
        env._view.close()
        env._view = None
    env._figure = None
