"""The momentum equation's regressor: linear in the parameters, no torque, no acceleration.

With no external wrench the system momentum is constant. On the inverted chain the first
six rows of ``H(q) v`` are the system momentum expressed in the root (end-effector) frame,
about its origin (Pinocchio LOCAL), eq. (4)'s ``L_e = H_e xdot_e + H_em phidot``; they are
linear in the uncertain parameters ``a`` (Property 1 applied to ``H v``)::

    L_e(q, v) = (H(q) v)[:6] = W0(q, v) + A(q, v) a                              (M1)

``W0`` is the momentum of the known links (it fixes the scale of ``a``), ``A`` (6, p) the
regressor of the uncertain bodies. :class:`ffadapt.dynamics.Regressor` already evaluates
both: ``regressor(v_r=0, a_r=v)`` gives ``H v = W + Yfull a`` and its first six rows are
(M1).

The momentum that stays constant is the *world* one, ``h = [l; L_O]`` (linear momentum, and
angular momentum about the world origin, both in world axes; what run files record as
``momentum``). With ``(R, p)`` the root's pose in the world, ``L_e = X(R, p) h`` where ``X``
is the dual (force) action of the inverse pose::

    X = [[R^T,          0  ],
         [-R^T [p]x,    R^T]]                                                    (M2)

so in world form the rows read ``X^-1 W0 + X^-1 A a = h`` with ``h`` constant: six more
unknowns when the momentum is not known, entering with the identity as regressor.

Frames: the root-frame form (M1) depends on the joint angles and on the twist only (``H``
does not depend on the root pose), so it needs no pose measurement; the world form also
uses the end-effector pose.

The first moment of mass. The linear momentum is the rate of ``sum_i m_i c_i``, the first
moment of the bodies' masses about the world origin (world axes), which is also linear in
``a``: each uncertain body contributes ``m p_b + R_b (m c)`` (its link frame's pose
``(R_b, p_b)`` in the world), the known links their own::

    g(q) = G0(q) + G(q) a = g0 + l t                                                (M3)

constant when the linear momentum ``l`` is zero. (M3) is a position-level identity: it needs
the poses only, no velocity, so it carries the information of the linear momentum without
the noise of a velocity estimated from positions (:func:`ffadapt.analysis.identify_run`,
``linear="first-moment"``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..dynamics.regressor import Regressor
from ..exceptions import ConfigError
from ..validation import check_type, check_unit_quaternion, check_vector

#: frames the rows can be expressed in (module docstring)
FRAMES = ("root", "world")


def world_to_root_momentum_map(root_pose: np.ndarray) -> np.ndarray:
    """``X`` (6, 6) of (M2): root-frame momentum ``L_e = X h`` from the world momentum ``h``.

    Args:
        root_pose: (7,) the root's (end-effector's) pose in the world, x y z [m] then
            qx qy qz qw.

    Returns:
        (6, 6) map from ``h = [l; L_O]`` (linear [kg m/s], angular about the world origin
        [kg m^2/s], world axes) to the momentum in the root frame about its origin.
    """
    pose = check_vector(root_pose, 7, "root_pose")
    check_unit_quaternion(pose[3:], "root_pose[3:7]")
    R = pin.Quaternion(pose[6], pose[3], pose[4], pose[5]).toRotationMatrix()
    X = np.zeros((6, 6))
    X[:3, :3] = X[3:, 3:] = R.T
    X[3:, :3] = -R.T @ pin.skew(pose[:3])
    return X


def root_to_world_momentum_map(root_pose: np.ndarray) -> np.ndarray:
    """``X^-1`` (6, 6): world momentum ``h = X^-1 L_e`` from the root-frame one (M2).

    ``X^-1 = [[R, 0], [[p]x R, R]]``, the dual action of the root's pose.
    """
    pose = check_vector(root_pose, 7, "root_pose")
    check_unit_quaternion(pose[3:], "root_pose[3:7]")
    R = pin.Quaternion(pose[6], pose[3], pose[4], pose[5]).toRotationMatrix()
    X_inv = np.zeros((6, 6))
    X_inv[:3, :3] = X_inv[3:, 3:] = R
    X_inv[3:, :3] = pin.skew(pose[:3]) @ R
    return X_inv


class MomentumRegressor:
    """Evaluates ``W0`` (6,) and ``A`` (6, p) of (M1) on the inverted chain.

    Args:
        regressor: the :class:`~ffadapt.dynamics.Regressor` of the robot (its uncertain
            links and parameter order define ``a``); shared with a controller it adds no
            Pinocchio work when :meth:`rows` is called with ``update=False`` right after the
            controller's own ``update`` at the same ``q``.
    """

    def __init__(self, regressor: Regressor) -> None:
        """Keep the regressor and a zero reference velocity."""
        check_type(regressor, Regressor, "regressor")
        self.regressor = regressor
        self.n_params = regressor.n_params
        self.nv = regressor.nv
        self._zeros = np.zeros(self.nv)
        # (M3): the known model (uncertain links massless) and the uncertain links' frames
        self._known = regressor.known_model
        self._known_data = self._known.createData()
        #: the known links' total mass [kg]
        self.known_mass = float(sum(inertia.mass for inertia in self._known.inertias))
        offsets = regressor.robot.link_offsets
        self._body_frames = tuple(
            (self._known.getFrameId(link), offsets.get(link)) for link in regressor.links
        )

    def rows(
        self, q: np.ndarray, v: np.ndarray, *, frame: str = "root", update: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(W0, A)`` of the momentum equation at the inverted-chain state ``(q, v)``.

        Args:
            q: (7+n,) end-effector pose in the world, then the inverted chain's joints.
            v: (6+n,) end-effector twist (LOCAL), then joint rates.
            frame: ``"root"`` (L_e = W0 + A a, eq. M1) or ``"world"`` (h = W0 + A a,
                ``X^-1`` of (M2) applied to both).
            update: call ``regressor.update(q, v)`` first; False reuses the last update,
                which must have been at this ``q`` (``H`` depends on ``q`` only).

        Returns:
            W0: (6,) known links' momentum [kg m/s, kg m^2/s].
            A: (6, p) regressor of the uncertain parameters.
        """
        if frame not in FRAMES:
            raise ConfigError(f"frame: {frame!r} is not one of {FRAMES}")
        if update:
            self.regressor.update(q, v)
        W, Yfull = self.regressor.regressor(self._zeros, v)
        W0, A = W[:6].copy(), Yfull[:6].copy()
        if frame == "world":
            X_inv = root_to_world_momentum_map(q[:7])
            W0, A = X_inv @ W0, X_inv @ A
        return W0, A

    def first_moment_rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(G0, G)`` of (M3) at the inverted-chain configuration ``q`` (7+n,).

        Returns:
            G0: (3,) the known links' first moment of mass about the world origin [kg m].
            G: (3, p) its regressor: ``[p_b, R_b, 0]`` per uncertain body (m, m c, inertia).
        """
        m, d = self._known, self._known_data
        q = np.asarray(q, dtype=float)
        com = pin.centerOfMass(m, d, q)
        pin.updateFramePlacements(m, d)
        G = np.zeros((3, self.n_params))
        for b, (frame_id, offset) in enumerate(self._body_frames):
            M = d.oMf[frame_id] if offset is None else d.oMf[frame_id] * offset
            G[:, 10 * b] = M.translation
            G[:, 10 * b + 1 : 10 * b + 4] = M.rotation
        return self.known_mass * com, G

    def run_rows(
        self, q: np.ndarray, v: np.ndarray, *, frame: str = "root"
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(W0, A)`` at every row of a state history.

        Args:
            q: (N, 7+n) inverted-chain configurations.
            v: (N, 6+n) inverted-chain velocities.
            frame: as for :meth:`rows`.

        Returns:
            W0: (N, 6); A: (N, 6, p).
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.ndim != 2 or v.ndim != 2 or q.shape[0] != v.shape[0] or v.shape[1] != self.nv:
            raise ConfigError(f"q, v: shapes {q.shape}, {v.shape} but expected (N, 7+n), (N, 6+n)")
        N = q.shape[0]
        W0 = np.empty((N, 6))
        A = np.empty((N, 6, self.n_params))
        for k in range(N):
            W0[k], A[k] = self.rows(q[k], v[k], frame=frame)
        return W0, A
