"""Every trace of a figure stays visible: chattering signals as a faint band of their
samples under their moving mean, references dashed on top, a trace equal in every run
drawn once, one column of panels per run when the plot says runs = "separate"; read
back from the matplotlib artists."""

import pathlib

import matplotlib.figure
import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.errors import ConfigError
from cosim.results.chatter import chatters, mean_window, moving_mean
from cosim.results.plotting import signal_figure
from cosim.results.run_result import RunResult

ROOT = pathlib.Path(__file__).parents[2]
T = np.linspace(0.0, 10.0, 2001)


def run(u, label="run", extra=None):
    cols = {"ctrl.u": u, "w.y": np.sin(T)} | (extra or {})
    data = np.zeros(T.size, dtype=[("time", float)] + [(c, float) for c in cols])
    data["time"] = T
    for c, v in cols.items():
        data[c] = v
    return RunResult(data, {"label": label, "signals": {"ctrl.u": {"symbol": "u", "unit": "N"}}})


SMOOTH = np.cos(T)
CHATTER = np.cos(T) + 0.5 * (-1.0) ** np.arange(T.size)


def test_chatter_detection():
    assert not chatters(np.sin(2 * np.pi * T))                       # smooth oscillation
    assert not chatters(np.sin(T) + 1e-9 * (-1.0) ** np.arange(T.size))  # invisible noise
    assert chatters(CHATTER)
    held = np.repeat(CHATTER[::5], 5)[:T.size]                      # held 5 points each
    assert chatters(held)
    assert not chatters(np.zeros(100)) and not chatters(np.ones(5))
    assert mean_window(2001) == 21 and mean_window(10) == 3
    np.testing.assert_allclose(moving_mean(CHATTER, 21)[100:-100], np.cos(T)[100:-100],
                               atol=0.03)                           # the chatter averages out


def lines_by_label(ax):
    return {ln.get_label(): ln for ln in ax.lines}


def test_chattering_run_does_not_hide_the_smooth_one():
    fig = signal_figure({"SMC": run(SMOOTH), "SMC + H-infinity": run(CHATTER)}, [["ctrl.u"]])
    (ax,) = fig.axes
    lines = lines_by_label(ax)
    smooth, mean = lines["SMC"], lines["SMC + H-infinity"]
    band = lines["_SMC + H-infinity (samples)"]
    assert smooth.get_alpha() is None and smooth.get_zorder() == 2
    assert band.get_alpha() == pytest.approx(0.3) and band.get_linewidth() == pytest.approx(0.4)
    assert band.get_zorder() < smooth.get_zorder() < mean.get_zorder()   # band behind both
    np.testing.assert_array_equal(band.get_ydata(), CHATTER)        # the raw samples
    np.testing.assert_allclose(mean.get_ydata(), moving_mean(CHATTER, 21))
    assert mean.get_color() == band.get_color() != smooth.get_color()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["SMC", "SMC + H-infinity"]
    (note,) = fig.texts
    assert note.get_text() == "u: faint = samples, line = moving mean over 0.1 s"


def test_chosen_styles():
    r = run(CHATTER, extra={"ctrl.ref": np.ones(T.size)})
    fig = signal_figure({"a": r}, [["ctrl.u"], ["ctrl.u", "ctrl.ref"]],
                        styles={"ctrl.u": "line", "ctrl.ref": "reference"})
    plain = fig.axes[0].lines
    assert len(plain) == 1 and plain[0].get_alpha() is None          # "line": no band
    ref = lines_by_label(fig.axes[1])["ref"]
    assert ref.get_zorder() == 4 and ref.get_linestyle() == "--" and ref.get_color() == "0.1"
    assert not fig.texts
    fig = signal_figure({"a": r}, [["ctrl.u"]], styles={"ctrl.u": "envelope"})
    (band,) = fig.axes[0].collections                                 # fill_between
    assert band.get_alpha() == pytest.approx(0.25)
    assert "moving min..max" in fig.texts[0].get_text()
    with pytest.raises(ConfigError, match=r"style\.ctrl\.u: expected one of auto, line"):
        signal_figure({"a": r}, [["ctrl.u"]], styles={"ctrl.u": "thick"})


def test_a_trace_equal_in_every_run_is_drawn_once():
    fig = signal_figure({"A": run(SMOOTH, "A"), "B": run(2 * SMOOTH, "B")},
                        [["ctrl.u"], ["w.y"]])
    assert [ln.get_label() for ln in fig.axes[0].lines] == ["A", "B"]
    assert [ln.get_label() for ln in fig.axes[1].lines] == ["y"]     # the same disturbance


