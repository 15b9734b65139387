#!/usr/bin/env python
"""Clearance, conditioning and joint margins of the runs in a run directory.

    python scripts/scene_report.py runs/practical            # every run below the folder

For each run file: the smallest signed distance of every measured pair of links (the
closest first), the distance of the one pair the clearance leaves out because the bodies
are neighbours (the grasped target against link 6, which share joint 7), the smallest
σ_min(J*_e) along the run, the smallest margin of each joint to its limits, the largest joint
rate, and the distance between the base's and the target's centres of mass. The robot is
``robot.urdf`` of the run directory (written by ``ffadapt simulate``), else the shipped chaser.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from ffadapt.analysis import load_run
from ffadapt.dynamics import compute_dynamics
from ffadapt.robot import Clearance, FreeFloatingRobot
from ffadapt.scenarios.paper import load_paper_chaser


def neighbour_pair_distance(clearance: Clearance, q: np.ndarray, a: str, b: str) -> float:
    """Smallest signed distance between the shapes of links ``a`` and ``b`` [m], whether or
    not the clearance measures that pair."""
    gm, gd = clearance.geometry_model, clearance.geometry_data
    robot = clearance.robot
    pin.updateGeometryPlacements(robot.base_model, robot.base_data, gm, gd, q)
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    best = np.inf
    for i, li in enumerate(clearance.links):
        for j, lj in enumerate(clearance.links):
            if li != a or lj != b:
                continue
            result = coal.DistanceResult()
            d = coal.distance(
                gm.geometryObjects[i].geometry,
                coal.Transform3s(gd.oMg[i].rotation, gd.oMg[i].translation),
                gm.geometryObjects[j].geometry,
                coal.Transform3s(gd.oMg[j].rotation, gd.oMg[j].translation),
                request,
                result,
            )
            best = min(best, d)
    return float(best)


def inertial_com(robot: FreeFloatingRobot, link: str) -> np.ndarray:
    """Centre of mass of ``link`` in its own frame (the URDF's inertial origin) [m]."""
    inertial = next(x for x in robot.urdf.robot.links if x.name == link).inertial
    return np.asarray(inertial.origin)[:3, 3]


def report(run_path: Path, robot: FreeFloatingRobot, every: int = 5) -> str:
    run = load_run(run_path)
    clearance = Clearance(robot)
    rows = range(0, run.num_samples, every)
    per_pair: dict[tuple[str, str], float] = {}
    t_pair: dict[tuple[str, str], float] = {}
    sigma, target_link6, com_distance = [], [], []
    base_id = robot.base_model.getJointId("root_joint")
    target_frame = robot.base_model.getFrameId(robot.target_link)
    for k in rows:
        q = np.concatenate([run.base_pose[k], run.phi[k]])
        for pair, d in zip(clearance.pairs, clearance.distances(q)):
            if d < per_pair.get(pair, np.inf):
                per_pair[pair], t_pair[pair] = float(d), float(run.t[k])
        target_link6.append(neighbour_pair_distance(clearance, q, "link6", robot.target_link))
        q_i, _ = robot.to_inverted(q)
        J = compute_dynamics(robot, q_i, np.zeros(robot.inverted_model.nv)).J_star_e
        sigma.append(np.linalg.svd(J, compute_uv=False)[-1])
        data = robot.base_data
        pin.forwardKinematics(robot.base_model, data, q)
        pin.updateFramePlacements(robot.base_model, data)
        c_base = data.oMi[base_id].act(inertial_com(robot, robot.base_link))
        c_target = data.oMf[target_frame].act(inertial_com(robot, robot.target_link))
        com_distance.append(float(np.linalg.norm(c_target - c_base)))
    lo, hi = robot.limits.lower, robot.limits.upper
    margins = np.minimum(run.phi - lo, hi - run.phi).min(axis=0)
    lines = [f"{run_path}: {run.metadata.get('scenario')} adapt={run.metadata.get('adapt')}"
             f" complete={run.complete} t = {run.t[0]:g}..{run.t[-1]:g} s"]  # fmt: skip
    closest = run.metadata.get("min_clearance", {})
    lines.append(f"  clearance (every row): {closest}")
    lines.append(f"  smallest distance per pair of links (every {every} rows) [m]:")
    for pair, d in sorted(per_pair.items(), key=lambda item: item[1])[:8]:
        lines.append(f"    {pair[0]:>7s} - {pair[1]:<7s} {d:8.4f} at t = {t_pair[pair]:6.2f} s")
    lines.append(f"  target - link6 (neighbours, not in the clearance): {min(target_link6):.4f} m")
    lines.append(f"  σ_min(J*_e): {min(sigma):.4f} (start {sigma[0]:.4f})")
    lines.append("  joint margins to the limits [rad]: " + np.array2string(margins, precision=3))
    lines.append(f"  largest joint rate {np.abs(run.dphi).max():.3f} rad/s")
    lines.append(
        f"  centres of mass of base and target: {min(com_distance):.3f}..{max(com_distance):.3f} m"
        " apart"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="run directory (or a trajectory.npz)")
    parser.add_argument("--every", type=int, default=5, help="use every N-th row (default 5)")
    args = parser.parse_args(argv)
    folder = args.folder if args.folder.is_dir() else args.folder.parent
    urdf = folder / "robot.urdf"
    if not urdf.is_file():
        urdf = folder.parent / "robot.urdf"
    robot = (
        FreeFloatingRobot.from_urdf(urdf, "ee", target_link="target")
        if urdf.is_file()
        else load_paper_chaser()
    )
    runs = [args.folder] if args.folder.is_file() else sorted(args.folder.rglob("trajectory.npz"))
    for path in runs:
        print(report(path, robot, args.every))
    return 0


if __name__ == "__main__":
    sys.exit(main())
