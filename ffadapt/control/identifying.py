"""The paper's torque law on an identified estimate: gated, physically consistent, refreshed.

:class:`IdentifyingController` is what the paper's rivals share: the torque of eqs. (9)-(12)
(the exact reading of :class:`~ffadapt.control.AdaptiveController` with its update law (13)
off) computed at an *applied* estimate ``a_u``, and an identifier that runs once per control
sample on the measurements (and, for one that needs them, the torques applied). The
identifiers differ in the equation they regress:

* :class:`~ffadapt.control.estimation.MomentumRLS` — the momentum equation, no torque, no
  acceleration, and :class:`~ffadapt.control.first_moment.FirstMomentLS` — the first moment
  of mass and the angular momentum, no velocity in the linear rows
  (:class:`~ffadapt.control.momentum_identification.MomentumIdentificationController`);
* :class:`~ffadapt.control.acceleration_based.DynamicsRLS` — the full equations of motion,
  with accelerations differentiated from the velocities and the torques applied
  (:class:`~ffadapt.control.acceleration_based.AccelerationBasedController`).

Every ``apply_period`` the applied estimate is refreshed from the identifier's — unless the
identifier says its estimate is not plausible (an optional ``plausible(state)``, e.g.
:meth:`~ffadapt.control.first_moment.FirstMomentLS.plausible`: a mass that is not
positive), when the applied estimate is kept as it is:

1. **gated certainty equivalence** (:func:`~ffadapt.control.estimation.gate`): the estimate
   is taken only in the directions whose posterior spread is below ``gate_threshold`` of
   the prior's; in the others the planned model stays;
2. **physical consistency**: the gated vector is projected onto the consistent set
   (pseudo-inertia ``J >= 0`` of each body, :mod:`ffadapt.dynamics.consistency`) in the
   metric of the posterior information ``P_aa^-1`` — the most probable consistent vector
   under the Gaussian posterior (a constrained MAP), which moves the estimate mostly along
   the directions the data determine least.

Lyapunov: none is certified (the law (13) is replaced by an identifier whose estimate is
piecewise constant in time); :meth:`~ffadapt.control.Controller.lyapunov_weight` is None,
so no ``lyapunov`` is recorded. With a fixed ``a_u`` the torque law is the paper's
non-adaptive controller, whose error shrinks with ``|ã|``.

Sampled mode only, at the identifier's control period: the state changes once per sample
(its rate is the change over the period, which the simulator's zero-order hold integrates
back exactly).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..dynamics.consistency import project_consistent
from ..exceptions import ConfigError
from ..validation import check_flag, real, real_array
from .adaptive import AdaptiveController
from .compiled import torque_law_for
from .controller import Controller, ControlOutput
from .estimation import gate
from .signals import Measurement, Reference

#: default gating threshold: posterior spread below 10 % of the prior's
DEFAULT_GATE_THRESHOLD = 0.1
#: default refresh period of the applied estimate [s]
DEFAULT_APPLY_PERIOD = 0.01


class Identifier(Protocol):
    """A recursive estimator whose whole memory is a flat vector owned by the caller."""

    #: parameters (p) and unknowns (d = p, or p + 6 with a momentum)
    p: int
    d: int
    #: the prior mean (d,) and standard deviations (d,)
    x0: np.ndarray
    prior_std: np.ndarray
    #: size of the flat state
    state_size: int
    #: the sample period it was built for [s]
    control_period: float
    #: whether :meth:`step` needs the torques applied
    uses_torque: bool

    def initial_state(self) -> np.ndarray:
        """The state before the first sample."""
        ...

    def step(
        self,
        q: np.ndarray,
        v: np.ndarray,
        state: np.ndarray,
        *,
        tau: np.ndarray | None = None,
        update: bool = True,
    ) -> np.ndarray:
        """The state after one sample (measured ``q``, ``v``; ``tau`` when it uses torques)."""
        ...

    def estimate(self, state: np.ndarray) -> np.ndarray:
        """(d,) the estimate."""
        ...

    def covariance(self, state: np.ndarray) -> np.ndarray:
        """(d, d) its posterior covariance."""
        ...


class IdentifyingController(Controller):
    """The paper's torque law on a gated, physically consistent identified estimate.

    Args:
        torque_law: the paper's torque law, an :class:`~ffadapt.control.AdaptiveController`
            with ``adapt=False`` (its ``a_hat0`` is the planned model, the first applied
            estimate and the identifier's prior mean; its ``gains.Gamma_inv`` is not used).
        identifier: the :class:`Identifier` (built on the torque law's regressor, which it
            reuses after the law's update of each sample).
        gate_threshold: in (0, 1) (module docstring).
        apply_period: refresh period of the applied estimate [s], a whole number of control
            periods.
        projection: project the applied estimate onto the consistent set.
        torque_latency: control periods between the torque a joint applies and the
            measurement of its effect (the sensors' latency). An identifier that uses
            torques gets, with the measurement of sample ``k`` (the state at
            ``j = k - torque_latency``), the torque *at that instant* as its
            differentiator sees it: the mean of the torques held over ``[j-1, j]`` and
            ``[j, j+1]``. (The bilinear derivative at ``j`` averages the accelerations of
            the two intervals; pairing it with the earlier torque alone leaves the rows half
            a sample out of step, which biased the masses by 0.8 % with exact data.)
        effort_limits: (n,) the actuators' saturation [N m] (URDF order), so that the
            identifier is given the torque applied (the command clipped), or None.
        torque_law_backend: who evaluates the torque law each sample: ``"python"`` (the law
            itself, the specification), ``"compiled"`` (the core's copy of it,
            :class:`~ffadapt.control.compiled.CompiledTorqueLaw`: the same numbers to
            round-off, about a tenth of the cost) or ``"auto"`` (compiled where the core is
            built).

    State: ``[a_u (p), phidot_r (n), identifier state, torque history ((1 + torque_latency)
    n, if the identifier uses torques), refreshes, informed directions, projections]``.
    """

    def __init__(
        self,
        torque_law: AdaptiveController,
        identifier: Identifier,
        *,
        gate_threshold: float = DEFAULT_GATE_THRESHOLD,
        apply_period: float = DEFAULT_APPLY_PERIOD,
        projection: bool = True,
        torque_latency: int = 0,
        effort_limits: np.ndarray | None = None,
        torque_law_backend: str = "auto",
    ) -> None:
        """Keep the torque law and the identifier; check the settings; lay out the state."""
        if not isinstance(torque_law, AdaptiveController) or torque_law.adapt:
            raise ConfigError("torque_law: expected an AdaptiveController with adapt=False")
        self.torque_law = torque_law
        #: who evaluates the torque law: the Python law itself, or the core's copy of it
        self.law = torque_law_for(torque_law, torque_law_backend)
        gate_threshold = real(gate_threshold, "gate_threshold")
        if not (np.isfinite(gate_threshold) and 0.0 < gate_threshold < 1.0):
            raise ConfigError(f"gate_threshold: {gate_threshold!r} must be in (0, 1)")
        period = identifier.control_period
        ratio = real(apply_period, "apply_period") / period
        if not (np.isfinite(ratio) and ratio >= 1 and abs(ratio - round(ratio)) < 1e-9 * ratio):
            raise ConfigError(
                f"apply_period: {apply_period!r} s is not a multiple of the control period "
                f"{period:g} s"
            )
        if (
            isinstance(torque_latency, (bool, np.bool_))
            or not isinstance(torque_latency, (int, np.integer))
            or not 0 <= torque_latency <= 1000
        ):
            raise ConfigError(
                f"torque_latency: {torque_latency!r} must be a whole number in [0, 1000]"
            )
        self.robot = torque_law.robot
        self.gains = torque_law.gains
        self.regressor = torque_law.regressor
        self.n, self.p = torque_law.n, torque_law.p
        self.a_hat0 = torque_law.a_hat0
        self.reading = torque_law.reading
        self.adapt = True
        self.dls_damping = torque_law.dls_damping
        self.nullspace_gain = torque_law.nullspace_gain
        self.centering_gain = torque_law.centering_gain
        self.control_period = period
        self.gate_threshold = float(gate_threshold)
        self.apply_every = round(ratio)
        self.projection = check_flag(projection, "projection")
        self.torque_latency = int(torque_latency)
        effort = np.full(self.n, np.inf) if effort_limits is None else real_array(effort_limits)
        if effort is not None and effort.shape == ():
            effort = np.full(self.n, float(effort))
        if effort is None or effort.shape != (self.n,) or not np.all(effort > 0):
            raise ConfigError(f"effort_limits: expected {self.n} positive numbers")
        self._effort = effort
        self.identifier = identifier
        law = torque_law.state_size()
        history = (1 + self.torque_latency) * self.n if identifier.uses_torque else 0
        self._law = slice(0, law)
        self._est = slice(law, law + identifier.state_size)
        self._tau = slice(self._est.stop, self._est.stop + history)
        self._count = self._tau.stop
        self._size = self._count + 3

    # ------------------------------------------------------------------ interface
    def state_size(self) -> int:
        """The torque law's state, the identifier's, the torque history, three counters."""
        return self._size

    def parameter_estimate(self, state: np.ndarray) -> np.ndarray:
        """(p,) the applied estimate ``a_u`` (what the torque uses)."""
        return state[: self.p]

    def identified_estimate(self, state: np.ndarray) -> np.ndarray:
        """(p,) the identifier's raw estimate of the parameters (before gating, projection)."""
        return self.identifier.estimate(state[self._est])[: self.p]

    def momentum_estimate(self, state: np.ndarray) -> np.ndarray | None:
        """(6,) the identifier's world momentum, when it estimates it (else None)."""
        momentum = getattr(self.identifier, "momentum", None)
        if momentum is not None:  # an identifier that knows which of its unknowns it is
            return momentum(state[self._est])  # type: ignore[no-any-return]
        x = self.identifier.estimate(state[self._est])
        return x[self.p :] if x.size > self.p else None

    def counters(self, state: np.ndarray) -> dict[str, int]:
        """Samples so far, informed directions at the last refresh, refreshes that projected."""
        c = state[self._count : self._count + 3]
        return {"samples": int(c[0]), "informed": int(c[1]), "projections": int(c[2])}

    def initial_state(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """The torque law's initial state (``a_u = a_hat0``), the identifier's prior, zeros."""
        x = np.zeros(self._size)
        x[self._law] = self.torque_law.initial_state(measurement, reference)
        x[self._est] = self.identifier.initial_state()
        return x

    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        """Torque at ``a_u``; the state's one-sample change over Δ (module docstring).

        Raises:
            ConfigError: ``state`` does not have :meth:`state_size` entries.
        """
        state = np.asarray(state, dtype=float)
        if state.shape != (self._size,):
            raise ConfigError(f"state: shape {state.shape} but expected ({self._size},)")
        out = self.law.compute(measurement, reference, state[self._law])
        new = state.copy()
        new[self._law] = state[self._law] + self.control_period * out.state_derivative
        tau = None
        if self.identifier.uses_torque:  # the torque at the instant measured now
            history = state[self._tau].reshape(1 + self.torque_latency, self.n)
            applied = np.clip(out.tau, -self._effort, self._effort)
            following = history[1] if self.torque_latency else applied
            tau = 0.5 * (history[0] + following)
            new[self._tau] = np.vstack([history[1:], applied[None, :]]).ravel()
        # the Python torque law has just updated the shared regressor at the measured (q, v);
        # the core's copy has its own
        new[self._est] = self.identifier.step(
            measurement.q,
            measurement.v,
            state[self._est],
            tau=tau,
            update=self.law is not self.torque_law,
        )
        k = int(state[self._count]) + 1
        new[self._count] = k
        if k % self.apply_every == 0:
            new[: self.p], informed, projected = self._applied(new[self._est], state[: self.p])
            new[self._count + 1] = informed
            new[self._count + 2] += float(projected)
        return ControlOutput(
            tau=out.tau,
            state_derivative=(new - state) / self.control_period,
            reference_velocity=out.reference_velocity,
            a_hat=state[: self.p],
        )

    def _applied(self, est: np.ndarray, previous: np.ndarray) -> tuple[np.ndarray, int, bool]:
        """The applied estimate of the identifier's state: gated, then projected (steps 1-2)."""
        ident = self.identifier
        plausible = getattr(ident, "plausible", None)
        if plausible is not None and not plausible(est):  # keep what is applied
            return previous, 0, False
        x = ident.estimate(est)
        P = ident.covariance(est)
        x_g, informed = gate(x, ident.x0, P, ident.prior_std, self.gate_threshold)
        a_u = x_g[: self.p]
        if not self.projection:
            return a_u, informed, False
        try:
            proj = project_consistent(a_u, np.linalg.inv(P[: self.p, : self.p]))
        except (ConfigError, np.linalg.LinAlgError):  # keep the last applied estimate
            return previous, informed, False
        return proj.x, informed, proj.moved
