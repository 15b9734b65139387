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

from .. import interrupts
from ..analysis.plots import figure_names, write_figures
from ..analysis.runfile import RUN_FILE_NAME, json_default, save_run
from ..exceptions import ConfigError, FFAdaptError, Interrupted, OutputError, SimulationDiverged
from ..outputs import (
    REPLACED_PREFIX,
    STAGING_PREFIX,
    StagedDirectory,
    check_layout,
    check_writable,
    make_dirs,
    write_atomic,
)
from ..scenarios.run import StartedRun, plan_run
from ..scenarios.scenario import RUN_LABELS, Scenario
from ..sim.recording import SimulationResult
from ..validation import brief, check_flag, check_path, check_type, finite_or_null

#: the settings a comparison passes to each run (:func:`ffadapt.scenarios.plan_run`)
RUN_OPTIONS = ("duration", "dt", "mode", "control_rate", "record_dt", "check_limits", "backend")
#: the figure formats
FORMATS = ("png", "pdf", "svg")


def prepare_output(out: str | Path, force: bool) -> Path:
    """Create ``out`` and check that it is writable; returns it.

    An existing non-empty directory is refused unless ``force``.

    Raises:
        ConfigError: naming the path (:class:`~ffadapt.exceptions.OutputError` where it
            cannot be written).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"output path {out} exists and is not a directory")
    if out.is_dir() and _has_entries(out) and not force:
        raise ConfigError(
            f"output directory {out} exists and is not empty (use --force to overwrite)"
        )
    make_dirs(out)
    check_writable(out)
    return out


def _has_entries(out: Path) -> bool:
    """Whether ``out`` holds anything but what a killed ffadapt process left behind."""
    return any(not p.name.startswith((STAGING_PREFIX, REPLACED_PREFIX)) for p in out.iterdir())


def output_names(labels: Any = RUN_LABELS) -> list[str]:
    """Every name a comparison writes in its run directory, in any figure format.

    ``robot.urdf``, ``summary.json``, the figures and ``<label>/trajectory.npz`` for each
    run label: the outputs an earlier comparison may have left, which a new one replaces.
    """
    return ["robot.urdf", "summary.json",
            *(name for fmt in FORMATS for name in figure_names(fmt)),
            *(f"{label}/{RUN_FILE_NAME}" for label in labels)]  # fmt: skip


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

    The run directory is consistent at every moment (:class:`ffadapt.outputs.StagedDirectory`):
    a new or empty one is written in place; one that holds an earlier comparison keeps it
    untouched until every new output is written, then gets them all at once (the earlier
    outputs go, names that are not a comparison's stay). SIGINT and SIGTERM are held back
    except while a run's loop integrates (:mod:`ffadapt.interrupts`): a run they stop keeps
    its rows, and everything simulated is written before :class:`Interrupted` says what was
    kept. Everything simulated is written even if a run diverges; then
    :class:`~ffadapt.exceptions.SimulationDiverged` is raised after writing.

    Raises:
        ConfigError: a bad argument or setting, an output refused before anything runs.
        OutputError: an output cannot be written (a full disk, a file-size limit); the
            message says what was kept (a directory written in place) or that the earlier
            outputs are untouched (a staged one).
        Interrupted: SIGINT or SIGTERM came; the message lists what was kept.
        SimulationDiverged: a run stopped early (after everything was written).
    """
    check_type(scenario, Scenario, "scenario")
    check_path(out, "out")
    if not isinstance(adapt, str) or adapt not in ("both", "on", "off"):
        raise ConfigError(f"adapt must be both, on or off, got {adapt!r}")
    extra = settings.pop("extra_metadata", None)
    if extra is not None and not isinstance(extra, dict):
        raise ConfigError(f"extra_metadata: expected a dict or None, got {brief(extra)}")
    user_metadata = dict(extra or {})
    if not isinstance(fmt, str) or fmt not in FORMATS:
        raise ConfigError(f"figure format must be png, pdf or svg, got {fmt!r}")
    check_flag(force, "force")
    check_flag(progress, "progress")
    if log is not None and not callable(log):
        raise ConfigError(f"log: expected a function of one line or None, got {brief(log)}")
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
    with interrupts.deferred():  # a signal from here on: what was simulated is written first
        out = prepare_output(out, force)
        check_layout(
            out,
            files=["robot.urdf", "summary.json", *figure_names(fmt),
                   *(f"{label}/{RUN_FILE_NAME}" for label in labels)],
            dirs=labels,
        )  # fmt: skip
        directory = StagedDirectory(out, output_names())
        directory.open()
        written = _Written(out, directory.staged)
        try:
            results = _run_and_write(
                scenario, plans, labels, directory.target, written, fmt, progress, log,
                user_metadata,
            )  # fmt: skip
            if results:
                directory.commit()
            else:  # nothing simulated: an earlier comparison stays as it was
                directory.discard()
        except FFAdaptError as e:  # a write failed: say what is there now
            staging = str(directory.target)
            directory.discard()
            what = str(e).replace(staging, str(out))  # the name it was to have
            raise OutputError(out, f"{what}; {written.after_failure()}") from e
        finally:
            directory.close()
    signals = interrupts.take()
    interrupted = [k for k, r in results.items() if r.stop_reason == "interrupted"]
    if interrupted or signals:
        if interrupted:
            what = results[interrupted[0]].message
        elif results:
            last = list(results)[-1]
            what = f"interrupted ({interrupts.describe(signals)}) after the {last} run"
        else:
            what = f"interrupted ({interrupts.describe(signals)}) before any run was simulated"
        not_run = [label for label in labels if label not in results]
        tail = f"; not run: {', '.join(not_run)}" if not_run else ""
        raise Interrupted(f"{what}; {written.kept(results)}{tail}")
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