def test_separate_runs_one_column_each():
    fig = signal_figure({"A": run(SMOOTH), "B": run(CHATTER)}, [["ctrl.u"], ["w.y"]],
                        runs="separate")
    grid = np.array(fig.axes).reshape(2, 2)
    assert [ax.get_title() for ax in grid[0]] == ["A", "B"]
    assert [ax.get_ylabel() for ax in grid[:, 0]] == ["u [N]", "y"]
    assert grid[0, 1].get_shared_y_axes().joined(grid[0, 0], grid[0, 1])  # one scale per row
    np.testing.assert_array_equal(grid[0, 0].lines[0].get_ydata(), SMOOTH)
    assert len(grid[0, 0].lines) == 1 and len(grid[0, 1].lines) == 2     # band + mean
    with pytest.raises(ConfigError, match="runs: expected one of overlay, separate"):
        signal_figure({"A": run(SMOOTH)}, [["ctrl.u"]], runs="stacked")


DOC = {"simulation": {"stop": 0.002, "step": 1e-3},
       "components": {"s": {"source": "constant", "value": 1.0}},
       "plots": [{"file": "p.png", "signals": ["s.y"]}]}


def test_plot_options_are_checked_and_presentation_only():
    key = cosim.Scenario.from_dict(DOC).key()
    styled = {**DOC, "plots": [{"file": "p.png", "signals": ["s.y"],
                                "style": {"s.y": "reference"}, "runs": "separate"}]}
    sc = cosim.Scenario.from_dict(styled)
    assert sc.spec.plots[0].style == {"s.y": "reference"} and sc.spec.plots[0].runs == "separate"
    assert sc.key() == key
    for plot, message in [
            ({"style": {"s.y": "bold"}}, "plots[0].style.s.y: expected one of"),
            ({"style": {"s.z": "line"}}, "plots[0].style.s.z: not a signal of this plot's "
                                         "panels; expected one of s.y"),
            ({"runs": "grid"}, 'plots[0].runs: expected "overlay" or "separate"')]:
        with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")
                           .replace(".", r"\.")):
            cosim.Scenario.from_dict({**DOC, "plots": [{"file": "p.png", "signals": ["s.y"],
                                                        **plot}]})


@pytest.fixture
def figures(monkeypatch):
    """The figures `cosim run` saves, read back in this process: the run is not
    supervised (a forked child's figures would be saved in the child)."""
    monkeypatch.setattr("cosim.runtime.supervisor.ENABLED", False)
    saved = []
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda self, path, **kw: saved.append((pathlib.Path(path).name, self)))
    return saved


def test_fig6_draws_the_disturbances_once(figures, tmp_path, capsys):
    assert main(["run", str(ROOT / "scenarios" / "rascon2012_fig6.toml"), "--out",
                 str(tmp_path), "--set", "simulation.stop=0.3", "--no-report"]) == 0
    (_, fig), = figures
    dist = fig.axes[-1]
    assert dist.get_ylabel() == "w1, w2 [N]"
    assert [ln.get_label() for ln in dist.lines] == ["w1", "w2"]      # once, not per run
    assert {ln.get_zorder() for ln in dist.lines} == {4}
    assert [ln.get_color() for ln in dist.lines] == ["0.1", "0.45"]  # told apart in grey
    assert [ln.get_linestyle() for ln in dist.lines] == ["--", ":"]  # and by their dashes
    assert fig._suptitle.get_text().startswith("Fig. 6")


def test_lian_one_law_per_column(figures, tmp_path, capsys):
    assert main(["run", str(ROOT / "scenarios" / "lian1998_fig2_4.toml"), "--out",
                 str(tmp_path), "--set", "simulation.stop=0.02", "--no-report"]) == 0
    fig = dict(figures)["lian1998_fig2_4.png"]
    grid = np.array(fig.axes).reshape(3, 3)
    assert [ax.get_title() for ax in grid[0]] == ["sgn", "boundary layer", "linear (Ks s)"]
    for ax in grid.flat:                                 # each panel: one law, its reference
        refs = [ln for ln in ax.lines if ln.get_zorder() == 4]
        assert len(refs) == 1 and refs[0].get_color() == "0.1"
    assert [t.get_text() for t in grid[2, 0].get_legend().get_texts()] == ["lambda_d",
                                                                           "lambda"]


def test_cosim_plot_of_two_scenarios_titles_both(tmp_path, capsys, figures):
    for name in ("rascon2012_fig5", "rascon2012_fig6"):
        assert main(["run", str(ROOT / "scenarios" / f"{name}.toml"), "--out",
                     str(tmp_path / name), "--base", "--set", "simulation.stop=0.01",
                     "--no-report"]) == 0
    figures.clear()
    assert main(["plot", str(tmp_path / "rascon2012_fig5"), str(tmp_path / "rascon2012_fig6"),
                 "--out", str(tmp_path / "both.png"), "--label", "fig5", "--label", "fig6"]) == 0
    (_, fig), = figures
    assert fig._suptitle.get_text().splitlines() == [
        cosim.load_scenario(ROOT / "scenarios" / f"{n}.toml").title
        for n in ("rascon2012_fig5", "rascon2012_fig6")]
