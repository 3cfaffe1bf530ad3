"""Figures of run results (matplotlib): PNG by default, PDF or SVG.

One figure per :class:`~cosim.scenario.PlotSpec`, one panel per list of signals,
panels stacked with a shared time axis; several runs (variants) are overlaid in the
same panels.  Axis labels come from each signal's :class:`~cosim.components.signals.SignalInfo`
(``q6 [m]``), legends name the runs by their labels (``SMC``, ``SMC + H-infinity``).
Every line of a panel has its own colour; each run has its own line style (when one
run is drawn, each line has), so that figures stay readable in grey.  ``cosim run``, ``cosim plot`` and the gallery all use
:func:`signal_figure`; sweeps use the same :data:`STYLE`.

How each signal is drawn (:data:`DRAW_STYLES`, a plot table's ``style``): a signal that
chatters (:func:`chatters`: its increments change sign at many samples and are not
negligible against its range) is drawn as a faint thin band of its samples behind a line of
its moving mean (:mod:`cosim.results.chatter`), so that the band of one run does not hide
another run's trace; ``reference`` signals (set points, disturbances) are dark dashed
lines on top.  A trace that is the same in every run (a disturbance source, a
reference) is drawn once.  ``runs = "separate"`` draws one column of panels per run
(one law per panel) instead of overlaying them.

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
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cosim.components.signals import SignalInfo, info_from_dict, merge_info
from cosim.errors import ConfigError
from cosim.results.run_result import RunResult, _inline_figure_class

from .chatter import DRAW_STYLES, RUN_LAYOUTS, chatters, mean_window, moving_envelope, moving_mean

__all__ = ["STYLE", "LINE_STYLES", "FIGURE_FORMATS", "DRAW_STYLES", "RUN_LAYOUTS",
           "figure_style", "new_figure", "line_colours", "signal_figure", "save_figure",
           "plot_signals", "plot_scenario", "result_signal_info", "chatters"]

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

#: Dash patterns of the references of a panel (dark grey, drawn over the runs).
REFERENCE_STYLES = ("--", ":", "-.")
REFERENCE_ZORDER = 4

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
        for col in r.data.dtype.names or ():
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
                  window: tuple[float | None, float | None] | None = None,
                  styles: Mapping[str, str] | None = None,
                  runs: str = "overlay") -> Figure:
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
    styles : mapping of str to str, optional
        Column -> one of :data:`DRAW_STYLES` (default ``"auto"``: a chattering signal
        as a faint band of its samples under its moving mean, others as lines).
    runs : {"overlay", "separate"}
        ``separate``: one column of panels per run, titled with its label.

    Returns
    -------
    matplotlib.figure.Figure
        Not registered with pyplot (nothing to close); save it with :func:`save_figure`.

    Raises
    ------
    ConfigError
        A signal that no run recorded, an unknown style or layout.
    """
    info = dict(info) if info is not None else result_signal_info(results)
    styles = dict(styles or {})
    _check_options(styles, runs)
    panels = _numeric_panels(results, panels)
    columns = ([{label: r} for label, r in results.items()]
               if runs == "separate" and len(results) > 1 else [dict(results)])
    multi = len(columns[0]) > 1
    notes: dict[str, None] = {}
    with figure_style():
        fig = new_figure(WIDTH_IN, 1.0 + 1.55 * len(panels))
        axes = fig.subplots(len(panels), len(columns), sharex=True, sharey="row",
                            squeeze=False)
        for c, shown in enumerate(columns):
            for k, (ax, signals) in enumerate(zip(axes[:, c], panels, strict=True)):
                notes.update(dict.fromkeys(_draw_panel(ax, shown, signals, info, window,
                                                       multi, styles)))
                if c == 0:
                    ax.set_ylabel(_panel_label([_info(info, s) for s in signals]))
                if c == 0 and _legend_wanted(ax, signals, multi, k):
                    ax.legend(loc="best")  # runs: the same in every panel, shown once
            if len(columns) > 1:
                axes[0, c].set_title(next(iter(shown)))
            axes[-1, c].set_xlabel("time t [s]")
        if window is not None:
            axes[-1, 0].set_xlim(*window)
        if title:
            fig.suptitle(title)
        fig.align_ylabels(axes[:, 0])
        if notes:  # what the faint bands and their lines are, under the time axis
            fig.text(0.01, 0.005, "; ".join(notes), fontsize=7, color="0.3", va="bottom",
                     wrap=True)
            fig.tight_layout(rect=(0, 0.25 / fig.get_figheight(), 1, 1))
        else:
            fig.tight_layout()
    return fig


