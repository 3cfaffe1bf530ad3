"""The :class:`Master`: set-up, stepping under the caller's control, rollback, results.

The master checks its configuration into a :class:`~cosim.master.plan.Plan` when it is
made; :meth:`Master.initialize` sets the components up and makes the run's
:class:`~cosim.master.snapshot.RunState` and its engine
(:class:`~cosim.master.compiled.CompiledStepper`); :meth:`Master.advance` runs the
engine over the points asked for and turns a
failure into the run's outcome (see :mod:`cosim.master` for the semantics).
"""

from __future__ import annotations

import functools
import logging
import time as _time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Concatenate, ParamSpec, TypeVar, cast

from cosim.code.references import class_label
from cosim.components.component import Component
from cosim.results.recording import Recorder
from cosim.results.run_result import RunResult
from cosim.results.streaming import ResultStream
from cosim.timing import SampleSchedule, TimingConfig

from ..errors import (
    CosimError,
    FMUTerminated,
    RollbackNotSupported,
    StepFailed,
    WallClockFailure,
)
from ..time_format import step_resolution
from .columns import make_recorder, recorded_signals, signal_names
from .compiled import CompiledStepper, make_stepper
from .conversions import explain_conversion
from .loop import Diverged, RunFailure, RunTerminated
from .options import Connection, MasterOptions
from .plan import Plan, announce_timing, check_plan_fits, make_plan
from .snapshot import MasterSnapshot, RunState, free_states

__all__ = ["Master"]

log = logging.getLogger(__name__)

P = ParamSpec("P")
R = TypeVar("R")


def _times_at_step_resolution(method: Callable[Concatenate[Master, P], R]) \
        -> Callable[Concatenate[Master, P], R]:
    """The messages made during ``method`` print times to the step's resolution
    (:mod:`cosim.time_format`: ``t = 5.373`` for a step of 1 ms)."""

    @functools.wraps(method)
    def wrapper(self: Master, *args: P.args, **kwargs: P.kwargs) -> R:
        with step_resolution(self.options.step):
            return method(self, *args, **kwargs)

    return cast("Callable[Concatenate[Master, P], R]", wrapper)  # (functools.wraps: untyped)


