"""The acceleration-based rival the paper argues against, built as its advocates would build it.

The torque is the paper's, eqs. (9)-(12), at an applied estimate; the estimate is identified
from the full equations of motion (1) with no external force, written in the uncertain
parameters (Property 1)::

    [0; τ] = H(q) vdot + C(q, v) v = W(q, v, vdot) + [Y; Z](q, v, vdot) a              (A1)

which needs the acceleration ``vdot`` — the measurement the paper's controller avoids
because on orbit it "is strongly susceptible of a sensor noise and drift". What a careful
advocate of this controller does, each part measured (docs/studies.md):

* **a proper differentiator**: the measured velocity through a 2nd-order Butterworth
  low-pass and its exact derivative (:class:`~ffadapt.control.filters.DifferentiatingFilter`,
  cut-off ``cutoff``, matched to the motion: the circle's content is below 0.3 Hz), giving
  ``v_f`` and ``vdot_f`` with the same lag;
* **the same filter on everything the regression pairs**: the joint angles (the regressor is
  evaluated at the filtered state ``(q_f, v_f, vdot_f)``; on the free-floating inverted chain
  ``H`` and ``C`` do not depend on the end-effector's pose) and the applied torque, so that
  every row of (A1) carries the same lag;
* **the torque aligned with the latency**: the measurement of sample ``k`` (taken ``L``
  control periods earlier) is paired with the torque applied from ``k - 1 - L`` to ``k - L``,
  the interval its velocity difference covers, clipped at the actuators' limits
  (:class:`~ffadapt.control.identifying.IdentifyingController`);
* **a stated noise model**: rows white with standard deviations ``residual_std`` (forces of
  the root rows [N and N m], then the joint torques [N m]) — an advocate calibrates them on
  the measured residual; the tuning sweep of docs/studies.md chooses them;
* **recursive least squares with bounded forgetting** (``forgetting`` in (0, 1], towards the
  prior, so that the covariance never exceeds the prior's), in square-root information form
  (:func:`~ffadapt.control.estimation.information_update`, the momentum identifier's);
* **certainty equivalence gated and physically consistent** (``gate_threshold``, the
  pseudo-inertia projection): the estimate applied only where the posterior is informative,
  and only as a realisable mass distribution.

Sampled mode only, at the control period it was built for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dynamics.regressor import Regressor
from ..exceptions import ConfigError
from ..robot.model import FreeFloatingRobot
from ..validation import brief, real, real_array
from .adaptive import AdaptiveController
from .estimation import DEFAULT_PRIOR_STD, information_update, root_covariance
from .filters import DifferentiatingFilter, check_filter
from .gains import Gains
from .identifying import DEFAULT_APPLY_PERIOD, DEFAULT_GATE_THRESHOLD, IdentifyingController

#: default noise of the rows of (A1): root rows [N, N m], joint rows [N m]
DEFAULT_RESIDUAL_STD = (30.0, 30.0)


@dataclass(frozen=True)
class DynamicsRLSSettings:
    """Settings of :class:`DynamicsRLS`, checked where they enter.

    Attributes:
        control_period: Δ [s], the sample period.
        cutoff: the differentiator's cut-off [Hz] (positive, below Nyquist).
        order: its order.
        residual_std: (2,) noise of the root rows [N, N m] and of the joint rows [N m] (> 0).
        forgetting: in (0, 1] (1: none), towards the prior.
        prior_std: (p,) prior standard deviation of ``a`` (default per body
            :data:`~ffadapt.control.estimation.DEFAULT_PRIOR_STD`).
        update_period: period of the estimate's update [s] (a whole number of control
            periods, default one); the signals are filtered at every sample, and the rows,
            correlated over ~``1 / (2 cutoff)``, enter with their covariance divided by the
            samples an update spans.
    """

    control_period: float
    cutoff: float = 1.0
    order: int = 2
    residual_std: tuple[float, float] = DEFAULT_RESIDUAL_STD
    forgetting: float = 1.0
    prior_std: tuple[float, ...] | None = None
    update_period: float | None = None

    def __post_init__(self) -> None:
        """Refuse settings out of range (one-line :class:`ConfigError` naming the setting)."""
        period = real(self.control_period, "control_period")
        if not (math.isfinite(period) and period > 0):
            raise ConfigError(f"control_period: {self.control_period!r} s must be positive")
        check_filter(real(self.cutoff, "cutoff"), 1.0 / period, self.order)
        forgetting = real(self.forgetting, "forgetting")
        if not (math.isfinite(forgetting) and 0.0 < forgetting <= 1.0):
            raise ConfigError(f"forgetting: {self.forgetting!r} must be in (0, 1]")
        std = np.asarray(self.residual_std, dtype=float)
        if std.shape != (2,) or not np.all(np.isfinite(std) & (std > 0)):
            raise ConfigError(f"residual_std: {self.residual_std!r}: expected 2 positive numbers")
        if self.prior_std is not None:
            ps = np.asarray(self.prior_std, dtype=float)
            if ps.ndim != 1 or not np.all(np.isfinite(ps) & (ps > 0)):
                raise ConfigError("prior_std: expected positive numbers")
        if self.update_period is not None:
            every = real(self.update_period, "update_period") / period
            if not (
                math.isfinite(every) and every >= 1 and abs(every - round(every)) < 1e-9 * every
            ):
                raise ConfigError(
                    f"update_period: {self.update_period!r} s is not a multiple of the control "
                    "period"
                )


class DynamicsRLS:
    """Recursive least squares on the filtered equations of motion (A1), one call per sample.

    Args:
        regressor: the robot's :class:`~ffadapt.dynamics.Regressor` (shared with the torque
            law; :meth:`step` evaluates it at the filtered state, after the law's use).
        settings: :class:`DynamicsRLSSettings`.
        x0: (p,) the prior mean (the planned model).

    State: ``[x_hat (p), R (p*p), r (p), velocity filter, joint-angle filter, torque filter,
    samples, failures]``.
    """

    #: (A1) needs the torques applied
    uses_torque = True

    def __init__(self, regressor: Regressor, settings: DynamicsRLSSettings, x0: np.ndarray) -> None:
        """Check sizes, build the prior, the three filters and the state layout."""
        if not isinstance(settings, DynamicsRLSSettings):
            raise ConfigError(
                f"settings: expected DynamicsRLSSettings, got {type(settings).__name__}"
            )
        self.regressor = regressor
        self.settings = settings
        self.control_period = float(settings.control_period)
        self.p = self.d = regressor.n_params
        nv = regressor.nv
        self.n = nv - 6
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (self.p,) or not np.all(np.isfinite(x0)):
            raise ConfigError(f"x0: shape {x0.shape} but expected ({self.p},), finite")
        self.x0 = x0
        if settings.prior_std is None:
            prior = np.tile(DEFAULT_PRIOR_STD, self.p // len(DEFAULT_PRIOR_STD))
        else:
            prior = np.asarray(settings.prior_std, dtype=float)
            if prior.shape != (self.p,):
                raise ConfigError(f"prior_std: {prior.size} entries, expected {self.p}")
        self.prior_std = prior
        fs = 1.0 / self.control_period
        # one design for the three: velocities (and their derivative), joint angles, torques
        self.filter = DifferentiatingFilter(nv + 2 * self.n, settings.cutoff, fs, settings.order)
        sigma = np.asarray(settings.residual_std, dtype=float)
        self._update_every = round(
            (settings.update_period or self.control_period) / self.control_period
        )
        variances = np.r_[np.full(6, sigma[0] ** 2), np.full(self.n, sigma[1] ** 2)]
        self._S = np.diag(variances / self._update_every)
        d = self.d
        edges = np.cumsum([d, d * d, d, self.filter.state_size, 1, 1])
        self._x = slice(0, edges[0])
        self._R = slice(edges[0], edges[1])
        self._r = slice(edges[1], edges[2])
        self._z = slice(edges[2], edges[3])
        self._samples = int(edges[3])
        self._failures = int(edges[4])
        self.state_size = int(edges[5])
        self._q = np.zeros(regressor.nv + 1)
        self._q[6] = 1.0  # the pose does not enter (A1): any unit quaternion

    def initial_state(self) -> np.ndarray:
        """The prior; the filters start at the first sample (see :meth:`step`)."""
        s = np.zeros(self.state_size)
        s[self._x] = self.x0
        s[self._R] = np.eye(self.d).ravel()
        return s

    def estimate(self, state: np.ndarray) -> np.ndarray:
        """(p,) the current estimate."""
        return state[self._x]

    def failures(self, state: np.ndarray) -> int:
        """Samples whose update was skipped (a failed factorisation)."""
        return int(state[self._failures])

    def covariance(self, state: np.ndarray) -> np.ndarray:
        """(p, p) the posterior covariance (physical units)."""
        return root_covariance(state[self._R].reshape(self.d, self.d), self.prior_std)

    def step(
        self,
        q: np.ndarray,
        v: np.ndarray,
        state: np.ndarray,
        *,
        tau: np.ndarray | None = None,
        update: bool = True,
    ) -> np.ndarray:
        """The state after one sample: filter, evaluate (A1) at the filtered state, update.

        Args:
            q: (7+n,) the measured inverted-chain configuration.
            v: (6+n,) the measured inverted-chain velocity.
            state: the state before the sample (not modified).
            tau: (n,) the torque at the measured instant, URDF order and sign [N m] (from
                :class:`~ffadapt.control.identifying.IdentifyingController`: the mean of the
                torques held over the two intervals the bilinear derivative spans).
            update: not used (the regressor is always evaluated at the filtered state).

        Returns:
            The new state. The filters start at rest under the first sample (the robot at
            rest: ``vdot_f = 0``), and rows enter once the filters have settled for two
            time constants of the cut-off.
        """
        if tau is None:
            raise ConfigError("tau: the acceleration-based estimator needs the torque applied")
        n = self.n
        new = np.array(state, dtype=float, copy=True)
        k = int(state[self._samples])
        tau_inv = -np.asarray(tau, dtype=float)[::-1]  # the inverted chain's order and sign
        signals = np.concatenate([v, q[7:], tau_inv])
        z = state[self._z] if k > 0 else self.filter.initial_state(signals)
        x_f, xdot_f, new[self._z] = self.filter.step(signals, z)
        new[self._samples] = k + 1
        if k * self.control_period < 2.0 / self.settings.cutoff or k % self._update_every:
            return new  # the filters settle first; the estimate moves at the update period
        nv = n + 6
        v_f, vdot_f = x_f[:nv], xdot_f[:nv]
        self._q[7:] = x_f[nv : nv + n]
        tau_f = x_f[nv + n :]
        self.regressor.update(self._q, v_f)
        W, Phi = self.regressor.regressor(v_f, vdot_f)
        y = -W
        y[6:] += tau_f
        d = self.d
        updated = information_update(
            state[self._R].reshape(d, d), state[self._r], Phi, y, self._S, self.x0,
            self.prior_std, self.settings.forgetting,
        )  # fmt: skip
        if updated is None:
            new[self._failures] += 1.0
            return new
        R_new, r_new, x_new = updated
        new[self._R] = R_new.ravel()
        new[self._r] = r_new
        new[self._x] = x_new
        return new


class AccelerationBasedController(IdentifyingController):
    """The paper's torque law with estimates identified from differentiated velocities (A1).

    Args:
        robot, gains, a_hat0: as for :class:`~ffadapt.control.AdaptiveController`
            (``gains.Gamma_inv`` is not used: the estimator has its own gains).
        control_period: Δ [s], the sampled mode's control period.
        cutoff: the differentiator's cut-off [Hz].
        residual_std: (2,) the rows' noise [N, N m] of the root and the joint rows, or one
            number for both.
        forgetting: in (0, 1].
        prior_std: (p,) the prior standard deviations (default per body
            :data:`~ffadapt.control.estimation.DEFAULT_PRIOR_STD`).
        update_period: period of the estimate's update [s] (:class:`DynamicsRLSSettings`).
        gate_threshold, apply_period, projection, torque_law_backend: as
            :class:`~ffadapt.control.identifying.IdentifyingController`.
        sensor_latency: control periods between sampling and use of the measurements (the
            torque is aligned with it).
        effort_limits: (n,) the actuators' saturation [N m] in URDF order, if they saturate,
            or None.
        reading, dls_damping, nullspace_gain, centering_gain, regressor: the torque law's.
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        gains: Gains,
        a_hat0: np.ndarray,
        *,
        control_period: float,
        cutoff: float = 1.0,
        residual_std: float | tuple[float, float] = DEFAULT_RESIDUAL_STD,
        forgetting: float = 1.0,
        prior_std: np.ndarray | None = None,
        update_period: float | None = None,
        gate_threshold: float = DEFAULT_GATE_THRESHOLD,
        apply_period: float = DEFAULT_APPLY_PERIOD,
        projection: bool = True,
        sensor_latency: int = 0,
        effort_limits: np.ndarray | None = None,
        reading: str = "exact",
        dls_damping: float = 1e-6,
        nullspace_gain: float = 0.0,
        centering_gain: float = 0.0,
        regressor: Regressor | None = None,
        torque_law_backend: str = "auto",
    ) -> None:
        """Build the torque law (adaptation off) and the estimator; check the settings.

        Raises:
            ConfigError: a setting is not finite or out of range, or ``prior_std`` or
                ``effort_limits`` has a wrong shape or a non-positive entry.
        """
        law = AdaptiveController(
            robot, gains, a_hat0, adapt=False, reading=reading, dls_damping=dls_damping,
            nullspace_gain=nullspace_gain, centering_gain=centering_gain, regressor=regressor,
        )  # fmt: skip
        std = real_array(residual_std)
        if std is None or std.shape not in ((), (2,)):
            raise ConfigError(f"residual_std: {brief(residual_std)}: expected 1 or 2 numbers")
        std = np.broadcast_to(std, (2,))
        prior = None if prior_std is None else real_array(prior_std)
        if prior_std is not None and (prior is None or prior.ndim != 1):
            raise ConfigError(f"prior_std: {brief(prior_std)}: expected a vector of numbers")
        settings = DynamicsRLSSettings(
            control_period=control_period, cutoff=cutoff,
            residual_std=(float(std[0]), float(std[1])), forgetting=forgetting,
            prior_std=None if prior is None else tuple(prior), update_period=update_period,
        )  # fmt: skip
        super().__init__(
            law,
            DynamicsRLS(law.regressor, settings, law.a_hat0),
            gate_threshold=gate_threshold,
            apply_period=apply_period,
            projection=projection,
            torque_law_backend=torque_law_backend,
            torque_latency=sensor_latency,
            effort_limits=effort_limits,
        )
        self.settings = settings
