"""The ``cosim`` command line.

Sub-commands live in the modules that own them; each exposes
``register(subparsers)`` which adds its parser and sets ``func`` (called with the
parsed arguments, returns an exit code).  User mistakes (:class:`~cosim.errors.UserError`)
are printed as one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import sys

from cosim.errors import UserError

__all__ = ["main", "build_parser", "call_command", "configure_logging", "version_line",
           "verbosity", "notices_on_stderr", "PROJECT_LOGGERS", "NOTICE_LOGGERS"]

#: Modules providing sub-commands, in the order they appear in ``cosim --help``.
COMMAND_MODULES = ("cosim.cli.run", "cosim.cli.plot", "cosim.cli.scenario", "fmus.cli", "cosim.cli.sweep",
                   "cosim.cli.trust", "cosim.cli.ssp")

#: The loggers ``-v`` / ``-vv`` show (third-party libraries keep their defaults).
PROJECT_LOGGERS = ("cosim", "fmus", "controllers")



class _StderrHandler(logging.StreamHandler):
    """Writes to the current ``sys.stderr`` (replaced by test harnesses and pipes)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


_handler: logging.Handler | None = None


def configure_logging(verbosity: int) -> None:
    """Send the project's log records to stderr at the level ``-v`` asks for.

    0: warnings of cosim itself; the FMUs' log messages (logger ``cosim.fmu.*``) are
    not printed: a failing FMU call's error already carries them.  1 (``-v``): INFO,
    and the FMUs' warnings and errors.  2 (``-vv``): DEBUG and every FMU message.
    Only :data:`PROJECT_LOGGERS` are configured: matplotlib, fmpy or dask stay quiet.

    Parameters
    ----------
    verbosity : int
        The number of ``-v`` flags.
    """
    global _handler
    level = {0: logging.WARNING, 1: logging.INFO}.get(verbosity, logging.DEBUG)
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    for name in PROJECT_LOGGERS:
        logger = logging.getLogger(name)
        if _handler is not None:
            logger.removeHandler(_handler)
        logger.addHandler(handler)
        logger.setLevel(level)
    logging.getLogger("cosim.fmu").setLevel(logging.CRITICAL + 1 if verbosity == 0 else level)
    _handler = handler


#: Loggers whose INFO records are shown at every verbosity as ``cosim: message`` (the
#: FMU build of :func:`fmus.build.build_cached` and the engine's compilation by numba,
#: :func:`cosim.master.compiled.notice_first_compile`: seconds to a minute on first use).
NOTICE_LOGGERS = ("fmus.build.notice", "cosim.master.notice")


@contextlib.contextmanager
def notices_on_stderr():
    """Print the INFO records of :data:`NOTICE_LOGGERS` as ``cosim: message`` on stderr,
    at every verbosity, while the command runs (:func:`main`); the Python API (and a
    test calling the library after a command) leaves them to its own logging set-up."""
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("cosim: %(message)s"))
    loggers = [logging.getLogger(name) for name in NOTICE_LOGGERS]
    saved = [(lg.level, lg.propagate) for lg in loggers]
    for logger in loggers:
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)
        logger.propagate = False
    try:
        yield
    finally:
        for logger, (level, propagate) in zip(loggers, saved, strict=True):
            logger.removeHandler(handler)
            logger.setLevel(level)
            logger.propagate = propagate


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="FMI co-simulation for sampled-data robustness studies.",
    )
    parser.add_argument("--version", action=_VersionAction,
                        help="print cosim's version (and fmpy's, numpy's, Python's) and exit")
    _add_verbose(parser, _VERBOSE_DEST, default=0)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    _add_verbose_to_subcommands(parser, depth=1)
    return parser


class _VersionAction(argparse.Action):
    """``--version``: :func:`version_line`, looked up only when asked for (the
    installed distributions' metadata costs every other command's start-up)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(version_line() + "\n", sys.stdout)
        parser.exit()


#: Where ``-v`` given before the sub-command is counted; after it (at nesting ``depth``)
#: it is counted in ``_VERBOSE_DEST + "_" + depth`` (argparse gives each sub-parser a
#: namespace of its own, copied over the parent's: one destination would lose counts).
_VERBOSE_DEST = "verbose"


def _add_verbose(parser: argparse.ArgumentParser, dest: str, default) -> None:
    parser.add_argument("-v", "--verbose", dest=dest, action="count", default=default,
                        help="more log output: -v cosim's info and the FMUs' warnings and "
                        "errors, -vv debug and every FMU log message (before or after "
                        "the sub-command)")


def _add_verbose_to_subcommands(parser: argparse.ArgumentParser, depth: int) -> None:
    """Accept ``-v`` after every sub-command (and sub-sub-command) too."""
    for action in parser._actions:  # argparse has no public accessor for sub-parsers
        if isinstance(action, argparse._SubParsersAction):
            for sub in set(action.choices.values()):
                _add_verbose(sub, f"{_VERBOSE_DEST}_{depth}", default=argparse.SUPPRESS)
                _add_verbose_to_subcommands(sub, depth + 1)


def verbosity(args: argparse.Namespace) -> int:
    """The number of ``-v`` flags, wherever they were given on the command line."""
    return sum(value for key, value in vars(args).items()
               if key == _VERBOSE_DEST or key.startswith(_VERBOSE_DEST + "_"))


def version_line() -> str:
    """``cosim <version> (fmpy ..., numpy ..., Python ...)``: what ``cosim --version`` prints.

    The versions are the installed distributions' (:mod:`importlib.metadata`).
    """
    import platform
    from importlib import metadata

    def installed(distribution: str) -> str:
        try:
            return metadata.version(distribution)
        except metadata.PackageNotFoundError:
            return "not installed"

    return (f"cosim {installed(_DISTRIBUTION)} (fmpy {installed('fmpy')}, numpy {installed('numpy')}, "
            f"Python {platform.python_version()})")


#: The distribution name of this package on PyPI (``pyproject.toml``).
_DISTRIBUTION = "cosim-sampled"


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    SIGINT and SIGTERM are handled from the start, whatever disposition the process
    inherited (:func:`cosim.runtime.watchdog.interruptible`): during start-up (imports,
    loading, building) they end the command with one line and ``128 + signal`` (130,
    143); a second one ends it at once, quietly.
    """
    from cosim.runtime.watchdog import RunInterrupted, interruptible

    try:
        with interruptible(final=True, stuck="it did not stop within a few seconds"):
            return _run_command(argv)
    except RunInterrupted as exc:  # SIGINT / SIGTERM before the command handled it
        print(f"cosim: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


def _run_command(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.verbose = verbosity(args)
    configure_logging(args.verbose)
    with notices_on_stderr():
        return call_command(args.func, args)


def call_command(func, args: argparse.Namespace) -> int:
    """``func(args)``'s exit code; a user mistake is one line and 2, an interrupt 130
    (also in a supervised child, :mod:`cosim.runtime.supervisor`)."""
    try:
        return int(func(args) or 0)
    except UserError as exc:
        print(f"cosim: error: {exc}", file=sys.stderr)
        return 2

