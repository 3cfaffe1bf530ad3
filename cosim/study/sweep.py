"""The sweep: grid, store, execution, critical search, outputs.

>>> from cosim.study import load_sweep                     # doctest: +SKIP
>>> result = load_sweep("scenarios/x_sweep.toml").run("out", workers=2)  # doctest: +SKIP
>>> result.rows[0]["status"], result.critical[0]["result"].status       # doctest: +SKIP

Run steps:

1. expand the grid (:func:`cosim.study.grid.expand_grid`) and resolve each point
   through the runner (``prepare``: the resolved run and its key); a point whose
   overrides are rejected (an invalid value: any exception) is a failed row;
2. look every key up in the store (``DIR/points``); run only the missing ones, on the
   executor, storing each record as soon as it arrives (atomic) and appending a line
   to ``DIR/runs.log``; tasks lost with a dead worker (the pool breaks, the cluster
   loses them) are retried once each on their own, then reported as failed rows with
   ``worker error: ...`` and not stored, so that a rerun retries them;
3. for each line (variant x the other axes) bracket the critical value on the grid
   and bisect in ``log(h)``; the searches of all lines advance together, one round of
   parallel runs per bisection step, through the same store;
4. write ``summary.csv``, ``critical.json``, ``critical.csv``, ``refinement.csv``,
   the plots and ``sweep.json``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import open_append
from ..errors import ConfigError
from .adapter import ScenarioRunner, load_base_scenario
from .check import check_sweep
from .config import SweepConfig, read_sweep_config
from .critical import CriticalResult, LogBisection, bracket_on_grid
from .executors import Executor, make_executor
from .grid import GridPoint, expand_grid, resolve_overrides
from .lock import acquire as acquire_lock
from .lock import release as release_lock
from .outputs import write_outputs
from .points import (
    FunctionRunner,
    PointTask,
    compute_point,
    metrics_fingerprint,
    overrides_key,
    saved_run_whole,
)
from .progress import make_progress
from .provenance import code_fingerprint
from .reasons import failure_text
from .replicate_rows import aggregate_row, probability_columns, with_seeds
from .replicates import replicate_seeds, stat_columns
from .runners import is_point_runner
from .store import PointStore

_logger = logging.getLogger("cosim.study")

__all__ = ["Sweep", "SweepResult", "load_sweep"]


@dataclass
class SweepResult:
    """Outcome of :meth:`Sweep.run`.

    Attributes
    ----------
    config : SweepConfig
    columns : list of str
        Columns of the summary table.
    rows : list of dict
        One row per grid point, in grid order (also as :attr:`table`, a structured
        array).
    critical : list of dict
        One entry per criterion and line: ``criterion_name``, ``criterion``,
        ``line``, ``variant``, ``others`` (the other axes' values), ``result``
        (:class:`~cosim.study.critical.CriticalResult`).
    refinement : list of dict
        The bisection runs (same columns as ``rows``, index = -1).
    out_dir : Path
    n_computed, n_reused : int
        Runs computed in this call, records found in the store.
    n_corrupt : int
        Stored records found corrupt (edited, damaged, incomplete) and recomputed; each
        is listed in ``runs.log``.
    executor : str
    wall_time : float
    """

    config: SweepConfig
    columns: list[str]
    rows: list[dict]
    critical: list[dict]
    refinement: list[dict]
    out_dir: Path
    n_computed: int = 0
    n_reused: int = 0
    executor: str = ""
    wall_time: float = 0.0
    n_corrupt: int = 0
    #: with ``[replicates]``: one row per replicate run (grid and bisection), with its
    #: ``replicate`` number (``replicates.csv``)
    replicate_rows: list[dict] = field(default_factory=list)

    @property
    def table(self) -> np.ndarray:
        """The summary table as a numpy structured array (one record per grid point).

        Numeric columns are ``float`` (``nan`` where a metric has no value),
        ``meets_*`` columns ``bool``, the others (variant, string axes, status,
        reason, key) ``object``.
        """
        dtype: list[tuple[str, type]] = []
        for c in self.columns:
            values = [r[c] for r in self.rows]
            if c.startswith("meets_"):
                dtype.append((c, bool))
            elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
                dtype.append((c, float))
            else:
                dtype.append((c, object))
        return np.array([tuple(r[c] for c in self.columns) for r in self.rows], dtype=dtype)

    def plot(self, metric: str | None = None, x: str | None = None, *,
             where: dict | None = None, variants: Sequence[str] | None = None,
             logy: bool = True, title: str | None = None):
        """The figure of ``metric`` against axis ``x`` (as ``cosim sweep`` draws its
        ``[[plot]]`` tables; in a notebook it displays inline, nothing is saved).

        Parameters
        ----------
        metric : str, optional
            A metric's name (default: the first ``[[plot]]``'s, else the first metric).
        x : str, optional
            An axis key (default: the first ``[[plot]]``'s, else the criterion's axis,
            else the first axis).
        where : dict, optional
            Axis key -> value: only the rows with these values.
        variants : sequence of str, optional
            Only these variants.
        logy : bool
            Log y axis (when every value is positive).
        title : str, optional
            Default: the sweep's description.

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        ConfigError
            An unknown metric or axis, naming the known ones.
        """
        from .config import PlotSpec
        from .plots import metric_figure

        cfg = self.config
        first = cfg.plots[0] if cfg.plots else None
        metric = metric or (first.metric if first else cfg.metrics[0].name)
        default_x = cfg.critical.axis if cfg.critical else cfg.axis_keys[0]
        x = x or (first.x if first else default_x)
        names = [m.name for m in cfg.metrics]
        if metric not in names:
            raise ConfigError(f"not a metric of the sweep (metrics: {', '.join(names)})",
                              key="metric", value=metric)
        if x not in cfg.axis_keys:
            raise ConfigError(f"not an axis of the sweep (axes: {', '.join(cfg.axis_keys)})",
                              key="x", value=x)
        spec = PlotSpec(metric, x, f"{metric}.png", logy, title, tuple((where or {}).items()),
                        None if variants is None else tuple(variants))
        return metric_figure(self, spec)[0]

    def to_pandas(self):
        """The summary table as a :class:`pandas.DataFrame` (one row per grid point).

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        cosim.errors.MissingDependency
            pandas is not installed (it is optional: ``pip install pandas``).
        """
        from cosim.results.run_result import _pandas

        return _pandas("SweepResult.to_pandas()").DataFrame(self.rows, columns=self.columns)

    def to_xarray(self):
        """The summary table as an :class:`xarray.Dataset` over the grid: dimensions
        ``variant`` and one per axis group, the axes' values as coordinates, each
        metric a variable with its ``units`` (:mod:`cosim.study.datasets`).

        Returns
        -------
        xarray.Dataset

        Raises
        ------
        cosim.errors.MissingDependency
            xarray is not installed (it is optional: the ``xarray`` extra).
        """
        from .datasets import sweep_dataset

        return sweep_dataset(self)

    def __repr__(self) -> str:
        from cosim.results.display import sweep_text

        return sweep_text(self)

    def _repr_html_(self) -> str:
        """Jupyter's display: counts, axes, metrics, critical values."""
        from cosim.results.display import sweep_html

        return sweep_html(self)

    def count(self, status: str) -> int:
        """Number of grid rows with ``status``."""
        return sum(r["status"] == status for r in self.rows)

    @property
    def all_failed(self) -> bool:
        """Whether every grid point failed (``cosim sweep`` then exits with code 1)."""
        return bool(self.rows) and self.count("failed") == len(self.rows)

    def summary_line(self) -> str:
        """One line for the terminal: the points ok, diverged and failed, with the most
        frequent reasons of the failed ones (:mod:`cosim.study.reasons`), the runs
        computed and reused, the executor, the wall time, the critical values."""
        crit = ""
        if len(self.critical) > 4:  # a count, the values are in critical.csv
            n = {s: sum(c["result"].status == s for c in self.critical)
                 for s in ("bracketed", "all", "none")}
            crit = (f"; critical values of {len(self.critical)} lines: {n['bracketed']} "
                    f"bracketed, {n['all']} met on the whole grid, {n['none']} not met "
                    f"(critical.csv)")
        elif self.critical:
            parts = []
            several = len(self.config.criteria) > 1
            for c in self.critical:
                r: CriticalResult = c["result"]
                value = "none" if r.critical is None else (
                    f">= {r.critical:.4g}" if r.status == "all" else f"{r.critical:.4g}")
                name = f"[{c['criterion_name']}] " if several else ""
                parts.append(f"{name}{c['line']}: {value}")
            crit = "; critical " + ", ".join(parts)
        corrupt = (f" ({self.n_corrupt} corrupt stored points recomputed, see runs.log)"
                   if self.n_corrupt else "")
        return (f"sweep {self.config.name}: {len(self.rows)} points "
                f"({self.count('ok')} ok, {self.count('diverged')} diverged, "
                f"{failure_text(self.rows)}), {self.n_computed} computed, "
                f"{self.n_reused} reused{corrupt}, {self.executor}, {self.wall_time:.1f} s{crit}; "
                f"results in {self.out_dir}")


