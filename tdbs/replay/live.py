"""A live meshcat viewer in the browser, served on 127.0.0.1 only by default.

:class:`LiveViewer` starts meshcat's server through :mod:`tdbs.replay._server` (a child
process in its own session, so a Ctrl-C in the terminal reaches only the caller, who then stops
it), connects a ``meshcat.Visualizer`` to it and draws runs into it. :meth:`LiveViewer.close`
(also called at exit, and by ``with``) stops the server and waits for it; the server also exits
by itself within a second when its parent process has gone.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import selectors
import subprocess
import sys
import time
import webbrowser

from .scene import ReplayError, build_scene

__all__ = ["LiveViewer", "DEFAULT_HOST"]

DEFAULT_HOST = "127.0.0.1"
_START_TIMEOUT = 30.0  # [s] for the server to report its URLs
_REPLY_TIMEOUT_MS = 60_000  # the server answers each command; meshes can take a while


class LiveViewer:
    """A meshcat server on ``host:port`` and a visualizer connected to it.

    Args:
        port: web port; None takes the first free one from 7000.
        host: the address the server listens on. Keep the default (loopback) unless the page
            must be reachable from other machines: anyone who can reach the port can see and
            change the scene.

    Attributes:
        url: the page to open, ``http://127.0.0.1:PORT/static/``.
        port: the web port.
        visualizer: the ``meshcat.Visualizer`` (for drawing more things).
        process: the server's ``subprocess.Popen``.
    """

    def __init__(self, port: int | None = None, host: str = DEFAULT_HOST):
        try:
            import meshcat
            import zmq
        except ImportError as exc:
            raise ReplayError(f"the live viewer needs meshcat ({exc.name} is missing)",
                              hint="pip install meshcat") from None
        cmd = [sys.executable, "-u", "-m", "tdbs.replay._server", "--host", host,
               "--parent", str(os.getpid())]
        if port is not None:
            cmd += ["--port", str(int(port))]
        self.process = subprocess.Popen(cmd, stdout=subprocess.PIPE,
                                        stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                                        start_new_session=True)
        atexit.register(self.close)
        self.visualizer = None
        self.url = self.zmq_url = self.port = None
        try:
            lines = self._read_urls()
            self.zmq_url, self.url = lines["zmq_url"], lines["web_url"]
            self.port = int(self.url.rsplit(":", 1)[1].split("/", 1)[0])
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL
                self.visualizer = meshcat.Visualizer(zmq_url=self.zmq_url)
            socket = self.visualizer.window.zmq_socket
            socket.setsockopt(zmq.RCVTIMEO, _REPLY_TIMEOUT_MS)
            socket.setsockopt(zmq.SNDTIMEO, _REPLY_TIMEOUT_MS)
            socket.setsockopt(zmq.LINGER, 0)
        except BaseException:
            self.close()
            raise

    def _read_urls(self) -> dict:
        """The server's ``key=value`` lines, up to ``web_url`` (raw reads: a buffered
        readline would hide the second line from select)."""
        found, buffer = {}, b""
        fd = self.process.stdout.fileno()
        selector = selectors.DefaultSelector()
        selector.register(fd, selectors.EVENT_READ)
        deadline = time.monotonic() + _START_TIMEOUT
        try:
            while "web_url" not in found:
                if b"\n" not in buffer:
                    if not selector.select(timeout=max(0.0, deadline - time.monotonic())):
                        raise ReplayError("the meshcat server did not start in "
                                          f"{_START_TIMEOUT:g} s")
                    chunk = os.read(fd, 4096)
                    if not chunk:
                        raise ReplayError("the meshcat server exited while starting",
                                          hint="run 'python -m tdbs.replay._server' to see why")
                    buffer += chunk
                    continue
                line, _, buffer = buffer.partition(b"\n")
                key, _, value = line.decode("utf-8", "replace").strip().partition("=")
                if key == "error":
                    raise ReplayError(value, hint="choose another port with --port")
                found[key] = value
        finally:
            selector.close()
            self.process.stdout.close()
        return found

    # --- use ------------------------------------------------------------------------------
    def load(self, result, robot, *, fps: float = 30.0, speed: float = 1.0,
             geometry: str = "visual", max_faces: int | None = None) -> dict:
        """Draw a run (see :func:`tdbs.replay.scene.build_scene`); replaces an earlier one."""
        import zmq

        try:
            return build_scene(self.visualizer, result, robot, fps=fps, speed=speed,
                               geometry=geometry, max_faces=max_faces)
        except zmq.Again:
            raise ReplayError("the meshcat server stopped answering") from None

    def open(self) -> LiveViewer:
        """Open the page in the default web browser."""
        webbrowser.open(self.url, new=2)
        return self

    def get_image(self):
        """A PIL image of what a connected browser shows (waits for one to connect)."""
        import zmq

        try:
            return self.visualizer.get_image()
        except zmq.Again:
            raise ReplayError("no browser showed the page in time",
                              hint=f"open {self.url}") from None

    @property
    def running(self) -> bool:
        return self.process.poll() is None

    def close(self, timeout: float = 5.0) -> None:
        """Stop the server and wait for it (killed after ``timeout`` s). Safe to call twice."""
        atexit.unregister(self.close)
        if self.visualizer is not None:
            self.visualizer.window.zmq_socket.close(linger=0)
            self.visualizer = None
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout and not self.process.stdout.closed:
            self.process.stdout.close()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "running" if self.running else "stopped"
        return f"LiveViewer({self.url!r}, {state})"
