"""``ffadapt model [URDF] [--ee LINK]``: print a model summary."""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from ..dynamics.quantities import compute_dynamics
from ..exceptions import ConfigError
from ..robot.collision import Clearance
from ..robot.model import FreeFloatingRobot
from ..scenarios import paper


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``model`` subparser to ``sub``, with :func:`run` as its ``func``."""
    p = sub.add_parser("model", help="print the model summary of a chaser URDF")
    p.add_argument(
        "urdf",
        nargs="?",
        default=None,
        help="URDF file (default: the paper's chaser, ffadapt/robot/models/chaser.urdf)",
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
    print(robot_summary(robot, phi0))
    return 0


def robot_summary(robot: FreeFloatingRobot, phi0: np.ndarray | None = None) -> str:
    """A printable summary: bodies, masses, joints; cond(H), σ_min(J*_e), clearance at ``phi0``.

    The clearance is that of :mod:`ffadapt.robot.collision`; ``phi0`` defaults to zeros.
    """
    lines = [f"robot {robot.name!r} from {robot.source}"]
    lines.append(
        f"  base link {robot.base_link!r}, end-effector link {robot.ee_link!r}, "
        f"target link {robot.target_link!r}"
    )
    lines.append("  links with mass (URDF):")
    for link in robot.urdf.robot.links:
        if link.inertial is not None and link.inertial.mass:
            lines.append(f"    {link.name:<20s} {link.inertial.mass:10.4f} kg")
    lines.append(f"  total mass {robot.total_mass:.4f} kg")
    lines.append(f"  joints (URDF order):           {', '.join(robot.joint_names)}")
    lines.append(f"  inverted chain order (φ'=-φ):  {', '.join(robot.inverted_joint_names)}")
    lines.append("  inverted-chain bodies (Pinocchio merges fixed links into their parent):")
    for jid in range(1, robot.inverted_model.njoints):
        I = robot.inverted_model.inertias[jid]
        lines.append(f"    {robot.inverted_model.names[jid]:<20s} {I.mass:10.4f} kg")
    if robot.unlimited_joints:
        lines.append(f"  unlimited joints: {', '.join(robot.unlimited_joints)}")
    phi = np.zeros(robot.n) if phi0 is None else np.asarray(phi0, dtype=float)
    q_b = robot.base_configuration(np.array([0, 0, 0, 0, 0, 0, 1.0]), phi)
    q_i, _ = robot.to_inverted(q_b)
    dyn = compute_dynamics(robot, q_i, np.zeros(6 + robot.n))
    sv = np.linalg.svd(dyn.J_star_e, compute_uv=False)
    lines.append(f"  at φ0 = {np.array2string(phi, precision=4)} rad:")
    lines.append(
        f"    cond(H) = {np.linalg.cond(dyn.H):.4g}, "
        f"σ_min(J*_e) = {sv[-1]:.4g}, σ_max(J*_e) = {sv[0]:.4g}"
    )
    clearance = Clearance(robot)  # raises URDFError on collision meshes that do not load
    distance, pair = clearance.at(q_b)
    if pair is None:
        lines.append("    clearance: not defined (no shapes on non-neighbouring bodies)")
    else:
        lines.append(
            f"    clearance = {distance:.4g} m ({pair[0]} - {pair[1]}; "
            f"{clearance.num_pairs} pairs of shapes on non-neighbouring bodies)"
        )
    return "\n".join(lines)
