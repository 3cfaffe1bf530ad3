"""The mutable state of a run, and snapshots of it (rollback).

:class:`RunState` holds everything a run changes as it advances (the point ``n``,
the value vectors, inputs, multi-rate counters, effect chains, computation-delay
buffers, jitter generators, the recorder, the outcome); :meth:`RunState.save`
copies the part that the rest of the run depends on into a :class:`SavedRun`, and
:meth:`RunState.load` puts one back in place.  A :class:`MasterSnapshot` is a
:class:`SavedRun` together with the components' own saved states.
"""

from __future__ import annotations

import logging
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ..component import Component
from ..effects import EffectChain
from ..errors import CosimError
from ..recording import Recorder
from .plan import Plan

if TYPE_CHECKING:
    from .master import Master

__all__ = ["ActiveEffect", "RunState", "SavedRun", "MasterSnapshot", "free_states"]

log = logging.getLogger(__name__)


class ActiveEffect(NamedTuple):
    """The runtime effect chain of the connection ending at one input."""

    input: int           #: input index in the destination component
    source: int          #: slot of the source output in the value vector
    chain: EffectChain


@dataclass
class SavedRun:
    """A copy of the part of a :class:`RunState` the rest of the run depends on."""

    n: int
    values: np.ndarray
    previous: np.ndarray
    inputs: list[np.ndarray]
    jitter_states: dict[int, Mapping[str, Any]]
    next_instant: list[int]
    sample_count: list[int]
    due: list[bool]
    chain_states: list[tuple]
    delay_buffers: dict[int, np.ndarray]
    delay_counts: dict[int, int]
    loop_memory: np.ndarray
    recorded_rows: int
    status: str
    message: str
    failure_time: float | None
    error: CosimError | None


class RunState:
    """The mutable state of one run.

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
    n : int
        The current point.
    values : numpy.ndarray
        The value vector: every output of the current exchange, then the constants,
        then the held values of the ``break_loop`` connections.
    previous : numpy.ndarray
        Jacobi: the value vector of the previous exchange.
    outputs : numpy.ndarray
        View of the outputs in ``values``; ``component_outputs[i]`` is component
        ``i``'s part of it.
    inputs : list of numpy.ndarray
        Per component, the input vector last set (after the connection effects).
    next_instant, sample_count : list of int
        Per component, the point of its next instant and its number of samples taken.
    due : list of bool
        Per component, whether it is due at the current point.
    effects : list of list of ActiveEffect
        Per component, the effect chains of its inputs.
    delay_buffers, delay_counts : dict of int
        Computation-delayed components: ring buffers of outputs computed, and the
        number computed.
    jitter_rngs : dict of int to (int, numpy.random.Generator)
        Jittered components: ``(J, generator)``.
    """

    def __init__(self, plan: Plan, components: list[Component], recorder: Recorder) -> None:
        n_out = plan.n_outputs
        K = len(components)
        self.n = 0
        self.values = np.concatenate([np.zeros(n_out), plan.constants, np.zeros(len(plan.held))])
        self.previous = self.values.copy()
        self.outputs = self.values[:n_out]
        self.output_slices = [slice(int(plan.output_offsets[i]), int(plan.output_offsets[i + 1]))
                              for i in range(K)]
        self.component_outputs = [self.outputs[s] for s in self.output_slices]
        self.inputs = [s.copy() for s in plan.input_start]
        self.jitter_rngs = {i: (steps, np.random.default_rng(seed))
                            for i, (steps, seed) in plan.jitter.items()}
        self.next_instant = [0] * K
        self.sample_count = [0] * K
        self.due = [True] * K
        self.effects = [[ActiveEffect(e.input, e.source,
                                      EffectChain(e.config, plan.input_start[i][e.input]))
                         for e in plan.effects[i]] for i in range(K)]
        self.all_effects = [e for per_component in self.effects for e in per_component]
        self.effect_of = {(i, e.input): e.chain for i in range(K) for e in self.effects[i]}
        self.delay_buffers = {i: np.zeros((d, len(components[i].output_names)))
                              for i, d in plan.computation_delay.items()}
        self.delay_counts = {i: 0 for i in plan.computation_delay}
        # the compiled loop solver's kept Jacobians (cosim.master.compiled_points): per
        # loop stage, in stage order, a flag (1.0: kept) and the n x n matrix
        self.loop_memory = np.zeros(sum(1 + len(t) ** 2 for t in plan.tears.values()))
        self.recorder = recorder
        self.rewinds: list[int] = []                 # recorder rows restored to, in order
        self.started: list[Component] = []
        self.terminated = False
        self.status, self.message = "ok", ""
        self.failure_time: float | None = None
        self.error: CosimError | None = None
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
        """Copy the state (see :class:`SavedRun`)."""
        return SavedRun(
            n=self.n, values=self.values.copy(), previous=self.previous.copy(),
            inputs=[u.copy() for u in self.inputs],
            jitter_states={i: rng.bit_generator.state
                           for i, (_, rng) in self.jitter_rngs.items()},
            next_instant=list(self.next_instant), sample_count=list(self.sample_count),
            due=list(self.due), chain_states=[e.chain.get_state() for e in self.all_effects],
            delay_buffers={i: b.copy() for i, b in self.delay_buffers.items()},
            delay_counts=dict(self.delay_counts), loop_memory=self.loop_memory.copy(),
            recorded_rows=self.recorder.rows,
            status=self.status, message=self.message, failure_time=self.failure_time,
            error=self.error)

    def load(self, saved: SavedRun) -> None:
        """Put a saved state back, in place (views on the vectors stay valid).

        Parameters
        ----------
        saved : SavedRun
            From :meth:`save` of this run.
        """
        self.n = saved.n
        self.values[:] = saved.values
        self.previous[:] = saved.previous
        for u, u_saved in zip(self.inputs, saved.inputs, strict=True):
            u[:] = u_saved
        for i, state in saved.jitter_states.items():
            self.jitter_rngs[i][1].bit_generator.state = state
        self.next_instant[:] = saved.next_instant
        self.sample_count[:] = saved.sample_count
        self.due[:] = saved.due
        for e, chain_state in zip(self.all_effects, saved.chain_states, strict=True):
            e.chain.set_state(chain_state)
        for i, b in saved.delay_buffers.items():
            self.delay_buffers[i][:] = b
        self.delay_counts.update(saved.delay_counts)
        self.loop_memory[:] = saved.loop_memory
        self.recorder.rewind(saved.recorded_rows)
        self.status, self.message = saved.status, saved.message
        self.failure_time, self.error = saved.failure_time, saved.error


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

    def __enter__(self) -> MasterSnapshot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def __repr__(self) -> str:
        return f"MasterSnapshot(n={self.n}, time={self.time!r}, released={self.released})"
