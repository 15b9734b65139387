"""The paper's numbers (§IV, Tables II-VI) and the chaser shipped in ``models/``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._paths import model_path
from .model import FreeFloatingRobot

#: the shipped chaser and its link names
CHASER_URDF: Path = model_path("chaser")
EE_LINK = "ee"
BASE_LINK = "base"
TARGET_LINK = "target"

#: Table III: the base of the planned motion (the controller's model) [kg], [kg m^2]
BASE_MASS = 168.0
BASE_INERTIA = (21.6, 24.0, 26.4)
#: §IV: the real base is "0.8 times smaller" than Table III (mass and inertia): 134.4 kg,
#: diag(17.28, 19.2, 21.12) kg m^2, as written in ``models/chaser.urdf``
TRUE_BASE_RATIO = 0.8
#: Table IV: the real target [kg], [kg m^2] (zero in the planned model)
TARGET_MASS = 140.0
TARGET_INERTIA = (18.0, 20.0, 22.0)
#: Tables V / VI: centre-of-mass deviation from the geometric centre [m]
BASE_COM_DEVIATION = (0.05, 0.0, 0.05)
TARGET_COM_DEVIATION = (0.05, 0.0, -0.05)

#: initial joint angles (URDF order and sign) [rad]: the best of a search over random
#: starts by the smallest singular value of J*_e along the whole kinematic path of the
#: circle (README "Modelling assumptions"): σ_min(J*_e) = 0.073 at the start and at least
#: 0.058 along the kinematic path of one revolution
INITIAL_PHI = np.array([0.761, 2.017, -0.739, 1.972, 0.121, -1.048, 0.882])

#: initial base attitude: rotated 30 deg about the world x axis, so that the base z axis
#: (and joint 1, the shoulder roll) is normal to the plane of the paper's inclined circle;
#: tracking the circle turns the base about that normal (conservation of angular momentum)
#: and joint 1 can then follow it. Pose as x y z qx qy qz qw.
INITIAL_BASE_POSE = np.array([0.0, 0.0, 0.0, np.sin(np.pi / 12), 0.0, 0.0, np.cos(np.pi / 12)])


def load_paper_chaser() -> FreeFloatingRobot:
    """The paper's chaser with its grasped target, as the real system of §IV: base 0.8 x
    Table III with Table V's centre-of-mass offset, target Table IV with Table VI's."""
    return FreeFloatingRobot.from_urdf(
        CHASER_URDF, EE_LINK, base_link=BASE_LINK, target_link=TARGET_LINK
    )
