"""Clearance: the smallest signed distance between the robot's bodies.

The collision shapes are the ``<collision>`` elements of the base-rooted URDF (boxes,
cylinders, spheres; meshes if they can be loaded), placed on the base-rooted Pinocchio model
by ``pin.buildGeomFromUrdfString`` and measured by coal. Contact is not modelled: the
clearance only reports how close the bodies come, and how deep they overlap.

Bodies are Pinocchio's: after fixed-link merging each joint carries one rigid body (the
last arm joint's body is link 7 with the tool flange ``ee`` and the grasped ``target``).
Two bodies are **neighbours** when one is the other's parent in the chain; their shapes meet
at the joint between them by construction, so their pairs are not measured. Every other pair
of bodies is: the base against links 2..7 and the target, link 1 against link 3 onwards, ...,
link 5 against the body of link 7 (flange and target included). Shapes on one body are
never measured against each other (a rigid body cannot collide with itself). The pair that
is left out and matters for a grasped target is the target against link 6 (they share joint
7); ``docs/modelling.md`` says how far apart they stay along the default runs.

Signed distance: coal 3 returns, with ``enable_signed_distance`` (Pinocchio's default), the
separation of two convex shapes when they are apart and minus the penetration depth (EPA)
when they overlap. Checked in ``tests/test_collision.py`` against hand-computed distances for
boxes and spheres, apart and overlapping, to 1e-6 m. For deeply overlapping cylinders EPA's
depth is approximate (off by up to 5 mm for two 1 m cylinders overlapping by 1 m, measured);
the sign, which is what a clearance check needs, is right.

Units: metres throughout.
"""

from __future__ import annotations

import warnings
import weakref
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._capture import native_message
from ..exceptions import StateError, URDFError
from ..validation import check_type
from .model import FreeFloatingRobot

#: a pair of link names (the URDF links whose shapes are closest)
Pair = tuple[str, str]


class Clearance:
    """Signed distances between the collision shapes of non-neighbouring bodies.

    Args:
        robot: the robot; its base-rooted URDF's ``<collision>`` shapes are used.

    Attributes:
        geometry_model: Pinocchio ``GeometryModel`` on ``robot.base_model`` with one
            collision pair per measured pair of shapes.
        pairs: for each collision pair, the URDF link names of its two shapes.
        links: for each geometry object, its URDF link name.

    Raises:
        URDFError: a collision mesh cannot be loaded (one line naming the file and link).

    A robot without collision shapes (or with all of them on neighbouring bodies) has no
    pairs; its clearance is NaN.
    """

    def __init__(self, robot: FreeFloatingRobot) -> None:
        """Load the shapes, add a pair for every two non-neighbouring bodies, allocate Data."""
        check_type(robot, FreeFloatingRobot, "robot")
        self.robot = robot
        model = robot.base_model
        self.geometry_model = _build_geometry(robot)
        gm = self.geometry_model
        self.links = [model.frames[g.parentFrame].name for g in gm.geometryObjects]
        joints = [g.parentJoint for g in gm.geometryObjects]
        for i in range(len(joints)):
            for j in range(i + 1, len(joints)):
                a, b = joints[i], joints[j]
                if a == b or model.parents[a] == b or model.parents[b] == a:
                    continue  # the same body, or neighbours
                gm.addCollisionPair(pin.CollisionPair(i, j))
        self.pairs: list[Pair] = [
            (self.links[p.first], self.links[p.second]) for p in gm.collisionPairs
        ]
        self.geometry_data = self._fresh_data()
        self._data = model.createData()

    def _fresh_data(self) -> pin.GeometryData:
        """GeometryData with no memory of an earlier query.

        coal's GJK starts each distance query from the last one's answer (its tolerance
        1e-6): the same configuration measured after different ones differs by up to
        8e-7 m (measured on ``paper-noisy``).
        """
        data = pin.GeometryData(self.geometry_model)
        for request in data.distanceRequests:
            request.enable_signed_distance = True  # Pinocchio's default; relied upon
        return data

    @property
    def num_pairs(self) -> int:
        """Number of measured pairs of shapes."""
        return len(self.pairs)

    def distances(self, q_base: np.ndarray) -> np.ndarray:
        """(num_pairs,) signed distance of every measured pair at ``q_base`` [m]."""
        self._compute(q_base)
        return np.array([r.min_distance for r in self.geometry_data.distanceResults])

    def at(self, q_base: np.ndarray) -> tuple[float, Pair | None]:
        """Smallest signed distance [m] and its pair of links at the configuration ``q_base``.

        ``q_base`` is base-rooted (7+n: base pose x y z qx qy qz qw, φ in URDF order).
        Negative: minus the penetration depth of that pair. ``(nan, None)`` if there is no
        pair to measure.
        """
        if not self.pairs:
            return float("nan"), None
        k = self._compute(q_base)
        return float(self.geometry_data.distanceResults[k].min_distance), self.pairs[k]

    def along(self, base_pose: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, list[Pair | None]]:
        """Clearance of every row of a run (a function of the rows alone, to the bit).

        Args:
            base_pose: (N, 7) base poses (x y z qx qy qz qw).
            phi: (N, n) joint positions, URDF order and sign [rad].

        Returns:
            ``(distances, pairs)``: (N,) smallest signed distance per row [m] (NaN without
            pairs) and the closest pair of links per row (``None`` without pairs).
        """
        base_pose = np.asarray(base_pose, dtype=float)
        phi = np.asarray(phi, dtype=float)
        n = self.robot.n
        if base_pose.ndim != 2 or base_pose.shape[1] != 7:
            raise StateError("base_pose", f"shape {base_pose.shape} but expected (N, 7)")
        if phi.shape != (base_pose.shape[0], n):
            raise StateError("phi", f"shape {phi.shape} but expected ({base_pose.shape[0]}, {n})")
        N = base_pose.shape[0]
        if not self.pairs:
            return np.full(N, np.nan), [None] * N
        out = np.empty(N)
        pairs: list[Pair | None] = []
        q = np.empty(7 + n)
        self.geometry_data = self._fresh_data()  # the rows' clearance depends on them alone
        results = self.geometry_data.distanceResults
        for k in range(N):
            q[:7], q[7:] = base_pose[k], phi[k]
            i = self._compute(q)
            out[k] = results[i].min_distance
            pairs.append(self.pairs[i])
        return out, pairs

    def below(self, q_base: np.ndarray, threshold: float = 0.0) -> list[tuple[str, str, float]]:
        """Every measured pair closer than ``threshold`` [m] at ``q_base``, closest first.

        The default threshold gives the overlapping ones; each pair comes as
        ``(link_a, link_b, distance)``.
        """
        if not self.pairs:
            return []
        d = self.distances(q_base)
        hits = [(a, b, float(x)) for (a, b), x in zip(self.pairs, d) if x < threshold]
        return sorted(hits, key=lambda h: h[2])

    def _compute(self, q_base: np.ndarray) -> int:
        """Distances of every pair at ``q_base``; the index of the closest."""
        q = np.asarray(q_base, dtype=float)
        nq = self.robot.base_model.nq
        if q.shape != (nq,):
            raise StateError("q_base", f"shape {q.shape} but expected ({nq},)")
        return pin.computeDistances(
            self.robot.base_model, self._data, self.geometry_model, self.geometry_data, q
        )


