"""``cosim plot``: re-plotting result CSVs and run folders without rerunning."""

import pathlib

import matplotlib.figure
import numpy as np
import pytest
from fmpy.util import read_csv

from cosim.cli import main

ROOT = pathlib.Path(__file__).parents[2]


@pytest.fixture(scope="module")
def fig5_run(tmp_path_factory):
    """The Fig. 5 scenario (both runs), shortened to 0.2 s."""
    out = tmp_path_factory.mktemp("fig5")
    assert main(["run", str(ROOT / "scenarios" / "rascon2012_fig5.toml"), "--out", str(out),
                 "--set", "simulation.stop=0.2", "--no-report"]) == 0
    return out


@pytest.fixture
def figures(monkeypatch):
    saved = []
    real = matplotlib.figure.Figure.savefig

    def keep(self, path, **kw):
        saved.append((pathlib.Path(path), self))
        real(self, path, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    return saved


def test_replot_of_a_run_folder_is_the_run_figure(fig5_run, capsys):
    """Same figure code, same stored labels: the re-plot is byte-identical."""
    assert main(["plot", str(fig5_run), "--out", str(fig5_run / "again.png")]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {fig5_run / 'again.png'} (2 runs, 4 panels)"
    assert (fig5_run / "again.png").read_bytes() == (fig5_run / "rascon2012_fig5.png").read_bytes()


def test_chosen_signals_panels_window_and_overlay(fig5_run, figures, tmp_path, capsys):
    out = tmp_path / "zoom.pdf"
    assert main(["plot", str(fig5_run / "result.csv"), str(fig5_run / "result_smc_hinf.csv"),
                 "--panel", "q6", "--panel", "ctrl.u,u_inf", "--from", "0.05", "--to", "0.15",
                 "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"%PDF"
    fig = figures[-1][1]
    top, bottom = fig.axes
    assert top.get_ylabel() == "q6 [m]" and bottom.get_ylabel() == "u [N], u_inf [m/s]"
    assert [ln.get_label() for ln in top.lines] == ["SMC", "SMC + H-infinity"]
    assert [ln.get_label() for ln in bottom.lines] == [
        "u, SMC", "u, SMC + H-infinity", "u_inf, SMC", "u_inf, SMC + H-infinity"]
    data = read_csv(str(fig5_run / "result_smc_hinf.csv"))
    window = (data["time"] >= 0.05 - 1e-12) & (data["time"] <= 0.15 + 1e-12)
    np.testing.assert_array_equal(top.lines[1].get_ydata(), data["ctrl.q6"][window])
    assert top.get_xlim() == (0.05, 0.15)


def test_labels_given_on_the_command_line(fig5_run, figures, tmp_path, capsys):
    assert main(["plot", str(fig5_run), "--panel", "q6", "--label", "classical",
                 "--label", "attenuated", "--out", str(tmp_path / "l.svg")]) == 0
    assert [ln.get_label() for ln in figures[-1][1].axes[0].lines] == ["classical",
                                                                       "attenuated"]


@pytest.mark.parametrize("args, message", [
    (["--panel", "nope"], "cosim: error: --panel: no such recorded signal; columns: ctrl.q6, "
     "ctrl.q7, ctrl.s, ctrl.u, ctrl.u_inf, ctrl.zeta, plant.f, plant.x1, plant.x2 (got 'nope')"),
    (["--out", "x.jpg"], "cosim: error: --out: expected a file name ending in .png, .pdf, "
     ".svg (got 'x.jpg')"),
    (["--from", "0.2", "--to", "0.1"], "cosim: error: --to: the end of the time window must "
     "be after its start (0.2) (got 0.1)"),
])
def test_mistakes_are_one_line(fig5_run, args, message, capsys):
    assert main(["plot", str(fig5_run)] + args) == 2
    assert capsys.readouterr().err.strip() == message


def test_missing_input(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "none")]) == 2
    assert capsys.readouterr().err.strip() == \
        f"cosim: error: {tmp_path / 'none'}: no such result file or folder"
    assert main(["plot", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"cosim: error: {tmp_path}: no result*.csv in this folder (is it a run folder of "
        f"'cosim run'?)")
