"""Conformance: variable types at the component level (issue 9's breakages, each
reproduced here): typed ports as exact float64 signals, integer start values, String
parameters, FMI 3 arrays, Float32 ports, FMU-requested termination."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from cosim.errors import ConfigError, FMUTerminated, InitializationRejected, SignalConversionError
from cosim.fmu_component import FMUComponent
from cosim.fmu_me import MEComponent
from cosim.fmu_signals import port_refusal
from cosim.master import Connection, Master, MasterOptions
from cosim.sources import Ramp, Step


def _edit_description(src, dst, edit):
    """Copy the FMU ``src`` to ``dst`` with ``edit(text) -> text`` applied to its model
    description (the binary is unchanged: what it refuses shows which calls were made)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dst


@pytest.mark.parametrize("interface", [FMUComponent, MEComponent])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_integer_and_boolean_ports_are_connected_and_recorded(conformance_fmu, fmi_version,
                                                              interface):
    """Integer and Boolean inputs and outputs are ports (they were neither connectable
    nor recordable); Model Exchange sets the discrete inputs in event mode (it failed:
    'can only be set ... in event mode')."""
    fmu = interface("f", conformance_fmu("AllTypes", fmi_version),
                    parameters={"k_int": 3, "invert": True}, start={"u_int": 2})
    assert fmu.input_names == ("u_real", "u_int", "u_bool")
    assert fmu.output_names == ("y_real", "y_int", "y_bool", "y_count")
    assert fmu.input_start == {"u_real": 0.5, "u_int": 2.0, "u_bool": 0.0}
    comps = [Ramp("r", slope=1.0), Step("n", time=0.45, initial=-4.0, final=7.0),
             Step("b", time=0.25, initial=0.0, final=1.0), fmu]
    conns = [Connection("r", "y", "f", "u_real"), Connection("n", "y", "f", "u_int"),
             Connection("b", "y", "f", "u_bool")]
    r = Master(comps, conns, MasterOptions(stop=1.0, step=0.1)).run()
    t = r["time"]
    u_int = np.where(t >= 0.45, 7.0, -4.0)
    u_bool = (t >= 0.25).astype(float)
    np.testing.assert_array_equal(r["f.y_real"], 2.0 * t)
    np.testing.assert_array_equal(r["f.y_int"], 3 * u_int)
    np.testing.assert_array_equal(r["f.y_bool"], 1.0 - u_bool)
    np.testing.assert_array_equal(r["f.y_count"], u_int + u_bool)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_a_value_an_integer_input_cannot_hold_is_a_one_line_error(conformance_fmu,
                                                                  fmi_version):
    fmu = FMUComponent("f", conformance_fmu("AllTypes", fmi_version))
    comps = [Ramp("r", slope=1.0), fmu]
    with pytest.raises(SignalConversionError) as exc:
        Master(comps, [Connection("r", "y", "f", "u_int")],
               MasterOptions(stop=1.0, step=0.25)).run()
    kind = "Integer" if fmi_version == 2 else "Int32"
    assert str(exc.value) == (f"f.u_int = 0.25 at t = 0.25: expected an integer in "
                              f"[-2147483648, 2147483647] (an exact {kind})")
    np.testing.assert_array_equal(exc.value.result["time"], [0.0])


def test_integer_start_value_from_a_scenario(conformance_fmu, tmp_path):
    """``u_int = 2`` in a scenario file is an Integer start value (it was rejected as
    2.0); ``2.5`` is a one-line error naming the file, the key and the value."""
    import cosim

    fmu = conformance_fmu("AllTypes", 2)
    text = ('[simulation]\nstop = 0.2\nstep = 0.1\n[components.f]\nfmu = "{fmu}"\n'
            '[components.f.start]\nu_int = {v}\n[components.f.parameters]\nk_int = 4\n')
    good = tmp_path / "good.toml"
    good.write_text(text.format(fmu=fmu, v="2"))
    r = cosim.load_scenario(good).run()
    np.testing.assert_array_equal(r["f.y_int"], [8.0, 8.0, 8.0])
    bad = tmp_path / "bad.toml"
    bad.write_text(text.format(fmu=fmu, v="2.5"))
    with pytest.raises(ConfigError) as exc:
        cosim.load_scenario(bad).build_master()
    assert str(exc.value) == (f"{bad}: components.f.start.u_int: 'u_int' is of type Integer: "
                              f"expected an integer (got 2.5)")


