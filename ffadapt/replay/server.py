"""The live replay: meshcat's ZMQ/websocket server bound to 127.0.0.1 only, and :func:`serve`.

meshcat's own server serves the web page on every interface and scans ports from 6000 for
ZMQ; the subclasses here put both on 127.0.0.1 (the web sockets bound before the server
starts, ZMQ on an ephemeral port).
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import io
import math
import threading
import time
import webbrowser
from collections.abc import Callable, Sequence
from typing import Any

import meshcat
import tornado.httpserver
import tornado.netutil
import tornado.web
import zmq
from meshcat.servers import zmqserver

from ..exceptions import ConfigError
from .inputs import DEFAULT_PORT, LOCALHOST, PORT_ATTEMPTS, ReplayRun
from .scene import ReplayScene


class _QuietWebSocketHandler(zmqserver.WebSocketHandler):
    """meshcat's handler without its "opened:/closed:" lines on stderr."""

    def open(self) -> None:
        self.bridge.websocket_pool.add(self)
        self.bridge.send_scene(self)

    def on_close(self) -> None:
        self.bridge.websocket_pool.discard(self)


def _bind_local(port: int) -> list[Any]:
    """Listening sockets on 127.0.0.1 at ``port``.

    ``port`` 0: any free port; -1: the first free port from :data:`DEFAULT_PORT` (then any).

    Raises:
        OSError: ``port`` is taken.
    """
    if port >= 0:
        return tornado.netutil.bind_sockets(port, address=LOCALHOST)
    for p in range(DEFAULT_PORT, DEFAULT_PORT + PORT_ATTEMPTS):
        with contextlib.suppress(OSError):
            return tornado.netutil.bind_sockets(p, address=LOCALHOST)
    return tornado.netutil.bind_sockets(0, address=LOCALHOST)


class _LocalApplication(tornado.web.Application):
    """meshcat's web application, serving on sockets bound beforehand to 127.0.0.1.

    ``tornado.web.Application.listen(port)`` binds every interface, and meshcat's ``host``
    argument only names the URL it prints.
    """

    sockets: list[Any]
    server: tornado.httpserver.HTTPServer | None = None

    def listen(self, port: int, address: str | None = None, **kwargs: Any) -> Any:
        self.server = tornado.httpserver.HTTPServer(self, **kwargs)
        self.server.add_sockets(self.sockets)
        return self.server


class _LocalBridge(zmqserver.ZMQWebSocketBridge):
    """meshcat's ZMQ/websocket bridge with both sockets on 127.0.0.1."""

    def __init__(self, port: int) -> None:
        # the web port first: when it is taken, nothing else has been opened
        self._sockets = _bind_local(port)
        port = self._sockets[0].getsockname()[1]
        # ZMQ on an ephemeral loopback port: no scan of meshcat's 6000+ range
        super().__init__(zmq_url=f"tcp://{LOCALHOST}:*", host=LOCALHOST, port=port)
        self.zmq_url = self.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)

    def make_app(self) -> _LocalApplication:
        app = _LocalApplication(
            [
                (
                    r"/static/(.*)",
                    zmqserver.StaticFileHandlerNoCache,
                    {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML},
                ),
                (r"/", _QuietWebSocketHandler, {"bridge": self}),
            ]
        )
        app.sockets = self._sockets
        return app


