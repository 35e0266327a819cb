"""Live 3D view of a run in MeshCat: the arm, a ghost of the reference, traces and payload.

:meth:`LiveView.update` is meant to be called at every control step. It costs a clock read
unless a frame is due (at most ``max_fps`` per second of wall time); a due frame is handed on
and drawn elsewhere, so the simulation never waits for the viewer:

- with a server started here, the server process itself draws the arm (it loads the same URDF):
  the simulation pushes one 80-byte state message per frame, without waiting for a reply;
- with an external server (``zmq_url``), a drawing thread sends the meshcat commands.

Either way frames are skipped, never queued without bound, when drawing is slower than
``max_fps``; the traces take a point every frame and are uploaded at ~15 [Hz]. With
``realtime=True`` :meth:`update` also sleeps so that simulated time keeps pace with wall time.

The viewer never stops a run: :meth:`LiveView.try_start` returns ``None`` and warns once if no
server can be started or reached, and a server that dies or stalls mid-run disables the view
with one warning while the run goes on.
"""

from __future__ import annotations

import json
import logging
import threading
import time
import warnings
import webbrowser
from collections import deque

import numpy as np
from hydroarm.viz.scene import ArmScene
from hydroarm.viz.server import FLUSH, LIVE, MeshcatServer, ViewerError

from hydroarm.errors import ParameterError

__all__ = ["LiveView"]

_log = logging.getLogger("hydroarm.viz")

_MAX_FPS = 60.0  # [1/s] upper bound on the frame rate
_LAG_RESET = 0.25  # [s] a simulation this far behind wall time is re-synchronised, not chased
_SLEEP_MIN = 0.002  # [s] shorter leads than this are not worth a sleep call
_TRACE_PERIOD = 1.0 / 15.0  # [s] of wall time between trace uploads (their points come every frame)
_ALIVE_PERIOD = 1.0  # [s] between checks that a server started here still runs
_STATE, _RESET = 0.0, 1.0  # kinds of state message


class _Painter:
    """Draws handed-over states on an :class:`ArmScene`: every state adds a trace point, the
    newest one is shown, traces are uploaded at most every ``_TRACE_PERIOD``. Runs in the
    drawing thread, or in the server process."""

    def __init__(self, scene: ArmScene) -> None:
        self.scene = scene
        self.frames = 0  # frames shown
        self.last_seq = 0  # sequence number of the newest state handled
        self._next_trace = 0.0  # [s] perf_counter time of the next trace upload

    @staticmethod
    def encode(seq: int, kind: float, t: float, kg: float, q, q_ref) -> bytes:
        return np.concatenate(([seq, kind, t, kg], q, q_ref)).astype(np.float64).tobytes()

    @staticmethod
    def decode(data: bytes) -> tuple:
        a = np.frombuffer(data, np.float64)
        nq = (len(a) - 4) // 2
        return int(a[0]), a[1], a[2], a[3], a[4:4 + nq], a[4 + nq:]

    def paint(self, items: list[tuple], force_traces: bool = False) -> None:
        latest = None
        for item in items:
            seq, kind, _t, _kg, q, q_ref = item
            self.last_seq = max(self.last_seq, seq)
            if kind == _RESET:
                self.scene.clear_traces()
                latest = None
                continue
            self.scene.add_trace_points(q, q_ref)
            latest = item
        now = time.perf_counter()
        traces = force_traces or now >= self._next_trace
        if latest is not None:
            self.scene.show(latest[4], latest[5], latest[3], traces=traces)
            self.frames += 1
        elif traces:
            self.scene.upload_traces()
        if traces:
            self._next_trace = now + _TRACE_PERIOD


class _ServerBackend:
    """The server started here draws; states travel on a PUSH socket, never blocking."""

    def __init__(self, server: MeshcatServer, arm, trace_points: int) -> None:
        import zmq
        from meshcat.visualizer import ViewerWindow

        self.server = server
        config = {"urdf": str(arm.urdf_path), "lock": dict(arm.lock), "ee_frame": arm.ee_frame,
                  "trace_points": trace_points}
        reply = server.request(LIVE, b"", json.dumps(config).encode("utf-8"), timeout=60.0).decode("utf-8")
        if not reply.startswith("ok "):
            raise ViewerError(f"the MeshCat server cannot draw the arm: {reply.removeprefix('error: ')}")
        self.push = ViewerWindow.context.socket(zmq.PUSH)
        self.push.setsockopt(zmq.SNDHWM, 64)  # a stalled server drops frames, never holds the run
        self.push.setsockopt(zmq.LINGER, 0)
        self.push.connect(reply[3:])
        self._again = zmq.Again
        self._noblock = zmq.NOBLOCK
        self._next_check = 0.0
        self.frames = 0

    def submit(self, message: bytes, now: float) -> str | None:
        """Hand a state over; returns why the view must stop, or None."""
        if now >= self._next_check:
            self._next_check = now + _ALIVE_PERIOD
            if not self.server.alive:
                return "the MeshCat server exited"
        try:
            self.push.send(message, self._noblock)
        except self._again:
            pass  # the server is behind: drop this frame
        return None

    def flush(self, seq: int, timeout: float) -> bool:
        try:
            reply = self.server.request(FLUSH, b"", str(seq).encode(), str(timeout).encode(),
                                        timeout=timeout + 1.0).decode()
        except ViewerError:
            return False
        self.frames = int(reply.split()[-1]) if reply.split()[-1].isdigit() else self.frames
        return reply.startswith("ok")

    def close(self) -> None:
        self.push.close(linger=0)


