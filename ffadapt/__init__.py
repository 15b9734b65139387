"""ffadapt: adaptive control of free-floating space robots, inverted chain approach."""

from __future__ import annotations

__version__ = "0.1.0"

from .dynamics import Dynamics, compute_dynamics
from .exceptions import (
    ConfigError,
    FFAdaptError,
    GainError,
    ModelError,
    RunFileError,
    SimulationDiverged,
    SingularityError,
    StateError,
    URDFError,
)
from .model import FreeFloatingRobot, JointLimits
from .paper import load_paper_chaser

__all__ = [
    "ConfigError",
    "Dynamics",
    "FFAdaptError",
    "FreeFloatingRobot",
    "GainError",
    "JointLimits",
    "ModelError",
    "RunFileError",
    "SimulationDiverged",
    "SingularityError",
    "StateError",
    "URDFError",
    "__version__",
    "compute_dynamics",
    "load_paper_chaser",
]
