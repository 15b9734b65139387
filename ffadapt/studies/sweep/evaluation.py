"""Evaluating a draw: the evaluator protocol, the default (the real simulation), table rows.

:func:`evaluate_draw` runs in a worker process; it never raises for a run: an exception, an
incomplete run or a non-finite error becomes a *diverged* row with its message.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from ...exceptions import ConfigError, FFAdaptError
from .config import SweepConfig
from .draws import Draw, draw_parameters, make_draw

if TYPE_CHECKING:
    from ...scenarios.scenario import Scenario

RUNS = ("adaptive", "non_adaptive")
#: the simulation metrics recorded for every run (NaN where undefined); an evaluator's other
#: metrics are appended after these
METRIC_COLUMNS = (
    "rms_position_error",  # [m]
    "final_position_error",  # [m]
    "rms_orientation_error",  # [rad]
    "final_orientation_error",  # [rad]
    "final_second_rms_position_error",  # [m]
    "final_target_mass_error",  # [kg] estimate minus truth
    "final_base_mass_error",  # [kg] estimate minus truth
)
#: tracking errors: a run with one of these infinite, or a position error NaN, diverged
ERROR_METRICS = METRIC_COLUMNS[:5]
STATUS_COLUMNS = ("diverged", "stop_reason", "message", "wall_time")
#: ``stop_reason`` of a diverged row that is not a simulation's own category
#: (:data:`ffadapt.analysis.runfile.STOP_REASONS`): the evaluator raised; the run finished with a
#: non-finite tracking error; the worker process evaluating it died; an evaluator's
#: incomplete outcome named no category
SWEEP_STOP_REASONS = ("evaluation_error", "non_finite", "worker_lost", "unspecified")


class Outcome(Protocol):
    """What an evaluator returns (:class:`RunOutcome` or ``ffadapt.scenarios.run`` results)."""

    # read-only members, so that a dataclass with a ``dict`` of metrics satisfies the protocol
    @property
    def metrics(self) -> Mapping[str, float]:
        """The run's metrics by name (at least those of :data:`METRIC_COLUMNS` it defines)."""

    @property
    def complete(self) -> bool:
        """Whether the run reached its end (``False``: it stopped early, diverged)."""

    @property
    def message(self) -> str:
        """Why an incomplete run stopped (may be empty for a complete one)."""

    # optional: the category of an incomplete run (ffadapt.analysis.runfile.STOP_REASONS)
    # stop_reason: str


@dataclass
class RunOutcome:
    """The result of one simulated run, as far as a sweep needs it."""

    metrics: dict[str, float]
    complete: bool = True
    message: str = ""
    stop_reason: str = ""


#: ``evaluate(draw, adapt, config) -> Outcome``; must be picklable (a module-level function)
Evaluator = Callable[[Draw, bool, SweepConfig], Outcome]


@functools.lru_cache(maxsize=4)
def _scenario(name: str) -> Scenario:
    from ...scenarios.catalog import get_scenario

    return get_scenario(name)


def simulate_draw(draw: Draw, adapt: bool, config: SweepConfig) -> RunOutcome:
    """The default evaluator: the real simulation of ``config.scenario`` with the draw.

    Rows are recorded at the scenario's ``record_dt`` (10 ms) in both modes: the metrics
    need no more, and a row every 1 ms sample made the clearance and excitation of each row
    cost four times the simulation.
    """
    from ...scenarios.run import simulate

    sc = _scenario(config.scenario)
    a_true, a_nominal = draw_parameters(draw, sc.a_true, sc.a_nominal)
    res = simulate(
        sc.with_parameters(a_true=a_true, a_nominal=a_nominal),
        adapt=adapt,
        duration=config.duration,
        record_dt=sc.record_dt,
        progress=False,
        backend=config.backend,
    )
    return RunOutcome(dict(res.metrics), bool(res.complete), str(res.message), str(res.stop_reason))


