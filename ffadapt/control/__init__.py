"""Control: the :class:`Controller` interface and its signals (:class:`Measurement`,
:class:`Reference`), the paper's adaptive controller and its baseline, the rivals, the gains,
and the paper's torque law evaluated by the compiled core (:mod:`ffadapt.control.compiled`).

Imports only :mod:`ffadapt.dynamics`, :mod:`ffadapt.robot` and the foundation.
"""  # noqa: D205

from .acceleration_based import AccelerationBasedController, DynamicsRLS, DynamicsRLSSettings
from .adaptive import READINGS, AdaptiveController
from .composite import CompositeAdaptiveController
from .controller import Controller, ControlOutput
from .estimation import MomentumRLS, RLSSettings, gate
from .gains import GAIN_SETS, Gains
from .identifying import IdentifyingController
from .momentum_identification import MomentumIdentificationController
from .observer import MomentumObserver
from .signals import Measurement, Reference

__all__ = [
    "GAIN_SETS",
    "READINGS",
    "AccelerationBasedController",
    "AdaptiveController",
    "CompositeAdaptiveController",
    "ControlOutput",
    "Controller",
    "DynamicsRLS",
    "DynamicsRLSSettings",
    "Gains",
    "IdentifyingController",
    "Measurement",
    "MomentumIdentificationController",
    "MomentumObserver",
    "MomentumRLS",
    "RLSSettings",
    "Reference",
    "gate",
]
