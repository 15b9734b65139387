"""``ffadapt replay RUN [--html FILE] [--speed X] [--no-loop] [--stride K] [--port N]``.

``RUN`` is a run directory (``runs/practical/adaptive``), a comparison directory holding
several (``runs/practical``: shown side by side) or a run file (``trajectory.npz``, with
``--urdf`` when no ``robot.urdf`` sits beside it or in its parent folder).
"""

from __future__ import annotations

import argparse

from ..outputs import check_output_file
from ..replay import inputs as defaults  # meshcat is imported by the command, not the parser


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``replay`` subparser to ``sub``, with :func:`run` as its ``func``."""
    p = sub.add_parser(
        "replay",
        help="replay runs in meshcat (browser), or write them as one self-contained HTML file",
        description=(
            "Replay runs in meshcat: the base, the arm and the grasped target as simulated, "
            "the desired end-effector path (green) and the actual one traced in the run's "
            "colour. Live: a server on 127.0.0.1 that plays the run at --speed times real "
            "time until Ctrl-C. --html: one HTML file that opens from disk with no server "
            "or network, with meshcat's animation controls (Open Controls > Animations)."
        ),
    )
    p.add_argument(
        "run",
        metavar="RUN",
        help="run directory, comparison directory (its runs side by side) or trajectory.npz",
    )
    p.add_argument(
        "--urdf",
        default=None,
        metavar="FILE",
        help=f"the robot's URDF (default: {defaults.URDF_FILE_NAME} beside the run or in its "
        "parent folder)",
    )
    p.add_argument(
        "--html",
        default=None,
        metavar="FILE",
        help="write a self-contained HTML animation to FILE instead of serving",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help="playback speed (default: 1, real time)",
    )
    p.add_argument("--no-loop", action="store_true", help="play once and stop on the last frame")
    p.add_argument(
        "--stride",
        type=int,
        default=None,
        metavar="K",
        help=f"show every K-th sample (default: about {defaults.DEFAULT_FPS:g} frames per "
        "second of run time)",
    )
    p.add_argument(
        "--port",
        type=int,
        default=None,
        metavar="N",
        help=f"port of the live server on 127.0.0.1 (default: the first free one from "
        f"{defaults.DEFAULT_PORT})",
    )
    p.add_argument(
        "--force", action="store_true", help="replace an existing --html file (never a run's)"
    )
    p.add_argument("--open", action="store_true", help="open the live replay in the web browser")
    p.add_argument(
        "--no-wait",
        action="store_true",
        help="start playing at once instead of when the first browser connects",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the ``--html`` file, or serve the replay live until Ctrl-C; returns the exit code 0.

    Runs that stopped early are noted first; an ``--html`` path that is an input or someone
    else's file is refused before anything is rendered.
    """
    from .. import replay

    runs = replay.find_runs(args.run, args.urdf)
    if args.html is not None:  # before any rendering: an input or someone's file is refused
        inputs = [r.urdf for r in runs] + [r.source for r in runs if r.source is not None]
        check_output_file(args.html, inputs=inputs, force=args.force, what="--html file")
    for r in runs:
        if not r.run.complete:
            print(f"note: run {r.name!r} stopped early at t = {r.run.t[-1]:.3f} s: {r.run.message}")
    if args.html is not None:
        path = replay.write_html(
            runs,
            args.html,
            stride=args.stride,
            speed=args.speed,
            loop=not args.no_loop,
            title=f"ffadapt replay: {args.run}",
            force=args.force,
        )
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
        return 0
    replay.serve(
        runs,
        port=args.port,
        stride=args.stride,
        speed=args.speed,
        loop=not args.no_loop,
        open_browser=args.open,
        wait_for_browser=not args.no_wait,
        out=lambda line: print(line, flush=True),
    )
    return 0
