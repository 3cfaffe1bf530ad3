"""Results streamed to disk while a run goes: ``result.csv`` grows in chunks.

A :class:`ResultStream` owns ``<out_dir>/<stem>.csv`` and ``<out_dir>/<stem>.json``
of one run.  When the run starts it writes the CSV header and a ``.json`` with
``"status": "running"``; the :class:`~cosim.results.recording.Recorder` appends the recorded
rows in chunks (one ``write`` each, whole lines only) about once a second, and the file
is ``fsync``-ed at most once a second; :meth:`ResultStream.finish` writes the last rows
and replaces the ``.json`` with the run's final metadata (written to a temporary file,
then renamed: no partial ``.json`` is ever left).

What a folder holds after a run that ended early (see ``docs/master.md``):

* ``status`` ``"failed"`` / ``"diverged"`` / ``"interrupted"`` (SIGINT, SIGTERM) /
  ``"timeout"`` (wall-clock limit): the CSV holds every row recorded;
* ``status`` ``"crashed"``: an FMU crashed the supervised process of ``cosim run`` or
  of a sweep point; its supervisor (:mod:`cosim.runtime.supervisor`) appended the rows not yet
  written and wrote the JSON: the CSV holds every row recorded;
* ``status`` ``"running"`` with no process running: the process died (``kill -9``, a
  crash inside an FMU, power loss); the CSV holds every complete row up to the last
  chunk written (the rows of the last second or so are lost, and at least half of the
  rows recorded since the start are on disk); after a power loss, the rows up to the
  last ``fsync``.  The next reader (:func:`repair_run`) makes the status ``"killed"``.

The CSV is a valid file for :func:`fmpy.util.read_csv` or :func:`numpy.loadtxt`: a
failed write (``ENOSPC``) is truncated back to the last complete line, and a last row
torn by ``kill -9`` in the middle of a ``write`` is cut by the next reader
(:func:`repair_csv`, :mod:`cosim.results.whole_rows`); the writer holds a lock on the CSV while
it writes, so that a live file is never cut.  The CSV is created beside its name and
renamed into place: a symlink at ``result.csv`` is replaced, never written through.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import pathlib
import shutil
import threading
import time
import weakref
from array import array
from collections.abc import Callable
from typing import Any

import numpy as np

from cosim.atomic import atomic_path
from cosim.components.text_signals import TEXTS, csv_field
from cosim.errors import UserError

from .whole_rows import hold_writer_lock, repair_csv, repair_run, writer_alive

__all__ = ["ResultStream", "ResultWriteError", "ResultInUse", "format_rows", "parse_rows",
           "write_json_atomic", "active_streams", "repair_csv", "repair_run",
           "FLUSH_INTERVAL", "FSYNC_INTERVAL", "MAX_CHUNK_ROWS"]

#: Seconds of computation between two chunks written (the chunk size adapts to it).
FLUSH_INTERVAL = 1.0
#: Minimum seconds between two ``fsync`` of the CSV.
FSYNC_INTERVAL = 1.0
#: Largest chunk, in rows: the recorder's buffer when the recording is not kept in memory.
MAX_CHUNK_ROWS = 8192

log = logging.getLogger(__name__)

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)

_ACTIVE: weakref.WeakSet[ResultStream] = weakref.WeakSet()


def active_streams() -> list[ResultStream]:
    """The streams open in this process (the watchdog finishes them before exiting).

    Returns
    -------
    list of ResultStream
    """
    return list(_ACTIVE)


class ResultWriteError(UserError):
    """Writing a result file failed (a full disk, a lost mount, no permission).

    The command line prints it on one line and exits with code 2; what was written
    before is kept.

    Parameters
    ----------
    path : path
        The file.
    error : OSError
        The operating system's error.
    rows : int
        Rows on disk in the CSV.
    """

    def __init__(self, path: str | os.PathLike, error: OSError, rows: int | None = None) -> None:
        self.path, self.errno, self.rows = str(path), error.errno, rows
        reason = os.strerror(error.errno) if error.errno else str(error)
        kept = "" if rows is None else f"; the {rows} rows written before are kept"
        super().__init__(f"cannot write {path}: {reason} (errno {error.errno}"
                         f"{' ' + errno.errorcode.get(error.errno, '') if error.errno else ''})"
                         f"{kept}")


class ResultInUse(UserError):
    """The output folder's CSV is being written by another running process.

    Parameters
    ----------
    path : path
        The CSV.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = str(path)
        super().__init__(f"cannot write {path}: another running process is writing it "
                         f"(the .json beside it names its pid); wait for it to end or choose "
                         f"another output folder")


