"""Run a scenario: :func:`simulate` makes one run and its validated run file.

The closed loop is :mod:`ffadapt.sim.loop`'s (Python) or the compiled core's
(:mod:`ffadapt.sim.compiled`); after it, every row gets its clearance and excitation, and
the run its metadata and metrics.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..control.controller import Controller
from ..exceptions import ConfigError, FFAdaptError
from ..sim.loop import Simulator
from ..sim.recording import SimulationResult
from ..sim.settings import resolve_settings, row_spacing
from ..validation import brief, check_type

if TYPE_CHECKING:
    from .scenario import Scenario


def check_run(
    scenario: Scenario,
    controller: Controller,
    *,
    mode: str,
    backend: str = "auto",
    trajectory: object = None,
) -> str:
    """Refuse, before anything is simulated, a run that :func:`simulate` would refuse.

    The scenario's sensor and actuator models against the mode, and the backend against
    the controller, trajectory and models (:func:`ffadapt.sim.compiled.resolve_backend`).

    Returns:
        The backend that would run it (``"compiled"`` or ``"python"``).

    Raises:
        ConfigError: the models need sampled mode, or the backend cannot run this loop.
        BackendUnavailable: ``"compiled"`` where the core is not built.
    """
    from ..sim.compiled import resolve_backend
    from ..sim.loop import check_sensing

    check_sensing(mode, scenario.sensors, scenario.actuators)
    if trajectory is None:
        trajectory = scenario.trajectory()
    return resolve_backend(backend, controller, trajectory, scenario.sensors, scenario.actuators)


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
) -> SimulationResult:
    """Run a scenario (:class:`ffadapt.scenarios.Scenario`) with the paper's or a given controller.

    The paper's controller runs with ``adapt`` on or off, unless ``controller`` is given;
    settings default to the scenario's.

    The scenario's ``sensors``, ``sensor_seed`` and ``actuators`` decide what the
    controller measures and what the joints apply (``scenario.replace(sensors=None)`` for
    exact measurements). After the run, every row gets its clearance
    (:mod:`ffadapt.robot.collision`) and the excitation measure (:mod:`ffadapt.analysis.excitation`),
    whichever backend made it.

    Args:
        scenario: robot, true and planned parameters, start, trajectory, gains and steps.
        adapt: the paper's controller integrates the update law (13) (False: the
            non-adaptive baseline, estimates frozen at the planned model).
        controller: any :class:`~ffadapt.control.Controller` instead of the paper's.
        duration: simulated time [s] (default: the scenario's).
        dt: integration step [s] (default: the scenario's).
        mode: ``"continuous"`` (controller inside RK4) or ``"sampled"`` (zero-order hold).
        control_rate: controller rate in sampled mode [Hz] (default 1000).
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

    Returns:
        A :class:`SimulationResult` whose ``run`` is the validated
        :class:`~ffadapt.analysis.runfile.Run` (incomplete if the run stopped early: its
        ``stop_reason`` says why) and ``metrics`` its :func:`~ffadapt.analysis.metrics.summarize`
        figures.

    Raises:
        ConfigError: bad settings or backend.
        BackendUnavailable: ``"compiled"`` where the core is not built.
    """
    from .. import __version__
    from ..analysis.metrics import summarize
    from ..analysis.runfile import Run
    from ..sim.compiled import CompiledSimulator
    from .scenario import Scenario

    check_type(scenario, Scenario, "scenario")
    if controller is not None:
        check_type(controller, Controller, "controller")
    if not isinstance(adapt, (bool, np.bool_)):
        raise ConfigError(f"adapt: expected True or False, got {brief(adapt)}")
    ctrl = scenario.controller(adapt=bool(adapt)) if controller is None else controller
    duration, dt, mode, control_rate = resolve_settings(scenario, duration, dt, mode, control_rate)
    record_dt = row_spacing(scenario, dt, mode, control_rate, record_dt)
    sensors, actuators, sensor_seed = scenario.sensors, scenario.actuators, scenario.sensor_seed
    trajectory = scenario.trajectory()
    backend = check_run(scenario, ctrl, mode=mode, backend=backend, trajectory=trajectory)
    options: dict[str, Any] = {"dt": dt, "mode": mode, "control_rate": control_rate,
                               "record_dt": record_dt, "a_true": scenario.a_true,
                               "check_limits": check_limits}  # fmt: skip
    if backend == "compiled":
        sim: Simulator | CompiledSimulator = CompiledSimulator(
            scenario.robot, scenario.plant_model(), ctrl, trajectory, **options
        )
    else:
        sim = Simulator(
            scenario.robot, scenario.plant_model(), ctrl, trajectory, **options,
            sensors=sensors, sensor_seed=sensor_seed, actuators=actuators,
        )  # fmt: skip
    q0, v0 = scenario.initial_state()
    result = sim.run(q0, v0, duration, progress=progress)
    arrays = result.arrays
    arrays["excitation"] = _run_excitation(scenario, arrays)
    p = len(scenario.a_true)
    if arrays["a_hat"].shape[1] != p:  # a controller without estimates
        arrays["a_hat"] = np.full((arrays["t"].shape[0], p), np.nan)
    arrays["a_true"] = np.asarray(scenario.a_true, dtype=float)
    arrays["param_names"] = np.array(scenario.param_names)
    gains = getattr(ctrl, "gains", None)
    metadata: dict[str, object] = {
        "scenario": scenario.name,
        "ee_link": scenario.robot.ee_link,
        "base_link": scenario.robot.base_link,
        "joint_names": list(scenario.robot.joint_names),
        "dt": dt,
        "mode": mode,
        "control_rate": control_rate,
        "record_dt": record_dt,
        "duration": duration,
        "adapt": bool(getattr(ctrl, "adapt", False)),
        "controller": type(ctrl).__name__,
        "backend": backend,
        "reading": getattr(ctrl, "reading", None),
        "dls_damping": getattr(ctrl, "dls_damping", None),
        "nullspace_gain": getattr(ctrl, "nullspace_gain", None),
        "centering_gain": getattr(ctrl, "centering_gain", None),
        "gains": gains.to_dict() if gains is not None else {},
        "circle": {
            **{
                k: (v.to_dict() if hasattr(v, "to_dict") else v) for k, v in scenario.circle.items()
            },
            "center": trajectory.center.tolist(),
        },
        "sensors": None if sensors is None else {**sensors.to_dict(), "seed": sensor_seed},
        "actuators": None if actuators is None else actuators.to_dict(),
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
    }
    # the clearance rows and the closest approach {"distance_m", "pair", "t"}: a function of
    # the recorded configurations, whichever backend made the rows
    from ..robot.collision import run_clearance

    arrays["clearance"], metadata["min_clearance"] = run_clearance(
        scenario.robot, arrays["t"], arrays["base_pose"], arrays["phi"]
    )
    if extra_metadata:
        metadata.update(extra_metadata)
    # metadata is the one non-array entry of SimulationResult.arrays (its docstring says so)
    arrays["metadata"] = metadata  # type: ignore[assignment]
    result.run = Run.from_mapping(arrays, source=f"<{scenario.name} run>")
    result.metadata = metadata
    result.metrics = summarize(result.run.to_arrays()) if result.run.num_samples else {}
    return result


def _run_excitation(scenario: Any, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """The run file's ``excitation`` key from the recorded motion (:mod:`ffadapt.analysis.excitation`).

    NaN where it cannot be computed (fewer rows than a window, a non-finite state).
    """
    from ..analysis.excitation import excitation_measure, motion_regressors, parameter_scales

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
