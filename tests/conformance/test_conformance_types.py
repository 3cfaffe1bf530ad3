"""Conformance: variable types at the component level (issue 9's breakages, each
reproduced here): typed ports as exact float64 signals, integer start values, String
parameters, FMI 3 arrays, Float32 ports, FMU-requested termination."""

from __future__ import annotations

import re

import numpy as np
import pytest

from all_types import run_all_types
from cosim.components.sources import Ramp, Step
from cosim.errors import ConfigError, FMUTerminated, SignalConversionError
from cosim.fmi.fmu_component import FMUComponent
from cosim.fmi.fmu_me import MEComponent
from cosim.fmi.fmu_signals import port_refusal
from cosim.master import Connection, Master, MasterOptions
from fmu_edits import edit_description


@pytest.mark.parametrize("interface", [FMUComponent, MEComponent])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_integer_and_boolean_ports_are_connected_and_recorded(conformance_fmu, fmi_version,
                                                              interface):
    """Integer and Boolean inputs and outputs are ports (they were neither connectable
    nor recordable); Model Exchange sets the discrete inputs in event mode (it failed:
    'can only be set ... in event mode')."""
    fmu = interface("f", conformance_fmu("AllTypes", fmi_version),
                    parameters={"k_int": 3, "invert": True}, start={"u_int": 2})
    assert fmu.input_names == ("u_real", "u_int", "u_bool", "u_level")
    assert fmu.output_names == ("y_real", "y_int", "y_bool", "y_count", "label_out",
                                "label_length", "y_level")
    assert fmu.input_start == {"u_real": 0.5, "u_int": 2.0, "u_bool": 0.0, "u_level": 1.0}
    r = run_all_types(fmu)
    kind = "Integer" if fmi_version == 2 else "Int32"
    assert r.metadata["signal_types"] == {
        "f.u_int": kind, "f.u_bool": "Boolean", "f.y_int": kind, "f.y_bool": "Boolean",
        "f.y_count": kind, "f.label_out": "String", "f.label_length": kind,
        "f.u_level": "Enumeration",
        "f.y_level": "Enumeration"}


def _enumeration_scenario(tmp_path, fmu, interface: str) -> pathlib.Path:  # noqa: F821
    """Three AllTypes: f driven by a Level step (low -> high at 0.45), g fed by f's
    Enumeration output, h with an unconnected Enumeration input started at 3 (high)."""
    path = tmp_path / "levels.toml"
    path.write_text(f"""connections = ["s.y -> f.u_level", "f.y_level -> g.u_level"]
[simulation]
stop = 1.0
step = 0.1
[components.s]
source = "step"
time = 0.45
initial = 1
final = 3
[components.f]
fmu = "{fmu}"
interface = "{interface}"
parameters = {{floor_level = 1}}
[components.g]
fmu = "{fmu}"
interface = "{interface}"
parameters = {{floor_level = 2}}
[components.h]
fmu = "{fmu}"
interface = "{interface}"
parameters = {{floor_level = 1}}
start = {{u_level = 3}}
[recording]
signals = ["f.u_level", "f.y_level", "g.u_level", "g.y_level", "h.y_level", "f.y_int",
           "f.y_bool", "f.y_real"]
""")
    return path


