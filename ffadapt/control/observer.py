"""The momentum estimator beside any controller: its torque unchanged, its estimate recorded.

:class:`MomentumObserver` wraps a :class:`~ffadapt.control.Controller` and runs a
:class:`~ffadapt.control.estimation.MomentumRLS` on the same measurements, once per control
sample. The torque, the reference velocity, the estimate the torque uses (``a_hat``) and the
certified Lyapunov function are the inner controller's; the estimator's own estimate is the
run file's ``a_identified`` (and its momentum ``momentum_estimate``), so a run with the
paper's adaptive controller records what the momentum equation would have identified
meanwhile.

Sampled mode only: the estimator's state changes once per sample (its rate is the change over
the control period), which the simulator's zero-order hold integrates back exactly; in
continuous mode the controller would be called at every RK4 stage.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ConfigError
from ..validation import check_type
from .controller import Controller, ControlOutput
from .estimation import MomentumRLS
from .signals import Measurement, Reference


class MomentumObserver(Controller):
    """An inner controller's torque and a momentum estimator's estimate.

    Args:
        inner: the controller that acts.
        estimator: the :class:`~ffadapt.control.estimation.MomentumRLS` (its
            ``settings.control_period`` must be the sampled mode's period).

    State: ``[inner state, estimator state]``.
    """

    def __init__(self, inner: Controller, estimator: MomentumRLS) -> None:
        """Keep both and lay out the state."""
        check_type(inner, Controller, "inner")
        check_type(estimator, MomentumRLS, "estimator")
        self.inner = inner
        self.estimator = estimator
        self.control_period = estimator.settings.control_period
        self._n_inner = inner.state_size()
        self._size = self._n_inner + estimator.state_size
        self.p = estimator.p

    def state_size(self) -> int:
        """The inner controller's state size plus the estimator's."""
        return self._size

    def initial_state(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """The inner controller's initial state, then the estimator's at the first measurement."""
        inner = np.asarray(self.inner.initial_state(measurement, reference), dtype=float)
        est = self.estimator.initial_state()
        return np.concatenate([inner, est])

    def parameter_estimate(self, state: np.ndarray) -> np.ndarray | None:
        """The inner controller's estimate (what its torque uses)."""
        return self.inner.parameter_estimate(state[: self._n_inner])

    def identified_estimate(self, state: np.ndarray) -> np.ndarray:
        """(p,) the estimator's estimate of the parameters (the run file's ``a_identified``)."""
        return self.estimator.estimate(state[self._n_inner :])[: self.p]

    def lyapunov_weight(self, state: np.ndarray) -> np.ndarray | None:
        """The inner controller's (its torque and estimate are the loop's)."""
        return self.inner.lyapunov_weight(state[: self._n_inner])

    def momentum_estimate(self, state: np.ndarray) -> np.ndarray | None:
        """(6,) the estimated world momentum, or None when it is not estimated."""
        x = self.estimator.estimate(state[self._n_inner :])
        return x[self.p :] if x.size > self.p else None

    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        """The inner controller's output, with the estimator's one-sample change / Δ appended."""
        state = np.asarray(state, dtype=float)
        if state.shape != (self._size,):
            raise ConfigError(f"state: shape {state.shape} but expected ({self._size},)")
        out = self.inner.compute(measurement, reference, state[: self._n_inner])
        est = state[self._n_inner :]
        new = self.estimator.step(measurement.q, measurement.v, est)
        rate = (new - est) / self.control_period
        return ControlOutput(
            tau=out.tau,
            state_derivative=np.concatenate([np.asarray(out.state_derivative, float), rate]),
            reference_velocity=out.reference_velocity,
            a_hat=self.estimator.estimate(est)[: self.p],
        )
