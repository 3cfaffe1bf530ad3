"""Sweep plots that say what they show, read back from the artists: one tick format per
axis, critical values annotated, thresholds styled apart from critical lines, legend
entries only for what is drawn, labels naming the reference and a rounded window, the
sweep's title, an all-failed plot that says so."""

import math

import numpy as np
import pytest

from cosim.components.signals import SignalInfo
from cosim.results.plotting import figure_style, new_figure
from cosim.study.config import MetricSpec
from cosim.study.labels import metric_axis_label
from cosim.study.plots import (
    THRESHOLD_STYLE,
    format_log_axis,
    metric_figure,
    tick_text,
    value_text,
)
from cosim.study.sweep import load_sweep


def tick_labels(axis):
    axis.figure.canvas.draw()
    labels = [t.get_text() for t in axis.get_ticklabels() + axis.get_ticklabels(minor=True)]
    return [t for t in labels if t]


@pytest.mark.parametrize("lo, hi, want", [
    (5e-5, 1e-3, ["1e-4", "1e-3"]),           # once 0.0001 beside 5e-05
    (1e-3, 1e-1, ["0.001", "0.01", "0.1"]),
    (2e-3, 8e-3, ["0.002", "0.005"]),          # under a decade: minor ticks at 2 and 5
])
def test_one_tick_format_per_axis(lo, hi, want):
    with figure_style():
        ax = new_figure(4, 3).subplots()
        ax.set_xscale("log")
        ax.plot([lo, hi], [1, 2])
        format_log_axis(ax.xaxis, lo, hi)
        labels = tick_labels(ax.xaxis)
    assert [t for t in labels if t in want] == want, labels
    scientific = ["e" in t for t in labels]
    assert all(scientific) or not any(scientific), labels


def test_tick_and_value_texts():
    assert [tick_text(v, True) for v in (5e-5, 1e-4, 2.5e-3, 9.999e-4)] == [
        "5e-5", "1e-4", "2.5e-3", "1e-3"]
    assert [value_text(v) for v in (0.6666667, 3.14159e-5, 0.25)] == ["0.667", "3.14e-5",
                                                                      "0.25"]


def test_metric_labels_say_what_is_computed():
    info = {"plant.x": SignalInfo("", "x", "m"), "ref.r": SignalInfo("", "r", "m")}
    cases = [(MetricSpec("a", "max_abs", "plant.x", reference=1.0, last=2 * math.pi),
              "max |x - 1|, last 6.28 s [m]"),
             (MetricSpec("b", "iae", "plant.x", reference="ref.r"), "IAE of (x - r) [m s]"),
             (MetricSpec("c", "rms", "plant.x", reference=-0.5, window=(1.0, 1 / 3)),
              "RMS of (x + 0.5), 1..0.333 s [m]"),
             (MetricSpec("d", "rms", "plant.x"), "RMS of x [m]")]
    assert [metric_axis_label(m, info) for m, _ in cases] == [want for _, want in cases]


def figure_of(path, tmp_path, metric=None):
    """The figure of the sweep's first ``[[plot]]`` as ``metric_figure`` draws it (the
    sweep itself is run from its file without the table: it saves no PNG of its own)."""
    text = path.read_text()
    spec = load_sweep(path).config.plots[0]
    path.write_text(text[:text.index("[[plot]]")])
    try:
        result = load_sweep(path).run(tmp_path / "out", workers=1, progress=False)
    finally:
        path.write_text(text)
    assert not result.config.plots and not list((tmp_path / "out").glob("*.png"))
    fig, labels = metric_figure(result, spec if metric is None else
                                type(spec)(metric, spec.x, spec.file))
    return result, fig.axes[0], labels


