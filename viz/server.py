"""A MeshCat server on localhost, started as a subprocess or reached at a ZeroMQ URL.

meshcat-python 0.3.2 starts its server with ``python -m meshcat.servers.zmqserver``, which
cannot choose the web port, listens on every interface and has no timeouts: a missing server
makes ``meshcat.Visualizer(zmq_url)`` wait forever. :class:`MeshcatServer` keeps meshcat's own
server class (``ZMQWebSocketBridge``) and changes how it is launched (``viz/_server_main.py``):
the web port is chosen, a busy port moves on to the next free one, sockets bind to 127.0.0.1,
and every request has a timeout. Its :meth:`~MeshcatServer.visualizer` is a plain
``meshcat.Visualizer``, so Pinocchio's ``MeshcatVisualizer`` draws into it unchanged. An
external server (``zmq_url``, e.g. a stock ``meshcat-server``) works too, without batching.

The server keeps the whole scene tree (it replays it to every browser that connects, and packs
it into the standalone page of ``get_scene``); :meth:`MeshcatServer.scene` fetches that page and
decodes its commands, which is how the tests inspect what a viewer would draw.
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import logging
import os
import re
import struct
import subprocess
import sys
import tempfile
import threading
from typing import Any

import numpy as np

from hydroarm.errors import HydroarmError

__all__ = ["DEFAULT_PORT", "MeshcatServer", "ViewerError", "decode_static_html"]

_log = logging.getLogger("hydroarm.viz")

DEFAULT_PORT = 7000  # meshcat's default web port; the next free one is used when busy
_PORT_ATTEMPTS = 100
_START_TIMEOUT = 20.0  # [s] for the subprocess to print its URLs
_REQUEST_TIMEOUT = 3.0  # [s] for any one drawing request to the server
_SCENE_TIMEOUT = 60.0  # [s] for the server to pack its whole scene into a page (MBs for long runs)
_COMMAND_RE = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def _import_meshcat() -> None:
    """Import meshcat once, muting the DeprecationWarning its server module raises at import
    (``zmq.eventloop.ioloop``, pyzmq >= 17): it is meshcat's, and harmless."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"meshcat\..*")
        warnings.filterwarnings("ignore", message=r".*zmq\.eventloop\.ioloop is deprecated.*")
        import meshcat.visualizer  # noqa: F401


class ViewerError(HydroarmError, RuntimeError):
    """The MeshCat server cannot be started or reached, or stopped answering."""


def decode_static_html(html: str) -> list[dict[str, Any]]:
    """The drawing commands packed in a MeshCat static page, in order, decoded from msgpack.

    Each is a dict with ``type`` (``set_object``, ``set_transform``, ``set_property``,
    ``set_animation``) and ``path``, as sent by meshcat-python.
    """
    import umsgpack

    return [umsgpack.unpackb(base64.b64decode(b64)) for b64 in _COMMAND_RE.findall(html)]


class _Window:
    """What ``meshcat.Visualizer`` needs of meshcat's ``ViewerWindow`` (``send``, ``open``, the
    URLs) on a socket with timeouts, plus :meth:`batch`: commands sent inside it travel as one
    request to hydroarm's server (one round trip per frame instead of one per object)."""

    def __init__(self, socket, zmq_url: str, web_url: str, can_batch: bool) -> None:
        self.zmq_socket = socket
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.server_proc = None
        self.can_batch = can_batch
        self._queue: list | None = None

    def send(self, command) -> None:
        frames = command_frames(command)
        if self._queue is not None:
            self._queue.extend(frames)
            return
        self.zmq_socket.send_multipart(frames)
        self.zmq_socket.recv()

    @contextlib.contextmanager
    def batch(self):
        """Queue the commands sent in this block and send them together at its end."""
        if not self.can_batch or self._queue is not None:
            yield
            return
        self._queue = []
        try:
            yield
        finally:
            queue, self._queue = self._queue, None
        if queue:
            self.zmq_socket.send_multipart([BATCH, b"", *queue])
            self.zmq_socket.recv()

    def open(self):
        import webbrowser

        webbrowser.open(self.web_url, new=2)
        return self

    def close(self) -> None:
        self.zmq_socket.close(linger=0)


