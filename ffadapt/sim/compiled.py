"""The compiled closed-loop core ``ffadapt._core`` and how the Python objects map onto it.

The core (C++ on Pinocchio, ``cpp/``) holds the same pieces as the Python reference: the
regressor of :mod:`ffadapt.dynamics.regressor`, the controller of
:mod:`ffadapt.control.adaptive`, the inclined circle and its excitation of
:mod:`ffadapt.sim.trajectory`, the sensor models of :mod:`ffadapt.sim.sensors` and
:mod:`ffadapt.sim.navigation`, the actuators of :mod:`ffadapt.sim.actuators`, the plant and
the Munthe-Kaas RK4 of :mod:`ffadapt.sim.loop`, and the recorder of
:mod:`ffadapt.sim.recording`, which records the keys of :func:`ffadapt.sim.schema.row_shapes`.
It is built from what Python already has:

* the inverted chain's URDF XML as Python writes it (``robot.inverted_urdf``; the one
  re-rooting implementation stays in :mod:`ffadapt.robot.reroot`), parsed by Pinocchio's C++ URDF
  parser, with the body inertias copied from Python's Pinocchio models (the known-link model
  of the regressor, the true plant), so that the two sides hold the same numbers;
* the uncertain bodies' joint ids and 10x10 parameter maps ``M``, the base link's offset;
* settings objects filled field by field, by name, from public attributes: the controller's
  gains and options (``_core.ControllerSettings``), the circle's centre, plane, timing and
  excitation (``_core.CircleSettings``), the sensors' levels and the navigation filter's
  gains as the Python model of the run computed them (``_core.SensorNoise``,
  ``_core.ServicerSensors``), the actuators (``_core.ActuatorModel``), the run's
  :class:`~ffadapt.sim.settings.RunSettings` and the robot's limits
  (``_core.SimulatorSettings``). Their values are checked by the Python classes that hold
  them; the core checks only that the sizes fit together;
* the noise of the sensors and actuators as :class:`~ffadapt.sim.noise.NoiseStream` rows of
  the run's seeds, the very rows the Python models read.

Any :class:`~ffadapt.control.Controller` runs on the compiled plant:
:class:`~ffadapt.control.AdaptiveController` itself (not a subclass, which may override
``compute``) as the core's own C++ controller, any other one called back from the core's
loop once per control period (sampled mode) or per RK4 stage (continuous mode) through
:class:`PythonControl`. The trajectory must be an
:class:`~ffadapt.sim.trajectory.InclinedCircle` (excited or not), the sensors
:class:`~ffadapt.sim.sensors.SensorNoise` or :class:`~ffadapt.sim.navigation.ServicerSensors`
(or none), the actuators an :class:`~ffadapt.sim.actuators.ActuatorModel` (or none): every
model the package ships; anything else runs on the Python backend.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from types import ModuleType
from typing import TYPE_CHECKING, cast

import numpy as np
import pinocchio as pin

from .. import _native
from ..control.adaptive import AdaptiveController
from ..control.compiled import make_controller
from ..control.controller import Controller
from ..control.signals import Measurement, Reference
from ..dynamics.compiled import _check_structure, inverted_xml, raw_inertias
from ..exceptions import BackendUnavailable, ConfigError
from ..robot.model import FreeFloatingRobot
from ..validation import check_type
from .actuators import ActuatorModel
from .loop import (
    _Stop,
    call_controller,
    check_discrete_time,
    check_sensing,
    checked_estimate,
    checked_hook,
    checked_weight,
    controller_state_size,
    identifies,
    parameter_error,
)
from .navigation import ServicerSensorModel, ServicerSensors
from .noise import NoiseStream
from .schema import row_shapes
from .sensors import SensorNoise, Sensors
from .settings import RunSettings
from .trajectory import Excitation, InclinedCircle

if TYPE_CHECKING:  # ffadapt.scenarios.run imports this module (at run time, inside functions)
    from .recording import SimulationResult

#: why ``ffadapt._core`` did not import ("" if it did)
_IMPORT_ERROR = _native.IMPORT_ERROR
if TYPE_CHECKING:  # the build's stub, ffadapt/_core.pyi: the core's real signatures
    from .. import _core
else:
    _core = _native._core  # None where it is not built

#: the backends simulate() accepts
BACKENDS = ("auto", "compiled", "python")

#: how to get the compiled core, for the error where it is missing
BUILD_HINT = _native.BUILD_HINT


def is_available() -> bool:
    """Whether ``ffadapt._core`` is built and importable."""
    return _core is not None


def unavailable_reason() -> str:
    """Why the core is not available ("" if it is)."""
    return "" if _core is not None else f"{BUILD_HINT}; import failed: {_IMPORT_ERROR}"


def core() -> ModuleType:
    """The ``ffadapt._core`` module; :class:`BackendUnavailable` saying how to build it."""
    if _core is None:
        raise BackendUnavailable(BUILD_HINT)
    return _core


def unsupported(
    controller: object, trajectory: object, sensors: object = None, actuators: object = None
) -> str:
    """Why the compiled core cannot run this closed loop ("" if it can).

    The core runs any :class:`Controller` (the paper's :class:`AdaptiveController` in C++,
    any other called back in Python) on an :class:`InclinedCircle`, excited or not, with
    the sensor and actuator models the package ships.
    """
    if not isinstance(controller, Controller):
        return f"runs a Controller, not {type(controller).__name__}"
    if type(trajectory) is not InclinedCircle:
        return f"runs an InclinedCircle, not {type(trajectory).__name__}"
    if sensors is not None and type(sensors) not in (SensorNoise, ServicerSensors):
        return f"has no model of {type(sensors).__name__} sensors"
    if actuators is not None and type(actuators) is not ActuatorModel:
        return f"has no model of {type(actuators).__name__} actuators"
    return ""


def supports(
    controller: object, trajectory: object, sensors: object = None, actuators: object = None
) -> bool:
    """Whether the compiled core can run this closed loop (:func:`unsupported`)."""
    return not unsupported(controller, trajectory, sensors, actuators)


def resolve_backend(
    backend: str,
    controller: object,
    trajectory: object,
    sensors: object = None,
    actuators: object = None,
) -> str:
    """``"compiled"`` or ``"python"`` for a requested backend.

    ``auto`` takes the compiled core where it is built and supports the run (else Python).
    Raises :class:`ConfigError` for an unknown backend or a run the core cannot do, and
    :class:`BackendUnavailable` for ``compiled`` where it is not built.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"backend {backend!r} is not one of {BACKENDS}")
    if backend == "python":
        return "python"
    reason = unsupported(controller, trajectory, sensors, actuators)
    if backend == "auto":
        return "compiled" if is_available() and not reason else "python"
    core()
    if reason:
        raise ConfigError(
            f"backend 'compiled' {reason}; use backend 'python' or 'auto' for this run"
        )
    return "compiled"


