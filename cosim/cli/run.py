"""``cosim run`` and ``cosim info``.

``cosim run SCENARIO.toml [--out DIR] [--set key=value ...] [--variant NAME | --all]``
runs a scenario, writes ``DIR/result.csv``, ``DIR/result.json`` (metadata), the
scenario's plots and ``DIR/report.html`` (one self-contained page: status, figures,
signals, configuration, versions), and prints one summary line per run.  When the
scenario has variants, the base scenario and every variant run (unless ``--base`` or
``--variant``), writing ``DIR/result_<variant>.csv`` too and overlaying the runs in
the plots.  A run of more than a second shows a progress bar on a terminal.

The run is supervised (:mod:`cosim.runtime.supervisor`): it executes in a child process, so
that an FMU crashing it (a signal, ``abort()``, ``exit()`` with any code, a stack
overflow) ends the run, not the command: one line names the component, the call and
the time (``cosim: plant: fmi2DoStep crashed (SIGSEGV) at t = 0.5; 501 rows kept in
out/result.csv``), every row computed before is in the CSV and ``result.json`` says
``crashed``; exit code 1.

Exit codes: 0 ok, 1 the run failed, diverged or crashed (partial results written), 2 user
mistake (bad scenario, bad option; one-line message) or a result file that cannot be
written (disk full), 124 the wall-clock limit (``--timeout``, ``simulation.timeout``)
was reached, 130 / 143 SIGINT (Ctrl-C) / SIGTERM; in the last three cases the partial
result is written with status ``timeout`` / ``interrupted`` (see ``docs/master.md``).

``cosim info FMU_OR_MODEL_NAME`` lists an FMU's variables (causality, type, unit,
start, description).
"""

from __future__ import annotations

import argparse
import functools
import pathlib
import sys

from cosim.cli import call_command
from cosim.cli.trust import TRUST_HELP
from cosim.errors import CosimError, InitializationRejected, UserError

