"""RunResult.to_xarray and SweepResult.to_xarray: the same numbers as the result's
arrays, coordinates time and the sweep's axes, units from the metadata; without xarray
one clear ImportError naming the extra."""

import pathlib
import sys

import numpy as np
import pytest

import cosim
from cosim.errors import MissingDependency
from cosim.results.run_result import RunResult

ROOT = pathlib.Path(__file__).parents[2]


def small_result() -> RunResult:
    data = np.zeros(5, dtype=[("time", float), ("plant.x", float), ("ctrl.u", float)])
    data["time"] = np.linspace(0.0, 0.4, 5)
    data["plant.x"], data["ctrl.u"] = data["time"] ** 2, -data["time"]
    meta = {"signals": {"plant.x": {"quantity": "position", "symbol": "x", "unit": "m"},
                        "ctrl.u": {"symbol": "u", "unit": "N"}},
            "title": "tiny", "label": "base"}
    return RunResult(data, meta, status="diverged", message="plant.x too large",
                     failure_time=0.4)


def test_run_result_to_xarray_is_the_run_with_its_units():
    pytest.importorskip("xarray")
    r = small_result()
    ds = r.to_xarray()
    assert list(ds.dims) == ["time"] and ds["time"].attrs["units"] == "s"
    np.testing.assert_array_equal(ds["time"].values, r.time)
    np.testing.assert_array_equal(ds["plant.x"].values, r["plant.x"])
    assert ds["plant.x"].attrs == {"units": "m", "long_name": "position", "symbol": "x"}
    assert ds["ctrl.u"].attrs == {"units": "N", "long_name": "u", "symbol": "u"}
    assert ds.attrs == {"status": "diverged", "message": "plant.x too large",
                        "title": "tiny", "label": "base", "failure_time": 0.4}
    # selection by time, as a user of xarray expects
    assert float(ds["plant.x"].sel(time=0.2)) == pytest.approx(0.04, abs=1e-15)


def test_a_scenario_run_to_xarray():
    pytest.importorskip("xarray")
    r = cosim.load_scenario(ROOT / "scenarios" / "rascon2012_fig5.toml",
                            {"simulation.stop": 0.05}).run(plots=False)
    ds = r.to_xarray()
    assert ds.sizes["time"] == 51 and ds["ctrl.q6"].attrs["units"] == "m"
    assert ds["ctrl.u"].attrs["units"] == "N" and ds.attrs["status"] == "ok"
    np.testing.assert_array_equal(ds["ctrl.q6"].values, r["ctrl.q6"])


def test_to_xarray_without_xarray(monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)      # import xarray raises ImportError
    with pytest.raises(MissingDependency) as info:
        small_result().to_xarray()
    assert str(info.value) == ("RunResult.to_xarray() needs xarray, which is not installed: "
                               "pip install xarray (or the 'xarray' extra: pip install "
                               "'cosim-sampled[xarray]')")
    assert isinstance(info.value, ImportError) and "\n" not in str(info.value)


def test_the_extras_name_the_packages():
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    assert extras["xarray"] == ["xarray>=2023.1"] and extras["pandas"] == ["pandas>=2.0"]
