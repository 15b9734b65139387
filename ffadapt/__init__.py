"""ffadapt: adaptive control of free-floating space robots, inverted chain approach.

The names below are loaded on first use (PEP 562), so that ``import ffadapt`` and the
``ffadapt`` command start without loading Pinocchio and numpy until they are needed (and a
Ctrl-C while they load reaches the command line's handler, not a traceback).
"""

from __future__ import annotations

__version__ = "0.2.0"

import importlib
from typing import TYPE_CHECKING, Any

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

#: public name -> the module that defines it
_LAZY = {
    "Clearance": "collision",
    "AdaptiveController": "controllers",
    "Controller": "controllers",
    "ControlOutput": "controllers",
    "Measurement": "controllers",
    "Reference": "controllers",
    "Dynamics": "dynamics",
    "compute_dynamics": "dynamics",
    "Gains": "gains",
    "FreeFloatingRobot": "model",
    "JointLimits": "model",
    "load_paper_chaser": "paper",
    "Regressor": "regressor",
    "Run": "runfile",
    "load_run": "runfile",
    "save_run": "runfile",
    "Scenario": "scenarios",
    "get_scenario": "scenarios",
    "SimulationResult": "simulation",
    "Simulator": "simulation",
    "simulate": "simulation",
}

if TYPE_CHECKING:
    from .collision import Clearance
    from .controllers import AdaptiveController, Controller, ControlOutput, Measurement, Reference
    from .dynamics import Dynamics, compute_dynamics
    from .gains import Gains
    from .model import FreeFloatingRobot, JointLimits
    from .paper import load_paper_chaser
    from .regressor import Regressor
    from .runfile import Run, load_run, save_run
    from .scenarios import Scenario, get_scenario
    from .simulation import SimulationResult, Simulator, simulate


def __getattr__(name: str) -> Any:
    """Load a public name's module, or a submodule (``ffadapt.paper``), on first use."""
    module = _LAZY.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f".{module}", __name__), name)
    else:
        try:
            value = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{name}":
                raise  # a submodule that failed to import something else
            raise AttributeError(f"module 'ffadapt' has no attribute {name!r}") from None
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public names with the loaded ones."""
    return sorted(set(globals()) | set(_LAZY))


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
