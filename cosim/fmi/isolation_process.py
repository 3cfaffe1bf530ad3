"""The parent side of process isolation's child: start it, watch it, end it, bounded.

:func:`start_child` forks the child (:func:`cosim.fmi.isolation_child.run_child`) with its
two channel pipes and an output pipe.  :class:`ChildProcess` knows how to end it
whatever it does: :meth:`ChildProcess.kill` sends ``SIGKILL`` to its whole process
group (what the FMU forked included; a stopped process dies too) and reaps it within
:data:`REAP_TIMEOUT`; no wait is a blocking ``waitpid``: the end of the child is an
event on a pidfd (Linux) or is polled with ``WNOHANG``.  :class:`ChildOutput` relays
what the child writes to its standard output and error to the log (logger
``cosim.fmi.isolation``, INFO; the Python log records of the child under their own logger
and level), never to the master's files.
"""

from __future__ import annotations

import logging
import os
import select
import signal
import time as _time
import warnings

__all__ = ["ChildProcess", "ChildOutput", "start_child", "describe_status", "REAP_TIMEOUT"]

#: Seconds a killed (or exiting) child is waited for before it is left to the system.
REAP_TIMEOUT = 5.0
#: Longest line of the child's output logged as it is (longer ones are cut).
MAX_LINE = 500

_log = logging.getLogger("cosim.fmi.isolation")


def describe_status(status: int | None) -> str:
    """How a process ended, from its ``waitpid`` status.

    Parameters
    ----------
    status : int or None
        The status; ``None``: not known.
    """
    if status is None:
        return "stopped answering"
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        try:
            return f"was killed by {signal.Signals(sig).name}"
        except ValueError:
            return f"was killed by signal {sig}"
    if os.WIFEXITED(status):
        return f"exited with code {os.WEXITSTATUS(status)}"
    return "stopped answering"  # pragma: no cover - waitpid without WUNTRACED


class ChildOutput:
    """Relays the child's standard output and error (one pipe) to the log.

    Parameters
    ----------
    fd : int
        The read end of the pipe (made non-blocking here).
    name : str
        The component's name, in the relayed lines.
    """

    def __init__(self, fd: int, name: str) -> None:
        from .isolation_child import LOG_MARK

        os.set_blocking(fd, False)
        self.fd: int | None = fd   # None once closed
        self.name = name
        self._mark = LOG_MARK.encode()
        self._partial = b""

    def drain(self) -> bool:
        """Log what can be read now; ``False`` once every writer has closed the pipe."""
        fd = self.fd
        assert fd is not None, "drained while open (the parent unregisters it on close)"
        while True:
            try:
                chunk = os.read(fd, 65536)
            except BlockingIOError:
                return True
            except OSError:
                return False
            if not chunk:
                self._flush()
                return False
            lines = (self._partial + chunk).split(b"\n")
            self._partial = lines.pop()
            if len(self._partial) > 4 * MAX_LINE:   # garbage without newlines
                lines.append(self._partial)
                self._partial = b""
            for line in lines:
                self._relay(line)

    def _flush(self) -> None:
        if self._partial:
            self._relay(self._partial)
            self._partial = b""

    def _relay(self, line: bytes) -> None:
        if line.startswith(self._mark):
            try:
                level, logger, message = line[len(self._mark):].decode(
                    "utf-8", "backslashreplace").split("\t", 2)
                logging.getLogger(logger).log(int(level), "%s", message)
                return
            except ValueError:
                pass
        text = "".join(c if c.isprintable() or c == "\t" else f"\\x{ord(c):02x}"
                       for c in line.decode("utf-8", "backslashreplace"))
        if len(text) > MAX_LINE:
            text = f"{text[:MAX_LINE]}... ({len(line)} bytes)"
        _log.info("%s (isolated process) printed: %s", self.name, text)

    def close(self) -> None:
        """Relay what is left (without waiting) and close the pipe."""
        if self.fd is not None:
            self.drain()
            self._flush()
            os.close(self.fd)
            self.fd = None


