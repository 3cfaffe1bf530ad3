"""What a supervised run leaves, in memory shared with its supervisor, for after its death.

A supervised run (:mod:`cosim.runtime.supervisor`: ``cosim run``, each sweep point) executes in
a child process.  Before forking, the supervisor creates a :class:`SharedRegion` (a
``memfd``, or an unlinked temporary file where there is none, mapped ``MAP_SHARED``);
the child writes into it as it runs and the parent reads it after the child ended,
however it ended (a signal, ``abort()``, ``exit(0)`` or ``_exit(0)`` inside an FMU, a
stack overflow):

* the **breadcrumb**: the FMU call in progress.  :class:`~cosim.fmi.fmu_component.FMUComponent`
  writes a call code into a word before each call of the FMU, the master's loop the
  time of the point into another (one store each: no system call, no lock; set-up
  calls write both); the compiled loop keeps its point, component and call in its
  ``status`` array, which lives in the region.  The codes name
  ``(component, call)`` pairs registered once (:func:`call_code`).
* the **rows not yet on disk**: the buffer of a streamed run's
  :class:`~cosim.results.recording.Recorder` and the compiled loop's block of rows live in the
  region (:func:`row_buffer`); the supervisor appends the rows the CSV lacks.  The
  recorder keeps the ``time`` of the rows after its last one ``NaN`` (set once per
  chunk) and writes a row's ``time`` last, so that the valid rows are the prefix of
  increasing times.
* the **exit report**: the child writes its exit code (and a message) just before it
  ends (:func:`report_exit`); a child that ended without one crashed.

Outside a supervised child (the Python API: ``Scenario.run``, ``Master.run``) the same
calls write into private memory and nothing reads it.  The region is laid out as: a
header of words (:data:`EXIT`, :data:`CODE`, :data:`TIME`, :data:`MODE`,
:data:`STATUS`), a JSON registry (the call names, the row buffers with their CSV and
JSON files, the compiled loop's time grid and call codes), then the row buffers.
"""

from __future__ import annotations

import json
import mmap
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

from cosim.time_format import format_time

__all__ = ["SharedRegion", "Snapshot", "RowBuffer", "crumbs", "call_code", "row_buffer",
           "compiled_status", "compiled_mode", "register_compiled", "report_exit",
           "current", "set_current", "call_in_progress", "set_in_flight", "hand_over_in_flight", "EXIT", "CODE", "TIME", "MODE", "STATUS", "DATA_SIZE"]

# words of the header (8 bytes each; the float words are read through a float64 view)
MAGIC = 0          #: int: :data:`_MAGIC` once initialized
EXIT = 1           #: int: 0 while running, ``1 + exit code`` once the child reported it
CODE = 2           #: float: the call code of the breadcrumb (-1: none)
TIME = 3           #: float: its time
MODE = 4           #: int: 1 while the compiled loop runs a stretch
STATUS = 8         #: int[6]: the compiled loop's status array (point, component, call...)
_REGISTRY = 4096   # byte offset: int64 length, then the JSON registry
_DATA = 1 << 20    # byte offset of the row buffers
_MAGIC = 0x436F73696D434242
#: Bytes available to row buffers in a region (virtual: pages are allocated when written).
DATA_SIZE = 6 << 30

_PRIVATE = memoryview(bytearray(64)).cast("d")  # breadcrumbs nobody reads


@dataclass(frozen=True)
class RowBuffer:
    """A row buffer of the region as the registry describes it.

    Attributes
    ----------
    kind : str
        ``"recorder"`` (the recorder's buffer: the valid rows are the prefix of
        increasing times) or ``"block"`` (the compiled loop's block: the first
        ``status[5]`` rows are valid).
    csv, json : str
        The stream's files.
    offset, rows, cols : int
        Where the float64 buffer is and its shape.
    text : bool
        It has String / Binary columns (codes only this process could turn into text).
    """

    kind: str
    csv: str
    json: str
    offset: int
    rows: int
    cols: int
    text: bool = False


@dataclass
class Snapshot:
    """What the parent reads from the region after the child ended.

    Attributes
    ----------
    exit_code : int or None
        The code the child reported, ``None`` if it ended without reporting (crashed).
    exit_message : str
        The message reported with it (the watchdog's line).
    component, call : str or None
        The breadcrumb: the FMU call in progress (or the last one started).
    time : float or None
        Its time.
    buffers : list of RowBuffer
    """

    exit_code: int | None
    exit_message: str = ""
    component: str | None = None
    call: str | None = None
    time: float | None = None
    buffers: list[RowBuffer] = field(default_factory=list)
    block_rows: int = 0