def _check_options(styles: Mapping[str, str], runs: str) -> None:
    for sig, style in styles.items():
        if style not in DRAW_STYLES:
            raise ConfigError(f"expected one of {', '.join(DRAW_STYLES)}",
                              key=f"style.{sig}", value=style)
    if runs not in RUN_LAYOUTS:
        raise ConfigError(f"expected one of {', '.join(RUN_LAYOUTS)}", key="runs", value=runs)


def _legend_wanted(ax, signals, multi: bool, k: int) -> bool:
    labelled = [h for h in ax.get_legend_handles_labels()[1]]
    return len(labelled) > 1 and (len(signals) > 1 or (multi and k == 0))


def _info(info: Mapping[str, SignalInfo], sig: str) -> SignalInfo:
    return info.get(sig, SignalInfo(symbol=sig.partition(".")[2] or sig))


def _numeric_panels(results: Mapping[str, RunResult],
                    panels: Sequence[Sequence[str]]) -> list[list[str]]:
    """The panels without String / Binary signals (text: not plotted, a note in the
    log); a panel of texts only is left out, and if nothing is left one panel of
    ``time`` is drawn."""
    def is_text(sig: str) -> bool:
        return any(sig in (r.data.dtype.names or ()) and r.data.dtype[sig] == object
                   for r in results.values())

    texts = sorted({sig for p in panels for sig in p if is_text(sig)})
    if not texts:
        return [list(p) for p in panels]
    logging.getLogger("cosim.results.plotting").info(
        "not plotted: %s (String / Binary signals: their values are in the CSV)",
        ", ".join(texts))
    kept = [[sig for sig in p if sig not in texts] for p in panels]
    return [p for p in kept if p] or [["time"]]


def _draw_panel(ax, results, signals, info, window, multi, styles) -> list[str]:
    """Draw ``signals`` of ``results`` into ``ax``; return the notes on smoothed traces."""
    colours = line_colours()
    notes = []
    k = 0
    for sig in signals:
        if not any(sig in r.data.dtype.names for r in results.values()):
            raise ConfigError("signal not recorded; add it to recording.signals",
                              key="plots", value=sig)
        sinfo = _info(info, sig)
        drawn = [(j, label, r) for j, (label, r) in enumerate(results.items())
                 if sig in r.data.dtype.names]
        once = multi and len(drawn) > 1 and _same_trace([r for _, _, r in drawn], sig)
        for j, label, r in drawn[:1] if once else drawn:
            m = _window_mask(r.data["time"], window)
            by_run = multi and not once
            if len(signals) == 1:
                name = label if by_run else sinfo.symbol
            else:
                name = f"{sinfo.symbol}, {label}" if by_run else sinfo.symbol
            # integer and boolean signals (metadata["signal_types"]) are piecewise
            # constant: drawn as steps held from each point to the next
            types = r.metadata.get("signal_types", {}) if isinstance(r.metadata, Mapping) \
                else {}
            look = {"color": colours[k % len(colours)],
                    "ls": LINE_STYLES[(j if by_run else k) % len(LINE_STYLES)],
                    "drawstyle": "steps-post" if sig in types else "default"}
            style = styles.get(sig, "auto")
            note = _draw_trace(ax, r.data["time"][m], r.data[sig][m], style, name, look,
                               sinfo.symbol)
            if note:
                notes.append(note)
            k += style != "reference"  # references have their own colour and dashes
    return notes


