"""From commanded to applied joint torque: saturation, noise and a first-order lag.

A controller returns a torque command ``τ_c`` per control sample. An
:class:`ActuatorModel` makes of it the torque the joints apply:

1. saturation at each joint's effort limit of the URDF times ``effort_scale`` (1 by default;
   a sensitivity study's knob), ``τ_s = clip(τ_c, -e, e)``;
2. white noise per sample, ``τ_n = τ_s + σ_τ N(0, I)`` (seeded, deterministic: one row of
   ``n`` numbers per sample of a :class:`~ffadapt.sim.noise.NoiseStream`, which the compiled
   core reads too), and
3. a first-order lag of time constant ``T``: ``τ̇ = (τ_n - τ) / T``, solved exactly over the
   control period for the held command, ``τ(t_k + s) = τ_n + (τ(t_k) - τ_n) e^{-s/T}`` (the
   plant's RK4 stages evaluate it at their own times; ``T = 0``: no lag, ``τ = τ_n``).

Saturation applies in both simulation modes (in continuous mode at every RK4 stage); noise
and lag describe a sampled actuator and need sampled mode. The applied torque starts at
zero when there is a lag (the robot is at rest before the run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigError
from ..validation import brief, real
from .noise import NoiseStream


@dataclass(frozen=True)
class ActuatorModel:
    """Joint actuators (module docstring).

    Attributes:
        saturate: clip commands at the URDF effort limits (times ``effort_scale``).
        effort_scale: factor on the URDF effort limits (> 0, finite; 1: the URDF's).
        torque_noise: σ_τ of the white noise added per control sample [N m] (>= 0).
        lag: time constant T of the first-order lag [s] (>= 0; 0 for none).
        seed: seed of the noise.
    """

    saturate: bool = True
    torque_noise: float = 0.0
    lag: float = 0.0
    seed: int = 0
    effort_scale: float = 1.0

    def __post_init__(self) -> None:
        """Refuse settings of the wrong type or out of range, naming the setting.

        Raises:
            ConfigError: a setting is not of its type, negative or not finite.
        """
        if not isinstance(self.saturate, (bool, np.bool_)):
            raise ConfigError(f"actuator saturate = {self.saturate!r}: expected true or false")
        object.__setattr__(self, "saturate", bool(self.saturate))
        for name in ("torque_noise", "lag", "effort_scale"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)
            ):
                raise ConfigError(f"actuator {name} = {brief(value)}: expected a number")
            if not (math.isfinite(real(value, f"actuator {name}")) and value >= 0):
                raise ConfigError(f"actuator {name} = {value!r}: expected a finite number >= 0")
            object.__setattr__(self, name, float(value))
        if not self.effort_scale > 0:
            raise ConfigError(f"actuator effort_scale = {self.effort_scale!r}: expected > 0")
        if (
            isinstance(self.seed, (bool, np.bool_))
            or not isinstance(self.seed, (int, np.integer))
            or self.seed < 0
        ):
            raise ConfigError(f"actuator seed = {brief(self.seed)}: expected a whole number >= 0")
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def sampled_only(self) -> bool:
        """Whether the model needs sampled mode (noise or lag)."""
        return self.torque_noise > 0 or self.lag > 0

    def effort_limits(self, urdf_effort: np.ndarray) -> np.ndarray:
        """(n,) the limits the joints saturate at [N m]: the URDF's times ``effort_scale``."""
        return np.asarray(urdf_effort, dtype=float) * self.effort_scale

    def to_dict(self) -> dict[str, float | bool | int]:
        """The settings by name, for run-file metadata (``effort_scale`` where it is not 1)."""
        out: dict[str, float | bool | int] = {
            "saturate": self.saturate,
            "torque_noise": self.torque_noise,
            "lag": self.lag,
            "seed": self.seed,
        }
        if self.effort_scale != 1.0:
            out["effort_scale"] = self.effort_scale
        return out


class Actuators:
    """The state of an :class:`ActuatorModel` over one run.

    Args:
        model: the settings.
        effort: (n,) effort limits of the joints, URDF order [N m] (``inf``: unlimited).

    Attributes:
        saturated_samples: control samples at which at least one command was clipped.
        saturated_per_joint: (n,) control samples at which each joint's command was clipped.
    """

    def __init__(self, model: ActuatorModel, effort: np.ndarray) -> None:
        """Check the effort limits and start a run (:meth:`reset`)."""
        self.model = model
        self.effort = np.asarray(effort, dtype=float)
        if self.effort.ndim != 1 or np.any(~(self.effort > 0)):
            raise ConfigError(f"actuator effort limits {self.effort!r}: expected positive numbers")
        #: the run's noise, a row of n numbers per control sample
        self.stream = NoiseStream(model.seed, self.effort.size)
        self.reset()

    def reset(self) -> None:
        """Start a new run: applied torque zero, counters zero, the stream's first row."""
        n = self.effort.size
        self.stream.reset()
        self.saturated_samples = 0
        self.saturated_per_joint = np.zeros(n, dtype=int)
        self._applied = np.zeros(n)  # τ at the start of the current sample
        self._target = np.zeros(n)  # τ_n of the current sample
        self._t0 = 0.0

    def command(self, t: float, tau: np.ndarray) -> np.ndarray:
        """Take the command of the sample starting at ``t`` [s].

        Returns:
            (n,) ``τ_n`` (saturated, noisy), the torque the lag tends to over the sample [N m].
        """
        if self.model.lag > 0.0:
            self._applied = self.applied(t)  # the lag's state where the last sample left it
        tau = self.count(tau)
        # drawn at every sample, also with zero noise, for a sequence that the level only scales
        noise = self.stream.next()
        self._target = tau + self.model.torque_noise * noise
        self._t0 = t
        if self.model.lag == 0.0:
            self._applied = self._target
        return self._target

    def count(self, tau: np.ndarray) -> np.ndarray:
        """The command clipped at the limits (if saturating) [N m].

        Counts the sample as saturated when it was clipped.
        """
        tau = np.asarray(tau, dtype=float)
        if not self.model.saturate:
            return tau
        clipped = np.abs(tau) > self.effort
        if clipped.any():
            self.saturated_samples += 1
            self.saturated_per_joint += clipped
            tau = np.clip(tau, -self.effort, self.effort)
        return tau

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """The clipped command alone (continuous mode, at every RK4 stage) [N m]."""
        if not self.model.saturate:
            return tau
        return np.clip(tau, -self.effort, self.effort)

    def applied(self, t: float) -> np.ndarray:
        """The applied torque at time ``t`` within the current sample [N m]."""
        if self.model.lag == 0.0:
            return self._target
        decay = math.exp(-(t - self._t0) / self.model.lag)
        return self._target + (self._applied - self._target) * decay
