"""The ``momentum-identification`` controller: the paper's torque law on momentum-identified
estimates.

Torque: eqs. (9)-(12) of the paper (the exact reading of
:class:`~ffadapt.control.AdaptiveController`, its update law (13) off) with the applied
estimate. Estimate: the recursive estimator of :mod:`ffadapt.control.estimation` on the
causally filtered momentum rows, or with ``linear_rows="first-moment"`` the least squares of
:mod:`ffadapt.control.first_moment` on the first-moment rows re-solved from their sufficient
statistics, once per control sample — no torque, no acceleration —
gated and made physically consistent every ``apply_period``
(:class:`~ffadapt.control.identifying.IdentifyingController`, which says how, and what it does
to the Lyapunov argument: none is certified).

This is the alternative the paper's related work names and argues it improves on:
identification from the conservation of momentum (its ref. [5], Wee, Walker and McClamroch,
IEEE Trans. Robotics and Automation 13(2), 1997), here with the paper's own torque law.
Sampled mode only, at the ``settings.control_period`` the estimator was built for.
"""  # noqa: D205

from __future__ import annotations

import numpy as np

from ..dynamics.regressor import Regressor
from ..robot.model import FreeFloatingRobot
from .adaptive import AdaptiveController
from .estimation import MomentumRLS, RLSSettings
from .first_moment import FirstMomentLS
from .gains import Gains
from .identifying import DEFAULT_APPLY_PERIOD, DEFAULT_GATE_THRESHOLD, IdentifyingController


class MomentumIdentificationController(IdentifyingController):
    """The paper's torque law with gated, physically consistent momentum-identified estimates.

    Args:
        robot, gains, a_hat0: as for :class:`~ffadapt.control.AdaptiveController`
            (``gains.Gamma_inv`` is not used for adaptation; ``a_hat0`` is the planned model
            and the estimator's prior mean).
        settings: the estimator's :class:`~ffadapt.control.estimation.RLSSettings`.
        gate_threshold, apply_period, projection, torque_law_backend: as
            :class:`~ffadapt.control.identifying.IdentifyingController`.
        reading, dls_damping, nullspace_gain, centering_gain, regressor: the torque law's.
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        gains: Gains,
        a_hat0: np.ndarray,
        *,
        settings: RLSSettings,
        gate_threshold: float = DEFAULT_GATE_THRESHOLD,
        apply_period: float = DEFAULT_APPLY_PERIOD,
        projection: bool = True,
        reading: str = "exact",
        dls_damping: float = 1e-6,
        nullspace_gain: float = 0.0,
        centering_gain: float = 0.0,
        regressor: Regressor | None = None,
        torque_law_backend: str = "auto",
    ) -> None:
        """Build the torque law (adaptation off) and the estimator on its regressor."""
        law = AdaptiveController(
            robot, gains, a_hat0, adapt=False, reading=reading, dls_damping=dls_damping,
            nullspace_gain=nullspace_gain, centering_gain=centering_gain, regressor=regressor,
        )  # fmt: skip
        estimator = FirstMomentLS if settings.linear_rows == "first-moment" else MomentumRLS
        super().__init__(
            law,
            estimator(law.regressor, settings, law.a_hat0),
            gate_threshold=gate_threshold,
            apply_period=apply_period,
            projection=projection,
            torque_law_backend=torque_law_backend,
        )
        self.settings = settings