class SharedRegion:
    """A ``MAP_SHARED`` memory region, created by the supervisor before forking.

    Parameters
    ----------
    size : int
        Bytes after the header (virtual: only the pages written take memory).
    """

    def __init__(self, size: int = DATA_SIZE) -> None:
        total = _DATA + size
        if hasattr(os, "memfd_create"):
            self.fd = os.memfd_create("cosim-run", os.MFD_CLOEXEC)
        else:  # pragma: no cover - systems without memfd
            fd, path = tempfile.mkstemp(prefix="cosim-run-")
            os.unlink(path)
            self.fd = fd
        os.ftruncate(self.fd, total)
        self.map = mmap.mmap(self.fd, total, mmap.MAP_SHARED)
        self.words = np.frombuffer(self.map, dtype=np.int64, count=_REGISTRY // 8 + 1)
        self.floats = memoryview(self.map)[:_REGISTRY].cast("d")
        self.words[MAGIC] = _MAGIC
        self.floats[CODE] = -1.0
        self._next = _DATA
        self._end = total
        self._calls: dict[tuple[str, str], int] = {}
        self._registry: dict = {"calls": [], "buffers": [], "compiled": None}
        #: set in a sweep point's child: the watchdog prints no line of its own
        self.quiet = False

    # ------------------------------------------------------------ child side
    def call_code(self, component: str, call: str) -> float:
        """The code of ``(component, call)``, registered on first use (:func:`call_code`)."""
        code = self._calls.get((component, call))
        if code is None:
            code = self._calls[(component, call)] = len(self._registry["calls"])
            self._registry["calls"].append([component, call])
            self._write_registry()
        return float(code)

    def row_buffer(self, shape: tuple[int, int], kind: str, csv: str, json_path: str,
                   text: bool) -> np.ndarray | None:
        """A buffer in the region registered for the stream's files, or ``None`` when
        the region is full (:func:`row_buffer`)."""
        rows, cols = shape
        size = rows * cols * 8
        start = (self._next + 63) // 64 * 64
        if start + size > self._end:
            return None
        self._next = start + size
        self._registry["buffers"].append(dict(kind=kind, csv=csv, json=json_path,
                                              offset=start, rows=rows, cols=cols, text=text))
        self._write_registry()
        return np.frombuffer(self.map, dtype=np.float64, count=rows * cols,
                             offset=start).reshape(rows, cols)

    def register_compiled(self, t0: float, H: float, codes: list[list[float]]) -> None:
        """Register the compiled loop's grid and call codes (:func:`register_compiled`)."""
        self._registry["compiled"] = {"t0": t0, "H": H, "codes": codes}
        self._write_registry()

    def report_exit(self, code: int, message: str = "") -> None:
        """Write the exit report (:func:`report_exit`)."""
        if message:
            self._registry["exit_message"] = message
            self._write_registry()
        self.words[EXIT] = 1 + int(code)

    def reset(self) -> None:
        """Start a new run in the same child (:mod:`cosim.runtime.point_process`: a
        sweep's next point): no breadcrumb, no exit report, no row buffers, no compiled
        loop.  The call codes stay registered (an object may hold its codes), so the
        registry of calls only grows with new ``(component, call)`` pairs."""
        self.words[EXIT] = 0
        self.floats[CODE] = -1.0
        self.floats[TIME] = 0.0
        self.words[MODE] = 0
        self.words[STATUS:STATUS + 6] = 0
        self._next = _DATA
        self._registry = {"calls": self._registry["calls"], "buffers": [], "compiled": None}
        self._write_registry()

    def _write_registry(self) -> None:
        data = json.dumps(self._registry).encode()
        if _REGISTRY + 8 + len(data) > _DATA:
            return  # (a registry of more than a megabyte: the old one stays)
        self.words[_REGISTRY // 8] = 0
        self.map[_REGISTRY + 8:_REGISTRY + 8 + len(data)] = data
        self.words[_REGISTRY // 8] = len(data)

    # ------------------------------------------------------------ parent side
    def read(self) -> Snapshot:
        """The exit report, the breadcrumb and the row buffers (after the child ended).

        Returns
        -------
        Snapshot
        """
        n = int(self.words[_REGISTRY // 8])
        try:
            registry = json.loads(bytes(self.map[_REGISTRY + 8:_REGISTRY + 8 + n])) if n \
                else {}
        except ValueError:  # pragma: no cover - torn by a kill during an update
            registry = {}
        calls = registry.get("calls", [])
        reported = int(self.words[EXIT])
        snap = Snapshot(exit_code=reported - 1 if reported else None,
                        exit_message=registry.get("exit_message", ""),
                        buffers=[RowBuffer(**b) for b in registry.get("buffers", [])],
                        block_rows=int(self.words[STATUS + 5]))
        compiled = registry.get("compiled")
        if self.words[MODE] == 1 and compiled is not None:
            point, comp, call = (int(x) for x in self.words[STATUS + 1:STATUS + 4])
            codes = compiled["codes"]
            if 0 <= comp < len(codes) and 0 <= call < 3:
                code = int(codes[comp][call])
                snap.component, snap.call = calls[code]
                snap.time = compiled["t0"] + point * compiled["H"]
            return snap
        code = int(self.floats[CODE])
        if 0 <= code < len(calls):
            snap.component, snap.call = calls[code]
            snap.time = float(self.floats[TIME])
        return snap

    def rows(self, buffer: RowBuffer) -> np.ndarray:
        """The buffer's array (read in the parent).

        Parameters
        ----------
        buffer : RowBuffer
            From :meth:`read`.

        Returns
        -------
        numpy.ndarray
        """
        return np.frombuffer(self.map, dtype=np.float64, count=buffer.rows * buffer.cols,
                             offset=buffer.offset).reshape(buffer.rows, buffer.cols)

    def close(self) -> None:
        """Unmap and close (the pages are freed)."""
        del self.words, self.floats
        try:
            self.map.close()
        except BufferError:  # a view still exported: freed with it
            pass
        os.close(self.fd)


#: The region of this process when it is a supervised child (set by the supervisor).
_REGION: SharedRegion | None = None


if hasattr(os, "register_at_fork"):  # a process forked by the run (cosim.fmi.isolation) is
    # not the supervised child: its calls leave no breadcrumb in the region
    os.register_at_fork(after_in_child=lambda: set_current(None))


def current() -> SharedRegion | None:
    """The region of this process when it is a supervised child, else ``None``."""
    return _REGION


def set_current(region: SharedRegion | None) -> None:
    """Make ``region`` this process's (the supervisor, in the child after the fork).

    Parameters
    ----------
    region : SharedRegion or None
    """
    global _REGION
    _REGION = region


def crumbs() -> memoryview[float]:
    """The breadcrumb words (a float64 memoryview): write ``[CODE]`` and ``[TIME]``
    before an FMU call.  Private memory outside a supervised child."""
    return _REGION.floats if _REGION is not None else _PRIVATE


def call_code(component: str, call: str) -> float:
    """The breadcrumb code of ``component``'s ``call`` (registered on first use).

    Parameters
    ----------
    component, call : str
        ``"plant"``, ``"fmi2DoStep"``.

    Returns
    -------
    float
        The code (``-1`` outside a supervised child).
    """
    return _REGION.call_code(component, call) if _REGION is not None else -1.0


def row_buffer(shape: tuple[int, int], stream, kind: str = "recorder",
               text: bool = False) -> tuple[np.ndarray, bool]:
    """A float64 buffer of rows, in the region when this is a supervised child
    streaming to ``stream`` (else, or when the region is full, private memory).

    Parameters
    ----------
    shape : (int, int)
        Rows and columns.
    stream : ResultStream or None
        The stream the rows go to.
    kind : str
        ``"recorder"`` or ``"block"`` (see :class:`RowBuffer`).
    text : bool
        The rows hold text codes.

    Returns
    -------
    (numpy.ndarray, bool)
        The buffer and whether it is in the region.
    """
    if _REGION is not None and stream is not None and shape[0] * shape[1]:
        buf = _REGION.row_buffer(shape, kind, str(stream.csv_path), str(stream.json_path),
                                 text)
        if buf is not None:
            return buf, True
    return np.empty(shape), False


def compiled_status() -> np.ndarray:
    """The compiled loop's status array (6 int64), in the region when supervised."""
    if _REGION is not None:
        return _REGION.words[STATUS:STATUS + 6]
    return np.zeros(6, dtype=np.int64)


def compiled_mode(on: bool) -> None:
    """Say whether the compiled loop is running a stretch (its status is the crumb).

    Parameters
    ----------
    on : bool
    """
    if _REGION is not None:
        _REGION.words[MODE] = int(on)


def register_compiled(t0: float, H: float, names: list[tuple[str, str, str, str]]) -> None:
    """Register the compiled loop's components and its grid ``t0 + n H``.

    Parameters
    ----------
    t0, H : float
        Start time and communication step.
    names : list of (str, str, str, str)
        Per component: its name and its set, get and step calls' names.
    """
    if _REGION is not None:
        _REGION.register_compiled(t0, H, [[_REGION.call_code(c, s), _REGION.call_code(c, g),
                                           _REGION.call_code(c, st)] for c, s, g, st in names])


def call_in_progress() -> str:
    """The breadcrumb as words, ``"plant: fmi2DoStep at t = 0.5"`` (``"the FMU call"``
    outside a supervised child or before any FMU call).

    Returns
    -------
    str
    """
    snap = _REGION.read() if _REGION is not None else None
    if snap is None or snap.component is None or snap.time is None:
        return "the FMU call"
    return f"{snap.component}: {snap.call} at t = {format_time(snap.time)}"


_IN_FLIGHT = None


def set_in_flight(hand_over) -> None:
    """While the compiled loop runs a stretch: ``hand_over()`` gives the recorder the
    stretch's rows computed so far.

    Parameters
    ----------
    hand_over : callable or None
        ``None``: no stretch running.
    """
    global _IN_FLIGHT
    _IN_FLIGHT = hand_over


def hand_over_in_flight() -> None:
    """Give the recorder the rows of a stretch stuck in an FMU call (the watchdog,
    before it writes the partial result and ends the process)."""
    global _IN_FLIGHT
    hand_over, _IN_FLIGHT = _IN_FLIGHT, None
    if hand_over is not None:
        hand_over()


def report_exit(code: int, message: str = "") -> None:
    """Report that this process is about to end with ``code`` (not a crash).

    Parameters
    ----------
    code : int
        The exit code.
    message : str, optional
        Why (the watchdog's line), read by the supervisor.
    """
    if _REGION is not None:
        _REGION.report_exit(code, message)
