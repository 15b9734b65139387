"""The exact regressor of the inverted chain's dynamics in the uncertain parameters.

For a state ``(q, v)`` and a reference velocity and acceleration ``v_r = [eta; phidot_r]``,
``a_r = [etadot; phiddot_r]`` (Property 1, eqs. 2-3, with Y the end-effector rows and Z the
joint rows as in the update law (13))::

    H(q) a_r + C(q, v) v_r = W + [Y; Z] a

with ``C`` Pinocchio's Coriolis matrix (``Hdot - 2C`` skew, ``C(q, v) v`` = nonlinear
effects), ``W`` the part of the known links and ``a`` the uncertain bodies' linear parameters
(:mod:`ffadapt.parameters`).

How: Pinocchio's Coriolis matrix is ``C(q, v) = sum_k J_k^T [I_k Jdot_k + 1/2 (v_k x* I_k
- (I_k v_k) x^ + I_k v_k x) J_k]`` over bodies k (LOCAL joint Jacobians ``J_k``, body
velocities ``v_k = J_k v``). With ``w_k = J_k v_r`` and ``alpha_k = J_k a_r + Jdot_k v_r``, body
k contributes::

    J_k^T [ I_k (alpha_k + 1/2 v_k x w_k) + 1/2 (v_k x* I_k w_k + w_k x* I_k v_k) ]

which is linear in body k's parameters. In terms of Pinocchio's ``bodyRegressor(v, a)`` (the
6x10 matrix of ``I a + v x* I v``) the bracket is ``bodyRegressor(0, alpha_k + 1/2 v_k x w_k)
+ 1/4 [bodyRegressor(v_k + w_k, 0) - bodyRegressor(v_k - w_k, 0)]`` (polarisation). Only the
uncertain bodies need columns; the known links go through ``crba`` and
``computeCoriolisMatrix`` on a model in which the uncertain links are massless.

Frames: LOCAL (see :mod:`ffadapt.dynamics`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .model import FreeFloatingRobot
from .parameters import link_parameters, spatial_inertia_matrix, transform_matrix


@dataclass(frozen=True)
class UncertainBody:
    """One uncertain link: the Pinocchio joint whose body holds it and the parameter map.

    Attributes:
        link: URDF link name.
        joint_id: Pinocchio joint id (inverted model) of the body the link is merged into.
        M: (10, 10) map from the link's parameters (its own frame) to the joint frame.
    """

    link: str
    joint_id: int
    M: np.ndarray


class Regressor:
    """Evaluates ``W``, ``Y``, ``Z`` and the estimated inertia ``Ĥ`` for the inverted chain.

    One instance owns its Pinocchio ``Data``; call :meth:`update` at a state, then
    :meth:`regressor` and :meth:`inertia` any number of times.

    Args:
        robot: the robot.
        uncertain_links: links whose ten parameters each are unknown, in the order of ``a``
            (default: base, then target — the paper's ``a = [a_base, a_target]``).
    """

    def __init__(self, robot: FreeFloatingRobot, uncertain_links: tuple[str, ...] | None = None):
        if uncertain_links is None:
            if robot.target_link is None:
                uncertain_links = (robot.base_link,)
            else:
                uncertain_links = (robot.base_link, robot.target_link)
        self.robot = robot
        self.links = tuple(uncertain_links)
        self.n_params = 10 * len(self.links)
        #: the known part: the inverted model with the uncertain links massless
        self.known_model = robot.inverted_model_without(self.links)
        self.data = self.known_model.createData()
        self.nv = self.known_model.nv
        bodies = []
        for link in self.links:
            frame = self.known_model.frames[self.known_model.getFrameId(link)]
            X = frame.placement
            if link in robot.link_offsets:  # a path link: its frame moved in the inverted chain
                X = X * robot.link_offsets[link]
            bodies.append(UncertainBody(link, int(frame.parentJoint), transform_matrix(X)))
        self.bodies = tuple(bodies)
        self._zero = pin.Motion.Zero()
        self.H_known = np.zeros((self.nv, self.nv))
        self.C_known = np.zeros((self.nv, self.nv))
        self._J: list[np.ndarray] = []
        self._dJ: list[np.ndarray] = []
        self._v: np.ndarray | None = None

    # ------------------------------------------------------------------ parameters
    def parameters_from_urdf(self) -> np.ndarray:
        """The uncertain links' parameters as written in the robot's URDF (each in its frame)."""
        by_name = {link.name: link for link in self.robot.urdf.robot.links}
        return np.concatenate([link_parameters(by_name[name]) for name in self.links])

    def model_with(self, a: np.ndarray) -> pin.Model:
        """A copy of the inverted model whose uncertain links carry the parameters ``a``.

        The combined bodies must be physical (positive mass), as for a plant model.
        """
        model = self.known_model.copy()
        a = np.asarray(a, dtype=float)
        for b, body in enumerate(self.bodies):
            pi = model.inertias[body.joint_id].toDynamicParameters() + body.M @ a[10 * b : 10 * b + 10]
            model.inertias[body.joint_id] = pin.Inertia.FromDynamicParameters(pi)
        return model

    # ------------------------------------------------------------------ evaluation
    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Compute the known-link inertia and Coriolis matrices and the uncertain bodies'
        Jacobians at the inverted-chain state ``(q, v)``."""
        m, d = self.known_model, self.data
        self.H_known = pin.crba(m, d, q)
        self.C_known = pin.computeCoriolisMatrix(m, d, q, v)
        pin.computeJointJacobiansTimeVariation(m, d, q, v)
        self._J = [pin.getJointJacobian(m, d, b.joint_id, pin.LOCAL) for b in self.bodies]
        self._dJ = [pin.getJointJacobianTimeVariation(m, d, b.joint_id, pin.LOCAL) for b in self.bodies]
        self._v = np.asarray(v, dtype=float)

    def regressor(self, v_r: np.ndarray, a_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(W, Yfull)`` with ``H a_r + C v_r = W + Yfull @ a`` at the last :meth:`update`.

        Returns:
            W: (6+n,) known-link part [N, N m].
            Yfull: (6+n, 10 k) regressor; ``Y = Yfull[:6]`` (end-effector rows),
            ``Z = Yfull[6:]`` (joint rows).
        """
        v = self._v
        W = self.H_known @ a_r + self.C_known @ v_r
        Yfull = np.zeros((self.nv, self.n_params))
        for b, (body, J, dJ) in enumerate(zip(self.bodies, self._J, self._dJ)):
            vk = pin.Motion(J @ v)
            wk = pin.Motion(J @ v_r)
            alpha = pin.Motion(J @ a_r + dJ @ v_r) + 0.5 * vk.cross(wk)
            Phi = pin.bodyRegressor(self._zero, alpha) + 0.25 * (
                pin.bodyRegressor(vk + wk, self._zero) - pin.bodyRegressor(vk - wk, self._zero)
            )
            Yfull[:, 10 * b : 10 * b + 10] = J.T @ (Phi @ body.M)
        return W, Yfull

    def inertia(self, a: np.ndarray) -> np.ndarray:
        """``H(q)`` with the uncertain parameters ``a`` (any value, physical or not), at the
        last :meth:`update`."""
        H = self.H_known.copy()
        for b, (body, J) in enumerate(zip(self.bodies, self._J)):
            I = spatial_inertia_matrix(body.M @ a[10 * b : 10 * b + 10])
            H += J.T @ I @ J
        return H
