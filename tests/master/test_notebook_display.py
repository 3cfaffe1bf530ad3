"""Results and scenarios in a notebook, through IPython's display formatter: a short
text repr (a few lines, bounded whatever the size of the data), an HTML display,
figures labelled with the metadata's units, DataFrames (pandas optional)."""

import pathlib
import sys

import numpy as np
import pytest
from IPython.core.formatters import DisplayFormatter

import cosim
from cosim.errors import MissingDependency
from cosim.results.run_result import RunResult

ROOT = pathlib.Path(__file__).parents[2]


def shown(obj) -> dict:
    data, _ = DisplayFormatter().format(obj)
    return data


def big_result() -> RunResult:
    names = [f"plant.x{k}" for k in range(200)]
    data = np.zeros(100_000, dtype=[("time", float)] + [(n, float) for n in names])
    data["time"] = np.linspace(0.0, 10.0, data.size)
    meta = {"signals": {n: {"symbol": n[6:], "unit": "m"} for n in names}, "title": "big"}
    return RunResult(data, meta, status="diverged", message="plant.x3 = 1e9 " * 50,
                     failure_time=10.0)


def test_run_result_display_is_short():
    data = shown(big_result())
    text = data["text/plain"]
    assert text.splitlines()[0] == "<RunResult diverged: 100000 points, t = 0 .. 10 s"
    assert "200 signals: plant.x0 [m], plant.x1 [m]" in text and "(194 more)" in text
    assert len(text.splitlines()) == 3 and len(text) < 400
    html = data["text/html"]
    assert "<table>" in html and "plant.x0" in html and "188 more" in html
    assert len(html) < 4000                       # the dump was 4.3 KB for 9 signals


def test_scenario_and_its_run_in_a_notebook():
    scenario = cosim.load_scenario(ROOT / "scenarios" / "rascon2012_fig5.toml")
    data = shown(scenario)
    assert data["text/plain"] == f"Scenario({str(ROOT / 'scenarios' / 'rascon2012_fig5.toml')!r})"
    assert "0 .. 25 s, step 0.001 s" in data["text/html"] and "smc_hinf" in data["text/html"]
    result = scenario.with_overrides({"simulation.stop": 0.05}).run()
    data = shown(result)
    assert data["text/plain"].startswith("<RunResult ok: 51 points, t = 0 .. 0.05 s")
    assert "ctrl.q6 [m]" in data["text/plain"] and "text/html" in data
    fig = result.plot("ctrl.q6", "ctrl.u")
    assert [ax.get_ylabel() for ax in fig.axes] == ["q6 [m]", "u [N]"]   # units of metadata
    assert fig.axes[-1].get_xlabel() == "time t [s]"
    assert "image/png" in shown(fig)
    frame = result.to_pandas()
    assert frame.index.name == "time" and len(frame) == 51
    assert frame.attrs["units"]["ctrl.u"] == "N" and frame.attrs["status"] == "ok"
    np.testing.assert_array_equal(frame["ctrl.q6"].to_numpy(), result["ctrl.q6"])


def test_to_pandas_without_pandas(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)      # import pandas raises ImportError
    with pytest.raises(MissingDependency, match=r"RunResult.to_pandas\(\) needs pandas, which "
                                                r"is not installed: pip install pandas"):
        big_result().to_pandas()
