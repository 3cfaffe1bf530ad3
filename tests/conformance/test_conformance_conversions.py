"""Conformance: conversions between port types only where they are exact or where the
connection asks for them (``convert = "round"``), and whole-array connections.

* A Float32 input (FMI 3) takes a source whose declared type converts exactly (Float32,
  Int8..UInt16, Boolean); a Float64 source is refused when the master is made (it was
  rounded silently), unless ``convert = "round"``.
* An integer input checks every value when it is set: the first non-integral value
  stops the run at its time, naming the connection and the types; ``convert =
  "round"`` rounds to the nearest integer (ties to even), out of range stays an error.
"""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim.components.sources import Constant, Ramp
from cosim.errors import ConfigError, ConversionError, SignalConversionError
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions

OPTS = MasterOptions(stop=1.0, step=0.25)


def _all_types3(conformance_fmu, name: str, **kw) -> FMUComponent:
    return FMUComponent(name, conformance_fmu("AllTypes3", 3), **kw)


def test_a_float64_into_a_float32_input_is_refused_when_the_master_is_made(conformance_fmu):
    comps = [Ramp("r", slope=0.1), _all_types3(conformance_fmu, "p")]
    with pytest.raises(ConversionError) as exc:
        Master(comps, [Connection("r", "y", "p", "u_f32")], OPTS)
    assert str(exc.value) == (
        "connections: 'r.y -> p.u_f32': a Float64 into a Float32 input is not exact (a "
        "float32 holds 24 bits of mantissa); set convert = \"round\" on the connection to "
        "round each value to the nearest float32 (got 'r.y -> p.u_f32')")
    comps = [_all_types3(conformance_fmu, "a"), _all_types3(conformance_fmu, "b")]
    with pytest.raises(ConversionError, match=r"'a.y_u32 -> b.u_f32': a UInt32 into a "
                                              r"Float32 input is not exact"):
        Master(comps, [Connection("a", "y_u32", "b", "u_f32")], OPTS)


def test_exact_and_rounded_float32_connections(conformance_fmu):
    """Float32 -> Float32 and Int16 -> Float32 connect as they are; Float64 -> Float32
    with convert = "round" is rounded to the nearest float32 (ties to even, as the
    C conversion): the outputs are the float32 sums bit for bit."""
    f32 = np.float32
    comps = [Ramp("r", slope=0.1), _all_types3(conformance_fmu, "a"),
             _all_types3(conformance_fmu, "b"), _all_types3(conformance_fmu, "c")]
    conns = [Connection("r", "y", "a", "u_f32", convert="round"),
             Connection("a", "y_f32", "b", "u_f32"), Connection("a", "y_i16", "c", "u_f32")]
    r = Master(comps, conns, OPTS).run()
    t = r["time"]
    a = (f32(0.1 * t) + f32(1)).astype(f32)
    np.testing.assert_array_equal(r["a.y_f32"], a.astype(float))
    np.testing.assert_array_equal(r["b.y_f32"], (a + f32(1)).astype(float))
    # a.y_i16 = -300 + 1 (its start value plus one), exactly a float32
    np.testing.assert_array_equal(r["c.y_f32"], np.full_like(t, -299.0 + 1.0))
    assert 0.1 * t[1] != r["a.y_f32"][1] - 1  # the rounding did happen


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_rounding_into_an_integer_input(conformance_fmu, fmi_version):
    """convert = "round": 0, 0.25, 0.5, 0.75, 1 -> 0, 0, 0, 1, 1 (ties to even) into
    Integer u_int (y_int = 2 u_int) and 0.7 -> 1 into Boolean u_bool; a value out of the
    type's range (with or without rounding) stays a one-line error naming the
    connection and saying how to limit it."""
    path = conformance_fmu("AllTypes", fmi_version)
    comps = [Ramp("r", slope=1.0), Constant("b", value=0.7), FMUComponent("f", path)]
    conns = [Connection("r", "y", "f", "u_int", convert="round"),
             Connection("b", "y", "f", "u_bool", convert="round")]
    r = Master(comps, conns, OPTS).run()
    np.testing.assert_array_equal(r["f.y_int"], [0, 0, 0, 2, 2])
    np.testing.assert_array_equal(r["f.y_bool"], np.zeros(5))  # invert = true by default
    kind = "Integer" if fmi_version == 2 else "Int32"
    for convert in ("exact", "round"):  # out of range: refused either way
        comps = [Constant("c", value=3e9), FMUComponent("f", path)]
        with pytest.raises(SignalConversionError) as exc:
            Master(comps, [Connection("c", "y", "f", "u_int", convert=convert)], OPTS).run()
        assert str(exc.value) == (
            f"f.u_int = 3000000000.0 at t = 0: expected an integer in [-2147483648, "
            f"2147483647] (an exact {kind}) through 'c.y -> f.u_int' (Float64 -> {kind}); "
            f"limit it with saturation = [lo, hi] on the connection")


