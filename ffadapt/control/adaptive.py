"""The paper's acceleration-free adaptive controller (eqs. 9-14), on the inverted chain.

Read beside §III-A. Notation: ``eta``/``etadot`` reference output velocity and acceleration
(9), ``s`` reference error (10), ``phidot_r``/``phiddot_r`` joint reference (11), ``tau``
(12), ``a_hat`` and its rate (13), ``s_q`` (14). Hatted matrices (``H_hat``) are the model
with the current estimate ``a_hat``: ``H_hat a_r + C_hat v_r = W + [Y; Z] a_hat``
(:mod:`ffadapt.dynamics.regressor`), so the estimated model is never built, only its regressor.

Frames. The paper writes (9)-(10) in the inertial frame; so does this class (``*_w``). The
model is Pinocchio's LOCAL one (end-effector frame), so ``eta`` is mapped with its exact
derivative, ``eta_L = R^T eta_w`` and ``etadot_L = R^T etadot_w - omega_L x eta_L``
(blockwise), and the Cartesian gain becomes ``R^T Λ R`` (identical for the paper's Λ = 0.3 I).

Two readings of (11):

* ``"exact"`` (default): ``phidot_r`` is a controller state, integrated from ``phiddot_r``
  and initialised by (11b); (11a) uses ``c_em phidot_r``. Then ``a_r = d/dt v_r`` holds
  exactly and ``V = 1/2 s_full^T H s_full + 1/2 ã^T Γ ã`` has ``Vdot = -s^T Λ s - s_q^T Λ_q s_q``
  (DLS damping aside), the paper's (20). This is the default because it is the reading for
  which the stability proof holds; the tests check it.
* ``"printed"``: (11) as printed — ``phidot_r = -H_em^+ H_e eta`` algebraic and (11a) with the
  measured ``phidot``. ``phiddot_r`` is then not the derivative of ``phidot_r`` and there is
  no Lyapunov guarantee; offered to compare with the paper's text.

The damped least-squares inverse ``H_em^+ = H_em^T (H_em H_em^T + λ² I)^-1`` leaves a residual
``λ² (H_em H_em^T + λ² I)^-1 r`` in (11a) (``r`` the right-hand side), so ``Vdot`` is exact only
for λ = 0 and perturbed by O(λ² / σ_min(H_em)²) otherwise.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from ..dynamics.orientation import orientation_error, orientation_error_rate
from ..dynamics.regressor import Regressor
from ..exceptions import ConfigError, SingularityError, StateError
from ..robot.model import FreeFloatingRobot
from ..validation import check_type, check_unit_quaternion, check_vector, real
from .controller import Controller, ControlOutput
from .gains import Gains
from .signals import Measurement, Reference

READINGS = ("exact", "printed")


def _blockwise(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``diag(M, M) x`` for a 3x3 ``M`` and a 6-vector ``x`` (linear, then angular block)."""
    return (x.reshape(2, 3) @ M.T).ravel()


