"""The signals between the simulator and a controller: what is measured, what is desired.

A :class:`Measurement` holds only what sensors give — the end-effector pose and twist and
the joint angles and rates, never an acceleration, never the true parameters; a
:class:`Reference` the desired end-effector motion. Trajectories produce references, sensor
models produce measurements, controllers consume both (:mod:`ffadapt.control.controller`).
"""

from __future__ import annotations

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
