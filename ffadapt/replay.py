"""Replay of run files in meshcat: live in the browser, or as one self-contained HTML file.

The scene is built from the run's URDF (primitive visual shapes) with Pinocchio's
:class:`~pinocchio.visualize.MeshcatVisualizer`; every sample is posed from the run's
``base_pose`` and ``phi`` (URDF order and sign). Per run the scene shows the robot (base,
arm, grasped target), the desired end-effector path as a green line with a green ball on
the current desired point, and the path the end-effector actually took, traced as it goes
in the run's colour, with a ball of that colour on the end-effector. Paths and balls are
drawn over the bodies (no depth test): the grasped target would hide them.

Layout of a comparison (several runs): each run has its own meshcat folder
(``/meshcat/<run name>``, toggled by the visibility boxes of meshcat's scene controls).
Every run after the first is shifted along world +y by the width of the runs before it
plus :data:`RUN_GAP`, so that from the default camera (looking from +x) the runs stand
side by side, the first on the left. Traces have one colour per run
(:data:`TRACE_COLOURS`). meshcat's camera orbits its world origin, so the whole scene is
shifted to put the centre of its bounding box there (:attr:`ReplayScene.shift`).

Two outputs:

* :func:`write_html`: meshcat's :class:`~meshcat.animation.Animation` of the strided
  samples and meshcat's ``static_html()``: one file with meshcat's viewer script
  embedded, no server and no network needed, scrubbable on meshcat's animation controls.
* :func:`serve`: meshcat's websocket bridge bound to 127.0.0.1 only, in a background
  thread; the samples are played from Python at ``speed`` times real time, looping, until
  Ctrl-C.

Both start meshcat's ZMQ/websocket bridge in this process; neither needs a display.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import html
import io
import math
import os
import threading
import time
import warnings
import webbrowser
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as mtf
import numpy as np
import pinocchio as pin
import tornado.httpserver
import tornado.netutil
import tornado.web
import zmq
from meshcat.animation import Animation, AnimationFrameVisualizer
from meshcat.servers import zmqserver
from pinocchio.visualize import MeshcatVisualizer

from .exceptions import ConfigError, RunFileError, URDFError
from .runfile import RUN_FILE_NAME, Run, load_run

#: the URDF a run directory holds (written by ``ffadapt simulate``)
URDF_FILE_NAME = "robot.urdf"
#: sub-directories of a comparison, shown in this order (others follow, sorted)
COMPARISON_ORDER = ("adaptive", "non_adaptive")
#: frames per second of replayed time chosen by the automatic stride
DEFAULT_FPS = 30.0  # [1/s]
#: free space between the runs of a comparison
RUN_GAP = 0.5  # [m]
#: the only interface the live server listens on
LOCALHOST = "127.0.0.1"
#: first port tried for the live server when none is given, and how many after it
DEFAULT_PORT, PORT_ATTEMPTS = 7000, 100
#: trace colours by run name, then :data:`_MORE_COLOURS` in turn
TRACE_COLOURS = {"adaptive": 0x3399FF, "non_adaptive": 0xFF9933}  # light on a dark sky
_MORE_COLOURS = (0xCC77FF, 0xFF66AA, 0x33DDDD, 0xDDDD33, 0xFF5555, 0xBBBBBB)
DESIRED_COLOUR = 0x33DD55
#: the most trace segments per run (each is one meshcat object with a visibility track)
MAX_TRACE_SEGMENTS = 400
#: dark background, top and bottom of meshcat's gradient (RGB in [0, 1])
BACKGROUND = ([0.05, 0.07, 0.12], [0.20, 0.23, 0.30])


# ---------------------------------------------------------------------- inputs
@dataclass
class ReplayRun:
    """A run to replay: its name in the scene, its data and the URDF it was simulated with."""

    name: str
    run: Run
    urdf: Path


def find_runs(
    path: str | os.PathLike[str], urdf: str | os.PathLike[str] | None = None
) -> list[ReplayRun]:
    """The runs under ``path``, with their URDF.

    ``path`` may be a run file, a run directory (holding ``trajectory.npz``), or a
    comparison directory whose sub-directories are run directories. The URDF is ``urdf`` if
    given, else ``robot.urdf`` in the run directory or in its parent.

    Raises:
        RunFileError: ``path`` does not exist, holds no run, or a run file is invalid.
        URDFError: no URDF found.
    """
    path = Path(path)
    if not path.exists():
        raise RunFileError(path, "no such file or directory")
    if path.is_file():
        files = [path]
    elif (path / RUN_FILE_NAME).is_file():
        files = [path / RUN_FILE_NAME]
    else:
        subs = [p for p in path.iterdir() if (p / RUN_FILE_NAME).is_file()]
        rank = {name: i for i, name in enumerate(COMPARISON_ORDER)}
        subs.sort(key=lambda p: (rank.get(p.name, len(rank)), p.name))
        files = [p / RUN_FILE_NAME for p in subs]
        if not files:
            raise RunFileError(
                path, f"no {RUN_FILE_NAME} in it or in its sub-directories (not a run directory)"
            )
    runs = []
    for f in files:
        name = f.parent.resolve().name if f.name == RUN_FILE_NAME else f.stem
        runs.append(ReplayRun(name, load_run(f), _find_urdf(f, urdf)))
    return runs


def _find_urdf(run_file: Path, urdf: str | os.PathLike[str] | None) -> Path:
    if urdf is not None:
        p = Path(urdf)
        if not p.is_file():
            raise URDFError(p, "no such file")
        return p
    for folder in (run_file.parent, run_file.parent.parent):
        if (folder / URDF_FILE_NAME).is_file():
            return folder / URDF_FILE_NAME
    raise URDFError(
        run_file.parent, f"no {URDF_FILE_NAME} here or in the parent folder; pass --urdf"
    )


def load_visual_model(
    urdf: Path, joint_names: Sequence[str]
) -> tuple[pin.Model, pin.GeometryModel]:
    """Free-flyer model rooted at the URDF's root link and its visual geometry.

    Raises:
        URDFError: the URDF cannot be parsed, or its joints are not ``joint_names``.
    """
    try:
        xml = urdf.read_text()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
            visual = pin.buildGeomFromUrdfString(model, xml, pin.GeometryType.VISUAL)
    except (OSError, ValueError, RuntimeError) as e:
        raise URDFError(urdf, f"cannot build the Pinocchio model: {e}") from e
    names = list(model.names)[2:]  # universe, free flyer, then the joints in URDF order
    if names != list(joint_names) or model.nq != 7 + len(names):
        raise URDFError(
            urdf, f"joints {names} do not match the run's joint_names {list(joint_names)}"
        )
    return model, visual


def auto_stride(run: Run, fps: float = DEFAULT_FPS) -> int:
    """Stride giving about ``fps`` frames per second of run time (at least 1)."""
    if run.num_samples < 2:
        return 1
    dt = float(np.median(np.diff(run.t)))
    return max(1, round(1.0 / (fps * dt)))


# ---------------------------------------------------------------------- one robot
@dataclass
class _Track:
    """One run in the scene: the strided samples and the meshcat nodes that show them."""

    name: str
    run: Run
    model: pin.Model
    visual: pin.GeometryModel
    frames: np.ndarray  # (F,) sample indices shown
    colour: int
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [m], world
    viz: MeshcatVisualizer | None = None
    segments: list[tuple[int, int]] = field(default_factory=list)  # frame ranges of the trace

    @property
    def times(self) -> np.ndarray:
        """(F,) replay time of each frame [s], from the run's first sample."""
        return self.run.t[self.frames] - self.run.t[0]

    def q(self, i: int) -> np.ndarray:
        """Base-rooted configuration of frame ``i``: base pose and φ in URDF order."""
        k = self.frames[i]
        return np.concatenate([self.run.base_pose[k], self.run.phi[k]])

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box (lower, upper corner) of everything drawn, before the offset [m]."""
        data, gdata = self.model.createData(), pin.GeometryData(self.visual)
        objects = self.visual.geometryObjects
        for obj in objects:
            obj.geometry.computeLocalAABB()
        # each body in a sphere about its box's centre
        r = np.array([obj.geometry.aabb_radius for obj in objects])
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        step = max(1, len(self.frames) // 200)  # a few hundred poses bound the motion well
        for i in range(0, len(self.frames), step):
            pin.framesForwardKinematics(self.model, data, self.q(i))
            pin.updateGeometryPlacements(self.model, data, self.visual, gdata)
            c = np.array(
                [M.act(o.geometry.aabb_center) for M, o in zip(gdata.oMg, objects, strict=True)]
            )
            lo = np.minimum(lo, (c - r[:, None]).min(axis=0))
            hi = np.maximum(hi, (c + r[:, None]).max(axis=0))
        paths = np.vstack([self.run.ee_pose_des[:, :3], self.run.ee_pose[:, :3]])
        return np.minimum(lo, paths.min(axis=0)), np.maximum(hi, paths.max(axis=0))

    def ee_points(self, key: str) -> np.ndarray:
        """(3, F) end-effector positions of the shown frames (``ee_pose`` or ``ee_pose_des``)."""
        return np.ascontiguousarray(getattr(self.run, key)[self.frames, :3].T, dtype=np.float32)


class _Frame(AnimationFrameVisualizer):
    """One key time of a meshcat :class:`Animation`, as a stand-in for a visualizer.

    As meshcat's ``AnimationFrameVisualizer`` but with the rotation -> quaternion
    conversion done by Pinocchio: meshcat's goes through an eigendecomposition, which was
    half the time of writing a 60 s replay.
    """

    __slots__ = ()

    def __getitem__(self, path: str) -> _Frame:
        return _Frame(self.animation, self.path.append(path), self.current_frame)

    def set_transform(self, matrix: np.ndarray) -> None:
        R = matrix[:3, :3] / np.linalg.norm(matrix[:3, :3], axis=0)  # drop a mesh scale
        clip = self.get_clip()
        clip.set_property(self.current_frame, "position", "vector3", matrix[:3, 3].tolist())
        clip.set_property(
            self.current_frame, "quaternion", "quaternion", pin.Quaternion(R).coeffs().tolist()
        )


def _trace_segments(num_frames: int) -> list[tuple[int, int]]:
    """Frame ranges [start, end] (shared end points) of at most MAX_TRACE_SEGMENTS pieces."""
    if num_frames < 2:
        return []
    per = max(1, math.ceil((num_frames - 1) / MAX_TRACE_SEGMENTS))
    return [(a, min(a + per, num_frames - 1)) for a in range(0, num_frames - 1, per)]


def _overlay(material: type[mg.GenericMaterial], colour: int) -> mg.GenericMaterial:
    """A material drawn over the robot (the grasped target would hide the paths): in
    three.js's transparent pass, after the opaque bodies, without depth test."""
    return material(color=colour, transparent=True, opacity=1.0, depthTest=False)


