"""The ``cosim`` command line.

Sub-commands live in the modules that own them; each exposes
``register(subparsers)`` which adds its parser and sets ``func`` (called with the
parsed arguments, returns an exit code).  User mistakes (:class:`~cosim.errors.UserError`)
are printed as one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from .errors import UserError

__all__ = ["main", "build_parser"]

#: Modules providing sub-commands, in the order they appear in ``cosim --help``.
COMMAND_MODULES = ("cosim.cli_run", "cosim.cli_scenario", "fmus.cli", "cosim.study.cli")


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="FMI co-simulation for sampled-data robustness studies.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-v: info, -vv: debug, including FMU logs)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = {0: logging.WARNING, 1: logging.INFO}.get(args.verbose, logging.DEBUG)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"cosim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
