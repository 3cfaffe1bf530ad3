"""The cells of the table "Against other tools" (docs/master.md) that no other test of
the suite runs: each test runs the other tool on the project's own test FMUs and
asserts what it does.

- Stiff Model Exchange: Robertson's kinetics (tests/master/models/Robertson) through
  fmpy's CVode and through the master with the integrator a scenario chooses per
  component (the default, CVode; scipy's Radau and LSODA): every signal within 1e-6 of
  fmpy's, relative to its largest value (the issue's figure; observed 1e-8 to 1e-9).
- FMUs shipped as C sources without a binary for this platform: fmpy refuses to
  simulate one, libcosim creates no slave, ecos (ecospy 0.7.2) dies with SIGSEGV when
  the simulation is made (run in a forked child).
- FMI 1.0 variable types (AllTypes): libcosim runs Real, Integer, Boolean and String
  and lists no Enumeration variable; ecos and fmpy run all five.
- FMI 1.0 termination (EarlyStop's ``fmiDoStep`` returns Discard at 0.35 s): libcosim
  fails the step, ecos steps on with the FMU stopped.
- Arrays sized by a structural parameter (tests/conformance/models/SizedArrays, FMI 3,
  ``y = g u + c`` with u, y, c of size n = 3, ``z`` the integral of ``sum(u)``): fmpy
  records ``y`` as one column of shape (3,), exactly ``g u + c``; ecos knows no element
  ``y[1]`` and reads ``y`` as one number that is none of the elements, while its scalar
  output ``z`` is right.
"""

from __future__ import annotations

import faulthandler
import json
import os
import pathlib
import signal
import zipfile
from typing import Any

import fmpy
import numpy as np
import pytest

from cosim import Scenario
from cosim.fmi import cvode
from fmu_edits import without_members
from fmus.build import build_cached, locate
from forked_cli import wait_or_kill
from optional_tools import import_ecospy

TESTS = pathlib.Path(__file__).parents[1]
ROBERTSON = TESTS / "master" / "models" / "Robertson"
SIZED_ARRAYS = TESTS / "conformance" / "models" / "SizedArrays"
EARLY_STOP = TESTS / "conformance" / "models" / "EarlyStop"
ALL_TYPES = TESTS / "conformance" / "models" / "AllTypes"


@pytest.fixture
def plant_sources_only(tmp_path) -> pathlib.Path:
    fmu = without_members(locate("TwoMassContact", 2), tmp_path / "TwoMassContact.fmu",
                          ("binaries/",))
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
    assert not any(n.startswith("binaries/") for n in names)
    assert any(n.startswith("sources/") and n.endswith(".c") for n in names)
    return fmu


def in_fork(work, timeout: float = 60.0) -> tuple[int, object]:
    """``work()`` in a forked child (a tool that may crash the process; its output
    and pytest's fault handler silenced there): the child's wait status and what
    ``work`` returned (JSON), ``None`` if it returned nothing."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child ends with os._exit
        code = 0
        try:
            faulthandler.disable()
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 1)
            os.dup2(null, 2)
            os.close(read_end)
            os.write(write_end, json.dumps(work()).encode())
        except BaseException:  # noqa: BLE001 - the parent sees the exit code
            code = 3
        finally:
            os._exit(code)
    os.close(write_end)
    ready, status = wait_or_kill(pid, timeout)
    assert ready, f"the forked child did not end within {timeout} s"
    with os.fdopen(read_end, "rb") as pipe:
        data = pipe.read()
    return status, (json.loads(data) if data else None)


@pytest.mark.skipif(not cvode.available(), reason="fmpy's SUNDIALS does not load")
def test_robertson_agrees_with_fmpys_cvode_whatever_integrator_the_scenario_chooses():
    """Over 10 s (outputs every 0.5 s; y2 peaks at 3.65e-5 near t = 4e-3 s, the stiff
    transient): fmpy's CVode (``simulate_fmu(fmi_type="ModelExchange")``, rtol 1e-10)
    and the master with each component's ``integrator``: the default (CVode), Radau
    and LSODA, every signal within 1e-6 of fmpy's relative to its largest value."""
    fmu = build_cached(ROBERTSON, 2)
    ref = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", solver="CVode",
                            stop_time=10.0, output_interval=0.5, relative_tolerance=1e-10)
    methods = {"default": None, "radau": "Radau", "lsoda": "LSODA"}
    components = {}
    for name, method in methods.items():
        components[name] = {"fmu": str(fmu), "interface": "model-exchange"}
        if method:
            components[name]["integrator"] = {"method": method}
    scenario = Scenario.from_dict({"simulation": {"stop": 10.0, "step": 0.5},
                                   "components": components})
    r = scenario.run(plots=False)
    assert r.status == "ok"
    np.testing.assert_array_equal(r["time"], ref["time"])
    np.testing.assert_array_equal(r["time"], np.arange(21) * 0.5)
    entries = r.metadata["components"]
    assert entries["default"]["integrator"]["method"] == "CVode"
    assert [entries[n]["integrator"]["method"] for n in ("radau", "lsoda")] == ["Radau", "LSODA"]
    assert ref["y2"].max() > 3e-5 and ref["y3"][-1] > 0.1   # the stiff transient happened
    for name in methods:
        for k in (1, 2, 3):
            want = ref[f"y{k}"]
            error = np.abs(r[f"{name}.y{k}"] - want).max() / np.abs(want).max()
            assert error < 1e-6, (name, k, error)


