"""What a controller measures: white noise, bias random walks, encoder counts and latency.

The simulator integrates the true plant; in sampled mode a :class:`SensorModel` turns the
true state at each control sample into the :class:`~ffadapt.control.Measurement` the
controller sees, so that a controller never sees the truth when sensors are modelled. Per
sample ``k`` (control period ``Δ``):

* end-effector position ``r + n_r`` and attitude ``exp(n_θ) R`` (``n_θ`` a small rotation
  vector in the world frame), with white noise ``n ~ N(0, σ² I)``;
* end-effector twist (LOCAL, as :class:`~ffadapt.control.Measurement` holds it)
  ``v + n_v + b_v``, ``ω + n_ω + b_ω``: white noise plus a bias random walk
  ``b_{k+1} = b_k + σ_b √Δ N(0, I)`` (``b_0 = 0``); isotropic noise, so the frame it is
  drawn in does not change its distribution;
* joint angles ``Q(φ + n_φ)``, with ``Q`` the quantisation of an encoder of ``counts``
  counts per revolution (``round(x / q) q``, ``q = 2π / counts``; none when ``counts`` is
  0), and joint rates ``φ̇ + n_φ̇ + b_φ̇``;
* a latency of ``latency`` whole control periods: the controller at sample ``k`` gets the
  measurement taken at sample ``k - latency`` (before the first ``latency`` samples it gets
  the first measurement, as a sensor holds its output at start-up).

Seeded and deterministic: the draws are one row per sample of a
:class:`~ffadapt.sim.noise.NoiseStream` of the seed, in the layout :func:`noise_layout`
(position, attitude, linear and angular velocity, joint angles, joint rates, then the bias
increments), which the compiled core reads too.

Default levels (:meth:`SensorNoise.servicer`) are typical of the sensors of an on-orbit
servicer; they are representative figures of each sensor class, not one product's datasheet
(docs/studies.md gives where they come from):

================================  ==========  =============================================
quantity                          1 σ         typical of
================================  ==========  =============================================
end-effector position             1 mm        close-range relative navigation of the grasp
                                              point (camera or lidar pose estimation at a
                                              metre: millimetre level)
end-effector attitude             0.1 deg     the same (sub-degree attitude at short range)
end-effector linear velocity      1 mm/s      filtered differences of the pose estimates
end-effector angular velocity     1e-4 rad/s  a fibre-optic gyro of angle random walk
                                              0.01 deg/sqrt(h) (2.9e-6 rad/sqrt(s)) sampled
                                              at 1 kHz (σ = ARW sqrt(1 kHz))
gyro bias random walk             1e-6        a tactical-grade gyro's bias: it walks to
                                  rad/s/√s    5.7e-6 rad/s = 1.2 deg/h (1 σ) in 32 s
joint angle                       1e-5 rad    absolute joint encoders of 18-20 bits
                                              (2.4e-5 to 6e-6 rad per count)
encoder counts per revolution     2^18        (quantisation 2.4e-5 rad)
joint rate                        1e-3 rad/s  encoder differences filtered at ~100 Hz
latency                           1 period    one control period between sampling and use
================================  ==========  =============================================
"""

from __future__ import annotations

import abc
import functools
import math
from collections import deque
from dataclasses import dataclass, fields, replace
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..control.signals import Measurement
from ..exceptions import ConfigError
from ..robot.model import FreeFloatingRobot
from ..validation import brief, real, whole
from .noise import NoiseStream, row_layout


def noise_layout(n: int) -> dict[str, slice]:
    """Which numbers of a sample's noise row are which noise, for ``n`` joints.

    Position, attitude, linear and angular velocity (3 each), joint angles and joint rates
    (``n`` each), the angular velocity's bias increment (3) and the joint rates' (``n``):
    ``15 + 3 n`` numbers.
    """
    sizes = (("ee_position", 3), ("ee_attitude", 3), ("ee_linear_velocity", 3),
             ("ee_angular_velocity", 3), ("joint_angle", n), ("joint_rate", n),
             ("ee_angular_velocity_bias", 3), ("joint_rate_bias", n))  # fmt: skip
    return row_layout(sizes)


