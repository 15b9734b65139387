"""What a servicer measures, at each sensor's rate and latency, and how it estimates from it
the end-effector state a controller needs.

A servicer does not measure the end-effector's pose and twist at the control rate. It has

* **relative navigation** — camera or lidar pose estimation of the grasped body — giving the
  end-effector pose in the world at ``vision_rate`` (10-30 Hz), each frame used
  ``vision_latency`` seconds after it was taken (tens of milliseconds of image processing);
* a **gyro** on the base, the base's angular velocity at every control sample, with white
  noise and a bias random walk;
* **joint encoders** at every control sample, quantised to ``encoder_counts`` per turn;

gyro and encoders sampled ``latency`` control periods before use. No sensor measures an
acceleration, and none the end-effector's linear velocity. The navigation filter of
:class:`ServicerSensorModel` makes of them, at each control sample, the
:class:`~ffadapt.control.Measurement` the controller sees:

* joint angles: the latest encoder reading (noise, then quantisation);
* joint rates: the encoder angles differenced and low-passed (2nd-order Butterworth at
  ``joint_rate_cutoff``), so that they are consistent with the angles;
* end-effector angular velocity: the gyro's base rate, through the same filter as the joint
  rates (so that the two carry the same lag), carried through the arm's kinematics with
  them (the geometry of the arm is known; the masses play no part); it is a small
  difference of large terms while the arm holds the end-effector's attitude, so a lag
  between them would be most of it;
* end-effector attitude: propagated from the angular velocity at every sample and corrected
  towards each vision frame (a complementary filter of time constant
  ``attitude_time_constant``), the frame compared with the estimate of the instant it was
  taken;
* end-effector position and linear velocity: a critically damped α-β tracker of the vision
  positions (both poles at ``exp(-T_frame / position_time_constant)``), its residual taken
  against the estimate of the instant the frame was taken and the correction carried forward
  to now, so that latency costs no bias.

The velocities are thus consistent with the poses and angles, as on a robot, and carry the
lag and coloured noise of their filters rather than independent white noise.

Default levels (:meth:`ServicerSensors.servicer`) and where they come from:

=====================  ============  ====================================================
quantity               default       typical of
=====================  ============  ====================================================
vision frames          20 Hz, 50 ms  close-range camera/lidar pose estimation of a
                                     cooperative body: 10-30 Hz, tens of ms of latency
vision position        1 mm          millimetre level at about a metre (Opromolla et al.,
                                     Prog. Aerosp. Sci. 93, 2017)
vision attitude        0.1 deg       sub-degree at short range (same survey)
gyro noise             1e-4 rad/s    angle random walk 0.01 deg/sqrt(h) (2.9e-6
                                     rad/sqrt(s)) sampled at 1 kHz (a fibre-optic gyro)
gyro bias walk         1e-6          a tactical-grade gyro: 1.2 deg/h (1 sigma) in 32 s
                       rad/s/sqrt(s) (Groves, Principles of GNSS, Inertial, and Multisensor
                                     Integrated Navigation Systems, 2nd ed., ch. 4)
joint angle            1e-5 rad,     absolute encoders of 18-20 bits
                       2^18 counts
joint-rate filter      50 Hz         differenced encoder counts, low-passed
position tracker       0.08 s        the vision-derived velocity's lag: slower filters
                                     made the paper's position loop unstable, faster
                                     ones noisier (docs/studies.md)
attitude correction    1 s           the gyro carries the attitude between frames
latency (gyro, joints) 1 period      sampling to use
=====================  ============  ====================================================

Seeded and deterministic: the noise is one row per control sample of a
:class:`~ffadapt.sim.noise.NoiseStream` of the seed (vision position, vision attitude, gyro,
gyro bias increment, 3 numbers each, then the joint angles: :func:`noise_layout`), drawn at
every sample whatever the levels, so that one level does not change the others' noise; the
compiled core reads the same stream.
"""  # noqa: D205

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields, replace

import numpy as np
import pinocchio as pin

from ..control.filters import sos_step
from ..control.signals import Measurement
from ..exceptions import ConfigError
from ..robot.model import FreeFloatingRobot
from ..validation import real
from .noise import NoiseStream, row_layout
from .sensors import Sensors