__all__ = ["register", "cmd_run", "run_scenario", "cmd_info"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` and ``info`` sub-commands.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the ``cosim`` parser (see ``cosim/cli/__init__.py``).
    """
    p = subparsers.add_parser("run", help="run a scenario file",
                              description="Run a co-simulation scenario (TOML).")
    p.add_argument("scenario", help="scenario file (TOML), or an SSP system (.ssp, .ssd)")
    p.add_argument("--out", default=None,
                   help="output directory (default: out/<scenario name>)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="dotted override, e.g. simulation.stop=2 "
                   "(value read as TOML, else as a string); repeatable")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--variant", default=None, help="run only this variant")
    group.add_argument("--base", action="store_true",
                       help="run only the base scenario (ignore variants)")
    p.add_argument("--no-plots", action="store_true", help="do not draw the plots")
    p.add_argument("--figure-format", choices=("png", "pdf", "svg"), default=None,
                   help="write the scenario's figures in this format (default: as the "
                   "scenario's [[plots]] file names say, usually PNG)")
    p.add_argument("--no-report", action="store_true", help="do not write report.html")
    p.add_argument("--no-progress", action="store_true", help="do not show the progress bar")
    p.add_argument("--timeout", type=positive_seconds, default=None, metavar="SECONDS",
                   help="wall-clock limit per run (overrides simulation.timeout); the "
                   "partial result is written and the exit code is 124")
    p.add_argument("--trust", action="store_true", help=TRUST_HELP)
    p.set_defaults(func=cmd_run)

    q = subparsers.add_parser("info", help="describe an FMU's variables (or a controller's "
                              "ports)", description="List the variables of an FMU file or "
                              "of a model of fmus/ by name; or the ports and parameters of "
                              "a component class (module:Class, e.g. mypd:PD from mypd.py "
                              "in the current folder).")
    q.add_argument("fmu", help="path of a .fmu file, model name (e.g. TwoMassContact), or "
                               "module:Class")
    q.add_argument("--fmi-version", type=int, choices=(1, 2, 3), default=None,
                   help="FMI version when a model name is given (default 2)")
    q.set_defaults(func=cmd_info)


def cmd_run(args: argparse.Namespace) -> int:
    """Run the scenario in a supervised child process (:func:`run_scenario` there);
    return the exit code (1 when the child crashed).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``cosim run`` arguments.

    Returns
    -------
    int
        As :func:`run_scenario`; 1 after a crash.
    """
    from cosim.runtime import supervisor

    if supervisor.available():
        return supervisor.run_command(functools.partial(call_command, run_scenario), args)
    return run_scenario(args)


def run_scenario(args: argparse.Namespace) -> int:
    """Run the scenario in this process; return the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``cosim run`` arguments.

    Returns
    -------
    int
        0 if every run is ``ok``, 1 if one failed, 124 / 130 / 143 if the wall-clock
        limit, SIGINT or SIGTERM stopped it.
    """
    from cosim.code.trust import entry_point
    from cosim.scenario import parse_assignment

    overrides = dict(parse_assignment(a) for a in args.overrides)
    with entry_point(args.scenario, once=args.trust, user_values=overrides.values()):
        return _run(args, overrides)


def _run(args: argparse.Namespace, overrides: dict) -> int:
    from cosim.results.run_result import partial_result, partial_results
    from cosim.runtime import watchdog
    from cosim.scenario import load_scenario

    if args.timeout is not None:
        overrides["simulation.timeout"] = args.timeout
    scenario = load_scenario(args.scenario, overrides)
    if args.figure_format:
        plots = [{**p, "file": str(pathlib.PurePath(p["file"]).with_suffix(
            f".{args.figure_format}"))} for p in scenario.document.get("plots", [])]
        scenario = load_scenario(args.scenario, {**overrides, "plots": plots})
    out = pathlib.Path(args.out) if args.out else pathlib.Path("out") / pathlib.Path(
        args.scenario).stem
    draw, progress = not args.no_plots, (False if args.no_progress else None)
    single = args.variant if args.variant is not None else (
        "base" if args.base or not scenario.variants else None)
    results, error = {}, None
    try:  # a run stuck in an FMU call past its limit or a signal ends cosim
        with watchdog.exit_on_hang(), watchdog.interruptible():
            if single is None:
                results = scenario.run_all(out, report=not args.no_report, plots=draw,
                                           progress=progress)
            else:
                results = {single: scenario.run(out, variant=args.variant, plots=draw,
                                                progress=progress)}
    except InitializationRejected as exc:  # name the file and the component's table
        reason = exc.log or str(exc)
        raise UserError(f"{args.scenario}: components.{exc.component}: the FMU rejected its "
                        f"parameters or start values ({exc.call} returned {exc.status}): "
                        f"{reason}") from None
    except UserError:
        raise
    except watchdog.RunInterrupted as exc:
        partial = exc.result
        text = partial.message if partial is not None else str(exc)
        if partial is not None:
            text += f"; partial result ({partial.rows} points) written to {out}"
        print(f"cosim: {text}", file=sys.stderr)
        return exc.exit_code
    except CosimError as exc:
        error = exc
        results = partial_results(exc)  # the runs of run_all completed before it
        partial = partial_result(exc)
        if partial is not None and single is not None:
            results[single] = partial
    if single is not None and not args.no_report:
        scenario.write_report(results, out, run=single, error=str(error or ""))
    if error is not None:
        n = sum(r.rows for r in results.values()) + (
            error.result.rows if single is None and error.result is not None else 0)
        print(f"cosim: run failed: {error}", file=sys.stderr)
        print(f"failed: {n} points written to {out}", file=sys.stdout)
        return 1
    worst = 0
    for name, r in results.items():
        label = "" if name == "base" and len(results) == 1 else f"[{name}] "
        print(f"{label}{scenario.title}: {r.summary()} -> {out}")
        if not r.ok:  # "terminated" (an FMU ended the run) is a normal end
            worst = 1
    return worst


def positive_seconds(text: str) -> float:
    """``--timeout`` value: a number of seconds > 0 (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {text!r}")
    return value


def cmd_info(args: argparse.Namespace) -> int:
    """Print the variables of an FMU.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``cosim info`` arguments.

    Returns
    -------
    int
        0.
    """
    from cosim.code.references import is_reference
    from cosim.fmi.fmu_component import describe_fmu
    from cosim.scenario.build import resolve_fmu

    if is_reference(args.fmu) and not pathlib.Path(args.fmu).exists():
        from cosim.code.references import resolve
        from cosim.components.component import Component
        from cosim.components.controller import describe_class

        print(describe_class(resolve(args.fmu, pathlib.Path.cwd(), "info",
                                     base=Component).obj))
        return 0
    path = resolve_fmu(args.fmu, args.fmi_version, "fmu")
    print(describe_fmu(path))
    return 0
