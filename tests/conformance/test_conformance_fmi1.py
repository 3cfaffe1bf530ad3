"""Conformance: FMI 1.0 Co-Simulation and Model Exchange FMUs built by the toolchain
(``fmus.build``, ``fmi_version=1``: one FMU per interface) through the master, against
``fmpy.simulate_fmu`` on the same FMU and against the FMI 2.0 build of the same model.

* Co-Simulation: bit for bit with fmpy on the same grid, and with the FMI 2.0 build (the
  same C core called with the same arguments in the same order).
* Model Exchange: bit for bit with the FMI 2.0 build through the master (the same
  calls: setTime, setContinuousStates, getDerivatives, getEventIndicators, the event
  update), and against fmpy's CVode run and the Co-Simulation interface to the stated
  tolerances (the integrators' tolerances are 1e-10 relative, 1e-12 absolute).
"""

from __future__ import annotations

import ctypes
import logging
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.model_description import read_model_description
from fmpy.validation import validate_fmu

from all_types import run_all_types
from cosim.errors import RollbackNotSupported
from cosim.fmi.fmu_component import FMUComponent
from cosim.fmi.fmu_me import MEComponent
from cosim.fmi.isolation import ProcessIsolated
from cosim.master import Connection, Master, MasterOptions
from fmu_edits import replace_in_description

TIGHT = {"method": "DOP853", "rtol": 1e-10, "atol": 1e-12}
CS, ME = "co-simulation", "model-exchange"


def _run(components, stop: float, step: float, connections=(), **options):
    return Master(list(components), list(connections),
                  MasterOptions(stop=stop, step=step, **options)).run()


def _columns_equal(a, b, names):
    for name in names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_fmi1_builds_are_fmi1_fmus_of_one_interface(fmi1_fmu, two_mass_fmu, tmp_path):
    """fmpy validates both builds against the FMI 1.0 schema; the Co-Simulation FMU
    declares ``<Implementation><CoSimulation_StandAlone>`` and exports
    ``TwoMassContact_fmiDoStep``, the Model Exchange one neither (but
    ``TwoMassContact_fmiGetDerivatives``); the states and event indicators are the FMI
    2.0 build's, and the state outputs declare no direct feedthrough."""
    fmi2 = read_model_description(str(two_mass_fmu[2]))
    for interface in (CS, ME):
        path = fmi1_fmu("TwoMassContact", interface)
        assert validate_fmu(str(path)) == []
        md = read_model_description(str(path), validate=True)
        assert md.fmiVersion == "1.0"
        assert (md.coSimulation is not None) == (interface == CS)
        assert (md.modelExchange is not None) == (interface == ME)
        assert md.numberOfContinuousStates == len(fmi2.derivatives) == 6
        assert md.numberOfEventIndicators == fmi2.numberOfEventIndicators == 2
        with zipfile.ZipFile(path) as z:
            z.extract("binaries/linux64/TwoMassContact.so", tmp_path / interface)
        dll = ctypes.CDLL(str(tmp_path / interface / "binaries/linux64/TwoMassContact.so"))
        assert hasattr(dll, "TwoMassContact_fmiDoStep") == (interface == CS)
        assert hasattr(dll, "TwoMassContact_fmiGetDerivatives") == (interface == ME)
        assert not hasattr(dll, "fmiDoStep") and not hasattr(dll, "fmi2DoStep")
        comp = FMUComponent("p", path) if interface == CS else MEComponent("p", path)
        assert comp.direct_feedthrough == FMUComponent("q", two_mass_fmu[2]).direct_feedthrough
        assert comp.input_names == ("u", "w1", "w2", "w3", "w4")


CS_CASES = [("BouncingBall", 3.0, 0.01), ("Stair", 5.0, 0.1), ("AllTypes", 1.0, 0.1)]


@pytest.mark.parametrize("model,stop,step", CS_CASES)
def test_fmi1_co_simulation_is_bit_identical_to_fmpy(fmi1_fmu, conformance_fmu, model, stop,
                                                     step):
    """State events (BouncingBall), time events and an Integer output (Stair), Real,
    Integer, Boolean, Enumeration and String ports (AllTypes): the master's run of the
    FMI 1.0 FMU is bit for bit ``fmpy.simulate_fmu``'s on the same grid and the master's
    run of the FMI 2.0 build."""
    path = fmi1_fmu(model, CS)
    comp = FMUComponent("m", path)
    r = _run([comp], stop, step)
    sim = fmpy.simulate_fmu(str(path), stop_time=stop, output_interval=step)
    np.testing.assert_array_equal(r["time"], sim["time"])
    numeric = [n for n in comp.output_names if comp.signal_types.get(n) != "String"]
    assert numeric
    for name in numeric:
        np.testing.assert_array_equal(r[f"m.{name}"], sim[name].astype(float), err_msg=name)
    r2 = _run([FMUComponent("m", conformance_fmu(model, 2))], stop, step)
    _columns_equal(r, r2, ["time"] + [f"m.{n}" for n in numeric])