class AdaptiveController(Controller):
    """Eqs. (9)-(14). The non-adaptive baseline is ``adapt=False`` (estimates frozen).

    Args:
        robot: the robot (its inverted chain gives the structure; its link masses of the
            uncertain bodies are *not* used — the controller only knows ``a_hat0``).
        gains: :class:`~ffadapt.control.gains.Gains`.
        a_hat0: (p,) initial estimate of the uncertain parameters (the planned model).
        adapt: integrate the update law (13); False freezes ``a_hat`` at ``a_hat0``.
        reading: ``"exact"`` or ``"printed"`` (module docstring).
        dls_damping: λ of the damped least-squares inverse of ``H_em_hat`` [kg m]; 0 gives
            the exact pseudo-inverse and raises :class:`SingularityError` when
            ``H_em_hat`` is rank deficient.
        nullspace_gain: K_n >= 0 [1/s] of an optional null-space term
            ``N K_n (phidot_c - phidot_r)`` added to ``phiddot_r`` (``N = I - H_em^+ H_em``);
            it leaves ``H_em phiddot_r`` and so ``Vdot`` unchanged. In the exact reading it
            regulates the null-space part of the integrated ``phidot_r``, which eqs. (9)-(14)
            leave free to drift. Default 0 (the paper's controller).
        centering_gain: K_c >= 0 [rad^2/s] of the joint-centring rate
            ``phidot_c = -K_c W (φ' - φ'_mid)``, W = diag(1 / half-range²) (unlimited joints:
            weight 0), used by the null-space term. Default 0 (pure damping ``-K_n phidot_r``).
        regressor: a :class:`~ffadapt.dynamics.regressor.Regressor` to reuse (built if None).

    Attributes:
        centering_mid: (n,) middle of each joint's range, inverted chain's coordinates [rad]
            (0 for an unlimited joint).
        centering_weight: (n,) 1 / half-range² of each joint [1/rad²] (0 for an unlimited
            joint), the W of the joint-centring rate.

    State: ``[a_hat (p), phidot_r (n)]`` in the exact reading, ``[a_hat]`` in the printed one.
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        gains: Gains,
        a_hat0: np.ndarray,
        *,
        adapt: bool = True,
        reading: str = "exact",
        dls_damping: float = 1e-6,
        nullspace_gain: float = 0.0,
        centering_gain: float = 0.0,
        regressor: Regressor | None = None,
    ) -> None:
        """Check the arguments and gain shapes; precompute the joint-centring middle and weight."""
        check_type(robot, FreeFloatingRobot, "robot")
        check_type(gains, Gains, "gains")
        if reading not in READINGS:
            raise ConfigError(f"reading: {reading!r} is not one of {READINGS}")
        dls_damping = real(dls_damping, "dls_damping")
        nullspace_gain = real(nullspace_gain, "nullspace_gain")
        centering_gain = real(centering_gain, "centering_gain")
        if not (np.isfinite(dls_damping) and dls_damping >= 0.0):
            raise ConfigError(f"dls_damping: {dls_damping} must be finite and >= 0")
        if not (np.isfinite(nullspace_gain) and nullspace_gain >= 0.0):
            raise ConfigError(f"nullspace_gain: {nullspace_gain} must be finite and >= 0")
        self.robot = robot
        self.regressor = Regressor(robot) if regressor is None else regressor
        self.n = robot.n
        self.p = self.regressor.n_params
        if gains.Lambda_q.shape != (self.n, self.n) or gains.Gamma_inv.shape != (self.p, self.p):
            raise ConfigError(
                f"gains: they are for n={gains.n}, p={gains.n_params}; "
                f"the robot has n={self.n}, p={self.p}"
            )
        self.gains = gains
        self._Gamma = gains.Gamma
        self.a_hat0 = check_vector(a_hat0, self.p, "a_hat0").copy()
        self.adapt = bool(adapt)
        self.reading = reading
        self.dls_damping = float(dls_damping)
        self.nullspace_gain = float(nullspace_gain)
        if not (np.isfinite(centering_gain) and centering_gain >= 0.0):
            raise ConfigError(f"centering_gain: {centering_gain} must be finite and >= 0")
        self.centering_gain = float(centering_gain)
        # joint-range middle and weight 1/half-range² in the inverted chain's coordinates
        # (φ' = -reversed(φ)); unlimited joints get weight 0
        lo, hi = -robot.limits.upper[::-1], -robot.limits.lower[::-1]
        finite = np.isfinite(lo) & np.isfinite(hi)
        with np.errstate(invalid="ignore"):  # -inf + inf of an unlimited joint, masked
            self.centering_mid = np.where(finite, 0.5 * (lo + hi), 0.0)
        half = np.where(finite, 0.5 * (hi - lo), 1.0)
        self.centering_weight = np.where(finite, 1.0 / half**2, 0.0)
        self._zeros_n = np.zeros(self.n)

    # ------------------------------------------------------------------ interface
    def state_size(self) -> int:
        """Size of the state: p (``a_hat``), plus n (``phidot_r``) in the exact reading."""
        return self.law_state_size

    @property
    def law_state_size(self) -> int:
        """Size of the state of eqs. (9)-(14) alone: what :meth:`compute` takes.

        A subclass that keeps more state (an estimator, a filter) calls
        ``super().compute`` with this many entries of its own state.
        """
        return self.p + (self.n if self.reading == "exact" else 0)

    def lyapunov_weight(self, state: np.ndarray) -> np.ndarray:
        """Γ = (Γ⁻¹)⁻¹ (p, p): the exact reading certifies ``V`` with ``1/2 ã^T Γ ã``."""
        return self._Gamma

    def parameter_estimate(self, state: np.ndarray) -> np.ndarray:
        """(p,) the estimate ``a_hat``, the first ``p`` entries of ``state``."""
        return state[: self.p]

    def initial_state(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """``[a_hat0, phidot_r(0)]`` with ``phidot_r(0) = -H_em^+ H_e eta(0)`` (11b)."""
        q, v = self.check_measurement(measurement)
        eta_L, _, _, _ = self._output_reference(q, v, reference)
        if self.reading == "printed":
            return self.a_hat0.copy()
        self.regressor.update(q, v)
        H_hat = self.regressor.inertia(self.a_hat0)
        phidot_r0 = -self._dls_solve(H_hat[:6, 6:], H_hat[:6, :6].dot(eta_L))
        return np.concatenate([self.a_hat0, phidot_r0])

    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        """Torque (12) and the state's rate: that of ``a_hat`` (13), then ``phiddot_r`` (11a).

        Computes ``eta``, ``etadot`` and ``s`` (9)-(10) from the measured pose and twist and the
        reference, ``phidot_r`` (11b, or the state in the exact reading) and ``phiddot_r``
        (11a, with the DLS inverse and the optional null-space term), ``s_q`` (14), the
        torque (12) and the update law (13), all with the estimated model of ``a_hat``.

        Args:
            measurement: the inverted chain's measured ``q`` (7+n) and ``v`` (6+n).
            reference: desired end-effector pose, twist and acceleration (world frame).
            state: ``[a_hat (p), phidot_r (n)]`` in the exact reading, ``[a_hat]`` in the
                printed one.

        Returns:
            ``tau`` (n,) in URDF order and sign [N m]; ``state_derivative`` — the rate of
            ``a_hat`` (zero when ``adapt`` is False), then ``phiddot_r`` in the exact
            reading; ``reference_velocity`` ``v_r = [eta; phidot_r]`` (LOCAL); ``a_hat``, the
            estimate the torque used.

        Raises:
            StateError: a measurement, reference or state of the wrong shape, non-finite, or
                with a quaternion that is not of unit norm.
            SingularityError: ``H_em_hat`` is rank deficient and ``dls_damping`` is 0.
        """
        p = self.p
        q, v = self.check_measurement(measurement)
        state = check_vector(state, self.law_state_size, "state")
        a_hat = state[:p]
        phidot = v[6:]

        # (9), (10): reference output velocity/acceleration and reference error, LOCAL frame
        # (s itself enters only through [s; s_q] = v_r - v below)
        eta, etadot, _, Lambda_s = self._output_reference(q, v, reference)

        R = self.regressor
        R.update(q, v)
        H_hat = R.inertia(a_hat)
        H_em = H_hat[:6, 6:]

        # (11): joint reference velocity and acceleration
        if self.reading == "exact":
            phidot_r = state[p:]
        else:
            phidot_r = -self._dls_solve(H_em, H_hat[:6, :6].dot(eta))  # (11b)
        v_r = np.concatenate([eta, phidot_r])
        a_r = np.concatenate([etadot, self._zeros_n])  # [etadot; 0] until phiddot_r is known
        # b = H_hat [etadot; 0] + C_hat v_r; its top rows are H_e etadot + c_e eta + c_em phidot_r
        R.set_reference_velocity(v_r)
        R.set_reference_acceleration(a_r)
        b = R.effort(a_hat)
        if self.reading == "exact":
            rhs = b[:6]
        else:  # (11a) as printed: c_em with the measured phidot
            R.set_reference_velocity(np.concatenate([eta, phidot]))
            R.set_reference_acceleration(a_r)
            rhs = R.effort(a_hat)[:6]
            R.set_reference_velocity(v_r)
        if self.nullspace_gain > 0.0:
            # null-space term N K_n (phidot_c - phidot_r), N = I - H_em^+ H_em, phidot_c the
            # joint-centring rate; both right-hand sides in one solve (N y = y - H_em^+ H_em y)
            y = self._centering_rate(q) - phidot_r
            X = self._dls_solve(H_em, np.column_stack([rhs + Lambda_s, H_em.dot(y)]))
            phiddot_r = -X[:, 0] + self.nullspace_gain * (y - X[:, 1])
        else:
            phiddot_r = -self._dls_solve(H_em, rhs + Lambda_s)  # (11a)
        a_r[6:] = phiddot_r

        # (14) and (12): tau = H_em^T etadot + H_m phiddot_r + c_me eta + c_m phidot_r + Λ_q s_q
        s_q = phidot_r - phidot
        tau_inv = b[6:] + H_hat[6:, 6:].dot(phiddot_r) + self._Lambda_q_inverted().dot(s_q)

        # (13): adaptation law, a_hat_dot = Γ⁻¹ (Y^T s + Z^T s_q)  (= -d/dt ã), [Y; Z] at a_r;
        # [s; s_q] = v_r - v
        if self.adapt:
            R.set_reference_acceleration(a_r)
            a_hat_dot = self.gains.Gamma_inv.dot(R.regressor_transpose(v_r - v))
        else:
            a_hat_dot = np.zeros(p)
        dstate = a_hat_dot if self.reading == "printed" else np.concatenate([a_hat_dot, phiddot_r])
        return ControlOutput(
            tau=self.robot.phi_from_inverted(tau_inv),
            state_derivative=dstate,
            reference_velocity=v_r,
            a_hat=a_hat,
        )

    # ------------------------------------------------------------------ pieces
    def check_measurement(self, m: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """``(q, v)`` of a measurement, checked: shapes, finite, unit quaternion.

        Raises:
            StateError: naming ``measurement.q`` or ``measurement.v``.
        """
        if not isinstance(m, Measurement):
            raise StateError("measurement", f"expected a Measurement, got {type(m).__name__}")
        q = check_vector(m.q, 7 + self.n, "measurement.q")
        v = check_vector(m.v, 6 + self.n, "measurement.v")
        check_unit_quaternion(q[3:7], "measurement.q[3:7]")
        return q, v

    def _Lambda_q_inverted(self) -> np.ndarray:
        """Λ_q on the inverted chain: Λ_q reversed in both indices.

        Λ_q is given in URDF joint order; (12) is written on the inverted chain, whose joints
        are reversed with opposite sign (τ' = -rev(τ), s_q' = -rev(s_q)), so the gain there is
        Λ_q reversed in both indices (the signs cancel).
        """
        return self.gains.Lambda_q[::-1, ::-1]

    def _output_reference(
        self, q: np.ndarray, v: np.ndarray, ref: Reference
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(9)-(10) in the world frame, returned in the LOCAL frame with exact derivative.

        Returns ``eta_L``, ``etadot_L``, ``s_L`` and the Cartesian term ``R^T Λ s_w``, each
        (6,)::

            eta_w    = twist_d + K_v x_tilde,        x_tilde = [p_d - p; e_o]       (9)
            etadot_w = accel_d + K_v xdot_tilde,     xdot_tilde = d/dt x_tilde
            s_w      = eta_w - xdot_w                                               (10)

        with ``xdot_w`` the measured twist in the world frame and ``e_o`` the quaternion
        error of §III-A (its exact rate from the measured angular velocity); then
        ``eta_L = R^T eta_w`` and ``etadot_L = R^T etadot_w - omega_L x eta_L`` on each
        3-block.
        """
        if not isinstance(ref, Reference):
            raise StateError("reference", f"expected a Reference, got {type(ref).__name__}")
        pose_d = check_vector(ref.pose, 7, "reference.pose")
        check_unit_quaternion(pose_d[3:], "reference.pose[3:7]")
        twist_d = check_vector(ref.twist, 6, "reference.twist")
        accel_d = check_vector(ref.accel, 6, "reference.accel")
        K_v, Lambda = self.gains.K_v, self.gains.Lambda
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        xdot_w = _blockwise(R, v[:6])  # world-frame velocity of the origin, angular velocity
        e_o = orientation_error(q[3:7], pose_d[3:])
        de_o = orientation_error_rate(q[3:7], pose_d[3:], xdot_w[3:], twist_d[3:])
        x_tilde = np.concatenate([pose_d[:3] - q[:3], e_o])
        xdot_tilde = np.concatenate([twist_d[:3] - xdot_w[:3], de_o])
        eta_w = twist_d + K_v @ x_tilde  # (9)
        etadot_w = accel_d + K_v @ xdot_tilde
        s_w = eta_w - xdot_w  # (10)
        eta = _blockwise(R.T, eta_w)
        etadot = _blockwise(R.T, etadot_w) - _blockwise(pin.skew(v[3:6]), eta)  # ω_L x η_L
        return eta, etadot, eta - v[:6], _blockwise(R.T, Lambda @ s_w)

    def _centering_rate(self, q: np.ndarray) -> np.ndarray:
        """``phidot_c = -K_c W (φ' - φ'_mid)``, W = diag(1 / half-range²) [rad/s].

        The null-space velocity that steers the joints towards the middle of their ranges.
        """
        if self.centering_gain == 0.0:
            return self._zeros_n
        return -self.centering_gain * self.centering_weight * (q[7:] - self.centering_mid)

    def _dls_solve(self, H_em: np.ndarray, r: np.ndarray) -> np.ndarray:
        """``H_em^+ r`` for ``r`` (6,) or (6, k), with the damped least-squares inverse.

        The inverse is ``H_em^+ = H_em^T (H_em H_em^T + λ² I)^-1``.

        For λ > 0 that is the first n entries of the minimum-norm solution of
        ``[H_em, λ I] y = r`` (one LAPACK ``gels``, orthogonal factorisation: no squared
        condition number); for λ = 0 the exact pseudo-inverse from the SVD.
        """
        n = self.n
        if self.dls_damping > 0.0:
            aug = np.hstack([H_em, self.dls_damping * np.eye(6)])
            rhs = np.zeros((n + 6, *r.shape[1:]))
            rhs[:6] = r
            _, y, info = lapack.dgels(aug, rhs)
            if info == 0:
                return y[:n]
            raise SingularityError(f"LAPACK gels failed (info {info}) on [H_em_hat, λ I]")
        U, sv, Vt = np.linalg.svd(H_em, full_matrices=False)
        if sv[-1] <= 1e-10 * sv[0]:
            raise SingularityError(
                f"H_em_hat is rank deficient (singular values {sv[-1]:.3g} .. {sv[0]:.3g}); "
                "set dls_damping > 0"
            )
        return Vt.T.dot(U.T.dot(r) / (sv[:, None] if r.ndim == 2 else sv))
