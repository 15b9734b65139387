"""The paper's acceleration-free adaptive controller (eqs. 9-14), on the inverted chain.

Read beside §III-A. Notation: ``eta``/``etadot`` reference output velocity and acceleration
(9), ``s`` reference error (10), ``phidot_r``/``phiddot_r`` joint reference (11), ``tau``
(12), ``a_hat`` and its rate (13), ``s_q`` (14). Hatted matrices (``H_hat``) are the model
with the current estimate ``a_hat``: ``H_hat a_r + C_hat v_r = W + [Y; Z] a_hat``
(:mod:`ffadapt.regressor`), so the estimated model is never built, only its regressor.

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

from ..exceptions import SingularityError, StateError
from ..gains import Gains
from ..model import FreeFloatingRobot
from ..orientation import orientation_error, orientation_error_rate
from ..regressor import Regressor
from .base import ControlOutput, Controller, Measurement, Reference

READINGS = ("exact", "printed")


def _check(x: np.ndarray, size: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (size,):
        raise StateError(name, f"shape {a.shape} but expected ({size},)")
    if not np.all(np.isfinite(a)):
        raise StateError(name, "non-finite entry")
    return a


def _check_quat(x: np.ndarray, name: str, tol: float = 1e-6) -> None:
    nq = float(np.linalg.norm(x))
    if abs(nq - 1.0) > tol:
        raise StateError(name, f"quaternion has norm {nq:.8g}, expected 1 (tolerance {tol})")


class AdaptiveController(Controller):
    """Eqs. (9)-(14). The non-adaptive baseline is ``adapt=False`` (estimates frozen).

    Args:
        robot: the robot (its inverted chain gives the structure; its link masses of the
            uncertain bodies are *not* used — the controller only knows ``a_hat0``).
        gains: :class:`~ffadapt.gains.Gains`.
        a_hat0: (p,) initial estimate of the uncertain parameters (the planned model).
        adapt: integrate the update law (13); False freezes ``a_hat`` at ``a_hat0``.
        reading: ``"exact"`` or ``"printed"`` (module docstring).
        dls_damping: λ of the damped least-squares inverse of ``H_em_hat`` [kg m]; 0 gives
            the exact pseudo-inverse and raises :class:`SingularityError` when
            ``H_em_hat`` is rank deficient.
        nullspace_gain: K_n >= 0 of an optional null-space term ``N (-K_n phidot_r)`` added to
            ``phiddot_r`` (``N = I - H_em^+ H_em``); it leaves ``H_em phiddot_r`` and so ``Vdot``
            unchanged. Default 0 (the paper's controller).
        regressor: a :class:`~ffadapt.regressor.Regressor` to reuse (built if None).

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
        regressor: Regressor | None = None,
    ) -> None:
        if reading not in READINGS:
            raise StateError("reading", f"{reading!r} is not one of {READINGS}")
        if not (np.isfinite(dls_damping) and dls_damping >= 0.0):
            raise StateError("dls_damping", f"{dls_damping} must be finite and >= 0")
        if not (np.isfinite(nullspace_gain) and nullspace_gain >= 0.0):
            raise StateError("nullspace_gain", f"{nullspace_gain} must be finite and >= 0")
        self.robot = robot
        self.regressor = Regressor(robot) if regressor is None else regressor
        self.n = robot.n
        self.p = self.regressor.n_params
        if gains.Lambda_q.shape != (self.n, self.n) or gains.Gamma_inv.shape != (self.p, self.p):
            raise StateError(
                "gains", f"gains are for n={gains.n}, p={gains.n_params}; robot has n={self.n}, p={self.p}"
            )
        self.gains = gains
        self.a_hat0 = _check(a_hat0, self.p, "a_hat0").copy()
        self.adapt = bool(adapt)
        self.reading = reading
        self.dls_damping = float(dls_damping)
        self.nullspace_gain = float(nullspace_gain)

    # ------------------------------------------------------------------ interface
    def state_size(self) -> int:
        return self.p + (self.n if self.reading == "exact" else 0)

    def parameter_estimate(self, state: np.ndarray) -> np.ndarray:
        return state[: self.p]

    def initial_state(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """``[a_hat0, phidot_r(0)]`` with ``phidot_r(0) = -H_em^+ H_e eta(0)`` (11b)."""
        if self.reading == "printed":
            return self.a_hat0.copy()
        q, v = self._measured(measurement)
        eta_L, _, _, _ = self._output_reference(q, v, reference)
        self.regressor.update(q, v)
        H_hat = self.regressor.inertia(self.a_hat0)
        H_em_pinv = self._pinv(H_hat[:6, 6:])
        phidot_r0 = -H_em_pinv @ (H_hat[:6, :6] @ eta_L)
        return np.concatenate([self.a_hat0, phidot_r0])

    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        n, p = self.n, self.p
        q, v = self._measured(measurement)
        state = _check(state, self.state_size(), "state")
        a_hat = state[:p]
        xdot_e, phidot = v[:6], v[6:]

        # (9), (10): reference output velocity/acceleration and reference error, LOCAL frame
        eta, etadot, s, Lambda_s = self._output_reference(q, v, reference)

        R = self.regressor
        R.update(q, v)
        H_hat = R.inertia(a_hat)
        H_e, H_em, H_m = H_hat[:6, :6], H_hat[:6, 6:], H_hat[6:, 6:]
        H_em_pinv = self._pinv(H_em)

        # (11): joint reference velocity and acceleration
        if self.reading == "exact":
            phidot_r = state[p:]
        else:
            phidot_r = -H_em_pinv @ (H_e @ eta)  # (11b)
        v_r = np.concatenate([eta, phidot_r])
        a_r0 = np.concatenate([etadot, np.zeros(n)])
        # H_hat [etadot; 0] + C_hat v_r, whose top rows are H_e etadot + c_e eta + c_em phidot_r
        W0, Y0 = R.regressor(v_r, a_r0)
        b = W0 + Y0 @ a_hat
        if self.reading == "exact":
            rhs = b[:6]
        else:  # (11a) as printed: c_em with the measured phidot
            W1, Y1 = R.regressor(np.concatenate([eta, phidot]), a_r0)
            rhs = (W1 + Y1 @ a_hat)[:6]
        phiddot_r = -H_em_pinv @ (rhs + Lambda_s)  # (11a)
        if self.nullspace_gain > 0.0:
            N = np.eye(n) - H_em_pinv @ H_em
            phiddot_r = phiddot_r - self.nullspace_gain * (N @ phidot_r)
        a_r = np.concatenate([etadot, phiddot_r])

        # (14) and (12): tau = H_em^T etadot + H_m phiddot_r + c_me eta + c_m phidot_r + Λ_q s_q
        s_q = phidot_r - phidot
        tau_inv = b[6:] + H_m @ phiddot_r + self.gains.Lambda_q @ s_q

        # (13): adaptation law, a_hat_dot = Γ⁻¹ (Y^T s + Z^T s_q)  (= -d/dt ã)
        if self.adapt:
            _, Yfull = R.regressor(v_r, a_r)
            a_hat_dot = self.gains.Gamma_inv @ (Yfull[:6].T @ s + Yfull[6:].T @ s_q)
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
    def _measured(self, m: Measurement) -> tuple[np.ndarray, np.ndarray]:
        q = _check(m.q, 7 + self.n, "measurement.q")
        v = _check(m.v, 6 + self.n, "measurement.v")
        _check_quat(q[3:7], "measurement.q[3:7]")
        return q, v

    def _output_reference(
        self, q: np.ndarray, v: np.ndarray, ref: Reference
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(9)-(10) in the world frame, returned in the LOCAL frame with exact derivative.

        Returns ``eta_L``, ``etadot_L``, ``s_L`` and the Cartesian term ``R^T Λ s_w``.
        """
        pose_d = _check(ref.pose, 7, "reference.pose")
        _check_quat(pose_d[3:], "reference.pose[3:7]")
        twist_d = _check(ref.twist, 6, "reference.twist")
        accel_d = _check(ref.accel, 6, "reference.accel")
        quat = q[3:7]
        Rot = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
        v_w, w_w = Rot @ v[:3], Rot @ v[3:6]
        e_p = pose_d[:3] - q[:3]
        de_p = twist_d[:3] - v_w
        e_o = orientation_error(quat, pose_d[3:])
        de_o = orientation_error_rate(quat, pose_d[3:], w_w, twist_d[3:])
        K_v = self.gains.K_v
        x_tilde = np.concatenate([e_p, e_o])
        xdot_tilde = np.concatenate([de_p, de_o])
        eta_w = twist_d + K_v @ x_tilde  # (9)
        etadot_w = accel_d + K_v @ xdot_tilde  # (9)
        s_w = eta_w - np.concatenate([v_w, w_w])  # (10)
        RT = Rot.T
        eta_L = np.concatenate([RT @ eta_w[:3], RT @ eta_w[3:]])
        w_L = v[3:6]
        etadot_L = np.concatenate(
            [RT @ etadot_w[:3] - pin.skew(w_L) @ eta_L[:3], RT @ etadot_w[3:] - pin.skew(w_L) @ eta_L[3:]]
        )
        s_L = eta_L - v[:6]
        Ls_w = self.gains.Lambda @ s_w
        return eta_L, etadot_L, s_L, np.concatenate([RT @ Ls_w[:3], RT @ Ls_w[3:]])

    def _pinv(self, H_em: np.ndarray) -> np.ndarray:
        """Damped least-squares inverse ``H_em^T (H_em H_em^T + λ² I)^-1``, computed from the
        SVD as ``V diag(σ / (σ² + λ²)) U^T`` (the normal equations would square the condition
        number); for λ = 0 the exact pseudo-inverse, refused when H_em is rank deficient."""
        U, sv, Vt = np.linalg.svd(H_em, full_matrices=False)
        lam2 = self.dls_damping**2
        if lam2 == 0.0 and sv[-1] <= 1e-10 * sv[0]:
            raise SingularityError(
                f"H_em_hat is rank deficient (singular values {sv[-1]:.3g} .. {sv[0]:.3g}); "
                "set dls_damping > 0"
            )
        return Vt.T @ ((sv / (sv * sv + lam2))[:, None] * U.T)
