"""The :class:`Scenario`: an immutable, picklable, validated configuration."""

from __future__ import annotations

import hashlib
import json
import logging
import math
import pathlib
import tomllib
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

from cosim.master import Master
from cosim.master.plan import Plan
from cosim.results.run_result import RunResult, partial_result
from cosim.results.streaming import ResultStream, ResultWriteError
from cosim.results.versions import versions
from cosim.runtime.watchdog import Deadline, RunInterrupted, watchdog_policy
from cosim.ssp.read import SSP_SUFFIXES, read_ssp
from cosim.timing.record import timing_file_name, write_timing_csv

from ..errors import ConfigError, CosimError, UserError
from ..time_format import format_time
from ..toml_errors import integer_too_long
from .build import build_master
from .check import check_scenario
from .overrides import apply_overrides
from .schema import ScenarioSpec, validate

__all__ = ["Scenario", "load_scenario", "versions"]

log = logging.getLogger("cosim.scenario")


def _with_file(exc: ConfigError, file: str | None) -> ConfigError:
    if exc.file or not file:
        return exc
    new = type(exc).__new__(type(exc))
    ConfigError.__init__(new, exc.reason, file=file, key=exc.key, value=exc.value)
    return new


def _encode(obj: Any) -> Any:
    """The document as JSON data; non-finite floats become ``{"__float__": "inf"}``."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return {"__float__": repr(obj)}
    if isinstance(obj, Mapping):
        return {str(k): _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v) for v in obj]
    return obj


def _decode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if set(obj) == {"__float__"}:
            return float(obj["__float__"])
        return {k: _decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    return obj


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


class Scenario:
    """A validated scenario; cheap to create, immutable, picklable.

    Create with :func:`load_scenario` or :meth:`from_dict`: the scenario is checked
    once, from its document and its FMUs' model descriptions (nothing is compiled),
    into the plan every run of it is made on (:mod:`cosim.scenario.check`).
    Components are built afresh for every :meth:`run`, so one scenario can be run many
    times, in any process, with bit-identical results.

    Attributes
    ----------
    file : str or None
        The scenario file.
    base_dir : str
        Directory relative paths are resolved against.
    variant : str or None
        The variant applied (``None``: the base scenario).
    spec : ScenarioSpec
        The validated settings.
    """

    __slots__ = ("_doc", "file", "base_dir", "variant", "spec", "_overrides", "_plan")
    _doc: str
    file: str | None
    base_dir: str
    variant: str | None
    spec: ScenarioSpec
    _overrides: dict[str, Any]
    _plan: Plan  # checked once (cosim.scenario.check); every run is made on it

    def __init__(self, document: Mapping, *, file: str | None = None,
                 base_dir: str | pathlib.Path = ".", variant: str | None = None,
                 overrides: Mapping[str, Any] | None = None) -> None:
        base_dir = str(pathlib.Path(base_dir).resolve())
        try:
            doc = apply_overrides(document, overrides, file)
            spec = validate(doc, file=file, base_dir=base_dir)
            # ports, connections, loops, periods, signals: from the declarations, no compile
            plan = check_scenario(spec, file)
        except ConfigError as exc:
            raise _with_file(exc, file) from None
        except UserError as exc:
            if file and not str(exc).startswith(str(file)):
                exc.args = (f"{file}: {exc}",)
            raise
        object.__setattr__(self, "_doc", json.dumps(_encode(doc)))
        object.__setattr__(self, "file", file)
        object.__setattr__(self, "base_dir", base_dir)
        object.__setattr__(self, "variant", variant)
        object.__setattr__(self, "spec", spec)
        object.__setattr__(self, "_overrides", dict(overrides or {}))
        object.__setattr__(self, "_plan", plan)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Scenario is immutable; use with_overrides()")

    def __reduce__(self):
        return (_restore, (self._doc_raw(), self.file, self.base_dir, self.variant))

    def _doc_raw(self) -> dict:
        return _decode(json.loads(self._doc))

    # ------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, document: Mapping, *, base_dir: str | pathlib.Path = ".",
                  file: str | None = None, overrides: Mapping[str, Any] | None = None) \
            -> Scenario:
        """Validate a scenario given as a dict (the parsed TOML structure)."""
        return cls(document, file=file, base_dir=base_dir, overrides=overrides)

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new scenario with dotted overrides (``{"simulation.stop": 2.0}``) applied."""
        return Scenario(self._doc_raw(), file=self.file, base_dir=self.base_dir,
                        variant=self.variant, overrides=overrides)

    @property
    def document(self) -> dict:
        """The raw scenario document (a copy), overrides applied."""
        return self._doc_raw()

    @property
    def title(self) -> str:
        return self.spec.title or (pathlib.Path(self.file).stem if self.file else "scenario")

    @property
    def label(self) -> str:
        """The run's label in plot legends: the top-level ``label`` (default ``"base"``);
        for a variant, its own ``label`` (default: the variant's name)."""
        return self.spec.label or (self.variant or "base")

    @property
    def variants(self) -> tuple[str, ...]:
        """Names of the variants, in file order."""
        return tuple(self.spec.variants)

    def with_variant(self, name: str) -> Scenario:
        """The scenario with variant ``name`` applied."""
        if name not in self.spec.variants:
            raise ConfigError(f"unknown variant; variants: {', '.join(self.variants) or '(none)'}",
                              file=self.file, key="variants", value=name)
        doc = self._doc_raw()
        doc.pop("variants", None)
        doc.pop("label", None)  # the base run's label; the variant may give its own
        return Scenario(doc, file=self.file, base_dir=self.base_dir, variant=name,
                        overrides=self.spec.variants[name])

    def key(self) -> str:
        """Stable hash (SHA-256 hex) of the resolved configuration."""
        spec = asdict(self.spec)
        spec.pop("label")  # presentation only: keys stay those of scenarios without one
        spec.pop("timeout")  # a wall-clock limit does not change what is computed
        spec["options"].pop("compiled")  # nor the loop (beyond the kernels' tolerance)
        for conn in spec["connections"]:  # keys stay those of scenarios before break_loop
            if not conn["break_loop"]:  # and convert
                del conn["break_loop"]
            if conn["convert"] == "exact":
                del conn["convert"]
            if not conn["effects"]["to_integer"]:
                del conn["effects"]["to_integer"]
        for plot in spec["plots"]:
            for presentation in ("signal_info", "style", "runs"):  # as the label
                plot.pop(presentation)
        for comp in spec["components"]:  # keys stay those of scenarios before local classes
            for k in ("base_dir", "source_digest"):
                if not comp[k]:
                    del comp[k]
            if comp["event_mode"] is not False:  # keys stay those of scenarios before
                del comp["event_mode"]           # event_mode (unset and true: Event Mode)
            comp.pop("isolation_timeout")  # a wall-clock limit, as the run's timeout
            if comp["timing"] is None:  # keys stay those of scenarios before timing models
                del comp["timing"]
        for shared in ("processors", "networks"):
            if not spec[shared]:
                del spec[shared]
        payload = json.dumps(_jsonable(spec), sort_keys=True, default=str)
        return hashlib.sha256(payload.encode()).hexdigest()

    def __repr__(self) -> str:
        v = f", variant={self.variant!r}" if self.variant else ""
        return f"Scenario({self.file or '<dict>'!r}{v})"

    def _repr_html_(self) -> str:
        """Jupyter's display: title, file, time span, components, variants."""
        from cosim.results.display import scenario_html

        return scenario_html(self)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Scenario) and self.key() == other.key()

    def __hash__(self) -> int:
        return hash(self.key())

    # --------------------------------------------------------------------- run
    def build_master(self) -> Master:
        """The :class:`~cosim.master.Master` with freshly built components (FMUs built
        from their sources on first use), made on the plan the scenario was checked
        into when it was made (:mod:`cosim.scenario.check`)."""
        return build_master(self.spec, announce=False,  # said when the scenario was loaded
                            plan=self._plan)

    def run(self, out_dir: str | pathlib.Path | None = None, variant: str | None = None,
            *, plots: bool = True, progress: bool | None = False) -> RunResult:
        """Run the scenario once: the base scenario, or one variant.

        A scenario with variants run this way is *one* run, not the comparison: its
        figures are written with the run's name in the file name (``fig_base.png``,
        ``fig_<variant>.png``) and its label in the title, so that they never replace
        the overlaid figures of :meth:`run_all` (what ``cosim run`` does).

        Parameters
        ----------
        out_dir : path, optional
            If given, write ``result.csv`` / ``result.json`` (``result_<variant>``
            for a variant) and the plots there; a failed run's partial result too.
        variant : str, optional
            Run this variant instead of the base scenario.
        plots : bool
            Draw the scenario's plots into ``out_dir``.
        progress : bool or None
            Show a progress bar on stderr (``None``: when stderr is a terminal and
            ``CI`` is not set; it appears after one second).

        Returns
        -------
        RunResult

        Raises
        ------
        StepFailed, SignalNotFinite, LoopNotConverged
            When ``simulation.on_failure = "error"`` (partial result in ``exc.result``,
            written to ``out_dir`` before raising).
        RunInterrupted, RunTimeout
            SIGINT / SIGTERM / a plain ``KeyboardInterrupt``, the wall-clock limit
            (partial result in ``exc.result``, written before raising).
        """
        if variant is not None:
            return self.with_variant(variant).run(out_dir, plots=plots, progress=progress)
        from cosim.results.run_progress import run_master

        master = self.build_master()
        self._log_start(master)
        stream = None
        if out_dir is not None:
            stream = ResultStream(out_dir, self._stem, self._run_metadata())
            master.stream_results(stream)
        try:
            with Deadline(self.spec.timeout, on_hang=watchdog_policy()):
                result = run_master(master, progress, desc=self.label)
        except CosimError as exc:
            partial = partial_result(exc)
            if partial is not None:
                self._finish(partial, master, out_dir, plots, stream)
            elif stream is not None:
                _give_up(stream, "failed", str(exc))
            raise
        except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, the wall-clock limit
            partial = _interrupted(master, exc, stream)
            if partial is None:
                if stream is not None:
                    _give_up(stream, getattr(exc, "status", "interrupted"), str(exc))
                raise
            self._finish(partial, master, out_dir, False, stream)
            if isinstance(exc, RunInterrupted):
                exc.result = partial
                raise
            # a plain Ctrl-C: the RunInterrupted (a KeyboardInterrupt) that declares it
            interrupted = RunInterrupted(str(exc) or "interrupted")
            interrupted.result = partial
            raise interrupted.with_traceback(exc.__traceback__) from None
        return self._finish(result, master, out_dir, plots, stream)

    def run_all(self, out_dir: str | pathlib.Path | None = None, *,
                plots: bool = True, progress: bool | None = False,
                report: bool = True) -> dict[str, RunResult]:
        """Run the base scenario and every variant, in order: what ``cosim run`` does.

        Returns ``{"base": result, variant: result, ...}``; with ``out_dir``, writes
        ``result.csv`` and ``result_<variant>.csv`` (and ``.json``), the plots
        overlaying all runs, each labelled by its :attr:`label` in the legends, and
        ``report.html`` (:mod:`cosim.results.report`).
        A failing run raises (after writing what it has, the report included); the
        exception's declared :attr:`~cosim.errors.CosimError.results` holds the runs
        completed before it, its :attr:`~cosim.errors.CosimError.result` the failed
        run's partial result.
        """
        results: dict[str, RunResult] = {}
        try:
            for name in ("base",) + self.variants:
                scenario = self if name == "base" else self.with_variant(name)
                results[name] = scenario.run(out_dir, plots=False, progress=progress)
        except CosimError as exc:
            exc.results = dict(results)
            partial = partial_result(exc)
            if out_dir is not None and report and not isinstance(exc, UserError):
                done = dict(results)
                if partial is not None:
                    done[next(n for n in ("base",) + self.variants if n not in results)] = partial
                self.write_report(done, out_dir, error=str(exc))
            raise
        if out_dir is not None and plots and self.spec.plots:
            from cosim.results.plotting import plot_scenario

            plot_scenario(self.spec.plots, self.legend(results), out_dir, title=self.title)
        if out_dir is not None and report:
            self.write_report(results, out_dir)
        return results

    def figure_files(self, run: str | None = None) -> list[str]:
        """File names of the scenario's figures: overlaid (``run=None``, as written by
        :meth:`run_all`) or of the single run ``run`` (as written by :meth:`run`)."""
        single = run is not None and (run != "base" or bool(self.spec.variants))
        return [pathlib.PurePath(p.file).stem + (f"_{run}" if single else "")
                + pathlib.PurePath(p.file).suffix for p in self.spec.plots]

    def write_report(self, results: Mapping[str, RunResult], out_dir: str | pathlib.Path,
                     run: str | None = None, error: str = "") -> pathlib.Path:
        """Write ``out_dir/report.html`` for ``results`` (see :mod:`cosim.results.report`).

        Parameters
        ----------
        results : mapping of str to RunResult
            The runs by name, as :meth:`run_all` returns them.
        out_dir : path
            The output folder.
        run : str, optional
            The single run shown (its figures are embedded), else the overlaid figures.
        error : str
            The error that stopped the runs.

        Returns
        -------
        pathlib.Path
        """
        from cosim.results.report import write_run_report

        out = pathlib.Path(out_dir)
        return write_run_report(self, results, out, [out / f for f in self.figure_files(run)],
                                error=error)

    def legend(self, results: Mapping[str, RunResult]) -> dict[str, RunResult]:
        """``results`` (keyed by run name) keyed by legend label (the name added when
        two runs share a label)."""
        legend: dict[str, RunResult] = {}
        for name, r in results.items():
            label = self.label if name == "base" else self.with_variant(name).label
            legend[label if label not in legend else f"{label} ({name})"] = r
        return legend

    def _log_start(self, master) -> None:
        o = self.spec.options
        log.info("%s: %d steps of %g s, t = %g .. %g; components: %s", self.label, o.n_steps,
                 o.step, o.start, o.start + o.n_steps * o.step,
                 "; ".join(f"{c.name} ({c.kind} {pathlib.Path(c.target).name}"
                           + (f", period {c.sample_period:g} s" if c.sample_period else "")
                           + ")" for c in self.spec.components))
        log.debug("%s: evaluation order %s", self.label, master.evaluation_order)

    @property
    def _stem(self) -> str:
        return "result" if self.variant is None else f"result_{self.variant}"

    def _run_metadata(self) -> dict:
        return {
            "scenario": self.file, "title": self.title, "variant": self.variant,
            "label": self.label,
            "key": self.key(), "overrides": _jsonable(self._overrides),
            "parameters": {c.name: _jsonable(dict(c.parameters)) for c in self.spec.components},
            "config": _jsonable(asdict(self.spec)), "versions": versions(),
        }

    def _finish(self, result: RunResult, master, out_dir, plots: bool,
                stream: ResultStream | None = None) -> RunResult:
        from cosim.components.signals import signal_info_of

        result.metadata.update(self._run_metadata())
        _name_classes_as_written(result.metadata, self.spec)
        result.metadata["signals"] = {
            col: i.to_dict() for col, i in signal_info_of(master.components, result.names).items()}
        if out_dir is not None:
            if master.timing_schedules:  # the per-sample timing, beside result.csv
                pathlib.Path(out_dir).mkdir(parents=True, exist_ok=True)
                write_timing_csv(master.timing_schedules,
                                 pathlib.Path(out_dir) / timing_file_name(self._stem))
            if stream is not None:
                try:
                    stream.finish(result.metadata)
                except ResultWriteError as exc:
                    _give_up(stream, "failed", str(exc))
                    raise
                csv_path = stream.csv_path
            else:
                csv_path = result.write(out_dir, self._stem)
            log.info("%s: %s; wrote %s and %s.json", self.label, result.summary(), csv_path,
                     self._stem)
            if plots and self.spec.plots and len(result.data):
                from cosim.results.plotting import plot_scenario

                single = self.variant is not None or bool(self.spec.variants)
                plot_scenario(self.spec.plots, {self.label: result}, out_dir, title=self.title,
                              suffix=f"_{self.variant or 'base'}" if single else "",
                              title_suffix=f" [{self.label} only]" if single else "")
        return result


