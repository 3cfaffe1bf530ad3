"""FMU components: parameter checks, feedthrough from ModelStructure, logging, rollback,
input extrapolation, ``cosim info``."""

import logging

import numpy as np
import pytest

from cosim.cli import main
from cosim.components.sources import Constant
from cosim.errors import ConfigError, RollbackNotSupported
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from fmu_edits import edit_description, replace_in_description


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_ports_and_feedthrough_from_model_structure(build_test_fmu, fmi_version):
    ode = FMUComponent("p", build_test_fmu("LinearODE", fmi_version))
    ft = FMUComponent("f", build_test_fmu("Feedthrough", fmi_version))
    assert ode.input_names == ("u",) and ode.output_names == ("x",)
    assert ode.direct_feedthrough == {}              # state output: dependencies = itself
    assert ft.direct_feedthrough == {"y": frozenset({"u"})}  # no dependencies attribute
    assert ode.input_start == {"u": 0.0}


@pytest.mark.parametrize("params,key,words", [
    ({"nope": 1.0}, "components.p.parameters.nope", "has no variable 'nope'"),
    ({"x": 1.0}, "components.p.parameters.x", "causality 'output'; expected parameter"),
    ({"a": "fast"}, "components.p.parameters.a", "is of type Real"),
    ({"a": True}, "components.p.parameters.a", "is of type Real"),
])
def test_parameter_checks(build_test_fmu, params, key, words):
    with pytest.raises(ConfigError) as exc:
        FMUComponent("p", build_test_fmu("LinearODE", 2), parameters=params)
    assert exc.value.key == key and words in str(exc.value)


def test_start_value_of_input(build_test_fmu):
    p = FMUComponent("p", build_test_fmu("LinearODE", 2), start={"u": 2.0},
                     parameters={"a": 0.0})
    r = Master([p], [], MasterOptions(stop=0.1, step=0.01)).run()
    np.testing.assert_allclose(r["p.x"], 2.0 * r["time"], rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match="causality 'parameter'; expected input"):
        FMUComponent("p", build_test_fmu("LinearODE", 2), start={"a": 2.0})


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmu_log_goes_to_python_logging(build_test_fmu, caplog, fmi_version):
    """An invalid solver setting is refused when leaving initialization: the FMU's
    message reaches the logger cosim.fmu.<name> and the StepFailed message."""
    from cosim.errors import StepFailed

    p = FMUComponent("p", build_test_fmu("LinearODE", fmi_version),
                     parameters={"max_step": -1.0})
    with caplog.at_level(logging.DEBUG, logger="cosim.fmu.p"):
        with pytest.raises(StepFailed) as exc:
            Master([p], [], MasterOptions(stop=0.01, step=0.01)).run()
    assert exc.value.call == f"fmi{fmi_version}ExitInitializationMode"
    assert "max_step = -1" in exc.value.log
    records = [r for r in caplog.records if r.name == "cosim.fmu.p"]
    assert any(r.levelno == logging.ERROR and "max_step = -1" in r.getMessage()
               for r in records)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_rollback_reproduces_bit_for_bit(build_test_fmu, fmi_version):
    p = FMUComponent("p", build_test_fmu("LinearODE", fmi_version), parameters={"x0": 1.0})
    p.setup(0.0)
    try:
        p.set_inputs(np.array([0.5]))
        p.step(0.0, 0.1)
        saved = p.get_state()
        x_saved = p.evaluate()
        p.step(0.1, 0.1)
        x_a = p.evaluate()
        p.set_inputs(np.array([-3.0]))
        p.step(0.2, 0.1)
        p.set_state(saved)
        np.testing.assert_array_equal(p.evaluate(), x_saved)
        p.set_inputs(np.array([0.5]))
        p.step(0.1, 0.1)
        np.testing.assert_array_equal(p.evaluate(), x_a)
    finally:
        p.terminate()
        p.terminate()  # idempotent


def test_rollback_not_supported_is_typed():
    from cosim.components.component import Component

    class Plain(Component):
        name = "plain"

        def setup(self, t): ...
        def set_inputs(self, u): ...
        def evaluate(self): return np.zeros(0)
        def step(self, t, h): ...

    with pytest.raises(RollbackNotSupported, match="plain: Plain cannot save its state"):
        Plain().get_state()


