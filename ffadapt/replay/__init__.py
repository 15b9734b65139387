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

Modules: :mod:`~ffadapt.replay.inputs` (finding runs and their URDF),
:mod:`~ffadapt.replay.scene` (:class:`ReplayScene`), :mod:`~ffadapt.replay.server` (the live
server, :func:`serve`) and :mod:`~ffadapt.replay.html` (:func:`write_html`); the names below
are re-exported here.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: where each public name lives: the package imports meshcat (``scene``, ``server``, ``html``)
#: only when one of their names is first used, so that ``ffadapt.replay.inputs`` (and the
#: CLI's parser, which reads its defaults) stays light
_HOMES = {
    "write_html": "html",
    **dict.fromkeys(
        (
            "COMPARISON_ORDER", "DEFAULT_FPS", "DEFAULT_PORT", "LOCALHOST", "PORT_ATTEMPTS",
            "URDF_FILE_NAME", "ReplayRun", "auto_stride", "find_runs", "load_visual_model",
        ),
        "inputs",
    ),
    **dict.fromkeys(
        (
            "BACKGROUND", "DESIRED_COLOUR", "MAX_TRACE_SEGMENTS", "RUN_GAP", "TRACE_COLOURS",
            "ReplayScene", "_trace_segments",
        ),
        "scene",
    ),
    **dict.fromkeys(("MeshcatServer", "serve"), "server"),
}  # fmt: skip

if TYPE_CHECKING:
    from .html import write_html
    from .inputs import (
        COMPARISON_ORDER,
        DEFAULT_FPS,
        DEFAULT_PORT,
        LOCALHOST,
        PORT_ATTEMPTS,
        URDF_FILE_NAME,
        ReplayRun,
        auto_stride,
        find_runs,
        load_visual_model,
    )
    from .scene import (
        BACKGROUND,
        DESIRED_COLOUR,
        MAX_TRACE_SEGMENTS,
        RUN_GAP,
        TRACE_COLOURS,
        ReplayScene,
    )
    from .scene import _trace_segments as _trace_segments
    from .server import MeshcatServer, serve


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{home}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))


__all__ = [
    "BACKGROUND",
    "COMPARISON_ORDER",
    "DEFAULT_FPS",
    "DEFAULT_PORT",
    "DESIRED_COLOUR",
    "LOCALHOST",
    "MAX_TRACE_SEGMENTS",
    "PORT_ATTEMPTS",
    "RUN_GAP",
    "TRACE_COLOURS",
    "URDF_FILE_NAME",
    "MeshcatServer",
    "ReplayRun",
    "ReplayScene",
    "auto_stride",
    "find_runs",
    "load_visual_model",
    "serve",
    "write_html",
]
