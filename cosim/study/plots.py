"""Plots of a metric against a swept value (log axes, one line per variant).

A line is a variant together with the values of the other axes; each line has its own
colour, marker and line style, open markers of decreasing size so that coinciding
points stay visible.  Points with no value (a failed or diverged run) leave a gap and
are marked with ``x`` along the top edge.  With replicates (``[replicates]``) each
line's confidence interval of the mean is a band of its colour.  When the plotted axis is a criterion's axis,
each line's critical value (when bracketed) is a vertical dashed line of the line's
colour, annotated with its value, one dash pattern per criterion (the criteria on the
plotted metric, else the first criterion); the thresholds of the criteria on the
plotted metric are solid grey horizontal lines (one grey per criterion) annotated with
their value.  The legend
lists only what is drawn.  Both axes use one tick format each (:class:`LogTickFormatter`).
The title is the plot's ``title``, else the sweep's ``description`` (else the base
scenario's title, else the sweep's name).  A plot with no value at all says so in its middle.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

from matplotlib.artist import Artist
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import Formatter, LogLocator, NullFormatter
from matplotlib.transforms import blended_transform_factory

from cosim.results.plotting import (
    LINE_STYLES,
    WIDTH_IN,
    figure_style,
    line_colours,
    new_figure,
    save_figure,
)

from .config import PlotSpec
from .labels import base_signal_info, base_title, metric_axis_label

__all__ = ["plot_metric", "metric_figure", "MARKERS", "LogTickFormatter", "tick_text",
           "value_text",
           "CRITICAL_STYLES", "THRESHOLD_STYLE", "THRESHOLD_GREYS"]

#: Markers cycled with colours and line styles: line k has colour k, marker k, style k.
MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")
#: Dash patterns of the critical-value lines, one per criterion marked.
CRITICAL_STYLES = ("--", (0, (1, 1.5)), "-.", (0, (6, 2, 1, 2, 1, 2)))
#: Threshold lines: solid (never a dash pattern of the critical lines), one grey per
#: criterion (:data:`THRESHOLD_GREYS`).
THRESHOLD_STYLE = {"ls": "-", "lw": 0.9, "alpha": 0.8}
THRESHOLD_GREYS = ("0.3", "0.6", "0.45", "0.75")


def tick_text(value: float, scientific: bool) -> str:
    """A tick's text: plain (``0.002``) or scientific (``2e-3``, ``1.5e-4``).

    Parameters
    ----------
    value : float
    scientific : bool

    Returns
    -------
    str
    """
    if not scientific or value == 0 or not math.isfinite(value):
        return f"{value:g}"
    exponent = math.floor(math.log10(abs(value)))
    mantissa = float(f"{value / 10 ** exponent:.3g}")
    if abs(mantissa) >= 10:
        mantissa, exponent = mantissa / 10, exponent + 1
    return f"{mantissa:g}e{exponent}"


def value_text(value: float) -> str:
    """A value annotated in a plot, to 3 digits (``0.667``, ``3.1e-5``).

    Parameters
    ----------
    value : float

    Returns
    -------
    str
    """
    scientific = not 1e-3 <= abs(value) < 1e4
    return tick_text(value, True) if scientific else f"{value:.3g}"


class LogTickFormatter(Formatter):
    """Ticks of a log axis in one format: plain numbers when the values plotted,
    ``lo..hi``, lie in ``[0.001, 10000)``, else all in scientific notation (``5e-5``,
    ``1e-4``), never ``0.0001`` beside ``5e-05``; major and minor ticks alike.

    Parameters
    ----------
    lo, hi : float
        The range of the values plotted along the axis.
    """

    def __init__(self, lo: float, hi: float) -> None:
        self.scientific = not (lo >= 1e-3 and hi < 1e4)

    def __call__(self, x, pos=None) -> str:
        return tick_text(x, self.scientific)


def format_log_axis(axis, lo: float, hi: float) -> None:
    """One tick format on a log axis spanning ``lo..hi`` (:class:`LogTickFormatter`):
    labelled minor ticks at 2 and 5 only when it spans under one decade (fewer, wider
    labels would crowd)."""
    axis.set_major_formatter(LogTickFormatter(lo, hi))
    if lo > 0 and hi / lo < 10:
        axis.set_minor_locator(LogLocator(base=10, subs=(2.0, 5.0)))
        axis.set_minor_formatter(LogTickFormatter(lo, hi))
    else:
        axis.set_minor_formatter(NullFormatter())


def _lines(result, spec: PlotSpec, others: list[str]) -> dict[tuple, list[dict]]:
    fixed = dict(spec.where)
    lines: dict[tuple, list[dict]] = {}
    for row in result.rows:
        if any(row[k] != v for k, v in fixed.items()):
            continue
        if spec.variants is not None and row["variant"] not in spec.variants:
            continue
        lines.setdefault((row["variant"],) + tuple(row[k] for k in others), []).append(row)
    return lines


def _marked_criteria(cfg, spec: PlotSpec):
    """Criteria marked: those of this metric along x, else the first one along x."""
    along = [c for c in cfg.criteria if c.axis == spec.x]
    marked = [c for c in along if c.metric == spec.metric] or along[:1]
    return marked, dict(zip([c.name for c in marked], CRITICAL_STYLES * 4, strict=False))


def _line_label(line, others, axes, fixed, shown) -> str:
    return ", ".join([str(line[0])] + [f"{axes[k].title}={axes[k].label(v)}"
                                        for k, v in zip(others, line[1:], strict=True)
                                        if k not in fixed and k in shown])


def plot_metric(result, spec: PlotSpec, path: str | Path) -> list[str]:
    """Draw ``spec.metric`` against ``spec.x`` for every line of ``result`` into ``path``.

    Parameters
    ----------
    result : SweepResult
    spec : PlotSpec
    path : str or Path
        Output file (``.png``, ``.pdf`` or ``.svg``).

    Returns
    -------
    list of str
        The labels of the lines drawn.
    """
    fig, labels = metric_figure(result, spec)
    save_figure(fig, Path(path))
    return labels


def metric_figure(result, spec: PlotSpec, info=None):
    """The figure of :func:`plot_metric`, not saved (a pyplot-free Figure: nothing to close).

    Parameters
    ----------
    result : SweepResult
    spec : PlotSpec
    info : dict of str to SignalInfo, optional
        Units of the metrics' signals (default: from the base scenario).

    Returns
    -------
    (matplotlib.figure.Figure, list of str)
        The figure and the labels of the lines drawn.
    """
    cfg = result.config
    axes = {a.key: a for a in cfg.axes}
    fixed = dict(spec.where)
    shown = {a.key for a in cfg.labelled_axes()}
    others = [k for k in cfg.axis_keys if k != spec.x]
    lines = _lines(result, spec, others)
    marked, styles = _marked_criteria(cfg, spec)
    crit_by_line: dict[tuple, list] = {}
    for c in result.critical:
        if c["criterion_name"] in styles:
            line = (c["variant"],) + tuple(c["others"][k] for k in others)
            crit_by_line.setdefault(line, []).append((c["criterion_name"], c["result"]))
    metric = next(m for m in cfg.metrics if m.name == spec.metric)
    info = base_signal_info(cfg) if info is None else info
    with figure_style():
        fig = new_figure(WIDTH_IN, 4.8)
        ax = fig.subplots()
        drawn = _draw_lines(ax, lines, spec, others, axes, fixed, shown, crit_by_line, styles)
        ax.set_xscale("log")
        if drawn.xs:
            format_log_axis(ax.xaxis, min(drawn.xs), max(drawn.xs))
        if not drawn.values:
            _say_nothing_to_plot(ax, drawn)
        else:
            handles = _criterion_entries(ax, cfg, spec, marked, styles, drawn)
            if spec.logy and min(drawn.values) > 0:
                ax.set_yscale("log")
                format_log_axis(ax.yaxis, min(drawn.values), max(drawn.values))
            ax.grid(True, which="both", alpha=0.3)
            drawn_handles, drawn_labels = ax.get_legend_handles_labels()
            ncol = legend_columns(list(drawn_labels) + [str(h.get_label()) for h in handles])
            # one column is taller: the axes are shorter, so the same gap below them
            # (clear of the x label) is a larger fraction of their height
            ax.legend(handles=drawn_handles + handles, loc="upper center",
                      bbox_to_anchor=(0.5, -0.14 if ncol == 2 else -0.2), ncol=ncol,
                      fontsize=7.5)
        ax.set_xlabel(axes[spec.x].title if axes[spec.x].name else spec.x)
        ax.set_ylabel(metric_axis_label(metric, info))
        ax.set_title(_title(cfg, spec, axes, fixed, shown))
        fig.tight_layout()
    return fig, drawn.labels


#: The longest legend entry (characters) that still fits two columns under the axes.
LEGEND_TWO_COLUMNS_MAX = 60


def legend_columns(labels: list[str]) -> int:
    """Columns of a sweep plot's legend: two, unless an entry is too long for two to fit
    the figure's width (a probabilistic criterion's label, ``critical h (name: metric <
    0.001 with probability >= 0.9 (95 % confidence))``): then one, and the axes keep
    their width instead of shrinking to make room for the legend.

    Parameters
    ----------
    labels : list of str

    Returns
    -------
    int
    """
    return 1 if max((len(s) for s in labels), default=0) > LEGEND_TWO_COLUMNS_MAX else 2


class _Drawn:
    """What :func:`_draw_lines` drew: values, line labels, x values, failed points,
    critical values per criterion."""

    def __init__(self) -> None:
        self.values: list[float] = []
        self.labels: list[str] = []
        self.xs: list[float] = []
        self.failed = 0
        self.failed_on_lines = 0  # failed points of lines that also have values
        self.critical: dict[str, list[float]] = {}
        self.bands = False   # a confidence band drawn (replicates)


def _draw_lines(ax, lines, spec, others, axes, fixed, shown, crit_by_line, styles) -> _Drawn:
    top = blended_transform_factory(ax.transData, ax.transAxes)
    colours = line_colours()
    drawn = _Drawn()
    for k, (line, rows) in enumerate(lines.items()):
        rows = sorted(rows, key=lambda r: r[spec.x])
        x = [r[spec.x] for r in rows]
        y = [r[spec.metric] for r in rows]
        drawn.xs += x
        drawn.values += [v for v in y if v is not None and math.isfinite(v)]
        label = _line_label(line, others, axes, fixed, shown)
        drawn.labels.append(label)
        colour = colours[k % len(colours)]
        has_value = any(v is not None and math.isfinite(v) for v in y)
        if has_value:
            # open markers of decreasing size, each line above the previous one:
            # coinciding points stay visible inside each other
            ax.plot(x, y, marker=MARKERS[k % len(MARKERS)], ms=max(3.5, 8.5 - 1.0 * k),
                    mfc="none", mew=1.1, lw=1.2, ls=LINE_STYLES[k % 4], color=colour,
                    label=label, zorder=2 + 0.01 * k)
            _draw_band(ax, rows, spec, colour, drawn)
        bad = [xi for xi, r in zip(x, rows, strict=True) if r["status"] != "ok"]
        if bad:
            drawn.failed += len(bad)
            drawn.failed_on_lines += len(bad) if has_value else 0
            ax.plot(bad, [0.98] * len(bad), ls="none", marker="x", color=colour,
                    transform=top, clip_on=False,
                    label="_failed" if has_value else f"{label}: no value (failed or diverged)")
        for name, res in crit_by_line.get(line, []):
            if res.critical is not None and res.status == "bracketed":
                ax.axvline(res.critical, color=colour, ls=styles[name], lw=1.0,
                           label=f"_critical {name}")
                # critical values within 5 % of each other: labels stacked upwards
                near = sum(abs(v - res.critical) <= 0.05 * abs(res.critical)
                           for vs in drawn.critical.values() for v in vs)
                ax.annotate(value_text(res.critical),
                            (res.critical, 0.02 + 0.16 * near), xycoords=top, rotation=90, ha="right",
                            va="bottom", fontsize=7, color=colour,
                            xytext=(-2, 0), textcoords="offset points")
                drawn.critical.setdefault(name, []).append(res.critical)
    return drawn


def _draw_band(ax, rows, spec, colour, drawn: _Drawn) -> None:
    """The confidence band of the mean of a metric with replicates (``_ci_low`` ..
    ``_ci_high``), shaded in the line's colour; gaps where a point has none."""
    lo_key, hi_key = f"{spec.metric}_ci_low", f"{spec.metric}_ci_high"
    if not rows or lo_key not in rows[0]:
        return
    x = [r[spec.x] for r in rows]
    lo = [r[lo_key] for r in rows]
    hi = [r[hi_key] for r in rows]
    finite = [math.isfinite(a) and math.isfinite(b) for a, b in zip(lo, hi, strict=True)]
    if not any(finite):
        return
    if spec.logy:   # a band reaching below zero would hide the line on a log axis
        lo = [a if a > 0 else math.nan for a in lo]
    ax.fill_between(x, lo, hi, where=finite, color=colour, alpha=0.18, lw=0, zorder=1.2,
                    label="_band")
    drawn.values += [v for v, ok in zip(hi, finite, strict=True) if ok]
    drawn.values += [v for v, ok in zip(lo, finite, strict=True) if ok and math.isfinite(v)]
    drawn.bands = True


