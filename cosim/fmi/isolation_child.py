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
(:mod:`cosim.fmi.isolation_wire`) until the master asks it to terminate or goes away.
"""

from __future__ import annotations

import logging
import math
import os
import pickle
import select
import signal
import sys
import time as _time

from cosim.errors import InitializationRejected, StepFailed
from cosim.process.parent_death import die_with_parent

from .isolation_spin import ADAPTIVE, HIT, PREEMPTED, make_spin_policy, spin_until_changed
from .isolation_wire import (
    CHILD_SLEEPS,
    ERROR,
    EVALUATE,
    FIRST_SLEEP,
    KIND,
    LONGEST_SLEEP,
    MESSAGE,
    MESSAGE_BYTES,
    OK,
    OPERATION,
    PARENT_SLEEPS,
    REPLIED,
    REPLY,
    REQUEST,
    STEP,
    STEP_AND_OUTPUTS,
    wake,
)

__all__ = ["run_child", "detach", "serve", "LOG_MARK", "STEP_FAILED_KINDS"]

#: First bytes of a line of standard error that carries a Python log record
#: (``MARK level TAB logger TAB message``).
LOG_MARK = "\x1ecosim-log\t"
#: The StepFailed classes rebuilt by the parent from their fields.
STEP_FAILED_KINDS = {"StepFailed": StepFailed, "InitializationRejected": InitializationRejected}

_CHANNEL_FLOOR = 1000   # the channel descriptors are moved to the first free ones from here


def run_child(component, shared, wake_in: int, wake_out: int, output: int,
              parent_pid: int, spin) -> None:
    """Detach the freshly forked process and serve ``component``; never returns.

    Parameters
    ----------
    component : Component
        The component to serve (not set up yet).
    shared : cosim.fmi.isolation_wire.SharedBlock
        The memory shared with the parent.
    wake_in, wake_out : int
        The read end of this process's wake-up pipe, the write end of the parent's.
    output : int
        The write end of the pipe that becomes standard output and error.
    parent_pid : int
        The master's process id (the child leaves if it is no longer its parent).
    spin : float or "adaptive"
        The spin setting (:func:`cosim.fmi.isolation_spin.make_spin_policy`).
    """
    code = 0
    try:
        wake_in, wake_out = detach(wake_in, wake_out, output, parent_pid)
        os.set_blocking(wake_in, False)
        os.set_blocking(wake_out, False)
        serve(component, shared, wake_in, wake_out, spin)
    except EOFError:
        code = 0    # the parent is gone
    except BaseException:  # noqa: BLE001 - the parent reports how the process ended
        code = 70
    finally:
        _flush_c_stdio()
        os._exit(code)


def detach(wake_in: int, wake_out: int, output: int, parent_pid: int) -> tuple[int, int]:
    """Make this forked process independent of the master's state.

    Parameters
    ----------
    wake_in, wake_out, output : int
        The descriptors to keep (moved high) and the one that becomes stdout/stderr.
    parent_pid : int
        The master's process id.

    Returns
    -------
    tuple of int
        The wake-up pipes' descriptors (in, out) after their move.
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
    die_with_parent(parent_pid, code=70)   # end with the master, even after kill -9
    import faulthandler
    faulthandler.disable()   # a crash of the FMU is reported by the parent, in one line
    wake_in, wake_out, output = _move_high(wake_in), _move_high(wake_out), _move_high(output)
    null = os.open(os.devnull, os.O_RDWR)
    os.dup2(null, 0)
    os.dup2(output, 1)
    os.dup2(output, 2)
    _close_all_but((0, 1, 2, wake_in, wake_out))
    sys.stdin = open(0, closefd=False)   # the master's buffered text is not flushed here
    sys.stdout = open(1, "w", closefd=False, buffering=1, errors="backslashreplace")
    sys.stderr = open(2, "w", closefd=False, buffering=1, errors="backslashreplace")
    _log_to_stderr()
    return wake_in, wake_out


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
    first = 0
    for fd in sorted(set(keep)):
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


