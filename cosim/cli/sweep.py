"""The ``cosim sweep`` sub-command.

``cosim sweep SWEEP.toml [--out DIR] [--workers N] [--scheduler ADDRESS] [--save-runs]``
runs a sample-rate sweep (see ``docs/study.md``): it writes the summary table, the
critical sample periods, the plots and ``report.html`` (one self-contained page) to
``DIR`` (default: ``out/<sweep file stem>`` in the current directory) and prints a
one-line summary.  Rerunning the same
command after an interruption computes only the grid points that are missing from
``DIR/points``.

Exit code 0; 1 when every grid point failed (the summary line gives the most frequent
reasons; when only some failed it says how many and why, with exit code 0); 2 and one
line for a mistake in the sweep file, found before the first point runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from cosim.cli.run import positive_seconds
from cosim.cli.trust import TRUST_HELP

from ..errors import UserError

__all__ = ["register", "CONNECT_TIMEOUT"]

#: Seconds to wait for the dask scheduler given with ``--scheduler``.
CONNECT_TIMEOUT = 10.0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` sub-command to ``subparsers``."""
    p = subparsers.add_parser(
        "sweep",
        help="run a sample-rate sensitivity sweep (table, critical period, plots)",
        description="Run the grid of a sweep file, store each point as it completes, "
                    "then write summary.csv, critical.json/.csv and the plots.",
    )
    p.add_argument("sweep", type=Path, help="sweep file (TOML)")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default: out/<sweep file stem>)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=_positive_int, default=None,
                       help="local worker processes (default: one per core; 1 runs serially)")
    group.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="address of a dask.distributed scheduler (tcp://host:8786)")
    p.add_argument("--save-runs", action="store_true",
                   help="also write each run's full result (DIR/runs/<key>/result.csv)")
    p.add_argument("--no-progress", action="store_true", help="do not show the progress bar")
    p.add_argument("--timeout", type=positive_seconds, default=None, metavar="SECONDS",
                   help="wall-clock limit per point: a point over it is a failed row "
                   "'timeout after X s' (its worker is replaced)")
    p.add_argument("--no-report", action="store_true", help="do not write report.html")
    p.add_argument("--trust", action="store_true", help=TRUST_HELP)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from cosim.code.trust import entry_point

    with entry_point(args.sweep, once=args.trust):
        return _sweep(args)


def _sweep(args: argparse.Namespace) -> int:
    from cosim.runtime import watchdog
    from cosim.study.sweep import load_sweep  # imported here so that `cosim --help` stays fast

    sweep = load_sweep(args.sweep)  # checked against its base scenario (ConfigError: exit 2)
    if args.save_runs:  # the same points: the check made by load_sweep stands
        sweep.config = dataclasses.replace(sweep.config, save_runs=True)
    out = args.out if args.out is not None else Path("out") / args.sweep.stem
    client = None
    if args.scheduler is not None:
        client = _connect(args.scheduler)
    try:
        with watchdog.exit_on_hang():  # serial: a point stuck past --timeout ends the sweep
            result = sweep.run(out, workers=args.workers, client=client,
                               progress=False if args.no_progress else None,
                               timeout=args.timeout)
    except watchdog.RunInterrupted as exc:  # SIGINT / SIGTERM (cosim.cli handles them)
        stored = sum(1 for p in (out / "points").glob("*.json")
                     if not p.name.startswith("."))  # not a write's temporary file
        print(f"cosim: {exc}; {stored} points stored in {out / 'points'}, the same command "
              f"computes the others", file=sys.stderr)
        return exc.exit_code
    finally:
        if client is not None:
            client.close()
    if not args.no_report:
        from cosim.results.report import write_sweep_report

        write_sweep_report(result)
    print(result.summary_line())
    return 1 if result.all_failed else 0  # some failed: the line says how many and why


def _connect(address: str):
    from dask.distributed import Client

    try:
        return Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UserError(f"--scheduler {address}: cannot connect to the dask scheduler "
                        f"({exc})") from None
