"""Where draws are evaluated: a :class:`Backend` and one subclass per kind of worker pool.

:class:`ProcessBackend` is a local ``ProcessPoolExecutor`` ('spawn' context, one process per
core); :class:`DaskBackend` a Dask ``distributed`` cluster (``"local"`` for a
``LocalCluster``, ``"tcp://HOST:PORT"`` for a running scheduler). Same tasks, same rows.
"""

from __future__ import annotations

import abc
import multiprocessing
import os
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

import numpy as np

from ...exceptions import ConfigError

#: how long to wait for a Dask scheduler before giving up [s]
SCHEDULER_TIMEOUT = 10.0


class WorkerLost(Exception):
    """The worker running a task died.

    Attributes:
        final: the backend has already retried the task (Dask's ``allowed-failures``): record
            it as failed. Otherwise (a broken process pool, which fails every task in flight)
            the task may be innocent and is retried alone.
    """

    def __init__(self, message: str, final: bool = False) -> None:
        """Keep ``final`` (see Attributes) beside the one-line ``message``."""
        self.final = final
        super().__init__(message)


class Backend(abc.ABC):
    """Where draws are evaluated: submit tasks, collect them as they finish."""

    #: a human-readable description for the progress bar and messages
    name: str = "backend"

    @abc.abstractmethod
    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Start ``fn(*args)``; returns a future."""

    @abc.abstractmethod
    def wait_any(self, futures: list[Any]) -> Iterable[Any]:
        """Block until at least one of ``futures`` has finished; returns the finished ones."""

    def result(self, future: Any) -> Any:
        """The future's value; :class:`WorkerLost` if its worker died."""
        return future.result()

    def recover(self) -> None:  # noqa: B027 - optional hook
        """Make the backend usable again after a :class:`WorkerLost`."""

    @abc.abstractmethod
    def close(self, cancel: bool = False) -> None:
        """Release the workers (``cancel``: drop tasks not yet finished)."""

    #: at most this many tasks in flight (None: submit all at once)
    max_in_flight: int | None = None


class ProcessBackend(Backend):
    """A local ``ProcessPoolExecutor`` ('spawn' context, safe with Pinocchio).

    Args:
        workers: number of processes (default: :func:`cpu_count`).
    """

    def __init__(self, workers: int | None = None) -> None:
        """Start the pool, with at most ``workers + 1`` tasks in flight."""
        self.workers = workers or cpu_count()
        self.name = f"{self.workers} local processes"
        # a short queue: a dying worker fails every task in flight, which are then retried
        self.max_in_flight = self.workers + 1
        self._pool = self._start()

    def _start(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            self.workers, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_init
        )

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        """Start ``fn(*args)`` in a worker process; returns a ``concurrent.futures.Future``."""
        return self._pool.submit(fn, *args)

    def wait_any(self, futures: list[Any]) -> Iterable[Any]:
        """Block until at least one of ``futures`` has finished; returns the finished ones."""
        return wait(futures, return_when=FIRST_COMPLETED).done

    def result(self, future: Any) -> Any:
        """The future's value; a broken pool (a worker died) raises :class:`WorkerLost`.

        The loss is not final: every task in flight fails with the pool, so each is retried.
        """
        from concurrent.futures.process import BrokenProcessPool

        try:
            return future.result()
        except BrokenProcessPool as e:
            raise WorkerLost(f"a worker process died abruptly ({e})") from e

    def recover(self) -> None:
        """Replace the broken pool by a new one (tasks still queued in the old one are dropped)."""
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._start()

    def close(self, cancel: bool = False) -> None:
        """Shut the pool down, waiting for its tasks; ``cancel``: terminate the workers at once."""
        if not cancel:
            self._pool.shutdown()
            return
        # interrupted: do not wait minutes for the draws being simulated (their results would
        # be lost anyway); ProcessPoolExecutor has no public way to stop them before 3.14
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.terminate()


