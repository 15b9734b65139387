"""Simulation: desired trajectories, sensor and actuator models, a run's settings, the closed
loop (Munthe-Kaas RK4, continuous and sampled) in Python and on the compiled core, recording.

Imports only :mod:`ffadapt.control`, :mod:`ffadapt.dynamics`, :mod:`ffadapt.robot` and the
foundation.
"""  # noqa: D205

from .actuators import ActuatorModel, Actuators
from .compiled import BACKENDS, CompiledSimulator, resolve_backend
from .loop import Simulator
from .recording import SimulationResult, lyapunov_functions
from .schema import SCHEMA, row_shapes
from .sensors import SensorModel, SensorNoise
from .settings import MODES, RunSettings
from .trajectory import Excitation, InclinedCircle

__all__ = [
    "BACKENDS",
    "MODES",
    "SCHEMA",
    "ActuatorModel",
    "Actuators",
    "CompiledSimulator",
    "Excitation",
    "InclinedCircle",
    "RunSettings",
    "SensorModel",
    "SensorNoise",
    "SimulationResult",
    "Simulator",
    "lyapunov_functions",
    "resolve_backend",
    "row_shapes",
]