def test_fmpy_refuses_an_fmu_with_c_sources_only(plant_sources_only):
    """fmpy 0.3 sees the C sources (platform ``c-code``) but does not build them in
    ``simulate_fmu`` (``fmpy.build.build_platform_binary``, CMake, is a separate step)."""
    assert fmpy.supported_platforms(str(plant_sources_only)) == ["c-code"]
    with pytest.raises(Exception, match=r"cannot be simulated on the current platform"):
        fmpy.simulate_fmu(str(plant_sources_only), stop_time=0.1)


def test_libcosim_refuses_an_fmu_with_c_sources_only(plant_sources_only):
    """libcosim (libcosimpy 0.0.6, FMI Library) creates no slave: the FMU has no binary
    for this platform ("Error loading dynamic library")."""
    pytest.importorskip("libcosimpy.CosimSlave")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    slave = CosimLocalSlave(fmu_path=str(plant_sources_only), instance_name="plant")
    assert not slave.ptr()
    assert "Error loading dynamic library" in get_last_error_message()


def test_ecos_crashes_on_an_fmu_with_c_sources_only(plant_sources_only):
    """ecos (ecospy 0.7.2) accepts the model, then its process dies with SIGSEGV when
    the simulation is made (after "Loading shared object failed"); the same plant with
    its binary runs there (tests/interop/test_ecos.py)."""
    ecospy = import_ecospy()

    def make_simulation():
        ecospy.EcosLib.set_log_level("off")
        structure = ecospy.EcosSimulationStructure()
        structure.add_model("plant", str(plant_sources_only))
        ecospy.EcosSimulation(structure=structure, step_size=1e-3)
        return "made"

    status, made = in_fork(make_simulation)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGSEGV, status
    assert made is None


def test_fmpy_records_arrays_sized_by_a_structural_parameter():
    """``fmpy.simulate_fmu`` (Co-Simulation and Model Exchange) on SizedArrays: ``y`` is
    one column of shape (3,) (n's start value), exactly ``g u + c``; ``z = t sum(u)``
    to 1e-9."""
    fmu = build_cached(SIZED_ARRAYS, 3)
    u, c, g = [1.0, 2.0, 4.0], [0.5, -0.25, 0.125], 0.5
    for fmi_type in ("CoSimulation", "ModelExchange"):
        r = fmpy.simulate_fmu(str(fmu), fmi_type=fmi_type, stop_time=1.0, output_interval=0.1,
                              start_values={"u": u, "c": c, "g": g})
        assert r.dtype["y"].shape == (3,)
        np.testing.assert_array_equal(r["y"], np.tile(g * np.array(u) + c, (len(r), 1)))
        np.testing.assert_allclose(r["z"], r["time"] * sum(u), rtol=0, atol=1e-9)