# commands only hydroarm's server (viz/_server_main.py) knows
BATCH = b"hydroarm_batch"  # several meshcat commands in one request: [BATCH, b"", type, path, data, ...]
LIVE = b"hydroarm_live"  # draw an arm in the server: [LIVE, b"", json config] -> b"ok <state url>"
FLUSH = b"hydroarm_flush"  # [FLUSH, b"", seq] -> b"ok <frames drawn>" once state seq is drawn
_MATRIX = struct.Struct(">" + "Bd" * 16)


def _msgpack_str(s: str) -> bytes:
    b = s.encode("utf-8")
    n = len(b)
    if n < 32:
        return bytes([0xA0 | n]) + b
    if n < 256:
        return bytes([0xD9, n]) + b
    return b"\xda" + struct.pack(">H", n) + b


_TRANSFORM_HEAD = b"\x83" + _msgpack_str("type") + _msgpack_str("set_transform") + _msgpack_str("path")
_MATRIX_KEY = _msgpack_str("matrix") + b"\xdc\x00\x10"


def command_frames(command) -> list[bytes]:
    """The three ZeroMQ frames (type, path, msgpack data) meshcat's ``ViewerWindow.send``
    makes of a command; a ``SetTransform``, the bulk of a frame, skips umsgpack (pure Python)."""
    from meshcat.commands import SetTransform

    if type(command) is SetTransform:
        path = command.path.lower()
        return [b"set_transform", path.encode("utf-8"), _pack_set_transform(path, command.matrix)]
    import umsgpack

    data = command.lower()
    return [data["type"].encode("utf-8"), data["path"].encode("utf-8"), umsgpack.packb(data)]


def _pack_set_transform(path: str, matrix) -> bytes:
    """msgpack of ``SetTransform(matrix, path).lower()``, byte for byte what umsgpack writes."""
    values = np.asarray(matrix, float).T.reshape(16)
    args = [0xCB] * 32
    args[1::2] = values.tolist()
    return _TRANSFORM_HEAD + _msgpack_str(path) + _MATRIX_KEY + _MATRIX.pack(*args)