def format_rows(block: np.ndarray, text_columns: dict[int, str] | None = None) -> bytes:
    """CSV lines of a 2-D float block: comma separated, 17 significant digits.

    The same text as :func:`cosim.results.run_result.write_csv` (:func:`numpy.savetxt` with
    ``fmt="%.17g"``), so a streamed file and a file written at the end are identical.

    Parameters
    ----------
    block : numpy.ndarray
        Rows x columns of floats (``time`` first).
    text_columns : dict of int to str, optional
        Columns (their index after ``time``) holding text codes
        (:mod:`cosim.components.text_signals`): written as quoted text (a Binary as hex digits).

    Returns
    -------
    bytes
    """
    if not len(block):
        return b""
    if text_columns:
        rows = [[csv_field(TEXTS.value(x)) if k - 1 in text_columns else f"{x:.17g}"
                 for k, x in enumerate(row)] for row in block.tolist()]
        return "".join(",".join(r) + "\n" for r in rows).encode("utf-8")
    line = ",".join(["%.17g"] * block.shape[1]) + "\n"
    return ((line * len(block)) % tuple(block.ravel().tolist())).encode("ascii")


def parse_rows(lines: list[str], text_columns: dict[int, str] | None = None) -> np.ndarray:
    """The block of :func:`format_rows` back from its lines (texts as their codes).

    Parameters
    ----------
    lines : list of str
        CSV lines without the header.
    text_columns : dict of int to str, optional
        As for :func:`format_rows`.

    Returns
    -------
    numpy.ndarray
    """
    if not text_columns:
        return np.array([[float(x) for x in ln.split(",")] for ln in lines])
    import csv

    out = []
    for row in csv.reader(lines):
        out.append([float(x) if k - 1 not in text_columns else TEXTS.code(
            bytes.fromhex(x) if text_columns[k - 1] == "Binary" else x)
            for k, x in enumerate(row)])
    return np.array(out)


