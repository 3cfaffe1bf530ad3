"""Conformance: String (FMI 2 and 3) and Binary (FMI 3) variables as ports.

Texts (s_out = s_in + "!", n = len(s_in), word = "low" / 'high, "quoted"' by time) and
Binaries (b_out = b_in + 1 per byte): a text output connected to a text input, start
values, recording and the result CSV, value for value with a hand-written fmpy loop
making the same calls (fmpy's simulate_fmu records no String or Binary variables).
"""

from __future__ import annotations

import csv
import logging

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

import cosim
from cosim.errors import ConfigError, ConnectionError_
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.master.effects import EffectConfig
from cosim.results.recording import RecordOptions
from cosim.results.run_result import read_csv, write_csv


def _slave(path, name):
    md = read_model_description(path)
    cls = FMU2Slave if md.fmiVersion == "2.0" else FMU3Slave
    fmu = cls(guid=md.guid, unzipDirectory=extract(path),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    if md.fmiVersion == "2.0":
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def _text(x):
    return x.decode() if isinstance(x, bytes) else x


def _fmpy_chain(path, start_a, get, set_, names, steps=10, h=0.1, value=_text):
    """a.out -> b.in by hand (a first, then b, then both step), recording b's and a's
    outputs ``names`` at each point."""
    a, vra = _slave(path, "a")
    b, vrb = _slave(path, "b")
    set_(a, [vra[start_a[0]]], [start_a[1]])
    for fmu in (a, b):
        fmu.exitInitializationMode()
    rows = []
    for n in range(steps + 1):
        t = n * h
        y = get(a, [vra[names["a_out"]]])[0]
        set_(b, [vrb[names["b_in"]]], [y])
        rows.append((value(y), value(get(b, [vrb[names["b_out"]]])[0])))
        if n < steps:
            a.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            b.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    for fmu in (a, b):
        fmu.terminate()
        fmu.freeInstance()
    return rows


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_string_ports_are_connected_recorded_and_written(conformance_fmu, fmi_version,
                                                         tmp_path):
    """a.word -> b.s_in: b.s_out and b.n follow the text a.word, value for value with
    the hand-written fmpy loop; a start value of a String input; the streamed CSV holds
    the texts quoted (RFC 4180: the quotes of the comma text doubled), is the file
    write_csv gives, and reads back (cosim.results.run_result.read_csv, Python's csv);
    fmpy.util.read_csv reads every field as a number and cannot read it."""
    path = conformance_fmu("Texts", fmi_version)
    doc = {"simulation": {"stop": 1.0, "step": 0.1},
           "components": {"a": {"fmu": str(path), "start": {"s_in": "xyz"}},
                          "b": {"fmu": str(path)}},
           "connections": ["a.word -> b.s_in"],
           "recording": {"signals": ["a.word", "a.s_out", "a.n", "b.s_in", "b.s_out",
                                     "b.n"]}}
    r = cosim.Scenario.from_dict(doc).run(tmp_path / "out", plots=False)
    t = r["time"]
    low = (t % 1.0) < 0.5 - 1e-9
    word = np.where(low, "low", 'high, "quoted"')
    assert list(r["a.word"]) == list(word) and list(r["b.s_in"]) == list(word)
    assert list(r["b.s_out"]) == [w + "!" for w in word]
    np.testing.assert_array_equal(r["b.n"], [len(w) for w in word])
    assert set(r["a.s_out"]) == {"xyz!"} and set(r["a.n"]) == {3.0}
    set_ = (lambda f, vr, v: f.setString(vr, [_text(x) for x in v]))  # FMI 2 gets bytes
    ref = _fmpy_chain(path, ("s_in", "xyz"), lambda f, vr: f.getString(vr), set_,
                      {"a_out": "word", "b_in": "s_in", "b_out": "s_out"})
    assert [(a, b) for a, b in zip(r["a.word"], r["b.s_out"], strict=True)] == ref
    assert r.metadata["signal_types"]["b.s_out"] == "String"
    streamed = (tmp_path / "out" / "result.csv").read_bytes()
    write_csv(tmp_path / "again.csv", r.data)
    assert (tmp_path / "again.csv").read_bytes() == streamed
    assert b'"high, ""quoted"""' in streamed
    back = read_csv(tmp_path / "out" / "result.csv", r.metadata["signal_types"])
    assert back.dtype == r.data.dtype
    for name in r.names:
        assert list(back[name]) == list(r[name]), name
    with open(tmp_path / "out" / "result.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[6][rows[0].index("a.word")] == 'high, "quoted"'
    from fmpy.util import read_csv as fmpy_read_csv

    with pytest.raises(ValueError):
        fmpy_read_csv(str(tmp_path / "out" / "result.csv"))


def test_binary_ports_are_connected_and_recorded_as_hex(conformance_fmu, tmp_path):
    """a.b_out -> b.b_in (Binary, FMI 3): b_out = b_in + 1 per byte twice over, from the
    start value 00ff of a.b_in; bytes in the result, hex digits in the CSV; value for
    value with the hand-written fmpy loop."""
    path = conformance_fmu("Binaries", 3)
    a = FMUComponent("a", path, start={"b_in": "00ff"})
    b = FMUComponent("b", path)
    r = Master([a, b], [Connection("a", "b_out", "b", "b_in")],
               MasterOptions(stop=1.0, step=0.1, recording=RecordOptions(
                   signals=("a.b_out", "a.size", "b.b_out", "b.size")))).run()
    assert set(r["a.b_out"]) == {b"\x01\x00"} and set(r["b.b_out"]) == {b"\x02\x01"}
    np.testing.assert_array_equal(r["b.size"], 2.0)
    ref = _fmpy_chain(path, ("b_in", b"\x00\xff"), lambda f, vr: f.getBinary(vr),
                      lambda f, vr, v: f.setBinary(vr, v),
                      {"a_out": "b_out", "b_in": "b_in", "b_out": "b_out"},
                      value=bytes)
    assert [(x, y) for x, y in zip(r["a.b_out"], r["b.b_out"], strict=True)] == ref
    r.write(tmp_path)
    text = (tmp_path / "result.csv").read_text()
    assert text.splitlines()[:2] == ['"time","a.b_out","a.size","b.b_out","b.size"',
                                     '0,"0100",2,"0201",2']
    back = read_csv(tmp_path / "result.csv", r.metadata["signal_types"])
    assert list(back["b.b_out"]) == list(r["b.b_out"])


def test_text_ports_are_checked_when_the_master_is_built(conformance_fmu):
    """A String connects only to a String, a Binary only to a Binary; noise,
    quantization and saturation are refused on a text connection (a delay is not);
    process isolation refuses text ports: one line each."""
    texts = FMUComponent("t", conformance_fmu("Texts", 3))
    bins = FMUComponent("b", conformance_fmu("Binaries", 3))
    opts = MasterOptions(stop=0.1, step=0.1)
    with pytest.raises(ConnectionError_) as exc:
        Master([texts, bins], [Connection("t", "word", "b", "b_in")], opts)
    assert str(exc.value) == ("connections: 't.word -> b.b_in': t.word is a String and "
                              "b.b_in a Binary: a String connects only to a String (got "
                              "'t.word -> b.b_in')")
    f32 = FMUComponent("f", conformance_fmu("AllTypes3", 3))
    with pytest.raises(ConnectionError_, match="t.word is a String and f.u_f32 a Float32"):
        Master([texts, f32], [Connection("t", "word", "f", "u_f32")], opts)
    t2 = FMUComponent("u", conformance_fmu("Texts", 3))
    with pytest.raises(ConnectionError_, match="noise, quantization and saturation apply "
                                               "to numbers"):
        Master([texts, t2], [Connection("t", "word", "u", "s_in", effects=EffectConfig(noise_std=0.1))], opts)
    r = Master([texts, t2], [Connection("t", "word", "u", "s_in",
                                        effects=EffectConfig(delay_steps=1))],
               MasterOptions(stop=1.0, step=0.1,
                             recording=RecordOptions(signals=("u.s_out",)))).run()
    # one step late: the start value "a" at t = 0; word changes at 0.5, arrives at 0.6
    assert list(r["u.s_out"][:2]) == ["a!", "low!"]
    assert list(r["u.s_out"][5:7]) == ["low!", 'high, "quoted"!']
    from cosim.fmi.isolation import ProcessIsolated

    with pytest.raises(ConfigError, match="not carried across process isolation"):
        ProcessIsolated(FMUComponent("p", conformance_fmu("Texts", 2)))


def test_text_signals_are_not_plotted(conformance_fmu, caplog):
    """Texts are recorded when named (by default every numeric output is); a figure of
    a String and a numeric signal draws the number and says which text signals it left
    out; the report's table gives a text's final value; to_numpy takes the numeric
    columns."""
    from cosim.results.plotting import signal_figure

    path = conformance_fmu("Texts", 2)
    assert Master([FMUComponent("a", path)], [], MasterOptions(
        stop=1.0, step=0.1)).run().names == ("time", "a.n")  # texts: recorded when named
    r = Master([FMUComponent("a", path)], [], MasterOptions(
        stop=1.0, step=0.1, recording=RecordOptions(signals=("a.word", "a.n")))).run()
    with caplog.at_level(logging.INFO, logger="cosim.results.plotting"):
        fig = signal_figure({"run": r}, [["a.word"], ["a.n"]])
    assert len(fig.axes) == 1 and fig.axes[0].get_lines()[0].get_ydata()[0] == 1.0
    assert "not plotted: a.word" in caplog.text
    from cosim.results.report import _signals_table

    table = _signals_table({"base": r})
    assert r.to_numpy().shape == (11, 2)          # time and a.n: the numeric columns
    with pytest.raises(ValueError, match="'a.word' is a String / Binary column"):
        r.to_numpy("a.word")
    (row,) = [ln for ln in table.splitlines() if ">a.word<" in ln]
    assert row.endswith('<td class="text">low</td></tr>')  # the final value, at t = 1


def test_a_text_in_an_algebraic_loop_is_refused(conformance_fmu):
    """a.s_out -> b.s_in and b.s_out -> a.s_in (s_out depends on s_in): with the loop
    solver enabled the loop is refused in one line (a solver iterates on numbers);
    broken at one connection it runs, one step late there."""
    from cosim.master.loops import LoopSolverOptions

    path = conformance_fmu("Texts", 3)
    a, b = FMUComponent("a", path), FMUComponent("b", path)
    conns = [Connection("a", "s_out", "b", "s_in"), Connection("b", "s_out", "a", "s_in")]
    opts = MasterOptions(stop=0.2, step=0.1, loop_solver=LoopSolverOptions(enabled=True))
    with pytest.raises(ConnectionError_, match="on which the loop solver cannot iterate; "
                                               "break it at one of its connections"):
        Master([a, b], conns, opts)
    conns[1] = Connection("b", "s_out", "a", "s_in", break_loop=True)
    r = Master([FMUComponent("a", path), FMUComponent("b", path)], conns,
               MasterOptions(stop=0.2, step=0.1,
                             recording=RecordOptions(signals=("b.s_out",)))).run()
    assert list(r["b.s_out"]) == ["a!!!", "a!!!!!", "a!!!!!!!"]


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_model_exchange_string_input(conformance_fmu, fmi_version):
    """Through the Model Exchange wrapper a String input is a discrete input, set in
    Event Mode where it changes: b.s_out follows a.word as in Co-Simulation."""
    from cosim.fmi.fmu_me import MEComponent

    path = conformance_fmu("Texts", fmi_version)
    runs = []
    for cls in (FMUComponent, MEComponent):
        runs.append(Master([FMUComponent("a", path), cls("b", path)],
                           [Connection("a", "word", "b", "s_in")],
                           MasterOptions(stop=1.0, step=0.1, recording=RecordOptions(
                               signals=("b.s_out", "b.n")))).run())
    cs, me = runs
    assert list(me["b.s_out"]) == list(cs["b.s_out"])
    assert me["b.s_out"][4] == "low!" and me["b.s_out"][5] == 'high, "quoted"!'
    np.testing.assert_array_equal(me["b.n"], cs["b.n"])
