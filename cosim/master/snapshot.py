"""The mutable state of a run, and snapshots of it (rollback).

One declaration of what a run changes as it advances: :class:`RunVariables`, the part
of the state the rest of the run depends on (the point ``n``, the value vector, the
inputs, the multi-rate counters, the computation-delay buffers, the timing models'
progress, the loop solver's kept Jacobians, the outcome).  :class:`RunState`, the
state of a running master, *is* a :class:`RunVariables` with its run-time companions
(views of the value vector, the effect chains, the jitter generators, the recorder);
:meth:`RunState.save` copies every field of :class:`RunVariables` into a
:class:`SavedRun` (a :class:`RunVariables` with the companions' own states: the
generators', the chains', the recorder's position), :meth:`RunState.load` puts one back
in place, field by field, from the same declaration (a field added to
:class:`RunVariables` is saved and restored without more code).  A
:class:`MasterSnapshot` is a :class:`SavedRun` together with the components' own saved
states.

The compiled loop (:mod:`cosim.master.compiled`) keeps flat arrays of its own for a
stretch of points (inputs, next instants, component times); they are working copies
of these fields, read from the :class:`RunState` when a stretch starts and written
back into it when the stretch ends (``CompiledStepper.run``), so that between points
the :class:`RunState` is the whole state of the run, whichever loop ran.
"""

from __future__ import annotations

import logging
import weakref
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from cosim.components.component import Component
from cosim.master.effects import EffectChain
from cosim.results.recording import Recorder

from ..errors import CosimError
from .plan import Plan

if TYPE_CHECKING:
    from .master import Master

__all__ = ["ActiveEffect", "RunVariables", "RunState", "SavedRun", "MasterSnapshot",
           "free_states"]

log = logging.getLogger(__name__)


class ActiveEffect(NamedTuple):
    """The runtime effect chain of the connection ending at one input."""

    input: int           #: input index in the destination component
    source: int          #: slot of the source output in the value vector
    chain: EffectChain


@dataclass(eq=False)  # a run's state is compared by identity (MasterSnapshot)
class RunVariables:
    """The part of a run's state the rest of the run depends on, declared once.

    Attributes
    ----------
    n : int
        The current point.
    values : numpy.ndarray
        The value vector: every output of the current exchange, then the constants,
        then the held values of the ``break_loop`` connections.
    inputs : list of numpy.ndarray
        Per component, the input vector last set (after the connection effects).
    next_instant, sample_count : list of int
        Per component, the point of its next instant and its number of samples taken.
    due : list of bool
        Per component, whether it is due at the current point.
    delay_buffers, delay_counts : dict of int
        Computation-delayed components: ring buffers of outputs computed, and the
        number computed.
    timing_events : dict of int to int
        Timed components (:attr:`Plan.timing`): the next actuation event to apply.
    timing_held : dict of int to numpy.ndarray
        Timed components: the inputs last received (what a lost measurement holds).
    loop_memory : numpy.ndarray
        The compiled loop solver's kept Jacobians (:mod:`cosim.master.compiled_points`):
        per loop stage, in stage order, a flag (1.0: kept) and the n x n matrix.
    status, message : str
        The outcome so far (``"ok"``, ``"failed"``, ``"diverged"``, ``"terminated"``)
        and its message.
    failure_time : float or None
        The time of the failure.
    error : CosimError or None
        The failure.
    """

    n: int
    values: np.ndarray
    inputs: list[np.ndarray]
    next_instant: list[int]
    sample_count: list[int]
    due: list[bool]
    delay_buffers: dict[int, np.ndarray]
    delay_counts: dict[int, int]
    timing_events: dict[int, int]
    timing_held: dict[int, np.ndarray]
    loop_memory: np.ndarray
    status: str
    message: str
    failure_time: float | None
    error: CosimError | None


_VARIABLES = tuple(f.name for f in fields(RunVariables))


