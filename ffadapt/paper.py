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

#: Table III / IV masses [kg] and principal inertias [kg m^2]
BASE_MASS = 168.0
BASE_INERTIA = (21.6, 24.0, 26.4)
TARGET_MASS = 140.0
TARGET_INERTIA = (18.0, 20.0, 22.0)
#: Tables V / VI: centre-of-mass deviation from the geometric centre [m]
BASE_COM_DEVIATION = (0.05, 0.0, 0.05)
TARGET_COM_DEVIATION = (0.05, 0.0, -0.05)

#: initial joint angles (URDF order and sign) [rad], chosen for a well-conditioned J*_e;
#: see README "Modelling assumptions" for how and the resulting singular values
INITIAL_PHI = np.zeros(7)


def load_paper_chaser() -> FreeFloatingRobot:
    """The paper's chaser with its grasped target (true model: Tables V, VI offsets)."""
    return FreeFloatingRobot.from_urdf(
        CHASER_URDF, EE_LINK, base_link=BASE_LINK, target_link=TARGET_LINK
    )
