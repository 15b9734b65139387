"""The replay as one self-contained HTML file: meshcat's animation and ``static_html()``."""

from __future__ import annotations

import html
import math
import os
from collections.abc import Sequence
from pathlib import Path

from ..exceptions import ConfigError
from ..outputs import check_output_file, write_atomic
from ..validation import brief, check_flag, check_type, real
from .inputs import ReplayRun
from .scene import DESIRED_COLOUR, OVERLAP_COLOUR, ReplayScene
from .server import MeshcatServer


def _legend(runs: Sequence[ReplayRun], scene: ReplayScene) -> str:
    parts = []
    for tr in scene.tracks:
        status = "" if tr.run.complete else f" — stopped early: {tr.run.message}"
        parts.append(
            f'<span style="color:#{tr.colour:06x}">&#9632;</span> {html.escape(tr.name)} '
            f"({tr.run.duration:.1f} s{html.escape(status)})"
        )
    parts.append(f'<span style="color:#{DESIRED_COLOUR:06x}">&#9632;</span> desired path')
    if any(tr.overlap is not None for tr in scene.tracks):
        parts.append(
            f'<span style="color:#{OVERLAP_COLOUR:06x}">&#9632;</span> bodies interpenetrating '
            "(contact is not modelled)"
        )
    return " &nbsp; ".join(parts)


def write_html(
    runs: Sequence[ReplayRun],
    path: str | os.PathLike[str],
    *,
    stride: int | None = None,
    speed: float = 1.0,
    loop: bool = True,
    title: str = "ffadapt replay",
    force: bool = False,
) -> Path:
    """Write the replay as one self-contained HTML file (meshcat's ``static_html``).

    Args:
        runs: the runs (see :func:`find_runs`).
        path: the HTML file.
        stride: sample stride (default :func:`auto_stride`).
        speed: playback speed, 1 = real time (changeable in the page: ``timeScale``).
        loop: repeat forever, else play once and stop on the last frame.
        title: the page title.
        force: replace an existing file (never one of the runs' files or URDFs).

    Returns:
        The path written.

    Raises:
        ConfigError: bad stride or speed; the file exists (without ``force``), is one of
            the inputs, or cannot be written.
        URDFError: a run's URDF does not match it.
    """
    if isinstance(runs, (str, bytes)) or not all(isinstance(r, ReplayRun) for r in runs):
        raise ConfigError(f"runs: expected ReplayRuns (find_runs), got {brief(runs)}")
    if not runs:
        raise ConfigError("runs: no run to replay")
    check_type(title, str, "title")
    check_flag(loop, "loop")
    check_flag(force, "force")
    speed = real(speed, "speed")  # a plain float: the page's data holds no numpy scalars
    inputs = [r.urdf for r in runs] + [r.source for r in runs if r.source is not None]
    path = check_output_file(path, inputs=inputs, force=force, what="HTML file")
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
    write_atomic(path, page)  # OutputError (one line) on a full disk, a FIFO in its place
    return path
