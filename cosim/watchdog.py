"""Stopping a run from outside: wall-clock limits, SIGINT and SIGTERM.

:class:`Deadline` limits the wall-clock time of a block of code (a run, a sweep
point).  A watchdog thread raises :class:`RunTimeout` in the thread running the block
when the limit is reached; the run then ends as usual, with status ``"timeout"`` and
its partial result.  A thread stuck in a call that does not return (an FMU's
``doStep`` that never ends: :mod:`ctypes` releases the GIL there, so the watchdog
keeps running) cannot be interrupted: :data:`GRACE` seconds after the limit the
watchdog calls its ``on_hang`` action, which for ``cosim run`` and sweep workers is
:func:`exit_process`: finish every streamed result (status ``"timeout"``), print one
line on stderr and end the process with :data:`TIMEOUT_EXIT` (124).

:func:`interruptible` makes SIGINT and SIGTERM raise :class:`RunInterrupted` (status
``"interrupted"``, exit code ``128 + signal``: 130, 143), with the same fallback when
the main thread does not react within :data:`GRACE` seconds.  The line names the call
that did not return when the process is a supervised child (:mod:`cosim.breadcrumbs`:
``plant: fmi2DoStep at t = 0.5 did not return``), and the child reports its exit to the
supervisor, so that it is not taken for a crash.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import multiprocessing
import os
import select
import signal
import socket
import sys
import threading
from collections.abc import Callable, Iterator

from . import breadcrumbs
from .streaming import active_streams

__all__ = ["RunInterrupted", "RunTimeout", "Deadline", "interruptible", "exit_process",
           "hang_exit", "watchdog_policy", "exit_on_hang", "EXIT_ON_HANG", "TIMEOUT_EXIT",
           "GRACE"]

log = logging.getLogger(__name__)

#: Exit code of a process ended by its wall-clock limit (as GNU ``timeout``).
TIMEOUT_EXIT = 124
#: Seconds the interrupted thread gets to end the run itself before the watchdog acts.
GRACE = 2.0


class RunInterrupted(KeyboardInterrupt):
    """The run was stopped from outside (SIGINT, SIGTERM): status ``"interrupted"``.

    Parameters
    ----------
    message : str
        What stopped it (``"interrupted by SIGTERM"``).
    signum : int, optional
        The signal.
    """

    status = "interrupted"

    def __init__(self, message: str = "interrupted", signum: int | None = None) -> None:
        super().__init__(message)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        """``128 + signal`` (130 for SIGINT, 143 for SIGTERM)."""
        return 128 + (self.signum or signal.SIGINT)


class RunTimeout(RunInterrupted):
    """The wall-clock limit was reached: status ``"timeout"``, exit code 124."""

    status = "timeout"
    #: message of the instances raised by the watchdog (set per deadline)
    default_message = "timeout"

    def __init__(self, message: str | None = None) -> None:
        super().__init__(message or self.default_message)

    @property
    def exit_code(self) -> int:
        return TIMEOUT_EXIT


def _raise_in_thread(thread_id: int, exc_type: type | None) -> None:
    ctypes.pythonapi.PyThreadState_SetAsyncExc(
        ctypes.c_ulong(thread_id), ctypes.py_object(exc_type) if exc_type else None)


def exit_process(status: str, message: str, code: int) -> None:
    """Finish every open result stream with ``status``, print ``message``, exit.

    Called from a watchdog thread while the main thread is stuck in a call that does
    not return; ends the process with :func:`os._exit` (no clean-up of the FMUs).

    Parameters
    ----------
    status : str
        ``"timeout"`` or ``"interrupted"``.
    message : str
        One line, printed on stderr after ``cosim: `` (not in a worker process).
    code : int
        The exit code.
    """
    kept = []
    try:  # the rows of a compiled stretch stuck in the call
        breadcrumbs.hand_over_in_flight()
    except Exception as exc:  # noqa: BLE001 - the rows before it are written still
        log.debug("the rows of the stuck stretch are lost: %s", exc)
    for stream in active_streams():
        if stream.abandon(status, message):
            kept.append(f"{stream.rows} rows in {stream.csv_path}")
    tail = f"; partial result: {', '.join(kept)}" if kept else ""
    region = breadcrumbs.current()  # a supervised child: not a crash (cosim.supervisor)
    breadcrumbs.report_exit(code, message)
    try:
        if multiprocessing.parent_process() is None and not (region and region.quiet):
            # (a worker's or a supervised point's row says it)
            sys.stderr.write(f"cosim: {message}{tail}\n")
            sys.stderr.flush()
    finally:
        os._exit(code)


class Deadline:
    """A wall-clock limit on a block of code, enforced by a watchdog thread.

    Parameters
    ----------
    seconds : float or None
        The limit; ``None`` (or ``inf``): no limit.
    on_hang : callable, optional
        Called with the :class:`RunTimeout` message :data:`GRACE` seconds after the
        limit if the block is still running (stuck in a foreign call); default: a
        warning (a library cannot end its caller's process), ``exit`` in
        :func:`exit_process` for the command line and sweep workers.

    Examples
    --------
    >>> with Deadline(60):          # doctest: +SKIP
    ...     master.run()            # raises RunTimeout after 60 s
    """

    def __init__(self, seconds: float | None,
                 on_hang: Callable[[str], None] | None = None) -> None:
        self.seconds = seconds if seconds is not None and seconds < float("inf") else None
        self.on_hang = on_hang
        self.message = f"timeout after {seconds:g} s" if self.seconds is not None else ""
        self.fired = False
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._active = False
        self._exc = type("RunTimeout", (RunTimeout,), {"default_message": self.message})

    def __enter__(self) -> "Deadline":
        if self.seconds is None:
            return self
        self._thread_id = threading.get_ident()
        self._active = True
        threading.Thread(target=self._watch, name="cosim-deadline", daemon=True).start()
        return self

    def _watch(self) -> None:
        if self._done.wait(self.seconds):
            return
        with self._lock:
            if not self._active:
                return
            self.fired = True
            _raise_in_thread(self._thread_id, self._exc)
        if self._done.wait(GRACE):
            return
        if self.on_hang is not None:
            self.on_hang(self.message)
        else:
            log.warning("%s, but the running call has not returned %g s later: it cannot be "
                        "interrupted in this process", self.message, GRACE)

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.seconds is None:
            return
        with self._lock:
            self._active = False
            self._done.set()
            if self.fired and not isinstance(exc, self._exc):
                _raise_in_thread(self._thread_id, None)  # not delivered yet: drop it
        if isinstance(exc, self._exc):
            timeout = RunTimeout(self.message)
            if hasattr(exc, "result"):  # the partial result attached on the way out
                timeout.result = exc.result
            raise timeout.with_traceback(tb) from None


#: Whether a run stuck past its limit ends the process (:func:`exit_process`): set by
#: ``cosim run`` and in sweep worker processes; a library default of ``False`` only warns.
EXIT_ON_HANG = False


@contextlib.contextmanager
def exit_on_hang() -> Iterator[None]:
    """Within the block, a run stuck past its limit ends the process
    (:data:`EXIT_ON_HANG`); the command line's setting."""
    global EXIT_ON_HANG
    old, EXIT_ON_HANG = EXIT_ON_HANG, True
    try:
        yield
    finally:
        EXIT_ON_HANG = old


def watchdog_policy() -> Callable[[str], None] | None:
    """The ``on_hang`` action of this process (see :data:`EXIT_ON_HANG`).

    Returns
    -------
    callable or None
        :func:`hang_exit` ``("timeout", TIMEOUT_EXIT)`` when :data:`EXIT_ON_HANG`.
    """
    return hang_exit("timeout", TIMEOUT_EXIT) if EXIT_ON_HANG else None


def hang_exit(status: str, code: int) -> Callable[[str], None]:
    """An ``on_hang`` action: :func:`exit_process` with ``status`` and ``code``.

    Parameters
    ----------
    status : str
        The status written to the streamed results.
    code : int
        The exit code.

    Returns
    -------
    callable
        ``act(message)``.
    """
    def act(message: str) -> None:
        exit_process(status, f"{message}; {breadcrumbs.call_in_progress()} did not return, "
                     f"process ended", code)
    return act


@contextlib.contextmanager
def interruptible(grace: float = GRACE) -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`RunInterrupted` in the main thread.

    If the main thread has not left the block ``grace`` seconds after the signal
    (stuck in an FMU call), a watchdog thread finishes the streamed results with
    status ``"interrupted"`` and ends the process with ``128 + signal``.  Only in the
    main thread (elsewhere, a no-op).

    Parameters
    ----------
    grace : float
        Seconds given to the main thread after a signal.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise RunInterrupted(f"interrupted by {signal.Signals(signum).name}", signum)

    rsock, wsock = socket.socketpair()
    rsock.setblocking(False)
    wsock.setblocking(False)
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    old_fd = signal.set_wakeup_fd(wsock.fileno(), warn_on_full_buffer=False)
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            ready, _, _ = select.select([rsock], [], [], 0.5)
            if not ready:
                continue
            try:
                data = rsock.recv(16)
            except OSError:
                return
            signums = [b for b in data if b in (signal.SIGINT, signal.SIGTERM)]
            if not signums or done.wait(grace):
                continue
            name = signal.Signals(signums[0]).name
            exit_process("interrupted", f"interrupted by {name}; "
                         f"{breadcrumbs.call_in_progress()} did not return, process ended",
                         128 + signums[0])

    thread = threading.Thread(target=watch, name="cosim-signals", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        signal.set_wakeup_fd(old_fd)
        for s, h in old.items():
            signal.signal(s, h)
        thread.join(timeout=1.0)
        rsock.close()
        wsock.close()
