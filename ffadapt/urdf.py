"""Reading, validating, composing and re-rooting URDF descriptions (with yourdfpy).

The inverted chain of the paper is built here as a URDF of its own: the end-effector link
becomes the tree's root and every joint on the base-to-end-effector path is reversed. Pinocchio
then parses that URDF like any other, so the inertias of the reversed links are expressed in
their new frames by construction (see :func:`reroot`).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import logging
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import yourdfpy
from yourdfpy import urdf as ud

from .exceptions import ModelError, URDFError
from .validation import MAX_INERTIA, MAX_LENGTH, MAX_MASS

#: joint types that carry one coordinate
MOVABLE_TYPES = ("revolute", "continuous", "prismatic")

#: stand-in limit written for joints that have none (Pinocchio's parser requires one) [rad]
UNLIMITED = 1.0e4

#: the largest URDF accepted: file size [bytes], links, movable joints. A Pinocchio model's
#: Data holds tensors of nv^3 entries (nv = 6 + joints): 100 joints is ~10 MB each, 1000
#: joints tens of GB; a serial arm has a handful.
MAX_URDF_BYTES = 20_000_000
MAX_LINKS = 1000
MAX_MOVABLE_JOINTS = 100


class UnlimitedJointWarning(UserWarning):
    """A revolute or prismatic joint had no ``<limit>``: it is treated as unlimited."""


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


def read_urdf(source: str | Path, *, is_string: bool = False) -> yourdfpy.URDF:
    """Read a URDF file (or an XML string) without loading meshes.

    Raises:
        URDFError: missing file or malformed XML, naming the file.
    """
    if not isinstance(source, (str, Path)):
        raise URDFError("<urdf>", f"expected a path or an XML string, got {type(source).__name__}")
    name = "<string>" if is_string else str(source)
    if not is_string:
        path = Path(source)
        if not path.is_file():
            raise URDFError(name, "file not found" if not path.exists() else "not a file")
        size = path.stat().st_size
        if size > MAX_URDF_BYTES:
            raise URDFError(name, f"{size} bytes; URDFs of more than {MAX_URDF_BYTES} are refused")
        try:
            data = path.read_bytes()
        except OSError as e:
            raise URDFError(name, f"cannot be read: {e.strerror or e}") from e
    else:
        data = str(source).encode()
        if len(data) > MAX_URDF_BYTES:
            raise URDFError(
                name, f"{len(data)} bytes; URDFs of more than {MAX_URDF_BYTES} are refused"
            )
    # Parse strictly first: on a syntax error yourdfpy logs to stderr and retries with a
    # recovering parser, which fails on a misleading message or loads a truncated file.
    try:
        ElementTree.fromstring(data)
    except ElementTree.ParseError as e:
        raise URDFError(name, f"malformed XML: {e}") from e
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with _quiet_yourdfpy():
                urdf = yourdfpy.URDF.load(
                    io.BytesIO(data), build_scene_graph=False, load_meshes=False
                )
    except Exception as e:  # yourdfpy errors on well-formed XML that is not a URDF
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise URDFError(name, f"cannot parse URDF: {first}") from e
    if not urdf.robot.links:
        raise URDFError(name, "no <link> found")
    return urdf


def validate_structure(urdf: yourdfpy.URDF, name: str = "<urdf>") -> None:
    """Check that a URDF is one tree of bounded size with usable joints and shapes.

    This runs before any graph search or Pinocchio sees the URDF (both assume a tree;
    Pinocchio's memory grows with the cube of the number of joints).

    Checks: at most :data:`MAX_LINKS` links and :data:`MAX_MOVABLE_JOINTS` movable joints;
    unique link and joint names; every joint's parent and child exist; no link has two
    parent joints; every link is reached from the one root (no cycle, nothing detached);
    joint origins finite; movable joints' axes finite and non-zero (normalised in place);
    limits with ``lower <= upper``, effort and velocity ``>= 0``, all finite; box, cylinder
    and sphere dimensions positive and finite.

    Raises:
        URDFError: naming the file and the first element that is wrong.
    """
    robot = urdf.robot
    links = [link.name for link in robot.links]
    movable = [j for j in robot.joints if j.type in MOVABLE_TYPES]
    if len(links) > MAX_LINKS:
        raise URDFError(name, f"{len(links)} links; at most {MAX_LINKS} are handled")
    if len(movable) > MAX_MOVABLE_JOINTS:
        raise URDFError(
            name, f"{len(movable)} movable joints; at most {MAX_MOVABLE_JOINTS} are handled"
        )
    for kind, names in (("link", links), ("joint", [j.name for j in robot.joints])):
        seen: set[str] = set()
        for n in names:
            if n in seen:
                raise URDFError(name, f"two {kind}s are named {n!r}")
            seen.add(n)
    known = set(links)
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {}
    for j in robot.joints:
        for role, link in (("parent", j.parent), ("child", j.child)):
            if link not in known:
                raise URDFError(name, f"joint {j.name!r}: {role} link {link!r} not found")
        if j.child in parent_of:
            raise URDFError(
                name,
                f"link {j.child!r} has two parent joints ({parent_of[j.child]!r}, {j.name!r}): "
                "a URDF must be a tree",
            )
        parent_of[j.child] = j.name
        children.setdefault(j.parent, []).append(j.child)
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        what = (
            "no root link (every link has a parent: a cycle)"
            if not roots
            else (f"several root links {roots}")
        )
        raise URDFError(name, f"the URDF must be one tree; {what}")
    reached, stack = {roots[0]}, [roots[0]]
    while stack:  # each link has one parent, so each is pushed at most once
        for child in children.get(stack.pop(), ()):
            if child not in reached:
                reached.add(child)
                stack.append(child)
    if len(reached) != len(links):
        lost = sorted(known - reached)
        raise URDFError(
            name, f"links {lost[:5]}{' ...' if len(lost) > 5 else ''} form a cycle apart "
            f"from the root {roots[0]!r}"
        )  # fmt: skip
    for j in robot.joints:
        if j.origin is not None and not np.all(np.isfinite(np.asarray(j.origin, dtype=float))):
            raise URDFError(name, f"joint {j.name!r} has a non-finite origin")
        if j.origin is not None and np.max(np.abs(np.asarray(j.origin)[:3, 3])) > MAX_LENGTH:
            raise URDFError(name, f"joint {j.name!r} origin is over {MAX_LENGTH:g} m away")
        if j.type not in MOVABLE_TYPES:
            continue
        if j.axis is not None:
            axis = np.asarray(j.axis, dtype=float)
            norm = float(np.linalg.norm(axis)) if axis.shape == (3,) else float("nan")
            if not (np.isfinite(norm) and norm > 1e-9):
                raise URDFError(
                    name, f"joint {j.name!r} has axis {axis.tolist()}: expected a non-zero 3-vector"
                )
            j.axis = axis / norm
        lim = j.limit
        if lim is None:
            continue
        for field in ("lower", "upper", "effort", "velocity"):
            value = getattr(lim, field)
            if value is not None and not np.isfinite(value):
                raise URDFError(name, f"joint {j.name!r} has a non-finite {field} limit {value}")
        if lim.lower is not None and lim.upper is not None and lim.lower > lim.upper:
            raise URDFError(
                name, f"joint {j.name!r} has lower limit {lim.lower} > upper limit {lim.upper}"
            )
        for field in ("effort", "velocity"):
            value = getattr(lim, field)
            if value is not None and value < 0:
                raise URDFError(name, f"joint {j.name!r} has a negative {field} limit {value}")
    for link in robot.links:
        for kind, items in (("visual", link.visuals), ("collision", link.collisions)):
            for item in items:
                _check_geometry(item.geometry, f"link {link.name!r} {kind}", name)


def _check_geometry(g: ud.Geometry | None, where: str, name: str) -> None:
    if g is None:
        return
    dims: list[tuple[str, object, int]] = []
    if g.box is not None:
        dims.append(("box size", g.box.size, 3))
    if g.cylinder is not None:
        dims += [
            ("cylinder radius", g.cylinder.radius, 1),
            ("cylinder length", g.cylinder.length, 1),
        ]
    if g.sphere is not None:
        dims.append(("sphere radius", g.sphere.radius, 1))
    for what, value, size in dims:
        a = np.atleast_1d(np.asarray(value if value is not None else [], dtype=float))
        if a.shape != (size,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise URDFError(name, f"{where}: {what} {a.tolist()} must be {size} positive number(s)")
        if np.any(a > MAX_LENGTH):
            raise URDFError(name, f"{where}: {what} {a.tolist()} is over {MAX_LENGTH:g} m")


def validate_inertials(urdf: yourdfpy.URDF, name: str = "<urdf>") -> None:
    """Check every link's mass and rotational inertia for physical validity.

    A link may have no ``<inertial>``, or one with zero mass and zero inertia (massless). Any
    other must have a positive mass and a positive definite inertia whose principal moments
    satisfy the triangle inequality (each at most the sum of the other two: a real mass
    distribution).

    Raises:
        URDFError: naming the file, the link and the violated condition.
    """
    for link in urdf.robot.links:
        inertial = link.inertial
        if inertial is None:
            continue
        mass = inertial.mass if inertial.mass is not None else 0.0
        inertia = np.asarray(inertial.inertia if inertial.inertia is not None else np.zeros((3, 3)))
        if mass == 0.0 and not np.any(inertia):
            continue  # an all-zero <inertial> is the usual way of writing "massless" (panda)
        if not np.isfinite(mass) or mass <= 0.0:
            raise URDFError(name, f"link {link.name!r} has non-positive mass {mass}")
        if mass > MAX_MASS:
            raise URDFError(name, f"link {link.name!r} mass {mass:g} kg is above {MAX_MASS:g} kg")
        if not np.all(np.isfinite(inertia)):
            raise URDFError(name, f"link {link.name!r} has a non-finite inertia")
        if np.max(np.abs(inertia)) > MAX_INERTIA:
            raise URDFError(name, f"link {link.name!r} inertia is above {MAX_INERTIA:g} kg m^2")
        com = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin)
        if np.max(np.abs(com[:3, 3])) > MAX_LENGTH:
            raise URDFError(
                name, f"link {link.name!r} centre of mass is over {MAX_LENGTH:g} m away"
            )
        eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
        scale = max(float(np.max(np.abs(eig))), 1e-300)
        if eig[0] <= 1e-12 * scale or eig[0] <= 0.0:
            raise URDFError(
                name,
                f"link {link.name!r} inertia is not positive definite "
                f"(principal moments {np.array2string(eig, precision=4)})",
            )
        if eig[2] > eig[0] + eig[1] + 1e-9 * scale:
            raise URDFError(
                name,
                f"link {link.name!r} inertia violates the triangle inequality "
                f"({eig[2]:.4g} > {eig[0]:.4g} + {eig[1]:.4g})",
            )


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


def fill_missing_limits(urdf: yourdfpy.URDF, name: str = "<urdf>") -> list[str]:
    """Give every movable joint a ``<limit>`` so that Pinocchio's parser accepts it.

    Revolute/prismatic joints without limits and ``continuous`` joints become joints with
    the stand-in bound :data:`UNLIMITED` (``continuous`` joints become ``revolute`` so that
    every joint has one scalar coordinate). Emits an :class:`UnlimitedJointWarning` naming the
    joints. Returns the names of the joints that are unlimited.
    """
    unlimited = []
    for j in urdf.robot.joints:
        if j.type not in MOVABLE_TYPES:
            continue
        lim = j.limit
        missing = lim is None or lim.lower is None or lim.upper is None
        if j.type == "continuous" or missing:
            unlimited.append(j.name)
            effort = lim.effort if lim is not None and lim.effort is not None else 1.0e6
            velocity = lim.velocity if lim is not None and lim.velocity is not None else 1.0e4
            j.limit = ud.Limit(effort=effort, velocity=velocity, lower=-UNLIMITED, upper=UNLIMITED)
            if j.type == "continuous":
                j.type = "revolute"
        elif lim.effort is None or lim.velocity is None:
            j.limit = dataclasses.replace(
                lim,
                effort=1.0e6 if lim.effort is None else lim.effort,
                velocity=1.0e4 if lim.velocity is None else lim.velocity,
            )
        if j.axis is None:
            j.axis = np.array([1.0, 0.0, 0.0])  # the URDF default axis
    if unlimited:
        warnings.warn(
            f"{name}: joints {unlimited} have no position limit; treated as unlimited",
            UnlimitedJointWarning,
            stacklevel=3,
        )
    return unlimited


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


@contextlib.contextmanager
def _quiet_yourdfpy() -> Iterator[None]:
    """Silence yourdfpy's logger below ERROR while the block runs.

    yourdfpy logs "Unable to resolve filename" for every mesh it cannot find while writing;
    ffadapt loads no meshes there (:mod:`ffadapt.collision` reports those it cannot load).
    """
    logger = logging.getLogger("yourdfpy")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def to_xml(urdf: yourdfpy.URDF) -> str:
    """Serialise a URDF to an XML string (as Pinocchio's ``buildModelFromXML`` reads it)."""
    with _quiet_yourdfpy():
        out = urdf.write_xml_string()
    return out.decode() if isinstance(out, bytes) else out


# composing chasers from parts lives in its own module; its names stay importable from here
from .urdf_compose import box_link, fixed_joint, mount_arm, strip_geometry  # noqa: E402

__all__ = [
    "MAX_LINKS",
    "MAX_MOVABLE_JOINTS",
    "MAX_URDF_BYTES",
    "MOVABLE_TYPES",
    "UNLIMITED",
    "ChainPath",
    "UnlimitedJointWarning",
    "box_link",
    "fill_missing_limits",
    "find_path",
    "fixed_joint",
    "mount_arm",
    "read_urdf",
    "reroot",
    "root_link",
    "strip_geometry",
    "to_xml",
    "validate_inertials",
    "validate_structure",
]
