"""Playback of a saved run as a MeshCat animation, and its export as one standalone HTML file.

A run is resampled on a uniform grid of ``fps`` frames per second of simulated time (frame k
shows the last sample at or before ``t[0] + k / fps``; no interpolation, so every frame is a
sample of the run) and recorded with ``meshcat.animation.Animation``: the robot, the ghost of
the reference and the payload box are animated tracks, the traces are polyline chunks that
appear as the end effector reaches them. The viewer's *Animations* panel plays, pauses, resets
and scrubs it (``time``), and ``timeScale`` changes the speed.

:func:`export_html` packs MeshCat's own standalone page (``Visualizer.static_html()``: the
viewer's JavaScript, every object and the animation, as ``data:`` URIs) into one file that
plays in a browser with no server and no network.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from hydroarm.viz.scene import ArmScene
from hydroarm.viz.server import MeshcatServer

from hydroarm.errors import ParameterError

__all__ = ["Playback", "Trajectory", "TrajectoryLike", "build_animation", "export_html", "play"]


@runtime_checkable
class TrajectoryLike(Protocol):
    """What playback needs from a simulation result (``hydroarm.sim``'s Result has these)."""

    t: np.ndarray  # (N,) [s]
    q: np.ndarray  # (N, 3) [rad] actual joint angles
    q_d: np.ndarray  # (N, 3) [rad] reference joint angles
    payload_kg: np.ndarray  # (N,) [kg], or a scalar


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A run to replay, validated: times increasing, shapes matching, values finite."""

    t: np.ndarray  # (N,) [s], strictly increasing
    q: np.ndarray  # (N, nq) [rad]
    q_d: np.ndarray  # (N, nq) [rad]
    payload_kg: np.ndarray  # (N,) [kg], >= 0

    def __post_init__(self) -> None:
        t = np.asarray(self.t, float).reshape(-1)
        q = np.atleast_2d(np.asarray(self.q, float))
        q_d = np.atleast_2d(np.asarray(self.q_d, float))
        kg = np.asarray(self.payload_kg, float)
        kg = np.full(t.shape, float(kg)) if kg.ndim == 0 else (kg.copy() if kg.shape == t.shape else None)
        if len(t) < 1:
            raise ParameterError("a trajectory needs at least one sample, got t with 0")
        if q.shape[0] != len(t) or q_d.shape != q.shape:
            raise ParameterError(f"need q and q_d of shape (N, nq) with N = len(t); "
                                 f"got {t.shape=} {q.shape=} {q_d.shape=}")
        if kg is None:
            raise ParameterError(f"payload_kg must be a scalar or of shape {t.shape}, got {np.shape(self.payload_kg)}")
        for name, a in (("t", t), ("q", q), ("q_d", q_d), ("payload_kg", kg)):
            if not np.isfinite(a).all():
                raise ParameterError(f"{name} holds non-finite values")
        if np.any(np.diff(t) <= 0.0):
            k = int(np.argmax(np.diff(t) <= 0.0))
            raise ParameterError(f"t must be strictly increasing; t[{k}]={t[k]!r} >= t[{k + 1}]={t[k + 1]!r} [s]")
        if np.any(kg < 0.0):
            raise ParameterError(f"payload_kg must be >= 0 [kg], got min {kg.min()!r}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "q_d", q_d)
        object.__setattr__(self, "payload_kg", kg)

    @classmethod
    def from_result(cls, result: TrajectoryLike) -> Trajectory:
        """From any object with ``t``, ``q``, ``q_d`` and ``payload_kg`` (e.g. a sim Result)."""
        return cls(result.t, result.q, result.q_d, result.payload_kg)

    @property
    def duration(self) -> float:
        """Simulated time spanned [s]."""
        return float(self.t[-1] - self.t[0])

    def frame_indices(self, fps: float) -> np.ndarray:
        """Sample index shown by each frame of a ``fps`` [1/s of simulated time] animation."""
        fps = _check_fps(fps)
        n = int(np.floor(self.duration * fps + 1e-9)) + 1
        times = self.t[0] + np.arange(n) / fps
        return np.clip(np.searchsorted(self.t, times + 1e-12, side="right") - 1, 0, len(self.t) - 1)


def _check_fps(fps: float) -> float:
    fps = float(fps)
    if not 0.0 < fps <= 240.0:
        raise ParameterError(f"fps must be in (0, 240] [1/s], got {fps!r}")
    return fps


def build_animation(scene: ArmScene, traj: Trajectory, fps: float = 30.0, speed: float = 1.0):
    """Record ``traj`` into a new ``meshcat.animation.Animation`` on ``scene``.

    Frame k (key time k) shows sample ``traj.frame_indices(fps)[k]``; the clips play at
    ``fps * speed`` frames per second of wall time, i.e. ``speed`` times real time.
    """
    from meshcat.animation import Animation

    speed = float(speed)
    if not 0.0 < speed <= 1000.0:
        raise ParameterError(f"speed must be in (0, 1000], got {speed!r}")
    nq = scene.model.nq
    if traj.q.shape[1] != nq:
        raise ParameterError(f"the trajectory has {traj.q.shape[1]} joints per sample but the arm has {nq=}")
    idx = traj.frame_indices(fps)
    animation = Animation(default_framerate=fps * speed)
    scene.record(animation, [(traj.q[i], traj.q_d[i], float(traj.payload_kg[i])) for i in idx])
    return animation


class Playback:
    """A replay running in a MeshCat server: its page :attr:`url`, the :attr:`scene`, and
    :meth:`close` (stops a server started here). :meth:`wait` blocks until Ctrl-C."""

    def __init__(self, server: MeshcatServer, scene: ArmScene, animation, frame_indices: np.ndarray) -> None:
        self.server = server
        self.scene = scene
        self.animation = animation
        self.frame_indices = frame_indices

    @property
    def url(self) -> str:
        return self.server.url

    def wait(self) -> None:
        """Keep the server up until Ctrl-C, then close it."""
        try:
            while True:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def close(self) -> None:
        self.server.close()

    def __enter__(self) -> Playback:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def play(arm, t, q, q_d, payload_kg, speed: float = 1.0, port: int | None = None, *,
         zmq_url: str | None = None, fps: float = 60.0, open_browser: bool = False) -> Playback:
    """Replay a run in MeshCat as a scrubbable animation; returns at once with a :class:`Playback`.

    ``speed`` is the playback rate (1 = real time); ``fps`` frames per second of simulated time
    are recorded (<= 240). ``port`` / ``zmq_url`` as for :class:`~hydroarm.viz.LiveView`. The
    server stops when the Playback is closed (or at exit); call ``.wait()`` to keep it up.
    """
    fps = _check_fps(fps)  # before a server is started
    traj = Trajectory(t, q, q_d, payload_kg)
    server = MeshcatServer(port=port, zmq_url=zmq_url)
    try:
        vis = server.visualizer()
        scene = ArmScene(arm, vis)
        animation = build_animation(scene, traj, fps=fps, speed=speed)
        vis.set_animation(animation, play=True, repetitions=1)
    except BaseException:
        server.close()
        raise
    if open_browser:
        import webbrowser

        webbrowser.open(server.url, new=2)
    return Playback(server, scene, animation, traj.frame_indices(fps))


def export_html(arm, t, q, q_d, payload_kg, path, fps: float = 30.0, *, speed: float = 1.0) -> Path:
    """Write the replay as one self-contained HTML file at ``path``; returns the path.

    Frames are decimated to ``fps`` per second of simulated time to keep the file small. The
    page needs no server and no network: it holds MeshCat's viewer code and the whole scene.
    A temporary MeshCat server (on a free localhost port) assembles the page.
    """
    fps = _check_fps(fps)  # before a server is started
    traj = Trajectory(t, q, q_d, payload_kg)
    path = Path(path)
    with MeshcatServer(port=_free_port()) as server:
        vis = server.visualizer()
        scene = ArmScene(arm, vis)
        animation = build_animation(scene, traj, fps=fps, speed=speed)
        vis.set_animation(animation, play=True, repetitions=1)
        html = server.static_html()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