# --------------------------------------------------------------------------- the objects


def circle_settings(traj: InclinedCircle) -> _core.CircleSettings:
    """The circle's centre and plane as the Python object computed them, and its timing."""
    core()
    s = _core.CircleSettings()
    s.center = traj.center
    s.u = traj.u
    s.w = traj.w
    s.quat = np.asarray(traj.quat, dtype=float)
    s.radius = float(traj.radius)
    s.period = float(traj.period)
    s.ramp = float(traj.ramp)
    s.direction = float(traj.direction)
    s.start_angle = float(traj.start_angle)
    if traj.excitation is not None:
        s.excited = True
        s.excitation = excitation_settings(traj.excitation)
    return s


def make_trajectory(traj: InclinedCircle) -> _core.InclinedCircle:
    """The core's inclined circle."""
    return _core.InclinedCircle(circle_settings(traj))


def make_plant(
    robot: FreeFloatingRobot, plant_model: pin.Model, base_chain: bool = False
) -> _core.Plant:
    """The core's plant: the inverted chain with ``plant_model``'s inertias.

    ``base_chain``: also the base-rooted chain (kinematics only), which the servicer's
    navigation filter needs.
    """
    core()
    _check_structure(robot, plant_model, "the plant model")
    return _core.Plant(
        inverted_xml(robot),
        raw_inertias(plant_model),
        robot.base_link,
        robot.link_offsets[robot.base_link].homogeneous,
        robot.urdf_xml() if base_chain else "",
        robot.ee_link if base_chain else "",
    )