def write_json_atomic(path: str | os.PathLike, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and a rename.

    Parameters
    ----------
    path : path
        The file written.
    data : dict
        JSON-able (other values are written as ``str``).

    Raises
    ------
    ResultWriteError
        The write failed; the temporary file is removed and ``path`` is unchanged.
    """
    path = pathlib.Path(path)
    try:
        with atomic_path(path) as tmp, open(tmp, "w") as fh:
            json.dump(data, fh, indent=2, sort_keys=True, default=str)
            fh.flush()
    except OSError as exc:
        raise ResultWriteError(path, exc) from exc


class ResultStream:
    """The streamed ``<stem>.csv`` and ``<stem>.json`` of one run.

    Parameters
    ----------
    out_dir : path
        The output folder (created).
    stem : str
        File name stem (``result``, ``result_<variant>``).
    metadata : dict, optional
        Written with ``"status": "running"`` when the stream opens (scenario, versions).

    Notes
    -----
    The :class:`~cosim.results.recording.Recorder` given this stream calls :meth:`open`,
    :meth:`append` and :meth:`rewind`; :meth:`finish` (the run's end) or
    :meth:`abandon` (a watchdog about to end the process) close it.  ``append`` and
    ``finish`` hold a lock, so a watchdog thread can finish a stream while the main
    thread is stuck in an FMU call.
    """

    def __init__(self, out_dir: str | os.PathLike, stem: str = "result",
                 metadata: dict | None = None) -> None:
        self.dir = pathlib.Path(out_dir)
        self.csv_path = self.dir / f"{stem}.csv"
        self.json_path = self.dir / f"{stem}.json"
        self.metadata = dict(metadata or {})
        self.finished = False
        self.lock = threading.RLock()
        self._fd: int | None = None
        # (rows on disk, bytes on disk, time of the last row, chunk in flight): replaced
        # as a whole, so that an exception raised asynchronously (a signal handler, the
        # watchdog's RunTimeout) between two statements never leaves it half updated;
        # a chunk in flight is settled from the file's size (_settle)
        self._state: tuple[int, int, float | None, tuple | None] = (0, 0, None, None)
        self._chunk_rows = array("q")    # first row of each chunk written
        self._chunk_offsets = array("q")  # its byte offset
        self._last_fsync = time.monotonic()
        self._pending: Callable[[], None] | None = None
        self._text_columns: dict[int, str] = {}

    @property
    def rows(self) -> int:
        """Rows in the CSV (after the last complete chunk)."""
        return self._state[0]

    @property
    def last_time(self) -> float | None:
        """Time of the last row in the CSV."""
        return self._state[2]

    # ---------------------------------------------------------------- writing
    def open(self, names: list[str], flush_pending: Callable[[], None] | None = None,
             text_columns: dict[int, str] | None = None) -> None:
        """Create the CSV with its header (``time`` and ``names``) and the ``running`` JSON.

        Parameters
        ----------
        names : list of str
            Column names after ``time``.
        flush_pending : callable, optional
            Writes the rows recorded but not yet appended (the recorder's); called by
            :meth:`finish` and :meth:`abandon`.
        text_columns : dict of int to str, optional
            The String / Binary columns (index in ``names`` -> type): text codes in the
            blocks appended, written as text (:func:`format_rows`).
        """
        self._pending = flush_pending
        self._text_columns = dict(text_columns or {})
        header = (",".join(f'"{n}"' for n in ["time", *names]) + "\n").encode()
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            if writer_alive(self.csv_path):
                raise ResultInUse(self.csv_path)
            # the old CSV goes first, then the "running" JSON, then the new CSV (its
            # header written, renamed into place): a process killed in between leaves
            # no CSV, never the old rows under the new run's JSON; a symlink at the
            # CSV's name is replaced, its target is left as it was
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.csv_path)
        except OSError as exc:
            raise ResultWriteError(self.csv_path, exc) from exc
        self.metadata.update(status="running", pid=os.getpid(), started_at=time.time(),
                             csv=self.csv_path.name)
        write_json_atomic(self.json_path, self.metadata)
        try:
            with atomic_path(self.csv_path) as tmp:
                self._fd = os.open(tmp, os.O_RDWR | os.O_APPEND | _NOFOLLOW)
                hold_writer_lock(self._fd)
                self._write_all(header)
        except OSError as exc:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None
            raise ResultWriteError(self.csv_path, exc) from exc
        self._state = (0, len(header), None, None)
        _ACTIVE.add(self)

    def committed_rows(self) -> int:
        """Rows in the CSV, a chunk interrupted in flight settled first."""
        with self.lock:
            self._settle()
            return self.rows

    def append(self, first_row: int, block: np.ndarray) -> None:
        """Append rows ``first_row ..`` (a 2-D block, ``time`` first) as one chunk.

        Raises
        ------
        ResultWriteError
            The write failed (``ENOSPC``...): the file is truncated back to the rows
            written before, which are kept.
        """
        if not len(block):
            return
        with self.lock:
            if self.finished or self._fd is None:
                return
            self._settle()
            rows, size, last, _ = self._state
            if first_row != rows:
                raise ValueError(f"rows {first_row}.. appended after {rows} rows")
            data = format_rows(block, self._text_columns)
            t_last = float(block[-1, 0])
            self._state = (rows, size, last, (rows, len(block), size, size + len(data), t_last))
            try:
                self._write_all(data)
            except OSError as exc:
                try:  # keep whole lines only
                    os.ftruncate(self._fd, size)
                except OSError:
                    pass
                self._state = (rows, size, last, None)
                raise ResultWriteError(self.csv_path, exc, rows) from exc
            self._chunk_rows.append(rows)
            self._chunk_offsets.append(size)
            self._state = (rows + len(block), size + len(data), t_last, None)
            now = time.monotonic()
            if now - self._last_fsync >= FSYNC_INTERVAL:
                os.fsync(self._fd)
                self._last_fsync = now

    def _write_all(self, data: bytes) -> None:
        fd = self._fd
        assert fd is not None, "written while open (by open and append)"
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]

    def _settle(self) -> None:
        """Complete the bookkeeping of a chunk whose ``append`` was interrupted after
        (or while) writing it: kept if the file holds all of it, else cut off."""
        rows, size, last, inflight = self._state
        if inflight is None or self._fd is None:
            return
        first, n, start, end, t_last = inflight
        actual = os.fstat(self._fd).st_size
        if actual == end:
            if not self._chunk_rows or self._chunk_rows[-1] != first:
                self._chunk_rows.append(first)
                self._chunk_offsets.append(start)
            self._state = (first + n, end, t_last, None)
            return
        if actual != start:
            os.ftruncate(self._fd, start)
        if self._chunk_rows and self._chunk_rows[-1] == first:
            self._chunk_rows.pop()
            self._chunk_offsets.pop()
        self._state = (rows, start, last, None)

    def rewind(self, rows: int, read_back: bool) -> tuple[int, np.ndarray | None]:
        """Cut the CSV back before row ``rows`` (a rollback of the run).

        The file is truncated at the start of the chunk holding row ``rows``.

        Parameters
        ----------
        rows : int
            Rows to keep.
        read_back : bool
            Return the rows between that chunk's start and ``rows`` (the caller does
            not hold them in memory).

        Returns
        -------
        (int, numpy.ndarray or None)
            The rows now on disk, and the rows read back.
        """
        with self.lock:
            self._settle()
            on_disk, size, _, _ = self._state
            if rows >= on_disk:
                return on_disk, None
            fd = self._fd
            assert fd is not None, "a stream is rewound while open (by its recorder)"
            k = int(np.searchsorted(np.frombuffer(self._chunk_rows, dtype=np.int64), rows,
                                    side="right")) - 1
            start_row, offset = self._chunk_rows[k], self._chunk_offsets[k]
            block = None
            if read_back and rows > start_row:
                text = os.pread(fd, size - offset, offset).decode("utf-8")
                lines = text.splitlines()[: rows - start_row]
                block = parse_rows(lines, self._text_columns)
            os.ftruncate(fd, offset)
            del self._chunk_rows[k:]
            del self._chunk_offsets[k:]
            self._state = (start_row, offset, None, None)  # last_time: set by the next chunk
            return start_row, block

    def write_pending(self) -> None:
        """Append the rows recorded but not written yet (the recorder's)."""
        with self.lock:
            if self._pending is not None and not self.finished:
                self._pending()

    def check_room(self, rows: int, columns: int) -> None:
        """Warn when the CSV of ``rows x columns`` values (about 24 bytes each) will not
        fit in the free space of the output folder's file system."""
        need = rows * columns * 24
        try:
            free = shutil.disk_usage(self.dir).free
        except OSError:
            return
        if need > free:
            log.warning("the result will need about %.3g GB in %s (%d rows x %d columns), "
                        "more than the %.3g GB free: the run will stop with 'disk full' "
                        "(record fewer points with recording.every or fewer signals)",
                        need / 1e9, self.csv_path, rows, columns, free / 1e9)

    # ---------------------------------------------------------------- closing
    def finish(self, metadata: dict) -> None:
        """Write the pending rows, ``fsync`` and close the CSV, write the final JSON.

        Parameters
        ----------
        metadata : dict
            The run's metadata (``status`` ...); ``rows`` and ``csv`` are added.

        Raises
        ------
        ResultWriteError
            A write failed (the CSV keeps the rows written before).
        """
        with self.lock:
            if self.finished:
                return
            failure = None
            try:
                self._settle()
                if self._pending is not None:
                    self._pending()
            except ResultWriteError as exc:  # the disk is full: say so in the JSON
                failure = exc
                metadata = {**metadata, "status": "failed", "message": str(exc)}
            finally:
                self._close()
            self.metadata.update(metadata)
            self.metadata.update(rows=self.rows, csv=self.csv_path.name,
                                 time_reached=self.last_time)
            self.metadata.pop("pid", None)
            try:
                write_json_atomic(self.json_path, self.metadata)
            except ResultWriteError:
                if failure is None:
                    raise
            if failure is not None:
                raise failure

    def abandon(self, status: str, message: str, timeout: float = 2.0) -> bool:
        """Finish from another thread before the process ends (watchdog).

        Parameters
        ----------
        status, message : str
            The run's status (``"timeout"``, ``"interrupted"``) and why.
        timeout : float
            Seconds to wait for the main thread's write in progress.

        Returns
        -------
        bool
            True if the stream was finished here.
        """
        if not self.lock.acquire(timeout=timeout):
            return False
        try:
            if self.finished:
                return False
            try:
                self.finish({"status": status, "message": message})
            except ResultWriteError:
                return False
            return True
        finally:
            self.lock.release()

    def _close(self) -> None:
        self.finished = True
        _ACTIVE.discard(self)
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.fsync(fd)
            except OSError:
                pass
            os.close(fd)

    def __del__(self) -> None:  # a stream dropped without finish: close the descriptor
        fd = getattr(self, "_fd", None)
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass

    def describe(self) -> dict[str, Any]:
        """``{"csv": path, "rows": n}`` of what is on disk."""
        return {"csv": str(self.csv_path), "rows": self.rows}
