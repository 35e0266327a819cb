"""Playback and HTML export: the animation's frames against forward kinematics, the resampling,
and a standalone page that embeds everything."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from hydroarm.viz import Trajectory, TrajectoryLike, decode_static_html, export_html, payload_side, play

from hydroarm.errors import ParameterError

from .conftest import free_port
from .test_live import GHOST, PAYLOAD, ROBOT, geometry_placements


def clips_of(scene):
    (anim,) = [c for c in scene if c["type"] == "set_animation"]
    return {a["path"]: a["clip"] for a in anim["animations"]}, anim["options"]


def key(clip, name, frame):
    """The value of track ``name`` (``position``, ``quaternion``, ...) at key time ``frame``."""
    (track,) = [t for t in clip["tracks"] if t["name"] == "." + name]
    values = {k["time"]: k["value"] for k in track["keys"]}
    return values[frame]


def pose(clip, frame) -> np.ndarray:
    x, y, z, w = key(clip, "quaternion", frame)  # three.js order
    T = np.eye(4)
    T[:3, :3] = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    T[:3, 3] = key(clip, "position", frame)
    return T


def test_replayed_frames_match_forward_kinematics_at_their_samples(paper_arm, synthetic_run):
    t, q, q_d, kg = synthetic_run
    fps, speed = 25.0, 2.0
    with play(paper_arm, t, q, q_d, kg, speed=speed, port=free_port(), fps=fps) as playback:
        scene = playback.server.scene()
        idx = playback.frame_indices
    clips, options = clips_of(scene)
    assert options["play"] is True
    # frame k shows the last sample at or before t0 + k / fps, and plays at speed x real time
    assert len(idx) == int(4.0 * fps) + 1
    for k, i in enumerate(idx):
        assert t[i] <= t[0] + k / fps + 1e-9 < t[i] + 1e-3 + 1e-9, (k, i)
    moving = ROBOT + "link3_0"
    assert clips[moving]["fps"] == pytest.approx(fps * speed)
    rng = np.random.default_rng(7)
    for k in sorted({0, len(idx) - 1, *rng.integers(0, len(idx), 8).tolist()}):
        i = idx[k]
        for prefix, qq in ((ROBOT, q[i]), (GHOST, q_d[i])):
            for name, T in geometry_placements(paper_arm, qq).items():
                if prefix + name in clips:  # clips of geometry that never moves are left out
                    np.testing.assert_allclose(pose(clips[prefix + name], k), T, atol=1e-6,
                                               err_msg=f"{prefix}{name} at frame {k}")
        np.testing.assert_allclose(key(clips[PAYLOAD], "position", k), paper_arm.ee_position(q[i]), atol=1e-9)
        assert key(clips[PAYLOAD], "visible", k) is bool(kg[i] > 0)
        if kg[i] > 0:
            np.testing.assert_allclose(key(clips[PAYLOAD], "scale", k), [payload_side(kg[i])] * 3)
    # the pedestal never moves: no clip, its one transform is in the static scene
    assert ROBOT + "base_link_0" not in clips
    assert any(c["type"] == "set_transform" and c["path"] == ROBOT + "base_link_0" for c in scene)


def test_traces_appear_as_the_end_effector_reaches_them(paper_arm, synthetic_run):
    t, q, q_d, kg = synthetic_run
    with play(paper_arm, t, q, q_d, kg, port=free_port(), fps=20.0) as playback:
        scene = playback.server.scene()
        idx = playback.frame_indices
    clips, _ = clips_of(scene)
    chunks = [c for c in scene if c["type"] == "set_object" and "/trace/actual/" in c["path"]]
    assert len(chunks) >= 10
    for chunk in chunks:
        clip = clips[chunk["path"]]
        (track,) = clip["tracks"]
        keys = sorted((k["time"], k["value"]) for k in track["keys"])
        assert keys[0] == (0, False) and keys[-1][1] is True
        shown_at = keys[-1][0]
        points = np.frombuffer(chunk["object"]["geometries"][0]["data"]["attributes"]["position"]["array"].data,
                               np.float32).reshape(-1, 3)
        # the chunk's last point is where the end effector is when the chunk appears
        np.testing.assert_allclose(points[-1], paper_arm.ee_position(q[idx[shown_at]]), atol=1e-5)


def test_html_export_is_one_standalone_file_with_the_animation(paper_arm, synthetic_run, tmp_path):
    t, q, q_d, kg = synthetic_run
    path = export_html(paper_arm, t, q, q_d, kg, tmp_path / "run.html", fps=30)
    html = path.read_text(encoding="utf-8")
    assert path.stat().st_size < 4e6, f"{path.stat().st_size / 1e6:.1f} [MB]"
    # nothing loaded from elsewhere: no src/href attributes, every fetch is a data: URI
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)\s*=", html, re.I)
    fetches = re.findall(r'fetch\("([a-z]+):', html)
    assert fetches and set(fetches) == {"data"}
    assert "new MeshCat.Viewer" in html and "viewer.connect" not in html
    scene = decode_static_html(html)
    clips, options = clips_of(scene)
    assert options["play"] is True
    n_frames = int(4.0 * 30) + 1
    assert max(k["time"] for k in clips[ROBOT + "link3_0"]["tracks"][0]["keys"]) == n_frames - 1
    assert any(c["type"] == "set_object" and c["path"] == ROBOT + "link2_0" for c in scene)


def test_trajectory_accepts_a_result_like_object_and_checks_it():
    class Result:
        t = np.linspace(0.0, 1.0, 11)
        q = np.zeros((11, 3))
        q_d = np.ones((11, 3))
        payload_kg = 2.0

    assert isinstance(Result(), TrajectoryLike)
    traj = Trajectory.from_result(Result())
    assert traj.payload_kg.shape == (11,) and traj.duration == 1.0
    np.testing.assert_array_equal(traj.frame_indices(5.0), [0, 2, 4, 6, 8, 10])
    with pytest.raises(ParameterError, match="strictly increasing"):
        Trajectory(np.array([0.0, 0.2, 0.1]), np.zeros((3, 3)), np.zeros((3, 3)), 0.0)
    with pytest.raises(ParameterError, match="shape"):
        Trajectory(np.arange(3.0), np.zeros((2, 3)), np.zeros((2, 3)), 0.0)
    with pytest.raises(ParameterError, match="payload_kg"):
        Trajectory(np.arange(3.0), np.zeros((3, 3)), np.zeros((3, 3)), -np.ones(3))
    with pytest.raises(ParameterError, match="non-finite"):
        Trajectory(np.arange(3.0), np.full((3, 3), np.nan), np.zeros((3, 3)), 0.0)
    with pytest.raises(ParameterError, match="fps"):
        traj.frame_indices(0.0)