class _ThreadBackend:
    """A drawing thread sends meshcat commands to an external server."""

    def __init__(self, server: MeshcatServer, arm, trace_points: int, on_failure) -> None:
        self.painter = _Painter(ArmScene(arm, server.visualizer(), trace_points=trace_points))
        self._on_failure = on_failure
        self._pending: deque = deque()
        self._wake = threading.Event()
        self._cond = threading.Condition()
        self._flush_requests = 0  # flush() calls
        self._flushes_served = 0  # flush requests the thread has completed
        self._failed = False
        self._stop = False
        self._thread = threading.Thread(target=self._loop, name="hydroarm-liveview", daemon=True)
        self._thread.start()

    @property
    def frames(self) -> int:
        return self.painter.frames

    def submit(self, message: bytes, now: float) -> str | None:
        self._pending.append(message)
        self._wake.set()
        return None

    def flush(self, seq: int, timeout: float) -> bool:
        with self._cond:
            self._flush_requests += 1
            request = self._flush_requests
        self._wake.set()
        with self._cond:
            ok = self._cond.wait_for(lambda: (self.painter.last_seq >= seq and self._flushes_served >= request)
                                     or self._failed, timeout)
        return bool(ok) and not self._failed

    def close(self) -> None:
        self._stop = True
        self._wake.set()
        self._thread.join(timeout=5.0)

    def _loop(self) -> None:
        while not self._stop:
            self._wake.wait(0.5)
            self._wake.clear()
            with self._cond:
                request = self._flush_requests
            items = []
            while self._pending:
                items.append(_Painter.decode(self._pending.popleft()))
            try:
                if items or request > self._flushes_served:
                    self.painter.paint(items, force_traces=request > self._flushes_served)
            except Exception as exc:  # noqa: BLE001 - the server died or stalled
                self._failed = True
                self._on_failure(f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__)
            with self._cond:
                self._flushes_served = max(self._flushes_served, request)
                self._cond.notify_all()
            if self._failed:
                return