@pytest.mark.parametrize("interface", ["co-simulation", "model-exchange"])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_enumeration_ports_parameters_and_start_values_match_fmpy(conformance_fmu, tmp_path,
                                                                  fmi_version, interface):
    """Enumeration variables (FMI 2 ``SimpleType``, FMI 3 ``EnumerationType``, Level =
    low 1, medium 2, high 3): an Enumeration input connected to a source and to another
    FMU's Enumeration output, an Enumeration parameter and an integer start value ``3``
    from the scenario file (it was rejected as 3.0); recorded with their type, bit for
    bit ``fmpy.simulate_fmu`` on the same FMU fed the same inputs (through Model
    Exchange too: the Enumeration inputs are set in event mode; the model is algebraic,
    so both interfaces give the same values)."""
    import fmpy

    import cosim
    from cosim.fmi.fmu_description import describe_fmu

    fmu = conformance_fmu("AllTypes", fmi_version)
    text = describe_fmu(fmu)  # cosim info
    assert "enumeration Level: low = 1, medium = 2, high = 3" in text
    assert text.count("Enumeration (Level)") == 3
    r = cosim.load_scenario(_enumeration_scenario(tmp_path, fmu, interface)).run()
    t = r["time"]
    step = np.where(t >= 0.45, 3, 1)
    np.testing.assert_array_equal(r["f.u_level"], step)
    np.testing.assert_array_equal(r["g.y_level"], np.maximum(step, 2))
    np.testing.assert_array_equal(r["h.y_level"], np.full_like(t, 3.0))
    assert {k: v for k, v in r.metadata["signal_types"].items() if "level" in k} == {
        f"{c}.{p}": "Enumeration" for c in "fgh" for p in ("u_level", "y_level")}

    ref_h = fmpy.simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.1,
                              start_values={"floor_level": 1, "u_level": 3})
    assert ref_h["y_level"].dtype == (np.int32 if fmi_version == 2 else np.int64)
    np.testing.assert_array_equal(ref_h["time"], t)
    np.testing.assert_array_equal(r["h.y_level"], ref_h["y_level"].astype(float))
    # the connected pair: simulate_fmu records y(t_n) before it sets u(t_n), so the
    # chain is stepped by hand with fmpy's FMU classes (set f.u_level, get f.y_level,
    # set g.u_level, get g.y_level at each t_n, then both step)
    ref = _fmpy_level_chain(fmu, fmi_version, step, t)
    for name in ("f.y_level", "g.u_level", "g.y_level"):
        np.testing.assert_array_equal(r[name], ref[name], err_msg=name)


def _fmpy_level_chain(path, fmi_version: int, u_level, t) -> dict:
    """f (floor_level = 1) fed ``u_level``, g (floor_level = 2) fed f.y_level, through
    fmpy's FMU2Slave/FMU3Slave and its Integer/Int64 setters (an Enumeration's)."""
    import fmpy
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = fmpy.extract(str(path))
    fmus = []
    for name, floor in (("f", 1), ("g", 2)):
        fmu = (FMU2Slave if fmi_version == 2 else FMU3Slave)(
            guid=md.guid, unzipDirectory=unzip, instanceName=name,
            modelIdentifier=md.coSimulation.modelIdentifier)
        fmu.instantiate()
        set_, get = ((fmu.setInteger, fmu.getInteger) if fmi_version == 2
                     else (fmu.setInt64, fmu.getInt64))
        set_([vr["floor_level"]], [floor])
        if fmi_version == 2:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        fmus.append((fmu, set_, get))
    (f, set_f, get_f), (g, set_g, get_g) = fmus
    rows = []
    for n, tn in enumerate(t):
        set_f([vr["u_level"]], [int(u_level[n])])
        yf = get_f([vr["y_level"]])[0]
        set_g([vr["u_level"]], [yf])
        rows.append((yf, yf, get_g([vr["y_level"]])[0]))
        if n + 1 < len(t):
            for fmu in (f, g):
                fmu.doStep(tn, t[n + 1] - tn)
    for fmu, _, _ in fmus:
        fmu.terminate()
        fmu.freeInstance()
    columns = np.array(rows, dtype=float).T
    return dict(zip(("f.y_level", "g.u_level", "g.y_level"), columns, strict=True))


def test_integer_signals_are_plotted_as_steps(conformance_fmu):
    from cosim.results.plotting import signal_figure

    fmu = FMUComponent("f", conformance_fmu("AllTypes", 2))
    comps = [Ramp("r", slope=1.0), Step("n", time=0.45, initial=-4.0, final=7.0), fmu]
    conns = [Connection("r", "y", "f", "u_real"), Connection("n", "y", "f", "u_int")]
    r = Master(comps, conns, MasterOptions(stop=1.0, step=0.1)).run()
    fig = signal_figure({"run": r}, [["f.y_int"], ["f.y_real"]], title="types")
    (step_line,), (real_line,) = (ax.get_lines() for ax in fig.axes[:2])
    assert step_line.get_drawstyle() == "steps-post"
    assert real_line.get_drawstyle() == "default"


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
                              f"[-2147483648, 2147483647] (an exact {kind}) through "
                              f"'r.y -> f.u_int' (Float64 -> {kind}); convert = \"round\" "
                              f"on the connection rounds it")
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


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_string_parameter_is_encoded_once(conformance_fmu, fmi_version):
    """A String parameter reaches fmi2SetString/fmi3SetString (FMI 2 failed in Python:
    'bytes' object has no attribute 'encode'); AllTypes reports its length, and its
    String output (a port: a text code, cosim.components.text_signals) is what fmpy reads."""
    from cosim.components.text_signals import TEXTS

    plant = FMUComponent("p", conformance_fmu("AllTypes", fmi_version),
                         parameters={"label": "euler-1"})
    plant.setup(0.0)
    out = dict(zip(plant.output_names, plant.evaluate(), strict=True))
    vr = plant.info.variables["label_out"].valueReference
    assert out["label_length"] == 7.0
    assert [bytes(x).decode() if isinstance(x, bytes) else x
            for x in plant._fmu.getString([vr])] == ["euler-1"]
    assert TEXTS.value(out["label_out"]) == "euler-1"
    plant.terminate()
    with pytest.raises(ConfigError, match=r"'label' is of type String: expected a string"):
        FMUComponent("p", conformance_fmu("AllTypes", fmi_version), parameters={"label": 3})


