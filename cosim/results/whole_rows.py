"""Whole rows after a writer died: the writer's lock, :func:`repair_csv`, :func:`repair_run`.

A streamed ``result.csv`` grows by one ``write`` of whole lines per chunk, but the
kernel may cut a ``write`` short when ``kill -9`` (or any fatal signal) arrives during
it, at a page boundary: the file then ends in part of a row, which
:func:`fmpy.util.read_csv` and :func:`numpy.loadtxt` refuse, or worse, read with its
last number cut short.  No writer can prevent that, so the readers repair it:

* the writer (:class:`cosim.results.streaming.ResultStream`) holds an exclusive POSIX record
  lock on its CSV for as long as it writes (:func:`hold_writer_lock`); the kernel
  drops the lock when the process dies, however it dies, and a forked child
  (``isolation = "process"``) does not inherit it;
* :func:`repair_csv` cuts a CSV whose writer is gone back to its last whole line (a
  line without its newline is never trusted: its last number may be cut short);
* :func:`repair_run` does that for a run folder and makes ``result.json`` honest: a
  ``"running"`` status left by a dead process becomes ``"killed"``, with the rows and
  the time of the last row kept.

Readers call them before reading: ``cosim plot``, :func:`cosim.results.run_result.read_csv`, a
sweep reusing a saved run; a supervising process calls :func:`repair_run` after its
child died.  A file still being written (its lock held) is never changed.
"""

from __future__ import annotations

import errno
import importlib
import json
import logging
import os
import pathlib
from types import ModuleType

__all__ = ["repair_csv", "repair_run", "hold_writer_lock", "writer_alive", "whole_rows_end",
           "KILLED"]

#: ``result.json`` status of a run whose process died before it ended (set by
#: :func:`repair_run`).
KILLED = "killed"

log = logging.getLogger(__name__)

fcntl: ModuleType | None
try:
    fcntl = importlib.import_module("fcntl")
except ImportError:  # pragma: no cover - not POSIX: no locks, every writer taken as gone
    fcntl = None

_BLOCK = 1 << 16
_COUNT_BLOCK = 1 << 24
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


def hold_writer_lock(fd: int) -> None:
    """Take the writer's lock on the open CSV ``fd`` (held until the descriptor is
    closed or the process ends).

    Parameters
    ----------
    fd : int
        The CSV, open for writing.
    """
    if fcntl is not None:
        fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)


