"""Recording, separate from stepping.

The master calls :meth:`Recorder.sample` after each exchange; the recorder keeps
the chosen signals every ``every``-th communication point (``n = 0, every,
2*every, ...``) in a preallocated buffer.  It only reads the master's value
vectors, it never changes them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

__all__ = ["RecordOptions", "Recorder"]


@dataclass(frozen=True)
class RecordOptions:
    """What to record.

    Attributes
    ----------
    signals : tuple of str or None
        ``component.port`` names (outputs, or inputs: the value the input received);
        ``None`` records every output.
    every : int
        Keep every ``every``-th communication point.
    """

    signals: tuple[str, ...] | None = None
    every: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.every, bool) or not isinstance(self.every, int) or self.every < 1:
            raise ConfigError("every must be a positive integer", key="recording.every",
                              value=self.every)


class Recorder:
    """Records chosen signals into a preallocated ``(rows, 1 + signals)`` buffer.

    Parameters
    ----------
    names : list of str
        Column names after ``time``.
    output_index : numpy.ndarray of int
        For each column, the index into the master's output vector, or -1 for an input.
    input_refs : list of tuple
        For each input column ``(column, component index, input index)``.
    n_points : int
        Number of communication points of the run (``N + 1``).
    every : int
        Decimation.
    """

    def __init__(self, names: list[str], output_index: np.ndarray,
                 input_refs: list[tuple[int, int, int]], n_points: int, every: int) -> None:
        self.names = list(names)
        self.every = every
        self._out_cols = np.flatnonzero(output_index >= 0) + 1
        self._out_idx = output_index[output_index >= 0]
        self._in_refs = [(c + 1, i, j) for c, i, j in input_refs]
        self._buf = np.empty(((n_points - 1) // every + 1, 1 + len(names)))
        self._rows = 0
        # fast path: every output, in vector order, and no inputs
        self._all = (not self._in_refs and len(self._out_idx) == len(names)
                     and np.array_equal(self._out_idx, np.arange(len(names))))

    def sample(self, n: int, t: float, outputs: np.ndarray, inputs: list[np.ndarray]) -> None:
        """Record point ``n`` (at time ``t``) if it is on the recording grid."""
        if n % self.every:
            return
        row = self._buf[self._rows]
        row[0] = t
        if self._all:
            row[1:] = outputs
            self._rows += 1
            return
        row[self._out_cols] = outputs[self._out_idx]
        for col, i, j in self._in_refs:
            row[col] = inputs[i][j]
        self._rows += 1

    def sample_final(self, t: float, outputs: np.ndarray, inputs: list[np.ndarray]) -> None:
        """Record a last row at ``t`` whatever the recording grid (the end of a run an
        FMU terminated between two points)."""
        if self._rows == len(self._buf):
            self._buf = np.concatenate([self._buf, np.empty((1, self._buf.shape[1]))])
        every, self.every = self.every, 1
        try:
            self.sample(0, t, outputs, inputs)
        finally:
            self.every = every

    @property
    def rows(self) -> int:
        """Number of rows recorded so far."""
        return self._rows

    def rewind(self, rows: int) -> None:
        """Go back to ``rows`` recorded rows (after a rollback); later samples overwrite
        the rows after them."""
        if not 0 <= rows <= self._rows:
            raise ValueError(f"cannot rewind to {rows} rows (recorded: {self._rows})")
        self._rows = rows

    def data(self) -> np.ndarray:
        """The recorded rows as a structured array (``time`` and the names)."""
        dtype = np.dtype([("time", np.float64)] + [(n, np.float64) for n in self.names])
        arr = np.empty(self._rows, dtype=dtype)
        for k, name in enumerate(dtype.names):
            arr[name] = self._buf[: self._rows, k]
        return arr