@dataclass
class Sweep:
    """A sweep: its configuration and the runner of its points.

    Parameters
    ----------
    config : SweepConfig
    runner : Runner
        Turns a point's overrides into a run (default for :func:`load_sweep`:
        :class:`cosim.study.adapter.ScenarioRunner` of the base scenario).
    """

    config: SweepConfig
    runner: Any
    _fingerprint: str = field(init=False, repr=False)
    _checked: bool = field(init=False, repr=False, default=False)

    def __post_init__(self) -> None:
        # a stored record is reused only when computed with the same metrics by the
        # same code (see cosim.study.provenance)
        self._fingerprint = f"{metrics_fingerprint(self.config.metrics)}-{code_fingerprint()}"

    def points(self) -> list[GridPoint]:
        """The grid points in table order."""
        return expand_grid(self.config)

    def check(self) -> None:
        """Check the sweep against its base scenario before anything runs.

        Every point's overrides against the scenario schema and every metric's
        signals against the recorded columns (:mod:`cosim.study.check`); a sweep of a
        point function (``runner``) has no scenario to check against.  Done once per
        sweep (:func:`load_sweep` and :meth:`run` call it).

        Raises
        ------
        ConfigError
            Naming the sweep file, the field (``axis[1].key``, ``metric[0].signal``,
            ...) and its value.
        """
        if self._checked:
            return
        if isinstance(self.runner, ScenarioRunner):
            check_sweep(self.config, load_base_scenario(self.runner.base), self.points())
        self._checked = True

    def run(self, out_dir: str | Path, *, workers: int | None = None, client: Any = None,
            progress: bool | None = None, timeout: float | None = None) -> SweepResult:
        """Run what is missing and write the outputs.

        Parameters
        ----------
        out_dir : str or Path
            Output directory; its ``points/`` store makes reruns incremental.
        workers : int, optional
            Local processes (``1``: serial; default: one per core).
        client : dask.distributed.Client, optional
            Run on this Dask cluster instead.
        progress : bool, optional
            Show the progress bar (default: on a terminal outside CI).
        timeout : float, optional
            Wall-clock limit per point in seconds: a point over it is a failed row
            ``timeout after X s`` (not stored, so a rerun computes it again); a worker
            stuck in an FMU call is ended and replaced.

        Returns
        -------
        SweepResult
            ``all_failed`` when every grid point failed (``cosim sweep`` exits with 1).

        Raises
        ------
        ConfigError
            The sweep does not fit its base scenario (:meth:`check`); nothing is run
            or written.
        """
        start = time.perf_counter()
        self.check()  # an invalid sweep writes nothing and runs nothing
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        lock = acquire_lock(out)   # one sweep per folder (OutputLocked names the holder)
        try:
            state = _RunState(self, PointStore(out / "points"), out / "runs.log", progress)
            state.timeout = timeout
            with make_executor(workers, client) as executor:
                rows = state.run_grid(self.points(), executor)
                critical, refinement = state.run_critical(self.points(), rows, executor)
            result = SweepResult(self.config, _columns(self.config), rows, critical,
                                 refinement, out, state.n_computed, state.n_reused,
                                 executor.description, time.perf_counter() - start,
                                 n_corrupt=len(state.corrupt),
                                 replicate_rows=state.replicate_rows)
            write_outputs(result)
        finally:
            release_lock(lock)
        return result


