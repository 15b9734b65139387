"""The paper among its rivals: every controller, noise level, planned model and seed.

:func:`rival_study` runs a scenario (``paper-noisy`` by default: a servicer's sensors and
saturating actuators, :func:`ffadapt.scenarios.paper_noisy_scenario`) for every combination
of

* **controller** (:data:`~ffadapt.scenarios.scenario.RUN_LABELS`): the paper's adaptive law,
  the acceleration-based rival (with the best settings of :func:`rival_tuning` at each noise
  level), momentum identification, the composite law, the non-adaptive baseline;
* **noise**: every sensor noise and bias level times each scale (rates, latencies,
  quantisation and filters stay); ``"exact"`` is a run without a sensor model (the state
  itself), where the certified Lyapunov functions must never rise;
* **planned model** (:data:`PLANNED`): §IV's (target absent, base 1.25 x the truth) or one
  on the other side of the truth (target 2 x, base 0.8 x);
* **seed** of the sensor noise;

one revolution each, and keeps one row of figures per run (:func:`run_row`) in
``rows.jsonl`` — written as each run ends, so that an interrupted study resumes where it
stopped. :func:`summarise` gives the median and worst of each figure per controller, noise
and planned model (a run that stops counts as +inf, never dropped); :func:`plot_study` draws
them. ``scripts/rivals_study.py`` runs it and writes ``docs/studies.md``'s tables.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..outputs import write_atomic
from ..validation import finite_or_null

#: noise scales of the study (x the scenario's sensor levels); "exact": no sensor model
DEFAULT_SCALES: tuple[float | str, ...] = ("exact", 0.0, 0.5, 1.0, 2.0, 5.0)
#: seeds of the sensor noise
DEFAULT_SEEDS = (0, 1, 2, 3, 4)
#: the planned models: name -> arguments of :func:`ffadapt.scenarios.planned_parameters`
PLANNED: dict[str, dict[str, float]] = {
    "paper": {"true_base_ratio": 0.8, "target_ratio": 0.0},
    "above": {"true_base_ratio": 1.25, "target_ratio": 2.0},
}
#: the figures of a row that the summary tabulates
FIGURES = (
    "final_second_rms_position_error",
    "rms_position_error",
    "final_weighted_parameter_error",
    "identified_weighted_parameter_error",
    "saturated_samples",
)


@dataclass(frozen=True)
class RunSpec:
    """One run of the study.

    Attributes:
        label: the controller (:data:`~ffadapt.scenarios.scenario.RUN_LABELS`).
        scale: noise scale, or ``"exact"``.
        planned: a key of :data:`PLANNED`.
        seed: the sensor noise's seed (0 for ``"exact"``).
        scenario: the scenario's name; duration [s].
        options: the controller's settings (:meth:`ffadapt.scenarios.Scenario.make_controller`).
        effort_scale: factor on the actuators' effort limits
            (:attr:`~ffadapt.sim.actuators.ActuatorModel.effort_scale`; 1: the URDF's).
    """

    label: str
    scale: float | str
    planned: str
    seed: int
    scenario: str = "paper-noisy"
    duration: float = 32.0
    options: dict[str, Any] = field(default_factory=dict)
    effort_scale: float = 1.0

    @property
    def key(self) -> str:
        """A stable identity of the run (the options included; the effort scale where not 1)."""
        fields = asdict(self)
        if self.effort_scale == 1.0:  # the keys of the runs made before the setting existed
            del fields["effort_scale"]
        text = json.dumps(fields, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _scenario(spec: RunSpec) -> Any:
    from ..scenarios import get_scenario, planned_parameters

    sc = get_scenario(spec.scenario)
    if spec.scale == "exact":
        sc = sc.replace(sensors=None)
    else:
        if sc.sensors is None:
            raise ConfigError(f"scenario {spec.scenario!r} has no sensor model to scale")
        sc = sc.replace(sensors=sc.sensors.scaled(float(spec.scale)), sensor_seed=spec.seed)
    if spec.planned not in PLANNED:
        raise ConfigError(f"planned model {spec.planned!r}: expected one of {sorted(PLANNED)}")
    if spec.effort_scale != 1.0:
        if sc.actuators is None:
            raise ConfigError(f"scenario {spec.scenario!r} has no actuator model to scale")
        sc = sc.replace(actuators=replace(sc.actuators, effort_scale=float(spec.effort_scale)))
    return sc.with_parameters(a_nominal=planned_parameters(sc.a_true, **PLANNED[spec.planned]))


def run_row(spec: RunSpec) -> dict[str, Any]:
    """Simulate one run (Python or compiled, whichever runs it) and return its figures.

    Keys: the spec's, ``complete``, ``stop_reason``, ``t_end`` [s], the metrics of
    :func:`ffadapt.analysis.summarize` named in :data:`FIGURES`,
    ``identified_weighted_parameter_error`` (of the identifier's own estimate where there is
    one), final estimated masses [kg] and centre-of-mass errors [m] of both bodies (applied
    and identified), ``target_mass_rate`` (the applied target mass's slope over the second
    half [kg/s]), ``lyapunov_max_increase`` (largest rise between rows of the certified V,
    NaN where none), ``momentum_error`` (the identified world momentum's error over the
    true momentum's norm, where estimated), ``saturated_samples``, ``wall_time`` [s].
    """
    from threadpoolctl import threadpool_limits

    from ..analysis.excitation import weighted_parameter_error
    from ..dynamics.parameters import dynamic_to_physical
    from ..scenarios import simulate

    sc = _scenario(spec)
    t0 = time.perf_counter()
    with threadpool_limits(limits=1):
        controller = sc.make_controller(spec.label, **spec.options)
        res = simulate(sc, controller=controller, duration=spec.duration, record_dt=0.01)
    run, m = res.run, res.metrics
    a_true = np.asarray(run.a_true)
    row: dict[str, Any] = {
        **{k: v for k, v in asdict(spec).items() if k != "options"},
        "options": spec.options,
        "key": spec.key,
        "complete": res.complete,
        "stop_reason": res.stop_reason,
        "t_end": float(run.t[-1]) if run.num_samples else 0.0,
        "saturated_samples": res.saturated_samples,
        "wall_time": time.perf_counter() - t0,
        "backend": res.metadata.get("backend"),
    }
    for key in FIGURES[:3]:
        row[key] = m.get(key, math.nan)
    identified = run.a_identified if run.a_identified is not None else run.a_hat
    for name, series in (("applied", run.a_hat), ("identified", identified)):
        final = np.asarray(series[-1], dtype=float)
        for b, body in enumerate(("base", "target")):
            est = final[10 * b : 10 * b + 10]
            row[f"{name}_{body}_mass"] = float(est[0])
            if np.all(np.isfinite(est)) and est[0] > 0:
                _, c_est, _ = dynamic_to_physical(est)
                _, c_true, _ = dynamic_to_physical(a_true[10 * b : 10 * b + 10])
                row[f"{name}_{body}_com_error"] = float(np.linalg.norm(c_est - c_true))
            else:
                row[f"{name}_{body}_com_error"] = math.nan
    final_id = np.asarray(identified[-1], dtype=float)
    row["identified_weighted_parameter_error"] = (
        weighted_parameter_error(final_id, a_true) if np.all(np.isfinite(final_id)) else math.nan
    )
    t, mt = run.t, run.a_hat[:, 10]
    half = t >= 0.5 * t[-1]
    row["target_mass_rate"] = (
        float(np.polyfit(t[half], mt[half], 1)[0])
        if half.sum() > 2 and np.all(np.isfinite(mt))
        else math.nan
    )
    V = run.lyapunov
    row["lyapunov_max_increase"] = (
        float(np.max(np.diff(V))) if V.size > 1 and np.all(np.isfinite(V)) else math.nan
    )
    row["lyapunov_initial"] = float(V[0]) if V.size and np.isfinite(V[0]) else math.nan
    if run.momentum_estimate is not None and np.all(np.isfinite(run.momentum_estimate[-1])):
        h = run.momentum[0]
        row["momentum_error"] = float(
            np.linalg.norm(run.momentum_estimate[-1] - h) / max(np.linalg.norm(h), 1e-12)
        )
    else:
        row["momentum_error"] = math.nan
    return finite_or_null(row)


def _read_rows(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line:
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:  # a line cut by an interruption: that run reruns
                continue
    return rows


def run_specs(
    specs: Sequence[RunSpec],
    rows_path: Path,
    *,
    workers: int = 2,
    log: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the specs not yet in ``rows_path`` (a JSON line each), ``workers`` at a time.

    Returns every row of ``rows_path`` whose key is one of ``specs``'.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers: {workers!r} must be a whole number >= 1")
    done = {r["key"] for r in _read_rows(rows_path)}
    todo = [s for s in specs if s.key not in done]
    rows_path.parent.mkdir(parents=True, exist_ok=True)
    if log:
        log(f"{len(specs) - len(todo)} of {len(specs)} runs already done; {len(todo)} to run")
    t0 = time.perf_counter()
    with (
        ProcessPoolExecutor(max_workers=workers) as pool,
        open(rows_path, "a", encoding="utf-8") as f,
    ):
        pending: dict[Future[dict[str, Any]], RunSpec] = {}
        queue = list(todo)
        finished = 0
        while queue or pending:
            while queue and len(pending) < workers:
                spec = queue.pop(0)
                pending[pool.submit(run_row, spec)] = spec
            done_now, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for fut in done_now:
                spec = pending.pop(fut)
                row = fut.result()
                f.write(json.dumps(row) + "\n")
                f.flush()
                os.fsync(f.fileno())
                finished += 1
                if log:
                    log(
                        f"[{finished}/{len(todo)}, {time.perf_counter() - t0:.0f} s] {spec.label} "
                        f"x{spec.scale} {spec.planned} seed {spec.seed}: "
                        + ("" if row["complete"] else f"STOPPED ({row['stop_reason']}) ")
                        + f"{1e3 * (row['final_second_rms_position_error'] or math.nan):.2f}"
                        " mm, "
                        f"weighted {row['final_weighted_parameter_error']}, "
                        f"{row['wall_time']:.0f} s"
                    )
    keys = {s.key for s in specs}
    return [r for r in _read_rows(rows_path) if r["key"] in keys]


def study_specs(
    *,
    scenario: str = "paper-noisy",
    labels: Iterable[str] | None = None,
    scales: Iterable[float | str] = DEFAULT_SCALES,
    planned: Iterable[str] = tuple(PLANNED),
    seeds: Iterable[int] = DEFAULT_SEEDS,
    duration: float = 32.0,
    options: dict[str, dict[float | str, dict[str, Any]]] | None = None,
    effort_scale: float = 1.0,
) -> list[RunSpec]:
    """Every run of the study: labels x scales x planned models x seeds (one seed if exact).

    ``options[label][scale]`` are that controller's settings at that noise level (the
    tuned rival's, :func:`best_settings`); ``effort_scale`` scales every run's effort limits.
    """
    from ..scenarios.scenario import RUN_LABELS

    labels = tuple(RUN_LABELS if labels is None else labels)
    unknown = sorted(set(labels) - set(RUN_LABELS))
    if unknown:
        raise ConfigError(f"labels {unknown}: expected some of {RUN_LABELS}")
    out = []
    for scale in scales:
        for p in planned:
            for seed in (0,) if scale == "exact" else seeds:
                for label in labels:
                    opts = (options or {}).get(label, {}).get(scale, {})
                    out.append(RunSpec(label, scale, p, int(seed), scenario, duration, dict(opts),
                                       float(effort_scale)))  # fmt: skip
    return out


#: the acceleration-based rival's settings searched by :func:`rival_tuning`, in search order;
#: the first value of each is the starting point
TUNING_GRID: dict[str, tuple[Any, ...]] = {
    "cutoff": (1.0, 0.5, 2.0),
    "residual_std": ((30.0, 30.0), (10.0, 10.0), (100.0, 100.0)),
    "gate_threshold": (0.1, 0.05, 0.2),
    "forgetting": (1.0, 0.9999),
}


def _score(rows: list[dict[str, Any]]) -> tuple[float, float]:
    """Median final-second RMS (a stopped run +inf), then median weighted error: lower is better."""
    rms = [
        r["final_second_rms_position_error"]
        if r["complete"] and r["final_second_rms_position_error"] is not None
        else math.inf
        for r in rows
    ]
    we = [
        r["final_weighted_parameter_error"]
        if r["complete"] and r["final_weighted_parameter_error"] is not None
        else math.inf
        for r in rows
    ]
    return float(np.median(rms)), float(np.median(we))


def rival_tuning(
    out: Path,
    *,
    scenario: str = "paper-noisy",
    scales: Iterable[float | str] = DEFAULT_SCALES,
    seeds: Sequence[int] = (0,),
    planned: str = "paper",
    duration: float = 32.0,
    workers: int = 2,
    grid: dict[str, tuple[Any, ...]] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[float | str, dict[str, Any]]:
    """The acceleration-based rival's best settings at each noise level (coordinate search).

    From the first value of each setting of ``grid`` (:data:`TUNING_GRID`), each setting in
    turn takes the value whose runs (``seeds``, ``planned`` model) score best
    (:func:`_score`: median final-second RMS position error, a stopped run counting as
    +inf, then the median weighted parameter error), the others held at their best so far.
    Rows go to ``out / "tuning.jsonl"`` (resumable); the best settings per scale to
    ``out / "tuning.json"``.
    """
    grid = TUNING_GRID if grid is None else grid
    rows_path = Path(out) / "tuning.jsonl"
    best: dict[float | str, dict[str, Any]] = {}
    for scale in scales:
        current = {k: v[0] for k, v in grid.items()}
        for name, values in grid.items():
            candidates = [{**current, name: value} for value in values]
            specs = {
                i: [RunSpec("acceleration_based", scale, planned, 0 if scale == "exact" else s,
                            scenario, duration, _jsonable(c)) for s in seeds]
                for i, c in enumerate(candidates)
            }  # fmt: skip
            rows = run_specs(
                [s for v in specs.values() for s in v], rows_path, workers=workers, log=log
            )
            by_key = {r["key"]: r for r in rows}
            scores = [_score([by_key[s.key] for s in specs[i]]) for i in range(len(candidates))]
            current = candidates[int(min(range(len(scores)), key=lambda i: scores[i]))]
        best[scale] = _jsonable(current)
        if log:
            log(f"x{scale}: best {best[scale]}")
    write_atomic(
        Path(out) / "tuning.json",
        json.dumps({"scenario": scenario, "seeds": list(seeds), "planned": planned,
                    "best": {str(k): v for k, v in best.items()}}, indent=1),
    )  # fmt: skip
    return best


def _jsonable(options: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in options.items()}


def best_settings(path: Path) -> dict[float | str, dict[str, Any]]:
    """The tuned settings per scale of a ``tuning.json`` (:func:`rival_tuning`)."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    out: dict[float | str, dict[str, Any]] = {}
    for k, v in data["best"].items():
        scale: float | str = k if k == "exact" else float(k)
        out[scale] = {kk: tuple(vv) if isinstance(vv, list) else vv for kk, vv in v.items()}
    return out


def summarise(
    rows: list[dict[str, Any]], figure: str
) -> dict[tuple[str, str, Any], tuple[float, float]]:
    """``(label, planned, scale) -> (median, worst)`` of ``figure`` over the seeds.

    A run that stopped counts as +inf for every error figure (never dropped); the worst is
    the largest.
    """
    groups: dict[tuple[str, str, Any], list[float]] = {}
    for r in rows:
        value = r.get(figure)
        if not r["complete"] and figure != "saturated_samples":
            value = math.inf
        groups.setdefault((r["label"], r["planned"], r["scale"]), []).append(
            math.nan if value is None else float(value)
        )
    return {k: (float(np.median(v)), float(np.max(v))) for k, v in groups.items()}


def plot_study(rows: list[dict[str, Any]], path: Path) -> Path:
    """Final-second RMS error and weighted parameter error against noise, per planned model."""
    from matplotlib.figure import Figure

    from ..analysis.plots import STYLE

    scales = sorted({r["scale"] for r in rows if r["scale"] != "exact"})
    planned = [p for p in PLANNED if any(r["planned"] == p for r in rows)]
    labels = [lab for lab in dict.fromkeys(r["label"] for r in rows)]
    fig = Figure(figsize=(11, 4.2 * len(planned)), constrained_layout=True)
    axes = fig.subplots(len(planned), 2, squeeze=False)
    for i, p in enumerate(planned):
        for j, (figure, unit, scale_factor) in enumerate(
            (("final_second_rms_position_error", "final-second RMS error [mm]", 1e3),
             ("final_weighted_parameter_error", "weighted parameter error", 1.0))
        ):  # fmt: skip
            ax = axes[i, j]
            table = summarise([r for r in rows if r["planned"] == p], figure)
            for lab in labels:
                med = [
                    table.get((lab, p, s), (math.nan, math.nan))[0] * scale_factor for s in scales
                ]
                worst = [
                    table.get((lab, p, s), (math.nan, math.nan))[1] * scale_factor for s in scales
                ]
                style = dict(STYLE.get(lab, {"label": lab}))
                ax.plot(scales, med, marker="o", **style)
                ax.plot(scales, worst, marker="x", alpha=0.4, color=style.get("color"), lw=0.8)
            ax.set_yscale("log")
            ax.set_xlabel("noise scale (x the servicer's levels)")
            ax.set_ylabel(unit)
            ax.set_title(f"planned: {p} (o median, x worst; stops off the chart)", fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
        axes[i, 0].legend(fontsize=8)
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return write_atomic(path, buf.getvalue())


def markdown_tables(rows: list[dict[str, Any]]) -> str:
    """The study's tables: per planned model, controller and noise scale, median / worst."""
    from ..scenarios.scenario import RUN_LABELS

    labels = [lab for lab in RUN_LABELS if any(r["label"] == lab for r in rows)]
    scales = [s for s in DEFAULT_SCALES if any(r["scale"] == s for r in rows)]
    scales += sorted({r["scale"] for r in rows} - set(scales), key=str)
    out = []
    rms = summarise(rows, "final_second_rms_position_error")
    whole = summarise(rows, "rms_position_error")
    wpe = summarise(rows, "final_weighted_parameter_error")
    ipe = summarise(rows, "identified_weighted_parameter_error")
    sat = summarise(rows, "saturated_samples")
    stops: dict[tuple[str, str, Any], int] = {}
    counts: dict[tuple[str, str, Any], int] = {}
    for r in rows:
        k = (r["label"], r["planned"], r["scale"])
        counts[k] = counts.get(k, 0) + 1
        stops[k] = stops.get(k, 0) + (0 if r["complete"] else 1)

    def mm(v: float) -> str:
        return "stop" if math.isinf(v) else ("—" if math.isnan(v) else f"{1e3 * v:.2f}")

    def num(v: float) -> str:
        return "stop" if math.isinf(v) else ("—" if math.isnan(v) else f"{v:.3f}")

    for p in PLANNED:
        if not any(r["planned"] == p for r in rows):
            continue
        out.append(
            f"\nPlanned model `{p}`: RMS position error over the final second and over the "
            "whole run [mm], median / worst; weighted parameter error of the applied "
            "estimate (identified, where it differs), median / worst; runs stopped; "
            "saturated samples, median.\n"
        )
        out.append(
            "| controller | noise | final second [mm] | whole run [mm] | weighted error "
            "| identified | stopped | saturated |"
        )
        out.append("| --- | --- | --- | --- | --- | --- | --- | --- |")
        for lab in labels:
            for s in scales:
                k = (lab, p, s)
                if k not in counts:
                    continue
                r_med, r_worst = rms[k]
                a_med, a_worst = whole[k]
                w_med, w_worst = wpe[k]
                i_med, i_worst = ipe[k]
                ident = (
                    ""
                    if lab in ("adaptive", "non_adaptive", "composite")
                    else f"{num(i_med)} / {num(i_worst)}"
                )
                out.append(
                    f"| {lab.replace('_', '-')} | {s} | {mm(r_med)} / {mm(r_worst)} | "
                    f"{mm(a_med)} / {mm(a_worst)} | {num(w_med)} / {num(w_worst)} | {ident} | "
                    f"{stops[k]} of {counts[k]} | {sat[k][0]:.0f} |"
                )
    return "\n".join(out) + "\n"
