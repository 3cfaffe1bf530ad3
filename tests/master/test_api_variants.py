"""Python API on a scenario with variants: run_all() is what cosim run does (every run,
overlaid figures, report); run() is one run and writes only figures of that run,
under its own name and title, never the comparison figure."""

import pathlib

import matplotlib.figure
import pytest

import cosim

ROOT = pathlib.Path(__file__).parents[2]
SHORT = {"simulation.stop": 0.05}


@pytest.fixture
def titles(monkeypatch):
    saved = {}
    real = matplotlib.figure.Figure.savefig

    def keep(self, path, **kw):
        saved[pathlib.Path(path).name] = (self._suptitle.get_text(),
                                          [ln.get_label() for ln in self.axes[0].lines])
        real(self, path, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    return saved


def test_run_all_is_the_cli(tmp_path, titles):
    scenario = cosim.load_scenario(ROOT / "scenarios" / "rascon2012_fig5.toml", SHORT)
    results = scenario.run_all(tmp_path)
    assert list(results) == ["base", "smc_hinf"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "rascon2012_fig5.png", "report.html", "result.csv", "result.json",
        "result_smc_hinf.csv", "result_smc_hinf.json"]
    title, lines = titles["rascon2012_fig5.png"]
    assert title == "Fig. 5: SMC + H-infinity vs SMC, state feedback, undisturbed"
    assert lines == ["SMC", "SMC + H-infinity"]


def test_run_of_a_scenario_with_variants_is_one_run(tmp_path, titles):
    scenario = cosim.load_scenario(ROOT / "scenarios" / "rascon2012_fig5.toml", SHORT)
    result = scenario.run(tmp_path)
    assert result.metadata["variant"] is None and result.metadata["label"] == "SMC"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "rascon2012_fig5_base.png", "result.csv", "result.json"]
    title, lines = titles["rascon2012_fig5_base.png"]
    assert title.endswith("[SMC only]") and lines == ["q6"]
    scenario.run(tmp_path, variant="smc_hinf")
    title, lines = titles["rascon2012_fig5_smc_hinf.png"]
    assert title.endswith("[SMC + H-infinity only]")
    assert "rascon2012_fig5.png" not in titles          # the comparison only from run_all


def test_scenario_without_variants_keeps_plain_names(tmp_path, titles):
    scenario = cosim.load_scenario(ROOT / "scenarios" / "rascon2012_fig4.toml", SHORT)
    scenario.run(tmp_path)
    assert "rascon2012_fig4.png" in titles
    assert not titles["rascon2012_fig4.png"][0].endswith("only]")
