"""Executors: where grid points run.

Three interchangeable executors with one method, :meth:`Executor.imap_unordered`,
which yields ``(index, result, error)`` for each item as it completes:

* :class:`SerialExecutor` - in this process, in order;
* :class:`ProcessExecutor` - a local :class:`concurrent.futures.ProcessPoolExecutor`
  (the default, one worker per core); its workers end with the sweep's process, even
  after ``kill -9`` (:func:`die_with_parent`), and leave SIGINT to it
  (:func:`worker_signals`);
* :class:`DaskExecutor` - a ``dask.distributed.Client`` (any cluster, including a
  ``LocalCluster``).

``error`` is set when the *infrastructure* failed (a worker process died, the
cluster lost the task); a failing run is not an error here, it is a result
(:func:`cosim.study.points.compute_point` never raises).  The sweep sorts results by
grid index, so the executor does not change the tables.
"""

from __future__ import annotations

import abc
import concurrent.futures as cf
import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from cosim.process import parent_death, scratch
from cosim.runtime import point_process
from cosim.runtime.point_process import PointProcess

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor",
           "die_with_parent", "worker_signals"]

Item = tuple[int, Any, BaseException | None]


class Executor(abc.ABC):
    """Runs ``fn`` over items; use as a context manager."""

    #: Short description for the summary line.
    description = "executor"

    @abc.abstractmethod
    def imap_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Item]:
        """Yield ``(i, fn(items[i]), None)`` or ``(i, None, error)`` as items complete."""

    def close(self) -> None:  # noqa: B027 - a no-op unless the executor has workers
        """Release workers (waiting for running items)."""

    def abort(self) -> None:
        """Stop at once (after Ctrl-C): cancel pending items, stop running ones."""
        self.close()

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            self.abort()
        else:
            self.close()


class SerialExecutor(Executor):
    """Runs every item in this process, in order.

    Its supervised sweep points (:func:`cosim.study.points.compute_point`) run in one
    child kept from the first point to :meth:`close`
    (:class:`cosim.runtime.point_process.PointProcess`), replaced when it dies.
    """

    description = "serial"

    def __init__(self) -> None:
        self._points: PointProcess | None = None

    def imap_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Item]:
        if self._points is None:
            self._points = PointProcess()
        with point_process.using(self._points):
            for i, item in enumerate(items):
                try:
                    result = fn(item)
                except Exception as exc:  # noqa: BLE001 - infrastructure (PointKilled)
                    yield i, None, exc
                    continue
                yield i, result, None

    def close(self) -> None:
        """End the child of the sweep points."""
        points, self._points = self._points, None
        if points is not None:
            points.close()