def _build_geometry(robot: FreeFloatingRobot) -> pin.GeometryModel:
    """The collision ``GeometryModel`` of the base-rooted URDF.

    Mesh paths are resolved relative to the URDF's folder when it came from a file.
    """
    source = Path(robot.source)
    dirs = [str(source.resolve().parent)] if source.is_file() else []
    try:
        return pin.buildGeomFromUrdfString(
            robot.base_model, robot.urdf_xml(), pin.GeometryType.COLLISION, package_dirs=dirs
        )
    except (ValueError, RuntimeError) as e:  # coal's mesh loader, Pinocchio's parser
        raise _mesh_error(robot, str(e)) from e


def _mesh_error(robot: FreeFloatingRobot, message: str) -> URDFError:
    """A one-line URDFError naming the link whose collision mesh failed to load."""
    what = native_message(message)
    meshes = [
        (link.name, c.geometry.mesh.filename)
        for link in robot.urdf.robot.links
        for c in link.collisions
        if c.geometry is not None and c.geometry.mesh is not None
    ]
    for link, filename in meshes:
        if filename and Path(filename).name in message:
            return URDFError(
                robot.source,
                f"link {link!r}: collision mesh {filename!r} cannot be loaded ({what})",
            )
    if meshes:
        link, filename = meshes[0]
        return URDFError(
            robot.source, f"link {link!r}: collision mesh {filename!r} cannot be loaded ({what})"
        )
    return URDFError(robot.source, f"collision geometry cannot be built ({what})")


class ClearanceWarning(UserWarning):
    """The clearance of a run could not be computed (its collision shapes do not load)."""


_BY_ROBOT: weakref.WeakKeyDictionary[FreeFloatingRobot, Clearance] = weakref.WeakKeyDictionary()


def clearance_of(robot: FreeFloatingRobot) -> Clearance:
    """The robot's :class:`Clearance`, built once per robot."""
    if robot not in _BY_ROBOT:
        _BY_ROBOT[robot] = Clearance(robot)
    return _BY_ROBOT[robot]


def run_clearance(
    robot: FreeFloatingRobot, t: np.ndarray, base_pose: np.ndarray, phi: np.ndarray
) -> tuple[np.ndarray, dict[str, object]]:
    """The clearance of a run's rows and its closest approach.

    Args:
        robot: the robot that was simulated.
        t: (N,) time [s], as in a run file.
        base_pose: (N, 7) base poses (x y z qx qy qz qw), as in a run file.
        phi: (N, n) joint positions, URDF order and sign [rad], as in a run file.

    Returns:
        ``(clearance, closest)``: (N,) smallest signed distance per row [m] (the run-file
        key ``clearance``; NaN without collision shapes) and ``{"distance_m", "pair", "t"}``
        of the row where it is smallest (``None`` entries when undefined).

    A robot whose collision meshes cannot be loaded gets NaN and a
    :class:`ClearanceWarning` saying so: the run itself is kept.
    """
    undefined: dict[str, object] = {"distance_m": None, "pair": None, "t": None}
    try:
        clearance = clearance_of(robot)
    except URDFError as e:
        warnings.warn(f"{e}; the clearance is not computed", ClearanceWarning, stacklevel=2)
        return np.full(len(t), np.nan), undefined
    d, pairs = clearance.along(base_pose, phi)
    if not len(d) or np.isnan(d).all():
        return d, undefined
    k = int(np.nanargmin(d))
    return d, {"distance_m": float(d[k]), "pair": list(pairs[k] or ()), "t": float(t[k])}
