"""The meshcat scene of a replay: one track per run, laid out side by side.

The layout is described in :mod:`ffadapt.replay`; the scene is posed live
(:meth:`ReplayScene.player`) or as a meshcat :class:`~meshcat.animation.Animation`
(:meth:`ReplayScene.animation`).
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as mtf
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation, AnimationFrameVisualizer
from pinocchio.visualize import MeshcatVisualizer

from ..analysis.runfile import Run
from ..exceptions import ConfigError, RunFileError
from .inputs import ReplayRun, auto_stride, load_visual_model

#: free space between the runs of a comparison
RUN_GAP = 0.5  # [m]
#: trace colours by run name, then :data:`_MORE_COLOURS` in turn
TRACE_COLOURS = {"adaptive": 0x3399FF, "non_adaptive": 0xFF9933}  # light on a dark sky
_MORE_COLOURS = (0xCC77FF, 0xFF66AA, 0x33DDDD, 0xDDDD33, 0xFF5555, 0xBBBBBB)
DESIRED_COLOUR = 0x33DD55
#: colour of the collision shapes of bodies that interpenetrate (contact is not modelled)
OVERLAP_COLOUR = 0xFF2222
#: the most trace segments per run (each is one meshcat object with a visibility track)
MAX_TRACE_SEGMENTS = 400
#: dark background, top and bottom of meshcat's gradient (RGB in [0, 1])
BACKGROUND = ([0.05, 0.07, 0.12], [0.20, 0.23, 0.30])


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
    overlap: _Overlap | None = None  # the red shapes of interpenetrating bodies, if any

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


class _Overlap:
    """The collision shapes of the bodies that interpenetrate in some frame of a run.

    Drawn red and shown only in the frames where their body overlaps another (the run file's
    ``clearance`` < 0 says which frames; the pairs come from :mod:`ffadapt.robot.collision`).

    Args:
        run: the run.
        urdf: its URDF.
        frames: (F,) the sample indices shown.
    """

    def __init__(self, run: Run, urdf: Path, frames: np.ndarray) -> None:
        from ..robot.collision import clearance_of
        from ..robot.model import FreeFloatingRobot

        self.clearance = clearance_of(
            FreeFloatingRobot.from_urdf(urdf, run.ee_link, base_link=run.metadata.get("base_link"))
        )
        gm = self.clearance.geometry_model
        self.data = self.clearance.robot.base_model.createData()
        self.gdata = pin.GeometryData(gm)
        links = self.clearance.links
        #: per shown frame, the links of the shapes that overlap another body
        self.overlapping: list[set[str]] = []
        for k in frames:
            hits: set[str] = set()
            if run.clearance[k] < 0:
                q = np.concatenate([run.base_pose[k], run.phi[k]])
                for a, b, _ in self.clearance.below(q, 0.0):
                    hits |= {a, b}
            self.overlapping.append(hits)
        shown = set().union(*self.overlapping)
        #: the geometry objects drawn (indices into the collision model) and their shapes
        self.objects = [i for i, link in enumerate(links) if link in shown]
        self.shapes = {i: _shape(gm.geometryObjects[i].geometry) for i in self.objects}

    def poses(self, run: Run, k: int) -> dict[int, np.ndarray]:
        """4x4 world pose of each drawn shape at sample ``k`` (layout offset excluded)."""
        q = np.concatenate([run.base_pose[k], run.phi[k]])
        model = self.clearance.robot.base_model
        pin.forwardKinematics(model, self.data, q)
        pin.updateGeometryPlacements(model, self.data, self.clearance.geometry_model, self.gdata)
        return {i: self.gdata.oMg[i].homogeneous for i in self.objects}


def _shape(geometry: Any) -> mg.Geometry | None:
    """The meshcat primitive of a coal shape (None for one it cannot draw, e.g. a mesh)."""
    name = type(geometry).__name__
    if name == "Box":
        return mg.Box((2.0 * np.asarray(geometry.halfSide)).tolist())
    if name == "Sphere":
        return mg.Sphere(float(geometry.radius))
    if name == "Cylinder":  # coal's axis is z, meshcat's (three.js's) is y
        return mg.Cylinder(2.0 * float(geometry.halfLength), float(geometry.radius))
    return None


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
    """A material drawn over the robot (the grasped target would hide the paths).

    Drawn in three.js's transparent pass, after the opaque bodies, without depth test.
    """
    return material(color=colour, transparent=True, opacity=1.0, depthTest=False)


def _line(points: np.ndarray, colour: int) -> mg.Line:
    return mg.Line(mg.PointsGeometry(points), _overlay(mg.LineBasicMaterial, colour))


#: the farthest position a replay shows [m]: the viewer holds positions in single precision
#: (1e6 m is resolved to 6 cm; 1e300 m became infinity in the page)
MAX_REPLAY_DISTANCE = 1e6


def _check_showable(r: ReplayRun) -> None:
    """Refuse a run whose positions the viewer cannot hold (beyond MAX_REPLAY_DISTANCE)."""
    for key in ("base_pose", "ee_pose", "ee_pose_des"):
        far = float(np.max(np.abs(getattr(r.run, key)[:, :3])))
        if not far <= MAX_REPLAY_DISTANCE:
            raise RunFileError(
                r.source or r.name,
                f"key {key!r} holds positions {far:.3g} m from the origin; a replay shows "
                f"positions up to {MAX_REPLAY_DISTANCE:g} m",
            )


def _distinct_times(r: ReplayRun, frames: np.ndarray) -> np.ndarray:
    """The frames whose replay times differ in single precision (the viewer's key times).

    Of frames that a float32 time cannot tell apart the first is kept (the last sample for
    the last time). A run of several samples left with one frame — its whole duration below
    the resolution, e.g. 1e-300 s — or with times beyond the float32 range is refused.
    """
    times = (r.run.t[frames] - r.run.t[0]).astype(np.float32)
    if not np.all(np.isfinite(times)):
        raise RunFileError(
            r.source or r.name,
            f"the run lasts {r.run.duration:.3g} s, beyond what the viewer's key times hold",
        )
    _, first = np.unique(times, return_index=True)  # times do not decrease
    first[-1] = len(frames) - 1  # the last time shows the last sample
    if r.run.num_samples > 1 and len(first) < 2:
        raise RunFileError(
            r.source or r.name,
            f"the run lasts {r.run.duration:.3g} s, too short to replay: the viewer's key "
            "times resolve no two of its samples",
        )
    return frames[first]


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
        """Load each run's visual model, lay the runs out and draw them at their first frame.

        Raises:
            ConfigError: a stride that is not a whole number >= 1, two runs of one name.
            RunFileError: a run that the viewer cannot show: positions beyond
                :data:`MAX_REPLAY_DISTANCE`, or a duration shorter than the viewer's
                single-precision key times resolve.
        """
        if stride is not None:
            if isinstance(stride, (bool, np.bool_)) or not isinstance(stride, (int, np.integer)):
                raise ConfigError(f"stride={stride!r} but expected an integer >= 1")
            if stride < 1:
                raise ConfigError(f"stride={stride} but expected an integer >= 1")
        if len({r.name for r in runs}) != len(runs):
            raise ConfigError(f"two runs have the same name: {[r.name for r in runs]}")
        self.vis = vis
        self.tracks: list[_Track] = []
        extra = iter(_MORE_COLOURS * (1 + len(runs) // len(_MORE_COLOURS)))
        for r in runs:
            _check_showable(r)
            model, visual = load_visual_model(r.urdf, r.run.joint_names)
            # a stride beyond the run shows its first and last samples
            k = min(int(stride or auto_stride(r.run)), max(1, r.run.num_samples - 1))
            frames = np.arange(0, r.run.num_samples, k)
            if frames[-1] != r.run.num_samples - 1:
                frames = np.append(frames, r.run.num_samples - 1)  # always end on the last sample
            frames = _distinct_times(r, frames)
            colour = TRACE_COLOURS.get(r.name) or next(extra)
            track = _Track(r.name, r.run, model, visual, frames, colour)
            if np.any(r.run.clearance[frames] < 0):  # NaN (no shapes) compares False
                track.overlap = _Overlap(r.run, r.urdf, frames)
            self.tracks.append(track)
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
            if tr.overlap is not None:
                material = mg.MeshLambertMaterial(
                    color=OVERLAP_COLOUR, transparent=True, opacity=0.55, depthTest=False
                )
                for i, shape in tr.overlap.shapes.items():
                    if shape is not None:
                        vis[f"{tr.name}/overlap/{i}/shape"].set_object(shape, material)
                        if isinstance(shape, mg.Cylinder):  # coal's z axis onto three.js's y
                            vis[f"{tr.name}/overlap/{i}/shape"].set_transform(
                                mtf.rotation_matrix(math.pi / 2, [1, 0, 0])
                            )
            tr.segments = _trace_segments(len(tr.frames))
            self._show_frame(tr, 0)
        self._set_camera()

    def _set_camera(self) -> None:
        lo, hi = self.bounds
        radius = 0.5 * float(np.linalg.norm(hi - lo))
        # meshcat's orbit controls look at the world origin (the scene is centred on it);
        # from +x, a little to +y and above; the scene's sphere fits meshcat's 75 deg
        # vertical field of view (distance r / sin(37.5 deg); r bounds the motion box loosely)
        direction = np.array([1.0, 0.15, 0.45])
        distance = 0.85 * radius / math.sin(math.radians(75.0 / 2))
        eye = distance * direction / np.linalg.norm(direction)
        # the camera's position is in meshcat's y-up "rotated" frame: (x, z, -y)
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
        )

    # ------------------------------------------------------------------ live display
    def _show_frame(self, tr: _Track, i: int, viewer: Any = None) -> None:
        """Pose robot and desired point of ``tr`` at frame ``i``.

        On ``viewer``, e.g. a frame of an animation; default the live visualizer.
        """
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
            if tr.overlap is not None:
                hits = tr.overlap.overlapping[i]
                links = tr.overlap.clearance.links
                poses = tr.overlap.poses(tr.run, k)
                for j, pose in poses.items():
                    node = tr.viz.viewer[f"{tr.name}/overlap/{j}"]
                    node.set_transform(pose)
                    visible = links[j] in hits
                    if isinstance(node, _Frame):
                        node.set_property("visible", "boolean", visible)
                    else:
                        node.set_property("visible", visible)
        finally:
            tr.viz.viewer = live

    def player(self) -> Callable[[float], None]:
        """A function ``show(time)`` that poses every run at replay time ``time`` [s].

        It also grows the traces; a time earlier than the last one shown restarts them.
        """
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
        """The meshcat animation of every frame of every run, ``speed`` times real time.

        Every clip ends at :attr:`duration` (a shorter run holds its last pose), so that
        the clips loop together; trace segments are drawn in advance and switched visible
        when the end-effector reaches their end.
        """
        if isinstance(speed, (bool, np.bool_)) or not isinstance(
            speed, (int, float, np.integer, np.floating)
        ):
            raise ConfigError(f"speed={speed!r} but expected a positive number")
        if not (speed > 0 and math.isfinite(speed)):
            raise ConfigError(f"speed={speed} but expected a positive number")
        for tr in self.tracks:  # the viewer divides key times by the speed, in float32
            with np.errstate(all="ignore"):
                key = (tr.times / float(speed)).astype(np.float32)
            if not (np.all(np.isfinite(key)) and (len(key) < 2 or np.all(np.diff(key) > 0))):
                raise ConfigError(
                    f"speed={speed:g} puts the key times of run {tr.name!r} beyond the viewer's "
                    "single precision; choose a speed nearer 1"
                )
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
