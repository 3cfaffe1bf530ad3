"""Running one grid point: the runner protocol, the task sent to a worker, its record.

A *runner* turns overrides into a run.  It has two methods:

``prepare(overrides) -> (key, payload)``
    In the parent process: resolve the configuration and return a stable key of the
    resolved run (the store's file name) and a picklable payload.  Raising
    :class:`~cosim.errors.UserError` marks the point as failed (invalid value).
``run(payload, save_dir) -> RunOutcome``
    In a worker: run it; ``save_dir`` (or ``None``) asks for the full result on disk.

:class:`cosim.study.adapter.ScenarioRunner` runs scenarios of the master;
:class:`FunctionRunner` runs a plain Python function (custom studies, tests).
:func:`compute_point` is what a worker executes: run, then the metrics, into a
plain-data record (JSON-able; ``nan`` stored as ``null``).
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import signal
import subprocess
import threading
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from cosim.results.run_result import write_csv
from cosim.runtime import watchdog

from ..atomic import atomic_path
from ..errors import WallClockFailure
from ..time_format import format_time
from .config import MetricSpec
from .metrics import METRICS, MetricError, at_sample_instants

__all__ = [
    "RunOutcome", "Runner", "FunctionRunner", "PointTask", "PointKilled", "compute_point",
    "run_point", "evaluate_metric", "metrics_fingerprint", "overrides_key",
    "WALL_CLOCK_ERRORS",
]


@dataclass
class RunOutcome:
    """What a runner returns: recorded data and how the run ended.

    Attributes
    ----------
    data : numpy structured array or None
        ``time`` column and ``component.variable`` columns.
    status : {"ok", "diverged", "failed"}
    message : str
        Reason when not ``"ok"``.
    metadata : dict
        Anything else (``diverged_time`` is used when present).
    """

    data: np.ndarray | None
    status: str = "ok"
    message: str = ""
    metadata: dict = field(default_factory=dict)


class Runner(Protocol):
    """The interface between the sweep engine and what it runs (see the module docstring)."""

    def prepare(self, overrides: Mapping[str, Any]) -> tuple[str, Any]: ...

    def run(self, payload: Any, save_dir: str | None) -> RunOutcome: ...


def overrides_key(overrides: Mapping[str, Any], salt: str = "") -> str:
    """A stable 20-hex-digit key of a set of overrides (canonical JSON, SHA-256)."""
    text = json.dumps(sorted(overrides.items()), default=repr, sort_keys=True) + salt
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass(frozen=True)
class FunctionRunner:
    """Runner of a module-level function ``fn(overrides: dict) -> RunOutcome | ndarray``.

    The key is a hash of the overrides and the function's qualified name.  ``fn`` must
    be importable by the workers (defined at module level).
    """

    fn: Callable[[dict], Any]

    def prepare(self, overrides: Mapping[str, Any]) -> tuple[str, Any]:
        name = f"{self.fn.__module__}.{self.fn.__qualname__}"
        return overrides_key(overrides, name), dict(overrides)

    def run(self, payload: Any, save_dir: str | None) -> RunOutcome:
        out = self.fn(payload)
        if not isinstance(out, RunOutcome):
            out = RunOutcome(np.asarray(out))
        if save_dir is not None and out.data is not None:
            os.makedirs(save_dir, exist_ok=True)
            _write_csv(os.path.join(save_dir, "result.csv"), out.data)
        return out


def _write_csv(path: str, data: np.ndarray) -> None:
    """A saved run's CSV: the format of ``cosim run`` (:func:`cosim.results.run_result.write_csv`),
    replaced atomically."""
    with atomic_path(path) as tmp:
        write_csv(tmp, data)


def saved_run_whole(save_dir: str) -> bool:
    """True if ``save_dir`` holds a saved run that ended (a resumed sweep reuses it).

    A run folder left by a process that died (``kill -9``) is repaired first
    (:func:`cosim.results.streaming.repair_run`: whole rows, status ``"killed"``, one warning
    line) and counts as not saved, so its point is run again.

    Parameters
    ----------
    save_dir : str
        ``DIR/runs/<key>``.

    Returns
    -------
    bool
    """
    from cosim.results.whole_rows import KILLED, repair_run

    if not os.path.isdir(save_dir):
        return False
    repair_run(save_dir)
    try:
        with open(os.path.join(save_dir, "result.json"), encoding="utf-8") as fh:
            status = json.load(fh).get("status")
    except (OSError, ValueError, AttributeError):  # a function runner saves the CSV only
        return os.path.isfile(os.path.join(save_dir, "result.csv"))
    return status not in ("running", KILLED)


@dataclass(frozen=True)
class PointTask:
    """What a worker needs for one point (picklable)."""

    key: str
    runner: Any
    payload: Any
    metrics: tuple[MetricSpec, ...]
    save_dir: str | None = None
    timeout: float | None = None  #: wall-clock limit of the point in seconds


def metrics_fingerprint(metrics: tuple[MetricSpec, ...]) -> str:
    """A hash of the metric definitions (a stored record is reused only if it matches)."""
    return hashlib.sha256(repr(metrics).encode()).hexdigest()[:12]


def _column(data: np.ndarray, name: str) -> np.ndarray:
    names = data.dtype.names or ()
    if name not in names:
        raise MetricError(f"no recorded signal {name!r} (recorded: {', '.join(names)})")
    return np.asarray(data[name], dtype=float)


def _sample_instants_of(spec: MetricSpec, metadata: Mapping[str, Any] | None) -> tuple:
    """``(period, t0)`` of the sampled component whose instants ``spec.at = "samples"``
    selects: that of ``signal``, else that of a ``reference`` column."""
    components = (metadata or {}).get("components") or {}
    columns = [spec.signal] + ([spec.reference] if isinstance(spec.reference, str) else [])
    names = [c.partition(".")[0] for c in columns]
    for name in names:
        period = (components.get(name) or {}).get("sample_period")
        if period is not None:
            return float(period), float((metadata or {}).get("start") or 0.0)
    if not components:
        raise MetricError("at = 'samples' needs the components' sample periods in the "
                          "run's metadata (a point runner's RunOutcome.metadata['components'])")
    names = list(dict.fromkeys(names))
    raise MetricError(f"at = 'samples': {' and '.join(names)} "
                      f"{'have' if len(names) > 1 else 'has'} no sample period")


def evaluate_metric(spec: MetricSpec, data: np.ndarray,
                    metadata: Mapping[str, Any] | None = None) -> float:
    """Compute the metric ``spec`` on the recorded ``data`` of a run.

    Parameters
    ----------
    spec : MetricSpec
    data : numpy structured array
        With a ``time`` column.
    metadata : mapping, optional
        The run's metadata; ``spec.at = "samples"`` reads the sample period of the
        signal's component from ``metadata["components"]`` and the start from
        ``metadata["start"]``.

    Returns
    -------
    float

    Raises
    ------
    MetricError
        Unknown signal, window not covered by the data, ...
    """
    t = _column(data, "time")
    if spec.kind == "quadratic_cost":
        return _quadratic_cost(spec, data, t)
    x = _column(data, spec.signal)
    if isinstance(spec.reference, str):
        x = x - _column(data, spec.reference)
    elif spec.reference is not None:
        x = x - float(spec.reference)
    fn, _ = METRICS[spec.kind]
    options = dict(spec.options)
    if spec.kind == "divergence_time":
        return float(fn(t, x, **options))
    window = spec.window
    if spec.last is not None:
        if t.size == 0:
            raise MetricError("no samples")
        window = (t[-1] - spec.last, None)  # the run's last point, not its last sample
    if spec.at == "samples":
        t, x = at_sample_instants(t, x, *_sample_instants_of(spec, metadata))
    return float(fn(t, x, window=window, **options))


def _quadratic_cost(spec: MetricSpec, data: np.ndarray, t: np.ndarray) -> float:
    """``quadratic_cost`` of the columns its options name, over its window."""
    opts = dict(spec.options)
    x = np.column_stack([_column(data, name) for name in opts["states"]])
    u = (np.column_stack([_column(data, name) for name in opts["inputs"]])
         if opts["inputs"] else np.zeros((t.size, 0)))
    window = spec.window
    if spec.last is not None:
        if t.size == 0:
            raise MetricError("no samples")
        window = (t[-1] - spec.last, None)
    fn, _ = METRICS["quadratic_cost"]
    return float(fn(t, x, u, opts["Q"], opts["R"] or np.zeros((0, 0)), window=window,
                    input_rule=opts["input_rule"]))


#: Exceptions of a failed point that depend on the machine's speed and load (a
#: wall-clock limit), not on the point: such a point is a failed row, not stored.
WALL_CLOCK_ERRORS = (WallClockFailure, TimeoutError, subprocess.TimeoutExpired)


def _clean(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def compute_point(task: PointTask) -> dict:
    """Run one point and compute its metrics (executed in a worker).

    Never raises for a failing run: an exception becomes ``status = "failed"`` with
    ``reason`` = the exception's type and message.  A failure that depends on the
    wall clock (the point's ``timeout``, the scenario's ``simulation.timeout``, an
    isolated call over its ``isolation_timeout``: :data:`WALL_CLOCK_ERRORS` raised, or
    ``metadata["wall_clock_failure"]`` of the outcome) is a ``"failed"`` record marked
    ``timed_out``, which the sweep does not store.  The point runs supervised
    (:mod:`cosim.runtime.supervisor`, in the main thread of a process that can fork): an FMU
    crashing its process makes a failed record whose reason names the call
    (``plant: fmi2DoStep crashed (SIGSEGV) at t = 0.5``), stored like other failures;
    a point ended by its wall-clock limit while an FMU call hung is a failed record
    marked ``timed_out`` (not stored).  A point process killed by SIGKILL (from outside:
    ``kill -9``, the out-of-memory killer; no FMU's doing) raises :class:`PointKilled`,
    an infrastructure failure as a dead worker is (retried once, never stored).

    Parameters
    ----------
    task : PointTask

    Returns
    -------
    dict
        As :func:`run_point`.
    """
    from cosim.runtime import point_process, supervisor

    if not supervisor.available() or threading.current_thread() is not threading.main_thread():
        return run_point(task)
    start = time.perf_counter()
    process = point_process.current()
    out = (process.call(_run_point_in_child, task) if process is not None
           else supervisor.run(_run_point_in_child, task, quiet=True))
    if out.returned:
        return out.value
    if out.crash is not None and out.exit_code == -signal.SIGKILL:
        e = out.crash.error
        where = f" in {e.component}: {e.call} at t = {format_time(e.time)}" if e is not None else ""
        raise PointKilled(f"the point's process was killed by SIGKILL{where} (from outside: "
                          f"kill -9, the out-of-memory killer)")
    if out.crash is not None:
        reason = out.crash.message
    else:  # the child's watchdog ended it (an FMU call past the limit, a signal)
        reason = out.exit_message or f"the point's process ended with exit code {out.exit_code}"
    record = {
        "key": task.key, "status": "failed", "reason": " ".join(reason.split()),
        "metrics": {m.name: None for m in task.metrics}, "diverged_time": None,
        "wall_time": time.perf_counter() - start, "pid": out.pid,
        "finished_at": time.time(), "fingerprint": metrics_fingerprint(task.metrics),
    }
    if out.crash is None or out.crash.interrupted:  # computed again next time
        record["timed_out"] = True
    return record


class PointKilled(RuntimeError):
    """The supervised process of a point was killed by SIGKILL: an infrastructure
    failure (the sweep retries the point once, then reports ``worker error: ...``)."""


def _run_point_in_child(task: PointTask) -> dict:
    watchdog.EXIT_ON_HANG = True  # a point stuck in an FMU call past its limit ends here
    return run_point(task)


def run_point(task: PointTask) -> dict:
    """Run one point and compute its metrics in this process.

    Never raises for a failing run: an exception becomes ``status = "failed"`` with
    ``reason`` = the exception's type and message; a wall-clock failure is marked
    ``timed_out`` (as in :func:`compute_point`).

    Parameters
    ----------
    task : PointTask

    Returns
    -------
    dict
        ``key, status, reason, metrics (name -> float or None), diverged_time,
        wall_time, pid, finished_at, fingerprint``.
    """
    start = time.perf_counter()
    metrics: dict[str, float | None] = {m.name: None for m in task.metrics}
    diverged_time = None
    timed_out = False
    if multiprocessing.parent_process() is not None:  # a worker: a hung point ends it
        watchdog.EXIT_ON_HANG = True
    try:
        try:
            with watchdog.Deadline(getattr(task, "timeout", None),
                                   on_hang=watchdog.watchdog_policy()):
                outcome = task.runner.run(task.payload, task.save_dir)
        except watchdog.RunTimeout as exc:
            partial = exc.result
            outcome = RunOutcome(None, "failed", partial.message if partial else str(exc))
            timed_out = True
        status, reason = outcome.status, outcome.message
        if status == "ok":
            for spec in task.metrics:
                try:
                    metrics[spec.name] = _clean(evaluate_metric(spec, outcome.data,
                                                                outcome.metadata))
                except MetricError as exc:
                    status, reason = "failed", f"metric {spec.name!r}: {exc}"
                    break
        elif status == "diverged":
            dt = outcome.metadata.get("diverged_time")
            if dt is None and outcome.data is not None and len(outcome.data):
                dt = float(outcome.data["time"][-1])
            diverged_time = _clean(dt) if dt is not None else None
            reason = reason or "diverged"
        elif status == "timeout":  # the scenario's own simulation.timeout
            status, timed_out = "failed", True
        elif status != "failed":
            status, reason = "failed", f"unknown run status {status!r}"
        if status != "ok" and outcome.metadata.get("wall_clock_failure"):
            # e.g. an isolated FMU call over its isolation_timeout (also with
            # on_failure = "diverged"): a failed row, computed again next time
            status, diverged_time, timed_out = "failed", None, True
    except Exception as exc:  # noqa: BLE001 - a failing point is a result, not a crash
        status, timed_out = "failed", isinstance(exc, WALL_CLOCK_ERRORS)
        reason = f"{type(exc).__name__}: {exc}".strip()
        if not str(exc):
            reason += " " + traceback.format_exc(limit=2).splitlines()[-1]
    record = {
        "key": task.key, "status": status, "reason": " ".join(str(reason).split()),
        "metrics": metrics, "diverged_time": diverged_time,
        "wall_time": time.perf_counter() - start, "pid": os.getpid(),
        "finished_at": time.time(), "fingerprint": metrics_fingerprint(task.metrics),
    }
    if timed_out:
        record["timed_out"] = True
    return record
