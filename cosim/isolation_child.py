"""The child side of process isolation: a clean process that serves one component.

:func:`run_child` is called in the child right after the fork and never returns.  It
first makes the process owe nothing to the master's (:func:`detach`): its own process
group (so that killing the group also ends what the FMU forked), default signal
dispositions and an empty signal mask, death with the master (``PR_SET_PDEATHSIG`` on
Linux), standard input from ``/dev/null``, standard output and error into the pipe the
master reads and logs, every other inherited descriptor closed (the master's
``result.csv`` among them) and the two channel descriptors moved high, out of the
range an FMU writing to "its" descriptors 0, 1, 2, ... is likely to hit.  Python log
records go to standard error as marked lines (:data:`LOG_MARK`) that the master
re-logs under their logger and level.  Then :func:`serve` answers requests
(:mod:`cosim.isolation_wire`) until the master asks it to terminate or goes away.
"""

from __future__ import annotations

import logging
import os
import pickle
import signal
import sys

from .errors import InitializationRejected, StepFailed
from .isolation_wire import (ERROR, EVALUATE, MAX_FRAME, MESSAGE, OK, REPLY, STEP,
                             STEP_AND_OUTPUTS, frame, frame_length, write_all)

__all__ = ["run_child", "detach", "serve", "LOG_MARK", "STEP_FAILED_KINDS"]

#: First bytes of a line of standard error that carries a Python log record
#: (``MARK level TAB logger TAB message``).
LOG_MARK = "\x1ecosim-log\t"
#: The StepFailed classes rebuilt by the parent from their fields.
STEP_FAILED_KINDS = {"StepFailed": StepFailed, "InitializationRejected": InitializationRejected}

_CHANNEL_FLOOR = 1000   # the channel descriptors are moved to the first free ones from here


def run_child(component, requests: int, replies: int, output: int, shared,
              parent_pid: int) -> None:
    """Detach the freshly forked process and serve ``component``; never returns."""
    code = 0
    try:
        requests, replies = detach(requests, replies, output, parent_pid)
        serve(component, requests, replies, shared)
    except BaseException:  # noqa: BLE001 - the parent reports how the process ended
        code = 70
    finally:
        _flush_c_stdio()
        os._exit(code)