class LiveView:
    """A MeshCat view of ``arm`` that follows a run through :meth:`update`.

    ``port``: first web port to try (default 7000; a busy one moves on to the next free one).
    ``zmq_url``: use the MeshCat server already running there instead of starting one.
    ``max_fps``: frames per second of wall time, 0 < max_fps <= 60 [1/s].
    ``realtime``: sleep in :meth:`update` so simulated time tracks wall time (``False``: as fast
    as the simulation runs). ``open_browser``: open the viewer page in the default browser.
    ``trace_points``: bound on each end-effector trace (older points are dropped).

    Raises :class:`~hydroarm.viz.server.ViewerError` if no server can be started or reached;
    :meth:`try_start` returns ``None`` instead.
    """

    def __init__(self, arm, port: int | None = None, zmq_url: str | None = None, max_fps: float = 60.0,
                 realtime: bool = True, open_browser: bool = False, *, trace_points: int = 1200) -> None:
        max_fps = float(max_fps)
        if not 0.0 < max_fps <= _MAX_FPS:
            raise ParameterError(f"max_fps must be in (0, {_MAX_FPS:g}] [1/s], got {max_fps!r}")
        if int(trace_points) < 2:
            raise ParameterError(f"trace_points must be >= 2, got {trace_points!r}")
        self.arm = arm
        self.max_fps = max_fps
        self.realtime = bool(realtime)
        self._period = 1.0 / max_fps  # [s] of wall time between frames
        self._server = MeshcatServer(port=port, zmq_url=zmq_url)
        try:
            self._backend = None
            if self._server.owned:
                try:
                    self._backend = _ServerBackend(self._server, arm, int(trace_points))
                except ViewerError as exc:  # e.g. the arm cannot be rebuilt from its URDF there
                    _log.warning("hydroarm.viz: drawing from a thread instead of the server: %s", exc)
            if self._backend is None:
                self._backend = _ThreadBackend(self._server, arm, int(trace_points), self._fail)
        except Exception as exc:
            self._server.close()
            if isinstance(exc, ViewerError):
                raise
            raise ViewerError(f"cannot draw the arm in MeshCat: {type(exc).__name__}: {exc}") from None
        self._next_frame = 0.0  # [s] perf_counter time of the next due frame
        self._t0 = None  # [s] simulated time of the pacing origin
        self._w0 = 0.0  # [s] wall time of the pacing origin
        self._last_t = -np.inf  # [s]
        self._seq = 0  # states handed over
        self._failed: str | None = None
        self._closed = False
        if open_browser:
            webbrowser.open(self.url, new=2)

    @classmethod
    def try_start(cls, arm, **kwargs) -> LiveView | None:
        """A :class:`LiveView`, or ``None`` with one warning saying why it cannot start."""
        try:
            return cls(arm, **kwargs)
        except (ViewerError, OSError) as exc:
            warnings.warn(f"hydroarm.viz: live view disabled, the run goes on without it: {exc}",
                          RuntimeWarning, stacklevel=2)
            return None

    # ---- properties -------------------------------------------------------------------------
    @property
    def url(self) -> str:
        """The viewer page to open in a browser, e.g. ``http://127.0.0.1:7000/static/``."""
        return self._server.url

    @property
    def server(self) -> MeshcatServer:
        """The MeshCat server (its scene tree, its static page)."""
        return self._server

    @property
    def alive(self) -> bool:
        """False once the view failed (it then ignores updates) or was closed."""
        return self._failed is None and not self._closed

    @property
    def frames_drawn(self) -> int:
        """Frames shown so far (known after a :meth:`flush` when the server draws)."""
        return self._backend.frames

    # ---- the simulation side ----------------------------------------------------------------
    def update(self, t: float, q, q_ref, payload_kg: float | None = None, *, force: bool = False) -> None:
        """Show the state at simulated time ``t`` [s]: pose ``q`` [rad], reference ``q_ref``
        [rad], payload ``payload_kg`` [kg] (default ``arm.payload_kg``).

        Returns at once unless a frame is due (wall-clock decimation to ``max_fps``) or
        ``force`` (e.g. for the last step of a run); with ``realtime`` it first sleeps until wall
        time catches up with ``t``. A ``t`` smaller than the previous one starts a new run
        (traces cleared, pacing restarted).
        """
        now = time.perf_counter()
        restart = t < self._last_t
        self._last_t = t
        if restart:
            self._t0 = None
            self._next_frame = 0.0
        if self.realtime:
            if self._t0 is None:
                self._t0, self._w0 = t, now
            lead = (t - self._t0) - (now - self._w0)  # [s] simulation ahead of the wall clock
            if lead > _SLEEP_MIN:
                time.sleep(lead)
                now = time.perf_counter()
            elif lead < -_LAG_RESET:
                self._t0, self._w0 = t, now
        if (now < self._next_frame and not (restart or force)) or self._failed is not None or self._closed:
            return
        self._next_frame = max(self._next_frame + self._period, now)
        kg = self.arm.payload_kg if payload_kg is None else float(payload_kg)
        q = np.asarray(q, float)
        q_ref = np.asarray(q_ref, float)
        if restart:
            self._submit(_RESET, t, kg, q, q_ref, now)
        self._submit(_STATE, t, kg, q, q_ref, now)

    def _submit(self, kind: float, t: float, kg: float, q, q_ref, now: float) -> None:
        self._seq += 1
        why = self._backend.submit(_Painter.encode(self._seq, kind, t, kg, q, q_ref), now)
        if why is not None:
            self._fail(why)

    def _fail(self, why: str) -> None:
        if self._failed is None:
            self._failed = why
            warnings.warn(f"hydroarm.viz: live view stopped, the run goes on without it: {why}",
                          RuntimeWarning, stacklevel=3)

    def flush(self, timeout: float = 5.0) -> bool:
        """Wait until every state handed over so far is drawn, traces included; False on
        timeout or if the view failed."""
        if self._failed is not None or self._closed:
            return False
        return self._backend.flush(self._seq, timeout) and self._failed is None

    def close(self) -> None:
        """Draw the last frame, then stop the drawing and the server if it was started here."""
        if self._closed:
            return
        if self._failed is None:
            self.flush(timeout=2.0)
        self._closed = True
        self._backend.close()
        self._server.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