def load_sweep(path: str | Path) -> Sweep:
    """Read a sweep file and bind it to its base scenario (or its point function).

    A ``runner = "module:function"`` sweep runs ``function(overrides: dict)``, which
    returns a structured array (``time`` and signal columns) or a
    :class:`~cosim.study.points.RunOutcome`; the module must be importable by the
    workers and the function declared with :func:`cosim.study.point_runner`.

    Parameters
    ----------
    path : str or Path
        The sweep TOML.

    Returns
    -------
    Sweep

    Raises
    ------
    ConfigError
        An invalid sweep file (message names file, key, value), also one that does
        not fit its base scenario (:meth:`Sweep.check`: an axis key the scenario does
        not have, a value it refuses at some point, a metric on a signal it does not
        record).
    """
    config = read_sweep_config(path)
    if config.runner is not None:
        return Sweep(config, FunctionRunner(_import_function(config)))
    load_base_scenario(str(config.base))  # a broken base scenario is an error, not N failed rows
    sweep = Sweep(config, ScenarioRunner(str(config.base)))
    sweep.check()  # a mistyped axis key or metric signal too
    return sweep


def _import_function(config: SweepConfig):
    """The point function of ``runner``: beside the sweep file first, then installed.

    A function from a local file is returned as a picklable
    :class:`~cosim.code.references.LocalFunction`, resolved again in each worker.
    """
    from cosim.code.references import LocalFunction, resolve

    runner = config.runner
    assert runner is not None  # called for a sweep file that names a runner
    base_dir = Path(config.file).resolve().parent
    try:
        ref = resolve(runner, base_dir, "runner")
    except ConfigError as exc:
        raise ConfigError(f"cannot import the point function: {exc.reason}",
                          file=str(config.file), key="runner",
                          value=runner) from None
    if not is_point_runner(ref.obj):
        raise ConfigError("not a declared point runner: a sweep file may name only functions "
                          "decorated with @cosim.study.point_runner (docs/study.md)",
                          file=str(config.file), key="runner", value=runner)
    return LocalFunction(runner, str(base_dir)) if ref.file else ref.obj


