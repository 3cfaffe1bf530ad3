"""Process isolation: run a component (an FMU) in a child process.

:class:`ProcessIsolated` wraps a component that has not been set up yet and implements
the :class:`~cosim.components.component.Component` protocol by forwarding every call to a child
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
seconds, so that a run's own wall-clock limit or Ctrl-C (:mod:`cosim.runtime.watchdog`) also
stops it while the child is busy; every other wait (the end of a killed child) is
bounded too (:data:`cosim.fmi.isolation_process.REAP_TIMEOUT`).

The child is forked and then owes nothing to the master (:mod:`cosim.fmi.isolation_child`):
it inherits no descriptor but its channel (the master's ``result.csv`` is closed
there), its standard output and error go to a pipe that the master relays to its log
(logger ``cosim.fmi.isolation``), its Python log records (the FMU's messages) are re-logged
in the master under their logger and level, it runs in its own process group and dies
with the master.

Cost: one round trip per call, without pickling: the inputs, the outputs and the step's
time travel in shared memory, and each side either watches that memory for the other's
answer or blocks until a byte through a pipe wakes it (:mod:`cosim.fmi.isolation_wire`),
spinning only while that pays (:mod:`cosim.fmi.isolation_spin`).  For a component without
direct feedthrough (a plant FMU), ``step`` returns the outputs after the step with its
reply, so that the next ``evaluate`` is answered without a round trip: one round trip
per communication step.  ``bench/bench_isolation.py`` measures it against the in-process component and
the previous implementation (a pickled ``multiprocessing`` pipe).  Saved states
(``get_state``) stay in the child; the parent holds handles.
"""

from __future__ import annotations

import math
import os
import pickle
import platform
import select
import time as _time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from cosim.components.component import Component
from cosim.errors import CallTimedOut, ConfigError, StepFailed

from .isolation_spin import ADAPTIVE, HIT, make_spin_policy, spin_until_changed
from .isolation_wire import (
    CHILD_SLEEPS,
    ERROR,
    EVALUATE,
    FIRST_SLEEP,
    KIND,
    LONGEST_SLEEP,
    MESSAGE,
    OK,
    OPERATION,
    PARENT_SLEEPS,
    REPLIED,
    REPLY,
    REQUEST,
    STEP,
    STEP_AND_OUTPUTS,
    SharedBlock,
    wake,
)

if TYPE_CHECKING:   # imported when a child starts (setup)
    from .isolation_process import ChildOutput, ChildProcess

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
# Whether a word stored before another is seen before it by the other process (x86's
# total store order): then the sleep a side announces before its message is always
# seen, and its wake-up cannot be missed; elsewhere the wait is bounded by a poll period.
_ANNOUNCEMENT_SEEN = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")
_FIRST_SLEEP_MS = math.ceil(1000 * FIRST_SLEEP)


class _ChildEnded(Exception):
    """The child's process ended (or broke its channel) during a call."""

    def __init__(self, status: str, log: str) -> None:
        super().__init__(log)
        self.status, self.log = status, log


def _handle(state: object) -> int:
    """The child's handle of a state :meth:`ProcessIsolated.get_state` returned (the
    opaque snapshot ``("isolated-state", handle)``)."""
    return cast("tuple[str, int]", state)[1]


