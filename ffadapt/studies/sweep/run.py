"""Running (or resuming) a sweep: :func:`run_sweep` and the driver loop over a backend."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ... import interrupts
from ...exceptions import ConfigError, FFAdaptError, Interrupted, OutputError
from ...outputs import lock_directory
from ...validation import brief, check_flag, check_path, check_type, finite_real, whole
from .backends import Backend, WorkerLost, check_scheduler, make_backend
from .config import SweepConfig
from .draws import Draw, make_draw
from .evaluation import Evaluator, check_evaluator, evaluate_draw, failed_rows, simulate_draw
from .report import plot_sweep, summary_line
from .storage import SweepDirectory, _write_outputs, rows_to_table

#: a draw whose worker process died this many times is recorded as diverged
MAX_ATTEMPTS = 3


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        table: all rows (``pyarrow.Table``, two per draw, sorted by draw and run).
        out: the output directory.
        n: number of draws; ``n_new`` of them evaluated by this call, the others resumed.
        wall_time: wall time of this call [s].
        summary: the one-line summary (:func:`summary_line`).
        plots: the plot files written.
    """

    table: Any
    out: Path
    n: int
    n_new: int
    wall_time: float
    summary: str
    plots: list[Path] = field(default_factory=list)


#: the most draws of one sweep (its part files share one directory; a million 20 s runs
#: would take years on a workstation)
MAX_DRAWS = 1_000_000


def run_sweep(
    config: SweepConfig,
    n: int,
    out: str | os.PathLike[str],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    evaluate: Evaluator = simulate_draw,
    progress: bool = True,
    force: bool = False,
    csv: bool = False,
    plots: bool = True,
    max_attempts: int = MAX_ATTEMPTS,
    timeout: float | None = None,
    on_part: Callable[[int], None] | None = None,
) -> SweepResult:
    """Run (or resume) a sweep of ``n`` draws into ``out``.

    Args:
        config: the resolved configuration (:func:`load_config`).
        n: number of draws (draws ``0..n-1``).
        out: output directory; draws with a part there are not evaluated again.
        scheduler: ``None`` (local process pool), ``"local"`` (Dask LocalCluster) or a Dask
            scheduler address.
        workers: processes of the local pool or LocalCluster (default: one per core).
        evaluate: the evaluator (default: the real simulation), a module-level function.
        progress: show a progress bar over draws (on stderr).
        force: discard results of another configuration in ``out`` instead of refusing.
        csv: also write ``sweep.csv``.
        plots: write the plots.
        max_attempts: a draw whose worker died this many times is recorded as diverged.
        timeout: how long to wait for a Dask scheduler [s] (default :data:`SCHEDULER_TIMEOUT`).
        on_part: called with the draw index after each part is written (tests use it to
            interrupt a sweep).

    Raises:
        ConfigError: bad ``n``, another configuration in ``out``, unreachable scheduler; all
            before any draw is evaluated.
    """
    t0 = time.perf_counter()
    check_type(config, SweepConfig, "config")
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError(f"--n {n!r}: need a positive number of draws")
    n = int(n)
    if n > MAX_DRAWS:
        raise ConfigError(f"--n {n}: at most {MAX_DRAWS:.0e} draws in one sweep directory")
    check_path(out, "--out")
    if not callable(evaluate):
        raise ConfigError(f"evaluate: expected a function, got {brief(evaluate)}")
    if on_part is not None and not callable(on_part):
        raise ConfigError(f"on_part: expected a function or None, got {brief(on_part)}")
    if timeout is not None:
        timeout = finite_real(timeout, "timeout", positive=True)
    check_scheduler(scheduler, workers)
    for flag, value in (("progress", progress), ("force", force), ("csv", csv), ("plots", plots)):
        check_flag(value, flag)
    max_attempts = whole(max_attempts, "max_attempts", low=1, high=1000)
    d = SweepDirectory(out)
    d.check_config(config, force)
    check_evaluator(evaluate, config)
    fingerprint = config.fingerprint(_qualified_name(evaluate))
    lock = lock_directory(d.path) if d.path.is_dir() else None  # a second writer is refused
    try:
        done, foreign, damaged = ({}, [], []) if force else d.scan(n, fingerprint, config)
        if foreign:
            raise ConfigError(
                f"{d.parts} holds {len(foreign)} draws made with another configuration or "
                f"evaluator (draw {foreign[0]}, ...); use another --out, or --force to discard "
                "them"
            )
        todo = [i for i in range(n) if i not in done]
        backend = make_backend(scheduler, workers, timeout) if todo else None
        try:
            d.start(config, n, force)
            if lock is None:
                lock = lock_directory(d.path)
        except BaseException:
            if backend is not None:
                backend.close(cancel=True)
            raise
        if backend is not None:
            _evaluate_with(config, todo, d, fingerprint, backend, evaluate, progress, n,
                           max_attempts, on_part)  # fmt: skip
        # the table and plots: a signal now waits until they are written
        with interrupts.deferred():
            rows = []
            for i in range(n):
                part = done.get(i) or d.read_part(i, fingerprint)
                if part is None:  # a part damaged since it was written (by someone else)
                    raise FFAdaptError(
                        f"draw {i}: its part in {d.parts} is missing or damaged; "
                        "run again to evaluate it again"
                    )
                rows += part
            table = rows_to_table(rows, config)
            try:
                _write_outputs(table, d, csv)
                paths = plot_sweep(table, d.path, config.success_threshold) if plots else []
            except OutputError as e:
                raise OutputError(
                    e.path, f"{e}; all {n} draws are kept in {d.parts}, and the same command "
                    "writes the table and plots once there is room"
                ) from e  # fmt: skip
        signals = interrupts.take()
        if signals:
            raise Interrupted(
                f"interrupted ({interrupts.describe(signals)}) after the last draw; all {n} "
                f"draws are kept in {d.parts}, and {d.table_path.name}"
                + (f", {d.csv_path.name}" if csv else "")
                + (f" and {len(paths)} plots" if plots else "")
                + f" in {d.path}"
            )
    finally:
        if lock is not None:
            os.close(lock)
    wall = time.perf_counter() - t0
    counts = [f"{len(todo)} new in {wall:.0f} s"] if todo else []
    counts += [f"{len(done)} resumed"] if done else []
    counts += [f"{len(damaged)} damaged parts evaluated again"] if damaged else []
    summary = f"{summary_line(table, config.success_threshold)}; {', '.join(counts)}"
    return SweepResult(table, d.path, n, len(todo), wall, summary, paths)