def _columns(config: SweepConfig) -> list[str]:
    rep = config.replicates
    cols = ["index", "variant", *config.axis_keys]
    for m in config.metrics:
        cols += [m.name] + (stat_columns(m.name, rep) if rep is not None else [])
    cols += [crit.column for crit in config.criteria]
    if rep is not None:
        cols += [c for crit in config.criteria if crit.probability is not None
                 for c in probability_columns(crit)]
        cols.append("replicates_ok")
    return cols + ["status", "reason", "diverged_time", "key"]


class _RunState:
    """Bookkeeping of one :meth:`Sweep.run` call."""

    def __init__(self, sweep: Sweep, store: PointStore, log: Path, progress: bool | None):
        self.sweep = sweep
        self.config = sweep.config
        self.store = store
        self.log = log
        self.progress = progress
        self.n_computed = 0
        self.n_reused = 0
        self.corrupt: dict[str, str] = {}
        self.timeout: float | None = None
        self.replicate_rows: list[dict] = []

    # -- resolving and running -------------------------------------------------
    def _prepare(self, overrides: tuple) -> tuple[str, Any, str | None]:
        try:
            key, payload = self.sweep.runner.prepare(dict(overrides))
            return key, payload, None
        except Exception as exc:  # noqa: BLE001 - an invalid point is a failed row
            return "invalid-" + overrides_key(dict(overrides)), None, f"{type(exc).__name__}: {exc}"

    def _records(self, override_sets: list[tuple], executor: Executor, desc: str) -> list[dict]:
        """Records for each set of overrides: stored ones, then the missing ones run."""
        prepared = [self._prepare(ov) for ov in override_sets]
        records: dict[str, dict] = {}
        tasks: dict[str, PointTask] = {}
        save = self.config.save_runs
        for key, payload, error in prepared:
            if error is not None:
                records[key] = _failed_record(key, " ".join(error.split()), self._fp)
            elif key not in records and key not in tasks:
                stored = self.store.get(key, self._fp)
                if key in self.store.corrupt and key not in self.corrupt:
                    self._log_corrupt(key, self.store.corrupt[key])
                save_dir = str(self.store.root.parent / "runs" / key) if save else None
                if stored is not None and (save_dir is None or saved_run_whole(save_dir)):
                    records[key] = stored
                    self.n_reused += 1
                else:  # missing (or its full result is asked for and was not saved)
                    tasks[key] = PointTask(key, self.sweep.runner, payload,
                                           self.config.metrics, save_dir, self.timeout)
        todo = list(tasks.values())
        if todo:
            bar = make_progress(len(todo), desc, self.progress, leave=desc == "sweep")
            try:
                lost = self._execute(todo, executor, records, bar, final=False)
                for task in lost:  # a dead worker loses every pending task: retry each alone
                    self._execute([task], executor, records, bar, final=True)
            finally:
                bar.close()
        return [records[key] for key, _, _ in prepared]

    def _execute(self, todo: list[PointTask], executor: Executor, records: dict, bar,
                 final: bool) -> list[PointTask]:
        """Run ``todo``; store each record as it arrives; return the tasks lost to the
        infrastructure (recorded as failed rows, never stored, when ``final``)."""
        lost = []
        started = time.perf_counter()
        for i, record, error in executor.imap_unordered(compute_point, todo):
            if error is not None:
                lost.append(todo[i])
                if not final:
                    continue
                reason = f"worker error: {type(error).__name__}: {error}"
                if self.timeout is not None and time.perf_counter() - started >= self.timeout:
                    reason = (f"timeout after {self.timeout:g} s (the FMU call did not "
                              f"return; the worker was replaced)")
                record = _failed_record(todo[i].key, reason, self._fp)
            elif record.pop("timed_out", False):  # a failed row, computed again next time
                pass
            else:
                record["fingerprint"] = self._fp  # this process's metrics and code
                self.store.put(record)
                self._log(record)
                self.n_computed += 1
            records[record["key"]] = record
            bar.update(1)
        return lost

    @property
    def _fp(self) -> str:
        return self.sweep._fingerprint

    def _log_corrupt(self, key: str, reason: str) -> None:
        self.corrupt[key] = reason
        _logger.warning("stored point %s is corrupt (%s): recomputed", key, reason)
        with open_append(self.log) as f:  # a symlink there is replaced
            f.write(f"{time.time():.6f} corrupt {key} {reason}: recomputed\n")

    def _log(self, record: dict) -> None:
        with open_append(self.log) as f:  # a symlink there is replaced
            f.write(f"{record['finished_at']:.6f} computed {record['key']} {record['status']} "
                    f"pid={record['pid']} wall={record['wall_time']:.3f}s\n")

    def _row(self, point: GridPoint, record: dict, index: int | None = None,
             axis_values: Iterable | None = None) -> dict:
        row: dict[str, Any] = {"index": point.index if index is None else index,
                               "variant": point.variant}
        row.update(zip(self.config.axis_keys, point.axis_values if axis_values is None
                       else axis_values, strict=True))
        for m in self.config.metrics:
            v = record["metrics"].get(m.name)
            row[m.name] = math.nan if v is None else v
        for crit in self.config.criteria:
            row[crit.column] = record["status"] == "ok" and crit.passes(row[crit.metric])
        row["status"] = record["status"]
        row["reason"] = record["reason"]
        dt = record.get("diverged_time")
        row["diverged_time"] = math.nan if dt is None else dt
        row["key"] = record["key"]
        return row

    def run_grid(self, points: list[GridPoint], executor: Executor) -> list[dict]:
        rep = self.config.replicates
        if rep is None:
            records = self._records([p.overrides for p in points], executor, "sweep")
            return [self._row(p, r) for p, r in zip(points, records, strict=True)]
        sets = [with_seeds(p.overrides, replicate_seeds(rep, r))
                for p in points for r in range(rep.count)]
        records = self._records(sets, executor, "sweep")
        rows = []
        for j, p in enumerate(points):
            recs = records[j * rep.count:(j + 1) * rep.count]
            reps = [self._row(p, rec) | {"replicate": r} for r, rec in enumerate(recs)]
            self.replicate_rows += reps
            rows.append(aggregate_row(self.config, self._row(p, recs[0]), reps))
        return rows

    # -- critical value ----------------------------------------------------------
    def run_critical(self, points: list[GridPoint], rows: list[dict],
                     executor: Executor) -> tuple[list[dict], list[dict]]:
        keys = self.config.axis_keys
        entries, searches = [], {}
        for crit in self.config.criteria:
            ax = keys.index(crit.axis)
            lines: dict[tuple, list[int]] = {}
            for p in points:
                lines.setdefault(p.line(keys, crit.axis), []).append(p.index)
            for line, idx in lines.items():
                values = [points[i].axis_values[ax] for i in idx]
                br = bracket_on_grid(values, [rows[i][crit.column] for i in idx])
                bad = [rows[i]["status"] for i in idx if rows[i]["status"] != "ok"]
                if br.status == "none" and bad:
                    br = dataclasses.replace(br, message=(
                        f"{br.message} ({bad.count('failed')} failed and "
                        f"{bad.count('diverged')} diverged of {len(idx)} runs)"))
                entries.append({"line": _line_name(line, self.config, crit.axis),
                                "variant": line[0], "crit": crit, "grid": br,
                                "others": dict(zip([k for k in keys if k != crit.axis],
                                                   line[1:], strict=True)),
                                "representative": points[idx[0]]})
                if br.status == "bracketed":
                    assert br.lower is not None and br.upper is not None  # both known
                    searches[len(entries) - 1] = LogBisection(
                        br.lower, br.upper, crit.rtol, crit.quantum, crit.max_runs,
                        crit.divisor_of)
        refinement = self._bisect(entries, searches, executor)
        out = []
        for i, e in enumerate(entries):
            br, crit = e["grid"], e["crit"]
            res = searches[i].result(br.message) if i in searches else br.unrefined(crit.rtol)
            out.append({"line": e["line"], "variant": e["variant"], "others": e["others"],
                        "criterion_name": crit.name, "criterion": crit.describe(),
                        "axis": crit.axis, "result": res})
        return out, refinement

    def _bisect_replicates(self, entries, searches, round_, sets, axis_values, executor,
                           n_round, refinement, seen) -> None:
        """One bisection round with replicates: each candidate runs its replicates in
        batches of ``count`` until the criterion is decided at its confidence (or
        ``max_replicates`` is reached: then the point estimate decides)."""
        rep = self.config.replicates
        assert rep is not None  # called only for a sweep with replicates
        state = [{"i": i, "h": h, "vals": vals, "base": ov, "reps": []}
                 for (i, h), vals, ov in zip(round_, axis_values, sets, strict=True)]
        open_ = state
        batch = 0
        while open_:
            batch += 1
            runs = [(st, r) for st in open_
                    for r in range(len(st["reps"]), len(st["reps"]) + rep.count)]
            records = self._records([with_seeds(st["base"], replicate_seeds(rep, r))
                                     for st, r in runs], executor,
                                    f"critical period, bisection round {n_round}"
                                    + (f", replicates batch {batch}" if batch > 1 else ""))
            for (st, r), record in zip(runs, records, strict=True):
                st["reps"].append(self._row(entries[st["i"]]["representative"], record, -1,
                                            st["vals"]) | {"replicate": r})
            still = []
            for st in open_:
                crit = entries[st["i"]]["crit"]
                first = st["reps"][0]
                row = aggregate_row(self.config, dict(first), st["reps"])
                undecided = row.get(f"decided_{crit.name}") is False
                if undecided and len(st["reps"]) < _replicates_needed(crit, rep.count):
                    still.append(st)
                    continue
                searches[st["i"]].update(st["h"], row[crit.column])
                if row["key"] not in seen:
                    seen[row["key"]] = row
                    refinement.append(row)
                    self.replicate_rows += st["reps"]
            open_ = still

    def _bisect(self, entries, searches, executor) -> list[dict]:
        variants = {v.name: v for v in self.config.variants}
        keys = self.config.axis_keys
        refinement: list[dict] = []
        seen: dict[str, dict] = {}
        n_round = 0
        while True:   # until no search asks for a value
            n_round += 1
            round_ = []
            for i, s in searches.items():
                h = s.next_value()
                if h is not None:
                    round_.append((i, float(f"{h:.12g}")))
            if not round_:
                return refinement
            sets, axis_values = [], []
            for i, h in round_:
                rep: GridPoint = entries[i]["representative"]
                vals = list(rep.axis_values)
                vals[keys.index(entries[i]["crit"].axis)] = h
                axis_values.append(vals)
                sets.append(resolve_overrides(self.config, variants[rep.variant],
                                              dict(zip(keys, vals, strict=True))))
            if self.config.replicates is not None:
                self._bisect_replicates(entries, searches, round_, sets, axis_values,
                                        executor, n_round, refinement, seen)
                continue
            records = self._records(sets, executor, f"critical period, bisection round {n_round}")
            for (i, h), vals, record in zip(round_, axis_values, records, strict=True):
                row = self._row(entries[i]["representative"], record, -1, vals)
                searches[i].update(h, row[entries[i]["crit"].column])
                if record["key"] not in seen:  # one row per run (criteria may share runs)
                    seen[record["key"]] = row
                    refinement.append(row)


def _replicates_needed(crit, count: int) -> int:
    """The most replicates a bisection point of ``crit`` runs while undecided."""
    return max(count, crit.max_replicates if crit.max_replicates is not None else 4 * count)


def _failed_record(key: str, reason: str, fingerprint: str) -> dict:
    return {"key": key, "status": "failed", "reason": reason, "metrics": {},
            "diverged_time": None, "wall_time": 0.0, "pid": None, "finished_at": time.time(),
            "fingerprint": fingerprint}


def _line_name(line: tuple, config: SweepConfig, x_axis: str) -> str:
    others = [a for a in config.axes if a.key != x_axis]
    shown = {a.key for a in config.labelled_axes()}
    parts = [str(line[0])] + [f"{a.title}={a.label(v)}"
                              for a, v in zip(others, line[1:], strict=True)
                              if a.key in shown]
    return ", ".join(parts)