def test_critical_lines_annotated_thresholds_apart(loop_sweep, tmp_path):
    path = loop_sweep(crit_metric="iae", crit_below=2.0)
    result, ax, labels = figure_of(path, tmp_path)
    bracketed = [c["result"].critical for c in result.critical
                 if c["result"].status == "bracketed"]
    assert bracketed
    texts = {t.get_text(): t for t in ax.texts}
    for value in bracketed:
        assert value_text(value) in texts                        # the value at its line
    critical = [ln for ln in ax.lines if ln.get_label().startswith("_critical")]
    (threshold,) = [ln for ln in ax.lines if ln.get_label().startswith("threshold")]
    assert threshold.get_linestyle() == THRESHOLD_STYLE["ls"] == "-"
    assert {ln.get_linestyle() for ln in critical} == {"--"}      # never the threshold's
    assert value_text(2.0) in texts
    data = [ln for ln in ax.lines if ln.get_label() in labels]
    assert len({(ln.get_marker(), ln.get_linestyle()) for ln in data}) == len(data)
    sizes = [ln.get_markersize() for ln in data]
    assert sizes == sorted(sizes, reverse=True) and len(set(sizes)) == len(sizes)


def test_legend_lists_only_what_is_drawn(loop_sweep, tmp_path):
    # no line reaches the criterion: no critical line, so no legend entry for one
    path = loop_sweep(gains="[2.0]", crit_metric="iae", crit_below=1e-9)
    result, ax, _ = figure_of(path, tmp_path)
    assert all(c["result"].status != "bracketed" for c in result.critical)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert not [t for t in legend if t.startswith("critical")], legend
    assert not [ln for ln in ax.lines if ln.get_label().startswith("_critical")]


def test_all_failed_plot_says_so(loop_sweep, tmp_path):
    path = loop_sweep(gains="[-1.0]")                           # every point invalid
    result, ax, _ = figure_of(path, tmp_path)
    assert result.all_failed
    (text,) = [t.get_text() for t in ax.texts]
    assert text.startswith(f"nothing to plot: all {len(result.rows)} points failed or diverged")
    assert ax.get_legend() is None and list(ax.get_yticks()) == []
    assert not [ln for ln in ax.lines if np.isfinite(np.asarray(ln.get_ydata(), float)).any()
                and ln.get_marker() != "x"]


def test_title_is_the_sweeps_not_its_file_name(scenario_sweep, tmp_path):
    path = scenario_sweep(periods="[0.01, 0.1]", bad=False)  # the title: any few points
    _, ax, _ = figure_of(path, tmp_path)
    assert ax.get_title() == "sampled P loop"                   # the base scenario's title
    text = path.read_text()
    path.write_text('description = "P loop against its sample period"\n' + text)
    _, ax, _ = figure_of(path, tmp_path)
    assert ax.get_title() == "P loop against its sample period"


def test_long_legend_entries_take_one_column_and_the_figure_keeps_its_width(tmp_path):
    from PIL import Image

    from cosim.results.plotting import save_figure
    from cosim.study.plots import legend_columns

    long = ["threshold smc_q6_1mm: max_q6_last5_smc < 0.001 with probability >= 0.9 "
            "(95 % confidence)",
            "critical h (smc_q6_1mm: max_q6_last5_smc < 0.001 with probability >= 0.9 "
            "(95 % confidence))"]
    short = ["critical h (q6_1mm: max_q6_last5 < 0.001)", "threshold q6_1mm"]
    assert legend_columns(["smc", "hinf"] + short) == 2
    assert legend_columns(["smc", "hinf"] + long) == 1

    def saved_width(ncol):
        """Width in inches of the PNG as saved (bbox "tight" grows it around the legend)."""
        with figure_style():
            fig = new_figure(6.5, 4.8)
            ax = fig.subplots()
            # five entries: the columns hold 3 and 2, a long one in each
            for i, label in enumerate(["smc_first", "hinf_first"] + long
                                      + ["95 % confidence interval of the mean (8 replicates)"]):
                ax.plot([1, 2], [i, i + 1], label=label)
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=ncol,
                      fontsize=7.5)
            fig.tight_layout()
        path = save_figure(fig, tmp_path / f"legend_{ncol}.png")
        return Image.open(path).size[0] / 200.0       # savefig.dpi of cosim's style

    assert saved_width(2) > 8.0                       # two columns: the legend is wider
    assert saved_width(legend_columns(long)) < 6.6    # one column: the figure's own width