def test_ecos_reads_no_elements_of_an_fmi3_array():
    """ecos (ecospy 0.7.2) on SizedArrays with its start values (u = [1, 0, 0], g = 2,
    c = [0.5, 0.25, 0.125]) over 1 s: ``p::y[1]`` is no variable of ecos's, and ``p::y``
    reads one number that is none of the elements ``g u + c = (2.5, 0.25, 0.125)`` (0.0
    alone, 0.2 after other ecos runs in the same process: not defined); the scalar output
    ``z = t sum(u)`` is 1.0 (to 1e-12), so the FMU did run."""
    ecospy = import_ecospy()
    fmu = build_cached(SIZED_ARRAYS, 3)

    def run():
        ecospy.EcosLib.set_log_level("off")
        structure = ecospy.EcosSimulationStructure()
        structure.add_model("p", str(fmu))
        sim = ecospy.EcosSimulation(structure=structure, step_size=0.1)
        sim.init()
        for _ in range(10):
            sim.step()
        try:
            sim.get_real("p::y[1]")
            element = "read"
        except Exception as exc:  # noqa: BLE001 - ecospy raises a plain Exception
            element = str(exc)
        values = {"y[1]": element, "y": sim.get_real("p::y"), "z": sim.get_real("p::z")}
        sim.terminate()
        return values

    status, values = in_fork(run)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, status
    assert values["y[1]"] == "No real property p::y[1] found!"
    assert values["y"] not in (2.5, 0.25, 0.125)
    assert abs(values["z"] - 1.0) < 1e-12


def _libcosim_fmi1(model: pathlib.Path, name: str) -> tuple[Any, int, dict[str, int]]:
    """libcosim (skipped if not installed) with the FMI 1.0 Co-Simulation build of the
    test model ``model`` as its one slave ``name``, H = 0.1 s: the execution, the
    slave's index and its variables' references by name."""
    pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    fmu = build_cached(model, 1, "co-simulation")
    execution = CosimExecution.from_step_size(100_000_000)
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name=name))
    assert index >= 0, get_last_error_message()
    return execution, index, {v.name.decode(): v.reference
                              for v in execution.slave_variables(index)}


def test_libcosim_ends_an_fmi1_discard_as_an_error():
    """EarlyStop (FMI 1.0 Co-Simulation: x = t until x = 0.35, then ``fmiDoStep``
    returns Discard, ``fmiLastSuccessfulTime`` 0.35) in libcosim, H = 0.1 s: three
    steps, then ``step()`` fails ("Step not complete") and the time stays at 0.3 s
    (the master ends the run normally at 0.35: test_conformance_fmi1.py)."""
    execution, index, vr = _libcosim_fmi1(EARLY_STOP, "e")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimObserver import CosimObserver

    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    x = vr["x"]
    for k in range(1, 4):
        assert execution.step()
        assert abs(observer.last_real_values(index, [x])[0] - 0.1 * k) < 1e-12
    assert not execution.step()
    assert "Step not complete" in get_last_error_message()
    assert execution.status().current_time == 300_000_000


def test_ecos_steps_on_after_an_fmi1_discard():
    """EarlyStop in ecos, H = 0.1 s: the Discard of the step from 0.3 s passes
    unnoticed; ecos goes on stepping to 1 s and x stays at 0.35 (to 1e-12) from then
    on."""
    ecospy = import_ecospy()
    ecospy.EcosLib.set_log_level("off")
    structure = ecospy.EcosSimulationStructure()
    structure.add_model("e", str(build_cached(EARLY_STOP, 1, "co-simulation")))
    sim = ecospy.EcosSimulation(structure=structure, step_size=0.1)
    try:
        sim.init()
        x = []
        for _ in range(10):
            sim.step()
            x.append(sim.get_real("e::x"))
        sim.terminate()
    finally:
        sim.free()
    np.testing.assert_allclose(x, [0.1, 0.2, 0.3] + [0.35] * 7, rtol=0, atol=1e-12)