class Master:
    """Couples components through connections and steps them at fixed points.

    Parameters
    ----------
    components : sequence of Component
        The components (names unique); declaration order breaks ties in the
        evaluation order.
    connections : sequence of Connection
        Each input is connected at most once; every unconnected input needs a
        start value.
    options : MasterOptions
        Simulation settings.
    computation_delay : mapping of str to int, optional
        Computation delay in samples, per component name.
    input_start : mapping of str to float, optional
        Start values of inputs by ``component.port`` (override the component's own).
    jitter : mapping of str to (int, int), optional
        Sample-time jitter per component name: ``(J, seed)``; the component's instants
        are ``n_k = k*m + j_k`` with ``j_0 = 0`` and ``j_k`` uniform in ``0..J``
        (``J < m``) drawn from ``numpy.random.default_rng(seed)``; it is stepped with
        the variable step ``(n_{k+1} - n_k)*H``.
    timing : TimingConfig, optional
        Timing models per sampled component, shared processors and networks
        (:mod:`cosim.timing`; ``docs/master.md``, "Timing models").
    announce : bool, optional
        Log how the timing models' actuation instants between communication points
        are applied (one line per timed component, logger ``cosim.master.plan``;
        :class:`cosim.Scenario` says it when loaded, not at every run).
    plan : Plan, optional
        The plan made from these settings and these components' declarations (by
        :func:`~cosim.master.plan.make_plan`, e.g. when a scenario was checked): used
        as it is, not made again (:func:`~cosim.master.plan.check_plan_fits` checks
        that the components have its names and ports).

    Raises
    ------
    ConfigError
        Unknown component or port, input connected twice, unconnected input
        without start value, non-divisible period.
    AlgebraicLoopError
        Direct feedthrough forms a loop and the loop solver is disabled.

    Notes
    -----
    :meth:`run` does a whole run.  Under the caller's control: :meth:`initialize`,
    :meth:`advance` (any number of times), :meth:`terminate`, :meth:`result`;
    :meth:`snapshot` / :meth:`restore` roll the run back (see the module docstring).
    """

    def __init__(self, components: Sequence[Component], connections: Sequence[Connection],
                 options: MasterOptions, *, computation_delay: Mapping[str, int] | None = None,
                 input_start: Mapping[str, float] | None = None,
                 jitter: Mapping[str, tuple[int, int]] | None = None,
                 timing: TimingConfig | None = None, announce: bool = True,
                 plan: Plan | None = None) -> None:
        self.components = list(components)
        self.connections = list(connections)
        self.options = options
        if plan is None:
            plan = make_plan(self.components, self.connections, options,
                             dict(computation_delay or {}), dict(jitter or {}),
                             dict(input_start or {}), timing)
        else:
            check_plan_fits(plan, self.components)
        self._plan: Plan = plan
        if announce:
            announce_timing(self._plan)
        self._rs: RunState | None = None
        self._stepper: CompiledStepper | None = None
        self._stream: ResultStream | None = None

    # ------------------------------------------------------------ configuration
    @property
    def timing_schedules(self) -> dict[str, SampleSchedule]:
        """The timed components' per-sample schedules (:mod:`cosim.timing.samples`),
        drawn from their seeds when the master was made, by component name."""
        return {self._plan.names[i]: s for i, s in self._plan.timing.items()}

    @property
    def evaluation_order(self) -> list[list[str]]:
        """Evaluation stages by component name (a stage with several names is a loop;
        a component may be evaluated in several stages)."""
        return [[self._plan.names[i] for i in st.members] for st in self._plan.stages]

    def signal_names(self) -> list[str]:
        """All outputs as ``component.output``, in vector order."""
        return signal_names(self.components)

    def check_recording(self) -> None:
        """Raise ConfigError if a recorded signal is unknown."""
        self._recorder(n_points=1)

    def stream_results(self, stream: ResultStream | None) -> None:
        """Write the recorded rows to ``stream`` as the next run goes.

        Parameters
        ----------
        stream : cosim.results.streaming.ResultStream or None
            Opened by :meth:`initialize`; the caller finishes it
            (:meth:`~cosim.results.streaming.ResultStream.finish`) with the run's metadata.
        """
        self._stream = stream

    def recorded_signals(self) -> tuple[str, ...]:
        """The recorded columns after ``time``
        (:func:`~cosim.master.columns.recorded_signals` of this master's plan).

        Returns
        -------
        tuple of str
        """
        return recorded_signals(self.components, self._plan, self.options)

    def _recorder(self, n_points: int | None = None,
                  stream: ResultStream | None = None) -> Recorder:
        return make_recorder(self.components, self._plan, self.options, n_points, stream)

    # ---------------------------------------------------------------------- run
    def run(self) -> RunResult:
        """Set up, step from start to stop, terminate; return the result.

        The simple path: ``initialize()``, ``advance()``, ``terminate()``, ``result()``.

        Returns
        -------
        RunResult
            Status ``"ok"``, or ``"diverged"`` (divergence limit exceeded, or a
            failure with ``on_failure = "diverged"``) with the points recorded
            before the failure.

        Raises
        ------
        StepFailed, SignalNotFinite, LoopNotConverged
            With ``on_failure = "error"`` (or a failing ``setup``); the partial result
            is ``exc.result``.
        """
        try:
            self.initialize()
            self.advance()
        except CosimError as exc:
            if self._rs is None or exc is not self._rs.error:
                raise
        finally:
            self.terminate()
        result = self.result()
        if result.status == "failed":
            error = self._running(terminated_ok=True).error
            assert error is not None  # a failed run records its error
            error.result = result
            raise error
        return result

    @_times_at_step_resolution
    def initialize(self) -> None:
        """Set up every component at the start time: the master is then at point 0.

        Raises
        ------
        StepFailed
            A component's ``setup`` failed (the run's status is ``"failed"``; the
            components set up so far are terminated; ``exc.result`` is empty).
        FMULoadError
            An FMU's binary cannot be loaded (the components are terminated).
        """
        if self._rs is not None and not self._rs.terminated:
            raise CosimError("the master is already initialized; terminate() it first")
        wall0 = _time.perf_counter()
        rs = self._rs = RunState(self._plan, self.components,
                                 self._recorder(stream=self._stream))
        self._stepper = None
        t0 = self.options.start
        for c in self.components:
            rs.started.append(c)  # a component whose setup fails is terminated too
            try:
                c.setup(t0)
                continue
            except StepFailed as exc:
                error = exc
            except CosimError:  # a user error (an FMU that cannot be loaded): no result
                self.terminate()
                raise
            except Exception as exc:  # noqa: BLE001 - a Python component's setup
                error = StepFailed(c.name, t0, type(exc).__name__, call="setup", log=str(exc))
                error.__cause__ = exc
            rs.fail(error, "failed")
            self.terminate()
            rs.wall += _time.perf_counter() - wall0
            error.result = self.result()
            raise error
        self._stepper = make_stepper(self._plan, self.components, self.options, rs)
        rs.wall += _time.perf_counter() - wall0

    @_times_at_step_resolution
    def advance(self, n_steps: int | None = None) -> bool:
        """Exchange and step over ``n_steps`` communication steps (default: to the stop
        time).

        At rest, the master is at a point ``n`` (:attr:`step_index`): every component
        has been stepped to ``t_n`` and the exchange at ``t_n`` has not happened yet
        (points ``0..n-1`` are recorded).  ``advance(k)`` exchanges, records and steps
        points ``n..n+k-1``; when it reaches the last point ``N`` it also exchanges and
        records that point, which completes the run (:attr:`step_index` is then
        ``N + 1``).

        Parameters
        ----------
        n_steps : int, optional
            Number of communication steps, at most the steps left (``N - n``).

        Returns
        -------
        bool
            True when the run is over (complete, failed or diverged).

        Raises
        ------
        StepFailed, SignalNotFinite, LoopNotConverged
            With ``on_failure = "error"``; ``exc.result`` is the partial result (the
            components are not terminated: :meth:`restore` a snapshot or
            :meth:`terminate`).
        ValueError
            More steps than are left.
        """
        rs = self._running()
        N = self.options.n_steps
        if rs.status != "ok" or rs.n > N:
            return True
        if n_steps is not None:
            if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 0:
                raise ValueError(f"n_steps must be an integer >= 0 (got {n_steps!r})")
            if rs.n + n_steps > N:
                raise ValueError(f"cannot advance {n_steps} steps from point {rs.n}: "
                                 f"{N - rs.n} steps are left")
            if n_steps == 0:
                return False
        # the last point exchanged: N (which completes the run) or the one before n + k
        last = N if n_steps is None or rs.n + n_steps == N else rs.n + n_steps - 1
        wall0 = _time.perf_counter()
        stepper = self._stepper
        assert stepper is not None  # made by initialize(), which _running() checked
        try:
            stepper.run(rs.n, last)
        except RunFailure as f:
            error = explain_conversion(f.error, self._plan.conversion_context)
            diverged = isinstance(error, Diverged) or self.options.on_failure == "diverged"
            rs.fail(error, "diverged" if diverged else "failed")
        except RunTerminated as term:  # an FMU ended the run: a normal end at its time
            try:
                stepper.record_termination(term)
            except RunFailure as f:
                rs.fail(f.error, "failed")
            else:
                rs.fail(term.error, "terminated")
        finally:
            rs.wall += _time.perf_counter() - wall0
        if rs.status == "failed":
            assert rs.error is not None  # rs.fail() set both
            rs.error.result = self.result()
            raise rs.error
        return self.finished

    @property
    def step_index(self) -> int:
        """The current point ``n`` (see :meth:`advance`); ``N + 1`` once complete."""
        return self._running(terminated_ok=True).n

    @property
    def time(self) -> float:
        """``t_n = t0 + n*H`` of the current point (``t_N`` once complete)."""
        n = min(self.step_index, self.options.n_steps)
        return self.options.start + n * self.options.step

    @property
    def finished(self) -> bool:
        """True when the run is complete, failed or diverged."""
        rs = self._running(terminated_ok=True)
        return rs.status != "ok" or rs.n > self.options.n_steps

    def result(self) -> RunResult:
        """The result so far: the points recorded, status, metadata."""
        rs = self._running(terminated_ok=True)
        metadata = self._metadata(rs.status, rs.message, rs.failure_time, rs.wall)
        if rs.status == "terminated":
            e = rs.error
            assert isinstance(e, FMUTerminated)  # what RunTerminated carries
            metadata["terminated_by"] = {"component": e.component, "time": e.time,
                                         "call": e.call}
        if isinstance(rs.error, WallClockFailure):  # the machine's speed, not the run's
            metadata["wall_clock_failure"] = True
        return RunResult(rs.recorder.data(), metadata, rs.status, rs.message,
                         rs.failure_time, n_rows=rs.recorder.rows)

    def terminate(self) -> None:
        """Terminate every component set up (idempotent); frees their saved states."""
        rs = self._rs
        if rs is None or rs.terminated:
            return
        wall0 = _time.perf_counter()
        rs.terminated = True
        for c in reversed(rs.started):
            try:
                c.terminate()
            except Exception as exc:  # noqa: BLE001 - report, keep terminating others
                log.warning("%s: terminate failed: %s", c.name, exc)
        rs.wall += _time.perf_counter() - wall0

    def _running(self, terminated_ok: bool = False) -> RunState:
        rs = self._rs
        if rs is None or (rs.terminated and not terminated_ok):
            raise CosimError("the master is not initialized; call initialize() first"
                             if rs is None else "the master's run is terminated")
        return rs

    # ----------------------------------------------------------------- rollback
    def snapshot(self) -> MasterSnapshot:
        """Save the complete state of the run at the current point (rollback).

        Captures every component's state (FMUs through get FMU state, Python
        components through ``get_state``), the point ``n``, the held outputs and
        inputs, delay lines, noise and jitter generators, computation-delay buffers,
        the multi-rate counters, the recorder's position and the run's status.

        Returns
        -------
        MasterSnapshot
            Restorable any number of times with :meth:`restore`; free its FMU states
            with :meth:`MasterSnapshot.release` (or ``with master.snapshot() as s:``;
            also done when it is garbage collected and when the master terminates).

        Raises
        ------
        RollbackNotSupported
            A component cannot save its state (the message names it).
        """
        rs = self._running()
        states: list[tuple[Component, object]] = []
        try:
            for c in self.components:
                try:
                    states.append((c, c.get_state()))
                except RollbackNotSupported as exc:
                    raise RollbackNotSupported(
                        f"cannot snapshot the master: component {c.name!r} cannot save its "
                        f"state ({exc})") from exc
        except BaseException:
            free_states(states)
            raise
        return MasterSnapshot(self, rs, states, rs.save())

    def restore(self, snapshot: MasterSnapshot) -> None:
        """Return the run to a :meth:`snapshot` (which stays valid and can be restored
        again).

        Recording continues from the restored point: the rows recorded after it are
        overwritten by the next :meth:`advance`.

        Raises
        ------
        ValueError
            The snapshot is of another master or run, has been released, or was taken
            after a point the run has since been rolled back past.
        """
        snapshot.restore_into(self, self._running())

    def _metadata(self, status: str, message: str, t_fail: float | None,
                  wall: float) -> dict[str, Any]:
        o = self.options
        comps = {}
        for c, m in zip(self.components, self._plan.decimation, strict=True):
            d: dict[str, Any] = {"type": class_label(type(c)),
                                 "sample_period": c.sample_period, "decimation": m}
            d.update(c.describe())
            comps[c.name] = d
        signal_types = {}  # the non-Real signals (Integer, Boolean, ...), by column
        for c in self.components:
            for port, vtype in c.signal_types.items():
                signal_types[f"{c.name}.{port}"] = vtype
        for i, s in self._plan.timing.items():
            comps[self._plan.names[i]]["timing"] = {
                "samples": s.n_samples, "samples_lost": int(s.sample_lost.sum()),
                "outputs_lost": int(s.actuation_lost.sum()),
                "outputs_applied": int(s.applied.sum()),
                "delay_mean": float(s.delay.mean()) if s.n_samples else None,
                "delay_max": float(s.delay.max()) if s.n_samples else None,
                "rounded_instants": s.rounded}
        return {
            "signal_types": signal_types,
            "status": status, "message": message, "failure_time": t_fail,
            "wall_time_s": wall, "start": o.start, "stop": o.stop, "step": o.step,
            "n_steps": o.n_steps, "ordering": o.ordering,
            "evaluation_order": self.evaluation_order, "components": comps,
            "connections": [f"{c} (break_loop)" if c.break_loop else str(c)
                            for c in self.connections],
        }