class _Written:
    """The outputs a comparison has written, by their final names, for its messages."""

    def __init__(self, out: Path, staged: bool) -> None:
        self.out, self.staged = out, staged
        self.names: list[str] = []

    def add(self, name: str) -> None:
        self.names.append(name)

    def kept(self, results: dict[str, SimulationResult]) -> str:
        """``"kept OUT/robot.urdf, OUT/adaptive/trajectory.npz (incomplete), ..."``."""
        if not results:
            return "nothing was kept" + ("" if self.staged else f" but {self.out / 'robot.urdf'}")
        parts = []
        for name in self.names:
            label = name.split("/")[0]
            incomplete = label in results and not results[label].complete
            parts.append(f"{self.out / name}" + (" (incomplete)" if incomplete else ""))
        return "kept " + ", ".join(parts)

    def after_failure(self) -> str:
        if self.staged:
            return f"{self.out} is as it was (the new outputs are not kept)"
        if not self.names:
            return "nothing was written"
        return "kept " + ", ".join(str(self.out / name) for name in self.names)


def _run_and_write(
    scenario: Scenario,
    plans: dict[str, Any],
    labels: list[str],
    target: Path,
    written: _Written,
    fmt: str,
    progress: bool,
    log: Callable[[str], None] | None,
    user_metadata: dict[str, Any],
) -> dict[str, SimulationResult]:
    """Run the planned runs one after the other into ``target``, then the summary and figures.

    Stops before the next run once a signal came (:func:`ffadapt.interrupts.pending`) or a
    run was interrupted. Returns the results by label (the runs that were made).
    """
    write_atomic(target / "robot.urdf", scenario.true_urdf_xml())
    written.add("robot.urdf")
    results: dict[str, SimulationResult] = {}
    t0 = time.perf_counter()
    started: dict[str, StartedRun] = {}
    try:
        for i, label in enumerate(labels):
            if interrupts.pending():
                break
            after = labels[i + 1] if i + 1 < len(labels) else None
            if after is not None and _cores() > 1 and plans[after].concurrent:
                # the next run's loop goes on in the core beside this one's
                started[after] = plans[after].start(progress=progress)
            if log:
                beside = f" ({after} beside it)" if after in started else ""
                done = " (started beside the run before)" if label in started else ""
                log(f"simulating {label}{beside}{done} ...")
            extra = {**user_metadata, "run": label}
            try:
                res = plans[label].run(
                    progress=progress, extra_metadata=extra, started=started.get(label)
                )
            except KeyboardInterrupt:  # in the instant before or after the loop: run lost
                break
            if not _write_run(res, label, target, written, results, log):
                break
    finally:  # a run started beside the last one made: stopped, not kept (it was not run)
        for run in started.values():
            run.stop()
    if not results:
        return results
    first = next(iter(results.values()))
    summary = {
        "scenario": scenario.name,
        "settings": {
            k: v
            for k, v in first.metadata.items()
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
    write_atomic(target / "summary.json", text)
    written.add("summary.json")
    drawn = {k: r.run for k, r in results.items() if r.run.num_samples > 1}
    for path in write_figures(drawn, target, fmt=fmt):
        written.add(path.name)
    return results


def _write_run(
    res: SimulationResult,
    label: str,
    target: Path,
    written: _Written,
    results: dict[str, SimulationResult],
    log: Callable[[str], None] | None,
) -> bool:
    """Write one run's file and log its line; whether the comparison goes on (not interrupted)."""
    make_dirs(target / label)
    save_run(target / label / RUN_FILE_NAME, res.run)
    written.add(f"{label}/{RUN_FILE_NAME}")
    results[label] = res
    if res.stop_reason == "interrupted":  # keep it, write what there is, run no more
        return False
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
    return True


def _cores() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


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
