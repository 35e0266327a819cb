"""rgb_array frames (the matplotlib side view; the MeshCat + Chromium path needs a browser)."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="hydroarm.gym needs the gym extra")

from gymnasium.utils.passive_env_checker import env_render_passive_checker  # noqa: E402

import hydroarm.gym  # noqa: E402, F401
from hydroarm.gym import render  # noqa: E402


def _orange(frame):
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r > 200) & (g > 100) & (g < 160) & (b < 60)  # tab:orange, 255 127 14


def test_rgb_array_frames_show_the_arm_where_it_is(monkeypatch):
    monkeypatch.setenv("HYDROARM_GYM_RENDERER", "matplotlib")
    env = gym.make("hydroarm/Track-v0", episode_s=0.05, render_mode="rgb_array")
    env.reset(seed=0)
    env_render_passive_checker(env.unwrapped)
    f0 = env.render()
    assert f0.shape == (render.FRAME_SIZE[1], render.FRAME_SIZE[0], 3) and f0.dtype == np.uint8
    base = env.unwrapped
    assert _orange(f0).sum() > 200
    base.x[0:3] = [0.0, 0.0, 0.0]  # straight up: the arm's pixels form a narrow vertical band
    f1 = env.render()
    ys1, xs1 = np.nonzero(_orange(f1))
    assert ys1.max() - ys1.min() > 2 * (xs1.max() - xs1.min())
    base.x[0:3] = [0.0, np.pi / 2, 0.2]  # about horizontal: a wide, flat band

    f2 = env.render()
    ys2, xs2 = np.nonzero(_orange(f2))
    assert xs2.max() - xs2.min() > 2 * (ys2.max() - ys2.min())

    env.close()


def test_renderer_choice(monkeypatch):
    monkeypatch.setenv("HYDROARM_GYM_RENDERER", "matplotlib")
    assert render.renderer() == "matplotlib"
    monkeypatch.setenv("HYDROARM_GYM_RENDERER", "")
    from hydroarm.viz._chromium import chromium_path

    assert render.renderer() == ("meshcat" if chromium_path() else "matplotlib")
