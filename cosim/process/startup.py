"""SIGINT and SIGTERM while the ``cosim`` command starts, before its code runs.

``import cosim`` is the first code of the project that the command runs (the
``cosim`` script and ``python -m cosim.cli`` both import the package first).  When the
process is that command (:func:`is_command_line`), :func:`install` sets, whatever
disposition the process inherited, a handler that ends it at once with one line
(``cosim: interrupted by SIGINT during start-up``) and ``128 + signal`` (130, 143):
nothing has been computed yet.  :func:`cosim.cli.main` then replaces it with the
command's own handling (:func:`cosim.runtime.watchdog.interruptible`).  In any other process
(a library user, a notebook, a pool worker) importing cosim changes no signal handler.

Only ``os``, ``sys`` (loaded by the interpreter already) and ``_signal`` (the C module
under :mod:`signal`, which itself builds its enums for a few milliseconds: a signal in
between would be a ``KeyboardInterrupt`` traceback) are imported here.  What
runs before ``import cosim`` (the interpreter's own start-up, the ``.pth`` files of
site-packages) keeps the inherited disposition and Python's default handling.
"""

from __future__ import annotations

import _signal
import os
import sys

__all__ = ["is_command_line", "install", "SIGNALS"]

#: The signals handled, by name.
SIGNALS = {_signal.SIGINT: "SIGINT", _signal.SIGTERM: "SIGTERM"}


def is_command_line(argv: list[str] | None = None) -> bool:
    """Whether this process is the ``cosim`` command.

    Parameters
    ----------
    argv : list of str, optional
        The interpreter's original command line (default ``sys.orig_argv``, or
        ``sys.argv`` before Python 3.10).

    Returns
    -------
    bool
        True for the ``cosim`` script and for ``python -m cosim.cli``.
    """
    if argv is None:
        argv = list(getattr(sys, "orig_argv", None) or sys.argv)
        script = sys.argv[0] if sys.argv else ""
    else:
        script = argv[1] if len(argv) > 1 else ""
    if os.path.basename(script) in ("cosim", "cosim-script.py", "cosim.exe"):
        return True
    options = iter(argv[1:])
    for arg in options:
        if arg == "-m":
            return next(options, None) == "cosim.cli"
        if arg.startswith("-m"):
            return arg[2:] == "cosim.cli"
        if arg in ("-X", "-W", "--check-hash-based-pycs"):   # an option with a value
            next(options, None)
        elif arg == "-c" or not arg.startswith("-"):   # a program or a script
            return False
    return False


def _end(signum: int, frame) -> None:
    name = SIGNALS.get(signum, f"signal {signum}")
    try:
        os.write(2, f"cosim: interrupted by {name} during start-up\n".encode())
    finally:
        os._exit(128 + signum)


def install() -> bool:
    """Install the start-up handler if this process is the ``cosim`` command.

    Returns
    -------
    bool
        Whether it was installed.
    """
    if not is_command_line():
        return False
    for s in SIGNALS:
        _signal.signal(s, _end)
    return True

