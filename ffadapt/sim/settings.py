"""The settings of a run, checked before anything is simulated.

Step, mode, control rate, duration, row spacing and the number of recorded rows.

The same checks serve both backends (:mod:`ffadapt.scenarios.run`, :mod:`ffadapt.sim.compiled`) and
:func:`ffadapt.studies.comparison.run_comparison`, which runs them before it writes anything.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..validation import brief, real

MODES = ("continuous", "sampled")


#: the most rows a run records (its arrays are allocated up front: about 0.9 kB a row for
#: seven joints, so ~1.8 GB here)
MAX_RECORDED_ROWS = 2_000_000


#: the most integration steps a run takes, and the most steps between two control samples or
#: two recorded rows (a run of 1e12 steps would take weeks; ratios beyond this are typing
#: errors such as --dt 1e-310, and overflow the integer counts)
MAX_STEPS = 10**12


def _count(ratio: float, what: str) -> int:
    """``round(ratio)`` for a count of steps or rows.

    Refused when it is not finite or above :data:`MAX_STEPS`.
    """
    if not (math.isfinite(ratio) and ratio <= MAX_STEPS):
        raise ConfigError(f"{what} is {ratio:.3g} steps; at most {MAX_STEPS:.0e}")
    return round(ratio)


def check_recording(duration: float, dt: float, row_spacing: float) -> int:
    """The number of rows a run of ``duration`` seconds records every ``row_spacing`` seconds.

    Counted as the simulators count them: ``round(duration / dt)`` steps, a row every
    ``round(row_spacing / dt)`` of them (the first at the start). Refused with a
    :class:`ConfigError` above :data:`MAX_RECORDED_ROWS` (before anything is allocated or
    written), and below two rows (the start only).
    """
    steps = _count(duration / dt, f"duration {duration:g} s with dt = {dt:g} s")
    per_row = max(1, _count(row_spacing / dt, f"a row every {row_spacing:g} s with dt = {dt:g} s"))
    rows = steps // per_row + 1
    if rows > MAX_RECORDED_ROWS:
        raise ConfigError(
            f"duration {duration:g} s with a row every {row_spacing:g} s would record {rows:.3g} "
            f"rows; at most {MAX_RECORDED_ROWS:.3g}: shorten the run or record less often"
        )
    if rows < 2:  # the start only: nothing to plot or measure
        raise ConfigError(
            f"duration {duration:g} s with a row every {row_spacing:g} s records the start "
            f"only; run at least {row_spacing:g} s or record more often"
        )
    return rows


def check_settings(
    dt: float, mode: str, control_rate: float | None, duration: float | None = None
) -> int:
    """Validate step, mode, control rate and duration; returns the steps per control period.

    Raises:
        ConfigError: naming the bad setting.
    """
    if not isinstance(mode, str) or mode not in MODES:
        raise ConfigError(f"mode {brief(mode)} is not one of {MODES}")
    dt = real(dt, "dt")
    duration = None if duration is None else real(duration, "duration")
    control_rate = None if control_rate is None else real(control_rate, "control_rate")
    if not (np.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt must be a positive number of seconds, got {dt}")
    if duration is not None:
        if not (np.isfinite(duration) and duration > 0):
            raise ConfigError(f"duration must be a positive number of seconds, got {duration}")
        if _count(duration / dt, f"duration {duration:g} s with dt = {dt:g} s") < 1:
            raise ConfigError(f"duration {duration:g} s is shorter than one step dt = {dt:g} s")
    if mode == "continuous":
        return 1
    if control_rate is None or not (np.isfinite(control_rate) and control_rate > 0):
        raise ConfigError(f"sampled mode needs a positive control rate [Hz], got {control_rate}")
    ratio = 1.0 / (control_rate * dt)
    _count(ratio, f"the control period 1/{control_rate:g} Hz with dt = {dt:g} s")
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
        raise ConfigError(
            f"control period 1/{control_rate:g} Hz = {1 / control_rate:g} s is not a whole "
            f"number of steps dt = {dt:g} s"
        )
    if duration is not None and round(duration / dt) < round(ratio):  # the steps the run takes
        raise ConfigError(
            f"duration {duration:g} s is shorter than one control period "
            f"1/{control_rate:g} Hz = {1 / control_rate:g} s"
        )
    return round(ratio)


def record_every(record_dt: float | None, base: float) -> int:
    """Control steps per recorded row for a row spacing ``record_dt`` [s] (None: every one).

    ``base`` is the control period [s]; :class:`ConfigError` unless ``record_dt`` is a whole
    multiple of it.
    """
    if record_dt is None:
        return 1
    record_dt = real(record_dt, "record_dt")
    if not (math.isfinite(record_dt) and record_dt > 0):
        raise ConfigError(f"record_dt = {record_dt:g} s must be a positive number")
    r = record_dt / base
    _count(r, f"record_dt = {record_dt:g} s with a control period of {base:g} s")
    if abs(r - round(r)) > 1e-6 * max(1.0, r) or round(r) < 1:
        raise ConfigError(f"record_dt = {record_dt:g} s is not a multiple of {base:g} s")
    return round(r)


def row_spacing(
    scenario: Any, dt: float, mode: str, control_rate: float | None, record_dt: float | None
) -> float | None:
    """The ``record_dt`` a run uses [s].

    As given; else in continuous mode the scenario's, as a whole number of steps (at least
    one); else None (a row every control sample).
    """
    if record_dt is None and mode == "continuous" and scenario.record_dt is not None:
        record_dt = dt * max(1, _count(scenario.record_dt / dt, f"record_dt with dt = {dt:g} s"))
    return record_dt


def resolve_settings(
    scenario: Any,
    duration: float | None = None,
    dt: float | None = None,
    mode: str | None = None,
    control_rate: float | None = None,
) -> tuple[float, float, str, float | None]:
    """``(duration, dt, mode, control_rate)`` with the scenario's defaults filled in.

    Sampled mode defaults to 1 kHz; the settings are validated by :func:`check_settings`.
    """
    mode = scenario.mode if mode is None else mode
    dt = scenario.dt if dt is None else dt
    duration = scenario.duration if duration is None else duration
    control_rate = scenario.control_rate if control_rate is None else control_rate
    if not isinstance(mode, str) or mode not in MODES:
        raise ConfigError(f"mode {brief(mode)} is not one of {MODES}")
    if mode == "continuous":
        control_rate = None
    elif control_rate is None:
        control_rate = 1000.0
    check_settings(dt, mode, control_rate, duration)
    return duration, dt, mode, control_rate
