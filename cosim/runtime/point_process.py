"""One supervised child for a sweep's successive points, instead of a fork per point.

:func:`cosim.runtime.supervisor.run` forks a child per call: a fork and an exit cost the
kernel a few milliseconds for a 50 MB process and tens of milliseconds for a 500 MB one
(page tables, copy-on-write faults on both sides, teardown), more than many a short
sweep point.  A :class:`PointProcess` forks its child at its first call and keeps it:
each call is sent to it through a pipe (pickled: the function by reference, its
arguments by value) and its value comes back the same way.  The parent supervises
each call as :func:`~cosim.runtime.supervisor.run` does: it forwards SIGINT and SIGTERM
to the child during the call, and when the child dies during a call (a crash, the
watchdog's exit after a hang past the wall-clock limit, a signal) it reads the
breadcrumb region, completes the streamed results (:func:`~cosim.runtime.supervisor.recover_streams`)
and returns the same :class:`~cosim.runtime.supervisor.Supervised`.  The region is reset
at the start of each call (:meth:`cosim.process.breadcrumbs.SharedRegion.reset`), so a
crash names the call of the point that crashed.

When a child is replaced:

* it died, or its call did not return a value (an exception, an interrupt): it ends
  and the next call forks a new one;
* a signal was forwarded to it during the call: it is ended after the call (the
  signal may reach it after its reply);
* this process was interrupted while it waited for the reply (an exception raised
  there): the child is killed, so that the lost reply cannot answer the next call;
* it has served :attr:`PointProcess.max_points` calls (default :data:`MAX_POINTS`):
  a leak of an FMU (memory, file descriptors, global state) grows for at most that
  many points, and the fork is paid once per that many points;
* the arguments of a call cannot be pickled (a local function): that call runs in a
  child of its own (:func:`~cosim.runtime.supervisor.run`), the kept child stays.

The child dies with its parent (``PR_SET_PDEATHSIG``) and ends at :meth:`PointProcess.close`
(the executor's end, the end of a sweep): a new sweep forks a new child, which sees the
parent's state of then.  A process forked later (a pool worker, an isolated FMU's
process) does not inherit the use of its parent's child.  Successive points share the
child's process, as successive runs of the Python API share the caller's: an FMU's
global variables, the libraries it loaded and the folders it was extracted into stay
from one point to the next (within :attr:`PointProcess.max_points`).
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import struct
import threading
import time
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from cosim.process import breadcrumbs, scratch
from cosim.runtime import supervisor, watchdog

__all__ = ["PointProcess", "MAX_POINTS", "current", "install", "using"]

#: Calls one child serves before it is replaced (bounded growth if an FMU leaks).
MAX_POINTS = 100

_HEADER = struct.Struct("!Q")  # the length of a frame; 0: stop
_LIVE: weakref.WeakSet[PointProcess] = weakref.WeakSet()
_CURRENT: list[PointProcess | None] = [None]


class PointProcess:
    """A supervised child kept across calls (see the module docstring).

    Parameters
    ----------
    max_points : int
        Calls served by one child before it is replaced.
    quiet : bool
        The child's watchdog prints no line of its own (a sweep point: its row says it).
    preload : bool
        Import the :data:`~cosim.runtime.supervisor.PRELOAD` modules the child loaded
        into this process too, for the children forked later (the next sweep of a
        notebook); ``False`` in a pool's worker, which ends with its sweep.
    """

    def __init__(self, max_points: int = MAX_POINTS, quiet: bool = True,
                 preload: bool = True) -> None:
        if max_points < 1:
            raise ValueError(f"max_points must be >= 1, got {max_points}")
        self.max_points = max_points
        self.quiet = quiet
        self.preload = preload
        self.pid = 0        #: the child's process id (0: none)
        self.served = 0     #: calls served by the current child
        self.forks = 0      #: children forked so far
        self._owner = os.getpid()
        self._tasks = self._replies = -1
        self._region: breadcrumbs.SharedRegion | None = None
        _LIVE.add(self)

    # ------------------------------------------------------------------ calls
    def call(self, fn: Callable[..., Any], *args: Any, redeliver: bool = True,
             preload: bool | None = None) -> supervisor.Supervised:
        """Call ``fn(*args)`` in the child; its value or how the child died.

        Parameters
        ----------
        fn : callable
            A module-level function (pickled by reference); its value must be picklable.
        *args
            Its arguments (pickled; if they cannot be, the call runs in a child of its
            own, :func:`cosim.runtime.supervisor.run`).
        redeliver : bool
            As for :func:`cosim.runtime.supervisor.run`.
        preload : bool, optional
            As for :func:`cosim.runtime.supervisor.run` (default: :attr:`preload`).

        Returns
        -------
        cosim.runtime.supervisor.Supervised
        """
        if os.getpid() != self._owner:
            raise RuntimeError("a PointProcess is used only by the process that made it")
        if preload is None:
            preload = self.preload
        try:
            request = pickle.dumps((fn, args))
        except Exception:  # noqa: BLE001 - a local function, an open file: fork for it
            return supervisor.run(fn, *args, redeliver=redeliver, quiet=self.quiet,
                                  preload=preload)
        if self.pid and self.served >= self.max_points:
            self.close()
        if self.pid and _ended(self.pid):  # died idle (killed from outside): replaced
            self._forget()
        state: dict = {"pid": self.pid, "signals": []}
        forward = supervisor.forwarder(state)
        with watchdog.supervising():  # the child ends the point on a signal, then this process
            old = supervisor.install_forwarding(forward)
            try:
                if not self.pid:
                    self._fork(old)
                    state["pid"] = self.pid
                    for signum in state["signals"]:  # arrived before the fork returned
                        os.kill(self.pid, signum)
                self.served += 1
                try:
                    reply = self._exchange(request)
                except BaseException:  # this process interrupted: the call's reply is lost
                    self._kill()
                    raise
            finally:
                supervisor.restore_handlers(old)
        return self._end(reply, state, redeliver, preload)

    def _end(self, reply: bytes, state: dict, redeliver: bool,
             preload: bool) -> supervisor.Supervised:
        pid, region = self.pid, self._region
        assert region is not None  # forked by call()
        forwarded = state["signals"][-1] if state["signals"] else None
        dead = [False]

        def wait() -> int:
            dead[0] = True
            return self._reap()

        try:
            out = supervisor.outcome(reply, region, pid, forwarded, preload, wait)
        finally:
            if dead[0]:
                self._forget()
        if forwarded is not None:  # it may receive the signal after its reply
            self.close()
        if redeliver and forwarded is not None and not out.returned:
            signal.raise_signal(forwarded)
        return out

    def _exchange(self, request: bytes) -> bytes:
        """Send ``request``; the reply, or ``b""`` when the child died first."""
        try:
            supervisor.write_all(self._tasks, _HEADER.pack(len(request)) + request)
        except BrokenPipeError:  # died idle (killed from outside)
            return b""
        head = _read_exactly(self._replies, _HEADER.size)
        if len(head) < _HEADER.size:
            return b""
        (n,) = _HEADER.unpack(head)
        data = _read_exactly(self._replies, n)
        return data if len(data) == n else b""

    # ------------------------------------------------------------------ the child
    def _fork(self, old: dict | None) -> None:
        region = breadcrumbs.SharedRegion()
        tasks_r, tasks_w = os.pipe()
        replies_r, replies_w = os.pipe()
        supervisor.flush_standard_streams()
        scratch.scratch_root()  # this process's: what the child extracts goes with it
        parent = os.getpid()
        gc.freeze()  # the child's collections leave the inherited objects alone
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child (measured by the subprocess tests)
            os.close(tasks_w)
            os.close(replies_r)
            _serve(tasks_r, replies_w, region, old, self.quiet, parent)
        gc.unfreeze()
        os.close(tasks_r)
        os.close(replies_w)
        self.pid, self.served, self._region = pid, 0, region
        self._tasks, self._replies = tasks_w, replies_r
        self.forks += 1

    def _reap(self) -> int:
        """Wait for the child to end; its exit code (as ``Popen.returncode``)."""
        return supervisor.wait_exit_code(self.pid)

    def _kill(self) -> None:
        """End the child now (its call's reply would answer the next call)."""
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self._reap()
        self._forget()

    def _close_pipes(self) -> None:
        """Close this side's ends of the child's two pipes."""
        for fd in (self._tasks, self._replies):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._tasks = self._replies = -1

    def _forget(self) -> None:
        """Drop the child's pipes and region (it has ended and was reaped)."""
        self._close_pipes()
        if self._region is not None:
            self._region.close()
        self._region, self.pid, self.served = None, 0, 0

    def close(self, grace: float = 5.0) -> None:
        """End the child (it is idle between calls: it exits at the stop message; one
        that has not exited ``grace`` seconds later is killed)."""
        if not self.pid or os.getpid() != self._owner:
            return
        try:
            supervisor.write_all(self._tasks, _HEADER.pack(0))
        except OSError:
            pass
        deadline = time.monotonic() + grace
        while not _ended(self.pid):
            if time.monotonic() > deadline:
                self._kill()
                return
            time.sleep(0.001)
        self._forget()

    def __enter__(self) -> PointProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _serve(tasks: int, replies: int, region: breadcrumbs.SharedRegion, old: dict | None,
           quiet: bool, parent: int) -> None:
    """The child: serve calls until the stop message; exit after a call that did not
    return a value."""
    code = 0
    try:
        texts = supervisor.child_setup(region, old, quiet, own_group=old is not None,
                                       parent=parent)
        while True:
            try:
                head = _read_exactly(tasks, _HEADER.size)
            except KeyboardInterrupt as exc:  # a signal forwarded as its last call ended
                code = 128 + (getattr(exc, "signum", None) or signal.SIGINT)
                break
            (n,) = _HEADER.unpack(head) if len(head) == _HEADER.size else (0,)
            if n == 0:  # stopped, or the parent is gone
                break
            request = _read_exactly(tasks, n)
            region.reset()
            code, reply = supervisor.child_call(_unpickled_call, (request,), texts)
            supervisor.write_all(replies, _HEADER.pack(len(reply)) + reply)
            if code:
                break
    except BaseException:  # noqa: BLE001 - never return into the parent's code
        code = code or 1
        supervisor.print_child_error()
    finally:
        supervisor.exit_child(region, code)


def _ended(pid: int) -> bool:
    """Whether the child ``pid`` has ended (it is reaped if so)."""
    try:
        done, _ = os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return bool(done)


def _unpickled_call(request: bytes) -> Any:
    fn, args = pickle.loads(request)
    return fn(*args)


def _read_exactly(fd: int, n: int) -> bytes:
    """``n`` bytes, fewer at the end of the pipe."""
    chunks, got = [], 0
    while got < n:
        chunk = os.read(fd, min(n - got, 1 << 20))
        if not chunk:
            break
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


# ------------------------------------------------------------ this process's child
def current() -> PointProcess | None:
    """The :class:`PointProcess` this process runs its sweep points in, if any (only
    the main thread runs points supervised)."""
    return _CURRENT[0] if threading.current_thread() is threading.main_thread() else None


def install(process: PointProcess | None) -> None:
    """Make ``process`` this process's (a pool worker: for its whole life).

    Parameters
    ----------
    process : PointProcess or None
    """
    _CURRENT[0] = process


@contextmanager
def using(process: PointProcess) -> Iterator[PointProcess]:
    """Within the block, this process's sweep points run in ``process`` (in the main
    thread; elsewhere a no-op).

    Parameters
    ----------
    process : PointProcess
    """
    if threading.current_thread() is not threading.main_thread():
        yield process
        return
    previous, _CURRENT[0] = _CURRENT[0], process
    try:
        yield process
    finally:
        _CURRENT[0] = previous


def _after_fork_in_child() -> None:
    """A forked process uses none of its parent's children, nor holds their pipes."""
    _CURRENT[0] = None
    for process in list(_LIVE):
        process._close_pipes()
        process.pid = 0
        process._region = None  # the parent's to close


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)
