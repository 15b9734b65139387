"""The compiled closed-loop core ``ffadapt._core`` and how the Python objects map onto it.

The core (C++ on Pinocchio, ``cpp/``) holds the same pieces as the Python reference: the
regressor of :mod:`ffadapt.dynamics.regressor`, the controller of
:mod:`ffadapt.control.adaptive`, the inclined circle of :mod:`ffadapt.sim.trajectory`, the
plant and the Munthe-Kaas RK4 of :mod:`ffadapt.sim.loop`, and the recorder of
:mod:`ffadapt.sim.recording`, which records the keys of :func:`ffadapt.sim.schema.row_shapes`.
It is built from what Python already has:

* the inverted chain's URDF XML as Python writes it (``robot.inverted_urdf``; the one
  re-rooting implementation stays in :mod:`ffadapt.robot.reroot`), parsed by Pinocchio's C++ URDF
  parser, with the body inertias copied from Python's Pinocchio models (the known-link model
  of the regressor, the true plant), so that the two sides hold the same numbers;
* the uncertain bodies' joint ids and 10x10 parameter maps ``M``, the base link's offset;
* settings objects filled field by field, by name, from public attributes: the controller's
  gains and options (``_core.ControllerSettings``), the circle's centre, plane and timing
  (``_core.CircleSettings``), the run's :class:`~ffadapt.sim.settings.RunSettings` and the
  robot's limits (``_core.SimulatorSettings``). Their values are checked by the Python classes
  that hold them; the core checks only that the sizes fit together.

Only :class:`~ffadapt.control.AdaptiveController` itself (not a subclass, which may
override ``compute``) on an :class:`~ffadapt.sim.trajectory.InclinedCircle` runs compiled; any
other controller or trajectory runs on the Python backend.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from types import ModuleType
from typing import TYPE_CHECKING, cast

import numpy as np
import pinocchio as pin

from ..control.adaptive import AdaptiveController
from ..control.controller import Controller
from ..control.signals import Reference
from ..dynamics.regressor import Regressor
from ..exceptions import BackendUnavailable, ConfigError, ModelError
from ..robot.model import FreeFloatingRobot
from ..robot.urdf import to_xml
from ..validation import check_type
from .schema import row_shapes
from .settings import RunSettings
from .trajectory import InclinedCircle

if TYPE_CHECKING:  # ffadapt.scenarios.run imports this module (at run time, inside functions)
    from .recording import SimulationResult

#: why ``ffadapt._core`` did not import ("" if it did)
_IMPORT_ERROR = ""
if TYPE_CHECKING:  # the build's stub, ffadapt/_core.pyi: the core's real signatures
    from .. import _core
else:
    try:  # built by pip install unless FFADAPT_BUILD_CORE=0
        from .. import _core
    except ImportError as e:  # pragma: no cover - depends on the install
        _core = None
        _IMPORT_ERROR = str(e).splitlines()[0] if str(e) else type(e).__name__

#: the backends simulate() accepts
BACKENDS = ("auto", "compiled", "python")

#: how to get the compiled core, for the error where it is missing
BUILD_HINT = (
    "the compiled core ffadapt._core is not built (install with a C++17 compiler: "
    "pip install -e . from the checkout, without FFADAPT_BUILD_CORE=0)"
)

_XML: weakref.WeakKeyDictionary[FreeFloatingRobot, str] = weakref.WeakKeyDictionary()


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

    The core runs :class:`AdaptiveController` on a plain :class:`InclinedCircle` with exact
    measurements and the commanded torques applied as they are.
    """
    if type(controller) is not AdaptiveController or type(trajectory) is not InclinedCircle:
        return (
            f"runs AdaptiveController on an InclinedCircle, not {type(controller).__name__} "
            f"on {type(trajectory).__name__}"
        )
    if trajectory.excitation is not None:
        return "has no excitation of the circle"
    if sensors is not None:
        return "has no sensor model"
    if actuators is not None:
        return "has no actuator model"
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


def inverted_xml(robot: FreeFloatingRobot) -> str:
    """The inverted chain's URDF XML (cached per robot)."""
    xml = _XML.get(robot)
    if xml is None:
        xml = _XML[robot] = to_xml(robot.inverted_urdf)
    return xml


def raw_inertias(model: pin.Model) -> np.ndarray:
    """(njoints, 10) body inertias as Pinocchio holds them.

    Each row is the mass [kg], the lever (3) [m] and the rotational inertia about the centre
    of mass (xx, xy, yy, xz, yz, zz) [kg m^2].
    """
    out = np.zeros((model.njoints, 10))
    for j, inertia in enumerate(model.inertias):
        I = inertia.inertia
        out[j, 0] = inertia.mass
        out[j, 1:4] = inertia.lever
        out[j, 4:] = (I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2])
    return out


