"""``cosim trust``: trust scenario and sweep files that load Python code from files.

``cosim trust FILE...`` records each file (and the files it includes) in the per-user
trust store, printing the code-loading entries it trusts; ``cosim trust --list``
shows the store, each file marked unchanged or changed; ``cosim trust --revoke FILE``
removes a file.  See :mod:`cosim.code.trust`.
"""

from __future__ import annotations

import argparse

from cosim.errors import UserError

__all__ = ["register", "cmd_trust", "TRUST_HELP"]

#: Help of ``--trust`` (``cosim run``, ``cosim sweep``).
TRUST_HELP = ("run the Python code the file names from files (a path, or beside it) "
              "without it being trusted, this once (see: cosim trust)")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``trust`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the ``cosim`` parser (see ``cosim/cli/__init__.py``).
    """
    p = subparsers.add_parser(
        "trust", help="trust scenario or sweep files that load Python code from files",
        description="Record scenario or sweep files (and the files they include) as "
                    "trusted: cosim run and cosim sweep refuse a file that loads Python "
                    "code from a file path or from beside it until it is trusted, and "
                    "again after it or that code is edited.")
    p.add_argument("files", nargs="*", metavar="FILE", help="scenario or sweep file (TOML)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--list", action="store_true", help="list the trusted files")
    group.add_argument("--revoke", action="store_true",
                       help="remove the FILEs (and the files they include) from the store")
    p.set_defaults(func=cmd_trust)


def cmd_trust(args: argparse.Namespace) -> int:
    """Trust, list or revoke; return the exit code (0).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``cosim trust`` arguments.

    Returns
    -------
    int
    """
    from cosim.code import trust

    if args.list:
        if args.files:
            raise UserError("cosim trust --list takes no FILE")
        return _list()
    if not args.files:
        raise UserError("cosim trust: give a FILE to trust (or --list, --revoke FILE)")
    for file in args.files:
        if args.revoke:
            for path in trust.revoke(file):
                print(f"revoked {trust.display_path(path)}")
            continue
        recorded = trust.trust(file)
        if not recorded:
            print(f"{file} loads no Python code from files: nothing to trust")
        for f in recorded:
            print(f"trusted {trust.display_path(f.path)}:")
            for e in f.entries:
                print(f"  {e}    runs {', '.join(trust.display_path(s) for s in e.sources)}")
    return 0


def _list() -> int:
    from cosim.code import trust
    from cosim.code.entries import scan

    records = trust.trusted_files()
    print(f"trust store {trust.store_path()}: {len(records)} file(s)")
    for r in records:
        now = scan(r.path)[0]
        reason = trust.untrusted_reason(now, r) if now.sha256 else "missing"
        if reason is None and not now.loads_code:
            reason = "loads no code now"
        state = "unchanged" if reason is None else f"not trusted now: {reason}"
        print(f"{r.path}  trusted {r.trusted_at}  ({state})")
        for e in r.entries:
            print(f"  {e}")
    return 0
