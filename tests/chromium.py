"""Headless Chromium driven over the DevTools protocol (``--remote-debugging-pipe``), for the
browser tests: open a page, wait for what it says it has drawn, take a screenshot.

Nothing waits on the clock: a replay page is opened at ``#t=T`` or moved with
``window.tdbs.seek(T)`` (tdbs.replay.html) and the test waits until the page reports that
frame drawn (``window.tdbs.shown``), however long that takes on a loaded machine. The only
time limit, :data:`PATIENCE`, is for a browser that died or hung, not a budget for the page.

No dependency but Chromium: the protocol's messages are JSON separated by NUL bytes on two
pipes, which Chromium reads on file descriptor 3 and writes on 4.
"""

from __future__ import annotations

import base64
import io
import json
import os
import select
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

CHROMIUM = shutil.which("chromium")
WINDOW = (1280, 800)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
         "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", f"--window-size={WINDOW[0]},{WINDOW[1]}"]
NO_NETWORK = ["--proxy-server=http://127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND"]
PATIENCE = 300.0  # [s] of wall time before a silent browser is taken for dead


class BrowserError(AssertionError):
    pass


def _above_4(fd: int) -> int:
    """``fd`` moved to a descriptor number of at least 5."""
    import fcntl

    moved = fcntl.fcntl(fd, fcntl.F_DUPFD, 5)
    os.close(fd)
    return moved


class Chromium:
    """One headless Chromium with one tab (a fresh profile under ``folder``).

    Use as a context manager; ``netlog``: a file for Chromium's network log (written when
    the browser closes)."""

    def __init__(self, folder: Path, *, netlog: Path | None = None, network: bool = False):
        profile = tempfile.mkdtemp(prefix="chromium-", dir=folder)
        commands_r, self._commands = os.pipe()
        self._replies, replies_w = os.pipe()
        # above 4, so that the shell's redirections below cannot overwrite one with the other
        commands_r, replies_w = (_above_4(fd) for fd in (commands_r, replies_w))
        cmd = [CHROMIUM, *FLAGS, *([] if network else NO_NETWORK), f"--user-data-dir={profile}",
               "--remote-debugging-pipe"]
        if netlog is not None:
            cmd.append(f"--log-net-log={netlog}")
        # bash (dash takes one-digit descriptors only) puts the pipes on descriptors 3 and 4
        # and becomes Chromium
        self.process = subprocess.Popen(
            ["bash", "-c", f'exec "$@" 3<&{commands_r} 4>&{replies_w}', "sh", *cmd],
            pass_fds=(commands_r, replies_w), start_new_session=True,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(commands_r)
        os.close(replies_w)
        self._buffer = b""
        self._next = 0
        self.events: list[dict] = []
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target,
                                 flatten=True)["sessionId"]
        self.call("Page.enable", session=self.session)
        self.call("Emulation.setDeviceMetricsOverride", session=self.session,
                  width=WINDOW[0], height=WINDOW[1], deviceScaleFactor=1, mobile=False)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # --- the protocol -----------------------------------------------------------------------
    def call(self, method: str, session: str | None = None, **params) -> dict:
        """Send one command and return its result (events that arrive meanwhile are kept)."""
        self._next += 1
        message = {"id": self._next, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        while True:
            reply = self._receive()
            if reply.get("id") == self._next:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def _receive(self) -> dict:
        while b"\0" not in self._buffer:
            ready, _, _ = select.select([self._replies], [], [], PATIENCE)
            if not ready:
                raise BrowserError(f"Chromium said nothing for {PATIENCE:.0f} s")
            chunk = os.read(self._replies, 1 << 20)
            if not chunk:
                raise BrowserError("Chromium exited")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def _wait_event(self, method: str) -> dict:
        while True:
            for i, event in enumerate(self.events):
                if event.get("method") == method:
                    return self.events.pop(i)
            self.events.append(self._receive())

    # --- pages ------------------------------------------------------------------------------
    def open(self, url: str) -> None:
        """Load ``url`` and wait for its load event (its inline scripts have run)."""
        self.events.clear()
        self.call("Page.navigate", session=self.session, url=url)
        self._wait_event("Page.loadEventFired")

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page (a Promise is waited for)."""
        result = self.call("Runtime.evaluate", session=self.session, expression=expression,
                           awaitPromise=True, returnByValue=True)
        if "exceptionDetails" in result:
            raise BrowserError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_shown(self, t: float) -> None:
        """Wait until the replay page reports the frame of run time ``t`` drawn."""
        shown = self.evaluate(
            "new Promise(function (resolve) { (function poll() {"
            f" if (window.tdbs && window.tdbs.shown === {float(t)!r}) resolve(window.tdbs.shown);"
            " else setTimeout(poll, 20); })(); })")
        assert shown == t

    def seek(self, t: float) -> None:
        """``window.tdbs.seek(t)`` and wait for its frame."""
        assert self.evaluate(f"window.tdbs.seek({float(t)!r})") == t

    def screenshot(self):
        """The tab as an (H, W, 3) array of ints."""
        import numpy as np
        from PIL import Image

        png = base64.b64decode(self.call("Page.captureScreenshot", session=self.session,
                                         format="png")["data"])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

    def close(self) -> None:
        if self.process.poll() is None:
            try:
                self.call("Browser.close")
            except (BrowserError, OSError):
                pass
            try:
                self.process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        for fd in (self._commands, self._replies):
            try:
                os.close(fd)
            except OSError:
                pass