def excitation_settings(e: Excitation) -> _core.Excitation:
    """The excitation's settings, by name."""
    core()
    s = _core.Excitation()
    s.radius_amplitude = float(e.radius_amplitude)
    s.radius_frequency = float(e.radius_frequency)
    s.orientation_amplitude = np.asarray(e.orientation_amplitude, dtype=float)
    s.orientation_frequency = np.asarray(e.orientation_frequency, dtype=float)
    s.ramp = float(e.ramp)
    return s


def sensor_model(
    sensors: Sensors, robot: FreeFloatingRobot, plant: _core.Plant, control_period: float, seed: int
) -> _core.MeasurementModel:
    """The core's model of the shipped sensors over a run, with its own stream of ``seed``.

    The settings are those of the Python model of the same run (``sensors.model(...)``,
    which also checks them against the control period): the levels of
    :class:`SensorNoise`, or what :class:`ServicerSensorModel` computed (frame spacing and
    latency in control periods, the filter gains, the joint-rate filter's section).
    """
    core()
    n = robot.n
    model = sensors.model(robot, control_period, seed)
    if isinstance(sensors, SensorNoise):
        levels = _core.SensorNoise()
        for name in ("ee_position", "ee_attitude", "ee_linear_velocity", "ee_angular_velocity",
                     "ee_angular_velocity_bias", "joint_angle", "joint_rate", "joint_rate_bias",
                     "encoder_counts", "latency"):  # fmt: skip
            setattr(levels, name, getattr(sensors, name))
        return _core.SensorModel(n, levels, control_period, NoiseStream(seed, 15 + 3 * n))
    servicer = cast(ServicerSensorModel, model)
    s = _core.ServicerSensors()
    for name in ("vision_position", "vision_attitude", "gyro_noise", "gyro_bias", "joint_angle",
                 "encoder_counts", "latency"):  # fmt: skip
        setattr(s, name, getattr(sensors, name))
    for name in ("dt", "frame_every", "frame_latency", "gain_attitude", "alpha", "beta"):
        setattr(s, name, getattr(servicer, name))
    s.sos = np.asarray(servicer.sos, dtype=float)
    s.zi_step = np.asarray(servicer.zi_step, dtype=float)
    return _core.ServicerSensorModel(plant, s, NoiseStream(seed, 12 + n))


def actuator_model(actuators: ActuatorModel, robot: FreeFloatingRobot) -> _core.Actuators:
    """The core's actuators over a run, with their own stream of the model's seed."""
    core()
    m = _core.ActuatorModel()
    m.saturate = bool(actuators.saturate)
    m.torque_noise = float(actuators.torque_noise)
    m.lag = float(actuators.lag)
    effort = actuators.effort_limits(robot.limits.effort)
    return _core.Actuators(m, effort, NoiseStream(actuators.seed, robot.n))


