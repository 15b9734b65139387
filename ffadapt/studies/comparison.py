"""The paper's experiment: the controllers of a scenario compared from the same start.

Adaptive against non-adaptive (and, where a scenario asks for it, the acceleration-based
rival), written as a run directory: ``robot.urdf``, one run file per controller in
``adaptive/``, ``non_adaptive/``, ..., ``summary.json`` and Figs. 4-6.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.plots import figure_names, write_figures
from ..analysis.runfile import RUN_FILE_NAME, json_default, save_run
from ..exceptions import ConfigError, Interrupted, SimulationDiverged
from ..outputs import check_layout, write_atomic
from ..scenarios.run import plan_run
from ..scenarios.scenario import Scenario
from ..sim.recording import SimulationResult
from ..validation import finite_or_null

#: the settings a comparison passes to each run (:func:`ffadapt.scenarios.plan_run`)
RUN_OPTIONS = ("duration", "dt", "mode", "control_rate", "record_dt", "check_limits", "backend")


def prepare_output(out: str | Path, force: bool) -> Path:
    """Create ``out`` and check that it is writable; returns it.

    An existing non-empty directory is refused unless ``force``.

    Raises:
        ConfigError: naming the path.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"output path {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ConfigError(
            f"output directory {out} exists and is not empty (use --force to overwrite)"
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"output directory {out} cannot be written: {e.strerror or e}") from e
    return out


def run_comparison(
    scenario: Scenario,
    out: str | Path,
    *,
    adapt: str = "both",
    fmt: str = "png",
    force: bool = False,
    progress: bool = False,
    log: Callable[[str], None] | None = None,
    **settings: Any,
) -> dict[str, SimulationResult]:
    """Simulate the scenario's controllers and write the run directory.

    Args:
        scenario: the scenario.
        out: output directory (created; an existing non-empty one needs ``force``).
        adapt: ``"both"`` (every run of ``scenario.runs``), ``"on"`` (the adaptive run
            only) or ``"off"`` (the non-adaptive one only).
        fmt: figure format (png, pdf, svg).
        force: write into an existing non-empty ``out``.
        progress: show a progress bar per run (on stderr).
        log: ``log(line)`` for progress lines and warnings, or None.
        settings: passed to :func:`ffadapt.scenarios.plan_run` (duration, dt, mode,
            control_rate, record_dt, check_limits, backend).

    Everything simulated is written even if a run diverges; then
    :class:`~ffadapt.exceptions.SimulationDiverged` is raised after writing.
    """
    if adapt not in ("both", "on", "off"):
        raise ConfigError(f"adapt must be both, on or off, got {adapt!r}")
    user_metadata = dict(settings.pop("extra_metadata", None) or {})
    if fmt not in ("png", "pdf", "svg"):
        raise ConfigError(f"figure format must be png, pdf or svg, got {fmt!r}")
    unknown = sorted(set(settings) - set(RUN_OPTIONS))
    if unknown:
        raise ConfigError(f"run_comparison: unknown setting(s) {unknown}; known: {RUN_OPTIONS}")
    run_settings = scenario.run_settings(
        **{k: settings[k] for k in RUN_OPTIONS if k in settings and k != "backend"}
    )
    labels = [
        k
        for k in scenario.runs
        if adapt == "both"
        or (adapt == "on" and k == "adaptive")
        or (adapt == "off" and k == "non_adaptive")
    ]
    if not labels:
        raise ConfigError(f"--adapt {adapt}: scenario {scenario.name!r} has no such run")
    # every run planned (settings, controller, sensing, backend checked) before anything is
    # written
    plans = {
        label: plan_run(
            scenario,
            controller=scenario.make_controller(label, run_settings.control_rate),
            **settings,
        )
        for label in labels
    }
    out = prepare_output(out, force)
    check_layout(
        out,
        files=["robot.urdf", "summary.json", *figure_names(fmt),
               *(f"{label}/{RUN_FILE_NAME}" for label in labels)],
        dirs=labels,
    )  # fmt: skip
    write_atomic(out / "robot.urdf", scenario.true_urdf_xml())
    results: dict[str, SimulationResult] = {}
    t0 = time.perf_counter()
    for label in labels:
        if log:
            log(f"simulating {label} ...")
        extra = {**user_metadata, "run": label}
        res = plans[label].run(progress=progress, extra_metadata=extra)
        (out / label).mkdir(exist_ok=True)
        save_run(out / label / RUN_FILE_NAME, res.run)
        results[label] = res
        if res.stop_reason == "interrupted":  # keep it, write what there is, run no more
            break
        if log:
            m = res.metrics
            err = 1e3 * m.get("final_second_rms_position_error", np.nan)
            log(
                f"  {label}: final-second RMS position error {err:.3f} mm, "
                f"{res.steps} steps in {res.wall_time:.1f} s"
                + ("" if res.complete else f" -- STOPPED: {res.message}")
            )
            overlap = overlap_warning(label, res.metadata.get("min_clearance"), res.run.clearance)
            if overlap:
                log(overlap)
    summary = {
        "scenario": scenario.name,
        "settings": {
            k: v
            for k, v in results[labels[0]].metadata.items()
            if k
            in (
                "dt",
                "mode",
                "control_rate",
                "duration",
                "record_dt",
                "gains",
                "reading",
                "dls_damping",
                "backend",
            )
        },
        "runs": {
            label: {
                "complete": r.complete,
                "message": r.message,
                "stop_reason": r.stop_reason,
                "steps": r.steps,
                "wall_time": r.wall_time,
                **r.metrics,
                **_clearance_summary(r.metadata.get("min_clearance")),
                "saturated_samples": r.saturated_samples,
                "final_scaled_parameter_errors": _scaled_errors(r),
            }
            for label, r in results.items()
        },
        "total_wall_time": time.perf_counter() - t0,
    }
    if {"adaptive", "non_adaptive"} <= results.keys():
        a = results["adaptive"].metrics.get("final_second_rms_position_error", np.nan)
        b = results["non_adaptive"].metrics.get("final_second_rms_position_error", np.nan)
        summary["improvement_final_second_rms_position"] = float(b / a) if a > 0 else None
    text = json.dumps(finite_or_null(summary), indent=2, default=json_default, allow_nan=False)
    write_atomic(out / "summary.json", text)
    write_figures({k: r.run for k, r in results.items() if r.run.num_samples > 1}, out, fmt=fmt)
    interrupted = [k for k, r in results.items() if r.stop_reason == "interrupted"]
    if interrupted:
        label = interrupted[0]
        kept = ", ".join(
            f"{out / k / RUN_FILE_NAME}" + ("" if r.complete else " (incomplete)")
            for k, r in results.items()
        )
        raise Interrupted(f"{results[label].message}; kept {kept}, summary.json and figures")
    failed = [(k, r) for k, r in results.items() if not r.complete]
    if failed:
        label, r = failed[0]
        raise SimulationDiverged(
            f"{label} run stopped early: {r.message}; "
            f"what was simulated is kept in {out / label / RUN_FILE_NAME}",
            float(r.run.t[-1]) if r.run.num_samples else 0.0,
            r,
        )
    return results


