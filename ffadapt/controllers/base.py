"""The interface between the simulator and a controller.

The simulator hands a controller only what sensors give — the end-effector pose and twist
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


@dataclass(frozen=True)
class Measurement:
    """What the sensors give at time ``t``, as the inverted chain's state.

    Attributes:
        t: time [s].
        q: (7+n,) end-effector pose in the world (x y z qx qy qz qw) then the inverted
            chain's joint angles φ' (reversed order, opposite sign of the URDF's).
        v: (6+n,) end-effector twist in the end-effector frame (LOCAL: linear velocity of
            its origin, angular velocity) then φ̇'.
    """

    t: float
    q: np.ndarray
    v: np.ndarray


@dataclass(frozen=True)
class Reference:
    """Desired end-effector motion at time ``t`` (world frame).

    Attributes:
        pose: (7,) x y z qx qy qz qw [m].
        twist: (6,) linear velocity of the end-effector origin [m/s], angular velocity [rad/s].
        accel: (6,) their time derivatives [m/s^2, rad/s^2].
    """

    pose: np.ndarray
    twist: np.ndarray
    accel: np.ndarray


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
        """The parameter estimate held in ``state`` (None if the controller has none)."""
        return None
