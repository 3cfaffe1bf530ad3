"""Process isolation: run a component (an FMU) in a child process.

:class:`ProcessIsolated` wraps a component that has not been set up yet and implements
the :class:`~cosim.component.Component` protocol by forwarding every call to a child
process that owns the real component.  An FMU that crashes (a NULL dereference,
``abort()``, ``exit()`` in its ``doStep``) or is killed ends the child, not the master:
the call raises :class:`~cosim.errors.StepFailed` with status ``"crashed"`` and a
one-line message naming the call, the time and how the process ended; the master keeps
its partial result as for any failing step.  An FMU that hangs (a ``doStep`` that never
returns, busy or asleep, a process that stops itself with ``SIGSTOP``, forks and
waits) is bounded here too: a call that has not returned within ``call_timeout``
seconds (:data:`DEFAULT_CALL_TIMEOUT`, 60 s, unless given: ``isolation_timeout`` in a
scenario) kills the child's whole process group and raises
:class:`~cosim.errors.CallTimedOut`, a ``StepFailed`` (the run ends ``failed`` with its
partial result).  The parent waits for each answer in slices of :data:`POLL_SLICE`
seconds, so that a run's own wall-clock limit or Ctrl-C (:mod:`cosim.watchdog`) also
stops it while the child is busy; every other wait (the end of a killed child) is
bounded too (:data:`cosim.isolation_process.REAP_TIMEOUT`).

The child is forked and then owes nothing to the master (:mod:`cosim.isolation_child`):
it inherits no descriptor but its channel (the master's ``result.csv`` is closed
there), its standard output and error go to a pipe that the master relays to its log
(logger ``cosim.isolation``), its Python log records (the FMU's messages) are re-logged
in the master under their logger and level, it runs in its own process group and dies
with the master.

Cost: one round trip per call, without pickling: the inputs, the outputs and the step's
time travel in shared memory and the request and the reply are one byte each through a
pipe (:mod:`cosim.isolation_wire`).  For a component without direct feedthrough (a
plant FMU), ``step`` returns the outputs after the step with its reply, so that the
next ``evaluate`` is answered without a round trip: one round trip per communication
step.  ``bench/bench_isolation.py`` measures it against the in-process component and
the previous implementation (a pickled ``multiprocessing`` pipe).  Saved states
(``get_state``) stay in the child; the parent holds handles.
"""

from __future__ import annotations

import math
import os
import pickle
import select
import time as _time
from typing import Any

import numpy as np

from .component import Component
from .errors import CallTimedOut, ConfigError, StepFailed
from .isolation_wire import (ERROR, EVALUATE, MAX_FRAME, MESSAGE, OK, REPLY, STEP,
                             STEP_AND_OUTPUTS, SharedVectors, frame, frame_length,
                             write_all)

__all__ = ["ProcessIsolated", "DEFAULT_CALL_TIMEOUT", "POLL_SLICE"]

#: Seconds one call of an isolated component may take before its process is killed
#: (generous: a doStep of a plant FMU takes microseconds to milliseconds).
DEFAULT_CALL_TIMEOUT = 60.0
#: Seconds the parent blocks at a time while it waits for an answer (a run's own
#: limit or a signal is acted on between two slices).
POLL_SLICE = 0.25
#: Seconds ``terminate`` waits for the child's answer when ``call_timeout`` is None.
TERMINATE_TIMEOUT = 10.0

_POLLIN = select.POLLIN | select.POLLPRI
_POLLEND = select.POLLHUP | select.POLLERR | select.POLLNVAL


class _ChildEnded(Exception):
    """The child's process ended (or broke its channel) during a call."""

    def __init__(self, status: str, log: str) -> None:
        super().__init__(log)
        self.status, self.log = status, log