def test_libcosim_runs_fmi1_reals_integers_booleans_and_strings_but_no_enumerations():
    """AllTypes (FMI 1.0 Co-Simulation) in libcosim: parameters k_int = 3, invert =
    true, label = "abcd" and inputs u_real = 1.25, u_int = 7, u_bool = true give, after
    one step, y_real = 2 u_real = 2.5, y_int = 21, y_count = u_int + 1 = 8, y_bool =
    false, label_out = "abcd" and label_length = 4, exactly; the Enumeration variables
    (u_level, floor_level, y_level) are not among libcosim's variables of the FMU."""
    execution, i, vr = _libcosim_fmi1(ALL_TYPES, "f")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    assert not {"u_level", "floor_level", "y_level"} & set(vr)
    assert {"u_real", "u_int", "u_bool", "label", "label_out"} <= set(vr)
    assert execution.integer_initial_value(i, vr["k_int"], 3)
    assert execution.boolean_initial_value(i, vr["invert"], True)
    assert execution.string_initial_value(i, vr["label"], "abcd")
    observer = CosimObserver.create_last_value()
    override = CosimManipulator.create_override()
    assert execution.add_observer(observer) and execution.add_manipulator(override)
    assert override.slave_real_values(i, [vr["u_real"]], [1.25])
    assert override.slave_integer_values(i, [vr["u_int"]], [7])
    assert override.slave_boolean_values(i, [vr["u_bool"]], [True])
    assert execution.step(), get_last_error_message()
    assert observer.last_real_values(i, [vr["y_real"]]) == [2.5]
    assert observer.last_integer_values(
        i, [vr["y_int"], vr["y_count"], vr["label_length"]]) == [21, 8, 4]
    assert observer.last_boolean_values(i, [vr["y_bool"]]) == [False]
    assert observer.last_string_values(i, [vr["label_out"]]) == [b"abcd"]


def test_ecos_runs_every_fmi1_variable_type():
    """AllTypes (FMI 1.0 Co-Simulation) in ecos with the parameters and inputs of the
    libcosim test and u_level = 3 (Enumeration, as an integer): the same outputs, and
    y_level = max(u_level, floor_level = 2) = 3."""
    ecospy = import_ecospy()
    ecospy.EcosLib.set_log_level("off")
    structure = ecospy.EcosSimulationStructure()
    structure.add_model("f", str(build_cached(ALL_TYPES, 1, "co-simulation")))
    structure.add_parameter_set("p", {"f::k_int": 3, "f::invert": True, "f::label": "abcd",
                                      "f::u_level": 3})
    sim = ecospy.EcosSimulation(structure=structure, step_size=0.1)
    try:
        sim.init(parameter_set="p")
        sim.set_real("f::u_real", 1.25)
        sim.set_integer("f::u_int", 7)
        sim.set_bool("f::u_bool", True)
        sim.step()
        got = (sim.get_real("f::y_real"), sim.get_integer("f::y_int"),
               sim.get_integer("f::y_count"), sim.get_bool("f::y_bool"),
               sim.get_string("f::label_out"), sim.get_integer("f::label_length"),
               sim.get_integer("f::y_level"))
        sim.terminate()
    finally:
        sim.free()
    assert got == (2.5, 21, 8, False, "abcd", 4, 3)


def test_fmpy_runs_every_fmi1_variable_type():
    """AllTypes (FMI 1.0 Co-Simulation and Model Exchange) in ``fmpy.simulate_fmu``
    with the start values of the libcosim and ecos tests: at every point y_real = 2.5,
    y_int = 21, y_count = 8, y_bool = false, label_length = 4 (the String parameter
    "abcd" was set) and y_level = 3."""
    start = {"k_int": 3, "invert": True, "label": "abcd", "u_real": 1.25, "u_int": 7,
             "u_bool": True, "u_level": 3}
    names = ("y_real", "y_int", "y_count", "y_bool", "label_length", "y_level")
    for interface in ("co-simulation", "model-exchange"):
        fmu = build_cached(ALL_TYPES, 1, interface)
        r = fmpy.simulate_fmu(str(fmu), stop_time=0.2, output_interval=0.1,
                              start_values=start, output=list(names))
        assert len(r) == 3
        for name, want in zip(names, (2.5, 21, 8, False, 4, 3), strict=True):
            np.testing.assert_array_equal(r[name], want, err_msg=f"{interface}: {name}")
