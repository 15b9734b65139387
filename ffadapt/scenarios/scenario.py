"""A scenario: everything a closed-loop run needs besides the controller's own choices.

:class:`Scenario` holds the robot, the true and planned parameters, the start, the circle's
settings, the gains, the steps, the sensor and actuator models and the runs a comparison
holds; every field is checked where it enters (its constructor). The named scenarios are in
:mod:`ffadapt.scenarios.catalog`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.acceleration_based import AccelerationBasedController
from ..control.adaptive import AdaptiveController
from ..control.composite import CompositeAdaptiveController
from ..control.composite_memory import MemoryCompositeController
from ..control.controller import Controller
from ..control.estimation import RLSSettings
from ..control.gains import Gains
from ..control.momentum_identification import MomentumIdentificationController
from ..dynamics.momentum import world_to_root_momentum_map
from ..dynamics.parameters import (
    PARAM_NAMES,
    check_physical,
    dynamic_to_physical,
    physical_to_dynamic,
)
from ..dynamics.regressor import Regressor
from ..exceptions import ConfigError
from ..robot.model import MAX_MASS_MATRIX_CONDITION, FreeFloatingRobot, mass_matrix_condition
from ..sim.actuators import ActuatorModel
from ..sim.sensors import SensorNoise, Sensors
from ..sim.settings import MAX_STEPS, RunSettings
from ..sim.trajectory import InclinedCircle
from ..validation import brief, check_type, check_vector, finite_real, real, whole

#: the farthest start of the base from the world origin [m]
MAX_START_DISTANCE = 1e6

#: the runs a comparison may hold: the paper's adaptive controller, the acceleration-based
#: rival (:mod:`ffadapt.control.acceleration_based`) and the non-adaptive baseline
RUN_LABELS = (
    "adaptive",
    "acceleration_based",
    "momentum_identification",
    "composite",
    "non_adaptive",
)

#: the acceleration-based rival's settings in the scenarios: the best of the tuning sweep at
#: x1 the servicer's noise, on a held-out seed (docs/studies.md; ``python
#: scripts/rivals_study.py`` writes them per noise level to ``tuning.json``)
ACCELERATION_BASED_SETTINGS: dict[str, Any] = {
    "cutoff": 0.5,
    "residual_std": (30.0, 30.0),
    "forgetting": 0.9999,
    "gate_threshold": 0.1,
    "update_period": 0.01,
}
#: what ``momentum_identification`` builds: the first-moment rows re-solved every 10 ms
#: (:class:`~ffadapt.control.first_moment.FirstMomentLS`; docs/studies.md), or the momentum
#: rows (``linear_rows="momentum"``) where the scenario starts with a linear momentum
MOMENTUM_IDENTIFICATION_SETTINGS: dict[str, Any] = {
    "update_period": 0.01,
    "linear_rows": "first-moment",
}


def planned_parameters(
    a_true: np.ndarray, true_base_ratio: float = 0.8, target_ratio: float = 0.0
) -> np.ndarray:
    """A planned model (the controller's initial estimate) from the true parameters.

    Base mass and inertia (about its centre of mass) the true ones divided by
    ``true_base_ratio``, target mass and inertia the true ones times ``target_ratio``, both
    centres of mass at the geometric centres (the link origins). The defaults are §IV's: the
    real base "0.8 times smaller" than the planned one and no target in the planned model —
    for the paper's chaser (true base 134.4 kg) Table III's base, 168 kg,
    diag(21.6, 24.0, 26.4) kg m^2. ``true_base_ratio=1.25, target_ratio=2.0`` is a planned
    model on the other side of the truth: base 107.5 kg, target 280 kg.
    """
    true_base_ratio = real(true_base_ratio, "true_base_ratio")
    target_ratio = real(target_ratio, "target_ratio")
    if not (np.isfinite(true_base_ratio) and true_base_ratio > 0):
        raise ConfigError(f"true_base_ratio must be a positive number, got {true_base_ratio}")
    if not (np.isfinite(target_ratio) and target_ratio >= 0):
        raise ConfigError(f"target_ratio must be a number >= 0, got {target_ratio}")
    m, _, Ic = dynamic_to_physical(a_true[:10])
    base = physical_to_dynamic(m / true_base_ratio, np.zeros(3), Ic / true_base_ratio)
    if target_ratio == 0.0:
        return np.concatenate([base, np.zeros(10)])
    mt, _, It = dynamic_to_physical(a_true[10:])
    target = physical_to_dynamic(target_ratio * mt, np.zeros(3), target_ratio * It)
    return np.concatenate([base, target])


@dataclass(frozen=True)
class Scenario:
    """Everything a closed-loop run needs besides the controller's own choices.

    Attributes:
        name: scenario name.
        robot: the chaser (geometry; its uncertain links' URDF inertials are the default
            ``a_true``).
        phi0: (n,) initial joint angles, URDF order and sign [rad].
        base_pose0: (7,) initial base pose (x y z qx qy qz qw).
        a_true: (20,) true parameters of base and target (the plant).
        a_nominal: (20,) planned parameters (the controller's initial estimate).
        gains: controller gains.
        circle: dict of :class:`~ffadapt.sim.trajectory.InclinedCircle` settings (radius,
            inclination, period, ramp, direction); start and orientation come from the start.
        duration: [s]. dt: integration step [s]. mode: "continuous" or "sampled".
        control_rate: [Hz] (sampled mode). record_dt: spacing of recorded rows [s].
        reading: controller reading ("exact" or "printed"). dls_damping: [kg m].
        nullspace_gain, centering_gain: the controller's null-space term (K_n [1/s], K_c
            [rad^2/s]; docs/controller.md).
        sensors, sensor_seed: what the controller measures
            (:class:`~ffadapt.sim.sensors.Sensors`, sampled mode) and the noise's seed;
            None: the exact state.
        actuators: between command and applied torque
            (:class:`~ffadapt.sim.actuators.ActuatorModel`); None: the command as it is.
        excitation_window: window of the run file's excitation measure [s]
            (:mod:`ffadapt.analysis.excitation`).
        runs: the controllers ``ffadapt simulate`` compares, by label
            (:data:`RUN_LABELS`, :meth:`Scenario.make_controller`).
        initial_momentum: (6,) the system's world momentum at the start [kg m/s, kg m^2/s]
            (linear, angular about the world origin), e.g. of a target that tumbled when it
            was grasped; None: at rest (zero). The controllers are not given its value.
    """

    name: str
    robot: FreeFloatingRobot = field(compare=False, repr=False)
    phi0: np.ndarray
    base_pose0: np.ndarray
    a_true: np.ndarray
    a_nominal: np.ndarray
    gains: Gains
    circle: dict[str, Any]
    duration: float = 20.0
    dt: float = 1e-3
    mode: str = "continuous"
    control_rate: float | None = None
    record_dt: float | None = 0.01
    reading: str = "exact"
    dls_damping: float = 1e-6
    nullspace_gain: float = 2.0
    centering_gain: float = 0.5
    sensors: Sensors | None = None
    sensor_seed: int = 0
    actuators: ActuatorModel | None = None
    excitation_window: float = 5.0
    runs: tuple[str, ...] = ("adaptive", "non_adaptive")
    initial_momentum: np.ndarray | None = field(default=None, compare=False)
    regressor: Regressor = field(compare=False, repr=False, default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        """Check every field where it enters.

        A scenario made or changed with bad values is refused with a :class:`ConfigError`
        naming the field.
        """
        check_type(self.name, str, "scenario name")
        check_type(self.robot, FreeFloatingRobot, "robot")
        check_type(self.gains, Gains, "gains")
        if not self.robot.target_link:  # base and target are the uncertain bodies
            raise ConfigError(
                f"robot {self.robot.name!r} has no target link: a scenario's uncertain bodies "
                "are the base and the grasped target (FreeFloatingRobot.from_urdf(..., "
                "target_link=...))"
            )
        n, p = self.robot.n, 20
        for field_name, size in (("phi0", n), ("base_pose0", 7), ("a_true", p), ("a_nominal", p)):
            object.__setattr__(
                self, field_name, check_vector(getattr(self, field_name), size, field_name)
            )
        check_physical(self.a_true, "a_true")  # the plant: negative or 1e200 kg ran to the end
        if np.max(np.abs(self.base_pose0[:3])) > MAX_START_DISTANCE:
            raise ConfigError(
                f"base_pose0: the base starts {np.max(np.abs(self.base_pose0[:3])):.3g} m from "
                f"the world origin; at most {MAX_START_DISTANCE:g} m (beyond, a double no "
                "longer holds the micrometres of the tracking errors)"
            )
        q = self.base_pose0[3:]
        if abs(float(np.linalg.norm(q)) - 1.0) > 1e-6:
            raise ConfigError(f"base_pose0: quaternion (x y z w) has norm {np.linalg.norm(q):.6g}")
        check_type(self.circle, dict, "circle")
        for field_name in ("duration", "dt", "dls_damping", "nullspace_gain", "centering_gain",
                           "excitation_window"):  # fmt: skip
            value = real(getattr(self, field_name), field_name)
            positive = field_name in ("duration", "dt", "excitation_window")
            if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
                raise ConfigError(f"{field_name} = {value!r}: expected a finite number "
                                  + ("> 0" if positive else ">= 0"))  # fmt: skip
        for field_name in ("control_rate", "record_dt"):
            value = getattr(self, field_name)
            if value is not None and not (math.isfinite(real(value, field_name)) and value > 0):
                raise ConfigError(f"{field_name} = {value!r}: expected a positive number or None")
        if not isinstance(self.mode, str) or self.mode not in ("continuous", "sampled"):
            raise ConfigError(f"mode = {brief(self.mode)}: expected continuous or sampled")
        if not isinstance(self.reading, str) or self.reading not in ("exact", "printed"):
            raise ConfigError(f"reading = {self.reading!r}: expected exact or printed")
        if self.sensors is not None:
            check_type(self.sensors, Sensors, "sensors")
        if self.actuators is not None:
            check_type(self.actuators, ActuatorModel, "actuators")
        object.__setattr__(self, "sensor_seed", whole(self.sensor_seed, "sensor_seed", low=0))
        if self.initial_momentum is not None:
            object.__setattr__(
                self,
                "initial_momentum",
                check_vector(self.initial_momentum, 6, "initial_momentum").copy(),
            )
        check_type(self.runs, tuple, "runs")
        unknown = [r for r in self.runs if r not in RUN_LABELS]
        if not self.runs or unknown:
            raise ConfigError(f"runs = {self.runs!r}: expected labels from {RUN_LABELS}")
        if self.regressor is None:
            object.__setattr__(self, "regressor", Regressor(self.robot))
        else:
            check_type(self.regressor, Regressor, "regressor")
        q0, _ = self.initial_state()
        cond = mass_matrix_condition(self.plant_model(), q0)
        if not cond <= MAX_MASS_MATRIX_CONDITION:  # the plant the true parameters make
            raise ConfigError(
                f"a_true: the plant's mass matrix is ill-conditioned at the start (condition "
                f"number {cond:.3g} scaled by its diagonal, at most "
                f"{MAX_MASS_MATRIX_CONDITION:.0e})"
            )
        try:  # the circle's settings, checked by the circle itself
            self.trajectory()
        except TypeError as e:  # a setting InclinedCircle does not take
            raise ConfigError(f"circle: {e}") from e

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (``dataclasses.replace``; checked as a new one)."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise ConfigError(f"scenario has no field(s) {unknown}")
        return dataclasses.replace(self, **changes)

    def with_parameters(
        self, a_true: np.ndarray | None = None, a_nominal: np.ndarray | None = None
    ) -> Scenario:
        """A copy with other true and/or planned parameters."""
        return self.replace(
            a_true=self.a_true if a_true is None else a_true,
            a_nominal=self.a_nominal if a_nominal is None else a_nominal,
        )  # checked as vectors by __post_init__

    # ------------------------------------------------------------------ derived
    def run_settings(
        self,
        *,
        duration: float | None = None,
        dt: float | None = None,
        mode: str | None = None,
        control_rate: float | None = None,
        record_dt: float | None = None,
        check_limits: bool = True,
    ) -> RunSettings:
        """A run's settings: those given, the scenario's for the others, checked once.

        The scenario's control rate serves in sampled mode (1 kHz if it has none); a
        control rate given with continuous mode is refused. Rows are spaced by
        ``record_dt`` if given; else, in continuous mode, by the scenario's ``record_dt`` as a
        whole number of steps (at least one); else every control sample.

        Raises:
            ConfigError: naming the setting that is wrong (:class:`RunSettings`).
        """
        if mode is not None and not isinstance(mode, str):
            raise ConfigError(f"mode {brief(mode)} is not one of ('continuous', 'sampled')")
        mode = self.mode if mode is None else mode
        dt = self.dt if dt is None else dt
        duration = self.duration if duration is None else duration
        if control_rate is None and mode == "sampled":
            control_rate = self.control_rate
        if record_dt is None and mode == "continuous" and self.record_dt is not None:
            RunSettings.count_steps(duration, dt)  # dt and duration first, as RunSettings does
            step = float(dt)
            steps = self.record_dt / step
            if not (math.isfinite(steps) and steps <= MAX_STEPS):
                raise ConfigError(
                    f"record_dt with dt = {step:g} s is {steps:.3g} steps; at most {MAX_STEPS:.0e}"
                )
            record_dt = step * max(1, round(steps))
        return RunSettings(
            dt=dt, duration=duration, mode=mode, control_rate=control_rate,
            record_dt=record_dt, check_limits=check_limits,
        )  # fmt: skip

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Inverted-chain state at ``phi0``, ``base_pose0``, joints still.

        At rest (zero momentum), or, with an :attr:`initial_momentum` ``h``, the whole robot
        moving as one rigid body with that momentum: ``H_e xdot_e = X(q) h`` (eq. 4 in the
        end-effector frame, ``X`` :func:`~ffadapt.dynamics.momentum.world_to_root_momentum_map`;
        ``H_e`` of the true plant), as a rigid capture with the joints held leaves it.
        """
        q_b = self.robot.base_configuration(self.base_pose0, self.phi0)
        q_i, _ = self.robot.to_inverted(q_b)
        v = np.zeros(self.robot.inverted_model.nv)
        if self.initial_momentum is not None:
            model = self.plant_model()
            H_e = pin.crba(model, model.createData(), q_i)[:6, :6]
            v[:6] = np.linalg.solve(
                H_e, world_to_root_momentum_map(q_i[:7]) @ self.initial_momentum
            )
        return q_i, v

    def trajectory(self) -> InclinedCircle:
        """The desired circle, starting at the initial end-effector pose."""
        q_i, _ = self.initial_state()
        return InclinedCircle(start=q_i[:3].copy(), quat=q_i[3:7].copy(), **self.circle)

    def plant_model(self) -> pin.Model:
        """The inverted model with the true parameters."""
        return self.regressor.model_with(self.a_true)

    def controller(self, adapt: bool = True, **kwargs: object) -> AdaptiveController:
        """The paper's controller for this scenario, starting from the planned parameters."""
        options = {
            "reading": self.reading,
            "dls_damping": self.dls_damping,
            "nullspace_gain": self.nullspace_gain,
            "centering_gain": self.centering_gain,
            **kwargs,
        }
        return AdaptiveController(
            self.robot,
            self.gains,
            self.a_nominal,
            adapt=adapt,
            regressor=self.regressor,
            **options,  # type: ignore[arg-type]
        )

    def make_controller(
        self, label: str, control_rate: float | None = None, **options: Any
    ) -> Controller:
        """The controller of a comparison's run ``label`` (:data:`RUN_LABELS`).

        * ``adaptive``, ``non_adaptive``: the paper's controller and its baseline
          (:meth:`controller`);
        * ``acceleration_based``: the rival the paper argues against, identifying the
          parameters from differentiated velocities and applied torques
          (:class:`~ffadapt.control.AccelerationBasedController`; its settings
          :data:`ACCELERATION_BASED_SETTINGS`, the best of the tuning sweep of docs/studies.md);
        * ``momentum_identification``: the paper's torque law on the estimate identified
          from the conservation of momentum
          (:class:`~ffadapt.control.MomentumIdentificationController`): the first moment of
          mass and the angular momentum
          (:data:`MOMENTUM_IDENTIFICATION_SETTINGS`), or the momentum rows where the scenario
          starts with a linear momentum (the first moment then moves) or
          ``linear_rows="momentum"`` asks for them;
        * ``composite``: the paper's law (13) with a pull towards the least squares of every
          first-moment row so far (composite adaptation with memory,
          :class:`~ffadapt.control.composite_memory.MemoryCompositeController`), or, where
          the scenario starts with a linear momentum or ``rows="momentum"`` asks for it, with
          the momentum prediction error of the instant and the least-squares gain of Slotine
          and Li (:class:`~ffadapt.control.composite.CompositeAdaptiveController`).

        The identifying controllers run in sampled mode, at ``control_rate`` [Hz] (default
        the scenario's); their noise model is the sensors' velocity noise
        (:meth:`~ffadapt.sim.sensors.Sensors.velocity_noise_std`), the torque aligned with
        the sensors' latency; they also estimate the world momentum when the scenario starts
        with one (:attr:`initial_momentum`: the controllers know that the target tumbled,
        not how fast). ``options`` go to the controller's constructor (its settings).
        """
        check_type(label, str, "run label")
        if label == "adaptive":
            return self.controller(adapt=True, **options)
        if label == "non_adaptive":
            return self.controller(adapt=False, **options)
        if label not in RUN_LABELS:
            raise ConfigError(f"unknown run {label!r}; known: {RUN_LABELS}")
        rate = self.control_rate if control_rate is None else control_rate
        if rate is None:
            raise ConfigError(
                f"the {label.replace('_', '-')} controller needs sampled mode and a control rate"
            )
        period = 1.0 / finite_real(rate, "control_rate", positive=True)
        law: dict[str, Any] = {
            "reading": self.reading,
            "dls_damping": self.dls_damping,
            "nullspace_gain": self.nullspace_gain,
            "centering_gain": self.centering_gain,
            "regressor": self.regressor,
        }
        estimate_momentum = self.initial_momentum is not None
        if label == "acceleration_based":
            act = self.actuators
            limits = act.effort_limits(self.robot.limits.effort) if act and act.saturate else None
            return AccelerationBasedController(
                self.robot, self.gains, self.a_nominal, control_period=period,
                sensor_latency=int(getattr(self.sensors, "latency", 0)),
                effort_limits=limits,
                **{**ACCELERATION_BASED_SETTINGS, **options}, **law,
            )  # fmt: skip
        noise = self.velocity_noise(period)
        if label == "momentum_identification":
            controller_keys = ("gate_threshold", "apply_period", "projection", "torque_law_backend")
            kwargs = {k: options.pop(k) for k in controller_keys if k in options}
            # the first-moment rows' settings, for linear_rows="first-moment" (docs/studies.md)
            rls: dict[str, Any] = {
                "position_std": float(np.max(self.position_noise(period))),
                "pose_delay": int(getattr(self.sensors, "latency", 0)),
                **MOMENTUM_IDENTIFICATION_SETTINGS,
            }
            if estimate_momentum and np.any(self.initial_momentum[:3] != 0):  # type: ignore[index]
                rls["linear_rows"] = "momentum"
            settings = RLSSettings(
                control_period=period, velocity_std=tuple(noise),
                estimate_momentum=estimate_momentum, **{**rls, **options},
            )  # fmt: skip
            return MomentumIdentificationController(
                self.robot, self.gains, self.a_nominal, settings=settings, **kwargs, **law
            )
        # composite: with memory of the first-moment rows (the default), or on the momentum
        # rows of the instant (where the first moment moves: a linear momentum at the start)
        moving = estimate_momentum and np.any(self.initial_momentum[:3] != 0)  # type: ignore[index]
        rows = options.pop("rows", "momentum" if moving else "first-moment")
        if rows not in ("momentum", "first-moment"):
            raise ConfigError(f"rows: {rows!r} is not 'momentum' or 'first-moment'")
        if rows == "first-moment":
            # the composite law with memory: the first-moment rows' Gram (docs/controller.md)
            keys = ("rate", "epsilon", "projection", "torque_law_backend")
            kwargs = {k: options.pop(k) for k in keys if k in options}
            rls = {
                "pose_delay": int(getattr(self.sensors, "latency", 0)),
                **MOMENTUM_IDENTIFICATION_SETTINGS,
            }
            settings = RLSSettings(control_period=period, velocity_std=tuple(noise),
                                   **{**rls, **options})  # fmt: skip
            return MemoryCompositeController(
                self.robot, self.gains, self.a_nominal, settings=settings, **kwargs, **law
            )
        # composite: the least-squares gain, the noise model's weight, projected
        defaults: dict[str, Any] = {
            "gain": "least-squares", "rate_limit": 200.0, "velocity_std": noise,
            "control_period": period, "projection": True,
            "momentum": "estimate" if estimate_momentum else "zero",
        }  # fmt: skip
        return CompositeAdaptiveController(
            self.robot, self.gains, self.a_nominal, **{**defaults, **options}, **law
        )

    def velocity_noise(self, control_period: float) -> np.ndarray:
        """(6+n,) the velocity noise the identifying controllers assume.

        The scenario's sensors' (:meth:`~ffadapt.sim.sensors.Sensors.velocity_noise_std`,
        in the 1 Hz band of the identifiers' row filters), or, with exact measurements, the
        white levels of :meth:`~ffadapt.sim.sensors.SensorNoise.servicer` (exact data fit
        any weighting; only the ratios between the components matter then).
        """
        sensors = self.sensors if self.sensors is not None else SensorNoise.servicer()
        return np.asarray(sensors.velocity_noise_std(self.robot, control_period), dtype=float)

    def position_noise(self, control_period: float) -> np.ndarray:
        """(3,) the end-effector position noise the identifying controllers assume [m].

        As :meth:`velocity_noise` (:meth:`~ffadapt.sim.sensors.Sensors.position_noise_std`).
        """
        sensors = self.sensors if self.sensors is not None else SensorNoise.servicer()
        return np.asarray(sensors.position_noise_std(self.robot, control_period), dtype=float)

    def true_urdf_xml(self) -> str:
        """The base-rooted URDF with the uncertain links' inertials set to ``a_true``."""
        import yourdfpy

        from ..robot.urdf import to_xml

        urdf = yourdfpy.URDF(
            robot=copy.deepcopy(self.robot.urdf.robot), build_scene_graph=False, load_meshes=False
        )
        by_name = {link.name: link for link in urdf.robot.links}
        for b, name in enumerate(self.regressor.links):
            m, c, Ic = dynamic_to_physical(self.a_true[10 * b : 10 * b + 10])
            link = by_name[name]
            origin = np.eye(4)
            origin[:3, 3] = c
            from yourdfpy import urdf as ud

            link.inertial = ud.Inertial(origin=origin, mass=m, inertia=Ic)
        return to_xml(urdf)

    @property
    def param_names(self) -> tuple[str, ...]:
        """Names of the parameters of ``a_true`` and ``a_nominal`` (base, then target)."""
        return PARAM_NAMES
