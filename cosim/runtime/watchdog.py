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
``"interrupted"``, exit code ``128 + signal``: 130, 143), whatever disposition the
process inherited, with the same fallback when the main thread does not react within
:data:`GRACE` seconds; a second signal ends the process at once.  The line names the
call that did not return when the process is a supervised child
(:mod:`cosim.process.breadcrumbs`: ``plant: fmi2DoStep at t = 0.5 did not return``), and the
child reports its exit to the supervisor, so that it is not taken for a crash.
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

from cosim.errors import PartialResult

__all__ = ["RunInterrupted", "RunTimeout", "Deadline", "interruptible", "supervising",
           "end_supervising",
           "exit_process",
           "hang_exit", "watchdog_policy", "exit_on_hang", "EXIT_ON_HANG", "TIMEOUT_EXIT",
           "GRACE"]

log = logging.getLogger(__name__)

#: Exit code of a process ended by its wall-clock limit (as GNU ``timeout``).
TIMEOUT_EXIT = 124
#: Seconds the interrupted thread gets to end the run itself before the watchdog acts.
GRACE = 2.0



def _loaded(name: str):
    """The module ``name`` if it is loaded, else None: this module stays light for the
    command line's start-up, and a watchdog thread must not wait for an import."""
    return sys.modules.get(name)


def _stuck_call(default: str) -> str:
    """What did not return: the supervised child's breadcrumb (``plant: fmi2DoStep at
    t = 0.5 did not return``), else ``default``."""
    crumbs = _loaded("cosim.process.breadcrumbs")
    call = crumbs.call_in_progress() if crumbs is not None else "the FMU call"
    return default if call == "the FMU call" else f"{call} did not return"

class RunInterrupted(KeyboardInterrupt):
    """The run was stopped from outside (SIGINT, SIGTERM): status ``"interrupted"``.

    Parameters
    ----------
    message : str
        What stopped it (``"interrupted by SIGTERM"``).
    signum : int, optional
        The signal.

    Attributes
    ----------
    result : cosim.errors.PartialResult or None
        Set on the way out of a run (as on :class:`~cosim.errors.CosimError`): the
        partial result (a ``cosim.results.run_result.RunResult``).  ``None`` otherwise.
    """

    status = "interrupted"
    #: the partial result of the interrupted run (None: none attached)
    result: PartialResult | None = None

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
    crumbs = _loaded("cosim.process.breadcrumbs")
    try:  # the rows of a compiled stretch stuck in the call
        if crumbs is not None:
            crumbs.hand_over_in_flight()
    except Exception as exc:  # noqa: BLE001 - the rows before it are written still
        log.debug("the rows of the stuck stretch are lost: %s", exc)
    streaming = _loaded("cosim.results.streaming")
    for stream in (streaming.active_streams() if streaming is not None else ()):
        if stream.abandon(status, message):
            kept.append(f"{stream.rows} rows in {stream.csv_path}")
    tail = f"; partial result: {', '.join(kept)}" if kept else ""
    region = crumbs.current() if crumbs is not None else None
    if crumbs is not None:  # a supervised child: not a crash (cosim.runtime.supervisor)
        crumbs.report_exit(code, message)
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
        self._exc: type[RunTimeout] = type("RunTimeout", (RunTimeout,),
                                           {"default_message": self.message})

    def __enter__(self) -> Deadline:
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
            timeout.result = exc.result  # the partial result attached on the way out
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
        exit_process(status, f"{message}; {_stuck_call('the FMU call did not return')}, "
                     f"process ended", code)
    return act


#: How many :func:`supervising` blocks are active: while this process supervises a
#: child that receives the signals too (:mod:`cosim.runtime.supervisor` forwards them), ending
#: the run is the child's to do, and the watchdog thread of :func:`interruptible` does
#: not end this process after its grace (it would kill the child before the child wrote
#: its partial result).
_SUPERVISING = [0]


def end_supervising() -> None:
    """This process supervises no child any more (a forked supervised child, which
    inherited its parent's count, ends its run itself on a signal)."""
    _SUPERVISING[0] = 0


@contextlib.contextmanager
def supervising() -> Iterator[None]:
    """Within the block, this process waits for a supervised child that handles
    SIGINT / SIGTERM itself: :func:`interruptible` does not end the process when the
    main thread does not react within its grace (the child ends, then this process)."""
    _SUPERVISING[0] += 1
    try:
        yield
    finally:
        _SUPERVISING[0] -= 1


#: Signals received in the :func:`interruptible` blocks now active (the first first).
_RECEIVED: list[int] = []
#: Nesting depth of the active :func:`interruptible` blocks.
_DEPTH = 0


