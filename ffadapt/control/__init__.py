"""Control: the :class:`Controller` interface and its signals (:class:`Measurement`,
:class:`Reference`), the paper's adaptive controller and its baseline, the rivals, the gains.

Imports only :mod:`ffadapt.dynamics`, :mod:`ffadapt.robot` and the foundation.
"""  # noqa: D205

from .acceleration_based import AccelerationBasedController
from .adaptive import READINGS, AdaptiveController
from .controller import Controller, ControlOutput
from .gains import GAIN_SETS, Gains
from .signals import Measurement, Reference

__all__ = [
    "GAIN_SETS",
    "READINGS",
    "AccelerationBasedController",
    "AdaptiveController",
    "ControlOutput",
    "Controller",
    "Gains",
    "Measurement",
    "Reference",
]