def check_evaluator(evaluate: Evaluator, config: SweepConfig) -> None:
    """Fail before any work if the default evaluator cannot build the scenario."""
    if evaluate is not simulate_draw:
        return
    from ...dynamics.parameters import is_physical

    try:
        sc = _scenario(config.scenario)
    except FFAdaptError as e:
        raise ConfigError(f"sweep.scenario = {config.scenario!r}: {e}") from e
    except (KeyError, ValueError) as e:
        raise ConfigError(f"sweep.scenario = {config.scenario!r}: unknown scenario ({e})") from e
    a_true, _ = draw_parameters(make_draw(config, 0), sc.a_true, sc.a_nominal)
    for b, body in enumerate(("base", "target")):
        if not is_physical(a_true[10 * b : 10 * b + 10]):
            raise ConfigError(f"draw 0: the true {body} parameters are not physical")
    from ...scenarios.run import plan_run

    # the run settings simulate() would refuse in every draw (a duration shorter than a
    # step, more rows than a run may record) fail here, naming the configuration
    try:
        sc.run_settings(duration=config.duration, record_dt=sc.record_dt)
    except ConfigError as e:
        raise ConfigError(f"sweep.duration = {config.duration:g}: {e}") from e
    # a compiled backend that is not built, or cannot run this scenario, fails here
    plan_run(sc, duration=config.duration, record_dt=sc.record_dt, backend=config.backend)


def evaluate_draw(draw: Draw, config: SweepConfig, evaluate: Evaluator) -> list[dict[str, Any]]:
    """Both runs of a draw as table rows (runs in a worker).

    Never raises for a run: an exception, an incomplete run or a non-finite error becomes a
    diverged row.
    """
    return [_run_row(draw, adapt, config, evaluate) for adapt in (True, False)]


def _run_row(draw: Draw, adapt: bool, config: SweepConfig, evaluate: Evaluator) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        out = evaluate(draw, adapt, config)
        metrics = {str(k): float(v) for k, v in out.metrics.items()}
        complete, message = bool(out.complete), str(out.message)
        reason = "" if complete else str(getattr(out, "stop_reason", "") or "unspecified")
    except Exception as e:  # a failed run is data, not a reason to stop the sweep
        metrics, complete, message = {}, False, f"{type(e).__name__}: {e}"
        reason = "evaluation_error"
    wall = time.perf_counter() - t0
    diverged = not complete
    bad = [k for k in ERROR_METRICS if k in metrics and _nonfinite(k, metrics[k])]
    if bad and not diverged:
        diverged, reason = True, "non_finite"
        message = f"non-finite {', '.join(bad)}" + (f"; {message}" if message else "")
    row: dict[str, Any] = {"draw": draw.index, "run": RUNS[0] if adapt else RUNS[1]}
    row.update(draw.columns())
    row.update({k: metrics.get(k, math.nan) for k in METRIC_COLUMNS})
    row.update({k: v for k, v in sorted(metrics.items()) if k not in row})
    row.update(diverged=diverged, stop_reason=reason, message=message, wall_time=wall)
    return row


def _nonfinite(key: str, value: float) -> bool:
    # NaN means "undefined" for most metrics (e.g. no final second in a short run); the
    # whole-run position errors are always defined, so NaN there is a blown-up state
    return math.isinf(value) or (math.isnan(value) and key in ERROR_METRICS[:2])


def failed_rows(draw: Draw, message: str) -> list[dict[str, Any]]:
    """Rows of a draw whose evaluation never returned (its worker died)."""
    rows = []
    for run in RUNS:
        row: dict[str, Any] = {"draw": draw.index, "run": run, **draw.columns()}
        row.update(dict.fromkeys(METRIC_COLUMNS, math.nan))
        row.update(diverged=True, stop_reason="worker_lost", message=message, wall_time=math.nan)
        rows.append(row)
    return rows