def _say_nothing_to_plot(ax, drawn: _Drawn) -> None:
    """An all-failed plot: a sentence in the middle instead of empty axes."""
    n = drawn.failed
    ax.text(0.5, 0.5, f"nothing to plot: all {n} point{'s' if n != 1 else ''} failed or "
            f"diverged\n(their reasons: the report's failed points, summary.csv)"
            if n else "nothing to plot: no point of the sweep matches this plot",
            transform=ax.transAxes, ha="center", va="center", fontsize=9, color="#b00020")
    ax.set_yticks([])
    ax.grid(False)


def _criterion_entries(ax, cfg, spec, marked, styles, drawn: _Drawn) -> list:
    """Threshold lines, and legend entries of what is drawn: the thresholds, the
    critical lines (one entry per criterion with a line), the failed points."""
    handles: list[Artist] = []
    xname = next(a.title for a in cfg.axes if a.key == spec.x).split(" [")[0]
    right = blended_transform_factory(ax.transAxes, ax.transData)
    for n, c in enumerate(marked):
        if c.metric == spec.metric:
            thr = c.below if c.below is not None else c.above
            ax.axhline(thr, label=f"threshold {c.name}: {c.describe()}", zorder=1.5,
                       color=THRESHOLD_GREYS[n % len(THRESHOLD_GREYS)], **THRESHOLD_STYLE)
            ax.annotate(value_text(thr), (1.0, thr), xycoords=right, ha="right", va="bottom",
                        fontsize=7, color="0.3", xytext=(-2, 1), textcoords="offset points")
        if drawn.critical.get(c.name):
            handles.append(Line2D([], [], color="0.3", ls=styles[c.name], lw=1.0,
                                  label=f"critical {xname} ({c.name}: {c.describe()})"))
    if drawn.failed_on_lines:
        handles.append(Line2D([], [], color="0.3", ls="none", marker="x",
                              label="failed or diverged"))
    if drawn.bands and cfg.replicates is not None:
        handles.append(Patch(color="0.3", alpha=0.18,
                             label=f"{100 * cfg.replicates.confidence:g} % confidence interval "
                                   f"of the mean ({cfg.replicates.count} replicates)"))
    return handles


def _title(cfg, spec, axes, fixed, shown) -> str:
    title = spec.title or cfg.description or base_title(cfg) or cfg.name
    if fixed and not spec.title:
        title += " (" + ", ".join(f"{axes[k].title}={axes[k].label(v)}" for k, v in fixed.items()
                                  if k in shown) + ")"
    return textwrap.fill(title, 90)