class MeshcatServer:
    """A MeshCat server: started here (``zmq_url=None``) or an existing one at ``zmq_url``.

    ``port`` is the web port to try first (default 7000); if it is busy the next free port is
    used and a one-line warning says which. Raises :class:`ViewerError` (with the reason) when
    no server can be started or reached within a few seconds. Use as a context manager or call
    :meth:`close`; a server started here is also stopped at interpreter exit.
    """

    def __init__(self, port: int | None = None, zmq_url: str | None = None,
                 timeout: float = _REQUEST_TIMEOUT) -> None:
        if port is not None and not (isinstance(port, int) and 0 < port < 65536):
            raise ViewerError(f"port must be an integer in 1..65535, got {port!r}")
        _import_meshcat()
        self.timeout = float(timeout)  # [s] per request
        self._proc: subprocess.Popen | None = None
        self._stderr = None
        self._closed = False
        self._batching: bool | None = None
        self._windows: list[_Window] = []  # closed with the server object
        if zmq_url is None:
            self.zmq_url, self.web_url = self._start(DEFAULT_PORT if port is None else port)
            wanted = DEFAULT_PORT if port is None else port
            if self.port != wanted:
                _log.warning("hydroarm.viz: port %d is busy; MeshCat serves on %d", wanted, self.port)
        else:
            self.zmq_url = zmq_url
            self.web_url = self._ask_url(zmq_url)

    # ---- lifecycle --------------------------------------------------------------------------
    def _start(self, port: int) -> tuple[str, str]:
        self._stderr = tempfile.TemporaryFile()
        args = [sys.executable, "-u", "-m", "hydroarm.viz._server_main", "--port", str(port),
                "--parent-pid", str(os.getpid())]  # the server stops by itself once this process is gone
        try:
            self._proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=self._stderr,
                                          stdin=subprocess.DEVNULL, start_new_session=True)
        except OSError as exc:
            self._stderr.close()
            raise ViewerError(f"cannot start the MeshCat server: {exc}") from None
        atexit.register(self.close)
        lines: list[str] = []

        def read() -> None:  # a thread, so a hung subprocess cannot hang us
            for raw in self._proc.stdout:
                lines.append(raw.decode("utf-8", "replace").strip())
                if len(lines) >= 2:
                    return

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        reader.join(_START_TIMEOUT)
        urls = dict(line.split("=", 1) for line in lines if "=" in line)
        if "zmq_url" not in urls or "web_url" not in urls:
            code = self._proc.poll()
            why = self._stderr_tail() or (f"exit code {code}" if code is not None else
                                          f"no URL within {_START_TIMEOUT:g} [s]")
            self.close()
            raise ViewerError(f"the MeshCat server did not start: {why}")
        return urls["zmq_url"], urls["web_url"]

    def _stderr_tail(self) -> str:
        if self._stderr is None or self._stderr.closed:
            return ""
        self._stderr.seek(0)
        text = self._stderr.read().decode("utf-8", "replace").strip().splitlines()
        return text[-1] if text else ""

    def _ask_url(self, zmq_url: str) -> str:
        import zmq

        sock = self._socket(zmq_url)
        try:
            sock.send(b"url")
            return sock.recv().decode("utf-8")
        except zmq.ZMQError as exc:
            raise ViewerError(f"no MeshCat server answers at {zmq_url} within {self.timeout:g} [s] ({exc})") from None
        finally:
            sock.close(linger=0)

    def _socket(self, zmq_url: str, timeout: float | None = None):
        import zmq
        from meshcat.visualizer import ViewerWindow

        sock = ViewerWindow.context.socket(zmq.REQ)
        ms = int((self.timeout if timeout is None else timeout) * 1000)
        sock.setsockopt(zmq.RCVTIMEO, ms)
        sock.setsockopt(zmq.SNDTIMEO, ms)
        sock.setsockopt(zmq.LINGER, 0)
        sock.connect(zmq_url)
        return sock

    def close(self) -> None:
        """Close the visualizers' sockets and stop the server if it was started here
        (idempotent; an external server is left running)."""
        if self._closed:
            return
        self._closed = True
        for window in self._windows:
            window.close()
        proc, self._proc = self._proc, None
        if proc is not None:
            proc.terminate()
            try:
                proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            if proc.stdout is not None:
                proc.stdout.close()
        if self._stderr is not None:
            self._stderr.close()
        with contextlib.suppress(Exception):
            atexit.unregister(self.close)

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- use --------------------------------------------------------------------------------
    @property
    def owned(self) -> bool:
        """Whether this object started the server (and :meth:`close` stops it)."""
        return self._proc is not None

    @property
    def port(self) -> int:
        """The web port the viewer page is served on."""
        m = re.search(r":(\d+)/", self.web_url)
        return int(m.group(1)) if m else -1

    @property
    def url(self) -> str:
        """The viewer page, ``http://127.0.0.1:<port>/static/``."""
        return self.web_url

    def visualizer(self):
        """A new ``meshcat.Visualizer`` on this server, whose requests time out (``zmq.Again``).

        Its ``window.batch()`` groups commands into one request when the server is hydroarm's
        (a stock meshcat-server gets them one by one)."""
        import meshcat

        window = _Window(self._socket(self.zmq_url), self.zmq_url, self.web_url, can_batch=self.batching)
        self._windows.append(window)
        return meshcat.Visualizer(window=window)

    @property
    def batching(self) -> bool:
        """Whether the server is hydroarm's (it accepts BATCH requests), asked once."""
        if self._batching is None:
            self._batching = self.owned or self.request(BATCH, b"") == b"ok"
        return self._batching

    @property
    def alive(self) -> bool:
        """False once closed, or once a server started here has exited (an external server is
        not polled: a dead one shows as request timeouts)."""
        if self._closed:
            return False
        return self._proc is None or self._proc.poll() is None

    def request(self, *frames: bytes, timeout: float | None = None) -> bytes:
        """Send one request (a list of frames) on a fresh socket and return the reply."""
        import zmq

        sock = self._socket(self.zmq_url, timeout)
        try:
            sock.send_multipart(list(frames))
            return sock.recv()
        except zmq.ZMQError as exc:
            raise ViewerError(f"the MeshCat server at {self.zmq_url} did not answer {frames[0]!r} ({exc})") from None
        finally:
            sock.close(linger=0)

    def scene(self) -> list[dict[str, Any]]:
        """The server's current scene tree as the list of commands it would replay."""
        return decode_static_html(self.static_html())

    def static_html(self) -> str:
        """The server's standalone page: viewer code and the whole scene, animation included."""
        return self.request(b"get_scene", timeout=_SCENE_TIMEOUT).decode("utf-8")
