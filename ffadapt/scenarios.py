"""Scenarios: robot, true and planned parameters, start, trajectory, gains and steps.

The ``"paper"`` scenario is §IV with every number as printed; ``"practical"`` is the same
experiment with gains a 1 kHz controller can realise. Both put the chaser of
``ffadapt/models/chaser.urdf`` holding the target on a circle of radius 0.30 m inclined 30 deg
about the inertial x axis, from rest with zero total momentum; true parameters from the
URDF (the real system: base 0.8 x Table III, target Table IV, centre-of-mass offsets of
Tables V and VI), planned ones with the target's parameters zero and the base of Table III,
centre of mass at the geometric centre. The choices the paper leaves open are documented on
:func:`paper_scenario`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from . import paper
from .actuators import ActuatorModel
from .controllers.acceleration_based import AccelerationBasedController
from .controllers.adaptive import AdaptiveController
from .exceptions import ConfigError
from .gains import GAIN_SETS, Gains
from .model import FreeFloatingRobot
from .parameters import PARAM_NAMES, dynamic_to_physical, physical_to_dynamic
from .regressor import Regressor
from .sensors import SensorNoise
from .trajectory import Excitation, InclinedCircle
from .validation import brief, check_type, check_vector, real

#: the runs a comparison may hold: the paper's adaptive controller, the acceleration-based
#: rival (:mod:`ffadapt.controllers.acceleration_based`) and the non-adaptive baseline
RUN_LABELS = ("adaptive", "acceleration_based", "non_adaptive")


def planned_parameters(a_true: np.ndarray, true_base_ratio: float = 0.8) -> np.ndarray:
    """The §IV planned model (the controller's initial estimate) from the true parameters.

    Target parameters zero; base mass and inertia (about its centre of mass) the true ones
    divided by ``true_base_ratio`` (the real base is "0.8 times smaller" than the planned one),
    centre of mass at the base's geometric centre (its link origin). For the paper's chaser
    (true base 134.4 kg) that is Table III: 168 kg, diag(21.6, 24.0, 26.4) kg m^2.
    """
    if not (np.isfinite(true_base_ratio) and true_base_ratio > 0):
        raise ConfigError(f"true_base_ratio must be a positive number, got {true_base_ratio}")
    m, _, Ic = dynamic_to_physical(a_true[:10])
    base = physical_to_dynamic(m / true_base_ratio, np.zeros(3), Ic / true_base_ratio)
    return np.concatenate([base, np.zeros(10)])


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
        circle: dict of :class:`~ffadapt.trajectory.InclinedCircle` settings (radius,
            inclination, period, ramp, direction); start and orientation come from the start.
        duration: [s]. dt: integration step [s]. mode: "continuous" or "sampled".
        control_rate: [Hz] (sampled mode). record_dt: spacing of recorded rows [s].
        reading: controller reading ("exact" or "printed"). dls_damping: [kg m].
        nullspace_gain, centering_gain: the controller's null-space term (K_n [1/s], K_c
            [rad^2/s]; docs/controller.md).
        sensors, sensor_seed: what the controller measures (:class:`~ffadapt.sensors.SensorNoise`,
            sampled mode) and the noise's seed; None: the exact state.
        actuators: between command and applied torque
            (:class:`~ffadapt.actuators.ActuatorModel`); None: the command as it is.
        excitation_window: window of the run file's excitation measure [s]
            (:mod:`ffadapt.excitation`).
        runs: the controllers ``ffadapt simulate`` compares, by label
            (:data:`RUN_LABELS`, :meth:`Scenario.make_controller`).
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
    sensors: SensorNoise | None = None
    sensor_seed: int = 0
    actuators: ActuatorModel | None = None
    excitation_window: float = 5.0
    runs: tuple[str, ...] = ("adaptive", "non_adaptive")
    regressor: Regressor = field(compare=False, repr=False, default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        """Check every field where it enters.

        A scenario made or changed with bad values is refused with a :class:`ConfigError`
        naming the field.
        """
        check_type(self.name, str, "scenario name")
        check_type(self.robot, FreeFloatingRobot, "robot")
        check_type(self.gains, Gains, "gains")
        n, p = self.robot.n, 10 * (2 if self.robot.target_link else 1)
        for field_name, size in (("phi0", n), ("base_pose0", 7), ("a_true", p), ("a_nominal", p)):
            object.__setattr__(
                self, field_name, check_vector(getattr(self, field_name), size, field_name)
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
        if self.mode not in ("continuous", "sampled"):
            raise ConfigError(f"mode = {self.mode!r}: expected continuous or sampled")
        if self.reading not in ("exact", "printed"):
            raise ConfigError(f"reading = {self.reading!r}: expected exact or printed")
        if self.sensors is not None:
            check_type(self.sensors, SensorNoise, "sensors")
        if self.actuators is not None:
            check_type(self.actuators, ActuatorModel, "actuators")
        if (
            isinstance(self.sensor_seed, bool)
            or not isinstance(self.sensor_seed, int)
            or self.sensor_seed < 0
        ):
            raise ConfigError(f"sensor_seed = {self.sensor_seed!r}: expected a whole number >= 0")
        check_type(self.runs, tuple, "runs")
        unknown = [r for r in self.runs if r not in RUN_LABELS]
        if not self.runs or unknown:
            raise ConfigError(f"runs = {self.runs!r}: expected labels from {RUN_LABELS}")
        if self.regressor is None:
            object.__setattr__(self, "regressor", Regressor(self.robot))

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
    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Inverted-chain state at rest (zero momentum) at ``phi0``, ``base_pose0``."""
        q_b = self.robot.base_configuration(self.base_pose0, self.phi0)
        q_i, _ = self.robot.to_inverted(q_b)
        return q_i, np.zeros(self.robot.inverted_model.nv)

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
        self, label: str, control_rate: float | None = None
    ) -> AdaptiveController | AccelerationBasedController:
        """The controller of a comparison's run ``label`` (:data:`RUN_LABELS`).

        The paper's adaptive one, its non-adaptive baseline, or the acceleration-based
        rival (sampled mode: it needs the control rate [Hz], default the scenario's).
        """
        if label == "adaptive":
            return self.controller(adapt=True)
        if label == "non_adaptive":
            return self.controller(adapt=False)
        if label == "acceleration_based":
            rate = self.control_rate if control_rate is None else control_rate
            if rate is None:
                raise ConfigError(
                    "the acceleration-based controller needs sampled mode and a control rate"
                )
            saturating = self.actuators is not None and self.actuators.saturate
            return AccelerationBasedController(
                self.robot, self.gains, self.a_nominal, control_period=1.0 / rate,
                effort_limits=self.robot.limits.effort if saturating else None,
                reading=self.reading, dls_damping=self.dls_damping,
                nullspace_gain=self.nullspace_gain, centering_gain=self.centering_gain,
                regressor=self.regressor,
            )  # fmt: skip
        raise ConfigError(f"unknown run {label!r}; known: {RUN_LABELS}")

    def true_urdf_xml(self) -> str:
        """The base-rooted URDF with the uncertain links' inertials set to ``a_true``."""
        from .urdf import to_xml, yourdfpy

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