def detach(requests: int, replies: int, output: int, parent_pid: int) -> tuple[int, int]:
    """Make this forked process independent of the master's state.

    Returns
    -------
    tuple of int
        The channel descriptors (requests, replies) after their move.
    """
    try:
        os.setpgid(0, 0)
    except OSError:
        pass
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT,
                signal.SIGUSR1, signal.SIGUSR2, signal.SIGALRM, signal.SIGCHLD):
        try:
            signal.signal(sig, signal.SIG_DFL)
        except (OSError, ValueError):
            pass
    signal.pthread_sigmask(signal.SIG_SETMASK, set())
    if sys.platform.startswith("linux"):   # end with the master, even after kill -9
        try:
            import ctypes
            ctypes.CDLL(None).prctl(1, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:   # the master died before the line above
        os._exit(70)
    import faulthandler
    faulthandler.disable()   # a crash of the FMU is reported by the parent, in one line
    requests, replies, output = _move_high(requests), _move_high(replies), _move_high(output)
    null = os.open(os.devnull, os.O_RDWR)
    os.dup2(null, 0)
    os.dup2(output, 1)
    os.dup2(output, 2)
    _close_all_but((0, 1, 2, requests, replies))
    sys.stdin = open(0, closefd=False)   # the master's buffered text is not flushed here
    sys.stdout = open(1, "w", closefd=False, buffering=1, errors="backslashreplace")
    sys.stderr = open(2, "w", closefd=False, buffering=1, errors="backslashreplace")
    _log_to_stderr()
    return requests, replies


def _move_high(fd: int) -> int:
    import fcntl
    import resource

    soft = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
    floor = _CHANNEL_FLOOR if soft == resource.RLIM_INFINITY else max(3, min(
        _CHANNEL_FLOOR, soft - 8))
    moved = fcntl.fcntl(fd, fcntl.F_DUPFD, floor)
    os.close(fd)
    return moved


def _close_all_but(keep: tuple[int, ...]) -> None:
    keep = sorted(set(keep))
    first = 0
    for fd in keep:
        if fd > first:
            os.closerange(first, fd)
        first = fd + 1
    os.closerange(first, max(os.sysconf("SC_OPEN_MAX"), first + 1))


class _MarkedLines(logging.Handler):
    """A log record as one marked line on standard error (read by the parent)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = " | ".join(self.format(record).splitlines())
            os.write(2, f"{LOG_MARK}{record.levelno}\t{record.name}\t{text}\n".encode(
                "utf-8", "backslashreplace"))
        except Exception:  # noqa: BLE001 - logging never fails the call
            pass


def _log_to_stderr() -> None:
    """Every logger keeps its level; their handlers (the master's files and streams)
    are replaced by one that the master re-logs."""
    root = logging.getLogger()
    for logger in list(logging.root.manager.loggerDict.values()):
        if isinstance(logger, logging.Logger):
            logger.handlers = []
            logger.propagate = True
    root.handlers = [_MarkedLines()]


def _flush_c_stdio() -> None:
    """What the FMU printed with C stdio reaches the pipe before ``os._exit``."""
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _encode_error(exc: BaseException, time: float, call: str, name: str):
    """An exception as something the parent can rebuild."""
    if isinstance(exc, StepFailed):
        kind = type(exc).__name__ if type(exc).__name__ in STEP_FAILED_KINDS else "StepFailed"
        return ("step_failed", kind, (exc.component, exc.time, exc.status, exc.call, exc.log))
    try:
        data = pickle.dumps(exc)
        pickle.loads(data)
        return ("pickled", data)
    except Exception:  # noqa: BLE001 - not transportable: described instead
        return ("step_failed", "StepFailed",
                (name, time, type(exc).__name__, call, " ".join(str(exc).split())))


def _read_exact(fd: int, n: int) -> bytes:
    chunks, left = [], n
    while left:
        chunk = os.read(fd, left)
        if not chunk:
            raise EOFError
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def serve(component, requests: int, replies: int, shared) -> None:
    """Answer the parent's requests on ``component`` until terminate or end of input."""
    header, inputs, outputs = shared.header, shared.inputs, shared.outputs
    into = getattr(component, "evaluate_into", None)
    states: dict[int, object] = {}
    next_handle = 0
    time = 0.0
    while True:
        op = os.read(requests, 1)
        if not op:
            return   # the parent is gone
        call = "evaluate"
        try:
            if op == STEP_AND_OUTPUTS or op == STEP:
                call = "step"
                time = float(header[0])
                component.set_inputs(inputs)
                component.step(time, float(header[1]))
                if op == STEP_AND_OUTPUTS:
                    if into is not None:
                        into(outputs)
                    else:
                        outputs[:] = component.evaluate()
                os.write(replies, OK)
                continue
            if op == EVALUATE:
                component.set_inputs(inputs)
                if into is not None:
                    into(outputs)
                else:
                    outputs[:] = component.evaluate()
                os.write(replies, OK)
                continue
            if op != MESSAGE:  # pragma: no cover - a bug of the parent
                raise ValueError(f"unknown request {op!r}")
            n = frame_length(_read_exact(requests, 4))
            if n > MAX_FRAME:  # pragma: no cover - a bug of the parent
                raise ValueError(f"request of {n} bytes")
            call, *args = pickle.loads(_read_exact(requests, n))
            if call == "setup":
                time = args[0]
                component.setup(time)
                reply = None
            elif call == "get_state":
                next_handle += 1
                states[next_handle] = component.get_state()
                reply = next_handle
            elif call == "set_state":
                component.set_state(states[args[0]])
                reply = None
            elif call == "free_state":
                state = states.pop(args[0], None)
                if state is not None:
                    component.free_state(state)
                reply = None
            elif call == "terminate":
                component.terminate()
                write_all(replies, REPLY + frame(pickle.dumps(None)))
                return
            else:  # pragma: no cover - a bug of the parent
                raise ValueError(f"unknown request {call!r}")
        except BaseException as exc:  # noqa: BLE001 - every failure goes to the parent
            write_all(replies, ERROR + frame(pickle.dumps(
                _encode_error(exc, time, call, component.name))))
            if call == "terminate":
                return
            continue
        write_all(replies, REPLY + frame(pickle.dumps(reply)))
