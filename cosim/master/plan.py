"""The plan of a run: the configuration checked and turned into index arrays.

:func:`make_plan` checks the components, connections and options once (ports,
inputs connected twice, start values, periods, computation delays, jitter, loops)
and prepares what the exchange needs at every point:

* the *value vector* layout: every component's outputs in declaration order, then
  one constant slot per unconnected input (its start value), then one *held* slot per
  ``break_loop`` connection (its source's output before the point's inputs are set);
  each input reads one slot (:attr:`Plan.sources`);
* the connection effects of each input;
* the Gauss-Seidel evaluation program (:attr:`Plan.program`): the stages of
  :func:`cosim.master.graph.schedule` in order, each evaluating one component (with or
  without setting its inputs first) or solving one algebraic loop;
* the *late delivery* rule (:func:`late_receivers`): which components receive their
  final inputs of a point after the evaluation phase;
* the timing models' per-sample schedules (:mod:`cosim.timing`), drawn from their
  seeds, and the receivers of each timed component's outputs.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from cosim.components.component import Component
from cosim.components.text_signals import TEXT_TYPES, TEXTS
from cosim.master.effects import EffectConfig
from cosim.master.graph import PortEdge, Stage, schedule
from cosim.timing import SampleSchedule, TimingConfig, make_schedules

from ..errors import AlgebraicLoopError, ConfigError, ConnectionError_, CosimError
from ..validation import Checker
from .conversions import check_conversions, conversion_context, expand_array_connections
from .options import Connection, MasterOptions, decimation_factor

__all__ = ["InputEffect", "Tear", "HeldValue", "Evaluate", "SolveLoop", "Plan", "make_plan",
           "late_receivers", "announce_timing", "check_plan_fits"]

log = logging.getLogger(__name__)


class InputEffect(NamedTuple):
    """The effects of the connection ending at input ``input`` of a component."""

    input: int           #: index of the input in the component's ``input_names``
    source: int          #: slot of the source output in the value vector
    config: EffectConfig


class Tear(NamedTuple):
    """A connection inside an algebraic loop; the value it delivers is a loop variable."""

    component: int       #: destination component
    input: int           #: destination input index
    source: int          #: slot of the source output in the value vector


class HeldValue(NamedTuple):
    """A ``break_loop`` connection: value-vector slot ``slot`` holds, at each point, the
    value of output slot ``source`` (of component ``component``) evaluated before any
    input of the point is set."""

    slot: int            #: the held slot (after the outputs and constants)
    source: int          #: slot of the source output
    component: int       #: the source component


class Evaluate(NamedTuple):
    """Gauss-Seidel stage: evaluate one component (setting its inputs first if its
    outputs depend on them directly)."""

    component: int
    set_inputs_first: bool


class SolveLoop(NamedTuple):
    """Gauss-Seidel stage: solve the algebraic loop of :attr:`Plan.stages` ``[stage]``."""

    stage: int


@dataclass
class Plan:
    """The checked configuration of a master, as index arrays (see the module docstring).

    Attributes
    ----------
    names : tuple of str
        Component names, in declaration order.
    index : dict of str to int
        Component index by name.
    decimation : tuple of int
        ``m = T/H`` per component (1: every point).
    computation_delay : dict of int to int
        Computation delay in samples (> 0) by component index.
    jitter : dict of int to (int, int)
        ``(J, seed)`` (``J > 0``) by component index.
    output_offsets : numpy.ndarray
        Component ``i``'s outputs are the value vector's slots
        ``output_offsets[i]:output_offsets[i + 1]``.
    n_outputs : int
        Number of outputs (the constant slots follow them).
    constants : numpy.ndarray
        The values of the constant slots (start values of unconnected inputs).
    held : list of HeldValue
        The held slots of the ``break_loop`` connections (after the constants).
    held_sources : tuple of int
        The components evaluated at the start of a point for the held slots (the
        sources of ``break_loop`` connections, without computation delay).
    break_inputs : list of list of (int, int)
        Per component, ``(input, held slot)`` of its inputs fed by a ``break_loop``
        connection.
    sources : list of numpy.ndarray
        Per component, the value-vector slot each input reads.
    input_start : list of numpy.ndarray
        Per component, its inputs' start values.
    effects : list of list of InputEffect
        Per component, the inputs whose connection has effects.
    feedthrough : list of dict
        Per component, output -> inputs it depends on directly (empty for a
        computation-delayed component).
    stages : list of Stage
        The evaluation stages of :func:`cosim.master.graph.schedule`.
    program : list of Evaluate or SolveLoop
        The Gauss-Seidel program (computation-delayed components are not in it).
    tears : dict of int to list of Tear
        The loop variables of each loop stage.
    late_receivers : tuple of int
        The components that receive their final inputs after the evaluation phase.
    text_outputs : tuple of int
        The output slots of String and Binary ports (text codes,
        :mod:`cosim.components.text_signals`: not numbers, left out of the divergence check).
    conversion_context : dict
        ``(component, input) -> connection and types`` of the connections into integer
        and Boolean inputs, for the message of a value they cannot take
        (:func:`cosim.master.conversions.explain_conversion`).
    timing : dict of int to SampleSchedule
        The timed components' per-sample schedules (:mod:`cosim.timing.samples`).
    timing_receivers : dict of int to tuple of int
        Per timed component, the components that read one of its outputs.
    timing_notes : list of (int, str)
        The load-time lines of :func:`announce_timing` (logging level, message).
    ports : tuple of (tuple of str, tuple of str)
        Per component, the input and output names the plan was made from
        (:func:`check_plan_fits`).
    """

    names: tuple[str, ...]
    index: dict[str, int]
    decimation: tuple[int, ...]
    computation_delay: dict[int, int]
    jitter: dict[int, tuple[int, int]]
    output_offsets: np.ndarray
    n_outputs: int
    constants: np.ndarray
    held: list[HeldValue]
    held_sources: tuple[int, ...]
    break_inputs: list[list[tuple[int, int]]]
    sources: list[np.ndarray]
    input_start: list[np.ndarray]
    effects: list[list[InputEffect]]
    feedthrough: list[dict[str, frozenset[str]]]
    stages: list[Stage]
    program: list[Evaluate | SolveLoop]
    tears: dict[int, list[Tear]]
    late_receivers: tuple[int, ...] = ()
    text_outputs: tuple[int, ...] = ()
    conversion_context: dict[tuple[str, str], tuple[str, str]] = field(default_factory=dict)
    timing: dict[int, SampleSchedule] = field(default_factory=dict)
    timing_receivers: dict[int, tuple[int, ...]] = field(default_factory=dict)
    timing_notes: list[tuple[int, str]] = field(default_factory=list)
    ports: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...] = ()

    @property
    def deferred(self) -> frozenset[int]:
        """The components evaluated after the exchange from the point's inputs, whose
        outputs are published later: computation-delayed and timed ones."""
        return frozenset(self.computation_delay) | frozenset(self.timing)

    def component_of(self, slot: int) -> int:
        """The component whose output is value-vector slot ``slot``.

        Parameters
        ----------
        slot : int
            An output slot (``< n_outputs``).

        Returns
        -------
        int
            The component index.
        """
        return int(np.searchsorted(self.output_offsets, slot, side="right") - 1)

    def output_name(self, components: Sequence[Component], slot: int) -> tuple[str, str]:
        """``(component name, output name)`` of output slot ``slot``.

        Parameters
        ----------
        components : sequence of Component
            The master's components.
        slot : int
            An output slot.

        Returns
        -------
        tuple of str
        """
        i = self.component_of(slot)
        c = components[i]
        return c.name, c.output_names[slot - int(self.output_offsets[i])]


class _Wiring(NamedTuple):
    """What :func:`_wire` derives from the connections."""

    output_offsets: np.ndarray
    sources: list[list[int | None]]          # output slot of each connected input
    connection_of: list[list[Connection | None]]
    edges: list[PortEdge]   # same-instant dependencies: not delayed, not break_loop


def make_plan(components: Sequence[Component], connections: Sequence[Connection],
              options: MasterOptions, computation_delay: Mapping[str, int],
              jitter: Mapping[str, tuple[int, int]],
              input_start: Mapping[str, float], timing: TimingConfig | None = None) -> Plan:
    """Check a master's configuration and return its :class:`Plan`.

    Parameters
    ----------
    components : sequence of Component
        The components (names unique).
    connections : sequence of Connection
        The connections.
    options : MasterOptions
        Simulation settings.
    computation_delay : mapping of str to int
        Computation delay in samples by component name.
    jitter : mapping of str to (int, int)
        ``(J, seed)`` by component name.
    input_start : mapping of str to float
        Start values by ``component.input`` (override the components' own).
    timing : TimingConfig, optional
        The timing models (:mod:`cosim.timing`).

    Returns
    -------
    Plan

    Raises
    ------
    ConfigError
        Duplicate or unknown component, unknown port, input connected twice,
        unconnected input without start value, bad period, delay or jitter.
    AlgebraicLoopError
        A loop through direct feedthrough and the loop solver disabled.
    """
    names = tuple(c.name for c in components)
    index = {nm: i for i, nm in enumerate(names)}
    if len(index) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ConfigError("component names must be unique", key="components", value=dup)
    decimation = tuple(1 if c.sample_period is None else
                       decimation_factor(c.name, c.sample_period, options.step)
                       for c in components)
    delay = _computation_delays(computation_delay, index)
    jit = _jitter(jitter, index, decimation)
    timed = _timed(components, index, timing, delay, jit)
    deferred = set(delay) | timed
    connections = expand_array_connections(components, index, connections)
    for conn in connections:  # texts first: a String is not "inexact" in a Float32
        if conn.src in index and conn.dst in index:
            _check_types(components, index, conn)
    connections = check_conversions(components, index, connections)
    wiring = _wire(components, connections, index)
    n_out = int(wiring.output_offsets[-1])
    starts, constants = _start_values(components, wiring.sources, input_start, n_out)
    held = _hold_break_loop_sources(components, wiring, n_out + len(constants))
    sources = [np.array(s, dtype=np.intp) for s in wiring.sources]
    effects = [[InputEffect(j, int(sources[i][j]), conn.effects)
                for j, conn in enumerate(wiring.connection_of[i])
                if conn is not None and conn.effects.active] for i in range(len(components))]
    feedthrough = [{} if i in deferred else {o: frozenset(d) for o, d in
                                          c.direct_feedthrough.items() if d}
                   for i, c in enumerate(components)]
    stages = schedule([c.output_names for c in components], feedthrough, wiring.edges, names)
    for st in stages:
        if st.is_loop and options.ordering == "gauss-seidel" and not options.loop_solver.enabled:
            raise AlgebraicLoopError(list(st.description), [
                f"{names[e.src]}.{e.src_port} -> {names[e.dst]}.{e.dst_port}"
                for e in st.tears])
    program: list[Evaluate | SolveLoop] = []
    for k, st in enumerate(stages):
        if st.is_loop:
            program.append(SolveLoop(k))
        elif st.members[0] not in deferred:
            i = st.members[0]
            program.append(Evaluate(i, bool(feedthrough[i]) and bool(components[i].input_names)))
    tears = {k: [_tear(components, wiring.output_offsets, e) for e in st.tears]
             for k, st in enumerate(stages) if st.is_loop}
    plan = Plan(names=names, index=index, decimation=decimation, computation_delay=delay,
                jitter=jit, output_offsets=wiring.output_offsets, n_outputs=n_out,
                constants=constants, held=held,
                held_sources=tuple(sorted({h.component for h in held} - deferred)),
                break_inputs=[[(j, int(sources[i][j])) for j, conn in enumerate(conns)
                               if conn is not None and conn.break_loop]
                              for i, conns in enumerate(wiring.connection_of)],
                sources=sources, input_start=starts,
                effects=effects, feedthrough=feedthrough, stages=stages,
                program=program, tears=tears,
                ports=tuple((tuple(c.input_names), tuple(c.output_names)) for c in components))
    if timing is not None and timed:
        _schedule_timing(components, plan, timing, timed, options)
    plan.late_receivers = late_receivers(components, plan)
    plan.text_outputs = tuple(
        int(wiring.output_offsets[i]) + k for i, c in enumerate(components)
        for k, o in enumerate(c.output_names) if _type_of(c, o) in TEXT_TYPES)
    for k, ts in tears.items():  # a loop solver iterates on numbers, not on texts
        for tear in ts:
            if tear.source in plan.text_outputs:
                name, port = plan.output_name(components, tear.source)
                conns = ", ".join(f"'{names[e.src]}.{e.src_port} -> {names[e.dst]}."
                                  f"{e.dst_port}'" for e in stages[k].tears)
                vtype = _type_of(components[plan.index[name]], port)
                raise ConnectionError_(
                    f"the algebraic loop {' -> '.join(stages[k].description)} carries the "
                    f"{vtype} {name}.{port}, on which the loop solver cannot iterate; "
                    f"break it at one of its connections ({conns}) with break_loop = true",
                    key="connections", value=f"{name}.{port}")
    plan.conversion_context = conversion_context(components, index, connections)
    return plan


def _type_of(c: Component, port: str) -> str:
    """The FMI type of a port (an FMU's variable type; Real for a Python component)."""
    return c.port_types.get(port) or c.signal_types.get(port, "Real")


def _text_code(vtype: str, value: str | bytes, port: str) -> float:
    """The text code of a start value given for a String (a str) or a Binary (bytes, or
    hex digits)."""
    if vtype == "Binary" and isinstance(value, str):
        try:
            value = bytes.fromhex(value)
        except ValueError:
            raise ConfigError("expected hexadecimal digits (a Binary)", key=port,
                              value=value) from None
    if vtype != ("Binary" if isinstance(value, bytes) else "String"):
        raise ConfigError(f"a text start value for an input of type {vtype}", key=port,
                          value=value)
    return TEXTS.code(value)


def _check_types(components: Sequence[Component], index: Mapping[str, int],
                 conn: Connection) -> None:
    """A String connects only to a String, a Binary to a Binary, without effects other
    than a delay; numbers to numbers."""
    st = _type_of(components[index[conn.src]], conn.src_port)
    dt = _type_of(components[index[conn.dst]], conn.dst_port)
    text = st if st in TEXT_TYPES else dt if dt in TEXT_TYPES else None
    if text is None:
        return
    if st != dt:
        raise ConnectionError_(f"'{conn}': {conn.src}.{conn.src_port} is a {st} and "
                               f"{conn.dst}.{conn.dst_port} a {dt}: a {text} connects only "
                               f"to a {text}", key=conn.key, value=str(conn))
    e = conn.effects
    if e.noise_std or e.quantization is not None or e.saturation is not None:
        raise ConnectionError_(f"'{conn}': {conn.src}.{conn.src_port} is a {st}: noise, "
                               f"quantization and saturation apply to numbers (a delay "
                               f"does not)", key=conn.key, value=str(conn))


def _computation_delays(delays: Mapping[str, int], index: Mapping[str, int]) -> dict[int, int]:
    for name, d in delays.items():
        key = f"components.{name}.computation_delay"
        if name not in index:
            raise ConfigError("unknown component", key=key, value=name)
        Checker().integer(d, key, minimum=0)     # samples
    return {index[name]: d for name, d in delays.items() if d > 0}


def _jitter(jitter: Mapping[str, tuple[int, int]], index: Mapping[str, int],
            decimation: Sequence[int]) -> dict[int, tuple[int, int]]:
    for name, (steps, _seed) in jitter.items():
        key = f"components.{name}.jitter"
        if name not in index:
            raise ConfigError("unknown component", key=key, value=name)
        m = decimation[index[name]]
        if isinstance(steps, bool) or not isinstance(steps, int) or not 0 <= steps < m:
            raise ConfigError(f"the jitter of {name!r} must be a whole number of "
                              f"communication steps from 0 to {m - 1} (less than its "
                              f"period)", key=key, value=steps)
    return {index[name]: (steps, seed) for name, (steps, seed) in jitter.items() if steps > 0}


def _timed(components: Sequence[Component], index: Mapping[str, int],
           timing: TimingConfig | None, delay: Mapping[int, int],
           jitter: Mapping[int, tuple[int, int]]) -> set[int]:
    """The components with timing models (sampled, without computation_delay or the
    older sample-time jitter, whose effects the timing models replace)."""
    if timing is None:
        return set()
    out = set()
    for name in timing.components:
        key = f"components.{name}.timing"
        if name not in index:
            raise ConfigError("unknown component", key=key, value=name)
        i = index[name]
        if components[i].sample_period is None:
            raise ConfigError("timing models need a sample_period", key=key, value=name)
        for other, given in (("computation_delay", i in delay), ("jitter", i in jitter)):
            if given:
                raise ConfigError(f"give either {other} or a timing table (its delay and "
                                  f"jitter replace {other})",
                                  key=f"components.{name}.{other}", value=name)
        out.add(i)
    return out


def _schedule_timing(components: Sequence[Component], plan: Plan, timing: TimingConfig,
                     timed: set[int], options: MasterOptions) -> None:
    """Draw the timed components' schedules into ``plan`` and note (for
    :func:`announce_timing`) how actuation instants between communication points are
    applied."""
    receivers = {i: tuple(sorted({j for j, src in enumerate(plan.sources)
                                  if any(plan.output_offsets[i] <= s < plan.output_offsets[i + 1]
                                         for s in src)}))
                 for i in sorted(timed)}
    blocker: dict[int, str] = {}
    for i, rs in receivers.items():
        for j in rs:
            c = components[j]
            if options.ordering == "jacobi":
                blocker[i] = "the Jacobi ordering exchanges at communication points only"
            elif plan.decimation[j] != 1 or j in plan.jitter or j in timed:
                blocker[i] = f"{c.name!r} is not stepped at every communication point"
            elif not c.handles_variable_steps:
                blocker[i] = (f"{c.name!r} cannot take variable communication steps "
                              f"(canHandleVariableCommunicationStepSize is false)")
            elif c.input_extrapolation != "hold":
                blocker[i] = (f"{c.name!r} extrapolates its inputs linearly over a "
                              f"communication step")
            if i in blocker:
                break
    names = [plan.names[i] for i in sorted(timed)]
    schedules = make_schedules(
        timing, names, {plan.names[i]: float(components[i].sample_period or 0.0)
                        for i in timed},
        options.start, options.step, options.n_steps,
        {plan.names[i]: i not in blocker for i in timed})
    plan.timing = {plan.index[n]: s for n, s in schedules.items()}
    for i in timed:
        s = schedules[plan.names[i]]
        if not components[i].handles_variable_steps and \
                len(np.unique(np.diff(s.sample_point))) > 1:
            raise ConfigError(f"the jitter or drift of the sampling instants needs variable "
                              f"communication steps, which {plan.names[i]!r} cannot take "
                              f"(canHandleVariableCommunicationStepSize is false)",
                              key=f"components.{plan.names[i]}.timing", value=plan.names[i])
    plan.timing_receivers = receivers
    for i, s in plan.timing.items():
        name = plan.names[i]
        rule = timing.components[name].actuation_rounding
        if i in blocker and s.rounded:
            plan.timing_notes.append((logging.WARNING, (
                f"{name}: {s.rounded} of {s.n_samples} actuation instants fall between "
                f"communication points and act at the {rule} point (actuation_rounding = "
                f"{rule!r}): {blocker[i]}")))
        elif i not in blocker and s.event_split.any() and receivers[i]:
            plan.timing_notes.append((logging.INFO, (
                f"{name}: the steps of {', '.join(plan.names[j] for j in receivers[i])} are "
                f"split at its actuation instants between communication points")))


def check_plan_fits(plan: Plan, components: Sequence[Component]) -> None:
    """Check that ``components`` are those ``plan`` was made from: the same names, in
    the same order, with the same input and output ports.

    Parameters
    ----------
    plan : Plan
        A plan made by :func:`make_plan`.
    components : sequence of Component
        The components a master is to run it with.

    Raises
    ------
    CosimError
        Naming the first component that differs.
    """
    names = tuple(c.name for c in components)
    if names != plan.names:
        raise CosimError(f"the plan was made for the components {', '.join(plan.names)}, "
                         f"not {', '.join(names)}")
    for c, (inputs, outputs) in zip(components, plan.ports, strict=True):
        if (tuple(c.input_names), tuple(c.output_names)) != (inputs, outputs):
            raise CosimError(f"the plan was made for another {c.name!r} (inputs "
                             f"{', '.join(inputs) or '(none)'}; outputs "
                             f"{', '.join(outputs) or '(none)'}): its FMU or class changed "
                             f"since the scenario was checked")


def announce_timing(plan: Plan) -> None:
    """Log, one line per timed component, how its actuation instants between
    communication points are applied: split steps (INFO), or rounded, and why (WARNING).

    Parameters
    ----------
    plan : Plan
        A plan with timing models.
    """
    for level, message in plan.timing_notes:
        log.log(level, "%s", message)


def _port(components: Sequence[Component], index: Mapping[str, int], conn: Connection,
          end: str) -> tuple[int, int]:
    """``(component index, port index)`` of one end (``"from"`` or ``"to"``) of ``conn``."""
    comp, port = (conn.src, conn.src_port) if end == "from" else (conn.dst, conn.dst_port)
    if comp not in index:
        raise ConnectionError_(f"unknown component {comp!r} in '{conn}'; components: "
                               f"{', '.join(index)}", key=conn.key, value=str(conn))
    c = components[index[comp]]
    names = c.output_names if end == "from" else c.input_names
    kind = "output" if end == "from" else "input"
    if port not in names:
        reason = c.port_refusal(port)
        if reason:  # an FMU variable that is no port (a String, an array sized at run time)
            raise ConnectionError_(f"component {comp!r} in '{conn}': {reason}",
                                   key=conn.key, value=str(conn))
        raise ConnectionError_(f"component {comp!r} has no {kind} {port!r} in '{conn}'; "
                               f"its {kind}s: {', '.join(names) or '(none)'}",
                               key=conn.key, value=str(conn))
    return index[comp], list(names).index(port)


def _wire(components: Sequence[Component], connections: Sequence[Connection],
          index: Mapping[str, int]) -> _Wiring:
    """Output offsets, the output slot and connection of each connected input, and the
    same-instant dependencies."""
    offsets = np.cumsum([0] + [len(c.output_names) for c in components])
    sources: list[list[int | None]] = [[None] * len(c.input_names) for c in components]
    conn_of: list[list[Connection | None]] = [[None] * len(c.input_names) for c in components]
    edges: list[PortEdge] = []
    for conn in connections:
        i_src, o = _port(components, index, conn, "from")
        i_dst, j = _port(components, index, conn, "to")
        if conn_of[i_dst][j] is not None:
            raise ConnectionError_(f"input {conn.dst}.{conn.dst_port} is connected twice "
                                   f"('{conn_of[i_dst][j]}' and '{conn}')",
                                   key=conn.key, value=str(conn))
        conn_of[i_dst][j] = conn
        sources[i_dst][j] = int(offsets[i_src]) + o
        if conn.effects.delay_steps == 0 and not conn.break_loop:
            edges.append(PortEdge(i_src, conn.src_port, i_dst, conn.dst_port))
    return _Wiring(offsets, sources, conn_of, edges)


def _hold_break_loop_sources(components: Sequence[Component], wiring: _Wiring,
                             first_slot: int) -> list[HeldValue]:
    """Give every ``break_loop`` connection a held slot from ``first_slot`` on; its
    input reads that slot (changes ``wiring.sources`` in place)."""
    held: list[HeldValue] = []
    for i, conns in enumerate(wiring.connection_of):
        for j, conn in enumerate(conns):
            if conn is not None and conn.break_loop:
                source = wiring.sources[i][j]
                assert source is not None  # every connected input has a source slot
                src = int(np.searchsorted(wiring.output_offsets, source, side="right") - 1)
                held.append(HeldValue(first_slot + len(held), source, src))
                wiring.sources[i][j] = held[-1].slot
    return held


def _start_values(components: Sequence[Component], sources: list[list[int | None]],
                  overrides: Mapping[str, float], n_out: int
                  ) -> tuple[list[np.ndarray], np.ndarray]:
    """Start values of every input; gives every unconnected input a constant slot after
    the outputs (completes ``sources`` in place)."""
    starts: list[np.ndarray] = []
    constants: list[float] = []
    for i, c in enumerate(components):
        s = np.zeros(len(c.input_names))
        for j, u in enumerate(c.input_names):
            full = f"{c.name}.{u}"
            value = overrides.get(full, c.input_start.get(u))
            if value is None and sources[i][j] is None:
                raise ConfigError(f"input {full} is not connected and has no start value; "
                                  f"connect it or give components.{c.name}.start.{u}",
                                  key=f"components.{c.name}", value=full)
            if isinstance(value, (str, bytes)):  # a String / Binary start: its text code
                value = _text_code(_type_of(c, u), value, full)
            s[j] = 0.0 if value is None else float(value)
            if sources[i][j] is None:
                sources[i][j] = n_out + len(constants)
                constants.append(s[j])
        starts.append(s)
    return starts, np.array(constants)


def _tear(components: Sequence[Component], offsets: np.ndarray, e: PortEdge) -> Tear:
    return Tear(e.dst, list(components[e.dst].input_names).index(e.dst_port),
                int(offsets[e.src]) + list(components[e.src].output_names).index(e.src_port))


def late_receivers(components: Sequence[Component], plan: Plan) -> tuple[int, ...]:
    """The components that receive their final inputs after the evaluation phase.

    Under Gauss-Seidel a component whose outputs depend directly on its inputs gets
    its inputs set before each of its evaluations, from the values current at that
    stage.  After its *last* evaluation stage these inputs are final when every
    undelayed source feeding it was final before that stage; then nothing more is
    needed.  Every other component with inputs *receives them late*: after all
    stages of the point (and the output checks), from the complete values, before
    it is stepped.  That is a component

    * without direct feedthrough (its inputs are not set before evaluating),
    * with a computation delay (not evaluated in the stages),
    * in an algebraic loop (its inputs last held loop iterates), or
    * fed by an output that becomes final only in or after its last stage.

    Inputs read from constants or through delayed connections count as final from the
    start of the point.

    Parameters
    ----------
    components : sequence of Component
        The master's components.
    plan : Plan
        The plan (its stages, sources, effects and delays are used).

    Returns
    -------
    tuple of int
        Component indices, in declaration order.
    """
    n = len(components)
    last_stage = [-1] * n          # last stage evaluating each component (-1: none)
    in_loop = [False] * n
    for k, st in enumerate(plan.stages):
        for i in st.members:
            last_stage[i] = k
            in_loop[i] = in_loop[i] or st.is_loop
    # stage after which each output is final (-1: from the start of the point)
    final_at = {node: k for k, st in enumerate(plan.stages) for node in st.finals}
    for i in plan.deferred:  # published at the start of the point
        for o in components[i].output_names:
            final_at[(i, o)] = -1

    def fed_late(i: int) -> bool:
        delayed = {e.input for e in plan.effects[i] if e.config.delay_steps}
        for j, slot in enumerate(plan.sources[i]):
            if slot >= plan.n_outputs or j in delayed:
                continue  # a constant, or a delayed connection: final from the start
            c = plan.component_of(int(slot))
            node = (c, components[c].output_names[int(slot) - int(plan.output_offsets[c])])
            if final_at.get(node, -1) >= last_stage[i]:
                return True
        return False

    return tuple(i for i, c in enumerate(components) if c.input_names and (
        not plan.feedthrough[i] or i in plan.deferred or in_loop[i] or fed_late(i)))
