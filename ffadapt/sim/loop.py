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
from ..validation import all_finite, check_type
from .actuators import ActuatorModel, Actuators
from .recording import Recorder, SimulationResult, lyapunov_functions, world_aligned, world_momentum
from .sensors import MeasurementModel, Sensors
from .settings import RunSettings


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
        self.settings = settings
        self.sensors: MeasurementModel | None = None
        if sensors is not None:  # sampled mode (check_sensing)
            self.sensors = sensors.model(robot, settings.control_period, sensor_seed)
        self.actuators = None if actuators is None else Actuators(actuators, robot.limits.effort)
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

    # ------------------------------------------------------------------ pieces
    def _reference(self, t: float) -> Reference:
        for tk, ref in self._refs:
            if tk == t:
                return ref
        ref = self.trajectory(t)
        self._refs = [self._refs[-1], (t, ref)] if self._refs else [(t, ref)]
        return ref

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
        try:
            out = self.controller.compute(measurement, ref, xc)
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
        tau, xdot = out.tau, out.state_derivative
        if getattr(tau, "shape", None) != (self.n,) or getattr(xdot, "shape", None) != xc.shape:
            raise _Stop(
                "controller_error",
                f"controller returned tau of shape {np.shape(tau)} and state_derivative of "
                f"shape {np.shape(xdot)} at t = {t:.6g} s, expected ({self.n},) and "
                f"{xc.shape}",
            )
        if not all_finite(tau):
            raise _Stop("non_finite", f"controller returned a non-finite torque at t = {t:.6g} s")
        return out, ref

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
    ) -> None:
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
        ctrl = self.controller
        a_hat = ctrl.parameter_estimate(xc)
        if a_hat is not None and d["a_hat"].shape[1] == len(a_hat):
            d["a_hat"][k] = a_hat
        h_hat = ctrl.momentum_estimate(xc)
        if "a_identified" in d:
            a_id = ctrl.identified_estimate(xc)
            if a_id is not None and d["a_identified"].shape[1] == len(a_id):
                d["a_identified"][k] = a_id
            if h_hat is not None:
                d["momentum_estimate"][k] = h_hat
        W = None if self.a_true is None or a_hat is None else ctrl.lyapunov_weight(xc)
        if W is not None and out.reference_velocity is not None and a_hat is not None:
            error = cast(np.ndarray, self.a_true) - a_hat
            if h_hat is not None and W.shape[0] == error.size + 6:
                error = np.concatenate([error, self._h_true - h_hat])
            V, V_paper = lyapunov_functions(
                pin.crba(self.plant, self.pdata, q), out.reference_velocity - v, error, W
            )
            d["lyapunov"][k] = V
            d["lyapunov_paper"][k] = V_paper
        d["momentum"][k] = world_momentum(self.plant, self.pdata, q, v)
        if self.record_controller_state:
            self._states.append(np.array(xc, dtype=float))
        rec.k += 1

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
        with threadpool_limits(limits=1, user_api="blas"), np.errstate(all="ignore"):
            return self._run(q0, v0, progress=progress, raise_on_divergence=raise_on_divergence)

    def _run(
        self, q0: np.ndarray, v0: np.ndarray, *, progress: bool, raise_on_divergence: bool
    ) -> SimulationResult:
        """:meth:`run`'s loop."""
        ctrl_steps, rows = self.settings.control_steps, self.settings.rows
        p = 0
        probe = self.controller.parameter_estimate(np.zeros(self.controller.state_size()))
        if probe is not None:
            p = len(probe)
        zeros = np.zeros(self.controller.state_size())
        identifies = (
            self.controller.identified_estimate(zeros) is not None
            or self.controller.momentum_estimate(zeros) is not None
        )
        groups = (
            ("sensors",) * (self.sensors is not None)
            + ("actuators",) * (self.actuators is not None)
            + ("estimator",) * identifies
        )
        rec = Recorder(rows, self.n, p, groups)
        q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
        self._h_true = world_momentum(self.plant, self.pdata, q, v)
        self._states = []
        self._refs = []
        ref0 = self._reference(0.0)
        for model in (self.sensors, self.actuators):
            if model is not None:
                model.reset()
        measurement0 = self._measure(0.0, q, v)  # the first sample serves both calls at t = 0
        xc = np.asarray(self.controller.initial_state(measurement0, ref0), dtype=float)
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
        try:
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