def _section_iv(
    name: str,
    gains: str | Gains,
    *,
    duration: float,
    dt: float,
    mode: str,
    control_rate: float | None,
    robot: FreeFloatingRobot | None,
    nullspace_gain: float,
    centering_gain: float,
) -> Scenario:
    """The experiment of §IV on the shipped chaser, with the given gains and steps.

    The choices the paper leaves open are documented on :func:`paper_scenario`.
    """
    robot = paper.load_paper_chaser() if robot is None else robot
    if isinstance(gains, str):
        if gains not in GAIN_SETS:
            raise ConfigError(f"unknown gain set {gains!r}; known: {sorted(GAIN_SETS)}")
        gains = GAIN_SETS[gains](robot.n)
    reg = Regressor(robot)
    a_true = reg.parameters_from_urdf()
    return Scenario(
        name=name,
        robot=robot,
        phi0=np.asarray(paper.INITIAL_PHI, dtype=float).copy(),
        base_pose0=np.asarray(paper.INITIAL_BASE_POSE, dtype=float).copy(),
        a_true=a_true,
        a_nominal=planned_parameters(a_true, paper.TRUE_BASE_RATIO),
        gains=gains,
        circle={
            "radius": 0.30,
            "inclination": float(np.deg2rad(30.0)),
            "period": 30.0,
            "ramp": 2.0,
            "direction": paper.CIRCLE_DIRECTION,
            "start_angle": float(paper.CIRCLE_START_ANGLE),
        },
        duration=duration,
        dt=dt,
        mode=mode,
        control_rate=control_rate,
        nullspace_gain=nullspace_gain,
        centering_gain=centering_gain,
        regressor=reg,
    )