def test_linear_extrapolation_refused_when_unsupported(build_test_fmu):
    with pytest.raises(ConfigError, match="cannot interpolate inputs"):
        FMUComponent("p", build_test_fmu("LinearODE", 2), input_extrapolation="linear")
    with pytest.raises(ConfigError, match="not supported for FMI 3.0"):
        FMUComponent("p", build_test_fmu("LinearODE", 3), input_extrapolation="linear")


def test_fmi_version_mismatch(build_test_fmu):
    with pytest.raises(ConfigError, match="is FMI 2.0"):
        FMUComponent("p", build_test_fmu("LinearODE", 2), fmi_version=3)


def test_cosim_info(build_test_fmu, capsys):
    assert main(["info", str(build_test_fmu("Feedthrough", 3))]) == 0
    out = capsys.readouterr().out
    assert "Feedthrough  (FMI 3.0 Co-Simulation" in out
    lines = {ln.split()[0]: ln for ln in out.splitlines()[1:] if ln.startswith("  ")}
    assert "input" in lines["u"] and "Float64" in lines["u"] and "Input" in lines["u"]
    assert "parameter" in lines["g"] and " 1 " in lines["g"] + " "
    assert "direct feedthrough: y <- {u}" in out


def test_cosim_info_missing_file_exit_2(tmp_path, capsys):
    assert main(["info", str(tmp_path / "none.fmu")]) == 2
    assert "no such FMU file" in capsys.readouterr().err


def test_two_fmus_with_same_binary_in_one_master(build_test_fmu):
    path = build_test_fmu("LinearODE", 2)
    p1 = FMUComponent("p1", path, parameters={"a": 1.0, "x0": 1.0})
    p2 = FMUComponent("p2", path, parameters={"a": 2.0, "x0": 1.0})
    r = Master([p1, p2, Constant("zero")], [Connection("zero", "y", "p1", "u"),
                                          Connection("zero", "y", "p2", "u")],
               MasterOptions(stop=0.5, step=0.05)).run()
    np.testing.assert_allclose(r["p1.x"], np.exp(-r["time"]), rtol=1e-7)
    np.testing.assert_allclose(r["p2.x"], np.exp(-2 * r["time"]), rtol=1e-7)


def test_linear_extrapolation_passes_slopes(build_test_fmu, monkeypatch):
    """No FMU of this repository can interpolate inputs, so the call is intercepted:
    the slopes (u_k - u_{k-1})/(t_k - t_{k-1}) (0 at the first step) reach
    fmi2SetRealInputDerivatives before each doStep."""
    path = build_test_fmu("LinearODE", 2)
    info = FMUComponent("p", path).info
    monkeypatch.setattr(info.md.coSimulation, "canInterpolateInputs", True)
    p = FMUComponent("p", path, input_extrapolation="linear")
    p.setup(0.0)
    seen = []

    def fake(instance, vr, n, order, values):
        seen.append((list(vr), list(order), list(values)))
        return 0

    try:
        p._f_deriv = fake
        for t, u in [(0.0, 1.0), (0.1, 3.0), (0.2, 2.5)]:
            p.set_inputs(np.array([u]))
            p.step(t, 0.1)
    finally:
        p.terminate()
    vr_u = info.variables["u"].valueReference
    assert [s[0] for s in seen] == [[vr_u]] * 3 and [s[1] for s in seen] == [[1]] * 3
    np.testing.assert_allclose([s[2][0] for s in seen], [0.0, 20.0, -5.0], rtol=1e-12)


def test_model_exchange_only_fmu_is_refused(tmp_path, build_test_fmu):
    import re

    from cosim.errors import FMULoadError

    src = build_test_fmu("LinearODE", 2)
    dst = tmp_path / "me_only.fmu"
    edit_description(src, dst, lambda t: re.sub(r"<CoSimulation.*?</CoSimulation>", "", t,
                                                flags=re.S))
    with pytest.raises(FMULoadError, match="me_only.fmu: LinearODE is a Model Exchange FMU only"):
        FMUComponent("p", dst)


def test_cosim_info_by_model_name(capsys):
    assert main(["info", "TwoMassContact", "--fmi-version", "3"]) == 0
    out = capsys.readouterr().out
    assert "TwoMassContact  (FMI 3.0 Co-Simulation" in out
    assert "direct feedthrough:" in out and "x1 <-" not in out  # states: no feedthrough