def _line(points: np.ndarray, colour: int) -> mg.Line:
    return mg.Line(mg.PointsGeometry(points), _overlay(mg.LineBasicMaterial, colour))


# ---------------------------------------------------------------------- the scene
class ReplayScene:
    """The meshcat scene of one or more runs: robots, desired paths, traces and camera.

    Args:
        vis: a meshcat visualizer (connected to a server).
        runs: the runs, laid out side by side (see the module docstring).
        stride: show every ``stride``-th sample (and the last); default
            :func:`auto_stride` per run.
    """

    def __init__(
        self, vis: meshcat.Visualizer, runs: Sequence[ReplayRun], stride: int | None = None
    ):
        if stride is not None and stride < 1:
            raise ConfigError(f"stride={stride} but expected an integer >= 1")
        if len({r.name for r in runs}) != len(runs):
            raise ConfigError(f"two runs have the same name: {[r.name for r in runs]}")
        self.vis = vis
        self.tracks: list[_Track] = []
        extra = iter(_MORE_COLOURS * (1 + len(runs) // len(_MORE_COLOURS)))
        for r in runs:
            model, visual = load_visual_model(r.urdf, r.run.joint_names)
            k = stride or auto_stride(r.run)
            frames = np.arange(0, r.run.num_samples, k)
            if frames[-1] != r.run.num_samples - 1:
                frames = np.append(frames, r.run.num_samples - 1)  # always end on the last sample
            colour = TRACE_COLOURS.get(r.name) or next(extra)
            self.tracks.append(_Track(r.name, r.run, model, visual, frames, colour))
        #: replay length: the longest run [s]
        self.duration = max(float(tr.times[-1]) for tr in self.tracks)
        self._layout()
        self._build()

    # ------------------------------------------------------------------ construction
    def _layout(self) -> None:
        y_edge = None
        lo_all, hi_all = np.full(3, np.inf), np.full(3, -np.inf)
        for tr in self.tracks:
            lo, hi = tr.extent()
            if y_edge is not None:
                tr.offset = np.array([0.0, y_edge + RUN_GAP - lo[1], 0.0])
            lo, hi = lo + tr.offset, hi + tr.offset
            y_edge = hi[1]
            lo_all, hi_all = np.minimum(lo_all, lo), np.maximum(hi_all, hi)
        #: the scene's box in the layout's frame (first run at the origin) [m]
        self.bounds = (lo_all, hi_all)
        #: where the layout's frame sits in meshcat's world: the box's centre at the origin
        self.shift = -0.5 * (lo_all + hi_all)

    def _build(self) -> None:
        vis = self.vis
        vis["/Grid"].set_property("visible", False)  # no floor in orbit
        vis["/Axes"].set_property("visible", False)  # the world origin is the scene's centre
        vis["/Background"].set_property("top_color", BACKGROUND[0])
        vis["/Background"].set_property("bottom_color", BACKGROUND[1])
        for tr in self.tracks:
            vis[tr.name].set_transform(mtf.translation_matrix(tr.offset + self.shift))
            tr.viz = MeshcatVisualizer(tr.model, None, tr.visual)
            with contextlib.redirect_stdout(io.StringIO()):
                tr.viz.initViewer(viewer=vis)
            tr.viz.loadViewerModel(rootNodeName=f"{tr.name}/robot")
            vis[f"{tr.name}/desired/path"].set_object(
                _line(tr.ee_points("ee_pose_des"), DESIRED_COLOUR)
            )
            vis[f"{tr.name}/desired/point"].set_object(
                mg.Sphere(0.025), _overlay(mg.MeshBasicMaterial, DESIRED_COLOUR)
            )
            vis[f"{tr.name}/ee_point"].set_object(
                mg.Sphere(0.025), _overlay(mg.MeshBasicMaterial, tr.colour)
            )
            tr.segments = _trace_segments(len(tr.frames))
            self._show_frame(tr, 0)
        self._set_camera()

    def _set_camera(self) -> None:
        lo, hi = self.bounds
        radius = 0.5 * float(np.linalg.norm(hi - lo))
        # meshcat's orbit controls look at the world origin (the scene is centred on it);
        # from +x, a little to +y and above, with meshcat's 75 deg vertical field of view
        direction = np.array([1.0, 0.15, 0.45])
        eye = 0.9 * radius * direction / np.linalg.norm(direction)
        # the camera's position is in meshcat's y-up "rotated" frame: (x, z, -y)
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
        )

    # ------------------------------------------------------------------ live display
    def _show_frame(self, tr: _Track, i: int, viewer: Any = None) -> None:
        """Pose robot and desired point of ``tr`` at frame ``i`` (on ``viewer``, e.g. a frame
        of an animation; default the live visualizer)."""
        assert tr.viz is not None
        live = tr.viz.viewer
        if viewer is not None:
            tr.viz.viewer = viewer
        try:
            tr.viz.display(tr.q(i))
            k = tr.frames[i]
            for node, key in (("desired/point", "ee_pose_des"), ("ee_point", "ee_pose")):
                where = getattr(tr.run, key)[k, :3]
                tr.viz.viewer[f"{tr.name}/{node}"].set_transform(mtf.translation_matrix(where))
        finally:
            tr.viz.viewer = live

    def player(self) -> Callable[[float], None]:
        """A function ``show(time)`` that poses every run at replay time ``time`` [s] and
        grows the traces; a time earlier than the last one shown restarts the traces."""
        shown = [-1] * len(self.tracks)
        drawn = [0] * len(self.tracks)  # number of trace segments drawn

        def show(when: float) -> None:
            for j, tr in enumerate(self.tracks):
                i = int(np.searchsorted(tr.times, when, side="right")) - 1
                i = min(max(i, 0), len(tr.frames) - 1)
                if i < shown[j]:  # looped: start the trace again
                    self.vis[f"{tr.name}/trace"].delete()
                    drawn[j] = 0
                if i != shown[j]:
                    self._show_frame(tr, i)
                    shown[j] = i
                points = None
                while drawn[j] < len(tr.segments) and tr.segments[drawn[j]][1] <= i:
                    a, b = tr.segments[drawn[j]]
                    points = tr.ee_points("ee_pose") if points is None else points
                    self.vis[f"{tr.name}/trace/{drawn[j]:04d}"].set_object(
                        _line(points[:, a : b + 1], tr.colour)
                    )
                    drawn[j] += 1

        return show

    # ------------------------------------------------------------------ animation
    def animation(self, speed: float = 1.0) -> Animation:
        """meshcat animation of every frame of every run, ``speed`` times real time.

        Every clip ends at :attr:`duration` (a shorter run holds its last pose), so that
        the clips loop together; trace segments are drawn in advance and switched visible
        when the end-effector reaches their end.
        """
        if not (speed > 0 and math.isfinite(speed)):
            raise ConfigError(f"speed={speed} but expected a positive number")
        # key times are run seconds; meshcat divides them by the clip's fps
        anim = Animation(default_framerate=speed)
        end = self.duration
        for tr in self.tracks:
            times = tr.times
            for i, when in enumerate(times):
                self._show_frame(tr, i, _Frame(anim, self.vis.path, float(when)))
            if times[-1] < end:
                self._show_frame(tr, len(times) - 1, _Frame(anim, self.vis.path, end))
            points = tr.ee_points("ee_pose")
            for s, (a, b) in enumerate(tr.segments):
                path = f"{tr.name}/trace/{s:04d}"
                self.vis[path].set_object(_line(points[:, a : b + 1], tr.colour))
                for when, visible in ((0.0, False), (float(times[b]), True), (end, True)):
                    anim.at_frame(self.vis, when)[path].set_property("visible", "boolean", visible)
        return anim


# ---------------------------------------------------------------------- meshcat server
class _QuietWebSocketHandler(zmqserver.WebSocketHandler):
    """meshcat's handler without its "opened:/closed:" lines on stderr."""

    def open(self) -> None:
        self.bridge.websocket_pool.add(self)
        self.bridge.send_scene(self)

    def on_close(self) -> None:
        self.bridge.websocket_pool.discard(self)


def _bind_local(port: int) -> list[Any]:
    """Listening sockets on 127.0.0.1: ``port``; 0 any free port; -1 the first free port
    from :data:`DEFAULT_PORT` (then any). Raises OSError when ``port`` is taken."""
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
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def url(self) -> str:
        """The viewer's URL, ``http://127.0.0.1:PORT/static/``."""
        assert self._bridge is not None, "server not started"
        return self._bridge.web_url

    @property
    def port(self) -> int:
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


# ---------------------------------------------------------------------- outputs
def _legend(runs: Sequence[ReplayRun], scene: ReplayScene) -> str:
    parts = []
    for tr in scene.tracks:
        status = "" if tr.run.complete else f" — stopped early: {tr.run.message}"
        parts.append(
            f'<span style="color:#{tr.colour:06x}">&#9632;</span> {html.escape(tr.name)} '
            f"({tr.run.duration:.1f} s{html.escape(status)})"
        )
    parts.append(f'<span style="color:#{DESIRED_COLOUR:06x}">&#9632;</span> desired path')
    return " &nbsp; ".join(parts)


def write_html(
    runs: Sequence[ReplayRun],
    path: str | os.PathLike[str],
    *,
    stride: int | None = None,
    speed: float = 1.0,
    loop: bool = True,
    title: str = "ffadapt replay",
) -> Path:
    """Write the replay as one self-contained HTML file (meshcat's ``static_html``).

    Args:
        runs: the runs (see :func:`find_runs`).
        path: the HTML file.
        stride: sample stride (default :func:`auto_stride`).
        speed: playback speed, 1 = real time (changeable in the page: ``timeScale``).
        loop: repeat forever, else play once and stop on the last frame.
        title: the page title.

    Returns:
        The path written.

    Raises:
        ConfigError: bad stride or speed, or the file cannot be written.
        URDFError: a run's URDF does not match it.
    """
    path = Path(path)
    with MeshcatServer(port=0) as server:  # no browser connects: any port will do
        vis = server.visualizer()
        scene = ReplayScene(vis, runs, stride)
        anim = scene.animation(speed)
        # Infinity: three.js's own default for LoopRepeat
        vis.set_animation(anim, play=True, repetitions=math.inf if loop else 1)
        page = vis.static_html()
    legend = (
        '<div style="position:fixed;left:10px;bottom:10px;padding:4px 8px;font:13px sans-serif;'
        'color:#ddd;background:rgba(0,0,0,0.45);border-radius:4px;pointer-events:none">'
        f"{html.escape(title)}: {_legend(runs, scene)}</div>"
    )
    page = page.replace("<title>MeshCat</title>", f"<title>{html.escape(title)}</title>", 1)
    page = page.replace("</body>", legend + "\n</body>", 1)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(page, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise ConfigError(f"cannot write {path}: {e.strerror or e}") from e
    return path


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
