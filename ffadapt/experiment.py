"""The paper's experiment: adaptive against non-adaptive from the same start, written as a
run directory (``robot.urdf``, ``adaptive/`` and ``non_adaptive/`` run files,
``summary.json`` and Figs. 4-6)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import ConfigError, SimulationDiverged
from .plots import write_figures
from .runfile import RUN_FILE_NAME, json_default, save_run
from .scenarios import Scenario
from .simulation import SimulationResult, resolve_settings, simulate

#: run labels and whether the controller adapts
RUNS = {"adaptive": True, "non_adaptive": False}


def prepare_output(out: str | Path, force: bool) -> Path:
    """Create ``out`` (refusing an existing non-empty one unless ``force``) and check that
    it is writable; returns it. Raises :class:`ConfigError` naming the path."""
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
    log: Any = None,
    **settings: Any,
) -> dict[str, SimulationResult]:
    """Simulate the scenario with and/or without adaptation and write the run directory.

    Args:
        scenario: the scenario.
        out: output directory (created; an existing non-empty one needs ``force``).
        adapt: ``"both"``, ``"on"`` or ``"off"``.
        fmt: figure format (png, pdf, svg).
        settings: passed to :func:`ffadapt.simulation.simulate` (duration, dt, mode, ...).

    Everything simulated is written even if a run diverges; then
    :class:`~ffadapt.exceptions.SimulationDiverged` is raised after writing.
    """
    if adapt not in ("both", "on", "off"):
        raise ConfigError(f"adapt must be both, on or off, got {adapt!r}")
    if fmt not in ("png", "pdf", "svg"):
        raise ConfigError(f"figure format must be png, pdf or svg, got {fmt!r}")
    resolve_settings(
        scenario, **{k: settings.get(k) for k in ("duration", "dt", "mode", "control_rate")}
    )
    out = prepare_output(out, force)
    labels = [k for k, on in RUNS.items() if adapt == "both" or (adapt == "on") == on]
    (out / "robot.urdf").write_text(scenario.true_urdf_xml(), encoding="utf-8")
    results: dict[str, SimulationResult] = {}
    t0 = time.perf_counter()
    for label in labels:
        if log:
            log(f"simulating {label} ...")
        res = simulate(scenario, adapt=RUNS[label], progress=progress, **settings)
        (out / label).mkdir(exist_ok=True)
        save_run(out / label / RUN_FILE_NAME, res.run)
        results[label] = res
        if log:
            m = res.metrics
            err = 1e3 * m.get("final_second_rms_position_error", np.nan)
            log(
                f"  {label}: final-second RMS position error {err:.3f} mm, "
                f"{res.steps} steps in {res.wall_time:.1f} s"
                + ("" if res.complete else f" -- STOPPED: {res.message}")
            )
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
            }
            for label, r in results.items()
        },
        "total_wall_time": time.perf_counter() - t0,
    }
    if {"adaptive", "non_adaptive"} <= results.keys():
        a = results["adaptive"].metrics.get("final_second_rms_position_error", np.nan)
        b = results["non_adaptive"].metrics.get("final_second_rms_position_error", np.nan)
        summary["improvement_final_second_rms_position"] = float(b / a) if a > 0 else None
    text = json.dumps(_finite_or_null(summary), indent=2, default=json_default, allow_nan=False)
    (out / "summary.json").write_text(text, encoding="utf-8")
    write_figures({k: r.run for k, r in results.items() if r.run.num_samples > 1}, out, fmt=fmt)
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


def _finite_or_null(x: Any) -> Any:
    """NaN and ±inf (undefined figures) as JSON null, so that any JSON reader takes the file."""
    if isinstance(x, dict):
        return {k: _finite_or_null(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_or_null(v) for v in x]
    if isinstance(x, (float, np.floating)) and not np.isfinite(x):
        return None
    return x
