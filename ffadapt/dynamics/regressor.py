"""The exact regressor of the inverted chain's dynamics in the uncertain parameters.

For a state ``(q, v)`` and a reference velocity and acceleration ``v_r = [eta; phidot_r]``,
``a_r = [etadot; phiddot_r]`` (Property 1, eqs. 2-3, with Y the end-effector rows and Z the
joint rows as in the update law (13))::

    H(q) a_r + C(q, v) v_r = W + [Y; Z] a

with ``C`` Pinocchio's Coriolis matrix (``Hdot - 2C`` skew, ``C(q, v) v`` = nonlinear
effects), ``W`` the part of the known links and ``a`` the uncertain bodies' linear parameters
(:mod:`ffadapt.dynamics.parameters`).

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

Evaluation without per-call small-array algebra. The bracket is linear in ``alpha_k`` and
in the outer product ``v_k w_k^T`` (every quadratic term above is bilinear in ``(v_k, w_k)``),
and linear in the body's parameters ``pi_k = M_k a_k``. So the body's 6x10 regressor in the
coordinates ``a_k`` is one fixed linear map of ``z_k = [alpha_k; vec(v_k w_k^T)]`` (42
numbers), tabulated once: ``vec(Phi_k M_k) = T_k z_k`` with ``T_k`` (60 x 42). Likewise the
6x6 spatial inertia of ``M_k a_k`` is ``reshape(a_k G_k)`` with ``G_k = M_k^T [vec I(e_j)]``
(10 x 36). A call then costs a handful of matrix products, whatever the algebra inside.

The split follows the controller: :meth:`Regressor.set_reference_velocity` does what depends
on ``v_r`` only, :meth:`Regressor.set_reference_acceleration` forms the regressors for an
``a_r``, and :meth:`Regressor.effort` (``H a_r + C v_r`` for one parameter vector) and
:meth:`Regressor.regressor_transpose` (``[Y; Z]^T u``) use them without building ``[Y; Z]``.

Pinocchio facts used (pin 4.1, checked in the tests): ``computeCoriolisMatrix`` fills
``data.J``, ``data.dJ``, ``data.oMi`` and ``data.v`` exactly as
``computeJointJacobiansTimeVariation`` does, so ``getJointJacobian`` and
``getJointJacobianTimeVariation`` read them without another pass; the root free-flyer's LOCAL
Jacobian is ``[I_6 0]`` with zero time variation (used as such).

Frames: LOCAL (see :mod:`ffadapt.dynamics`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..robot.model import FreeFloatingRobot
from ..validation import check_type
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


def _motion_cross(x: np.ndarray) -> np.ndarray:
    """6x6 ``x x`` (motion cross product, linear part first)."""
    out = np.zeros((6, 6))
    out[:3, :3] = out[3:, 3:] = pin.skew(x[3:])
    out[:3, 3:] = pin.skew(x[:3])
    return out


def _bracket_tensor() -> np.ndarray:
    """``T`` (6, 42, 10), the bracket of a body as a tensor bilinear in motion and parameters.

    The bracket of a body with parameters ``pi`` is ``sum_{z,j} T[:, z, j] z_z pi_j`` for
    ``z = [alpha; vec(v w^T)]`` (row-major ``vec``).
    """
    T = np.zeros((6, 42, 10))
    for j, e in enumerate(np.eye(10)):
        I = spatial_inertia_matrix(e)
        T[:, :6, j] = I
        for a in range(6):
            X = _motion_cross(np.eye(6)[a])
            for b in range(6):
                y = np.eye(6)[b]
                # bilinear in (v, w) = (e_a, e_b): I (1/2 v x w) + 1/2 (v x* I w + w x* I v)
                Y = _motion_cross(y)
                T[:, 6 + 6 * a + b, j] = I @ (0.5 * X @ y) - 0.5 * (X.T @ (I @ y) + Y.T @ I[:, a])
    return T


class Regressor:
    """Evaluates ``W``, ``Y``, ``Z`` and the estimated inertia ``Ĥ`` for the inverted chain.

    One instance owns its Pinocchio ``Data`` and work buffers (not thread-safe); call
    :meth:`update` at a state, then any of:

    * :meth:`regressor` ``(W, [Y; Z])`` and :meth:`inertia` ``Ĥ``, any number of times;
    * :meth:`set_reference_velocity` ``v_r``, then :meth:`set_reference_acceleration` ``a_r``
      (as often as ``a_r`` changes), then :meth:`effort` and :meth:`regressor_transpose` —
      the controller's path, which never forms ``[Y; Z]``.

    Args:
        robot: the robot.
        uncertain_links: links whose ten parameters each are unknown, in the order of ``a``
            (default: base, then target — the paper's ``a = [a_base, a_target]``).
    """

    def __init__(
        self, robot: FreeFloatingRobot, uncertain_links: tuple[str, ...] | None = None
    ) -> None:
        """Build the known model (uncertain links massless), its ``Data`` and the work buffers."""
        check_type(robot, FreeFloatingRobot, "robot")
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
        self.H_known = np.zeros((self.nv, self.nv))
        self.C_known = np.zeros((self.nv, self.nv))

        nb, nv = len(self.bodies), self.nv
        # the root body (joint 1, the free flyer) has J = [I 0] and Jdot = 0 at every state
        self._moving = tuple((k, b.joint_id) for k, b in enumerate(self.bodies) if b.joint_id != 1)
        # rows 6k..6k+5: [J_k | Jdot_k] of body k, and J2 the (6 nb, nv) stack of the J_k
        # (kept contiguous too: numpy copies a strided operand before every product)
        self._JdJ = np.zeros((6 * nb, 2 * nv))
        self._J2 = np.zeros((6 * nb, nv))
        for k, b in enumerate(self.bodies):
            if b.joint_id == 1:
                self._JdJ[6 * k : 6 * k + 6, :6] = self._J2[6 * k : 6 * k + 6, :6] = np.eye(6)
        self._ar_vr = np.zeros(2 * nv)  # [a_r; v_r], so that [J | Jdot] [a_r; v_r] = alpha
        self._a_r, self._v_r = self._ar_vr[:nv], self._ar_vr[nv:]
        self._v_k = np.zeros(6 * nb)  # J_k v, at update
        self._w_k = np.zeros(6 * nb)  # J_k v_r
        self._v_col, self._w_row = self._v_k.reshape(nb, 6, 1), self._w_k.reshape(nb, 1, 6)
        self._z = np.zeros(42 * nb)  # [alpha_1..alpha_nb; vec(v_1 w_1^T)..vec(v_nb w_nb^T)]
        self._alpha = self._z[: 6 * nb]
        self._outer = self._z[6 * nb :].reshape(nb, 6, 6)
        T = _bracket_tensor()
        # rows (k, i, k', l) of the block diagonal of the Phi_k M_k; columns as z
        Tz = np.zeros((nb, 6, nb, 10, 42 * nb))
        G = np.zeros((10 * nb, 36 * nb))
        T_flat = np.array([spatial_inertia_matrix(e).ravel() for e in np.eye(10)])
        for k, b in enumerate(self.bodies):
            TM = np.einsum("izj,jl->ilz", T, b.M)  # (6, 10, 42): vec(Phi_k M_k) = TM z_k
            Tz[k, :, k, :, 6 * k : 6 * k + 6] = TM[:, :, :6]
            Tz[k, :, k, :, 6 * nb + 36 * k : 6 * nb + 36 * k + 36] = TM[:, :, 6:]
            G[10 * k : 10 * k + 10, 36 * k : 36 * k + 36] = b.M.T @ T_flat
        self._T = Tz.reshape(60 * nb * nb, 42 * nb)
        self._Phi_flat = np.zeros(60 * nb * nb)
        #: block diagonal (6 nb, 10 nb) of the Phi_k M_k at the last a_r
        self._Phi = self._Phi_flat.reshape(6 * nb, 10 * nb)
        #: vec of the bodies' spatial inertias = a G
        self._G = G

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
            pi = (
                model.inertias[body.joint_id].toDynamicParameters()
                + body.M @ a[10 * b : 10 * b + 10]
            )
            model.inertias[body.joint_id] = pin.Inertia.FromDynamicParameters(pi)
        return model

    # ------------------------------------------------------------------ evaluation
    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Compute the known-link matrices and the uncertain bodies' Jacobians at ``(q, v)``.

        The known-link inertia and Coriolis matrices, and the Jacobians of the uncertain
        bodies, at the inverted-chain state ``(q, v)``.

        Pinocchio work: ``crba``, ``computeCoriolisMatrix`` (which also leaves the joint
        Jacobians and their time variation in ``data``), and one ``getJointJacobian`` and
        ``getJointJacobianTimeVariation`` per uncertain body that is not the root.
        """
        m, d = self.known_model, self.data
        self.H_known = pin.crba(m, d, q)
        self.C_known = pin.computeCoriolisMatrix(m, d, q, v)
        nv = self.nv
        for k, jid in self._moving:
            rows = self._JdJ[6 * k : 6 * k + 6]
            rows[:, :nv] = self._J2[6 * k : 6 * k + 6] = pin.getJointJacobian(m, d, jid, pin.LOCAL)
            rows[:, nv:] = pin.getJointJacobianTimeVariation(m, d, jid, pin.LOCAL)
        np.dot(self._J2, v, out=self._v_k)

    def set_reference_velocity(self, v_r: np.ndarray) -> None:
        """Form the body terms that depend on ``v_r`` only.

        These are ``w_k = J_k v_r`` and the outer products ``v_k w_k^T``; call after
        :meth:`update`, before :meth:`set_reference_acceleration`.
        """
        self._v_r[:] = v_r
        np.dot(self._J2, self._v_r, out=self._w_k)
        np.multiply(self._v_col, self._w_row, out=self._outer)

    def set_reference_acceleration(self, a_r: np.ndarray) -> None:
        """Form the body regressors ``Phi_k M_k`` for ``a_r`` (at the ``v_r`` set last)."""
        self._a_r[:] = a_r
        np.dot(self._JdJ, self._ar_vr, out=self._alpha)  # alpha_k = J_k a_r + Jdot_k v_r
        np.dot(self._T, self._z, out=self._Phi_flat)

    def effort(self, a: np.ndarray) -> np.ndarray:
        """``H(a) a_r + C(a) v_r = W + [Y; Z] a`` (6+n,) [N, N m].

        At the ``v_r``, ``a_r`` set last.
        """
        # W + sum_k J_k^T Phi_k M_k a_k
        return (
            self.H_known.dot(self._a_r)
            + self.C_known.dot(self._v_r)
            + self._J2.T.dot(self._Phi.dot(a))
        )

    def regressor_transpose(self, u: np.ndarray) -> np.ndarray:
        """``[Y; Z]^T u`` (p,) at the ``v_r``, ``a_r`` set last, for ``u`` (6+n,)."""
        # column block k of [Y; Z] is J_k^T Phi_k M_k
        return self._Phi.T.dot(self._J2.dot(u))

    def regressor(self, v_r: np.ndarray, a_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(W, Yfull)`` with ``H a_r + C v_r = W + Yfull @ a`` at the last :meth:`update`.

        Returns:
            W: (6+n,) known-link part [N, N m].
            Yfull: (6+n, 10 k) regressor; ``Y = Yfull[:6]`` (end-effector rows),
            ``Z = Yfull[6:]`` (joint rows).
        """
        v_r = np.asarray(v_r, dtype=float)
        a_r = np.asarray(a_r, dtype=float)
        self.set_reference_velocity(v_r)
        self.set_reference_acceleration(a_r)
        W = self.H_known @ a_r + self.C_known @ v_r
        return W, self._J2.T @ self._Phi

    def body_inertias(self, a: np.ndarray) -> np.ndarray:
        """(k, 6, 6) spatial inertias of the uncertain bodies' parameters ``a`` (any value).

        Each is expressed in its body's joint frame.
        """
        return self._G.T.dot(a).reshape(len(self.bodies), 6, 6)

    def inertia_derivatives(self, rows: int | None = None) -> np.ndarray:
        """``dH/da_i`` (p, rows, 6+n): the first ``rows`` rows (default all) of each column's term.

        ``H(a) = H_known + sum_i a_i dH/da_i`` (H is linear in ``a``), at the state of the last
        :meth:`update`: ``dH/da_i = J_k^T I_k(e_i) J_k`` for the body ``k`` that parameter
        ``i`` belongs to. Equal to ``inertia(e_i) - H_known`` to round-off, in one product.
        """
        nb, nv = len(self.bodies), self.nv
        r = nv if rows is None else int(rows)
        J = self._J2.reshape(nb, 6, nv)
        # the basis inertias of body k: I_k(e_i) for its ten parameters i (block diagonal)
        G = self._G.reshape(nb, 10, nb, 6, 6)  # G[k', j, k] is nonzero for k' == k only
        out = np.empty((10 * nb, r, nv))
        for k in range(nb):
            Ik = G[k, :, k]  # (10, 6, 6)
            np.matmul(J[k, :, :r].T, np.matmul(Ik, J[k]), out=out[10 * k : 10 * (k + 1)])
        return out

    def inertia(self, a: np.ndarray) -> np.ndarray:
        """``H(q)`` (6+n, 6+n) with the uncertain parameters ``a`` (any value, physical or not).

        At the state of the last :meth:`update`.
        """
        # H_known + sum_k J_k^T I_k J_k, all bodies in one product: J2^T [I_1 J_1; I_2 J_2; ...]
        nb = len(self.bodies)
        IJ = np.matmul(self.body_inertias(a), self._J2.reshape(nb, 6, self.nv))
        return self.H_known + self._J2.T.dot(IJ.reshape(6 * nb, self.nv))
