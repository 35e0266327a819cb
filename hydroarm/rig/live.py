"""The optional live MeshCat view of a rig run, in a thread that never delays the loop.

The loop calls :meth:`LiveFeed.offer` every period: it costs a clock read, and at most
``max_fps`` times a second a put into a one-slot queue (the slot is overwritten when the drawing
thread is behind: frames are dropped, never queued). The thread starts
:class:`hydroarm.viz.LiveView` itself (starting a MeshCat server takes seconds) and draws the
newest state; if the view cannot start or fails, the run goes on without it.
"""

from __future__ import annotations

import threading
import time
import warnings

__all__ = ["LiveFeed"]


class LiveFeed:
    """A drawing thread fed with (t, q, q_ref, payload_kg) samples."""

    def __init__(self, arm, max_fps: float = 30.0, view_factory=None) -> None:
        self.arm = arm
        self.period = 1.0 / float(max_fps)
        self._factory = view_factory
        self._slot = None
        self._wake = threading.Event()
        self._stop = False
        self._next = 0.0
        self.frames = 0
        self.error: str | None = None
        self.url: str | None = None
        self._thread = threading.Thread(target=self._run, name="hydroarm-rig-liveview", daemon=True)
        self._thread.start()

    def offer(self, t: float, q, q_ref, payload_kg: float = 0.0) -> None:
        """Hand a sample over if a frame is due (cheap; never blocks)."""
        now = time.perf_counter()
        if now < self._next:
            return
        self._next = now + self.period
        self._slot = (float(t), q.copy(), q_ref.copy(), float(payload_kg))
        self._wake.set()

    def _make_view(self):
        if self._factory is not None:
            return self._factory(self.arm)
        from hydroarm.viz import LiveView

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return LiveView.try_start(self.arm, realtime=False)

    def _run(self) -> None:
        try:
            view = self._make_view()
        except Exception as exc:  # noqa: BLE001 - the view is optional
            self.error = f"{type(exc).__name__}: {exc}"
            return
        if view is None:
            self.error = "the MeshCat view could not start"
            return
        self.url = getattr(view, "url", None)
        try:
            while not self._stop:
                self._wake.wait(0.5)
                self._wake.clear()
                item, self._slot = self._slot, None
                if item is not None:
                    view.update(*item)
                    self.frames += 1
        except Exception as exc:  # noqa: BLE001
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            try:
                view.close()
            except Exception:  # noqa: BLE001
                pass

    def close(self, timeout: float = 5.0) -> None:
        self._stop = True
        self._wake.set()
        self._thread.join(timeout)
