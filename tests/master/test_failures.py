"""What must be shown 5: failure paths, with their messages, exit codes and partial
results."""

import json
import logging

import numpy as np
import pytest
from fmpy.util import read_csv

from cosim.cli import main
from cosim.components.mock import MockComponent
from cosim.components.sources import Constant
from cosim.errors import FMULoadError, SignalNotFinite, StepFailed
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from fmu_edits import without_members

H = 1e-3


def run_plant(path, params, on_failure="error", stop=0.02):
    plant = FMUComponent("plant", path, parameters=params)
    opts = MasterOptions(stop=stop, step=H, on_failure=on_failure)
    return Master([Constant("src", value=1.0), plant], [Connection("src", "y", "plant", "u")],
                  opts).run()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_dostep_error_mid_run(build_test_fmu, fmi_version, caplog):
    path = build_test_fmu("StepError", fmi_version)
    with caplog.at_level(logging.WARNING, logger="cosim.fmu.plant"):
        with pytest.raises(StepFailed) as exc:
            run_plant(path, {"t_fail": 0.0105})
    e = exc.value
    assert (e.component, e.status, e.time) == ("plant", "Error", 0.01)
    assert e.call == f"fmi{fmi_version}DoStep"
    assert e.log.startswith("[Error] DoStep:") and "0.0104999" in e.log  # the FMU's message
    assert str(e).startswith(f"plant: fmi{fmi_version}DoStep returned Error at t = 0.01")
    # the FMU log reached Python logging
    assert any("DoStep:" in r.getMessage() and r.levelno == logging.ERROR
               for r in caplog.records)
    # partial result: points t = 0 .. 0.01 with x = integral of u = t
    part = e.result
    assert part.status == "failed" and part.failure_time == 0.01
    np.testing.assert_array_equal(part["time"], np.arange(11) * H)
    np.testing.assert_allclose(part["plant.x"], part["time"], rtol=0, atol=1e-12)


def test_dostep_error_marks_diverged_when_configured(build_test_fmu):
    r = run_plant(build_test_fmu("StepError", 2), {"t_fail": 0.0105}, on_failure="diverged")
    assert r.status == "diverged" and r.failure_time == 0.01
    assert "fmi2DoStep returned Error" in r.message
    assert len(r.data) == 11


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_nan_output(build_test_fmu, fmi_version):
    with pytest.raises(SignalNotFinite) as exc:
        run_plant(build_test_fmu("NaNOutput", fmi_version), {"t_nan": 0.0075})
    e = exc.value
    assert (e.component, e.variable, e.time) == ("plant", "y", 0.008)
    assert np.isnan(e.value)
    assert str(e) == "plant.y = nan at t = 0.008 (not finite)"
    np.testing.assert_array_equal(e.result["plant.y"], np.ones(8))  # t = 0 .. 0.007 kept


def test_nan_from_python_component_and_divergence_limit():
    mock = MockComponent("m", inputs=(), outputs=("y",), b=1.0, nan_at=0.005)
    with pytest.raises(SignalNotFinite, match=r"m.y = nan at t = 0.005"):
        Master([mock], [], MasterOptions(stop=0.01, step=H)).run()
    # divergence limit: |y| > limit marks the run diverged (no exception)
    src = MockComponent("src", inputs=(), outputs=("y",), b=5.0)
    r = Master([src], [], MasterOptions(stop=0.01, step=H, divergence_limit=4.0)).run()
    assert r.status == "diverged" and r.failure_time == 0.0
    assert "exceeds the divergence limit 4" in r.message


