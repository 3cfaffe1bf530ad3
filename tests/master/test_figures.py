"""Figures of the repository's scenarios, read back from the matplotlib objects before
saving: every panel's y label is 'symbol [unit]' of its signal, the time axis is
labelled, legends name the runs by their labels, every line differs from the others.

The expected labels are written here from the plant's variables (fmus/TwoMassContact/
readme.md) and the controllers' documented units (docs/rascon2012.md), not read from
the code that produces them.
"""

import pathlib

import matplotlib.figure
import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.components.signals import SignalInfo, component_signal_info

ROOT = pathlib.Path(__file__).parents[2]

#: Expected y label of a panel showing one signal.
LABELS = {
    "ctrl.q6": "q6 [m]", "ctrl.q7": "q7 [m/s]", "ctrl.s": "s [m]", "ctrl.u": "u [N]",
    "force.y": "y [N]", "plant.f": "f [N]",
}

#: scenario -> (panels' y labels, legend labels of the runs)
SCENARIOS = {
    "rascon2012_fig4.toml": (["q6 [m]", "q7 [m/s]", "s [m]", "u [N]"], None),
    "rascon2012_fig5.toml": (["q6 [m]", "q7 [m/s]", "s [m]", "u [N]"],
                             ["SMC", "SMC + H-infinity"]),
    "rascon2012_fig6.toml": (["q6 [m]", "q7 [m/s]", "s [m]", "u [N]", "w1, w2 [N]"],
                             ["SMC", "SMC + H-infinity"]),
    "two_mass_open_loop.toml": (["y [N]", "x1, x2 [m]", "v1, v2 [m/s]", "f [N]"],
                                ["base", "push"]),
}


@pytest.fixture
def figures(monkeypatch):
    """Figures passed to savefig, with the file name (nothing is written); `cosim run`
    in this process (not in a supervised child) so that they are seen here."""
    monkeypatch.setattr("cosim.runtime.supervisor.ENABLED", False)
    saved = []
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda self, path, **kw: saved.append((pathlib.Path(path).name, self)))
    return saved


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_scenario_figure_labels_and_units(name, figures, tmp_path, capsys):
    ylabels, legend = SCENARIOS[name]
    assert main(["run", str(ROOT / "scenarios" / name), "--out", str(tmp_path),
                 "--set", "simulation.stop=0.05", "--no-report"]) == 0
    (file, fig), = [f for f in figures if f[0].endswith(".png")]
    axes = fig.axes
    assert [ax.get_ylabel() for ax in axes] == ylabels
    assert axes[-1].get_xlabel() == "time t [s]"
    assert fig._suptitle is not None and fig._suptitle.get_text()
    for ax in axes:
        styles = [(ln.get_color(), str(ln.get_linestyle())) for ln in ax.lines]
        assert len(set(styles)) == len(styles)          # no two lines look alike
    if legend is not None:
        assert [t.get_text() for t in axes[0].get_legend().get_texts()] == legend
        assert [ln.get_label() for ln in axes[0].lines] == legend
        assert len(axes[0].lines) == 2                   # both runs drawn


def test_open_loop_panel_with_two_signals_has_a_legend_of_symbols(figures, tmp_path, capsys):
    assert main(["run", str(ROOT / "scenarios" / "two_mass_open_loop.toml"), "--out",
                 str(tmp_path), "--set", "simulation.stop=0.05", "--no-report"]) == 0
    fig = figures[-1][1]
    assert [t.get_text() for t in fig.axes[1].get_legend().get_texts()] == [
        "x1, base", "x1, push", "x2, base", "x2, push"]
    assert fig.axes[2].get_legend() is not None
    assert fig.axes[3].get_legend() is None            # the runs: named once, in the first


def test_plant_signal_info_comes_from_the_model_description(two_mass_fmu):
    from cosim.fmi.fmu_component import FMUComponent

    plant = FMUComponent("plant", two_mass_fmu[2])
    info = component_signal_info(plant)
    assert info["x1"] == SignalInfo("Position of mass 1", "x1", "m")
    assert info["u"].unit == "N" and info["w3"].unit == "N/s" and info["v2"].unit == "m/s"