def test_fmi3_arrays_are_ports_element_by_element(conformance_fmu):
    """Arrays (y = A u + b, A 2x3, u 3, b 2): the start value "1 2 3" of u gives the
    ports' start values (it was 'could not convert string to float: 1 2 3'); u[1..3]
    and y[1..2] are ports with y's declared dependency on u; parameters are lists."""
    A = np.array([[1.0, -2.0, 0.5], [3.0, 0.0, -1.0]])
    b = np.array([0.25, -4.0])
    plant = FMUComponent("p", conformance_fmu("Arrays", 3),
                         parameters={"A": A.ravel().tolist(), "b": b.tolist()})
    M = [f"M[{i},{j}]" for i in (1, 2) for j in (1, 2, 3)]
    assert plant.input_names == ("u[1]", "u[2]", "u[3]", *M)
    assert plant.output_names == ("y[1]", "y[2]", "w[1]", "w[2]", "w[3]",
                                  *[m.replace("M", "N") for m in M])
    assert plant.input_start == {"u[1]": 1.0, "u[2]": 2.0, "u[3]": 3.0, **dict(zip(
        M, [0.5, 0.25, 0.125, -1.0, -2.0, -4.0], strict=True))}
    assert plant.port_arrays["M"] == ((2, 3), tuple(M))
    assert plant.direct_feedthrough["y[2]"] == {"u[1]", "u[2]", "u[3]"}
    comps = [Ramp("r", slope=2.0), Step("s", time=0.35, final=-3.0), plant]
    conns = [Connection("r", "y", "p", "u[1]"), Connection("s", "y", "p", "u[3]")]
    r = Master(comps, conns, MasterOptions(stop=1.0, step=0.25)).run()
    t = r["time"]
    u = np.column_stack([2.0 * t, np.full_like(t, 2.0), np.where(t >= 0.35, -3.0, 0.0)])
    y = u @ A.T + b
    np.testing.assert_array_equal(r["p.y[1]"], y[:, 0])
    np.testing.assert_array_equal(r["p.y[2]"], y[:, 1])
    with pytest.raises(ConfigError, match=r"'b' is of type Float64 \(an array\): expected a "
                                          r"list of 2 values \(got 3.0\)"):
        FMUComponent("p", conformance_fmu("Arrays", 3), parameters={"b": 3.0})


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_connecting_a_string_is_a_one_line_error(conformance_fmu, fmi_version):
    """A String output is a port, but connects only to a String input: to a number it
    is a one-line error naming both variables and their types."""
    from cosim.components.mock import MockComponent
    from cosim.errors import ConnectionError_

    fmu = FMUComponent("f", conformance_fmu("AllTypes", fmi_version))
    with pytest.raises(ConnectionError_) as exc:
        Master([fmu, MockComponent("k")], [Connection("f", "label_out", "k", "u")],
               MasterOptions(stop=0.1, step=0.1))
    assert str(exc.value) == (
        "connections: 'f.label_out -> k.u': f.label_out is a String and k.u a Real: a "
        "String connects only to a String (got 'f.label_out -> k.u')")