def overlap_warning(label: str, closest: Any, clearance: np.ndarray) -> str:
    """One log line when a run's bodies interpenetrate (clearance < 0), else "".

    It names the pair and time of the deepest overlap and the share of rows that overlap.
    ``closest`` is the run metadata's ``min_clearance``, ``clearance`` the run file's (N,) key.
    """
    if not closest or closest.get("distance_m") is None or closest["distance_m"] >= 0.0:
        return ""
    a, b = closest["pair"]
    share = 100.0 * float(np.mean(clearance < 0.0))
    return (
        f"  warning: {label}: bodies interpenetrate (contact is not modelled): {a} and {b} "
        f"by {1e3 * -closest['distance_m']:.1f} mm at t = {closest['t']:.2f} s; "
        f"overlap in {share:.0f} % of the rows"
    )


def _scaled_errors(r: SimulationResult) -> dict[str, float] | None:
    """Per parameter, the final estimate's error in units of its scale.

    See :func:`ffadapt.analysis.excitation.scaled_parameter_errors`; None without estimates.
    """
    from ..analysis.excitation import scaled_parameter_errors

    run = r.run
    if not run.num_samples or not np.all(np.isfinite(run.a_hat[-1])):
        return None
    errors = scaled_parameter_errors(run.a_hat[-1], run.a_true)
    return {str(name): float(e) for name, e in zip(run.param_names, errors)}


def _clearance_summary(closest: Any) -> dict[str, Any]:
    """The summary.json fields of a run's closest approach.

    ``min_clearance_m`` [m] (negative: the deepest overlap), its pair of links and time [s];
    null when undefined.
    """
    closest = closest or {}
    return {
        "min_clearance_m": closest.get("distance_m"),
        "min_clearance_pair": closest.get("pair"),
        "min_clearance_t": closest.get("t"),
    }
