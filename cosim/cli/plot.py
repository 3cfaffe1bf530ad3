"""``cosim plot``: re-plot result CSV files or run folders without rerunning.

``cosim plot RESULT [RESULT ...] [--panel SIGNALS ...] [--from T] [--to T] [--out FILE]``

Each ``RESULT`` is a ``result*.csv`` file or a run folder (every ``result*.csv`` in
it: the base run and the variants of ``cosim run``).  The runs are overlaid in the
same panels, labelled by the labels stored in their ``.json`` metadata (``SMC``,
``SMC + H-infinity``; ``--label`` replaces them), with the axis labels and units
stored there too: the figure code is that of ``cosim run``
(:func:`cosim.results.plotting.signal_figure`).

Panels: ``--panel ctrl.q6`` (repeatable; ``--panel "plant.x1,plant.x2"`` puts two
signals in one panel; a signal may be given by its variable name alone, ``q6``,
when that is unambiguous).  Without ``--panel``: the panels of the scenario's first
``[[plots]]`` entry stored in the metadata, else one panel per recorded signal.
``--out`` names the file (``.png`` default, ``.pdf``, ``.svg``); default
``plot.png`` in the run folder (in the current folder for several inputs).
"""

from __future__ import annotations

import argparse
import json
import pathlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

from cosim.errors import ConfigError, UserError

if TYPE_CHECKING:
    import numpy as np

    from cosim.results.run_result import RunResult

__all__ = ["register", "cmd_plot", "load_runs", "resolve_signal", "LoadedRun",
           "typed_columns"]