def _same_trace(runs: Sequence[RunResult], sig: str) -> bool:
    """Whether every run recorded the same samples of ``sig`` at the same times."""
    first = runs[0].data
    return all(len(r.data) == len(first)
               and np.array_equal(r.data["time"], first["time"])
               and np.array_equal(r.data[sig], first[sig], equal_nan=True) for r in runs[1:])


def _draw_trace(ax, t, y, style: str, name: str, look: dict, symbol: str) -> str:
    """One signal of one run in ``style``; the note saying what a smoothed trace shows."""
    if style == "auto":
        style = "band" if chatters(y) else "line"
    if style == "line" or len(y) < 3:
        ax.plot(t, y, label=name, zorder=2, **look)
        return ""
    if style == "reference":
        n = sum(ln.get_zorder() == REFERENCE_ZORDER for ln in ax.lines)
        ax.plot(t, y, label=name, color=("0.1", "0.45")[n % 2],
                ls=REFERENCE_STYLES[n % len(REFERENCE_STYLES)], lw=1.0,
                zorder=REFERENCE_ZORDER, drawstyle=look["drawstyle"])
        return ""
    size = mean_window(len(y))
    if style == "envelope":
        lo, hi = moving_envelope(y, size)
        ax.fill_between(t, lo, hi, color=look["color"], alpha=0.25, lw=0, zorder=1,
                        label=f"_{name} (moving range)")
        what = "band = moving min..max"
    else:
        ax.plot(t, y, color=look["color"], lw=0.4, alpha=0.3, zorder=1,
                drawstyle=look["drawstyle"], label=f"_{name} (samples)")
        what = "faint = samples"
    ax.plot(t, moving_mean(y, size), label=name, lw=1.5, zorder=3, color=look["color"],
            ls=look["ls"])
    span = float(t[-1] - t[0]) * (size - 1) / max(len(t) - 1, 1)
    return f"{symbol}: {what}, line = moving mean over {span:.2g} s"


def save_figure(fig: Figure, path: str | pathlib.Path, *, trim: bool = True) -> pathlib.Path:
    """Write ``fig`` to ``path`` (format from the suffix: PNG, PDF or SVG) in cosim's style.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or pathlib.Path
        Output file.
    trim : bool
        Crop the image to what is drawn (matplotlib's "tight" bounding box, one more
        layout pass); ``False`` for a figure already laid out to fill its canvas (as
        :func:`signal_figure` lays out its figures), saved at its own size.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_symlink():  # replaced, not followed: its target is left as it was
        path.unlink()
    with figure_style(), matplotlib.rc_context({"savefig.bbox": "tight" if trim else None}):
        fig.savefig(path)
    return path


def plot_signals(results: Mapping[str, RunResult], panels: Sequence[Sequence[str]],
                 path: str | pathlib.Path, *, title: str = "",
                 info: Mapping[str, SignalInfo] | None = None,
                 window: tuple[float | None, float | None] | None = None,
                 styles: Mapping[str, str] | None = None,
                 runs: str = "overlay") -> pathlib.Path:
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
    styles : mapping of str to str, optional
        Column -> one of :data:`DRAW_STYLES` (see :func:`signal_figure`).
    runs : {"overlay", "separate"}
        Runs in the same panels, or one column of panels per run.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    ConfigError
        A signal that no run recorded, an unknown style or layout.
    """
    fig = signal_figure(results, panels, title=title, info=info, window=window,
                        styles=styles, runs=runs)
    return save_figure(fig, path, trim=False)  # laid out by signal_figure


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
                                    title=(spec.title or title) + title_suffix, info=info,
                                    styles=getattr(spec, "style", None),
                                    runs=getattr(spec, "runs", "overlay")))
    return written
