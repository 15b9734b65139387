"""Fixed-step closed-loop simulation of the true plant under a :class:`Controller`.

The plant is the inverted chain with the *true* parameters, integrated by forward dynamics
(``aba``, no gravity, no external force). The closed-loop state is ``(q, v, x_c)`` with
``x_c`` the controller's continuous state (estimates, integrated references).

Integrator: classical RK4 on the configuration manifold, Munthe-Kaas form: each stage's
configuration is ``q ⊕ Θ_i`` (``pin.integrate``) and its velocity is pulled back to the
tangent space at ``q`` with the inverse right Jacobian of SE(3)'s exponential
(``Jlog6(exp6(Θ))``), so the scheme is fourth order on SE(3) x R^n, not only on R^n.

Modes:

* ``"continuous"`` — the controller is evaluated at every RK4 stage and its state is
  integrated with the plant (the paper's simulation).
* ``"sampled"`` — the controller runs at ``control_rate`` [Hz]; its torque is held between
  samples (zero-order hold) and its state advanced by the held rate (forward Euler over the
  control period, as a discrete-time implementation would). The integration step ``dt``
  may be finer than the control period, which must be a whole number of steps.

The controller sees only the measured state and its own estimates, never the plant model.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import cast

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

from ..control.controller import Controller, ControlOutput
from ..control.signals import Measurement, Reference
from ..exceptions import ConfigError, SimulationDiverged, SingularityError
from ..robot.model import FreeFloatingRobot
from ..validation import (
    all_finite,
    brief,
    check_flag,
    check_type,
    check_unit_quaternion,
    check_vector,
    real_array,
    whole,
)
from .actuators import ActuatorModel, Actuators
from .recording import Recorder, SimulationResult, lyapunov_functions, world_aligned, world_momentum
from .sensors import MeasurementModel, Sensors
from .settings import RunSettings

#: the most entries of a controller's continuous state (a million floats, 8 MB: the
#: acceleration-based rival has ~500; more is a mistake that would allocate without end)
MAX_CONTROLLER_STATE = 1_000_000


def controller_state_size(controller: Controller) -> int:
    """``controller.state_size()``, checked: a whole number in ``[0, MAX_CONTROLLER_STATE]``.

    Raises:
        ConfigError: it raised, or returned anything else (``-1``, ``2.5``, ``"3"``,
            ``True``, ``10**12``), naming the controller.
    """
    name = f"{type(controller).__name__}.state_size()"
    try:
        size = controller.state_size()
    except Exception as e:
        raise ConfigError(f"{name} raised {type(e).__name__}: {_first_line(e)}") from e
    return whole(size, name, low=0, high=MAX_CONTROLLER_STATE)


def check_discrete_time(controller: Controller, settings: RunSettings) -> None:
    """Refuse a discrete-time controller run in another mode or at another rate.

    A controller with a ``control_period`` attribute [s] (the acceleration-based rival:
    its estimator differentiates the measured velocity over it) is built for sampled mode
    at that period.

    Raises:
        ConfigError: continuous mode, or a control period that differs by more than 1e-9
            relative.
    """
    period = getattr(controller, "control_period", None)
    if period is None:
        return
    name = type(controller).__name__
    if settings.mode != "sampled":
        raise ConfigError(
            f"{name} is built for sampled mode at a control period of {period:g} s; "
            f"it cannot run in {settings.mode} mode"
        )
    if abs(settings.control_period - period) > 1e-9 * period:
        raise ConfigError(
            f"{name} is built for a control period of {period:g} s "
            f"({1 / period:g} Hz); the run's is {settings.control_period:g} s "
            f"({1 / settings.control_period:g} Hz)"
        )


def _first_line(e: BaseException) -> str:
    text = str(e).splitlines()[0] if str(e) else ""
    return text[:200]


def _raised(what: str, e: BaseException, t: float) -> _Stop:
    """The ``controller_error`` stop for ``what`` (a hook, the output) that raised ``e``."""
    return _Stop(
        "controller_error",
        f"controller error at t = {t:.6g} s: {what} raised {type(e).__name__}"
        + (f": {_first_line(e)}" if str(e) else ""),
    )


class _Stop(Exception):
    """Ends a run early with a message and its category (a run file's ``stop_reason``)."""

    def __init__(self, reason: str, message: str) -> None:
        self.reason = reason
        super().__init__(message)


def check_sensing(mode: str, sensors: Sensors | None, actuators: ActuatorModel | None) -> None:
    """Refuse a sensor model, actuator noise or lag outside sampled mode (ConfigError)."""
    if sensors is not None and mode != "sampled":
        raise ConfigError(
            f"a sensor model needs sampled mode (the controller measures once per sample), "
            f"not {mode}"
        )
    if actuators is not None and actuators.sampled_only and mode != "sampled":
        raise ConfigError(f"actuator torque noise and lag need sampled mode, not {mode}")


def call_controller(
    controller: Controller,
    measurement: Measurement,
    reference: Reference,
    state: np.ndarray,
    t: float,
    n: int,
) -> ControlOutput:
    """``controller.compute(measurement, reference, state)`` at loop time ``t`` [s], checked.

    The contract of both closed loops (this one, and the compiled core's for a Python
    controller, :mod:`ffadapt.sim.compiled`): the controller gets copies (whatever it does to
    them, the plant, the reference of the other stages and the record are the loop's own);
    a controller that raises, or returns anything but a :class:`ControlOutput` of real
    numbers with a torque of ``(n,)``, a state rate of ``state``'s shape and a finite torque,
    stops the run.

    Raises:
        _Stop: ``singularity`` (SingularityError, LinAlgError), ``non_finite`` (a floating
            point error, a non-finite torque) or ``controller_error`` (any other error, outputs
            of the wrong kind or size), with the message the run file keeps.
    """
    given = (
        Measurement(measurement.t, measurement.q.copy(), measurement.v.copy()),
        Reference(reference.pose.copy(), reference.twist.copy(), reference.accel.copy()),
        state.copy(),
    )
    try:
        out = controller.compute(*given)
    except SingularityError as e:
        raise _Stop("singularity", f"stopped at t = {t:.6g} s: {e}") from e
    except (FloatingPointError, ArithmeticError) as e:
        raise _Stop("non_finite", f"numerical failure at t = {t:.6g} s: {e}") from e
    except np.linalg.LinAlgError as e:
        raise _Stop("singularity", f"numerical failure at t = {t:.6g} s: {e}") from e
    except Exception as e:  # a controller's own error ends the run, keeping what it had
        what = str(e).splitlines()[0] if str(e) else ""
        raise _Stop(
            "controller_error",
            f"controller error at t = {t:.6g} s: {type(e).__name__}"
            + (f": {what}" if what else ""),
        ) from e
    try:
        return _checked_output(out, t, n, state.shape)
    except _Stop:
        raise
    except Exception as e:  # an output whose attributes raise when they are read
        raise _raised("its output", e, t) from e


def _checked_output(out: object, t: float, n: int, x_shape: tuple[int, ...]) -> ControlOutput:
    """The controller's output as the loop's own :class:`ControlOutput` (checked copies).

    Raises :class:`_Stop`: ``controller_error`` for anything but a ControlOutput, arrays
    that are not real numbers (None, complex, objects) or of the wrong size;
    ``non_finite`` for a NaN or infinite torque.
    """
    if not isinstance(out, ControlOutput):
        raise _Stop(
            "controller_error",
            f"controller returned {type(out).__name__} {brief(out, 40)} at t = {t:.6g} s, "
            "expected a ControlOutput",
        )
    tau, xdot = real_array(out.tau), real_array(out.state_derivative)
    for name, given, a in (
        ("tau", out.tau, tau),
        ("state_derivative", out.state_derivative, xdot),
    ):
        if a is None:
            kind = getattr(getattr(given, "dtype", None), "name", type(given).__name__)
            raise _Stop(
                "controller_error",
                f"controller returned a {name} of {kind} at t = {t:.6g} s, expected real numbers",
            )
    assert tau is not None and xdot is not None
    if tau.shape != (n,) or xdot.shape != x_shape:
        raise _Stop(
            "controller_error",
            f"controller returned tau of shape {tau.shape} and state_derivative of "
            f"shape {xdot.shape} at t = {t:.6g} s, expected ({n},) and "
            f"{x_shape}",
        )
    if not all_finite(tau):
        raise _Stop("non_finite", f"controller returned a non-finite torque at t = {t:.6g} s")
    v_r = out.reference_velocity
    if v_r is not None:
        v_r = real_array(v_r)
        if v_r is None or v_r.shape != (6 + n,):
            raise _Stop(
                "controller_error",
                f"controller returned a reference_velocity of "
                f"{brief(out.reference_velocity, 40)} at t = {t:.6g} s, expected None or "
                f"{6 + n} numbers",
            )
    return ControlOutput(tau, xdot, v_r, out.a_hat)


def _ask(controller: Controller, hook: str, state: np.ndarray, t: float) -> object:
    """``controller.hook(copy of state)``; :class:`_Stop` (``controller_error``) if it raises."""
    try:
        return getattr(controller, hook)(state.copy())
    except Exception as e:
        raise _raised(hook, e, t) from e


def checked_estimate(
    controller: Controller, state: np.ndarray, t: float, p: int | None
) -> np.ndarray | None:
    """The controller's parameter estimate in ``state`` at time ``t`` (a checked copy, or None).

    ``p``: the estimate's size in this run (None until the first row). Raises :class:`_Stop`:
    ``controller_error`` when ``parameter_estimate`` raises or returns anything but None or a
    vector of real numbers of one length throughout; ``non_finite`` for an infinite entry
    (NaN is "not estimated").
    """
    given = _ask(controller, "parameter_estimate", state, t)
    if given is None and not p:
        return None
    a = real_array(given)
    if a is None or a.ndim != 1 or (p is not None and a.shape[0] != p):
        raise _Stop(
            "controller_error",
            f"controller's parameter_estimate returned {brief(given, 40)} at t = {t:.6g} s, "
            f"expected None or {p if p is not None else 'a vector of'} numbers",
        )
    if np.isinf(a).any():
        raise _Stop("non_finite", f"controller's parameter_estimate is infinite at t = {t:.6g} s")
    return a


def checked_hook(
    controller: Controller, hook: str, state: np.ndarray, t: float, size: int
) -> np.ndarray | None:
    """The controller's ``hook(state)`` at time ``t``, checked (None, or ``size`` real numbers).

    ``hook`` is ``identified_estimate`` or ``momentum_estimate``; NaN entries are allowed
    ("not estimated").

    Raises :class:`_Stop` (``controller_error``) when it raises or returns anything else.
    """
    given = _ask(controller, hook, state, t)
    if given is None:
        return None
    a = real_array(given)
    if a is None or a.shape != (size,) or np.isinf(a).any():
        raise _Stop(
            "controller_error",
            f"controller's {hook} returned {brief(given, 40)} at t = {t:.6g} s, "
            f"expected None or {size} numbers",
        )
    return a


def identifies(controller: Controller) -> bool:
    """Whether a run of ``controller`` records the ``estimator`` group.

    True when it reports an identifier's estimate or a momentum estimate (probed at a state
    of zeros); a hook that raises counts as one here and ends the run at its first row.
    """
    zeros = np.zeros(controller.state_size())
    try:
        return (
            controller.identified_estimate(zeros.copy()) is not None
            or controller.momentum_estimate(zeros.copy()) is not None
        )
    except Exception:
        return True


def checked_weight(
    controller: Controller, state: np.ndarray, t: float, p: int
) -> np.ndarray | None:
    """The controller's ``lyapunov_weight(state)`` at time ``t``: None or a checked square matrix.

    Raises :class:`_Stop` (``controller_error``) when it raises or returns anything but None or
    a square matrix of size ``p`` or ``p + 6`` (``p`` the true parameters').
    """
    given = _ask(controller, "lyapunov_weight", state, t)
    if given is None:
        return None
    W = real_array(given)
    if W is None or W.ndim != 2 or W.shape[0] != W.shape[1] or W.shape[0] not in (p, p + 6):
        raise _Stop(
            "controller_error",
            f"controller's lyapunov_weight returned {brief(given, 40)} at t = {t:.6g} s, "
            f"expected None or a square matrix of size {p} or {p + 6}",
        )
    return W


def parameter_error(
    W: np.ndarray,
    a_true: np.ndarray,
    a_hat: np.ndarray,
    h_true: np.ndarray,
    h_hat: np.ndarray | None,
) -> np.ndarray:
    """``x̃`` of the certified V's ``1/2 x̃^T W x̃``: ``a - a_hat``, and ``h - h_hat``.

    The momentum's error is appended when ``W`` weighs the momentum too (``p + 6``) and there
    is a momentum estimate.
    """
    error = a_true - a_hat
    if h_hat is not None and W.shape[0] == error.size + 6:
        error = np.concatenate([error, h_true - h_hat])
    return error


class Simulator:
    """Closed loop of a plant (true parameters) and a controller.

    Args:
        robot: the robot (kinematics, conversions).
        plant_model: the inverted model with the true parameters (e.g.
            ``Regressor.model_with(a_true)``).
        controller: a :class:`Controller`.
        trajectory: ``t -> Reference``.
        settings: step, mode, control rate, duration, row spacing, limits
            (:class:`~ffadapt.sim.settings.RunSettings`, checked when made).
        a_true: (p,) true parameters, only for the Lyapunov function of the record (the
            controller never sees them).
        sensors: noise, quantisation and latency of what the controller measures
            (:class:`~ffadapt.sim.sensors.Sensors`; sampled mode only), or None for the
            exact state.
        sensor_seed: seed of the sensor noise.
        actuators: saturation, noise and lag between command and applied torque
            (:class:`~ffadapt.sim.actuators.ActuatorModel`; noise and lag need sampled mode), or
            None for the command applied as it is.
        record_controller_state: also keep the controller's state at every recorded row
            (:attr:`~ffadapt.sim.recording.SimulationResult.controller_state`; not part of
            the run file).
    """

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
        record_controller_state: bool = False,
    ) -> None:
        """Check the arguments; allocate the plant's Data and the torque buffer."""
        check_type(settings, RunSettings, "settings")
        check_type(robot, FreeFloatingRobot, "robot")
        check_type(plant_model, pin.Model, "plant_model")
        check_type(controller, Controller, "controller")
        if not callable(trajectory):
            raise ConfigError(f"trajectory: expected a function of time, got {trajectory!r:.60}")
        if sensors is not None:
            check_type(sensors, Sensors, "sensors")
        if actuators is not None:
            check_type(actuators, ActuatorModel, "actuators")
        check_sensing(settings.mode, sensors, actuators)
        check_discrete_time(controller, settings)
        self.state_size = controller_state_size(controller)
        self.settings = settings
        self.sensors: MeasurementModel | None = None
        if sensors is not None:  # sampled mode (check_sensing)
            self.sensors = sensors.model(robot, settings.control_period, sensor_seed)
        self.actuators = (
            None
            if actuators is None
            else Actuators(actuators, actuators.effort_limits(robot.limits.effort))
        )
        self.robot = robot
        self.plant = plant_model
        self.pdata = plant_model.createData()
        self.controller = controller
        self.trajectory = trajectory
        self.dt = settings.dt
        self.mode = settings.mode
        self.substeps = settings.substeps
        self.record_every = settings.record_every
        self.a_true = None if a_true is None else np.asarray(a_true, dtype=float)
        self._h_true = np.zeros(6)  # the world momentum, set at the start of a run
        self.record_controller_state = bool(record_controller_state)
        self._states: list[np.ndarray] = []
        self._tau_full = np.zeros(plant_model.nv)
        n = robot.n
        lo, hi = robot.limits.lower, robot.limits.upper
        # inverted-chain coordinates: φ' = -reversed(φ)
        self._lo_inv, self._hi_inv = -hi[::-1], -lo[::-1]
        self._limits = list(zip(self._lo_inv.tolist(), self._hi_inv.tolist()))
        self.n = n
        # the last two (t, Reference): RK4's two mid-step stages share a time, and its last
        # stage is the next step's first (the trajectory is a function of t alone)
        self._refs: list[tuple[float, Reference]] = []
        self._rk4_weights = (self.dt / 6.0) * np.array([1.0, 2.0, 2.0, 1.0])
        self._p: int | None = None  # entries of the controller's parameter estimate
        try:
            self._checked_reference(0.0)  # a trajectory that fails at the start is refused now
        except _Stop as e:
            raise ConfigError(f"trajectory: {e}") from e

    # ------------------------------------------------------------------ pieces
    def _reference(self, t: float) -> Reference:
        for tk, ref in self._refs:
            if tk == t:
                return ref
        ref = self._checked_reference(t)
        self._refs = [self._refs[-1], (t, ref)] if self._refs else [(t, ref)]
        return ref

    def _checked_reference(self, t: float) -> Reference:
        """The trajectory at ``t`` as the loop's own :class:`Reference` (checked copies).

        Raises :class:`_Stop` (``controller_error``: the reference is part of the control
        system) when the trajectory raises or returns anything but finite (7,), (6,), (6,)
        arrays of a unit quaternion pose.
        """
        try:
            ref = self.trajectory(t)
        except Exception as e:
            raise _Stop(
                "controller_error",
                f"trajectory error at t = {t:.6g} s: {type(e).__name__}: {_first_line(e)}",
            ) from e
        if not isinstance(ref, Reference):
            raise _Stop(
                "controller_error",
                f"the trajectory returned {type(ref).__name__} at t = {t:.6g} s, "
                "expected a Reference",
            )
        parts = []
        for name, size in (("pose", 7), ("twist", 6), ("accel", 6)):
            a = real_array(getattr(ref, name))
            if a is None or a.shape != (size,) or not all_finite(a):
                raise _Stop(
                    "non_finite" if a is not None and a.shape == (size,) else "controller_error",
                    f"the trajectory's {name} at t = {t:.6g} s is "
                    f"{brief(getattr(ref, name), 50)}, expected {size} finite numbers",
                )
            parts.append(a)
        if abs(float(parts[0][3:] @ parts[0][3:]) - 1.0) > 2e-6:
            raise _Stop(
                "controller_error",
                f"the trajectory's pose at t = {t:.6g} s has a quaternion that is not unit",
            )
        return Reference(*parts)

    def _measure(self, t: float, q: np.ndarray, v: np.ndarray) -> Measurement:
        """What the controller sees of the true state at ``t``.

        That is the sensor model's measurement, or the state itself.
        """
        return Measurement(t, q, v) if self.sensors is None else self.sensors.measure(t, q, v)

    def _control(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        xc: np.ndarray,
        measurement: Measurement | None = None,
    ) -> tuple[ControlOutput, Reference]:
        """The controller's output at ``(t, q, v, x_c)`` (given ``measurement``, or one taken now).

        Raises :class:`_Stop` when the state is not finite (an RK4 stage can leave the finite
        numbers before a step ends), the controller raises, or its outputs have the wrong
        size or a non-finite torque.
        """
        if not (all_finite(q) and all_finite(v) and all_finite(xc)):
            raise _Stop("non_finite", f"non-finite state at t = {t:.6g} s")
        ref = self._reference(t)
        if measurement is None:
            measurement = self._measure(t, q, v)
        self._measurement = measurement
        return call_controller(self.controller, measurement, ref, xc, t, self.n), ref

    def _rk4_step(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        xc: np.ndarray,
        held: ControlOutput | None,
        first: ControlOutput | None,
        t_end: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step of (q, v[, x_c]).

        ``held`` is the zero-order-hold output (sampled mode) and ``first`` the output already
        computed at (t, q, v, x_c) (continuous). ``t_end`` is ``t + dt`` as the caller
        computes the next step's time (default ``t + dt``), so that the last stage and the
        next step's first see the same time.

        Classical RK4 on ``z = [Θ; v; x_c]`` (``x_c`` in continuous mode only) from
        ``z0 = [0; v; x_c]``, the configuration being ``q ⊕ Θ``: stage i is evaluated at
        ``z_i = z0 + c_i k_{i-1}`` and returns ``k_i = [pullback(Θ_i, v_i); aba(q ⊕ Θ_i, v_i,
        τ_i); xdot_c,i]``; the step is ``z0 + dt/6 (k_1 + 2 k_2 + 2 k_3 + k_4)``.
        """
        h, m, pd, tau, nv = self.dt, self.plant, self.pdata, self._tau_full, self.plant.nv
        h2 = 0.5 * h
        t_end = t + h if t_end is None else t_end
        continuous = held is None
        act = self.actuators
        if held is None:  # continuous
            out = first if first is not None else self._control(t, q, v, xc)[0]
            z0 = np.concatenate((np.zeros(nv), v, xc))
            tau[6:] = self.robot.phi_to_inverted(out.tau if act is None else act.saturate(out.tau))
        else:  # the held command at every stage (through the actuators' lag), x_c held
            out = held
            z0 = np.concatenate((np.zeros(nv), v))
            tau[6:] = self.robot.phi_to_inverted(out.tau if act is None else act.applied(t))
        a = pin.aba(m, pd, q, v, tau)
        k = [np.concatenate((v, a, out.state_derivative) if continuous else (v, a))]
        for ti, c in ((t + h2, h2), (t + h2, h2), (t_end, h)):
            z = z0 + c * k[-1]
            th, vi = z[:nv], z[nv : 2 * nv]
            qi = pin.integrate(m, q, th)
            if continuous:
                out = self._control(ti, qi, vi, z[2 * nv :])[0]
                applied = out.tau if act is None else act.saturate(out.tau)
                tau[6:] = self.robot.phi_to_inverted(applied)
            elif act is not None and act.model.lag > 0.0:
                tau[6:] = self.robot.phi_to_inverted(act.applied(ti))
            a = pin.aba(m, pd, qi, vi, tau)
            # the velocity pulled back to the tangent space at q: the rate of Θ is
            # Jlog6(exp6(Θ)) v for a velocity v at q ⊕ Θ
            d_root = pin.Jlog6(pin.exp6(th[:6])).dot(vi[:6])
            parts = (d_root, vi[6:], a, out.state_derivative) if continuous else (d_root, vi[6:], a)
            k.append(np.concatenate(parts))
        z = z0 + self._rk4_weights.dot(np.array(k))
        q_new = pin.integrate(m, q, z[:nv])
        return q_new, z[nv : 2 * nv], z[2 * nv :] if continuous else xc

    def _record(
        self,
        rec: Recorder,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        out: ControlOutput,
        ref: Reference,
        xc: np.ndarray,
        estimate: bool = True,
    ) -> None:
        """Row ``rec.k`` at ``t`` (``estimate``: ask the controller for its estimate)."""
        k = rec.k
        d = rec.data
        robot = self.robot
        q_b, v_b = robot.to_base(q, v)
        d["t"][k] = t
        d["base_pose"][k] = q_b[:7]
        d["base_twist"][k] = world_aligned(q_b[:7], v_b[:6])
        d["phi"][k] = q_b[7:]
        d["dphi"][k] = v_b[6:]
        act = self.actuators
        if act is None:
            d["tau"][k] = out.tau
        else:  # what the joints apply at t (saturated, noisy, lagging), and the command
            d["tau"][k] = act.applied(t) if self.mode == "sampled" else act.saturate(out.tau)
            d["tau_commanded"][k] = out.tau
        if self.sensors is not None:  # what the controller measured
            mq, mv = self._measurement.q, self._measurement.v
            d["ee_pose_measured"][k] = mq[:7]
            d["ee_twist_measured"][k] = world_aligned(mq[:7], mv[:6])
            d["phi_measured"][k] = robot.phi_from_inverted(mq[7:])
            d["dphi_measured"][k] = robot.phi_from_inverted(mv[6:])
        d["ee_pose"][k] = q[:7]
        d["ee_twist"][k] = world_aligned(q[:7], v[:6])
        d["ee_pose_des"][k] = ref.pose
        d["ee_twist_des"][k] = ref.twist
        a_hat = self._estimate(xc, t) if estimate else None
        if a_hat is not None and d["a_hat"].shape[1] == len(a_hat):
            d["a_hat"][k] = a_hat
        h_hat = self._optional(xc, t, "momentum_estimate", 6) if estimate else None
        if "a_identified" in d and estimate:
            a_id = self._optional(xc, t, "identified_estimate", d["a_identified"].shape[1])
            if a_id is not None:
                d["a_identified"][k] = a_id
            if h_hat is not None:
                d["momentum_estimate"][k] = h_hat
        W = None
        if self.a_true is not None and a_hat is not None and a_hat.shape == self.a_true.shape:
            W = self._weight(xc, t)
        if W is not None and out.reference_velocity is not None and a_hat is not None:
            error = parameter_error(W, cast(np.ndarray, self.a_true), a_hat, self._h_true, h_hat)
            V, V_paper = lyapunov_functions(
                pin.crba(self.plant, self.pdata, q), out.reference_velocity - v, error, W
            )
            # an overflow is "not defined" (NaN): a run file holds no infinity
            d["lyapunov"][k] = V if math.isfinite(V) else math.nan
            d["lyapunov_paper"][k] = V_paper if math.isfinite(V_paper) else math.nan
        d["momentum"][k] = world_momentum(self.plant, self.pdata, q, v)
        if self.record_controller_state:
            self._states.append(np.array(xc, dtype=float))
        rec.k += 1

    def _estimate(self, xc: np.ndarray, t: float) -> np.ndarray | None:
        """The controller's parameter estimate in state ``xc`` (:func:`checked_estimate`)."""
        return checked_estimate(self.controller, xc, t, self._p)

    def _identifies(self) -> bool:
        """Whether the run file gets the ``estimator`` group (:func:`identifies`)."""
        return identifies(self.controller)

    def _optional(self, xc: np.ndarray, t: float, hook: str, size: int) -> np.ndarray | None:
        """The controller's ``hook(state)``, checked (:func:`checked_hook`)."""
        return checked_hook(self.controller, hook, xc, t, size)

    def _weight(self, xc: np.ndarray, t: float) -> np.ndarray | None:
        """The controller's ``lyapunov_weight(state)`` (:func:`checked_weight`)."""
        return checked_weight(
            self.controller, xc, t, self.a_true.size if self.a_true is not None else 0
        )

    def _start(self, measurement: Measurement, ref: Reference) -> np.ndarray:
        """The controller's initial state, checked: ``state_size()`` finite real numbers.

        Raises :class:`_Stop` (``controller_error``, or ``non_finite``) otherwise.
        """
        given = (
            Measurement(measurement.t, measurement.q.copy(), measurement.v.copy()),
            Reference(ref.pose.copy(), ref.twist.copy(), ref.accel.copy()),
        )
        try:
            x = self.controller.initial_state(*given)
        except SingularityError as e:
            raise _Stop("singularity", f"stopped at t = 0 s: {e}") from e
        except Exception as e:
            raise _raised("initial_state", e, 0.0) from e
        a = real_array(x)
        if a is None or a.shape != (self.state_size,):
            shape = a.shape if a is not None else type(x).__name__
            raise _Stop(
                "controller_error",
                f"controller's initial_state returned {shape} at t = 0 s, but its "
                f"state_size() is {self.state_size}",
            )
        if not all_finite(a):
            raise _Stop("non_finite", "controller's initial_state is not finite at t = 0 s")
        return a

    def _check(self, t: float, q: np.ndarray, v: np.ndarray, xc: np.ndarray) -> None:
        """Raise :class:`_Stop` if the state after a step is not finite or beyond a limit."""
        if not (all_finite(q) and all_finite(v) and all_finite(xc)):
            raise _Stop("non_finite", f"non-finite state at t = {t:.6g} s")
        if self.settings.check_limits:
            for i, (p, (lo, hi)) in enumerate(zip(q[7:].tolist(), self._limits)):
                if p < lo or p > hi:
                    name = self.robot.inverted_joint_names[i]
                    raise _Stop(
                        "joint_limit", f"joint {name} left its position limits at t = {t:.6g} s"
                    )

    def _record_start(self, rec: Recorder, q0: np.ndarray, v0: np.ndarray, ref0: Reference) -> None:
        """The start as the one row of a run that stopped before recording any.

        The state at t = 0 with zero torque (none was applied: the plant never moved) and
        the estimate of the initial state where the controller gives one (else NaN).
        """
        q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
        zero = ControlOutput(np.zeros(self.n), np.zeros(self.state_size))
        if self.actuators is not None:
            self.actuators.reset()
        self._record(rec, 0.0, q, v, zero, ref0, np.zeros(self.state_size), estimate=False)

    # ------------------------------------------------------------------ run
    def run(
        self,
        q0: np.ndarray,
        v0: np.ndarray,
        *,
        progress: bool = False,
        raise_on_divergence: bool = False,
    ) -> SimulationResult:
        """Simulate from the inverted-chain state ``(q0, v0)`` for the settings' duration.

        A run that diverges (non-finite state, a joint beyond its limits, an error in the
        controller) or is interrupted (``KeyboardInterrupt``: Ctrl-C, or SIGTERM where the
        CLI maps it so) stops there; the result keeps the samples until then with
        ``complete=False``, the message and its category ``stop_reason``
        (:data:`ffadapt.analysis.runfile.STOP_REASONS`), or :class:`SimulationDiverged` carrying it,
        if asked.

        BLAS runs single-threaded meanwhile: on a busy machine OpenBLAS's threads made one
        6x13 least-squares solve with two right-hand sides take 16 ms instead of 7 us, and
        every array on this path is tiny.
        """
        q0 = check_vector(q0, self.plant.nq, "q0")
        check_unit_quaternion(q0[3:7], "q0")
        v0 = check_vector(v0, self.plant.nv, "v0")
        check_flag(progress, "progress")
        check_flag(raise_on_divergence, "raise_on_divergence")
        with threadpool_limits(limits=1, user_api="blas"), np.errstate(all="ignore"):
            return self._run(q0, v0, progress=progress, raise_on_divergence=raise_on_divergence)

    def _run(
        self, q0: np.ndarray, v0: np.ndarray, *, progress: bool, raise_on_divergence: bool
    ) -> SimulationResult:
        """:meth:`run`'s loop."""
        ctrl_steps, rows = self.settings.control_steps, self.settings.rows
        identifies = self._identifies()
        groups = (
            ("sensors",) * (self.sensors is not None)
            + ("actuators",) * (self.actuators is not None)
            + ("estimator",) * identifies
        )
        q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
        self._h_true = world_momentum(self.plant, self.pdata, q, v)
        self._states = []
        xc = np.zeros(self.state_size)
        self._refs = []
        ref0 = self._reference(0.0)  # checked when the loop was built
        for model in (self.sensors, self.actuators):
            if model is not None:
                model.reset()
        measurement0 = self._measure(0.0, q, v)  # the first sample serves both calls at t = 0
        self._measurement = measurement0
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(
                total=ctrl_steps,
                unit="step",
                desc=self.mode,
                leave=False,
                mininterval=0.5,
                delay=1.0,
            )
        t0 = time.perf_counter()
        message = reason = ""
        step = 0
        rec: Recorder | None = None
        self._p = None
        try:
            probe = self._estimate(xc, 0.0)  # its size sets the a_hat columns
            self._p = 0 if probe is None else len(probe)
            rec = Recorder(rows, self.n, self._p, groups)
            xc = self._start(measurement0, ref0)
            for c in range(ctrl_steps + 1):
                t = c * self.substeps * self.dt
                out, ref = self._control(t, q, v, xc, measurement0 if c == 0 else None)
                if self.actuators is not None:
                    if self.mode == "sampled":
                        self.actuators.command(t, out.tau)
                    else:
                        self.actuators.count(out.tau)
                if c % self.record_every == 0:
                    self._record(rec, t, q, v, out, ref, xc)
                if c == ctrl_steps:
                    break
                if self.mode == "sampled":
                    for sub in range(self.substeps):
                        q, v, _ = self._rk4_step(t + sub * self.dt, q, v, xc, out, None)
                    xc = xc + (self.substeps * self.dt) * out.state_derivative
                else:
                    t_next = (c + 1) * self.substeps * self.dt  # the next iteration's t
                    q, v, xc = self._rk4_step(t, q, v, xc, None, out, t_next)
                step += self.substeps
                self._check(t + self.substeps * self.dt, q, v, xc)
                if bar is not None:
                    bar.update(1)
        except _Stop as e:
            message, reason = str(e), e.reason
        except (FloatingPointError, ArithmeticError) as e:  # in the plant or the integrator
            message, reason = f"numerical failure at t = {step * self.dt:.6g} s: {e}", "non_finite"
        except KeyboardInterrupt:
            message, reason = f"interrupted at t = {step * self.dt:.6g} s", "interrupted"
        finally:
            if bar is not None:
                bar.close()
        if rec is None:
            rec = Recorder(rows, self.n, self._p or 0, groups)
        if rec.k == 0:  # stopped before its first row: the start, where no torque acted
            self._record_start(rec, q0, v0, ref0)
        result = SimulationResult(
            arrays=rec.trimmed(),
            complete=not message,
            message=message,
            stop_reason=reason,
            steps=step,
            wall_time=time.perf_counter() - t0,
        )
        if self.record_controller_state:
            result.controller_state = (
                np.array(self._states) if self._states else np.zeros((0, xc.size))
            )
        if self.actuators is not None:
            result.saturated_samples = self.actuators.saturated_samples
            result.saturated_per_joint = self.actuators.saturated_per_joint.tolist()
        if message and raise_on_divergence:
            raise SimulationDiverged(message, step * self.dt, result)
        return result
