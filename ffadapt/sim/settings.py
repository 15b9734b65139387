"""A run's settings, resolved and checked once: :class:`RunSettings`.

Step, mode, control rate, duration, row spacing and the counts that follow from them (steps
per control period, control periods per row, steps, rows). A :class:`RunSettings` is checked
when it is made and is immutable: both closed loops (:class:`ffadapt.sim.loop.Simulator`,
:class:`ffadapt.sim.compiled.CompiledSimulator`) read it and check nothing again. A
scenario's defaults are filled in by :meth:`ffadapt.scenarios.Scenario.run_settings`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ConfigError
from ..validation import brief, real

MODES = ("continuous", "sampled")

#: the control rate of sampled mode when none is given [Hz]
DEFAULT_CONTROL_RATE = 1000.0

#: the most rows a run records (its arrays are allocated up front: about 0.9 kB a row for
#: seven joints, so ~1.8 GB here)
MAX_RECORDED_ROWS = 2_000_000

#: the most integration steps a run takes, and the most steps between two control samples or
#: two recorded rows (a run of 1e12 steps would take weeks; ratios beyond this are typing
#: errors such as --dt 1e-310, and overflow the integer counts)
MAX_STEPS = 10**12


def _count(ratio: float, what: str) -> int:
    """``round(ratio)`` for a count of steps or rows; refused when not finite or above MAX_STEPS."""
    if not (math.isfinite(ratio) and ratio <= MAX_STEPS):
        raise ConfigError(f"{what} is {ratio:.3g} steps; at most {MAX_STEPS:.0e}")
    return round(ratio)


def _positive(x: object, name: str) -> float:
    value = real(x, name)
    if not (np.isfinite(value) and value > 0):
        raise ConfigError(f"{name} must be a positive number of seconds, got {value}")
    return value


@dataclass(frozen=True)
class RunSettings:
    """The settings of one closed-loop run, checked when made.

    Args:
        dt: integration step [s].
        duration: simulated time [s]; the run takes ``round(duration / dt)`` steps.
        mode: ``"continuous"`` (the controller inside RK4) or ``"sampled"`` (zero-order hold).
        control_rate: the controller's rate in sampled mode [Hz] (default
            :data:`DEFAULT_CONTROL_RATE`); its period must be a whole number of steps. Refused
            in continuous mode, where the controller runs at every RK4 stage.
        record_dt: spacing of the recorded rows [s], a whole number of control periods (of
            steps in continuous mode); None: a row every control period.
        check_limits: stop when a joint leaves its position limits.

    Attributes:
        substeps: integration steps per control period (1 in continuous mode).
        record_every: control periods per recorded row.
        steps: integration steps of the whole run.
        rows: rows the run records when it completes (the first at the start).

    Raises:
        ConfigError: naming the setting that is wrong.
    """

    dt: float
    duration: float
    mode: str = "continuous"
    control_rate: float | None = None
    record_dt: float | None = None
    check_limits: bool = True
    substeps: int = field(init=False)
    record_every: int = field(init=False)
    steps: int = field(init=False)
    rows: int = field(init=False)

    def __post_init__(self) -> None:
        """Check every setting and derive the counts."""
        if not isinstance(self.mode, str) or self.mode not in MODES:
            raise ConfigError(f"mode {brief(self.mode)} is not one of {MODES}")
        if not isinstance(self.check_limits, (bool, np.bool_)):
            raise ConfigError(
                f"check_limits: expected True or False, got {brief(self.check_limits)}"
            )
        steps = self.count_steps(self.duration, self.dt)
        dt, duration = float(self.dt), float(self.duration)
        rate = None if self.control_rate is None else real(self.control_rate, "control_rate")
        if self.mode == "continuous":
            if rate is not None:
                raise ConfigError(
                    f"control_rate {rate:g} Hz applies to sampled mode; in continuous mode the "
                    "controller runs at every RK4 stage"
                )
            substeps = 1
        else:
            rate = DEFAULT_CONTROL_RATE if rate is None else rate
            substeps = self._substeps(dt, rate, duration, steps)
        period = dt * substeps
        record_every = self._record_every(self.record_dt, period)
        per_row = substeps * record_every
        rows = steps // per_row + 1
        if rows > MAX_RECORDED_ROWS:
            raise ConfigError(
                f"duration {duration:g} s with a row every {period * record_every:g} s would "
                f"record {rows:.3g} rows; at most {MAX_RECORDED_ROWS:.3g}: shorten the run or "
                "record less often"
            )
        if rows < 2:  # the start only: nothing to plot or measure
            raise ConfigError(
                f"duration {duration:g} s with a row every {period * record_every:g} s records "
                f"the start only; run at least {period * record_every:g} s or record more often"
            )
        for name, value in (
            ("dt", dt),
            ("duration", duration),
            ("control_rate", rate),
            ("check_limits", bool(self.check_limits)),
            ("substeps", substeps),
            ("record_every", record_every),
            ("steps", steps),
            ("rows", rows),
        ):
            object.__setattr__(self, name, value)
        if self.record_dt is not None:
            object.__setattr__(self, "record_dt", float(self.record_dt))

    @staticmethod
    def count_steps(duration: float, dt: float) -> int:
        """``round(duration / dt)``, the steps of a run, once both are checked.

        Raises:
            ConfigError: ``dt`` or ``duration`` is not a positive number, their ratio is not
                a count of steps, or the run is shorter than one step.
        """
        dt = _positive(dt, "dt")
        duration = real(duration, "duration")
        if not (np.isfinite(duration) and duration > 0):
            raise ConfigError(f"duration must be a positive number of seconds, got {duration}")
        steps = _count(duration / dt, f"duration {duration:g} s with dt = {dt:g} s")
        if steps < 1:
            raise ConfigError(f"duration {duration:g} s is shorter than one step dt = {dt:g} s")
        return steps

    @staticmethod
    def _substeps(dt: float, rate: float, duration: float, steps: int) -> int:
        """Steps per control period of a sampled run (a whole number, at least one)."""
        if not (np.isfinite(rate) and rate > 0):
            raise ConfigError(f"sampled mode needs a positive control rate [Hz], got {rate}")
        ratio = 1.0 / (rate * dt)
        _count(ratio, f"the control period 1/{rate:g} Hz with dt = {dt:g} s")
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
            raise ConfigError(
                f"control period 1/{rate:g} Hz = {1 / rate:g} s is not a whole number of steps "
                f"dt = {dt:g} s"
            )
        if steps < round(ratio):
            raise ConfigError(
                f"duration {duration:g} s is shorter than one control period 1/{rate:g} Hz = "
                f"{1 / rate:g} s"
            )
        return round(ratio)

    @staticmethod
    def _record_every(record_dt: float | None, period: float) -> int:
        """Control periods per row for a row spacing ``record_dt`` [s] (None: every one)."""
        if record_dt is None:
            return 1
        record_dt = real(record_dt, "record_dt")
        if not (math.isfinite(record_dt) and record_dt > 0):
            raise ConfigError(f"record_dt = {record_dt:g} s must be a positive number")
        r = record_dt / period
        _count(r, f"record_dt = {record_dt:g} s with a control period of {period:g} s")
        if abs(r - round(r)) > 1e-6 * max(1.0, r) or round(r) < 1:
            raise ConfigError(f"record_dt = {record_dt:g} s is not a multiple of {period:g} s")
        return round(r)

    @property
    def control_period(self) -> float:
        """The controller's period [s]: ``substeps * dt`` (``dt`` in continuous mode)."""
        return self.substeps * self.dt

    @property
    def control_steps(self) -> int:
        """Control periods of the whole run."""
        return self.steps // self.substeps

    def to_dict(self) -> dict[str, object]:
        """The settings as run metadata records them."""
        return {
            "dt": self.dt,
            "mode": self.mode,
            "control_rate": self.control_rate,
            "record_dt": self.record_dt,
            "duration": self.duration,
        }