def simulator_settings(
    robot: FreeFloatingRobot,
    settings: RunSettings,
    Gamma: np.ndarray | None = None,
    a_true: np.ndarray | None = None,
) -> _core.SimulatorSettings:
    """A run's settings, the robot's limits and what the Lyapunov functions need, by name.

    Args:
        robot: the robot (joint limits, URDF order; joint names, inverted chain's order).
        settings: the run's checked settings.
        Gamma: (p, p) Γ, with ``a_true``, for the Lyapunov functions; None for none.
        a_true: (p,) true parameters, with ``Gamma``.
    """
    core()
    s = _core.SimulatorSettings()
    s.dt = settings.dt
    s.mode = settings.mode
    s.substeps = settings.substeps
    s.record_every = settings.record_every
    s.check_limits = settings.check_limits
    if Gamma is not None and a_true is not None:
        s.Gamma = np.asarray(Gamma, dtype=float)
        s.a_true = np.asarray(a_true, dtype=float)
    s.lower = np.asarray(robot.limits.lower, dtype=float)
    s.upper = np.asarray(robot.limits.upper, dtype=float)
    s.inverted_joint_names = list(robot.inverted_joint_names)
    return s


# --------------------------------------------------------------------------- Python controllers


def _read_only(a: np.ndarray) -> np.ndarray:
    """A view of ``a`` that cannot be written through."""
    view = a.view()
    view.flags.writeable = False
    return view