class ProcessIsolated(Component):
    """A component run in a child process (crash isolation).

    Parameters
    ----------
    component : Component
        The component to isolate, not set up yet (e.g. an
        :class:`~cosim.fmu_component.FMUComponent`).  Its ports, start values,
        feedthrough and sample period are those of the proxy.
    call_timeout : float or None, optional
        Seconds a call (setup, evaluate, step, ...) may take; after that the child's
        process group is killed and the call raises :class:`~cosim.errors.CallTimedOut`.
        Default :data:`DEFAULT_CALL_TIMEOUT`; ``None`` or ``inf``: no limit.

    Examples
    --------
    >>> from cosim.fmu_component import FMUComponent            # doctest: +SKIP
    >>> plant = ProcessIsolated(FMUComponent("plant", "plant.fmu"))  # doctest: +SKIP
    """

    def __init__(self, component: Component,
                 call_timeout: float | None = DEFAULT_CALL_TIMEOUT) -> None:
        from .text_signals import TEXT_TYPES

        texts = [p for p, t in getattr(component, "signal_types", {}).items()
                 if t in TEXT_TYPES]
        if texts:
            raise ConfigError(f"the String / Binary ports of {component.name} "
                              f"({', '.join(texts)}) are not carried across process "
                              f"isolation (they are text codes of one process); use "
                              f"isolation = \"none\"",
                              key=f"components.{component.name}.isolation", value="process")
        if call_timeout is not None and (isinstance(call_timeout, bool) or not isinstance(
                call_timeout, (int, float)) or not call_timeout > 0):
            raise ValueError(f"call_timeout must be a number of seconds > 0 or None "
                             f"(got {call_timeout!r})")
        self.call_timeout = (None if call_timeout is None or call_timeout == float("inf")
                             else float(call_timeout))
        self._busy = False   # a request was sent and its answer not received
        self.inner = component
        self.name = component.name
        self.input_names = tuple(component.input_names)
        self.output_names = tuple(component.output_names)
        self.input_start = dict(component.input_start)
        self.direct_feedthrough = dict(component.direct_feedthrough)
        self.sample_period = component.sample_period
        self._outputs_follow_step = not any(self.direct_feedthrough.values())
        self._shared = SharedVectors(len(self.input_names), len(self.output_names))
        self._u = self._shared.inputs      # the inputs, written in place
        self._y = self._shared.outputs     # the outputs the child wrote last
        self._header = self._shared.header
        self._u[:] = [self.input_start.get(n, 0.0) for n in self.input_names]
        self._outputs_known = False        # _y holds the outputs at the current instant
        self._process = None               # cosim.isolation_process.ChildProcess
        self._requests = self._replies = None
        self._output = None                # cosim.isolation_process.ChildOutput
        self._poller = None
        self._owner = os.getpid()
        self._time = 0.0

    # ---- passthrough of static information
    def __getattr__(self, attr: str) -> Any:
        # info, describe-like extras of the wrapped component (not its methods' state)
        if attr in ("info", "handles_variable_steps", "fmi_version", "signal_types",
                    "port_types", "port_arrays", "port_refusal"):
            return getattr(self.inner, attr)
        raise AttributeError(attr)

    def describe(self) -> dict:
        """The wrapped component's description, with ``isolation = "process"``."""
        describe = getattr(self.inner, "describe", None)
        d = dict(describe()) if callable(describe) else {}
        for k in ("events", "event_times"):  # counted in the child process, not known here
            d.pop(k, None)
        d["isolation"] = "process"
        return d

    # ---- the channel
    def _exchange(self, request: bytes, call: str):
        """Send ``request``, wait for the reply; its value (``None`` for OK)."""
        if self._process is None:
            raise StepFailed(self.name, self._time, "not running", call=call,
                             log="the isolated component is not set up")
        self._busy = True
        try:
            try:
                write_all(self._requests, request)
            except OSError:
                raise self._ended(call) from None
            kind = self._read(1, call)
            if kind == OK:
                self._busy = False
                return None
            if kind not in (REPLY, ERROR):
                raise _ChildEnded("garbage", f"the component's process wrote {kind!r} "
                                             f"into its reply channel")
            n = frame_length(self._read(4, call))
            if n > MAX_FRAME:
                raise _ChildEnded("garbage", f"the component's process announced a "
                                             f"reply of {n} bytes")
            try:
                payload = pickle.loads(self._read(n, call))
            except (pickle.UnpicklingError, EOFError, ValueError, TypeError) as exc:
                raise _ChildEnded("garbage", f"the component's process sent an "
                                             f"unreadable reply ({exc})") from None
            self._busy = False
        except _ChildEnded as ended:
            self._kill()
            raise StepFailed(self.name, self._time, ended.status, call=call,
                             log=f"{ended.log} (process isolation: the master goes on)"
                             ) from None
        if kind == REPLY:
            return payload
        self._outputs_known = False
        from .isolation_child import STEP_FAILED_KINDS
        if payload[0] == "step_failed":
            raise STEP_FAILED_KINDS[payload[1]](*payload[2])
        raise pickle.loads(payload[1])

    def _message(self, call: str, *args):
        return self._exchange(MESSAGE + frame(pickle.dumps((call, *args))), call)

    def _read(self, n: int, call: str, limit: float | None = ...) -> bytes:
        """``n`` bytes of the reply, waiting (in slices) at most the call's limit."""
        limit = self.call_timeout if limit is ... else limit
        end = None if limit is None else _time.monotonic() + limit
        chunks = []
        while n:
            self._wait_readable(call, end, limit)
            chunk = os.read(self._replies, n)
            if not chunk:
                raise self._ended(call)
            chunks.append(chunk)
            n -= len(chunk)
        return chunks[0] if len(chunks) == 1 else b"".join(chunks)

    def _wait_readable(self, call: str, end: float | None, limit: float | None) -> None:
        """Block until the reply pipe can be read (the child answered, or every writer
        is gone); relay the child's output meanwhile; raise when the child ended, or
        kill it and raise :class:`~cosim.errors.CallTimedOut` after ``limit``."""
        replies, process = self._replies, self._process
        while True:
            left = POLL_SLICE if end is None else min(POLL_SLICE, end - _time.monotonic())
            if left > 0:
                ready = [fd for fd, _ in self._poller.poll(math.ceil(left * 1000))]
                if replies in ready:
                    return
                if self._output.fd in ready and not self._output.drain():
                    self._poller.unregister(self._output.fd)
                if process.pidfd in ready or (process.pidfd is None and not ready
                                              and process.exited(0)):
                    raise self._ended(call)   # ended without answering
            if end is not None and _time.monotonic() >= end:
                self._kill()
                raise CallTimedOut(self.name, self._time, call, limit,
                                   "FMU" if hasattr(self.inner, "info") else "component")

    def _await_exit(self, timeout: float) -> None:
        """Wait (at most ``timeout`` s) for the child to leave after its last answer,
        relaying its last output."""
        process, end = self._process, _time.monotonic() + timeout
        self._poller.unregister(self._replies)   # its end of the pipe closes: no event
        while not process.exited(0):
            left = end - _time.monotonic()
            if left <= 0:
                return
            ready = [fd for fd, _ in self._poller.poll(math.ceil(min(left, 0.05) * 1000))]
            if self._output.fd in ready and not self._output.drain():
                self._poller.unregister(self._output.fd)

    def _ended(self, call: str) -> _ChildEnded:
        """The child is gone (or leaving): kill what it left, reap it, say how."""
        process = self._process
        self._kill()
        how = process.describe() if process is not None else "stopped answering"
        return _ChildEnded("crashed", f"the component's process {how}")

    def _kill(self) -> None:
        """End the child at once (it is stuck in a call, or gone) and close the channel."""
        process = self._process
        self._process = None
        self._busy = False
        self._outputs_known = False
        if process is not None:
            process.kill()
        self._close_channel()

    def _close_channel(self) -> None:
        for fd in (self._requests, self._replies):
            if fd is not None:
                os.close(fd)
        self._requests = self._replies = self._poller = None
        if self._output is not None:
            self._output.close()
            self._output = None

    # ---- the protocol
    def setup(self, start_time: float) -> None:
        """Start the child process and set the component up there."""
        from .isolation_process import start_child

        if self._process is not None:
            self.terminate()
        self._process, self._requests, self._replies, self._output = start_child(
            self.inner, self._shared)
        self._poller = select.poll()
        self._poller.register(self._replies, _POLLIN)
        self._poller.register(self._output.fd, _POLLIN)
        if self._process.pidfd is not None:
            self._poller.register(self._process.pidfd, select.POLLIN)
        self._owner = os.getpid()
        self._time = start_time
        self._outputs_known = False
        self._message("setup", start_time)

    def set_inputs(self, values: np.ndarray) -> None:
        """Keep the inputs (in the shared block); they count at the next evaluate or
        step."""
        if self._outputs_follow_step:
            self._u[:] = values
        elif not np.array_equal(values, self._u):
            self._u[:] = values
            self._outputs_known = False

    def evaluate(self) -> np.ndarray:
        """The outputs at the current instant (one round trip unless known)."""
        if not self._outputs_known:
            self._exchange(EVALUATE, "evaluate")
            self._outputs_known = True
        return self._y.copy()

    def evaluate_into(self, out: np.ndarray) -> None:
        """Write :meth:`evaluate` into ``out``."""
        if not self._outputs_known:
            self._exchange(EVALUATE, "evaluate")
            self._outputs_known = True
        out[:] = self._y

    def step(self, time: float, step_size: float) -> None:
        """Advance in the child; the outputs after the step come back with the reply
        when they do not depend on the inputs."""
        self._time = time
        self._header[0] = time
        self._header[1] = step_size
        self._outputs_known = False
        follow = self._outputs_follow_step
        self._exchange(STEP_AND_OUTPUTS if follow else STEP, "step")
        self._time = time + step_size
        self._outputs_known = follow

    def get_state(self) -> object:
        """A handle of a state saved in the child."""
        return ("isolated-state", self._message("get_state"))

    def set_state(self, state: object) -> None:
        """Restore a state saved by :meth:`get_state`."""
        self._outputs_known = False
        self._message("set_state", state[1])

    def free_state(self, state: object) -> None:
        """Release a saved state in the child (nothing if the child is gone)."""
        if self._process is not None:
            self._message("free_state", state[1])

    def terminate(self) -> None:
        """Terminate the component and end the child (idempotent); a child still busy
        with a call (the run was stopped meanwhile) is killed, as is one whose
        terminate does not answer within ``call_timeout`` (or
        :data:`TERMINATE_TIMEOUT`).  Never raises: a failing terminate is logged."""
        if self._process is None:
            return
        if self._busy:
            self._kill()
            return
        process = self._process
        limit = self.call_timeout if self.call_timeout is not None else TERMINATE_TIMEOUT
        saved, self.call_timeout = self.call_timeout, limit
        try:
            self._message("terminate")
        except StepFailed as exc:
            import logging
            logging.getLogger("cosim.isolation").warning("%s", exc)
        finally:
            self.call_timeout = saved
        if self._process is None:     # killed or ended while terminating
            return
        self._await_exit(min(limit, 5.0))   # it leaves with os._exit right after its answer
        self._kill()                  # its group (what it forked) goes with it; reaped

    def __del__(self):  # pragma: no cover - best effort at interpreter exit
        process = getattr(self, "_process", None)
        if process is not None and os.getpid() == getattr(self, "_owner", None):
            try:
                process.kill_group()
            except Exception:  # noqa: BLE001
                pass