def cpu_count() -> int:
    """The cores this process may use (its CPU affinity where the OS tells, else all)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def _worker_init() -> None:
    # Ctrl-C is the driver's to handle (it keeps the finished parts and stops the pool);
    # without this every worker would print its own KeyboardInterrupt traceback
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


class DaskBackend(Backend):
    """A Dask ``distributed`` cluster, local or reached at a scheduler's address.

    ``"local"`` starts a ``LocalCluster`` of ``workers`` single-threaded processes; an address
    (``tcp://HOST:PORT``) connects to a running scheduler whose workers must have this version
    of ffadapt installed.

    Args:
        scheduler: ``"local"`` or the scheduler's address.
        workers: processes of the ``LocalCluster`` (default: :func:`cpu_count`).
        timeout: how long to wait for a remote scheduler [s] (default
            :data:`SCHEDULER_TIMEOUT`).

    Raises:
        ConfigError: dask.distributed is not installed or the scheduler cannot be reached.
    """

    def __init__(
        self, scheduler: str, workers: int | None = None, timeout: float | None = None
    ) -> None:
        """Start the ``LocalCluster`` or connect to the scheduler, and open a client."""
        try:
            import distributed
        except ImportError as e:
            raise ConfigError(f"--scheduler {scheduler}: dask.distributed is not installed") from e
        self._cluster = None
        try:
            if scheduler == "local":
                import logging

                n = workers or cpu_count()
                self._cluster = distributed.LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self.client = distributed.Client(self._cluster)
                self.name = f"Dask LocalCluster of {n} processes"
            else:
                self.client = distributed.Client(
                    scheduler, timeout=SCHEDULER_TIMEOUT if timeout is None else timeout
                )
                self.name = f"Dask scheduler {scheduler}"
        except (OSError, TimeoutError, ValueError) as e:
            if self._cluster is not None:
                self._cluster.close()
            raise ConfigError(f"cannot reach the Dask scheduler {scheduler!r}: {e}") from e
        self._distributed = distributed

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Start ``fn(*args)`` on the cluster (``pure=False``: never reuse a cached result)."""
        return self.client.submit(fn, *args, pure=False)

    def wait_any(self, futures: list[Any]) -> Iterable[Any]:
        """Block until at least one of ``futures`` has finished; returns the finished ones."""
        return self._distributed.wait(futures, return_when="FIRST_COMPLETED").done

    def result(self, future: Any) -> Any:
        """The future's value; ``KilledWorker`` raises a final :class:`WorkerLost`.

        Final because Dask has already retried the task on other workers.
        """
        try:
            return future.result()
        except self._distributed.KilledWorker as e:
            raise WorkerLost(f"Dask workers died running this draw ({e})", final=True) from e

    def close(self, cancel: bool = False) -> None:
        """Close the client, and the ``LocalCluster`` if this backend started one.

        ``cancel`` changes nothing here: closing the client releases all its tasks.
        """
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def check_scheduler(scheduler: str | None, workers: int | None) -> None:
    """Validate the ``--scheduler`` and ``--workers`` values (without connecting)."""
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1
    ):
        raise ConfigError(f"--workers {workers!r}: need at least 1")
    if workers is not None and workers > 4096:
        raise ConfigError(f"--workers {workers}: at most 4096 processes")
    if scheduler is not None and not isinstance(scheduler, str):
        raise ConfigError(f"--scheduler {scheduler!r}: expected 'local' or a Dask address")
    if scheduler is None or scheduler == "local":
        return
    if "://" not in scheduler:
        raise ConfigError(
            f"--scheduler {scheduler!r}: expected 'local' or a Dask address like tcp://HOST:PORT"
        )
    if workers is not None:
        raise ConfigError("--workers applies to the local pool and --scheduler local only")


def make_backend(
    scheduler: str | None = None, workers: int | None = None, timeout: float | None = None
) -> Backend:
    """The backend that ``--scheduler`` and ``--workers`` ask for.

    ``None``: a local process pool; ``"local"``: a Dask LocalCluster; an address: that
    Dask scheduler (:class:`ConfigError` if it cannot be reached).
    """
    check_scheduler(scheduler, workers)
    if scheduler is None:
        return ProcessBackend(workers)
    return DaskBackend(scheduler, workers, timeout)
