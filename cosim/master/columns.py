"""The recorded columns of a run, checked against its plan.

``recording.signals`` names outputs and inputs as ``component.port`` (an FMI 3 array's
name alone stands for its elements); :func:`recorded_signals` expands it (or lists
every output but the String and Binary ones), :func:`make_recorder` checks every name
and makes the :class:`~cosim.results.recording.Recorder` of a run.  Both need only the
components' declarations and the plan: a scenario is checked with them before any
component is built (:mod:`cosim.scenario.check`), the master records with them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cosim.components.component import Component
from cosim.components.text_signals import TEXT_TYPES
from cosim.results.recording import Recorder
from cosim.results.streaming import ResultStream

from ..errors import ConfigError
from .options import MasterOptions
from .plan import Plan

__all__ = ["recorded_signals", "signal_names", "make_recorder"]


def signal_names(components: Sequence[Component]) -> list[str]:
    """All outputs as ``component.output``, in value-vector order.

    Parameters
    ----------
    components : sequence of Component
        The components, in the master's order.

    Returns
    -------
    list of str
    """
    return [f"{c.name}.{o}" for c in components for o in c.output_names]


def recorded_signals(components: Sequence[Component], plan: Plan,
                     options: MasterOptions) -> tuple[str, ...]:
    """The recorded columns after ``time``.

    Parameters
    ----------
    components : sequence of Component
        The components the plan was made from (or their declarations).
    plan : Plan
        The plan.
    options : MasterOptions
        The settings (``recording``).

    Returns
    -------
    tuple of str
        ``recording.signals`` (an FMI 3 array's name alone stands for its elements
        ``name[i,j]``, row-major), else every output but the String and Binary ones
        (recorded when named: they make the CSV unreadable by ``fmpy.util.read_csv``).
    """
    rec = options.recording
    if rec.signals is None:
        return tuple(f"{c.name}.{o}" for c in components for o in c.output_names
                     if c.signal_types.get(o) not in TEXT_TYPES)
    names: list[str] = []
    for name in rec.signals:
        comp, _, port = name.partition(".")
        i = plan.index.get(comp)
        c = None if i is None else components[i]
        arrays = c.port_arrays if c is not None else {}
        if c is not None and port in arrays and port not in c.output_names \
                and port not in c.input_names:
            names += [f"{comp}.{e}" for e in arrays[port][1]]
        else:
            names.append(name)
    return tuple(names)


def make_recorder(components: Sequence[Component], plan: Plan, options: MasterOptions,
                  n_points: int | None = None, stream: ResultStream | None = None) -> Recorder:
    """The recorder of a run (checks every recorded name).

    Parameters
    ----------
    components : sequence of Component
        The components the plan was made from (or their declarations).
    plan : Plan
        The plan.
    options : MasterOptions
        The settings (``recording``, the number of points).
    n_points : int, optional
        Rows to allocate (default: every point of the run).
    stream : ResultStream, optional
        Where the rows are written as the run goes.

    Returns
    -------
    Recorder

    Raises
    ------
    ConfigError
        A signal recorded twice, or one that is neither an output nor an input.
    """
    rec = options.recording
    names = recorded_signals(components, plan, options)
    out_index = np.full(len(names), -1, dtype=np.intp)
    in_refs = []
    all_out = {n: k for k, n in enumerate(signal_names(components))}
    seen: set[str] = set()
    index = plan.index
    for col, name in enumerate(names):
        if name in seen:
            raise ConfigError("signal recorded twice", key="recording.signals", value=name)
        seen.add(name)
        if name in all_out:
            out_index[col] = all_out[name]
            continue
        comp, _, port = name.partition(".")
        if comp in index and port in components[index[comp]].input_names:
            i = index[comp]
            in_refs.append((col, i, components[i].input_names.index(port)))
            continue
        raise ConfigError("unknown signal to record; expected component.output or "
                          "component.input", key="recording.signals", value=name)
    if n_points is None:
        n_points = options.n_steps + 1
    text = {}  # String / Binary columns: text codes (cosim.components.text_signals)
    for col, name in enumerate(names):
        comp, _, port = name.partition(".")
        vtype = components[index[comp]].signal_types.get(port)
        if vtype in TEXT_TYPES:
            text[col] = vtype
    return Recorder(list(names), out_index, in_refs, n_points, rec.every, stream,
                    text_columns=text, n_outputs=len(all_out))