def test_array_sized_by_a_structural_parameter_in_the_description_is_a_port(conformance_fmu,
                                                                           tmp_path):
    """Arrays' description edited so that u's size is the structural parameter n
    (``<Dimension valueReference=...>``, start 3): u[1..3] are ports again (they were
    left out: 'an array whose size is a structural parameter'), with their start values
    (the binary, which knows no n, is not run: SizedArrays runs such arrays)."""
    def edit(text):
        text = re.sub(r'(name="u".*?)<Dimension start="3" />',
                      r'\1<Dimension valueReference="90" />', text, count=1, flags=re.S)
        return text.replace("</ModelVariables>", '<UInt64 name="n" valueReference="90" '
                            'causality="structuralParameter" variability="fixed" start="3"/>'
                            '</ModelVariables>')

    fmu = edit_description(conformance_fmu("Arrays", 3), tmp_path / "sp.fmu", edit)
    plant = FMUComponent("p", fmu)
    assert plant.input_names[:3] == ("u[1]", "u[2]", "u[3]")
    assert [plant.input_start[f"u[{i}]"] for i in (1, 2, 3)] == [1.0, 2.0, 3.0]
    assert plant.port_arrays["u"] == ((3,), ("u[1]", "u[2]", "u[3]"))
    assert port_refusal(3, plant.info.variables["u"]) is None