def _check_structure(robot: FreeFloatingRobot, model: pin.Model, what: str) -> None:
    """``model`` has the kinematics of the robot's inverted chain (the XML the core parses)."""
    ref = robot.inverted_model
    same = (
        model.njoints == ref.njoints
        and list(model.names) == list(ref.names)
        and list(model.parents) == list(ref.parents)
        and all(
            np.array_equal(a.homogeneous, b.homogeneous)
            for a, b in zip(model.jointPlacements, ref.jointPlacements)
        )
    )
    if not same:
        raise ModelError(f"{what} does not have the kinematics of {robot.source}'s inverted chain")


def make_regressor(reg: Regressor) -> _core.Regressor:
    """The core's regressor for a Python :class:`~ffadapt.dynamics.regressor.Regressor`."""
    core()
    _check_structure(reg.robot, reg.known_model, "the regressor's known-link model")
    return _core.Regressor(
        inverted_xml(reg.robot),
        raw_inertias(reg.known_model),
        [b.joint_id for b in reg.bodies],
        [np.asarray(b.M, dtype=float) for b in reg.bodies],
    )


def controller_settings(ctrl: AdaptiveController) -> _core.ControllerSettings:
    """The controller's gains and options, by name, as the Python class checked them."""
    core()
    g = ctrl.gains
    s = _core.ControllerSettings()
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
    return _core.AdaptiveController(make_regressor(ctrl.regressor), controller_settings(ctrl))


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
    return s


def make_trajectory(traj: InclinedCircle) -> _core.InclinedCircle:
    """The core's inclined circle."""
    return _core.InclinedCircle(circle_settings(traj))


def make_plant(robot: FreeFloatingRobot, plant_model: pin.Model) -> _core.Plant:
    """The core's plant: the inverted chain with ``plant_model``'s inertias."""
    core()
    _check_structure(robot, plant_model, "the plant model")
    return _core.Plant(
        inverted_xml(robot),
        raw_inertias(plant_model),
        robot.base_link,
        robot.link_offsets[robot.base_link].homogeneous,
    )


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


# --------------------------------------------------------------------------- the closed loop


class CompiledSimulator:
    """:class:`ffadapt.sim.loop.Simulator` on the compiled core.

    The same arguments, the same settings checks, the same run result (rows, stop categories
    and messages); a run makes no Python call per step (only a poll every few hundred steps
    for Ctrl-C and the progress bar).

    Raises:
        BackendUnavailable: the core is not built.
        ConfigError: a controller or trajectory the core does not run, or bad settings.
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
    ) -> None:
        """Check the core and the closed loop; build the core's simulator."""
        core()
        check_type(settings, RunSettings, "settings")
        if not supports(controller, trajectory):
            resolve_backend("compiled", controller, trajectory)  # raises, naming them
        # supports() has checked the exact types: an AdaptiveController on an InclinedCircle
        adaptive = cast(AdaptiveController, controller)
        circle = cast(InclinedCircle, trajectory)
        self.settings = settings
        self.robot = robot
        self.controller = adaptive
        self.trajectory = circle
        self.a_true = None if a_true is None else np.asarray(a_true, dtype=float)
        Gamma = None if self.a_true is None else np.asarray(adaptive.gains.Gamma)
        #: the run-file keys the loop records, with their per-row shapes (the core has no
        #: sensor or actuator groups)
        self.keys = row_shapes(robot.n, (), adaptive.p)
        #: the core's closed loop
        self.core_simulator = _core.Simulator(
            make_plant(robot, plant_model),
            make_controller(adaptive),
            make_trajectory(circle),
            simulator_settings(robot, settings, Gamma, self.a_true),
            list(self.keys.items()),
        )

    def run(
        self,
        q0: np.ndarray,
        v0: np.ndarray,
        *,
        progress: bool = False,
        raise_on_divergence: bool = False,
    ) -> SimulationResult:
        """As :meth:`ffadapt.sim.loop.Simulator.run`."""
        from ..control.signals import Measurement
        from ..exceptions import SimulationDiverged
        from .recording import SimulationResult

        q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
        self.controller.check_measurement(Measurement(0.0, q, v))  # the reference's input checks
        settings = self.settings
        bar, callback = None, None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=settings.control_steps, unit="step", desc=settings.mode,
                       leave=False, mininterval=0.5, delay=1.0)  # fmt: skip
            substeps = settings.substeps

            def callback(done: int) -> None:
                bar.update(done // substeps - bar.n)

        try:
            out = self.core_simulator.run(q, v, settings.steps, callback, self.POLL_EVERY)
        finally:
            if bar is not None:
                bar.close()
        result = SimulationResult(
            arrays=out.arrays,
            complete=out.complete,
            message=out.message,
            stop_reason=out.stop_reason,
            steps=out.steps,
            wall_time=out.wall_time,
        )
        if result.message and raise_on_divergence:
            raise SimulationDiverged(result.message, result.steps * settings.dt, result)
        return result