class MeasurementModel(Protocol):
    """A sensor model over one run: what the controller measures at each control sample."""

    def reset(self) -> None:
        """Start a new run (same seed, same draws)."""

    def measure(self, t: float, q: np.ndarray, v: np.ndarray) -> Measurement:
        """The measurement at sample time ``t`` [s] of the true inverted-chain state."""


class Sensors(abc.ABC):
    """What a controller measures: the settings of a sensor model (frozen, checked when made).

    A subclass makes, for one run, the model that turns the true state at each control sample
    into the :class:`~ffadapt.control.Measurement` the controller sees
    (:meth:`model`: an object with ``reset()`` and ``measure(t, q, v)``). Two ship:
    :class:`SensorNoise` (the state with white noise, bias walks, quantisation and latency)
    and :class:`ffadapt.sim.navigation.ServicerSensors` (a servicer's sensors at their own
    rates, and its navigation filter).
    """

    @abc.abstractmethod
    def model(
        self, robot: FreeFloatingRobot, control_period: float, seed: int = 0
    ) -> MeasurementModel:
        """The sensor model of one run at the control period ``control_period`` [s]."""

    @abc.abstractmethod
    def scaled(self, factor: float) -> Sensors:
        """The same sensors with every noise level times ``factor``."""

    @abc.abstractmethod
    def to_dict(self) -> dict[str, float | int | str]:
        """The settings by name, for run-file metadata (``"model"`` names the model)."""

    def velocity_noise_std(
        self, robot: FreeFloatingRobot, control_period: float, band: float = 1.0
    ) -> np.ndarray:
        """(6+n,) the measured velocity's noise, as white noise of the same power in ``band``.

        End-effector linear [m/s] (x3) and angular [rad/s] (x3) velocity, joint rates
        [rad/s] (xn), of the inverted chain's measurement. Estimators that weigh their rows
        with a white-noise model need this: a noise coloured by the sensors' filters (a
        velocity tracked from positions has little power at low frequencies, a gyro's bias
        walk much) is worth, below ``band`` [Hz], white noise of standard deviation
        ``sqrt(fs PSD / 2)`` (``PSD`` its one-sided density in the band, ``fs`` the control
        rate). Calibrated as on a bench: the robot at rest at mid-range, 16 s of
        measurements (the first second left out), Welch's estimate of the density
        (``scipy.signal.welch``); deterministic (seed 0).
        """
        return _calibrated_noise(self, robot, float(control_period), float(band))[1]

    def position_noise_std(
        self, robot: FreeFloatingRobot, control_period: float, band: float = 1.0
    ) -> np.ndarray:
        """(3,) the measured end-effector position's noise [m], as :meth:`velocity_noise_std`.

        White noise per sample of the same power below ``band`` [Hz], from the same bench
        calibration (the robot at rest, so no lag of a tracking filter enters).
        """
        return _calibrated_noise(self, robot, float(control_period), float(band))[0]


