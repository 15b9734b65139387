"""Composing chasers from parts: a fixed-base arm mounted on a satellite base.

Used for example-robot-data's arms (``tests/conftest.py`` mounts the Panda) with a box base
and a grasped box target.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
import yourdfpy
from yourdfpy import urdf as ud

from ..exceptions import ModelError
from .urdf import MOVABLE_TYPES


def strip_geometry(urdf: yourdfpy.URDF, keep_primitives: bool = True) -> None:
    """Remove mesh visuals/collisions in place (keeps boxes, cylinders, spheres if asked)."""
    for link in urdf.robot.links:

        def ok(g: ud.Geometry | None) -> bool:
            return keep_primitives and g is not None and g.mesh is None

        link.visuals = [v for v in link.visuals if ok(v.geometry)]
        link.collisions = [c for c in link.collisions if ok(c.geometry)]


def box_link(
    name: str,
    mass: float,
    size: Sequence[float],
    com: Sequence[float] = (0.0, 0.0, 0.0),
    inertia: Sequence[float] | None = None,
    rgba: Sequence[float] = (0.7, 0.7, 0.7, 1.0),
) -> ud.Link:
    """A box-shaped link; ``inertia`` (Ixx, Iyy, Izz about the CoM) defaults to the uniform box."""
    a, b, c = size
    if inertia is None:
        inertia = (
            mass * (b * b + c * c) / 12,
            mass * (a * a + c * c) / 12,
            mass * (a * a + b * b) / 12,
        )
    origin = np.eye(4)
    origin[:3, 3] = com
    geometry = ud.Geometry(box=ud.Box(size=np.asarray(size, dtype=float)))
    material = ud.Material(name=f"{name}_color", color=ud.Color(rgba=np.asarray(rgba, dtype=float)))
    return ud.Link(
        name=name,
        inertial=ud.Inertial(
            origin=origin, mass=float(mass), inertia=np.diag(inertia).astype(float)
        ),
        visuals=[
            ud.Visual(name=f"{name}_visual", origin=np.eye(4), geometry=geometry, material=material)
        ],
        collisions=[],
    )


def fixed_joint(name: str, parent: str, child: str, xyz: Sequence[float] = (0, 0, 0)) -> ud.Joint:
    """A fixed joint at a translation ``xyz`` (no rotation)."""
    origin = np.eye(4)
    origin[:3, 3] = xyz
    return ud.Joint(name=name, type="fixed", parent=parent, child=child, origin=origin)


def mount_arm(
    arm: yourdfpy.URDF,
    arm_root: str,
    arm_tip: str,
    *,
    base: ud.Link,
    mount_xyz: Sequence[float],
    target: ud.Link | None = None,
    grasp_xyz: Sequence[float] = (0.0, 0.0, 0.0),
    name: str = "chaser",
) -> yourdfpy.URDF:
    """Compose a chaser: a fixed-base arm URDF mounted on a satellite ``base`` link.

    Movable joints off the ``arm_root`` -> ``arm_tip`` path (grippers) are made fixed at
    zero, mesh geometry is dropped, and ``target`` (if given) is fixed to ``arm_tip`` at
    ``grasp_xyz``. Returns the composed URDF (root: ``base``).
    """
    robot = copy.deepcopy(arm.robot)
    parent_joint = {j.child: j for j in robot.joints}
    on_path = set()
    link = arm_tip
    while link != arm_root:
        if link not in parent_joint:
            raise ModelError(f"no path from {arm_root!r} to {arm_tip!r} in the arm URDF")
        on_path.add(parent_joint[link].name)
        link = parent_joint[link].parent
    for j in robot.joints:
        if j.type in MOVABLE_TYPES and j.name not in on_path:
            j.type = "fixed"
            j.axis = None
            j.limit = None
            j.mimic = None
    robot.links = [base, *robot.links]
    robot.joints = [
        fixed_joint(f"{base.name}_mount", base.name, arm_root, mount_xyz),
        *robot.joints,
    ]
    if target is not None:
        robot.links.append(target)
        robot.joints.append(fixed_joint("grasp", arm_tip, target.name, grasp_xyz))
    robot.name = name
    robot.transmission = []
    out = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    strip_geometry(out)
    return out
