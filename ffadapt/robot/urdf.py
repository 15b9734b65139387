"""Reading and checking URDF descriptions (with yourdfpy), and writing them back as XML.

Everything a URDF must satisfy before a graph search or Pinocchio sees it: one tree of
bounded size, usable joints and shapes, physical inertials, position limits (filled in where
missing). Re-rooting is :mod:`ffadapt.robot.reroot`, composing chasers from parts
:mod:`ffadapt.robot.compose`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import logging
import warnings
from collections.abc import Iterator
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import yourdfpy
from yourdfpy import urdf as ud

from ..exceptions import URDFError
from ..validation import MAX_INERTIA, MAX_LENGTH, MAX_MASS, input_problem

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
        problem = input_problem(path)
        if problem is not None:  # missing, a directory, a FIFO or device (never opened)
            raise URDFError(name, "file not found" if problem == "no such file" else problem)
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
        root = ElementTree.fromstring(data)
    except ElementTree.ParseError as e:
        raise URDFError(name, f"malformed XML: {e}") from e
    _check_elements(root, name)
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


#: joint types of the URDF format
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: the shapes a <geometry> holds (exactly one)
SHAPES = ("box", "cylinder", "sphere", "mesh", "capsule")


def _check_elements(root: ElementTree.Element, name: str) -> None:
    """Refuse, in the words of the URDF format, what yourdfpy and urdfdom fail on obscurely.

    A root that is not ``<robot>``; a ``<link>`` or ``<joint>`` without a name, a joint of an
    unknown type or without ``<parent link>`` and ``<child link>``; a ``<geometry>`` that
    does not hold exactly one shape (an empty one raised "list index out of range").

    Raises:
        URDFError: naming the element.
    """
    if root.tag != "robot":
        raise URDFError(name, f"the root element is <{root.tag}>, expected <robot>")
    for link in root.findall("link"):
        link_name = (link.get("name") or "").strip()
        if not link_name:
            raise URDFError(name, "a <link> has no name")
        for kind in ("visual", "collision"):
            for item in link.findall(kind):
                for geometry in item.findall("geometry"):
                    shapes = [c.tag for c in geometry]
                    if len(shapes) != 1 or shapes[0] not in SHAPES:
                        held = shapes or "nothing"
                        raise URDFError(
                            name, f"link {link_name!r} {kind}: <geometry> holds {held}, "
                            f"expected one of {', '.join(SHAPES)}"
                        )  # fmt: skip
    for joint in root.findall("joint"):
        joint_name = (joint.get("name") or "").strip()
        if not joint_name:
            raise URDFError(name, "a <joint> has no name")
        if joint.get("type") not in JOINT_TYPES:
            raise URDFError(
                name, f"joint {joint_name!r} has type {joint.get('type')!r}, expected one of "
                f"{', '.join(JOINT_TYPES)}"
            )  # fmt: skip
        for role in ("parent", "child"):
            element = joint.find(role)
            if element is None or not (element.get("link") or "").strip():
                raise URDFError(name, f"joint {joint_name!r} has no <{role} link=...>")


def validate_structure(urdf: yourdfpy.URDF, name: str = "<urdf>") -> None:
    """Check that a URDF is one tree of bounded size with usable joints and shapes.

    This runs before any graph search or Pinocchio sees the URDF (both assume a tree;
    Pinocchio's memory grows with the cube of the number of joints).

    Checks: at most :data:`MAX_LINKS` links and :data:`MAX_MOVABLE_JOINTS` movable joints;
    no movable joint that mimics another (a coupling the dynamics do not have);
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
        if getattr(j, "mimic", None) is not None:
            raise URDFError(
                name, f"joint {j.name!r} mimics joint {j.mimic.joint!r}: coupled joints are not "
                "modelled (each movable joint is an independent, actuated coordinate)"
            )  # fmt: skip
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


@contextlib.contextmanager
def _quiet_yourdfpy() -> Iterator[None]:
    """Silence yourdfpy's logger below ERROR while the block runs.

    yourdfpy logs "Unable to resolve filename" for every mesh it cannot find while writing;
    ffadapt loads no meshes there (:mod:`ffadapt.robot.collision` reports those it cannot load).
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