def test_fmi1_two_mass_contact_equals_fmpy_and_the_fmi2_build(fmi1_fmu, two_mass_fmu, caplog):
    """The project's plant under a constant force that drives the masses into contact:
    FMI 1.0 Co-Simulation bit for bit fmpy's and the FMI 2.0 build's, through the
    compiled engine (its C functions have FMI 2.0's signatures) and the interpreted
    engine alike."""
    path = fmi1_fmu("TwoMassContact", CS)
    start = {"u": 2.0}
    with caplog.at_level(logging.INFO, logger="cosim.master.compiled"):
        r = _run([FMUComponent("p", path, start=start)], 1.5, 1e-2)
    assert "master loop: compiled" in caplog.messages
    py = _run([FMUComponent("p", path, start=start)], 1.5, 1e-2, compiled=False)
    r2 = _run([FMUComponent("p", two_mass_fmu[2], start=start)], 1.5, 1e-2)
    sim = fmpy.simulate_fmu(str(path), stop_time=1.5, output_interval=1e-2,
                            start_values=start)
    outputs = ("x1", "x2", "v1", "v2", "Fd1", "Fd2", "f", "delta")
    assert np.count_nonzero(r["p.f"]) > 50  # in contact at most points
    np.testing.assert_array_equal(r["time"], sim["time"])
    for q in outputs:
        np.testing.assert_array_equal(r[f"p.{q}"], sim[q], err_msg=q)
    _columns_equal(r, py, [f"p.{q}" for q in outputs])
    _columns_equal(r, r2, [f"p.{q}" for q in outputs])


def test_fmi1_linear_input_extrapolation(fmi1_fmu, two_mass_fmu):
    """``input_extrapolation = "linear"`` (the FMU declares canInterpolateInputs in its
    FMI 1.0 Capabilities): fmiSetRealInputDerivatives before each step gives bit for bit
    the FMI 2.0 build's run, which differs from the held input's."""
    from cosim.components.sources import Expression

    def run(path, extrapolation):
        force = Expression("force", expression="3*sin(20*t) + 2")
        plant = FMUComponent("p", path, input_extrapolation=extrapolation)
        return _run([force, plant], 0.5, 0.05, [Connection("force", "y", "p", "u")])

    linear = run(fmi1_fmu("TwoMassContact", CS), "linear")
    _columns_equal(linear, run(two_mass_fmu[2], "linear"), ["p.x1", "p.x2", "p.f"])
    held = run(fmi1_fmu("TwoMassContact", CS), "hold")
    assert np.max(np.abs(linear["p.x1"] - held["p.x1"])) > 1e-3


def test_fmi1_model_exchange_equals_the_fmi2_build_cvode_and_co_simulation(fmi1_fmu,
                                                                           two_mass_fmu):
    """TwoMassContact in FMI 1.0 Model Exchange (two contact event indicators): bit for
    bit the FMI 2.0 build's Model Exchange run (the same calls), positions within 1e-8 m
    of the FMI 1.0 Co-Simulation FMU and of fmpy's CVode run (rtol 1e-10) over 1 s."""
    path = fmi1_fmu("TwoMassContact", ME)
    start = {"u": 2.0}
    me = _run([MEComponent("p", path, start=start, integrator=TIGHT)], 1.0, 1e-2)
    me2 = _run([MEComponent("p", two_mass_fmu[2], start=start, integrator=TIGHT)], 1.0, 1e-2)
    cs = _run([FMUComponent("p", fmi1_fmu("TwoMassContact", CS), start=start)], 1.0, 1e-2)
    cvode = fmpy.simulate_fmu(str(path), stop_time=1.0, output_interval=1e-2,
                              start_values=start, relative_tolerance=1e-10)
    grid = np.isin(cvode["time"], me["time"]) & np.r_[np.diff(cvode["time"]) > 0, True]
    ref = cvode[grid]
    np.testing.assert_array_equal(ref["time"], me["time"])
    assert np.count_nonzero(me["p.f"]) > 40  # in contact at 57 of the 101 points
    _columns_equal(me, me2, [f"p.{q}" for q in ("x1", "x2", "v1", "v2", "f", "delta")])
    for q in ("x1", "x2", "delta"):
        np.testing.assert_allclose(me[f"p.{q}"], cs[f"p.{q}"], rtol=0, atol=1e-8, err_msg=q)
        np.testing.assert_allclose(me[f"p.{q}"], ref[q], rtol=0, atol=1e-8, err_msg=q)


