"""Figures of run results (matplotlib): PNG by default, PDF or SVG.

One figure per :class:`~cosim.scenario.PlotSpec`, one panel per list of signals,
panels stacked with a shared time axis; several runs (variants) are overlaid in the
same panels.  Axis labels come from each signal's :class:`~cosim.signals.SignalInfo`
(``q6 [m]``), legends name the runs by their labels (``SMC``, ``SMC + H-infinity``).
Every line of a panel has its own colour; each run has its own line style (when one
run is drawn, each line has), so that figures stay readable in grey.  ``cosim run``, ``cosim plot`` and the gallery all use
:func:`signal_figure`; sweeps use the same :data:`STYLE`.

Figures are :class:`matplotlib.figure.Figure` objects made without pyplot: importing
cosim or drawing its figures changes no global state (no backend switch, no figure
registered with pyplot, nothing to close), so a notebook's own pyplot figures still show
inline, cosim's display inline too (``_repr_png_``), and the command line runs without a
display.
"""

from __future__ import annotations

import logging

import pathlib
from collections.abc import Mapping, Sequence

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .errors import ConfigError
from .results import RunResult, _inline_figure_class
from .signals import SignalInfo, info_from_dict, merge_info

__all__ = ["STYLE", "LINE_STYLES", "FIGURE_FORMATS", "figure_style", "new_figure",
           "line_colours", "signal_figure", "save_figure", "plot_signals", "plot_scenario",
           "result_signal_info"]

#: Paper-size figure style (6.5 in wide, 9 pt text) shared by runs and sweeps.
STYLE = {
    "font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9, "legend.fontsize": 8,
    "xtick.labelsize": 8, "ytick.labelsize": 8, "figure.titlesize": 10,
    "lines.linewidth": 1.3, "axes.grid": True, "grid.alpha": 0.3,
    "legend.framealpha": 0.85, "savefig.dpi": 200, "savefig.bbox": "tight",
    "axes.formatter.useoffset": False, "axes.formatter.limits": (-4, 5),
}

#: Line styles: run j of several has style j in every panel (and line k of a panel
#: colour k); the lines of a single run have colour k and style k.
LINE_STYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)), (0, (1, 1)))

#: File formats a figure may be written in (by the file's suffix).
FIGURE_FORMATS = (".png", ".pdf", ".svg")

WIDTH_IN = 6.5


def figure_style():
    """Context manager applying :data:`STYLE` (``with figure_style(): ...``)."""
    return matplotlib.rc_context(STYLE)