class ProcessIsolated(Component):
    """A component run in a child process (crash isolation).

    Parameters
    ----------
    component : Component
        The component to isolate, not set up yet (e.g. an
        :class:`~cosim.fmi.fmu_component.FMUComponent`).  Its ports, start values,
        feedthrough and sample period are those of the proxy.
    call_timeout : float or None, optional
        Seconds a call (setup, evaluate, step, ...) may take; after that the child's
        process group is killed and the call raises :class:`~cosim.errors.CallTimedOut`.
        Default :data:`DEFAULT_CALL_TIMEOUT`; ``None`` or ``inf``: no limit.
    spin : None, "adaptive" or float, optional
        How each side waits for the other's answer (:mod:`cosim.fmi.isolation_spin`).
        ``None`` or ``"adaptive"`` (the default, :data:`cosim.fmi.isolation_wire.DEFAULT_SPIN`):
        each side watches the shared memory (spins) only while that pays: after waits
        that had to block anyway, or during which it lost its core, it stops spinning
        for a growing number of calls, then tries again; the window is at most 100 us
        (a few times the answer's recent latency); a process allowed on fewer than two
        cores never spins.  ``0``: never spin (block at once, two pipe wake-ups per
        call).  Seconds in ``(0, 1)``: spin that fixed window, then block (``1e-4``
        saves the wake-ups when both processes have a core of their own, and costs
        more than it saves on a machine whose cores are busy:
        ``bench/bench_isolation.py``).  The results are the same bit for bit.

    Examples
    --------
    >>> from cosim.fmi.fmu_component import FMUComponent            # doctest: +SKIP
    >>> plant = ProcessIsolated(FMUComponent("plant", "plant.fmu"))  # doctest: +SKIP
    """

    def __init__(self, component: Component,
                 call_timeout: float | None = DEFAULT_CALL_TIMEOUT,
                 spin: float | str | None = None) -> None:
        from cosim.components.text_signals import TEXT_TYPES

        texts = [p for p, t in component.signal_types.items() if t in TEXT_TYPES]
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
        if spin is not None and spin != ADAPTIVE and (isinstance(spin, bool) or not (
                isinstance(spin, (int, float)) and 0 <= spin < 1)):
            raise ValueError(f"spin must be a number of seconds in [0, 1), "
                             f"{ADAPTIVE!r} or None (got {spin!r})")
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
        self._shared = SharedBlock(len(self.input_names), len(self.output_names))
        self._u = self._shared.inputs      # the inputs, written in place
        self._y = self._shared.outputs     # the outputs the child wrote last
        self._header = self._shared.header
        self._u[:] = [self.input_start.get(n, 0.0) for n in self.input_names]
        self._outputs_known = False        # _y holds the outputs at the current instant
        self._control = self._shared.control
        self._seq = 0                      # number of the last request
        self._spin = ADAPTIVE if spin is None or spin == ADAPTIVE else float(spin)
        self._policy = make_spin_policy(self._spin)   # this side's: the child has its own
        self._process: ChildProcess | None = None
        self._wake_child: int | None = None
        self._wake_me: int | None = None
        self._output: ChildOutput | None = None
        self._poller: select.poll | None = None
        self._owner = os.getpid()
        self._time = 0.0

    # ---- the wrapped component's static information (the protocol's optional members)
    @property
    def signal_types(self) -> Mapping[str, str]:
        """The wrapped component's :attr:`~Component.signal_types`."""
        return self.inner.signal_types

    @property
    def port_types(self) -> Mapping[str, str]:
        """The wrapped component's :attr:`~Component.port_types`."""
        return self.inner.port_types

    @property
    def port_arrays(self) -> Mapping[str, tuple[tuple[int, ...], tuple[str, ...]]]:
        """The wrapped component's :attr:`~Component.port_arrays`."""
        return self.inner.port_arrays

    @property
    def handles_variable_steps(self) -> bool:
        """The wrapped component's :attr:`~Component.handles_variable_steps`."""
        return self.inner.handles_variable_steps

    @property
    def input_extrapolation(self) -> str:  # type: ignore[override]
        """The wrapped component's :attr:`~Component.input_extrapolation`."""
        return self.inner.input_extrapolation

    def port_refusal(self, name: str) -> str | None:
        """The wrapped component's :meth:`~Component.port_refusal`.

        Parameters
        ----------
        name : str
            A variable name.

        Returns
        -------
        str or None
        """
        return self.inner.port_refusal(name)

    def __getattr__(self, attr: str) -> Any:
        # the FMU's model description and version (read by scenarios and studies)
        if attr in ("info", "fmi_version"):
            return getattr(self.inner, attr)
        raise AttributeError(attr)

    def describe(self) -> dict:
        """The wrapped component's description, with ``isolation = "process"``."""
        d = dict(self.inner.describe())
        for k in ("events", "event_times"):  # counted in the child process, not known here
            d.pop(k, None)
        d["isolation"] = "process"
        return d

    # ---- the channel
    def _exchange(self, op: int, call: str):
        """Post request ``op``, wait for the reply; its value (``None`` for OK)."""
        if self._process is None:
            raise StepFailed(self.name, self._time, "not running", call=call,
                             log="the isolated component is not set up")
        control, policy = self._control, self._policy
        window = policy.window()
        began = _time.perf_counter()
        self._busy = True
        control[OPERATION] = op
        # a side that will not spin says so before its message: the answer wakes it
        control[PARENT_SLEEPS] = 0 if window else 1
        self._seq = seq = self._seq + 1
        control[REQUEST] = seq
        wake_child, poller = self._wake_child, self._poller
        assert wake_child is not None and poller is not None  # opened with the process
        try:
            if control[CHILD_SLEEPS] or policy.always_wake:
                wake(wake_child)
            hit = False
            if window:
                hit = (spin_until_changed(control, REPLIED, seq - 1, window) == HIT
                       and control[REPLIED] == seq)
            else:    # the hot path when blocking: one poll, one read of the wake-up
                ready = poller.poll(self._first_wait_ms if policy.always_wake
                                          or _ANNOUNCEMENT_SEEN else _FIRST_SLEEP_MS)
                if len(ready) == 1 and ready[0][0] == self._wake_me:
                    self._drain_wake_ups()
            if not hit and control[REPLIED] != seq:
                self._sleep_until_replied(seq, call, began)
            control[PARENT_SLEEPS] = 0
            policy.record(window, hit, _time.perf_counter() - began)
            kind = control[KIND]
            if kind == OK:
                self._busy = False
                return None
            if kind not in (REPLY, ERROR):
                raise _ChildEnded("garbage", f"the component's process wrote {kind!r} "
                                             f"as its reply (its shared memory is damaged)")
            try:
                payload = pickle.loads(self._shared.get_message())
            except Exception as exc:  # noqa: BLE001 - whatever the damage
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
        if self._process is not None:
            self._shared.put_message(pickle.dumps((call, *args)))
        return self._exchange(MESSAGE, call)

    def _sleep_until_replied(self, seq: int, call: str, began: float) -> None:
        """Block until the child replied to request ``seq`` (woken by its byte, or by a
        poll period: :data:`cosim.fmi.isolation_wire.LONGEST_SLEEP` at most); relay the
        child's output meanwhile; raise when the child ended, or kill it and raise
        :class:`~cosim.errors.CallTimedOut` after ``call_timeout``."""
        control = self._control
        process, poller, output, wake_me = self._open_channel()
        out_fd = output.fd
        limit = self.call_timeout
        end = None if limit is None else began + limit
        sleep = FIRST_SLEEP
        clock = _time.perf_counter
        try:
            while True:
                control[PARENT_SLEEPS] = 1
                if control[REPLIED] == seq:
                    return
                now = clock()
                if end is not None and now >= end:
                    assert limit is not None  # the end is set from it
                    self._kill()
                    raise CallTimedOut(self.name, self._time, call, limit,
                                       "FMU" if hasattr(self.inner, "info") else "component")
                wait = min(sleep, POLL_SLICE) if end is None else min(sleep, POLL_SLICE,
                                                                      end - now)
                ready = [fd for fd, _ in poller.poll(math.ceil(wait * 1000))]
                if wake_me in ready and not self._drain_wake_ups() or (
                        process.pidfd in ready) or (
                        process.pidfd is None and not ready and process.exited(0)):
                    if control[REPLIED] == seq:   # it answered, then left
                        return
                    raise self._ended(call)
                if out_fd is not None and out_fd in ready and not output.drain():
                    poller.unregister(out_fd)
                sleep = min(2 * sleep, LONGEST_SLEEP)
        finally:
            control[PARENT_SLEEPS] = 0

    def _drain_wake_ups(self) -> bool:
        """Read the wake-up bytes; ``False`` once the child's end is closed."""
        wake_me = self._wake_me
        assert wake_me is not None  # opened with the process
        try:
            return bool(os.read(wake_me, 4096))
        except BlockingIOError:
            return True

    def _await_exit(self, timeout: float) -> None:
        """Wait (at most ``timeout`` s) for the child to leave after its last answer,
        relaying its last output."""
        process, poller, output, wake_me = self._open_channel()
        out_fd = output.fd
        end = _time.monotonic() + timeout
        poller.unregister(wake_me)   # its end closes: no more events
        while not process.exited(0):
            left = end - _time.monotonic()
            if left <= 0:
                return
            ready = [fd for fd, _ in poller.poll(math.ceil(min(left, 0.05) * 1000))]
            if out_fd is not None and out_fd in ready and not output.drain():
                poller.unregister(out_fd)

    def _open_channel(self) -> tuple[ChildProcess, select.poll, ChildOutput, int]:
        """The running child's process, poller, output relay and wake-up pipe (read
        end): opened together by :meth:`setup`, closed together by :meth:`_kill`."""
        process, poller, output, wake_me = (self._process, self._poller, self._output,
                                            self._wake_me)
        assert (process is not None and poller is not None and output is not None
                and wake_me is not None), "the isolated component's child is running"
        return process, poller, output, wake_me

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
        for fd in (self._wake_child, self._wake_me):
            if fd is not None:
                os.close(fd)
        self._wake_child = self._wake_me = self._poller = None
        if self._output is not None:
            self._output.close()
            self._output = None

    # ---- the protocol
    def setup(self, start_time: float) -> None:
        """Start the child process and set the component up there."""
        from .isolation_process import start_child

        if self._process is not None:
            self.terminate()
        for word in range(len(self._control)):
            self._control[word] = 0
        self._control[CHILD_SLEEPS] = 1   # the first request (setup) wakes the child
        self._seq = 0
        process, self._wake_child, wake_me, output = start_child(
            self.inner, self._shared, self._spin)
        self._process, self._wake_me, self._output = process, wake_me, output
        assert output.fd is not None   # a new relay is open
        self._poller = poller = select.poll()
        poller.register(wake_me, _POLLIN)
        poller.register(output.fd, _POLLIN)
        if process.pidfd is not None:
            poller.register(process.pidfd, select.POLLIN)
        self._owner = os.getpid()
        self._first_wait_ms = math.ceil(1000 * min(POLL_SLICE, self.call_timeout or POLL_SLICE))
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
        self._message("set_state", _handle(state))

    def free_state(self, state: object) -> None:
        """Release a saved state in the child (nothing if the child is gone)."""
        if self._process is not None:
            self._message("free_state", _handle(state))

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
        limit = self.call_timeout if self.call_timeout is not None else TERMINATE_TIMEOUT
        saved, self.call_timeout = self.call_timeout, limit
        try:
            self._message("terminate")
        except StepFailed as exc:
            import logging
            logging.getLogger("cosim.fmi.isolation").warning("%s", exc)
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
