"""Monte Carlo robustness sweeps: random targets and base errors, with and without adaptation.

A sweep of ``n`` draws, each simulated twice (``adapt=True`` and ``adapt=False``)::

    config = load_config()                        # ffadapt/data/sweep_default.toml
    result = run_sweep(config, 200, "runs/sweep")  # all cores; or scheduler="tcp://host:8786"
    print(result.summary)

* **Draws** (:func:`make_draw`): draw ``i`` is sampled from its own generator,
  ``default_rng(SeedSequence(seed, spawn_key=(i,)))`` (the ``i``-th child of
  ``SeedSequence(seed).spawn(n)``), so a draw depends on the seed and its index only: not on
  ``n``, the number of workers or the order in which they finish. Growing ``n`` in the same
  output directory extends a sweep.
* **Evaluation** (:func:`evaluate_draw`, in a worker): an *evaluator* ``evaluate(draw,
  adapt, config)`` runs one simulation and returns an object with ``metrics``, ``complete``
  and ``message`` (a :class:`RunOutcome`, or a ``SimulationResult``). The default
  :func:`simulate_draw` runs :func:`ffadapt.scenarios.run.simulate` on the scenario with the
  draw's parameters (:func:`draw_parameters`). An exception, an incomplete run or a
  non-finite error is recorded as a *diverged* row with its message, never stops the sweep.
* **Backends** (:class:`Backend`): a local ``ProcessPoolExecutor`` ('spawn' context, one
  process per core) or a Dask ``distributed`` cluster (``"local"`` for a ``LocalCluster``,
  ``"tcp://HOST:PORT"`` for a running scheduler). Same tasks, same rows.
* **Output directory** (:class:`SweepDirectory`): ``config.toml`` (the resolved
  configuration), ``parts/draw_NNNNNN.json`` (one file per finished draw, written by the
  driver as results arrive, atomically), then ``sweep.parquet`` (and ``sweep.csv``) sorted by
  draw and the plots. A restart redoes only the draws without a part; a restart with another
  configuration is refused unless ``force``.

Rows (:data:`DRAW_COLUMNS`, the metrics, :data:`STATUS_COLUMNS`) are deterministic given the
configuration, except ``wall_time``.

Modules: :mod:`~ffadapt.studies.sweep.config` (distributions, :class:`SweepConfig`, TOML),
:mod:`~ffadapt.studies.sweep.draws`, :mod:`~ffadapt.studies.sweep.evaluation`,
:mod:`~ffadapt.studies.sweep.backends`, :mod:`~ffadapt.studies.sweep.storage` (output
directory, parts, table), :mod:`~ffadapt.studies.sweep.report` (success, summary line,
plots) and :mod:`~ffadapt.studies.sweep.run` (:func:`run_sweep`); the names below are
re-exported here.
"""

from __future__ import annotations

from .backends import (
    SCHEDULER_TIMEOUT,
    Backend,
    DaskBackend,
    ProcessBackend,
    WorkerLost,
    check_scheduler,
    cpu_count,
    make_backend,
)
from .config import (
    BASE_KEYS,
    DEFAULT_CONFIG_PATH,
    MAX_REDRAWS,
    MIN_ACCEPTANCE,
    TARGET_KEYS,
    BaseDistribution,
    Distribution,
    SweepConfig,
    TargetDistribution,
    config_from_dict,
    load_config,
)
from .config import tomllib as tomllib  # the TOML reader of this Python (tomli before 3.11)
from .draws import DRAW_COLUMNS, Draw, draw_parameters, draw_seed, make_draw
from .evaluation import (
    ERROR_METRICS,
    METRIC_COLUMNS,
    RUNS,
    STATUS_COLUMNS,
    Evaluator,
    Outcome,
    RunOutcome,
    check_evaluator,
    evaluate_draw,
    failed_rows,
    simulate_draw,
)
from .report import plot_sweep, stop_reason_counts, success, summary_line
from .run import MAX_ATTEMPTS, SweepResult, run_sweep
from .storage import SweepDirectory, read_table, rows_to_table

__all__ = [
    "BASE_KEYS",
    "DEFAULT_CONFIG_PATH",
    "DRAW_COLUMNS",
    "ERROR_METRICS",
    "MAX_ATTEMPTS",
    "MAX_REDRAWS",
    "METRIC_COLUMNS",
    "MIN_ACCEPTANCE",
    "RUNS",
    "SCHEDULER_TIMEOUT",
    "STATUS_COLUMNS",
    "TARGET_KEYS",
    "Backend",
    "BaseDistribution",
    "DaskBackend",
    "Distribution",
    "Draw",
    "Evaluator",
    "Outcome",
    "ProcessBackend",
    "RunOutcome",
    "SweepConfig",
    "SweepDirectory",
    "SweepResult",
    "TargetDistribution",
    "WorkerLost",
    "check_evaluator",
    "check_scheduler",
    "config_from_dict",
    "cpu_count",
    "draw_parameters",
    "draw_seed",
    "evaluate_draw",
    "failed_rows",
    "load_config",
    "make_backend",
    "make_draw",
    "plot_sweep",
    "read_table",
    "rows_to_table",
    "run_sweep",
    "simulate_draw",
    "stop_reason_counts",
    "success",
    "summary_line",
]
