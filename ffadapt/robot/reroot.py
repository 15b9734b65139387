"""Re-rooting a URDF at the end-effector: the paper's inverted chain as a URDF of its own.

The end-effector link becomes the tree's root and every joint on the base-to-end-effector path
is reversed. Pinocchio then parses that URDF like any other, so the inertias of the reversed
links are expressed in their new frames by construction (see :func:`reroot`).
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np
import yourdfpy
from yourdfpy import urdf as ud

from ..exceptions import ModelError, URDFError
from .urdf import MOVABLE_TYPES


@dataclass(frozen=True)
class ChainPath:
    """The serial path from the base link to the end-effector link of a tree.

    Attributes:
        joints: joints from base to end-effector, fixed ones included.
        links: ``len(joints) + 1`` links, ``links[0]`` the base, ``links[-1]`` the end-effector.
    """

    joints: tuple[ud.Joint, ...]
    links: tuple[str, ...]

    @property
    def movable(self) -> tuple[ud.Joint, ...]:
        """The path joints that carry a coordinate, base to end-effector (URDF order)."""
        return tuple(j for j in self.joints if j.type in MOVABLE_TYPES)


def root_link(urdf: yourdfpy.URDF, name: str = "<urdf>") -> str:
    """Name of the tree's root link (the only link that is no joint's child)."""
    children = {j.child for j in urdf.robot.joints}
    roots = [link.name for link in urdf.robot.links if link.name not in children]
    if len(roots) != 1:
        raise ModelError(f"{name}: the URDF must be one tree; root links found: {roots}")
    return roots[0]


def find_path(
    urdf: yourdfpy.URDF, ee_link: str, base_link: str | None = None, name: str = "<urdf>"
) -> ChainPath:
    """Find the serial path from the base (default: the URDF root) to ``ee_link``.

    Raises:
        URDFError: the end-effector or base link is not in the file, or there is no path.
        ModelError: a movable joint hangs off the path (only serial arms are handled).
    """
    links = {link.name for link in urdf.robot.links}
    if ee_link not in links:
        raise URDFError(name, f"end-effector link {ee_link!r} not found (links: {sorted(links)})")
    root = root_link(urdf, name)
    base = root if base_link is None else base_link
    if base not in links:
        raise URDFError(name, f"base link {base!r} not found")
    if base != root:
        raise URDFError(name, f"base link {base!r} must be the root of the URDF tree ({root!r})")
    parent_joint = {j.child: j for j in urdf.robot.joints}
    joints: list[ud.Joint] = []
    link = ee_link
    visited = {link}
    while link != base:
        if link not in parent_joint:
            raise URDFError(name, f"no serial path from {base!r} to {ee_link!r}")
        joint = parent_joint[link]
        joints.append(joint)
        link = joint.parent
        if link in visited:  # a cycle (validate_structure refuses those first)
            raise URDFError(name, f"the joints above {ee_link!r} form a cycle at {link!r}")
        visited.add(link)
    joints.reverse()
    path_links = (base, *[j.child for j in joints])
    if not joints:
        raise URDFError(
            name, f"no serial path from {base!r} to {ee_link!r}: they are the same link"
        )
    on_path = {j.name for j in joints}
    for j in urdf.robot.joints:
        if j.type in MOVABLE_TYPES and j.name not in on_path:
            raise ModelError(
                f"{name}: movable joint {j.name!r} is not on the path {base!r} -> {ee_link!r}; "
                "only serial arms are handled (make it fixed)"
            )
        if j.type not in (*MOVABLE_TYPES, "fixed"):
            raise ModelError(f"{name}: joint {j.name!r} has unsupported type {j.type!r}")
    if not any(j.type in MOVABLE_TYPES for j in joints):
        raise URDFError(name, f"no movable joint between {base!r} and {ee_link!r}")
    return ChainPath(joints=tuple(joints), links=tuple(path_links))


def _apply(T: np.ndarray, origin: np.ndarray | None) -> np.ndarray:
    return T @ (np.eye(4) if origin is None else np.asarray(origin))


def reroot(urdf: yourdfpy.URDF, path: ChainPath) -> tuple[yourdfpy.URDF, dict[str, np.ndarray]]:
    """Return the inverted chain: the same robot with the end-effector link as root.

    Every joint J_i on the path (parent L_{i-1}, child L_i, origin T_i, axis a_i) is replaced
    by a joint with parent L_i and child L_{i-1}, same type and axis, and coordinate
    q'_i = -q_i. The new frame of link L_{i-1} is the frame of J_i (fixed on L_{i-1} at T_i),
    so everything attached to L_{i-1} (inertial, visuals, collisions, off-path fixed children)
    is re-expressed with the offset T_i^{-1}; the end-effector keeps its frame. Limits flip to
    [-upper, -lower].

    Returns:
        The re-rooted URDF and, for each path link, ``offset[link]`` (4x4): the pose of the
        link's original frame in its new frame (identity for the end-effector).
    """
    robot = copy.deepcopy(urdf.robot)
    links = path.links
    K = len(path.joints)
    offset: dict[str, np.ndarray] = {links[K]: np.eye(4)}
    for i in range(K, 0, -1):
        T_i = np.asarray(
            path.joints[i - 1].origin if path.joints[i - 1].origin is not None else np.eye(4)
        )
        offset[links[i - 1]] = np.linalg.inv(T_i)

    path_names = {j.name for j in path.joints}
    new_joints: list[ud.Joint] = []
    for j in robot.joints:
        if j.name in path_names:
            continue
        if j.parent in offset:  # an off-path (fixed) child of a path link
            j = dataclasses.replace(j, origin=_apply(offset[j.parent], j.origin))
        new_joints.append(j)
    for i in range(K, 0, -1):
        j = path.joints[i - 1]
        parent, child = links[i], links[i - 1]
        limit = j.limit
        if limit is not None and limit.lower is not None and limit.upper is not None:
            limit = dataclasses.replace(limit, lower=-limit.upper, upper=-limit.lower)
        new_joints.append(
            ud.Joint(
                name=j.name,
                type=j.type,
                parent=parent,
                child=child,
                origin=offset[parent].copy(),
                axis=None if j.axis is None else np.asarray(j.axis, dtype=float).copy(),
                dynamics=copy.deepcopy(j.dynamics),
                limit=limit,
            )
        )
    for link in robot.links:
        if link.name not in offset or link.name == links[K]:
            continue
        T = offset[link.name]
        if link.inertial is not None:
            link.inertial = dataclasses.replace(
                link.inertial, origin=_apply(T, link.inertial.origin)
            )
        link.visuals = [dataclasses.replace(v, origin=_apply(T, v.origin)) for v in link.visuals]
        link.collisions = [
            dataclasses.replace(c, origin=_apply(T, c.origin)) for c in link.collisions
        ]
    robot.joints = new_joints
    robot.name = f"{robot.name}_inverted"
    inverted = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    return inverted, offset


# composing chasers from parts lives in its own module; its names stay importable from here