def _evaluate_with(
    config: SweepConfig,
    todo: list[int],
    d: SweepDirectory,
    fingerprint: str,
    backend: Backend,
    evaluate: Evaluator,
    progress: bool,
    n: int,
    max_attempts: int,
    on_part: Callable[[int], None] | None,
) -> None:
    """:func:`_evaluate_all`, its interruption and write failures said in one line.

    Raises:
        Interrupted: Ctrl-C or SIGTERM; the message says how many draws are kept.
        OutputError: a part could not be written (a full disk, a file-size limit).
    """
    try:
        _evaluate_all(
            config, todo, d, fingerprint, backend, evaluate, progress, n, max_attempts, on_part
        )
    except KeyboardInterrupt as e:  # Ctrl-C, or SIGTERM as the CLI maps it
        backend.close(cancel=True)
        kept = len(list(d.parts.glob("draw_*.json")))
        raise Interrupted(
            f"interrupted: {kept} of {n} draws are kept in {d.parts}; "
            "the same command resumes the sweep"
        ) from e
    except OutputError as e:
        backend.close(cancel=True)
        kept = len(list(d.parts.glob("draw_*.json")))
        raise OutputError(
            e.path, f"{e}; {kept} of {n} draws are kept in {d.parts}, and the same command "
            "resumes the sweep once there is room"
        ) from e  # fmt: skip
    except BaseException:
        backend.close(cancel=True)
        raise
    backend.close()


#: the default evaluator's name in the fingerprint of every part: its public name, the one
#: it had when the sweep was a single module, so that the sweeps written then still resume
DEFAULT_EVALUATOR_NAME = "ffadapt.studies.sweep.simulate_draw"


def _qualified_name(fn: object) -> str:
    """The evaluator's name in the fingerprint (module and qualified name)."""
    if fn is simulate_draw:
        return DEFAULT_EVALUATOR_NAME
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', type(fn).__name__)}"


def _evaluate_all(
    config: SweepConfig,
    todo: list[int],
    d: SweepDirectory,
    fingerprint: str,
    backend: Backend,
    evaluate: Evaluator,
    progress: bool,
    n: int,
    max_attempts: int,
    on_part: Callable[[int], None] | None,
) -> None:
    """Evaluate the draws ``todo`` on ``backend``, writing each part as it arrives.

    A broken process pool fails every draw in flight; those become *suspects* and are rerun
    one at a time, so that only a draw that kills its worker while running alone uses up its
    ``max_attempts`` (then it is recorded as diverged).
    """
    from collections import deque

    from tqdm import tqdm

    queue = deque(make_draw(config, i) for i in todo)
    suspects: deque[Draw] = deque()
    attempts = dict.fromkeys(todo, 0)
    limit = backend.max_in_flight or len(queue)
    in_flight: dict[Any, Draw] = {}
    solo: Draw | None = None  # the suspect running alone
    broken = False
    bar = tqdm(
        total=n,
        initial=n - len(todo),
        unit="draw",
        desc="sweep",
        disable=not progress,
        dynamic_ncols=True,
    )

    def record(draw: Draw, rows: list[dict[str, Any]]) -> None:
        with interrupts.deferred():  # a finished draw is written whole, then the signal acts
            d.write_part(draw.index, rows, fingerprint)
        interrupts.honour()
        bar.update()
        if on_part is not None:
            on_part(draw.index)

    try:
        while queue or suspects or in_flight:
            if not in_flight:
                solo = None
                if broken:  # every task of the broken pool has come back
                    backend.recover()
                    broken = False
                if suspects:
                    solo = suspects.popleft()
                    in_flight[backend.submit(evaluate_draw, solo, config, evaluate)] = solo
            while solo is None and not broken and queue and len(in_flight) < limit:
                draw = queue.popleft()
                in_flight[backend.submit(evaluate_draw, draw, config, evaluate)] = draw
            for fut in backend.wait_any(list(in_flight)):
                draw = in_flight.pop(fut)
                try:
                    rows = backend.result(fut)
                except WorkerLost as e:
                    broken = broken or not e.final
                    if draw is solo or e.final:
                        attempts[draw.index] += 1
                    if e.final or attempts[draw.index] >= max_attempts:
                        k = attempts[draw.index]
                        record(draw, failed_rows(draw, f"{e}; gave up after {k} attempts"))
                    elif draw is solo:
                        suspects.appendleft(draw)
                    else:
                        suspects.append(draw)
                    continue
                record(draw, rows)
    finally:
        bar.close()