def _name_classes_as_written(metadata: dict, spec) -> None:
    """A class component's ``type`` is the scenario's ``class`` string (``mypd:PD``,
    ``controllers.smc:SlidingModeController``), not the module it was loaded as (a class
    beside the scenario is loaded under a private module name)."""
    components = metadata.get("components", {})
    for c in spec.components:
        if c.kind == "class" and c.name in components:
            components[c.name]["type"] = c.target


def _interrupted(master, exc: BaseException, stream: ResultStream | None) -> RunResult | None:
    """The partial result of a run stopped by ``exc`` (status ``interrupted``/``timeout``)."""
    try:
        result = master.result()
    except CosimError:  # not initialized yet
        return None
    status = getattr(exc, "status", "interrupted")
    reached = float(result.time[-1]) if len(result.data) else None
    if reached is None and stream is not None and result.rows:  # rows not kept in memory
        stream.write_pending()
        reached = stream.last_time
    message = str(exc) or status
    if reached is not None:
        message += f" at t = {format_time(reached, master.options.step)} s"
    result.status, result.message = status, message
    result.metadata.update(status=status, message=message, failure_time=reached)
    return result


def _give_up(stream: ResultStream, status: str, message: str) -> None:
    """Finish ``stream`` after a failure, keeping what it has (best effort)."""
    try:
        stream.finish({"status": status, "message": message})
    except ResultWriteError:
        pass


