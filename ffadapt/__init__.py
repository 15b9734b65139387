"""ffadapt: adaptive control of free-floating space robots, inverted chain approach.

The names below are loaded on first use (PEP 562), so that ``import ffadapt`` and the
``ffadapt`` command start without loading Pinocchio and numpy until they are needed (and a
Ctrl-C while they load reaches the command line's handler, not a traceback).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._moved import install as _install_moved_paths
from ._version import __version__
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

_install_moved_paths()  # 0.2 module paths (ffadapt.scenarios.run, ...), deprecated

#: public name -> the module that defines it
_LAZY = {
    "FreeFloatingRobot": "robot.model",
    "JointLimits": "robot.model",
    "Clearance": "robot.collision",
    "Dynamics": "dynamics.quantities",
    "compute_dynamics": "dynamics.quantities",
    "Regressor": "dynamics.regressor",
    "CompiledDynamics": "dynamics.compiled",
    "CompiledRegressor": "dynamics.compiled",
    "Controller": "control.controller",
    "ControlOutput": "control.controller",
    "Measurement": "control.signals",
    "Reference": "control.signals",
    "AdaptiveController": "control.adaptive",
    "Gains": "control.gains",
    "Simulator": "sim.loop",
    "SimulationResult": "sim.recording",
    "Run": "analysis.runfile",
    "load_run": "analysis.runfile",
    "save_run": "analysis.runfile",
    "load_paper_chaser": "scenarios.paper",
    "Scenario": "scenarios.scenario",
    "get_scenario": "scenarios.catalog",
    "simulate": "scenarios.run",
}

#: modules reached by a short name: the paper's numbers and chaser (``ffadapt.paper.CHASER_URDF``)
_MODULES = {"paper": "scenarios.paper"}

if TYPE_CHECKING:
    from .analysis.runfile import Run, load_run, save_run
    from .control.adaptive import AdaptiveController
    from .control.controller import Controller, ControlOutput
    from .control.gains import Gains
    from .control.signals import Measurement, Reference
    from .dynamics.compiled import CompiledDynamics, CompiledRegressor
    from .dynamics.quantities import Dynamics, compute_dynamics
    from .dynamics.regressor import Regressor
    from .robot.collision import Clearance
    from .robot.model import FreeFloatingRobot, JointLimits
    from .scenarios import paper
    from .scenarios.catalog import get_scenario
    from .scenarios.paper import load_paper_chaser
    from .scenarios.run import simulate
    from .scenarios.scenario import Scenario
    from .sim.loop import Simulator
    from .sim.recording import SimulationResult


def __getattr__(name: str) -> Any:
    """Load a public name's module, or a subpackage (``ffadapt.sim``), on first use."""
    module = _LAZY.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f".{module}", __name__), name)
    elif name in _MODULES:
        value = importlib.import_module(f".{_MODULES[name]}", __name__)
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
    return sorted(set(globals()) | set(_LAZY) | set(_MODULES))


__all__ = [
    "AdaptiveController",
    "Clearance",
    "CompiledDynamics",
    "CompiledRegressor",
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
    "paper",
    "save_run",
    "simulate",
]
