"""``cosim fmus build``, ``cosim fmus new`` and ``cosim fmus list``.

``cosim fmus build [DIR ...] [--out OUT]`` builds model folders (any folder with a
``variables.toml`` and ``model.c`` following the neutral model API of
``fmus/README.md``; default: every plant of ``fmus/``) into ``OUT/fmi2/<Model>.fmu`` and
``OUT/fmi3/<Model>.fmu`` (``--fmi-version 1``: ``OUT/fmi1-cs/<Model>.fmu`` and
``OUT/fmi1-me/<Model>.fmu``, FMI 1.0 Co-Simulation and Model Exchange).  ``cosim fmus new NAME [--dir DIR]`` writes a model folder
``DIR/NAME`` that builds as it is (:mod:`fmus.scaffold`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .build import FMUS_DIR, INTERFACES, build_fmu, build_folder, list_models
from .errors import BuildError, ConfigError

__all__ = ["register"]


def _model_dirs(args: argparse.Namespace) -> list[Path]:
    """The folders to build: the DIR arguments, the --model names, or every plant."""
    dirs = []
    for d in args.dirs:
        p = Path(d)
        if not p.is_dir():
            if d in list_models():  # a plant of fmus/ given by name
                p = FMUS_DIR / d
            else:
                raise ConfigError("no such model folder (a folder with variables.toml and "
                                  f"model.c; or a model of fmus/: {', '.join(list_models())})",
                                  key="DIR", value=d)
        elif not (p / "variables.toml").is_file():
            raise ConfigError("not a model folder: it has no variables.toml (see "
                              "fmus/README.md; cosim fmus new NAME writes one)",
                              key="DIR", value=d)
        dirs.append(p)
    unknown = sorted(set(args.model or ()) - set(list_models()))
    if unknown:
        raise ConfigError(f"unknown model; expected one of {', '.join(list_models())}",
                          key="--model", value=unknown[0])
    dirs += [FMUS_DIR / name for name in args.model or ()]
    return dirs or [FMUS_DIR / name for name in list_models()]


def _build(args: argparse.Namespace) -> int:
    versions = (2, 3) if args.fmi_version is None else (args.fmi_version,)
    dirs = _model_dirs(args)
    try:
        for version in versions:
            for interface in (INTERFACES if version == 1 else (None,)):
                out = Path(args.out) / build_folder(version, interface)
                for model_dir in dirs:
                    print(build_fmu(model_dir, out, version, interface))
    except BuildError as exc:
        # not a user mistake but the machine's (no compiler) or the model's C code
        print(f"cosim: error: {exc}", file=sys.stderr)
        return 1
    return 0


def _new(args: argparse.Namespace) -> int:
    from .scaffold import new_model

    folder = new_model(args.name, args.dir)
    print(f"wrote {folder}/variables.toml, {folder}/model.c, {folder}/readme.md; "
          f"build with: cosim fmus build {folder}")
    return 0


def _list(args: argparse.Namespace) -> int:
    for name in list_models():
        print(name)
    return 0


def register(subparsers) -> None:
    """Add the ``fmus`` command (``build``, ``new``, ``list``) to the ``cosim`` parser.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the ``cosim`` parser (see ``cosim/cli/__init__.py``).
    """
    p = subparsers.add_parser("fmus", help="build plant FMUs from C source",
                              description="Build plant FMUs from C source (the plants of "
                                          "fmus/ or your own model folders).")
    sub = p.add_subparsers(dest="fmus_command", metavar="SUBCOMMAND")
    sub.required = True
    b = sub.add_parser("build", help="build model folders into FMI 2.0 and 3.0 FMUs",
                       description="Build OUT/fmi2/<Model>.fmu and OUT/fmi3/<Model>.fmu "
                                   "from model folders (default: every plant of fmus/); "
                                   "prints the paths written.")
    b.add_argument("dirs", nargs="*", metavar="DIR",
                   help="model folder (variables.toml + model.c), e.g. one written by "
                        "'cosim fmus new'; default: every plant of fmus/")
    b.add_argument("--out", default="fmus-build", metavar="OUT",
                   help="output folder (default: ./fmus-build)")
    b.add_argument("--fmi-version", type=int, choices=(1, 2, 3), default=None,
                   help="build only this FMI version (default: 2 and 3; 1 writes "
                        "OUT/fmi1-cs/ and OUT/fmi1-me/, FMI 1.0 Co-Simulation and Model "
                        "Exchange)")
    b.add_argument("--model", action="append", metavar="NAME",
                   help="build this plant of fmus/ (repeatable)")
    b.set_defaults(func=_build)
    n = sub.add_parser("new", help="write a model folder to start your own plant",
                       description="Write DIR/NAME/ with variables.toml, model.c and "
                                   "readme.md: a mass-spring-damper that builds as it is.")
    n.add_argument("name", metavar="NAME", help="model name, a C identifier (MyPlant)")
    n.add_argument("--dir", default=".", metavar="DIR",
                   help="folder to create NAME/ in (default: the current folder)")
    n.set_defaults(func=_new)
    ls = sub.add_parser("list", help="list the plant models of fmus/")
    ls.set_defaults(func=_list)