def noise_layout(n: int) -> dict[str, slice]:
    """Which numbers of a sample's noise row are which noise, for ``n`` joints.

    Vision position, vision attitude, gyro noise, gyro bias increment (3 each), joint angles
    (``n``): ``12 + n`` numbers.
    """
    sizes = (("vision_position", 3), ("vision_attitude", 3), ("gyro_noise", 3),
             ("gyro_bias", 3), ("joint_angle", n))  # fmt: skip
    return row_layout(sizes)


#: noise levels (scaled by :meth:`ServicerSensors.scaled`); the other fields are rates,
#: latencies, quantisation and filter settings
NOISE_FIELDS = ("vision_position", "vision_attitude", "gyro_noise", "gyro_bias", "joint_angle")


@dataclass(frozen=True)
class ServicerSensors(Sensors):
    """A servicer's sensors and navigation filter (module docstring); all settings ``>= 0``.

    Attributes:
        vision_rate: relative-navigation frames per second [Hz] (> 0).
        vision_latency: from a frame's exposure to its use [s].
        vision_position: white noise of a frame's position, per axis [m].
        vision_attitude: white noise of a frame's attitude, per axis of a small rotation
            vector in the world frame [rad].
        gyro_noise: white noise of the base's angular velocity, per sample [rad/s].
        gyro_bias: bias random walk of the gyro [rad/s/√s].
        joint_angle: white noise of the joint angles before quantisation [rad].
        encoder_counts: counts per revolution of the joint encoders (0: no quantisation).
        joint_rate_cutoff: cut-off of the joint-rate filter [Hz] (> 0, below the Nyquist
            frequency of the control rate).
        attitude_time_constant: of the attitude's correction towards vision [s] (> 0).
        position_time_constant: of the position tracker [s] (> 0).
        latency: control periods between sampling gyro and encoders and their use.
    """

    vision_rate: float = 20.0
    vision_latency: float = 0.05
    vision_position: float = 0.0
    vision_attitude: float = 0.0
    gyro_noise: float = 0.0
    gyro_bias: float = 0.0
    joint_angle: float = 0.0
    encoder_counts: int = 0
    joint_rate_cutoff: float = 50.0
    attitude_time_constant: float = 1.0
    position_time_constant: float = 0.08
    latency: int = 1

    def __post_init__(self) -> None:
        """Refuse settings that are not finite numbers ``>= 0`` (positive where they divide).

        Raises:
            ConfigError: naming the setting.
        """
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)
            ):
                raise ConfigError(f"sensor {f.name} = {value!r}: expected a number")
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"sensor {f.name} = {value!r}: expected a finite number >= 0")
            whole = f.name in ("encoder_counts", "latency")
            if whole and value != int(value):
                raise ConfigError(f"sensor {f.name} = {value!r}: expected a whole number")
            object.__setattr__(self, f.name, int(value) if whole else float(value))
        for name in ("vision_rate", "joint_rate_cutoff", "attitude_time_constant",
                     "position_time_constant"):  # fmt: skip
            if getattr(self, name) <= 0:
                raise ConfigError(f"sensor {name} = {getattr(self, name)!r}: expected > 0")
        if self.latency > 1000:
            raise ConfigError(f"sensor latency = {self.latency} control periods: at most 1000")
        if self.vision_latency > 10.0:
            raise ConfigError(f"sensor vision_latency = {self.vision_latency} s: at most 10 s")

    @classmethod
    def servicer(cls) -> ServicerSensors:
        """The levels of the module docstring's table."""
        return cls(
            vision_position=1e-3,
            vision_attitude=math.radians(0.1),
            gyro_noise=1e-4,
            gyro_bias=1e-6,
            joint_angle=1e-5,
            encoder_counts=2**18,
        )

    def scaled(self, factor: float) -> ServicerSensors:
        """The same sensors with every noise and bias level times ``factor``.

        Rates, latencies, quantisation and filters are unchanged; ``factor = 0`` removes the
        noise but keeps them.
        """
        factor = real(factor, "noise scale")
        if not (math.isfinite(factor) and factor >= 0):
            raise ConfigError(f"noise scale {factor!r}: expected a finite number >= 0")
        return replace(self, **{name: factor * getattr(self, name) for name in NOISE_FIELDS})

    def to_dict(self) -> dict[str, float | int | str]:
        """The settings by name, for run-file metadata."""
        return {"model": "servicer", **{f.name: getattr(self, f.name) for f in fields(self)}}

    def model(
        self, robot: FreeFloatingRobot, control_period: float, seed: int = 0
    ) -> ServicerSensorModel:
        """The sensors and filter over one run (:class:`ServicerSensorModel`)."""
        return ServicerSensorModel(robot, self, control_period, seed)