def paper_scenario(
    *,
    duration: float = 32.0,
    dt: float = 1e-4,
    mode: str = "continuous",
    control_rate: float | None = None,
    robot: FreeFloatingRobot | None = None,
    seed: int | None = None,
) -> Scenario:
    """§IV of the paper with every number as printed.

    The gains of :meth:`Gains.paper`
    (K_v = diag(20, 20, 20, 3000, 3000, 3000), Λ = 0.3 I, Λ_q = 0.2 I, Γ⁻¹), the real and
    planned parameters of §IV and Tables III-VI, the controller of eqs. (9)-(14) without
    additions (no null-space term), inside the integrator; the step is 0.1 ms, which the
    orientation gain of 3000 1/s (a 0.33 ms time constant) needs. ``seed`` is accepted for a
    uniform factory signature and not used (the scenario is deterministic).

    The choices of ours (not in the paper):

    * start: base at the origin, attitude :data:`ffadapt.paper.INITIAL_BASE_POSE`, joints
      at :data:`ffadapt.paper.INITIAL_PHI`, at rest (zero momentum);
    * circle: 0.30 m, 30 deg about the world x axis, through the initial end-effector
      position, which is the circle's point at :data:`ffadapt.paper.CIRCLE_START_ANGLE`
      (0.54 rad past the point nearest the base), traversed with direction
      :data:`ffadapt.paper.CIRCLE_DIRECTION`, one revolution per 30 s at full speed, reached
      by a 2 s smoothstep ramp of the angular rate; desired orientation constant (the
      initial one);
    * duration 32 s (one revolution); rows recorded every 10 ms.
    """
    return _section_iv(
        "paper", "paper", duration=duration, dt=dt, mode=mode, control_rate=control_rate,
        robot=robot, nullspace_gain=0.0, centering_gain=0.0,
    )  # fmt: skip


def practical_scenario(
    *,
    duration: float = 32.0,
    dt: float = 1e-3,
    mode: str = "continuous",
    control_rate: float | None = None,
    robot: FreeFloatingRobot | None = None,
    seed: int | None = None,
) -> Scenario:
    """§IV as :func:`paper_scenario`, with gains a 1 kHz controller can realise.

    :meth:`Gains.practical` (K_v's orientation entries 20 instead of 3000 1/s, Λ and Λ_q ten
    times the paper's, Γ⁻¹ as printed), a 1 ms step, and the null-space term that steers
    the redundant joint towards mid-range (K_n = 2 1/s, K_c = 0.5 rad²/s).
    """
    return _section_iv(
        "practical", "practical", duration=duration, dt=dt, mode=mode,
        control_rate=control_rate, robot=robot, nullspace_gain=2.0, centering_gain=0.5,
    )  # fmt: skip


def practical_fast_adaptation_scenario(**options: Any) -> Scenario:
    """:func:`practical_scenario` with Γ⁻¹ ten times the paper's (faster adaptation)."""
    sc = practical_scenario(**options)
    g = sc.gains
    fast = Gains(
        g.K_v, g.Lambda, g.Lambda_q, 10.0 * g.Gamma_inv, name="practical-fast-adaptation", n=g.n
    )
    return sc.replace(name="practical-fast-adaptation", gains=fast)


def practical_sampled_scenario(**options: Any) -> Scenario:
    """:func:`practical_scenario` with the controller sampled at 1 kHz.

    Its torque is held between samples, as on a robot.
    """
    options.setdefault("mode", "sampled")
    options.setdefault("control_rate", 1000.0)
    return practical_scenario(**options).replace(name="practical-sampled")


