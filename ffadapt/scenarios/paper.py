"""The paper's numbers (§IV, Tables II-VI) and the chaser shipped in ``ffadapt/models/``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._paths import model_path
from ..robot.model import FreeFloatingRobot

#: the shipped chaser and its link names
CHASER_URDF: Path = model_path("chaser")
EE_LINK = "ee"
BASE_LINK = "base"
TARGET_LINK = "target"

#: Table III: the base of the planned motion (the controller's model) [kg], [kg m^2]
BASE_MASS = 168.0
BASE_INERTIA = (21.6, 24.0, 26.4)
#: §IV: the real base is "0.8 times smaller" than Table III (mass and inertia): 134.4 kg,
#: diag(17.28, 19.2, 21.12) kg m^2, as written in ``ffadapt/robot/models/chaser.urdf``
TRUE_BASE_RATIO = 0.8
#: Table IV: the real target [kg], [kg m^2] (zero in the planned model)
TARGET_MASS = 140.0
TARGET_INERTIA = (18.0, 20.0, 22.0)
#: Tables V / VI: centre-of-mass deviation from the geometric centre [m]
BASE_COM_DEVIATION = (0.05, 0.0, 0.05)
TARGET_COM_DEVIATION = (0.05, 0.0, -0.05)

#: initial joint angles (URDF order and sign) [rad]: the arm reaches over the base's top and
#: holds the target beside the base, their centres of mass 1.1 m apart, both in the plane of
#: the circle (docs/modelling.md). Chosen by a search over scenes with the clearance as a
#: constraint: at the start σ_min(J*_e) = 0.081 and the clearance 8.7 cm; along the default
#: runs σ_min(J*_e) >= 0.026 (practical) and the clearance >= 5.7 cm
INITIAL_PHI = np.array([1.574, 0.634, -0.166, 2.219, -0.031, 0.292, -0.107])

#: initial base attitude: turned by -1.47 rad about its z axis, then by 30 deg about the
#: world x axis, so that the base z axis (and joint 1, the shoulder roll, which passes over
#: the base's centre of mass) is normal to the plane of the paper's inclined circle; tracking
#: the circle turns the base about that normal (conservation of angular momentum) and joint 1
#: takes the turn. Pose as x y z qx qy qz qw: the quaternion product q_x(30 deg) q_z(-1.47).
BASE_YAW = -1.47  # [rad]
_s1, _c1 = np.sin(np.pi / 12), np.cos(np.pi / 12)
_s2, _c2 = np.sin(BASE_YAW / 2), np.cos(BASE_YAW / 2)
INITIAL_BASE_POSE = np.array([0.0, 0.0, 0.0, _c2 * _s1, -_s1 * _s2, _c1 * _s2, _c1 * _c2])

#: the circle (§IV: radius 0.30 m, 30 deg about the world x axis) as we place it: traversed
#: with direction -1 (clockwise about its normal, the base z axis), starting at the angle
#: CIRCLE_START_ANGLE [rad] of :class:`~ffadapt.sim.trajectory.InclinedCircle`, 0.54 rad past the
#: circle's point nearest the base: the centres of mass of base and target stay 1.03 to 2.33 m
#: apart along the practical runs
CIRCLE_DIRECTION = -1.0
CIRCLE_START_ANGLE = np.pi + 0.54


def load_paper_chaser() -> FreeFloatingRobot:
    """The paper's chaser with its grasped target, as the real system of §IV.

    The base is 0.8 x Table III with Table V's centre-of-mass offset, the target Table IV
    with Table VI's.
    """
    return FreeFloatingRobot.from_urdf(
        CHASER_URDF, EE_LINK, base_link=BASE_LINK, target_link=TARGET_LINK
    )
