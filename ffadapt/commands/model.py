"""``ffadapt model [URDF] [--ee LINK]``: print a model summary."""

from __future__ import annotations

import argparse
import warnings

from .. import paper
from ..exceptions import ConfigError
from ..model import FreeFloatingRobot


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``model`` subparser to ``sub``, with :func:`run` as its ``func``."""
    p = sub.add_parser("model", help="print the model summary of a chaser URDF")
    p.add_argument(
        "urdf",
        nargs="?",
        default=None,
        help="URDF file (default: the paper's chaser, ffadapt/models/chaser.urdf)",
    )
    p.add_argument(
        "--ee", default=None, metavar="LINK", help=f"end-effector link (default: {paper.EE_LINK!r})"
    )
    p.add_argument(
        "--target",
        default=None,
        metavar="LINK",
        help="grasped target link (default for the paper's chaser: 'target')",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the summary of the paper's chaser or of ``args.urdf``; returns the exit code 0.

    A URDF's warnings (e.g. about its inertias) are printed as ``warning:`` lines first.
    """
    for flag, value in (("--ee", args.ee), ("--target", args.target)):
        if value is not None and (args.urdf is None or not value.strip()):
            raise ConfigError(
                f"{flag} {value!r}: " + ("empty link name" if args.urdf is not None
                                         else "names a link of a URDF; give the URDF file")
            )  # fmt: skip
    if args.urdf is None:
        robot = paper.load_paper_chaser()
        phi0 = paper.INITIAL_PHI
    else:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            robot = FreeFloatingRobot.from_urdf(
                args.urdf, args.ee or paper.EE_LINK, target_link=args.target
            )
        for w in caught:
            print(f"warning: {w.message}")
        phi0 = None
    print(robot.summary(phi0))
    return 0
