"""Headless Chromium driven over the DevTools protocol, to screenshot MeshCat pages in tests and
for the docs (``viz/screenshot.py``). No extra dependency: the websocket client is tornado's,
which meshcat already needs.

The browser is Debian's ``chromium`` (``/usr/bin/chromium``) run with ``--headless`` and WebGL on
SwiftShader (software rendering, no GPU). :meth:`Chromium.offline` cuts networking three ways:
a dead proxy and an unresolvable host map on the command line, and DevTools' network emulation;
every request the page makes is recorded in :attr:`Chromium.requests` so a test can assert none
left the machine.
"""

from __future__ import annotations

import asyncio
import base64
import io
import json
import os
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"


def chromium_path() -> str | None:
    """The Chromium binary, or None if it is not installed."""
    if Path(CHROMIUM).is_file():
        return CHROMIUM
    return shutil.which("chromium")


class Chromium:
    """One headless Chromium with one page. Use as a context manager."""

    def __init__(self, width: int = 960, height: int = 640, offline: bool = False, timeout: float = 30.0) -> None:
        binary = chromium_path()
        if binary is None:
            raise FileNotFoundError(f"no Chromium at {CHROMIUM} (Debian: apt-get install -y chromium)")
        self.timeout = timeout
        self.requests: list[str] = []  # URLs the page asked for
        self.console: list[str] = []  # console messages and exceptions
        # chromium's helper processes may still write to the profile as it exits: never fail on cleanup
        self._profile = tempfile.TemporaryDirectory(prefix="hydroarm-chromium-", ignore_cleanup_errors=True)
        args = [binary, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-extensions", "--disable-default-apps", "--mute-audio", "--hide-scrollbars",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader",  # WebGL in software
                f"--user-data-dir={self._profile.name}", f"--window-size={width},{height}",
                "--remote-debugging-port=0", "--remote-allow-origins=*"]
        if offline:
            args += ["--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>",
                     "--host-resolver-rules=MAP * ~NOTFOUND"]
        args.append("about:blank")
        self._proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True)
        self._loop = asyncio.new_event_loop()
        self._ws = None
        self._id = 0
        self._events: list[dict] = []
        try:
            self._connect()
            self._call("Page.enable")
            self._call("Runtime.enable")
            self._call("Network.enable")
            self._call("Emulation.setDeviceMetricsOverride",
                       {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})
            if offline:
                self._call("Network.emulateNetworkConditions",
                           {"offline": True, "latency": 0, "downloadThroughput": 0, "uploadThroughput": 0})
        except BaseException:
            self.close()
            raise

    # ---- DevTools plumbing ------------------------------------------------------------------
    def _connect(self) -> None:
        port_file = Path(self._profile.name) / "DevToolsActivePort"
        deadline = time.monotonic() + self.timeout
        while not port_file.is_file() or not port_file.read_text().strip():
            if self._proc.poll() is not None:
                raise RuntimeError(f"chromium exited with code {self._proc.returncode} before DevTools started")
            if time.monotonic() > deadline:
                raise TimeoutError(f"chromium did not open DevTools within {self.timeout:g} [s]")
            time.sleep(0.05)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=self.timeout) as r:
            pages = [p for p in json.load(r) if p.get("type") == "page"]
        from tornado.websocket import websocket_connect

        async def connect():  # inside the loop, so tornado binds the connection to it
            return await websocket_connect(pages[0]["webSocketDebuggerUrl"], max_message_size=1 << 28)

        self._ws = self._run(connect())

    def _run(self, coro, timeout: float | None = None):
        return self._loop.run_until_complete(asyncio.wait_for(coro, timeout or self.timeout))

    async def _send(self, method: str, params: dict) -> dict:
        self._id += 1
        call_id = self._id
        await self._ws.write_message(json.dumps({"id": call_id, "method": method, "params": params}))
        while True:
            raw = await self._ws.read_message()
            if raw is None:
                raise RuntimeError("the DevTools connection closed")
            msg = json.loads(raw)
            if msg.get("id") == call_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self._event(msg)

    async def _drain(self, seconds: float) -> None:
        end = self._loop.time() + seconds
        while (left := end - self._loop.time()) > 0:
            try:
                raw = await asyncio.wait_for(self._ws.read_message(), left)
            except TimeoutError:
                return
            if raw is None:
                return
            self._event(json.loads(raw))

    def _event(self, msg: dict) -> None:
        self._events.append(msg)
        method, params = msg.get("method"), msg.get("params", {})
        if method == "Network.requestWillBeSent":
            self.requests.append(params["request"]["url"])
        elif method == "Runtime.consoleAPICalled":
            self.console.append(" ".join(str(a.get("value", a.get("description", ""))) for a in params["args"]))
        elif method == "Runtime.exceptionThrown":
            self.console.append("exception: " + params["exceptionDetails"].get("text", ""))

    def _call(self, method: str, params: dict | None = None, timeout: float | None = None) -> dict:
        return self._run(self._send(method, params or {}), timeout)

    # ---- use --------------------------------------------------------------------------------
    def open(self, url: str, settle: float = 0.0) -> None:
        """Navigate to ``url``, wait for its load event, then ``settle`` [s] more."""
        self._events.clear()
        self._call("Page.navigate", {"url": url})
        deadline = time.monotonic() + self.timeout
        while not any(e.get("method") == "Page.loadEventFired" for e in self._events):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url} did not load within {self.timeout:g} [s]")
            self._run(self._drain(0.05))
        self.wait(settle)

    def wait(self, seconds: float) -> None:
        """Let the page run for ``seconds`` [s] of wall time (events are still recorded)."""
        if seconds > 0:
            self._run(self._drain(seconds), seconds + self.timeout)

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page (JSON-serialisable)."""
        result = self._call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                 "awaitPromise": True})
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression[:60]}...: {result['exceptionDetails'].get('text')}")
        return result.get("result", {}).get("value")

    def screenshot(self) -> np.ndarray:
        """The page as an RGB image, shape (height, width, 3), dtype uint8."""
        from PIL import Image

        data = self._call("Page.captureScreenshot", {"format": "png"})["data"]
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB"))

    def close(self) -> None:
        if self._ws is not None:
            self._ws.close()
            self._ws = None
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        try:  # and its helper processes (its own session, started with start_new_session=True)
            os.killpg(self._proc.pid, 9)
        except (ProcessLookupError, PermissionError):
            pass
        self._loop.close()
        for _ in range(10):  # helper processes (renderer, crashpad) leave a moment after the browser
            self._profile.cleanup()
            if not os.path.exists(self._profile.name):
                break
            time.sleep(0.1)

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB array as a PNG file."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path, optimize=True)
    return path