def _scenario(tmp_path, fmu, connection: str):
    path = tmp_path / "s.toml"
    path.write_text(f"connections = [{connection}]\n[simulation]\nstop = 1.0\nstep = 0.25\n"
                    f"[components.r]\nsource = \"ramp\"\nslope = 0.1\n"
                    f"[components.p]\nfmu = \"{fmu}\"\n")
    return path


def test_convert_in_a_scenario_file(conformance_fmu, tmp_path, capsys):
    """``convert = "round"`` on a connection table; without it the Float32 refusal is
    raised when the scenario is loaded, naming the file and the connection; another
    value is a one-line error."""
    fmu = conformance_fmu("AllTypes3", 3)
    ok = _scenario(tmp_path, fmu, '{from = "r.y", to = "p.u_f32", convert = "round"}')
    r = cosim.load_scenario(ok).run()
    np.testing.assert_array_equal(
        r["p.y_f32"], (np.float32(0.1 * r["time"]) + np.float32(1)).astype(float))
    refused = _scenario(tmp_path, fmu, '"r.y -> p.u_f32"')
    with pytest.raises(ConversionError) as exc:
        cosim.load_scenario(refused)
    assert str(exc.value).startswith(f"{refused}: connections[0]: 'r.y -> p.u_f32': a "
                                     f"Float64 into a Float32 input is not exact")
    from cosim.cli import main

    assert main(["run", str(refused), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"cosim: error: {exc.value}"
    bad = _scenario(tmp_path, fmu, '{from = "r.y", to = "p.u_f32", convert = "floor"}')
    with pytest.raises(ConfigError) as exc:
        cosim.load_scenario(bad)
    assert str(exc.value) == (f"{bad}: connections[0].convert: expected \"exact\" or "
                              f"\"round\" (got 'floor')")
    with pytest.raises(ConfigError) as exc:  # the same check in the Python API
        Connection("r", "y", "p", "u_f32", convert="floor")
    assert str(exc.value) == "connections.convert: expected \"exact\" or \"round\" (got 'floor')"


def _arrays_by_hand(path, stop: float, step: float) -> dict:
    """Two Arrays FMUs stepped by hand with fmpy: at each t_n set a.u[1] = 0.5 t_n (the
    rest of a's inputs keep their start values), get a.w and a.N, set b.u = a.w and
    b.M = a.N (whole arrays, one fmi3SetFloat64 each), get b.y and b.N, step both."""
    import fmpy
    from fmpy.fmi3 import FMU3Slave

    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = fmpy.extract(str(path))
    fmus = []
    for name in ("a", "b"):
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip, instanceName=name,
                        modelIdentifier=md.coSimulation.modelIdentifier)
        fmu.instantiate()
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        fmus.append(fmu)
    a, b = fmus
    u_a = [1.0, 2.0, 3.0]  # a's start values
    rows = []
    n_steps = int(round(stop / step))
    for n in range(n_steps + 1):
        t = n * step
        u_a[0] = 0.5 * t
        a.setFloat64([vr["u"]], u_a)
        w = a.getFloat64([vr["w"]], nValues=3)
        N = a.getFloat64([vr["N"]], nValues=6)
        b.setFloat64([vr["u"]], w)
        b.setFloat64([vr["M"]], N)
        rows.append([t, *b.getFloat64([vr["y"]], nValues=2), *b.getFloat64([vr["N"]], nValues=6)])
        if n < n_steps:
            for fmu in fmus:
                fmu.doStep(t, (n + 1) * step - t)
    for fmu in fmus:
        fmu.terminate()
        fmu.freeInstance()
    cols = np.array(rows).T
    names = ["time", "b.y[1]", "b.y[2]"] + [f"b.N[{i},{j}]" for i in (1, 2) for j in (1, 2, 3)]
    return dict(zip(names, cols, strict=True))


def test_whole_array_connections_match_a_hand_written_fmpy_loop(conformance_fmu, tmp_path):
    """``a.w -> b.u`` (3-vectors) and ``a.N -> b.M`` (2x3 matrices) written with the
    arrays' names alone are their element connections; recording ``b.N`` records each
    element as ``b.N[i,j]``; bit for bit a hand-written fmpy loop that sets the arrays
    whole."""
    fmu = conformance_fmu("Arrays", 3)
    path = tmp_path / "arrays.toml"
    path.write_text(f"""connections = ["r.y -> a.u[1]", "a.w -> b.u", "a.N -> b.M"]
[simulation]
stop = 1.0
step = 0.1
[components.r]
source = "ramp"
slope = 0.5
[components.a]
fmu = "{fmu}"
[components.b]
fmu = "{fmu}"
[recording]
signals = ["b.y", "b.N"]
""")
    r = cosim.load_scenario(path).run()
    ref = _arrays_by_hand(fmu, 1.0, 0.1)
    assert r.names == tuple(ref)
    for name, column in ref.items():
        np.testing.assert_array_equal(r[name], column, err_msg=name)
    A = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])  # b.N = A .* (A .* M0), M0 a's start
    M0 = np.array([[0.5, 0.25, 0.125], [-1.0, -2.0, -4.0]])
    np.testing.assert_array_equal(r["b.N[2,3]"], np.full(11, A[1, 2] ** 2 * M0[1, 2]))