class ServicerSensorModel:
    """Samples the servicer's sensors and runs its navigation filter (module docstring).

    Args:
        robot: the robot (joint conventions, the arm's kinematics).
        sensors: the settings.
        control_period: Δ [s]; the vision period and latency are whole numbers of it
            (rounded, at least one period between frames).
        seed: seed of the noise.

    One instance serves one run: :meth:`reset` starts over (same seed, same draws).
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        sensors: ServicerSensors,
        control_period: float,
        seed: int = 0,
    ) -> None:
        """Check the period against the filters; design the joint-rate filter; start a run."""
        if not (math.isfinite(control_period) and control_period > 0):
            raise ConfigError(f"control period {control_period!r} s: expected a positive number")
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
            raise ConfigError(f"sensor seed {seed!r}: expected a whole number >= 0")
        if seed < 0:
            raise ConfigError(f"sensor seed {seed!r}: expected a whole number >= 0")
        nyquist = 0.5 / control_period
        if sensors.joint_rate_cutoff >= nyquist:
            raise ConfigError(
                f"sensor joint_rate_cutoff = {sensors.joint_rate_cutoff:g} Hz: must be below the "
                f"Nyquist frequency {nyquist:g} Hz of the control rate"
            )
        self.robot = robot
        self.sensors = sensors
        self.dt = float(control_period)
        self.seed = int(seed)
        #: control periods between frames, and from a frame's exposure to its use
        self.frame_every = max(1, round(1.0 / (sensors.vision_rate * self.dt)))
        self.frame_latency = round(sensors.vision_latency / self.dt)
        frame_period = self.frame_every * self.dt
        #: the attitude's correction per frame
        self.gain_attitude = 1.0 - math.exp(-frame_period / sensors.attitude_time_constant)
        theta = math.exp(-frame_period / sensors.position_time_constant)
        # the critically damped alpha-beta tracker (both poles at theta; Brookner, Tracking and
        # Kalman Filtering Made Easy, 1998, ch. 1). Its alpha-beta-gamma sibling, with no lag
        # on a constant acceleration, was tried: at time constants of 0.08-0.4 s its noisier
        # velocity made the adaptive runs of paper-noisy saturate and stop (docs/studies.md)
        #: the tracker's gains (both poles at theta)
        self.alpha, self.beta = 1.0 - theta**2, (1.0 - theta) ** 2 / frame_period
        from scipy import signal  # 1 s to import: only where a servicer's sensors run

        #: the joint rates' (and the gyro's) filter, (1, 6) second-order section
        self.sos = signal.butter(
            2, sensors.joint_rate_cutoff, btype="low", fs=1.0 / self.dt, output="sos"
        )
        #: the filter's state at rest under a unit step, (1, 2)
        self.zi_step = signal.sosfilt_zi(self.sos)
        self.layout = noise_layout(robot.n)
        #: the run's noise, a row per sample
        self.stream = NoiseStream(self.seed, 12 + robot.n)
        self._q_base = np.zeros(robot.base_model.nq)
        self._q_base[6] = 1.0
        self._v_base = np.zeros(robot.base_model.nv)
        self.reset()

    def reset(self) -> None:
        """Start a new run: no frame yet, zero biases, filters at rest, the stream's first row."""
        n = self.robot.n
        self.stream.reset()
        self._k = 0
        self._bias = np.zeros(3)
        self._raw: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=self.sensors.latency + 1)
        self._frames: deque[tuple[int, np.ndarray, np.ndarray]] = deque()
        # the estimate's history, for frames taken in the past (and the latency of the raw)
        depth = self.frame_latency + self.sensors.latency + 2
        self._history: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=depth)
        self._phi_prev: np.ndarray | None = None
        # the joint rates' filter, and the gyro's through the same (equal lags, so that the
        # end-effector's angular velocity, a small difference of the two, keeps no lag error)
        self._zi = np.zeros((self.sos.shape[0], 2, n + 3))
        self._p = np.zeros(3)
        self._v = np.zeros(3)
        self._R = np.eye(3)
        self._started = False

    # ------------------------------------------------------------------ sampling
    def _sample(self, q: np.ndarray, v: np.ndarray) -> None:
        """Draw this sample's noise and record the raw readings (and a frame, when due)."""
        s, robot = self.sensors, self.robot
        row, at = self.stream.next(), self.layout
        n_p, n_th = row[at["vision_position"]], row[at["vision_attitude"]]
        n_w, n_b, n_phi = row[at["gyro_noise"]], row[at["gyro_bias"]], row[at["joint_angle"]]
        q_b, v_b = robot.to_base(q, v)
        gyro = v_b[3:6] + s.gyro_noise * n_w + self._bias
        self._bias = self._bias + s.gyro_bias * math.sqrt(self.dt) * n_b
        phi = q_b[7:] + s.joint_angle * n_phi
        if s.encoder_counts:
            quantum = 2.0 * math.pi / s.encoder_counts
            phi = np.round(phi / quantum) * quantum
        self._raw.append((gyro, phi))
        if self._k % self.frame_every == 0:
            M = pin.XYZQUATToSE3(q[:7])
            position = M.translation + s.vision_position * n_p
            rotation = pin.exp3(s.vision_attitude * n_th) @ M.rotation
            self._frames.append((self._k, position, rotation))
            if not self._started:  # the navigation ran before the run, the robot at rest
                self._p, self._R, self._started = position.copy(), rotation.copy(), True

    def measure(self, t: float, q: np.ndarray, v: np.ndarray) -> Measurement:
        """The measurement the controller gets at sample time ``t`` [s] from the true state."""
        self._sample(q, v)
        gyro, phi = self._raw[0]  # sampled `latency` periods ago (the first, until then)
        robot, dt = self.robot, self.dt
        # joint rates: the encoder angles differenced and low-passed; the gyro alike
        n = robot.n
        if self._phi_prev is None:  # at rest under the first readings
            diff = np.zeros(n)
            self._zi[:, :, n:] = self.zi_step[:, :, None] * gyro[None, None, :]
        else:
            diff = (phi - self._phi_prev) / dt
        self._phi_prev = phi
        rates, self._zi = sos_step(self.sos, self._zi, np.concatenate([diff, gyro]))
        dphi = rates[:n]
        # end-effector angular velocity (LOCAL) from the base's through the arm's kinematics
        self._q_base[7:] = phi
        self._v_base[3:6] = rates[n:]
        self._v_base[6:] = dphi
        _, v_inv = robot.to_inverted(self._q_base, self._v_base)
        omega = v_inv[3:6]
        # propagate from the last sample (the first starts at the first frame), then correct
        # with the frames that arrive now
        if self._k > 0:
            self._p = self._p + dt * self._v
            self._R = self._R @ pin.exp3(dt * omega)
        self._history.append((self._p.copy(), self._R.copy()))
        while self._frames and self._frames[0][0] + self.frame_latency <= self._k:
            k_frame, position, rotation = self._frames.popleft()
            back = min(self._k - k_frame, len(self._history) - 1)  # samples since the frame
            p_then, R_then = self._history[-1 - back]
            r = position - p_then
            dp, dv = self.alpha * r, self.beta * r
            # the correction made at the frame's instant, carried to every later estimate of
            # the history and to now (exact for the tracker's constant-velocity model)
            for j in range(back + 1):
                s = (back - j) * dt  # time from the frame to history entry -1 - j
                p_j, R_j = self._history[-1 - j]
                self._history[-1 - j] = (p_j + dp + s * dv, R_j)
            self._p = self._p + dp + back * dt * dv
            self._v = self._v + dv
            self._R = self._R @ pin.exp3(self.gain_attitude * pin.log3(R_then.T @ rotation))
            self._history[-1] = (self._p.copy(), self._R.copy())
        self._k += 1
        pose = pin.SE3ToXYZQUAT(pin.SE3(self._R, self._p))
        twist = np.concatenate([self._R.T @ self._v, omega])
        q_m = np.concatenate([pose, robot.phi_to_inverted(phi)])
        v_m = np.concatenate([twist, robot.phi_to_inverted(dphi)])
        return Measurement(t, q_m, v_m)