def test_fmi1_model_exchange_state_and_time_events(fmi1_fmu):
    """State events (BouncingBall: the analytic first bounce t1 = sqrt(2 h0 / g), after
    it v = e g t1 - g (t - t1); heights within 1e-9 of the Co-Simulation FMU) and time
    events (Stair: the counter floor(t), x = its integral exactly to 1e-9) through
    fmiEventUpdate."""
    ball = _run([MEComponent("m", fmi1_fmu("BouncingBall", ME), integrator=TIGHT)], 1.2, 0.01)
    ball_cs = _run([FMUComponent("m", fmi1_fmu("BouncingBall", CS))], 1.2, 0.01)
    assert ball["m.bounces"][-1] == 2  # t1 = 0.452 s, t2 = 1.084 s
    np.testing.assert_array_equal(ball["m.bounces"], ball_cs["m.bounces"])
    np.testing.assert_allclose(ball["m.h"], ball_cs["m.h"], rtol=0, atol=1e-9)
    t1 = np.sqrt(2 * 1.0 / 9.81)
    k = int(np.searchsorted(ball["time"], t1))
    assert ball["m.bounces"][k - 1] == 0 and ball["m.bounces"][k] == 1
    assert abs(ball["m.v"][k] - (0.7 * 9.81 * t1 - 9.81 * (ball["time"][k] - t1))) < 1e-9
    stair = _run([MEComponent("m", fmi1_fmu("Stair", ME), integrator=TIGHT)], 5.0, 0.1)
    t = stair["time"]
    n = np.floor(t + 1e-9)
    np.testing.assert_array_equal(stair["m.counter"], n)
    np.testing.assert_allclose(stair["m.x"], n * (n - 1) / 2 + n * (t - n), rtol=0, atol=1e-9)


@pytest.mark.parametrize("interface", [FMUComponent, MEComponent])
def test_fmi1_all_variable_types(fmi1_fmu, interface):
    """Real, Integer and Boolean inputs driven by sources, an Integer and a Boolean
    parameter, an Integer start value, String and Enumeration outputs: FMI 1.0 CS and
    ME (discrete inputs set before fmiEventUpdate) give the model's exact values."""
    path = fmi1_fmu("AllTypes", CS if interface is FMUComponent else ME)
    fmu = interface("f", path, parameters={"k_int": 3, "invert": True}, start={"u_int": 2})
    assert fmu.input_start == {"u_real": 0.5, "u_int": 2.0, "u_bool": 0.0, "u_level": 1.0}
    r = run_all_types(fmu)
    assert r.metadata["signal_types"] == {
        "f.u_int": "Integer", "f.u_bool": "Boolean", "f.y_int": "Integer",
        "f.y_bool": "Boolean", "f.y_count": "Integer", "f.label_out": "String",
        "f.label_length": "Integer", "f.u_level": "Enumeration", "f.y_level": "Enumeration"}


@pytest.mark.parametrize("interface", [CS, ME])
def test_fmi1_termination_is_a_normal_end(fmi1_fmu, conformance_fmu, interface):
    """EarlyStop terminates at x = t = 0.35 (a state event inside the step from 0.3): in
    Co-Simulation fmiDoStep returns Discard and fmiLastSuccessfulTime is 0.35, in Model
    Exchange fmiEventUpdate sets terminateSimulation; status "terminated", the last row
    at 0.35; Co-Simulation bit for bit the FMI 2.0 build's run."""
    path = fmi1_fmu("EarlyStop", interface)
    comp = (FMUComponent("e", path) if interface == CS
            else MEComponent("e", path, integrator=TIGHT))
    r = _run([comp], 1.0, 0.1)
    assert r.status == "terminated" and r.ok and len(r["time"]) == 5
    assert abs(r["time"][-1] - 0.35) < 1e-12 and abs(r["e.x"][-1] - 0.35) < 1e-12
    call = "fmiDoStep" if interface == CS else "event iteration"
    assert r.metadata["terminated_by"] == {"component": "e", "time": r["time"][-1],
                                           "call": call}
    if interface == CS:
        _columns_equal(r, _run([FMUComponent("e", conformance_fmu("EarlyStop", 2))], 1.0, 0.1),
                       ["time", "e.x"])


