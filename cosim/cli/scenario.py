"""``cosim scenario new``: write a scenario skeleton from an FMU's interface.

``cosim scenario new --fmu PATH [--controller module:Class] [--out FILE] [--force]``
writes ``FILE`` (default: ``<model name>.toml`` in the current folder) with the FMU as
component ``plant``, its default experiment, its parameters and inputs (commented, with
start values and units) and every output recorded; see
:mod:`cosim.scenario.skeleton`.  Prints the file written.
"""

from __future__ import annotations

import argparse
import pathlib

from cosim.cli.ssp import register_from_ssp

__all__ = ["register", "cmd_scenario_new"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``scenario`` command (``new``, ``from-ssp``) to the ``cosim`` parser.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the ``cosim`` parser (see ``cosim/cli/__init__.py``).
    """
    p = subparsers.add_parser("scenario", help="write scenario files",
                              description="Write scenario files.")
    sub = p.add_subparsers(dest="scenario_command", metavar="SUBCOMMAND")
    sub.required = True
    n = sub.add_parser("new", help="write a scenario skeleton from an FMU",
                       description="Write a scenario for any FMU (FMI 2.0 or 3.0): the FMU "
                                   "as component 'plant' with its default experiment, its "
                                   "parameters and inputs (commented, with start values and "
                                   "units), every output recorded. With --controller, the "
                                   "controller is added and connected by port name.")
    n.add_argument("--fmu", required=True, metavar="PATH", help="the FMU file")
    n.add_argument("--controller", default=None, metavar="MODULE:CLASS",
                   help="a component class (e.g. mypd:PD, from mypd.py beside the scenario) "
                        "to add as 'ctrl', its ports connected to plant variables of the "
                        "same name")
    n.add_argument("--out", default=None, metavar="FILE",
                   help="scenario file to write (default: <model name>.toml)")
    n.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    n.set_defaults(func=cmd_scenario_new)
    register_from_ssp(sub)  # cosim scenario from-ssp (cosim.cli.ssp)


def cmd_scenario_new(args: argparse.Namespace) -> int:
    """Write the scenario skeleton; return the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``cosim scenario new`` arguments.

    Returns
    -------
    int
        0.
    """
    from cosim.fmi.fmu_description import load_fmu_info
    from cosim.scenario.skeleton import write_skeleton

    out = args.out
    if out is None:
        out = f"{load_fmu_info(args.fmu).md.modelName}.toml"
    path = write_skeleton(args.fmu, pathlib.Path(out), args.controller, force=args.force)
    print(f"wrote {path}; run it with: cosim run {path}")
    return 0
