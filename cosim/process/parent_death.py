"""A child process that must not outlive its parent: the supervised run
(:mod:`cosim.runtime.supervisor`), an isolated FMU's process (:mod:`cosim.fmi.isolation_child`), a
sweep's pool worker (:mod:`cosim.study.executors`)."""

from __future__ import annotations

import ctypes
import os
import signal
import sys

__all__ = ["die_with_parent"]

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int, code: int = 1) -> None:
    """Have the kernel send SIGKILL to this process when its parent dies, even by
    ``kill -9`` (Linux ``PR_SET_PDEATHSIG``; elsewhere nothing is armed); end this
    process at once with ``code`` if ``parent_pid`` already died before that.

    Parameters
    ----------
    parent_pid : int
        The process that forked this one.
    code : int
        Exit code when the parent is already gone.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:   # died before the signal was armed
        os._exit(code)
