"""The SSP commands: ``cosim scenario from-ssp`` and ``cosim export ssp``.

``cosim scenario from-ssp SYSTEM.ssp|SYSTEM.ssd [--out FILE] [--force]`` writes the
equivalent TOML scenario (:mod:`cosim.ssp.to_toml`); ``cosim export ssp SCENARIO
[--out FILE.ssp] [--set key=value ...] [--force] [--trust]`` writes a scenario's FMU
components as an SSP archive (:mod:`cosim.scenario.ssp_export`), printing one line per part
left out.  ``cosim run`` reads ``.ssp`` / ``.ssd`` files itself
(:func:`cosim.load_scenario`).  See ``docs/ssp.md``.
"""

from __future__ import annotations

import argparse
import pathlib

__all__ = ["register", "register_from_ssp", "cmd_from_ssp", "cmd_export_ssp"]

TRUST_HELP = ("load the scenario's Python components even if the file is not trusted "
              "(this once)")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``export`` command (``ssp``) to the ``cosim`` parser.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the ``cosim`` parser (see ``cosim/cli/__init__.py``).
    """
    p = subparsers.add_parser("export", help="write a scenario in another tool's format",
                              description="Write a scenario in another tool's format.")
    sub = p.add_subparsers(dest="export_command", metavar="FORMAT")
    sub.required = True
    e = sub.add_parser("ssp", help="write the scenario's FMUs as an SSP archive",
                       description="Write the scenario's FMU components, their connections, "
                                   "parameters and default experiment as an SSP 1.0 archive "
                                   "(.ssp) that libcosim, ecos, fmpy and OMSimulator read; "
                                   "what it cannot hold (Python components, connection "
                                   "effects) is named one line each.")
    e.add_argument("scenario", help="scenario file (TOML, or .ssp / .ssd)")
    e.add_argument("--out", default=None, metavar="FILE",
                   help="the .ssp file to write (default: <scenario name>.ssp)")
    e.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="dotted override, as for 'cosim run'; repeatable")
    e.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    e.add_argument("--trust", action="store_true", help=TRUST_HELP)
    e.set_defaults(func=cmd_export_ssp)


def register_from_ssp(sub: argparse._SubParsersAction) -> None:
    """Add ``from-ssp`` to the sub-commands of ``cosim scenario``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command registry of ``cosim scenario`` (:mod:`cosim.cli.scenario`).
    """
    f = sub.add_parser("from-ssp", help="write the TOML scenario of an SSP system",
                       description="Write the scenario of an SSP system (.ssp archive or "
                                   ".ssd file) as TOML: it runs to the same numbers, and "
                                   "controllers, effects, plots and sweeps can be added.")
    f.add_argument("system", help="the .ssp or .ssd file")
    f.add_argument("--out", default=None, metavar="FILE",
                   help="scenario file to write (default: <system name>.toml)")
    f.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    f.set_defaults(func=cmd_from_ssp)


def cmd_from_ssp(args: argparse.Namespace) -> int:
    """Write the TOML scenario of an SSP system; return the exit code (0).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``cosim scenario from-ssp`` arguments.

    Returns
    -------
    int
        0.
    """
    from cosim.ssp.to_toml import write_scenario_toml

    out = args.out or f"{pathlib.Path(args.system).stem}.toml"
    path = write_scenario_toml(args.system, out, force=args.force)
    print(f"wrote {path}; run it with: cosim run {path}")
    return 0


def cmd_export_ssp(args: argparse.Namespace) -> int:
    """Export the scenario as an SSP archive; return the exit code (0).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``cosim export ssp`` arguments.

    Returns
    -------
    int
        0 (what was left out is printed, one line each).
    """
    from cosim.code.trust import entry_point
    from cosim.errors import ConfigError
    from cosim.scenario import load_scenario, parse_assignment
    from cosim.scenario.ssp_export import export_ssp

    out = pathlib.Path(args.out or f"{pathlib.Path(args.scenario).stem}.ssp")
    if out.exists() and not args.force:
        raise ConfigError("exists already; use --force to overwrite it", file=str(out))
    overrides = dict(parse_assignment(a) for a in args.overrides)
    with entry_point(args.scenario, once=args.trust, user_values=overrides.values()):
        scenario = load_scenario(args.scenario, overrides)
        result = export_ssp(scenario, out)
    n = len(result.components)
    print(f"wrote {result.path}: {n} FMU component{'s' if n != 1 else ''} "
          f"({', '.join(result.components)})")
    for line in result.left_out:
        print(f"  {line}")
    return 0