@pytest.mark.parametrize("interface", [CS, ME])
def test_fmi1_rollback_is_refused_in_one_line(fmi1_fmu, interface):
    """FMI 1.0 has no FMU state: a snapshot of the master (rollback) is refused with one
    line naming the component and the FMU file."""
    path = fmi1_fmu("TwoMassContact", interface)
    comp = FMUComponent("p", path) if interface == CS else MEComponent("p", path)
    master = Master([comp], [], MasterOptions(stop=0.1, step=1e-2))
    master.initialize()
    try:
        with pytest.raises(RollbackNotSupported) as exc:
            master.snapshot()
    finally:
        master.terminate()
    assert str(exc.value) == (
        "cannot snapshot the master: component 'p' cannot save its state (p: the FMU "
        "TwoMassContact.fmu is FMI 1.0, which cannot get and set its state (FMI 2.0 "
        "canGetAndSetFMUstate, FMI 3.0 canGetAndSetFMUState))")


def test_fmi1_under_process_isolation(fmi1_fmu):
    """``isolation = "process"``: the FMI 1.0 Co-Simulation and Model Exchange FMUs run
    in a child process, bit for bit as in process."""
    for interface, cls in ((CS, FMUComponent), (ME, MEComponent)):
        path = fmi1_fmu("TwoMassContact", interface)
        here = _run([cls("p", path, start={"u": 2.0})], 0.3, 1e-2)
        child = _run([ProcessIsolated(cls("p", path, start={"u": 2.0}))], 0.3, 1e-2)
        _columns_equal(here, child, ["time", "p.x1", "p.x2", "p.f"])


_SCENARIO = """
connections = ["force.y -> plant.u", "force.y -> plant_me.u"]
[simulation]
stop = 0.5
step = 1e-2
[components.force]
source = "expression"
expression = "3*sin(2*t) + 2"
[components.plant]
fmu = "TwoMassContact"
fmi_version = 1
[components.plant_me]
fmu = "TwoMassContact"
fmi_version = 1
interface = "model-exchange"
integrator = { method = "DOP853", rtol = 1e-10, atol = 1e-12 }
"""


def test_fmi1_scenario_runs_through_cosim_run(tmp_path, capsys, two_mass_fmu):
    """``fmi_version = 1`` names the FMI 1.0 build of a plant of fmus/ (Co-Simulation,
    or Model Exchange with ``interface = "model-exchange"``); ``cosim run`` writes
    result.csv with the Co-Simulation plant bit for bit the FMI 2.0 build's run in
    process and the Model Exchange plant within 1e-8 m of it."""
    from fmpy.util import read_csv

    from cosim.cli import main
    from cosim.components.sources import Expression

    scenario = tmp_path / "s.toml"
    scenario.write_text(_SCENARIO)
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 0
    assert "ok: 51 points" in capsys.readouterr().out
    written = read_csv(tmp_path / "out" / "result.csv")
    ref = _run([Expression("force", expression="3*sin(2*t) + 2"),
                FMUComponent("plant", two_mass_fmu[2])], 0.5, 1e-2,
               [Connection("force", "y", "plant", "u")])
    np.testing.assert_array_equal(written["time"], ref["time"])
    assert np.count_nonzero(ref["plant.f"]) > 10  # in contact
    for q in ("x1", "x2", "v1", "v2", "f", "delta"):
        np.testing.assert_array_equal(written[f"plant.{q}"], ref[f"plant.{q}"], err_msg=q)
    for q in ("x1", "x2", "delta"):
        np.testing.assert_allclose(written[f"plant_me.{q}"], ref[f"plant.{q}"], rtol=0,
                                   atol=1e-8, err_msg=q)


def test_fmi1_plant_in_a_sweep(tmp_path, two_mass_fmu):
    """A sweep over the force on an FMI 1.0 plant (serial worker): each point's
    max |x1| is exactly that of the FMI 2.0 build run in process with the same force."""
    from cosim.components.sources import Expression
    from cosim.study import load_sweep

    (tmp_path / "base.toml").write_text(_SCENARIO.replace(', "force.y -> plant_me.u"', "")
                                        .split("[components.plant_me]")[0])
    (tmp_path / "sweep.toml").write_text(
        'base = "base.toml"\n[[axis]]\nkey = "components.force.expression"\n'
        'values = ["2", "4"]\n[[metric]]\nname = "x1_max"\nkind = "max_abs"\n'
        'signal = "plant.x1"\n')
    result = load_sweep(tmp_path / "sweep.toml").run(tmp_path / "out", workers=1,
                                                     progress=False)
    assert [row["status"] for row in result.rows] == ["ok", "ok"]
    for row, force in zip(result.rows, ("2", "4"), strict=True):
        ref = _run([Expression("force", expression=force),
                    FMUComponent("plant", two_mass_fmu[2])], 0.5, 1e-2,
                   [Connection("force", "y", "plant", "u")])
        assert row["x1_max"] == np.max(np.abs(ref["plant.x1"]))
    assert result.rows[0]["x1_max"] != result.rows[1]["x1_max"]