def test_fmi3_types_are_exact_signals(conformance_fmu):
    """AllTypes3 (y = u + 1 in each FMI 3 type, with C wrap-around): Float32 through
    fmi3Get/SetFloat32 (Set Float64 was refused for a Float32), every integer type
    exact, Int64 up to 2**53; a UInt64 output of 2**53 + 1 is a one-line error; Binary
    (hex digits) and String parameters are set."""
    plant = FMUComponent("p", conformance_fmu("AllTypes3", 3), start={"u_u64": 41},
                         parameters={"blob": "01ff", "name": "abc"})
    assert plant.input_names == ("u_f32", "u_i8", "u_u8", "u_i16", "u_u16", "u_u32", "u_i64",
                                 "u_u64")
    plant.setup(0.0)
    var = plant.info.variables  # Binary and String parameters through fmpy
    assert plant._fmu.getBinary([var["blob_out"].valueReference]) == [b"\x02\x00"]
    assert plant._fmu.getString([var["name_out"].valueReference]) == ["cba"]
    u = np.array([0.1, -128, 255, 7, 65535, 2 ** 32 - 1, -2 ** 53, 2 ** 53 - 1], dtype=float)
    plant.set_inputs(u)
    y = plant.evaluate()
    expected = [float(np.float32(np.float32(0.1) + np.float32(1.0))), -127, 0, 8, 0, 0,
                -2 ** 53 + 1, 2 ** 53]
    np.testing.assert_array_equal(y[:8], expected)
    from cosim.components.text_signals import TEXTS  # ... and as ports (text codes)

    assert plant.output_names[8:] == ("blob_out", "name_out")
    assert [TEXTS.value(x) for x in y[8:]] == [b"\x02\x00", "cba"]
    u[-1] = 2 ** 53
    plant.set_inputs(u)
    with pytest.raises(SignalConversionError) as exc:
        plant.evaluate()
    assert str(exc.value) == ("p.y_u64 = 9007199254740993 at t = 0: expected an integer in "
                              "[0, 9007199254740992] (an exact UInt64)")
    u[1] = 128
    with pytest.raises(SignalConversionError, match=r"p.u_i8 = 128.0 at t = 0: expected an "
                                                    r"integer in \[-128, 127\]"):
        plant.set_inputs(u)
    plant.terminate()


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


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_toolchain_fmus_refuse_discrete_inputs_in_continuous_time_mode(conformance_fmu,
                                                                       fmi_version):
    """The toolchain's FMUs follow the standard: a discrete input is set in Event Mode,
    not in Continuous-Time Mode (what the Model Exchange wrapper now respects); after a
    model-requested termination a further doStep is an Error."""
    from fmpy.fmi1 import FMICallException

    from cosim.errors import StepFailed

    plant = MEComponent("p", conformance_fmu("AllTypes", fmi_version))
    plant.setup(0.0)  # leaves the FMU in Continuous-Time Mode
    vr = [plant.info.variables["u_int"].valueReference]
    setter = plant._fmu.setInteger if fmi_version == 2 else plant._fmu.setInt32
    with pytest.raises(FMICallException):
        setter(vr, [5])
    assert ("variable u_int (value reference 2) cannot be set in Continuous-Time Mode"
            in plant.recent_log())
    plant.terminate()
    stop = FMUComponent("e", conformance_fmu("EarlyStop", fmi_version))
    stop.setup(0.0)
    with pytest.raises(FMUTerminated):
        for k in range(10):
            stop.step(0.1 * k, 0.1)
    with pytest.raises(StepFailed) as exc:
        stop.step(stop._t, 0.1)
    assert "DoStep: the model terminated the simulation at t = 0.35" in exc.value.log
    stop.terminate()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_typed_csv_columns_read_back_by_fmpy_numpy_and_cosim_plot(conformance_fmu, tmp_path,
                                                                   fmi_version):
    """A recorded run with Integer, Boolean and Enumeration outputs, streamed to
    result.csv by ``cosim run``: integer and boolean cells are integer literals (``-12``,
    ``1``; not ``True``, which fmpy.util.read_csv cannot read), so fmpy's reader (it
    parses every column as float64) gives the values exactly, bit for bit
    fmpy.simulate_fmu's; a type-inferring reader (numpy.genfromtxt with dtype=None)
    reads them as integers; cosim plot's reader restores the FMI types from result.json
    and draws them as steps."""
    import fmpy
    import matplotlib.pyplot as plt
    from fmpy.util import read_csv

    from cosim.cli import main
    from cosim.cli.plot import load_runs
    from cosim.results.plotting import signal_figure

    fmu = conformance_fmu("AllTypes", fmi_version)
    start = {"u_int": -4, "u_bool": True, "u_level": 3, "u_real": 0.1}
    params = {"k_int": 3, "invert": False, "floor_level": 2}
    scenario = tmp_path / "typed.toml"
    scenario.write_text(
        f'[simulation]\nstop = 0.5\nstep = 0.1\n[components.f]\nfmu = "{fmu}"\n'
        f'start = {{u_int = -4, u_bool = true, u_level = 3, u_real = 0.1}}\n'
        f'parameters = {{k_int = 3, invert = false, floor_level = 2}}\n')
    assert main(["run", str(scenario), "--out", str(tmp_path / "out"), "--no-plots",
                 "--no-report"]) == 0
    csv = tmp_path / "out" / "result.csv"
    data = read_csv(csv)
    ref = fmpy.simulate_fmu(str(fmu), stop_time=0.5, output_interval=0.1,
                            start_values={**start, **params})
    outputs = ("y_real", "y_int", "y_bool", "y_count", "label_length", "y_level")
    assert data.dtype.names == ("time", *(f"f.{o}" for o in outputs))
    assert {data.dtype[n] for n in data.dtype.names} == {np.dtype(np.float64)}
    np.testing.assert_array_equal(data["time"], ref["time"])
    for o in outputs:
        np.testing.assert_array_equal(data[f"f.{o}"], ref[o].astype(float), err_msg=o)
    assert np.all(data["f.y_int"] == -12) and np.all(data["f.y_level"] == 3)
    first = csv.read_text().splitlines()[1].split(",")
    assert first[1:] == ["0.20000000000000001", "-12", "1", "-3", "5", "3"]
    inferred = np.genfromtxt(csv, delimiter=",", names=True, dtype=None, deletechars="",
                             encoding="utf-8")
    kinds = [inferred.dtype[k].kind for k in range(len(outputs) + 1)]
    assert kinds == ["f", "f", "i", "i", "i", "i", "i"]
    (run,) = load_runs([str(tmp_path / "out")])
    typed = run.result.data
    assert typed.dtype["f.y_bool"] == np.bool_ and typed.dtype["f.y_level"] == np.int64
    assert typed.dtype["f.y_int"] == np.int64 and typed.dtype["f.y_real"] == np.float64
    np.testing.assert_array_equal(typed["f.y_level"], ref["y_level"])
    np.testing.assert_array_equal(typed["f.y_bool"], ref["y_bool"])
    fig = signal_figure({"base": run.result}, [["f.y_level"], ["f.y_bool"], ["f.y_real"]])
    styles = [ax.get_lines()[0].get_drawstyle() for ax in fig.axes[:3]]
    assert styles == ["steps-post", "steps-post", "default"]
    plt.close(fig)
    assert main(["plot", str(tmp_path / "out"), "--out", str(tmp_path / "re.png")]) == 0