def _end_at_once(signum: int) -> None:
    """A second signal: finish the streamed results and end the process now.

    Runs in the main thread (a Python signal handler), which may be inside a stream's
    write: the streams are finished from another thread (:func:`exit_process`, which
    waits for that write), while the main thread waits here.
    """
    first = _RECEIVED[0]
    message = f"interrupted by {signal.Signals(first).name}, then " \
              f"{signal.Signals(signum).name} again: ended at once"
    threading.Thread(target=exit_process, args=("interrupted", message, 128 + first),
                     name="cosim-signals-exit", daemon=True).start()
    threading.Event().wait()   # the thread ends the process


def _redeliver_swallowed(previous: Callable) -> Callable:
    """A :data:`sys.unraisablehook` for the :func:`interruptible` blocks.

    A signal handler runs between two bytecodes of the main thread, which may be code
    whose exceptions Python reports and drops (an ``os.register_at_fork`` callback
    while a pool forks, a ``__del__``): the :class:`RunInterrupted` would be printed
    (``Exception ignored in ...`` and a traceback) and lost.  This hook drops the
    report instead and delivers the signal again (:func:`_thread.interrupt_main`, from
    another thread), so that it raises in the main thread once it has left that code;
    other reports go to ``previous``.
    """
    import _thread

    def hook(unraisable) -> None:
        exc = unraisable.exc_value
        if isinstance(exc, RunInterrupted) and not isinstance(exc, RunTimeout) and \
                exc.signum in _RECEIVED:
            _RECEIVED.remove(exc.signum)   # the next delivery is a first signal again
            # from another thread (which this one does not wait for): delivered from
            # the main thread it would raise at once, inside this hook
            _thread.start_new_thread(_thread.interrupt_main, (signal.Signals(exc.signum),))
            return
        previous(unraisable)
    return hook


def _quiet_exit(signum: int, frame) -> None:
    """Handler left by ``interruptible(final=True)`` after a signal: the process is
    ending, a further signal ends it at once without a traceback."""
    os._exit(128 + (_RECEIVED[0] if _RECEIVED else signum))


@contextlib.contextmanager
def interruptible(grace: float = GRACE, *, final: bool = False,
                  stuck: str = "the FMU call did not return") -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`RunInterrupted` in the main thread.

    The handlers are installed whatever the disposition inherited (a command started
    in the background of a script inherits SIGINT ignored), and restored at the end of
    the block.  Only the first signal raises: a second one (in this block or in a
    nested one) finishes the streamed results with status ``"interrupted"`` and ends
    the process at once, with the first signal's ``128 + signal``.  If the main thread
    has not left the block ``grace`` seconds after the first signal (stuck in an FMU
    call), a watchdog thread does the same.  Only in the main thread (elsewhere, a
    no-op).

    Parameters
    ----------
    grace : float
        Seconds given to the main thread after a signal.
    final : bool
        The block is the whole life of the process (the command line): when a signal
        was received, the handlers are not restored at its end, a further signal ends
        the process at once (no traceback while it shuts down).
    stuck : str
        What the line printed when the main thread did not react says happened.
    """
    global _DEPTH
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if _RECEIVED:   # a second signal: do not interrupt the clean-up, end now
            _end_at_once(signum)
        _RECEIVED.append(signum)
        raise RunInterrupted(f"interrupted by {signal.Signals(signum).name}", signum)

    rsock, wsock = socket.socketpair()
    rsock.setblocking(False)
    wsock.setblocking(False)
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
            if not signums or _SUPERVISING[0] or done.wait(grace) or _SUPERVISING[0]:
                continue
            name = signal.Signals(signums[0]).name
            exit_process("interrupted", f"interrupted by {name}; {_stuck_call(stuck)}, "
                         f"process ended",
                         128 + signums[0])

    thread = threading.Thread(target=watch, name="cosim-signals", daemon=True)
    thread.start()
    old: dict = {}
    old_fd = None
    old_hook = sys.unraisablehook
    sys.unraisablehook = _redeliver_swallowed(old_hook)
    _DEPTH += 1
    try:  # a signal from the first handler installed on raises inside the block
        old_fd = signal.set_wakeup_fd(wsock.fileno(), warn_on_full_buffer=False)
        for s in (signal.SIGINT, signal.SIGTERM):
            old[s] = signal.signal(s, handler)
        yield
    finally:
        _DEPTH -= 1
        sys.unraisablehook = old_hook
        done.set()
        if old_fd is not None:
            signal.set_wakeup_fd(old_fd)
        keep = final and bool(_RECEIVED)
        for s, h in old.items():
            signal.signal(s, _quiet_exit if keep else h)
        if _DEPTH == 0 and not keep:
            _RECEIVED.clear()
        thread.join(timeout=1.0)
        rsock.close()
        wsock.close()