class MeshcatServer:
    """meshcat's server, bound to 127.0.0.1, on an event loop in a background thread.

    Use as a context manager; :meth:`visualizer` gives a connected ``meshcat.Visualizer``.

    Args:
        port: web port; ``None`` for the first free one from :data:`DEFAULT_PORT`, 0 for
            any free port.

    Raises:
        ConfigError: ``port`` is in use (or cannot be bound).
    """

    def __init__(self, port: int | None = None) -> None:
        """Check ``port``; the server starts on :meth:`start` (or entering the context)."""
        if port is not None and not 0 <= port <= 65535:
            raise ConfigError(f"port={port} but expected 0..65535 (0: any free port)")
        self._port = port
        self._bridge: _LocalBridge | None = None
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="meshcat-server", daemon=True)
        self._visualizers: list[meshcat.Visualizer] = []

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        try:
            self._bridge = _LocalBridge(-1 if self._port is None else self._port)
        except BaseException as e:  # reported to the starting thread
            self._error = e
            self._ready.set()
            loop.close()
            return
        self._ready.set()
        try:
            self._bridge.ioloop.start()
        finally:
            app = self._bridge.app
            if app.server is not None:
                app.server.stop()
            for ws in list(self._bridge.websocket_pool):
                ws.close()
            self._bridge.zmq_stream.close()
            loop.run_until_complete(asyncio.sleep(0))  # let the closes run
            loop.close()

    def start(self) -> MeshcatServer:
        """Bind the port and serve from the background thread; returns the server itself.

        Raises:
            ConfigError: the port is in use or cannot be bound.
        """
        self._thread.start()
        self._ready.wait()
        if self._error is not None:
            e = self._error
            self._thread.join()
            if isinstance(e, OSError):
                where = f"port {self._port} on {LOCALHOST}" if self._port else "a local port"
                problem = (
                    "is already in use" if e.errno == errno.EADDRINUSE else f"cannot be bound ({e})"
                )
                raise ConfigError(f"{where} {problem}") from e
            raise e
        return self

    def stop(self) -> None:
        """Stop the server and close its sockets (idempotent)."""
        for v in self._visualizers:
            v.window.zmq_socket.close(linger=0)
        self._visualizers.clear()
        if self._bridge is not None and self._thread.is_alive():
            self._bridge.ioloop.add_callback(self._bridge.ioloop.stop)
            self._thread.join(timeout=5)

    def __enter__(self) -> MeshcatServer:
        """Start the server (:meth:`start`)."""
        return self.start()

    def __exit__(self, *exc: object) -> None:
        """Stop the server (:meth:`stop`), whether or not the block raised."""
        self.stop()

    @property
    def url(self) -> str:
        """The viewer's URL, ``http://127.0.0.1:PORT/static/``."""
        assert self._bridge is not None, "server not started"
        return self._bridge.web_url

    @property
    def port(self) -> int:
        """The web port the server is bound to (the one chosen if asked for any free port)."""
        assert self._bridge is not None, "server not started"
        return self._bridge.fileserver_port

    @property
    def connections(self) -> int:
        """Number of browsers connected."""
        return 0 if self._bridge is None else len(self._bridge.websocket_pool)

    def visualizer(self) -> meshcat.Visualizer:
        """A meshcat visualizer connected to this server (meshcat's URL line silenced)."""
        assert self._bridge is not None, "server not started"
        with contextlib.redirect_stdout(io.StringIO()):
            vis = meshcat.Visualizer(zmq_url=self._bridge.zmq_url)
        self._visualizers.append(vis)
        return vis


def serve(
    runs: Sequence[ReplayRun],
    *,
    port: int | None = None,
    stride: int | None = None,
    speed: float = 1.0,
    loop: bool = True,
    open_browser: bool = False,
    wait_for_browser: bool = True,
    out: Callable[[str], None] = print,
    stop: threading.Event | None = None,
) -> None:
    """Serve the replay on 127.0.0.1 and play it from Python until Ctrl-C (or ``stop``).

    Playback starts when the first browser connects (unless ``wait_for_browser`` is False)
    and runs at ``speed`` times real time, skipping frames rather than falling behind.
    Without ``loop`` the last frame stays on screen until Ctrl-C.

    Raises:
        ConfigError: bad stride, speed or port, or the port is in use.
        URDFError: a run's URDF does not match it.
    """
    if not (speed > 0 and math.isfinite(speed)):
        raise ConfigError(f"speed={speed} but expected a positive number")
    stop = stop or threading.Event()
    with MeshcatServer(port) as server:
        scene = ReplayScene(server.visualizer(), runs, stride)
        show = scene.player()
        out(f"meshcat replay of {', '.join(tr.name for tr in scene.tracks)} at {server.url}")
        for tr in scene.tracks:
            status = "complete" if tr.run.complete else f"stopped early: {tr.run.message}"
            out(
                f"  {tr.name}: {tr.run.duration:.2f} s, {len(tr.frames)} frames, shifted "
                f"{tr.offset[1]:+.2f} m in y, trace #{tr.colour:06x} ({status})"
            )
        out("Ctrl-C to stop")
        if open_browser:
            webbrowser.open(server.url, new=2)
        try:
            while wait_for_browser and server.connections == 0 and not stop.is_set():
                stop.wait(0.1)
            tick = 1.0 / 60.0  # [s] wall clock: no display refreshes faster
            while not stop.is_set():
                start = time.perf_counter()
                while not stop.is_set():
                    when = (time.perf_counter() - start) * speed
                    show(min(when, scene.duration))
                    if when >= scene.duration:
                        break
                    stop.wait(tick)
                if not loop or scene.duration == 0:  # a single sample does not loop
                    stop.wait()
        except KeyboardInterrupt:
            out("stopped")