@dataclass(frozen=True)
class SensorNoise(Sensors):
    """Noise levels of the measured state (module docstring), all ``>= 0``.

    Attributes:
        ee_position: white noise of the end-effector position [m].
        ee_attitude: white noise of the end-effector attitude, per axis of a small rotation
            vector [rad].
        ee_linear_velocity: white noise of its linear velocity [m/s].
        ee_angular_velocity: white noise of its angular velocity [rad/s].
        ee_angular_velocity_bias: bias random walk of the angular velocity [rad/s/√s].
        joint_angle: white noise of the joint angles [rad].
        joint_rate: white noise of the joint rates [rad/s].
        joint_rate_bias: bias random walk of the joint rates [rad/s/√s].
        encoder_counts: counts per revolution of the joint encoders (0: no quantisation).
        latency: whole control periods between sampling and the controller's use.
    """

    ee_position: float = 0.0
    ee_attitude: float = 0.0
    ee_linear_velocity: float = 0.0
    ee_angular_velocity: float = 0.0
    ee_angular_velocity_bias: float = 0.0
    joint_angle: float = 0.0
    joint_rate: float = 0.0
    joint_rate_bias: float = 0.0
    encoder_counts: int = 0
    latency: int = 0

    def __post_init__(self) -> None:
        """Refuse levels that are not finite numbers >= 0; store the counts as ``int``.

        Raises:
            ConfigError: a level is not a finite number >= 0, ``encoder_counts`` or
                ``latency`` is not whole, or ``latency`` exceeds 1000 control periods.
        """
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)
            ):
                raise ConfigError(f"sensor {f.name} = {brief(value)}: expected a number")
            if not (math.isfinite(real(value, f"sensor {f.name}")) and value >= 0):
                raise ConfigError(f"sensor {f.name} = {value!r}: expected a finite number >= 0")
            if f.name not in ("encoder_counts", "latency"):
                object.__setattr__(self, f.name, float(value))
        for name in ("encoder_counts", "latency"):
            value = getattr(self, name)
            if value != int(value):
                raise ConfigError(f"sensor {name} = {value!r}: expected a whole number")
            object.__setattr__(self, name, whole(value, f"sensor {name}", floats=True, high=2**62))
        if self.latency > 1000:
            raise ConfigError(f"sensor latency = {self.latency} control periods: at most 1000")

    @classmethod
    def servicer(cls) -> SensorNoise:
        """Levels typical of an on-orbit servicer's sensors (module docstring table)."""
        return cls(
            ee_position=1e-3,
            ee_attitude=math.radians(0.1),
            ee_linear_velocity=1e-3,
            ee_angular_velocity=1e-4,
            ee_angular_velocity_bias=1e-6,
            joint_angle=1e-5,
            joint_rate=1e-3,
            joint_rate_bias=0.0,
            encoder_counts=2**18,
            latency=1,
        )

    def scaled(self, factor: float) -> SensorNoise:
        """The same sensors with every noise and bias level times ``factor``.

        Quantisation and latency are unchanged; ``factor = 0`` removes the noise but keeps them.
        """
        if not (math.isfinite(factor) and factor >= 0):
            raise ConfigError(f"noise scale {factor!r}: expected a finite number >= 0")
        noisy = {
            f.name: factor * getattr(self, f.name)
            for f in fields(self)
            if f.name not in ("encoder_counts", "latency")
        }
        return replace(self, **noisy)

    def to_dict(self) -> dict[str, float | int | str]:
        """The levels by name, for run-file metadata."""
        return {"model": "white", **{f.name: getattr(self, f.name) for f in fields(self)}}

    def model(self, robot: FreeFloatingRobot, control_period: float, seed: int = 0) -> SensorModel:
        """The sensor model of one run (:class:`SensorModel`)."""
        return SensorModel(robot, self, control_period, seed)

    def velocity_noise_std(
        self, robot: FreeFloatingRobot, control_period: float, band: float = 1.0
    ) -> np.ndarray:
        """(6+n,) the white velocity noise levels themselves (the bias walks left out)."""
        return np.concatenate(
            [
                np.full(3, self.ee_linear_velocity),
                np.full(3, self.ee_angular_velocity),
                np.full(robot.n, self.joint_rate),
            ]
        )