class ProcessExecutor(Executor):
    """A local process pool.

    Parameters
    ----------
    workers : int, optional
        Worker processes (default ``os.cpu_count()``).
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self.description = f"{self.workers} local processes"
        self._pool: cf.ProcessPoolExecutor | None = None

    def _get_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            scratch.scratch_root()  # the sweep's: what the workers extract goes with it
            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers,
                                                initializer=_start_worker,
                                                initargs=(os.getpid(),))
        return self._pool

    def imap_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Item]:
        pool = self._get_pool()
        futures: dict[cf.Future, int] = {}
        with _workers_start_blocked():  # the first submit forks the workers
            for i, item in enumerate(items):
                try:
                    futures[pool.submit(fn, item)] = i
                except cf.process.BrokenProcessPool as exc:  # a worker died while submitting
                    self._pool = None
                    for j in range(i, len(items)):
                        failed: cf.Future = cf.Future()
                        failed.set_exception(exc)
                        futures[failed] = j
                    break
        try:
            for fut in cf.as_completed(futures):
                error = fut.exception()
                if error is not None and isinstance(error, cf.process.BrokenProcessPool):
                    self._pool = None  # a new pool for the next call
                yield futures[fut], (None if error else fut.result()), error
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def abort(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:  # running points are lost (not stored); a rerun computes them
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5)


def _start_worker(parent_pid: int) -> None:
    """Initializer of a pool worker: :func:`worker_signals`, :func:`die_with_parent`;
    the worker's sweep points run in one child kept for its life
    (:class:`cosim.runtime.point_process.PointProcess`, ended when the worker exits)."""
    import multiprocessing.util

    worker_signals()
    die_with_parent(parent_pid)
    points = PointProcess(preload=False)  # no child is forked after the worker's end
    point_process.install(points)
    multiprocessing.util.Finalize(points, points.close, exitpriority=10)


def worker_signals() -> None:
    """Set the signal dispositions of a pool worker, whatever it inherited.

    SIGINT is ignored: the sweep's process handles Ctrl-C (a terminal sends it to the
    workers too) and stops its pool; a worker does not print a ``KeyboardInterrupt``
    traceback.  SIGTERM ends the worker (the default action), also when the sweep was
    started with SIGTERM ignored or a forked worker inherited the sweep's handler: the
    sweep stops its workers with it.  The signal wake-up descriptor a forked worker
    inherits (the sweep's, :func:`cosim.runtime.watchdog.interruptible`) is dropped, so that a
    worker's signal is not taken for one of the sweep's.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    signal.set_wakeup_fd(-1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)  # see _workers_start_blocked


#: The signals a sweep is stopped with.
_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def _workers_start_blocked() -> Iterator[None]:
    """Fork the pool's workers with SIGINT and SIGTERM blocked (in this thread, whose
    mask a forked child inherits): a signal that reaches a new worker before its
    initializer has set its dispositions (:func:`worker_signals`, which unblocks them)
    waits for them, instead of running the sweep's handler in the worker (a
    traceback).  This process still gets its own signals (another thread takes them;
    Python runs the handler in the main thread all the same)."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def die_with_parent(parent_pid: int, poll: float = 1.0) -> None:
    """Make this (worker) process end when ``parent_pid`` ends, even by ``kill -9``.

    On Linux the kernel sends SIGKILL when the parent dies (``PR_SET_PDEATHSIG``); on
    every system a daemon thread also checks every ``poll`` seconds that the parent is
    still this process's parent, and exits otherwise.

    Parameters
    ----------
    parent_pid : int
        The process that created the pool.
    poll : float
        Seconds between the checks of the thread.
    """
    parent_death.die_with_parent(parent_pid)

    def watch() -> None:
        while True:
            time.sleep(poll)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="cosim-die-with-parent", daemon=True).start()


class DaskExecutor(Executor):
    """Runs items on a ``dask.distributed.Client``.

    Parameters
    ----------
    client : dask.distributed.Client
        Connected client; not closed by this executor.
    """

    def __init__(self, client: Any) -> None:
        self.client = client
        n: int | str
        try:
            n = len(client.scheduler_info().get("workers", {}))
        except Exception:  # noqa: BLE001 - only for the description
            n = "?"
        self.description = f"dask cluster {client.scheduler.address} ({n} workers)"

    def imap_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Item]:
        from dask.distributed import as_completed

        futures = [self.client.submit(fn, item, pure=False) for item in items]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures):
                try:
                    yield index[fut.key], fut.result(), None
                except Exception as exc:  # noqa: BLE001 - lost worker, cancelled task
                    yield index[fut.key], None, exc
        finally:
            self.client.cancel([f for f in futures if not f.done()])


def make_executor(workers: int | None = None, client: Any = None) -> Executor:
    """The executor for ``workers`` / ``client``.

    Parameters
    ----------
    workers : int, optional
        ``1``: serial; ``n > 1``: a pool of ``n`` processes; ``None``: one per core
        (serial on a one-core machine).
    client : dask.distributed.Client, optional
        Run on this cluster (``workers`` must then be ``None``).

    Returns
    -------
    Executor
    """
    if client is not None:
        if workers is not None:
            raise ValueError("give workers or a dask client, not both")
        return DaskExecutor(client)
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise ValueError(f"workers must be >= 1, got {n}")
    return SerialExecutor() if n == 1 else ProcessExecutor(n)
