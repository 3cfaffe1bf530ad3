"""Sweep plots read back before saving: y axis = metric name and unit, every line its
own colour/marker/style, plain-number log ticks, legend entries of the criterion
lines; metric units derived from the signals' units."""

import pytest

from cosim.study.labels import metric_axis_label
from cosim.study.metrics import metric_unit
from cosim.study.plots import metric_figure
from cosim.study.sweep import load_sweep


@pytest.mark.parametrize("kind, unit, want", [
    ("iae", "m", "m s"), ("ise", "m", "m^2 s"), ("itae", "N", "N s^2"),
    ("total_variation_rate", "N", "N/s"), ("max_abs", "m/s", "m/s"),
    ("settling_time", "m", "s"), ("iae", "m s", "(m s) s"), ("rms", "", "")])
def test_metric_units(kind, unit, want):
    assert metric_unit(kind, unit) == want


def test_sweep_plot_axes(scenario_sweep, tmp_path):
    result = load_sweep(scenario_sweep(bad=False)).run(tmp_path / "out", workers=1,
                                                       progress=False)
    spec = result.config.plots[0]
    fig, labels = metric_figure(result, spec)
    (ax,) = fig.axes
    assert ax.get_ylabel() == "max |x - 1|, last 5 s"   # loop_scenario declares no units
    assert ax.get_xlabel() == "components.ctrl.sample_period"
    data_lines = [ln for ln in ax.lines if ln.get_label() in labels]
    looks = {(ln.get_color(), ln.get_marker(), str(ln.get_linestyle())) for ln in data_lines}
    assert len(looks) == len(labels) == 2            # delay 0 and 1 of variant k2
    assert {ln.get_marker() for ln in data_lines} == {"o", "s"}
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "critical sample_period (criterion: max_e_last5 < 0.001)" in legend
    assert "threshold criterion: max_e_last5 < 0.001" in legend
    fig.canvas.draw()
    ticks = [t.get_text() for t in ax.get_xticklabels() + ax.get_yticklabels()
             + ax.get_xminorticklabels() + ax.get_yminorticklabels()]
    assert ticks and not any("10^" in t or "times" in t for t in ticks), ticks
    metric = next(m for m in result.config.metrics if m.name == "iae")
    from cosim.components.signals import SignalInfo
    assert metric_axis_label(metric, {"plant.x": SignalInfo("", "x", "m")}) == "IAE of (x - 1) [m s]"
