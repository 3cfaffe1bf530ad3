"""Recording, separate from stepping.

The master calls :meth:`Recorder.sample` after each exchange; the recorder keeps
the chosen signals every ``every``-th communication point (``n = 0, every,
2*every, ...``) in a buffer.  It only reads the master's value vectors, it never
changes them.

In memory (no stream): the buffer holds the whole recording; a recording larger than
:data:`MEMORY_LIMIT` is refused before the run (:class:`RecordingTooLarge`, giving the
estimate and the ways out).  Streamed (a :class:`~cosim.results.streaming.ResultStream`): the
rows are appended to the CSV in chunks about once a second; the whole recording is
also kept in memory when it fits in :data:`MEMORY_LIMIT`, else only one chunk (at most
:data:`~cosim.results.streaming.MAX_CHUNK_ROWS` rows) is.  In a supervised child
(:mod:`cosim.runtime.supervisor`) a streamed run's buffer lives in memory shared with the
supervisor (:mod:`cosim.process.breadcrumbs`), which appends the rows not yet written when the
child dies: a row's ``time`` is written last, and the rows after the last one recorded
have ``time = NaN`` (set once per chunk).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from cosim.components.text_signals import TEXTS
from cosim.errors import ConfigError
from cosim.process import breadcrumbs
from cosim.results import streaming
from cosim.validation import Checker, Integer, check_fields

__all__ = ["RecordOptions", "Recorder", "RecordingTooLarge", "recording_bytes",
           "MEMORY_LIMIT"]

log = logging.getLogger(__name__)

#: Bytes a recording may take in memory (the whole grid, ``rows x columns x 8``).
MEMORY_LIMIT = 1 << 30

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
        if self.signals is not None:
            object.__setattr__(self, "signals", Checker().strings(
                self.signals, "recording.signals", "a list of 'component.variable' strings"))
        check_fields(self, {"every": Integer(minimum=1)}, "recording")


def recording_bytes(n_points: int, every: int, n_signals: int) -> int:
    """Bytes of a whole recording in memory: ``rows x (1 + signals) x 8``.

    Parameters
    ----------
    n_points : int
        Communication points of the run (``N + 1``).
    every : int
        Decimation.
    n_signals : int
        Recorded signals (the ``time`` column comes on top).

    Returns
    -------
    int
    """
    return ((n_points - 1) // every + 1) * (1 + n_signals) * 8


def _size(n: float) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:g} bytes"


class RecordingTooLarge(ConfigError):
    """The recording would not fit in memory (:data:`MEMORY_LIMIT`).

    Parameters
    ----------
    rows, columns : int
        Rows and columns (``time`` included) of the recording.
    limit : int
        The limit in bytes.
    """

    def __init__(self, rows: int, columns: int, limit: int) -> None:
        self.rows, self.columns, self.limit = rows, columns, limit
        need = rows * columns * 8
        super().__init__(
            f"the recording needs {_size(need)} in memory ({rows} points x {columns} "
            f"columns x 8 bytes), over the limit of {_size(limit)}; record every k-th "
            f"point (recording.every), fewer signals (recording.signals), or stream the "
            f"result to disk (an output folder: cosim run --out DIR, "
            f"Scenario.run(out_dir))", key="recording")


class Recorder:
    """Records chosen signals into a ``(rows, 1 + signals)`` buffer, optionally
    streamed to a CSV.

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
    stream : ResultStream, optional
        Append the rows to this stream as the run goes (see the module docstring).
    text_columns : dict of int to str, optional
        Column (index in ``names``) -> ``"String"`` / ``"Binary"``: the column holds text
        codes (:mod:`cosim.components.text_signals`), turned back into text in :meth:`data` and in
        the CSV.
    n_outputs : int, optional
        Length of the master's output vector (the fast path copies it whole only when
        every output is recorded in order).

    Raises
    ------
    RecordingTooLarge
        Without a stream, the recording would need more than :data:`MEMORY_LIMIT`.
    """

    def __init__(self, names: list[str], output_index: np.ndarray,
                 input_refs: list[tuple[int, int, int]], n_points: int, every: int,
                 stream=None, text_columns: dict[int, str] | None = None,
                 n_outputs: int | None = None) -> None:
        self.names = list(names)
        #: column index in ``names`` -> "String" / "Binary": text codes, turned back into
        #: text in :meth:`data` and in the CSV
        self.text_columns = dict(text_columns or {})
        self.every = every
        self._out_cols = np.flatnonzero(output_index >= 0) + 1
        self._out_idx = output_index[output_index >= 0]
        self._in_refs = [(c + 1, i, j) for c, i, j in input_refs]
        total = (n_points - 1) // every + 1
        need = recording_bytes(n_points, every, len(names))
        self.kept = need <= MEMORY_LIMIT
        if stream is None and not self.kept:
            raise RecordingTooLarge(total, 1 + len(names), MEMORY_LIMIT)
        if stream is not None and not self.kept:
            log.warning("the recording (%s, %d points x %d columns) is streamed to %s and "
                        "not kept in memory: the result in Python holds no rows and no "
                        "plots are drawn", _size(need), total, 1 + len(names),
                        stream.csv_path)
        cap = total if self.kept else min(total, streaming.MAX_CHUNK_ROWS)
        # in a supervised child (cosim.process.breadcrumbs), a streamed run's buffer is shared
        # with the supervisor, which appends the rows not yet on disk after a crash
        self._buf, self._shared = breadcrumbs.row_buffer(
            (cap, 1 + len(names)), stream, text=bool(self.text_columns))
        self._stream = stream
        self._base = 0          # row number of _buf[0]
        self._pos = 0           # rows in _buf
        self._flushed = 0       # rows appended to the stream
        self._chunk = 1         # rows of the next chunk (adapted to FLUSH_INTERVAL)
        self._limit = cap if stream is None else min(cap, 1)
        self._last_flush = time.perf_counter()
        # fast path: every output, in vector order, and no inputs
        self._all = (not self._in_refs and len(self._out_idx) == len(names)
                     and n_outputs in (None, len(names))
                     and np.array_equal(self._out_idx, np.arange(len(names))))
        self._invalidate(0, self._limit + 1)
        if stream is not None:
            stream.open(self.names, self.flush, text_columns=self.text_columns)
            stream.check_room(total, 1 + len(names))

    def sample(self, n: int, t: float, outputs: np.ndarray, inputs: list[np.ndarray]) -> None:
        """Record point ``n`` (at time ``t``) if it is on the recording grid."""
        if n % self.every:
            return
        row = self._buf[self._pos]
        if self._all:
            row[1:] = outputs
        else:
            row[self._out_cols] = outputs[self._out_idx]
            for col, i, j in self._in_refs:
                row[col] = inputs[i][j]
        row[0] = t  # last: a row with its time is complete (cosim.process.breadcrumbs)
        self._pos += 1
        if self._pos == self._limit:
            self._chunk_done()

    def sample_block(self, rows: np.ndarray) -> None:
        """Record several points at once: ``rows`` (``(k, 1 + signals)``: the time, then
        the columns in :attr:`names` order) are what :meth:`sample` would have recorded
        at ``k`` consecutive points of the recording grid (the compiled loop's stretch).

        Parameters
        ----------
        rows : numpy.ndarray
            The rows.
        """
        done = 0
        while done < len(rows):
            k = min(len(rows) - done, self._limit - self._pos)
            if k <= 0:  # the buffer holds the whole run: recording past it fails
                raise IndexError(f"the recording holds {len(self._buf)} rows; cannot record "
                                 f"{len(rows) - done} more")
            self._buf[self._pos:self._pos + k] = rows[done:done + k]
            self._pos += k
            done += k
            if self._pos == self._limit:
                self._chunk_done()

    def column_sources(self) -> tuple[np.ndarray, list[tuple[int, int, int]]]:
        """Where each recorded column comes from.

        Returns
        -------
        output_index : numpy.ndarray of int
            Per column (after ``time``), the index in the master's output vector, or -1
            for an input.
        input_refs : list of (int, int, int)
            ``(column, component, input)`` of the input columns (column counted after
            ``time``, as in ``output_index``).
        """
        out = np.full(len(self.names), -1, dtype=np.intp)
        out[self._out_cols - 1] = self._out_idx
        return out, [(c - 1, i, j) for c, i, j in self._in_refs]

    def _chunk_done(self) -> None:
        if self._stream is None:
            return  # the buffer holds the whole run: the next sample past it fails
        now = time.perf_counter()
        rate = (self.rows - self._flushed) / max(now - self._last_flush, 1e-9)
        self.flush()
        self._last_flush = now
        # the next chunk: about FLUSH_INTERVAL of computation, at most twice this one
        self._chunk = int(min(max(rate * streaming.FLUSH_INTERVAL, 1), 2 * self._chunk,
                              streaming.MAX_CHUNK_ROWS))
        if not self.kept:
            self._base += self._pos
            self._pos = 0
        self._limit = min(len(self._buf), self._pos + self._chunk)
        self._invalidate(self._pos, self._limit + 1)

    def _invalidate(self, start: int, stop: int) -> None:
        """``time = NaN`` in rows ``start .. stop - 1`` of a buffer shared with a
        supervisor: the rows after the last recorded one are never taken for rows
        (once per chunk, not per row)."""
        if self._shared:
            self._buf[start:stop, 0] = np.nan

    @property
    def stream(self):
        """The :class:`~cosim.results.streaming.ResultStream` the rows go to, or ``None``."""
        return self._stream

    def flush(self) -> None:
        """Append the rows recorded since the last chunk to the stream (if any)."""
        stream = self._stream
        if stream is None:
            return
        with stream.lock:  # the stream's rows are the truth (an append may be interrupted)
            done = stream.committed_rows()
            if self.rows > done:
                stream.append(done, self._buf[done - self._base:self._pos])
            self._flushed = stream.rows

    def sample_final(self, t: float, outputs: np.ndarray, inputs: list[np.ndarray]) -> None:
        """Record a last row at ``t`` whatever the recording grid (the end of a run an
        FMU terminated between two points)."""
        if self._pos == len(self._buf):
            self._buf = np.concatenate([self._buf, np.empty((1, self._buf.shape[1]))])
            self._shared = False  # (flushed right below)
        self._limit = max(self._limit, self._pos + 1)
        every, self.every = self.every, 1
        try:
            self.sample(0, t, outputs, inputs)
        finally:
            self.every = every
        self.flush()

    @property
    def rows(self) -> int:
        """Number of rows recorded so far."""
        return self._base + self._pos

    def rewind(self, rows: int) -> None:
        """Go back to ``rows`` recorded rows (after a rollback); later samples overwrite
        the rows after them (streamed: the CSV is cut back too)."""
        if not 0 <= rows <= self.rows:
            raise ValueError(f"cannot rewind to {rows} rows (recorded: {self.rows})")
        if self._stream is not None and rows < self._flushed:
            on_disk, block = self._stream.rewind(rows, read_back=not self.kept)
            self._flushed = on_disk
            if not self.kept:
                self._base = on_disk
                if block is not None:
                    self._buf[: len(block)] = block
        old_end = self._pos if self.kept else len(self._buf)
        self._pos = rows - self._base
        self._invalidate(self._pos, old_end)  # the rows rolled back are no rows
        self._limit = len(self._buf) if self._stream is None else \
            min(len(self._buf), self._pos + self._chunk)
        self._invalidate(self._pos, self._limit + 1)
        if self._pos >= self._limit:
            self._chunk_done()

    def data(self) -> np.ndarray:
        """The recorded rows as a structured array (``time`` and the names); empty
        when the recording is streamed and not kept in memory."""
        text = self.text_columns
        dtype = np.dtype([("time", np.float64)] + [(n, object if k in text else np.float64)
                                                   for k, n in enumerate(self.names)])
        rows = self._pos if self.kept else 0
        arr = np.empty(rows, dtype=dtype)
        for k, name in enumerate(("time", *self.names)):  # the dtype's fields
            if k - 1 in text:  # codes -> str (String) / bytes (Binary)
                arr[name] = [TEXTS.value(c) for c in self._buf[:rows, k]]
            else:
                arr[name] = self._buf[:rows, k]
        return arr

