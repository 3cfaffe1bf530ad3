"""The child's side of a ``cosim`` command run in a fork of the test process
(``tests/conftest.py``'s :func:`run_cli_in_fork`, ``test_progress_pty``'s pty runs):
``cosim.cli.main(argv)`` as the ``cosim`` entry point runs it, then ``os._exit`` with
its exit code, never returning into pytest's code; and the parent's wait for a forked
child, bounded (:func:`wait_or_kill`)."""

from __future__ import annotations

import os
import select
import signal
import sys
from collections.abc import Callable
from typing import NoReturn

from cosim.runtime.supervisor import flush_standard_streams


def exit_with_cli(argv: list[str], prepare: Callable[[], None]) -> NoReturn:
    """Run ``cosim ARGV`` in this (forked) process on file descriptors 1 and 2 and end
    the process with its exit code: an argparse exit keeps its code, an exception is
    printed as Python prints it and gives 1, the streams are flushed first.
    ``prepare()`` runs first (the child's descriptors, session, environment), under the
    same guard: whatever it raises ends the child too."""
    code = 70
    try:
        prepare()
        sys.stdout = open(1, "w", closefd=False)
        sys.stderr = open(2, "w", closefd=False)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        from cosim.cli import main

        code = main(argv)
    except SystemExit as exc:  # argparse: --help, usage errors
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # noqa: BLE001 - a traceback, as Python prints it
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        flush_standard_streams()
        os._exit(code)


def wait_or_kill(pid: int, timeout: float) -> tuple[bool, int]:
    """Wait for the forked child ``pid`` at most ``timeout`` seconds, then kill it
    (SIGKILL) if it still runs, and reap it.

    Parameters
    ----------
    pid : int
        The child.
    timeout : float
        Seconds (only to catch a hang).

    Returns
    -------
    tuple of (bool, int)
        Whether it ended by itself within ``timeout``, and its wait status.
    """
    pidfd = os.pidfd_open(pid)
    try:
        ready, _, _ = select.select([pidfd], [], [], timeout)  # its end, or the limit
        if not ready:
            os.kill(pid, signal.SIGKILL)
        _, status = os.waitpid(pid, 0)
    finally:
        os.close(pidfd)
    return bool(ready), status
