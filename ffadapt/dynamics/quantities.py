"""The dynamic quantities of §II of the paper, from Pinocchio, on the inverted chain.

With generalised velocity ``v = [xdot_e; phidot]`` (inverted chain, see :mod:`ffadapt.robot.model`)
the equations of motion (1) read ``H vdot + c v = [F_e; tau] + J_b^T F_b`` with

* ``H = [[H_e, H_em], [H_em^T, H_m]]`` the joint-space inertia (CRBA),
* ``c = [[c_e, c_em], [c_me, c_m]]`` Pinocchio's Coriolis matrix (``computeCoriolisMatrix``),
  for which ``Hdot - 2c`` is skew (Property 3). The paper writes the lower-left block as
  ``c_em^T``; for a Coriolis matrix with Property 3 it is in general *not* the transpose of
  the upper-right block, so it is named ``c_me`` here.

Frames: LOCAL throughout. ``xdot_e`` is the end-effector twist in the end-effector frame
(linear velocity of its origin, then angular velocity), so ``H_e``, ``H_em``, ``L_e`` (eq. 4)
and ``J*_e`` (eq. 5) are expressed in the end-effector frame about its origin; ``J_b`` and
``J*_b`` (eq. 6) give the base twist in the base link frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..robot.model import FreeFloatingRobot
from ..validation import check_type, check_vector


@dataclass
class Dynamics:
    """Dynamic quantities at one state (shapes for ``n`` joints).

    Attributes:
        H: (6+n, 6+n) inertia matrix [kg, kg m, kg m^2] (Property 2).
        H_e: (6, 6) end-effector block.
        H_em: (6, n) coupling inertia.
        H_m: (n, n) arm block.
        C: (6+n, 6+n) Coriolis matrix, ``C v`` = Pinocchio's nonlinear effects.
        c_e, c_em, c_me, c_m: its blocks (6x6, 6xn, nx6, nxn).
        J_star_e: (6, n) generalised Jacobian ``-H_e^{-1} H_em`` (eq. 5).
        L_e: (6,) total momentum about the end-effector, end-effector frame (eq. 4)
            [kg m/s, kg m^2/s].
        H_star: (n, n) reduced inertia ``H_m - H_em^T H_e^{-1} H_em`` (eq. 6).
        c_star: (n,) reduced nonlinear term (eq. 7).
        J_b: (6, 6+n) base Jacobian ``[J_e, J_m]`` (base twist in the base frame).
        J_star_b: (6, n) generalised Jacobian of the base ``J_m - J_e H_e^{-1} H_em`` (eq. 6).
    """

    H: np.ndarray
    H_e: np.ndarray
    H_em: np.ndarray
    H_m: np.ndarray
    C: np.ndarray
    c_e: np.ndarray
    c_em: np.ndarray
    c_me: np.ndarray
    c_m: np.ndarray
    J_star_e: np.ndarray
    L_e: np.ndarray
    H_star: np.ndarray
    c_star: np.ndarray
    J_b: np.ndarray
    J_star_b: np.ndarray


def compute_dynamics(
    robot: FreeFloatingRobot,
    q: np.ndarray,
    v: np.ndarray,
    model: pin.Model | None = None,
    data: pin.Data | None = None,
) -> Dynamics:
    """All §II quantities at the inverted-chain state ``(q, v)``.

    Args:
        robot: the robot (its inverted model is used unless ``model`` is given).
        q: (7+n,) inverted-chain configuration (end-effector pose, φ').
        v: (6+n,) inverted-chain velocity (end-effector twist LOCAL, φ̇').
        model: another Pinocchio model of the same structure (e.g. with estimated
            inertias), used instead of the inverted model.
        data: the Pinocchio data of ``model`` (default: the robot's own inverted data, or
            new data for a given ``model``).
    """
    check_type(robot, FreeFloatingRobot, "robot")
    m = robot.inverted_model if model is None else model
    d = (robot.inverted_data if model is None else m.createData()) if data is None else data
    q = check_vector(q, m.nq, "q")
    v = check_vector(v, m.nv, "v")
    H = pin.crba(m, d, q).copy()
    H = np.triu(H) + np.triu(H, 1).T
    C = pin.computeCoriolisMatrix(m, d, q, v).copy()
    H_e, H_em, H_m = H[:6, :6], H[:6, 6:], H[6:, 6:]
    c_e, c_em, c_me, c_m = C[:6, :6], C[:6, 6:], C[6:, :6], C[6:, 6:]
    He_inv_Hem = np.linalg.solve(H_e, H_em)
    J_star_e = -He_inv_Hem
    L_e = H[:6] @ v
    H_star = H_m - H_em.T @ He_inv_Hem
    xdot_e, phidot = v[:6], v[6:]
    He_inv = np.linalg.inv(H_e)
    c_star = (c_m - H_em.T @ He_inv @ c_em) @ phidot + (c_me - H_em.T @ He_inv @ c_e) @ xdot_e
    pin.computeJointJacobians(m, d, q)
    fid = m.getFrameId(robot.base_link)
    J_frame = pin.getFrameJacobian(m, d, fid, pin.LOCAL)
    off = robot.link_offsets[robot.base_link]
    J_b = off.inverse().toActionMatrix() @ J_frame
    J_star_b = J_b[:, 6:] - J_b[:, :6] @ He_inv_Hem
    return Dynamics(
        H=H,
        H_e=H_e,
        H_em=H_em,
        H_m=H_m,
        C=C,
        c_e=c_e,
        c_em=c_em,
        c_me=c_me,
        c_m=c_m,
        J_star_e=J_star_e,
        L_e=L_e,
        H_star=H_star,
        c_star=c_star,
        J_b=J_b,
        J_star_b=J_star_b,
    )


def spatial_momentum_world(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """(6,) total momentum in the world frame (any free-flyer model of the robot).

    Linear [kg m/s], then angular about the world origin [kg m^2/s].
    """
    pin.forwardKinematics(model, data, q, v)
    h = np.zeros(6)
    for jid in range(1, model.njoints):
        f = data.oMi[jid].act(model.inertias[jid] * data.v[jid])
        h += f.vector
    return h


def kinetic_energy(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> float:
    """Kinetic energy [J]."""
    return float(pin.computeKineticEnergy(model, data, q, v))


def center_of_mass(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Whole-body centre of mass in the world [m]."""
    return np.asarray(pin.centerOfMass(model, data, q)).copy()
