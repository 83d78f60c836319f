"""Headless Chromium driven over the DevTools protocol, through a pipe (no port, no socket).

A test opens a page, waits for a condition the page itself sets (a JavaScript expression),
reads the console's errors and the requests the page made, and takes a screenshot: nothing
depends on how fast the machine is (no virtual-time budget, no sleep that must be long
enough; the only time limit is a guard against a hung browser).

Chromium reads the protocol's messages (JSON, each ended by a NUL byte) on its fd 3 and
writes them on its fd 4 (``--remote-debugging-pipe``).
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time

import pytest

CHROMIUM = shutil.which("chromium")
#: the marks of a test module that needs the browser: ``pytestmark = BROWSER``
BROWSER = [pytest.mark.browser,
           pytest.mark.skipif(CHROMIUM is None, reason="needs headless Chromium: 'chromium' "
                              "is not on PATH (Debian/Ubuntu: apt-get install chromium)")]

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
         "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--mute-audio",
         "--disable-renderer-backgrounding", "--disable-background-timer-throttling",
         "--disable-backgrounding-occluded-windows"]
#: keep the browser off the network: a dead proxy, no name resolution
NO_NETWORK = ["--proxy-server=http://127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND"]


class Browser:
    """One headless Chromium with one page; use in a ``with`` block."""

    def __init__(self, executable: str, size=(1280, 800), profile_dir=None):
        self.size = size
        self._profile = tempfile.mkdtemp(prefix="chromium-", dir=profile_dir)
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()

        def fds():  # in the child: its fd 3 reads our messages, its fd 4 writes its own
            # (copied out of the way first: a pipe may already be on fd 3 or 4, and dup2 onto
            # itself would leave it close-on-exec)
            read, write = os.dup(to_child_r), os.dup(from_child_w)
            os.dup2(read, 3)
            os.dup2(write, 4)

        self.process = subprocess.Popen(
            [executable, *FLAGS, *NO_NETWORK, f"--window-size={size[0]},{size[1]}",
             f"--user-data-dir={self._profile}", "--remote-debugging-pipe", "about:blank"],
            preexec_fn=fds, close_fds=False, start_new_session=True,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        self._buffer = b""
        self._id = 0
        self.events: list[dict] = []
        target = next(t for t in self.call("Target.getTargets")["targetInfos"]
                      if t["type"] == "page")
        self.session = self.call("Target.attachToTarget", targetId=target["targetId"],
                                 flatten=True)["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.page(f"{domain}.enable")
        self.page("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1],
                  deviceScaleFactor=1, mobile=False)

    # --- the protocol ---------------------------------------------------------------------
    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            if time.monotonic() > deadline:
                raise TimeoutError("chromium did not answer")
            chunk = os.read(self._from_child, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed its pipe")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method: str, session: str | None = None, timeout: float = 120, **params):
        self._id += 1
        message = {"id": self._id, "method": method, "params": params}
        if session:
            message["sessionId"] = session
        os.write(self._to_child, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def page(self, method: str, **params):
        """A command to the page's session."""
        return self.call(method, self.session, **params)

    # --- what a test does -----------------------------------------------------------------
    def open(self, url: str) -> None:
        """Load ``url`` as a new document (via about:blank, so a changed fragment reloads)."""
        self.page("Page.navigate", url="about:blank")
        self.page("Page.navigate", url=url)

    def evaluate(self, expression: str):
        reply = self.page("Runtime.evaluate", expression=expression, returnByValue=True,
                          awaitPromise=True)
        if "exceptionDetails" in reply:
            raise RuntimeError(f"{expression}: {reply['exceptionDetails']}")
        return reply["result"].get("value")

    def wait_for(self, expression: str, guard: float = 300.0, poll: float = 0.1):
        """Evaluate ``expression`` until it is truthy; its value. ``guard`` [s] only stops a
        hung browser (a page that works on a busy machine gets there, however slowly)."""
        deadline = time.monotonic() + guard
        while True:
            value = self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise TimeoutError(f"'{expression}' still false after {guard} s")
            time.sleep(poll)

    def screenshot(self):
        """The page as an (H, W, 3) integer array."""
        import io

        import numpy as np
        from PIL import Image

        data = base64.b64decode(self.page("Page.captureScreenshot", format="png")["data"])
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)

    def errors(self) -> list[str]:
        """The console's errors and the page's uncaught exceptions so far."""
        out = []
        for e in self.events:
            method, params = e.get("method"), e.get("params", {})
            if method == "Runtime.exceptionThrown":
                out.append(json.dumps(params["exceptionDetails"])[:500])
            elif method == "Runtime.consoleAPICalled" and params.get("type") == "error":
                out.append(" ".join(str(a.get("value", a.get("description")))
                                    for a in params.get("args", [])))
            elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
                out.append(params["entry"].get("text", ""))
        return out

    def requests(self) -> list[str]:
        """Every URL the page asked for (documents included)."""
        return [e["params"]["request"]["url"] for e in self.events
                if e.get("method") == "Network.requestWillBeSent"]

    def close(self) -> None:
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process.wait()
        os.close(self._to_child)
        os.close(self._from_child)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