class SensorModel:
    """Measures the true inverted-chain state at each control sample (module docstring).

    Args:
        robot: the robot (for the joint conventions and count).
        noise: the levels.
        control_period: Δ [s] (for the bias random walks).
        seed: seed of the noise.

    One instance serves one run: :meth:`reset` starts over (same seed, same draws).
    """

    def __init__(
        self, robot: FreeFloatingRobot, noise: SensorNoise, control_period: float, seed: int = 0
    ) -> None:
        """Check ``control_period`` and ``seed`` and start a run (:meth:`reset`)."""
        if not (math.isfinite(control_period) and control_period > 0):
            raise ConfigError(f"control period {control_period!r} s: expected a positive number")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigError(f"sensor seed {seed!r}: expected a whole number >= 0")
        self.robot = robot
        self.noise = noise
        self.control_period = float(control_period)
        self.seed = int(seed)
        self.layout = noise_layout(robot.n)
        #: the run's noise, a row per sample
        self.stream = NoiseStream(self.seed, 15 + 3 * robot.n)
        self.reset()

    def reset(self) -> None:
        """Start a new run: zero biases, empty latency buffer, the stream's first row."""
        n = self.robot.n
        self.stream.reset()
        self._bias_w = np.zeros(3)
        self._bias_dphi = np.zeros(n)
        self._queue: deque[Measurement] = deque(maxlen=self.noise.latency + 1)

    def measure(self, t: float, q: np.ndarray, v: np.ndarray) -> Measurement:
        """The measurement the controller gets at sample time ``t`` [s].

        From the true state ``(q, v)`` (inverted chain): the noisy sample taken ``latency``
        periods earlier.
        """
        sample = self._sample(t, q, v)
        self._queue.append(sample)
        return self._queue[0]

    def _sample(self, t: float, q: np.ndarray, v: np.ndarray) -> Measurement:
        nz, robot = self.noise, self.robot
        # a row per sample, also where a level is zero, so that one level does not change
        # the others' noise
        row, at = self.stream.next(), self.layout
        n_r, n_th = row[at["ee_position"]], row[at["ee_attitude"]]
        n_v, n_w = row[at["ee_linear_velocity"]], row[at["ee_angular_velocity"]]
        n_phi, n_dphi = row[at["joint_angle"]], row[at["joint_rate"]]
        db_w, db_dphi = row[at["ee_angular_velocity_bias"]], row[at["joint_rate_bias"]]

        M = pin.XYZQUATToSE3(q[:7])
        position = M.translation + nz.ee_position * n_r
        rotation = pin.exp3(nz.ee_attitude * n_th) @ M.rotation
        pose = pin.SE3ToXYZQUAT(pin.SE3(rotation, position))
        twist = np.concatenate(
            [
                v[:3] + nz.ee_linear_velocity * n_v,
                v[3:6] + nz.ee_angular_velocity * n_w + self._bias_w,
            ]
        )
        phi = robot.phi_from_inverted(q[7:]) + nz.joint_angle * n_phi
        if nz.encoder_counts:
            quantum = 2.0 * math.pi / nz.encoder_counts
            phi = np.round(phi / quantum) * quantum
        dphi = robot.phi_from_inverted(v[6:]) + nz.joint_rate * n_dphi + self._bias_dphi
        # the biases walk after the sample that used them
        root = math.sqrt(self.control_period)
        self._bias_w = self._bias_w + nz.ee_angular_velocity_bias * root * db_w
        self._bias_dphi = self._bias_dphi + nz.joint_rate_bias * root * db_dphi
        q_m = np.concatenate([pose, robot.phi_to_inverted(phi)])
        v_m = np.concatenate([twist, robot.phi_to_inverted(dphi)])
        return Measurement(t, q_m, v_m)


@functools.lru_cache(maxsize=32)
def _calibrated_noise(
    sensors: Sensors, robot: FreeFloatingRobot, control_period: float, band: float
) -> tuple[np.ndarray, np.ndarray]:
    """End-effector position (3,) and velocity (6+n,) noise of :meth:`Sensors.velocity_noise_std`.

    Cached: one calibration per sensors, robot, rate and band.
    """
    from scipy import signal  # only where a calibration runs

    if not (math.isfinite(band) and 0 < band < 0.5 / control_period):
        raise ConfigError(f"band {band!r} Hz: expected a positive number below Nyquist")
    lo, hi = robot.limits.lower, robot.limits.upper
    phi = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    q, _ = robot.to_inverted(robot.base_configuration(np.r_[0, 0, 0, 0, 0, 0, 1.0], phi))
    v = np.zeros(6 + robot.n)
    model = sensors.model(robot, control_period, 0)
    skip, samples = round(1.0 / control_period), round(16.0 / control_period)
    errors = np.empty((samples, 3 + v.size))
    for k in range(skip + samples):
        m = model.measure(k * control_period, q, v)
        if k >= skip:
            errors[k - skip, :3] = m.q[:3] - q[:3]
            errors[k - skip, 3:] = m.v
    fs = 1.0 / control_period
    f, psd = signal.welch(errors, fs=fs, axis=0, nperseg=min(samples, 2**13))
    in_band = (f > 0) & (f <= band)
    out = np.sqrt(0.5 * fs * psd[in_band].mean(axis=0))
    out.setflags(write=False)
    position, velocity = out[:3], out[3:]
    return position, velocity
