"""Time-only components tabulated on the communication grid.

A component without inputs that provides ``outputs_on_grid(times)`` (every
:class:`~cosim.components.sources.Source`) depends on time alone: when a run starts its outputs
at every point ``t_n = t0 + n*H`` are computed at once (vectorised, bit-identical to
evaluating it at each point), and at each due point the master copies row ``n`` into
the value vector instead of calling ``set_time``, ``evaluate`` and ``step``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cosim.components.component import Component, offers

from .options import MasterOptions
from .plan import Plan

__all__ = ["SourceTables", "MAX_TABLE_VALUES"]

#: Largest table (points x outputs) kept for one component; larger ones are evaluated
#: point by point (8 bytes a value).
MAX_TABLE_VALUES = 4_000_000


class SourceTables:
    """The tabulated components of a run and their tables.

    Parameters
    ----------
    components : sequence of Component
        The master's components.
    plan : Plan
        The master's plan.
    options : MasterOptions
        Simulation settings (the grid).

    Attributes
    ----------
    tabulated : frozenset of int
        The tabulated components.
    every_point : tuple or None
        ``(output slots, table)`` of the tabulated components due at every point,
        their tables side by side (one copy per point).
    at_instants : list of (int, slice, numpy.ndarray)
        ``(component, its output slots, table)`` of the others (multi-rate, jitter).
    """

    def __init__(self, components: Sequence[Component], plan: Plan,
                 options: MasterOptions) -> None:
        N = options.n_steps
        times = None  # the grid, made only when a component is tabulated (a long run has none)
        tables: dict[int, np.ndarray] = {}
        for i, c in enumerate(components):
            if (not offers(c, "outputs_on_grid") or c.input_names
                    or i in plan.computation_delay
                    or (N + 1) * len(c.output_names) > MAX_TABLE_VALUES):
                continue
            if times is None:
                times = options.start + np.arange(N + 1) * options.step  # t0 + n*H, as the loop
            table = c.outputs_on_grid(times)
            if table is None:
                continue  # it raises at some point: evaluated point by point
            table = np.ascontiguousarray(table, dtype=float)
            if table.shape != (N + 1, len(c.output_names)):
                raise ValueError(f"{c.name}: outputs_on_grid returned shape {table.shape}, "
                                 f"expected {(N + 1, len(c.output_names))}")
            tables[i] = table
        self.tabulated = frozenset(tables)
        self._tables = tables
        always = [i for i in tables if plan.decimation[i] == 1 and i not in plan.jitter]
        self.every_point = None
        if always:
            idx = np.concatenate([np.arange(plan.output_offsets[i], plan.output_offsets[i + 1])
                                  for i in always]).astype(np.intp)
            contiguous = bool(np.all(np.diff(idx) == 1))
            self.every_point = (slice(int(idx[0]), int(idx[-1]) + 1) if contiguous else idx,
                                np.hstack([tables[i] for i in always]))
        self.at_instants = [(i, slice(int(plan.output_offsets[i]),
                                      int(plan.output_offsets[i + 1])), tables[i])
                            for i in tables if i not in always]

    def table_of(self, i: int) -> np.ndarray:
        """The table of tabulated component ``i``: its outputs at every point.

        Parameters
        ----------
        i : int
            A component of :attr:`tabulated`.

        Returns
        -------
        numpy.ndarray
            Shape ``(N + 1, n_outputs)``.
        """
        return self._tables[i]

    def write(self, outputs: np.ndarray, due: list[bool], n: int) -> None:
        """Copy the rows of point ``n`` of the due tabulated components into ``outputs``.

        Parameters
        ----------
        outputs : numpy.ndarray
            The outputs part of the value vector.
        due : list of bool
            Which components are due.
        n : int
            The point.
        """
        if self.every_point is not None:
            slots, table = self.every_point
            outputs[slots] = table[n]
        for i, slots, table in self.at_instants:
            if due[i]:
                outputs[slots] = table[n]
