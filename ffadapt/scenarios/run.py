"""Run a scenario: :func:`simulate` makes one run and its validated run file.

A run is planned first (:func:`plan_run`): the settings resolved and checked into one
:class:`~ffadapt.sim.settings.RunSettings`, the controller built, the backend chosen and its
closed loop built (:class:`~ffadapt.sim.loop.Simulator` or
:class:`~ffadapt.sim.compiled.CompiledSimulator`, whose constructors check the sensing
against the mode) — everything that can refuse a run refuses it there, before anything is
simulated or written. :meth:`RunPlan.run` then runs it; after the loop, every row gets its
clearance and excitation, and the run its metadata and metrics.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import numpy as np
import pinocchio as pin

from .. import interrupts
from ..analysis.excitation import excitation_measure, motion_regressors, parameter_scales
from ..analysis.metrics import summarize
from ..analysis.runfile import Run
from ..control.controller import Controller
from ..control.signals import Reference
from ..exceptions import ConfigError, FFAdaptError
from ..robot.collision import run_clearance
from ..sim.compiled import CompiledSimulator, resolve_backend
from ..sim.loop import Simulator
from ..sim.recording import SimulationResult
from ..sim.settings import RunSettings
from ..validation import brief, check_flag, check_type
from .scenario import Scenario


@dataclass(frozen=True)
class RunPlan:
    """One run, resolved and checked before anything is simulated (:func:`plan_run`).

    Attributes:
        scenario: the scenario.
        controller: the controller that runs.
        settings: the run's settings (checked).
        backend: ``"compiled"`` or ``"python"``.
        trajectory: the desired motion, ``t -> Reference``.
        simulator: the closed loop that runs it.
    """

    scenario: Scenario
    controller: Controller
    settings: RunSettings
    backend: str
    trajectory: Callable[[float], Reference]
    simulator: Simulator | CompiledSimulator

    def run(
        self,
        *,
        progress: bool = False,
        extra_metadata: dict[str, object] | None = None,
        started: StartedRun | None = None,
    ) -> SimulationResult:
        """Run the plan and make its run file (:func:`simulate`'s second half).

        With ``started`` (this plan's :meth:`start`), the loop already running in the
        background is waited for instead of run here; a signal while waiting stops it as it
        would stop the loop run here (stop reason ``"interrupted"``, its rows kept).
        """
        if started is not None and started.plan is not self:
            raise ConfigError("started: a run started from another plan")
        return _execute(self, progress, extra_metadata, started)

    @property
    def concurrent(self) -> bool:
        """Whether :meth:`start` can run the loop beside other work.

        So can the compiled core's own controller, which runs without the GIL; a Python
        controller would only take turns with the caller.
        """
        return isinstance(self.simulator, CompiledSimulator) and self.simulator.without_python

    def start(self, *, progress: bool = False) -> StartedRun:
        """Start the closed loop in a background thread; :meth:`run` with ``started`` waits.

        What follows the loop (clearance, excitation, metadata) is left to :meth:`run`, in
        the caller's thread. The run is the one :meth:`run` alone makes, to the bit.

        Raises:
            ConfigError: the plan is not :attr:`concurrent`.
        """
        check_flag(progress, "progress")
        if not self.concurrent:
            raise ConfigError(
                "start: only the compiled core's own controller runs in the background "
                f"(this plan: backend {self.backend!r}, {type(self.controller).__name__})"
            )
        return StartedRun(self, progress)


class StartedRun:
    """A plan's closed loop running in a background thread (:meth:`RunPlan.start`).

    The thread receives no signal: :meth:`stop` (or a signal while :meth:`result` waits)
    ends the loop at its next poll as a signal ends it in the main thread.
    """

    def __init__(self, plan: RunPlan, progress: bool) -> None:
        """Start the plan's loop in a daemon thread."""
        self.plan = plan
        self._stop = threading.Event()
        self._result: SimulationResult | None = None
        self._error: BaseException | None = None
        q0, v0 = plan.scenario.initial_state()
        simulator = cast(CompiledSimulator, plan.simulator)
        self._thread = threading.Thread(
            target=self._loop, args=(simulator, q0, v0, progress), daemon=True,
            name=f"ffadapt run of {plan.scenario.name}",
        )  # fmt: skip
        self._thread.start()

    def _loop(
        self, simulator: CompiledSimulator, q0: np.ndarray, v0: np.ndarray, progress: bool
    ) -> None:
        try:
            self._result = simulator.run(q0, v0, progress=progress, stop=self._stop)
        except BaseException as e:  # raised again where the result is asked for
            self._error = e

    def stop(self) -> None:
        """End the loop at its next poll and wait for it (its rows are kept)."""
        self._stop.set()
        self._thread.join()

    def result(self) -> SimulationResult:
        """Wait for the loop; a signal meanwhile stops it (stop reason ``"interrupted"``)."""
        try:
            while self._thread.is_alive():
                self._thread.join(0.05)
        except KeyboardInterrupt:
            self.stop()
        if self._error is not None:
            raise self._error
        return cast(SimulationResult, self._result)


def plan_run(
    scenario: Scenario,
    adapt: bool = True,
    *,
    controller: Controller | None = None,
    duration: float | None = None,
    dt: float | None = None,
    mode: str | None = None,
    control_rate: float | None = None,
    record_dt: float | None = None,
    check_limits: bool = True,
    backend: str = "auto",
    record_controller_state: bool = False,
) -> RunPlan:
    """Resolve and check a run of ``scenario`` (the arguments of :func:`simulate`).

    ``record_controller_state`` keeps the controller's state at every row
    (:attr:`~ffadapt.sim.SimulationResult.controller_state`), which the Python loop does: the
    backend ``"auto"`` then takes it, ``"compiled"`` is refused.

    Raises:
        ConfigError: a bad argument or setting, sensing that needs another mode, or a
            backend that cannot run this loop.
        BackendUnavailable: ``"compiled"`` where the core is not built.
    """
    check_type(scenario, Scenario, "scenario")
    if controller is not None:
        check_type(controller, Controller, "controller")
    if not isinstance(adapt, (bool, np.bool_)):
        raise ConfigError(f"adapt: expected True or False, got {brief(adapt)}")
    settings = scenario.run_settings(
        duration=duration, dt=dt, mode=mode, control_rate=control_rate, record_dt=record_dt,
        check_limits=check_limits,
    )  # fmt: skip
    ctrl = scenario.controller(adapt=bool(adapt)) if controller is None else controller
    trajectory = scenario.trajectory()
    chosen = resolve_backend(backend, ctrl, trajectory, scenario.sensors, scenario.actuators)
    if record_controller_state and chosen == "compiled":
        if backend == "compiled":
            raise ConfigError(
                "backend 'compiled' does not keep the controller's state; use 'python' or 'auto'"
            )
        chosen = "python"
    loop: Simulator | CompiledSimulator
    if chosen == "compiled":
        loop = CompiledSimulator(
            scenario.robot, scenario.plant_model(), ctrl, trajectory, settings,
            a_true=scenario.a_true, sensors=scenario.sensors, sensor_seed=scenario.sensor_seed,
            actuators=scenario.actuators,
        )  # fmt: skip
    else:
        loop = Simulator(
            scenario.robot, scenario.plant_model(), ctrl, trajectory, settings,
            a_true=scenario.a_true, sensors=scenario.sensors, sensor_seed=scenario.sensor_seed,
            actuators=scenario.actuators, record_controller_state=record_controller_state,
        )  # fmt: skip
    return RunPlan(scenario, ctrl, settings, chosen, trajectory, loop)


def simulate(
    scenario: Scenario,
    adapt: bool = True,
    *,
    controller: Controller | None = None,
    duration: float | None = None,
    dt: float | None = None,
    mode: str | None = None,
    control_rate: float | None = None,
    record_dt: float | None = None,
    progress: bool = False,
    check_limits: bool = True,
    extra_metadata: dict[str, object] | None = None,
    backend: str = "auto",
    record_controller_state: bool = False,
) -> SimulationResult:
    """Run a scenario (:class:`ffadapt.scenarios.Scenario`) with the paper's or a given controller.

    The paper's controller runs with ``adapt`` on or off, unless ``controller`` is given;
    settings default to the scenario's (:meth:`~ffadapt.scenarios.Scenario.run_settings`).

    The scenario's ``sensors``, ``sensor_seed`` and ``actuators`` decide what the
    controller measures and what the joints apply (``scenario.replace(sensors=None)`` for
    exact measurements). After the run, every row gets its clearance
    (:mod:`ffadapt.robot.collision`) and the excitation measure
    (:mod:`ffadapt.analysis.excitation`), whichever backend made it.

    Args:
        scenario: robot, true and planned parameters, start, trajectory, gains and steps.
        adapt: the paper's controller integrates the update law (13) (False: the
            non-adaptive baseline, estimates frozen at the planned model).
        controller: any :class:`~ffadapt.control.Controller` instead of the paper's.
        duration: simulated time [s] (default: the scenario's).
        dt: integration step [s] (default: the scenario's).
        mode: ``"continuous"`` (controller inside RK4) or ``"sampled"`` (zero-order hold).
        control_rate: controller rate in sampled mode [Hz] (default: the scenario's, else
            1000); refused in continuous mode.
        record_dt: spacing of recorded rows [s] (default: the scenario's in continuous
            mode, every control sample in sampled mode).
        progress: show a progress bar (tqdm, on stderr, after a second).
        check_limits: stop when a joint leaves its position limits.
        extra_metadata: added to the run file's metadata.
        backend: who runs the closed loop: ``"python"`` (:mod:`ffadapt.sim.loop`, the
            reference), ``"compiled"`` (the C++ core, :mod:`ffadapt.sim.compiled`: the paper's
            :class:`~ffadapt.control.AdaptiveController` on a plain circle with exact
            sensing) or ``"auto"`` (compiled where it is built and can run the loop, else
            Python). Both give the same run to round-off; the one used is in the metadata.
        record_controller_state: keep the controller's state at every row in the result
            (``controller_state``; Python loop).

    Returns:
        A :class:`~ffadapt.sim.SimulationResult` whose ``run`` is the validated
        :class:`~ffadapt.analysis.Run` (incomplete if the run stopped early: its
        ``stop_reason`` says why) and ``metrics`` its :func:`~ffadapt.analysis.summarize`
        figures.

    Raises:
        ConfigError: bad settings or backend.
        BackendUnavailable: ``"compiled"`` where the core is not built.
    """
    plan = plan_run(
        scenario, adapt, controller=controller, duration=duration, dt=dt, mode=mode,
        control_rate=control_rate, record_dt=record_dt, check_limits=check_limits,
        backend=backend, record_controller_state=record_controller_state,
    )  # fmt: skip
    return plan.run(progress=progress, extra_metadata=extra_metadata)


def _execute(
    plan: RunPlan,
    progress: bool,
    extra_metadata: dict[str, object] | None,
    started: StartedRun | None = None,
) -> SimulationResult:
    """:meth:`RunPlan.run`: the closed loop, then what is derived from its rows."""
    from .._version import __version__

    check_flag(progress, "progress")  # "yes" was taken as true
    if extra_metadata is not None and not isinstance(extra_metadata, dict):
        raise ConfigError(f"extra_metadata: expected a dict or None, got {brief(extra_metadata)}")
    sc, ctrl, settings = plan.scenario, plan.controller, plan.settings
    q0, v0 = sc.initial_state()
    try:
        with interrupts.delivered():  # the loop keeps its rows when a signal stops it
            if started is None:
                result = plan.simulator.run(q0, v0, progress=progress)
            else:
                result = started.result()
    except KeyboardInterrupt:  # a signal already pending: the loop does not go on
        if started is not None:
            started.stop()
        raise
    arrays = result.arrays
    p = len(sc.a_true)
    for key in ("a_hat", "a_identified"):  # a controller without estimates: NaN
        if key in arrays and arrays[key].shape[1] != p:
            arrays[key] = np.full((arrays["t"].shape[0], p), np.nan)
    arrays["excitation"] = _run_excitation(sc, arrays)
    # the clearance rows and the closest approach {"distance_m", "pair", "t"}: a function of
    # the recorded configurations, whichever backend made the rows
    arrays["clearance"], min_clearance = run_clearance(
        sc.robot, arrays["t"], arrays["base_pose"], arrays["phi"]
    )
    arrays["a_true"] = np.asarray(sc.a_true, dtype=float)
    arrays["param_names"] = np.array(sc.param_names)
    gains = getattr(ctrl, "gains", None)
    metadata: dict[str, object] = {
        "scenario": sc.name,
        "ee_link": sc.robot.ee_link,
        "base_link": sc.robot.base_link,
        "joint_names": list(sc.robot.joint_names),
        **settings.to_dict(),
        "adapt": bool(getattr(ctrl, "adapt", False)),
        "controller": type(ctrl).__name__,
        "backend": plan.backend,
        "reading": getattr(ctrl, "reading", None),
        "dls_damping": getattr(ctrl, "dls_damping", None),
        "nullspace_gain": getattr(ctrl, "nullspace_gain", None),
        "centering_gain": getattr(ctrl, "centering_gain", None),
        "gains": gains.to_dict() if gains is not None else {},
        "circle": {
            **{k: (v.to_dict() if hasattr(v, "to_dict") else v) for k, v in sc.circle.items()},
            "center": plan.trajectory.center.tolist(),  # type: ignore[attr-defined]
        },
        "sensors": None if sc.sensors is None else {**sc.sensors.to_dict(), "seed": sc.sensor_seed},
        "actuators": None if sc.actuators is None else sc.actuators.to_dict(),
        "saturated_samples": result.saturated_samples,
        "saturated_per_joint": result.saturated_per_joint,
        "versions": {
            "ffadapt": __version__,
            "pinocchio": pin.__version__,
            "numpy": np.__version__,
            "python": sys.version.split()[0],
        },
        "steps": result.steps,
        "wall_time": result.wall_time,
        "complete": result.complete,
        "message": result.message,
        "stop_reason": result.stop_reason,
        "min_clearance": min_clearance,
    }
    if extra_metadata:
        metadata.update(extra_metadata)
    # metadata is the one non-array entry of SimulationResult.arrays (its docstring says so)
    arrays["metadata"] = metadata  # type: ignore[assignment]
    result.run = Run.from_mapping(arrays, source=f"<{sc.name} run>")
    result.metadata = metadata
    result.metrics = summarize(result.run.to_arrays()) if result.run.num_samples else {}
    return result


def _run_excitation(scenario: Scenario, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """The run file's ``excitation`` key from the recorded motion.

    The measure of :mod:`ffadapt.analysis.excitation`; NaN where it cannot be computed
    (fewer rows than a window, a non-finite state).
    """
    t = arrays["t"]
    nan = np.full(t.shape, np.nan)
    if t.size < 3 or t[-1] - t[0] < scenario.excitation_window:
        return nan
    try:
        Phi = motion_regressors(scenario.robot, scenario.regressor, arrays)
        return excitation_measure(
            t, Phi, parameter_scales(scenario.a_true), scenario.excitation_window
        )
    except FFAdaptError:  # e.g. a state that left the finite numbers in the last row
        return nan
