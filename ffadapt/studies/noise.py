"""Studies across many runs: how the controllers fare as the sensors get noisier.

:func:`noise_study` runs the ``paper-noisy`` scenario (three controllers: the paper's
adaptive one, the acceleration-based rival, the non-adaptive baseline) with every sensor
noise and bias level multiplied by each scale (quantisation and latency stay), for a few
noise seeds each, and tabulates per controller and scale the final-second RMS position
error and the final weighted parameter error (:mod:`ffadapt.analysis.excitation`). A diverged run
counts as an infinite error (never dropped). :func:`plot_noise_study` draws both against the
scale; ``scripts/noise_study.py`` writes the table and the figure.
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..outputs import write_atomic
from ..validation import finite_or_null

#: noise scales of the study (× :meth:`ffadapt.sim.sensors.SensorNoise.servicer`)
DEFAULT_SCALES = (0.0, 0.5, 1.0, 2.0, 5.0)


@dataclass
class NoiseStudy:
    """The rows of a noise study (one per scale, seed and controller) and how it was run.

    Attributes:
        rows: dicts with ``scale``, ``seed``, ``run``, ``complete``, ``stop_reason``,
            ``final_second_rms_position_error`` [m], ``final_weighted_parameter_error``,
            ``final_target_mass`` [kg], ``saturated_samples``, ``wall_time`` [s].
        settings: scenario, duration [s], scales, seeds.
    """

    rows: list[dict[str, Any]]
    settings: dict[str, Any] = field(default_factory=dict)

    def median(self, run: str, key: str) -> dict[float, float]:
        """Per scale, the median of ``key`` over the seeds of controller ``run``.

        A diverged run, or one whose figure is undefined, counts as +inf (never dropped).
        """
        out = {}
        for scale in self.settings["scales"]:
            vals = [
                r[key] if r["complete"] and r[key] is not None else math.inf
                for r in self.rows
                if r["run"] == run and r["scale"] == scale
            ]
            out[scale] = float(np.median(vals)) if vals else math.nan
        return out

    def to_json(self) -> str:
        """The study as strict JSON (undefined figures as null)."""
        return json.dumps(finite_or_null({"settings": self.settings, "rows": self.rows}), indent=1)


def _one(scenario_name: str, scale: float, seed: int, duration: float) -> list[dict[str, Any]]:
    """The three runs of one scale and seed (in a worker process)."""
    from threadpoolctl import threadpool_limits

    from ..scenarios.catalog import get_scenario
    from ..scenarios.run import simulate

    sc = get_scenario(scenario_name)
    assert sc.sensors is not None, "noise_study checks for a sensor model before the pool"
    sc = sc.replace(sensors=sc.sensors.scaled(scale), sensor_seed=seed)
    rows = []
    with threadpool_limits(limits=1, user_api="blas"):
        for label in sc.runs:
            res = simulate(sc, controller=sc.make_controller(label), duration=duration)
            m = res.metrics
            est = res.run.a_hat[-1] if res.run.num_samples else np.full(20, np.nan)
            rows.append(
                {
                    "scale": scale,
                    "seed": seed,
                    "run": label,
                    "complete": res.complete,
                    "stop_reason": res.stop_reason,
                    "message": res.message,
                    "final_second_rms_position_error": m.get("final_second_rms_position_error"),
                    "final_weighted_parameter_error": m.get("final_weighted_parameter_error"),
                    "final_target_mass": float(est[10]),
                    "saturated_samples": res.saturated_samples,
                    "wall_time": res.wall_time,
                }
            )
    return rows


def noise_study(
    scales: Sequence[float] = DEFAULT_SCALES,
    seeds: Sequence[int] = (0, 1, 2),
    duration: float | None = None,
    *,
    scenario: str = "paper-noisy",
    workers: int | None = None,
    log: Callable[[str], None] | None = None,
) -> NoiseStudy:
    """Run the study (module docstring) on a process pool.

    Args:
        scales: the noise scales (× the scenario's sensor levels), finite and >= 0.
        seeds: the noise seeds run at every scale.
        duration: simulated time of each run [s] (default: the scenario's).
        scenario: the scenario, which must have a sensor model.
        workers: processes of the pool (default: one per core).
        log: called with a progress line after each scale and seed.

    Raises:
        ConfigError: a negative or non-finite scale, no seeds, a bad duration.
    """
    from ..scenarios.catalog import get_scenario

    scales = [float(s) for s in scales]
    if not scales or any(not (math.isfinite(s) and s >= 0) for s in scales):
        raise ConfigError(f"noise scales {scales}: expected finite numbers >= 0")
    if not seeds or any(isinstance(s, bool) or int(s) != s or s < 0 for s in seeds):
        raise ConfigError(f"noise seeds {list(seeds)}: expected whole numbers >= 0")
    sc = get_scenario(scenario)
    if sc.sensors is None:
        raise ConfigError(f"scenario {scenario!r} has no sensor model to scale")
    duration = sc.duration if duration is None else float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration {duration}: expected a positive number of seconds")
    jobs = [(scenario, s, int(seed), duration) for s in scales for seed in seeds]
    rows: list[dict[str, Any]] = []
    workers = workers or os.cpu_count() or 1
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
        for done, part in enumerate(pool.map(_one, *zip(*jobs)), 1):
            rows += part
            if log:
                log(f"noise study: {done}/{len(jobs)} (scale {part[0]['scale']:g}, seed "
                    f"{part[0]['seed']})")  # fmt: skip
    settings = {
        "scenario": scenario,
        "duration": duration,
        "scales": scales,
        "seeds": [int(s) for s in seeds],
        "sensors": sc.sensors.to_dict(),
    }
    return NoiseStudy(rows, settings)


def plot_noise_study(study: NoiseStudy, path: str | os.PathLike[str]) -> Path:
    """Plot the final-second RMS position error and the final weighted parameter error.

    Both against the noise scale, median over the seeds per controller (diverged runs drawn
    at the top); the figure is written to ``path``, which is returned.
    """
    from matplotlib.figure import Figure

    from ..analysis.plots import STYLE

    fig = Figure(figsize=(9.0, 3.8), layout="constrained")
    axes = fig.subplots(1, 2)
    scales = study.settings["scales"]
    for ax, key, scale, unit in (
        (axes[0], "final_second_rms_position_error", 1e3, "final-second RMS position error [mm]"),
        (axes[1], "final_weighted_parameter_error", 1.0, "final weighted parameter error"),
    ):
        for run in dict.fromkeys(r["run"] for r in study.rows):
            med = study.median(run, key)
            y = np.array([med[s] for s in scales]) * scale
            style = {k: v for k, v in STYLE.get(run, {"label": run}).items()}
            finite = np.isfinite(y)
            ax.plot(np.array(scales)[finite], y[finite], marker="o", **style)
            if not finite.all():
                top = np.nanmax(y[finite]) * 3 if finite.any() else 1.0
                ax.plot(np.array(scales)[~finite], np.full((~finite).sum(), top), "x",
                        color=style.get("color"))  # fmt: skip
        ax.set_xlabel("noise scale (x the servicer's levels)")
        ax.set_ylabel(unit)
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    seeds = len(study.settings["seeds"])
    fig.suptitle(
        f"{study.settings['scenario']}, {study.settings['duration']:g} s, median of {seeds} "
        "noise seeds (x: diverged)"
    )
    path = Path(path)
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=120, format=path.suffix.lstrip(".") or "png")
    return write_atomic(path, buffer.getvalue())