def _await_request(control, seen: int, wake_in: int, window: float) -> bool:
    """Return once the parent posted a request after ``seen``: spin ``window`` seconds
    on the shared memory, then block; whether it came while spinning."""
    if window:
        outcome = spin_until_changed(control, REQUEST, seen, window)
        if outcome == HIT:
            return True
        if outcome == PREEMPTED and control[REQUEST] != seen:
            return False
    poller = select.poll()
    poller.register(wake_in, select.POLLIN)
    sleep = FIRST_SLEEP
    try:
        while True:
            control[CHILD_SLEEPS] = 1
            if control[REQUEST] != seen:
                return False
            if poller.poll(math.ceil(sleep * 1000)):
                try:
                    if not os.read(wake_in, 4096):
                        raise EOFError   # the parent closed its end: it is gone
                except BlockingIOError:
                    pass
            sleep = min(2 * sleep, LONGEST_SLEEP)
    finally:
        control[CHILD_SLEEPS] = 0


def serve(component, shared, wake_in: int, wake_out: int, spin=ADAPTIVE) -> None:
    """Answer the parent's requests on ``component`` until terminate or the parent's
    end (:class:`EOFError`).

    Parameters
    ----------
    component : Component
        The component served.
    shared : cosim.fmi.isolation_wire.SharedBlock
        The memory shared with the parent.
    wake_in, wake_out : int
        This process's wake-up pipe (read end), the parent's (write end).
    spin : float or "adaptive", optional
        The spin setting (:func:`cosim.fmi.isolation_spin.make_spin_policy`): this side's
        policy for the wait of each request.
    """
    control, header, inputs, outputs = (shared.control, shared.header, shared.inputs,
                                        shared.outputs)
    into = getattr(component, "evaluate_into", None)
    states: dict[int, object] = {}
    next_handle = 0
    time = 0.0
    seen = 0   # the parent zeroed the control words before the fork
    policy = make_spin_policy(spin)
    clock = _time.perf_counter
    window = policy.window()
    replied: float   # when the last answer was posted (set before the first request)

    def answer(kind: int, payload: bytes | None = None) -> None:
        nonlocal window, replied
        if payload is not None:
            shared.put_message(payload)
        # spin for the next request only while the parent spins for this reply (both
        # processes run at once); a side that will not spin says so before its
        # message: the request wakes it
        window = 0.0 if control[PARENT_SLEEPS] else policy.window()
        control[CHILD_SLEEPS] = 0 if window else 1
        control[KIND] = kind
        control[REPLIED] = seen
        if control[PARENT_SLEEPS] or policy.always_wake:
            wake(wake_out)
        replied = clock()

    def write_outputs() -> None:
        """The component's outputs into the shared block."""
        if into is not None:
            into(outputs)
        else:
            outputs[:] = component.evaluate()

    replied = clock()
    while True:
        hit = _await_request(control, seen, wake_in, window)
        policy.record(window, hit, clock() - replied)
        seen = control[REQUEST]
        op = control[OPERATION]
        call = "evaluate"
        try:
            if op == STEP_AND_OUTPUTS or op == STEP:
                call = "step"
                time = float(header[0])
                component.set_inputs(inputs)
                component.step(time, float(header[1]))
                if op == STEP_AND_OUTPUTS:
                    write_outputs()
                answer(OK)
                continue
            if op == EVALUATE:
                component.set_inputs(inputs)
                write_outputs()
                answer(OK)
                continue
            if op != MESSAGE:  # pragma: no cover - a bug of the parent
                raise ValueError(f"unknown request {op!r}")
            call, *args = pickle.loads(shared.get_message())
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
                answer(REPLY, pickle.dumps(None))
                return
            else:  # pragma: no cover - a bug of the parent
                raise ValueError(f"unknown request {call!r}")
        except BaseException as exc:  # noqa: BLE001 - every failure goes to the parent
            error = pickle.dumps(_encode_error(exc, time, call, component.name))
            if len(error) > MESSAGE_BYTES:  # pragma: no cover - a huge exception
                error = pickle.dumps(("step_failed", "StepFailed", (
                    component.name, time, type(exc).__name__, call, str(exc)[:10000])))
            answer(ERROR, error)
            if call == "terminate":
                return
            continue
        answer(REPLY, pickle.dumps(reply))
