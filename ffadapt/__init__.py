"""ffadapt: adaptive control of free-floating space robots, inverted chain approach."""

from __future__ import annotations

__version__ = "0.2.0"

from .collision import Clearance
from .controllers import AdaptiveController, Controller, ControlOutput, Measurement, Reference
from .dynamics import Dynamics, compute_dynamics
from .exceptions import (
    ConfigError,
    FFAdaptError,
    GainError,
    Interrupted,
    ModelError,
    RunFileError,
    SimulationDiverged,
    SingularityError,
    StateError,
    URDFError,
)
from .gains import Gains
from .model import FreeFloatingRobot, JointLimits
from .paper import load_paper_chaser
from .regressor import Regressor
from .runfile import Run, load_run, save_run
from .scenarios import Scenario, get_scenario
from .simulation import SimulationResult, Simulator, simulate

__all__ = [
    "AdaptiveController",
    "Clearance",
    "ConfigError",
    "ControlOutput",
    "Controller",
    "Dynamics",
    "FFAdaptError",
    "FreeFloatingRobot",
    "GainError",
    "Gains",
    "Interrupted",
    "JointLimits",
    "Measurement",
    "ModelError",
    "Reference",
    "Regressor",
    "Run",
    "RunFileError",
    "Scenario",
    "SimulationDiverged",
    "SimulationResult",
    "Simulator",
    "SingularityError",
    "StateError",
    "URDFError",
    "__version__",
    "compute_dynamics",
    "get_scenario",
    "load_paper_chaser",
    "load_run",
    "save_run",
    "simulate",
]