def _restore(doc: dict, file: str | None, base_dir: str, variant: str | None) -> Scenario:
    return Scenario(doc, file=file, base_dir=base_dir, variant=variant)


def load_scenario(path: str | pathlib.Path, overrides: Mapping[str, Any] | None = None) \
        -> Scenario:
    """Read, validate and return a scenario file.

    Parameters
    ----------
    path : path
        TOML scenario file; relative paths inside it are relative to its directory.
        An SSP system (``.ssp`` archive or ``.ssd`` file) is read as the scenario it
        describes (:func:`cosim.ssp.read.read_ssp`, ``docs/ssp.md``).
    overrides : mapping, optional
        Dotted overrides ``{"simulation.stop": 2.0}`` applied before validation.

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        Unreadable file, TOML syntax error, or any schema mistake (naming the
        file, the key and the value).
    """
    p = pathlib.Path(path)
    if p.suffix.lower() in SSP_SUFFIXES:  # an SSP system (docs/ssp.md)
        imported = read_ssp(p)
        return Scenario(imported.doc, file=str(p), base_dir=imported.base_dir,
                        overrides=overrides)
    try:
        with open(p, "rb") as fh:
            doc = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError("no such scenario file", file=str(p)) from None
    except OSError as exc:
        raise ConfigError(f"cannot read the scenario file: {exc.strerror}", file=str(p)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}", file=str(p)) from None
    except ValueError as exc:    # an integer literal too long to convert
        raise ConfigError(integer_too_long(exc), file=str(p)) from None
    return Scenario(doc, file=str(p), base_dir=p.parent, overrides=overrides)