@pytest.mark.parametrize("src,dst,message", [
    ("a.y", "b.u", "a.y is [2] and b.u is [3]; connect arrays of the same shape, or element "
                   "by element (a.y[1] -> b.u[1], ...)"),
    ("a.N", "b.u", "a.N is [2, 3] and b.u is [3]; connect arrays of the same shape, or "
                   "element by element (a.N[1,1] -> b.u[1], ...)"),
    ("a.w", "b.u[1]", "a.w is [3] and b.u[1] is a scalar; connect arrays of the same shape, "
                      "or element by element (a.w[1] -> b.u[1], ...)"),
])
def test_an_array_connection_of_other_shapes_is_a_one_line_error(conformance_fmu, src, dst,
                                                                 message):
    from cosim.errors import ConnectionError_

    comps = [FMUComponent(n, conformance_fmu("Arrays", 3)) for n in "ab"]
    (s, sp), (d, dp) = src.split(".", 1), dst.split(".", 1)
    with pytest.raises(ConnectionError_) as exc:
        Master(comps, [Connection(s, sp, d, dp)], OPTS)
    assert str(exc.value) == (f"connections: '{src} -> {dst}': the shapes differ: {message} "
                              f"(got '{src} -> {dst}')")
    with pytest.raises(ConnectionError_, match=r"component 'a' has no output 'M'"):
        Master(comps, [Connection("a", "M", "b", "M")], OPTS)  # a.M is an input