def test_controller_and_source_declarations():
    from controllers.smc import SlidingModeController
    from controllers.smc_hinf import SMCHinfController
    from cosim.components.sources import Sine

    smc = component_signal_info(SlidingModeController("ctrl"))
    assert {p: smc[p].label() for p in ("q6", "q7", "s", "u", "zeta", "q5", "x1")} == {
        "q6": "q6 [m]", "q7": "q7 [m/s]", "s": "s [m]", "u": "u [N]", "zeta": "zeta [m]",
        "q5": "q5 [m s]", "x1": "x1 [m]"}
    hinf = component_signal_info(SMCHinfController("ctrl", feedback="output"))
    assert hinf["xi6"].unit == "m" and hinf["xi4"].unit == "N" and hinf["w5"].unit == "m"
    sine = component_signal_info(Sine("w", unit="N", quantity="disturbance force"))
    assert sine["y"] == SignalInfo("disturbance force", "y", "N")
    undeclared = component_signal_info(Sine("w"))
    assert undeclared["y"].label() == "y"              # no unit claimed


def test_plot_table_overrides_declarations(figures, tmp_path):
    doc = {"simulation": {"stop": 0.003, "step": 1e-3},
           "components": {"w": {"source": "constant", "value": 1.0, "unit": "N"}},
           "plots": [{"file": "p.svg", "signals": ["w.y"],
                      "signal_info": {"w.y": {"symbol": "w1", "unit": "kN"}}}]}
    sc = cosim.Scenario.from_dict(doc)
    r = sc.run(tmp_path)
    assert r.metadata["signals"]["w.y"] == {"quantity": "", "symbol": "y", "unit": "N"}
    name, fig = figures[-1]
    assert name == "p.svg" and fig.axes[0].get_ylabel() == "w1 [kN]"
    with pytest.raises(cosim.errors.ConfigError,
                       match=r"plots\[0\].signal_info.w.y.units: unknown key 'units'; "
                             r"expected one of: quantity, symbol, unit"):
        cosim.Scenario.from_dict({**doc, "plots": [{"file": "p.png", "signals": ["w.y"],
                                                   "signal_info": {"w.y": {"units": "N"}}}]})
    assert cosim.Scenario.from_dict(doc).key() == cosim.Scenario.from_dict(
        {**doc, "plots": [{"file": "p.svg", "signals": ["w.y"]}]}).key()   # presentation


def test_figure_formats(tmp_path):
    from cosim.results.plotting import plot_signals
    from cosim.results.run_result import RunResult

    data = np.zeros(5, dtype=[("time", float), ("a.y", float)])
    data["time"] = np.arange(5.0)
    for suffix, magic in ((".png", b"\x89PNG"), (".pdf", b"%PDF"), (".svg", b"<?xml")):
        path = plot_signals({"r": RunResult(data)}, [["a.y"]], tmp_path / f"f{suffix}")
        assert path.read_bytes()[:5].startswith(magic)


def test_time_window(figures, tmp_path):
    from cosim.results.plotting import plot_signals
    from cosim.results.run_result import RunResult

    data = np.zeros(11, dtype=[("time", float), ("a.y", float)])
    data["time"] = np.linspace(0.0, 1.0, 11)
    data["a.y"] = data["time"] ** 2
    plot_signals({"r": RunResult(data)}, [["a.y"]], tmp_path / "w.png", window=(0.25, 0.75))
    ax = figures[-1][1].axes[0]
    np.testing.assert_allclose(ax.lines[0].get_xdata(), [0.3, 0.4, 0.5, 0.6, 0.7])
    assert ax.get_xlim() == (0.25, 0.75)


def test_figure_format_on_the_command_line(tmp_path, capsys):
    assert main(["run", str(ROOT / "scenarios" / "rascon2012_fig5.toml"), "--out",
                 str(tmp_path), "--set", "simulation.stop=0.02", "--figure-format", "pdf"]) == 0
    assert (tmp_path / "rascon2012_fig5.pdf").read_bytes()[:4] == b"%PDF"
    assert not (tmp_path / "rascon2012_fig5.png").exists()
    assert 'href="rascon2012_fig5.pdf"' in (tmp_path / "report.html").read_text()


def test_units_of_a_user_controller():
    import cosim

    @cosim.sampled_controller(inputs=["x2", "v2"], outputs=["u"], parameters={"kp": 4.0},
                              units={"x2": "m", "v2": "m/s", "u": "N"})
    def PD(t, y, p):
        return -p.kp * y.x2

    info = component_signal_info(PD("ctrl", sample_period=1e-3))
    assert {p: i.label() for p, i in info.items()} == {"x2": "x2 [m]", "v2": "v2 [m/s]",
                                                        "u": "u [N]"}
