"""hydroarm's MeshCat server process: ``python -m hydroarm.viz._server_main --port P``.

It runs meshcat's own ``ZMQWebSocketBridge`` (scene tree, web page, websockets unchanged) with
four changes: the web port is searched upward from ``--port``; sockets bind to 127.0.0.1 only;
a ``BATCH`` request carries several meshcat commands (one round trip per frame); and after a
``LIVE`` request the server draws an arm itself from small state messages pushed by
:class:`~hydroarm.viz.LiveView`, so the simulation process only sends 80 bytes per frame.
It prints ``zmq_url=...`` and ``web_url=...`` on stdout, like meshcat's server. With
``--parent-pid P`` it stops by itself once its parent process P is gone (polled every
:data:`_PARENT_POLL` seconds), so a parent killed without cleanup (SIGKILL, a crash) leaves no
server holding the port.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import time
import traceback

from hydroarm.viz.server import BATCH, FLUSH, LIVE, command_frames

_PORT_ATTEMPTS = 100
_FLUSH_POLL = 0.005  # [s] between checks while a flush waits for its state to arrive
_PARENT_POLL = 0.5  # [s] between checks that the parent process still runs


class _Mute:
    """Stands in for the REP socket while the bridge handles commands that need no reply."""

    def send(self, *args, **kwargs) -> None:
        pass


class _LocalWindow:
    """A meshcat window inside the server: commands go straight into the bridge."""

    def __init__(self, bridge) -> None:
        self.bridge = bridge

    def send(self, command) -> None:
        self.bridge.handle_local(command_frames(command))


def _make_bridge(port: int):
    import tornado.web
    import zmq
    from meshcat.servers import zmqserver
    from zmq.eventloop.zmqstream import ZMQStream

    class LocalApplication(tornado.web.Application):
        def listen(self, port, address="127.0.0.1", **kwargs):  # the loopback only
            return super().listen(port, address=address, **kwargs)

    class Bridge(zmqserver.ZMQWebSocketBridge):
        painter = None  # the live view's _Painter, after a LIVE request

        def make_app(self):
            app = super().make_app()
            app.__class__ = LocalApplication
            return app

        def handle_local(self, frames) -> None:
            socket, self.zmq_socket = self.zmq_socket, _Mute()
            try:
                super().handle_zmq(frames)
            finally:
                self.zmq_socket = socket

        def handle_zmq(self, frames):
            cmd = frames[0]
            if cmd == BATCH:
                for k in range(2, len(frames) - 2, 3):
                    self.handle_local(frames[k:k + 3])
                self.zmq_socket.send(b"ok")
            elif cmd == LIVE:
                self.zmq_socket.send(self.start_live(json.loads(frames[2])))
            elif cmd == FLUSH:
                self.flush(int(frames[2]), time.perf_counter() + float(frames[3]))
            else:
                super().handle_zmq(frames)

        # ---- live drawing -------------------------------------------------------------------
        def start_live(self, config: dict) -> bytes:
            try:
                import meshcat
                from hydroarm.viz.live import _Painter
                from hydroarm.viz.scene import ArmScene

                from hydroarm.arm import load_arm

                arm = load_arm(config["urdf"], lock=config["lock"], ee_frame=config["ee_frame"])
                vis = meshcat.Visualizer(window=_LocalWindow(self))
                self.painter = _Painter(ArmScene(arm, vis, trace_points=config["trace_points"]))
                self.pending, self.drain_scheduled = [], False
                sock = self.context.socket(zmq.PULL)
                sock.bind("tcp://127.0.0.1:*")
                self.state_stream = ZMQStream(sock)
                self.state_stream.on_recv(self.on_state)
                return b"ok " + sock.getsockopt(zmq.LAST_ENDPOINT)
            except Exception as exc:  # noqa: BLE001 - the reply carries it to the client
                return f"error: {type(exc).__name__}: {exc}".encode()

        def on_state(self, frames) -> None:
            self.pending.extend(frames)
            if not self.drain_scheduled:
                self.drain_scheduled = True
                self.ioloop.add_callback(self.drain)

        def drain(self, force_traces: bool = False) -> None:
            self.drain_scheduled = False
            items, self.pending = self.pending, []
            try:
                self.painter.paint([self.painter.decode(b) for b in items], force_traces=force_traces)
            except Exception:  # noqa: BLE001 - a bad frame must not stop the server
                traceback.print_exc()

        def flush(self, seq: int, deadline: float) -> None:
            if self.painter is None:
                self.zmq_socket.send(b"error: no live view")
            elif self.painter.last_seq >= seq or time.perf_counter() > deadline:
                self.drain(force_traces=True)
                ok = self.painter.last_seq >= seq
                self.zmq_socket.send(f"{'ok' if ok else 'timeout'} {self.painter.frames}".encode())
            else:
                self.ioloop.call_later(_FLUSH_POLL, lambda: self.flush(seq, deadline))

    # meshcat searches upward from these module constants when no port is given
    zmqserver.DEFAULT_FILESERVER_PORT = port
    zmqserver.MAX_ATTEMPTS = _PORT_ATTEMPTS
    with contextlib.redirect_stderr(io.StringIO()):  # "Port: N in use, trying another..."
        return Bridge()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="hydroarm's MeshCat server (meshcat's bridge on 127.0.0.1)")
    ap.add_argument("--port", type=int, default=7000, help="first web port to try [default 7000]")
    ap.add_argument("--parent-pid", type=int, default=None, help="stop once this process is no longer the parent")
    args = ap.parse_args(argv)
    try:
        bridge = _make_bridge(args.port)
    except Exception as exc:  # noqa: BLE001 - one line for the parent's error message
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        return 1
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    if args.parent_pid is not None:
        import tornado.ioloop

        def watch_parent() -> None:  # an orphan is re-parented: getppid() changes
            if os.getppid() != args.parent_pid:
                bridge.ioloop.stop()

        tornado.ioloop.PeriodicCallback(watch_parent, _PARENT_POLL * 1000).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