@dataclass(frozen=True)
class LoadedRun:
    """One result read back: its CSV, its label and the result."""

    csv: pathlib.Path
    label: str
    result: RunResult


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plot`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the ``cosim`` parser.
    """
    p = subparsers.add_parser("plot", help="re-plot result CSV files or run folders",
                              description="Plot recorded signals of one or several runs "
                              "(result CSV files or run folders) without rerunning.")
    p.add_argument("results", nargs="+", help="result CSV files or run folders")
    p.add_argument("--panel", action="append", default=[], metavar="SIGNALS",
                   help="one panel: a signal or comma-separated signals (repeatable)")
    p.add_argument("--from", dest="t_from", type=float, default=None, metavar="T",
                   help="start of the time window [s]")
    p.add_argument("--to", dest="t_to", type=float, default=None, metavar="T",
                   help="end of the time window [s]")
    p.add_argument("--label", action="append", default=[],
                   help="legend label of each run, in order (repeatable)")
    p.add_argument("--title", default=None, help="figure title")
    p.add_argument("--out", default=None,
                   help="output file: .png (default), .pdf or .svg")
    p.set_defaults(func=cmd_plot)


def _csv_files(arg: str) -> list[pathlib.Path]:
    path = pathlib.Path(arg)
    if path.is_dir():
        files = sorted(path.glob("result*.csv"), key=lambda p: (p.stem != "result", p.stem))
        if not files:
            raise UserError(f"{path}: no result*.csv in this folder (is it a run folder of "
                            f"'cosim run'?)")
        return files
    if not path.is_file():
        raise UserError(f"{path}: no such result file or folder")
    if path.suffix.lower() != ".csv":
        raise UserError(f"{path}: expected a result .csv file or a run folder")
    return [path]


#: numpy type of a column read back, by the FMI type of ``metadata["signal_types"]``
_COLUMN_DTYPES = {"Boolean": "?", "Float32": "<f8"}


def typed_columns(data: np.ndarray, signal_types: dict) -> np.ndarray:
    """The columns of a result read back with :func:`fmpy.util.read_csv` (every column
    float64) in their FMI types: integer types and Enumeration as ``int64``, Boolean
    as ``bool``, the others float64.

    Parameters
    ----------
    data : numpy.ndarray
        Structured array as read.
    signal_types : dict
        ``metadata["signal_types"]`` of the run (column -> FMI type name).

    Returns
    -------
    numpy.ndarray
        ``data`` itself when no column is typed, else a typed copy.
    """
    names = data.dtype.names or ()
    import numpy as np

    kinds = {n: _COLUMN_DTYPES.get(signal_types[n], "<i8") for n in names
             if n in signal_types and data.dtype[n] != object}  # texts: read as text
    if not kinds or any(data.dtype[n].shape for n in kinds):
        return data
    out = np.empty(len(data), dtype=[(n, kinds.get(n, data.dtype[n])) for n in names])
    for n in names:
        out[n] = data[n]
    return out


def load_runs(paths: list[str], labels: list[str] | None = None) -> list[LoadedRun]:
    """Read result CSV files (and their JSON metadata) from files or run folders.

    Parameters
    ----------
    paths : list of str
        CSV files or run folders.
    labels : list of str, optional
        Legend labels replacing the stored ones, in order.

    Returns
    -------
    list of LoadedRun

    Raises
    ------
    UserError
        A path that is neither, an unreadable CSV, or more labels than runs.
    """
    from cosim.results.run_result import RunResult, read_csv
    from cosim.results.whole_rows import repair_run

    runs = []
    for arg in paths:
        for csv in _csv_files(arg):
            repair_run(csv.parent, csv.stem)  # left by a killed run: whole rows, "killed"
            meta_path = csv.with_suffix(".json")
            meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
            try:  # String / Binary columns (signal_types) are read as text
                data = read_csv(str(csv), meta.get("signal_types"))
            except Exception as exc:  # noqa: BLE001 - any parse failure is the user's file
                raise UserError(f"{csv}: not a result CSV ({exc})") from None
            if data.dtype.names is None or "time" not in data.dtype.names:
                raise UserError(f"{csv}: not a result CSV (no 'time' column)")
            data = typed_columns(data, meta.get("signal_types", {}))
            default = "base" if csv.stem == "result" else csv.stem.removeprefix("result_")
            label = meta.get("label") or default
            runs.append(LoadedRun(csv, label, RunResult(data, meta, meta.get("status", "ok"))))
    labels = labels or []
    if len(labels) > len(runs):
        raise UserError(f"--label given {len(labels)} times for {len(runs)} runs")
    return [LoadedRun(r.csv, labels[i] if i < len(labels) else r.label, r.result)
            for i, r in enumerate(runs)]


def resolve_signal(name: str, columns: set[str]) -> str:
    """The column meant by ``name``: itself, or the one column ending in ``.name``.

    Parameters
    ----------
    name : str
        ``"ctrl.q6"`` or ``"q6"``.
    columns : set of str
        The recorded columns.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        No such column, or ``name`` matches several (naming them).
    """
    if name in columns:
        return name
    matches = sorted(c for c in columns if c.endswith("." + name))
    if len(matches) == 1:
        return matches[0]
    if matches:
        raise ConfigError(f"ambiguous signal; give one of {', '.join(matches)}",
                          key="--panel", value=name)
    raise ConfigError(f"no such recorded signal; columns: {', '.join(sorted(columns))}",
                      key="--panel", value=name)


def _panels(args, runs: list[LoadedRun]) -> list[list[str]]:
    columns = set().union(*(set(r.result.names) for r in runs)) - {"time"}
    if args.panel:
        return [[resolve_signal(s.strip(), columns) for s in p.split(",") if s.strip()]
                for p in args.panel]
    stored = runs[0].result.metadata.get("config", {}).get("plots") or []
    if stored:
        return [list(p) for p in stored[0]["panels"]]
    names = [c for c in runs[0].result.names if c != "time"]
    return [[c] for c in names]


def _labelled(runs: list[LoadedRun]) -> dict:
    out: dict = {}
    for r in runs:
        label = r.label
        if label in out:
            label = f"{label} ({r.csv.parent.name}/{r.csv.name})"
        out[label] = r.result
    return out


def _title(runs: list[LoadedRun], stored: dict) -> str:
    """The first run's plot title, or, when the runs come from scenarios of different
    titles, each of those titles on its own line."""
    titles = list(dict.fromkeys(r.result.metadata.get("title", "") for r in runs))
    if len([t for t in titles if t]) > 1:
        return "\n".join(t for t in titles if t)
    return stored.get("title") or runs[0].result.metadata.get("title", "")


def cmd_plot(args: argparse.Namespace) -> int:
    """Draw the figure; return the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``cosim plot`` arguments.

    Returns
    -------
    int
        0.
    """
    from cosim.results.plotting import FIGURE_FORMATS, plot_signals, result_signal_info

    runs = load_runs(args.results, args.label)
    panels = _panels(args, runs)
    if args.out:
        out = pathlib.Path(args.out)
    else:
        first = pathlib.Path(args.results[0])
        folder = first if first.is_dir() and len(args.results) == 1 else pathlib.Path(".")
        out = folder / "plot.png"
    if out.suffix.lower() not in FIGURE_FORMATS:
        raise ConfigError(f"expected a file name ending in {', '.join(FIGURE_FORMATS)}",
                          key="--out", value=str(out))
    window = None
    if args.t_from is not None or args.t_to is not None:
        if args.t_from is not None and args.t_to is not None and args.t_to <= args.t_from:
            raise ConfigError(f"the end of the time window must be after its start "
                              f"({args.t_from:g})", key="--to", value=args.t_to)
        window = (args.t_from, args.t_to)
    meta = runs[0].result.metadata
    stored = (meta.get("config", {}).get("plots") or [{}])[0] if not args.panel else {}
    title = args.title if args.title is not None else _title(runs, stored)
    results = _labelled(runs)
    info = result_signal_info(results, stored.get("signal_info"))
    plot_signals(results, panels, out, title=title, window=window, info=info,
                 styles=stored.get("style"), runs=stored.get("runs", "overlay"))
    print(f"wrote {out} ({len(runs)} run{'s' if len(runs) > 1 else ''}, "
          f"{len(panels)} panel{'s' if len(panels) > 1 else ''})")
    return 0
