"""A free-floating robot from URDF, as two Pinocchio models of the same physics.

* the **base-rooted** model: free-flyer joint at the base, arm joints in URDF order and sign
  (the user-facing convention for files and plots);
* the **inverted chain** (the paper's, the controller's): free-flyer joint at the
  end-effector link, whose body includes the grasped target; the base is the tip of the
  chain. Generalised velocity ``v = [xdot_e; phidot']`` with ``phidot'`` the reversed chain's
  joint rates (reversed order, opposite sign).

Frames: Pinocchio's free-flyer convention throughout. A configuration is
``[x, y, z, qx, qy, qz, qw, joints...]`` (root pose in the world); a velocity is
``[v, w, joint rates...]`` with ``v`` the linear velocity of the root frame origin and ``w``
the angular velocity, *both expressed in the root frame* (LOCAL).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import overload

import numpy as np
import pinocchio as pin
import yourdfpy

from .._capture import native_message, native_stderr
from ..exceptions import ModelError, URDFError
from ..validation import brief, check_unit_quaternion, check_vector
from . import urdf as U
from .reroot import find_path, reroot

#: the largest condition number of a robot's mass matrix, scaled by its diagonal (beyond it
#: a solve with it loses more than 12 of the 16 digits of a double)
MAX_MASS_MATRIX_CONDITION = 1e12


def mass_matrix_condition(model: pin.Model, q: np.ndarray) -> float:
    """The condition number of ``model``'s mass matrix at ``q``, scaled by its diagonal.

    ``cond(D^-1/2 H D^-1/2)`` with ``D = diag(H)``: independent of the units of the
    coordinates; inf for a matrix with a non-positive diagonal or non-finite entries.
    """
    H = pin.crba(model, model.createData(), q)
    H = np.triu(H) + np.triu(H, 1).T
    diag = np.diag(H)
    with np.errstate(all="ignore"):
        scaled = H / np.sqrt(np.outer(diag, diag))
        if not (np.all(diag > 0) and np.all(np.isfinite(scaled))):
            return math.inf
        try:
            return float(np.linalg.cond(scaled))
        except np.linalg.LinAlgError:  # an SVD that does not converge
            return math.inf


def _se3(T: np.ndarray) -> pin.SE3:
    return pin.SE3(np.asarray(T[:3, :3]), np.asarray(T[:3, 3]))


def _pin_model(xml: str, name: str) -> pin.Model:
    """Pinocchio's free-flyer model of a URDF string, without gravity.

    urdfdom's own messages on stderr are captured and folded into the one-line error.
    """
    try:
        with warnings.catch_warnings(), native_stderr() as chatter:
            warnings.simplefilter("ignore")
            model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
    except Exception as e:  # Pinocchio raises ValueError/RuntimeError on parse problems
        detail = chatter.first_line()
        detail = f" ({detail.removeprefix('Error:').strip()})" if detail else ""
        first = native_message(e)
        raise URDFError(name, f"Pinocchio could not build the model: {first}{detail}") from e
    model.gravity = pin.Motion.Zero()  # in orbit: no gravity (the parser's default is -9.81 z)
    return model


@dataclass(frozen=True)
class JointLimits:
    """Joint limits in URDF order and sign (``n`` entries each). Unlimited joints: ±inf."""

    lower: np.ndarray  # [rad] or [m]
    upper: np.ndarray
    velocity: np.ndarray  # [rad/s] or [m/s]
    effort: np.ndarray  # [N m] or [N]


class FreeFloatingRobot:
    """A serial arm on a free-floating base, with an optional grasped target.

    Build with :meth:`from_urdf`. Both Pinocchio models are public (``base_model``,
    ``inverted_model``) and so is the re-rooted URDF (``inverted_urdf``).

    Args:
        urdf: the parsed URDF (base-rooted); joints without position limits get stand-in
            limits in place, with an :class:`~ffadapt.robot.urdf.UnlimitedJointWarning`.
        ee_link: the end-effector link (the root of the inverted chain).
        base_link: the base link (default: the URDF's root link).
        target_link: the grasped target's link, or ``None``.
        source: where the URDF came from (file name or ``"<string>"``), for messages.

    Attributes:
        n: number of arm joints.
        joint_names: arm joints in URDF order (base to end-effector).
        inverted_joint_names: the same joints in the inverted chain's order (end-effector
            to base); their coordinates have the opposite sign.
        base_link, ee_link, target_link: link names (``target_link`` may be ``None``).
        limits: :class:`JointLimits` in URDF order and sign.
        unlimited_joints: joints that had no position limit in the file.

    Raises:
        URDFError: not a URDF, bad link names, invalid structure or inertia, no serial path,
            or a model Pinocchio cannot build.
        ModelError: the tree is not a serial arm, or Pinocchio orders the joints otherwise.
    """

    def __init__(
        self,
        urdf: yourdfpy.URDF,
        ee_link: str,
        *,
        base_link: str | None = None,
        target_link: str | None = None,
        source: str = "<urdf>",
    ) -> None:
        """Validate the URDF, re-root it at the end-effector, build both models and their Data."""
        self.source = source
        if not isinstance(urdf, yourdfpy.URDF):
            raise URDFError(source, f"expected a yourdfpy.URDF, got {type(urdf).__name__}")
        for arg, value in (
            ("ee_link", ee_link),
            ("base_link", base_link),
            ("target_link", target_link),
        ):
            if value is not None and not isinstance(value, str):
                raise URDFError(source, f"{arg} must be a link name, got {brief(value)}")
        U.validate_structure(urdf, source)
        U.validate_inertials(urdf, source)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.unlimited_joints = U.fill_missing_limits(urdf, source)
        for w in caught:
            warnings.warn(w.message, w.category, stacklevel=3)
        path = find_path(urdf, ee_link, base_link, source)
        if target_link is not None:
            names = {link.name for link in urdf.robot.links}
            if target_link not in names:
                raise URDFError(source, f"target link {target_link!r} not found")
        self.urdf = urdf
        self.path = path
        self.base_link = path.links[0]
        self.ee_link = ee_link
        self.target_link = target_link
        self.name = urdf.robot.name
        self.inverted_urdf, offsets = reroot(urdf, path)
        #: pose of each path link's original frame in its inverted-chain frame
        self.link_offsets = {k: _se3(v) for k, v in offsets.items()}

        self.base_model = _pin_model(U.to_xml(urdf), source)
        self.inverted_model = _pin_model(U.to_xml(self.inverted_urdf), source)
        self.base_data = self.base_model.createData()
        self.inverted_data = self.inverted_model.createData()

        movable = path.movable
        self.n = len(movable)
        self.joint_names = [j.name for j in movable]
        self.inverted_joint_names = self.joint_names[::-1]
        for model, order in (
            (self.base_model, self.joint_names),
            (self.inverted_model, self.inverted_joint_names),
        ):
            joint_order = list(model.names)[2:]
            if joint_order != order or model.nv != 6 + self.n or model.nq != 7 + self.n:
                raise ModelError(
                    f"{source}: unexpected Pinocchio joint order {joint_order}, expected {order}"
                )
        self.tip_joint = self.n + 1  # Pinocchio joint id of the body that holds the base link
        lim = [j.limit for j in movable]
        unl = set(self.unlimited_joints)
        self.limits = JointLimits(
            lower=np.array([-np.inf if j.name in unl else lm.lower for j, lm in zip(movable, lim)]),
            upper=np.array([np.inf if j.name in unl else lm.upper for j, lm in zip(movable, lim)]),
            velocity=np.array([lm.velocity for lm in lim], dtype=float),
            effort=np.array([lm.effort for lm in lim], dtype=float),
        )
        self._check_mass_matrix()
        self._fid_base_b = self.base_model.getFrameId(self.base_link)
        self._fid_ee_b = self.base_model.getFrameId(ee_link)
        self._fid_base_i = self.inverted_model.getFrameId(self.base_link)
        self._fid_ee_i = self.inverted_model.getFrameId(ee_link)

    def _check_mass_matrix(self) -> None:
        """Refuse a robot whose mass matrix is singular or too ill-conditioned to solve with.

        The test is the condition number of the mass matrix at the zero configuration (joints
        clipped into their ranges), scaled by its diagonal so that it does not depend on the
        units: at most :data:`MAX_MASS_MATRIX_CONDITION`. The shipped chaser has 3e4, arms of
        28 joints 2e6; an arm whose links are all massless is singular (5e17: a joint moves
        only the null space of the grasped body), one of 1e-9 kg links 1e14.

        Raises:
            URDFError: naming the massless links of the arm and the condition number.
        """
        phi = np.clip(np.zeros(self.n), self.limits.lower, self.limits.upper)
        q = np.concatenate([np.zeros(6), [1.0], phi])
        cond = mass_matrix_condition(self.base_model, q)
        if cond <= MAX_MASS_MATRIX_CONDITION:
            return
        bodies = {self.base_link, *(j.child for j in self.path.movable)}  # each one a body
        light = [
            link.name
            for link in self.urdf.robot.links
            if link.name in bodies
            and (link.inertial is None or not link.inertial.mass or link.inertial.mass < 1e-6)
        ]
        raise URDFError(
            self.source,
            f"the mass matrix is singular or ill-conditioned (condition number {cond:.3g} "
            f"scaled by its diagonal, at most {MAX_MASS_MATRIX_CONDITION:.0e}): some motion "
            "moves bodies of (almost) no mass"
            + (f"; links without mass on the arm: {', '.join(light)}" if light else ""),
        )

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        ee_link: str,
        *,
        base_link: str | None = None,
        target_link: str | None = None,
    ) -> FreeFloatingRobot:
        """Load a URDF file. ``base_link`` defaults to the URDF's root link.

        Raises:
            URDFError: missing/malformed file, unknown links, no serial path, invalid inertia.
            ModelError: the tree is not a serial arm.
        """
        urdf = U.read_urdf(path)
        return cls(urdf, ee_link, base_link=base_link, target_link=target_link, source=str(path))

    @classmethod
    def from_string(
        cls,
        xml: str,
        ee_link: str,
        *,
        base_link: str | None = None,
        target_link: str | None = None,
    ) -> FreeFloatingRobot:
        """Load a URDF from an XML string (see :meth:`from_urdf`)."""
        urdf = U.read_urdf(xml, is_string=True)
        return cls(urdf, ee_link, base_link=base_link, target_link=target_link, source="<string>")

    def urdf_xml(self) -> str:
        """The base-rooted URDF (as used, with stand-in limits filled in) as XML."""
        return U.to_xml(self.urdf)

    def inverted_model_without(self, links: tuple[str, ...]) -> pin.Model:
        """The inverted model with the named links made massless (their inertials removed).

        This is the *known* part of the robot when those links' parameters are uncertain.
        """
        import copy

        urdf = yourdfpy.URDF(
            robot=copy.deepcopy(self.urdf.robot), build_scene_graph=False, load_meshes=False
        )
        names = {link.name for link in urdf.robot.links}
        for link in urdf.robot.links:
            if link.name in links:
                link.inertial = None
        missing = set(links) - names
        if missing:
            raise ModelError(f"links {sorted(missing)} not in {self.source}")
        inverted, _ = reroot(urdf, find_path(urdf, self.ee_link, self.base_link, self.source))
        return _pin_model(U.to_xml(inverted), self.source)

    # ------------------------------------------------------------------ properties
    @property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(inertia.mass for inertia in self.base_model.inertias))

    def inverted_frame_id(self, link: str) -> int:
        """Frame id of ``link`` in the inverted model."""
        return self.inverted_model.getFrameId(link)

    # ------------------------------------------------------------------ coordinates
    def phi_to_inverted(self, phi: np.ndarray) -> np.ndarray:
        """Joint coordinates (or rates) in URDF order and sign -> inverted chain's."""
        return -np.asarray(phi, dtype=float)[..., ::-1]

    def phi_from_inverted(self, phi_inv: np.ndarray) -> np.ndarray:
        """Inverted chain's joint coordinates (or rates) -> URDF order and sign."""
        return -np.asarray(phi_inv, dtype=float)[..., ::-1]

    def base_configuration(self, base_pose: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Base-rooted configuration from base pose (x y z qx qy qz qw) and φ (URDF order)."""
        return np.concatenate([_check_pose(base_pose, "base_pose"), self._check_n(phi, "phi")])

    @overload
    def to_inverted(self, q_base: np.ndarray, v_base: None = None) -> tuple[np.ndarray, None]: ...
    @overload
    def to_inverted(
        self, q_base: np.ndarray, v_base: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]: ...
    def to_inverted(
        self, q_base: np.ndarray, v_base: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Base-rooted state -> inverted-chain state.

        Args:
            q_base: (7+n,) base pose in the world and φ in URDF order and sign.
            v_base: (6+n,) base twist (LOCAL, base frame) and φ̇, or ``None``.

        Returns:
            ``(q_inv, v_inv)``: end-effector pose and φ' = -reversed(φ); end-effector twist
            (LOCAL, end-effector frame) and φ̇' (``None`` if ``v_base`` is ``None``).
        """
        m, d = self.base_model, self.base_data
        q = check_vector(q_base, m.nq, "q_base")
        if v_base is None:
            pin.forwardKinematics(m, d, q)
        else:
            v = check_vector(v_base, m.nv, "v_base")
            pin.forwardKinematics(m, d, q, v)
        M_ee = pin.updateFramePlacement(m, d, self._fid_ee_b)
        q_inv = np.concatenate([pin.SE3ToXYZQUAT(M_ee), self.phi_to_inverted(q[7:])])
        if v_base is None:
            return q_inv, None
        v_ee = pin.getFrameVelocity(m, d, self._fid_ee_b, pin.LOCAL).vector
        return q_inv, np.concatenate([v_ee, self.phi_to_inverted(v[6:])])

    @overload
    def to_base(self, q_inv: np.ndarray, v_inv: None = None) -> tuple[np.ndarray, None]: ...
    @overload
    def to_base(self, q_inv: np.ndarray, v_inv: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def to_base(
        self, q_inv: np.ndarray, v_inv: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Inverted-chain state -> base-rooted state (the inverse of :meth:`to_inverted`)."""
        m, d = self.inverted_model, self.inverted_data
        q = check_vector(q_inv, m.nq, "q_inv")
        if v_inv is None:
            pin.forwardKinematics(m, d, q)
        else:
            v = check_vector(v_inv, m.nv, "v_inv")
            pin.forwardKinematics(m, d, q, v)
        off = self.link_offsets[self.base_link]
        M_base = pin.updateFramePlacement(m, d, self._fid_base_i) * off
        q_base = np.concatenate([pin.SE3ToXYZQUAT(M_base), self.phi_from_inverted(q[7:])])
        if v_inv is None:
            return q_base, None
        v_frame = pin.getFrameVelocity(m, d, self._fid_base_i, pin.LOCAL)
        v_b = off.actInv(v_frame).vector
        return q_base, np.concatenate([v_b, self.phi_from_inverted(v[6:])])

    def inverted_state_from_ee(
        self,
        ee_pose: np.ndarray,
        phi: np.ndarray,
        ee_twist: np.ndarray | None = None,
        dphi: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Inverted state from end-effector pose/twist (LOCAL) and φ, φ̇ in URDF order and sign."""
        q = np.concatenate(
            [_check_pose(ee_pose, "ee_pose"), self.phi_to_inverted(self._check_n(phi, "phi"))]
        )
        if ee_twist is None:
            return q, None
        dphi = np.zeros(self.n) if dphi is None else self._check_n(dphi, "dphi")
        return q, np.concatenate(
            [check_vector(ee_twist, 6, "ee_twist"), self.phi_to_inverted(dphi)]
        )

    def random_state(
        self, rng: np.random.Generator, velocity_scale: float = 1.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """A random base-rooted state: φ within limits (±π where unlimited), any base pose."""
        lo = np.where(np.isfinite(self.limits.lower), self.limits.lower, -np.pi)
        hi = np.where(np.isfinite(self.limits.upper), self.limits.upper, np.pi)
        phi = rng.uniform(lo, hi)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        q = np.concatenate([rng.uniform(-1, 1, 3), quat, phi])
        v = velocity_scale * rng.normal(size=6 + self.n)
        return q, v

    def _check_n(self, x: np.ndarray, name: str) -> np.ndarray:
        return check_vector(x, self.n, name)


def _check_pose(pose: np.ndarray, name: str, tol: float = 1e-6) -> np.ndarray:
    p = check_vector(pose, 7, name)
    check_unit_quaternion(p[3:], name, tol)
    return p