def test_fmi1_tool_table_of_the_docs_names_existing_tests():
    """The FMI 1.0 table of docs/master.md ("FMI 1.0", against fmpy, libcosim, ecos and
    OMSimulator): each tool that imports FMI 1.0 names a test of this suite that runs
    the toolchain's FMI 1.0 build in it; OMSimulator, not installed, says so."""
    import ast
    import pathlib

    root = pathlib.Path(__file__).parents[2]
    text = (root / "docs" / "master.md").read_text()
    section = text.split("### FMI 1.0", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0] not in ("tool", "---"):
            rows[cells[0]] = cells
    assert list(rows) == ["this master", "fmpy", "libcosim", "ecos", "OMSimulator"]
    for tool, (_, cs, me, ref) in rows.items():
        if tool == "OMSimulator":
            assert cs.startswith("no") and me == "no" and "not tested" in ref
            continue
        assert cs.startswith("yes")
        assert me.startswith("yes") == (tool in ("this master", "fmpy"))
        file, name = ref.strip("`").split("::")
        tree = ast.parse((root / file).read_text())
        assert name in {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}, ref


def test_fmi1_crash_under_process_isolation_keeps_the_points_before(tmp_path):
    """An FMI 1.0 FMU that dies inside fmiDoStep at t = 0.0105 (a NULL dereference) in
    its child process: a failed step "crashed" at the point 0.01, the points before kept
    (x = integral of u = t)."""
    import pathlib

    from cosim.components.sources import Constant
    from cosim.errors import StepFailed
    from fmus.build import build_cached

    path = build_cached(pathlib.Path(__file__).parents[1] / "master" / "models" / "Crash", 1)
    plant = ProcessIsolated(FMUComponent("plant", path,
                                         parameters={"t_crash": 0.0105, "how": 1}))
    with pytest.raises(StepFailed) as exc:
        _run([Constant("src", value=1.0), plant], 0.02, 1e-3,
             [Connection("src", "y", "plant", "u")])
    e = exc.value
    assert (e.component, e.status, e.call, e.time) == ("plant", "crashed", "step", 0.01)
    assert "was killed by SIGSEGV" in str(e)
    np.testing.assert_array_equal(e.result["time"], np.arange(11) * 1e-3)
    np.testing.assert_allclose(e.result["plant.x"], e.result["time"], rtol=0, atol=1e-12)


def test_fmi1_refused_instantiation_is_one_line_with_the_fmus_reason(fmi1_fmu, tmp_path):
    """An FMI 1.0 FMU whose model description carries another GUID: fmiInstantiateSlave
    returns no instance (fmpy does not check), a StepFailed naming the call and carrying
    the FMU's message (logged before an instance exists, routed by the instance name)."""
    from cosim.errors import StepFailed

    src = fmi1_fmu("TwoMassContact", CS)
    dst = tmp_path / "TwoMassContact.fmu"
    replace_in_description(src, dst, 'guid="{', 'guid="{0')
    comp = FMUComponent("p", dst)
    with pytest.raises(StepFailed) as exc:
        comp.setup(0.0)
    assert exc.value.call == "fmiInstantiateSlave" and exc.value.status == "Error"
    assert "fmiInstantiateSlave: wrong GUID {0" in exc.value.log
    assert "\n" not in str(exc.value)
    comp.terminate()


@pytest.mark.parametrize("interface", [CS, ME])
def test_fmi1_rejected_parameter_is_an_initialization_error(fmi1_fmu, interface):
    """A parameter the model refuses (m1 = -1 kg) fails fmiInitializeSlave /
    fmiInitialize: InitializationRejected (a user error) naming the call, with the
    model's one-line reason."""
    from cosim.errors import InitializationRejected, UserError

    path = fmi1_fmu("TwoMassContact", interface)
    cls = FMUComponent if interface == CS else MEComponent
    comp = cls("p", path, parameters={"m1": -1.0})
    with pytest.raises(InitializationRejected) as exc:
        comp.setup(0.0)
    comp.terminate()
    assert isinstance(exc.value, UserError)
    assert exc.value.call == ("fmiInitializeSlave" if interface == CS else "fmiInitialize")
    assert "m1 = -1 kg: expected m1 > 0" in exc.value.log