def new_figure(width_in: float, height_in: float) -> Figure:
    """An empty figure of cosim's style, made without pyplot (call within
    :func:`figure_style`) on its own Agg canvas: it displays inline in Jupyter, draws
    and saves with no display, changes no global backend and needs no closing.

    Parameters
    ----------
    width_in, height_in : float
        Size in inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _inline_figure_class()(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    return fig


def line_colours() -> list[str]:
    """The colours cycled by the current style, in order.

    Returns
    -------
    list of str
    """
    return matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]


def result_signal_info(results: Mapping[str, RunResult],
                       overrides: Mapping[str, Mapping] | None = None) -> dict[str, SignalInfo]:
    """The :class:`SignalInfo` of every column of ``results``.

    Parameters
    ----------
    results : mapping of str to RunResult
        Runs; their ``metadata["signals"]`` (written by scenarios) gives the
        information, the first run that has a column wins.
    overrides : mapping, optional
        Column -> dict of ``quantity``/``symbol``/``unit`` replacing what was declared
        (a plot table's ``signal_info``).

    Returns
    -------
    dict of str to SignalInfo
    """
    out: dict[str, SignalInfo] = {}
    for r in results.values():
        declared = r.metadata.get("signals", {}) if isinstance(r.metadata, Mapping) else {}
        for col in r.data.dtype.names:
            if col == "time" or col in out:
                continue
            default = col.partition(".")[2] or col
            out[col] = info_from_dict(declared.get(col, {}), default)
    for col, given in (overrides or {}).items():
        out[col] = merge_info(out.get(col, SignalInfo(symbol=col.partition(".")[2] or col)),
                              given)
    return out


def _panel_label(infos: Sequence[SignalInfo]) -> str:
    units = {i.unit for i in infos}
    if len(infos) == 1:
        return infos[0].label()
    if len(units) == 1:
        unit = units.pop()
        names = ", ".join(i.symbol for i in infos)
        return f"{names} [{unit}]" if unit else names
    return ", ".join(i.label() for i in infos)


def _window_mask(time, window):
    if window is None:
        return slice(None)
    lo, hi = window
    mask = time >= (-float("inf") if lo is None else lo)
    if hi is not None:
        mask &= time <= hi
    return mask


def signal_figure(results: Mapping[str, RunResult], panels: Sequence[Sequence[str]], *,
                  title: str = "", info: Mapping[str, SignalInfo] | None = None,
                  window: tuple[float | None, float | None] | None = None) -> Figure:
    """The figure of ``panels`` of signals of one or several runs (not saved).

    Parameters
    ----------
    results : mapping of str to RunResult
        Runs to overlay, by legend label.
    panels : sequence of sequence of str
        Column names per panel.
    title : str
        Figure title.
    info : mapping of str to SignalInfo, optional
        Labels of the columns (default: :func:`result_signal_info` of ``results``).
    window : (t_start, t_end), optional
        Time window shown (``None`` for an open end).

    Returns
    -------
    matplotlib.figure.Figure
        Not registered with pyplot (nothing to close); save it with :func:`save_figure`.

    Raises
    ------
    ConfigError
        A signal that no run recorded.
    """
    info = dict(info) if info is not None else result_signal_info(results)
    multi = len(results) > 1
    panels = _numeric_panels(results, panels)
    with figure_style():
        fig = new_figure(WIDTH_IN, 1.0 + 1.55 * len(panels))
        axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)
        for k, (ax, signals) in enumerate(zip(axes[:, 0], panels)):
            _draw_panel(ax, results, signals, info, window, multi)
            if len(signals) > 1 or (multi and k == 0):
                ax.legend(loc="best")  # runs: the same in every panel, shown once
        axes[-1, 0].set_xlabel("time t [s]")
        if window is not None:
            axes[-1, 0].set_xlim(*window)
        if title:
            fig.suptitle(title)
        fig.align_ylabels(axes[:, 0])
        fig.tight_layout()
    return fig


def _numeric_panels(results: Mapping[str, RunResult],
                    panels: Sequence[Sequence[str]]) -> list[list[str]]:
    """The panels without String / Binary signals (text: not plotted, a note in the
    log); a panel of texts only is left out, and if nothing is left one panel of
    ``time`` is drawn."""
    def is_text(sig: str) -> bool:
        return any(sig in r.data.dtype.names and r.data.dtype[sig] == object
                   for r in results.values())

    texts = sorted({sig for p in panels for sig in p if is_text(sig)})
    if not texts:
        return [list(p) for p in panels]
    logging.getLogger("cosim.plotting").info(
        "not plotted: %s (String / Binary signals: their values are in the CSV)",
        ", ".join(texts))
    kept = [[sig for sig in p if sig not in texts] for p in panels]
    return [p for p in kept if p] or [["time"]]


def _draw_panel(ax, results, signals, info, window, multi) -> None:
    infos = []
    colours = line_colours()
    k = 0
    for sig in signals:
        if not any(sig in r.data.dtype.names for r in results.values()):
            raise ConfigError("signal not recorded; add it to recording.signals",
                              key="plots", value=sig)
        sinfo = info.get(sig, SignalInfo(symbol=sig.partition(".")[2] or sig))
        infos.append(sinfo)
        for j, (label, r) in enumerate(results.items()):
            if sig not in r.data.dtype.names:
                continue
            m = _window_mask(r.data["time"], window)
            if len(signals) == 1:
                name = label if multi else sinfo.symbol
            else:
                name = f"{sinfo.symbol}, {label}" if multi else sinfo.symbol
            # integer and boolean signals (metadata["signal_types"]) are piecewise
            # constant: drawn as steps held from each point to the next
            types = r.metadata.get("signal_types", {}) if isinstance(r.metadata, Mapping) \
                else {}
            ax.plot(r.data["time"][m], r.data[sig][m], label=name,
                    color=colours[k % len(colours)],
                    ls=LINE_STYLES[(j if multi else k) % len(LINE_STYLES)],
                    drawstyle="steps-post" if sig in types else "default")
            k += 1
    ax.set_ylabel(_panel_label(infos))


def save_figure(fig: Figure, path: str | pathlib.Path) -> pathlib.Path:
    """Write ``fig`` to ``path`` (format from the suffix: PNG, PDF or SVG) in cosim's style.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or pathlib.Path
        Output file.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_symlink():  # replaced, not followed: its target is left as it was
        path.unlink()
    with figure_style():
        fig.savefig(path)
    return path


def plot_signals(results: Mapping[str, RunResult], panels: Sequence[Sequence[str]],
                 path: str | pathlib.Path, *, title: str = "",
                 info: Mapping[str, SignalInfo] | None = None,
                 window: tuple[float | None, float | None] | None = None) -> pathlib.Path:
    """Draw ``panels`` of signals of one or several runs into ``path``.

    Parameters
    ----------
    results : mapping of str to RunResult
        Runs to overlay, by label.
    panels : sequence of sequence of str
        Column names per panel.
    path : path
        Output file; the format follows the suffix.
    title : str
        Figure title.
    info : mapping of str to SignalInfo, optional
        Labels of the columns (default: from the runs' metadata).
    window : (t_start, t_end), optional
        Time window shown.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ConfigError
        A signal that no run recorded.
    """
    fig = signal_figure(results, panels, title=title, info=info, window=window)
    return save_figure(fig, path)


def plot_scenario(plots, results: Mapping[str, RunResult], out_dir: str | pathlib.Path, *,
                  title: str = "", suffix: str = "", title_suffix: str = "") \
        -> list[pathlib.Path]:
    """Draw every :class:`~cosim.scenario.PlotSpec` of a scenario into ``out_dir``.

    Parameters
    ----------
    plots : sequence of cosim.scenario.PlotSpec
        The scenario's ``[[plots]]``.
    results : mapping of str to RunResult
        The runs overlaid in every plot, by legend label.
    out_dir : str or pathlib.Path
        Folder of the image files.
    title : str, optional
        Title of plots that give none.
    suffix : str, optional
        Inserted before each file's extension.
    title_suffix : str, optional
        Appended to every title (says which run a single-run figure shows).

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of ``plots``.
    """
    written = []
    for spec in plots:
        p = pathlib.Path(spec.file)
        name = p.stem + suffix + p.suffix
        info = result_signal_info(results, getattr(spec, "signal_info", None))
        written.append(plot_signals(results, spec.panels, pathlib.Path(out_dir) / name,
                                    title=(spec.title or title) + title_suffix, info=info))
    return written