class ChildProcess:
    """The forked child: its pid, a pidfd where available, bounded kill and reap.

    Parameters
    ----------
    pid : int
        The child's process id (also its process group id).
    """

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.status: int | None = None    # waitpid status once reaped
        self.pidfd: int | None = None
        if hasattr(os, "pidfd_open"):
            try:
                self.pidfd = os.pidfd_open(pid)
            except OSError:
                self.pidfd = None

    def reap(self, timeout: float) -> bool:
        """Wait at most ``timeout`` seconds for the child's end; ``True`` if reaped.

        Parameters
        ----------
        timeout : float
            Seconds.
        """
        if self.status is not None:
            return True
        end = _time.monotonic() + timeout
        pause = 0.0005
        while True:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:      # reaped elsewhere (a SIGCHLD handler)
                self.status = -1
                self._close_pidfd()
                return True
            if pid:
                self.status = status
                self._close_pidfd()
                return True
            left = end - _time.monotonic()
            if left <= 0:
                return False
            if self.pidfd is not None:
                select.select([self.pidfd], [], [], left)
            else:
                _time.sleep(min(pause, left))
                pause = min(2 * pause, 0.05)

    def exited(self, timeout: float = 0.0) -> bool:
        """Whether the child has ended (waiting at most ``timeout`` s), not reaping it.

        Parameters
        ----------
        timeout : float, optional
            Seconds (0: do not wait).
        """
        if self.status is not None:
            return True
        if timeout > 0 and self.pidfd is not None:
            select.select([self.pidfd], [], [], timeout)
        try:
            info = os.waitid(os.P_PID, self.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
        except ChildProcessError:
            return True
        return info is not None

    def kill_group(self) -> None:
        """``SIGKILL`` to the child and everything in its process group (not reaped:
        while unreaped its pid, the group's id, cannot be reused)."""
        for kill, target in ((os.killpg, self.pid), (os.kill, self.pid)):
            try:
                kill(target, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass

    def kill(self) -> None:
        """Kill the group and reap the child (bounded by :data:`REAP_TIMEOUT`)."""
        if self.status is None:
            self.kill_group()
        if not self.reap(REAP_TIMEOUT):
            _log.warning("isolated process %d does not end after SIGKILL; left behind",
                         self.pid)

    def describe(self) -> str:
        """How the child ended (``stopped answering`` while not reaped)."""
        return describe_status(None if self.status in (None, -1) else self.status)

    def _close_pidfd(self) -> None:
        if self.pidfd is not None:
            os.close(self.pidfd)
            self.pidfd = None


def start_child(component, shared, spin) -> tuple[ChildProcess, int, int, ChildOutput]:
    """Fork the child that serves ``component`` over ``shared`` and two wake-up pipes.

    Parameters
    ----------
    component : Component
        The component, not set up yet.
    shared : cosim.fmi.isolation_wire.SharedBlock
        The memory the two processes share.
    spin : float or "adaptive"
        The child's spin setting (:func:`cosim.fmi.isolation_spin.make_spin_policy`).

    Returns
    -------
    tuple
        ``(child, wake_child, wake_parent, output)``: the :class:`ChildProcess`, the
        (non-blocking) write end of the child's wake-up pipe, the read end of the
        parent's, the :class:`ChildOutput` relay.
    """
    from .isolation_child import run_child

    child_r, child_w = os.pipe()
    parent_r, parent_w = os.pipe()
    out_r, out_w = os.pipe()
    parent = os.getpid()
    with warnings.catch_warnings():   # the child closes what it inherits and runs no thread
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:   # pragma: no cover - runs in the child, ends with os._exit
        run_child(component, shared, child_r, parent_w, out_w, parent, spin)
    try:
        os.setpgid(pid, pid)   # the child does it too; whichever comes first
    except OSError:
        pass
    for fd in (child_r, parent_w, out_w):
        os.close(fd)
    os.set_blocking(child_w, False)
    os.set_blocking(parent_r, False)
    return ChildProcess(pid), child_w, parent_r, ChildOutput(out_r, component.name)