def test_string_parameter_is_encoded_once(conformance_fmu, tmp_path):
    """An FMI 2 String parameter reaches fmi2SetString (it failed in Python: 'bytes'
    object has no attribute 'encode').  The model description declares a String the
    binary does not have, so the binary's refusal shows the call was made."""
    fmu = _edit_description(conformance_fmu("AllTypes", 2), tmp_path / "s.fmu", lambda t: t.replace(
        "</ModelVariables>",
        '<ScalarVariable name="solverType" valueReference="50" causality="parameter" '
        'variability="fixed"><String start="cvode"/></ScalarVariable></ModelVariables>'))
    plant = FMUComponent("p", fmu, parameters={"solverType": "euler"})
    with pytest.raises(InitializationRejected) as exc:
        plant.setup(0.0)
    plant.terminate()
    assert exc.value.call == "set solverType"
    assert "fmi2SetString: unknown value reference 50" in exc.value.log
    with pytest.raises(ConfigError, match=r"'solverType' is of type String: expected a string"):
        FMUComponent("p", fmu, parameters={"solverType": 3})


def test_fmi3_array_start_values_and_ports(conformance_fmu, tmp_path):
    """An FMI 3 array input with start "1 2 3" does not break the component (it was
    'could not convert string to float'); it is not a port, with a one-line reason; an
    array parameter takes a list of its size."""
    fmu = _edit_description(conformance_fmu("AllTypes", 3), tmp_path / "a.fmu", lambda t: t.replace(
        "</ModelVariables>",
        '<Float64 name="arr" valueReference="60" causality="input" start="1 2 3">'
        '<Dimension start="3"/></Float64>'
        '<Float64 name="gains" valueReference="61" causality="parameter" '
        'variability="fixed" start="1 1"><Dimension start="2"/></Float64></ModelVariables>'))
    plant = FMUComponent("p", fmu)
    assert "arr" not in plant.input_names and plant.input_names[0] == "u_real"
    assert port_refusal(3, plant.info.variables["arr"]) == (
        "'arr' is an array variable; the master carries scalar numeric signals (Float64, "
        "Float32, Int8, UInt8, Int16, UInt16, Int32, UInt32, Int64, UInt64, Enumeration, "
        "Boolean) only")
    with pytest.raises(ConfigError, match=r"'gains' is of type Float64 \(an array\): expected "
                                          r"a list of 2 values \(got 3.0\)"):
        FMUComponent("p", fmu, parameters={"gains": 3.0})
    plant = FMUComponent("p", fmu, parameters={"gains": [2.0, 3.0]})
    with pytest.raises(InitializationRejected) as exc:
        plant.setup(0.0)
    plant.terminate()
    assert "fmi3SetFloat64: nValues = 2 but nValueReferences = 1" in exc.value.log


def test_fmi3_float32_port_uses_the_float32_getter(conformance_fmu, tmp_path):
    """A Float32 output is read with fmi3GetFloat32 (fmi3GetFloat64 was called: 'Get
    Float64 is not allowed').  The binary's y_real is a Float64, so the Float32 call is
    refused by value reference, which shows the getter used."""
    fmu = _edit_description(conformance_fmu("AllTypes", 3), tmp_path / "f32.fmu",
                            lambda t: t.replace('<Float64 name="y_real"', '<Float32 name="y_real"'))
    plant = FMUComponent("p", fmu)
    assert plant.output_names[0] == "y_real"
    plant.setup(0.0)
    with pytest.raises(Exception) as exc:
        plant.evaluate()
    plant.terminate()
    assert exc.value.call == "fmi3GetFloat32"
    assert "fmi3GetFloat32: unknown value reference 7" in exc.value.log


@pytest.mark.parametrize("interface", [FMUComponent, MEComponent])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmu_requested_termination(conformance_fmu, fmi_version, interface):
    """EarlyStop asks to terminate when x = u t reaches x_stop = 0.35: FMUTerminated at
    that time (within the event location's 1e-12 s), with the outputs there; the FMU
    terminates cleanly afterwards."""
    plant = interface("p", conformance_fmu("EarlyStop", fmi_version),
                      **({"integrator": {"rtol": 1e-10, "atol": 1e-12}}
                         if interface is MEComponent else {}))
    plant.setup(0.0)
    with pytest.raises(FMUTerminated) as exc:
        for k in range(10):
            plant.step(0.1 * k, 0.1)
    assert k == 3 and exc.value.status == "terminateSimulation"
    assert abs(exc.value.time - 0.35) < 1e-12
    assert abs(plant.evaluate()[0] - 0.35) < 1e-12
    plant.terminate()