def _locked_by_another(fd: int, writable: bool) -> bool:
    """True if another process holds the writer's lock of the file ``fd``."""
    if fcntl is None:
        return False
    try:
        fcntl.lockf(fd, (fcntl.LOCK_EX if writable else fcntl.LOCK_SH) | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in (errno.EACCES, errno.EAGAIN):
            return True
        raise
    return False


def _written_here(path: pathlib.Path) -> bool:
    """True if a stream of this process is writing ``path`` (POSIX locks do not
    conflict within a process, and closing any descriptor of the file would drop its
    lock: such a file is not even opened)."""
    from .streaming import active_streams

    try:
        st = os.stat(path)
    except OSError:
        return False
    for stream in active_streams():
        try:
            other = os.stat(stream.csv_path)
        except OSError:
            continue
        if (other.st_dev, other.st_ino) == (st.st_dev, st.st_ino):
            return True
    return False


def writer_alive(path: str | os.PathLike) -> bool:
    """True if a process is writing the CSV ``path`` (it holds the writer's lock).

    Parameters
    ----------
    path : str or os.PathLike
        The CSV (missing: False).

    Returns
    -------
    bool
    """
    path = pathlib.Path(path)
    if _written_here(path):
        return True
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        return _locked_by_another(fd, writable=False)
    finally:
        os.close(fd)


def whole_rows_end(fd: int, size: int) -> int:
    """The byte offset just after the last newline of the file ``fd`` (0: none).

    Parameters
    ----------
    fd : int
        Open for reading.
    size : int
        Bytes in the file.

    Returns
    -------
    int
    """
    pos = size
    while pos > 0:
        start = max(0, pos - _BLOCK)
        i = os.pread(fd, pos - start, start).rfind(b"\n")
        if i >= 0:
            return start + i + 1
        pos = start
    return 0


def _count_lines(fd: int, end: int) -> int:
    n = off = 0
    while off < end:
        data = os.pread(fd, min(_COUNT_BLOCK, end - off), off)
        if not data:
            break
        n += data.count(b"\n")
        off += len(data)
    return n


def _last_time(fd: int, end: int) -> float | None:
    """The ``time`` (first field) of the last whole line before ``end`` (None: only
    the header)."""
    block = _BLOCK
    while True:
        start = max(0, end - block)
        lines = os.pread(fd, end - start, start).split(b"\n")
        if len(lines) >= 3 or start == 0:  # a whole line before the last one: found
            break
        block *= 4
    if len(lines) < 3:  # the header, or nothing
        return None
    try:
        return float(lines[-2].split(b",", 1)[0])
    except ValueError:
        return None


def _repair(path: pathlib.Path) -> tuple[int, int, bool, float | None]:
    """(whole rows, bytes cut, writer alive, time of the last whole row) of ``path``;
    the torn tail cut off when no writer holds the file and it may be written."""
    if _written_here(path):
        return 0, 0, True, None
    try:
        fd, writable = os.open(path, os.O_RDWR | _NOFOLLOW), True
    except OSError as exc:  # read-only, or a symlink (never written through): count only
        if exc.errno not in (errno.EACCES, errno.EPERM, errno.EROFS, errno.ELOOP):
            raise
        fd, writable = os.open(path, os.O_RDONLY), False
    try:
        alive = _locked_by_another(fd, writable)
        size = os.fstat(fd).st_size
        end = whole_rows_end(fd, size)
        cut = 0
        if end and end < size and writable and not alive:
            os.ftruncate(fd, end)
            os.fsync(fd)
            cut = size - end
        rows = max(0, _count_lines(fd, end) - 1)
        return rows, cut, alive, _last_time(fd, end)
    finally:
        os.close(fd)  # also drops the lock taken to check


def repair_csv(path: str | os.PathLike) -> int:
    """Cut a result CSV left by a dead writer back to its last whole row.

    A CSV ends with a newline unless its writer was killed in the middle of a
    ``write`` (``kill -9``, a crash): then its last line is part of a row.  That part
    is removed (``ftruncate``; every row before it is kept) and a one-line warning
    says so.  A file whose writer is alive, a read-only file, a symlink, or a file
    without a whole header line is not changed.  Safe to call on any CSV, any number
    of times: a whole file costs one read of its last bytes and a count of its lines.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV (``result.csv`` of a run folder).

    Returns
    -------
    int
        The whole rows in the file (after the header), counted up to the last newline
        (for a live or unwritable file too, whose torn tail is then left in place).

    Raises
    ------
    FileNotFoundError
        No such file.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> csv = pathlib.Path(tempfile.mkdtemp()) / "result.csv"
    >>> _ = csv.write_bytes(b'"time","x"\\n0,1\\n0.001,1.5\\n0.002,1.7')
    >>> repair_csv(csv), csv.read_bytes()
    (2, b'"time","x"\\n0,1\\n0.001,1.5\\n')
    """
    path = pathlib.Path(path)
    rows, cut, _, _ = _repair(path)
    if cut:
        log.warning("%s: cut a torn last row (%d bytes, left by a process that died while "
                    "writing it); the %d whole rows before it are kept", path, cut, rows)
    return rows


def repair_run(out_dir: str | os.PathLike, stem: str = "result",
               cause: str | None = None) -> str | None:
    """Make a run folder left by a dead process honest: whole rows, a true status.

    The CSV is cut back to its last whole row (:func:`repair_csv`).  If ``<stem>.json``
    still says ``"running"`` and no process writes the CSV any more, the run's process
    died before the end: the status becomes ``"killed"``, with ``message``, ``rows``
    (whole rows in the CSV), ``time_reached`` (time of the last one) and ``pid`` kept;
    the JSON is replaced atomically.  A folder whose run is still going, or that ended
    normally (any other status), is left as it is.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The run folder (``cosim run --out``, ``Scenario.run(out_dir)``, a sweep's
        ``runs/<key>``).
    stem : str
        ``result`` or ``result_<variant>``.
    cause : str, optional
        How the process ended, when the caller knows it (a supervising parent:
        ``"was killed by SIGKILL"``); default ``"died (kill -9, a crash or a power
        loss)"``.

    Returns
    -------
    str or None
        The one line saying what was repaired (also logged as a warning), or None
        when nothing was.  A JSON that cannot be replaced (a read-only folder) is left
        as it was, and the line says so: a reader is never stopped by a repair.
    """
    from .streaming import ResultWriteError, write_json_atomic

    out = pathlib.Path(out_dir)
    csv, js = out / f"{stem}.csv", out / f"{stem}.json"
    rows, cut, alive, last = _repair(csv) if csv.exists() else (0, 0, False, None)
    if alive:
        return None
    try:
        meta = json.loads(js.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        meta = None
    parts = []
    if isinstance(meta, dict) and meta.get("status") == "running":
        pid = meta.get("pid")
        how = cause or "died (kill -9, a crash or a power loss)"
        reached = "" if last is None else f" after t = {last:g} s"
        message = (f"the run's process{'' if pid is None else f' (pid {pid})'} {how}"
                   f"{reached}, before the run ended")
        meta.update(status=KILLED, message=message, rows=rows, time_reached=last,
                    failure_time=last)
        try:
            write_json_atomic(js, meta)
            note = f"{js.name} status set to '{KILLED}'"
        except ResultWriteError as exc:  # a read-only folder: said, not fatal to a reader
            note = f"{js.name} left as it was ({exc})"
        kept = f"{csv.name} keeps its {rows} whole rows" if csv.exists() else \
            f"no {csv.name} was written"
        parts.append(f"{message}: {note}, {kept}")
    if cut:
        parts.append(f"a torn last row ({cut} bytes) cut from {csv.name}"
                     + ("" if parts else f", the {rows} whole rows before it kept"))
    if not parts:
        return None
    line = f"{out}: " + "; ".join(parts)
    log.warning("%s", line)
    return line
