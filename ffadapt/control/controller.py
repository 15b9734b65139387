"""The interface between the simulator and a controller: :class:`Controller` and its output.

The simulator hands a controller only what sensors give (a
:class:`~ffadapt.control.signals.Measurement`) — the end-effector pose and twist
and the joint angles and rates (never an acceleration, never the true parameters) — and the
desired end-effector motion; it takes back joint torques and the rate of the controller's
own continuous state (parameter estimates, integrated references, ...), which the simulator
integrates (inside RK4 in continuous mode, by zero-order hold in sampled mode).

To write a controller, subclass :class:`Controller` and implement :meth:`~Controller.state_size`,
:meth:`~Controller.initial_state` and :meth:`~Controller.compute`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from .signals import Measurement, Reference


@dataclass
class ControlOutput:
    """What a controller returns.

    Attributes:
        tau: (n,) joint torques in URDF order and sign [N m].
        state_derivative: time derivative of the controller state (shape of ``state``).
        reference_velocity: (6+n,) the reference velocity ``v_r`` on the inverted chain
            (LOCAL), if the controller has one (used for the Lyapunov function), else None.
        a_hat: current parameter estimate, if the controller adapts one, else None.
    """

    tau: np.ndarray
    state_derivative: np.ndarray
    reference_velocity: np.ndarray | None = None
    a_hat: np.ndarray | None = None


class Controller(abc.ABC):
    """A torque controller for a free-floating robot (see the module docstring)."""

    @abc.abstractmethod
    def state_size(self) -> int:
        """Size of the controller's continuous state (0 if it has none)."""

    @abc.abstractmethod
    def initial_state(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """The controller state at the start of a run."""

    @abc.abstractmethod
    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        """Torques and state derivative at one instant."""

    def parameter_estimate(self, state: np.ndarray) -> np.ndarray | None:
        """The parameter estimate held in ``state`` (None if the controller has none).

        The estimate the torque uses: the run file's ``a_hat``.
        """
        return None

    def identified_estimate(self, state: np.ndarray) -> np.ndarray | None:
        """(p,) an identifier's own estimate, where it differs from the one the torque uses.

        E.g. the raw estimate of a momentum identifier whose torque uses a gated,
        consistent version of it; the run file's ``a_identified`` (group ``estimator``).
        None if the controller identifies nothing of its own.
        """
        return None

    def momentum_estimate(self, state: np.ndarray) -> np.ndarray | None:
        """(6,) the estimated world momentum (linear, angular about the world origin).

        The run file's ``momentum_estimate`` (group ``estimator``); None if the controller
        estimates none.
        """
        return None

    def lyapunov_weight(self, state: np.ndarray) -> np.ndarray | None:
        """(d, d) the weight of the parameter term of the Lyapunov function the law certifies.

        The certified function is ``V = 1/2 s_full^T H s_full + 1/2 x̃^T G x̃`` with
        ``x̃ = [a - a_hat; h - h_hat]`` (``h`` the world momentum, when :meth:`momentum_estimate`
        gives one and ``d = p + 6``), ``s_full = v_r - v``; the simulator records it as
        ``lyapunov`` (and the paper's eq. 15 as ``lyapunov_paper``). None: the law certifies
        none (nothing is recorded).
        """
        return None
