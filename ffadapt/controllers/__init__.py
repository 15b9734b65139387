"""Controllers: the :class:`Controller` interface and the paper's adaptive controller."""

from .adaptive import READINGS, AdaptiveController
from .base import Controller, ControlOutput, Measurement, Reference

__all__ = [
    "READINGS",
    "AdaptiveController",
    "ControlOutput",
    "Controller",
    "Measurement",
    "Reference",
]