class PythonControl:
    """A Python :class:`Controller` as the core's loop calls it (``_core.PythonController``).

    The run's one :class:`Measurement` and :class:`Reference` are made here, their arrays
    read-only views of the buffers the core writes before each call (``q_buffer``,
    ``v_buffer``, ``pose_buffer``, ``twist_buffer``, ``accel_buffer``; the controller's state
    ``state_buffer``, made at :meth:`start`). A call then costs the controller's own Python
    and little else, and a controller can never write into the plant, the loop or the record
    (writing into its inputs raises, which stops the run as a controller error). They hold the
    values of the call: a controller that keeps one past it must copy it.

    Each method is one call of the interface under the Python loop's contract
    (:func:`ffadapt.sim.loop.call_controller`): what the controller returns is checked there,
    and a breach raises :class:`~ffadapt.sim.loop._Stop` (``Stop``), which the core turns into
    the same stop, message and category.

    Args:
        controller: the controller.
        n: arm joints.
    """

    Stop = _Stop

    def __init__(self, controller: Controller, n: int) -> None:  # noqa: D107
        self.controller = controller
        self.n = n
        self.q_buffer, self.v_buffer = np.zeros(7 + n), np.zeros(6 + n)
        self.pose_buffer, self.twist_buffer, self.accel_buffer = (np.zeros(k) for k in (7, 6, 6))
        self.measurement = Measurement(0.0, _read_only(self.q_buffer), _read_only(self.v_buffer))
        self.reference = Reference(
            _read_only(self.pose_buffer),
            _read_only(self.twist_buffer),
            _read_only(self.accel_buffer),
        )
        self.state_buffer = np.zeros(0)
        self.state = _read_only(self.state_buffer)
        #: the estimate's size in the run (the probe of the simulator), None until known
        self.p: int | None = None
        #: whether the rows also get the estimator group (the identifier's estimate and the
        #: momentum estimate, kept here a row at a time: the core records neither)
        self.identifies = False
        self.identified: list[np.ndarray] = []
        self.momentum: list[np.ndarray] = []
        #: the true parameters and world momentum (for the certified V's parameter term, a
        #: row at a time: the core adds only the kinetic term), None without them
        self.a_true: np.ndarray | None = None
        self.h_true = np.zeros(6)
        self.parameter_terms: list[float] = []

    def _at(self, t: float) -> Measurement:
        """The run's measurement, taken at ``t`` (the one frozen dataclass of the run)."""
        object.__setattr__(self.measurement, "t", t)
        return self.measurement

    def start(self, t: float) -> np.ndarray:
        """``initial_state`` of the measurement taken at ``t``; the state's buffer sized to it."""
        x = np.array(self.controller.initial_state(self._at(t), self.reference), dtype=float)
        if x.ndim != 1:
            raise _Stop(
                "controller_error",
                f"controller's initial_state returned shape {x.shape} at t = 0 s, expected a "
                "vector",
            )
        self.state_buffer = x.copy()
        self.state = _read_only(self.state_buffer)
        self.identified, self.momentum, self.parameter_terms = [], [], []
        return x

    def compute(
        self, t: float, t_measured: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(tau, state_derivative, reference_velocity)`` at loop time ``t``, checked."""
        out = call_controller(
            self.controller, self._at(t_measured), self.reference, self.state, t, self.n
        )
        v_r = out.reference_velocity
        return (
            np.asarray(out.tau, dtype=float),
            np.asarray(out.state_derivative, dtype=float),
            None if v_r is None else np.asarray(v_r, dtype=float),
        )

    def estimate(self, t: float) -> np.ndarray | None:
        """``parameter_estimate`` of the state in the buffer (for the row at ``t``), checked.

        The core asks for it once per row. The row's other hooks are asked here too, in the
        Python loop's order, and kept: the momentum estimate and, with the estimator group,
        the identifier's estimate; the weight of the certified V, whose parameter term
        ``1/2 x̃^T W x̃`` (NaN where there is none) completes the core's kinetic term.
        """
        a_hat = checked_estimate(self.controller, self.state, t, self.p)
        h_hat = checked_hook(self.controller, "momentum_estimate", self.state, t, 6)
        if self.identifies and self.p:
            a_id = checked_hook(self.controller, "identified_estimate", self.state, t, self.p)
            self.identified.append(np.full(self.p, np.nan) if a_id is None else a_id)
            self.momentum.append(np.full(6, np.nan) if h_hat is None else h_hat)
        term = np.nan
        a_true = self.a_true
        if a_true is not None and a_hat is not None and a_hat.shape == a_true.shape:
            W = checked_weight(self.controller, self.state, t, a_true.size)
            if W is not None:
                error = parameter_error(W, a_true, a_hat, self.h_true, h_hat)
                term = float(0.5 * error @ W @ error)
        self.parameter_terms.append(term)
        return a_hat

    def with_parameter_term(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Both Lyapunov columns of the core (kinetic terms) plus the rows' parameter terms."""
        rows = len(arrays["t"])
        terms = np.full(rows, np.nan)
        kept = np.array(self.parameter_terms[:rows], dtype=float)
        terms[: kept.size] = kept
        out = dict(arrays)
        for key in ("lyapunov", "lyapunov_paper"):
            column = np.asarray(arrays[key], dtype=float) + terms
            column[~np.isfinite(column)] = np.nan  # a run file holds no infinity
            out[key] = column
        return out

    def estimator_rows(self, rows: int) -> dict[str, np.ndarray]:
        """The estimator group's arrays of the run's ``rows`` rows (NaN where none was asked)."""
        out = {}
        for key, kept, size in (("a_identified", self.identified, self.p or 0),
                                ("momentum_estimate", self.momentum, 6)):  # fmt: skip
            a = np.full((rows, size), np.nan)
            if kept:
                got = np.array(kept[:rows])
                a[: len(got)] = got
            out[key] = a
        return out


# --------------------------------------------------------------------------- the closed loop


class CompiledSimulator:
    """:class:`ffadapt.sim.loop.Simulator` on the compiled core.

    The same arguments, the same settings checks, the same run result (rows, stop categories
    and messages). The paper's :class:`AdaptiveController` runs in C++ and a run makes no
    Python call per step (only a poll every :data:`POLL_EVERY` control steps for Ctrl-C and
    the progress bar, and a block of noise every thousand samples); any other controller is
    called back (:class:`PythonControl`).

    Raises:
        BackendUnavailable: the core is not built.
        ConfigError: a controller, trajectory or model the core does not run, sensing that
            needs another mode, or bad settings.
    """

    #: control steps between two polls of Ctrl-C and the progress bar
    POLL_EVERY = 100

    def __init__(
        self,
        robot: FreeFloatingRobot,
        plant_model: pin.Model,
        controller: Controller,
        trajectory: Callable[[float], Reference],
        settings: RunSettings,
        *,
        a_true: np.ndarray | None = None,
        sensors: Sensors | None = None,
        sensor_seed: int = 0,
        actuators: ActuatorModel | None = None,
    ) -> None:
        """Check the core and the closed loop; build the core's pieces."""
        core()
        check_type(settings, RunSettings, "settings")
        if not supports(controller, trajectory, sensors, actuators):
            resolve_backend("compiled", controller, trajectory, sensors, actuators)  # raises
        check_sensing(settings.mode, sensors, actuators)
        check_discrete_time(controller, settings)
        controller_state_size(controller)  # checked as the Python loop checks it
        circle = cast(InclinedCircle, trajectory)  # supports() checked the exact type
        self.settings = settings
        self.robot = robot
        self.controller = controller
        self.trajectory = circle
        self.a_true = None if a_true is None else np.asarray(a_true, dtype=float)
        #: whether the controller is the core's own (the paper's, exactly), not called back
        self.builtin = type(controller) is AdaptiveController
        self.groups = ("sensors",) * (sensors is not None) + ("actuators",) * (
            actuators is not None
        )
        #: whether the run file gets the estimator group (a Python controller's, which the
        #: glue records: the core does not)
        self.estimator = type(controller) is not AdaptiveController and identifies(controller)
        servicer = isinstance(sensors, ServicerSensors)
        self._plant = make_plant(robot, plant_model, base_chain=servicer)
        self._plant_model = plant_model
        self._circle = make_trajectory(circle)
        #: the core's sensor model and actuators of the run (None where there are none)
        self.core_sensors = None
        if sensors is not None:
            self.core_sensors = sensor_model(
                sensors, robot, self._plant, settings.control_period, sensor_seed
            )
        self.core_actuators = None if actuators is None else actuator_model(actuators, robot)
        if self.builtin:
            adaptive = cast(AdaptiveController, controller)
            self.core_controller: _core.Controller = make_controller(adaptive)
            self._glue: PythonControl | None = None
            self._p: int | None = adaptive.p
        else:
            self._glue = PythonControl(controller, robot.n)
            self._p = None  # the estimate's size, probed at the start of a run
        self._core: _core.Simulator | None = None
        self._core_p: int | None = None

    @property
    def keys(self) -> dict[str, tuple[int, ...]]:
        """The run-file keys the loop records, with their per-row shapes."""
        groups = self.groups + ("estimator",) * self.estimator
        return row_shapes(self.robot.n, groups, self._parameter_count())

    def _parameter_count(self) -> int:
        """Entries of the controller's estimate (0 for none).

        The built-in one's p, or for a Python controller a probe of a state of its size, as
        the Python loop does at the start of a run.
        """
        if self._p is not None:
            return self._p
        ctrl = self.controller
        probe = ctrl.parameter_estimate(np.zeros(ctrl.state_size()))
        return 0 if probe is None else len(probe)

    @property
    def without_python(self) -> bool:
        """Whether the loop runs in the core alone, the GIL released (the core's own controller).

        Such a run can go on in a background thread beside other work
        (:meth:`ffadapt.scenarios.RunPlan.start`); one that calls a Python controller back
        cannot gain from it. Builds the core's loop (once) in the calling thread.
        """
        return self.builtin and not self.core_simulator.needs_python

    @property
    def core_simulator(self) -> _core.Simulator:
        """The core's closed loop (for a Python controller, sized by a probe of its estimate)."""
        return self._core_simulator(self._parameter_count())

    def _core_simulator(self, p: int) -> _core.Simulator:
        if self._core is not None and self._core_p == p:
            return self._core
        controller = self.core_controller if self._glue is None else None
        if controller is None:
            controller = _core.PythonController(self._glue, 7 + self.robot.n, 6 + self.robot.n, p)
            self.core_controller = controller
        if self._glue is not None:
            self._glue.p = p
            self._glue.identifies = self.estimator
        Gamma, a_true = None, None
        if self.a_true is not None and p == len(self.a_true):
            a_true = self.a_true
            if self._glue is None:  # the paper's: V with Γ, in the core
                Gamma = np.asarray(cast(AdaptiveController, self.controller).gains.Gamma)
            else:  # the core's kinetic term; the glue adds the parameter term row by row
                Gamma = np.zeros((p, p))
                self._glue.a_true = self.a_true
        self._core = _core.Simulator(
            self._plant,
            controller,
            self._circle,
            simulator_settings(self.robot, self.settings, Gamma, a_true),
            list(row_shapes(self.robot.n, self.groups, p).items()),
            self.core_sensors,
            self.core_actuators,
        )
        self._core_p = p
        return self._core

    def run(
        self,
        q0: np.ndarray,
        v0: np.ndarray,
        *,
        progress: bool = False,
        raise_on_divergence: bool = False,
        stop: threading.Event | None = None,
    ) -> SimulationResult:
        """As :meth:`ffadapt.sim.loop.Simulator.run`.

        A Python controller runs as on the Python loop: BLAS single-threaded, numpy's
        floating-point errors ignored. ``stop``, once set, ends the run at its next poll (every
        :attr:`POLL_EVERY` steps) as a signal would: stop reason ``"interrupted"``, the rows
        kept — how a run in a background thread, which receives no signal, is stopped
        (:meth:`ffadapt.scenarios.RunPlan.start`).
        """
        from threadpoolctl import threadpool_limits

        from ..exceptions import SimulationDiverged
        from .recording import SimulationResult

        q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
        if self.builtin:  # the reference's input checks
            cast(AdaptiveController, self.controller).check_measurement(Measurement(0.0, q, v))
        settings = self.settings
        bar, callback = None, None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=settings.control_steps, unit="step", desc=settings.mode,
                       leave=False, mininterval=0.5, delay=1.0)  # fmt: skip
        if bar is not None or stop is not None:
            substeps = settings.substeps

            def callback(done: int) -> None:
                if stop is not None and stop.is_set():
                    raise KeyboardInterrupt  # the core's poll: stopped as interrupted
                if bar is not None:
                    bar.update(done // substeps - bar.n)

        if self._glue is not None:  # the world momentum of the start, as the Python loop's
            from .recording import world_momentum

            data = self._plant_model.createData()
            self._glue.h_true = world_momentum(self._plant_model, data, q, v)
        try:
            if self.builtin:
                sim = self._core_simulator(self._parameter_count())
                out = sim.run(q, v, settings.steps, callback, self.POLL_EVERY)
            else:
                with threadpool_limits(limits=1, user_api="blas"), np.errstate(all="ignore"):
                    sim = self._core_simulator(self._parameter_count())
                    out = sim.run(q, v, settings.steps, callback, self.POLL_EVERY)
        finally:
            if bar is not None:
                bar.close()
        arrays = out.arrays
        if self._glue is not None:
            if self.estimator:
                arrays = {**arrays, **self._glue.estimator_rows(len(arrays["t"]))}
            if self._glue.a_true is not None:
                arrays = self._glue.with_parameter_term(arrays)
        result = SimulationResult(
            arrays=arrays,
            complete=out.complete,
            message=out.message,
            stop_reason=out.stop_reason,
            steps=out.steps,
            wall_time=out.wall_time,
            saturated_samples=cast("int | None", out.saturated_samples),
            saturated_per_joint=cast("list[int] | None", out.saturated_per_joint),
        )
        if result.message and raise_on_divergence:
            raise SimulationDiverged(result.message, result.steps * settings.dt, result)
        return result
