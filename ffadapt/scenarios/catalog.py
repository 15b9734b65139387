"""The named scenarios (:data:`SCENARIOS`, :func:`get_scenario`).

The ``"paper"`` scenario is §IV with every number as printed; ``"practical"`` is the same
experiment with gains a 1 kHz controller can realise. Both put the chaser of
``ffadapt/robot/models/chaser.urdf`` holding the target on a circle of radius 0.30 m inclined 30 deg
about the inertial x axis, from rest with zero total momentum; true parameters from the
URDF (the real system: base 0.8 x Table III, target Table IV, centre-of-mass offsets of
Tables V and VI), planned ones with the target's parameters zero and the base of Table III,
centre of mass at the geometric centre. The choices the paper leaves open are documented on
:func:`paper_scenario`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.gains import GAIN_SETS, Gains
from ..dynamics.parameters import dynamic_to_physical, physical_to_dynamic
from ..dynamics.regressor import Regressor
from ..exceptions import ConfigError
from ..robot.model import FreeFloatingRobot
from ..sim.actuators import ActuatorModel
from ..sim.navigation import ServicerSensors
from ..sim.trajectory import Excitation
from ..validation import brief, check_type, check_vector, real, whole
from . import paper
from .scenario import RUN_LABELS, Scenario, planned_parameters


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
    check_type(robot, FreeFloatingRobot, "robot")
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

    * start: base at the origin, attitude :data:`ffadapt.scenarios.paper.INITIAL_BASE_POSE`, joints
      at :data:`ffadapt.scenarios.paper.INITIAL_PHI`, at rest (zero momentum);
    * circle: 0.30 m, 30 deg about the world x axis, through the initial end-effector
      position, which is the circle's point at :data:`ffadapt.scenarios.paper.CIRCLE_START_ANGLE`
      (0.54 rad past the point nearest the base), traversed with direction
      :data:`ffadapt.scenarios.paper.CIRCLE_DIRECTION`, one revolution per 30 s at full speed,
      reached by a 2 s smoothstep ramp of the angular rate; desired orientation constant (the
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
    rng = np.random.default_rng(0 if seed is None else whole(seed, "seed", low=0))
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
    be realised at that rate) with a servicer's sensors
    (:meth:`~ffadapt.sim.navigation.ServicerSensors.servicer`: 20 Hz vision with 50 ms of
    latency, a gyro with bias drift, 18-bit encoders, the navigation filter that derives the
    velocities), the position gain matched to them (:meth:`~ffadapt.control.Gains.servicer`,
    8 1/s), joint torques saturating at the URDF effort limits, and the runs of
    :data:`~ffadapt.scenarios.scenario.RUN_LABELS`: the paper's adaptive controller, its
    rivals and the non-adaptive baseline.
    """
    options.setdefault("mode", "sampled")
    options.setdefault("control_rate", 1000.0)
    sc = practical_scenario(**options)
    return sc.replace(
        name="paper-noisy",
        gains=Gains.servicer(sc.robot.n),
        sensors=ServicerSensors.servicer(),
        actuators=ActuatorModel(saturate=True),
        runs=RUN_LABELS,
    )


#: the tumble of ``paper-tumbling``: 5 deg/s about this world axis (normalised), which makes
#: 55, 78 and 38 deg with the end-effector frame's x, y and z axes at the start (aligned with
#: none of them)
TUMBLE_RATE = float(np.deg2rad(5.0))  # [rad/s]
TUMBLE_AXIS = (1.0, -1.0, 1.0)


def tumbling_momentum(
    scenario: Scenario, rate: float = TUMBLE_RATE, axis: tuple[float, float, float] = TUMBLE_AXIS
) -> np.ndarray:
    """(6,) the world momentum of the scenario's true target tumbling before the grasp.

    The chaser at rest, the target spinning at ``rate`` [rad/s] about ``axis`` (world) about
    its centre of mass, which is at rest: ``h = [0; R I_c R^T omega]`` (linear; angular about
    the world origin), ``I_c`` the true target's inertia about its centre of mass and ``R`` its
    orientation at the start. A rigid capture with the joints held conserves it.
    """
    rate = real(rate, "rate")
    ax = check_vector(axis, 3, "axis")
    if not (np.isfinite(rate) and np.linalg.norm(ax) > 0):
        raise ConfigError(f"tumble: rate {rate!r} rad/s and axis {axis!r} must be finite, non-zero")
    robot = scenario.robot
    if robot.target_link is None:
        raise ConfigError("tumble: the scenario's robot has no target link")
    q_b = robot.base_configuration(scenario.base_pose0, scenario.phi0)
    m, d = robot.base_model, robot.base_data
    pin.framesForwardKinematics(m, d, q_b)
    R = d.oMf[m.getFrameId(robot.target_link)].rotation
    _, _, I_c = dynamic_to_physical(scenario.a_true[10:20])
    omega = rate * ax / np.linalg.norm(ax)
    return np.concatenate([np.zeros(3), R @ I_c @ R.T @ omega])


def paper_tumbling_scenario(**options: Any) -> Scenario:
    """:func:`paper_noisy_scenario` with a target that tumbled when it was grasped.

    5 deg/s about an axis aligned with none of the end-effector's
    (:data:`TUMBLE_RATE`, :data:`TUMBLE_AXIS`): the total momentum is not zero (1.8 kg m²/s
    for the paper's target) and unknown to the controllers, which estimate it with the
    parameters where they identify (:meth:`~ffadapt.scenarios.Scenario.make_controller`).
    """
    sc = paper_noisy_scenario(**options)
    return sc.replace(name="paper-tumbling", initial_momentum=tumbling_momentum(sc))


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
    base's). The excited circle runs on either backend.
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
    "paper-tumbling": paper_tumbling_scenario,
}


def get_scenario(name: str = "practical", **options: object) -> Scenario:
    """A named scenario (see :data:`SCENARIOS`)."""
    if not isinstance(name, str) or name not in SCENARIOS:
        raise ConfigError(f"unknown scenario {brief(name)}; known: {sorted(SCENARIOS)}")
    seed = options.get("seed")
    if seed is not None:
        try:
            options["seed"] = whole(seed, "seed", low=0)
        except ConfigError:
            raise ConfigError(f"seed = {brief(seed)}: expected a whole number >= 0") from None
    try:
        return SCENARIOS[name](**options)
    except TypeError as e:  # an option the factory does not take
        raise ConfigError(f"scenario {name!r}: {e}") from e
