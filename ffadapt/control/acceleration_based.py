"""An acceleration-based adaptive controller: the rival the paper argues against.

The torque is the paper's, eqs. (9)-(12), computed with the current estimate ``a_hat``
(the non-adaptive :class:`~ffadapt.control.AdaptiveController` does that part). The
estimate is *not* updated by the paper's law (13) but identified from the full equations of
motion (1) with no external force, written in the uncertain parameters (Property 1)::

    [0; τ] = H(q) vdot + C(q, v) v = W(q, v, vdot) + [Y; Z](q, v, vdot) a

which needs the acceleration ``vdot`` — the measurement the paper's controller avoids
because on orbit it "is strongly susceptible of a sensor noise and drift".

The estimator, once per control sample ``k`` (period Δ; sampled mode only):

1. acceleration from the measured velocities, ``vdot_raw = (v_k - v_{k-1}) / Δ``, and the
   torque that produced it, the command of the previous sample ``τ_{k-1}`` (clipped to the
   actuators' effort limits when the controller is told they saturate), both through the
   same first-order
   low-pass filter ``x_f <- x_f + α (x - x_f)``, ``α = 1 - exp(-2π f_c Δ)`` (cut-off ``f_c``),
   so that acceleration and torque carry the same lag;
2. recursive least squares (the Kalman filter of a constant parameter vector; Ljung and
   Söderström, *Theory and Practice of Recursive Identification*, MIT Press 1983, §2.2)
   on the prediction error ``e = y - Φ a_hat`` with ``y = [0; τ_f] - W`` and
   ``Φ = [Y; Z]`` at ``(q_k, v_k, vdot_f)``::

       K = P Φ^T (λ σ² I + Φ P Φ^T)^-1,   a_hat <- a_hat + K e,   P <- (P - K Φ P) / λ

   with the forgetting factor ``λ`` in (0, 1] (1: none), ``σ`` the expected size of the
   prediction error [N, N m] and ``P_0 = diag(prior_std²)``; forgetting is suspended while
   ``trace P`` exceeds ``trace P_0`` (no wind-up without excitation).

The controller's continuous state is ``[a_hat, phidot_r (exact reading), v_prev, vdot_f,
τ_prev, τ_f, vec P]``; its rate is the sample-to-sample change divided by Δ, which the
simulator's zero-order hold integrates back to exactly the update above. It needs sampled
mode at the ``control_period`` it was built for.
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics.parameters import BODY_PARAMETER_NAMES
from ..dynamics.regressor import Regressor
from ..exceptions import ConfigError
from ..robot.model import FreeFloatingRobot
from ..validation import real, real_array
from .adaptive import AdaptiveController
from .controller import Controller, ControlOutput
from .gains import Gains
from .signals import Measurement, Reference

#: default prior standard deviation of one body's ten parameters (order of
#: :data:`ffadapt.dynamics.parameters.BODY_PARAMETER_NAMES`): 100 kg, 10 kg m, 30 kg m^2
DEFAULT_PRIOR_STD = (100.0, 10.0, 10.0, 10.0, 30.0, 30.0, 30.0, 30.0, 30.0, 30.0)


class AccelerationBasedController(Controller):
    """The torque of eqs. (9)-(12) with estimates identified from measured accelerations.

    The estimator is described in the module docstring.

    Args:
        robot, gains, a_hat0: as for :class:`~ffadapt.control.AdaptiveController`
            (``gains.Gamma_inv`` is not used: the estimator has its own gains).
        control_period: Δ [s], the sampled mode's control period.
        filter_cutoff: f_c of the acceleration and torque filter [Hz].
        forgetting: λ in (0, 1].
        residual_std: σ, the expected size of the prediction error [N, N m].
        prior_std: (p,) the initial uncertainty of the parameters (default: per body
            :data:`DEFAULT_PRIOR_STD`).
        effort_limits: (n,) the actuators' saturation [N m] in URDF order, if they saturate
            (the estimator then uses the clipped command), or None.
        reading, dls_damping, nullspace_gain, centering_gain, regressor: the torque law's
            options (:class:`~ffadapt.control.AdaptiveController`).
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        gains: Gains,
        a_hat0: np.ndarray,
        *,
        control_period: float,
        filter_cutoff: float = 20.0,
        forgetting: float = 1.0,
        residual_std: float = 1.0,
        prior_std: np.ndarray | None = None,
        effort_limits: np.ndarray | None = None,
        reading: str = "exact",
        dls_damping: float = 1e-6,
        nullspace_gain: float = 0.0,
        centering_gain: float = 0.0,
        regressor: Regressor | None = None,
    ) -> None:
        """Build the non-adaptive torque law, check the estimator's settings, lay out the state.

        Raises:
            ConfigError: a setting is not finite or out of range, or ``prior_std`` or
                ``effort_limits`` has a wrong shape or a non-positive entry.
        """
        self.torque_law = AdaptiveController(
            robot, gains, a_hat0, adapt=False, reading=reading, dls_damping=dls_damping,
            nullspace_gain=nullspace_gain, centering_gain=centering_gain, regressor=regressor,
        )  # fmt: skip
        control_period = real(control_period, "control_period")
        filter_cutoff = real(filter_cutoff, "filter_cutoff")
        forgetting = real(forgetting, "forgetting")
        residual_std = real(residual_std, "residual_std")
        for name, value, ok in (
            ("control_period", control_period, control_period > 0),
            ("filter_cutoff", filter_cutoff, filter_cutoff > 0),
            ("forgetting", forgetting, 0 < forgetting <= 1),
            ("residual_std", residual_std, residual_std > 0),
        ):
            if not (math.isfinite(value) and ok):
                raise ConfigError(f"acceleration-based controller: {name} = {value!r} is invalid")
        self.robot = robot
        self.gains = gains
        self.regressor = self.torque_law.regressor
        self.n, self.p = self.torque_law.n, self.torque_law.p
        self.a_hat0 = self.torque_law.a_hat0
        self.reading = reading
        self.adapt = True
        self.control_period = float(control_period)
        self.filter_cutoff = float(filter_cutoff)
        self.forgetting = float(forgetting)
        self.residual_std = float(residual_std)
        if prior_std is None:
            prior_std = np.tile(DEFAULT_PRIOR_STD, self.p // len(BODY_PARAMETER_NAMES))
        prior_std = real_array(prior_std)
        if (
            prior_std is None
            or prior_std.shape != (self.p,)
            or not np.all(np.isfinite(prior_std) & (prior_std > 0))
        ):
            raise ConfigError(f"prior_std: expected {self.p} positive numbers")
        self.prior_std = prior_std
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * self.filter_cutoff * self.control_period)
        effort = np.inf if effort_limits is None else real_array(effort_limits)
        if effort is None or np.shape(effort) not in ((), (self.n,)):
            raise ConfigError(f"effort_limits: expected {self.n} positive numbers")
        self._effort = self.torque_law._zeros_n + effort  # URDF order
        if self._effort.shape != (self.n,) or not np.all(self._effort > 0):
            raise ConfigError(f"effort_limits: expected {self.n} positive numbers")
        nv = 6 + self.n
        law = self.torque_law.state_size()
        # slices of the state: torque law's [a_hat, phidot_r], then the estimator's
        edges = np.cumsum([law, nv, nv, self.n, self.n, self.p * self.p])
        self._law = slice(0, law)
        self._v_prev = slice(edges[0], edges[1])
        self._vdot_f = slice(edges[1], edges[2])
        self._tau_prev = slice(edges[2], edges[3])
        self._tau_f = slice(edges[3], edges[4])
        self._P = slice(edges[4], edges[5])
        self._size = int(edges[5])

    # ------------------------------------------------------------------ interface
    def state_size(self) -> int:
        """Size of the state: the torque law's, then 2 (6+n) + 2 n + p² for the estimator."""
        return self._size

    def parameter_estimate(self, state: np.ndarray) -> np.ndarray:
        """(p,) the estimate ``a_hat``, the first ``p`` entries of ``state``."""
        return state[: self.p]

    def initial_state(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """The initial state: the first measured velocity, zero filters and torque, and ``P_0``.

        The torque law's part is its own initial state; ``P_0 = diag(prior_std²)``.
        """
        x = np.zeros(self._size)
        x[self._law] = self.torque_law.initial_state(measurement, reference)
        x[self._v_prev] = measurement.v
        x[self._P] = np.diag(self.prior_std**2).ravel()
        return x

    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        """The torque law's torque at ``a_hat``, and the state's one-sample change / Δ.

        The change is the torque law's own rate times Δ plus the estimator's steps 1-2
        (module docstring); ``a_hat`` in the output is the estimate the torque used.

        Raises:
            ConfigError: ``state`` does not have :meth:`state_size` entries.
        """
        state = np.asarray(state, dtype=float)
        if state.shape != (self._size,):
            raise ConfigError(f"state: shape {state.shape} but expected ({self._size},)")
        law = self.torque_law.compute(measurement, reference, state[self._law])
        new = state.copy()
        new[self._law] = state[self._law] + self.control_period * law.state_derivative
        self._identify(measurement, state, new)
        new[self._v_prev] = measurement.v
        new[self._tau_prev] = np.clip(law.tau, -self._effort, self._effort)
        return ControlOutput(
            tau=law.tau,
            state_derivative=(new - state) / self.control_period,
            reference_velocity=law.reference_velocity,
            a_hat=state[: self.p],
        )

    # ------------------------------------------------------------------ estimator
    def _identify(self, m: Measurement, state: np.ndarray, new: np.ndarray) -> None:
        """Steps 1-2 of the module docstring, from ``state`` into the next state ``new``.

        Writes the estimate, the filters and ``P`` of ``new``.
        """
        a = 1.0 - self._alpha
        vdot_raw = (m.v - state[self._v_prev]) / self.control_period
        vdot_f = a * state[self._vdot_f] + self._alpha * vdot_raw
        tau_f = a * state[self._tau_f] + self._alpha * state[self._tau_prev]
        a_hat = state[: self.p]
        P = state[self._P].reshape(self.p, self.p)
        W, Phi = self.regressor.regressor(m.v, vdot_f)  # at (q, v): the torque law updated it
        y = -W
        y[6:] += self.robot.phi_to_inverted(tau_f)
        lam = self.forgetting
        if np.trace(P) > np.sum(self.prior_std**2):
            lam = 1.0  # no forgetting while the uncertainty exceeds the prior's
        PPhiT = P @ Phi.T
        S = lam * self.residual_std**2 * np.eye(Phi.shape[0]) + Phi @ PPhiT
        K = np.linalg.solve(S, PPhiT.T).T  # S is symmetric
        P_new = (P - K @ PPhiT.T) / lam
        new[: self.p] = a_hat + K @ (y - Phi @ a_hat)
        new[self._vdot_f] = vdot_f
        new[self._tau_f] = tau_f
        new[self._P] = (0.5 * (P_new + P_new.T)).ravel()