def test_corrupt_fmu(tmp_path, build_test_fmu):
    good = build_test_fmu("LinearODE", 2).read_bytes()
    bad = tmp_path / "corrupt.fmu"
    bad.write_bytes(good[: len(good) // 2])          # truncated archive
    with pytest.raises(FMULoadError, match=r"corrupt\.fmu: not an FMU \(not a zip archive"):
        FMUComponent("plant", bad)
    garbage = tmp_path / "garbage.fmu"
    garbage.write_bytes(b"this is not a zip file")
    with pytest.raises(FMULoadError, match="not a zip archive"):
        FMUComponent("plant", garbage)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmu_without_binary_for_this_platform(tmp_path, build_test_fmu, fmi_version):
    """Neither a binary for this platform nor C sources to build one (an FMU with
    sources is built: tests/conformance/test_conformance_sources.py)."""
    fmu = tmp_path / "nobin.fmu"
    without_members(build_test_fmu("LinearODE", fmi_version), fmu, ("binaries/", "sources/"))
    with pytest.raises(FMULoadError) as exc:
        FMUComponent("plant", fmu)
    assert ("nobin.fmu: the FMU has no binary for this platform (linux64) and no C sources "
            "to build one from; it has: none") in str(exc.value)


SCENARIO = """
connections = ["src.y -> plant.u"]
[simulation]
stop = 0.02
step = 0.001
on_failure = "{on_failure}"
[components.src]
source = "constant"
value = 1.0
[components.plant]
fmu = "{fmu}"
parameters = {{ t_fail = 0.0105 }}
"""


@pytest.mark.parametrize("on_failure,status", [("error", "failed"), ("diverged", "diverged")])
def test_cli_failed_run_writes_partial_results_exit_1(tmp_path, build_test_fmu, capsys,
                                                      write_scenario, on_failure, status):
    fmu = build_test_fmu("StepError", 2)
    sc = write_scenario(SCENARIO.format(fmu=fmu, on_failure=on_failure))
    out = tmp_path / "out"
    assert main(["run", str(sc), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "fmi2DoStep returned Error at t = 0.01" in captured.err + captured.out
    data = read_csv(out / "result.csv")
    np.testing.assert_array_equal(data["time"], np.arange(11) * H)
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == status and meta["failure_time"] == 0.01
    assert "Traceback" not in captured.err


def test_cli_corrupt_fmu_exit_2(tmp_path, capsys, write_scenario):
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"PK\x03\x04 broken")
    sc = write_scenario(SCENARIO.format(fmu=bad, on_failure="error"))
    assert main(["run", str(sc), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.fmu" in err and "Traceback" not in err


PLANT_SCENARIO = """
connections = ["src.y -> plant.u"]
[simulation]
stop = 0.01
step = 0.001
[components.src]
source = "constant"
value = 1.0
[components.plant]
fmu = "TwoMassContact"
fmi_version = {fmi_version}
"""


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_cli_parameter_rejected_by_the_fmu_exit_2(tmp_path, capsys, write_scenario,
                                                  fmi_version):
    """The plant refuses m1 = -1 when leaving initialization: a user mistake (exit 2,
    one line naming the variable and value), not a failed run."""
    sc = write_scenario(PLANT_SCENARIO.format(fmi_version=fmi_version))
    out = tmp_path / "o"
    assert main(["run", str(sc), "--out", str(out),
                 "--set", "components.plant.parameters.m1=-1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"cosim: error: {sc}: components.plant: the FMU rejected its "
                          f"parameters or start values (fmi{fmi_version}ExitInitializationMode "
                          f"returned Error): ")
    assert "m1 = -1 kg: expected m1 > 0" in err


def test_parameter_rejected_by_the_fmu_is_a_user_error_and_a_step_failure(write_scenario):
    from cosim import load_scenario
    from cosim.errors import InitializationRejected, UserError

    sc = write_scenario(PLANT_SCENARIO.format(fmi_version=2))
    with pytest.raises(InitializationRejected) as info:
        load_scenario(sc, {"components.plant.parameters.c": -0.01}).run()
    assert isinstance(info.value, UserError) and isinstance(info.value, StepFailed)
    assert info.value.component == "plant" and info.value.time == 0.0
    # refused when set (c has min = 0 in the model description), before initialization
    assert str(info.value).startswith("plant: set c returned Error at t = 0; FMU log: ")
    assert "variable c (value reference 31): value -0.01 is outside [0, inf]" in str(info.value)
    assert len(info.value.result.data) == 0  # nothing was computed, nothing lost