def _copied(value: Any) -> Any:
    """A copy of a :class:`RunVariables` field's value that the run's changes (in
    place) do not reach: arrays copied, containers of arrays copied element by element;
    numbers, texts and the error (never changed in place) as they are."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, list):
        return [_copied(v) for v in value]
    if isinstance(value, dict):
        return {k: _copied(v) for k, v in value.items()}
    return value


def _put_back(state: RunVariables, name: str, saved: Any) -> None:
    """Set field ``name`` of ``state`` to its saved value, arrays and containers in
    place (the views and references the steppers hold stay valid)."""
    current = getattr(state, name)
    if isinstance(current, np.ndarray):
        current[:] = saved
    elif isinstance(current, list):
        for k, v in enumerate(saved):
            if isinstance(v, np.ndarray):
                current[k][:] = v
            else:
                current[k] = v
    elif isinstance(current, dict):
        for k, v in saved.items():
            if isinstance(v, np.ndarray):
                current[k][:] = v
            else:
                current[k] = v
    else:
        setattr(state, name, saved)


@dataclass(eq=False)
class SavedRun(RunVariables):
    """A copy of a :class:`RunState`'s variables (every field of :class:`RunVariables`,
    from :meth:`RunState.save`) and of its companions' states.

    Attributes
    ----------
    jitter_states : dict of int to mapping
        The jitter generators' bit-generator states, by component.
    chain_states : list of tuple
        The connection effects' chain states (delay lines, noise generators), in the
        order of :attr:`RunState.all_effects`.
    recorded_rows : int
        The recorder's position (rows recorded).
    """

    jitter_states: dict[int, Mapping[str, Any]] = field(default_factory=dict)
    chain_states: list[tuple[Any, ...]] = field(default_factory=list)
    recorded_rows: int = 0


class RunState(RunVariables):
    """The mutable state of one run: its :class:`RunVariables` and their run-time
    companions.

    Parameters
    ----------
    plan : Plan
        The master's plan.
    components : list of Component
        The master's components.
    recorder : Recorder
        The run's recorder.

    Attributes
    ----------
    outputs : numpy.ndarray
        View of the outputs in ``values``; ``component_outputs[i]`` is component
        ``i``'s part of it.
    effects : list of list of ActiveEffect
        Per component, the effect chains of its inputs.
    jitter_rngs : dict of int to (int, numpy.random.Generator)
        Jittered components: ``(J, generator)``.
    timing_outputs : dict of int to numpy.ndarray
        Timed components: the outputs computed at each sample (one row per sample;
        not saved: a row is written at its sample's point and read later, so the rows a
        restored run reads are rewritten before they are read).
    recorder : Recorder
        The run's recorder.

    Notes
    -----
    The other attributes are those of :class:`RunVariables`.
    """

    def __init__(self, plan: Plan, components: list[Component], recorder: Recorder) -> None:
        n_out = plan.n_outputs
        K = len(components)
        super().__init__(
            n=0,
            values=np.concatenate([np.zeros(n_out), plan.constants, np.zeros(len(plan.held))]),
            inputs=[s.copy() for s in plan.input_start],
            next_instant=[0] * K, sample_count=[0] * K, due=[True] * K,
            delay_buffers={i: np.zeros((d, len(components[i].output_names)))
                           for i, d in plan.computation_delay.items()},
            delay_counts={i: 0 for i in plan.computation_delay},
            timing_events={i: 0 for i in plan.timing},
            timing_held={i: plan.input_start[i].copy() for i in plan.timing},
            loop_memory=np.zeros(sum(1 + len(t) ** 2 for t in plan.tears.values())),
            status="ok", message="", failure_time=None, error=None)
        self.outputs = self.values[:n_out]
        self.output_slices = [slice(int(plan.output_offsets[i]), int(plan.output_offsets[i + 1]))
                              for i in range(K)]
        self.component_outputs = [self.outputs[s] for s in self.output_slices]
        self.jitter_rngs = {i: (steps, np.random.default_rng(seed))
                            for i, (steps, seed) in plan.jitter.items()}
        self.effects = [[ActiveEffect(e.input, e.source,
                                      EffectChain(e.config, plan.input_start[i][e.input]))
                         for e in plan.effects[i]] for i in range(K)]
        self.all_effects = [e for per_component in self.effects for e in per_component]
        self.effect_of = {(i, e.input): e.chain for i in range(K) for e in self.effects[i]}
        self.timing_outputs = {i: np.zeros((s.n_samples, len(components[i].output_names)))
                               for i, s in plan.timing.items()}
        self.recorder = recorder
        self.rewinds: list[int] = []                 # recorder rows restored to, in order
        self.started: list[Component] = []
        self.terminated = False
        self.wall = 0.0

    def fail(self, error: CosimError, status: str) -> None:
        """Record the run's failure (``status`` ``"failed"`` or ``"diverged"``).

        Parameters
        ----------
        error : CosimError
            The failure.
        status : str
            The run's new status.
        """
        self.error, self.status, self.message = error, status, str(error)
        self.failure_time = getattr(error, "time", None)

    def save(self) -> SavedRun:
        """Copy the state: every field of :class:`RunVariables`, and the companions'
        states (see :class:`SavedRun`)."""
        return SavedRun(
            **{name: _copied(getattr(self, name)) for name in _VARIABLES},
            jitter_states={i: rng.bit_generator.state
                           for i, (_, rng) in self.jitter_rngs.items()},
            chain_states=[e.chain.get_state() for e in self.all_effects],
            recorded_rows=self.recorder.rows)

    def load(self, saved: SavedRun) -> None:
        """Put a saved state back, in place (views on the vectors stay valid).

        Parameters
        ----------
        saved : SavedRun
            From :meth:`save` of this run.
        """
        for name in _VARIABLES:
            _put_back(self, name, getattr(saved, name))
        for i, state in saved.jitter_states.items():
            self.jitter_rngs[i][1].bit_generator.state = state
        for e, chain_state in zip(self.all_effects, saved.chain_states, strict=True):
            e.chain.set_state(chain_state)
        self.recorder.rewind(saved.recorded_rows)


def free_states(states: list[tuple[Component, object]]) -> None:
    """Free saved component states, best effort (a failure is logged).

    Parameters
    ----------
    states : list of (Component, object)
        Components and the states they returned from ``get_state``.
    """
    for c, st in states:
        try:
            c.free_state(st)
        except Exception as exc:  # noqa: BLE001 - freeing is best effort
            log.warning("%s: freeing a saved state failed: %s", c.name, exc)


class MasterSnapshot:
    """The state of a run at one point, from :meth:`Master.snapshot`.

    Attributes
    ----------
    n : int
        The point (step index) it was taken at.
    time : float
        ``t_n``.
    rows : int
        Rows recorded at that point.
    released : bool
        True after :meth:`release`.

    Notes
    -----
    Holds FMU states (``fmi2GetFMUstate``/``fmi3GetFMUState``): :meth:`release` frees
    them; so does garbage collection of the snapshot, and terminating the master.
    Usable as a context manager (``with master.snapshot() as s: ...`` releases it).
    """

    def __init__(self, master: Master, run: RunState, states: list[tuple[Component, object]],
                 saved: SavedRun) -> None:
        self._master = master
        self._run = run
        self._states = states
        self._saved = saved
        self._rewinds = len(run.rewinds)
        self.n = saved.n
        self.time = master.options.start + min(self.n, master.options.n_steps) \
            * master.options.step
        self.rows = saved.recorded_rows
        self._finalizer = weakref.finalize(self, free_states, states)
        self._finalizer.atexit = False

    @property
    def released(self) -> bool:
        return not self._finalizer.alive

    def release(self) -> None:
        """Free the component states it holds (idempotent); it cannot be restored after."""
        self._finalizer()

    def restore_into(self, master: Master, run: RunState) -> None:
        """Put ``run``, the running state of ``master``, back at this snapshot
        (:meth:`Master.restore`): the components' states, the run state, and the
        rewind that makes recording overwrite from here.

        Parameters
        ----------
        master : Master
            The master restoring.
        run : RunState
            Its running state.

        Raises
        ------
        ValueError
            The snapshot is of another master or run, has been released, or was taken
            after a point the run has since been rolled back past.
        """
        if self._master is not master or self._run is not run:
            raise ValueError("the snapshot belongs to another master or run")
        if self.released:
            raise ValueError("the snapshot has been released")
        if any(r < self.rows for r in run.rewinds[self._rewinds:]):
            raise ValueError(f"the snapshot at point {self.n} was taken after a point "
                             f"the run has since been rolled back past (its recorded rows "
                             f"were overwritten)")
        for c, st in self._states:
            c.set_state(st)
        run.load(self._saved)
        run.rewinds.append(self.rows)

    def __enter__(self) -> MasterSnapshot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def __repr__(self) -> str:
        return f"MasterSnapshot(n={self.n}, time={self.time!r}, released={self.released})"