def random_target_scenario(seed: int | None = 0, **options: Any) -> Scenario:
    """:func:`practical_scenario` with a random true target drawn from ``seed``.

    Mass uniform in [70, 210] kg, principal inertias the paper's scaled by mass/140 and by a
    factor uniform in [0.8, 1.2] each (redrawn until the triangle inequality holds),
    centre-of-mass deviation uniform in [-0.1, 0.1] m per axis. The planned model is the
    paper's (target zero, base of Table III).
    """
    rng = np.random.default_rng(0 if seed is None else seed)
    sc = practical_scenario(**options)
    mass = rng.uniform(70.0, 210.0)
    while True:
        I = np.asarray(paper.TARGET_INERTIA) * mass / paper.TARGET_MASS * rng.uniform(0.8, 1.2, 3)
        if 2 * I.max() <= I.sum():
            break
    com = rng.uniform(-0.1, 0.1, 3)
    a_true = sc.a_true.copy()
    a_true[10:] = physical_to_dynamic(mass, com, I)
    return sc.replace(name="random-target", a_true=a_true)


def paper_noisy_scenario(**options: Any) -> Scenario:
    """The paper's claim on a robot's sensing and actuation.

    :func:`practical_scenario` sampled at 1 kHz (the printed orientation gain of 3000 1/s cannot
    be realised at that rate) with the servicer's sensors (:meth:`SensorNoise.servicer`: noise,
    gyro bias drift, 18-bit encoders, one period of latency), joint torques saturating at the
    URDF effort limits, and three runs: the paper's adaptive controller, the acceleration-based
    rival and the non-adaptive baseline.
    """
    options.setdefault("mode", "sampled")
    options.setdefault("control_rate", 1000.0)
    return practical_scenario(**options).replace(
        name="paper-noisy",
        sensors=SensorNoise.servicer(),
        actuators=ActuatorModel(saturate=True),
        runs=RUN_LABELS,
    )


#: the excitation of ``paper-excited``: 2 cm of radius at 0.1 Hz, 0.03, 0.03 and 0.06 rad about
#: the end-effector's x, y and z axes at 0.11, 0.17 and 0.23 Hz (incommensurate, so that the
#: directions mix); larger amplitudes brought the target within 2 cm of the base
PAPER_EXCITATION = Excitation(0.02, 0.1, (0.03, 0.03, 0.06), (0.11, 0.17, 0.23), ramp=2.0)
#: adaptation gain of ``paper-excited``, times the paper's Γ⁻¹
EXCITED_GAMMA_SCALE = 30.0


def paper_excited_scenario(**options: Any) -> Scenario:
    """Persistent excitation (§IV's closing remark).

    :func:`practical_scenario` with
    :data:`PAPER_EXCITATION` superposed on the circle and Γ⁻¹ thirty times the paper's.

    With Γ⁻¹ as printed the estimates move a few kilograms in a revolution whatever the
    excitation; thirty times faster, they move towards the truth within it (docs/studies.md
    gives the distances; 100 times overshot by 20 % on the target mass and 95 % on the
    base's). The excited circle runs on the Python backend.
    """
    sc = practical_scenario(**options)
    g = sc.gains
    gains = Gains(g.K_v, g.Lambda, g.Lambda_q, EXCITED_GAMMA_SCALE * g.Gamma_inv,
                  name="practical-excited", n=g.n)  # fmt: skip
    return sc.replace(
        name="paper-excited",
        gains=gains,
        circle={**sc.circle, "excitation": PAPER_EXCITATION},
        actuators=ActuatorModel(saturate=True),  # never reached here (21 N m of 50)
    )


#: registry of named scenarios: name -> factory(**options) -> Scenario
SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "paper": paper_scenario,
    "practical": practical_scenario,
    "practical-fast-adaptation": practical_fast_adaptation_scenario,
    "practical-sampled": practical_sampled_scenario,
    "random-target": random_target_scenario,
    "paper-noisy": paper_noisy_scenario,
    "paper-excited": paper_excited_scenario,
}


def get_scenario(name: str = "paper", **options: object) -> Scenario:
    """A named scenario (see :data:`SCENARIOS`)."""
    if not isinstance(name, str) or name not in SCENARIOS:
        raise ConfigError(f"unknown scenario {brief(name)}; known: {sorted(SCENARIOS)}")
    seed = options.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ConfigError(f"seed = {brief(seed)}: expected a whole number >= 0")
    try:
        return SCENARIOS[name](**options)
    except TypeError as e:  # an option the factory does not take
        raise ConfigError(f"scenario {name!r}: {e}") from e
