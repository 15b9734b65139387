"""The paper's torque law evaluated by the compiled core, for controllers built on it.

:func:`make_controller` builds the core's ``AdaptiveController`` from a Python
:class:`~ffadapt.control.AdaptiveController` (its gains and options by name,
:func:`controller_settings`); the compiled closed loop (:mod:`ffadapt.sim.compiled`) runs it
inside its own loop. :class:`CompiledTorqueLaw` calls it from Python with the
:class:`~ffadapt.control.Controller` interface, for controllers that evaluate the paper's law
as one part of their own (the identifying controllers of
:mod:`ffadapt.control.identifying`): the same torque, state rate and reference velocity as
the Python law to round-off (held to 1e-10 relative in ``tests/test_compiled.py``), at a
tenth of its cost. The Python class stays the specification.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _native
from ..dynamics.compiled import core, make_regressor
from ..exceptions import ConfigError
from .adaptive import AdaptiveController
from .controller import ControlOutput
from .signals import Measurement, Reference

if TYPE_CHECKING:  # the build's stub, ffadapt/_core.pyi: the core's real signatures
    from .. import _core

#: who evaluates a torque law inside a controller (:func:`torque_law_for`)
BACKENDS = ("auto", "compiled", "python")


def controller_settings(ctrl: AdaptiveController) -> _core.ControllerSettings:
    """The controller's gains and options, by name, as the Python class checked them."""
    c = core()
    g = ctrl.gains
    s = c.ControllerSettings()
    s.K_v = np.asarray(g.K_v, dtype=float)
    s.Lambda = np.asarray(g.Lambda, dtype=float)
    s.Lambda_q = np.asarray(g.Lambda_q, dtype=float)
    s.Gamma_inv = np.asarray(g.Gamma_inv, dtype=float)
    s.a_hat0 = ctrl.a_hat0
    s.adapt = ctrl.adapt
    s.reading = ctrl.reading
    s.dls_damping = ctrl.dls_damping
    s.nullspace_gain = ctrl.nullspace_gain
    s.centering_gain = ctrl.centering_gain
    s.centering_mid = ctrl.centering_mid
    s.centering_weight = ctrl.centering_weight
    return s


def make_controller(ctrl: AdaptiveController) -> _core.AdaptiveController:
    """The core's controller for an :class:`~ffadapt.control.AdaptiveController`."""
    return core().AdaptiveController(make_regressor(ctrl.regressor), controller_settings(ctrl))


class CompiledTorqueLaw:
    """An :class:`~ffadapt.control.AdaptiveController`'s ``compute``, evaluated by the core.

    Args:
        law: the Python law (its gains, options, estimate and reading); it is kept as
            :attr:`law` and its regressor is not touched by :meth:`compute`.

    Raises:
        BackendUnavailable: the core is not built.
    """

    def __init__(self, law: AdaptiveController) -> None:
        """Build the core's controller for ``law``."""
        if not isinstance(law, AdaptiveController):
            raise ConfigError(f"law: expected an AdaptiveController, got {type(law).__name__}")
        self.law = law
        self._core = make_controller(law)

    def compute(
        self, measurement: Measurement, reference: Reference, state: np.ndarray
    ) -> ControlOutput:
        """:meth:`AdaptiveController.compute <ffadapt.control.AdaptiveController.compute>`.

        Raises:
            StateError: as the Python law (a measurement, reference or state of the wrong
                shape, non-finite, or a quaternion that is not of unit norm).
        """
        out = self._core.compute(
            measurement.q, measurement.v, reference.pose, reference.twist, reference.accel, state
        )
        return ControlOutput(
            tau=np.asarray(out["tau"]),
            state_derivative=np.asarray(out["state_derivative"]),
            reference_velocity=np.asarray(out["reference_velocity"]),
            a_hat=np.asarray(state, dtype=float)[: self.law.p],
        )


def torque_law_for(
    law: AdaptiveController, backend: str = "auto"
) -> AdaptiveController | CompiledTorqueLaw:
    """Who evaluates ``law``.

    ``"python"``: the law itself; ``"compiled"``: the core (:class:`BackendUnavailable
    <ffadapt.exceptions.BackendUnavailable>` where it is not built); ``"auto"``: the core
    where it is built.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"torque_law_backend: {backend!r} is not one of {BACKENDS}")
    if backend == "python" or (backend == "auto" and _native._core is None):
        return law
    return CompiledTorqueLaw(law)