@pytest.mark.parametrize("version", [2, 3])
def test_cosim_info_constrained_arm(capsys, version):
    """The plant of Lian & Lin: lambda is the only output with direct feedthrough, from
    both torques; the master reads the same from the model structure."""
    from fmus.build import locate
    assert main(["info", "ConstrainedArm", "--fmi-version", str(version)]) == 0
    out = capsys.readouterr().out
    assert f"ConstrainedArm  (FMI {version}.0 Co-Simulation + Model Exchange" in out
    assert "direct feedthrough: lambda <- {tau1, tau2}\n" in out
    lines = {ln.split()[0]: ln.split() for ln in out.splitlines()[1:] if ln.startswith("  ")}
    assert lines["lambda"][1:2] + lines["lambda"][3:4] == ["output", "N/m"]
    assert lines["tau1"][1:5] == ["input", "Real" if version == 2 else "Float64", "N", "0"]
    assert lines["q2_0"][1:5] == ["parameter", "Real" if version == 2 else "Float64", "m", "0.1"]
    plant = FMUComponent("arm", locate("ConstrainedArm", version))
    assert {k: sorted(v) for k, v in plant.direct_feedthrough.items()} == \
        {"lambda": ["tau1", "tau2"]}


def test_feedthrough_override(build_test_fmu):
    path = build_test_fmu("Feedthrough", 2)
    assert FMUComponent("f", path, feedthrough={"y": []}).direct_feedthrough == {}
    with pytest.raises(ConfigError, match="has no output 'z'"):
        FMUComponent("f", path, feedthrough={"z": []})
    with pytest.raises(ConfigError, match="has no input 'v'"):
        FMUComponent("f", path, feedthrough={"y": ["v"]})


def test_feedthrough_override_in_scenario_removes_evaluation(write_scenario, build_test_fmu):
    """TimeEvent's discrete output y declares no dependencies (so it depends on u);
    overriding that removes the second evaluation of the plant."""
    import cosim

    text = """
connections = ["plant.x -> ctrl.u", "ctrl.y -> plant.u"]
[simulation]
stop = 0.01
step = 0.001
[components.plant]
fmu = "{fmu}"
{extra}
[components.ctrl]
class = "cosim.components.mock:MockComponent"
sample_period = 0.002
parameters = {{a = -1.0}}
"""
    fmu = build_test_fmu("TimeEvent", 2)
    plain = cosim.load_scenario(write_scenario(text.format(fmu=fmu, extra="")))
    assert plain.build_master().evaluation_order == [["plant"], ["ctrl"], ["plant"]]
    fixed = cosim.load_scenario(write_scenario(
        text.format(fmu=fmu, extra="feedthrough = {y = []}"), "b.toml"))
    assert fixed.build_master().evaluation_order == [["plant"], ["ctrl"]]
    np.testing.assert_array_equal(fixed.run().data, plain.run().data)


def test_parameter_is_set_with_the_setter_of_its_declared_type(two_mass_fmu, tmp_path):
    """An FMI 3 Int16 parameter is set with fmi3SetInt16 (the setters of every FMI 3
    type are used; a model description declaring Int16 over the binary's Int32 makes the
    binary refuse it, which shows which setter was called); a fractional value for it is
    a ConfigError naming the key when the component is built."""

    from cosim.errors import InitializationRejected

    src, fmu = two_mass_fmu[3], tmp_path / "int16.fmu"
    replace_in_description(src, fmu, '<Int32 name="contact_model"',
                           '<Int16 name="contact_model"')
    with pytest.raises(ConfigError) as exc:
        FMUComponent("p", fmu, parameters={"contact_model": 2.5})
    assert exc.value.key == "components.p.parameters.contact_model"
    assert "'contact_model' is of type Int16: expected an integer (got 2.5)" in str(exc.value)
    plant = FMUComponent("p", fmu, parameters={"contact_model": 2})
    with pytest.raises(InitializationRejected, match="set contact_model returned Error") as exc:
        plant.setup(0.0)
    assert ("fmi3SetInt16: variable contact_model (value reference 32) is of type "
            "Integer/Int32, not Int16." in exc.value.log)
    plant.terminate()
